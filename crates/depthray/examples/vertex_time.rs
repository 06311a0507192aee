//! Times raster's vertex pass (`transform_vertices`) alone, one thread, on a mesh's positions
//! through the `front` view: `cargo run --release --example vertex_time -- MESH [--reps R]`.

use std::time::Instant;

use depthray::methods::raster::frame::Frame;
use depthray::methods::raster::vertex::{transform_vertices, Vertices};
use depthray::views::ViewPreset;
use depthray::Projection;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mesh = depthray::io::load(std::path::Path::new(&args[1]))
        .unwrap()
        .mesh;
    let reps: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(50);
    let cam = ViewPreset::Front
        .cameras(&mesh, 256, 256, Projection::Perspective, 40.0)
        .unwrap()
        .remove(0)
        .camera;
    let frame = Frame::new(&cam, 1e-6);
    let pose = cam.pose;
    let pos = mesh.positions();
    let mut v = Vertices::default();
    transform_vertices(&frame, &pose, pos, &mut v);
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        transform_vertices(&frame, &pose, pos, &mut v);
        best = best.min(t.elapsed().as_secs_f64());
    }
    let h =
        v.xy.iter()
            .fold(0u64, |a, &x| a.wrapping_mul(31).wrapping_add(x))
            ^ v.key
                .iter()
                .fold(0u64, |a, &x| a.wrapping_mul(31).wrapping_add(x.to_bits()));
    println!(
        "{} vertices: {:.3} ms best, {:.2} ns/vertex, hash {h:x}",
        pos.len(),
        best * 1e3,
        best * 1e9 / pos.len() as f64
    );
}
