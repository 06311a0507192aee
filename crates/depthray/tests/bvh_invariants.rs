//! The `bvh` method's own tests: tree invariants, ties, watertightness, degenerate and extreme
//! inputs, and the scalar path against the SIMD one (in a child process).

use std::sync::Arc;

use depthray::camera::Ray;
use depthray::geom::{DVec3, Vec3};
use depthray::intersect::{Hit, PreparedRay};
use depthray::methods::bvh::{leaf_of, BinaryBvh, Bvh, MAX_LEAF};
use depthray::test_util::{cuboid, hash01, icosphere, perturbed_icosphere, stairs};
use depthray::views::ViewPreset;
use depthray::{
    Camera, DepthImage, DepthKind, Mesh, Method, Pose, Projection, RenderOptions, Scene,
};

fn render(mesh: &Arc<Mesh>, method: Method, cam: &Camera) -> DepthImage {
    let opts = RenderOptions {
        depth: DepthKind::Z,
        stats: true,
        row_stride: 1,
    };
    Scene::new(mesh.clone(), method)
        .unwrap()
        .render(cam, &opts)
        .unwrap()
        .image
}

/// Pixels where `bvh` and `naive` differ (triangle id or depth bits).
fn differing(mesh: &Arc<Mesh>, cam: &Camera) -> usize {
    let a = render(mesh, Method::Bvh, cam);
    let b = render(mesh, Method::Naive, cam);
    (0..a.depth.len())
        .filter(|&i| {
            a.triangle_id[i] != b.triangle_id[i] || a.depth[i].to_bits() != b.depth[i].to_bits()
        })
        .count()
}

fn views(mesh: &Mesh, n: usize, size: u32) -> Vec<Camera> {
    let mut cams = Vec::new();
    for projection in [Projection::Perspective, Projection::Orthographic] {
        for v in ViewPreset::Fibonacci(n)
            .cameras(mesh, size, size, projection, 40.0)
            .unwrap()
        {
            cams.push(v.camera);
        }
        cams.push(
            ViewPreset::Front
                .cameras(mesh, size, size, projection, 40.0)
                .unwrap()
                .remove(0)
                .camera,
        );
    }
    cams
}

fn assert_agrees(mesh: Mesh, what: &str, size: u32) {
    let mesh = Arc::new(mesh);
    for (k, cam) in views(&mesh, 5, size).iter().enumerate() {
        assert_eq!(
            differing(&mesh, cam),
            0,
            "{what}: view {k} differs from naive"
        );
    }
}

/// A triangle soup of `n` random triangles in the unit cube (overlapping, intersecting).
fn soup(n: usize, seed: u64, size: f32) -> Mesh {
    let mut p = Vec::new();
    let mut t = Vec::new();
    for i in 0..n as u64 {
        let c = [0, 1, 2].map(|k| hash01(seed + i * 31 + k) as f32);
        for j in 0..3u64 {
            p.push([0, 1, 2].map(|k| {
                c[k] + (hash01(seed + i * 31 + 3 + j * 3 + k as u64) as f32 - 0.5) * size
            }));
        }
        let b = 3 * i as u32;
        t.push([b, b + 1, b + 2]);
    }
    Mesh::new(p, t).unwrap()
}

/// Every node box contains its children's boxes and its triangles; every triangle sits in
/// exactly one leaf; leaves are small; the SAH cost is finite and below the one-leaf cost.
fn check_invariants(mesh: &Mesh, what: &str) {
    let bvh = Bvh::build(mesh);
    let n = mesh.num_triangles();
    let mut seen = vec![0u32; n];
    let contains =
        |lo: [f32; 3], hi: [f32; 3], p: [f32; 3]| (0..3).all(|k| lo[k] <= p[k] && p[k] <= hi[k]);
    let mut stack = if bvh.nodes.is_empty() {
        vec![]
    } else {
        vec![0usize]
    };
    let mut leaves = 0;
    while let Some(i) = stack.pop() {
        let node = &bvh.nodes[i];
        for c in 0..node.child.len() {
            let code = node.child[c];
            if code == 0 {
                continue;
            }
            let lo = [0, 1, 2].map(|k| node.lo[k][c]);
            let hi = [0, 1, 2].map(|k| node.hi[k][c]);
            match leaf_of(code) {
                Some((first, count)) => {
                    leaves += 1;
                    assert!((1..=MAX_LEAF).contains(&count), "{what}: leaf of {count}");
                    for tri in &bvh.tris[first..first + count] {
                        seen[tri.index as usize] += 1;
                        let corners = mesh.corners(tri.index as usize);
                        for (q, corner) in corners.iter().enumerate() {
                            assert_eq!(&tri.p[3 * q..3 * q + 3], &corner.to_array());
                            assert!(
                                contains(lo, hi, corner.to_array()),
                                "{what}: corner outside"
                            );
                        }
                    }
                }
                None => {
                    let child = &bvh.nodes[code as usize];
                    for cc in 0..child.child.len() {
                        if child.child[cc] == 0 {
                            continue;
                        }
                        for k in 0..3 {
                            assert!(
                                lo[k] <= child.lo[k][cc] && child.hi[k][cc] <= hi[k],
                                "{what}: child box outside its parent's"
                            );
                        }
                    }
                    stack.push(code as usize);
                }
            }
        }
    }
    assert!(
        seen.iter().all(|&s| s == 1),
        "{what}: a triangle is not in exactly one leaf"
    );
    assert_eq!(leaves, bvh.leaves(), "{what}: leaf count");
    if n > 0 {
        let cost = bvh.sah_cost();
        assert!(cost.is_finite() && cost > 0.0, "{what}: SAH cost {cost}");
        // (A zero-area root has no area to weigh by: its cost is the triangle count.)
        if n > 8 && what != "one point" {
            assert!(
                cost < n as f64,
                "{what}: SAH cost {cost} not below one leaf ({n})"
            );
        }
        assert!(bvh.max_depth() >= 1 || n <= MAX_LEAF);
    }
    // The binary tree: boxes nest, reachable leaves cover every primitive once, and the node
    // array holds exactly the tree (no unused slots; children adjacent).
    let bin = BinaryBvh::build(mesh);
    let mut covered = 0;
    let mut reached = 0;
    if n > 0 {
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let node = bin.nodes[i];
            reached += 1;
            if node.is_leaf() {
                let (first, count) = node.leaf_range();
                covered += count;
                for p in &bin.prims[first..first + count] {
                    for c in mesh.corners(p.index() as usize) {
                        assert!(
                            contains(node.min, node.max, c.to_array()),
                            "{what}: binary leaf"
                        );
                    }
                }
            } else {
                assert_eq!(node.b, node.a + 1, "{what}: children adjacent");
                for c in [node.a as usize, node.b as usize] {
                    let ch = bin.nodes[c];
                    assert!((0..3).all(|k| node.min[k] <= ch.min[k] && ch.max[k] <= node.max[k]));
                    stack.push(c);
                }
            }
        }
    }
    assert_eq!(covered, n, "{what}: binary leaves cover every primitive");
    assert_eq!(
        reached,
        bin.nodes.len(),
        "{what}: every binary node is in the tree"
    );
    assert_eq!(
        bin.nodes.len(),
        bin.stats.nodes,
        "{what}: binary node count"
    );
    assert_eq!(bin.stats, bvh.build_stats());
    // Where the build tasks put their subtrees in the binary node array depends on timing;
    // the flattened tree must not.
    let again = Bvh::from_binary(mesh, bin);
    assert!(
        again.nodes == bvh.nodes && again.tris == bvh.tris,
        "{what}: the wide tree differs between two builds"
    );
}

#[test]
fn invariants_on_analytic_meshes_and_soups() {
    check_invariants(&icosphere(4, 1.0), "icosphere");
    check_invariants(&stairs(7), "stairs");
    check_invariants(&soup(5000, 1, 0.05), "soup");
    // Enough triangles for several levels of parallel subtrees and parallel binning.
    check_invariants(&perturbed_icosphere(6, 1.0, 0.05), "big icosphere");
    check_invariants(&soup(3, 2, 0.5), "tiny soup");
    check_invariants(&Mesh::new(vec![], vec![]).unwrap(), "empty");
    check_invariants(&duplicated(&icosphere(2, 1.0)), "duplicated");
    check_invariants(&all_at_one_point(100), "one point");
}

/// `mesh` with every triangle repeated: triangle `i + M` is a copy of `i` (same vertices).
fn duplicated(mesh: &Mesh) -> Mesh {
    let mut t = mesh.triangles().to_vec();
    t.extend_from_within(..);
    Mesh::new(mesh.positions().to_vec(), t).unwrap()
}

/// `n` zero-area triangles at one point (every centroid equal: no split separates them).
fn all_at_one_point(n: u32) -> Mesh {
    Mesh::new(
        vec![[0.25, 0.5, 0.75]; 3],
        (0..n).map(|_| [0, 1, 2]).collect(),
    )
    .unwrap()
}

#[test]
fn ties_the_lower_index_wins() {
    for (name, base) in [("icosphere", icosphere(3, 1.0)), ("stairs", stairs(4))] {
        let m = base.num_triangles() as i32;
        let dup = Arc::new(duplicated(&base));
        // The copies come first in a second mesh: reversed order must pick the new lower index.
        let mut rev = base.triangles().to_vec();
        rev.splice(0..0, base.triangles().iter().rev().copied());
        let rev = Arc::new(Mesh::new(base.positions().to_vec(), rev).unwrap());
        for cam in views(&dup, 4, 48) {
            let img = render(&dup, Method::Bvh, &cam);
            assert!(img.hit_count() > 0);
            assert!(
                img.triangle_id.iter().all(|&id| id < m),
                "{name}: a duplicate with the higher index won"
            );
            assert_eq!(differing(&dup, &cam), 0, "{name}: duplicated");
            assert_eq!(differing(&rev, &cam), 0, "{name}: reversed duplicates");
        }
    }
}

#[test]
fn coincident_separate_copies_tie_by_index() {
    // Copies with their own (equal) vertices, interleaved: same t, lower index must win.
    let base = perturbed_icosphere(2, 1.0, 0.1);
    let mut p = base.positions().to_vec();
    let off = p.len() as u32;
    p.extend_from_within(..);
    let mut t = Vec::new();
    for (i, tri) in base.triangles().iter().enumerate() {
        let copy = tri.map(|k| k + off);
        if i % 2 == 0 {
            t.push(*tri);
            t.push(copy);
        } else {
            t.push(copy);
            t.push(*tri);
        }
    }
    let mesh = Arc::new(Mesh::new(p, t).unwrap());
    for cam in views(&mesh, 4, 40) {
        let img = render(&mesh, Method::Bvh, &cam);
        assert!(img.triangle_id.iter().all(|&id| id < 0 || id % 2 == 0));
        assert_eq!(differing(&mesh, &cam), 0);
    }
}

#[test]
fn rays_from_inside_at_vertices_and_edges_never_escape() {
    let mesh = perturbed_icosphere(3, 1.0, 0.05);
    let bvh = Bvh::build(&mesh);
    for origin in [
        Vec3::new(0.013, -0.021, 0.007),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.3, 0.2, -0.4),
    ] {
        let mut targets: Vec<Vec3> = mesh
            .positions()
            .iter()
            .map(|p| Vec3::from_array(*p))
            .collect();
        for t in mesh.triangles() {
            let [a, b, c] = t.map(|k| Vec3::from_array(mesh.positions()[k as usize]));
            targets.extend([(a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5]);
        }
        let rays: Vec<Ray> = targets
            .iter()
            .map(|&t| Ray {
                origin,
                dir: t - origin,
            })
            .collect();
        let hits = bvh.intersect_rays(&rays);
        for (ray, hit) in rays.iter().zip(&hits) {
            assert!(hit.is_hit(), "ray towards {:?} escaped", ray.dir);
            assert_eq!(*hit, brute_force(&mesh, ray));
        }
    }
}

fn brute_force(mesh: &Mesh, ray: &Ray) -> Hit {
    let r = PreparedRay::new(ray);
    let mut h = Hit::NONE;
    for i in 0..mesh.num_triangles() {
        let [a, b, c] = mesh.corners(i);
        if let Some(t) = r.intersect(a, b, c) {
            h.update(t, i as u32);
        }
    }
    h
}

#[test]
fn incoherent_rays_match_brute_force() {
    let mesh = soup(3000, 7, 0.08);
    let bvh = Bvh::build(&mesh);
    let h = |k: u64| hash01(k) as f32 * 2.0 - 1.0;
    let rays: Vec<Ray> = (0..2000u64)
        .map(|i| {
            let k = i * 11;
            // Some directions have exact zero components (rays parallel to slabs).
            let z = |v: f32, j: u64| if i % 7 == j { 0.0 } else { v };
            Ray {
                origin: Vec3::new(0.5 + h(k), 0.5 + h(k + 1), 0.5 + h(k + 2)),
                dir: Vec3::new(z(h(k + 3), 0), z(h(k + 4), 1), z(h(k + 5), 2)),
            }
        })
        .collect();
    for (ray, hit) in rays.iter().zip(bvh.intersect_rays(&rays)) {
        assert_eq!(hit, brute_force(&mesh, ray), "{ray:?}");
    }
}

#[test]
fn empty_single_and_degenerate_meshes() {
    let empty = Arc::new(Mesh::new(vec![], vec![]).unwrap());
    let cam = Camera::perspective_fov(
        8,
        8,
        40.0,
        Pose::look_at(
            DVec3::new(0.0, 0.0, 3.0),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(render(&empty, Method::Bvh, &cam).hit_count(), 0);
    assert!(Bvh::build(&empty).intersect_rays(&[]).is_empty());

    let one = Mesh::new(
        vec![[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    assert_agrees(one, "single triangle", 33);

    // Zero-area triangles (repeated index, collinear corners) among real ones: never hit.
    let mut p = icosphere(2, 1.0).positions().to_vec();
    let mut t = icosphere(2, 1.0).triangles().to_vec();
    let base = p.len() as u32;
    p.extend([[0.0, 0.0, 1.5], [0.5, 0.0, 1.5], [1.0, 0.0, 1.5]]);
    for i in 0..30 {
        t.insert(i * 5, [base, base + 1, base + 2]);
        t.insert(i * 5 + 1, [base, base, base + 1]);
    }
    assert_agrees(Mesh::new(p, t).unwrap(), "degenerate", 40);
    assert_agrees(all_at_one_point(50), "one point", 16);
}

fn scaled(mesh: &Mesh, s: f32, offset: [f32; 3]) -> Mesh {
    let p = mesh
        .positions()
        .iter()
        .map(|q| [0, 1, 2].map(|k| q[k] * s + offset[k]))
        .collect();
    Mesh::new(p, mesh.triangles().to_vec()).unwrap()
}

#[test]
fn huge_and_tiny_coordinates() {
    let base = perturbed_icosphere(2, 1.0, 0.1);
    assert_agrees(scaled(&base, 1e-30, [0.0; 3]), "tiny", 32);
    assert_agrees(scaled(&base, 1e30, [0.0; 3]), "huge", 32);
    assert_agrees(
        scaled(&base, 1.0, [1e6, -2e6, 3e6]),
        "far from the origin",
        32,
    );
    assert_agrees(
        scaled(&stairs(3), 1e-3, [1e3, 0.0, 0.0]),
        "small and offset",
        32,
    );
    // Both at once: a tiny box next to a huge one.
    let mut p = scaled(&cuboid([0.0; 3], [1.0; 3]), 1e-6, [0.0; 3])
        .positions()
        .to_vec();
    let mut t = cuboid([0.0; 3], [1.0; 3]).triangles().to_vec();
    let big = cuboid([-1e4, -1e4, -3e4], [1e4, 1e4, -2e4]);
    let off = p.len() as u32;
    p.extend_from_slice(big.positions());
    t.extend(big.triangles().iter().map(|tr| tr.map(|k| k + off)));
    assert_agrees(Mesh::new(p, t).unwrap(), "tiny and huge", 32);
}

#[test]
fn camera_inside_the_mesh() {
    let mesh = Arc::new(perturbed_icosphere(3, 1.0, 0.05));
    for (k, d) in ViewPreset::Fibonacci(6)
        .directions(Default::default())
        .iter()
        .enumerate()
    {
        let eye = DVec3::new(0.02 * k as f64, -0.03, 0.01);
        let pose = Pose::look_at(eye, eye - d.eye_dir, d.up).unwrap();
        let cam = Camera::perspective_fov(40, 36, 120.0, pose).unwrap();
        let img = render(&mesh, Method::Bvh, &cam);
        assert_eq!(img.hit_count(), 40 * 36, "rays escaped");
        assert_eq!(differing(&mesh, &cam), 0);
    }
}

#[test]
fn stats_are_counted() {
    let mesh = Arc::new(icosphere(3, 1.0));
    let cam = views(&mesh, 1, 32).remove(0);
    let opts = RenderOptions {
        stats: true,
        ..Default::default()
    };
    let s = Scene::new(mesh.clone(), Method::Bvh)
        .unwrap()
        .render(&cam, &opts)
        .unwrap()
        .stats;
    assert_eq!(s.rays, 32 * 32);
    assert!(s.nodes_visited > 0 && s.ray_triangle_tests >= s.hit_pixels);
    assert!(s.ray_triangle_tests < 32 * 32 * mesh.num_triangles() as u64 / 10);
    let off = Scene::new(mesh, Method::Bvh)
        .unwrap()
        .render(&cam, &RenderOptions::default())
        .unwrap()
        .stats;
    assert_eq!(
        (off.rays, off.nodes_visited, off.ray_triangle_tests),
        (0, 0, 0)
    );
}

/// FNV-1a over the bvh and naive images of a fixed scene set: printed by the child process.
fn image_digest() -> (u64, usize) {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut bad = 0;
    let meshes = [
        perturbed_icosphere(3, 1.0, 0.1),
        stairs(5),
        soup(2000, 9, 0.1),
    ];
    for mesh in meshes {
        let mesh = Arc::new(mesh);
        for cam in views(&mesh, 3, 40) {
            bad += differing(&mesh, &cam);
            let img = render(&mesh, Method::Bvh, &cam);
            for (d, id) in img.depth.iter().zip(&img.triangle_id) {
                for b in d
                    .to_bits()
                    .to_le_bytes()
                    .into_iter()
                    .chain(id.to_le_bytes())
                {
                    h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
                }
            }
        }
    }
    (h, bad)
}

/// Run by [`scalar_and_simd_paths_give_identical_images`] in child processes.
#[test]
fn child_print_digest() {
    let (h, bad) = image_digest();
    println!("DIGEST {} {h:016x} {bad}", depthray::simd::level().name());
}

/// `simd::level()` is read once per process, so the scalar path runs in a child process with
/// `DEPTHRAY_SIMD=scalar` (and the detected level in another); both must agree with naive and
/// give the same digest.
#[test]
fn scalar_and_simd_paths_give_identical_images() {
    let exe = std::env::current_exe().unwrap();
    let run = |level: &str| -> (String, String, usize) {
        let out = std::process::Command::new(&exe)
            .args([
                "--exact",
                "child_print_digest",
                "--nocapture",
                "--test-threads",
                "1",
            ])
            .env("DEPTHRAY_SIMD", level)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        let line = text
            .lines()
            .find_map(|l| l.split_once("DIGEST ").map(|(_, d)| d))
            .unwrap_or_else(|| panic!("no digest: {text}"));
        let f: Vec<&str> = line.split_whitespace().collect();
        (f[0].to_string(), f[1].to_string(), f[2].parse().unwrap())
    };
    let (scalar_level, scalar, bad_s) = run("scalar");
    let (best_level, best, bad_b) = run("auto");
    assert_eq!(scalar_level, "scalar");
    assert_eq!((bad_s, bad_b), (0, 0), "an image differs from naive");
    assert_eq!(scalar, best, "scalar and {best_level} images differ");
    eprintln!("scalar and {best_level} digests agree: {best}");
}

/// Small images of a dense mesh are traced ray by ray (fewer than one pixel per 128
/// triangles): the same depths and ids as the packet path (taken with statistics on) and as
/// `naive`, perspective and orthographic, both depth kinds, with a row stride.
#[test]
fn small_images_of_dense_meshes_trace_ray_by_ray_exactly() {
    let mesh = Arc::new(perturbed_icosphere(6, 1.0, 0.05)); // 81,920 triangles
    let bvh = Scene::new(mesh.clone(), Method::Bvh).unwrap();
    let naive = Scene::new(mesh.clone(), Method::Naive).unwrap();
    for projection in [Projection::Perspective, Projection::Orthographic] {
        for (w, h) in [(16, 16), (24, 9), (1, 1)] {
            let cams = ViewPreset::Icosahedron
                .cameras(&mesh, w, h, projection, 40.0)
                .unwrap();
            for view in cams.iter().take(4) {
                for (depth, row_stride) in [(DepthKind::Z, 1), (DepthKind::Distance, 3)] {
                    let opts = |stats| RenderOptions {
                        depth,
                        stats,
                        row_stride,
                    };
                    let single = bvh.render(&view.camera, &opts(false)).unwrap().image;
                    let packets = bvh.render(&view.camera, &opts(true)).unwrap().image;
                    let oracle = naive.render(&view.camera, &opts(false)).unwrap().image;
                    for other in [&packets, &oracle] {
                        assert_eq!(single.triangle_id, other.triangle_id, "{w}x{h}");
                        let bits = |d: &DepthImage| -> Vec<u32> {
                            d.depth.iter().map(|x| x.to_bits()).collect()
                        };
                        assert_eq!(bits(&single), bits(other), "{w}x{h} {projection:?}");
                    }
                    assert!(single.hit_count() > 0 || w * h == 1);
                }
            }
        }
    }
}
