//! What a whole job costs: the scene made (its build counted) and N `fibonacci` views
//! rendered, for `raster` in a scene planned for one view (no cluster order), `raster` in a
//! scene planned for many (the cluster order made with the scene, used by views with at least
//! as many pixel centres as triangles) and `bvh`; the three alternate, and each reports its
//! best round (least build + views), as `depthray bench` does. This is how
//! `raster::CLUSTER_MIN_VIEWS` was chosen.
//!
//! `cargo run --release --example job_time -- MESH [SIZE=1024] [VIEWS=4] [ROUNDS=10]
//! [perspective|orthographic]`

use std::sync::Arc;
use std::time::{Duration, Instant};

use depthray::methods::auto::Plan;
use depthray::views::ViewPreset;
use depthray::{Method, Projection, RenderOptions, Scene};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: job_time MESH [SIZE] [VIEWS] [ROUNDS] [perspective|orthographic]");
        std::process::exit(2);
    };
    let num = |i: usize, default: usize| {
        args.get(i)
            .map(|s| s.parse().expect("a number"))
            .unwrap_or(default)
    };
    let (size, views, rounds) = (num(1, 1024) as u32, num(2, 4), num(3, 10));
    let projection = match args.get(4).map(String::as_str) {
        Some("orthographic") => Projection::Orthographic,
        _ => Projection::Perspective,
    };
    let mesh = match depthray::io::load(std::path::Path::new(path)) {
        Ok(l) => Arc::new(l.mesh),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let cams = ViewPreset::Fibonacci(views)
        .cameras(&mesh, size, size, projection, 40.0)
        .expect("cameras");
    let opts = RenderOptions::default();
    let runs = [
        ("raster", Method::Raster, 1),
        ("raster, order", Method::Raster, usize::MAX),
        ("bvh", Method::Bvh, 1),
    ];
    // Best (build, views) by their sum.
    let mut best = [(f64::INFINITY, f64::INFINITY); 3];
    for _ in 0..rounds {
        for (k, &(_, method, planned)) in runs.iter().enumerate() {
            // Let the previous run's threads go idle.
            std::thread::sleep(Duration::from_millis(50));
            let plan = Plan {
                views: planned,
                width: size,
                height: size,
            };
            let t = Instant::now();
            let scene = Scene::with_plan(mesh.clone(), method, &plan).expect("scene");
            let build = t.elapsed().as_secs_f64();
            let t = Instant::now();
            for v in &cams {
                std::hint::black_box(scene.render(&v.camera, &opts).expect("render"));
            }
            let render = t.elapsed().as_secs_f64();
            if build + render < best[k].0 + best[k].1 {
                best[k] = (build, render);
            }
        }
    }
    println!(
        "{} triangles, {views} views of {size}², {projection:?}, {} threads, best of {rounds}",
        mesh.num_triangles(),
        rayon::current_num_threads()
    );
    for (k, &(name, _, _)) in runs.iter().enumerate() {
        let (b, r) = best[k];
        println!(
            "{name:14} build {:7.1} ms, {:6.2} ms a view, total {:7.1} ms",
            b * 1e3,
            r * 1e3 / views as f64,
            (b + r) * 1e3
        );
    }
}
