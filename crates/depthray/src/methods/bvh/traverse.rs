//! Packet traversal of the wide BVH and the renderer: bands of 4 pixel rows in parallel, 4x4
//! packets along each band, children visited nearest-first, per-ray tests in the leaves.
//!
//! Packet traversal after Wald, Benthin, Boulos et al. ("Interactive Rendering with Coherent
//! Ray Tracing", Eurographics 2001; Wald, Boulos, Shirley 2007 for the interval test): the
//! packet descends as one, each wide node is culled for the whole packet by one interval test
//! of all its children (see [`Packet::ia_test`]), children are pushed farthest first so the
//! nearest is popped next, and a node whose entry bound exceeds the packet's largest best hit
//! is skipped. A leaf child is entered only by the rays whose own slab test passes its box;
//! they test every triangle, all lanes at once.
//!
//! Per-packet costs matter as much as the traversal at these sizes (a 4x4 packet at 1024² on
//! the Bunny visits about six nodes and tests about four triangles): rays come from a
//! per-image table of the camera's column and row terms ([`RayGrid`], bit-identical to
//! `Camera::ray`), one packet is reused in place, the watertight frame is computed at the
//! packet's first leaf only, interior packets of a `z`-depth image copy their results out row
//! by row, and few per-ray box tests are made (see [`trace_packet`]).
//!
//! Big meshes wait on memory: the first read of a leaf triangle is the hottest instruction of
//! a large view, so a pushed child's node or triangles are prefetched at push time. Dead end:
//! prefetching every child that passes the interval test, before the per-ray test, was slower.
//!
//! Per-lane flag loops compile to scalar code with a spilled flag per lane, so the packet's
//! state is written without them (see [`Packet::load`]). Dead ends (instructions per view,
//! within a few percent either way, not kept):
//! - the triangle test on the half of the packet holding the leaf's rays (8 lanes), where the
//!   other half has none: LLVM unrolls the 8-lane loop and vectorises it in pieces, with
//!   inserts and extracts, where the 16-lane loop is loop-vectorised;
//! - a scalar test ([`Packet::triangle_vwd`]'s operations on one lane) for leaves entered by one
//!   ray: better on the Dragon, worse on the Bunny;
//! - the best hits kept in registers through a leaf (selects instead of masked stores): more
//!   instructions, no faster.
//!
//! Exactness (same image as `naive` bit for bit): every triangle test is the shared watertight
//! test (the lane kernel repeats its operations; lanes needing the f64 fallback call it), the
//! nearest hit follows `Hit::update` (smaller `t`, then lower index), and every cull keeps boxes
//! whose entry is `<=` the best distance (times [`BOX_SLACK`]), so an equal-`t` hit with a lower
//! index is still found.

// Lane loops index several fixed-width arrays by lane on purpose: that is the form LLVM
// auto-vectorises (see `PreparedRay::nearest_soa`).
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use super::packet::{lanes_max, Packet, ALL_LANES, BOX_SLACK, F, LANES, PACKET_H, PACKET_W};
use super::wide::{leaf_of, Bvh, WideNode, WIDTH};
use crate::camera::{Camera, Ray, RayGrid};
use crate::image::{DepthImage, DepthKind};
use crate::intersect::{Hit, PreparedRay};
use crate::mesh::Mesh;
use crate::methods::interface::{
    depth_value, render_side_by_side, Counters, RenderOptions, Rendered, Renderer,
};
use crate::simd::prefetch;

/// The `bvh` method: a [`Bvh`] built once per mesh, traversed per view.
pub struct BvhMethod {
    bvh: Arc<Bvh>,
}

impl BvhMethod {
    pub fn new(mesh: Arc<Mesh>) -> BvhMethod {
        BvhMethod::with_bvh(Arc::new(Bvh::build(&mesh)))
    }

    /// The method over a BVH built for its mesh, which others (ray queries) may hold too.
    pub fn with_bvh(bvh: Arc<Bvh>) -> BvhMethod {
        BvhMethod { bvh }
    }

    pub fn bvh(&self) -> &Arc<Bvh> {
        &self.bvh
    }
}

/// A deferred child: its code (inner node index or leaf code), a lower bound of its entry
/// distance, and the mask of rays that enter its box.
#[derive(Clone, Copy)]
struct Entry {
    code: u32,
    t_near: f32,
    /// The rays that passed this child's box (per-ray test at push time).
    mask: u32,
}

/// The nearest hits of one packet: `t` and triangle per lane (`u32::MAX`: none).
struct Best {
    t: F,
    id: [u32; LANES],
}

/// What a packet's trace also keeps of each lane's nearest hit when asked for barycentrics:
/// its leaf record (`u32::MAX`: none) and edge functions `v`, `w` and `det` (see
/// [`Packet::triangle_vwd`]; `det` is NaN where the f64 fallback decided the hit).
struct HitVwd {
    at: [u32; LANES],
    vwd: [F; 3],
}

impl HitVwd {
    fn none() -> HitVwd {
        HitVwd {
            at: [u32::MAX; LANES],
            vwd: [[0.0; LANES]; 3],
        }
    }
}

/// Traces one packet. With `STATS`, counts in `c`: `nodes_visited` adds, for every inner node
/// tested and every leaf entered, the rays of the packet still active there (those whose own
/// slab test passed the node's box); `ray_triangle_tests` adds those rays for each triangle
/// of a leaf.
///
/// Masked packet traversal: the interval test culls children for the whole packet (cheap, one
/// test for all children); each surviving leaf child is then tested per ray, and only the rays
/// that enter it test its triangles. Inner children are tested per ray only in a loose packet
/// ([`Packet::loose`]: a direction component changes sign, or its magnitude varies by more than
/// [`super::packet::LOOSE_RATIO`], across the packet), where the interval of inverse directions
/// is wide and the interval test culls badly. Measured alternatives (instructions per view,
/// callgrind, AVX2 path, the four `fibonacci:4` views at 1024²):
/// - a per-ray test of every child, inner ones too: 14 % more on the Bunny, and 5-11 % more on
///   three Dragon views, where the narrow packet's interval test culls as well;
/// - per-ray tests at leaves only: about the same as the chosen rule on most views, but 1.9
///   times the work on a Dragon view seen nearly along a coordinate axis (1,112M against 583M
///   instructions), where loose packets are common;
/// - no per-ray test at all: nodes per ray at Dragon 256² (30 triangles per pixel) go from 6.5
///   to 59 and triangles from 2.0 to 97, 1.7 times the work, because the packet's frustum
///   overlaps many leaves that none of its rays enters.
///
/// With `UV`, each lane's nearest hit also updates `extra` (which starts as
/// [`HitVwd::none`]); without, `extra` is never touched.
#[inline(always)]
fn trace_packet<const STATS: bool, const UV: bool>(
    bvh: &Bvh,
    pk: &mut Packet,
    stack: &mut Vec<Entry>,
    c: &mut Counters,
    extra: &mut HitVwd,
) -> Best {
    let mut best = Best {
        t: [f32::INFINITY; LANES],
        id: [u32::MAX; LANES],
    };
    if pk.active != ALL_LANES {
        for l in 0..LANES {
            if pk.active & (1 << l) == 0 {
                best.t[l] = f32::NEG_INFINITY;
            }
        }
    }
    if bvh.nodes.is_empty() {
        return best;
    }
    let mut t_max = f32::INFINITY;
    stack.clear();
    stack.push(Entry {
        code: 0,
        t_near: 0.0,
        mask: pk.active,
    });
    while let Some(e) = stack.pop() {
        if e.t_near > t_max * BOX_SLACK {
            continue;
        }
        if STATS {
            c.nodes_visited += e.mask.count_ones() as u64;
        }
        if let Some((first, count)) = leaf_of(e.code) {
            pk.frame();
            let mask = e.mask;
            for (k, tri) in bvh.tris[first..first + count].iter().enumerate() {
                let pos = (first + k) as u32;
                if STATS {
                    c.ray_triangle_tests += mask.count_ones() as u64;
                }
                let (t, vwd, zero) = pk.triangle_vwd::<UV>(&tri.p);
                let id = tri.index;
                let take = mask & !zero;
                for l in 0..LANES {
                    let m = (take >> l) & 1 != 0;
                    let better = m
                        & ((t[l] < best.t[l]) | ((t[l] == best.t[l]) & (id < best.id[l])))
                        & (t[l] < f32::INFINITY);
                    if better {
                        best.t[l] = t[l];
                        best.id[l] = id;
                        if UV {
                            extra.at[l] = pos;
                            for k in 0..3 {
                                extra.vwd[k][l] = vwd[k][l];
                            }
                        }
                    }
                    if STATS {
                        c.depth_updates += better as u64;
                    }
                }
                let mut redo = mask & zero;
                while redo != 0 {
                    let l = redo.trailing_zeros() as usize;
                    redo &= redo - 1;
                    if let Some(t) = pk.exact(l, &tri.p) {
                        let mut h = Hit {
                            t: best.t[l],
                            triangle: best.id[l],
                        };
                        let updated = h.update(t, id);
                        if updated && STATS {
                            c.depth_updates += 1;
                        }
                        if updated && UV {
                            extra.at[l] = pos;
                            extra.vwd[2][l] = f32::NAN;
                        }
                        best.t[l] = h.t;
                        best.id[l] = h.triangle;
                    }
                }
            }
            t_max = lanes_max(&best.t);
            continue;
        }
        let node = &bvh.nodes[e.code as usize];
        let (mut mask, t_near) = pk.ia_test(node, t_max);
        // Nearest-first: push the hit children farthest first.
        let mut order = [(0.0f32, 0usize, 0u32); WIDTH];
        let mut n = 0;
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            // Per-ray box tests for leaves, and for inner nodes in loose packets: see above.
            let rays = if pk.loose || leaf_of(node.child[lane]).is_some() {
                pk.ray_box(node, lane, &best.t) & e.mask
            } else {
                e.mask
            };
            if rays == 0 {
                continue;
            }
            prefetch_child(bvh, node.child[lane]);
            // Insertion sort, descending by entry bound.
            let mut j = n;
            while j > 0 && order[j - 1].0 < t_near[lane] {
                order[j] = order[j - 1];
                j -= 1;
            }
            order[j] = (t_near[lane], lane, rays);
            n += 1;
        }
        for &(t, lane, rays) in &order[..n] {
            stack.push(Entry {
                code: node.child[lane],
                t_near: t,
                mask: rays,
            });
        }
    }
    best
}

/// Starts loading what a pushed child will read: its triangles (a leaf) or its node.
/// Traversal waits on these loads on big meshes: sampled, the first read of a leaf triangle
/// was the hottest instruction of a Dragon 1024² view.
#[inline(always)]
fn prefetch_child(bvh: &Bvh, code: u32) {
    match leaf_of(code) {
        Some((first, count)) => {
            let tris = &bvh.tris[first..first + count];
            prefetch(tris.as_ptr());
            prefetch(tris.as_ptr_range().end.cast::<u8>().wrapping_sub(1));
        }
        None => {
            let p = (&bvh.nodes[code as usize] as *const WideNode).cast::<u8>();
            for line in 0..4 {
                prefetch(p.wrapping_add(64 * line));
            }
        }
    }
}

/// Traces the band of pixel rows `v0..v0 + PACKET_H` into `depth` / `ids` (the band's rows,
/// `width` pixels each).
#[inline(always)]
fn trace_band<const STATS: bool>(
    bvh: &Bvh,
    camera: &Camera,
    grid: &RayGrid,
    opts: &RenderOptions,
    v0: u32,
    depth: &mut [f32],
    ids: &mut [i32],
) -> Counters {
    let mut c = Counters::default();
    let (w, h) = (camera.width, camera.height);
    let stride = opts.row_stride.max(1);
    let mut stack = Vec::with_capacity(256);
    let mut pk = Packet::empty();
    let mut unused = HitVwd::none();
    // Interior packets (all 16 pixels inside the image, every row traced) skip the per-lane
    // bounds checks.
    let rows_full = v0 + PACKET_H <= h && stride == 1;
    for u0 in (0..w).step_by(PACKET_W as usize) {
        let mut active = 0u32;
        let full = rows_full && u0 + PACKET_W <= w;
        if full {
            const W: usize = PACKET_W as usize;
            for r in 0..PACKET_H as usize {
                let (o, d) = grid.span::<W>(u0, v0 + r as u32);
                for a in 0..3 {
                    pk.o[a][r * W..(r + 1) * W].copy_from_slice(&o[a]);
                    pk.d[a][r * W..(r + 1) * W].copy_from_slice(&d[a]);
                }
            }
            active = ALL_LANES;
        } else {
            for l in 0..LANES {
                let (u, v) = (u0 + l as u32 % PACKET_W, v0 + l as u32 / PACKET_W);
                if u < w && v < h && v % stride == 0 {
                    pk.set_ray(l, &grid.ray(u, v));
                    active |= 1 << l;
                }
            }
        }
        if active == 0 {
            continue;
        }
        pk.load(active, grid.common_origin());
        let best = trace_packet::<STATS, false>(bvh, &mut pk, &mut stack, &mut c, &mut unused);
        if STATS {
            c.rays += active.count_ones() as u64;
        }
        if full && opts.depth == DepthKind::Z {
            // A miss has `t = inf` and `id = u32::MAX`, which are its depth and its id (-1)
            // already: whole rows are copied.
            const W: usize = PACKET_W as usize;
            for r in 0..PACKET_H as usize {
                let i = r * w as usize + u0 as usize;
                depth[i..i + W].copy_from_slice(&best.t[r * W..(r + 1) * W]);
                for (k, id) in ids[i..i + W].iter_mut().enumerate() {
                    *id = best.id[r * W + k] as i32;
                }
            }
            continue;
        }
        for l in 0..LANES {
            if active & (1 << l) == 0 {
                continue;
            }
            let (u, v) = (u0 + l as u32 % PACKET_W, v0 + l as u32 / PACKET_W);
            let hit = Hit {
                t: best.t[l],
                triangle: best.id[l],
            };
            let i = (v - v0) as usize * w as usize + u as usize;
            depth[i] = depth_value(opts.depth, &hit, || grid.distance_per_z(u, v));
            ids[i] = if hit.is_hit() {
                hit.triangle as i32
            } else {
                -1
            };
        }
    }
    c
}

crate::simd_dispatch! {
    fn band_plain(
        bvh: &Bvh,
        camera: &Camera,
        grid: &RayGrid,
        opts: &RenderOptions,
        v0: u32,
        depth: &mut [f32],
        ids: &mut [i32]
    ) -> Counters {
        trace_band::<false>(bvh, camera, grid, opts, v0, depth, ids)
    }
}

crate::simd_dispatch! {
    fn band_stats(
        bvh: &Bvh,
        camera: &Camera,
        grid: &RayGrid,
        opts: &RenderOptions,
        v0: u32,
        depth: &mut [f32],
        ids: &mut [i32]
    ) -> Counters {
        trace_band::<true>(bvh, camera, grid, opts, v0, depth, ids)
    }
}

/// Images with fewer pixels than a mesh's triangles over this are traced ray by ray
/// ([`Bvh::nearest_single`], rays interleaved): a packet's neighbouring pixels are then far
/// apart on the mesh and its rays part ways near the root. Measured crossover: single rays
/// win at about 13 triangles a pixel and above (the Dragon at 256², the Bunny at 64²), packets
/// at 4 and below (the Bunny at 128²). Both paths give `naive`'s hits, so the choice never
/// changes an image.
pub const TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS: usize = 12;

impl Bvh {
    /// [`Bvh::render`] ray by ray (see [`TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS`]): rows in
    /// parallel, each row's rays through the single-ray traversal.
    fn render_single(&self, camera: &Camera, opts: &RenderOptions) -> DepthImage {
        let mut image = DepthImage::empty(camera.width, camera.height, opts.depth);
        let w = camera.width as usize;
        let grid = camera.ray_grid();
        let stride = opts.row_stride.max(1) as usize;
        let watch = crate::cancel::Watch::current();
        image
            .depth
            .par_chunks_mut(w)
            .zip(image.triangle_id.par_chunks_mut(w))
            .enumerate()
            .filter(|(v, _)| v % stride == 0)
            .for_each(|(v, (depth, ids))| {
                if watch.stop() {
                    return;
                }
                let v = v as u32;
                let rays: Vec<Ray> = (0..w as u32).map(|u| grid.ray(u, v)).collect();
                let (mut hits, mut at) = (vec![Hit::NONE; w], vec![0u32; w]);
                self.nearest_single(&rays, super::RayBounds::Whole, &mut hits, &mut at);
                for (u, hit) in hits.iter().enumerate() {
                    let u32_ = u as u32;
                    depth[u] = depth_value(opts.depth, hit, || grid.distance_per_z(u32_, v));
                    ids[u] = if hit.is_hit() {
                        hit.triangle as i32
                    } else {
                        -1
                    };
                }
            });
        image
    }

    /// Renders one view (bands of [`PACKET_H`] rows in parallel on the current rayon pool).
    pub(crate) fn render(&self, camera: &Camera, opts: &RenderOptions) -> (DepthImage, Counters) {
        let pixels = camera.width as usize * camera.height as usize;
        if !opts.stats && pixels * TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS < self.tris.len() {
            return (self.render_single(camera, opts), Counters::default());
        }
        let mut image = DepthImage::empty(camera.width, camera.height, opts.depth);
        let band = camera.width as usize * PACKET_H as usize;
        let grid = camera.ray_grid();
        let watch = crate::cancel::Watch::current();
        let counters = image
            .depth
            .par_chunks_mut(band)
            .zip(image.triangle_id.par_chunks_mut(band))
            .enumerate()
            .map(|(b, (depth, ids))| {
                if watch.stop() {
                    return Counters::default();
                }
                let v0 = b as u32 * PACKET_H;
                if opts.stats {
                    band_stats(self, camera, &grid, opts, v0, depth, ids)
                } else {
                    band_plain(self, camera, &grid, opts, v0, depth, ids)
                }
            })
            .reduce(Counters::default, Counters::add);
        (image, counters)
    }
}

impl Renderer for BvhMethod {
    fn render(&self, camera: &Camera, opts: &RenderOptions) -> Rendered {
        let start = Instant::now();
        let (image, counters) = self.bvh.render(camera, opts);
        let mut stats = counters.into_stats(&image);
        stats.trace_s = start.elapsed().as_secs_f64();
        Rendered { image, stats }
    }

    /// The views side by side ([`render_side_by_side`]): a view holds no buffers beyond its
    /// image, and a small one has too few bands or rows to keep every thread busy.
    fn render_many(&self, cameras: &[Camera], opts: &RenderOptions) -> Vec<Rendered> {
        render_side_by_side(self, cameras, opts)
    }
}

crate::simd_dispatch! {
    fn rays_dispatch(bvh: &Bvh, rays: &[Ray], out: &mut Vec<Hit>) -> () {
        let mut stack = Vec::with_capacity(256);
        let mut unused = HitVwd::none();
        let mut c = Counters::default();
        for chunk in rays.chunks(LANES) {
            let mut lanes = [chunk[0]; LANES];
            lanes[..chunk.len()].copy_from_slice(chunk);
            let active = u32::MAX >> (32 - chunk.len());
            let mut pk = Packet::from_rays(&lanes, active);
            let best = trace_packet::<false, false>(bvh, &mut pk, &mut stack, &mut c, &mut unused);
            out.extend((0..chunk.len()).map(|l| Hit {
                t: best.t[l],
                triangle: best.id[l],
            }));
        }
    }
}

crate::simd_dispatch! {
    fn tiles_dispatch(
        bvh: &Bvh,
        rays: &[Ray],
        width: usize,
        out: &mut [Hit],
        at: &mut [u32],
        uv: &mut [[f32; 2]]
    ) -> () {
        const W: usize = PACKET_W as usize;
        const H: usize = PACKET_H as usize;
        let mut stack = Vec::with_capacity(256);
        let mut c = Counters::default();
        let mut pk = Packet::empty();
        let rows = rays.len() / width;
        for v0 in (0..rows).step_by(H) {
            for u0 in (0..width).step_by(W) {
                let mut active = 0u32;
                for l in 0..LANES {
                    let (u, v) = (u0 + l % W, v0 + l / W);
                    if u < width && v < rows {
                        pk.set_ray(l, &rays[v * width + u]);
                        active |= 1 << l;
                    }
                }
                pk.load(active, false);
                let mut extra = HitVwd::none();
                let best =
                    trace_packet::<false, true>(bvh, &mut pk, &mut stack, &mut c, &mut extra);
                for l in 0..LANES {
                    if active & (1 << l) == 0 {
                        continue;
                    }
                    let i = (v0 + l / W) * width + u0 + l % W;
                    out[i] = Hit {
                        t: best.t[l],
                        triangle: best.id[l],
                    };
                    at[i] = extra.at[l];
                    if extra.at[l] == u32::MAX {
                        continue;
                    }
                    let [v, w, det] = [0, 1, 2].map(|k| extra.vwd[k][l]);
                    uv[i] = if det.is_nan() {
                        let c = bvh.tris[extra.at[l] as usize].corners();
                        PreparedRay::new(&rays[i])
                            .barycentrics(c[0], c[1], c[2])
                            .unwrap_or_default()
                    } else {
                        [v / det, w / det]
                    };
                }
            }
        }
    }
}

impl Bvh {
    /// The nearest hit of each ray of a grid (`rays`: rows of `width` rays, as a camera's
    /// pixels), traced in packets of 4x4 neighbours as a view is: the same hits as
    /// [`Bvh::nearest_single`] (the shared test and tie rule), faster where neighbours are
    /// coherent (see [`TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS`]). As [`Bvh::nearest_single_uv`],
    /// each hit's leaf record in `at` (`u32::MAX` for a miss) and its barycentrics in `uv`
    /// (those of [`PreparedRay::barycentrics`] bit for bit; misses leave their entry as it was).
    pub fn nearest_tiles_uv(
        &self,
        rays: &[Ray],
        width: usize,
        out: &mut [Hit],
        at: &mut [u32],
        uv: &mut [[f32; 2]],
    ) {
        let n = rays.len();
        assert!(width > 0 && n % width == 0 && out.len() == n && at.len() == n && uv.len() == n);
        if self.nodes.is_empty() {
            out.fill(Hit::NONE);
            at.fill(u32::MAX);
        } else {
            tiles_dispatch(self, rays, width, out, at, uv)
        }
    }

    /// The nearest hit of each ray (any origins and directions, `dir` not normalised; the shared
    /// test and tie rule), traced in packets of [`LANES`] consecutive rays: coherent rays are
    /// fastest, incoherent ones are still exact.
    pub fn intersect_rays(&self, rays: &[Ray]) -> Vec<Hit> {
        let mut out = Vec::with_capacity(rays.len());
        if !rays.is_empty() {
            rays_dispatch(self, rays, &mut out);
        }
        out
    }
}
