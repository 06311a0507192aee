//! Measures what each way of bounding the `enhanced` scan buys: the faithful scan, the
//! widest-box bound and column buckets, on one mesh (4 fibonacci views, both threads).
//!
//! `cargo run --release --example enhanced_strategies -- MESH [SIZE]`

use std::sync::Arc;
use std::time::Instant;

use depthray::methods::enhanced::Enhanced;
use depthray::methods::enhanced_fast::{EnhancedFast, Strategy};
use depthray::views::ViewPreset;
use depthray::{Projection, RenderOptions, Renderer};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: enhanced_strategies MESH [SIZE]");
    let size: u32 = args.get(2).map(|s| s.parse().expect("size")).unwrap_or(256);
    let mesh = Arc::new(depthray::io::load(path.as_ref()).expect("mesh").mesh);
    let cams = ViewPreset::Fibonacci(4)
        .cameras(&mesh, size, size, Projection::Perspective, 40.0)
        .unwrap();
    let renderers: Vec<(&str, Box<dyn Renderer>)> = vec![
        (
            "enhanced (paper: scan 0..end)",
            Box::new(Enhanced::new(mesh.clone())),
        ),
        (
            "width bound",
            Box::new(EnhancedFast::with_strategy(
                mesh.clone(),
                Strategy::WidthBound,
            )),
        ),
        (
            "column buckets",
            Box::new(EnhancedFast::with_strategy(mesh.clone(), Strategy::Columns)),
        ),
    ];
    let opts = RenderOptions {
        stats: true,
        ..Default::default()
    };
    println!(
        "{path}: {} triangles, {size}x{size}, 4 fibonacci views",
        mesh.num_triangles()
    );
    let reference: Vec<_> = cams
        .iter()
        .map(|v| renderers[0].1.render(&v.camera, &opts).image)
        .collect();
    for (name, r) in &renderers {
        r.render(&cams[0].camera, &opts); // warm-up
        let t = Instant::now();
        let mut stats = depthray::Stats::default();
        let mut same = true;
        for (v, want) in cams.iter().zip(&reference) {
            let out = r.render(&v.camera, &opts);
            same &= out.image == *want;
            stats += out.stats;
        }
        let s = t.elapsed().as_secs_f64() / cams.len() as f64;
        println!(
            "  {name:30} {:9.4} s/view  prepare {:.4} s  box tests/view {:>14}  ray tests/view {:>9}  same image: {same}",
            s,
            stats.prepare_s / 4.0,
            stats.bbox_tests / 4,
            stats.ray_triangle_tests / 4
        );
    }
}
