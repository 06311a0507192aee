//! The one mesh type every loader produces and every method consumes: indexed triangles.
//!
//! A mesh holds its world positions as they came (f32 or f64, [`WorldPositions`]) and the f32
//! positions the methods trace, in the mesh's [`Frame`] (see [`crate::frame`]): the same
//! numbers rounded to f32 for a well-placed mesh, else coordinates local to its bounding box.
//! Memory: f64 positions add 24 bytes per vertex (the Dragon's 437k vertices: +10 MB); f32
//! input in the identity frame is stored once.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::geom::{DVec3, Vec3};

/// An indexed triangle mesh.
///
/// Invariants (checked by [`Mesh::new`] and [`Mesh::from_f64`]): every index is
/// `< positions.len()`, every coordinate is finite. Zero-area triangles and unreferenced
/// vertices are allowed (they are counted by [`Mesh::info`], never silently removed). A mesh
/// may be empty.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// The traced positions: world positions in [`Mesh::frame`], rounded to f32.
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// The positions as given, where they differ from `positions`.
    world: World,
    frame: Frame,
}

/// Where the world positions live.
#[derive(Clone, Debug, Default)]
enum World {
    /// They are `positions` (f32 input, identity frame).
    #[default]
    Traced,
    F32(Vec<[f32; 3]>),
    F64(Vec<[f64; 3]>),
}

/// A mesh's world positions, as given: f32 or f64.
#[derive(Clone, Copy, Debug)]
pub enum WorldPositions<'a> {
    F32(&'a [[f32; 3]]),
    F64(&'a [[f64; 3]]),
}

impl WorldPositions<'_> {
    pub fn len(&self) -> usize {
        match self {
            WorldPositions::F32(p) => p.len(),
            WorldPositions::F64(p) => p.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    #[inline]
    pub fn get(&self, i: usize) -> DVec3 {
        match self {
            WorldPositions::F32(p) => Vec3::from_array(p[i]).as_f64(),
            WorldPositions::F64(p) => DVec3::from_array(p[i]),
        }
    }
}

impl Default for Frame {
    fn default() -> Frame {
        Frame::IDENTITY
    }
}

/// Axis-aligned bounding box; `min > max` (both infinite) for an empty set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY),
        max: Vec3::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY),
    };
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    pub fn center(&self) -> DVec3 {
        (self.min.as_f64() + self.max.as_f64()) * 0.5
    }
    /// The box of both.
    pub fn union(self, o: Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    /// The box of `points` (all of them, referenced or not), in parallel.
    pub fn of_points(points: &[[f32; 3]]) -> Aabb {
        points
            .par_chunks(3 * CORNER_TASK)
            .map(|ps| {
                let mut b = Aabb::EMPTY;
                for &p in ps {
                    b.grow(Vec3::from_array(p));
                }
                b
            })
            .reduce(|| Aabb::EMPTY, Aabb::union)
    }
}

/// Triangles per task of the passes over every corner ([`Mesh::bounds`],
/// [`Mesh::bounding_sphere`]): parallel, and the same result in any order (minima and
/// maxima).
const CORNER_TASK: usize = 1 << 15;

/// A sphere enclosing every referenced vertex: centre of the bounding box, radius the largest
/// distance from it (not the minimal sphere, but deterministic and within a factor sqrt(3)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundingSphere {
    pub center: DVec3,
    pub radius: f64,
}

/// What [`Mesh::info`] reports: counts, bounds, degeneracies, watertightness.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshInfo {
    pub vertices: usize,
    pub triangles: usize,
    /// Vertices no triangle uses.
    pub unreferenced_vertices: usize,
    /// Triangles with zero area (repeated index or collinear corners, exact test in f64).
    pub degenerate_triangles: usize,
    /// Bounds of the referenced vertices in world units (`None` without triangles).
    pub bounds: Option<(DVec3, DVec3)>,
    /// Undirected edges used by exactly one triangle.
    pub boundary_edges: usize,
    /// Undirected edges used by three or more triangles.
    pub nonmanifold_edges: usize,
    /// Every undirected edge is shared by exactly two triangles (and there is at least one).
    pub watertight: bool,
}

impl Mesh {
    /// Builds a mesh from f32 positions, checking the invariants.
    pub fn new(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh> {
        check(&positions, &triangles)?;
        Ok(Mesh::new_unchecked(positions, triangles))
    }

    /// Builds a mesh from f64 positions, kept as given (traced in the mesh's frame).
    pub fn from_f64(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh> {
        check(&positions, &triangles)?;
        Ok(Mesh::from_f64_unchecked(positions, triangles))
    }

    /// [`Mesh::new`] for invariants the caller has already checked (loaders).
    pub(crate) fn new_unchecked(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
        debug_assert!(check(&positions, &triangles).is_ok());
        let frame = Frame::for_bounds(world_bounds(WorldPositions::F32(&positions), &triangles));
        if frame.is_identity() {
            return Mesh {
                positions,
                triangles,
                world: World::Traced,
                frame,
            };
        }
        let traced = to_traced(WorldPositions::F32(&positions), &frame);
        Mesh {
            positions: traced,
            triangles,
            world: World::F32(positions),
            frame,
        }
    }

    /// [`Mesh::from_f64`] for invariants the caller has already checked (loaders).
    pub(crate) fn from_f64_unchecked(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
        debug_assert!(check(&positions, &triangles).is_ok());
        let frame = Frame::for_bounds(world_bounds(WorldPositions::F64(&positions), &triangles));
        let traced = to_traced(WorldPositions::F64(&positions), &frame);
        Mesh {
            positions: traced,
            triangles,
            world: World::F64(positions),
            frame,
        }
    }

    /// The positions the methods trace: world positions in [`Mesh::frame`], rounded to f32
    /// (the world positions rounded to f32 when the frame is the identity).
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }

    /// The positions as given (f32 or f64), in world units.
    pub fn world_positions(&self) -> WorldPositions<'_> {
        match &self.world {
            World::Traced => WorldPositions::F32(&self.positions),
            World::F32(p) => WorldPositions::F32(p),
            World::F64(p) => WorldPositions::F64(p),
        }
    }

    /// Whether the world positions are the traced ones themselves (f32 input in the identity
    /// frame): then [`Mesh::world_corners`] equals [`Mesh::corners`] converted to f64.
    pub fn world_is_traced(&self) -> bool {
        matches!(self.world, World::Traced)
    }

    /// The frame [`Mesh::positions`] are in.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// The world corners of triangle `i`, in f64.
    pub fn world_corners(&self, i: usize) -> [DVec3; 3] {
        let w = self.world_positions();
        self.triangles[i].map(|k| w.get(k as usize))
    }

    /// Bounds of the referenced vertices in world units (f64), `None` without triangles.
    pub fn world_bounds(&self) -> Option<(DVec3, DVec3)> {
        world_bounds(self.world_positions(), &self.triangles)
    }

    /// [`Mesh::bounding_sphere`] mapped to world units: what cameras are fitted to. Made from
    /// the traced positions, so that in the identity frame it is the sphere of the positions
    /// rounded to f32, bit for bit as it always was (and within f32 rounding of the sphere of
    /// the world positions in any frame).
    pub fn world_bounding_sphere(&self) -> Option<BoundingSphere> {
        let s = self.bounding_sphere()?;
        Some(BoundingSphere {
            center: self.frame.to_world(s.center),
            radius: s.radius * self.frame.scale(),
        })
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    pub fn num_triangles(&self) -> usize {
        self.triangles.len()
    }
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The three corners of triangle `i`.
    #[inline(always)]
    pub fn corners(&self, i: usize) -> [Vec3; 3] {
        let t = self.triangles[i];
        [
            Vec3::from_array(self.positions[t[0] as usize]),
            Vec3::from_array(self.positions[t[1] as usize]),
            Vec3::from_array(self.positions[t[2] as usize]),
        ]
    }

    /// Bounds of the traced positions that triangles reference (in [`Mesh::frame`]; see
    /// [`Mesh::world_bounds`] for world units).
    pub fn bounds(&self) -> Aabb {
        self.triangles
            .par_chunks(CORNER_TASK)
            .map(|ts| {
                let mut b = Aabb::EMPTY;
                for t in ts {
                    for &k in t {
                        b.grow(Vec3::from_array(self.positions[k as usize]));
                    }
                }
                b
            })
            .reduce(|| Aabb::EMPTY, Aabb::union)
    }

    /// See [`BoundingSphere`], of the traced positions (in [`Mesh::frame`]; see
    /// [`Mesh::world_bounding_sphere`] for world units). `None` for a mesh with no triangles.
    pub fn bounding_sphere(&self) -> Option<BoundingSphere> {
        let b = self.bounds();
        if b.is_empty() {
            return None;
        }
        let center = b.center();
        let r2 = self
            .triangles
            .par_chunks(CORNER_TASK)
            .map(|ts| {
                let mut r2: f64 = 0.0;
                for t in ts {
                    for &k in t {
                        let d = Vec3::from_array(self.positions[k as usize]).as_f64() - center;
                        r2 = r2.max(d.dot(d));
                    }
                }
                r2
            })
            .reduce(|| 0.0, f64::max);
        Some(BoundingSphere {
            center,
            radius: r2.sqrt(),
        })
    }

    /// Counts, bounds, degeneracies and watertightness (O(M log M)).
    pub fn info(&self) -> MeshInfo {
        let mut used = vec![false; self.positions.len()];
        let mut degenerate = 0;
        let mut edges: Vec<u64> = Vec::with_capacity(self.triangles.len() * 3);
        for (i, t) in self.triangles.iter().enumerate() {
            for &k in t {
                used[k as usize] = true;
            }
            let [a, b, c] = self.world_corners(i);
            if (b - a).cross(c - a) == DVec3::default() {
                degenerate += 1;
            }
            for (p, q) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (lo, hi) = if p < q { (p, q) } else { (q, p) };
                edges.push(((lo as u64) << 32) | hi as u64);
            }
        }
        edges.sort_unstable();
        let (mut boundary, mut nonmanifold) = (0, 0);
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j] == edges[i] {
                j += 1;
            }
            match j - i {
                1 => boundary += 1,
                2 => {}
                _ => nonmanifold += 1,
            }
            i = j;
        }
        MeshInfo {
            vertices: self.positions.len(),
            triangles: self.triangles.len(),
            unreferenced_vertices: used.iter().filter(|u| !**u).count(),
            degenerate_triangles: degenerate,
            bounds: self.world_bounds(),
            boundary_edges: boundary,
            nonmanifold_edges: nonmanifold,
            watertight: !self.triangles.is_empty() && boundary == 0 && nonmanifold == 0,
        }
    }
}

/// A coordinate type positions and ray queries' rows may come in: `f32` or `f64` (an f32
/// widens exactly).
pub trait Coord: Copy + std::fmt::Debug + Into<f64> + Send + Sync {
    fn finite(self) -> bool;
}
impl Coord for f32 {
    fn finite(self) -> bool {
        self.is_finite()
    }
}
impl Coord for f64 {
    fn finite(self) -> bool {
        self.is_finite()
    }
}

/// The rows of a flat buffer of `3 n` values (an (n, 3) array of vertex positions in C
/// order), copied by the threads of the current pool.
pub fn rows3<T: Copy + Default + Send + Sync>(flat: &[T]) -> Vec<[T; 3]> {
    const ROWS: usize = 1024;
    let mut out = vec![[T::default(); 3]; flat.len() / 3];
    out.par_chunks_mut(ROWS)
        .zip(flat.par_chunks(3 * ROWS))
        .for_each(|(rows, src)| {
            for (r, s) in rows.iter_mut().zip(src.chunks_exact(3)) {
                *r = [s[0], s[1], s[2]];
            }
        });
    out
}

/// The invariants of [`Mesh`].
fn check<T: Coord>(positions: &[[T; 3]], triangles: &[[u32; 3]]) -> Result<()> {
    if let Some(i) = positions.iter().position(|p| !p.iter().all(|c| c.finite())) {
        return Err(Error::InvalidMesh(format!(
            "vertex {i} has a non-finite coordinate {:?}",
            positions[i]
        )));
    }
    let n = positions.len() as u64;
    if let Some(i) = triangles
        .iter()
        .position(|t| t.iter().any(|&k| k as u64 >= n))
    {
        return Err(Error::InvalidMesh(format!(
            "triangle {i} has index out of range {:?} (mesh has {n} vertices)",
            triangles[i]
        )));
    }
    Ok(())
}

/// World bounds of the referenced vertices, in parallel.
fn world_bounds(w: WorldPositions<'_>, triangles: &[[u32; 3]]) -> Option<(DVec3, DVec3)> {
    let inf = f64::INFINITY;
    let empty = (DVec3::new(inf, inf, inf), DVec3::new(-inf, -inf, -inf));
    let (min, max) = triangles
        .par_chunks(CORNER_TASK)
        .map(|ts| {
            let (mut lo, mut hi) = empty;
            for t in ts {
                for &k in t {
                    let p = w.get(k as usize);
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
            (lo, hi)
        })
        .reduce(|| empty, |a, b| (a.0.min(b.0), a.1.max(b.1)));
    (min.x <= max.x).then_some((min, max))
}

/// The traced positions: `frame.to_local` of every world position, rounded once to f32.
fn to_traced(w: WorldPositions<'_>, frame: &Frame) -> Vec<[f32; 3]> {
    (0..w.len())
        .into_par_iter()
        .map(|i| frame.to_local(w.get(i)).as_f32().to_array())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_indices_and_nan() {
        assert!(Mesh::new(vec![[0.0; 3]; 2], vec![[0, 1, 2]]).is_err());
        assert!(Mesh::new(vec![[f32::NAN, 0.0, 0.0]; 3], vec![[0, 1, 2]]).is_err());
        assert!(Mesh::new(vec![], vec![]).is_ok());
    }

    #[test]
    fn tetrahedron_is_watertight_and_triangle_is_not() {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [5.0, 5.0, 5.0],
        ];
        let tet = Mesh::new(p.clone(), vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]).unwrap();
        let info = tet.info();
        assert!(info.watertight);
        assert_eq!(info.unreferenced_vertices, 1);
        assert_eq!(info.bounds.unwrap().1, DVec3::new(1.0, 1.0, 1.0));
        let tri = Mesh::new(p, vec![[0, 1, 2], [0, 0, 1]]).unwrap();
        let info = tri.info();
        assert!(!info.watertight);
        assert_eq!(info.degenerate_triangles, 1);
        assert_eq!(info.boundary_edges, 3);
    }
}
