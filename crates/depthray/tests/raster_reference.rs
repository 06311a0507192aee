//! `raster` output pinned bit for bit: hashes of depth and id buffers of views of Spot, the
//! Bunny and the Dragon, at 1 and 2 threads, against hashes saved from the first (unoptimised)
//! implementation (commit b43efc1). Speed work on `raster` must not change a single pixel.
//!
//! `DEPTHRAY_RASTER_PRINT=1 cargo test --test raster_reference -- --nocapture` prints the
//! current hashes. Views of meshes that are absent (shared meshes) are skipped.

use std::path::PathBuf;
use std::sync::Arc;

use depthray::geom::DVec3;
use depthray::methods::auto::Plan;
use depthray::methods::raster::CLUSTER_MIN_VIEWS;
use depthray::test_util::shared_meshes_dir;
use depthray::views::ViewPreset;
use depthray::{Camera, DepthKind, Mesh, Method, Pose, Projection, RenderOptions, Scene};

/// (case, hash) saved from commit b43efc1.
const REFERENCE: &[(&str, u64)] = &[
    ("spot fib0 256 persp", 0xe8994e53ee3966af),
    ("spot fib1 256 persp", 0x403c54010591cb6f),
    ("spot fib2 256 persp", 0x2dc53723ac68fe74),
    ("spot fib3 256 persp", 0x48d4f1c7dff4d943),
    ("spot fib4 256 persp", 0xdab86a6fadfce98f),
    ("spot fib5 256 persp", 0x12c102635e0b7932),
    ("spot front 1024 persp", 0x1b8fc207320e65dd),
    ("spot front 1024 stride3", 0x6f35612059594c7a),
    ("spot fib0 300x170 ortho", 0xea3afaa5ab627fb8),
    ("spot fib1 300x170 ortho", 0xb6431a957dcfa19b),
    ("spot inside0 257x199", 0xa9ad1bd6c9e05e1d),
    ("spot inside1 257x199", 0x1129236171e5d008),
    ("bunny fib0 256 persp", 0x4230e4b5d1f4cdf2),
    ("bunny fib1 256 persp", 0xfef1294aa67fa172),
    ("bunny fib2 256 persp", 0x41fdd90e34859a41),
    ("bunny fib3 256 persp", 0x062ca0732c77c225),
    ("bunny fib4 256 persp", 0x2e30a3743ba60026),
    ("bunny fib5 256 persp", 0x64757dcb23b0b20d),
    ("bunny front 1024 persp", 0xa86e7d198b46b0df),
    ("bunny front 1024 stride3", 0x74952a10f9f7ec8d),
    ("bunny fib0 300x170 ortho", 0xa8d9e1012f036ff6),
    ("bunny fib1 300x170 ortho", 0xd132148231e6ceed),
    ("bunny inside0 257x199", 0x276f24dbb4efac25),
    ("bunny inside1 257x199", 0xcbd25093b1362120),
    ("dragon fib0 256 persp", 0xd52a1a317a7af54d),
    ("dragon fib1 256 persp", 0xed488d2c7dd5b475),
    ("dragon fib2 256 persp", 0xab61d06e9c593c66),
    ("dragon front 512 persp", 0xed053e0954840183),
    ("dragon front 512 stride3", 0x3a227a5473e254f8),
    ("dragon fib0 300x170 ortho", 0x5e4b1e007b5388e6),
    ("dragon fib1 300x170 ortho", 0xd58132b8e8eb78a9),
    ("dragon inside0 257x199", 0x2da031a73fa6175e),
    ("dragon inside1 257x199", 0xb5e8a3925a6d7b19),
];

fn hash_image(img: &depthray::DepthImage) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for (d, i) in img.depth.iter().zip(&img.triangle_id) {
        for x in [d.to_bits() as u64, *i as u32 as u64] {
            h ^= x;
            h = h.wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

fn load(path: PathBuf) -> Option<Arc<Mesh>> {
    path.exists()
        .then(|| Arc::new(depthray::io::load(&path).expect("load mesh").mesh))
}

/// Every case: name, mesh, camera, options.
fn cases() -> Vec<(String, Arc<Mesh>, Camera, RenderOptions)> {
    let mut meshes = Vec::new();
    let spot =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../python/depthray/data/spot.obj.gz");
    if let Some(m) = load(spot) {
        meshes.push(("spot", m, true));
    }
    if let Some(dir) = shared_meshes_dir() {
        if let Some(m) = load(dir.join("bun_zipper.ply")) {
            meshes.push(("bunny", m, true));
        }
        if let Some(m) = load(dir.join("dragon_vrip.ply.gz")) {
            meshes.push(("dragon", m, false));
        }
    }
    let mut out = Vec::new();
    let opts = |depth, row_stride| RenderOptions {
        depth,
        row_stride,
        ..Default::default()
    };
    for (name, mesh, full) in meshes {
        let n = if full { 6 } else { 3 };
        for (k, view) in ViewPreset::Fibonacci(n)
            .cameras(&mesh, 256, 256, Projection::Perspective, 40.0)
            .unwrap()
            .into_iter()
            .enumerate()
        {
            let depth = if k % 2 == 0 {
                DepthKind::Z
            } else {
                DepthKind::Distance
            };
            out.push((
                format!("{name} fib{k} 256 persp"),
                mesh.clone(),
                view.camera,
                opts(depth, 1),
            ));
        }
        let big = if full { 1024 } else { 512 };
        let front = ViewPreset::Front
            .cameras(&mesh, big, big, Projection::Perspective, 40.0)
            .unwrap()
            .remove(0)
            .camera;
        out.push((
            format!("{name} front {big} persp"),
            mesh.clone(),
            front,
            opts(DepthKind::Z, 1),
        ));
        out.push((
            format!("{name} front {big} stride3"),
            mesh.clone(),
            front,
            opts(DepthKind::Z, 3),
        ));
        for (k, view) in ViewPreset::Fibonacci(2)
            .cameras(&mesh, 300, 170, Projection::Orthographic, 40.0)
            .unwrap()
            .into_iter()
            .enumerate()
        {
            out.push((
                format!("{name} fib{k} 300x170 ortho"),
                mesh.clone(),
                view.camera,
                opts(DepthKind::Distance, 1),
            ));
        }
        // Close up, from inside the bounding box: near-plane and guard-band clipping.
        let b = mesh.bounds();
        let (lo, hi) = (b.min.as_f64(), b.max.as_f64());
        let c = (lo + hi) * 0.5;
        let d = hi - lo;
        for (k, eye) in [c, c + DVec3::new(d.x * 0.4, d.y * 0.1, d.z * 0.45)]
            .into_iter()
            .enumerate()
        {
            let pose = Pose::look_at(eye, lo, DVec3::new(0.0, 1.0, 0.0)).unwrap();
            let cam = Camera::perspective_fov(257, 199, 100.0, pose).unwrap();
            out.push((
                format!("{name} inside{k} 257x199"),
                mesh.clone(),
                cam,
                opts(DepthKind::Distance, 1),
            ));
        }
    }
    out
}

fn hashes(threads: usize) -> Vec<(String, u64)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        // Per mesh, a scene made for one view, and one made for many large views (with the
        // cluster order from the start, used by every view with as many pixel centres as
        // triangles): the same bits from both.
        let mut scenes: Vec<(usize, Scene, Scene)> = Vec::new();
        let many = Plan {
            views: CLUSTER_MIN_VIEWS,
            width: 4096,
            height: 4096,
        };
        cases()
            .into_iter()
            .map(|(name, mesh, cam, opts)| {
                let key = Arc::as_ptr(&mesh) as usize;
                if !scenes.iter().any(|s| s.0 == key) {
                    let one = Scene::new(mesh.clone(), Method::Raster).unwrap();
                    let planned = Scene::with_plan(mesh, Method::Raster, &many).unwrap();
                    scenes.push((key, one, planned));
                }
                let (_, one, planned) = scenes.iter().find(|s| s.0 == key).unwrap();
                // Twice: the second render reuses the scratch buffers of the first.
                let a = hash_image(&one.render(&cam, &opts).unwrap().image);
                let b = hash_image(&one.render(&cam, &opts).unwrap().image);
                assert_eq!(a, b, "{name}: second render differs");
                let c = hash_image(&planned.render(&cam, &opts).unwrap().image);
                assert_eq!(a, c, "{name}: the scene planned for many views differs");
                (name, a)
            })
            .collect()
    })
}

#[test]
fn raster_images_match_the_saved_reference_at_1_and_2_threads() {
    for threads in [1, 2] {
        let got = hashes(threads);
        if std::env::var_os("DEPTHRAY_RASTER_PRINT").is_some() {
            for (name, h) in &got {
                println!("    (\"{name}\", 0x{h:016x}),");
            }
        }
        for (name, h) in &got {
            let want = REFERENCE.iter().find(|r| r.0 == name.as_str());
            let want = want.unwrap_or_else(|| panic!("no reference for {name}")).1;
            assert_eq!(
                *h, want,
                "{name} at {threads} threads: 0x{h:016x} != 0x{want:016x}"
            );
        }
    }
}
