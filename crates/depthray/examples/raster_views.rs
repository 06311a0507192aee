//! Renders `fibonacci:N` views of a mesh with one method, again and again, for a profiler:
//! `cargo run --release --example raster_views -- MESH SIZE [VIEWS] [REPS] [METHOD]` prints
//! the best time per view (all of rayon's threads; `RAYON_NUM_THREADS=1` for one).

use std::sync::Arc;
use std::time::Instant;

use depthray::methods::auto::Plan;
use depthray::{Method, RenderOptions, Scene};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mesh = Arc::new(
        depthray::io::load(std::path::Path::new(&a[1]))
            .unwrap()
            .mesh,
    );
    let size: u32 = a[2].parse().unwrap();
    let views: usize = a.get(3).map_or(20, |s| s.parse().unwrap());
    let reps: usize = a.get(4).map_or(5, |s| s.parse().unwrap());
    let method = Method::parse(a.get(5).map_or("raster", |s| s.as_str())).unwrap();
    let plan = Plan {
        views,
        width: size,
        height: size,
    };
    let scene = Scene::with_plan(mesh.clone(), method, &plan).unwrap();
    let cams = depthray::test_util::fibonacci_cameras(&mesh, views, size);
    let opts = RenderOptions::default();
    let mut best = f64::INFINITY;
    let mut hits = 0;
    for _ in 0..reps {
        let t = Instant::now();
        // On a pool worker, as every front end renders (`with_threads`).
        let outs = depthray::with_threads(0, || scene.render_many(&cams, &opts)).unwrap();
        for out in outs.unwrap() {
            hits += out.image.hit_count();
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{} {}x{size}², {}: {:.3} ms a view (best of {reps}), {} hits",
        method.name(),
        views,
        size,
        best * 1e3 / views as f64,
        hits / reps
    );
}
