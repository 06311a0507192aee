//! Scene generators shared by tests, examples and benchmarks: analytic shapes with known answers.

use std::path::PathBuf;

use crate::geom::DVec3;
use crate::mesh::Mesh;

/// An OpenCV look-at pose from `eye` towards `target` with world +y up (panics if `eye` and
/// `target` are on one vertical line).
pub fn look(eye: [f64; 3], target: [f64; 3]) -> crate::camera::Pose {
    crate::camera::Pose::look_at(
        DVec3::from_array(eye),
        DVec3::from_array(target),
        DVec3::new(0.0, 1.0, 0.0),
    )
    .unwrap()
}

/// An axis-aligned square `[-h, h]^2` in the plane `z = z0`, two triangles.
pub fn square(h: f32, z0: f32) -> Mesh {
    Mesh::new(
        vec![[-h, -h, z0], [h, -h, z0], [h, h, z0], [-h, h, z0]],
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .expect("valid square")
}

/// An axis-aligned box from `lo` to `hi`, 12 outward-facing triangles.
pub fn cuboid(lo: [f32; 3], hi: [f32; 3]) -> Mesh {
    let p: Vec<[f32; 3]> = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ]
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let t = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh::new(p, t).expect("valid cuboid")
}

/// A unit cube centred at the origin (side 1).
pub fn unit_cube() -> Mesh {
    cuboid([-0.5; 3], [0.5; 3])
}

/// `m` with every triangle's winding reversed (a closed outward mesh becomes inward: negative
/// signed volume).
pub fn flipped(m: &Mesh) -> Mesh {
    let tris = m.triangles().iter().map(|t| [t[0], t[2], t[1]]).collect();
    Mesh::new(m.positions().to_vec(), tris).expect("same vertices, same indices")
}

/// A geodesic sphere: an icosahedron subdivided `level` times and projected to radius `r`
/// (20 * 4^level triangles, closed and consistently oriented).
pub fn icosphere(level: u32, r: f64) -> Mesh {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<DVec3> = [
        (-1.0, phi, 0.0),
        (1.0, phi, 0.0),
        (-1.0, -phi, 0.0),
        (1.0, -phi, 0.0),
        (0.0, -1.0, phi),
        (0.0, 1.0, phi),
        (0.0, -1.0, -phi),
        (0.0, 1.0, -phi),
        (phi, 0.0, -1.0),
        (phi, 0.0, 1.0),
        (-phi, 0.0, -1.0),
        (-phi, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalized())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalized());
                (v.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    let p = v.iter().map(|p| (*p * r).as_f32().to_array()).collect();
    Mesh::new(p, f).expect("valid icosphere")
}

/// A deterministic pseudo-random number in [0, 1) from an integer (splitmix64).
pub fn hash01(mut x: u64) -> f64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 31;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// An icosphere whose vertices are moved radially by up to `amount * r` (deterministic): closed,
/// with irregular triangles, for watertightness tests.
pub fn perturbed_icosphere(level: u32, r: f64, amount: f64) -> Mesh {
    let m = icosphere(level, r);
    let p = m
        .positions()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let s = 1.0 + amount * (2.0 * hash01(i as u64) - 1.0);
            [p[0] * s as f32, p[1] * s as f32, p[2] * s as f32]
        })
        .collect();
    Mesh::new(p, m.triangles().to_vec()).expect("valid perturbed icosphere")
}

/// A staircase of `n` steps (each step a box), for occlusion tests.
pub fn stairs(n: u32) -> Mesh {
    let mut p = Vec::new();
    let mut t = Vec::new();
    for i in 0..n {
        let b = cuboid([i as f32, 0.0, 0.0], [i as f32 + 1.0, (i + 1) as f32, 1.0]);
        let base = p.len() as u32;
        p.extend_from_slice(b.positions());
        t.extend(b.triangles().iter().map(|tr| tr.map(|k| k + base)));
    }
    Mesh::new(p, t).expect("valid stairs")
}

/// The folder of real meshes from the literature, `shared/meshes` beside the repository (or
/// `$DEPTHRAY_MESHES`). `None`, after printing why, when it is absent — unless `CI=true`, where
/// absence is a failure (panic).
pub fn shared_meshes_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("DEPTHRAY_MESHES") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes"),
    };
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!(
            "{} is missing, and CI=true requires the shared meshes",
            dir.display()
        );
    }
    eprintln!(
        "skipping: {} not found (set CI=true to make this a failure)",
        dir.display()
    );
    None
}

/// Every mesh file in [`shared_meshes_dir`], sorted by name.
pub fn shared_mesh_files() -> Vec<PathBuf> {
    let Some(dir) = shared_meshes_dir() else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("readable meshes folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| crate::io::Format::from_path(p).is_ok())
        .collect();
    files.sort();
    files
}

/// `naive` tests per view above which the agreement suites sample its rows.
pub const NAIVE_BUDGET: f64 = 3e8;

/// The row stride that keeps `naive` near `budget` ray–triangle tests for one
/// `width x height` view of `triangles` triangles (at most every `height / 4`-th row).
pub fn naive_row_stride(triangles: usize, width: u32, height: u32, budget: f64) -> u32 {
    let tests = triangles as f64 * width as f64 * height as f64;
    ((tests / budget).ceil() as u32).clamp(1, (height / 4).max(1))
}

/// The views every method is compared with `naive` on, with `naive`'s row stride for each:
/// `front` (perspective; 4x the test budget) and the three `fibonacci:3` views, perspective,
/// orthographic, perspective.
pub fn agreement_views(mesh: &Mesh, size: u32) -> crate::Result<Vec<(crate::views::View, u32)>> {
    use crate::camera::Projection;
    use crate::views::ViewPreset;
    let t = mesh.num_triangles();
    let mut views = vec![(
        ViewPreset::Front
            .cameras(mesh, size, size, Projection::Perspective, 40.0)?
            .remove(0),
        naive_row_stride(t, size, size, NAIVE_BUDGET * 4.0),
    )];
    let projections = [
        Projection::Perspective,
        Projection::Orthographic,
        Projection::Perspective,
    ];
    for (k, projection) in projections.into_iter().enumerate() {
        let view = ViewPreset::Fibonacci(3)
            .cameras(mesh, size, size, projection, 40.0)?
            .remove(k);
        views.push((view, naive_row_stride(t, size, size, NAIVE_BUDGET)));
    }
    Ok(views)
}

/// The cameras of the `fibonacci:views` preset fitted to `mesh` at `size`² (perspective,
/// 40 degrees).
pub fn fibonacci_cameras(mesh: &Mesh, views: usize, size: u32) -> Vec<crate::Camera> {
    crate::views::ViewPreset::Fibonacci(views)
        .cameras(
            mesh,
            size,
            size,
            crate::camera::Projection::Perspective,
            40.0,
        )
        .expect("fibonacci views of a mesh with triangles")
        .into_iter()
        .map(|v| v.camera)
        .collect()
}

/// Six perspective cameras just off the origin, looking along the `fibonacci:6` directions: from
/// inside a closed mesh around the origin every pixel must hit (pbrt-style watertightness).
pub fn cameras_inside(width: u32, height: u32, fov_y_degrees: f64) -> Vec<crate::Camera> {
    use crate::views::ViewPreset;
    ViewPreset::Fibonacci(6)
        .directions(Default::default())
        .iter()
        .enumerate()
        .map(|(k, view)| {
            let eye = DVec3::new(0.01 * k as f64, -0.02, 0.015);
            let pose = crate::Pose::look_at(eye, eye - view.eye_dir, view.up).expect("valid pose");
            crate::Camera::perspective_fov(width, height, fov_y_degrees, pose)
                .expect("valid camera")
        })
        .collect()
}

/// A pixel where a [`crate::methods::Exactness::Coverage`] method and `naive` choose different
/// triangles is an *edge tie* when its centre lies within this many pixels of an edge line of
/// either triangle (the watertight 3D test in f32 and a fixed-point 2D test may round such a
/// centre to different sides).
pub const EDGE_TOL_PX: f64 = 1e-4;
/// ... or a *depth tie* when both hit and their depths differ by less than this (relative):
/// two surfaces at the same depth within f32 precision.
pub const DEPTH_TIE_REL: f64 = 1e-5;

/// Distance in pixels from pixel (u, v)'s centre to the nearest edge line of triangle `tri`'s
/// projection (for a point inside a triangle, the distance to its boundary); infinite for
/// `tri < 0` (a miss).
pub fn edge_distance_px(mesh: &Mesh, cam: &crate::Camera, tri: i32, u: u32, v: u32) -> f64 {
    use crate::camera::Projection;
    if tri < 0 {
        return f64::INFINITY;
    }
    let c = mesh
        .corners(tri as usize)
        .map(|p| cam.pose.camera_from_world(p.as_f64()));
    let k = cam.intrinsics;
    let (xc, yc) = cam.pixel_to_camera_xy(u, v);
    let mut best = f64::INFINITY;
    for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
        let d = match cam.projection {
            Projection::Perspective => {
                // The edge's plane through the camera centre, normal n: the projected line is
                // n . ((x - cx)/fx, (y - cy)/fy, 1) = 0.
                let n = a.cross(b);
                let r = DVec3::new(xc, yc, 1.0);
                let g = ((n.x / k.fx).powi(2) + (n.y / k.fy).powi(2)).sqrt();
                n.dot(r).abs() / g
            }
            Projection::Orthographic => {
                let (ax, ay) = (a.x * k.fx, a.y * k.fy);
                let (bx, by) = (b.x * k.fx, b.y * k.fy);
                let (px, py) = (xc * k.fx, yc * k.fy);
                let (ex, ey) = (bx - ax, by - ay);
                ((ex * (py - ay) - ey * (px - ax)) / (ex * ex + ey * ey).sqrt()).abs()
            }
        };
        if d.is_finite() {
            best = best.min(d);
        }
    }
    best
}

/// The edge-tie width in pixels that f32 leaves at large coordinates: the watertight test
/// decides on f32 positions, each only known to within f32's spacing at the magnitude `m` of
/// the coordinates involved (the vertices' and the eye's), so near an edge its choice is
/// uncertain by a few such spacings — `8 * f32::EPSILON * m` in world units, divided by the
/// world size of a pixel at depth `z_min` (the nearest surface) for a perspective camera
/// (`z_min / fx`) or by `1 / fx` for an orthographic one. Never below [`EDGE_TOL_PX`].
pub fn f32_tie_px(mesh: &Mesh, cam: &crate::Camera, z_min: f64) -> f64 {
    use crate::camera::Projection;
    let b = mesh.bounds();
    let m = [b.min, b.max]
        .iter()
        .flat_map(|p| p.to_array())
        .map(|c| c.abs() as f64)
        .chain(cam.pose.center.to_array().map(f64::abs))
        .fold(0.0, f64::max);
    let world = 8.0 * f32::EPSILON as f64 * m;
    let fx = cam.intrinsics.fx.max(cam.intrinsics.fy);
    let px = match cam.projection {
        Projection::Perspective => world * fx / z_min,
        Projection::Orthographic => world * fx,
    };
    px.max(EDGE_TOL_PX)
}

/// Pixels of a [`crate::methods::Exactness::Coverage`] comparison against `naive`.
#[derive(Debug, Default, Clone, Copy)]
pub struct CoverageTally {
    pub compared: usize,
    /// Hits of the compared method.
    pub hits: usize,
    pub edge_ties: usize,
    pub depth_ties: usize,
    pub unexplained: usize,
    /// Largest edge distance among edge ties (pixels).
    pub max_edge_px: f64,
}

impl std::ops::AddAssign for CoverageTally {
    fn add_assign(&mut self, o: CoverageTally) {
        self.compared += o.compared;
        self.hits += o.hits;
        self.edge_ties += o.edge_ties;
        self.depth_ties += o.depth_ties;
        self.unexplained += o.unexplained;
        self.max_edge_px = self.max_edge_px.max(o.max_edge_px);
    }
}

/// Compares `image` with `naive`'s on the rows `v % stride == 0`, the rule of
/// [`crate::methods::Exactness::Coverage`] with `depth_rel_tol`: where both choose the same
/// triangle (or both miss) the depths must agree (bit for bit when the tolerance is 0; panics
/// otherwise, naming `what`); every other pixel is an edge tie (centre within `edge_tol_px`
/// of an edge of either triangle: [`EDGE_TOL_PX`] for well-conditioned coordinates, see
/// [`f32_tie_px`]), a depth tie ([`DEPTH_TIE_REL`]) or counted — and printed — as
/// unexplained. `RASTER_TIES=1` prints every tie as well.
#[allow(clippy::too_many_arguments)]
pub fn coverage_tally(
    mesh: &Mesh,
    cam: &crate::Camera,
    stride: u32,
    naive: &crate::DepthImage,
    image: &crate::DepthImage,
    depth_rel_tol: f32,
    edge_tol_px: f64,
    what: &str,
) -> CoverageTally {
    let w = cam.width as usize;
    let mut t = CoverageTally::default();
    let list_ties = std::env::var("RASTER_TIES").is_ok();
    for v in (0..cam.height as usize).step_by(stride.max(1) as usize) {
        for u in 0..w {
            let i = v * w + u;
            t.compared += 1;
            let (a, b) = (image.triangle_id[i], naive.triangle_id[i]);
            let (da, db) = (image.depth[i], naive.depth[i]);
            if a >= 0 {
                t.hits += 1;
            }
            if a == b {
                let same = if depth_rel_tol == 0.0 {
                    da.to_bits() == db.to_bits()
                } else {
                    da == db || (da - db).abs() <= depth_rel_tol * db.abs()
                };
                assert!(
                    same,
                    "{what}: same triangle {a} at ({u}, {v}) but depth {da} vs {db}"
                );
                continue;
            }
            let (uu, vv) = (u as u32, v as u32);
            let e =
                edge_distance_px(mesh, cam, a, uu, vv).min(edge_distance_px(mesh, cam, b, uu, vv));
            if list_ties {
                eprintln!(
                    "{what}: tie at ({u}, {v}): method {a} {da}, naive {b} {db}, edge {e:.2e}, \
                     corners {:?} / {:?}",
                    (a >= 0).then(|| mesh.corners(a as usize)),
                    (b >= 0).then(|| mesh.corners(b as usize))
                );
            }
            if e <= edge_tol_px {
                t.edge_ties += 1;
                t.max_edge_px = t.max_edge_px.max(e);
            } else if a >= 0 && b >= 0 && ((da - db).abs() as f64) <= DEPTH_TIE_REL * db as f64 {
                t.depth_ties += 1;
            } else {
                t.unexplained += 1;
                eprintln!(
                    "{what}: unexplained at ({u}, {v}): method {a} depth {da}, naive {b} depth \
                     {db}, edge distance {e:.3e} px"
                );
            }
        }
    }
    t
}

/// A binary PLY of one triangle (float x y z, a uchar-uint index list), in either byte order.
pub fn binary_ply(big_endian: bool) -> Vec<u8> {
    let fmt = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = format!(
        "ply\nformat {fmt} 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         element face 1\nproperty list uchar uint vertex_indices\nend_header\n"
    )
    .into_bytes();
    for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        b.extend(if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        });
    }
    b.push(3);
    for i in [0u32, 1, 2] {
        b.extend(if big_endian {
            i.to_be_bytes()
        } else {
            i.to_le_bytes()
        });
    }
    b
}

/// A binary STL of two facets (a unit square) whose 80-byte header starts with `solid`.
pub fn binary_stl() -> Vec<u8> {
    let mut b = b"solid pretend".to_vec();
    b.resize(80, 0);
    b.extend(2u32.to_le_bytes());
    for tri in [
        [0f32, 0., 0., 1., 0., 0., 1., 1., 0.],
        [0., 0., 0., 1., 1., 0., 0., 1., 0.],
    ] {
        b.extend([0u8; 12]);
        for c in tri {
            b.extend(c.to_le_bytes());
        }
        b.extend([0u8; 2]);
    }
    b
}

/// `data` gzip-compressed.
pub fn gzip(data: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}
