//! Times `raster` per view (20 `fibonacci` views at 256², one at 1024²) and checks it against
//! `naive` on sampled rows while it times.
//!
//! `cargo run --release --example raster_stats -- MESH [--views N] [--big SIZE] [--no-check]`
//! (without MESH: the shared Bunny, or an icosphere when the shared meshes are absent).
//! Each time is the best of 3 renders after a warm-up render, on all cores (rayon's pool).

use std::sync::Arc;
use std::time::Instant;

use depthray::test_util::{icosphere, shared_meshes_dir};
use depthray::views::ViewPreset;
use depthray::{Camera, Mesh, Method, Projection, RenderOptions, Scene};

/// Naive ray–triangle tests per checked view: rows are sampled to stay near this.
const NAIVE_BUDGET: f64 = 2e8;

fn best_of_3(scene: &Scene, cam: &Camera) -> (f64, depthray::Stats) {
    let opts = RenderOptions {
        stats: true,
        ..Default::default()
    };
    scene.render(cam, &opts).unwrap(); // warm-up
    let mut best = (f64::INFINITY, depthray::Stats::default());
    for _ in 0..3 {
        let t = Instant::now();
        let r = scene.render(cam, &opts).unwrap();
        let s = t.elapsed().as_secs_f64();
        if s < best.0 {
            best = (s, r.stats);
        }
    }
    best
}

/// Pixels (on naive's sampled rows) where raster's triangle differs, and pixels compared.
fn check(mesh: &Arc<Mesh>, raster: &Scene, cam: &Camera) -> (usize, usize, u32) {
    let pixels = cam.num_pixels() as f64;
    let stride = ((mesh.num_triangles() as f64 * pixels / NAIVE_BUDGET).ceil() as u32)
        .clamp(1, cam.height.max(1));
    let opts = RenderOptions {
        row_stride: stride,
        ..Default::default()
    };
    let naive = Scene::new(mesh.clone(), Method::Naive).unwrap();
    let a = naive.render(cam, &opts).unwrap().image;
    let b = raster.render(cam, &opts).unwrap().image;
    let w = cam.width as usize;
    let (mut diff, mut compared) = (0, 0);
    for v in (0..cam.height as usize).step_by(stride as usize) {
        for i in v * w..(v + 1) * w {
            compared += 1;
            if a.triangle_id[i] != b.triangle_id[i] {
                diff += 1;
            } else {
                assert_eq!(a.depth[i].to_bits(), b.depth[i].to_bits(), "depth at {i}");
            }
        }
    }
    (diff, compared, stride)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut views = 20usize;
    let mut big = 1024u32;
    let mut path = None;
    let mut verify = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--views" => views = it.next().and_then(|s| s.parse().ok()).expect("--views N"),
            "--big" => big = it.next().and_then(|s| s.parse().ok()).expect("--big SIZE"),
            "--no-check" => verify = false,
            p => path = Some(std::path::PathBuf::from(p)),
        }
    }
    let path = path.or_else(|| shared_meshes_dir().map(|d| d.join("bun_zipper.ply")));
    let (name, mesh) = match path {
        Some(p) if p.exists() => {
            let t = Instant::now();
            let m = depthray::io::load(&p).expect("load mesh").mesh;
            eprintln!(
                "loaded {} in {:.2} s",
                p.display(),
                t.elapsed().as_secs_f64()
            );
            (p.file_name().unwrap().to_string_lossy().to_string(), m)
        }
        _ => ("icosphere(5)".to_string(), icosphere(5, 1.0)),
    };
    let mesh = Arc::new(mesh);
    println!(
        "{name}: {} triangles, {} threads, SIMD {}",
        mesh.num_triangles(),
        rayon::current_num_threads(),
        depthray::simd::level().name()
    );
    let raster = Scene::new(mesh.clone(), Method::Raster).unwrap();

    let cams = ViewPreset::Fibonacci(views)
        .cameras(&mesh, 256, 256, Projection::Perspective, 40.0)
        .unwrap();
    let mut sum = 0.0;
    let mut worst: f64 = 0.0;
    for (k, view) in cams.iter().enumerate() {
        let (s, st) = best_of_3(&raster, &view.camera);
        sum += s;
        worst = worst.max(s);
        println!(
            "256² {:9} {:7.2} ms (prepare {:6.2} ms, trace {:6.2} ms) covered {:6}",
            view.name,
            s * 1e3,
            st.prepare_s * 1e3,
            st.trace_s * 1e3,
            st.fragments
        );
        if k == 0 && verify {
            let (diff, compared, stride) = check(&mesh, &raster, &view.camera);
            println!(
                "     vs naive (every {stride}. row): {diff} of {compared} pixels differ (ties)"
            );
        }
    }
    println!(
        "256² mean {:.2} ms per view, worst {:.2} ms ({} views)",
        sum / cams.len() as f64 * 1e3,
        worst * 1e3,
        cams.len()
    );

    let cam = ViewPreset::Front
        .cameras(&mesh, big, big, Projection::Perspective, 40.0)
        .unwrap()
        .remove(0)
        .camera;
    let (s, st) = best_of_3(&raster, &cam);
    println!(
        "{big}² front {:7.2} ms (prepare {:6.2} ms, trace {:6.2} ms) covered {}",
        s * 1e3,
        st.prepare_s * 1e3,
        st.trace_s * 1e3,
        st.fragments
    );
    if verify {
        let (diff, compared, stride) = check(&mesh, &raster, &cam);
        println!("     vs naive (every {stride}. row): {diff} of {compared} pixels differ (ties)");
    }
}
