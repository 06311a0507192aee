//! The interface every method implements and imports: [`Renderer`], its options and result,
//! how an image relates to `naive`'s ([`Exactness`]), and the per-pixel helpers the ray-based
//! methods share. It names no method; [`super::registry`] does.

use rayon::prelude::*;

use crate::camera::Camera;
use crate::image::{DepthImage, DepthKind};
use crate::intersect::Hit;
use crate::stats::Stats;

/// How a method's image relates to `naive`'s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exactness {
    /// Identical bit for bit: hit mask, triangle ids, depths.
    Bitwise,
    /// The same coverage except at exact ties: pixel centres within the rounding of the 3D
    /// ray–triangle test (about 1e-5 px) of an edge or vertex, where another triangle (or none)
    /// may be chosen, and surfaces at the same depth within f32 precision. Where both choose the
    /// same triangle, depths agree within `depth_rel_tol` (relative; 0 means bit for bit).
    Coverage { depth_rel_tol: f32 },
    /// Misses pixels the surface covers, by design (`zbuffer-naive`).
    Holes,
}

/// Options of one render.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// What the depth values measure.
    pub depth: DepthKind,
    /// Gather the counters of [`Stats`] (times are always measured).
    pub stats: bool,
    /// Trace only rows `v` with `v % row_stride == 0` (1 = every row). The other rows stay
    /// misses and are not counted: used to estimate `naive` on huge meshes from a sample.
    pub row_stride: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            depth: DepthKind::Z,
            stats: false,
            row_stride: 1,
        }
    }
}

/// A rendered view: the image and what it cost.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub image: DepthImage,
    pub stats: Stats,
}

/// A method prepared for one mesh: `render` is called once per view. Per-mesh work (a BVH
/// build) happens when the renderer is made; per-view work (the `enhanced` projection and sort)
/// is counted in [`Stats::prepare_s`].
pub trait Renderer: Send + Sync {
    fn render(&self, camera: &Camera, opts: &RenderOptions) -> Rendered;

    /// Several views at once, in the order of `cameras`: each image bit for bit the one
    /// [`Renderer::render`] gives for its camera alone, and each view's statistics its own
    /// (times: the view's share of the batch). The default renders them one after the other;
    /// a method that can share work between views (one pass over the mesh for several
    /// cameras) overrides it.
    fn render_many(&self, cameras: &[Camera], opts: &RenderOptions) -> Vec<Rendered> {
        cameras.iter().map(|c| self.render(c, opts)).collect()
    }
}

/// [`Renderer::render_many`] with the views side by side: one loop per thread of the current
/// pool, each rendering the next view not yet taken (every view still parallel inside), for
/// a method whose single view has too few tasks to keep every thread busy. At most one view
/// per thread is in flight, so at most that many per-view buffers are held. Images and order
/// are those of rendering the views one after the other.
pub(crate) fn render_side_by_side(
    r: &(impl Renderer + ?Sized),
    cameras: &[Camera],
    opts: &RenderOptions,
) -> Vec<Rendered> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let n = cameras.len();
    let loops = rayon::current_num_threads().min(n);
    if loops <= 1 {
        return cameras.iter().map(|c| r.render(c, opts)).collect();
    }
    let watch = crate::cancel::Watch::current();
    let next = AtomicUsize::new(0);
    let done = std::sync::Mutex::new(Vec::with_capacity(n));
    rayon::scope(|s| {
        for _ in 0..loops {
            s.spawn(|_| {
                watch.install(|| loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let out = r.render(&cameras[i], opts);
                    done.lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((i, out));
                })
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_unstable_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, out)| out).collect()
}

/// Per-pixel counters a method bumps when statistics are on.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counters {
    pub rays: u64,
    pub ray_triangle_tests: u64,
    pub bbox_tests: u64,
    pub nodes_visited: u64,
    pub fragments: u64,
    /// See [`crate::stats::Stats::depth_updates`].
    pub depth_updates: u64,
}

impl Counters {
    pub fn add(mut self, o: Counters) -> Counters {
        self.rays += o.rays;
        self.ray_triangle_tests += o.ray_triangle_tests;
        self.bbox_tests += o.bbox_tests;
        self.nodes_visited += o.nodes_visited;
        self.fragments += o.fragments;
        self.depth_updates += o.depth_updates;
        self
    }

    pub fn into_stats(self, image: &DepthImage) -> Stats {
        Stats {
            rays: self.rays,
            hit_pixels: image.hit_count() as u64,
            ray_triangle_tests: self.ray_triangle_tests,
            bbox_tests: self.bbox_tests,
            nodes_visited: self.nodes_visited,
            fragments: self.fragments,
            depth_updates: self.depth_updates,
            ..Stats::default()
        }
    }
}

/// Converts a per-pixel nearest hit into the image's depth kind (`inf` for a miss); see
/// [`hit_depth`].
#[inline]
pub(crate) fn depth_value(kind: DepthKind, hit: &Hit, distance_per_z: impl FnOnce() -> f64) -> f32 {
    if !hit.is_hit() {
        return f32::INFINITY;
    }
    hit_depth(kind, hit.t, distance_per_z)
}

/// The depth of a hit at ray parameter `t` (its z depth) in the image's kind.
/// `distance_per_z` gives the pixel's factor, asked for distance images only:
/// `Camera::distance_per_z`, or the same bits from the renderer's `RayGrid`.
#[inline(always)]
pub(crate) fn hit_depth(kind: DepthKind, t: f32, distance_per_z: impl FnOnce() -> f64) -> f32 {
    match kind {
        DepthKind::Z => t,
        // A hit stays a finite depth even where the distance overflows f32 (t near f32::MAX).
        DepthKind::Distance => ((t as f64 * distance_per_z()) as f32).min(f32::MAX),
    }
}

/// The shared per-pixel driver of the ray-based methods: rows in parallel, `pixel(u, v, c)`
/// returns the nearest hit of pixel (u, v)'s ray, bumping `c` when statistics are on.
pub(crate) fn trace_rows(
    camera: &Camera,
    opts: &RenderOptions,
    pixel: impl Fn(u32, u32, &mut Counters) -> Hit + Sync,
) -> (DepthImage, Counters) {
    let mut image = DepthImage::empty(camera.width, camera.height, opts.depth);
    let w = camera.width as usize;
    let stride = opts.row_stride.max(1) as usize;
    let watch = crate::cancel::Watch::current();
    let counters = image
        .depth
        .par_chunks_mut(w)
        .zip(image.triangle_id.par_chunks_mut(w))
        .enumerate()
        .filter(|(v, _)| v % stride == 0)
        .map(|(v, (depth_row, id_row))| {
            let mut c = Counters::default();
            if watch.stop() {
                return c;
            }
            for u in 0..w {
                let hit = pixel(u as u32, v as u32, &mut c);
                let (uu, vv) = (u as u32, v as u32);
                depth_row[u] = depth_value(opts.depth, &hit, || camera.distance_per_z(uu, vv));
                id_row[u] = if hit.is_hit() {
                    hit.triangle as i32
                } else {
                    -1
                };
            }
            c
        })
        .reduce(Counters::default, Counters::add);
    (image, counters)
}
