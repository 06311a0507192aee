//! `bvh` for a scene of instances that share geometry: one [`Bvh`] per distinct mesh, built
//! once in the mesh's own frame, under a binary BVH over the instances' boxes. A mesh placed a
//! hundred times costs one mesh, one BVH and a few hundred bytes per instance
//! ([`BYTES_PER_INSTANCE`]), where merging costs a hundred meshes and a BVH over all of them.
//!
//! Exactness: the image is the merged mesh's ([`crate::instances::Instances::merged`]) bit for
//! bit. The scene is traced in the merged mesh's frame ([`crate::frame`], computed from the
//! same bounds, so the same frame), the camera is mapped there once, and a candidate triangle
//! is made exactly as the merge makes it: each world corner through `world_from_mesh` in f64
//! ([`crate::instances::Transform::apply`]), into the frame ([`Frame::to_local`]), rounded once
//! to f32. It is then tested against the scene-frame ray with the shared watertight test under
//! the shared tie rule, with the merged triangle id (`first triangle of the instance + local
//! id`). So every hit, its `t` and the winner of every tie are the merged mesh's; culling can
//! only lose a hit, and the padding below makes sure it does not.
//!
//! Culling. The top level tests the scene-frame ray against instance boxes in the scene frame:
//! the box of the instance's world corners mapped into the frame is exactly the box of its
//! merged corners before rounding, and rounding to f32 is monotone, so it holds the rounded
//! corners too. The lower level maps the ray into the mesh's frame in f64 (`o' = A o + b`,
//! `d' = A d`, with `A, b` the scene-to-mesh map, so the ray parameter is the same at both
//! levels) and rounds it to f32, then descends the mesh's BVH, whose boxes hold the mesh's f32
//! corners. Boxes are padded per ray and per instance, and a box is skipped only when its
//! entry exceeds the best `t` times [`T_SLACK`].
//!
//! Why the padding is enough (`|.|` the max norm; ε = 2^-24 the f32 unit roundoff; `S` the
//! largest scene-frame coordinate of any corner, `R` the mesh's, `|o|` the ray origin's,
//! `D = |o| + S`):
//! 1. When the watertight test reports a hit, the exact ray passes within
//!    `η ≤ ε (6 D + 2 ρ h)` of the exact triangle of its f32 corners, `h` the triangle's
//!    diameter and `ρ` its aspect ratio (diameter over shortest edge). The operations before
//!    the edge functions (`p - o`, the rounded shear slope, `s p_z`, the difference) round
//!    values of magnitude at most `2D`: at most `6 ε D` in all, after lifting the 2D error
//!    back along the ray (slopes at most 1). An edge function `b x c` is rounded by at most
//!    `2 ε |b| |c|`, which moves its edge by `2 ε |b| |c| / |b - c| ≤ 2 ε ρ h` near the
//!    triangle. The merged mesh's own BVH and `naive` agree under the same bound: the merged
//!    BVH's boxes are not padded at all.
//! 2. Top level: the instance's box holds the f32 corners (above); it is padded by
//!    `η_s = PAD · D` with [`PAD`] `= 2^-16 = 256 ε`, which is at least `4 η` for every
//!    triangle with `ρ h ≤ 29 D` (any triangle seen from farther than `1/29` of its diameter
//!    times its aspect ratio), with the slab test's own relative rounding (`3 ε`) to spare.
//! 3. Lower level: the exact map `A` sends the triangle of the f32 scene corners to within
//!    `‖A‖ ε S` (their rounding) plus `ε R` (the rounding of the mesh's own f32 corners) of
//!    the triangle of the mesh's f32 corners, which the leaf box holds. The ray rounded to f32
//!    in the mesh frame is off the exact mapped ray by `ε (|o'| + τ |d'|) ≤ ε (2 |o'| + R)`
//!    near the box. A padding of `‖A‖ η_s + PAD (R + |o'|)` (`‖A‖` the max-row-sum norm)
//!    covers `‖A‖ (η + ε S) + ε (2 R + 2 |o'|)` at least twice over.
//! 4. The ray parameter of the reported hit, `t`, is within `η / |d|` of the entry `τ` of the
//!    exact ray into the `η`-neighbourhood of the triangle (the test's `t` is a weighted mean
//!    of the corners' depths, rounded like them). A padding of at least twice what point 3
//!    needs is entered at least `η / |d|` before `τ`, so at or before `t`, up to the slab's
//!    relative rounding, which [`T_SLACK`] covers: the `t` cull skips no box holding a hit
//!    at or before the best.
//!
//! Costs against the merged mesh's packet traversal: rays go one at a time through both
//! levels, and every candidate triangle costs three f64 transforms, so a view is slower (the
//! ratio is measured by `benches/instances.py`); the build is one BVH per distinct mesh, one
//! pass over every instance's vertices (the exact bounds the merged mesh's frame needs) and a
//! median-split tree over the instances, a fraction of the merged mesh's build.

// Lane loops index fixed-width arrays by lane on purpose (see `PreparedRay::nearest_soa`).
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use super::bvh::{leaf_of, Bvh, RayBounds, Want, WideNode, WIDTH};
use super::interface::{trace_rows, Counters, RenderOptions, Rendered, Renderer};
use crate::camera::{Camera, Ray};
use crate::error::Result;
use crate::frame::Frame;
use crate::geom::{DVec3, Vec3};
use crate::instances::{check_instance_count, Instances, Transform};
use crate::intersect::{Hit, PreparedRay};
use crate::mesh::Mesh;

/// Relative padding of boxes (see the module docs, point 2).
pub const PAD: f64 = 1.0 / 65536.0;
/// A box is skipped when its entry exceeds the best `t` times this.
pub const T_SLACK: f32 = 1.0 + 1.0 / 4096.0;
/// Bytes one instance costs here, beyond its entry in [`Instances`]: its scene-to-mesh map,
/// ids and norm (112), and two top-level nodes (64).
pub const BYTES_PER_INSTANCE: u64 = 176;

/// A distinct mesh and its BVH, in the mesh's frame.
struct SharedMesh {
    mesh: Arc<Mesh>,
    bvh: Bvh,
    /// The largest coordinate of the mesh's traced positions (`R`).
    reach: f64,
}

/// One instance as traversal needs it.
struct Placed {
    /// Scene frame to mesh frame: rows of `[A | b]`.
    mesh_from_scene: [[f64; 4]; 3],
    /// `‖A‖`, the largest row sum of `|A|`.
    norm: f64,
    /// Index into [`SharedBvh::meshes`].
    mesh: u32,
    /// Merged id of the instance's triangle 0.
    first: u32,
}

const _: () = assert!(std::mem::size_of::<Placed>() == 112);

/// A node of the top level: a box and either two children or one instance.
#[derive(Clone, Copy)]
struct TopNode {
    lo: [f32; 3],
    hi: [f32; 3],
    /// `LEAF | instance` for a leaf, else the first child (the second follows `b`).
    a: u32,
    b: u32,
}

const TOP_LEAF: u32 = 1 << 31;

/// The `bvh` method over instances that share geometry (see the module docs).
pub struct SharedBvh {
    instances: Instances,
    /// The merged mesh's frame: what the scene is traced in.
    frame: Frame,
    meshes: Vec<SharedMesh>,
    placed: Vec<Placed>,
    /// Node 0 is the root; empty for a scene without triangles.
    top: Vec<TopNode>,
    /// The largest scene-frame coordinate of any instance box (`S`).
    reach: f64,
    /// Seconds of the build.
    pub build_s: f64,
}

/// Scans per-instance work in parallel tasks of this many instances.
const TASK: usize = 256;

impl SharedBvh {
    /// Builds one BVH per distinct mesh (meshes are the same when they are the same `Arc`) and
    /// the top level. Refuses more than [`crate::instances::MAX_INSTANCES`] instances, and fails with
    /// [`Error::OutOfMemory`] when the instances' share cannot be allocated.
    pub fn new(instances: Instances) -> Result<SharedBvh> {
        let start = Instant::now();
        let n = instances.items().len();
        check_instance_count(n)?;
        crate::memory::reserve(
            &format!("a scene of {n} instances"),
            n as u64 * BYTES_PER_INSTANCE,
        )?;
        let mut meshes: Vec<SharedMesh> = Vec::new();
        let mut index: std::collections::HashMap<*const Mesh, u32> = Default::default();
        let mut mesh_of = Vec::with_capacity(n);
        for it in instances.items() {
            let key = Arc::as_ptr(&it.mesh);
            let k = match index.get(&key) {
                Some(&k) => k,
                None => {
                    let k = meshes.len() as u32;
                    crate::memory::reserve(
                        "a mesh's BVH",
                        crate::memory::build_bytes(it.mesh.num_triangles()),
                    )?;
                    let b = it.mesh.bounds();
                    let reach = if b.is_empty() {
                        0.0
                    } else {
                        max_abs(b.min.as_f64()).max(max_abs(b.max.as_f64()))
                    };
                    meshes.push(SharedMesh {
                        bvh: Bvh::build(&it.mesh),
                        mesh: it.mesh.clone(),
                        reach,
                    });
                    index.insert(key, k);
                    k
                }
            };
            mesh_of.push(k);
        }
        // Each distinct mesh's referenced vertices, to bound the instances exactly as the
        // merge's frame does (over referenced vertices only).
        let referenced: Vec<Vec<u32>> = meshes.iter().map(|m| referenced(&m.mesh)).collect();
        let world_boxes: Vec<Option<(DVec3, DVec3)>> = instances
            .items()
            .par_iter()
            .with_min_len(TASK)
            .zip(mesh_of.par_iter())
            .map(|(it, &k)| {
                let w = it.mesh.world_positions();
                let m = &it.world_from_mesh;
                let verts = &referenced[k as usize];
                let mut iter = verts.iter().map(|&i| m.apply(w.get(i as usize)));
                let first = iter.next()?;
                Some(iter.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
            })
            .collect();
        drop(referenced);
        let bounds = world_boxes.iter().flatten().fold(None, |acc, &(lo, hi)| {
            Some(match acc {
                None => (lo, hi),
                Some((a, b)) => (DVec3::min(a, lo), DVec3::max(b, hi)),
            })
        });
        let frame = Frame::for_bounds(bounds);
        let mut first = 0u32;
        let placed: Vec<Placed> = instances
            .items()
            .iter()
            .zip(&mesh_of)
            .map(|(it, &k)| {
                let (mesh_from_scene, norm) =
                    mesh_from_scene(&it.world_from_mesh, &frame, meshes[k as usize].mesh.frame());
                let p = Placed {
                    mesh_from_scene,
                    norm,
                    mesh: k,
                    first,
                };
                first += it.mesh.num_triangles() as u32;
                p
            })
            .collect();
        // Boxes in the scene frame: the f32 roundings of the mapped world boxes (monotone).
        let mut boxes: Vec<(u32, [f32; 3], [f32; 3])> = world_boxes
            .iter()
            .enumerate()
            .filter_map(|(i, b)| {
                let (lo, hi) = (*b)?;
                let lo = frame.to_local(lo).as_f32().to_array();
                let hi = frame.to_local(hi).as_f32().to_array();
                Some((i as u32, lo, hi))
            })
            .collect();
        drop(world_boxes);
        let reach = boxes.iter().fold(0.0f64, |r, (_, lo, hi)| {
            r.max(max_abs(Vec3::from_array(*lo).as_f64()))
                .max(max_abs(Vec3::from_array(*hi).as_f64()))
        });
        let mut top = Vec::with_capacity(2 * boxes.len());
        if !boxes.is_empty() {
            build_top(&mut boxes, &mut top);
        }
        Ok(SharedBvh {
            instances,
            frame,
            meshes,
            placed,
            top,
            reach,
            build_s: start.elapsed().as_secs_f64(),
        })
    }

    pub fn instances(&self) -> &Instances {
        &self.instances
    }

    /// The frame the scene is traced in (the merged mesh's).
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// Distinct meshes (each with its own BVH).
    pub fn num_meshes(&self) -> usize {
        self.meshes.len()
    }

    /// The corners of instance `k`'s triangle `local` in the scene frame, as the merge makes
    /// them (see the module docs).
    #[inline(always)]
    fn scene_corners(&self, world_from_mesh: &Transform, mesh: &Mesh, local: u32) -> [Vec3; 3] {
        let w = mesh.world_positions();
        mesh.triangles()[local as usize].map(|i| {
            self.frame
                .to_local(world_from_mesh.apply(w.get(i as usize)))
                .as_f32()
        })
    }

    /// The corners, in the scene frame, and the world corners (f64) of merged triangle `id`.
    pub fn triangle(&self, id: u32) -> ([Vec3; 3], [DVec3; 3]) {
        let k = self
            .placed
            .partition_point(|p| p.first <= id)
            .saturating_sub(1);
        let it = &self.instances.items()[k];
        let local = id - self.placed[k].first;
        let m = &it.world_from_mesh;
        let world = it.mesh.world_corners(local as usize).map(|p| m.apply(p));
        (self.scene_corners(m, &it.mesh, local), world)
    }

    /// The hit `seek` asks for along a scene-frame ray (merged triangle ids) among the hits at
    /// `t_lo <= t <= t_hi`, counting in `c` with `STATS`.
    #[inline(always)]
    fn trace<const STATS: bool>(
        &self,
        ray: &Ray,
        seek: &mut Seeker,
        stacks: &mut Stacks,
        c: &mut Counters,
    ) {
        if STATS {
            c.rays += 1;
        }
        if self.top.is_empty() {
            return;
        }
        let pr = PreparedRay::new(ray);
        let o = ray.origin.to_array();
        let inv = ray.dir.to_array().map(|x| 1.0 / x);
        let pad_s = PAD * (max_abs(ray.origin.as_f64()) + self.reach);
        let pad = pad_s as f32;
        let (top_stack, low) = stacks;
        top_stack.clear();
        let root = &self.top[0];
        if let Some(t) = enters(&root.lo, &root.hi, pad, &o, &inv, seek.limit()) {
            top_stack.push((0, t));
        }
        while let Some((node, t_near)) = top_stack.pop() {
            if seek.done || t_near > seek.limit() {
                continue;
            }
            let n = &self.top[node as usize];
            if STATS {
                c.nodes_visited += 1;
            }
            if n.a & TOP_LEAF != 0 {
                self.instance::<STATS>(n.a & !TOP_LEAF, ray, &pr, pad_s, seek, low, c);
                continue;
            }
            let limit = seek.limit();
            let (ca, cb) = (&self.top[n.a as usize], &self.top[n.b as usize]);
            if STATS {
                c.bbox_tests += 2;
            }
            let ta = enters(&ca.lo, &ca.hi, pad, &o, &inv, limit);
            let tb = enters(&cb.lo, &cb.hi, pad, &o, &inv, limit);
            match (ta, tb) {
                (Some(ta), Some(tb)) if ta <= tb => {
                    top_stack.push((n.b, tb));
                    top_stack.push((n.a, ta));
                }
                (Some(ta), Some(tb)) => {
                    top_stack.push((n.a, ta));
                    top_stack.push((n.b, tb));
                }
                (Some(ta), None) => top_stack.push((n.a, ta)),
                (None, Some(tb)) => top_stack.push((n.b, tb)),
                (None, None) => {}
            }
        }
    }

    /// The lower level of [`SharedBvh::trace`]: the ray through instance `k`'s mesh BVH.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn instance<const STATS: bool>(
        &self,
        k: u32,
        ray: &Ray,
        pr: &PreparedRay,
        pad_s: f64,
        seek: &mut Seeker,
        stack: &mut Vec<(u32, f32)>,
        c: &mut Counters,
    ) {
        let p = &self.placed[k as usize];
        let sm = &self.meshes[p.mesh as usize];
        let it = &self.instances.items()[k as usize];
        let bvh = &sm.bvh;
        if bvh.nodes.is_empty() {
            return;
        }
        // The ray in the mesh's frame, in f64 then rounded once (see the module docs, point 3).
        let a = &p.mesh_from_scene;
        let (os, ds) = (ray.origin.as_f64(), ray.dir.as_f64());
        let map = |v: DVec3, w: f64| {
            [0, 1, 2].map(|i| (a[i][0] * v.x + a[i][1] * v.y + a[i][2] * v.z + a[i][3] * w) as f32)
        };
        let o = map(os, 1.0);
        let inv = map(ds, 0.0).map(|x| 1.0 / x);
        let o_reach = o.iter().fold(0.0f64, |r, &x| r.max((x as f64).abs()));
        let pad = (p.norm * pad_s + PAD * (sm.reach + o_reach)) as f32;
        stack.clear();
        stack.push((0, 0.0));
        while let Some((code, t_near)) = stack.pop() {
            if seek.done || t_near > seek.limit() {
                continue;
            }
            if STATS {
                c.nodes_visited += 1;
            }
            if let Some((first, count)) = leaf_of(code) {
                for tri in &bvh.tris[first..first + count] {
                    if STATS {
                        c.ray_triangle_tests += 1;
                    }
                    let [p0, p1, p2] = self.scene_corners(&it.world_from_mesh, &sm.mesh, tri.index);
                    if let Some(t) = pr.intersect(p0, p1, p2) {
                        let updated = seek.offer(t, p.first + tri.index);
                        if STATS {
                            c.depth_updates += updated as u64;
                        }
                        if seek.done {
                            return;
                        }
                    }
                }
                continue;
            }
            let node = &bvh.nodes[code as usize];
            if STATS {
                c.bbox_tests += node.child.iter().filter(|&&k| k != 0).count() as u64;
            }
            let (mut mask, tn) = children(node, pad, &o, &inv, seek.limit());
            // Push the entered children farthest first, so the nearest is popped first.
            let mut order = [(0.0f32, 0u32); WIDTH];
            let mut len = 0;
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let t = tn[lane];
                let mut j = len;
                while j > 0 && order[j - 1].0 < t {
                    order[j] = order[j - 1];
                    j -= 1;
                }
                order[j] = (t, node.child[lane]);
                len += 1;
            }
            stack.extend(order[..len].iter().map(|&(t, child)| (child, t)));
        }
    }

    /// The nearest hit of each scene-frame ray within its bounds (merged triangle ids: the
    /// merged mesh's hit bit for bit), one ray at a time on the calling thread. `out` has one
    /// entry per ray.
    pub fn nearest_single(&self, rays: &[Ray], bounds: RayBounds, out: &mut [Hit]) {
        bounds.check(rays.len());
        assert!(out.len() == rays.len());
        let mut stacks = (Vec::with_capacity(64), Vec::with_capacity(64));
        for (i, (o, r)) in out.iter_mut().zip(rays).enumerate() {
            let (lo, hi) = bounds.of(i);
            *o = seek_plain(self, r, Want::Nearest, lo, hi, &mut stacks).best;
        }
    }

    /// Whether each scene-frame ray hits anything within its bounds (stops at the first hit).
    pub fn any_hit_single(&self, rays: &[Ray], bounds: RayBounds, out: &mut [bool]) {
        bounds.check(rays.len());
        assert!(out.len() == rays.len());
        let mut stacks = (Vec::with_capacity(64), Vec::with_capacity(64));
        for (i, (o, r)) in out.iter_mut().zip(rays).enumerate() {
            let (lo, hi) = bounds.of(i);
            *o = seek_plain(self, r, Want::Any, lo, hi, &mut stacks).done;
        }
    }

    /// How many triangles of the scene each scene-frame ray hits at `t > 0`, counted as the
    /// merged mesh's [`Bvh::count_hits_single`] counts them.
    pub fn count_hits_single(&self, rays: &[Ray], out: &mut [u32]) {
        assert!(out.len() == rays.len());
        let mut stacks = (Vec::with_capacity(64), Vec::with_capacity(64));
        for (o, r) in out.iter_mut().zip(rays) {
            *o = seek_plain(self, r, Want::All, 0.0, f32::INFINITY, &mut stacks).count;
        }
    }
}

/// A traversal's state: what it seeks within `[t_lo, t_hi]` and what it found.
struct Seeker {
    want: Want,
    t_lo: f32,
    t_hi: f32,
    best: Hit,
    count: u32,
    /// Set by the first hit of [`Want::Any`]: nothing more to find.
    done: bool,
}

impl Seeker {
    fn new(want: Want, t_lo: f32, t_hi: f32) -> Seeker {
        Seeker {
            want,
            t_lo,
            t_hi,
            best: Hit::NONE,
            count: 0,
            done: false,
        }
    }

    /// Boxes entered beyond this cannot hold a hit sought (see the module docs, point 4).
    #[inline(always)]
    fn limit(&self) -> f32 {
        match self.want {
            Want::Nearest => self.best.t.min(self.t_hi) * T_SLACK,
            Want::Any | Want::All => self.t_hi * T_SLACK,
        }
    }

    /// Takes the hit of triangle `id` at `t`; whether it changed the answer.
    #[inline(always)]
    fn offer(&mut self, t: f32, id: u32) -> bool {
        if t < self.t_lo || t > self.t_hi {
            return false;
        }
        match self.want {
            Want::Nearest => self.best.update(t, id),
            Want::Any => {
                self.best = Hit { t, triangle: id };
                self.done = true;
                true
            }
            Want::All => {
                self.count += 1;
                true
            }
        }
    }
}

impl Renderer for SharedBvh {
    /// `camera` must already be in [`SharedBvh::frame`] (as [`crate::scene::Scene`] maps it).
    fn render(&self, camera: &Camera, opts: &RenderOptions) -> Rendered {
        let start = Instant::now();
        let (image, counters) = if opts.stats {
            trace_rows(camera, opts, |u, v, c| {
                STACKS.with_borrow_mut(|s| nearest_stats(self, &camera.ray(u, v), s, c))
            })
        } else {
            trace_rows(camera, opts, |u, v, c| {
                STACKS.with_borrow_mut(|s| nearest_plain(self, &camera.ray(u, v), s, c))
            })
        };
        let mut stats = counters.into_stats(&image);
        stats.trace_s = start.elapsed().as_secs_f64();
        Rendered { image, stats }
    }
}

/// Traversal stacks: top level, mesh level.
type Stacks = (Vec<(u32, f32)>, Vec<(u32, f32)>);

crate::simd_dispatch! {
    fn nearest_plain(bvh: &SharedBvh, ray: &Ray, stacks: &mut Stacks, c: &mut Counters) -> Hit {
        let mut seek = Seeker::new(Want::Nearest, 0.0, f32::INFINITY);
        bvh.trace::<false>(ray, &mut seek, stacks, c);
        seek.best
    }
}

crate::simd_dispatch! {
    fn nearest_stats(bvh: &SharedBvh, ray: &Ray, stacks: &mut Stacks, c: &mut Counters) -> Hit {
        let mut seek = Seeker::new(Want::Nearest, 0.0, f32::INFINITY);
        bvh.trace::<true>(ray, &mut seek, stacks, c);
        seek.best
    }
}

crate::simd_dispatch! {
    fn seek_plain(bvh: &SharedBvh, ray: &Ray, want: Want, t_lo: f32, t_hi: f32, stacks: &mut Stacks) -> Seeker {
        let mut s = Seeker::new(want, t_lo, t_hi);
        bvh.trace::<false>(ray, &mut s, stacks, &mut Counters::default());
        s
    }
}

thread_local! {
    /// Each worker thread's traversal stacks (top level, mesh level).
    static STACKS: std::cell::RefCell<Stacks> =
        std::cell::RefCell::new((Vec::with_capacity(64), Vec::with_capacity(64)));
}

/// [`enters`] for every child of a wide node at once (lanes, for the compiler to vectorise):
/// the mask of the children entered and their entry distances. The unpadded test of
/// `bvh/single.rs` with the padding added (its helpers are private to `bvh`).
#[inline(always)]
fn children(
    n: &WideNode,
    pad: f32,
    o: &[f32; 3],
    inv: &[f32; 3],
    limit: f32,
) -> (u32, [f32; WIDTH]) {
    let mut tn = [0.0f32; WIDTH];
    let mut tf = [f32::INFINITY; WIDTH];
    for a in 0..3 {
        for c in 0..WIDTH {
            let t0 = (n.lo[a][c] - pad - o[a]) * inv[a];
            let t1 = (n.hi[a][c] + pad - o[a]) * inv[a];
            let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
            tn[c] = if near > tn[c] { near } else { tn[c] };
            tf[c] = if far < tf[c] { far } else { tf[c] };
        }
    }
    let mut mask = 0u32;
    for c in 0..WIDTH {
        let hit = (n.child[c] != 0) & (tn[c] <= tf[c] * T_SLACK) & (tn[c] <= limit);
        mask |= (hit as u32) << c;
    }
    (mask, tn)
}

/// The slab test of a box padded by `pad` on every side: the entry distance when the ray
/// enters it within `[0, limit]`. NaN slab distances (a zero direction component on a slab's
/// plane) count as inside, as in pbrt's robust test.
#[inline(always)]
fn enters(
    lo: &[f32; 3],
    hi: &[f32; 3],
    pad: f32,
    o: &[f32; 3],
    inv: &[f32; 3],
    limit: f32,
) -> Option<f32> {
    let (mut tn, mut tf) = (0.0f32, f32::INFINITY);
    for a in 0..3 {
        let t0 = (lo[a] - pad - o[a]) * inv[a];
        let t1 = (hi[a] + pad - o[a]) * inv[a];
        let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        // Comparisons, not `min`/`max`: a NaN leaves the interval as it was.
        if near > tn {
            tn = near;
        }
        if far < tf {
            tf = far;
        }
    }
    (tn <= tf * T_SLACK && tn <= limit).then_some(tn)
}

fn max_abs(p: DVec3) -> f64 {
    p.x.abs().max(p.y.abs()).max(p.z.abs())
}

/// The vertices some triangle of `mesh` uses, ascending.
fn referenced(mesh: &Mesh) -> Vec<u32> {
    let mut used = vec![false; mesh.positions().len()];
    for t in mesh.triangles() {
        for &k in t {
            used[k as usize] = true;
        }
    }
    (0..used.len() as u32)
        .filter(|&i| used[i as usize])
        .collect()
}

/// `[A | b]` mapping scene-frame points to `mesh`'s frame: `mesh ∘ world_from_mesh⁻¹ ∘
/// scene⁻¹`, and `‖A‖`.
fn mesh_from_scene(m: &Transform, scene: &Frame, mesh: &Frame) -> ([[f64; 4]; 3], f64) {
    let inv = inverse(m);
    // scene⁻¹(x) = x s + c; mesh(y) = (y - c_m) / s_m.
    let (s, c) = (scene.scale(), scene.center);
    let (sm, cm) = (mesh.scale(), mesh.center);
    let mut out = [[0.0; 4]; 3];
    let cv = c.to_array();
    let cmv = cm.to_array();
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = inv[i][j] * s / sm;
        }
        let y = inv[i][0] * cv[0] + inv[i][1] * cv[1] + inv[i][2] * cv[2] + inv[i][3];
        out[i][3] = (y - cmv[i]) / sm;
    }
    let norm = out
        .iter()
        .map(|r| r[0].abs() + r[1].abs() + r[2].abs())
        .fold(0.0, f64::max);
    (out, norm)
}

/// The inverse of an affine transform (invertible: [`Transform::new`] checked it), as rows of
/// `[A⁻¹ | -A⁻¹ t]`.
fn inverse(t: &Transform) -> [[f64; 4]; 3] {
    let m = &t.0;
    let det = t.determinant();
    let c =
        |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let a = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    let mut out = [[0.0; 4]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = a[i][j] / det;
        }
        out[i][3] = -(0..3).map(|j| out[i][j] * m[j][3]).sum::<f64>();
    }
    out
}

/// Builds the top level over `boxes` (instance, lo, hi) into `out` (root first): median split
/// of the box centres along the longest axis of their spread, one instance per leaf.
fn build_top(boxes: &mut [(u32, [f32; 3], [f32; 3])], out: &mut Vec<TopNode>) -> u32 {
    let me = out.len() as u32;
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    let (mut clo, mut chi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for (_, l, h) in boxes.iter() {
        for a in 0..3 {
            lo[a] = lo[a].min(l[a]);
            hi[a] = hi[a].max(h[a]);
            let c = 0.5 * l[a] + 0.5 * h[a];
            clo[a] = clo[a].min(c);
            chi[a] = chi[a].max(c);
        }
    }
    out.push(TopNode { lo, hi, a: 0, b: 0 });
    if boxes.len() == 1 {
        out[me as usize].a = TOP_LEAF | boxes[0].0;
        return me;
    }
    let axis = (0..3)
        .max_by(|&x, &y| (chi[x] - clo[x]).total_cmp(&(chi[y] - clo[y])))
        .unwrap_or(0);
    let mid = boxes.len() / 2;
    let centre = |b: &(u32, [f32; 3], [f32; 3])| 0.5 * b.1[axis] + 0.5 * b.2[axis];
    boxes.select_nth_unstable_by(mid, |x, y| {
        centre(x).total_cmp(&centre(y)).then(x.0.cmp(&y.0))
    });
    let (left, right) = boxes.split_at_mut(mid);
    let a = build_top(left, out);
    let b = build_top(right, out);
    out[me as usize].a = a;
    out[me as usize].b = b;
    me
}
