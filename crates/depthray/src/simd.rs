//! SIMD in one place: the instruction-set level chosen at run time, and the dispatch macro that
//! compiles a kernel once per level.
//!
//! Kernels are written as plain Rust over fixed-width lane arrays that LLVM auto-vectorises;
//! this module compiles each such kernel for the baseline target (SSE2 on x86-64, always
//! built and tested) and again with AVX2 and AVX-512 enabled, and picks one per call from a
//! level detected once. Rust never contracts `a * b + c` into an FMA on its own, so every level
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

/// The best level this CPU supports.
pub fn detected() -> SimdLevel {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return SimdLevel::Avx512;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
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
                #[target_feature(enable = "avx2")]
                fn avx2($($arg: $ty),*) -> $ret { body($($arg),*) }
                #[target_feature(enable = "avx512f")]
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
