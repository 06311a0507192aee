//! `Scene::render_many` renders every view bit for bit as `Scene::render` renders it alone,
//! for every method, on generated and real meshes, with cameras of mixed poses and
//! projections in one call; and refuses bad input with a clear error.

use std::sync::Arc;

use depthray::test_util::{
    cameras_inside, icosphere, look, perturbed_icosphere, shared_meshes_dir,
};
use depthray::views::ViewPreset;
use depthray::{Camera, DepthKind, Mesh, Method, Projection, RenderOptions, Scene};

/// Cameras of one size: fibonacci views in both projections, a close front view, and views
/// from inside the mesh (clipped by the near plane), interleaved so that one pass mixes them.
fn cameras(mesh: &Mesh, w: u32, h: u32) -> Vec<Camera> {
    let mut per = Vec::new();
    for projection in [Projection::Perspective, Projection::Orthographic] {
        let views = ViewPreset::Fibonacci(6)
            .cameras(mesh, w, h, projection, 40.0)
            .unwrap();
        per.push(views.into_iter().map(|v| v.camera).collect::<Vec<_>>());
    }
    let b = mesh.bounding_sphere().unwrap();
    let c = b.center;
    let eye = [
        c.x + 0.3 * b.radius,
        c.y + 0.4 * b.radius,
        c.z + 1.2 * b.radius,
    ];
    per.push(vec![Camera::perspective_fov(
        w,
        h,
        60.0,
        look(eye, c.to_array()),
    )
    .unwrap()]);
    let inside: Vec<Camera> = cameras_inside(w, h, 100.0)
        .into_iter()
        .take(2)
        .map(|mut cam| {
            cam.pose.center = cam.pose.center * b.radius + c;
            cam
        })
        .collect();
    per.push(inside);
    let mut out = Vec::new();
    for k in 0.. {
        let before = out.len();
        out.extend(per.iter().filter_map(|p| p.get(k)).copied());
        if out.len() == before {
            break;
        }
    }
    out
}

fn bits(d: &[f32]) -> Vec<u32> {
    d.iter().map(|x| x.to_bits()).collect()
}

/// Every view of `render_many` equals `render` of its camera alone, for each method given.
fn assert_many_is_each(name: &str, mesh: Arc<Mesh>, methods: &[Method], w: u32, h: u32) {
    let cams = cameras(&mesh, w, h);
    assert!(cams.len() > 8, "{name}: {} cameras", cams.len());
    for &method in methods {
        let scene = Scene::new(mesh.clone(), method).unwrap();
        for (depth, row_stride) in [(DepthKind::Z, 1), (DepthKind::Distance, 3)] {
            let opts = RenderOptions {
                depth,
                stats: true,
                row_stride,
            };
            let many = scene.render_many(&cams, &opts).unwrap();
            assert_eq!(many.len(), cams.len());
            let mut hits = 0;
            for (k, (cam, got)) in cams.iter().zip(&many).enumerate() {
                let one = scene.render(cam, &opts).unwrap();
                let what = format!("{name}, {}, {depth:?}, view {k}", method.name());
                assert_eq!(got.image.triangle_id, one.image.triangle_id, "{what}: ids");
                assert_eq!(
                    bits(&got.image.depth),
                    bits(&one.image.depth),
                    "{what}: depths"
                );
                assert_eq!(got.stats.hit_pixels, one.stats.hit_pixels, "{what}");
                hits += got.stats.hit_pixels;
            }
            // (`zbuffer-naive` covers no pixel of triangles smaller than a pixel.)
            let holes = method == Method::ZbufferNaive;
            assert!(holes || hits > 0, "{name}, {}: nothing seen", method.name());
        }
    }
}

#[test]
fn render_many_equals_each_view_alone_on_generated_meshes() {
    // 32x24 px, 81920 triangles: `raster` takes its passes of several views (over 32
    // triangles per pixel, `SHARED_PASS_TRIANGLES_PER_PIXEL`).
    let fine = Arc::new(icosphere(6, 1.0));
    assert_many_is_each("icosphere 6", fine, &Method::ALL, 32, 24);
    let bumpy = Arc::new(perturbed_icosphere(6, 1.0, 0.05));
    assert_many_is_each("perturbed", bumpy, &Method::ALL, 24, 24);
    // Fewer triangles per pixel: one view after the other, in the mesh's order or in cluster
    // order.
    let sphere = Arc::new(icosphere(5, 1.0));
    assert_many_is_each("icosphere 5", sphere.clone(), &Method::ALL, 64, 48);
    assert_many_is_each(
        "icosphere 5, large",
        sphere,
        &[Method::Raster, Method::Auto],
        200,
        160,
    );
    // Far from the origin and tiny: rendered through the mesh's own frame.
    let moved: Vec<[f32; 3]> = icosphere(4, 1.0)
        .positions()
        .iter()
        .map(|p| p.map(|x| x * 1e-2 + 1e3))
        .collect();
    let far = Arc::new(Mesh::new(moved, icosphere(4, 1.0).triangles().to_vec()).unwrap());
    assert_many_is_each(
        "moved",
        far,
        &[Method::Raster, Method::Bvh, Method::Naive],
        12,
        12,
    );
}

#[test]
fn render_many_equals_each_view_alone_on_real_meshes() {
    let Some(dir) = shared_meshes_dir() else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "shared meshes missing"
        );
        return;
    };
    let fast = [Method::Raster, Method::Bvh, Method::Auto];
    let bunny = Arc::new(
        depthray::io::load(&dir.join("bun_zipper.ply"))
            .unwrap()
            .mesh,
    );
    for side in [64, 128] {
        assert_many_is_each("bunny", bunny.clone(), &fast, side, side);
    }
    let dragon = Arc::new(
        depthray::io::load(&dir.join("dragon_vrip.ply.gz"))
            .unwrap()
            .mesh,
    );
    for side in [64, 128, 256] {
        assert_many_is_each("dragon", dragon.clone(), &[Method::Raster], side, side);
    }
}

#[test]
fn render_many_refuses_an_empty_list_and_mixed_sizes() {
    let mesh = Arc::new(icosphere(2, 1.0));
    let scene = Scene::new(mesh.clone(), Method::Raster).unwrap();
    let opts = RenderOptions::default();
    let e = scene.render_many(&[], &opts).unwrap_err().to_string();
    assert!(e.contains("cameras is empty"), "{e}");
    let a = Camera::perspective_fov(32, 32, 40.0, look([0.0, 0.0, 4.0], [0.0; 3])).unwrap();
    let b = Camera::perspective_fov(32, 16, 40.0, look([0.0, 0.0, 4.0], [0.0; 3])).unwrap();
    let e = scene
        .render_many(&[a, a, b], &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cameras[2] is 32x16") && e.contains("32x32"),
        "{e}"
    );
    let zero = RenderOptions {
        row_stride: 0,
        ..Default::default()
    };
    assert!(scene.render_many(&[a], &zero).is_err());
}
