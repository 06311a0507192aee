//! Build and render statistics of the `bvh` method on one mesh, validated against `naive`.
//!
//! `cargo run --release --example bvh_stats -- MESH [--views N] [--size S] [--big S] [--no-check]`
//!
//! Prints the build time (best of 5), SAH cost, node/leaf counts, depth; the per-view render
//! time for `fibonacci:N` views at S² and for one view at BIG² (perspective fitted cameras,
//! all threads, one warm-up pass, best of 3); Mrays/s; nodes and triangles per ray; and whether
//! the images equal `naive`'s on a sample of rows. Timings are printed, never asserted.

use std::sync::Arc;
use std::time::Instant;

use depthray::methods::bvh::{Bvh, LANES, WIDTH};
use depthray::views::ViewPreset;
use depthray::{Camera, Method, Projection, RenderOptions, Scene};

fn arg(args: &[String], name: &str, default: u32) -> u32 {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("an integer"))
        .unwrap_or(default)
}

/// CPU seconds used by this process so far (user + system, from `/proc/self/stat`; 0 where
/// that is unavailable): with other jobs on the machine, wall time alone says little.
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Best-of-3 seconds per view over `cams` (after one warm-up pass).
fn time_views(scene: &Scene, cams: &[Camera]) -> f64 {
    let opts = RenderOptions::default();
    for c in cams {
        scene.render(c, &opts).unwrap();
    }
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for c in cams {
            std::hint::black_box(scene.render(c, &opts).unwrap());
        }
        best = best.min(t.elapsed().as_secs_f64() / cams.len() as f64);
    }
    best
}

/// Pixels differing from `naive` on every `stride`-th row, over all `cams`.
fn check(scene: &Scene, naive: &Scene, cams: &[Camera], stride: u32) -> (usize, usize) {
    let (mut bad, mut compared) = (0, 0);
    for c in cams {
        let sampled = RenderOptions {
            row_stride: stride,
            ..Default::default()
        };
        let a = scene.render(c, &RenderOptions::default()).unwrap().image;
        let b = naive.render(c, &sampled).unwrap().image;
        let w = c.width as usize;
        for v in (0..c.height as usize).step_by(stride as usize) {
            for i in v * w..(v + 1) * w {
                compared += 1;
                if a.triangle_id[i] != b.triangle_id[i]
                    || a.depth[i].to_bits() != b.depth[i].to_bits()
                {
                    bad += 1;
                }
            }
        }
    }
    (bad, compared)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .expect("usage: bvh_stats MESH [--views N] [--size S] [--big S]");
    let views = arg(&args, "--views", 20);
    let size = arg(&args, "--size", 256);
    let big = arg(&args, "--big", 1024);
    let mesh = Arc::new(depthray::io::load(std::path::Path::new(path)).unwrap().mesh);
    println!(
        "mesh {path}: {} triangles; rayon threads {}; SIMD {}; {WIDTH}-wide nodes, {LANES}-ray packets",
        mesh.num_triangles(),
        rayon::current_num_threads(),
        depthray::simd::level().name()
    );

    let mut build_s = f64::INFINITY;
    let mut bvh = None;
    let cpu0 = cpu_s();
    for _ in 0..5 {
        let t = Instant::now();
        let b = Bvh::build(&mesh);
        build_s = build_s.min(t.elapsed().as_secs_f64());
        bvh = Some(b);
    }
    let build_cpu = (cpu_s() - cpu0) / 5.0;
    let bvh = bvh.unwrap();
    let s = bvh.build_stats();
    println!(
        "build: {:.4} s (best of 5; {build_cpu:.3} CPU s per build, mean); SAH cost {:.2} (all-in-one-leaf {}); binary nodes {}, leaves {}, \
         max depth {}; wide nodes {}, wide depth {}; {:.2} triangles per leaf",
        build_s,
        s.sah_cost,
        mesh.num_triangles(),
        s.nodes,
        s.leaves,
        s.max_depth,
        bvh.wide_nodes(),
        bvh.wide_depth(),
        mesh.num_triangles() as f64 / s.leaves.max(1) as f64
    );
    drop(bvh);

    let scene = Scene::new(mesh.clone(), Method::Bvh).unwrap();
    let naive = Scene::new(mesh.clone(), Method::Naive).unwrap();
    let fib: Vec<Camera> = ViewPreset::Fibonacci(views as usize)
        .cameras(&mesh, size, size, Projection::Perspective, 40.0)
        .unwrap()
        .into_iter()
        .map(|v| v.camera)
        .collect();
    let one: Vec<Camera> = vec![
        ViewPreset::Fibonacci(views as usize)
            .cameras(&mesh, big, big, Projection::Perspective, 40.0)
            .unwrap()
            .remove(0)
            .camera,
    ];
    for (what, cams) in [
        (format!("{views} fibonacci views at {size}x{size}"), &fib),
        (format!("1 view at {big}x{big}"), &one),
    ] {
        let per_view = time_views(&scene, cams);
        let px = cams[0].num_pixels() as f64;
        let mut st = depthray::Stats::default();
        for c in cams.iter() {
            let opts = RenderOptions {
                stats: true,
                ..Default::default()
            };
            st += scene.render(c, &opts).unwrap().stats;
        }
        // Naive's cost grows with triangles x rays: sample rows to keep it near 2e9 tests.
        let tests = mesh.num_triangles() as f64 * px * cams.len() as f64;
        let stride = ((tests / 2e9).ceil() as u32).clamp(1, cams[0].height);
        let (bad, compared) = if args.iter().any(|a| a == "--no-check") {
            (0, 0)
        } else {
            check(&scene, &naive, cams, stride)
        };
        println!(
            "{what}: {:.3} ms per view, {:.1} Mrays/s; per ray {:.1} nodes, {:.2} triangles; \
             hits {:.1} %; equals naive on {compared} sampled pixels (every {stride}th row): {}",
            per_view * 1e3,
            px / per_view / 1e6,
            st.nodes_visited as f64 / st.rays as f64,
            st.ray_triangle_tests as f64 / st.rays as f64,
            100.0 * st.hit_pixels as f64 / st.rays as f64,
            if bad == 0 {
                "yes".to_string()
            } else {
                format!("NO ({bad} differ)")
            }
        );
    }
}
