//! Arbitrary rays against a mesh: nearest hits ([`RayQuery::cast`]), occlusion, hit counts and
//! inside tests, as Open3D's `RaycastingScene` offers them.
//!
//! Conventions:
//! - a ray is `origin + t * direction` in world units, the direction not normalised; `t` is in
//!   units of the direction's length (as Open3D's `t_hit`), `inf` for a miss;
//! - the input rows are read in place ([`Rows`]: slices, or memory a caller lends), each by
//!   the task that maps it;
//! - the ray is mapped into the mesh's [`crate::frame::Frame`] in f64 (origin centred and
//!   scaled, direction scaled by a power of two so that its largest component is in `[1, 2)`:
//!   exact) and rounded once to f32, then traced through the BVH with the shared watertight
//!   test and tie rule ([`crate::intersect`]): one ray at a time (eight interleaved per
//!   thread), or, for a grid of rays on a mesh coarse against it ([`RayQuery::cast_rows`]), in
//!   4x4 packets of neighbours as a view is rendered. Either way a camera's rays give the
//!   camera's image bit for bit, and every ray gives the hit of a loop over every triangle;
//! - a hit needs `t_min <= t <= t_max` (and `t > 0`);
//! - `uv` are the hit's barycentrics `(u, v)` with the point `(1 - u - v) p0 + u p1 + v p2`
//!   (Embree's and Open3D's convention); `normal` is the unit geometric normal of the hit
//!   triangle in world coordinates, `(p1 - p0) x (p2 - p0)` normalised (it follows the
//!   winding, not the ray);
//! - [`RayQuery::contains`]: a point is inside when at least two of three rays in fixed,
//!   irrational directions cross the surface an odd number of times. Exact for closed
//!   (watertight) meshes away from the surface; a ray grazing an edge (counted by both
//!   triangles there) is outvoted. For an open mesh the answer is the same vote and means
//!   little: a point in a cup is "inside" only for the rays that leave through its walls.

mod rows;

pub use rows::{LentRows, Rows};

use rayon::prelude::*;

use crate::camera::Ray;
use crate::error::{Error, Result};
use crate::frame::{pow2, Frame};
use crate::geom::{DVec3, Vec3};
use crate::intersect::{Hit, PreparedRay};
use crate::mesh::Mesh;
use crate::methods::bvh::{Bvh, LeafTri, RayBounds, PACKET_H, TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS};
use crate::methods::instanced_bvh::SharedBvh;
use crate::simd::prefetch;
use std::sync::{Arc, OnceLock};

/// Rays per parallel task. Dead end: runs of 16 consecutive rays of a flat array from one
/// origin within 2.6 degrees (a camera's row) through the packet tracer made a 512² camera's
/// rays faster on the Bunny but slower on the Dragon than the interleaved single rays; a
/// grid's 4x4 tiles ([`RayQuery::cast_rows`]) are coherent enough on both.
const TASK: usize = 1024;

/// What ray queries trace: a mesh and its BVH, or a scene of instances sharing geometry
/// (traced as its merged mesh, bit for bit, without merging: see
/// [`crate::methods::instanced_bvh`]).
pub struct RayQuery {
    target: Target,
    /// For a mesh, the unit normal of each leaf record of its BVH ([`unit_normal`] of the
    /// triangle's world corners, as [`RayQuery::cast`] reports it), made on the first cast:
    /// one read per hit instead of the mesh's triangle and three of its vertices, cache misses
    /// on a big mesh.
    leaf_normals: OnceLock<Vec<[f32; 3]>>,
}

enum Target {
    Mesh { mesh: Arc<Mesh>, bvh: Arc<Bvh> },
    Shared(Arc<SharedBvh>),
}

/// What [`RayQuery::cast`] returns, one entry per ray.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RayHits {
    /// Ray parameter of the nearest hit in units of the direction's length; `inf` = miss.
    pub t: Vec<f32>,
    /// Triangle index, `-1` = miss.
    pub triangle: Vec<i32>,
    /// Barycentrics `(u, v)` of the hit (`0, 0` for a miss).
    pub uv: Vec<[f32; 2]>,
    /// Unit geometric normal of the hit triangle, world frame (`0, 0, 0` for a miss).
    pub normal: Vec<[f32; 3]>,
}

/// Rays mapped into the local frame, as two arrays (the rays are what the traversal reads).
#[derive(Default)]
struct LocalRays {
    rays: Vec<Ray>,
    /// `t_world = t_local * scale[i]` (a power of two).
    scale: Vec<f64>,
}

impl LocalRays {
    fn with_capacity(n: usize) -> LocalRays {
        LocalRays {
            rays: Vec::with_capacity(n),
            scale: Vec::with_capacity(n),
        }
    }
}

/// The bounds of [`local_bounds`] as the traversal takes them.
fn ray_bounds(b: &Option<(Vec<f32>, Vec<f32>)>) -> RayBounds<'_> {
    match b {
        None => RayBounds::Whole,
        Some((lo, hi)) => RayBounds::PerRay { lo, hi },
    }
}

impl RayQuery {
    /// Builds the BVH of `mesh`.
    pub fn new(mesh: Arc<Mesh>) -> RayQuery {
        let bvh = Arc::new(Bvh::build(&mesh));
        RayQuery::with_bvh(mesh, bvh)
    }

    /// Queries through a BVH already built for `mesh` (`Bvh::build(&mesh)`, as the `bvh`
    /// method holds it).
    pub fn with_bvh(mesh: Arc<Mesh>, bvh: Arc<Bvh>) -> RayQuery {
        RayQuery {
            target: Target::Mesh { mesh, bvh },
            leaf_normals: OnceLock::new(),
        }
    }

    /// Queries on a scene of shared instances: the merged mesh's answers, bit for bit.
    pub fn shared(scene: Arc<SharedBvh>) -> RayQuery {
        RayQuery {
            target: Target::Shared(scene),
            leaf_normals: OnceLock::new(),
        }
    }

    /// The frame rays are traced in.
    fn frame(&self) -> &Frame {
        match &self.target {
            Target::Mesh { mesh, .. } => mesh.frame(),
            Target::Shared(s) => s.frame(),
        }
    }

    /// The nearest hit of every ray with `t_min <= t <= t_max`.
    pub fn cast(
        &self,
        origins: &(impl Rows + ?Sized),
        directions: &(impl Rows + ?Sized),
        t_min: f64,
        t_max: f64,
    ) -> Result<RayHits> {
        self.cast_with(origins, directions, t_min, t_max, None)
    }

    /// [`RayQuery::cast`] on rays that are rows of `width` rays (as a camera's pixels, row
    /// after row: `Camera::rays`): the same answers, bit for bit. Neighbouring rays of a grid
    /// are usually coherent, so where the mesh has fewer than
    /// [`TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS`] triangles a ray (as the renderer decides) and
    /// the interval is the default one, 4x4 neighbours are traced as one packet, as a view is
    /// rendered.
    pub fn cast_rows(
        &self,
        origins: &(impl Rows + ?Sized),
        directions: &(impl Rows + ?Sized),
        width: usize,
        t_min: f64,
        t_max: f64,
    ) -> Result<RayHits> {
        let n = origins.count();
        let tiles = match &self.target {
            Target::Mesh { bvh, .. } => {
                width > 0
                    && n % width == 0
                    && n * TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS >= bvh.tris.len()
                    && t_min == 0.0
                    && t_max == f64::INFINITY
            }
            Target::Shared(_) => false,
        };
        self.cast_with(origins, directions, t_min, t_max, tiles.then_some(width))
    }

    /// [`RayQuery::cast`]; with `Some(width)`, the rays are rows of `width`, traced in 4x4
    /// packets (for a mesh and the default interval only).
    fn cast_with(
        &self,
        origins: &(impl Rows + ?Sized),
        directions: &(impl Rows + ?Sized),
        t_min: f64,
        t_max: f64,
        rows: Option<usize>,
    ) -> Result<RayHits> {
        check_interval(t_min, t_max)?;
        check_counts(origins, directions)?;
        let n = origins.count();
        // Each task takes `TASK` rays, or whole bands of packet rows of a grid.
        let task = match rows {
            Some(w) => {
                let band = w * PACKET_H as usize;
                band * TASK.div_ceil(band)
            }
            None => TASK,
        };
        // Written only by the tasks, every entry once: no serial pass over the outputs.
        let mut out = RayHits {
            t: Vec::with_capacity(n),
            triangle: Vec::with_capacity(n),
            uv: Vec::with_capacity(n),
            normal: Vec::with_capacity(n),
        };
        // Made before the parallel tasks, never inside one (whose thread could meet the
        // initialisation again while it waits for its own parallel work).
        let normals: &[[f32; 3]] = match &self.target {
            Target::Mesh { mesh, bvh } => self.leaf_normals.get_or_init(|| leaf_normals(mesh, bvh)),
            Target::Shared(_) => &[],
        };
        let chunks = out.t.spare_capacity_mut()[..n]
            .par_chunks_mut(task)
            .zip(out.triangle.spare_capacity_mut()[..n].par_chunks_mut(task))
            .zip(out.uv.spare_capacity_mut()[..n].par_chunks_mut(task))
            .zip(out.normal.spare_capacity_mut()[..n].par_chunks_mut(task));
        self.in_chunks(
            origins,
            directions,
            task,
            chunks,
            |local, (((t, id), uv), normal)| {
                let bounds = local_bounds(local, t_min, t_max);
                let bounds = ray_bounds(&bounds);
                let rays = &local.rays;
                let mut hits = vec![Hit::NONE; rays.len()];
                let mut at = vec![u32::MAX; rays.len()];
                let mut bary = vec![[0.0f32; 2]; rays.len()];
                // A mesh's hits have their leaf record (`at`), barycentrics and normal.
                match (&self.target, rows) {
                    (Target::Mesh { bvh, .. }, Some(w)) => {
                        bvh.nearest_tiles_uv(rays, w, &mut hits, &mut at, &mut bary)
                    }
                    (Target::Mesh { bvh, .. }, None) => {
                        bvh.nearest_single_uv(rays, bounds, &mut hits, &mut at, &mut bary)
                    }
                    (Target::Shared(scene), _) => scene.nearest_single(rays, bounds, &mut hits),
                }
                for (i, h) in hits.iter().enumerate() {
                    // The normals of hits a few rays ahead.
                    if let Some(&a) = at.get(i + PREFETCH_AHEAD).filter(|&&a| a != u32::MAX) {
                        prefetch(normals.as_ptr().wrapping_add(a as usize));
                    }
                    let world_t = (h.t as f64 * local.scale[i]) as f32;
                    let (ti, idi, uvi, ni) = match &self.target {
                        _ if !h.is_hit() => (f32::INFINITY, -1, [0.0; 2], [0.0; 3]),
                        Target::Mesh { .. } => {
                            (world_t, h.triangle as i32, bary[i], normals[at[i] as usize])
                        }
                        Target::Shared(scene) => {
                            let (c, world) = scene.triangle(h.triangle);
                            let b = PreparedRay::new(&rays[i])
                                .barycentrics(c[0], c[1], c[2])
                                .unwrap_or_default();
                            (world_t, h.triangle as i32, b, unit_normal(world, c))
                        }
                    };
                    t[i].write(ti);
                    id[i].write(idi);
                    uv[i].write(uvi);
                    normal[i].write(ni);
                }
            },
        )?;
        // SAFETY: every task ran without error (`in_chunks` returned `Ok`), and each wrote all
        // the entries of its chunks, which together are the first `n` of each capacity.
        unsafe {
            out.t.set_len(n);
            out.triangle.set_len(n);
            out.uv.set_len(n);
            out.normal.set_len(n);
        }
        Ok(out)
    }

    /// Whether each ray hits anything with `t_min <= t <= t_max` (stops at the first hit).
    pub fn occluded(
        &self,
        origins: &(impl Rows + ?Sized),
        directions: &(impl Rows + ?Sized),
        t_min: f64,
        t_max: f64,
    ) -> Result<Vec<bool>> {
        check_interval(t_min, t_max)?;
        check_counts(origins, directions)?;
        let mut out = vec![false; origins.count()];
        self.in_chunks(
            origins,
            directions,
            TASK,
            out.par_chunks_mut(TASK),
            |local, out| {
                let bounds = local_bounds(local, t_min, t_max);
                let bounds = ray_bounds(&bounds);
                match &self.target {
                    Target::Mesh { bvh, .. } => bvh.any_hit_single(&local.rays, bounds, out),
                    Target::Shared(scene) => scene.any_hit_single(&local.rays, bounds, out),
                }
            },
        )?;
        Ok(out)
    }

    /// How many triangles each ray hits at `t > 0`.
    pub fn count_intersections(
        &self,
        origins: &(impl Rows + ?Sized),
        directions: &(impl Rows + ?Sized),
    ) -> Result<Vec<u32>> {
        check_counts(origins, directions)?;
        let mut out = vec![0; origins.count()];
        self.in_chunks(
            origins,
            directions,
            TASK,
            out.par_chunks_mut(TASK),
            |local, out| match &self.target {
                Target::Mesh { bvh, .. } => bvh.count_hits_single(&local.rays, out),
                Target::Shared(scene) => scene.count_hits_single(&local.rays, out),
            },
        )?;
        Ok(out)
    }

    /// Checks the rays, then runs `f` in parallel on each `task` rays mapped into the local
    /// frame, with the matching item of `outs` (chunk `k` of `outs` belongs to rays
    /// `k * task..`). The rays are mapped in each task, never all at once: one pass over the
    /// input, no array of every local ray. A zero direction is an error naming the first such
    /// ray.
    fn in_chunks<O: Send>(
        &self,
        origins: &(impl Rows + ?Sized),
        directions: &(impl Rows + ?Sized),
        task: usize,
        outs: impl IndexedParallelIterator<Item = O>,
        f: impl Fn(&LocalRays, O) + Sync + Send,
    ) -> Result<()> {
        let frame = *self.frame();
        let n = origins.count();
        // The first bad ray (lowest index; at one index a bad origin, then a bad direction,
        // then a zero one), found by the tasks as they map their rays.
        let bad = outs
            .enumerate()
            .map_init(
                || LocalRays::with_capacity(task),
                |local, (k, out)| {
                    local.rays.clear();
                    local.scale.clear();
                    for i in k * task..(k * task + task).min(n) {
                        origins.prefetch(i + ROWS_AHEAD);
                        directions.prefetch(i + ROWS_AHEAD);
                        let (o, d) = (origins.row(i), directions.row(i));
                        if !o.iter().all(|c| c.is_finite()) {
                            return Some((i, BadRay::Origin));
                        }
                        if !d.iter().all(|c| c.is_finite()) {
                            return Some((i, BadRay::Direction));
                        }
                        match local_ray(&frame, o, d) {
                            Some((r, scale)) => {
                                local.rays.push(r);
                                local.scale.push(scale);
                            }
                            None => return Some((i, BadRay::Zero)),
                        }
                    }
                    f(local, out);
                    None
                },
            )
            .flatten()
            .min();
        match bad {
            None => Ok(()),
            Some((i, BadRay::Origin)) => Err(not_finite("origins", i, origins.row(i))),
            Some((i, BadRay::Direction)) => Err(not_finite("directions", i, directions.row(i))),
            Some((i, BadRay::Zero)) => Err(zero_direction(i, directions.row(i))),
        }
    }

    /// Whether each point is inside the mesh (see the module docs).
    pub fn contains(&self, points: &(impl Rows + ?Sized)) -> Result<Vec<bool>> {
        check_finite("points", points)?;
        let mut votes = vec![0u8; points.count()];
        for d in CONTAINS_DIRECTIONS {
            let dirs = Repeated(d, points.count());
            let counts = self.count_intersections(points, &dirs)?;
            for (v, c) in votes.iter_mut().zip(counts) {
                *v += (c % 2) as u8;
            }
        }
        Ok(votes.into_iter().map(|v| v >= 2).collect())
    }
}

/// Input rows this many rows ahead are prefetched as the rays are mapped.
const ROWS_AHEAD: usize = 32;

/// Hits this many rays ahead have their normal prefetched.
const PREFETCH_AHEAD: usize = 8;

/// The traced (f32, frame) and world (f64) corners of the leaf record `t` of `mesh`'s BVH:
/// the same f32 corners as `Mesh::corners`.
fn leaf_world_corners(mesh: &Mesh, t: &LeafTri) -> ([Vec3; 3], [DVec3; 3]) {
    let c = t.corners();
    let world = if mesh.world_is_traced() {
        c.map(|v| v.as_f64())
    } else {
        mesh.world_corners(t.index as usize)
    };
    (c, world)
}

/// The unit normal of each leaf record of `bvh` (see `RayQuery::leaf_normals`).
fn leaf_normals(mesh: &Mesh, bvh: &Bvh) -> Vec<[f32; 3]> {
    bvh.tris
        .par_iter()
        .map(|t| {
            let (c, world) = leaf_world_corners(mesh, t);
            unit_normal(world, c)
        })
        .collect()
}

/// The unit normal of the triangle with world corners `w`; where their product under- or
/// overflows, of the traced corners `traced` (which have the same direction).
fn unit_normal(w: [DVec3; 3], traced: [Vec3; 3]) -> [f32; 3] {
    let [a, b, c] = w;
    let mut n = (b - a).cross(c - a);
    if n.length() == 0.0 || !n.length().is_finite() {
        let [a, b, c] = traced.map(|p| p.as_f64());
        n = (b - a).cross(c - a);
    }
    n.normalized().as_f32().to_array()
}

/// What is wrong with a ray (in the order a ray is checked).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum BadRay {
    Origin,
    Direction,
    Zero,
}

fn not_finite(what: &str, i: usize, row: [f64; 3]) -> Error {
    Error::arg(format!("{what}: row {i} is not finite: {row:?}"))
}

fn zero_direction(i: usize, d: [f64; 3]) -> Error {
    Error::arg(format!(
        "directions: ray {i} has a zero-length direction {d:?}"
    ))
}

/// Three fixed directions of [`RayQuery::contains`], far from any axis or simple diagonal.
const CONTAINS_DIRECTIONS: [[f64; 3]; 3] = [
    [0.5773502691896258, 0.5163977794943222, 0.6324555320336759],
    [-0.6283582089552239, 0.318407960199005, 0.709724223700338],
    [0.2672612419124244, -0.8017837257372732, 0.5345224838248488],
];

/// `o + t d` in `frame`, rounded once to f32; `None` for a zero direction. Inlined into the
/// loop that reads the rows: called, its arguments went through the stack, and loading them
/// back as wider words than they were stored stalled every ray.
#[inline(always)]
fn local_ray(frame: &Frame, o: [f64; 3], d: [f64; 3]) -> Option<(Ray, f64)> {
    // A power-of-two scale bringing the direction's largest component into [1, 2): exact
    // (the f32 direction and the hit's `t` scale exactly with it, so any power gives the same
    // world `t`; the range only keeps the f32 direction well inside f32), and found with
    // neither a square root nor a dot product (which underflows for tiny directions): it is
    // minus the exponent of the largest component.
    let max = |a: f64, b: f64| if a > b { a } else { b };
    let m = max(max(d[0].abs(), d[1].abs()), d[2].abs());
    if m == 0.0 {
        return None;
    }
    let d = DVec3::from_array(d);
    let e = ((m.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let (dl, j) = if (-1000..1000).contains(&e) {
        (d * pow2(-e), -e)
    } else {
        scaled_far(d, m)
    };
    Some((
        Ray {
            origin: frame.to_local(DVec3::from_array(o)).as_f32(),
            dir: dl.as_f32(),
        },
        // o + t d = o + t' (d 2^j) in world units; local t'' = t' / 2^e.
        pow2(frame.exponent + j),
    ))
}

/// [`local_ray`]'s scaled direction and power for a direction whose largest component `m` is
/// subnormal or huge: the power found by halving or doubling, applied in two factors that are
/// each a normal power of two (exact for a subnormal largest component).
#[cold]
fn scaled_far(d: DVec3, m: f64) -> (DVec3, i32) {
    let (mut s, mut j) = (m, 0);
    while s >= 2.0 {
        s *= 0.5;
        j -= 1;
    }
    while s < 1.0 {
        s *= 2.0;
        j += 1;
    }
    (d * pow2(j / 2) * pow2(j - j / 2), j)
}

/// The interval `[t_min, t_max]` in each ray's local units as f32, exactly: for an f32 `t`,
/// `lo <= t <= hi` holds if and only if `t_min <= t * scale <= t_max` (the division by a power
/// of two is exact in f64; the bounds are the nearest f32 inside); `None` for `[0, inf]`.
fn local_bounds(rays: &LocalRays, t_min: f64, t_max: f64) -> Option<(Vec<f32>, Vec<f32>)> {
    if t_min == 0.0 && t_max == f64::INFINITY {
        // The default interval, the same in every ray's units.
        return None;
    }
    let lo = rays
        .scale
        .iter()
        .map(|&scale| {
            let x = t_min / scale;
            let f = x as f32;
            if (f as f64) < x {
                next_up(f)
            } else {
                f
            }
        })
        .collect();
    let hi = rays
        .scale
        .iter()
        .map(|&scale| {
            let x = t_max / scale;
            let f = x as f32;
            if (f as f64) > x {
                -next_up(-f)
            } else {
                f
            }
        })
        .collect();
    Some((lo, hi))
}

fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        x
    } else if x == 0.0 {
        f32::from_bits(1)
    } else if x > 0.0 {
        f32::from_bits(x.to_bits() + 1)
    } else {
        f32::from_bits(x.to_bits() - 1)
    }
}

fn check_interval(t_min: f64, t_max: f64) -> Result<()> {
    if t_min.is_nan() || t_min < 0.0 || t_min == f64::INFINITY {
        return Err(Error::arg(format!(
            "t_min must be finite and >= 0, got {t_min}"
        )));
    }
    if t_max.is_nan() || t_max < t_min {
        return Err(Error::arg(format!(
            "t_max must be >= t_min ({t_min}), got {t_max}"
        )));
    }
    Ok(())
}

fn check_finite(what: &str, v: &(impl Rows + ?Sized)) -> Result<()> {
    match (0..v.count()).find(|&i| !v.row(i).iter().all(|c| c.is_finite())) {
        Some(i) => Err(not_finite(what, i, v.row(i))),
        None => Ok(()),
    }
}

fn check_counts(origins: &(impl Rows + ?Sized), directions: &(impl Rows + ?Sized)) -> Result<()> {
    if origins.count() != directions.count() {
        return Err(Error::arg(format!(
            "origins and directions must have the same length, got {} and {}",
            origins.count(),
            directions.count()
        )));
    }
    Ok(())
}

/// One row, `.1` times (the direction of [`RayQuery::contains`]'s rays).
struct Repeated([f64; 3], usize);

impl Rows for Repeated {
    fn count(&self) -> usize {
        self.1
    }
    fn row(&self, _: usize) -> [f64; 3] {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{hash01, icosphere, unit_cube};

    #[test]
    fn ray_at_known_distance_with_normal_and_barycentrics() {
        let cube = Arc::new(unit_cube());
        let q = RayQuery::new(cube.clone());
        let hits = q
            .cast(&[[0.1, 0.2, -5.0]], &[[0.0, 0.0, 2.0]], 0.0, f64::INFINITY)
            .unwrap();
        assert_eq!(hits.t[0], 2.25); // z = -0.5 at t = 4.5 / 2
        assert_eq!(hits.normal[0], [0.0, 0.0, -1.0]);
        let id = hits.triangle[0] as usize;
        let [p0, p1, p2] = cube.world_corners(id);
        let [u, v] = hits.uv[0].map(|x| x as f64);
        let p = p0 * (1.0 - u - v) + p1 * u + p2 * v;
        assert!((p - DVec3::new(0.1, 0.2, -0.5)).length() < 1e-6, "{p:?}");
        // Interval: the far side only, then nothing.
        let far = q
            .cast(&[[0.1, 0.2, -5.0]], &[[0.0, 0.0, 2.0]], 2.5, f64::INFINITY)
            .unwrap();
        assert_eq!(far.t[0], 2.75);
        let none = q
            .cast(&[[0.1, 0.2, -5.0]], &[[0.0, 0.0, 2.0]], 0.0, 2.0)
            .unwrap();
        assert_eq!(none.triangle[0], -1);
        assert!(none.t[0].is_infinite());
        assert_eq!(
            q.occluded(&[[0.1, 0.2, -5.0]], &[[0.0, 0.0, 2.0]], 0.0, 2.0)
                .unwrap(),
            [false]
        );
        assert_eq!(
            q.occluded(&[[0.1, 0.2, -5.0]], &[[0.0, 0.0, 2.0]], 0.0, 2.25)
                .unwrap(),
            [true]
        );
        assert_eq!(
            q.count_intersections(&[[0.1, 0.2, -5.0]], &[[0.0, 0.0, 1.0]])
                .unwrap(),
            [2]
        );
    }

    #[test]
    fn contains_inside_and_outside_a_sphere() {
        let q = RayQuery::new(Arc::new(icosphere(3, 1.0)));
        let pts: Vec<[f64; 3]> = (0..2000u64)
            .map(|k| [0, 1, 2].map(|a| hash01(3 * k + a) * 3.0 - 1.5))
            .collect();
        let inside = q.contains(&pts).unwrap();
        for (p, i) in pts.iter().zip(inside) {
            let r = DVec3::from_array(*p).length();
            // The icosphere's faces lie within 1 - 0.005 of the sphere at level 3.
            if !(0.98..=1.0).contains(&r) {
                assert_eq!(i, r < 0.98, "{p:?} at radius {r}");
            }
        }
    }

    /// A camera's rays as rows (4x4 packets, partial tiles at the right and bottom edges)
    /// give `cast`'s answers bit for bit, perspective and orthographic, on a mesh far from the
    /// origin (so the local frame matters); a finite interval keeps to single rays.
    #[test]
    fn rows_in_packets_equal_single_rays() {
        use crate::camera::{Camera, Projection};
        let unit = crate::test_util::perturbed_icosphere(3, 1.0, 0.2);
        let w = unit.world_positions();
        let far = (0..w.len())
            .map(|i| (w.get(i) + DVec3::new(1e5, -3.0, 2.0)).to_array())
            .collect();
        let mesh = Arc::new(Mesh::from_f64(far, unit.triangles().to_vec()).unwrap());
        let q = RayQuery::new(mesh.clone());
        for projection in [Projection::Perspective, Projection::Orthographic] {
            let cam = Camera::fit(
                mesh.world_bounding_sphere().unwrap(),
                DVec3::new(0.3, -0.2, 1.0),
                DVec3::new(0.0, 1.0, 0.0),
                37,
                29,
                projection,
                40.0,
            )
            .unwrap();
            let (o, d) = cam.rays();
            let single = q.cast(&o, &d, 0.0, f64::INFINITY).unwrap();
            let rows = q.cast_rows(&o, &d, 37, 0.0, f64::INFINITY).unwrap();
            let bits = |h: &RayHits| {
                (
                    h.t.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
                    h.triangle.clone(),
                    h.uv.iter().map(|x| x.map(f32::to_bits)).collect::<Vec<_>>(),
                    h.normal
                        .iter()
                        .map(|x| x.map(f32::to_bits))
                        .collect::<Vec<_>>(),
                )
            };
            assert_eq!(bits(&rows), bits(&single), "{projection:?}");
            let hits = single.triangle.iter().filter(|&&i| i >= 0).count();
            assert!(hits > 200, "{hits} hits");
            let near = q.cast_rows(&o, &d, 37, 0.0, 1e3).unwrap();
            assert_eq!(bits(&near), bits(&q.cast(&o, &d, 0.0, 1e3).unwrap()));
        }
        // Rays through the diagonals splitting a cube's faces, where an edge function is zero
        // and the f64 fallback decides the hit: the packets' barycentrics are then the shared
        // test's too.
        let q = RayQuery::new(Arc::new(unit_cube()));
        let k = |i: usize| (i as f64 + 0.5) / 16.0 - 0.5;
        let o: Vec<[f64; 3]> = (0..256).map(|i| [k(i % 16), k(i / 16), -3.0]).collect();
        let d = vec![[0.0, 0.0, 1.0]; 256];
        let single = q.cast(&o, &d, 0.0, f64::INFINITY).unwrap();
        let rows = q.cast_rows(&o, &d, 16, 0.0, f64::INFINITY).unwrap();
        assert_eq!(rows, single);
        assert!(single.triangle.iter().all(|&i| i >= 0));
        let diagonal = (0..256).filter(|&i| i % 16 == i / 16 || i % 16 == 15 - i / 16);
        assert!(diagonal
            .map(|i| single.uv[i])
            .any(|[u, v]| u == 0.0 || v == 0.0 || u + v == 1.0));
    }

    /// Many rays at once (walked several at a time per thread) give each ray the answer it
    /// gets alone.
    #[test]
    fn rays_together_keep_their_own_answers() {
        let mesh = Arc::new(crate::test_util::perturbed_icosphere(3, 1.0, 0.2));
        let q = RayQuery::new(mesh.clone());
        let n = 3 * TASK + 17;
        let h = |k: u64| hash01(k) * 2.0 - 1.0;
        let o: Vec<[f64; 3]> = (0..n as u64)
            .map(|k| [0, 1, 2].map(|a| h(6 * k + a) * if k % 3 == 0 { 0.3 } else { 3.0 }))
            .collect();
        let d: Vec<[f64; 3]> = (0..n as u64)
            .map(|k| [3, 4, 5].map(|a| h(6 * k + a)))
            .collect();
        let all = q.cast(&o, &d, 0.1, 2.5).unwrap();
        let occluded = q.occluded(&o, &d, 0.1, 2.5).unwrap();
        let counts = q.count_intersections(&o, &d).unwrap();
        let mut hits = 0;
        for i in (0..n).step_by(7) {
            let one = q.cast(&o[i..=i], &d[i..=i], 0.1, 2.5).unwrap();
            assert_eq!(all.t[i].to_bits(), one.t[0].to_bits(), "ray {i}");
            assert_eq!(all.triangle[i], one.triangle[0], "ray {i}");
            assert_eq!(all.uv[i], one.uv[0], "ray {i}");
            assert_eq!(all.normal[i], one.normal[0], "ray {i}");
            if all.triangle[i] >= 0 {
                let id = all.triangle[i] as usize;
                assert_eq!(
                    one.normal[0],
                    unit_normal(mesh.world_corners(id), mesh.corners(id))
                );
            }
            assert_eq!(occluded[i], all.triangle[i] >= 0, "ray {i}");
            let c = q.count_intersections(&o[i..=i], &d[i..=i]).unwrap();
            assert_eq!(counts[i], c[0], "ray {i}");
            hits += (all.triangle[i] >= 0) as usize;
        }
        assert!(hits > n / 70, "{hits} hits");
    }

    /// A direction of any magnitude, subnormal to near `f64::MAX`, hits what the unit one hits,
    /// at `t` in units of its length (while that fits in f32).
    #[test]
    fn directions_of_any_magnitude_hit_alike() {
        let q = RayQuery::new(Arc::new(unit_cube()));
        let o = [[0.1, 0.2, -3.0]];
        let unit = q.cast(&o, &[[0.0, 0.0, 1.0]], 0.0, f64::INFINITY).unwrap();
        assert!(unit.triangle[0] >= 0);
        for s in [
            1e-310, 1e-300, 1e-30, 1e-3, 0.75, 1.0, 7.5, 1e30, 1e300, 1.7e308,
        ] {
            let d = [[0.0, 0.0, s]];
            let h = q.cast(&o, &d, 0.0, f64::INFINITY).unwrap();
            assert_eq!(h.triangle, unit.triangle, "scale {s}");
            assert_eq!(h.uv, unit.uv, "scale {s}");
            let want = unit.t[0] as f64 / s;
            if want < f32::MAX as f64 && want > f32::MIN_POSITIVE as f64 {
                assert!(
                    (h.t[0] as f64 / want - 1.0).abs() < 1e-6,
                    "scale {s}: {}",
                    h.t[0]
                );
            }
            let tilted = [[s * 1e-3, -s * 2e-3, s]];
            let h = q.cast(&o, &tilted, 0.0, f64::INFINITY).unwrap();
            assert!(h.triangle[0] >= 0, "scale {s}");
        }
    }

    #[test]
    fn bad_rays_are_errors_naming_the_argument() {
        let q = RayQuery::new(Arc::new(unit_cube()));
        let inf = f64::INFINITY;
        let e = q.cast(&[[f64::NAN, 0.0, 0.0]], &[[0.0, 0.0, 1.0]], 0.0, inf);
        assert!(e.unwrap_err().to_string().contains("origins"));
        let e = q.cast(&[[0.0; 3]], &[[0.0, inf, 1.0]], 0.0, inf);
        assert!(e.unwrap_err().to_string().contains("directions"));
        let e = q.cast(&[[0.0; 3]], &[[0.0; 3]], 0.0, inf);
        assert!(e.unwrap_err().to_string().contains("zero-length"));
        let e = q.cast(&[[0.0; 3]], &[[0.0, 0.0, 1.0]], 1.0, 0.5);
        assert!(e.unwrap_err().to_string().contains("t_max"));
        let e = q.cast(&[[0.0; 3]; 2], &[[0.0, 0.0, 1.0]], 0.0, inf);
        assert!(e.unwrap_err().to_string().contains("same length"));
        assert!(q.contains(&[[0.0, f64::NAN, 0.0]]).is_err());
    }
}
