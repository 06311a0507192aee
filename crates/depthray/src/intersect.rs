//! The one shared watertight ray–triangle test, used by every ray-based method.
//!
//! Woop, Benthin, Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013 (as in pbrt-v4's
//! `IntersectTriangle`): the ray is made the +z axis of a sheared frame, the 2D edge functions
//! are evaluated there, and an edge function that rounds to exactly zero is recomputed in f64.
//! A ray that passes through a shared edge or vertex therefore hits at least one of the
//! triangles that share it: no cracks. Every method calls this same code on the same f32 inputs,
//! so their images can be compared bit for bit.
//!
//! Conventions:
//! - double-sided: the winding does not matter;
//! - `t` is the ray parameter (`origin + t * dir`, `dir` not normalised); a hit needs `t > 0`;
//! - degenerate triangles (all edge functions zero, `det == 0`) never hit;
//! - ties: among hits with equal `t` the lower triangle index wins ([`Hit::closer_than`]), so
//!   the result never depends on the order in which a method visits triangles.

use crate::camera::Ray;
use crate::geom::Vec3;
use crate::simd::TriLanes;

/// A ray prepared for the watertight test: the permutation and shear that make its direction
/// the +z axis.
#[derive(Clone, Copy, Debug)]
pub struct PreparedRay {
    pub origin: Vec3,
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f32,
    sy: f32,
    sz: f32,
}

/// The nearest hit found so far: ray parameter and triangle index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    /// Triangle index, `u32::MAX` for no hit.
    pub triangle: u32,
}

impl Hit {
    pub const NONE: Hit = Hit {
        t: f32::INFINITY,
        triangle: u32::MAX,
    };

    pub fn is_hit(&self) -> bool {
        self.triangle != u32::MAX
    }

    /// The tie rule: nearer `t` first, then the lower triangle index.
    #[inline(always)]
    pub fn closer_than(&self, other: &Hit) -> bool {
        self.t < other.t || (self.t == other.t && self.triangle < other.triangle)
    }

    /// Keeps the closer of `self` and a candidate; true when the candidate replaced `self` (a
    /// depth update).
    #[inline(always)]
    pub fn update(&mut self, t: f32, triangle: u32) -> bool {
        let h = Hit { t, triangle };
        let closer = h.closer_than(self);
        if closer {
            *self = h;
        }
        closer
    }
}

impl PreparedRay {
    #[inline]
    pub fn new(ray: &Ray) -> PreparedRay {
        // Selects rather than branches (the axes of incoherent rays are unpredictable): kz is
        // the axis of the largest |component| (the later of equals), kx and ky follow it
        // cyclically, swapped where that component is negative to keep the winding of the
        // sheared frame right-handed.
        let d = ray.dir.to_array();
        let a = d.map(f32::abs);
        let x_largest = (a[0] > a[1]) & (a[0] > a[2]);
        let kz = if x_largest {
            0
        } else {
            2 - (a[1] > a[2]) as usize
        };
        let dz = d[kz];
        let (kx, ky) = ([1, 2, 0][kz], [2, 0, 1][kz]);
        let (kx, ky) = if dz < 0.0 { (ky, kx) } else { (kx, ky) };
        PreparedRay {
            origin: ray.origin,
            kx,
            ky,
            kz,
            sx: d[kx] / dz,
            sy: d[ky] / dz,
            sz: 1.0 / dz,
        }
    }

    /// The watertight test. Returns the ray parameter `t > 0` of the hit, if any. A ray with a
    /// zero direction never hits (its `sz` is infinite and every `t` is NaN or infinite).
    #[inline(always)]
    pub fn intersect(&self, p0: Vec3, p1: Vec3, p2: Vec3) -> Option<f32> {
        self.solve(p0, p1, p2).map(|s| s.0)
    }

    /// The barycentrics `(u, v)` of [`PreparedRay::intersect`]'s hit, if any: the hit point is
    /// `(1 - u - v) p0 + u p1 + v p2` (the edge functions of the same test, divided by their
    /// sum).
    pub fn barycentrics(&self, p0: Vec3, p1: Vec3, p2: Vec3) -> Option<[f32; 2]> {
        self.solve(p0, p1, p2)
            .map(|(_, [_, v, w], det)| [v / det, w / det])
    }

    /// [`PreparedRay::intersect`] with the hit's barycentric weights of `p0, p1, p2`: the same
    /// test (the same `t`, bit for bit).
    pub fn intersect_barycentric(&self, p0: Vec3, p1: Vec3, p2: Vec3) -> Option<BarycentricHit> {
        self.solve(p0, p1, p2)
            .map(|(t, [u, v, w], det)| BarycentricHit {
                t,
                barycentric: [u / det, v / det, w / det],
            })
    }

    /// The test itself: `(t, [u, v, w], det)` of a hit, the edge functions weighting `p0`,
    /// `p1`, `p2`.
    #[inline(always)]
    pub(crate) fn solve(&self, p0: Vec3, p1: Vec3, p2: Vec3) -> Option<(f32, [f32; 3], f32)> {
        // Index arrays rather than `Vec3::axis` (a match per access): this loop is the
        // innermost of `naive`, and the branches of the match made it about twice as slow.
        let a = (p0 - self.origin).to_array();
        let b = (p1 - self.origin).to_array();
        let c = (p2 - self.origin).to_array();
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        let (az, bz, cz) = (a[kz], b[kz], c[kz]);
        let ax = a[kx] - self.sx * az;
        let ay = a[ky] - self.sy * az;
        let bx = b[kx] - self.sx * bz;
        let by = b[ky] - self.sy * bz;
        let cx = c[kx] - self.sx * cz;
        let cy = c[ky] - self.sy * cz;

        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            // Exactly on an edge in f32: decide in f64 so that neighbours agree.
            let (ax, ay, bx, by, cx, cy) = (
                ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
            );
            u = (cx * by - cy * bx) as f32;
            v = (ax * cy - ay * cx) as f32;
            w = (bx * ay - by * ax) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t_scaled = (u * az + v * bz + w * cz) * self.sz;
        let t = t_scaled / det;
        // `t > 0` also rejects NaN (degenerate rays or overflowing coordinates).
        if t > 0.0 && t.is_finite() {
            Some((t, [u, v, w], det))
        } else {
            None
        }
    }
}

/// A hit of [`PreparedRay::intersect_barycentric`]: the ray parameter and the weights of the
/// triangle's corners `p0, p1, p2` (each in `[0, 1]`, summing to 1 up to rounding), so that the
/// hit point is `b0 * p0 + b1 * p1 + b2 * p2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarycentricHit {
    pub t: f32,
    pub barycentric: [f32; 3],
}

/// Triangles as structure of arrays (`p[corner][axis][triangle]`), for testing one ray against
/// many triangles in index order: the layout of `naive`.
#[derive(Clone, Debug, Default)]
pub struct TriangleSoa {
    p: [[Vec<f32>; 3]; 3],
}

/// Lanes of [`PreparedRay::nearest_soa`]: wide enough for AVX-512 after auto-vectorisation.
const SOA_LANES: usize = 16;

impl TriangleSoa {
    pub fn new(corners: impl Iterator<Item = [Vec3; 3]>) -> TriangleSoa {
        let mut s = TriangleSoa::default();
        for tri in corners {
            for (c, p) in tri.iter().enumerate() {
                for (k, v) in p.to_array().into_iter().enumerate() {
                    s.p[c][k].push(v);
                }
            }
        }
        s
    }

    pub fn len(&self) -> usize {
        self.p[0][0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn corners(&self, i: usize) -> [Vec3; 3] {
        let p = &self.p;
        [0, 1, 2].map(|c| Vec3::new(p[c][0][i], p[c][1][i], p[c][2][i]))
    }
}

impl PreparedRay {
    /// The nearest hit among all triangles of `tris` (index order, shared tie rule), exactly as
    /// calling [`PreparedRay::intersect`] on each: the same operations in the same order, only
    /// laid out so the compiler evaluates 16 triangles at once (with the SIMD level of
    /// [`crate::simd::level`]). A block in which some edge function rounds to zero is redone one
    /// triangle at a time (it needs the f64 fallback).
    pub fn nearest_soa(&self, tris: &TriangleSoa) -> Hit {
        nearest_soa_dispatch(self, tris)
    }

    /// [`PreparedRay::nearest_soa`] and its number of depth updates: the triangles whose hit
    /// became the nearest so far, in index order.
    pub fn nearest_soa_counted(&self, tris: &TriangleSoa) -> (Hit, u64) {
        nearest_soa_counted_dispatch(self, tris)
    }
}

impl PreparedRay {
    /// The watertight test against `N` triangles at once (`p[lane][3 * corner + axis]`, as in
    /// a BVH leaf), the same operations in the same order as [`PreparedRay::intersect`], laid
    /// out as lane loops for the compiler to vectorise. Lanes flagged `on_edge` need the f64
    /// fallback, so the caller redoes them with [`PreparedRay::intersect`].
    #[inline(always)]
    pub fn intersect_lanes<const N: usize>(&self, p: [&[f32; 9]; N]) -> TriLanes<N> {
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        let o = self.origin.to_array();
        let (ox, oy, oz) = (o[kx], o[ky], o[kz]);
        let mut out = TriLanes {
            t: [f32::INFINITY; N],
            v: [0.0; N],
            w: [0.0; N],
            det: [0.0; N],
            hit: 0,
            on_edge: 0,
        };
        for (l, q) in p.into_iter().enumerate() {
            let corner = |c: usize| [q[3 * c + kx], q[3 * c + ky], q[3 * c + kz]];
            let e = self.lane(corner(0), corner(1), corner(2), [ox, oy, oz]);
            out.on_edge |= (e.on_edge as u32) << l;
            out.hit |= ((e.t < f32::INFINITY) as u32) << l;
            (out.t[l], out.v[l], out.w[l], out.det[l]) = (e.t, e.v, e.w, e.det);
        }
        out
    }

    /// [`PreparedRay::intersect_lanes`] on four triangles, through the SIMD kernel
    /// ([`crate::simd::ray_triangles4`]) where the level has one.
    #[inline(always)]
    pub fn intersect4(&self, p: [&[f32; 9]; 4]) -> TriLanes<4> {
        let o = self.origin.to_array();
        let sheared = crate::simd::ShearedRay {
            k: [self.kx, self.ky, self.kz],
            o: [o[self.kx], o[self.ky], o[self.kz]],
            s: [self.sx, self.sy, self.sz],
        };
        crate::simd::ray_triangles4(p, &sheared).unwrap_or_else(|| self.intersect_lanes::<4>(p))
    }

    /// The watertight test's arithmetic for one triangle, as [`PreparedRay::intersect`] does it
    /// (the same operations in the same order), written for lane loops: corners and origin
    /// already permuted to `[kx, ky, kz]`. `t` is `+inf` for a miss; with `on_edge` (an edge
    /// function rounded to zero) only the f64 fallback of `intersect` decides.
    #[inline(always)]
    fn lane(&self, a: [f32; 3], b: [f32; 3], c: [f32; 3], o: [f32; 3]) -> Lane {
        let (az, bz, cz) = (a[2] - o[2], b[2] - o[2], c[2] - o[2]);
        let ax = (a[0] - o[0]) - self.sx * az;
        let ay = (a[1] - o[1]) - self.sy * az;
        let bx = (b[0] - o[0]) - self.sx * bz;
        let by = (b[1] - o[1]) - self.sy * bz;
        let cx = (c[0] - o[0]) - self.sx * cz;
        let cy = (c[1] - o[1]) - self.sy * cz;
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let on_edge = (u == 0.0) | (v == 0.0) | (w == 0.0);
        let mixed = ((u < 0.0) | (v < 0.0) | (w < 0.0)) & ((u > 0.0) | (v > 0.0) | (w > 0.0));
        let det = u + v + w;
        let t = ((u * az + v * bz + w * cz) * self.sz) / det;
        let ok = !mixed & (det != 0.0) & (t > 0.0) & (t < f32::INFINITY);
        Lane {
            t: if ok { t } else { f32::INFINITY },
            v,
            w,
            det,
            on_edge,
        }
    }
}

/// One lane of [`PreparedRay::lane`].
struct Lane {
    t: f32,
    v: f32,
    w: f32,
    det: f32,
    on_edge: bool,
}

crate::simd_dispatch! {
    fn nearest_soa_dispatch(ray: &PreparedRay, tris: &TriangleSoa) -> Hit {
        ray.nearest_soa_lanes::<false>(tris).0
    }
}

crate::simd_dispatch! {
    fn nearest_soa_counted_dispatch(ray: &PreparedRay, tris: &TriangleSoa) -> (Hit, u64) {
        ray.nearest_soa_lanes::<true>(tris)
    }
}

impl PreparedRay {
    /// The nearest hit, and with `COUNT` the number of depth updates (0 without).
    #[inline(always)]
    fn nearest_soa_lanes<const COUNT: bool>(&self, tris: &TriangleSoa) -> (Hit, u64) {
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        let o = self.origin.to_array();
        let (ox, oy, oz) = (o[kx], o[ky], o[kz]);
        let p = &tris.p;
        let n = tris.len();
        let mut hit = Hit::NONE;
        let mut updates = 0u64;
        let full = n - n % SOA_LANES;
        let mut start = 0;
        while start < full {
            let r = start..start + SOA_LANES;
            let lane = |c: usize, k: usize| -> &[f32; SOA_LANES] {
                p[c][k][r.clone()].try_into().expect("full block")
            };
            let (ax_, ay_, az_) = (lane(0, kx), lane(0, ky), lane(0, kz));
            let (bx_, by_, bz_) = (lane(1, kx), lane(1, ky), lane(1, kz));
            let (cx_, cy_, cz_) = (lane(2, kx), lane(2, ky), lane(2, kz));
            let mut t_out = [f32::INFINITY; SOA_LANES];
            let mut zero = false;
            for l in 0..SOA_LANES {
                let e = self.lane(
                    [ax_[l], ay_[l], az_[l]],
                    [bx_[l], by_[l], bz_[l]],
                    [cx_[l], cy_[l], cz_[l]],
                    [ox, oy, oz],
                );
                zero |= e.on_edge;
                t_out[l] = e.t;
            }
            if zero {
                for i in r {
                    let [p0, p1, p2] = tris.corners(i);
                    if let Some(t) = self.intersect(p0, p1, p2) {
                        if hit.update(t, i as u32) && COUNT {
                            updates += 1;
                        }
                    }
                }
            } else {
                for (l, &t) in t_out.iter().enumerate() {
                    if t < hit.t {
                        hit = Hit {
                            t,
                            triangle: (start + l) as u32,
                        };
                        if COUNT {
                            updates += 1;
                        }
                    }
                }
            }
            start += SOA_LANES;
        }
        for i in full..n {
            let [p0, p1, p2] = tris.corners(i);
            if let Some(t) = self.intersect(p0, p1, p2) {
                if hit.update(t, i as u32) && COUNT {
                    updates += 1;
                }
            }
        }
        (hit, updates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f32; 3], d: [f32; 3]) -> PreparedRay {
        PreparedRay::new(&Ray {
            origin: Vec3::from_array(o),
            dir: Vec3::from_array(d),
        })
    }

    const P: [Vec3; 3] = [
        Vec3::new(-1.0, -1.0, 5.0),
        Vec3::new(1.0, -1.0, 5.0),
        Vec3::new(0.0, 1.0, 5.0),
    ];

    #[test]
    fn hits_at_known_t_both_windings() {
        let r = ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert_eq!(r.intersect(P[0], P[1], P[2]), Some(5.0));
        assert_eq!(r.intersect(P[0], P[2], P[1]), Some(5.0));
        let r = ray([0.0, 0.0, 0.0], [0.0, 0.0, 0.5]);
        assert_eq!(r.intersect(P[0], P[1], P[2]), Some(10.0));
    }

    #[test]
    fn misses_behind_outside_and_degenerate() {
        assert_eq!(
            ray([0.0, 0.0, 0.0], [0.0, 0.0, -1.0]).intersect(P[0], P[1], P[2]),
            None
        );
        assert_eq!(
            ray([5.0, 0.0, 0.0], [0.0, 0.0, 1.0]).intersect(P[0], P[1], P[2]),
            None
        );
        let r = ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert_eq!(r.intersect(P[0], P[0], P[1]), None);
        assert_eq!(
            ray([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]).intersect(P[0], P[1], P[2]),
            None
        );
    }

    #[test]
    fn shared_edge_hit_by_at_least_one() {
        // Two triangles sharing the edge x = 0; rays exactly on the edge.
        let q = [
            Vec3::new(0.0, -1.0, 3.0),
            Vec3::new(0.0, 1.0, 3.0),
            Vec3::new(-1.0, 0.0, 3.0),
            Vec3::new(1.0, 0.0, 3.0),
        ];
        for k in -10..=10 {
            let y = k as f32 * 0.0937;
            let r = ray([0.0, y, 0.0], [0.0, 0.0, 1.0]);
            let left = r.intersect(q[0], q[1], q[2]);
            let right = r.intersect(q[1], q[0], q[3]);
            assert!(left.is_some() || right.is_some(), "ray at y={y} escaped");
        }
    }

    #[test]
    fn soa_matches_one_at_a_time() {
        let mesh = crate::test_util::perturbed_icosphere(3, 1.0, 0.2);
        let soa = TriangleSoa::new((0..mesh.num_triangles()).map(|i| mesh.corners(i)));
        for k in 0..500u64 {
            let h = |j| crate::test_util::hash01(k * 7 + j) as f32 * 2.0 - 1.0;
            let r = PreparedRay::new(&Ray {
                origin: Vec3::new(h(0) * 0.3, h(1) * 0.3, h(2) * 0.3),
                dir: Vec3::new(h(3), h(4), h(5)),
            });
            let (mut expect, mut updates) = (Hit::NONE, 0);
            for i in 0..mesh.num_triangles() {
                let [p0, p1, p2] = mesh.corners(i);
                if let Some(t) = r.intersect(p0, p1, p2) {
                    updates += expect.update(t, i as u32) as u64;
                }
            }
            assert_eq!(r.nearest_soa(&soa), expect);
            assert_eq!(r.nearest_soa_counted(&soa), (expect, updates));
        }
    }

    #[test]
    fn soa_counts_each_nearer_hit() {
        // Five parallel squares (two triangles each) at z = 5, 4, 3, 2, 1 in index order, then
        // the same five in reverse: a ray along +z through them updates its nearest hit at each
        // of the first five (each nearer than the last) and at none of the rest.
        let sq = |z: f32| {
            let [a, b, c, d] = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .map(|(x, y)| Vec3::new(x, y, z));
            [[a, b, c], [a, c, d]]
        };
        let zs = [5.0, 4.0, 3.0, 2.0, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        // 20 triangles: one full block of 16 lanes and a tail of 4.
        let soa = TriangleSoa::new(zs.iter().flat_map(|&z| sq(z)));
        let r = ray([0.25, 0.5, 0.0], [0.0, 0.0, 1.0]);
        let (hit, updates) = r.nearest_soa_counted(&soa);
        assert_eq!(hit.t, 1.0);
        assert_eq!(updates, 5);
    }

    crate::simd_dispatch! {
        fn intersect4_dispatch(r: &PreparedRay, p: [&[f32; 9]; 4]) -> TriLanes<4> {
            r.intersect4(p)
        }
    }

    /// `intersect_lanes` equals `intersect` bit for bit on every lane that needs no f64
    /// fallback, and flags the lanes that do; `intersect4` (the SIMD kernel at the level in
    /// use, the tests run at every level) equals `intersect_lanes`.
    #[test]
    fn lanes_match_one_at_a_time() {
        let mesh = crate::test_util::perturbed_icosphere(2, 1.0, 0.2);
        let tris: Vec<[f32; 9]> = (0..mesh.num_triangles())
            .map(|i| {
                let c = mesh.corners(i);
                std::array::from_fn(|k| c[k / 3].to_array()[k % 3])
            })
            .collect();
        // Rays from inside, and axis-aligned rays through vertices (edge functions of zero).
        for k in 0..400u64 {
            let h = |j| crate::test_util::hash01(k * 7 + j) as f32 * 2.0 - 1.0;
            let r = if k % 4 == 0 {
                let v = mesh.corners(k as usize % mesh.num_triangles())[0];
                PreparedRay::new(&Ray {
                    origin: Vec3::new(v.x, v.y, -3.0),
                    dir: Vec3::new(0.0, 0.0, 1.0),
                })
            } else {
                PreparedRay::new(&Ray {
                    origin: Vec3::new(h(0) * 0.3, h(1) * 0.3, h(2) * 0.3),
                    dir: Vec3::new(h(3), h(4), h(5)),
                })
            };
            for block in tris.chunks_exact(4) {
                let lanes = r.intersect_lanes::<4>(std::array::from_fn(|l| &block[l]));
                let (t, zero) = (lanes.t, lanes.on_edge);
                // The SIMD kernel of the level in use is the lane loop, bit for bit.
                let simd = intersect4_dispatch(&r, std::array::from_fn(|l| &block[l]));
                let bits = |x: &TriLanes<4>| [x.t, x.v, x.w, x.det].map(|a| a.map(f32::to_bits));
                assert_eq!(bits(&simd), bits(&lanes));
                assert_eq!((simd.hit, simd.on_edge), (lanes.hit, lanes.on_edge));
                let finite = (0..4).fold(0u32, |m, l| m | ((t[l] < f32::INFINITY) as u32) << l);
                assert_eq!(lanes.hit, finite);
                for (l, p) in block.iter().enumerate() {
                    let c = |i: usize| Vec3::new(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
                    let want = r.intersect(c(0), c(1), c(2));
                    if zero >> l & 1 == 0 {
                        let got = (t[l] < f32::INFINITY).then_some(t[l]);
                        assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits));
                    }
                }
            }
        }
    }

    #[test]
    fn tie_rule_prefers_lower_index() {
        let mut h = Hit::NONE;
        assert!(h.update(2.0, 7));
        assert!(h.update(2.0, 3));
        assert!(!h.update(2.0, 5));
        assert_eq!(
            h,
            Hit {
                t: 2.0,
                triangle: 3
            }
        );
        assert!(h.update(1.0, 9));
        assert_eq!(h.triangle, 9);
    }
}
