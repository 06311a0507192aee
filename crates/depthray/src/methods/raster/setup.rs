//! The setup pass of `raster`: triangle chunks in parallel, each block of the mesh judged in
//! 3D or through the box pass, its survivors set up (clipped where needed) and binned to tiles.

use super::bin::{bin_fragments, bin_refs, bin_setups, Bins, FragOut};
use super::boxes::{block_cover, box_lanes, padded, small_box, BoxBlock, BOX_LANES};
use super::clip::{clip_triangle, MAX_POLY};
use super::cluster::Source;
use super::cull::{Verdict, ViewCull};
use super::defer::deferred;
use super::frame::Frame;
use super::triangle::{no_sampled_row, orient, set_plane, setup_shape};
use super::vertex::{to_camera, Corners, Vertices, ViewsXy};
use super::vocab::{Setup, Tiling, CLUSTER};
use crate::camera::Pose;
use crate::simd::prefetch;

/// What every chunk of a view's setup pass shares.
pub struct ChunkView<'a, C: Corners = &'a [u64]> {
    pub frame: &'a Frame,
    pub pose: &'a Pose,
    pub src: Source<'a>,
    /// The depth keys (and, in a single view's pass, the positions `xy` reads).
    pub verts: &'a Vertices,
    /// The snapped positions.
    pub xy: C,
    /// In a pass of several views: this chunk's block masks and this view's
    /// bit; a block without it is dropped unread (see
    /// [`super::boxes::view_masks`]).
    pub live: Option<(&'a [u8], u8)>,
    pub tiling: Tiling,
    pub stride: u32,
    /// Clusters judged before the box pass (in cluster order).
    pub cull: Option<&'a ViewCull>,
    /// The box pass's survivors are gathered into full blocks for the kernel (`Survivors`),
    /// as [`gathers_survivors`] decides for the view.
    pub gather: bool,
}

/// Triangles per traced pixel centre from which a view's survivors are gathered into full
/// blocks for the kernel (`Survivors`): then most blocks have one or two survivors. Below,
/// blocks hold more, and moving them lane by lane costs more than the kernels it saves.
pub const GATHER_TRIANGLES_PER_PIXEL: u64 = 8;

/// Whether a view of `pixels` traced centres of a mesh of `triangles` gathers its survivors
/// (see [`GATHER_TRIANGLES_PER_PIXEL`]).
pub fn gathers_survivors(pixels: u64, triangles: usize) -> bool {
    triangles as u64 >= GATHER_TRIANGLES_PER_PIXEL * pixels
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
        if view.gather {
            setup_chunk_body::<_, true>(view, first, tris, bins, tmp)
        } else {
            setup_chunk_body::<_, false>(view, first, tris, bins, tmp)
        }
    }
}

crate::simd_dispatch! {
    /// [`setup_chunk`] for one view of a pass of several (interleaved positions, block
    /// masks).
    pub fn setup_chunk_views(
        view: &ChunkView<'_, ViewsXy<'_>>,
        first: usize,
        tris: &[[u32; 3]],
        bins: &mut Bins,
        tmp: &mut Vec<Setup>
    ) -> () {
        if view.gather {
            setup_chunk_body::<_, true>(view, first, tris, bins, tmp)
        } else {
            setup_chunk_body::<_, false>(view, first, tris, bins, tmp)
        }
    }
}

#[inline(always)]
fn setup_chunk_body<C: Corners, const GATHER: bool>(
    view: &ChunkView<'_, C>,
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
        xy: v,
        live,
        tiling,
        stride,
        cull,
        ..
    } = *view;
    tmp.clear();
    bins.tmp_refs.clear();
    let mut frags = FragOut {
        buf: &mut bins.tmp_frags,
        n: 0,
    };
    let vkey = &verts.key[..];
    let live_block = |bi: usize| live.is_none_or(|(m, bit)| m[bi] & bit != 0);
    let mut survivors = Survivors::new();
    if v.count() != 0 {
        let blocks = tris.chunks(BOX_LANES);
        for (bi, block) in blocks.enumerate() {
            // The vertices of the block after next (their cache misses overlap this block's
            // work): corners 0 and 2 of each triangle, corner 1 sharing a line with one of them
            // often enough that its prefetch cost more than it hid. Dead ends: all three
            // corners, slower on the Bunny and the Dragon alike; one (corner 0 or 1), or two
            // of every other triangle, within noise; no prefetch, no faster where the corners
            // fit the L2 cache (the Bunny's) and slower on the Dragon.
            if let Some(next) = tris.get((bi + 2) * BOX_LANES..(bi + 3) * BOX_LANES) {
                if live_block(bi + 2) {
                    for t in next {
                        prefetch(v.ptr(t[0] as usize));
                        prefetch(v.ptr(t[2] as usize));
                    }
                }
            }
            if !live_block(bi) {
                continue;
            }
            let base = first + bi * BOX_LANES;
            // In cluster order, judged in 3D first: deferred or dropped before its corners are
            // gathered. (Dead end: the chunk's clusters judged first and only the blocks left
            // prefetched and set up, through a list: the mesh-order path, which has no judge,
            // took more instructions.)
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
            let mut pad = [[0u32; 3]; BOX_LANES];
            let full = padded(block, &mut pad);
            let bb = box_lanes(frame, v, full, block.len());
            if bb.clipped == 0 {
                if bb.some == 0 {
                    // Every triangle culled: the usual block when triangles are much
                    // smaller than pixels, where running the kernel anyway costs the setup
                    // pass a quarter more instructions.
                    continue;
                }
                if src.defer {
                    if let Some(c) = deferred(&bb, vkey, full, base, src.outward) {
                        bins.tmp_refs.push(c);
                        continue;
                    }
                }
            }
            let index = |l: usize| src.index(base + l);
            // Per view, as two loops (`GATHER`). Dead end: chosen per block (gathered up to 4
            // or 8 survivors, the kernel on the block as it is above), or per view by a branch
            // in one loop, both ways ran slower than either loop alone.
            if !GATHER {
                if bb.some != 0 {
                    let out = (&mut frags, &mut *tmp);
                    cover_block(frame, tiling, stride, vkey, &bb, full, index, out);
                }
            } else {
                let mut m = bb.some;
                while m != 0 {
                    let l = m.trailing_zeros() as usize;
                    m &= m - 1;
                    survivors.push(&bb, l, full[l], index(l));
                    if survivors.n == BOX_LANES {
                        survivors.cover(frame, tiling, stride, vkey, &mut frags, tmp);
                    }
                }
            }
            let mut m = bb.clipped;
            while m != 0 {
                let l = m.trailing_zeros() as usize;
                m &= m - 1;
                let corners = full[l].map(|k| to_camera(pose, src.positions[k as usize]));
                let poly = clip_triangle(frame, corners);
                let mut snapped = [([0i32; 2], 0f64); MAX_POLY];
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
    if survivors.n != 0 {
        survivors.cover(frame, tiling, stride, vkey, &mut frags, tmp);
    }
    let n = frags.n;
    bin_fragments(bins, n, tiling);
    bin_setups(bins, tmp, tiling);
    bin_refs(bins, tiling);
}

/// The unclipped survivors of the box pass that are not deferred, gathered from block to
/// block into one block of up to [`BOX_LANES`] lanes for the kernel ([`block_cover`]), which
/// then runs once per [`BOX_LANES`] survivors rather than once per block with a survivor (on
/// dense meshes most blocks have one or two). The setups and fragments are those of the
/// blocks they come from, in another order, which the z-test does not see (see
/// [`super::bin::Bins`]). Dead ends: a block's survivors compressed into the lanes at once
/// (an AVX-512 compress per array) rather than one by one: no faster on the Dragon at 256² or
/// the Bunny at 64²; compressed into arrays for the whole chunk, the kernel run over them
/// after the box pass: slower.
struct Survivors {
    /// Lanes `0..n` (in `some`, and in `small` where small); the other lanes hold earlier
    /// survivors or zeros, whose results are not used.
    bb: BoxBlock,
    /// The corners' vertices and the mesh index of each lane's triangle.
    corners: [[u32; 3]; BOX_LANES],
    index: [u32; BOX_LANES],
    n: usize,
}

impl Survivors {
    fn new() -> Survivors {
        let lanes = [0i32; BOX_LANES];
        Survivors {
            bb: BoxBlock {
                clipped: 0,
                some: 0,
                small: 0,
                u0: lanes,
                u1: lanes,
                v0: lanes,
                v1: lanes,
                x: [lanes; 3],
                y: [lanes; 3],
            },
            corners: [[0; 3]; BOX_LANES],
            index: [0; BOX_LANES],
            n: 0,
        }
    }

    /// Lane `l` of `bb` (some, unclipped) as the next lane, `n < BOX_LANES`.
    #[inline(always)]
    fn push(&mut self, bb: &BoxBlock, l: usize, corners: [u32; 3], index: u32) {
        let n = self.n & (BOX_LANES - 1);
        let d = &mut self.bb;
        (d.u0[n], d.u1[n], d.v0[n], d.v1[n]) = (bb.u0[l], bb.u1[l], bb.v0[l], bb.v1[l]);
        for c in 0..3 {
            d.x[c][n] = bb.x[c][l];
            d.y[c][n] = bb.y[c][l];
        }
        d.some |= 1 << n;
        d.small |= ((bb.small >> l) & 1) << n;
        self.corners[n] = corners;
        self.index[n] = index;
        self.n += 1;
    }

    /// The kernel over the gathered lanes (see [`cover_block`]); then empty.
    #[inline(always)]
    fn cover(
        &mut self,
        frame: &Frame,
        tiling: Tiling,
        stride: u32,
        vkey: &[f64],
        frags: &mut FragOut,
        tmp: &mut Vec<Setup>,
    ) {
        let index = |l: usize| self.index[l];
        let out = (frags, tmp);
        cover_block(
            frame,
            tiling,
            stride,
            vkey,
            &self.bb,
            &self.corners,
            index,
            out,
        );
        self.n = 0;
        self.bb.some = 0;
        self.bb.small = 0;
    }
}

/// The kernel ([`block_cover`]) over the `some` lanes of `bb` (unclipped; `corners` their
/// vertices, `index(l)` lane `l`'s mesh index): the small ones' fragments into `out.0`, the
/// large ones' setups into `out.1`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn cover_block(
    frame: &Frame,
    tiling: Tiling,
    stride: u32,
    vkey: &[f64],
    bb: &BoxBlock,
    corners: &[[u32; 3]; BOX_LANES],
    index: impl Fn(usize) -> u32,
    (frags, tmp): (&mut FragOut, &mut Vec<Setup>),
) {
    let cover = block_cover(frame, bb);
    // Dead ends: prefetching the survivors' corner keys before the kernel (to hide their misses
    // behind it) made every view slower, most survivors making no fragment; prefetching those
    // of the lanes the kernel finds emitting and emitting the block before meanwhile (a
    // pipeline one kernel deep) was no faster.
    let keys = |l: usize, neg: bool| orient(corners[l].map(|k| vkey[k as usize]), neg);
    // Small and large triangles in separate loops, not a branch per triangle (a fifth of the
    // Dragon's survivors at 1024² are large, in no order).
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
}
