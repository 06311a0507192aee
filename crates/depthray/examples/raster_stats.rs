//! Times `raster` per view (20 `fibonacci` views at 256², one `front` view at 1024²) and checks
//! it against `naive` on sampled rows while it times; with `--bvh`, times the `bvh` method on
//! the same cameras in the same run (its build not counted: the scene is prepared first), the
//! two renders interleaved so that both see the same load on a shared machine.
//!
//! `cargo run --release --example raster_stats -- MESH [--views N] [--big SIZE] [--reps R]
//! [--bvh] [--no-check] [--clusters]` (`--views 0`: the big view only; without MESH: the shared Bunny, or an icosphere when the shared
//! meshes are absent). Each time is the best of R (default 3) renders after a warm-up render,
//! on all cores (rayon's pool; `RAYON_NUM_THREADS=1` for one); the best CPU time (all
//! threads of the process, Linux) is printed beside it — at one thread, the robust figure on a
//! loaded machine.

use std::sync::Arc;
use std::time::Instant;

use depthray::methods::raster::CLUSTER_MIN_VIEWS;
use depthray::test_util::{icosphere, shared_meshes_dir};
use depthray::views::ViewPreset;
use depthray::{Camera, Mesh, Method, Projection, RenderOptions, Scene};

/// Naive ray–triangle tests per checked view: rows are sampled to stay near this.
const NAIVE_BUDGET: f64 = 2e8;

/// CPU seconds of this process so far (every thread; Linux only, else 0): on a loaded
/// machine a render's CPU time (at one thread) says more than its wall time.
fn cpu_s() -> f64 {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            sec: i64,
            nsec: i64,
        }
        extern "C" {
            fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
        }
        const CLOCK_PROCESS_CPUTIME_ID: i32 = 2;
        let mut ts = Timespec { sec: 0, nsec: 0 };
        // SAFETY: `ts` is a valid `struct timespec` (64-bit Linux layout) to write into.
        if unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return ts.sec as f64 + ts.nsec as f64 * 1e-9;
        }
    }
    0.0
}

/// Best wall and best CPU seconds of one method's renders.
#[derive(Clone, Copy)]
struct Best {
    wall: f64,
    cpu: f64,
}

impl Best {
    const NONE: Best = Best {
        wall: f64::INFINITY,
        cpu: f64::INFINITY,
    };

    fn time<T>(&mut self, f: impl FnOnce() -> T) -> (T, f64) {
        let (c, t) = (cpu_s(), Instant::now());
        let r = f();
        let wall = t.elapsed().as_secs_f64();
        self.wall = self.wall.min(wall);
        self.cpu = self.cpu.min(cpu_s() - c);
        (r, wall)
    }

    fn ms(&self) -> String {
        format!("{:7.2} ms (cpu {:7.2})", self.wall * 1e3, self.cpu * 1e3)
    }
}

/// Best of `reps` renders of `cam` (after a warm-up) by `scene`, with the statistics of its
/// fastest render, and by `other` interleaved with it when given.
fn best_of(
    scene: &Scene,
    other: Option<&Scene>,
    cam: &Camera,
    reps: usize,
) -> (Best, depthray::Stats, Best) {
    let opts = RenderOptions {
        stats: true,
        ..Default::default()
    };
    scene.render(cam, &opts).unwrap(); // warm-up
    if let Some(o) = other {
        o.render(cam, &opts).unwrap();
    }
    let (mut a, mut b) = (Best::NONE, Best::NONE);
    let mut stats = depthray::Stats::default();
    for _ in 0..reps {
        let before = a.wall;
        let (r, _) = a.time(|| scene.render(cam, &opts).unwrap());
        if a.wall < before {
            stats = r.stats;
        }
        if let Some(o) = other {
            b.time(|| std::hint::black_box(o.render(cam, &opts).unwrap()));
        }
    }
    (a, stats, b)
}

/// Pixels (on naive's sampled rows) where raster's triangle differs, and pixels compared.
fn check(mesh: &Arc<Mesh>, raster: &Scene, cam: &Camera) -> (usize, usize, u32) {
    let pixels = cam.num_pixels() as f64;
    let stride = ((mesh.num_triangles() as f64 * pixels / NAIVE_BUDGET).ceil() as u32)
        .clamp(1, cam.height.max(1));
    let opts = RenderOptions {
        row_stride: stride,
        ..Default::default()
    };
    let naive = Scene::new(mesh.clone(), Method::Naive).unwrap();
    let a = naive.render(cam, &opts).unwrap().image;
    let b = raster.render(cam, &opts).unwrap().image;
    let w = cam.width as usize;
    let (mut diff, mut compared) = (0, 0);
    for v in (0..cam.height as usize).step_by(stride as usize) {
        for i in v * w..(v + 1) * w {
            compared += 1;
            if a.triangle_id[i] != b.triangle_id[i] {
                diff += 1;
            } else {
                assert_eq!(a.depth[i].to_bits(), b.depth[i].to_bits(), "depth at {i}");
            }
        }
    }
    (diff, compared, stride)
}

/// `; bvh X ms` when bvh was timed.
fn bvh_ms(timed: bool, b: Best) -> String {
    if timed {
        format!("; bvh {}", b.ms())
    } else {
        String::new()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut views = 20usize;
    let mut big = 1024u32;
    let mut path = None;
    let mut verify = true;
    let mut reps = 3usize;
    let mut with_bvh = false;
    let mut clusters = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--views" => views = it.next().and_then(|s| s.parse().ok()).expect("--views N"),
            "--big" => big = it.next().and_then(|s| s.parse().ok()).expect("--big SIZE"),
            "--reps" => reps = it.next().and_then(|s| s.parse().ok()).expect("--reps R"),
            "--bvh" => with_bvh = true,
            "--no-check" => verify = false,
            "--clusters" => clusters = true,
            p => path = Some(std::path::PathBuf::from(p)),
        }
    }
    let path = path.or_else(|| shared_meshes_dir().map(|d| d.join("bun_zipper.ply")));
    let (name, mesh) = match path {
        Some(p) if p.exists() => {
            let t = Instant::now();
            let m = depthray::io::load(&p).expect("load mesh").mesh;
            eprintln!(
                "loaded {} in {:.2} s",
                p.display(),
                t.elapsed().as_secs_f64()
            );
            (p.file_name().unwrap().to_string_lossy().to_string(), m)
        }
        _ => ("icosphere(5)".to_string(), icosphere(5, 1.0)),
    };
    let mesh = Arc::new(mesh);
    println!(
        "{name}: {} triangles, {} threads, SIMD {}",
        mesh.num_triangles(),
        rayon::current_num_threads(),
        depthray::simd::level().name()
    );
    // `--clusters`: a scene planned for many views, so that it is made with the cluster order
    // (used by the views with as many pixel centres as triangles).
    let plan = depthray::methods::auto::Plan {
        views: if clusters { usize::MAX } else { 1 },
        width: big,
        height: big,
    };
    let raster = Scene::with_plan(mesh.clone(), Method::Raster, &plan).unwrap();
    // What a scene that uses clusters pays once (best of 3).
    let order_ms = (0..3)
        .map(|_| {
            let t = Instant::now();
            let o = depthray::methods::raster::cluster::Order::new(&mesh);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            drop(o);
            ms
        })
        .fold(f64::INFINITY, f64::min);
    println!(
        "cluster order (once per scene of {CLUSTER_MIN_VIEWS}+ large views): {order_ms:.1} ms"
    );
    let bvh = with_bvh.then(|| Scene::new(mesh.clone(), Method::Bvh).unwrap());

    // `--views 0`: only the big view.
    let cams = if views == 0 {
        Vec::new()
    } else {
        ViewPreset::Fibonacci(views)
            .cameras(&mesh, 256, 256, Projection::Perspective, 40.0)
            .unwrap()
    };
    let (mut sum, mut bvh_sum) = (
        Best {
            wall: 0.0,
            cpu: 0.0,
        },
        Best {
            wall: 0.0,
            cpu: 0.0,
        },
    );
    let mut worst: f64 = 0.0;
    for (k, view) in cams.iter().enumerate() {
        let (s, st, b) = best_of(&raster, bvh.as_ref(), &view.camera, reps);
        sum.wall += s.wall;
        sum.cpu += s.cpu;
        bvh_sum.wall += b.wall;
        bvh_sum.cpu += b.cpu;
        worst = worst.max(s.wall);
        println!(
            "256² {:9} {} (prepare {:6.2} ms, trace {:6.2} ms) covered {:6}{}",
            view.name,
            s.ms(),
            st.prepare_s * 1e3,
            st.trace_s * 1e3,
            st.fragments,
            bvh_ms(bvh.is_some(), b)
        );
        if k == 0 && verify {
            let (diff, compared, stride) = check(&mesh, &raster, &view.camera);
            println!(
                "     vs naive (every {stride}. row): {diff} of {compared} pixels differ (ties)"
            );
        }
    }
    if !cams.is_empty() {
        let n = cams.len() as f64;
        let mean = |b: Best| Best {
            wall: b.wall / n,
            cpu: b.cpu / n,
        };
        println!(
            "256² mean {} per view, worst {:.2} ms ({} views){}",
            mean(sum).ms(),
            worst * 1e3,
            cams.len(),
            bvh_ms(bvh.is_some(), mean(bvh_sum))
        );
    }

    let cam = ViewPreset::Front
        .cameras(&mesh, big, big, Projection::Perspective, 40.0)
        .unwrap()
        .remove(0)
        .camera;
    let (s, st, b) = best_of(&raster, bvh.as_ref(), &cam, reps);
    println!(
        "{big}² front {} (prepare {:6.2} ms, trace {:6.2} ms) covered {}{}",
        s.ms(),
        st.prepare_s * 1e3,
        st.trace_s * 1e3,
        st.fragments,
        bvh_ms(bvh.is_some(), b)
    );
    if verify {
        let (diff, compared, stride) = check(&mesh, &raster, &cam);
        println!("     vs naive (every {stride}. row): {diff} of {compared} pixels differ (ties)");
    }
}
