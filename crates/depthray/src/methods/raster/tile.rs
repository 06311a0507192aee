//! The inner loop of `raster`: one set-up triangle over the pixel centres of one tile.
//!
//! Coverage by integer edge functions, Pineda, "A Parallel Algorithm for Polygon
//! Rasterization", SIGGRAPH 1988: `E_ab(p) = (b.x - a.x)(p.y - a.y) - (b.y - a.y)(p.x - a.x)`,
//! stepped incrementally from pixel to pixel (additions only, exact in `i64`).
//!
//! Fill rule: the top-left rule of Direct3D 10 (and of OpenGL implementations; see the D3D11
//! functional spec, "Triangle Rasterization Rules"): a centre exactly on an edge is covered
//! only if the edge is a *left* edge (the interior lies to its right, +x) or a *top* edge
//! (horizontal, interior below, +y in the y-down frame). With the inward normal
//! `n = (-dy, dx)` of edge `a -> b`: top-left iff `n.x > 0 || (n.x == 0 && n.y > 0)`. That is
//! the sign of `E` at the centre moved by an infinitesimal `(d, d^2)`, so the two triangles
//! sharing an edge, and the fan around a shared vertex, cover a centre on it exactly once.
//! Implemented as a bias of -1 on the other edges: covered iff `E + bias >= 0` for all three.

use super::frame::Frame;
use super::setup::{Setup, TILE};

/// What the rasterizer does with a covered pixel centre.
pub trait Sink {
    /// Pixel `local` of the tile (row-major, tile-sized rows) is covered by triangle `index`
    /// with depth key `key` (smaller is nearer).
    fn fragment(&mut self, local: usize, key: f64, index: u32);
}

/// The z-buffer: nearest key, ties to the lower triangle index (the shared tie rule).
pub struct ZSink<'a> {
    pub key: &'a mut [f64],
    pub id: &'a mut [u32],
}

impl Sink for ZSink<'_> {
    #[inline(always)]
    fn fragment(&mut self, local: usize, key: f64, index: u32) {
        let (k, i) = (&mut self.key[local], &mut self.id[local]);
        if key < *k || (key == *k && index < *i) {
            *k = key;
            *i = index;
        }
    }
}

/// Test instrumentation: how many triangles cover each pixel centre.
pub struct CountSink<'a> {
    pub count: &'a mut [u32],
}

impl Sink for CountSink<'_> {
    #[inline(always)]
    fn fragment(&mut self, local: usize, _key: f64, _index: u32) {
        self.count[local] += 1;
    }
}

/// A tile: pixel columns `u0..u1`, rows `v0..v1`, local rows [`TILE`] pixels wide.
#[derive(Clone, Copy, Debug)]
pub struct TileRect {
    pub u0: i64,
    pub u1: i64,
    pub v0: i64,
    pub v1: i64,
}

/// Rasterizes `s` over the rows `v % stride == 0` of tile `r`.
#[inline(always)]
pub fn raster<S: Sink>(frame: &Frame, s: &Setup, r: &TileRect, stride: u32, sink: &mut S) {
    let st = stride as i64;
    let ua = (s.u0 as i64).max(r.u0);
    let ub = (s.u1 as i64 + 1).min(r.u1);
    let va = (s.v0 as i64).max(r.v0);
    let va = (va + st - 1) / st * st;
    let vb = (s.v1 as i64 + 1).min(r.v1);
    if ua >= ub || va >= vb {
        return;
    }
    let (x, y) = (s.x.map(|c| c as i64), s.y.map(|c| c as i64));
    let (px, py) = (frame.sample_x(ua), frame.sample_y(va));
    let one = frame.one;
    let mut e_row = [0i64; 3];
    let mut step_u = [0i64; 3];
    let mut step_v = [0i64; 3];
    for k in 0..3 {
        let (a, b) = (k, (k + 1) % 3);
        let (dx, dy) = (x[b] - x[a], y[b] - y[a]);
        let bias = if dy < 0 || (dy == 0 && dx > 0) { 0 } else { -1 };
        e_row[k] = dx * (py - y[a]) - dy * (px - x[a]) + bias;
        step_u[k] = -dy * one;
        step_v[k] = dx * one * st;
    }
    let [c, a, b] = s.plane;
    let (su0, sv0) = (s.u0 as i64, s.v0 as i64);
    let mut v = va;
    while v < vb {
        let row_key = c + b * (v - sv0) as f64;
        let row = (v - r.v0) as usize * TILE;
        let mut e = e_row;
        for u in ua..ub {
            if (e[0] | e[1] | e[2]) >= 0 {
                let key = row_key + a * (u - su0) as f64;
                sink.fragment(row + (u - r.u0) as usize, key, s.index);
            }
            for k in 0..3 {
                e[k] += step_u[k];
            }
        }
        for k in 0..3 {
            e_row[k] += step_v[k];
        }
        v += st;
    }
}
