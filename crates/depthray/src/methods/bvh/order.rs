//! An order of incoherent rays in which neighbours take similar paths through a BVH, so that
//! tracing them in that order finds its nodes and leaves in cache.
//!
//! Each ray gets a 24-bit key: the Morton code of six coordinates quantised to four bits, the
//! point where the ray enters the mesh's box and its unit direction (the 5D ray space of
//! Garanzha and Loop, "Fast Ray Sorting and Breadth-First Packet Traversal for GPU Ray
//! Tracing", 2010, here with the entry point rather than the origin, so that rays from far
//! away that cross the same region sort together). Rays that miss the box sort last. The order
//! is a least-significant-digit radix sort of the keys (stable: equal keys keep their input
//! order), so it depends on the rays only, never on the thread count.

use rayon::prelude::*;

use crate::camera::Ray;

/// Bits per coordinate of the key.
const BITS: u32 = 4;

/// The key of a ray that misses the box: the largest key.
const MISS: u32 = (1 << (6 * BITS)) - 1;

/// Bits per radix-sort pass (two passes cover the key).
const DIGIT: u32 = 12;

/// The positions `0..rays.len()` in an order in which neighbouring rays are close in entry
/// point (into the box `lo..hi`) and direction.
pub fn coherent_order(rays: &[Ray], lo: [f32; 3], hi: [f32; 3]) -> Vec<u32> {
    let keys: Vec<u32> = rays.par_iter().map(|r| key(r, lo, hi)).collect();
    radix_order(&keys)
}

/// The key of one ray (see the module docs); [`MISS`] for a ray that misses the box.
fn key(r: &Ray, lo: [f32; 3], hi: [f32; 3]) -> u32 {
    let o = r.origin.to_array();
    let d = r.dir.to_array();
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for a in 0..3 {
        let inv = 1.0 / d[a];
        let (n, f) = ((lo[a] - o[a]) * inv, (hi[a] - o[a]) * inv);
        // NaN (the ray in a slab plane) narrows nothing.
        t0 = t0.max(n.min(f));
        t1 = t1.min(n.max(f));
    }
    if t0 > t1 {
        return MISS;
    }
    let cells = (1u32 << BITS) as f32;
    let q = |x: f32| x.clamp(0.0, cells - 1.0) as u32;
    let half = 0.5 * cells / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let mut c = [0u32; 6];
    for a in 0..3 {
        let side = hi[a] - lo[a];
        let p = o[a] + t0 * d[a];
        c[a] = q(if side > 0.0 {
            (p - lo[a]) * (cells / side)
        } else {
            0.0
        });
        c[3 + a] = q(d[a] * half + 0.5 * cells);
    }
    // Bit `b` of coordinate `a` goes to bit `6 b + 5 - a`.
    c.iter()
        .enumerate()
        .fold(0, |k, (a, &x)| k | SPREAD[x as usize] << (5 - a))
}

/// `SPREAD[x]`: bit `b` of `x` moved to bit `6 b`.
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

    /// The order is a permutation, sorted by key, stable among equal keys, and puts rays that
    /// miss the box last.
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
        let order = coherent_order(&rays, lo, hi);
        let mut seen = vec![false; rays.len()];
        for &i in &order {
            assert!(!std::mem::replace(&mut seen[i as usize], true));
        }
        assert!(seen.iter().all(|&s| s));
        let keys: Vec<u32> = order
            .iter()
            .map(|&i| key(&rays[i as usize], lo, hi))
            .collect();
        for (w, k) in order.windows(2).zip(keys.windows(2)) {
            assert!(k[0] < k[1] || (k[0] == k[1] && w[0] < w[1]));
        }
        // A ray away from the box misses it; one through its centre does not.
        let away = Ray {
            origin: Vec3::new(2.0, 0.0, 0.0),
            dir: Vec3::new(1.0, 0.0, 0.0),
        };
        let through = Ray {
            origin: Vec3::new(2.0, 0.0, 0.0),
            dir: Vec3::new(-1.0, 0.0, 0.0),
        };
        assert_eq!(key(&away, lo, hi), MISS);
        assert!(key(&through, lo, hi) < MISS);
        assert!(keys.contains(&MISS) && keys.last() == Some(&MISS));
    }
}
