//! Triangle setup of `raster`: a triangle's box of pixel centres, its orientation, and its
//! depth plane, from its snapped corners.

use super::frame::Frame;
use super::vocab::{round_down_f32, Setup};

/// The box of pixel centres `[u0, u1] x [v0, v1]` (inclusive, clamped to the image) of the
/// fixed-point bounding box `[xmin, xmax] x [ymin, ymax]`; empty when `u0 > u1` or `v0 > v1`.
/// First and last centre in [min, max]: ceil and floor of (X - half) / one, by shifts. In
/// `i32`, exact for coordinates below 2^30 (wrapping only for the unused result of a clipped
/// corner).
#[inline(always)]
pub(super) fn centre_box(frame: &Frame, xmin: i32, xmax: i32, ymin: i32, ymax: i32) -> [i32; 4] {
    let s = frame.sub_bits;
    let half = (frame.one / 2) as i32;
    let (ox, oy) = (frame.ox as i32, frame.oy as i32);
    [
        ox.wrapping_sub(half.wrapping_sub(xmin) >> s).max(0),
        ox.wrapping_add(xmax.wrapping_sub(half) >> s)
            .min(frame.width as i32 - 1),
        oy.wrapping_sub(half.wrapping_sub(ymin) >> s).max(0),
        oy.wrapping_add(ymax.wrapping_sub(half) >> s)
            .min(frame.height as i32 - 1),
    ]
}

/// A triangle's setup before the depth plane (`plane` left zero), with its keys in corner
/// order for [`set_plane`], or `None` when its bounding box holds no sampled pixel centre (the
/// usual case for sub-pixel triangles) or its snapped area is zero (it can cover nothing but
/// centres on its own line; `naive` rejects `det == 0` too). The clipped path's per-triangle
/// form of what [`super::boxes::box_lanes`] and [`super::boxes::block_cover`] do for a block.
#[inline(always)]
pub(super) fn setup_shape(
    frame: &Frame,
    xy: [[i32; 2]; 3],
    key: [f64; 3],
    index: u32,
    stride: u32,
) -> Option<(Setup, [f64; 3])> {
    let xs = xy.map(|p| p[0]);
    let ys = xy.map(|p| p[1]);
    let [u0, u1, v0, v1] = centre_box(
        frame,
        xs[0].min(xs[1]).min(xs[2]),
        xs[0].max(xs[1]).max(xs[2]),
        ys[0].min(ys[1]).min(ys[2]),
        ys[0].max(ys[1]).max(ys[2]),
    );
    if u0 > u1 || v0 > v1 || no_sampled_row(v0, v1, stride) {
        return None;
    }
    let area2 = doubled_area(xs, ys);
    if area2 == 0 {
        return None;
    }
    // Corners 1 and 2 swapped when the area is negative, by selects: the orientation of a
    // mesh's triangles in a view is as good as random, a branch on it would mispredict about
    // half the time.
    let neg = area2 < 0;
    let s = Setup {
        x: orient(xs, neg),
        y: orient(ys, neg),
        plane: [0.0; 3],
        u0: u0 as u16,
        u1: u1 as u16,
        v0: v0 as u16,
        v1: v1 as u16,
        index,
        kmin: 0.0,
    };
    Some((s, orient(key, neg)))
}

/// The doubled signed area `(x1-x0)(y2-y0) - (y1-y0)(x2-x0)` of snapped corners: `i32`
/// differences (exact, the corners being below 2^30 in magnitude) and widening products
/// (one instruction per four or eight lanes in the block kernels). The value for a clipped
/// corner's lane wraps and is not used.
#[inline(always)]
pub(super) fn doubled_area(x: [i32; 3], y: [i32; 3]) -> i64 {
    let wide = |a: i32, b: i32| a as i64 * b as i64;
    let d = |p: [i32; 3], a: usize, b: usize| p[b].wrapping_sub(p[a]);
    wide(d(x, 0, 1), d(y, 0, 2)).wrapping_sub(wide(d(y, 0, 1), d(x, 0, 2)))
}

/// No sampled row (`row_stride`) among the box's rows `v0..=v1`. (The plane stays relative
/// to the unrounded `v0`, so keys do not depend on the stride.)
#[inline(always)]
pub(super) fn no_sampled_row(v0: i32, v1: i32, stride: u32) -> bool {
    stride > 1 && (v0 as u32).div_ceil(stride) * stride > v1 as u32
}

/// Corners 1 and 2 of `k` swapped when `neg` (as [`setup_shape`] and [`super::boxes::block_cover`] swap
/// them).
#[inline(always)]
pub(super) fn orient<T: Copy>(k: [T; 3], neg: bool) -> [T; 3] {
    let (k1, k2) = (k[1], k[2]);
    [k[0], if neg { k2 } else { k1 }, if neg { k1 } else { k2 }]
}

/// The depth plane of a setup through its snapped corners, in pixels from the first centre.
/// (Dividing by `one`, a power of two, is the exact multiplication by its inverse,
/// [`Frame::inv_one`].)
///
/// Dead end: the planes of a whole block as lane arrays (keys gathered for all 16 lanes,
/// vector divisions), for blocks of at least 4 survivors, was slower than this per survivor.
#[inline(always)]
pub fn set_plane(frame: &Frame, s: &mut Setup, k: [f64; 3]) {
    let (x, y) = (s.x, s.y);
    let inv_one = frame.inv_one;
    let (sx, sy) = (frame.sample_x(s.u0 as i64), frame.sample_y(s.v0 as i64));
    let dx = x.map(|c| (c as i64 - sx) as f64 * inv_one);
    let dy = y.map(|c| (c as i64 - sy) as f64 * inv_one);
    let (ex1, ey1, ex2, ey2) = (dx[1] - dx[0], dy[1] - dy[0], dx[2] - dx[0], dy[2] - dy[0]);
    let det = ex1 * ey2 - ey1 * ex2;
    let (k1, k2) = (k[1] - k[0], k[2] - k[0]);
    let a = (k1 * ey2 - ey1 * k2) / det;
    let b = (ex1 * k2 - k1 * ex2) / det;
    let c = k[0] - a * dx[0] - b * dy[0];
    s.plane = [c, a, b];
    s.kmin = round_down_f32(least(&k));
}

/// The least of `k` (not empty), by plain comparisons (`f64::min`'s NaN handling costs a
/// compare and a blend each; keys of unclipped corners are never NaN).
#[inline(always)]
pub(super) fn least(k: &[f64]) -> f64 {
    k[1..].iter().fold(k[0], |a, &b| if b < a { b } else { a })
}
