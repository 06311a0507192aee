//! Scenes whose instances share geometry (`bvh`, see `methods::instanced_bvh`) against the
//! merged mesh: every pixel bit for bit (depth, merged triangle id, instance), on generated
//! meshes with rotations, scales, translations, far offsets and exact overlaps (ties), from
//! inside a closed mesh (watertightness), on a real mesh, and with two million instances.

use std::sync::Arc;

use depthray::camera::Projection;
use depthray::geom::DVec3;
use depthray::instanced::InstancedScene;
use depthray::instances::{check_instance_count, Instance, Instances, Transform, MAX_INSTANCES};
use depthray::methods::auto::Plan;
use depthray::test_util::{
    cameras_inside, icosphere, perturbed_icosphere, shared_meshes_dir, unit_cube,
};
use depthray::{Camera, DepthKind, Mesh, Method, RenderOptions, Scene};

/// Rotation about axis `a` by `deg` degrees, scaled by `s`, then moved by `t`.
fn placed(a: usize, deg: f64, s: f64, t: [f64; 3]) -> Transform {
    let (c, n) = (deg.to_radians().cos(), deg.to_radians().sin());
    let (i, j) = ((a + 1) % 3, (a + 2) % 3);
    let mut m = Transform::IDENTITY.0;
    m[i][i] = c * s;
    m[i][j] = -n * s;
    m[j][i] = n * s;
    m[j][j] = c * s;
    m[a][a] = s;
    for k in 0..3 {
        m[k][3] = t[k];
    }
    Transform::new(m).unwrap()
}

fn inst(mesh: &Arc<Mesh>, t: Transform) -> Instance {
    Instance {
        mesh: mesh.clone(),
        world_from_mesh: t,
    }
}

/// Views fitted to the merged mesh: perspective and orthographic, from three sides.
fn views(merged: &Mesh, size: u32) -> Vec<Camera> {
    let s = merged.world_bounding_sphere().unwrap();
    let mut out = Vec::new();
    for (k, dir) in [[0.0, 0.0, -1.0], [0.3, -0.8, 0.5], [-1.0, 0.2, 0.1]]
        .into_iter()
        .enumerate()
    {
        let projection = if k == 1 {
            Projection::Orthographic
        } else {
            Projection::Perspective
        };
        let d = DVec3::from_array(dir);
        let up = if dir[1].abs() > 0.5 {
            DVec3::new(0.0, 0.0, 1.0)
        } else {
            DVec3::new(0.0, 1.0, 0.0)
        };
        out.push(Camera::fit(s, d, up, size, size, projection, 40.0).unwrap());
    }
    out
}

/// The shared scene renders every view like `oracle` over the merged mesh, bit for bit, for
/// both depth kinds; returns the hit pixels.
fn assert_like_merged(instances: &Instances, oracle: Method, size: u32) -> usize {
    let (merged, map) = instances.merged().unwrap();
    let shared = InstancedScene::new(instances.clone(), Method::Bvh, Plan::default()).unwrap();
    assert!(shared.is_shared());
    let plain = Scene::new(merged.clone(), oracle).unwrap();
    let mut hits = 0;
    for cam in views(&merged, size) {
        for depth in [DepthKind::Z, DepthKind::Distance] {
            let opts = RenderOptions {
                depth,
                ..Default::default()
            };
            let got = shared.render(&cam, &opts).unwrap().image;
            let want = plain.render(&cam, &opts).unwrap().image;
            for i in 0..got.depth.len() {
                assert_eq!(
                    (got.depth[i].to_bits(), got.triangle_id[i]),
                    (want.depth[i].to_bits(), want.triangle_id[i]),
                    "pixel {i} of {}x{}",
                    cam.width,
                    cam.height
                );
            }
            hits += got.hit_count();
            // The split of merged ids is the merged map's; surface outputs are the merged mesh's.
            let all = depthray::surface::SurfaceRequest {
                normal: true,
                points: true,
                uv: true,
                ..Default::default()
            };
            let full = shared.render_full(&cam, &opts, &all).unwrap();
            let expect = depthray::surface::surface(&merged, &cam, &want, &all).unwrap();
            assert_eq!(format!("{:?}", full.surface), format!("{expect:?}"));
            let mut ids = want.triangle_id.clone();
            assert_eq!(full.instance_id, map.split(&mut ids));
            assert_eq!(full.image.triangle_id, ids);
        }
    }
    hits
}

#[test]
fn rotated_scaled_overlapping_instances_render_like_the_merged_mesh() {
    let sphere = Arc::new(perturbed_icosphere(2, 0.5, 0.15));
    let cube = Arc::new(unit_cube());
    let items = vec![
        inst(&sphere, Transform::IDENTITY),
        inst(&cube, placed(1, 30.0, 0.7, [1.2, 0.1, -0.3])),
        inst(&sphere, placed(0, 75.0, 1.3, [-1.0, 0.4, 0.2])),
        // Exactly where instance 0 is: every hit of it ties, the lower id wins.
        inst(&sphere, Transform::IDENTITY),
        inst(&cube, placed(2, -40.0, 0.25, [0.1, -0.6, -0.9])),
        // Mirrored (negative determinant).
        inst(&cube, placed(2, 10.0, -0.4, [0.0, 0.8, 0.3])),
    ];
    let instances = Instances::new(items).unwrap();
    assert!(assert_like_merged(&instances, Method::Naive, 48) > 1000);
}

#[test]
fn far_and_tiny_scenes_render_like_the_merged_mesh() {
    let sphere = Arc::new(icosphere(2, 1.0));
    for (scale, offset) in [(1.0, 1e7), (1e-9, 0.0), (1e12, -3e13)] {
        let items = (0..4)
            .map(|k| {
                let t = [
                    offset + k as f64 * 1.5 * scale,
                    0.3 * scale * k as f64,
                    offset,
                ];
                inst(&sphere, placed(k % 3, 20.0 * k as f64, scale, t))
            })
            .collect();
        let instances = Instances::new(items).unwrap();
        let (merged, _) = instances.merged().unwrap();
        assert!(!merged.frame().is_identity(), "{scale} {offset}");
        assert!(assert_like_merged(&instances, Method::Naive, 32) > 100);
    }
}

/// pbrt-style: from inside a closed, perturbed sphere placed with a rotation and a scale (and
/// a second copy around it), no ray escapes, and every pixel is the merged mesh's.
#[test]
fn no_ray_escapes_from_inside_an_instance() {
    let sphere = Arc::new(perturbed_icosphere(3, 1.0, 0.2));
    let items = vec![
        inst(&sphere, placed(1, 33.0, 1.7, [0.05, -0.02, 0.01])),
        inst(&sphere, placed(0, -12.0, 3.0, [0.0, 0.0, 0.0])),
    ];
    let instances = Instances::new(items).unwrap();
    let (merged, _) = instances.merged().unwrap();
    let shared = InstancedScene::new(instances, Method::Bvh, Plan::default()).unwrap();
    let plain = Scene::new(merged, Method::Naive).unwrap();
    let opts = RenderOptions::default();
    for cam in cameras_inside(40, 40, 100.0) {
        let got = shared.render(&cam, &opts).unwrap().image;
        assert_eq!(got.hit_count(), got.depth.len(), "a ray escaped");
        let want = plain.render(&cam, &opts).unwrap().image;
        assert_eq!(got.depth, want.depth);
        assert_eq!(got.triangle_id, want.triangle_id);
    }
}

/// Every method renders a scene bit for bit like itself on the merged mesh (the projecting
/// methods render that mesh; `bvh` shares geometry), and a merge over the limit is refused by
/// name.
#[test]
fn every_method_renders_scenes_like_the_merged_mesh() {
    let sphere = Arc::new(icosphere(2, 0.6));
    let items = (0..3)
        .map(|k| {
            inst(
                &sphere,
                placed(k, 25.0, 1.0 - 0.2 * k as f64, [k as f64 - 1.0, 0.0, 0.0]),
            )
        })
        .collect();
    let instances = Instances::new(items).unwrap();
    let (merged, _) = instances.merged().unwrap();
    let opts = RenderOptions::default();
    let naive = Scene::new(merged.clone(), Method::Naive).unwrap();
    for method in Method::ALL {
        let s = InstancedScene::new(instances.clone(), method, Plan::default()).unwrap();
        assert_eq!(
            s.is_shared(),
            s.method() == Method::Bvh,
            "{}",
            method.name()
        );
        let plain = Scene::new(merged.clone(), method).unwrap();
        for cam in views(&merged, 40) {
            let got = s.render(&cam, &opts).unwrap().image;
            let want = plain.render(&cam, &opts).unwrap().image;
            assert_eq!(got.depth, want.depth, "{}", method.name());
            assert_eq!(got.triangle_id, want.triangle_id, "{}", method.name());
            if method.is_exact() {
                let oracle = naive.render(&cam, &opts).unwrap().image;
                assert_eq!(got.triangle_id, oracle.triangle_id, "{}", method.name());
            }
        }
    }
}

#[test]
fn a_real_mesh_placed_five_times_renders_like_the_merged_mesh() {
    let Some(dir) = shared_meshes_dir() else {
        return;
    };
    let bunny = Arc::new(
        depthray::io::load(&dir.join("bun_zipper.ply"))
            .unwrap()
            .mesh,
    );
    let items = (0..5)
        .map(|k| {
            let t = [0.12 * k as f64, 0.01 * k as f64, -0.05 * k as f64];
            inst(
                &bunny,
                placed(k % 3, 37.0 * k as f64, 1.0 + 0.3 * k as f64, t),
            )
        })
        .collect();
    let instances = Instances::new(items).unwrap();
    // The merged `bvh` is bit for bit `naive` (methods_conformance); it is the oracle here.
    assert!(assert_like_merged(&instances, Method::Bvh, 96) > 10_000);
}

/// Every shared mesh, three rotated and scaled instances (two overlapping), small views.
#[test]
fn every_shared_mesh_placed_thrice_renders_like_the_merged_mesh() {
    for path in depthray::test_util::shared_mesh_files() {
        let mesh = Arc::new(depthray::io::load(&path).unwrap().mesh);
        let Some((lo, hi)) = mesh.world_bounds() else {
            continue;
        };
        let side = (hi - lo).x.max((hi - lo).y).max((hi - lo).z);
        let items = vec![
            inst(&mesh, Transform::IDENTITY),
            inst(&mesh, placed(1, 41.0, 0.8, [0.3 * side, 0.1 * side, 0.0])),
            inst(
                &mesh,
                placed(0, -17.0, 1.1, [-0.2 * side, 0.0, 0.25 * side]),
            ),
        ];
        let instances = Instances::new(items).unwrap();
        let hits = assert_like_merged(&instances, Method::Bvh, 40);
        assert!(hits > 500, "{}: {hits}", path.display());
    }
}

/// Two million instances of a tetrahedron: built and rendered with bounded memory, the view
/// of a corner equal to the merged mesh of the instances it sees; past the limit, an error
/// naming it.
#[test]
fn two_million_instances_have_bounded_memory_and_a_limit() {
    let tet = Arc::new(
        Mesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [0.4, 0.0, 0.0],
                [0.0, 0.4, 0.0],
                [0.0, 0.0, 0.4],
            ],
            vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        )
        .unwrap(),
    );
    let n = 126usize;
    let at = |k: usize| [(k % n) as f64, ((k / n) % n) as f64, (k / (n * n)) as f64];
    let all: Vec<Instance> = (0..n * n * n)
        .map(|k| {
            let [x, y, z] = at(k);
            inst(&tet, placed(2, (k % 7) as f64 * 10.0, 1.0, [x, y, z]))
        })
        .collect();
    assert!(all.len() > 2_000_000);
    let seen: Vec<usize> = (0..all.len())
        .filter(|&k| at(k)[0] < 4.0 && at(k)[1] < 4.0)
        .collect();
    let small = Instances::new(seen.iter().map(|&k| all[k].clone()).collect()).unwrap();
    let big =
        InstancedScene::new(Instances::new(all).unwrap(), Method::Bvh, Plan::default()).unwrap();
    let (merged, _) = small.merged().unwrap();
    assert!(merged.frame().is_identity());
    // Orthographic, looking down -z at the corner x, y in [0, 3]; instances up to 3 reach in
    // (rotated), those from 4 on do not.
    let pose = depthray::test_util::look([1.5, 1.5, 200.0], [1.5, 1.5, 0.0]);
    let k = depthray::Intrinsics {
        fx: 16.0,
        fy: 16.0,
        cx: 24.0,
        cy: 24.0,
    };
    let cam = Camera::new(48, 48, Projection::Orthographic, k, pose).unwrap();
    let opts = RenderOptions::default();
    let got = big.render_full(&cam, &opts, &Default::default()).unwrap();
    let want = Scene::new(merged, Method::Naive)
        .unwrap()
        .render(&cam, &opts)
        .unwrap()
        .image;
    let mut ids = want.triangle_id.clone();
    let small_instance = InstancedScene::new(small, Method::Naive, Plan::default())
        .unwrap()
        .map
        .split(&mut ids);
    assert!(got.image.hit_count() > 100, "{}", got.image.hit_count());
    assert_eq!(got.image.depth, want.depth);
    assert_eq!(got.image.triangle_id, ids);
    let mapped: Vec<i32> = small_instance
        .iter()
        .map(|&k| if k < 0 { -1 } else { seen[k as usize] as i32 })
        .collect();
    assert_eq!(got.instance_id, mapped);
    let e = check_instance_count(MAX_INSTANCES + 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&MAX_INSTANCES.to_string()), "{e}");
    assert!(check_instance_count(MAX_INSTANCES).is_ok());
}

/// A projecting method refuses a merge over the limit, by name; `bvh` and `auto` take it.
#[test]
fn projecting_methods_refuse_a_merge_over_the_limit() {
    let tris = depthray::instances::MAX_MERGED_TRIANGLES / 64 + 1;
    // A strip of `tris` triangles, placed 64 times.
    let many = Arc::new(
        Mesh::new(
            (0..tris + 2)
                .map(|i| [i as f32 * 1e-3, (i % 2) as f32, 0.0])
                .collect(),
            (0..tris as u32).map(|i| [i, i + 1, i + 2]).collect(),
        )
        .unwrap(),
    );
    let items = (0..64)
        .map(|k| inst(&many, Transform::translation(k as f64 * 2.0, 0.0, 0.0)))
        .collect();
    let instances = Instances::new(items).unwrap();
    let e = InstancedScene::new(instances.clone(), Method::Raster, Plan::default())
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("raster") && e.contains("bvh"), "{e}");
    assert!(
        e.contains(&depthray::instances::MAX_MERGED_TRIANGLES.to_string()),
        "{e}"
    );
    let auto = InstancedScene::new(instances, Method::Auto, Plan::default()).unwrap();
    assert!(auto.is_shared());
}

/// A panoramic camera renders a shared scene through its ray queries: the merged
/// scene's image; a pinhole-only method refuses it by name.
#[test]
fn panoramic_cameras_render_shared_scenes_like_the_merged_mesh() {
    let sphere = Arc::new(perturbed_icosphere(2, 0.5, 0.1));
    let items = (0..4)
        .map(|k| {
            inst(
                &sphere,
                placed(
                    k % 3,
                    30.0 * k as f64,
                    0.8,
                    [2.0 * k as f64 - 3.0, 0.0, 2.0],
                ),
            )
        })
        .collect();
    let instances = Instances::new(items).unwrap();
    let (merged, _) = instances.merged().unwrap();
    let pose = depthray::test_util::look([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let cam = Camera::equirectangular(96, 24, [-120.0, 120.0], [-30.0, 30.0], pose).unwrap();
    let opts = RenderOptions {
        depth: DepthKind::Distance,
        ..Default::default()
    };
    let shared = InstancedScene::new(instances.clone(), Method::Bvh, Plan::default()).unwrap();
    assert!(shared.is_shared());
    let got = shared.render(&cam, &opts).unwrap().image;
    let want = Scene::new(merged.clone(), Method::Bvh)
        .unwrap()
        .render(&cam, &opts)
        .unwrap()
        .image;
    assert!(got.hit_count() > 50);
    assert_eq!(got.depth, want.depth);
    assert_eq!(got.triangle_id, want.triangle_id);
    let raster = InstancedScene::new(instances, Method::Raster, Plan::default()).unwrap();
    let e = raster.render(&cam, &opts).unwrap_err().to_string();
    assert!(e.contains("raster") && e.contains("pinhole"), "{e}");
}

/// Ray queries on a shared scene answer as the merged mesh's (nearest hit with `t`, id,
/// barycentrics and normal bit for bit; occlusion within intervals; hit counts; inside tests),
/// and a clipped view renders like the merged scene's, all without making the merged mesh.
#[test]
fn ray_queries_on_shared_scenes_equal_the_merged_mesh_without_merging() {
    let sphere = Arc::new(perturbed_icosphere(2, 0.5, 0.15));
    let cube = Arc::new(unit_cube());
    let near = vec![
        inst(&sphere, Transform::IDENTITY),
        inst(&cube, placed(1, 30.0, 0.7, [1.2, 0.1, -0.3])),
        inst(&sphere, placed(0, 75.0, 1.3, [-1.0, 0.4, 0.2])),
        inst(&sphere, Transform::IDENTITY),
        inst(&cube, placed(2, 10.0, -0.4, [0.0, 0.8, 0.3])),
    ];
    let far = (0..3)
        .map(|k| {
            inst(
                &cube,
                placed(
                    k % 3,
                    25.0 * k as f64,
                    1e-3,
                    [3e4 + k as f64 * 2e-3, 0.0, 1e4],
                ),
            )
        })
        .collect();
    for items in [near, far] {
        let instances = Instances::new(items).unwrap();
        let (merged, _) = instances.merged().unwrap();
        let shared = InstancedScene::new(instances, Method::Bvh, Plan::default()).unwrap();
        assert!(shared.is_shared());
        let want = depthray::query::RayQuery::new(merged.clone());
        let got = shared.ray_query().unwrap();
        let (lo, hi) = merged.world_bounds().unwrap();
        let c = (lo + hi) * 0.5;
        let r = (hi - lo).length();
        let h = |k: u64| depthray::test_util::hash01(k);
        let in_box = |x: f64, y: f64, z: f64| {
            DVec3::new(
                lo.x + (hi.x - lo.x) * x,
                lo.y + (hi.y - lo.y) * y,
                lo.z + (hi.z - lo.z) * z,
            )
        };
        let mut origins = Vec::new();
        let mut dirs = Vec::new();
        for k in 0..4000u64 {
            let s = DVec3::new(h(6 * k) - 0.5, h(6 * k + 1) - 0.5, h(6 * k + 2) - 0.5);
            let target = in_box(h(6 * k + 3), h(6 * k + 4), h(6 * k + 5));
            // Half from a sphere around the scene, half from inside its box.
            let o = if k % 2 == 0 {
                c + s.normalized() * r
            } else {
                in_box(h(6 * k + 5), h(6 * k + 3), h(6 * k + 4))
            };
            origins.push(o.to_array());
            dirs.push((target - o).to_array());
        }
        let inf = f64::INFINITY;
        let a = got.cast(&origins, &dirs, 0.0, inf).unwrap();
        let e = want.cast(&origins, &dirs, 0.0, inf).unwrap();
        assert_eq!(a.triangle, e.triangle);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.t), bits(&e.t));
        assert_eq!(format!("{:?}", a.uv), format!("{:?}", e.uv));
        assert_eq!(format!("{:?}", a.normal), format!("{:?}", e.normal));
        let hit = a.triangle.iter().filter(|&&t| t >= 0).count();
        assert!(hit > 1000, "{hit} hits");
        // An interval that cuts every scene in two: the far part only.
        let mid =
            a.t.iter()
                .filter(|t| t.is_finite())
                .fold(0.0f64, |m, &t| m.max(t as f64))
                / 2.0;
        let a2 = got.cast(&origins, &dirs, mid, inf).unwrap();
        let e2 = want.cast(&origins, &dirs, mid, inf).unwrap();
        assert_eq!((bits(&a2.t), a2.triangle), (bits(&e2.t), e2.triangle));
        for t_max in [mid, inf] {
            assert_eq!(
                got.occluded(&origins, &dirs, 0.0, t_max).unwrap(),
                want.occluded(&origins, &dirs, 0.0, t_max).unwrap()
            );
        }
        let counts = got.count_intersections(&origins, &dirs).unwrap();
        assert_eq!(counts, want.count_intersections(&origins, &dirs).unwrap());
        assert!(counts.iter().any(|&n| n >= 4));
        assert_eq!(
            got.contains(&origins).unwrap(),
            want.contains(&origins).unwrap()
        );
        // A clipped view goes through the same queries.
        let cam = views(&merged, 32)[0].with_clip(0.0, r * 0.9).unwrap();
        let opts = RenderOptions::default();
        let img = shared.render(&cam, &opts).unwrap().image;
        let expect = Scene::new(merged.clone(), Method::Naive)
            .unwrap()
            .render(&cam, &opts)
            .unwrap()
            .image;
        assert_eq!(bits(&img.depth), bits(&expect.depth));
        assert_eq!(img.triangle_id, expect.triangle_id);
        assert!(!shared.has_merged(), "a ray query made the merged mesh");
    }
}
