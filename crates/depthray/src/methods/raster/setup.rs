//! Per-view setup of `raster`: vertices snapped to the fixed-point frame, triangles culled,
//! clipped where needed, given oriented corners and a depth plane, and binned to tiles.

use rayon::prelude::*;

use super::clip::clip_triangle;
use super::frame::Frame;
use crate::camera::Pose;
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
}

/// A camera-space vertex, computed the same way on both paths (bit-identical inputs to
/// [`Frame::snap`]).
#[inline(always)]
pub fn to_camera(pose: &Pose, p: [f32; 3]) -> DVec3 {
    pose.camera_from_world(Vec3::from_array(p).as_f64())
}

const VERTEX_CHUNK: usize = 1 << 14;

/// Fills `v` (its buffers reused across views) with every vertex of `positions`.
pub fn transform_vertices(frame: &Frame, pose: &Pose, positions: &[[f32; 3]], v: &mut Vertices) {
    let Vertices { xy, key } = v;
    xy.resize(positions.len(), [0; 2]);
    key.resize(positions.len(), 0.0);
    xy.par_chunks_mut(VERTEX_CHUNK)
        .zip(key.par_chunks_mut(VERTEX_CHUNK))
        .zip(positions.par_chunks(VERTEX_CHUNK))
        .for_each(|((xy, key), pos)| {
            for ((xy, key), p) in xy.iter_mut().zip(key.iter_mut()).zip(pos) {
                let c = to_camera(pose, *p);
                if frame.inside(c) {
                    (*xy, *key) = frame.snap(c);
                } else {
                    *xy = [CLIPPED, 0];
                }
            }
        });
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
    // The depth plane through the snapped corners, in pixels from the first centre.
    let one = frame.one as f64;
    let (sx, sy) = (frame.sample_x(u0), frame.sample_y(v0));
    let dx = x.map(|c| (c as i64 - sx) as f64 / one);
    let dy = y.map(|c| (c as i64 - sy) as f64 / one);
    let (ex1, ey1, ex2, ey2) = (dx[1] - dx[0], dy[1] - dy[0], dx[2] - dx[0], dy[2] - dy[0]);
    let det = ex1 * ey2 - ey1 * ex2;
    let (k1, k2) = (k[1] - k[0], k[2] - k[0]);
    let a = (k1 * ey2 - ey1 * k2) / det;
    let b = (ex1 * k2 - k1 * ex2) / det;
    let c = k[0] - a * dx[0] - b * dy[0];
    Some(Setup {
        x,
        y,
        plane: [c, a, b],
        u0: u0 as u16,
        u1: u1 as u16,
        v0: v0 as u16,
        v1: v1 as u16,
        index,
    })
}

/// The set-up triangles of one chunk of the mesh, binned: tile `t` rasterizes
/// `setups[start[t]..start[t + 1]]`, in triangle order. A triangle overlapping several tiles
/// is copied into each (most overlap one): the raster pass then streams through memory.
///
/// Dead end: binning indices into one `Vec<Setup>` instead of copies left the raster pass
/// waiting on a cache miss per triangle (half its time, by `perf annotate`).
#[derive(Default)]
pub struct Bins {
    pub start: Vec<u32>,
    pub setups: Vec<Setup>,
    /// Scratch of the counting sort.
    cursor: Vec<u32>,
}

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
    for (j, t) in tris.iter().enumerate() {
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
                if let Some(s) = setup(frame, [a.0, b.0, c.0], [a.1, b.1, c.1], index, stride) {
                    tmp.push(s);
                }
            }
            continue;
        }
        let key = t.map(|k| verts.key[k as usize]);
        if let Some(s) = setup(frame, xy, key, index, stride) {
            tmp.push(s);
        }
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
