//! An order of incoherent rays in which neighbours take similar paths through a BVH, so that
//! tracing them in that order finds its nodes and leaves in cache (on big meshes single rays
//! wait on memory far more than they compute).
//!
//! Each ray gets a 24-bit key: the Morton code of six coordinates quantised to four bits, the
//! point where the ray enters a box around the scene and its unit direction (the 5D ray space
//! of Garanzha and Loop, "Fast Ray Sorting and Breadth-First Packet Traversal for GPU Ray
//! Tracing", 2010, here with the entry point rather than the origin, so that rays from far
//! away that cross the same region sort together). Rays that miss the box sort last. The order
//! is a least-significant-digit radix sort of the keys (stable: equal keys keep their input
//! order), so it depends on the rays only, never on the thread count; it changes only the
//! order in which rays are traced, never a result.

use rayon::prelude::*;

use crate::camera::Ray;

/// Bits per coordinate of the key.
const BITS: u32 = 4;

/// Cells per coordinate of the key.
const CELLS: f32 = (1u32 << BITS) as f32;

/// The box of [`key`]: corners and cells per unit length along each axis.
struct KeyBox {
    lo: [f32; 3],
    hi: [f32; 3],
    scale: [f32; 3],
}

/// The key of a ray that misses the box: the largest key.
const MISS: u32 = (1 << (6 * BITS)) - 1;

/// Bits per radix-sort pass (two passes cover the key).
const DIGIT: u32 = 12;

/// A permutation of rays: `positions()[k]` is the ray traced `k`-th.
pub struct RayOrder {
    order: Vec<u32>,
    /// `inverse[order[k]] = k`.
    inverse: Vec<u32>,
}

impl RayOrder {
    /// The `n` rays `ray(i)` (origin and direction) in an order in which neighbours are close
    /// in entry point into the box `lo..hi` and in direction (see the module docs).
    pub fn coherent(
        n: usize,
        ray: impl Fn(usize) -> Ray + Sync,
        lo: [f32; 3],
        hi: [f32; 3],
    ) -> RayOrder {
        assert!(n < u32::MAX as usize);
        let b = KeyBox::new(lo, hi);
        let mut keys = vec![0u32; n];
        keys.par_chunks_mut(KEY_TASK)
            .enumerate()
            .for_each(|(k, out)| keys_dispatch(&ray, k * KEY_TASK, &b, out));
        let order = radix_order(&keys);
        let mut inverse = vec![0u32; n];
        for (k, &i) in order.iter().enumerate() {
            inverse[i as usize] = k as u32;
        }
        RayOrder { order, inverse }
    }

    /// The positions of the rays in tracing order.
    pub fn positions(&self) -> &[u32] {
        &self.order
    }

    /// Results computed in tracing order (`sorted[k]` for ray `positions()[k]`) in the rays'
    /// own order.
    pub fn unsort<T: Copy + Send + Sync>(&self, sorted: &[T]) -> Vec<T> {
        assert_eq!(sorted.len(), self.inverse.len());
        self.inverse
            .par_iter()
            .map(|&k| sorted[k as usize])
            .collect()
    }
}

/// The key of one ray (see the module docs); [`MISS`] for a ray that misses the box (or has
/// no direction). The reference of [`keys_lanes`].
#[cfg(test)]
fn key(r: &Ray, b: &KeyBox) -> u32 {
    let (o, d) = (r.origin.to_array(), r.dir.to_array());
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for a in 0..3 {
        let inv = 1.0 / d[a];
        let (n, f) = ((b.lo[a] - o[a]) * inv, (b.hi[a] - o[a]) * inv);
        // NaN (the ray in a slab plane) loses both comparisons: it narrows nothing.
        let (n, f) = if n < f { (n, f) } else { (f, n) };
        t0 = if n > t0 { n } else { t0 };
        t1 = if f < t1 { f } else { t1 };
    }
    let len2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if t0 > t1 || len2 == 0.0 || !len2.is_finite() {
        return MISS;
    }
    let half = 0.5 * CELLS / len2.sqrt();
    let q = |x: f32| x.clamp(0.0, CELLS - 1.0) as u32;
    let mut c = [0u32; 6];
    for a in 0..3 {
        c[a] = q((o[a] + t0 * d[a] - b.lo[a]) * b.scale[a]);
        c[3 + a] = q(d[a] * half + 0.5 * CELLS);
    }
    // Bit `b` of coordinate `a` goes to bit `6 b + 5 - a`.
    c.iter()
        .enumerate()
        .fold(0, |k, (a, &x)| k | SPREAD[x as usize] << (5 - a))
}

impl KeyBox {
    fn new(lo: [f32; 3], hi: [f32; 3]) -> KeyBox {
        let scale = [0, 1, 2].map(|a| {
            let side = hi[a] - lo[a];
            if side > 0.0 {
                CELLS / side
            } else {
                0.0
            }
        });
        KeyBox { lo, hi, scale }
    }
}

/// Keys per parallel task.
const KEY_TASK: usize = 4096;

/// Keys of the rays `ray(first + j)` into `out[j]` (see the module docs; [`MISS`] for a ray
/// that misses the box or has no direction), eight at a time as lane loops (the form LLVM
/// vectorises).
#[inline(always)]
fn keys_lanes(ray: &(impl Fn(usize) -> Ray + Sync), first: usize, b: &KeyBox, out: &mut [u32]) {
    const L: usize = 8;
    for (c, out) in out.chunks_mut(L).enumerate() {
        let m = out.len();
        let r: [Ray; L] = std::array::from_fn(|l| ray(first + c * L + l.min(m - 1)));
        let mut t0 = [0.0f32; L];
        let mut t1 = [f32::INFINITY; L];
        let mut len2 = [0.0f32; L];
        for a in 0..3 {
            for l in 0..L {
                let (o, d) = (r[l].origin.to_array()[a], r[l].dir.to_array()[a]);
                let inv = 1.0 / d;
                let (n, f) = ((b.lo[a] - o) * inv, (b.hi[a] - o) * inv);
                let (n, f) = if n < f { (n, f) } else { (f, n) };
                t0[l] = if n > t0[l] { n } else { t0[l] };
                t1[l] = if f < t1[l] { f } else { t1[l] };
                len2[l] += d * d;
            }
        }
        let mut k = [0u32; L];
        for a in 0..3 {
            for l in 0..L {
                let (o, d) = (r[l].origin.to_array()[a], r[l].dir.to_array()[a]);
                let half = 0.5 * CELLS / len2[l].sqrt();
                let q = |x: f32| x.clamp(0.0, CELLS - 1.0) as u32;
                let p = q((o + t0[l] * d - b.lo[a]) * b.scale[a]);
                let v = q(d * half + 0.5 * CELLS);
                k[l] |= spread(p) << (5 - a) | spread(v) << (2 - a);
            }
        }
        for l in 0..m {
            let miss = t0[l] > t1[l] || len2[l] == 0.0 || !len2[l].is_finite();
            out[l] = if miss { MISS } else { k[l] };
        }
    }
}

crate::simd_dispatch! {
    fn keys_dispatch(ray: &(impl Fn(usize) -> Ray + Sync), first: usize, b: &KeyBox, out: &mut [u32]) -> () {
        keys_lanes(ray, first, b, out)
    }
}

/// Bit `b` of a [`BITS`]-bit `x` moved to bit `6 b`.
#[inline(always)]
fn spread(x: u32) -> u32 {
    (x & 1) | (x & 2) << 5 | (x & 4) << 10 | (x & 8) << 15
}

/// `SPREAD[x]`: bit `b` of `x` moved to bit `6 b`.
#[cfg(test)]
const SPREAD: [u32; 1 << BITS] = {
    let mut t = [0u32; 1 << BITS];
    let mut x = 0;
    while x < t.len() {
        let mut b = 0;
        while b < BITS {
            t[x] |= ((x as u32 >> b) & 1) << (6 * b);
            b += 1;
        }
        x += 1;
    }
    t
};

/// The positions of `keys` sorted by key, stably: an LSD radix sort of `key << 32 | position`
/// on the key's bits, the histograms of every digit counted in one pass.
fn radix_order(keys: &[u32]) -> Vec<u32> {
    let n = keys.len();
    let mut a: Vec<u64> = keys
        .iter()
        .enumerate()
        .map(|(i, &k)| (k as u64) << 32 | i as u64)
        .collect();
    let buckets = 1usize << DIGIT;
    let passes = (6 * BITS).div_ceil(DIGIT) as usize;
    let digit = |x: u64, p: usize| ((x >> (32 + p as u32 * DIGIT)) as usize) & (buckets - 1);
    let mut count = vec![vec![0usize; buckets]; passes];
    for &x in &a {
        for (p, c) in count.iter_mut().enumerate() {
            c[digit(x, p)] += 1;
        }
    }
    let mut b = vec![0u64; n];
    for (p, c) in count.iter_mut().enumerate() {
        if c.iter().any(|&k| k == n) {
            // One bucket holds everything: this digit orders nothing.
            continue;
        }
        let mut at = 0;
        for k in c.iter_mut() {
            (*k, at) = (at, at + *k);
        }
        for &x in &a {
            let d = digit(x, p);
            b[c[d]] = x;
            c[d] += 1;
        }
        std::mem::swap(&mut a, &mut b);
    }
    a.into_iter().map(|x| x as u32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec3;
    use crate::test_util::hash01;

    /// The order is a permutation, sorted by key, stable among equal keys, puts rays that miss
    /// the box last, and `unsort` puts results back in the rays' order.
    #[test]
    fn order_is_a_stable_sort_by_key() {
        let h = |k: u64| hash01(k) as f32 * 4.0 - 2.0;
        let rays: Vec<Ray> = (0..5000u64)
            .map(|k| Ray {
                origin: Vec3::new(h(6 * k), h(6 * k + 1), h(6 * k + 2)),
                dir: Vec3::new(h(6 * k + 3), h(6 * k + 4), h(6 * k + 5)),
            })
            .collect();
        let (lo, hi) = ([-0.5; 3], [0.5; 3]);
        let b = KeyBox::new(lo, hi);
        let order = RayOrder::coherent(rays.len(), |i| rays[i], lo, hi);
        let pos = order.positions();
        let mut seen = vec![false; rays.len()];
        for &i in pos {
            assert!(!std::mem::replace(&mut seen[i as usize], true));
        }
        assert!(seen.iter().all(|&s| s));
        let keys: Vec<u32> = pos.iter().map(|&i| key(&rays[i as usize], &b)).collect();
        // The vectorised keys are the reference's, at every SIMD level and for a tail.
        let mut lanes = vec![0u32; rays.len() - 3];
        keys_dispatch(&|i| rays[i], 3, &b, &mut lanes);
        for (j, &k) in lanes.iter().enumerate() {
            assert_eq!(k, key(&rays[j + 3], &b), "ray {}", j + 3);
        }
        for (w, k) in pos.windows(2).zip(keys.windows(2)) {
            assert!(k[0] < k[1] || (k[0] == k[1] && w[0] < w[1]));
        }
        let sorted: Vec<u32> = pos.iter().map(|&i| i * 3).collect();
        let back = order.unsort(&sorted);
        assert!(back.iter().enumerate().all(|(i, &v)| v == 3 * i as u32));
        // A ray away from the box misses it, as does a ray with no direction; one through its
        // centre does not.
        let ray = |o: [f32; 3], d: [f32; 3]| Ray {
            origin: Vec3::from_array(o),
            dir: Vec3::from_array(d),
        };
        assert_eq!(key(&ray([2.0, 0.0, 0.0], [1.0, 0.0, 0.0]), &b), MISS);
        assert_eq!(key(&ray([0.0; 3], [0.0; 3]), &b), MISS);
        assert!(key(&ray([2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]), &b) < MISS);
        assert!(keys.contains(&MISS) && keys.last() == Some(&MISS));
    }
}
