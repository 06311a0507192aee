//! Fuzz target: load -> render with every method. No panic, no NaN, a depth for exactly the
//! pixels with a triangle id, and every bitwise-exact method equal to `naive`.
#![no_main]
use std::sync::Arc;

use depthray::views::ViewPreset;
use depthray::{Method, Projection, RenderOptions, Scene};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else { return };
    let name = ["f.off", "f.ply", "f.obj", "f.stl"][pick as usize % 4];
    let Ok(loaded) = depthray::io::load_bytes(std::path::Path::new(name), rest) else { return };
    let mesh = Arc::new(loaded.mesh);
    if mesh.num_triangles() > 2_000 {
        return;
    }
    let projection = if pick & 4 == 0 { Projection::Perspective } else { Projection::Orthographic };
    let Ok(views) = ViewPreset::Fibonacci(2).cameras(&mesh, 12, 10, projection, 50.0) else { return };
    for v in views {
        let opts = RenderOptions::default();
        let oracle = Scene::new(mesh.clone(), Method::Naive).unwrap().render(&v.camera, &opts).unwrap().image;
        for m in Method::ALL {
            let img = Scene::new(mesh.clone(), m).unwrap().render(&v.camera, &opts).unwrap().image;
            for (d, id) in img.depth.iter().zip(&img.triangle_id) {
                assert!(!d.is_nan() && (d.is_finite() == (*id >= 0)));
            }
            if m.is_exact() {
                assert_eq!(img, oracle, "{} differs from naive", m.name());
            }
        }
    }
});
