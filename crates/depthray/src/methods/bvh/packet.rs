//! Packets of 4x4 primary rays: setup, the interval-arithmetic test of a whole packet against
//! all children of a wide node, the per-ray slab test, and the shared watertight triangle test
//! evaluated for every ray of the packet at once.
//!
//! Kernels are plain Rust over `[f32; 16]` lane arrays (one AVX-512 register, two AVX2, four
//! SSE2 ones); [`super::traverse`] compiles them per SIMD level through `crate::simd_dispatch!`.
//! Rust never contracts or reassociates float operations, so every level computes the same
//! IEEE results.

// Lane loops index several fixed-width arrays by lane on purpose: that is the form LLVM
// auto-vectorises (see `PreparedRay::nearest_soa`).
#![allow(clippy::needless_range_loop)]

use crate::camera::Ray;
use crate::intersect::PreparedRay;

use super::wide::{WideNode, WIDTH};

/// Rays per packet.
pub const LANES: usize = 16;
/// Packet footprint in pixels: lane `l` is pixel `(u0 + l % PACKET_W, v0 + l / PACKET_W)`.
pub const PACKET_W: u32 = 4;
pub const PACKET_H: u32 = 4;

pub type F = [f32; LANES];

/// The `active` mask of a packet whose every lane holds a ray.
pub const ALL_LANES: u32 = u32::MAX >> (32 - LANES);

/// Relative slack of every conservative box comparison (far slab distance and the best hit
/// distance are multiplied by it). pbrt's robust slab test needs `1 + 2 * gamma(3)`
/// (`gamma(n) = n eps / (1 - n eps)`, `eps = 2^-24`, about `1 + 3.6e-7`) to absorb its own
/// rounding; we take `1 + 2^-14` (about 170 times more) so that it also absorbs the few-ulp
/// slack of the watertight triangle test (a hit reported for a ray passing a hair outside a
/// triangle whose edge lies in a box face) and the rounding of the hit distances compared
/// against it. The cost is invisible (boxes grow by 0.006 % of the ray distance).
pub const BOX_SLACK: f32 = 1.0 + 1.0 / 16384.0;

/// See [`Packet::loose`]. A 4x4 packet of a 40° view at 1024² has inverse directions within a
/// few percent of each other unless a component is near zero: 1.25, 2 and 3 changed the
/// instructions per 1024² view (Dragon, Bunny) by under 0.2 %.
pub const LOOSE_RATIO: f32 = 1.5;

/// The packet's rays along one axis, as intervals: what the interval-arithmetic box test uses.
#[derive(Clone, Copy, Debug, Default)]
pub struct IaAxis {
    pub o_lo: f32,
    pub o_hi: f32,
    pub i_lo: f32,
    pub i_hi: f32,
    /// Every direction component has its sign bit set (so the near plane is the box's max).
    pub neg: bool,
    /// Directions of both signs: this axis gives no bound (the interval of `1/d` would
    /// contain both infinities).
    pub free: bool,
    /// Some `1/d` is infinite: products may be `0 * inf = NaN`, which must count as "inside".
    pub infinite: bool,
    /// All origins coincide (perspective): two products instead of four.
    pub common_origin: bool,
}

/// A packet of [`LANES`] rays. Inactive lanes (outside the image, or skipped rows) carry a
/// copy of an active ray, so interval bounds over all lanes are bounds over the active ones;
/// their best distance is `-inf`, so no box or triangle ever updates them.
pub struct Packet {
    pub active: u32,
    /// Origin, direction and inverse direction per axis and lane (IEEE `1 / d`, infinite for
    /// `d = 0`).
    pub o: [F; 3],
    pub d: [F; 3],
    pub inv: [F; 3],
    /// The watertight test's frame, computed exactly as `PreparedRay::new` does: axis
    /// permutation `k = [kx, ky, kz]`, shear `s = [sx, sy, sz]` and the permuted origin.
    pub k: [[u32; LANES]; 3],
    pub s: [F; 3],
    pub ok: [F; 3],
    /// `Some(k)` when every lane has the same permutation (almost every primary packet): the
    /// triangle corners are then permuted once and broadcast.
    pub uniform: Option<[usize; 3]>,
    /// Whether `k`, `s`, `ok` and `uniform` are set ([`Packet::frame`]).
    pub framed: bool,
    /// Some axis has directions of both signs, or inverse directions whose magnitudes differ by
    /// more than [`LOOSE_RATIO`]: the interval test is weak for this packet, so traversal tests
    /// inner children per ray too.
    pub loose: bool,
    pub ia: [IaAxis; 3],
}

/// The entry and exit distances of a ray (origin `o`, inverse direction `inv`) through the
/// slab `lo..hi` of one axis; a NaN distance (`0 * inf`: the ray lies in a slab plane) counts
/// as inside, never as a miss.
#[inline(always)]
pub(super) fn slab(lo: f32, hi: f32, o: f32, inv: f32) -> (f32, f32) {
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    if t0.is_nan() | t1.is_nan() {
        (f32::NEG_INFINITY, f32::INFINITY)
    } else {
        (fmin(t0, t1), fmax(t0, t1))
    }
}

#[inline(always)]
pub(super) fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}
#[inline(always)]
pub(super) fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Lane-wise reduction as a tree of halvings (16 -> 8 -> 4 -> 2 -> 1), the form that compiles
/// to a few vector min/max instructions; a left fold compiles to a serial chain of 16 scalar
/// compares, which was most of the packet setup. `op` is `fmin` or `fmax`, on values that are
/// never NaN (origins and IEEE inverses of finite directions).
#[inline(always)]
pub fn reduce(a: &F, op: impl Fn(f32, f32) -> f32) -> f32 {
    let mut m = *a;
    let mut n = LANES / 2;
    while n > 0 {
        for i in 0..n {
            m[i] = op(m[i], m[i + n]);
        }
        n /= 2;
    }
    m[0]
}

/// The largest lane of `t` (`-inf` lanes are inactive).
#[inline(always)]
pub fn lanes_max(t: &F) -> f32 {
    reduce(t, fmax)
}

impl Packet {
    /// A packet with no rays yet: fill [`Packet::o`] and [`Packet::d`], then [`Packet::load`].
    /// One packet is reused for every packet of a band (it is 1.3 KB: returning a fresh one by
    /// value per packet was a measurable copy).
    pub fn empty() -> Packet {
        Packet {
            active: 0,
            o: [[0.0; LANES]; 3],
            d: [[0.0; LANES]; 3],
            inv: [[0.0; LANES]; 3],
            k: [[0; LANES]; 3],
            s: [[0.0; LANES]; 3],
            ok: [[0.0; LANES]; 3],
            uniform: None,
            framed: false,
            loose: false,
            ia: [IaAxis::default(); 3],
        }
    }

    /// Prepares the rays in `o` and `d` for traversal; lanes whose bit is clear in `active` are
    /// ignored (`active != 0`). `common_origin`: every active lane has the same origin (a
    /// perspective camera), which the interval test then exploits. The watertight test's
    /// frame is left for [`Packet::frame`]: a packet that reaches no leaf (most packets off
    /// the silhouette) never needs it.
    #[inline(always)]
    pub fn load(&mut self, active: u32, common_origin: bool) {
        debug_assert!(active != 0);
        self.active = active;
        self.framed = false;
        let first = active.trailing_zeros() as usize;
        let full = active == ALL_LANES;
        self.loose = false;
        if !full {
            // A separate loop: inside the axis loop below, the lane flags were computed (and
            // spilled) for every packet.
            for a in 0..3 {
                let (of, df) = (self.o[a][first], self.d[a][first]);
                for l in 0..LANES {
                    let on = active & (1 << l) != 0;
                    self.o[a][l] = if on { self.o[a][l] } else { of };
                    self.d[a][l] = if on { self.d[a][l] } else { df };
                }
            }
        }
        for a in 0..3 {
            let (o, d, inv) = (&self.o[a], &self.d[a], &mut self.inv[a]);
            for l in 0..LANES {
                inv[l] = 1.0 / d[l];
            }
            let (o_lo, o_hi) = if common_origin {
                (o[0], o[0])
            } else {
                (reduce(o, fmin), reduce(o, fmax))
            };
            let (i_lo, i_hi) = (reduce(inv, fmin), reduce(inv, fmax));
            // Signs and infinities from the extremes, not from flags per lane (those made the
            // loop above scalar, a spilled flag per lane: 10 % of a Bunny 1024² view). `1 / d`
            // has the sign of `d` and is zero only for an infinite `d`, so every direction is
            // negative iff the largest inverse is below zero, and some inverse is infinite iff
            // an extreme is. An infinite (or NaN) direction component leaves the axis `free`,
            // which only skips its bound.
            let (neg, pos) = (i_hi < 0.0, i_lo > 0.0);
            let infinite = i_lo.is_infinite() | i_hi.is_infinite();
            let (m_lo, m_hi) = (i_lo.abs().min(i_hi.abs()), i_lo.abs().max(i_hi.abs()));
            self.loose |= !(neg || pos) || m_hi > LOOSE_RATIO * m_lo;
            self.ia[a] = IaAxis {
                o_lo,
                o_hi,
                i_lo,
                i_hi,
                neg,
                free: !(neg || pos),
                infinite,
                common_origin: o_lo == o_hi,
            };
        }
    }

    /// Computes the watertight test's frame (once per packet, at its first leaf).
    #[inline(always)]
    pub fn frame(&mut self) {
        if self.framed {
            return;
        }
        self.framed = true;
        // `PreparedRay::new`'s frame as lane loops with selects, so that this setup vectorises
        // (one lane at a time, with branches, it was a fifth of the render at 1024x1024). The
        // values selected and the divisions are exactly those of `PreparedRay::new`.
        let sel = |k: u32, v: [f32; 3]| {
            if k == 0 {
                v[0]
            } else if k == 1 {
                v[1]
            } else {
                v[2]
            }
        };
        let (o, d) = (&self.o, &self.d);
        for l in 0..LANES {
            let dl = [d[0][l], d[1][l], d[2][l]];
            let ol = [o[0][l], o[1][l], o[2][l]];
            let (ax, ay, az) = (dl[0].abs(), dl[1].abs(), dl[2].abs());
            let kz: u32 = if ax > ay && ax > az {
                0
            } else if ay > az {
                1
            } else {
                2
            };
            let kx0 = if kz == 2 { 0 } else { kz + 1 };
            let ky0 = if kx0 == 2 { 0 } else { kx0 + 1 };
            let dz = sel(kz, dl);
            let (kx, ky) = if dz < 0.0 { (ky0, kx0) } else { (kx0, ky0) };
            self.k[0][l] = kx;
            self.k[1][l] = ky;
            self.k[2][l] = kz;
            self.s[0][l] = sel(kx, dl) / dz;
            self.s[1][l] = sel(ky, dl) / dz;
            self.s[2][l] = 1.0 / dz;
            self.ok[0][l] = sel(kx, ol);
            self.ok[1][l] = sel(ky, ol);
            self.ok[2][l] = sel(kz, ol);
        }
        let k = &self.k;
        let mut same = true;
        for l in 0..LANES {
            same &= (k[0][l] == k[0][0]) & (k[1][l] == k[1][0]) & (k[2][l] == k[2][0]);
        }
        self.uniform = same.then_some([k[0][0], k[1][0], k[2][0]].map(|k| k as usize));
    }

    /// A packet of arbitrary rays (any origins; inactive lanes ignored).
    pub fn from_rays(rays: &[Ray; LANES], active: u32) -> Packet {
        let mut p = Packet::empty();
        for (l, r) in rays.iter().enumerate() {
            p.set_ray(l, r);
        }
        p.load(active, false);
        p
    }

    /// Lane `l`'s origin and direction (before [`Packet::load`]).
    #[inline(always)]
    pub fn set_ray(&mut self, l: usize, r: &Ray) {
        let (ro, rd) = (r.origin.to_array(), r.dir.to_array());
        for a in 0..3 {
            self.o[a][l] = ro[a];
            self.d[a][l] = rd[a];
        }
    }

    /// Interval-arithmetic test of the whole packet against every child box of `n` (Wald,
    /// Boulos, Shirley, "Ray Tracing Deformable Scenes Using Dynamic Bounding Volume
    /// Hierarchies", ACM TOG 26(1), 2007: the packet's origins and inverse directions as
    /// intervals bound every ray's slab distances; a cheap stand-in for Reshetov's frustum
    /// planes). Returns the mask of children some ray may hit within `(0, t_max]` and a lower
    /// bound of the entry distance of each (for nearest-first order).
    ///
    /// Conservative: each bound is an extreme of products that, rounding being monotone,
    /// bound each ray's own rounded slab distances; `0 * inf = NaN` counts as inside.
    ///
    /// The shift-and-or mask at the end is vectorised in pieces (lanes 0 and 5 scalar), about
    /// a tenth of a view's instructions; not better (instructions per Dragon 1024² view):
    /// `lo <= hi` as the occupancy test instead of `child != 0`, +0.3 %; the flags as bytes
    /// gathered by one multiply, +0.5 %; the mask as a tree-reduced sum of powers of two,
    /// +2.5 %; a branch-free path for packets whose three axes have a common origin and finite
    /// inverses, +7.6 %.
    #[inline(always)]
    pub fn ia_test(&self, n: &WideNode, t_max: f32) -> (u32, [f32; WIDTH]) {
        let mut tn = [0.0f32; WIDTH];
        let mut tf = [f32::INFINITY; WIDTH];
        for a in 0..3 {
            let ia = &self.ia[a];
            if ia.free {
                continue;
            }
            let (near, far) = if ia.neg {
                (&n.hi[a], &n.lo[a])
            } else {
                (&n.lo[a], &n.hi[a])
            };
            if ia.common_origin && !ia.infinite {
                for c in 0..WIDTH {
                    let dn = near[c] - ia.o_lo;
                    let df = far[c] - ia.o_lo;
                    let lo = fmin(dn * ia.i_lo, dn * ia.i_hi);
                    let hi = fmax(df * ia.i_lo, df * ia.i_hi);
                    tn[c] = fmax(tn[c], lo);
                    tf[c] = fmin(tf[c], hi);
                }
            } else {
                for c in 0..WIDTH {
                    let (n0, n1) = (near[c] - ia.o_lo, near[c] - ia.o_hi);
                    let (f0, f1) = (far[c] - ia.o_lo, far[c] - ia.o_hi);
                    let pn = [n0 * ia.i_lo, n0 * ia.i_hi, n1 * ia.i_lo, n1 * ia.i_hi];
                    let pf = [f0 * ia.i_lo, f0 * ia.i_hi, f1 * ia.i_lo, f1 * ia.i_hi];
                    let mut lo = f32::INFINITY;
                    let mut hi = f32::NEG_INFINITY;
                    for q in 0..4 {
                        lo = fmin(
                            lo,
                            if pn[q].is_nan() {
                                f32::NEG_INFINITY
                            } else {
                                pn[q]
                            },
                        );
                        hi = fmax(hi, if pf[q].is_nan() { f32::INFINITY } else { pf[q] });
                    }
                    tn[c] = fmax(tn[c], lo);
                    tf[c] = fmin(tf[c], hi);
                }
            }
        }
        let limit = t_max * BOX_SLACK;
        let mut mask = 0u32;
        for c in 0..WIDTH {
            let hit = (n.child[c] != 0) & (tn[c] <= tf[c] * BOX_SLACK) & (tn[c] <= limit);
            mask |= (hit as u32) << c;
        }
        (mask, tn)
    }

    /// pbrt's robust slab test (`Bounds3::IntersectP`, far distances scaled up; see
    /// [`BOX_SLACK`]) of every ray against child `c` of `n`, within `(0, best[l]]`. NaN slab
    /// distances (`0 * inf`: a ray in a slab's plane) count as inside, never as a miss.
    #[inline(always)]
    pub fn ray_box(&self, n: &WideNode, c: usize, best: &F) -> u32 {
        let mut tn = [0.0f32; LANES];
        let mut tf = [f32::INFINITY; LANES];
        for a in 0..3 {
            let (lo, hi) = (n.lo[a][c], n.hi[a][c]);
            for l in 0..LANES {
                let (near, far) = slab(lo, hi, self.o[a][l], self.inv[a][l]);
                tn[l] = fmax(tn[l], near);
                tf[l] = fmin(tf[l], far);
            }
        }
        let mut mask = 0u32;
        for l in 0..LANES {
            let hit = (tn[l] <= tf[l] * BOX_SLACK) & (tn[l] <= best[l] * BOX_SLACK);
            mask |= (hit as u32) << l;
        }
        mask
    }

    /// The watertight test of `PreparedRay::intersect` for every lane against one triangle
    /// (`p[3 * corner + axis]`), the same operations in the same order, as `nearest_soa` does
    /// for one ray and many triangles. Returns per lane `t` (`+inf` where it misses), the edge
    /// functions `v`, `w` and their sum with `u`, `det` (a hit's barycentrics are
    /// `[v / det, w / det]`, as [`PreparedRay::barycentrics`] computes them), and the mask of
    /// lanes where an edge function rounded to zero: those need the f64 fallback, so the
    /// caller redoes them with [`Packet::exact`]. `v`, `w` and `det` are zero unless `VWD`
    /// (a renderer needs none, and LLVM left their dead stores in the lane loop). Needs
    /// [`Packet::frame`].
    #[inline(always)]
    pub fn triangle_vwd<const VWD: bool>(&self, p: &[f32; 9]) -> (F, [F; 3], u32) {
        debug_assert!(self.framed);
        match self.uniform {
            Some(k) => self.triangle_with::<VWD>(|_, c, w| p[3 * c + k[w]]),
            None => self.triangle_with::<VWD>(|l, c, w| {
                let k = self.k[w][l];
                let q = &p[3 * c..3 * c + 3];
                if k == 0 {
                    q[0]
                } else if k == 1 {
                    q[1]
                } else {
                    q[2]
                }
            }),
        }
    }

    /// `pick(lane, corner, w)`: coordinate `k[w]` of the corner, for the lane's permutation.
    #[inline(always)]
    fn triangle_with<const VWD: bool>(
        &self,
        pick: impl Fn(usize, usize, usize) -> f32,
    ) -> (F, [F; 3], u32) {
        let mut t_out = [f32::INFINITY; LANES];
        let mut vwd = [[0.0f32; LANES]; 3];
        let mut zero = 0u32;
        let [okx, oky, okz] = &self.ok;
        let [sx, sy, sz] = &self.s;
        for l in 0..LANES {
            // `a = p0 - origin`, then `a[kz]`: the subtraction of the same two numbers.
            let az = pick(l, 0, 2) - okz[l];
            let bz = pick(l, 1, 2) - okz[l];
            let cz = pick(l, 2, 2) - okz[l];
            let ax = (pick(l, 0, 0) - okx[l]) - sx[l] * az;
            let ay = (pick(l, 0, 1) - oky[l]) - sy[l] * az;
            let bx = (pick(l, 1, 0) - okx[l]) - sx[l] * bz;
            let by = (pick(l, 1, 1) - oky[l]) - sy[l] * bz;
            let cx = (pick(l, 2, 0) - okx[l]) - sx[l] * cz;
            let cy = (pick(l, 2, 1) - oky[l]) - sy[l] * cz;
            let u = cx * by - cy * bx;
            let v = ax * cy - ay * cx;
            let w = bx * ay - by * ax;
            let z = (u == 0.0) | (v == 0.0) | (w == 0.0);
            zero |= (z as u32) << l;
            let mixed = ((u < 0.0) | (v < 0.0) | (w < 0.0)) & ((u > 0.0) | (v > 0.0) | (w > 0.0));
            let det = u + v + w;
            if VWD {
                [vwd[0][l], vwd[1][l], vwd[2][l]] = [v, w, det];
            }
            let t = ((u * az + v * bz + w * cz) * sz[l]) / det;
            // The shared test also asks `det != 0` and `t < inf`; both are implied here: a
            // zero `det` makes `t` infinite or NaN, and an infinite `t` is the miss value.
            // Spelled out, LLVM turned `0 < t < inf` into integer range checks, a tenth of
            // the kernel.
            let ok = !mixed & (t > 0.0);
            t_out[l] = if ok { t } else { f32::INFINITY };
        }
        (t_out, vwd, zero)
    }

    /// Lane `l` against one triangle with the shared scalar test itself (f64 fallback
    /// included).
    pub fn exact(&self, l: usize, p: &[f32; 9]) -> Option<f32> {
        use crate::geom::Vec3;
        let c = |i: usize| Vec3::new(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
        let lane = |v: &[F; 3]| Vec3::new(v[0][l], v[1][l], v[2][l]);
        let ray = Ray {
            origin: lane(&self.o),
            dir: lane(&self.d),
        };
        PreparedRay::new(&ray).intersect(c(0), c(1), c(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec3;
    use crate::test_util::hash01;

    fn h(k: u64) -> f32 {
        hash01(k) as f32 * 2.0 - 1.0
    }

    /// The lane kernel equals `PreparedRay::intersect` bit for bit, uniform or not.
    #[test]
    fn lanes_match_the_shared_test() {
        let mesh = crate::test_util::perturbed_icosphere(2, 1.0, 0.2);
        for k in 0..300u64 {
            let rays: [Ray; LANES] = std::array::from_fn(|l| {
                let j = k * 1000 + l as u64 * 10;
                // Half the packets share one origin and nearly one direction (uniform frame).
                let spread = if k % 2 == 0 { 0.05 } else { 1.0 };
                Ray {
                    origin: Vec3::new(h(j) * 0.3, h(j + 1) * 0.3, h(j + 2) * 0.3),
                    dir: Vec3::new(
                        0.3 + h(j + 3) * spread,
                        -0.2 + h(j + 4) * spread,
                        0.9 + h(j + 5) * spread,
                    ),
                }
            });
            let mut pk = Packet::from_rays(&rays, ALL_LANES);
            pk.frame();
            for i in 0..mesh.num_triangles() {
                let c = mesh.corners(i);
                let mut p = [0.0; 9];
                for (ci, v) in c.iter().enumerate() {
                    p[3 * ci..3 * ci + 3].copy_from_slice(&v.to_array());
                }
                let (t, [v, w, det], zero) = pk.triangle_vwd::<true>(&p);
                for (l, ray) in rays.iter().enumerate() {
                    let pr = PreparedRay::new(ray);
                    let expect = pr.intersect(c[0], c[1], c[2]);
                    if zero & (1 << l) != 0 {
                        assert_eq!(pk.exact(l, &p), expect);
                    } else {
                        let got = (t[l] < f32::INFINITY).then_some(t[l]);
                        assert_eq!(got.map(f32::to_bits), expect.map(f32::to_bits));
                        if got.is_some() {
                            let uv = [v[l] / det[l], w[l] / det[l]];
                            let want = pr.barycentrics(c[0], c[1], c[2]).unwrap();
                            assert_eq!(uv.map(f32::to_bits), want.map(f32::to_bits));
                        }
                    }
                }
            }
        }
    }
}
