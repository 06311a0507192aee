//! Single-ray traversal of the `bvh` method's tree on incoherent rays, one thread: time per ray
//! of the traversal alone and of `RayQuery::cast` (local frame, hits, barycentrics, normals),
//! and nodes, leaves and triangles per ray. Validated against a loop over every triangle on a
//! sample of rays. Timings (CPU time of the one thread, best
//! of 3) are printed, never asserted.
//!
//! `cargo run --release --example single_rays -- MESH [--rays N] [--camera SIZE]`
//!
//! With `--camera SIZE`, the `front` view's SIZE² rays (a grid, as `Camera::rays` gives them)
//! instead: the view rendered by `bvh`, the grid through the packet traversal alone
//! (`Bvh::nearest_tiles_uv`), and `RayQuery::cast_rows` (the traversal and everything around it).
//!
//! Rays as `benches/cast_rays.py` makes them: origins uniform on a sphere of twice the bounding
//! radius, targets uniform in the bounding box.

use std::sync::Arc;
use std::time::Instant;

use depthray::camera::{Projection, Ray};
use depthray::geom::DVec3;
use depthray::intersect::{Hit, PreparedRay};
use depthray::mesh::Mesh;
use depthray::methods::bvh::{Bvh, RayBounds};
use depthray::query::RayQuery;
use depthray::test_util::hash01;
use depthray::{Method, RenderOptions, Scene};

/// Seconds this thread has run on a CPU (Linux schedstat; wall time elsewhere): on a shared
/// machine, time spent waiting for a core is not counted.
fn cpu_seconds() -> f64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    match std::fs::read_to_string("/proc/thread-self/schedstat") {
        Ok(s) => {
            s.split_whitespace()
                .next()
                .and_then(|x| x.parse::<f64>().ok())
                .unwrap_or(0.0)
                * 1e-9
        }
        Err(_) => START.get_or_init(Instant::now).elapsed().as_secs_f64(),
    }
}

/// The best of `rounds` timings (CPU time of this thread) after a warm-up call.
fn best_of<T>(rounds: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = f();
    for _ in 0..rounds {
        let t = cpu_seconds();
        out = f();
        best = best.min(cpu_seconds() - t);
    }
    (best, out)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().expect("usage: single_rays MESH [--rays N]");
    let n: usize = args
        .iter()
        .position(|a| a == "--rays")
        .map(|i| args[i + 1].parse().expect("--rays N"))
        .unwrap_or(1_000_000);
    let mesh = Arc::new(
        depthray::io::load(std::path::Path::new(path))
            .expect("mesh")
            .mesh,
    );
    if let Some(i) = args.iter().position(|a| a == "--camera") {
        let size = args[i + 1].parse().expect("--camera SIZE");
        camera_grid(path, mesh, size);
        return;
    }
    let (lo, hi) = mesh.world_bounds().expect("triangles");
    let c = (lo + hi) * 0.5;
    let r = (hi - lo).length() * 0.5;
    let gauss = |k: u64| {
        // Box-Muller from two uniforms.
        let (u, v) = (hash01(2 * k).max(1e-12), hash01(2 * k + 1));
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let (mut origins, mut dirs) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n as u64 {
        let s = DVec3::new(gauss(6 * i), gauss(6 * i + 1), gauss(6 * i + 2));
        let o = c + s.normalized() * (2.0 * r);
        let u = DVec3::new(hash01(6 * i + 3), hash01(6 * i + 4), hash01(6 * i + 5));
        let e = hi - lo;
        let t = lo + DVec3::new(e.x * u.x, e.y * u.y, e.z * u.z);
        origins.push(o.to_array());
        dirs.push((t - o).to_array());
    }
    let t0 = Instant::now();
    let query = RayQuery::new(mesh.clone());
    let build = t0.elapsed().as_secs_f64();
    let bvh = Bvh::build(&mesh);
    println!(
        "{path}: {} triangles, {n} rays; build {:.0} ms, {} wide nodes, {} leaves, {:.1} B/triangle",
        mesh.num_triangles(),
        build * 1e3,
        bvh.wide_nodes(),
        bvh.leaves(),
        bvh.memory_bytes() as f64 / mesh.num_triangles() as f64
    );
    // The rays in the local frame, as `RayQuery` makes them (direction length in [1, 2)).
    let frame = *mesh.frame();
    let rays: Vec<Ray> = origins
        .iter()
        .zip(&dirs)
        .map(|(o, d)| {
            let d = DVec3::from_array(*d);
            let d = d * (1.0 / d.length());
            Ray {
                origin: frame.to_local(DVec3::from_array(*o)).as_f32(),
                dir: d.as_f32(),
            }
        })
        .collect();
    let mut hits = vec![Hit::NONE; n];
    let st = bvh.nearest_single_counted(&rays, RayBounds::Whole, &mut hits);
    let hit = hits.iter().filter(|h| h.is_hit()).count();
    println!(
        "per ray: {:.2} nodes, {:.2} leaves, {:.2} triangles; {:.1} % hit",
        st.nodes as f64 / n as f64,
        st.leaves as f64 / n as f64,
        st.triangles as f64 / n as f64,
        100.0 * hit as f64 / n as f64
    );
    for (i, r) in rays.iter().enumerate().step_by(n / 200 + 1) {
        let pr = PreparedRay::new(r);
        let mut want = Hit::NONE;
        for k in 0..mesh.num_triangles() {
            let [a, b, c] = mesh.corners(k);
            if let Some(t) = pr.intersect(a, b, c) {
                want.update(t, k as u32);
            }
        }
        assert_eq!(hits[i], want, "ray {i}");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut at = vec![0u32; n];
    pool.install(|| {
        let (t, _) = best_of(3, || {
            bvh.nearest_single(&rays, RayBounds::Whole, &mut hits, &mut at);
        });
        println!("traversal     {:7.1} ns/ray", t * 1e9 / n as f64);
        // The same rays ordered by the triangle they hit: the most coherent order there is.
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by_key(|&i| hits[i].triangle);
        let sorted: Vec<Ray> = idx.iter().map(|&i| rays[i]).collect();
        let mut h2 = vec![Hit::NONE; n];
        let (t, _) = best_of(3, || {
            bvh.nearest_single(&sorted, RayBounds::Whole, &mut h2, &mut at);
        });
        println!(
            "traversal, rays sorted by hit {:7.1} ns/ray",
            t * 1e9 / n as f64
        );
        let (t, _) = best_of(3, || {
            query
                .cast(&origins, &dirs, 0.0, f64::INFINITY)
                .expect("cast")
        });
        println!("RayQuery::cast {:7.1} ns/ray", t * 1e9 / n as f64);
        let away: Vec<[f64; 3]> = dirs.iter().map(|d| d.map(|x| -x)).collect();
        let (t, _) = best_of(3, || {
            query
                .cast(&origins, &away, 0.0, f64::INFINITY)
                .expect("cast")
        });
        println!("cast, misses  {:7.1} ns/ray", t * 1e9 / n as f64);
    });
}

/// The `front` view's rays of `mesh` at `size`²: render, packet traversal, `cast_rows`.
fn camera_grid(path: &str, mesh: Arc<Mesh>, size: u32) {
    let camera = depthray::views::ViewPreset::parse("front")
        .and_then(|p| p.cameras(&mesh, size, size, Projection::Perspective, 60.0))
        .expect("camera")
        .remove(0)
        .camera;
    let (origins, dirs) = camera.rays();
    let n = origins.len();
    let w = size as usize;
    let scene = Scene::new(mesh.clone(), Method::Bvh).expect("scene");
    let query = scene.ray_query();
    query
        .cast_rows(&origins[..w], &dirs[..w], w, 0.0, f64::INFINITY)
        .expect("cast");
    let bvh = Bvh::build(&mesh);
    let frame = *mesh.frame();
    // The local rays as `RayQuery` makes them (a camera's directions are in [1, 2) already).
    let rays: Vec<Ray> = origins
        .iter()
        .zip(&dirs)
        .map(|(o, d)| Ray {
            origin: frame.to_local(DVec3::from_array(*o)).as_f32(),
            dir: DVec3::from_array(*d).as_f32(),
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let opts = RenderOptions::default();
    // Best wall time of 20 calls (this thread's CPU time is counted in scheduler ticks, too
    // coarse for a call of milliseconds).
    let best_of = |f: &mut dyn FnMut()| {
        f();
        (0..20)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    pool.install(|| {
        let mut image = None;
        let t_render = best_of(&mut || image = Some(scene.render(&camera, &opts).expect("render")));
        let mut hits = vec![Hit::NONE; n];
        let (mut at, mut uv) = (vec![0u32; n], vec![[0.0f32; 2]; n]);
        let t_tiles = best_of(&mut || bvh.nearest_tiles_uv(&rays, w, &mut hits, &mut at, &mut uv));
        let mut cast = None;
        let t_cast = best_of(&mut || {
            cast = Some(
                query
                    .cast_rows(&origins, &dirs, w, 0.0, f64::INFINITY)
                    .expect("cast"),
            )
        });
        let (cast, image) = (cast.expect("cast"), image.expect("render"));
        assert!(cast
            .t
            .iter()
            .zip(&image.image.depth)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        let hit = hits.iter().filter(|h| h.is_hit()).count();
        println!(
            "{path}: front camera {size}², {:.1} % hit, one thread, ns/ray:",
            100.0 * hit as f64 / n as f64
        );
        for (what, t) in [
            ("render (bvh)", t_render),
            ("nearest_tiles_uv", t_tiles),
            ("cast_rows", t_cast),
        ] {
            println!("  {what:14} {:6.1} ({:.3} ms)", t * 1e9 / n as f64, t * 1e3);
        }
    });
}
