//! Per-view setup of `raster`: vertices snapped to the fixed-point frame, triangles culled,
//! clipped where needed, given oriented corners and a depth plane, and binned to tiles.

use rayon::prelude::*;

use super::clip::clip_triangle;
use super::cluster::{round_down_f32, ClusterRef, Source, CLUSTER};
use super::cull::{Verdict, ViewCull};
use super::frame::{round_ne, Frame};
use super::tile::{raster, top_left_bias, Sink, TileRect};
use crate::camera::{Pose, Projection};
use crate::geom::{DVec3, Vec3};
use crate::simd::prefetch;

/// `x` of a vertex outside some clipping plane: its triangles take the clipped path. (A
/// snapped coordinate is below 2^30 in magnitude, so it never equals this.)
pub const CLIPPED: i32 = i32::MIN;

/// Every vertex of the mesh in the fixed-point frame, computed once per view: the snapped
/// position ([`pack_xy`]; `x` is [`CLIPPED`] for a vertex outside some clipping plane), and
/// the depth key (see [`Frame::snap`]; unspecified for clipped vertices). Two arrays: the box
/// pass, which sees every triangle, reads positions only (8 bytes a corner; a 16-byte record
/// with the key doubled the lines it touches, most triangles being culled there at 256²).
#[derive(Default)]
pub struct Vertices {
    pub xy: Vec<u64>,
    pub key: Vec<f64>,
}

/// A snapped position as one 64-bit word, `x` in the low half: the box pass gathers a corner
/// with one 64-bit gather lane. As `[i32; 2]`, LLVM gathered `x` and `y` separately, twice
/// the gathers: 12.3–13.0 → 11.4–11.8 ms a view at 256² (Dragon, one thread, AVX-512),
/// ~2% at 1024². (Clamping the indices as `u32` rather than `usize` made LLVM drop the
/// gathers for scalar loads: no faster.)
#[inline(always)]
pub fn pack_xy(x: i32, y: i32) -> u64 {
    x as u32 as u64 | (y as u32 as u64) << 32
}

/// The `(x, y)` of [`pack_xy`].
#[inline(always)]
pub fn unpack_xy(p: u64) -> (i32, i32) {
    (p as u32 as i32, (p >> 32) as u32 as i32)
}

/// A camera-space vertex, computed the same way on both paths (bit-identical inputs to
/// [`Frame::snap`]).
#[inline(always)]
pub fn to_camera(pose: &Pose, p: [f32; 3]) -> DVec3 {
    pose.camera_from_world(Vec3::from_array(p).as_f64())
}

const VERTEX_CHUNK: usize = 1 << 14;
/// Vertices per block of the transform kernel (lane arrays, auto-vectorised).
const VERTEX_LANES: usize = 8;

/// Fills `v` (its buffers reused across views) with every vertex of `positions`.
pub fn transform_vertices(frame: &Frame, pose: &Pose, positions: &[[f32; 3]], v: &mut Vertices) {
    v.xy.resize(positions.len(), 0);
    v.key.resize(positions.len(), 0.0);
    v.xy.par_chunks_mut(VERTEX_CHUNK)
        .zip(v.key.par_chunks_mut(VERTEX_CHUNK))
        .zip(positions.par_chunks(VERTEX_CHUNK))
        .for_each(|((xy, key), pos)| transform_chunk(frame, pose, pos, xy, key));
}

crate::simd_dispatch! {
    /// [`transform_vertices`] on one chunk, compiled per SIMD level: f64 operations in the
    /// order of [`to_camera`], [`Frame::inside`] and [`Frame::snap`], without FMA contraction,
    /// so every level gives the bits of the scalar per-vertex code.
    fn transform_chunk(
        frame: &Frame,
        pose: &Pose,
        pos: &[[f32; 3]],
        xy: &mut [u64],
        key: &mut [f64]
    ) -> () {
        match frame.projection {
            Projection::Perspective => transform_lanes::<true>(frame, pose, pos, xy, key),
            Projection::Orthographic => transform_lanes::<false>(frame, pose, pos, xy, key),
        }
    }
}

#[inline(always)]
fn transform_lanes<const PERSPECTIVE: bool>(
    frame: &Frame,
    pose: &Pose,
    pos: &[[f32; 3]],
    out_xy: &mut [u64],
    out_key: &mut [f64],
) {
    const L: usize = VERTEX_LANES;
    let n = pos.len();
    let one = frame.one as f64;
    let (ox, oy) = (frame.ox as f64, frame.oy as f64);
    let (c0, ax, ay, az) = (pose.center, pose.x_axis, pose.y_axis, pose.z_axis);
    let pl = frame.planes;
    // `Frame::inside` with the planes' zero coefficients dropped: `q0*x + q1*y + q2*z + q3`
    // with, say, q1 = q3 = 0 is `q0*x + q2*z` bit for bit up to the sign of a zero, which
    // `>= 0` does not see (the coordinates are finite). The planes are those of
    // `Frame::new`: near, then right, left, bottom, top.
    debug_assert!(if PERSPECTIVE {
        pl[0][..3] == [0.0, 0.0, 1.0] && pl[1..].iter().all(|q| q[3] == 0.0)
    } else {
        pl[0] == [0.0, 0.0, 1.0, 0.0] && pl[1..].iter().all(|q| q[2] == 0.0)
    });
    debug_assert!(pl[1][1] == 0.0 && pl[2][1] == 0.0 && pl[3][0] == 0.0 && pl[4][0] == 0.0);
    let mut i = 0;
    while i < n {
        let m = L.min(n - i);
        let mut p = [[0.0f64; 3]; L];
        for l in 0..m {
            let q = pos[i + l];
            p[l] = [q[0] as f64, q[1] as f64, q[2] as f64];
        }
        let mut oxy = [0u64; L];
        let mut okey = [0.0f64; L];
        for l in 0..L {
            // `Pose::camera_from_world`: d = p - center, then dots with the axes.
            let d = [p[l][0] - c0.x, p[l][1] - c0.y, p[l][2] - c0.z];
            let x = d[0] * ax.x + d[1] * ax.y + d[2] * ax.z;
            let y = d[0] * ay.x + d[1] * ay.y + d[2] * ay.z;
            let z = d[0] * az.x + d[1] * az.y + d[2] * az.z;
            // `Frame::inside`.
            let inside = if PERSPECTIVE {
                (z + pl[0][3] >= 0.0)
                    & (pl[1][0] * x + pl[1][2] * z >= 0.0)
                    & (pl[2][0] * x + pl[2][2] * z >= 0.0)
                    & (pl[3][1] * y + pl[3][2] * z >= 0.0)
                    & (pl[4][1] * y + pl[4][2] * z >= 0.0)
            } else {
                (z >= 0.0)
                    & (pl[1][0] * x + pl[1][3] >= 0.0)
                    & (pl[2][0] * x + pl[2][3] >= 0.0)
                    & (pl[3][1] * y + pl[3][3] >= 0.0)
                    & (pl[4][1] * y + pl[4][3] >= 0.0)
            };
            // `Frame::snap`.
            let (xs, ys, k) = if PERSPECTIVE {
                let iz = 1.0 / z;
                (
                    frame.fx * x * iz + frame.cx,
                    frame.fy * y * iz + frame.cy,
                    -iz,
                )
            } else {
                (frame.fx * x + frame.cx, frame.fy * y + frame.cy, z)
            };
            let sx = round_ne((xs - ox) * one) as i32;
            let sy = round_ne((ys - oy) * one) as i32;
            oxy[l] = pack_xy(if inside { sx } else { CLIPPED }, sy);
            okey[l] = k;
        }
        if m == L {
            // Constant lengths: vector stores, not `memcpy` calls.
            out_xy[i..i + L].copy_from_slice(&oxy);
            out_key[i..i + L].copy_from_slice(&okey);
        } else {
            out_xy[i..i + m].copy_from_slice(&oxy[..m]);
            out_key[i..i + m].copy_from_slice(&okey[..m]);
        }
        i += m;
    }
}

/// A triangle ready to rasterize: at least one pixel centre lies in its bounding box.
/// 64 bytes, one cache line: the raster pass streams these. Dead end: clamping interpolated
/// keys to the corner range cost 16 more bytes per setup and changed nothing measurable (at a
/// covered centre the f64 plane is a convex combination up to ~1e-9 of the key range, even for
/// slivers of snapped area 2^-33 px²).
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    /// Fixed-point corners, ordered so that the doubled signed area
    /// `(x1-x0)(y2-y0) - (y1-y0)(x2-x0)` is positive: every edge function is >= 0 inside.
    pub x: [i32; 3],
    pub y: [i32; 3],
    /// Depth-key plane `[c, a, b]`: `key(u, v) = (c + b*(v - v0)) + a*(u - u0)` at pixel
    /// centres, in pixel steps from the bounding box's first centre `(u0, v0)`.
    pub plane: [f64; 3],
    /// Pixel centres in the bounding box, clamped to the image, inclusive.
    pub u0: u16,
    pub u1: u16,
    pub v0: u16,
    pub v1: u16,
    /// Triangle index in the mesh.
    pub index: u32,
    /// The least corner key, rounded down to f32: a fragment's key is the plane's value
    /// clamped below to this ([`clamp_key`]), so that no fragment is nearer than its
    /// triangle's nearest corner, which the occlusion culling of [`super::cluster`] relies
    /// on. (Within rounding the plane never goes below it; a sliver's plane can.)
    pub kmin: f32,
}

/// A fragment's key: the plane's value `k`, clamped below to `kmin` (a NaN stays NaN, and
/// never wins the z-test).
#[inline(always)]
pub fn clamp_key(k: f64, kmin: f64) -> f64 {
    if k < kmin {
        kmin
    } else {
        k
    }
}

/// The box of pixel centres `[u0, u1] x [v0, v1]` (inclusive, clamped to the image) of the
/// fixed-point bounding box `[xmin, xmax] x [ymin, ymax]`; empty when `u0 > u1` or `v0 > v1`.
/// First and last centre in [min, max]: ceil and floor of (X - half) / one, by shifts. In
/// `i32`, exact for coordinates below 2^30 (wrapping only for the unused result of a clipped
/// corner).
#[inline(always)]
fn centre_box(frame: &Frame, xmin: i32, xmax: i32, ymin: i32, ymax: i32) -> [i32; 4] {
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
/// form of what [`box_lanes`] and [`block_cover`] do for a block.
#[inline(always)]
fn setup_shape(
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
fn doubled_area(x: [i32; 3], y: [i32; 3]) -> i64 {
    let wide = |a: i32, b: i32| a as i64 * b as i64;
    let d = |p: [i32; 3], a: usize, b: usize| p[b].wrapping_sub(p[a]);
    wide(d(x, 0, 1), d(y, 0, 2)).wrapping_sub(wide(d(y, 0, 1), d(x, 0, 2)))
}

/// No sampled row (`row_stride`) among the box's rows `v0..=v1`. (The plane stays relative
/// to the unrounded `v0`, so keys do not depend on the stride.)
#[inline(always)]
fn no_sampled_row(v0: i32, v1: i32, stride: u32) -> bool {
    stride > 1 && (v0 as u32).div_ceil(stride) * stride > v1 as u32
}

/// Whether the non-empty centre box `[u0, u1] x [v0, v1]` takes the small path: at most
/// [`SMALL_CENTRES`] centres, in one tile. (Branch-free, for the lane loop of [`box_lanes`].)
#[inline(always)]
fn small_box(u0: i32, u1: i32, v0: i32, v1: i32) -> bool {
    let tb = TILE.trailing_zeros();
    // Both factors are positive for a non-empty box.
    let centres = (u1 - u0 + 1).wrapping_mul(v1 - v0 + 1);
    (centres <= SMALL_CENTRES) & ((u0 >> tb) == (u1 >> tb)) & ((v0 >> tb) == (v1 >> tb))
}

/// Corners 1 and 2 of `k` swapped when `neg` (as [`setup_shape`] and [`block_cover`] swap
/// them).
#[inline(always)]
fn orient<T: Copy>(k: [T; 3], neg: bool) -> [T; 3] {
    let (k1, k2) = (k[1], k[2]);
    [k[0], if neg { k2 } else { k1 }, if neg { k1 } else { k2 }]
}

/// The depth plane of a setup through its snapped corners, in pixels from the first centre.
/// (Dividing by `one`, a power of two, is the exact multiplication by its inverse.)
///
/// Dead end: the planes of a whole block as lane arrays (keys gathered for all 16 lanes,
/// vector divisions), for blocks of at least 4 survivors, in place of this per survivor:
/// Dragon 1024², one thread, 36.4 → 39.2 ms (best of 4 alternating runs).
#[inline(always)]
pub fn set_plane(frame: &Frame, s: &mut Setup, k: [f64; 3]) {
    let (x, y) = (s.x, s.y);
    let inv_one = 1.0 / frame.one as f64;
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

/// The set-up triangles of one chunk of the mesh, binned: tile `t` rasterizes
/// `setups[start[t]..start[t + 1]]`, then takes the fragments
/// `frags[frag_start[t]..frag_start[t + 1]]`. A triangle overlapping several tiles is copied
/// into each (most overlap one): the raster pass then streams through memory. A small
/// triangle (box of at most [`SMALL_CENTRES`] centres in one tile, most of them on dense
/// meshes) is rasterized in the setup pass instead, into fragments: 16 bytes per covered
/// centre (usually none or one) rather than a 64-byte setup. The z-test is a minimum over
/// (key, index) pairs — a total order on the keys that can win (a NaN key never does) — so the
/// order of setups and fragments does not matter.
///
/// Dead end: binning indices into one `Vec<Setup>` instead of copies left the raster pass
/// waiting on a cache miss per triangle (half its time, by `perf annotate`). Tried again with
/// the setups of each chunk kept in triangle order, `u32` indices binned, and the setup four
/// ahead prefetched in the tile pass: Dragon 1024² 35.1 → 36.5 ms at one thread, 17.8 → 18.5
/// ms at two (best of 4 alternating runs).
#[derive(Default)]
pub struct Bins {
    pub start: Vec<u32>,
    pub setups: Vec<Setup>,
    pub frag_start: Vec<u32>,
    pub frags: Vec<Fragment>,
    /// Deferred clusters: tile `t` draws `refs[ref_start[t]..ref_start[t + 1]]` last.
    pub ref_start: Vec<u32>,
    pub refs: Vec<ClusterRef>,
    /// Scratch of the counting sort.
    cursor: Vec<u32>,
    /// Fragments in triangle order before the counting sort (`local` holds tile and local).
    tmp_frags: Vec<Fragment>,
    /// Deferred clusters in triangle order before the counting sort.
    tmp_refs: Vec<ClusterRef>,
}

/// A covered pixel centre of a small triangle, found in the setup pass.
#[derive(Clone, Copy, Debug)]
pub struct Fragment {
    pub key: f64,
    pub index: u32,
    /// Pixel in its tile (row-major, [`TILE`]-wide rows); in `Bins::tmp_frags`, plus
    /// `tile << TILE_PIXEL_BITS`.
    pub local: u32,
}

impl Fragment {
    const ZERO: Fragment = Fragment {
        key: 0.0,
        index: 0,
        local: 0,
    };
}

/// Most pixel centres in the box of a triangle rasterized in the setup pass.
pub const SMALL_CENTRES: i32 = 4;
/// `TILE * TILE == 1 << TILE_PIXEL_BITS`.
pub const TILE_PIXEL_BITS: u32 = 10;
const _: () = assert!(TILE * TILE == 1 << TILE_PIXEL_BITS);
/// Triangles per block of the box pass (lane arrays, one `u16` mask): a cluster.
pub const BOX_LANES: usize = CLUSTER;

/// Tile side in pixels: a constant power of two, so tile arithmetic is shifts and masks (a
/// run-time tile size put `div` instructions in the per-pixel resolve). A 32x32 tile's
/// z-buffer (8 KiB of f64 keys, 4 KiB of ids) stays in L1.
pub const TILE: usize = 32;

/// Screen tiling: [`TILE`] px squares, `tiles_x` by `tiles_y`.
#[derive(Clone, Copy, Debug)]
pub struct Tiling {
    pub tiles_x: usize,
    pub tiles_y: usize,
}

impl Tiling {
    pub fn new(width: u32, height: u32) -> Tiling {
        Tiling {
            tiles_x: (width as usize).div_ceil(TILE),
            tiles_y: (height as usize).div_ceil(TILE),
        }
    }
    pub fn count(&self) -> usize {
        self.tiles_x * self.tiles_y
    }
}

/// Centre boxes of one block of [`BOX_LANES`] triangles (see [`centre_box`]); the masks
/// have no bit for lanes past the block's length.
struct BoxBlock {
    /// Bit `l`: triangle `l` has a clipped corner (its box is not computed).
    clipped: u16,
    /// Bit `l`: triangle `l` is unclipped and its box holds a pixel centre.
    some: u16,
    /// Bit `l`: moreover its box holds at most [`SMALL_CENTRES`] centres, in one tile.
    small: u16,
    u0: [i32; BOX_LANES],
    u1: [i32; BOX_LANES],
    v0: [i32; BOX_LANES],
    v1: [i32; BOX_LANES],
    /// The snapped corners, as gathered (`x[c][l]`: corner `c` of triangle `l`).
    x: [[i32; BOX_LANES]; 3],
    y: [[i32; BOX_LANES]; 3],
}

impl BoxBlock {
    /// The union `[u0, u1, v0, v1]` of the boxes of the `some` lanes: `i32` lane minima and
    /// maxima (the empty box's bounds elsewhere), reduced at the end. (Only deferral needs it,
    /// so the box pass does not compute it.)
    #[inline(always)]
    fn union(&self) -> [i32; 4] {
        let mut r = [i32::MAX, i32::MIN, i32::MAX, i32::MIN];
        for l in 0..BOX_LANES {
            let m = -(((self.some >> l) & 1) as i32);
            r[0] = r[0].min((self.u0[l] & m) | (i32::MAX & !m));
            r[1] = r[1].max((self.u1[l] & m) | (i32::MIN & !m));
            r[2] = r[2].min((self.v0[l] & m) | (i32::MAX & !m));
            r[3] = r[3].max((self.v1[l] & m) | (i32::MIN & !m));
        }
        r
    }

    /// Lane `l`'s setup, corners oriented (`neg`: swapped), plane not yet set.
    #[inline(always)]
    fn setup(&self, l: usize, neg: bool, index: u32) -> Setup {
        Setup {
            x: orient([self.x[0][l], self.x[1][l], self.x[2][l]], neg),
            y: orient([self.y[0][l], self.y[1][l], self.y[2][l]], neg),
            plane: [0.0; 3],
            u0: self.u0[l] as u16,
            u1: self.u1[l] as u16,
            v0: self.v0[l] as u16,
            v1: self.v1[l] as u16,
            index,
            kmin: 0.0,
        }
    }
}

/// The centre boxes of `block`, as lane arrays (vectorised; indices clamped to the last
/// vertex, a no-op on a valid mesh, so that the gathers carry no bounds checks). Dead end:
/// the same per triangle, with the masks kept in the returned struct, stayed scalar and
/// carried a store-to-load dependency from lane to lane.
#[inline(always)]
fn box_lanes(frame: &Frame, v: &[u64], block: &[[u32; 3]; BOX_LANES], len: usize) -> BoxBlock {
    const L: usize = BOX_LANES;
    let last = v.len() - 1;
    let mut x = [[0i32; L]; 3];
    let mut y = [[0i32; L]; 3];
    for l in 0..L {
        for c in 0..3 {
            (x[c][l], y[c][l]) = unpack_xy(v[(block[l][c] as usize).min(last)]);
        }
    }
    let mut out = BoxBlock {
        clipped: 0,
        some: 0,
        small: 0,
        u0: [0; L],
        u1: [0; L],
        v0: [0; L],
        v1: [0; L],
        x,
        y,
    };
    let mut clipped = [false; L];
    let mut some = [false; L];
    let mut small = [false; L];
    for l in 0..L {
        let xmin = x[0][l].min(x[1][l]).min(x[2][l]);
        let [u0, u1, v0, v1] = centre_box(
            frame,
            xmin,
            x[0][l].max(x[1][l]).max(x[2][l]),
            y[0][l].min(y[1][l]).min(y[2][l]),
            y[0][l].max(y[1][l]).max(y[2][l]),
        );
        // `CLIPPED` is `i32::MIN`, below every snapped coordinate.
        let valid = l < len;
        clipped[l] = valid & (xmin == CLIPPED);
        some[l] = valid & (xmin != CLIPPED) & (u0 <= u1) & (v0 <= v1);
        small[l] = some[l] & small_box(u0, u1, v0, v1);
        (out.u0[l], out.u1[l], out.v0[l], out.v1[l]) = (u0, u1, v0, v1);
    }
    out.clipped = lane_mask(&clipped);
    out.some = lane_mask(&some);
    out.small = lane_mask(&small);
    out
}

/// Bit `l` set where `b[l]`. The bools as bytes, eight at a time, each moved to its bit by
/// one multiplication (byte `j` times `2^(56 - 7j)` lands on bit `56 + j`; the other
/// products fall on distinct lower bits, so nothing carries into the top byte). Dead end: a
/// loop of shifts and ORs, which LLVM kept scalar (~50 instructions per mask of 16 lanes).
#[inline(always)]
fn lane_mask(b: &[bool; BOX_LANES]) -> u16 {
    const SPREAD: u64 = 0x0102_0408_1020_4080;
    let bytes = b.map(|x| x as u8);
    let half = |h: &[u8]| u64::from_le_bytes(h.try_into().unwrap()).wrapping_mul(SPREAD) >> 56;
    (half(&bytes[..8]) | half(&bytes[8..]) << 8) as u16
}

/// What every chunk of a view's setup pass shares.
pub struct ChunkView<'a> {
    pub frame: &'a Frame,
    pub pose: &'a Pose,
    pub src: Source<'a>,
    pub verts: &'a Vertices,
    pub tiling: Tiling,
    pub stride: u32,
    /// Clusters judged before the box pass (in cluster order).
    pub cull: Option<&'a ViewCull>,
}

crate::simd_dispatch! {
    /// Sets up and bins triangles `first..first + tris.len()` of the mesh into `bins`,
    /// reusing its buffers (`tmp` holds the large survivors in triangle order before the
    /// counting sort). Compiled per SIMD level (integer and f64 operations only, no FMA
    /// contraction: every level gives the same setups and fragments).
    pub fn setup_chunk(
        view: &ChunkView,
        first: usize,
        tris: &[[u32; 3]],
        bins: &mut Bins,
        tmp: &mut Vec<Setup>
    ) -> () {
        setup_chunk_body(view, first, tris, bins, tmp)
    }
}

#[inline(always)]
fn setup_chunk_body(
    view: &ChunkView,
    first: usize,
    tris: &[[u32; 3]],
    bins: &mut Bins,
    tmp: &mut Vec<Setup>,
) {
    let ChunkView {
        frame,
        pose,
        src,
        verts,
        tiling,
        stride,
        cull,
    } = *view;
    tmp.clear();
    bins.tmp_refs.clear();
    let mut frags = FragOut {
        buf: &mut bins.tmp_frags,
        n: 0,
    };
    let (v, vkey) = (&verts.xy[..], &verts.key[..]);
    if !v.is_empty() {
        let blocks = tris.chunks(BOX_LANES);
        for (bi, block) in blocks.enumerate() {
            // The vertices of the block after next (their cache misses overlap this block's
            // work; measured ~3% of the render on the Dragon at 1024²).
            if let Some(next) = tris.get((bi + 2) * BOX_LANES..(bi + 3) * BOX_LANES) {
                for t in next {
                    for &k in t {
                        prefetch(v.as_ptr().wrapping_add(k as usize));
                    }
                }
            }
            let base = first + bi * BOX_LANES;
            // In cluster order, judged in 3D first: deferred or dropped before its corners are
            // gathered. (Dead end: the chunk's clusters judged first and only the blocks left
            // prefetched and set up, through a list: the mesh-order path, which has no judge,
            // took 5% more instructions.)
            if let Some(vc) = cull {
                match vc.judge(&src.boxes[base / CLUSTER], base as u32) {
                    Verdict::Setup => {}
                    Verdict::Drop => continue,
                    Verdict::Defer(c) => {
                        bins.tmp_refs.push(c);
                        continue;
                    }
                }
            }
            let full = padded(block);
            let bb = box_lanes(frame, v, &full, block.len());
            if bb.clipped == 0 {
                if bb.some == 0 {
                    // Every triangle culled: the usual block when triangles are much
                    // smaller than pixels (256² views of the Dragon: the kernel for every
                    // block cost the setup pass a quarter more instructions).
                    continue;
                }
                if src.defer {
                    if let Some(c) = deferred(&bb, vkey, &full, base, src.outward) {
                        bins.tmp_refs.push(c);
                        continue;
                    }
                }
            }
            let index = |l: usize| src.index(base + l);
            let keys = |l: usize, neg: bool| orient(full[l].map(|k| vkey[k as usize]), neg);
            let cover = if bb.some != 0 {
                block_cover(frame, &bb)
            } else {
                BlockCover::NONE
            };
            // Small and large triangles in separate loops, not a branch per triangle (a fifth
            // of the Dragon's survivors at 1024² are large, in no order).
            let mut m = cover.any & bb.small;
            while m != 0 {
                let l = m.trailing_zeros() as usize;
                m &= m - 1;
                let neg = (cover.neg >> l) & 1 != 0;
                let (s, hit) = (bb.setup(l, neg, index(l)), cover.hit[l]);
                frags.small(frame, tiling, stride, s, hit, || keys(l, neg));
            }
            let mut m = bb.some & !bb.small & !cover.flat;
            while m != 0 {
                let l = m.trailing_zeros() as usize;
                m &= m - 1;
                if no_sampled_row(bb.v0[l], bb.v1[l], stride) {
                    continue;
                }
                let neg = (cover.neg >> l) & 1 != 0;
                let mut s = bb.setup(l, neg, index(l));
                set_plane(frame, &mut s, keys(l, neg));
                tmp.push(s);
            }
            let mut m = bb.clipped;
            while m != 0 {
                let l = m.trailing_zeros() as usize;
                m &= m - 1;
                let corners = full[l].map(|k| to_camera(pose, src.positions[k as usize]));
                let poly = clip_triangle(frame, corners);
                let mut snapped = [([0i32; 2], 0f64); super::clip::MAX_POLY];
                for (s, p) in snapped.iter_mut().zip(&poly.p[..poly.len]) {
                    *s = frame.snap(*p);
                }
                for i in 1..poly.len.saturating_sub(1) {
                    let (a, b, c) = (snapped[0], snapped[i], snapped[i + 1]);
                    let (xy, key) = ([a.0, b.0, c.0], [a.1, b.1, c.1]);
                    if let Some((mut s, k)) = setup_shape(frame, xy, key, index(l), stride) {
                        let b = [s.u0, s.u1, s.v0, s.v1].map(i32::from);
                        if small_box(b[0], b[1], b[2], b[3]) {
                            // The block kernel on one lane (the corners are oriented
                            // already, so it swaps nothing).
                            let hit = block_cover(frame, &BoxBlock::single(&s)).hit[0];
                            frags.small(frame, tiling, stride, s, hit, || k);
                        } else {
                            set_plane(frame, &mut s, k);
                            tmp.push(s);
                        }
                    }
                }
            }
        }
    }
    let n = frags.n;
    bin_fragments(bins, n, tiling);
    bin_setups(bins, tmp, tiling);
    bin_refs(bins, tiling);
}

/// A block of at most [`BOX_LANES`] triangles, padded with copies of `[0, 0, 0]` (lanes
/// past the block's length, masked off by [`box_lanes`]).
#[inline(always)]
fn padded(block: &[[u32; 3]]) -> [[u32; 3]; BOX_LANES] {
    match block.try_into() {
        Ok(b) => b,
        Err(_) => {
            let mut full = [[0u32; 3]; BOX_LANES];
            full[..block.len()].copy_from_slice(block);
            full
        }
    }
}

/// The reference of an unclipped block with a survivor when it is deferred: it faces away
/// from the camera (most of its projected area) and is small enough
/// ([`ClusterRef::deferrable`]).
#[inline(always)]
fn deferred(
    bb: &BoxBlock,
    vkey: &[f64],
    block: &[[u32; 3]; BOX_LANES],
    first: usize,
    outward: bool,
) -> Option<ClusterRef> {
    let area = projected_area(bb);
    let back = if outward { area > 0 } else { area < 0 };
    if !back {
        return None;
    }
    ClusterRef::deferrable(first as u32, bb.union(), || key_bound(vkey, block, bb.some))
}

/// The least of `k` (not empty), by plain comparisons (`f64::min`'s NaN handling costs a
/// compare and a blend each; keys of unclipped corners are never NaN).
#[inline(always)]
fn least(k: &[f64]) -> f64 {
    k[1..].iter().fold(k[0], |a, &b| if b < a { b } else { a })
}

/// [`ClusterRef::bound`] of a block: its `some` lanes' least corner key, rounded down.
#[inline(always)]
fn key_bound(vkey: &[f64], block: &[[u32; 3]; BOX_LANES], some: u16) -> f32 {
    let mut m = [f64::INFINITY; BOX_LANES];
    for (l, t) in block.iter().enumerate() {
        let k = least(&t.map(|c| vkey[c as usize]));
        m[l] = if (some >> l) & 1 != 0 {
            k
        } else {
            f64::INFINITY
        };
    }
    round_down_f32(least(&m))
}

/// The sum of the doubled signed areas of the block's `some` lanes (exact: see
/// [`block_cover`]).
#[inline(always)]
fn projected_area(bb: &BoxBlock) -> i64 {
    let mut sum = 0i64;
    for l in 0..BOX_LANES {
        let (x, y) = ([0, 1, 2].map(|c| bb.x[c][l]), [0, 1, 2].map(|c| bb.y[c][l]));
        let area2 = doubled_area(x, y);
        sum = sum.wrapping_add(if (bb.some >> l) & 1 != 0 { area2 } else { 0 });
    }
    sum
}

/// What drawing a deferred cluster in a tile needs besides the tile.
pub struct ClusterView<'a> {
    pub frame: &'a Frame,
    pub src: Source<'a>,
    pub verts: &'a Vertices,
    pub stride: u32,
}

/// The deferred cluster whose first triangle is `first`, set up in tile `r` and drawn into
/// `sink`: its small triangles whose box is in this tile as fragments, its large ones over
/// the tile, exactly as the setup pass and the tile pass would have (same setups, same keys).
#[inline(always)]
pub fn draw_cluster<S: Sink>(cv: &ClusterView, first: usize, r: &TileRect, sink: &mut S) {
    let ClusterView {
        frame,
        src,
        verts,
        stride,
    } = *cv;
    let end = (first + BOX_LANES).min(src.tris.len());
    let full = padded(&src.tris[first..end]);
    let bb = box_lanes(frame, &verts.xy, &full, end - first);
    debug_assert!(bb.clipped == 0);
    let cover = block_cover(frame, &bb);
    let index = |l: usize| src.index(first + l);
    let keys = |l: usize, neg: bool| orient(full[l].map(|k| verts.key[k as usize]), neg);
    let tl = TILE as i32;
    let (tu, tv) = (r.u0 as i32, r.v0 as i32);
    let mut m = cover.any & bb.small;
    while m != 0 {
        let l = m.trailing_zeros() as usize;
        m &= m - 1;
        // A small box lies in one tile: the one of its first centre.
        if (bb.u0[l] & !(tl - 1)) != tu || (bb.v0[l] & !(tl - 1)) != tv {
            continue;
        }
        let neg = (cover.neg >> l) & 1 != 0;
        let s = bb.setup(l, neg, index(l));
        small_fragments(
            frame,
            stride,
            s,
            cover.hit[l],
            || keys(l, neg),
            |local, key| sink.fragment(local as usize, key, s.index),
        );
    }
    let mut m = bb.some & !bb.small & !cover.flat;
    while m != 0 {
        let l = m.trailing_zeros() as usize;
        m &= m - 1;
        let (u0, u1, v0, v1) = (bb.u0[l], bb.u1[l], bb.v0[l], bb.v1[l]);
        if (u1 as i64) < r.u0
            || (u0 as i64) >= r.u1
            || (v1 as i64) < r.v0
            || (v0 as i64) >= r.v1
            || no_sampled_row(v0, v1, stride)
        {
            continue;
        }
        let neg = (cover.neg >> l) & 1 != 0;
        let mut s = bb.setup(l, neg, index(l));
        set_plane(frame, &mut s, keys(l, neg));
        raster(frame, &s, r, stride, sink);
    }
}

/// The fragments of one chunk: `buf[..n]`. The buffer only grows (it is kept from view to
/// view), so that fragments are stored by index, one capacity check per triangle.
struct FragOut<'a> {
    buf: &'a mut Vec<Fragment>,
    n: usize,
}

impl FragOut<'_> {
    /// The fragments of a small triangle (see [`small_fragments`]), stored with their tile.
    #[inline(always)]
    fn small(
        &mut self,
        frame: &Frame,
        tiling: Tiling,
        stride: u32,
        s: Setup,
        hit: u8,
        keys: impl FnOnce() -> [f64; 3],
    ) {
        let tl = TILE as u32;
        let tile = (s.v0 as u32 / tl) * tiling.tiles_x as u32 + s.u0 as u32 / tl;
        if self.n + 8 > self.buf.len() {
            let len = (self.buf.len() * 2).max(self.n + 8).max(1024);
            self.buf.resize(len, Fragment::ZERO);
        }
        let (buf, n) = (&mut self.buf, &mut self.n);
        small_fragments(frame, stride, s, hit, keys, |local, key| {
            buf[*n] = Fragment {
                key,
                index: s.index,
                local: (tile << TILE_PIXEL_BITS) | local,
            };
            *n += 1;
        });
    }
}

/// Candidate centres of the small path, as steps `(DU[j], DV[j])` from a box's first centre:
/// `(0..4, 0)`, `(0..2, 1)` and `(0, 2..4)`. Every box of at most [`SMALL_CENTRES`] centres
/// lies among them.
const DU: [i32; 8] = [0, 1, 2, 3, 0, 1, 0, 0];
const DV: [i32; 8] = [0, 0, 0, 0, 1, 1, 2, 3];

/// Orientation of every unclipped triangle of a block, and the small path's coverage (see
/// [`block_cover`]).
struct BlockCover {
    /// Bit `l`: the snapped area of triangle `l` is negative (corners 1 and 2 are swapped by
    /// [`orient`] to make it positive).
    neg: u16,
    /// Bit `l`: the snapped area of triangle `l` is zero (it can cover nothing but centres
    /// on its own line; `naive` rejects `det == 0` too).
    flat: u16,
    /// Small triangles only: bit `j` of `hit[l]`, candidate `j` lies in triangle `l`'s box
    /// and is covered (every row, `row_stride` not applied); zero when `flat`.
    hit: [u8; BOX_LANES],
    /// Bit `l`: `hit[l] != 0`.
    any: u16,
}

impl BlockCover {
    const NONE: BlockCover = BlockCover {
        neg: 0,
        flat: 0,
        hit: [0; BOX_LANES],
        any: 0,
    };
}

impl BoxBlock {
    /// A block of one triangle, `s`, in lane 0 (the clipped path's small triangles).
    fn single(s: &Setup) -> BoxBlock {
        let lane = |v: i32| {
            let mut a = [0i32; BOX_LANES];
            a[0] = v;
            a
        };
        BoxBlock {
            clipped: 0,
            some: 1,
            small: 1,
            u0: lane(s.u0 as i32),
            u1: lane(s.u1 as i32),
            v0: lane(s.v0 as i32),
            v1: lane(s.v1 as i32),
            x: s.x.map(lane),
            y: s.y.map(lane),
        }
    }
}

/// Orientation and zero area of every unclipped lane of `bb`, and the coverage of the eight
/// candidate centres of every small lane, as lane arrays (all 16 lanes computed, vectorised;
/// the results of clipped lanes, and the coverage of lanes that are not small, wrap and are
/// not used).
///
/// The doubled area is exact for every unclipped lane: its corners are below 2^30 in
/// magnitude, so their differences fit in an `i32` and its two products (widening
/// `i32 x i32 -> i64` multiplications, one instruction per four or eight lanes with AVX2 or
/// AVX-512) and their difference in an `i64`.
///
/// Coverage is exact by the argument of `tile::raster_pairs`: with `E0` an edge function at
/// the box's first centre (fill-rule bias included), the function at candidate `(du, dv)` is
/// `E0 + one * (dv*dx - du*dy)`, so it is `>= 0` iff `G = (E0 >> sub_bits) + dv*dx - du*dy`
/// is. A small triangle spans under 5 px a side (its box holds at most 4 centres in a row
/// or a column), so `|dx|, |dy| < 5 * 2^16 < 2^19`, `|E0| < 2^39` (the first centre is in
/// the box), and every `G` fits in an `i32`.
///
/// This replaced the same integers evaluated in `i64`, one small triangle after another
/// after a second gather of its corners: Dragon 1024², one thread, the setup pass went from
/// 242M to 168M instructions a view (callgrind, AVX2 path) and the render from 46.8 to
/// 38.5 ms. Dead ends of the per-triangle code, before: evaluating only the box's centres,
/// `(du, dv)` from a table per box width, took vectorised 64-bit multiplications (emulated
/// without AVX-512 DQ) and cost a quarter of the setup pass; a 4x4 grid of `i32` edge
/// functions (the form of `tile::raster_pairs`) taking boxes of up to 4x4 centres into this
/// path made the Dragon at 1024² slower, 47 -> 53 ms CPU at one thread (58 ms with the grid
/// vectorised): the extra fragments and the per-fragment loop cost more than the tile pass
/// they saved. Tried again with this block kernel (16 candidates, every box of up to 4x4
/// centres in a tile): Dragon 1024² 436M -> 408M instructions a view (the tile pass 115M ->
/// 67M, the setup pass 169M -> 190M), but no faster (one thread 34.9 vs 34.8 ms, two 17.4 vs
/// 17.1 ms) and the Bunny slower (15.9 -> 16.6 ms): the fragments' stores, sort and loads are
/// memory traffic that the instruction count does not see.
#[inline(always)]
fn block_cover(frame: &Frame, bb: &BoxBlock) -> BlockCover {
    const L: usize = BOX_LANES;
    let sb = frame.sub_bits;
    let one = frame.one as i32;
    let half = one / 2;
    let (ox, oy) = (frame.ox as i32, frame.oy as i32);
    let wide = |a: i32, b: i32| a as i64 * b as i64;
    let mut hit = [0u8; L];
    let mut neg = [false; L];
    let mut flat = [false; L];
    for l in 0..L {
        let (mut xs, mut ys) = ([0i32; 3], [0i32; 3]);
        for c in 0..3 {
            xs[c] = bb.x[c][l];
            ys[c] = bb.y[c][l];
        }
        let d = |p: [i32; 3], a: usize, b: usize| p[b].wrapping_sub(p[a]);
        let area2 = doubled_area(xs, ys);
        neg[l] = area2 < 0;
        flat[l] = area2 == 0;
        let (xs, ys) = (orient(xs, neg[l]), orient(ys, neg[l]));
        // `Frame::sample_x` and `sample_y` of the first centre (below 2^30: no wrapping).
        let px0 = (bb.u0[l] - ox).wrapping_mul(one).wrapping_add(half);
        let py0 = (bb.v0[l] - oy).wrapping_mul(one).wrapping_add(half);
        let mut acc = [0i32; 8];
        for e in 0..3 {
            let (a, b) = (e, (e + 1) % 3);
            let (dx, dy) = (d(xs, a, b), d(ys, a, b));
            // `tile::edge_at` in lane form: `i32` differences, widening products.
            let e0 = wide(dx, py0.wrapping_sub(ys[a]))
                .wrapping_sub(wide(dy, px0.wrapping_sub(xs[a])))
                .wrapping_add(top_left_bias(dx as i64, dy as i64));
            let g0 = (e0 >> sb) as i32;
            for j in 0..8 {
                let g = g0
                    .wrapping_add(DV[j].wrapping_mul(dx))
                    .wrapping_sub(DU[j].wrapping_mul(dy));
                acc[j] |= g;
            }
        }
        let (bw, bh) = (bb.u1[l] - bb.u0[l] + 1, bb.v1[l] - bb.v0[l] + 1);
        let mut h = 0u8;
        for j in 0..8 {
            h |= (((acc[j] >= 0) & (DU[j] < bw) & (DV[j] < bh)) as u8) << j;
        }
        hit[l] = if flat[l] { 0 } else { h };
    }
    BlockCover {
        neg: lane_mask(&neg),
        flat: lane_mask(&flat),
        hit,
        any: lane_mask(&hit.map(|h| h != 0)),
    }
}

/// The fragments of a small triangle `s` (box of at most [`SMALL_CENTRES`] centres in one
/// tile, corners oriented, depth plane not yet set) whose candidates `hit` are covered (from
/// [`block_cover`]), as `emit(pixel in the tile, key)`; `keys()` gives its keys in corner
/// order, loaded only here (most small survivors cover no centre and never get this far).
#[inline(always)]
fn small_fragments(
    frame: &Frame,
    stride: u32,
    mut s: Setup,
    hit: u8,
    keys: impl FnOnce() -> [f64; 3],
    mut emit: impl FnMut(u32, f64),
) {
    let mut hit = hit as u32;
    if stride > 1 {
        for (j, &dv) in DV.iter().enumerate() {
            if (s.v0 as u32 + dv as u32) % stride != 0 {
                hit &= !(1 << j);
            }
        }
    }
    // Dead end (per-triangle code): branch-free from here (the plane computed even when no
    // centre is covered, a fragment stored for each of the box's centres and the count
    // advanced only for covered ones) saved a third of the setup pass's mispredicted
    // branches but added a quarter to its instructions (`callgrind --branch-sim`, Dragon
    // 1024²): no faster. The block kernel now skips triangles without cover before this.
    if hit == 0 {
        return;
    }
    set_plane(frame, &mut s, keys());
    let [c, a, b] = s.plane;
    let kmin = s.kmin as f64;
    let tl = TILE as u32;
    let local0 = (s.v0 as u32 % tl) * tl + s.u0 as u32 % tl;
    while hit != 0 {
        let j = hit.trailing_zeros() as usize;
        hit &= hit - 1;
        let row_key = c + b * DV[j] as f64;
        emit(
            local0 + DV[j] as u32 * tl + DU[j] as u32,
            clamp_key(row_key + a * DU[j] as f64, kmin),
        );
    }
}

/// The fragments `bins.tmp_frags[..n]` by tile (counting sort).
fn bin_fragments(bins: &mut Bins, n_frags: usize, tiling: Tiling) {
    let n = tiling.count();
    let fs = &mut bins.frag_start;
    fs.clear();
    fs.resize(n + 1, 0);
    let tmp = &bins.tmp_frags[..n_frags];
    for f in tmp {
        fs[(f.local >> TILE_PIXEL_BITS) as usize + 1] += 1;
    }
    starts_and_cursor(fs, &mut bins.cursor);
    // Grow-only, like `tmp_frags`: every slot read is written below.
    if bins.frags.len() < n_frags {
        bins.frags.resize(n_frags, Fragment::ZERO);
    }
    let pixel_mask = (1u32 << TILE_PIXEL_BITS) - 1;
    for f in tmp {
        let t = (f.local >> TILE_PIXEL_BITS) as usize;
        bins.frags[bins.cursor[t] as usize] = Fragment {
            local: f.local & pixel_mask,
            ..*f
        };
        bins.cursor[t] += 1;
    }
}

/// The counting sorts' middle step: `start[t + 1]` holding the count of tile `t` becomes the
/// first slot of tile `t + 1` (prefix sums), and `cursor` the first slot of every tile.
fn starts_and_cursor(start: &mut [u32], cursor: &mut Vec<u32>) {
    let n = start.len() - 1;
    for t in 0..n {
        start[t + 1] += start[t];
    }
    cursor.clear();
    cursor.extend_from_slice(&start[..n]);
}

/// The large setups of `tmp` by tile (counting sort), copied into every tile they overlap.
///
/// Dead end: counting setups and fragments per tile as the setup loop makes them, to spare
/// the sorts' first pass over `tmp` and `tmp_frags` (~12% of the render's samples are in the
/// two sorts, Dragon 1024²): the setup pass got slower, 19.7–20.2 → 21.3–21.8 ms at one
/// thread.
fn bin_setups(bins: &mut Bins, tmp: &[Setup], tiling: Tiling) {
    let box_of = |s: &Setup| [s.u0, s.u1, s.v0, s.v1];
    bin_boxes(
        &mut bins.start,
        &mut bins.setups,
        &mut bins.cursor,
        tmp,
        tiling,
        box_of,
    );
}

/// The deferred clusters of `bins.tmp_refs` by tile (counting sort), copied into every tile
/// they overlap.
fn bin_refs(bins: &mut Bins, tiling: Tiling) {
    let box_of = |c: &ClusterRef| [c.u0, c.u1, c.v0, c.v1];
    let (start, out, cursor) = (&mut bins.ref_start, &mut bins.refs, &mut bins.cursor);
    bin_boxes(start, out, cursor, &bins.tmp_refs, tiling, box_of);
}

/// Counting sort of `items` into `out` by the tiles that their boxes of pixel centres
/// (`[u0, u1, v0, v1]`, inclusive) overlap: tile `t` gets `out[start[t]..start[t + 1]]`.
fn bin_boxes<T: Copy>(
    start: &mut Vec<u32>,
    out: &mut Vec<T>,
    cursor: &mut Vec<u32>,
    items: &[T],
    tiling: Tiling,
    box_of: impl Fn(&T) -> [u16; 4],
) {
    let n = tiling.count();
    let tl = TILE;
    start.clear();
    start.resize(n + 1, 0);
    // Tiles `[tx0, tx1] x [ty0, ty1]` of an item; most have one.
    let tiles = |s: &T| box_of(s).map(|c| c as usize / tl);
    for s in items {
        let [tx0, tx1, ty0, ty1] = tiles(s);
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                start[ty * tiling.tiles_x + tx + 1] += 1;
            }
        }
    }
    starts_and_cursor(start, cursor);
    let total = start[n] as usize;
    // Grow-only (kept from view to view): every slot read is overwritten below.
    if let Some(first) = items.first() {
        if out.len() < total {
            out.resize(total, *first);
        }
    }
    for s in items {
        let [tx0, tx1, ty0, ty1] = tiles(s);
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                let t = ty * tiling.tiles_x + tx;
                out[cursor[t] as usize] = *s;
                cursor[t] += 1;
            }
        }
    }
}
