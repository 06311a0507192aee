//! Every exact method against `naive`, pixel by pixel, on every real mesh in `shared/meshes`
//! at 256x256: the `front` view and three `fibonacci:3` views, perspective and orthographic.
//!
//! `naive` costs rays x triangles tests (5.7e10 for one Dragon view), so on large meshes the
//! oracle traces a sample of rows (every k-th row, k chosen to keep one view near 3e8 tests)
//! and the comparison covers exactly those rows; every other method renders the whole image.

use std::sync::Arc;

use depthray::test_util::{agreement_views, shared_mesh_files, shared_meshes_dir};
use depthray::views::ViewPreset;
use depthray::{Camera, DepthKind, Method, Projection, RenderOptions, Scene};

const SIZE: u32 = 256;

fn compare(name: &str, mesh: &Arc<depthray::Mesh>, cam: &Camera, stride: u32, what: &str) {
    let naive = Scene::new(mesh.clone(), Method::Naive).unwrap();
    let opts = RenderOptions {
        depth: DepthKind::Z,
        stats: false,
        row_stride: stride,
    };
    let oracle = naive.render(cam, &opts).unwrap().image;
    let full = RenderOptions {
        row_stride: 1,
        ..opts
    };
    for m in Method::ALL
        .into_iter()
        .filter(|m| m.is_exact() && *m != Method::Naive)
    {
        let img = Scene::new(mesh.clone(), m)
            .unwrap()
            .render(cam, &full)
            .unwrap()
            .image;
        let w = SIZE as usize;
        let mut compared = 0;
        for v in (0..SIZE as usize).step_by(stride as usize) {
            for i in v * w..(v + 1) * w {
                compared += 1;
                assert!(
                    img.triangle_id[i] == oracle.triangle_id[i]
                        && img.depth[i].to_bits() == oracle.depth[i].to_bits(),
                    "{name} {what}: {} differs from naive at pixel ({}, {}): id {} vs {}, depth {} vs {}",
                    m.name(),
                    i % w,
                    v,
                    img.triangle_id[i],
                    oracle.triangle_id[i],
                    img.depth[i],
                    oracle.depth[i]
                );
            }
        }
        assert!(compared >= (SIZE * SIZE / stride) as usize);
    }
}

#[test]
fn every_exact_method_matches_naive_on_every_shared_mesh() {
    let files = shared_mesh_files();
    if shared_meshes_dir().is_none() {
        return;
    }
    assert!(
        files.len() >= 20,
        "expected the 20 shared meshes, found {}",
        files.len()
    );
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let mesh = Arc::new(depthray::io::load(&path).unwrap().mesh);
        for (view, stride) in agreement_views(&mesh, SIZE).unwrap() {
            let what = format!("{} {}", view.name, view.camera.projection.name());
            compare(&name, &mesh, &view.camera, stride, &what);
        }
    }
}

/// Pixels that miss while their four neighbours hit: holes inside the silhouette.
fn interior_holes(img: &depthray::DepthImage) -> usize {
    let (w, h) = (img.width as usize, img.height as usize);
    let hit = |u: usize, v: usize| img.triangle_id[v * w + u] >= 0;
    (1..h - 1)
        .flat_map(|v| (1..w - 1).map(move |u| (u, v)))
        .filter(|&(u, v)| {
            !hit(u, v) && hit(u - 1, v) && hit(u + 1, v) && hit(u, v - 1) && hit(u, v + 1)
        })
        .count()
}

#[test]
fn zbuffer_naive_leaves_holes_on_the_bunny_where_enhanced_has_none() {
    let Some(dir) = shared_meshes_dir() else {
        return;
    };
    let mesh = Arc::new(
        depthray::io::load(&dir.join("bun_zipper.ply"))
            .unwrap()
            .mesh,
    );
    let cam = ViewPreset::Front
        .cameras(&mesh, SIZE, SIZE, Projection::Perspective, 40.0)
        .unwrap()
        .remove(0)
        .camera;
    let opts = RenderOptions::default();
    let enhanced = Scene::new(mesh.clone(), Method::Enhanced)
        .unwrap()
        .render(&cam, &opts)
        .unwrap()
        .image;
    let zbuf = Scene::new(mesh.clone(), Method::ZbufferNaive)
        .unwrap()
        .render(&cam, &opts)
        .unwrap()
        .image;
    let missing = (0..enhanced.depth.len())
        .filter(|&i| enhanced.triangle_id[i] >= 0 && zbuf.triangle_id[i] < 0)
        .count();
    eprintln!(
        "bunny 256x256: enhanced hits {} pixels with {} interior holes; zbuffer-naive hits {} \
         ({} of enhanced's pixels missing, {} interior holes)",
        enhanced.hit_count(),
        interior_holes(&enhanced),
        zbuf.hit_count(),
        missing,
        interior_holes(&zbuf)
    );
    assert_eq!(interior_holes(&enhanced), 0);
    assert!(enhanced.hit_count() > 10_000);
    // At 256x256 the Bunny's triangles are smaller than a pixel: almost none covers a whole one.
    assert!(
        missing * 10 > enhanced.hit_count() * 9,
        "{missing} of {}",
        enhanced.hit_count()
    );
    // Where zbuffer-naive does give a depth, it is a real surface no nearer than the visible one.
    for i in 0..zbuf.depth.len() {
        if zbuf.triangle_id[i] >= 0 {
            assert!(zbuf.depth[i] >= enhanced.depth[i]);
        }
    }
}
