//! The fixed-point screen frame of `raster`: sub-pixel bits, guard band, near plane, snapping.
//!
//! Screen coordinates are pixels with the DESIGN.md convention (pixel (u, v) spans
//! `[u, u+1] x [v, v+1]`, its centre at `(u + 0.5, v + 0.5)`). Fixed-point coordinates are
//! `X = round((x - ox) * 2^sub_bits)` with the integer origin `(ox, oy) = (W/2, H/2)`, so pixel
//! centres are exact: `X_c(u) = (u - ox) * 2^sub_bits + 2^(sub_bits - 1)`.
//!
//! Overflow guard: every snapped vertex satisfies `|X|, |Y| < 2^30` (triangles reaching beyond
//! the guard band are clipped first, see [`super::clip`]); an edge function
//! `dx * (Y - Ya) - dy * (X - Xa)` is then below 2^63 in magnitude, so `i64` arithmetic is exact.

use crate::camera::{Camera, Projection};
use crate::geom::DVec3;

/// Fixed-point coordinates stay below `2^COORD_BITS` in magnitude.
pub const COORD_BITS: u32 = 30;
/// Sub-pixel bits wanted; fewer for images above 8192 px a side (the guard band must reach at
/// least twice the image's half-extent). 16 bits snap vertices to 1/65536 px, below the f32
/// rounding of the 3D test, so snapping adds almost no ties.
pub const MAX_SUB_BITS: u32 = 16;

/// A clipping plane: `a*x + b*y + c*z + d >= 0` is inside (camera space).
pub type Plane = [f64; 4];

/// Per-view constants of the fixed-point frame.
#[derive(Clone, Debug)]
pub struct Frame {
    pub projection: Projection,
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Sub-pixel bits: a pixel is `one = 2^sub_bits` fixed-point units.
    pub sub_bits: u32,
    pub one: i64,
    /// `1 / one`, exact (a power of two), kept so that the setup pass multiplies by it
    /// rather than dividing per triangle.
    pub inv_one: f64,
    /// Integer pixel origin of the fixed-point frame: `(W/2, H/2)`.
    pub ox: i64,
    pub oy: i64,
    /// Guard band: vertices with `|x - ox|` or `|y - oy|` above this many pixels are clipped.
    pub guard_px: f64,
    /// Near clipping plane `z >= z_near` (camera space). Orthographic: 0.
    pub z_near: f64,
    /// Clipping planes: near, then right, left, bottom, top of the guard band.
    pub planes: [Plane; 5],
}

/// Round to nearest, ties to even, for `|v| < 2^51`, with plain IEEE additions (the same
/// result at every SIMD level; `f64::round` needs SSE4.1 or a libm call on the baseline).
#[inline(always)]
pub fn round_ne(v: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    (v + MAGIC) - MAGIC
}

/// `v as i32` (saturating, NaN to 0) in a form that compiles to vector conversions: the cast
/// itself is lowered to scalar compares and branches per lane, which made it most of the
/// vertex pass; clamped first, the conversion is exact and needs no checks.
#[inline(always)]
pub fn to_i32(v: f64) -> i32 {
    let c = v.max(i32::MIN as f64).min(i32::MAX as f64);
    #[allow(clippy::eq_op)]
    let c = if v == v { c } else { 0.0 };
    // SAFETY: `c` is finite and within i32's range.
    unsafe { c.to_int_unchecked::<i32>() }
}

impl Frame {
    /// The frame of `camera`; `z_near` is used for perspective cameras only.
    pub fn new(camera: &Camera, z_near: f64) -> Frame {
        let side = camera.width.max(camera.height).max(1);
        let log2_side = 32 - (side - 1).leading_zeros(); // ceil(log2(side))
                                                         // Guard band of 2^(COORD_BITS - sub_bits) px >= 2 * side, minus 2 px of rounding margin.
        let sub_bits = MAX_SUB_BITS.min(COORD_BITS - 1 - log2_side);
        let one = 1i64 << sub_bits;
        let guard_px = (1i64 << (COORD_BITS - sub_bits)) as f64 - 2.0;
        let k = camera.intrinsics;
        let (ox, oy) = ((camera.width / 2) as i64, (camera.height / 2) as i64);
        let (ex, ey) = (k.cx - ox as f64, k.cy - oy as f64);
        let (l, zn) = (guard_px, z_near);
        let planes = match camera.projection {
            // x_s - ox = (fx * x + ex * z) / z must lie in [-L, L], z > 0.
            Projection::Perspective => [
                [0.0, 0.0, 1.0, -zn],
                [-k.fx, 0.0, l - ex, 0.0],
                [k.fx, 0.0, l + ex, 0.0],
                [0.0, -k.fy, l - ey, 0.0],
                [0.0, k.fy, l + ey, 0.0],
            ],
            // x_s - ox = fx * x + ex must lie in [-L, L]; rays start at z = 0 and need t > 0.
            Projection::Orthographic => [
                [0.0, 0.0, 1.0, 0.0],
                [-k.fx, 0.0, 0.0, l - ex],
                [k.fx, 0.0, 0.0, l + ex],
                [0.0, -k.fy, 0.0, l - ey],
                [0.0, k.fy, 0.0, l + ey],
            ],
        };
        Frame {
            projection: camera.projection,
            width: camera.width,
            height: camera.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            sub_bits,
            one,
            inv_one: 1.0 / one as f64,
            ox,
            oy,
            guard_px,
            z_near: match camera.projection {
                Projection::Perspective => z_near,
                Projection::Orthographic => 0.0,
            },
            planes,
        }
    }

    /// Signed value of `plane` at camera-space point `p` (>= 0 inside).
    #[inline(always)]
    pub fn plane_value(plane: &Plane, p: DVec3) -> f64 {
        plane[0] * p.x + plane[1] * p.y + plane[2] * p.z + plane[3]
    }

    /// Whether `p` is inside every clipping plane (then it can be snapped without overflow).
    #[inline(always)]
    pub fn inside(&self, p: DVec3) -> bool {
        self.planes.iter().all(|q| Frame::plane_value(q, p) >= 0.0)
    }

    /// Snapped fixed-point screen position and depth key of a camera-space point inside every
    /// plane. The key orders depth, smaller is nearer, and is affine in screen space: `-1/z`
    /// (perspective) or `z` (orthographic). Deterministic: the clipped path and the per-vertex
    /// path call this on the same f64 input and get the same bits, so shared edges agree.
    #[inline(always)]
    pub fn snap(&self, p: DVec3) -> ([i32; 2], f64) {
        let (xs, ys, key) = match self.projection {
            // One division per vertex (this runs on every vertex of every view).
            Projection::Perspective => {
                let iz = 1.0 / p.z;
                (
                    self.fx * p.x * iz + self.cx,
                    self.fy * p.y * iz + self.cy,
                    -iz,
                )
            }
            Projection::Orthographic => (self.fx * p.x + self.cx, self.fy * p.y + self.cy, p.z),
        };
        let s = self.one as f64;
        let x = round_ne((xs - self.ox as f64) * s);
        let y = round_ne((ys - self.oy as f64) * s);
        ([to_i32(x), to_i32(y)], key)
    }

    /// Camera-frame z of a depth key.
    #[inline]
    pub fn z_of_key(&self, key: f64) -> f64 {
        match self.projection {
            Projection::Perspective => -1.0 / key,
            Projection::Orthographic => key,
        }
    }

    /// Fixed-point x of pixel column u's centre.
    #[inline(always)]
    pub fn sample_x(&self, u: i64) -> i64 {
        (u - self.ox) * self.one + self.one / 2
    }

    /// Fixed-point y of pixel row v's centre.
    #[inline(always)]
    pub fn sample_y(&self, v: i64) -> i64 {
        (v - self.oy) * self.one + self.one / 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `to_i32` is `as i32` on every kind of value: NaN, infinities, the range's edges and
    /// beyond, fractions, and a sweep of magnitudes.
    #[test]
    fn to_i32_is_the_saturating_cast() {
        let mut vals = vec![
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            2147483647.0,
            2147483647.5,
            2147483648.0,
            -2147483648.0,
            -2147483648.5,
            -2147483649.0,
            0.5,
            -0.5,
            -0.0,
            1e300,
            -1e300,
            f64::MIN_POSITIVE,
        ];
        for e in 0..80 {
            let x = 1.37f64.powi(e);
            vals.extend([x, -x, x + 0.5, -x - 0.5]);
        }
        for v in vals {
            assert_eq!(to_i32(v), v as i32, "{v}");
        }
    }
}
