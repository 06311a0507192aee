//! `raster` against `naive`, pixel by pixel: analytic scenes, a camera inside a closed sphere,
//! triangles straddling the camera plane, and every mesh in `shared/meshes` at 256x256.
//!
//! `raster` is classified [`Exactness::Coverage`]: every pixel where the two differ must be an
//! explained tie — the pixel centre lies within `test_util::EDGE_TOL_PX` of an edge of the
//! triangle one of the two chose (the watertight 3D test in f32 and the 2D fixed-point test may
//! round such a centre to different sides), or both hit surfaces whose depths differ by less
//! than `test_util::DEPTH_TIE_REL` (the rule of `test_util::coverage_tally`, shared with
//! `hard_geometry.rs`). Unexplained differences must be zero; where both choose the same
//! triangle the depth must be identical bit for bit (`depth_rel_tol: 0`).

use std::sync::Arc;

use depthray::methods::auto::Plan;
use depthray::methods::raster::CLUSTER_MIN_VIEWS;
use depthray::methods::Exactness;
use depthray::test_util::{
    agreement_views, cameras_inside, coverage_tally, cuboid, icosphere, look, perturbed_icosphere,
    shared_mesh_files, shared_meshes_dir, square, stairs, CoverageTally, EDGE_TOL_PX,
};
use depthray::views::ViewPreset;
use depthray::{
    Camera, DepthImage, DepthKind, Mesh, Method, Pose, Projection, RenderOptions, Scene,
};

/// Compares `raster` with `naive` on the rows `v % stride == 0`, depth kind `depth`.
fn compare(
    mesh: &Arc<Mesh>,
    cam: &Camera,
    stride: u32,
    depth: DepthKind,
    what: &str,
) -> CoverageTally {
    let opts = RenderOptions {
        depth,
        stats: false,
        row_stride: stride,
    };
    let naive = Scene::new(mesh.clone(), Method::Naive)
        .unwrap()
        .render(cam, &opts)
        .unwrap()
        .image;
    let full = RenderOptions {
        row_stride: 1,
        ..opts.clone()
    };
    // Planned for many views of this size, as a dataset's views would be: the cluster order
    // wherever the view has as many pixel centres as the mesh has triangles.
    let many = Plan {
        views: CLUSTER_MIN_VIEWS,
        width: cam.width,
        height: cam.height,
    };
    let raster = Scene::with_plan(mesh.clone(), Method::Raster, &many)
        .unwrap()
        .render(cam, &full)
        .unwrap()
        .image;
    // Row sampling gives the same pixels on the sampled rows (a scene for one view: no
    // cluster order).
    let sampled = Scene::new(mesh.clone(), Method::Raster)
        .unwrap()
        .render(cam, &opts)
        .unwrap()
        .image;
    tally(mesh, cam, stride, &naive, &raster, &sampled, what)
}

fn tally(
    mesh: &Mesh,
    cam: &Camera,
    stride: u32,
    naive: &DepthImage,
    raster: &DepthImage,
    sampled: &DepthImage,
    what: &str,
) -> CoverageTally {
    let w = cam.width as usize;
    for v in 0..cam.height as usize {
        for u in 0..w {
            let i = v * w + u;
            if v % stride as usize != 0 {
                assert_eq!(
                    sampled.triangle_id[i], -1,
                    "{what}: unsampled row {v} drawn"
                );
                continue;
            }
            assert!(
                sampled.triangle_id[i] == raster.triangle_id[i]
                    && sampled.depth[i].to_bits() == raster.depth[i].to_bits(),
                "{what}: row sampling changed pixel ({u}, {v})"
            );
        }
    }
    coverage_tally(mesh, cam, stride, naive, raster, 0.0, EDGE_TOL_PX, what)
}

#[test]
fn raster_is_classified_coverage_exact() {
    assert_eq!(
        Method::Raster.exactness(),
        Exactness::Coverage { depth_rel_tol: 0.0 }
    );
    assert!(!Method::Raster.is_exact());
    assert!(Method::Naive.is_exact() && Method::Enhanced.is_exact());
    assert_eq!(Method::ZbufferNaive.exactness(), Exactness::Holes);
    assert_eq!(Method::parse("raster").unwrap(), Method::Raster);
}

#[test]
fn analytic_scenes_agree_with_naive_up_to_ties() {
    let scenes = [
        ("icosphere", icosphere(3, 1.0)),
        ("stairs", stairs(5)),
        ("box", cuboid([-1.0, -0.2, -3.0], [2.0, 0.2, 1.0])),
        ("perturbed", perturbed_icosphere(2, 2.0, 0.1)),
        ("square", square(1.0, 0.0)),
    ];
    let mut total = CoverageTally::default();
    for (name, mesh) in scenes {
        let mesh = Arc::new(mesh);
        for projection in [Projection::Perspective, Projection::Orthographic] {
            for view in ViewPreset::parse("fibonacci:5")
                .unwrap()
                .cameras(&mesh, 48, 40, projection, 40.0)
                .unwrap()
            {
                for depth in [DepthKind::Z, DepthKind::Distance] {
                    let what = format!("{name} {} {}", view.name, projection.name());
                    let t = compare(&mesh, &view.camera, 1, depth, &what);
                    assert_eq!(t.unexplained, 0, "{what}: {t:?}");
                    total += t;
                }
            }
        }
    }
    eprintln!("analytic scenes: {total:?}");
    assert!(total.hits > 10_000);
}

#[test]
fn camera_inside_closed_sphere_covers_every_pixel() {
    let mesh = Arc::new(icosphere(3, 1.0));
    let perturbed = Arc::new(perturbed_icosphere(3, 1.0, 0.05));
    let mut total = CoverageTally::default();
    for mesh in [mesh, perturbed] {
        // Wide field of view: many triangles straddle the camera plane and get clipped.
        for cam in cameras_inside(48, 40, 120.0) {
            let img = Scene::new(mesh.clone(), Method::Raster)
                .unwrap()
                .render(&cam, &RenderOptions::default())
                .unwrap()
                .image;
            assert_eq!(img.hit_count(), 48 * 40, "pixels escaped the closed sphere");
            let (lo, hi) = img.depth_range().unwrap();
            assert!(lo > 0.0 && hi < 1.2, "depth range {lo}..{hi}");
            let t = compare(&mesh, &cam, 1, DepthKind::Distance, "inside");
            assert_eq!(t.unexplained, 0, "{t:?}");
            total += t;
        }
    }
    eprintln!("inside the sphere: {total:?}");
}

#[test]
fn triangles_through_the_camera_plane_give_no_garbage() {
    // Big triangles passing beside and behind the camera, a ground plane from under the camera
    // to the horizon, and a triangle with a vertex exactly at the camera centre.
    let mesh = Arc::new(
        Mesh::new(
            vec![
                [-50.0, 1.0, -50.0],
                [50.0, 1.0, -50.0],
                [0.0, 1.0, 80.0],
                [-0.5, -0.5, -3.0],
                [0.7, -0.2, 4.0],
                [0.1, 0.6, 5.0],
                [0.0, 0.0, 0.0],
                [1.0, -1.0, 3.0],
                [-1.0, -1.0, 3.0],
                [-3.0, -2.0, 1e-7],
                [3.0, -2.0, -1e-7],
                [0.0, 2.0, 6.0],
            ],
            vec![[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]],
        )
        .unwrap(),
    );
    let identity = Pose::IDENTITY;
    let mut total = CoverageTally::default();
    for fov in [40.0, 90.0, 150.0] {
        let cam = Camera::perspective_fov(64, 48, fov, identity).unwrap();
        let t = compare(&mesh, &cam, 1, DepthKind::Z, &format!("plane fov {fov}"));
        assert_eq!(t.unexplained, 0, "{t:?}");
        assert!(t.hits > 0);
        total += t;
    }
    let ortho = Camera::orthographic(64, 48, -2.0, 2.0, -1.5, 1.5, identity).unwrap();
    let t = compare(&mesh, &ortho, 1, DepthKind::Z, "plane ortho");
    assert_eq!(t.unexplained, 0, "{t:?}");
    total += t;
    eprintln!("camera-plane triangles: {total:?}");
    // Nothing is ever drawn behind the camera or at a non-positive depth.
    let img = Scene::new(mesh.clone(), Method::Raster)
        .unwrap()
        .render(
            &Camera::perspective_fov(64, 48, 150.0, identity).unwrap(),
            &RenderOptions::default(),
        )
        .unwrap()
        .image;
    assert!(img.depth.iter().all(|&d| d > 0.0 && !d.is_nan()));
    let _ = look([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]);
}

const SIZE: u32 = 256;

#[test]
fn every_shared_mesh_agrees_with_naive_up_to_ties() {
    let files = shared_mesh_files();
    if shared_meshes_dir().is_none() {
        return;
    }
    assert!(files.len() >= 20, "expected the 20 shared meshes");
    let mut total = CoverageTally::default();
    // RASTER_MESH=substring restricts the run (with RASTER_TIES=1 to list every tie).
    let only = std::env::var("RASTER_MESH").unwrap_or_default();
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.contains(&only) {
            continue;
        }
        let mesh = Arc::new(depthray::io::load(&path).unwrap().mesh);
        let views = agreement_views(&mesh, SIZE).unwrap();
        let mut per_mesh = CoverageTally::default();
        for (view, stride) in views {
            let what = format!("{name} {} {}", view.name, view.camera.projection.name());
            let t = compare(&mesh, &view.camera, stride, DepthKind::Z, &what);
            per_mesh += t;
        }
        eprintln!(
            "{name:55} compared {:7} hits {:7} edge ties {:3} (max {:.1e} px) depth ties {:3} \
             unexplained {}",
            per_mesh.compared,
            per_mesh.hits,
            per_mesh.edge_ties,
            per_mesh.max_edge_px,
            per_mesh.depth_ties,
            per_mesh.unexplained
        );
        total += per_mesh;
    }
    eprintln!("all shared meshes: {total:?}");
    assert_eq!(total.unexplained, 0, "{total:?}");
}
