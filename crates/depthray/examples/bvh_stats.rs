//! Build and render statistics of the `bvh` method on one mesh, validated against `naive`.
//!
//! `cargo run --release --example bvh_stats -- MESH [--views N] [--size S] [--big S] [--no-check]
//! [--memory] [--once R]`
//!
//! Prints the build time (best of 5), SAH cost, node/leaf counts, depth; the per-view render
//! time for `fibonacci:N` views at S² and for one view at BIG² (perspective fitted cameras,
//! all threads, one warm-up pass, best of 3); Mrays/s; nodes and triangles per ray; and whether
//! the images equal `naive`'s on a sample of rows. Timings are printed, never asserted.
//!
//! `MESH` is a file, or `grid:T` for the generated wavy height field of about `T` triangles that
//! `benches/large_mesh.py` renders. With `--memory` it prints, instead, the memory of each phase
//! of one build: heap bytes (a counting allocator: peak above the start of the phase, and what
//! is still live after it) and the resident set (VmHWM after resetting it, minus VmRSS before).
//!
//! With `--once R` it builds once and renders the `fibonacci:N` views at S² `R` times each
//! (`bvh` only, no warm-up, no stats pass), then prints the best round's time per view and a
//! digest of the images: the mode for `callgrind --toggle-collect='*band_plain*'` (`R = 1`) and
//! for `perf stat`, and a quick check that a change keeps the images bit for bit.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::sync::Arc;
use std::time::Instant;

use depthray::methods::bvh::{BinaryBvh, Bvh, LANES, WIDTH};
use depthray::views::ViewPreset;
use depthray::{Camera, Mesh, Method, Projection, RenderOptions, Scene};

/// The system allocator, counting live heap bytes and their peak (for `--memory`).
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            grew(l.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            grew(l.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            LIVE.fetch_sub(l.size(), Relaxed);
            grew(new);
        }
        q
    }
}

fn grew(bytes: usize) {
    let now = LIVE.fetch_add(bytes, Relaxed) + bytes;
    PEAK.fetch_max(now, Relaxed);
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// `VmRSS` or `VmHWM` of this process in MB (0 where `/proc` is unavailable).
fn proc_mb(field: &str) -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// Measures `f` as one phase: prints its heap peak above the heap at its start, the heap it
/// leaves live, and its resident-set peak above the resident set at its start.
fn phase<T>(what: &str, f: impl FnOnce() -> T) -> T {
    const MB: f64 = 1024.0 * 1024.0;
    // Linux >= 4.0: writing 5 resets VmHWM to the current resident set.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let rss0 = proc_mb("VmRSS:");
    let live0 = LIVE.load(Relaxed);
    PEAK.store(live0, Relaxed);
    let t = Instant::now();
    let r = f();
    let secs = t.elapsed().as_secs_f64();
    let (peak, live) = (PEAK.load(Relaxed), LIVE.load(Relaxed));
    println!(
        "{what:<28} {secs:7.3} s   heap peak +{:7.1} MB, live after {:+7.1} MB   RSS peak +{:7.1} MB",
        (peak - live0) as f64 / MB,
        (live as f64 - live0 as f64) / MB,
        proc_mb("VmHWM:") - rss0
    );
    r
}

/// The wavy height field of `benches/large_mesh.py`: an n x n vertex grid, 2 (n - 1)^2
/// triangles, at least `triangles`.
fn grid_mesh(triangles: usize) -> Mesh {
    let n = ((triangles as f64 / 2.0).sqrt().ceil() as usize + 1).max(2);
    let at = |i: usize| -1.0 + 2.0 * i as f32 / (n - 1) as f32;
    let mut p = Vec::with_capacity(n * n);
    for r in 0..n {
        for c in 0..n {
            let (x, y) = (at(c), at(r));
            let z = 0.1 * (9.0 * x).sin() * (7.0 * y).cos() + 0.05 * (31.0 * x * y).sin();
            p.push([x, y, z]);
        }
    }
    let quads = (0..n - 1).flat_map(|r| (0..n - 1).map(move |c| (r * n + c) as u32));
    let n32 = n as u32;
    let mut t: Vec<[u32; 3]> = quads.clone().map(|i| [i, i + 1, i + n32 + 1]).collect();
    t.extend(quads.map(|i| [i, i + n32 + 1, i + n32]));
    Mesh::new(p, t).unwrap()
}

/// FNV-1a over the wide nodes and leaf triangles: equal digests mean the same tree, bit for bit.
fn digest(bvh: &Bvh) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |w: u32| {
        for b in w.to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for n in &bvh.nodes {
        n.lo.iter()
            .chain(&n.hi)
            .flatten()
            .for_each(|v| eat(v.to_bits()));
        n.child.iter().for_each(|&c| eat(c));
    }
    for t in &bvh.tris {
        t.p.iter().for_each(|v| eat(v.to_bits()));
        eat(t.index);
    }
    h
}

/// `--memory`: the phases of one build (after a warm-up build, so the thread pool exists).
fn memory(mesh: &Mesh) {
    drop(Bvh::build(mesh));
    println!("memory of one build (warm thread pool):");
    let bin = phase("binary tree (BinaryBvh)", || BinaryBvh::build(mesh));
    let bvh = phase("flatten + leaf triangles", || Bvh::from_binary(mesh, bin));
    drop(bvh);
    let bvh = phase("Bvh::build (all phases)", || Bvh::build(mesh));
    println!("tree digest {:016x}", digest(&bvh));
    println!(
        "final: {} wide nodes ({:.1} MB), {} leaf triangles ({:.1} MB)",
        bvh.nodes.len(),
        (bvh.nodes.capacity() * std::mem::size_of_val(&bvh.nodes[0])) as f64 / 1048576.0,
        bvh.tris.len(),
        (bvh.tris.capacity() * std::mem::size_of_val(&bvh.tris[0])) as f64 / 1048576.0,
    );
}

fn arg(args: &[String], name: &str, default: u32) -> u32 {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("an integer"))
        .unwrap_or(default)
}

/// CPU seconds used by this process so far (user + system, from `/proc/self/stat`; 0 where
/// that is unavailable): with other jobs on the machine, wall time alone says little.
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Best-of-3 seconds per view over `cams` (after one warm-up pass).
fn time_views(scene: &Scene, cams: &[Camera]) -> f64 {
    let opts = RenderOptions::default();
    for c in cams {
        scene.render(c, &opts).unwrap();
    }
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for c in cams {
            std::hint::black_box(scene.render(c, &opts).unwrap());
        }
        best = best.min(t.elapsed().as_secs_f64() / cams.len() as f64);
    }
    best
}

/// Pixels differing from `naive` on every `stride`-th row, over all `cams`.
fn check(scene: &Scene, naive: &Scene, cams: &[Camera], stride: u32) -> (usize, usize) {
    let (mut bad, mut compared) = (0, 0);
    for c in cams {
        let sampled = RenderOptions {
            row_stride: stride,
            ..Default::default()
        };
        let a = scene.render(c, &RenderOptions::default()).unwrap().image;
        let b = naive.render(c, &sampled).unwrap().image;
        let w = c.width as usize;
        for v in (0..c.height as usize).step_by(stride as usize) {
            for i in v * w..(v + 1) * w {
                compared += 1;
                if a.triangle_id[i] != b.triangle_id[i]
                    || a.depth[i].to_bits() != b.depth[i].to_bits()
                {
                    bad += 1;
                }
            }
        }
    }
    (bad, compared)
}

/// `--once R`: the `fibonacci:views` views at `size`², rendered `rounds` times each.
fn once(mesh: &Arc<Mesh>, views: u32, size: u32, rounds: u32) {
    let scene = Scene::new(mesh.clone(), Method::Bvh).unwrap();
    let cams = depthray::test_util::fibonacci_cameras(mesh, views as usize, size);
    let opts = RenderOptions::default();
    let mut best = f64::INFINITY;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for r in 0..rounds {
        let t = Instant::now();
        for c in &cams {
            let img = scene.render(c, &opts).unwrap().image;
            if r == 0 {
                let words = img.depth.iter().map(|d| d.to_bits());
                for w in words.chain(img.triangle_id.iter().map(|&i| i as u32)) {
                    for b in w.to_le_bytes() {
                        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
                    }
                }
            }
        }
        best = best.min(t.elapsed().as_secs_f64() / cams.len() as f64);
    }
    println!(
        "{views} fibonacci views at {size}x{size}, {rounds} rounds: best {:.3} ms per view; image digest {h:016x}",
        best * 1e3
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .expect("usage: bvh_stats MESH [--views N] [--size S] [--big S]");
    let views = arg(&args, "--views", 20);
    let size = arg(&args, "--size", 256);
    let big = arg(&args, "--big", 1024);
    let mesh = Arc::new(match path.strip_prefix("grid:") {
        Some(t) => grid_mesh(t.parse().expect("grid:TRIANGLES")),
        None => depthray::io::load(std::path::Path::new(path)).unwrap().mesh,
    });
    println!(
        "mesh {path}: {} triangles; rayon threads {}; SIMD {}; {WIDTH}-wide nodes, {LANES}-ray packets",
        mesh.num_triangles(),
        rayon::current_num_threads(),
        depthray::simd::level().name()
    );
    if args.iter().any(|a| a == "--memory") {
        memory(&mesh);
        return;
    }

    if let Some(i) = args.iter().position(|a| a == "--once") {
        let rounds: u32 = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(1);
        once(&mesh, views, size, rounds);
        return;
    }

    let mut build_s = f64::INFINITY;
    let mut bvh = None;
    let cpu0 = cpu_s();
    for _ in 0..5 {
        let t = Instant::now();
        let b = Bvh::build(&mesh);
        build_s = build_s.min(t.elapsed().as_secs_f64());
        bvh = Some(b);
    }
    let build_cpu = (cpu_s() - cpu0) / 5.0;
    let bvh = bvh.unwrap();
    let s = bvh.build_stats();
    println!(
        "build: {:.4} s (best of 5; {build_cpu:.3} CPU s per build, mean); SAH cost {:.2} (all-in-one-leaf {}); binary nodes {}, leaves {}, \
         max depth {}; wide nodes {}, wide depth {}; {:.2} triangles per leaf",
        build_s,
        s.sah_cost,
        mesh.num_triangles(),
        s.nodes,
        s.leaves,
        s.max_depth,
        bvh.wide_nodes(),
        bvh.wide_depth(),
        mesh.num_triangles() as f64 / s.leaves.max(1) as f64
    );
    println!("tree digest {:016x}", digest(&bvh));
    drop(bvh);

    let scene = Scene::new(mesh.clone(), Method::Bvh).unwrap();
    let naive = Scene::new(mesh.clone(), Method::Naive).unwrap();
    let fib: Vec<Camera> = ViewPreset::Fibonacci(views as usize)
        .cameras(&mesh, size, size, Projection::Perspective, 40.0)
        .unwrap()
        .into_iter()
        .map(|v| v.camera)
        .collect();
    let one: Vec<Camera> = vec![
        ViewPreset::Fibonacci(views as usize)
            .cameras(&mesh, big, big, Projection::Perspective, 40.0)
            .unwrap()
            .remove(0)
            .camera,
    ];
    for (what, cams) in [
        (format!("{views} fibonacci views at {size}x{size}"), &fib),
        (format!("1 view at {big}x{big}"), &one),
    ] {
        let per_view = time_views(&scene, cams);
        let px = cams[0].num_pixels() as f64;
        let mut st = depthray::Stats::default();
        for c in cams.iter() {
            let opts = RenderOptions {
                stats: true,
                ..Default::default()
            };
            st += scene.render(c, &opts).unwrap().stats;
        }
        // Naive's cost grows with triangles x rays: sample rows to keep it near 2e9 tests.
        let tests = mesh.num_triangles() as f64 * px * cams.len() as f64;
        let stride = ((tests / 2e9).ceil() as u32).clamp(1, cams[0].height);
        let (bad, compared) = if args.iter().any(|a| a == "--no-check") {
            (0, 0)
        } else {
            check(&scene, &naive, cams, stride)
        };
        println!(
            "{what}: {:.3} ms per view, {:.1} Mrays/s; per ray {:.1} nodes, {:.2} triangles; \
             hits {:.1} %; equals naive on {compared} sampled pixels (every {stride}th row): {}",
            per_view * 1e3,
            px / per_view / 1e6,
            st.nodes_visited as f64 / st.rays as f64,
            st.ray_triangle_tests as f64 / st.rays as f64,
            100.0 * st.hit_pixels as f64 / st.rays as f64,
            if bad == 0 {
                "yes".to_string()
            } else {
                format!("NO ({bad} differ)")
            }
        );
    }
}
