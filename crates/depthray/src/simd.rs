//! SIMD in one place: the instruction-set level chosen at run time, and the dispatch macro that
//! compiles a kernel once per level.
//!
//! Kernels are written as plain Rust over fixed-width lane arrays that LLVM auto-vectorises;
//! this module compiles each such kernel for the baseline target (SSE2 on x86-64, always
//! built and tested) and again for two levels, and picks one per call from a level detected
//! once: `avx2` (with BMI1/2, LZCNT and POPCNT, every AVX2 CPU has them: mask counts and bit
//! scans are single instructions) and `avx512` (F, BW, DQ and VL: 64-bit lane products and
//! masked 256-bit operations are native; a CPU with AVX-512F alone gets `avx2`). Rust never contracts `a * b + c` into an FMA on its own, so every level
//! performs the same IEEE operations and gives bit-identical results.
//!
//! `DEPTHRAY_SIMD=scalar|avx2|avx512|auto` (default `auto`) forces a level (never above what
//! the CPU supports), for tests and benchmarks.

use std::sync::OnceLock;

/// An instruction-set level, lowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// The baseline target only (no runtime-enabled extensions).
    Scalar,
    Avx2,
    Avx512,
}

impl SimdLevel {
    pub fn name(self) -> &'static str {
        match self {
            SimdLevel::Scalar => "scalar",
            SimdLevel::Avx2 => "avx2",
            SimdLevel::Avx512 => "avx512",
        }
    }
}

/// A prefetch of the cache line at `p` (none off x86-64).
#[inline(always)]
pub fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults, whatever the address.
    #[allow(unused_unsafe)]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// A ray prepared for [`ray_boxes8`]: origin, IEEE inverse direction (infinite for a zero
/// component, never NaN), and per axis the sign bit of the inverse (the near plane is then the
/// box's max).
#[derive(Clone, Copy, Debug)]
pub struct SlabRay {
    pub o: [f32; 3],
    pub inv: [f32; 3],
    pub neg: [bool; 3],
}

impl SlabRay {
    #[inline(always)]
    pub fn new(o: [f32; 3], d: [f32; 3]) -> SlabRay {
        let inv = d.map(|x| 1.0 / x);
        SlabRay {
            o,
            inv,
            neg: inv.map(f32::is_sign_negative),
        }
    }
}

/// One ray against eight boxes (the children of a wide BVH node): the mask of boxes whose slab
/// interval `[max(0, near), far * slack]` is non-empty, starts at or before `limit` and ends
/// at or after `t_lo`, and the entry distances `max(0, near)`.
///
/// `lo[axis][box]`, `hi[axis][box]`: the boxes (empty ones `+inf`, `-inf`: never hit). Per axis the slab distances are `(plane - o) * inv`; a NaN distance
/// (`0 * inf`, the ray in a slab plane) loses every comparison, so it never narrows the
/// interval. The AVX2 kernel (used at levels `avx2` and `avx512`) and the lane loop give the
/// same results bit for bit: `max(x, acc)` and `min(x, acc)` keep `acc` on NaN or equality,
/// as `maxps`/`minps` do with `acc` second.
#[inline(always)]
pub fn ray_boxes8(
    lo: &[[f32; 8]; 3],
    hi: &[[f32; 8]; 3],
    r: &SlabRay,
    t_lo: f32,
    limit: f32,
    slack: f32,
) -> (u32, [f32; 8]) {
    #[cfg(target_arch = "x86_64")]
    if level() >= SimdLevel::Avx2 {
        // SAFETY: the level is at least AVX2, so the CPU has it.
        return unsafe { ray_boxes8_avx2(lo, hi, r, t_lo, limit, slack) };
    }
    ray_boxes8_lanes(lo, hi, r, t_lo, limit, slack)
}

/// [`ray_boxes8`] as lane loops (the baseline target; also the reference of the tests).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
pub fn ray_boxes8_lanes(
    lo: &[[f32; 8]; 3],
    hi: &[[f32; 8]; 3],
    r: &SlabRay,
    t_lo: f32,
    limit: f32,
    slack: f32,
) -> (u32, [f32; 8]) {
    let SlabRay { o, inv, neg } = *r;
    let mut tn = [0.0f32; 8];
    let mut tf = [f32::INFINITY; 8];
    for a in 0..3 {
        let (near, far) = if neg[a] {
            (&hi[a], &lo[a])
        } else {
            (&lo[a], &hi[a])
        };
        for c in 0..8 {
            let t0 = (near[c] - o[a]) * inv[a];
            let t1 = (far[c] - o[a]) * inv[a];
            tn[c] = if t0 > tn[c] { t0 } else { tn[c] };
            tf[c] = if t1 < tf[c] { t1 } else { tf[c] };
        }
    }
    let mut mask = 0u32;
    for c in 0..8 {
        let far = tf[c] * slack;
        let hit = (tn[c] <= far) & (tn[c] <= limit) & (far >= t_lo);
        mask |= (hit as u32) << c;
    }
    (mask, tn)
}

/// [`ray_boxes8`] with AVX2 intrinsics. LLVM vectorised the lane loop only in pieces (a
/// scalar tail, the mask bit by bit).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn ray_boxes8_avx2(
    lo: &[[f32; 8]; 3],
    hi: &[[f32; 8]; 3],
    r: &SlabRay,
    t_lo: f32,
    limit: f32,
    slack: f32,
) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    let mut tn = _mm256_setzero_ps();
    let mut tf = _mm256_set1_ps(f32::INFINITY);
    let (o, inv) = (r.o, r.inv);
    for a in 0..3 {
        let (oa, ia) = (_mm256_set1_ps(o[a]), _mm256_set1_ps(inv[a]));
        // SAFETY: each pointer is to 8 f32s.
        let (pl, ph) = unsafe {
            (
                _mm256_loadu_ps(lo[a].as_ptr()),
                _mm256_loadu_ps(hi[a].as_ptr()),
            )
        };
        let t0 = _mm256_mul_ps(_mm256_sub_ps(pl, oa), ia);
        let t1 = _mm256_mul_ps(_mm256_sub_ps(ph, oa), ia);
        // Near and far by the sign bit of the inverse direction (`neg`), without a branch.
        let near = _mm256_blendv_ps(t0, t1, ia);
        let far = _mm256_blendv_ps(t1, t0, ia);
        tn = _mm256_max_ps(near, tn);
        tf = _mm256_min_ps(far, tf);
    }
    let far = _mm256_mul_ps(tf, _mm256_set1_ps(slack));
    let hit = _mm256_and_ps(
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LE_OQ>(tn, far),
            _mm256_cmp_ps::<_CMP_LE_OQ>(tn, _mm256_set1_ps(limit)),
        ),
        _mm256_cmp_ps::<_CMP_GE_OQ>(far, _mm256_set1_ps(t_lo)),
    );
    let mut out = [0.0f32; 8];
    // SAFETY: `out` holds 8 f32s.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), tn) };
    (_mm256_movemask_ps(hit) as u32, out)
}

/// The best level this CPU supports.
pub fn detected() -> SimdLevel {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        let bits = has!("bmi1") && has!("bmi2") && has!("lzcnt") && has!("popcnt");
        if bits && has!("avx512f") && has!("avx512bw") && has!("avx512dq") && has!("avx512vl") {
            return SimdLevel::Avx512;
        }
        if bits && has!("avx2") {
            return SimdLevel::Avx2;
        }
    }
    SimdLevel::Scalar
}

/// The level in use: detected, lowered by `DEPTHRAY_SIMD`. Read once per process.
pub fn level() -> SimdLevel {
    static LEVEL: OnceLock<SimdLevel> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        let wanted = match std::env::var("DEPTHRAY_SIMD").as_deref() {
            Ok("scalar") | Ok("off") => SimdLevel::Scalar,
            Ok("avx2") => SimdLevel::Avx2,
            _ => SimdLevel::Avx512,
        };
        wanted.min(detected())
    })
}

/// Defines `$name(args) -> ret` that runs `$body` compiled for the current [`level`]:
/// `$body` is an expression evaluated in an `#[inline(always)]` context, so it is re-optimised
/// for each instruction set.
#[macro_export]
macro_rules! simd_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),*) -> $ret:ty $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,bmi1,bmi2,lzcnt,popcnt")]
                fn avx2($($arg: $ty),*) -> $ret { body($($arg),*) }
                #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,bmi1,bmi2,lzcnt,popcnt")]
                fn avx512($($arg: $ty),*) -> $ret { body($($arg),*) }
                match $crate::simd::level() {
                    // SAFETY: `level()` never exceeds what the CPU reports.
                    $crate::simd::SimdLevel::Avx512 => return unsafe { avx512($($arg),*) },
                    $crate::simd::SimdLevel::Avx2 => return unsafe { avx2($($arg),*) },
                    $crate::simd::SimdLevel::Scalar => {}
                }
            }
            body($($arg),*)
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::hash01;

    /// The AVX2 kernel equals the lane loop bit for bit (mask and entry distances), on random
    /// boxes and rays including empty boxes, zero direction components (infinite inverses) and
    /// origins in a box plane (`0 * inf` slab distances); and the lane loop enters a box exactly
    /// when the ray's f64 slab interval within `[0, limit]` is non-empty, away from rounding.
    #[test]
    fn ray_boxes8_kernels_agree() {
        let h = |k: u64| (hash01(k) * 4.0 - 2.0) as f32;
        for k in 0..20_000u64 {
            let j = k * 100;
            let mut lo = [[0.0f32; 8]; 3];
            let mut hi = [[0.0f32; 8]; 3];
            for a in 0..3 {
                for c in 0..8 {
                    let (x, y) = (
                        h(j + 6 * c as u64 + 2 * a as u64),
                        h(j + 6 * c as u64 + 2 * a as u64 + 1),
                    );
                    lo[a][c] = x.min(y);
                    hi[a][c] = x.max(y);
                }
            }
            // An empty lane.
            for a in 0..3 {
                lo[a][7] = f32::INFINITY;
                hi[a][7] = f32::NEG_INFINITY;
            }
            let mut o = [h(j + 50), h(j + 51), h(j + 52)];
            let mut d = [h(j + 53), h(j + 54), h(j + 55)];
            match k % 4 {
                1 => d[(k / 4 % 3) as usize] = 0.0,
                2 => {
                    d[0] = -0.0;
                    o[0] = lo[0][(k % 7) as usize];
                }
                _ => {}
            }
            let r = SlabRay::new(o, d);
            let limit = hash01(j + 60) as f32 * 4.0;
            let want = ray_boxes8_lanes(&lo, &hi, &r, 0.0, limit, 1.0);
            let got = ray_boxes8(&lo, &hi, &r, 0.0, limit, 1.0);
            assert_eq!(got.0, want.0, "case {k}");
            assert_eq!(
                got.1.map(f32::to_bits),
                want.1.map(f32::to_bits),
                "case {k}"
            );
            assert_eq!(want.0 >> 7 & 1, 0, "empty lane entered, case {k}");
            for c in 0..7 {
                let (mut t0, mut t1) = (0.0f64, limit as f64);
                let mut inside = true;
                for a in 0..3 {
                    if d[a] == 0.0 {
                        inside &= lo[a][c] <= o[a] && o[a] <= hi[a][c];
                        continue;
                    }
                    let p = (
                        (lo[a][c] - o[a]) as f64 / d[a] as f64,
                        (hi[a][c] - o[a]) as f64 / d[a] as f64,
                    );
                    t0 = t0.max(p.0.min(p.1));
                    t1 = t1.min(p.0.max(p.1));
                }
                let exact = inside && t0 <= t1;
                if (t1 - t0).abs() > 1e-4 {
                    assert_eq!(want.0 >> c & 1 == 1, exact, "case {k} box {c}");
                }
            }
        }
    }
}
