//! Deferred clusters of `raster`: which blocks of the box pass are deferred to their tiles
//! (see [`super::cluster`]), and how a tile sets up and draws a deferred cluster that is not
//! hidden.

use super::boxes::{block_cover, box_lanes, padded, small_fragments, BoxBlock, BOX_LANES};
use super::cluster::Source;
use super::frame::Frame;
use super::tile::{raster, Sink, TileRect};
use super::triangle::{doubled_area, least, no_sampled_row, orient, set_plane};
use super::vertex::Vertices;
use super::vocab::{round_down_f32, ClusterRef, TILE};

/// The reference of an unclipped block with a survivor when it is deferred: it faces away
/// from the camera (most of its projected area) and is small enough
/// ([`ClusterRef::deferrable`]).
#[inline(always)]
pub(super) fn deferred(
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

/// [`ClusterRef::bound`] of a block: its `some` lanes' least corner key, rounded down.
#[inline(always)]
pub(super) fn key_bound(vkey: &[f64], block: &[[u32; 3]; BOX_LANES], some: u16) -> f32 {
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
pub(super) fn projected_area(bb: &BoxBlock) -> i64 {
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
    let mut pad = [[0u32; 3]; BOX_LANES];
    let full = padded(&src.tris[first..end], &mut pad);
    let bb = box_lanes(frame, &verts.xy[..], full, end - first);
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
