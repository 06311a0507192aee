//! The `raster` renderer: setup, then tiles in parallel, each rasterized into a z-buffer
//! that stays in L1 and resolved at once: the depth written is that of the shared ray–triangle
//! test of the winner.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;

use super::frame::Frame;
use super::resolve::{resolve_tile_body, ImageOut, Resolve};
use super::setup::{
    setup_chunk, transform_vertices, Bins, ChunkView, Setup, Tiling, Vertices, TILE,
};
use super::tile::{raster, CountSink, Sink, TileRect, ZSink, SLACK};
use crate::camera::Camera;
use crate::image::DepthImage;
use crate::mesh::{BoundingSphere, Mesh};
use crate::methods::{Method, RenderOptions, Rendered, Renderer};
use crate::stats::Stats;

/// Triangles per setup chunk (a rayon task; each chunk bins its own survivors).
const TRI_CHUNK: usize = 1 << 14;
/// Near plane, as a fraction of the farthest the mesh can be from the camera.
const Z_NEAR_REL: f64 = 1e-6;

pub struct Raster {
    mesh: Arc<Mesh>,
    sphere: Option<BoundingSphere>,
    /// Buffers reused from view to view (one per concurrent render). Dead end: allocating
    /// them per view cost a page fault per 4 KiB of fresh memory — tens of MB of setups per
    /// Dragon view at 1024², a large share of the render.
    scratch: Mutex<Vec<Scratch>>,
}

/// Per-view buffers, kept between renders.
#[derive(Default)]
struct Scratch {
    verts: Vertices,
    bins: Vec<Bins>,
    tmp: Vec<Vec<Setup>>,
}

/// One view, set up and binned.
struct Prepared<'a> {
    frame: Frame,
    tiling: Tiling,
    bins: &'a [Bins],
}

impl Raster {
    pub fn new(mesh: Arc<Mesh>) -> Raster {
        let sphere = mesh.bounding_sphere();
        Raster {
            mesh,
            sphere,
            scratch: Mutex::new(Vec::new()),
        }
    }

    fn take_scratch(&self) -> Scratch {
        self.scratch
            .lock()
            .map(|mut s| s.pop())
            .ok()
            .flatten()
            .unwrap_or_default()
    }

    fn give_scratch(&self, s: Scratch) {
        if let Ok(mut pool) = self.scratch.lock() {
            pool.push(s);
        }
    }

    fn prepare<'a>(
        &self,
        camera: &Camera,
        stride: u32,
        verts: &mut Vertices,
        bins: &'a mut Vec<Bins>,
        tmp: &mut Vec<Vec<Setup>>,
    ) -> Prepared<'a> {
        let z_near = match self.sphere {
            Some(s) => {
                let far = (camera.pose.center - s.center).length() + s.radius;
                (Z_NEAR_REL * far).max(f64::MIN_POSITIVE)
            }
            None => 1.0,
        };
        let frame = Frame::new(camera, z_near);
        let tiling = Tiling::new(camera.width, camera.height);
        transform_vertices(&frame, &camera.pose, self.mesh.positions(), verts);
        let view = ChunkView {
            frame: &frame,
            pose: &camera.pose,
            mesh: &self.mesh,
            verts,
            tiling,
            stride,
        };
        let chunks = self.mesh.num_triangles().div_ceil(TRI_CHUNK);
        bins.resize_with(chunks, Default::default);
        tmp.resize_with(chunks, Vec::new);
        self.mesh
            .triangles()
            .par_chunks(TRI_CHUNK)
            .zip(bins.par_iter_mut())
            .zip(tmp.par_iter_mut())
            .enumerate()
            .for_each(|(c, ((tris, bin), tmp))| setup_chunk(&view, c * TRI_CHUNK, tris, bin, tmp));
        let bins = &bins[..chunks];
        Prepared {
            frame,
            tiling,
            bins,
        }
    }
}

/// One thread's tile z-buffer, and the resolve's list of covered pixels.
struct TileBuf {
    key: Vec<f64>,
    id: Vec<u32>,
    list: Vec<u16>,
}

impl TileBuf {
    fn new() -> TileBuf {
        TileBuf {
            key: vec![f64::INFINITY; TILE * TILE + SLACK],
            id: vec![u32::MAX; TILE * TILE + SLACK],
            list: vec![0; TILE * TILE],
        }
    }

    fn clear(&mut self) {
        self.key.fill(f64::INFINITY);
        self.id.fill(u32::MAX);
    }
}

impl Prepared<'_> {
    fn rect(&self, t: usize) -> TileRect {
        let tl = TILE;
        let (tx, ty) = (t % self.tiling.tiles_x, t / self.tiling.tiles_x);
        TileRect {
            u0: (tx * tl) as i64,
            u1: ((tx + 1) * tl).min(self.frame.width as usize) as i64,
            v0: (ty * tl) as i64,
            v1: ((ty + 1) * tl).min(self.frame.height as usize) as i64,
        }
    }

    /// Every triangle binned to tile `t`, chunk by chunk.
    #[inline(always)]
    fn raster_tile<S: Sink>(&self, t: usize, stride: u32, sink: &mut S) {
        let r = self.rect(t);
        for bin in self.bins {
            for s in &bin.setups[bin.start[t] as usize..bin.start[t + 1] as usize] {
                raster(&self.frame, s, &r, stride, sink);
            }
            for f in &bin.frags[bin.frag_start[t] as usize..bin.frag_start[t + 1] as usize] {
                sink.fragment(f.local as usize, f.key, f.index);
            }
        }
    }

    /// Index into the tile-major buffers of pixel (u, v).
    #[inline(always)]
    fn slot(&self, u: usize, v: usize) -> usize {
        let tl = TILE;
        let t = (v / tl) * self.tiling.tiles_x + u / tl;
        t * tl * tl + (v % tl) * tl + u % tl
    }
}

/// Tile `t`: the z-buffer pass, then the resolve into the image. Returns the number of
/// covered pixels.
fn render_tile(p: &Prepared, t: usize, stride: u32, res: &Resolve, buf: &mut TileBuf) -> u64 {
    buf.clear();
    raster_tile_z(p, t, stride, &mut buf.key, &mut buf.id);
    let r = p.rect(t);
    let (u0, u1, v0, v1) = (r.u0 as usize, r.u1 as usize, r.v0 as usize, r.v1 as usize);
    resolve_tile(res, (u0, u1, v0, v1), &buf.key, &buf.id, &mut buf.list)
}

crate::simd_dispatch! {
    /// The z-buffer pass over one tile, compiled per SIMD level (integer and f64 operations
    /// only, no FMA contraction: every level gives the same keys and ids). A function of its
    /// own, on slices: given the `Vec`s of a [`TileBuf`], LLVM left its lanes scalar.
    fn raster_tile_z(p: &Prepared, t: usize, stride: u32, key: &mut [f64], id: &mut [u32]) -> () {
        p.raster_tile(t, stride, &mut ZSink { key, id })
    }
}

crate::simd_dispatch! {
    /// [`resolve_tile_body`], compiled per SIMD level (f32 and f64 operations only, no FMA
    /// contraction: every level gives the same depths).
    fn resolve_tile(
        res: &Resolve,
        rect: (usize, usize, usize, usize),
        key: &[f64],
        id: &[u32],
        list: &mut [u16]
    ) -> u64 {
        resolve_tile_body(res, rect, key, id, list)
    }
}

impl Renderer for Raster {
    fn method(&self) -> Method {
        Method::Raster
    }

    fn render(&self, camera: &Camera, opts: &RenderOptions) -> Rendered {
        let stride = opts.row_stride.max(1);
        let t0 = Instant::now();
        let mut sc = self.take_scratch();
        let Scratch { verts, bins, tmp } = &mut sc;
        let p = self.prepare(camera, stride, verts, bins, tmp);
        let rays = &camera.ray_grid();
        let prepare_s = t0.elapsed().as_secs_f64();

        let t1 = Instant::now();
        let (w, h) = (camera.width as usize, camera.height as usize);
        // Every pixel is written by the tile pass (in parallel, so the first touch of the
        // fresh pages is too): no fill beforehand.
        let mut depth = Vec::<f32>::with_capacity(w * h);
        let mut ids = Vec::<i32>::with_capacity(w * h);
        let out = ImageOut {
            depth: depth.as_mut_ptr(),
            id: ids.as_mut_ptr(),
            width: w,
            height: h,
        };
        let res = Resolve {
            frame: &p.frame,
            mesh: &self.mesh,
            rays,
            depth: opts.depth,
            out: &out,
        };
        let covered: u64 = (0..p.tiling.count())
            .into_par_iter()
            .map_init(TileBuf::new, |buf, t| render_tile(&p, t, stride, &res, buf))
            .sum();
        // SAFETY: the tiles cover the image, and `resolve_tile` writes every pixel of its
        // tile (`Tiling` has at least `w / TILE` by `h / TILE` tiles, rounded up).
        unsafe {
            depth.set_len(w * h);
            ids.set_len(w * h);
        }
        let image = DepthImage {
            width: camera.width,
            height: camera.height,
            kind: opts.depth,
            depth,
            triangle_id: ids,
        };
        self.give_scratch(sc);
        let trace_s = t1.elapsed().as_secs_f64();
        let stats = Stats {
            rays: if opts.stats { covered } else { 0 },
            hit_pixels: covered,
            ray_triangle_tests: if opts.stats { covered } else { 0 },
            fragments: if opts.stats { covered } else { 0 },
            prepare_s,
            trace_s,
            ..Stats::default()
        };
        Rendered { image, stats }
    }
}

/// Test instrumentation: how many triangles cover each pixel centre (row-major `H x W`), by
/// the same setup, clipping and fill rule as the renderer. With the top-left rule, a closed
/// tessellation covers every centre exactly once.
#[doc(hidden)]
pub fn coverage_counts(mesh: &Arc<Mesh>, camera: &Camera) -> Vec<u32> {
    let r = Raster::new(mesh.clone());
    let mut sc = Scratch::default();
    let p = r.prepare(camera, 1, &mut sc.verts, &mut sc.bins, &mut sc.tmp);
    let tt = TILE * TILE;
    let mut count = vec![0u32; p.tiling.count() * tt];
    count
        .par_chunks_mut(tt)
        .enumerate()
        .for_each(|(t, count)| p.raster_tile(t, 1, &mut CountSink { count }));
    let (w, h) = (camera.width as usize, camera.height as usize);
    (0..w * h).map(|i| count[p.slot(i % w, i / w)]).collect()
}
