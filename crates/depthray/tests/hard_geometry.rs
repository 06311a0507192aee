//! Hard geometry: extreme coordinates, degenerate and coincident triangles, cameras inside the
//! mesh or on a triangle's plane, triangles behind the camera and straddling it, views from
//! exactly above and below. Every method must return finite depths or misses — never NaN — and
//! every bitwise-exact method must match `naive`; every method of `Exactness::Coverage`
//! (`raster`, and `auto` when it picks it) must match `naive` up to explained ties, by the
//! rule of `test_util::coverage_tally` that `raster_agree.rs` applies to the shared meshes:
//! the same triangle gives the same depth (bit for bit), and a pixel where the triangles
//! differ has its centre within `EDGE_TOL_PX` of an edge of one of them, or both hit surfaces
//! at the same depth within `DEPTH_TIE_REL`.
//!
//! Two exceptions, both where f32 runs out (`extreme_coordinates`), because `naive` decides
//! with the watertight test in f32 while `raster` projects the same f32 positions in f64 and
//! covers in fixed point (the raster module docs, "Exactness"):
//! - where f32 does not resolve the sphere (the cases marked unresolved: its ray-test
//!   products underflow or overflow f32, or the sphere is smaller than f32's spacing at its
//!   coordinates), `naive` sees nothing or noise and `raster` the sphere: no agreement is
//!   asserted, only finite depths;
//! - at large coordinates the tie width is f32's spacing there, not `EDGE_TOL_PX`: a pixel is
//!   an edge tie within `test_util::f32_tie_px` (8 f32 epsilons of the largest coordinate,
//!   vertex or eye, in pixels at the nearest surface's depth).

use std::sync::Arc;

use depthray::geom::DVec3;
use depthray::methods::Exactness;
use depthray::test_util::{
    coverage_tally, f32_tie_px, icosphere, perturbed_icosphere, square, unit_cube, EDGE_TOL_PX,
};
use depthray::views::ViewPreset;
use depthray::{Camera, DepthKind, Mesh, Method, Pose, Projection, RenderOptions, Scene};

/// How a method of `Exactness::Coverage` must agree with `naive` (see the module docs).
#[derive(Clone, Copy, Debug)]
enum Agreement {
    /// Up to ties: edge ties within this many pixels, or depth ties.
    Ties(f64),
    /// Not asserted: f32 does not resolve the geometry.
    Unresolved,
}

fn check(mesh: &Mesh, cam: &Camera, what: &str) -> depthray::DepthImage {
    check_with(mesh, cam, what, Agreement::Ties(EDGE_TOL_PX))
}

fn check_with(mesh: &Mesh, cam: &Camera, what: &str, agree: Agreement) -> depthray::DepthImage {
    let mesh = Arc::new(mesh.clone());
    let mut oracle = None;
    for depth in [DepthKind::Z, DepthKind::Distance] {
        let opts = RenderOptions {
            depth,
            stats: true,
            row_stride: 1,
        };
        let naive = Scene::new(mesh.clone(), Method::Naive)
            .unwrap()
            .render(cam, &opts)
            .unwrap()
            .image;
        for m in Method::ALL {
            let img = Scene::new(mesh.clone(), m)
                .unwrap()
                .render(cam, &opts)
                .unwrap()
                .image;
            assert!(
                img.depth.iter().all(|d| !d.is_nan() && *d > 0.0),
                "{what}: {} gave NaN or <= 0",
                m.name()
            );
            for i in 0..img.depth.len() {
                assert_eq!(
                    img.depth[i].is_finite(),
                    img.triangle_id[i] >= 0,
                    "{what}: {} pixel {i}",
                    m.name()
                );
            }
            if m.is_exact() {
                assert_eq!(
                    img,
                    naive,
                    "{what}: {} differs from naive ({depth:?})",
                    m.name()
                );
            }
            if let (Exactness::Coverage { depth_rel_tol }, Agreement::Ties(tol)) =
                (m.exactness(), agree)
            {
                let label = format!("{what}: {} ({depth:?})", m.name());
                let t = coverage_tally(&mesh, cam, 1, &naive, &img, depth_rel_tol, tol, &label);
                assert_eq!(t.unexplained, 0, "{label}: {t:?}");
            }
        }
        oracle.get_or_insert(naive);
    }
    oracle.unwrap()
}

fn pose(eye: [f64; 3], target: [f64; 3], up: [f64; 3]) -> Pose {
    Pose::look_at(
        DVec3::from_array(eye),
        DVec3::from_array(target),
        DVec3::from_array(up),
    )
    .unwrap()
}

fn scaled(mesh: &Mesh, s: f32, offset: [f32; 3]) -> Mesh {
    let p = mesh
        .positions()
        .iter()
        .map(|p| {
            [
                p[0] * s + offset[0],
                p[1] * s + offset[1],
                p[2] * s + offset[2],
            ]
        })
        .collect();
    Mesh::new(p, mesh.triangles().to_vec()).unwrap()
}

#[test]
fn extreme_coordinates() {
    let base = icosphere(2, 1.0);
    // (scale, offset, whether f32 still resolves the sphere so that it must be seen). A sphere
    // of radius 1e-6 at x = 1e3, or of radius 1 at 1e7, is below f32's resolution there.
    let cases = [
        (1e-30f32, [0.0; 3], false),
        (1e-6, [0.0; 3], true),
        (1e-3, [1.0, 2.0, 3.0], true),
        (1e-6, [1e3, 0.0, 0.0], false),
        (1e6, [0.0; 3], true),
        (1e18, [0.0; 3], false),
        (1.0, [1e4, -1e4, 3e3], true),
        (1.0, [1e7, -1e7, 3e6], false),
    ];
    for (s, off, resolved) in cases {
        let m = scaled(&base, s, off);
        let sphere = m.bounding_sphere().unwrap();
        for v in ViewPreset::Cube
            .cameras(&m, 24, 24, Projection::Perspective, 40.0)
            .unwrap()
        {
            let agree = if resolved {
                let z_min = (v.camera.pose.center - sphere.center).length() - sphere.radius;
                Agreement::Ties(f32_tie_px(&m, &v.camera, z_min))
            } else {
                Agreement::Unresolved
            };
            let img = check_with(
                &m,
                &v.camera,
                &format!("scale {s:e} offset {off:?} {}", v.name),
                agree,
            );
            if resolved {
                assert!(
                    img.hit_count() > 100,
                    "scale {s:e} offset {off:?}: {} hits",
                    img.hit_count()
                );
            }
        }
    }
}

#[test]
fn degenerate_and_coincident_triangles() {
    // All-degenerate: repeated indices and collinear corners.
    let p = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let degenerate = Mesh::new(p, vec![[0, 1, 2], [0, 0, 3], [3, 3, 3]]).unwrap();
    let cam = Camera::perspective_fov(
        16,
        16,
        60.0,
        pose([0.5, 0.3, 3.0], [0.5, 0.3, 0.0], [0.0, 1.0, 0.0]),
    )
    .unwrap();
    assert_eq!(check(&degenerate, &cam, "degenerate").hit_count(), 0);
    // Every triangle of a cube duplicated with the same corners in the same order (ids 12..24:
    // exactly the same t, so the lower index must win) and in the opposite winding (ids 24..36:
    // the same t up to rounding, since the sums run in another order; either may win).
    let cube = unit_cube();
    let mut t = cube.triangles().to_vec();
    t.extend_from_slice(cube.triangles());
    t.extend(cube.triangles().iter().map(|t| [t[0], t[2], t[1]]));
    let tripled = Mesh::new(cube.positions().to_vec(), t).unwrap();
    let v = ViewPreset::Fibonacci(3)
        .cameras(&tripled, 32, 32, Projection::Perspective, 40.0)
        .unwrap();
    for view in &v {
        let img = check(&tripled, &view.camera, "tripled cube");
        assert!(img.hit_count() > 100);
        assert!(
            !img.triangle_id.iter().any(|id| (12..24).contains(id)),
            "an identical duplicate won a tie"
        );
    }
    // Overlapping coplanar squares of different sizes.
    let a = square(1.0, 0.0);
    let b = square(0.5, 0.0);
    let mut p = a.positions().to_vec();
    p.extend_from_slice(b.positions());
    let mut t = a.triangles().to_vec();
    t.extend(b.triangles().iter().map(|t| t.map(|k| k + 4)));
    let overlap = Mesh::new(p, t).unwrap();
    let cam = ViewPreset::Front
        .cameras(&overlap, 32, 32, Projection::Orthographic, 40.0)
        .unwrap()
        .remove(0)
        .camera;
    check(&overlap, &cam, "coplanar overlap");
}

#[test]
fn camera_inside_on_a_plane_and_straddling_triangles() {
    let sphere = perturbed_icosphere(2, 1.0, 0.05);
    let cam = Camera::perspective_fov(
        32,
        32,
        120.0,
        pose([0.0, 0.1, 0.0], [0.3, 0.0, 1.0], [0.0, 1.0, 0.0]),
    )
    .unwrap();
    assert_eq!(check(&sphere, &cam, "inside sphere").hit_count(), 32 * 32);
    // The camera on the plane of a face of the cube, looking along it (grazing everything).
    let cube = unit_cube();
    let cam = Camera::perspective_fov(
        24,
        24,
        60.0,
        pose([0.5, 0.0, 3.0], [0.5, 0.0, 0.0], [0.0, 1.0, 0.0]),
    )
    .unwrap();
    check(&cube, &cam, "camera on x = 0.5 plane");
    // A big square straddling the camera plane, and triangles entirely behind the camera.
    let big = square(10.0, 0.0);
    let cam = Camera::perspective_fov(
        24,
        24,
        90.0,
        pose([0.0, 0.0, 0.0], [0.0, 2.0, 1.0], [0.0, 0.0, 1.0]),
    )
    .unwrap();
    check(&big, &cam, "straddling square");
    let cam = Camera::perspective_fov(
        24,
        24,
        60.0,
        pose([0.0, 0.0, 5.0], [0.0, 0.0, 10.0], [0.0, 1.0, 0.0]),
    )
    .unwrap();
    assert_eq!(check(&cube, &cam, "cube behind the camera").hit_count(), 0);
    let ortho = Camera::orthographic(
        24,
        24,
        -1.0,
        1.0,
        -1.0,
        1.0,
        pose([0.0, 0.0, 0.2], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
    )
    .unwrap();
    check(&cube, &ortho, "orthographic image plane inside the cube");
}

#[test]
fn rays_through_vertices_and_along_edges() {
    // A grid whose vertices lie exactly on pixel centres of an orthographic camera.
    let n = 8u32;
    let mut p = Vec::new();
    let mut t = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            p.push([i as f32, j as f32, (i + j) as f32 * 0.01]);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let k = j * (n + 1) + i;
            t.push([k, k + 1, k + n + 2]);
            t.push([k, k + n + 2, k + n + 1]);
        }
    }
    let grid = Mesh::new(p, t).unwrap();
    // Pixel centres (u + 0.5) at integer world coordinates: left = -0.5.
    // Camera x = world x, camera y = -world y (looking down -z with y up): the rectangle
    // x in [-0.5, 8.5], y in [-8.5, 0.5] puts pixel centres on the grid's integer vertices.
    let cam = Camera::orthographic(
        9,
        9,
        -0.5,
        8.5,
        -8.5,
        0.5,
        pose([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    )
    .unwrap();
    let img = check(&grid, &cam, "grid vertices on pixel centres");
    assert_eq!(
        img.hit_count(),
        81,
        "rays through vertices escaped the closed grid"
    );
}

#[test]
fn views_from_exactly_above_and_below() {
    let m = icosphere(2, 1.0);
    for eye in [[0.0, 5.0, 0.0], [0.0, -5.0, 0.0]] {
        assert!(Pose::look_at(
            DVec3::from_array(eye),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0)
        )
        .is_err());
    }
    for preset in ["cube", "fibonacci:1", "icosahedron"] {
        for v in ViewPreset::parse(preset)
            .unwrap()
            .cameras(&m, 16, 16, Projection::Perspective, 40.0)
            .unwrap()
        {
            assert!(check(&m, &v.camera, preset).hit_count() > 0);
        }
    }
}
