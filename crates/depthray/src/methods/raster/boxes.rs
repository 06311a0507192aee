//! The box pass of `raster`: the centre boxes of a block of [`BOX_LANES`] triangles at a time
//! as lane arrays, and for a block with survivors one kernel for every triangle's orientation
//! and the covered centres of the small ones, which become fragments at once.

use super::frame::Frame;
use super::tile::top_left_bias;
use super::triangle::{centre_box, doubled_area, orient, set_plane};
use super::vertex::{unpack_xy, Corners, ViewsVertex, CLIPPED, VIEWS};
use super::vocab::{clamp_key, Setup, CLUSTER, TILE};

/// Most pixel centres in the box of a triangle rasterized in the setup pass.
pub const SMALL_CENTRES: i32 = 4;

/// Triangles per block of the box pass (lane arrays, one `u16` mask): a cluster.
pub const BOX_LANES: usize = CLUSTER;

/// Whether the non-empty centre box `[u0, u1] x [v0, v1]` takes the small path: at most
/// [`SMALL_CENTRES`] centres, in one tile. (Branch-free, for the lane loop of [`box_lanes`].)
#[inline(always)]
pub(super) fn small_box(u0: i32, u1: i32, v0: i32, v1: i32) -> bool {
    let tb = TILE.trailing_zeros();
    // Both factors are positive for a non-empty box.
    let centres = (u1 - u0 + 1).wrapping_mul(v1 - v0 + 1);
    (centres <= SMALL_CENTRES) & ((u0 >> tb) == (u1 >> tb)) & ((v0 >> tb) == (v1 >> tb))
}

/// Centre boxes of one block of [`BOX_LANES`] triangles (see [`centre_box`]); the masks
/// have no bit for lanes past the block's length.
pub(super) struct BoxBlock {
    /// Bit `l`: triangle `l` has a clipped corner (its box is not computed).
    pub(super) clipped: u16,
    /// Bit `l`: triangle `l` is unclipped and its box holds a pixel centre.
    pub(super) some: u16,
    /// Bit `l`: moreover its box holds at most [`SMALL_CENTRES`] centres, in one tile.
    pub(super) small: u16,
    pub(super) u0: [i32; BOX_LANES],
    pub(super) u1: [i32; BOX_LANES],
    pub(super) v0: [i32; BOX_LANES],
    pub(super) v1: [i32; BOX_LANES],
    /// The snapped corners, as gathered (`x[c][l]`: corner `c` of triangle `l`).
    pub(super) x: [[i32; BOX_LANES]; 3],
    pub(super) y: [[i32; BOX_LANES]; 3],
}

impl BoxBlock {
    /// The union `[u0, u1, v0, v1]` of the boxes of the `some` lanes: `i32` lane minima and
    /// maxima (the empty box's bounds elsewhere), reduced at the end. (Only deferral needs it,
    /// so the box pass does not compute it.)
    #[inline(always)]
    pub(super) fn union(&self) -> [i32; 4] {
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
    pub(super) fn setup(&self, l: usize, neg: bool, index: u32) -> Setup {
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

impl BoxBlock {
    /// A block of one triangle, `s`, in lane 0 (the clipped path's small triangles).
    pub(super) fn single(s: &Setup) -> BoxBlock {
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

/// The centre boxes of `block`, as lane arrays (vectorised; indices clamped to the last
/// vertex, a no-op on a valid mesh, so that the gathers carry no bounds checks). Dead ends:
/// the same per triangle, with the masks kept in the returned struct, stayed scalar and
/// carried a store-to-load dependency from lane to lane; a 4-byte key per vertex (the index of
/// the gap between pixel centres its coordinates lie in) judged first, a triangle whose
/// corners share a gap on an axis dropped and the positions read only for the lanes left, ran
/// slower on the Dragon at 256²: the positions of the two or three lanes a block keeps missed
/// the cache, and the keys cost a second pass over the vertices; meshlets (runs of the
/// cluster order using at most 64 vertices, a meshlet's snapped positions gathered once into
/// a table and each corner read from it by register permutes) sped up the box pass on the
/// Dragon at 256² but not the view, and need the order and a second structure per mesh.
#[inline(always)]
pub(super) fn box_lanes(
    frame: &Frame,
    v: impl Corners,
    block: &[[u32; 3]; BOX_LANES],
    len: usize,
) -> BoxBlock {
    pub(super) const L: usize = BOX_LANES;
    let last = v.count() - 1;
    let mut x = [[0i32; L]; 3];
    let mut y = [[0i32; L]; 3];
    for l in 0..L {
        for c in 0..3 {
            (x[c][l], y[c][l]) = v.xy((block[l][c] as usize).min(last));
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

crate::simd_dispatch! {
    /// The multi-view box pass: for each block of [`BOX_LANES`] triangles of `tris`, bit `j`
    /// of `live[block]` is set when view `j` of the interleaved positions `xy`
    /// ([`super::vertex::transform_views`]) has a triangle of the block that is clipped or
    /// whose box holds a pixel centre, as [`box_lanes`] decides it (every view has the size
    /// of `frame`, so the boxes are the same integer operations). A view's block without the
    /// bit is one the setup pass drops whole, so it skips it without gathering its corners.
    /// Lanes are views (a triangle's corners are three loads of one line each), not
    /// triangles: no gathers.
    pub(super) fn view_masks(frame: &Frame, xy: &[ViewsVertex], tris: &[[u32; 3]], live: &mut [u8]) -> () {
        view_masks_body(frame, xy, tris, live)
    }
}

#[inline(always)]
fn view_masks_body(frame: &Frame, xy: &[ViewsVertex], tris: &[[u32; 3]], live: &mut [u8]) {
    let Some(last) = xy.len().checked_sub(1) else {
        live.fill(0);
        return;
    };
    for (block, out) in tris.chunks(BOX_LANES).zip(live.iter_mut()) {
        let mut any = [false; VIEWS];
        for t in block {
            let [a, b, c] = t.map(|k| &xy[(k as usize).min(last)]);
            for j in 0..VIEWS {
                let ((xa, ya), (xb, yb), (xc, yc)) =
                    (unpack_xy(a[j]), unpack_xy(b[j]), unpack_xy(c[j]));
                let xmin = xa.min(xb).min(xc);
                let [u0, u1, v0, v1] = centre_box(
                    frame,
                    xmin,
                    xa.max(xb).max(xc),
                    ya.min(yb).min(yc),
                    ya.max(yb).max(yc),
                );
                // `CLIPPED` is `i32::MIN`, below every snapped coordinate.
                any[j] |= (xmin == CLIPPED) | ((u0 <= u1) & (v0 <= v1));
            }
        }
        *out = any
            .iter()
            .enumerate()
            .fold(0u8, |m, (j, &a)| m | ((a as u8) << j));
    }
}

/// Bit `l` set where `b[l]`. The bools as bytes, eight at a time, each moved to its bit by
/// one multiplication (byte `j` times `2^(56 - 7j)` lands on bit `56 + j`; the other
/// products fall on distinct lower bits, so nothing carries into the top byte). Dead end: a
/// loop of shifts and ORs, which LLVM kept scalar (~50 instructions per mask of 16 lanes).
#[inline(always)]
pub(super) fn lane_mask(b: &[bool; BOX_LANES]) -> u16 {
    pub(super) const SPREAD: u64 = 0x0102_0408_1020_4080;
    let bytes = b.map(|x| x as u8);
    let half = |h: &[u8]| u64::from_le_bytes(h.try_into().unwrap()).wrapping_mul(SPREAD) >> 56;
    (half(&bytes[..8]) | half(&bytes[8..]) << 8) as u16
}

/// Candidate centres of the small path, as steps `(DU[j], DV[j])` from a box's first centre:
/// `(0..4, 0)`, `(0..2, 1)` and `(0, 2..4)`. Every box of at most [`SMALL_CENTRES`] centres
/// lies among them.
pub(super) const DU: [i32; 8] = [0, 1, 2, 3, 0, 1, 0, 0];
pub(super) const DV: [i32; 8] = [0, 0, 0, 0, 1, 1, 2, 3];

/// Orientation of every unclipped triangle of a block, and the small path's coverage (see
/// [`block_cover`]).
pub(super) struct BlockCover {
    /// Bit `l`: the snapped area of triangle `l` is negative (corners 1 and 2 are swapped by
    /// [`orient`] to make it positive).
    pub(super) neg: u16,
    /// Bit `l`: the snapped area of triangle `l` is zero (it can cover nothing but centres
    /// on its own line; `naive` rejects `det == 0` too).
    pub(super) flat: u16,
    /// Small triangles only: bit `j` of `hit[l]`, candidate `j` lies in triangle `l`'s box
    /// and is covered (every row, `row_stride` not applied); zero when `flat`.
    pub(super) hit: [u8; BOX_LANES],
    /// Bit `l`: `hit[l] != 0`.
    pub(super) any: u16,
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
/// Why a block kernel in `i32`: the same integers in `i64`, one small triangle after another
/// after a second gather of its corners, took far more instructions (64-bit lane products are
/// emulated without AVX-512 DQ). Dead ends: evaluating only the box's centres, `(du, dv)` from
/// a table per box width, needed 64-bit multiplications and cost a quarter of the setup pass;
/// boxes of up to 4x4 centres taken into this path (16 candidates) saved tile-pass
/// instructions but were no faster, the fragments' stores, sort and loads being memory
/// traffic.
#[inline(always)]
pub(super) fn block_cover(frame: &Frame, bb: &BoxBlock) -> BlockCover {
    pub(super) const L: usize = BOX_LANES;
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
pub(super) fn small_fragments(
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
    // Dead end: branch-free from here (a fragment stored for each of the box's centres, the
    // count advanced only for covered ones) traded mispredictions for as many instructions.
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

/// A block of at most [`BOX_LANES`] triangles as a full block: the block itself when it is
/// full, else its copy into `pad` with copies of `[0, 0, 0]` after it (lanes past the block's
/// length, masked off by [`box_lanes`]). Dead end: a copy of every block (returned by value)
/// was stored to the stack in 64-byte pieces and read back at other offsets by the box pass,
/// a store-forwarding stall on every block.
#[inline(always)]
pub(super) fn padded<'a>(
    block: &'a [[u32; 3]],
    pad: &'a mut [[u32; 3]; BOX_LANES],
) -> &'a [[u32; 3]; BOX_LANES] {
    match block.try_into() {
        Ok(b) => b,
        Err(_) => {
            *pad = [[0u32; 3]; BOX_LANES];
            pad[..block.len()].copy_from_slice(block);
            pad
        }
    }
}
