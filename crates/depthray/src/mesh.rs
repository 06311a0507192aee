//! The one mesh type every loader produces and every method consumes: indexed triangles.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::geom::{DVec3, Vec3};

/// An indexed triangle mesh.
///
/// Invariants (checked by [`Mesh::new`]): every index is `< positions.len()`, every coordinate
/// is finite. Zero-area triangles and unreferenced vertices are allowed (they are counted by
/// [`Mesh::info`], never silently removed). A mesh may be empty.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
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
    /// Bounds of the referenced vertices.
    pub bounds: Aabb,
    /// Undirected edges used by exactly one triangle.
    pub boundary_edges: usize,
    /// Undirected edges used by three or more triangles.
    pub nonmanifold_edges: usize,
    /// Every undirected edge is shared by exactly two triangles (and there is at least one).
    pub watertight: bool,
}

impl Mesh {
    /// Builds a mesh, checking the invariants. `what` names the source in error messages.
    pub fn new(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh> {
        if let Some(i) = positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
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
        Ok(Mesh {
            positions,
            triangles,
        })
    }

    /// Builds a mesh whose invariants the caller has already checked (loaders).
    #[allow(dead_code)] // used by the loaders
    pub(crate) fn new_unchecked(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
        debug_assert!(Mesh::new(positions.clone(), triangles.clone()).is_ok());
        Mesh {
            positions,
            triangles,
        }
    }

    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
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

    /// Bounds of the vertices that triangles reference.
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

    /// See [`BoundingSphere`]. `None` for a mesh with no triangles.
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
            let [a, b, c] = self.corners(i).map(Vec3::as_f64);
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
            bounds: self.bounds(),
            boundary_edges: boundary,
            nonmanifold_edges: nonmanifold,
            watertight: !self.triangles.is_empty() && boundary == 0 && nonmanifold == 0,
        }
    }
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
        assert_eq!(info.bounds.max, Vec3::new(1.0, 1.0, 1.0));
        let tri = Mesh::new(p, vec![[0, 1, 2], [0, 0, 1]]).unwrap();
        let info = tri.info();
        assert!(!info.watertight);
        assert_eq!(info.degenerate_triangles, 1);
        assert_eq!(info.boundary_edges, 3);
    }
}
