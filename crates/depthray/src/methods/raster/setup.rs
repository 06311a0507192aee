//! Per-view setup of `raster`: vertices snapped to the fixed-point frame, triangles culled,
//! clipped where needed, given oriented corners and a depth plane, and binned to tiles.

use rayon::prelude::*;

use super::clip::clip_triangle;
use super::frame::{round_ne, Frame};
use crate::camera::{Pose, Projection};
use crate::geom::{DVec3, Vec3};
use crate::mesh::Mesh;

/// `xy[i][0]` of a vertex outside some clipping plane: its triangles take the clipped path.
/// (A snapped coordinate is below 2^30 in magnitude, so it never equals this.)
pub const CLIPPED: i32 = i32::MIN;

/// Every vertex of the mesh in the fixed-point frame.
#[derive(Default)]
pub struct Vertices {
    /// Snapped screen position, or `[CLIPPED, 0]`.
    pub xy: Vec<[i32; 2]>,
    /// Depth key (see [`Frame::snap`]); unspecified for clipped vertices.
    pub key: Vec<f64>,
    /// The pixel centres around the vertex, for the early reject of [`setup_chunk`]:
    /// `[cu, fu, cv, fv]`, the first column (row) whose centre is at or right of (below) the
    /// vertex and the last at or left of (above) it, clamped to `[-1, W]` (`[-1, H]`). A
    /// triangle's box holds a centre iff `max(min cu, 0) <= min(max fu, W - 1)` and the same
    /// in v: the first and last centre of [`setup`] are monotone in the corner coordinate,
    /// so their min and max over the corners are attained at the box's corners. Clipped
    /// vertices, and every vertex of images wider or higher than [`MAX_CELL`], get
    /// [`ANY_CELL`], which never rejects.
    pub cell: Vec<[i16; 4]>,
}

/// Largest image side the `i16` cells of [`Vertices::cell`] serve.
pub const MAX_CELL: u32 = i16::MAX as u32 - 1;
/// A cell that never rejects a triangle.
pub const ANY_CELL: [i16; 4] = [i16::MIN, i16::MAX, i16::MIN, i16::MAX];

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
    let Vertices { xy, key, cell } = v;
    xy.resize(positions.len(), [0; 2]);
    key.resize(positions.len(), 0.0);
    cell.resize(positions.len(), ANY_CELL);
    xy.par_chunks_mut(VERTEX_CHUNK)
        .zip(key.par_chunks_mut(VERTEX_CHUNK))
        .zip(cell.par_chunks_mut(VERTEX_CHUNK))
        .zip(positions.par_chunks(VERTEX_CHUNK))
        .for_each(|(((xy, key), cell), pos)| transform_chunk(frame, pose, pos, xy, key, cell));
}

crate::simd_dispatch! {
    /// [`transform_vertices`] on one chunk, compiled per SIMD level: f64 operations in the
    /// order of [`to_camera`], [`Frame::inside`] and [`Frame::snap`], without FMA contraction,
    /// so every level gives the bits of the scalar per-vertex code.
    fn transform_chunk(
        frame: &Frame,
        pose: &Pose,
        pos: &[[f32; 3]],
        xy: &mut [[i32; 2]],
        key: &mut [f64],
        cell: &mut [[i16; 4]]
    ) -> () {
        match frame.projection {
            Projection::Perspective => transform_lanes::<true>(frame, pose, pos, xy, key, cell),
            Projection::Orthographic => transform_lanes::<false>(frame, pose, pos, xy, key, cell),
        }
    }
}

#[inline(always)]
fn transform_lanes<const PERSPECTIVE: bool>(
    frame: &Frame,
    pose: &Pose,
    pos: &[[f32; 3]],
    xy: &mut [[i32; 2]],
    key: &mut [f64],
    cell: &mut [[i16; 4]],
) {
    const L: usize = VERTEX_LANES;
    let n = pos.len();
    let cells = frame.width <= MAX_CELL && frame.height <= MAX_CELL;
    let (w, h) = (frame.width as i64, frame.height as i64);
    let (s, half, one) = (frame.sub_bits, frame.one / 2, frame.one as f64);
    let (ox, oy) = (frame.ox as f64, frame.oy as f64);
    let (c0, ax, ay, az) = (pose.center, pose.x_axis, pose.y_axis, pose.z_axis);
    let pl = frame.planes;
    let mut i = 0;
    while i < n {
        let m = L.min(n - i);
        let mut p = [[0.0f64; 3]; L];
        for l in 0..m {
            let q = pos[i + l];
            p[l] = [q[0] as f64, q[1] as f64, q[2] as f64];
        }
        let mut oxy = [[0i32; 2]; L];
        let mut okey = [0.0f64; L];
        let mut ocell = [ANY_CELL; L];
        for l in 0..L {
            // `Pose::camera_from_world`: d = p - center, then dots with the axes.
            let d = [p[l][0] - c0.x, p[l][1] - c0.y, p[l][2] - c0.z];
            let x = d[0] * ax.x + d[1] * ax.y + d[2] * ax.z;
            let y = d[0] * ay.x + d[1] * ay.y + d[2] * ay.z;
            let z = d[0] * az.x + d[1] * az.y + d[2] * az.z;
            // `Frame::inside`, without short-circuit.
            let mut inside = true;
            for q in &pl {
                inside &= q[0] * x + q[1] * y + q[2] * z + q[3] >= 0.0;
            }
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
            let (xi, yi) = (sx as i64, sy as i64);
            let cu = (frame.ox - ((half - xi) >> s)).clamp(-1, w);
            let fu = (frame.ox + ((xi - half) >> s)).clamp(-1, w);
            let cv = (frame.oy - ((half - yi) >> s)).clamp(-1, h);
            let fv = (frame.oy + ((yi - half) >> s)).clamp(-1, h);
            oxy[l] = if inside { [sx, sy] } else { [CLIPPED, 0] };
            okey[l] = k;
            ocell[l] = if inside && cells {
                [cu as i16, fu as i16, cv as i16, fv as i16]
            } else {
                ANY_CELL
            };
        }
        xy[i..i + m].copy_from_slice(&oxy[..m]);
        key[i..i + m].copy_from_slice(&okey[..m]);
        cell[i..i + m].copy_from_slice(&ocell[..m]);
        i += m;
    }
}

/// A triangle ready to rasterize: at least one pixel centre lies in its bounding box.
/// 64 bytes, one cache line: the raster pass streams these, and the setup pass writes one per
/// surviving triangle (most of the Dragon's at 1024²). Dead end: clamping interpolated keys to
/// the corner range cost 16 more bytes per setup and changed nothing measurable (at a covered
/// centre the f64 plane is a convex combination up to ~1e-9 of the key range, even for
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
}

/// Sets up a triangle, or `None` when its bounding box holds no sampled pixel centre (the
/// usual case for sub-pixel triangles) or its snapped area is zero (it can cover nothing but
/// centres on its own line; `naive` rejects `det == 0` too).
#[inline(always)]
pub fn setup(
    frame: &Frame,
    xy: [[i32; 2]; 3],
    key: [f64; 3],
    index: u32,
    stride: u32,
) -> Option<Setup> {
    let (mut s, k) = setup_shape(frame, xy, key, index, stride)?;
    set_plane(frame, &mut s, k);
    Some(s)
}

/// The part of [`setup`] before the depth plane: box, rejects and oriented corners (`plane`
/// left zero), and the keys in corner order for [`set_plane`].
#[inline(always)]
pub fn setup_shape(
    frame: &Frame,
    xy: [[i32; 2]; 3],
    key: [f64; 3],
    index: u32,
    stride: u32,
) -> Option<(Setup, [f64; 3])> {
    let s = frame.sub_bits;
    let half = frame.one / 2;
    let xs = xy.map(|p| p[0] as i64);
    let ys = xy.map(|p| p[1] as i64);
    let (xmin, xmax) = (xs[0].min(xs[1]).min(xs[2]), xs[0].max(xs[1]).max(xs[2]));
    let (ymin, ymax) = (ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]));
    // First and last centre in [min, max]: ceil and floor of (X - half) / one, by shifts.
    let u0 = (frame.ox - ((half - xmin) >> s)).max(0);
    let u1 = (frame.ox + ((xmax - half) >> s)).min(frame.width as i64 - 1);
    let v0 = (frame.oy - ((half - ymin) >> s)).max(0);
    let v1 = (frame.oy + ((ymax - half) >> s)).min(frame.height as i64 - 1);
    if u0 > u1 || v0 > v1 {
        return None;
    }
    // No sampled row (`row_stride`) in the box. The plane stays relative to the unrounded
    // v0, so keys do not depend on the stride.
    if stride > 1 && (v0 + stride as i64 - 1) / stride as i64 * stride as i64 > v1 {
        return None;
    }
    let area2 = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0]);
    if area2 == 0 {
        return None;
    }
    let (mut x, mut y, mut k) = (xy.map(|p| p[0]), xy.map(|p| p[1]), key);
    if area2 < 0 {
        x.swap(1, 2);
        y.swap(1, 2);
        k.swap(1, 2);
    }
    Some((
        Setup {
            x,
            y,
            plane: [0.0; 3],
            u0: u0 as u16,
            u1: u1 as u16,
            v0: v0 as u16,
            v1: v1 as u16,
            index,
        },
        k,
    ))
}

/// The depth plane of [`setup`] through the snapped corners, in pixels from the first centre.
#[inline(always)]
pub fn set_plane(frame: &Frame, s: &mut Setup, k: [f64; 3]) {
    let (x, y) = (s.x, s.y);
    let one = frame.one as f64;
    let (sx, sy) = (frame.sample_x(s.u0 as i64), frame.sample_y(s.v0 as i64));
    let dx = x.map(|c| (c as i64 - sx) as f64 / one);
    let dy = y.map(|c| (c as i64 - sy) as f64 / one);
    let (ex1, ey1, ex2, ey2) = (dx[1] - dx[0], dy[1] - dy[0], dx[2] - dx[0], dy[2] - dy[0]);
    let det = ex1 * ey2 - ey1 * ex2;
    let (k1, k2) = (k[1] - k[0], k[2] - k[0]);
    let a = (k1 * ey2 - ey1 * k2) / det;
    let b = (ex1 * k2 - k1 * ex2) / det;
    let c = k[0] - a * dx[0] - b * dy[0];
    s.plane = [c, a, b];
}

/// The set-up triangles of one chunk of the mesh, binned: tile `t` rasterizes
/// `setups[start[t]..start[t + 1]]`, in triangle order, then takes the fragments
/// `frags[frag_start[t]..frag_start[t + 1]]`. A triangle overlapping several tiles is copied
/// into each (most overlap one): the raster pass then streams through memory. A small
/// triangle (box of at most [`SMALL_CENTRES`] centres in one tile, most of them on dense
/// meshes) is rasterized in the setup pass instead, into fragments: 16 bytes per covered
/// centre (usually none or one) rather than a 64-byte setup copied twice. The z-test is a
/// minimum over (key, index) pairs, so the order of setups and fragments does not matter.
///
/// Dead end: binning indices into one `Vec<Setup>` instead of copies left the raster pass
/// waiting on a cache miss per triangle (half its time, by `perf annotate`).
#[derive(Default)]
pub struct Bins {
    pub start: Vec<u32>,
    pub setups: Vec<Setup>,
    pub frag_start: Vec<u32>,
    pub frags: Vec<Fragment>,
    /// Scratch of the counting sort.
    cursor: Vec<u32>,
    /// Fragments in triangle order before the counting sort (`local` holds tile and local).
    tmp_frags: Vec<Fragment>,
    /// Survivor masks of the early reject, one per [`REJECT_LANES`] triangles.
    mask: Vec<u16>,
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

/// Most pixel centres in the box of a triangle rasterized in the setup pass.
pub const SMALL_CENTRES: u32 = 4;
/// `TILE * TILE == 1 << TILE_PIXEL_BITS`.
pub const TILE_PIXEL_BITS: u32 = 10;
const _: () = assert!(TILE * TILE == 1 << TILE_PIXEL_BITS);
/// Triangles per block of the early reject (one `u16` survivor mask).
const REJECT_LANES: usize = 16;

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

crate::simd_dispatch! {
    /// The early reject of [`setup_chunk`] (see [`Vertices::cell`]), [`REJECT_LANES`]
    /// triangles at a time: bit `l` of `mask[j]` is set when triangle `16 j + l` may hold a
    /// pixel centre in its box (or has a clipped vertex).
    fn reject_chunk(cell: &[[i16; 4]], tris: &[[u32; 3]], w: i32, h: i32, mask: &mut Vec<u16>) -> () {
        const L: usize = REJECT_LANES;
        mask.clear();
        if cell.is_empty() {
            mask.resize(tris.len().div_ceil(L), 0);
            return;
        }
        // Indices clamped to the last vertex (a no-op on a valid mesh) so that the gathers
        // carry no bounds checks and vectorise.
        let last = cell.len() - 1;
        let blocks = tris.chunks_exact(L);
        let rest = blocks.remainder();
        for block in blocks {
            mask.push(reject_lanes(cell, last, block.try_into().unwrap(), w, h));
        }
        if !rest.is_empty() {
            let mut block = [[0u32; 3]; L];
            block[..rest.len()].copy_from_slice(rest);
            mask.push(reject_lanes(cell, last, &block, w, h) & ((1u16 << rest.len()) - 1));
        }
    }
}

/// One block of [`reject_chunk`]: the survivor mask of `block`.
#[inline(always)]
fn reject_lanes(
    cell: &[[i16; 4]],
    last: usize,
    block: &[[u32; 3]; REJECT_LANES],
    w: i32,
    h: i32,
) -> u16 {
    const L: usize = REJECT_LANES;
    let (mut lu, mut hu, mut lv, mut hv) = ([0i32; L], [0i32; L], [0i32; L], [0i32; L]);
    for l in 0..L {
        let c = block[l].map(|k| cell[(k as usize).min(last)]);
        lu[l] = c[0][0].min(c[1][0]).min(c[2][0]) as i32;
        hu[l] = c[0][1].max(c[1][1]).max(c[2][1]) as i32;
        lv[l] = c[0][2].min(c[1][2]).min(c[2][2]) as i32;
        hv[l] = c[0][3].max(c[1][3]).max(c[2][3]) as i32;
    }
    let mut m = 0u16;
    for l in 0..L {
        let keep = (lu[l].max(0) <= hu[l].min(w - 1)) & (lv[l].max(0) <= hv[l].min(h - 1));
        m |= (keep as u16) << l;
    }
    m
}

/// Sets up and bins triangles `first..first + tris.len()` of `mesh` into `bins`, reusing its
/// buffers (`tmp` holds the survivors in triangle order before the counting sort).
#[allow(clippy::too_many_arguments)]
pub fn setup_chunk(
    frame: &Frame,
    pose: &Pose,
    mesh: &Mesh,
    verts: &Vertices,
    first: usize,
    tris: &[[u32; 3]],
    tiling: Tiling,
    stride: u32,
    bins: &mut Bins,
    tmp: &mut Vec<Setup>,
) {
    tmp.clear();
    bins.tmp_frags.clear();
    let mut mask = std::mem::take(&mut bins.mask);
    // The early reject pays when most triangles are sub-pixel (fewer pixels than
    // triangles); otherwise most survive it and it only adds a pass of gathers (measured:
    // Dragon at 1024² setup 1.5-2x slower with it, at 256² 20-30% faster).
    if (frame.width as usize * frame.height as usize) < mesh.num_triangles() {
        reject_chunk(
            &verts.cell,
            tris,
            frame.width as i32,
            frame.height as i32,
            &mut mask,
        );
    } else {
        mask.clear();
        mask.resize(tris.len().div_ceil(REJECT_LANES), u16::MAX);
        if tris.len() % REJECT_LANES != 0 {
            *mask.last_mut().unwrap() = (1u16 << (tris.len() % REJECT_LANES)) - 1;
        }
    }
    // A kept triangle (depth plane not yet set, `k` its keys in corner order): small ones
    // become fragments at once, the plane computed only when a centre is covered (most
    // survivors of the reject cover none); the others go to the bins.
    let keep = |mut s: Setup, k: [f64; 3], tmp: &mut Vec<Setup>, frags: &mut Vec<Fragment>| {
        let tl = TILE as u16;
        let (tx, ty) = (s.u0 / tl, s.v0 / tl);
        let centres = (s.u1 - s.u0 + 1) as u32 * (s.v1 - s.v0 + 1) as u32;
        if centres <= SMALL_CENTRES && s.u1 / tl == tx && s.v1 / tl == ty {
            // Edge functions evaluated at each centre directly, exactly the integers that
            // `raster` reaches incrementally; keys in `raster`'s order of operations.
            let (x, y) = (s.x.map(|c| c as i64), s.y.map(|c| c as i64));
            let mut edge = [(0i64, 0i64, 0i64, 0i64, 0i64); 3];
            for (k, e) in edge.iter_mut().enumerate() {
                let (a, b) = (k, (k + 1) % 3);
                let (dx, dy) = (x[b] - x[a], y[b] - y[a]);
                let bias = if dy < 0 || (dy == 0 && dx > 0) { 0 } else { -1 };
                *e = (dx, dy, x[a], y[a], bias);
            }
            let mut hit = [false; SMALL_CENTRES as usize];
            let mut any = false;
            let mut n = 0;
            for v in s.v0..=s.v1 {
                for u in s.u0..=s.u1 {
                    let (px, py) = (frame.sample_x(u as i64), frame.sample_y(v as i64));
                    let mut e_or = 0i64;
                    for &(dx, dy, xa, ya, bias) in &edge {
                        e_or |= dx * (py - ya) - dy * (px - xa) + bias;
                    }
                    let h = e_or >= 0 && v as u32 % stride == 0;
                    hit[n] = h;
                    any |= h;
                    n += 1;
                }
            }
            if any {
                set_plane(frame, &mut s, k);
                let tile = ty as u32 * tiling.tiles_x as u32 + tx as u32;
                let [c, a, b] = s.plane;
                let mut n = 0;
                for v in s.v0..=s.v1 {
                    let row_key = c + b * (v - s.v0) as f64;
                    for u in s.u0..=s.u1 {
                        if hit[n] {
                            let local =
                                (v as u32 % TILE as u32) * TILE as u32 + u as u32 % TILE as u32;
                            frags.push(Fragment {
                                key: row_key + a * (u - s.u0) as f64,
                                index: s.index,
                                local: (tile << TILE_PIXEL_BITS) | local,
                            });
                        }
                        n += 1;
                    }
                }
            }
        } else {
            set_plane(frame, &mut s, k);
            tmp.push(s);
        }
    };
    for (b, &m) in mask.iter().enumerate() {
        let mut m = m;
        while m != 0 {
            let j = b * REJECT_LANES + m.trailing_zeros() as usize;
            m &= m - 1;
            let t = &tris[j];
            let index = (first + j) as u32;
            let xy = t.map(|k| verts.xy[k as usize]);
            if xy.iter().any(|p| p[0] == CLIPPED) {
                let corners = t.map(|k| to_camera(pose, mesh.positions()[k as usize]));
                let poly = clip_triangle(frame, corners);
                let mut snapped = [([0i32; 2], 0f64); super::clip::MAX_POLY];
                for (s, p) in snapped.iter_mut().zip(&poly.p[..poly.len]) {
                    *s = frame.snap(*p);
                }
                for i in 1..poly.len.saturating_sub(1) {
                    let (a, b, c) = (snapped[0], snapped[i], snapped[i + 1]);
                    let (xy, key) = ([a.0, b.0, c.0], [a.1, b.1, c.1]);
                    if let Some((s, k)) = setup_shape(frame, xy, key, index, stride) {
                        keep(s, k, tmp, &mut bins.tmp_frags);
                    }
                }
                continue;
            }
            let key = t.map(|k| verts.key[k as usize]);
            if let Some((s, k)) = setup_shape(frame, xy, key, index, stride) {
                keep(s, k, tmp, &mut bins.tmp_frags);
            }
        }
    }
    bins.mask = mask;
    // Fragments by tile (counting sort).
    let fs = &mut bins.frag_start;
    fs.clear();
    fs.resize(tiling.count() + 1, 0);
    for f in &bins.tmp_frags {
        fs[(f.local >> TILE_PIXEL_BITS) as usize + 1] += 1;
    }
    for t in 0..tiling.count() {
        fs[t + 1] += fs[t];
    }
    bins.cursor.clear();
    bins.cursor.extend_from_slice(&fs[..tiling.count()]);
    bins.frags.clear();
    bins.frags.resize(
        bins.tmp_frags.len(),
        Fragment {
            key: 0.0,
            index: 0,
            local: 0,
        },
    );
    let pixel_mask = (1u32 << TILE_PIXEL_BITS) - 1;
    for f in &bins.tmp_frags {
        let t = (f.local >> TILE_PIXEL_BITS) as usize;
        bins.frags[bins.cursor[t] as usize] = Fragment {
            local: f.local & pixel_mask,
            ..*f
        };
        bins.cursor[t] += 1;
    }
    // Counting sort by tile.
    let tl = TILE;
    let start = &mut bins.start;
    start.clear();
    start.resize(tiling.count() + 1, 0);
    let tiles_of = |s: &Setup| {
        let (tx0, tx1) = (s.u0 as usize / tl, s.u1 as usize / tl);
        let (ty0, ty1) = (s.v0 as usize / tl, s.v1 as usize / tl);
        (ty0..=ty1).flat_map(move |ty| (tx0..=tx1).map(move |tx| ty * tiling.tiles_x + tx))
    };
    for s in tmp.iter() {
        for t in tiles_of(s) {
            start[t + 1] += 1;
        }
    }
    for t in 0..tiling.count() {
        start[t + 1] += start[t];
    }
    let total = start[tiling.count()] as usize;
    bins.cursor.clear();
    bins.cursor.extend_from_slice(&start[..tiling.count()]);
    bins.setups.clear();
    // Fill with copies of the first setup, then overwrite every slot.
    if let Some(first) = tmp.first() {
        bins.setups.resize(total, *first);
    }
    for s in tmp.iter() {
        for t in tiles_of(s) {
            bins.setups[bins.cursor[t] as usize] = *s;
            bins.cursor[t] += 1;
        }
    }
}
