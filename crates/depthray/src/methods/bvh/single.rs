//! Single-ray traversal of the wide BVH, for rays with no coherence (any origins and
//! directions): nearest hit within an interval, any hit (occlusion), and every hit (counting).
//!
//! One ray descends alone, as Embree's single-ray kernels do: the slab test of all [`WIDTH`]
//! children of a node at once ([`crate::simd::ray_boxes8`]: pbrt's robust `IntersectP`, far
//! distances and the best hit scaled by [`BOX_SLACK`], NaN slab distances counting as inside,
//! as in [`super::packet::Packet::ray_box`]), the ray going on into its nearest hit child and
//! the other hit children pushed farthest first, and in the leaves the shared watertight test
//! four triangles at a time ([`PreparedRay::intersect4`], the f64 fallback through
//! [`PreparedRay::intersect`]) under the shared tie rule. So the nearest hit of a ray is
//! `naive`'s bit for bit.
//!
//! Incoherent rays on a big mesh wait on memory (a new node or leaf at almost every step, each
//! depending on the last): so each thread walks several rays at once, one step of each in
//! turn, prefetching the node or leaf each will visit next (`run`), and the tree's arrays
//! are backed by huge pages where the system allows (see `wide::advise_huge_pages`).
//!
//! Dead ends: rays sorted first by a Morton key of where they enter the mesh's box and of
//! their direction (Garanzha and Loop's 5D ray sorting) walked faster, but the sort cost about
//! as much as it saved and slowed a camera's rays; leaf triangles regrouped as
//! structure-of-arrays blocks of four (one vector test per block, no gathers) ran a third fewer
//! instructions, no faster; leaves of at most 2 triangles without the SAH (`MIN_LEAF = 2`)
//! visited more nodes for fewer triangles, no faster, with 30 % more memory.

// Lane loops index fixed-width arrays by lane on purpose: that is the form LLVM
// auto-vectorises (see `PreparedRay::nearest_soa`).
#![allow(clippy::needless_range_loop)]

use super::packet::BOX_SLACK;
use super::wide::{leaf_of, Bvh, WideNode, WIDTH};
use crate::camera::Ray;
use crate::intersect::{Hit, PreparedRay};
use crate::simd::{prefetch, ray_boxes8, SlabRay};

/// What a traversal looks for: the nearest hit, any hit, or every hit (counted). Also the
/// vocabulary of the shared-instances traversal (`methods::instanced_bvh`).
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Want {
    Nearest,
    Any,
    All,
}

/// The slab test of `ray` against every child of `n`: the mask of children whose box the ray
/// enters within `[0, limit]` (and leaves at or after `t_lo`), and their entry distances.
///
/// Branch-free over the lanes ([`crate::simd::ray_boxes8`]): the near and far planes are
/// picked once per axis from the sign of the inverse direction (rounding is monotone, so this
/// is the min and max of the two slab distances), and a NaN slab distance (`0 * inf`: the ray
/// lies in a slab plane) loses every comparison, so it never narrows the interval (counts as
/// inside). Empty lanes (`+inf`, `-inf`) enter at `+inf` and leave at `-inf`: never hit. Dead
/// end: the NaN test written as `if t0.is_nan() | t1.is_nan()` with min/max selects compiled
/// to scalar code with two branches per lane and axis, three times slower on incoherent rays.
#[inline(always)]
fn children(n: &WideNode, r: &SlabRay, t_lo: f32, limit: f32) -> (u32, [f32; WIDTH]) {
    ray_boxes8(&n.lo, &n.hi, r, t_lo, limit, BOX_SLACK)
}

/// Triangles per leaf-test kernel call ([`PreparedRay::intersect4`]): most leaves hold at
/// most four.
const LEAF_LANES: usize = 4;

/// What [`Bvh::nearest_single_counted`] counts, summed over its rays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SingleStats {
    /// Inner nodes whose children were tested.
    pub nodes: u64,
    /// Leaves entered.
    pub leaves: u64,
    /// Ray–triangle tests.
    pub triangles: u64,
}

/// Each ray's interval `[t_lo, t_hi]` of the ray parameter: `[0, inf]` for every ray, or one
/// per ray.
#[derive(Clone, Copy, Debug)]
pub enum RayBounds<'a> {
    Whole,
    PerRay { lo: &'a [f32], hi: &'a [f32] },
}

impl RayBounds<'_> {
    #[inline(always)]
    pub fn of(&self, i: usize) -> (f32, f32) {
        match *self {
            RayBounds::Whole => (0.0, f32::INFINITY),
            RayBounds::PerRay { lo, hi } => (lo[i], hi[i]),
        }
    }

    /// Panics unless the bounds are for `n` rays.
    pub fn check(&self, n: usize) {
        if let RayBounds::PerRay { lo, hi } = self {
            assert!(lo.len() == n && hi.len() == n, "one interval per ray");
        }
    }
}

/// Rays one thread traverses at once, interleaved ([`run`]).
const INTERLEAVE: usize = 8;

/// One ray's traversal, advanced one node or leaf at a time ([`Walk::step`]). Hits count when
/// `t_lo <= t <= t_hi` (and `t > 0`, as the shared test requires). `Nearest` keeps the
/// nearest such hit, its position in [`Bvh::tris`] and (with `UV`) its test's edge functions;
/// `Any` stops at the first; `All` counts every triangle hit.
///
/// The ray descends into its nearest hit child directly; only the other hit children go on
/// the stack (farthest first), so a node with one hit child costs no stack traffic.
struct Walk {
    pr: PreparedRay,
    br: SlabRay,
    t_lo: f32,
    t_hi: f32,
    /// Nodes entered beyond this `t` (times [`BOX_SLACK`]) cannot hold a nearer hit.
    limit: f32,
    best: Hit,
    at: u32,
    count: u32,
    /// `[v, w, det]` of the best hit's test: its barycentrics are `[v / det, w / det]`
    /// ([`PreparedRay::barycentrics`]).
    vwd: [f32; 3],
    /// The node or leaf visited next.
    code: u32,
    stack: Vec<(u32, f32)>,
}

impl Walk {
    /// The walk of `ray` within `(t_lo, t_hi)`, from the root, on `stack` (emptied).
    #[inline(always)]
    fn with_stack(ray: &Ray, (t_lo, t_hi): (f32, f32), mut stack: Vec<(u32, f32)>) -> Walk {
        stack.clear();
        Walk {
            pr: PreparedRay::new(ray),
            br: SlabRay::new(ray.origin.to_array(), ray.dir.to_array()),
            t_lo,
            t_hi,
            limit: t_hi,
            best: Hit::NONE,
            at: u32::MAX,
            count: 0,
            vwd: [0.0; 3],
            code: 0,
            stack,
        }
    }

    fn new(ray: &Ray, bounds: (f32, f32)) -> Walk {
        Walk::with_stack(ray, bounds, Vec::with_capacity(256))
    }

    /// Starts the walk of another ray in place, keeping the stack's allocation.
    #[inline(always)]
    fn restart(&mut self, ray: &Ray, bounds: (f32, f32)) {
        let stack = std::mem::take(&mut self.stack);
        *self = Walk::with_stack(ray, bounds, stack);
    }

    /// Visits the next node or leaf; false when the walk is over. The node or leaf to visit
    /// next is prefetched, so that other walks can run while it arrives.
    #[inline(always)]
    fn step<const STATS: bool, const UV: bool>(
        &mut self,
        bvh: &Bvh,
        want: Want,
        st: &mut SingleStats,
    ) -> bool {
        if let Some((first, n)) = leaf_of(self.code) {
            if STATS {
                st.leaves += 1;
                st.triangles += n as u64;
            }
            let tris = &bvh.tris[first..first + n];
            for (b, block) in tris.chunks(LEAF_LANES).enumerate() {
                let last = block.len() - 1;
                let lanes = self
                    .pr
                    .intersect4(std::array::from_fn(|l| &block[l.min(last)].p));
                // Only the lanes that hit or need the f64 fallback.
                let mut todo = (lanes.hit | lanes.on_edge) & ((1 << block.len()) - 1);
                while todo != 0 {
                    let l = todo.trailing_zeros() as usize;
                    todo &= todo - 1;
                    let tri = &block[l];
                    let (t, vwd) = if lanes.on_edge >> l & 1 != 0 {
                        let [a, b, c] = tri.corners();
                        match self.pr.solve(a, b, c) {
                            Some((t, [_, v, w], det)) => (t, [v, w, det]),
                            None => continue,
                        }
                    } else {
                        (lanes.t[l], [lanes.v[l], lanes.w[l], lanes.det[l]])
                    };
                    if t < self.t_lo || t > self.t_hi {
                        continue;
                    }
                    match want {
                        Want::Nearest => {
                            if self.best.update(t, tri.index) {
                                self.at = (first + b * LEAF_LANES + l) as u32;
                                if UV {
                                    self.vwd = vwd;
                                }
                            }
                        }
                        Want::Any => {
                            self.best = Hit {
                                t,
                                triangle: tri.index,
                            };
                            return false;
                        }
                        Want::All => self.count += 1,
                    }
                }
            }
            if want == Want::Nearest {
                self.limit = self.best.t.min(self.t_hi);
            }
        } else {
            if STATS {
                st.nodes += 1;
            }
            let node = &bvh.nodes[self.code as usize];
            let (mut mask, tn) = children(node, &self.br, self.t_lo, self.limit * BOX_SLACK);
            if mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if mask == 0 {
                    self.code = node.child[lane];
                    prefetch_code(bvh, self.code);
                    return true;
                }
                let second = mask.trailing_zeros() as usize;
                if mask & (mask - 1) == 0 {
                    // Two: push the farther, descend into the nearer (the second on equal
                    // entries, as in the sort below).
                    let (near, far) = if tn[second] <= tn[lane] {
                        (second, lane)
                    } else {
                        (lane, second)
                    };
                    self.stack.push((node.child[far], tn[far]));
                    self.code = node.child[near];
                    prefetch_code(bvh, self.code);
                    return true;
                }
                // More: sort by entry distance, push all but the nearest farthest first,
                // descend into the nearest.
                let mut order = [(0.0f32, 0u32); WIDTH];
                order[0] = (tn[lane], node.child[lane]);
                let mut k = 1;
                while mask != 0 {
                    let lane = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let mut j = k;
                    while j > 0 && order[j - 1].0 < tn[lane] {
                        order[j] = order[j - 1];
                        j -= 1;
                    }
                    order[j] = (tn[lane], node.child[lane]);
                    k += 1;
                }
                self.stack
                    .extend(order[..k - 1].iter().map(|&(t, child)| (child, t)));
                self.code = order[k - 1].1;
                prefetch_code(bvh, self.code);
                return true;
            }
        }
        // Next: the nearest deferred child that may still hold a nearer hit.
        while let Some((c, t_near)) = self.stack.pop() {
            if t_near <= self.limit * BOX_SLACK {
                self.code = c;
                prefetch_code(bvh, c);
                return true;
            }
        }
        false
    }
}

/// Prefetches the node or the start of the leaf that `code` names.
#[inline(always)]
fn prefetch_code(bvh: &Bvh, code: u32) {
    let p = match leaf_of(code) {
        Some((first, _)) => bvh.tris.as_ptr().wrapping_add(first) as *const u8,
        None => bvh.nodes.as_ptr().wrapping_add(code as usize) as *const u8,
    };
    for line in 0..4 {
        prefetch(p.wrapping_add(64 * line));
    }
}

/// Traverses every ray, [`INTERLEAVE`] at a time on this thread: each walk takes one step in
/// turn, so while one waits for the node it prefetched the others compute (a single walk is
/// a chain of dependent loads, each a likely cache miss on a big mesh). Each ray's own walk
/// is the same steps in the same order as alone, so its answer is the same bit for bit.
/// `put(i, walk)` receives ray `i`'s finished walk.
#[inline(always)]
fn run<const STATS: bool, const UV: bool>(
    bvh: &Bvh,
    rays: &[Ray],
    bounds: RayBounds,
    want: Want,
    mut put: impl FnMut(usize, &Walk),
) -> SingleStats {
    let mut st = SingleStats::default();
    bounds.check(rays.len());
    let mut spare = SPARE_WALKS.with(|s| std::mem::take(&mut *s.borrow_mut()));
    let mut walks: Vec<(usize, Walk)> = (0..INTERLEAVE.min(rays.len()))
        .map(|i| match spare.pop() {
            Some(mut w) => {
                w.restart(&rays[i], bounds.of(i));
                (i, w)
            }
            None => (i, Walk::new(&rays[i], bounds.of(i))),
        })
        .collect();
    let keep = |spare: Vec<Walk>| SPARE_WALKS.with(|s| *s.borrow_mut() = spare);
    if bvh.nodes.is_empty() {
        walks.truncate(1);
        for i in 0..rays.len() {
            walks[0].1.restart(&rays[i], bounds.of(i));
            put(i, &walks[0].1);
        }
        spare.extend(walks.into_iter().map(|(_, w)| w));
        keep(spare);
        return st;
    }
    let mut next = walks.len();
    while !walks.is_empty() {
        let mut w = 0;
        while w < walks.len() {
            let (i, walk) = &mut walks[w];
            if walk.step::<STATS, UV>(bvh, want, &mut st) {
                w += 1;
                continue;
            }
            put(*i, walk);
            if next < rays.len() {
                walk.restart(&rays[next], bounds.of(next));
                *i = next;
                next += 1;
                w += 1;
            } else {
                spare.push(walks.swap_remove(w).1);
            }
        }
    }
    keep(spare);
    st
}

thread_local! {
    /// Walks (and their stacks' allocations) kept on this thread between calls of [`run`]:
    /// with a call per row of a small image, allocating them took several percent of a view.
    static SPARE_WALKS: std::cell::RefCell<Vec<Walk>> = const { std::cell::RefCell::new(Vec::new()) };
}

crate::simd_dispatch! {
    fn nearest_dispatch(bvh: &Bvh, rays: &[Ray], bounds: RayBounds, out: &mut [Hit], at: &mut [u32]) -> () {
        run::<false, false>(bvh, rays, bounds, Want::Nearest, |i, w| (out[i], at[i]) = (w.best, w.at));
    }
}

crate::simd_dispatch! {
    fn nearest_uv_dispatch(bvh: &Bvh, rays: &[Ray], bounds: RayBounds, out: &mut [Hit], at: &mut [u32], uv: &mut [[f32; 2]]) -> () {
        run::<false, true>(bvh, rays, bounds, Want::Nearest, |i, w| {
            (out[i], at[i]) = (w.best, w.at);
            if w.best.is_hit() {
                let [v, ww, det] = w.vwd;
                uv[i] = [v / det, ww / det];
            }
        });
    }
}

crate::simd_dispatch! {
    fn nearest_counted_dispatch(bvh: &Bvh, rays: &[Ray], bounds: RayBounds, out: &mut [Hit]) -> SingleStats {
        run::<true, false>(bvh, rays, bounds, Want::Nearest, |i, w| out[i] = w.best)
    }
}

crate::simd_dispatch! {
    fn any_dispatch(bvh: &Bvh, rays: &[Ray], bounds: RayBounds, out: &mut [bool]) -> () {
        run::<false, false>(bvh, rays, bounds, Want::Any, |i, w| out[i] = w.best.is_hit());
    }
}

crate::simd_dispatch! {
    fn all_dispatch(bvh: &Bvh, rays: &[Ray], out: &mut [u32]) -> () {
        run::<false, false>(bvh, rays, RayBounds::Whole, Want::All, |i, w| out[i] = w.count);
    }
}

impl Bvh {
    /// The nearest hit of each ray within its bounds (`t` the ray parameter, `dir` not
    /// normalised; the shared test and tie rule: `naive`'s hit bit for bit), one ray at a
    /// time on the calling thread, and in `at` the hit's position in [`Bvh::tris`] (whose
    /// corners the traversal has just read; `u32::MAX` for a miss). `out` and `at` have one
    /// entry per ray.
    pub fn nearest_single(&self, rays: &[Ray], bounds: RayBounds, out: &mut [Hit], at: &mut [u32]) {
        let n = rays.len();
        assert!(out.len() == n && at.len() == n);
        nearest_dispatch(self, rays, bounds, out, at)
    }

    /// [`Bvh::nearest_single`], and in `uv` each hit's barycentrics, those of
    /// [`PreparedRay::barycentrics`] bit for bit (misses leave their entry as it was).
    pub fn nearest_single_uv(
        &self,
        rays: &[Ray],
        bounds: RayBounds,
        out: &mut [Hit],
        at: &mut [u32],
        uv: &mut [[f32; 2]],
    ) {
        let n = rays.len();
        assert!(out.len() == n && at.len() == n && uv.len() == n);
        nearest_uv_dispatch(self, rays, bounds, out, at, uv)
    }

    /// [`Bvh::nearest_single`], counting the nodes, leaves and triangles it visits.
    pub fn nearest_single_counted(
        &self,
        rays: &[Ray],
        bounds: RayBounds,
        out: &mut [Hit],
    ) -> SingleStats {
        assert!(out.len() == rays.len());
        nearest_counted_dispatch(self, rays, bounds, out)
    }

    /// Whether each ray hits anything within its bounds (stops at the first hit).
    pub fn any_hit_single(&self, rays: &[Ray], bounds: RayBounds, out: &mut [bool]) {
        assert!(out.len() == rays.len());
        any_dispatch(self, rays, bounds, out)
    }

    /// How many triangles each ray hits at `t > 0` (every triangle once; a ray through a shared
    /// edge or vertex may count each triangle there).
    pub fn count_hits_single(&self, rays: &[Ray], out: &mut [u32]) {
        assert!(out.len() == rays.len());
        all_dispatch(self, rays, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec3;
    use crate::test_util::{hash01, perturbed_icosphere};

    /// Random rays from inside and outside: the nearest hit, the any-hit flag and the count are
    /// those of a loop over every triangle with the shared test.
    #[test]
    fn single_rays_match_brute_force() {
        let mesh = perturbed_icosphere(3, 1.0, 0.2);
        let bvh = Bvh::build(&mesh);
        let h = |k: u64| hash01(k) as f32 * 2.0 - 1.0;
        let rays: Vec<Ray> = (0..3000u64)
            .map(|k| {
                let s = if k % 2 == 0 { 0.4 } else { 3.0 };
                Ray {
                    origin: Vec3::new(h(6 * k) * s, h(6 * k + 1) * s, h(6 * k + 2) * s),
                    dir: Vec3::new(h(6 * k + 3), h(6 * k + 4), h(6 * k + 5)),
                }
            })
            .collect();
        let n = rays.len();
        let mut near = vec![Hit::NONE; n];
        let mut at = vec![0; n];
        let mut uv = vec![[0.0; 2]; n];
        bvh.nearest_single_uv(&rays, RayBounds::Whole, &mut near, &mut at, &mut uv);
        for (h, &a) in near.iter().zip(&at) {
            // The position is that of the hit triangle's leaf record.
            assert_eq!(h.is_hit(), a != u32::MAX);
            if h.is_hit() {
                assert_eq!(bvh.tris[a as usize].index, h.triangle);
            }
        }
        let mut any = vec![false; n];
        let (lo, cut) = (vec![0.0f32; n], vec![0.5f32; n]);
        bvh.any_hit_single(&rays, RayBounds::PerRay { lo: &lo, hi: &cut }, &mut any);
        let mut count = vec![0; n];
        bvh.count_hits_single(&rays, &mut count);
        for (i, r) in rays.iter().enumerate() {
            let pr = PreparedRay::new(r);
            let mut want = Hit::NONE;
            let mut all = 0;
            let mut within = false;
            for k in 0..mesh.num_triangles() {
                let [a, b, c] = mesh.corners(k);
                if let Some(t) = pr.intersect(a, b, c) {
                    want.update(t, k as u32);
                    all += 1;
                    within |= t <= 0.5;
                }
            }
            assert_eq!(near[i], want, "ray {i}");
            if want.is_hit() {
                // The barycentrics are the test's own, bit for bit.
                let [a, b, c] = mesh.corners(want.triangle as usize);
                assert_eq!(
                    pr.barycentrics(a, b, c).map(|x| x.map(f32::to_bits)),
                    Some(uv[i].map(f32::to_bits)),
                    "ray {i}"
                );
            }
            assert_eq!(count[i], all, "ray {i}");
            assert_eq!(any[i], within, "ray {i}");
        }
    }

    crate::simd_dispatch! {
        fn children_dispatch(n: &WideNode, ray: &Ray) -> (u32, [f32; WIDTH]) {
            children(n, &SlabRay::new(ray.origin.to_array(), ray.dir.to_array()), 0.0, f32::INFINITY)
        }
    }

    /// The children test enters only boxes the ray crosses, at every SIMD level (a build
    /// whose slab test entered every child still found the right hits, only slowly).
    #[test]
    fn children_test_culls() {
        let bvh = Bvh::build(&crate::test_util::icosphere(3, 1.0));
        let ray = Ray {
            origin: Vec3::new(0.0, 0.0, -3.0),
            dir: Vec3::new(0.01, 0.3, 1.0),
        };
        let n = &bvh.nodes[0];
        let (mask, tn) = children_dispatch(n, &ray);
        for c in 0..WIDTH {
            if n.child[c] == 0 {
                continue;
            }
            // Brute force in f64: the entry and exit of the box along the ray.
            let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
            for a in 0..3 {
                let (o, d) = (ray.origin.axis(a) as f64, ray.dir.axis(a) as f64);
                let t0 = (n.lo[a][c] as f64 - o) / d;
                let t1 = (n.hi[a][c] as f64 - o) / d;
                lo = lo.max(t0.min(t1));
                hi = hi.min(t0.max(t1));
            }
            assert_eq!(mask >> c & 1 == 1, lo <= hi, "child {c}");
            assert!(
                (tn[c] as f64 - lo.max(0.0)).abs() < 1e-5 || lo > hi,
                "child {c}"
            );
        }
    }
}
