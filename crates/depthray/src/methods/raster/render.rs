//! The `raster` renderer: setup, then tiles in parallel, each rasterized into a z-buffer
//! that stays in L1 and resolved at once: the depth written is that of the shared ray–triangle
//! test of the winner.

use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use rayon::prelude::*;

use super::cluster::{Order, Source};
use super::frame::Frame;
use super::resolve::{resolve_tile_body, ImageOut, Resolve};
use super::setup::{
    draw_cluster, setup_chunk, transform_vertices, Bins, ChunkView, ClusterView, Setup, Tiling,
    Vertices, TILE,
};
use super::tile::{raster, Coarse, CountSink, Sink, TileRect, ZSink, SLACK};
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
    /// The mesh in cluster order, made by the first view that uses it ([`use_clusters`]).
    order: OnceLock<Order>,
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
    src: Source<'a>,
    verts: &'a Vertices,
}

/// Whether a view of `pixels` sampled pixel centres of a mesh of `triangles` sets up the
/// mesh in cluster order, with clusters facing away deferred: when there are at least as
/// many centres as triangles. Below, a cluster covers a few centres at most, its deferral
/// and occlusion test cost about what they save, and the order is not worth making (Dragon:
/// 871k triangles; 1024² views gain, 256² ones do not; see `cluster`).
fn use_clusters(pixels: u64, triangles: usize) -> bool {
    pixels >= triangles as u64
}

impl Raster {
    pub fn new(mesh: Arc<Mesh>) -> Raster {
        let sphere = mesh.bounding_sphere();
        Raster {
            order: OnceLock::new(),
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
        &'a self,
        camera: &Camera,
        stride: u32,
        verts: &'a mut Vertices,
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
        let pixels = camera.width as u64 * (camera.height as u64).div_ceil(stride as u64);
        let src = if use_clusters(pixels, self.mesh.num_triangles()) {
            Source::clusters(self.order.get_or_init(|| Order::new(&self.mesh)))
        } else {
            Source::mesh(&self.mesh)
        };
        transform_vertices(&frame, &camera.pose, src.positions, verts);
        let verts = &*verts;
        let view = ChunkView {
            frame: &frame,
            pose: &camera.pose,
            src,
            verts,
            tiling,
            stride,
        };
        let chunks = src.tris.len().div_ceil(TRI_CHUNK);
        bins.resize_with(chunks, Default::default);
        tmp.resize_with(chunks, Vec::new);
        src.tris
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
            src,
            verts,
        }
    }
}

/// One thread's tile z-buffer (and its coarse form), and the resolve's list of covered
/// pixels.
struct TileBuf {
    key: Vec<f64>,
    id: Vec<u32>,
    list: Vec<u16>,
    coarse: Coarse,
}

impl TileBuf {
    fn new() -> TileBuf {
        TileBuf {
            key: vec![f64::INFINITY; TILE * TILE + SLACK],
            id: vec![u32::MAX; TILE * TILE + SLACK],
            list: vec![0; TILE * TILE],
            coarse: Coarse::new(),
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

    /// Every triangle binned to tile `t`, chunk by chunk, then its deferred clusters, those
    /// hidden by what is drawn skipped.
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
        if !self.src.defer {
            return;
        }
        sink.touched([0, TILE - 1, 0, TILE - 1]);
        let cv = ClusterView {
            frame: &self.frame,
            src: self.src,
            verts: self.verts,
            stride,
        };
        let (u0, v0) = (r.u0 as usize, r.v0 as usize);
        for bin in self.bins {
            // In mesh order (the order of memory): sorting them by depth culled no more on
            // the Dragon, the clusters facing the camera being drawn already.
            for c in &bin.refs[bin.ref_start[t] as usize..bin.ref_start[t + 1] as usize] {
                // The cluster's box in the tile, in the tile's pixels.
                let local = [
                    (c.u0 as usize).max(u0) - u0,
                    (c.u1 as usize).min(r.u1 as usize - 1) - u0,
                    (c.v0 as usize).max(v0) - v0,
                    (c.v1 as usize).min(r.v1 as usize - 1) - v0,
                ];
                if !sink.occluded(local, c.bound as f64) {
                    draw_cluster(&cv, c.first as usize, &r, sink);
                    sink.touched(local);
                }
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
    raster_tile_z(p, t, stride, &mut buf.key, &mut buf.id, &mut buf.coarse);
    let r = p.rect(t);
    let (u0, u1, v0, v1) = (r.u0 as usize, r.u1 as usize, r.v0 as usize, r.v1 as usize);
    resolve_tile(res, (u0, u1, v0, v1), &buf.key, &buf.id, &mut buf.list)
}

crate::simd_dispatch! {
    /// The z-buffer pass over one tile, compiled per SIMD level (integer and f64 operations
    /// only, no FMA contraction: every level gives the same keys and ids). A function of its
    /// own, on slices: given the `Vec`s of a [`TileBuf`], LLVM left its lanes scalar.
    fn raster_tile_z(
        p: &Prepared,
        t: usize,
        stride: u32,
        key: &mut [f64],
        id: &mut [u32],
        coarse: &mut Coarse
    ) -> () {
        p.raster_tile(t, stride, &mut ZSink { key, id, coarse })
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
