//! Replays the fuzz inputs kept in the repository — the seeds of `fuzz/seeds/TARGET/` and every
//! crash or hang the fuzzers found, kept in `crates/depthray/tests/fuzz_regressions/TARGET/` —
//! through the same checks as the fuzz targets (`fuzz/fuzz_targets/`), on the stable toolchain.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use depthray::views::ViewPreset;
use depthray::{Method, Projection, RenderOptions, Scene};

const FORMATS: [&str; 4] = ["off", "ply", "obj", "stl"];

fn inputs(target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in [
        root.join("../../fuzz/seeds").join(target),
        root.join("tests/fuzz_regressions").join(target),
    ] {
        if let Ok(rd) = std::fs::read_dir(&dir) {
            files.extend(
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.is_file()),
            );
        }
    }
    files.sort();
    files
}

fn load(name: &str, data: &[u8]) -> Option<depthray::io::Loaded> {
    depthray::io::load_bytes(Path::new(name), data).ok()
}

#[test]
fn loader_inputs_never_panic() {
    let mut n = 0;
    for f in FORMATS {
        for path in inputs(&format!("load_{f}")) {
            let data = std::fs::read(&path).unwrap();
            if let Some(l) = load(&format!("fuzz.{f}"), &data) {
                assert!(depthray::Mesh::new(
                    l.mesh.positions().to_vec(),
                    l.mesh.triangles().to_vec()
                )
                .is_ok());
            }
            n += 1;
        }
    }
    for path in inputs("load_gz") {
        let data = std::fs::read(&path).unwrap();
        if let Some((&pick, rest)) = data.split_first() {
            let _ = load(&format!("f.{}.gz", FORMATS[pick as usize % 4]), rest);
        }
        n += 1;
    }
    assert!(n >= 11, "expected the committed seeds, found {n} inputs");
}

#[test]
fn load_render_inputs_agree_with_naive() {
    let files = inputs("load_render");
    assert!(!files.is_empty());
    for path in files {
        let data = std::fs::read(&path).unwrap();
        let Some((&pick, rest)) = data.split_first() else {
            continue;
        };
        let Some(loaded) = load(&format!("f.{}", FORMATS[pick as usize % 4]), rest) else {
            continue;
        };
        let mesh = Arc::new(loaded.mesh);
        if mesh.num_triangles() > 2_000 {
            continue;
        }
        let projection = if pick & 4 == 0 {
            Projection::Perspective
        } else {
            Projection::Orthographic
        };
        let Ok(views) = ViewPreset::Fibonacci(2).cameras(&mesh, 12, 10, projection, 50.0) else {
            continue;
        };
        for v in views {
            let opts = RenderOptions::default();
            let oracle = Scene::new(mesh.clone(), Method::Naive)
                .unwrap()
                .render(&v.camera, &opts)
                .unwrap()
                .image;
            for m in Method::ALL {
                let img = Scene::new(mesh.clone(), m)
                    .unwrap()
                    .render(&v.camera, &opts)
                    .unwrap()
                    .image;
                for (d, id) in img.depth.iter().zip(&img.triangle_id) {
                    assert!(
                        !d.is_nan() && (d.is_finite() == (*id >= 0)),
                        "{}: {}",
                        path.display(),
                        m.name()
                    );
                }
                if m.is_exact() {
                    assert_eq!(
                        img,
                        oracle,
                        "{}: {} differs from naive",
                        path.display(),
                        m.name()
                    );
                }
            }
        }
    }
}
