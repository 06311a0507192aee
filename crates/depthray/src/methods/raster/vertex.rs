//! The vertex transform of `raster`: every vertex of the mesh moved to camera space, tested
//! against the clipping planes and snapped to the fixed-point frame, once per view.

use rayon::prelude::*;

use super::frame::{round_ne, to_i32, Frame};
use crate::camera::{Pose, Projection};
use crate::geom::{DVec3, Vec3};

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
/// with one 64-bit gather lane (as `[i32; 2]`, LLVM gathered `x` and `y` separately, twice
/// the gathers). Dead end: clamping the indices as `u32` rather than `usize` made LLVM drop
/// the gathers for scalar loads, no faster.
#[inline(always)]
pub fn pack_xy(x: i32, y: i32) -> u64 {
    x as u32 as u64 | (y as u32 as u64) << 32
}

/// The `(x, y)` of [`pack_xy`].
#[inline(always)]
pub fn unpack_xy(p: u64) -> (i32, i32) {
    (p as u32 as i32, (p >> 32) as u32 as i32)
}

/// Where the box pass reads a view's snapped corners: its own [`Vertices::xy`], or one lane
/// of the positions of several views interleaved vertex by vertex ([`ViewsXy`]). Generic, so
/// that each form compiles to its own gathers.
pub trait Corners: Copy + Sync {
    /// Vertices.
    fn count(self) -> usize;
    /// Vertex `k`'s snapped `(x, y)`, `k < count()`.
    fn xy(self, k: usize) -> (i32, i32);
    /// Where vertex `k`'s position is (for a prefetch; any `k`).
    fn ptr(self, k: usize) -> *const u8;
}

impl Corners for &[u64] {
    #[inline(always)]
    fn count(self) -> usize {
        self.len()
    }
    #[inline(always)]
    fn xy(self, k: usize) -> (i32, i32) {
        unpack_xy(self[k])
    }
    #[inline(always)]
    fn ptr(self, k: usize) -> *const u8 {
        self.as_ptr().wrapping_add(k) as *const u8
    }
}

/// Views whose vertices one pass of [`transform_views`] interleaves (one 64-byte line per
/// vertex).
pub const VIEWS: usize = 8;
const _: () = assert!(VIEWS <= 8 && VIEWS.is_power_of_two()); // one `u8` mask of views

/// Snapped positions of [`VIEWS`] views of one vertex ([`pack_xy`], as in [`Vertices::xy`]:
/// one 64-bit gather lane per corner in the box pass; `x` and `y` in separate lanes took
/// twice the gathers).
pub type ViewsVertex = [u64; VIEWS];

/// One view (`lane`) of interleaved positions.
#[derive(Clone, Copy)]
pub struct ViewsXy<'a> {
    pub xy: &'a [ViewsVertex],
    pub lane: usize,
}

impl Corners for ViewsXy<'_> {
    #[inline(always)]
    fn count(self) -> usize {
        self.xy.len()
    }
    #[inline(always)]
    fn xy(self, k: usize) -> (i32, i32) {
        unpack_xy(self.xy[k][self.lane & (VIEWS - 1)])
    }
    #[inline(always)]
    fn ptr(self, k: usize) -> *const u8 {
        self.xy.as_ptr().wrapping_add(k) as *const u8
    }
}

/// Every vertex of `positions` in each of up to [`VIEWS`] views (`frames[j]`, `poses[j]`):
/// the snapped positions interleaved into `xy` (lanes past the last view repeat view 0),
/// the depth keys into `keys[j]`; each bit for bit what [`transform_vertices`] gives. The
/// positions are read once for all the views, and a block of vertices is written for every
/// view before the next is read.
pub fn transform_views(
    frames: &[Frame],
    poses: &[Pose],
    positions: &[[f32; 3]],
    xy: &mut Vec<ViewsVertex>,
    keys: &mut [&mut Vec<f64>],
) {
    let n = positions.len();
    xy.resize(n, [0; VIEWS]);
    let chunks = n.div_ceil(VERTEX_CHUNK);
    let mut cols: Vec<Vec<&mut [f64]>> = (0..chunks).map(|_| Vec::new()).collect();
    for k in keys.iter_mut() {
        k.resize(n, 0.0);
        for (c, part) in k.chunks_mut(VERTEX_CHUNK).enumerate() {
            cols[c].push(part);
        }
    }
    xy.par_chunks_mut(VERTEX_CHUNK)
        .zip(positions.par_chunks(VERTEX_CHUNK))
        .zip(cols.into_par_iter())
        .for_each(|((out, pos), mut keys)| {
            transform_views_chunk(frames, poses, pos, out, &mut keys)
        });
}

crate::simd_dispatch! {
    /// [`transform_views`] on one chunk, compiled per SIMD level (the operations of
    /// [`transform_chunk`]). Dead end: its full blocks apart from the tail, as in
    /// [`transform_lanes`] (through a function returning a block's arrays, or a closure called
    /// with a constant length), made the pass of several views slower, not faster.
    fn transform_views_chunk(
        frames: &[Frame],
        poses: &[Pose],
        pos: &[[f32; 3]],
        out: &mut [ViewsVertex],
        keys: &mut [&mut [f64]]
    ) -> () {
        const L: usize = VERTEX_LANES;
        let n = pos.len();
        let mut i = 0;
        while i < n {
            let m = L.min(n - i);
            let p = load_lanes(&pos[i..i + m]);
            let mut block = [[0u64; VIEWS]; L];
            for (j, key) in keys.iter_mut().enumerate() {
                let (oxy, okey) = match frames[j].projection {
                    Projection::Perspective => snap_lanes::<true>(&frames[j], &poses[j], &p),
                    Projection::Orthographic => snap_lanes::<false>(&frames[j], &poses[j], &p),
                };
                for l in 0..L {
                    block[l][j] = oxy[l];
                }
                key[i..i + m].copy_from_slice(&okey[..m]);
            }
            for v in block.iter_mut() {
                for j in frames.len()..VIEWS {
                    v[j] = v[0];
                }
            }
            out[i..i + m].copy_from_slice(&block[..m]);
            i += m;
        }
    }
}

/// A camera-space vertex, computed the same way on both paths (bit-identical inputs to
/// [`Frame::snap`]).
#[inline(always)]
pub fn to_camera(pose: &Pose, p: [f32; 3]) -> DVec3 {
    pose.camera_from_world(Vec3::from_array(p).as_f64())
}

pub(super) const VERTEX_CHUNK: usize = 1 << 14;
/// Vertices per block of the transform kernel (lane arrays, auto-vectorised).
pub(super) const VERTEX_LANES: usize = 8;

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
    pub(super) fn transform_chunk(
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
pub(super) fn transform_lanes<const PERSPECTIVE: bool>(
    frame: &Frame,
    pose: &Pose,
    pos: &[[f32; 3]],
    out_xy: &mut [u64],
    out_key: &mut [f64],
) {
    pub(super) const L: usize = VERTEX_LANES;
    // Full blocks as fixed-size arrays, the tail apart: with one loop for both, LLVM merged
    // the two copies of a block's keys into one `memcpy` call of variable length.
    let full = pos.len() / L * L;
    let blocks = (pos[..full].chunks_exact(L))
        .zip(out_xy[..full].chunks_exact_mut(L))
        .zip(out_key[..full].chunks_exact_mut(L));
    for ((p, xy), key) in blocks {
        let (oxy, okey) = snap_lanes::<PERSPECTIVE>(frame, pose, &load_lanes(p));
        <&mut [u64; L]>::try_from(xy).unwrap().copy_from_slice(&oxy);
        <&mut [f64; L]>::try_from(key)
            .unwrap()
            .copy_from_slice(&okey);
    }
    if full < pos.len() {
        let m = pos.len() - full;
        let (oxy, okey) = snap_lanes::<PERSPECTIVE>(frame, pose, &load_lanes(&pos[full..]));
        out_xy[full..].copy_from_slice(&oxy[..m]);
        out_key[full..].copy_from_slice(&okey[..m]);
    }
}

/// Up to [`VERTEX_LANES`] positions as f64 lane arrays, `p[axis][lane]` (zeros past the
/// end). A full block is read as one fixed-size array, so that LLVM loads it contiguously and
/// shuffles it into lanes. Dead end: one loop for both cases compiled to masked gathers whose
/// lanes were scattered to the stack and read back, a store-forwarding stall that was the
/// largest single cost of the vertex pass.
#[inline(always)]
fn load_lanes(pos: &[[f32; 3]]) -> [[f64; VERTEX_LANES]; 3] {
    let mut p = [[0.0f64; VERTEX_LANES]; 3];
    match <&[[f32; 3]; VERTEX_LANES]>::try_from(pos) {
        Ok(full) => {
            for (l, q) in full.iter().enumerate() {
                for c in 0..3 {
                    p[c][l] = q[c] as f64;
                }
            }
        }
        Err(_) => {
            for (l, q) in pos.iter().enumerate() {
                for c in 0..3 {
                    p[c][l] = q[c] as f64;
                }
            }
        }
    }
    p
}

/// Vertices `p` (one block of [`VERTEX_LANES`]) snapped: positions ([`pack_xy`]) and keys.
#[inline(always)]
pub(super) fn snap_lanes<const PERSPECTIVE: bool>(
    frame: &Frame,
    pose: &Pose,
    p: &[[f64; VERTEX_LANES]; 3],
) -> ([u64; VERTEX_LANES], [f64; VERTEX_LANES]) {
    pub(super) const L: usize = VERTEX_LANES;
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
    let mut oxy = [0u64; L];
    let mut okey = [0.0f64; L];
    for l in 0..L {
        // `Pose::camera_from_world`: d = p - center, then dots with the axes.
        let d = [p[0][l] - c0.x, p[1][l] - c0.y, p[2][l] - c0.z];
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
        let sx = to_i32(round_ne((xs - ox) * one));
        let sy = to_i32(round_ne((ys - oy) * one));
        oxy[l] = pack_xy(if inside { sx } else { CLIPPED }, sy);
        okey[l] = k;
    }
    (oxy, okey)
}
