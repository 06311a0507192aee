//! Scenes of several meshes: instances (a mesh and its world-from-mesh transform), the merged
//! world-space mesh they make, and the map from a merged triangle id back to its instance and
//! its triangle within its mesh.
//!
//! The merged mesh defines what a scene looks like: its triangles in instance order, each
//! instance's world vertices transformed in f64 and kept in f64, traced in the merged mesh's
//! frame. Every method renders a scene bit for bit like that mesh. `bvh` never makes it: it
//! shares each mesh's geometry between its instances and builds each triangle of the merge on
//! the fly ([`crate::methods::instanced_bvh`]). The methods that project every triangle render
//! the merged mesh itself, which costs one copy of every instance's vertices and triangles
//! (about 48 bytes per triangle) plus the method's structure over all of them, so they refuse a
//! scene whose merge exceeds [`MAX_MERGED_TRIANGLES`]. A single instance with the identity
//! transform is not copied. The map costs 4 bytes per instance.

use std::sync::Arc;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::geom::DVec3;
use crate::image::PARALLEL_PIXELS;
use crate::mesh::{BoundingSphere, Mesh};

/// Most triangles a scene may hold: triangle ids are `i32` in images.
pub const MAX_SCENE_TRIANGLES: usize = i32::MAX as usize;

/// Most instances a scene may hold (each costs about 300 bytes: its entry here and its part of
/// [`crate::methods::instanced_bvh`]), so a scene of millions of instances has bounded memory.
pub const MAX_INSTANCES: usize = 1 << 22;

/// The check behind [`MAX_INSTANCES`]: an error naming the count and the limit.
pub fn check_instance_count(n: usize) -> Result<()> {
    if n > MAX_INSTANCES {
        return Err(Error::arg(format!(
            "a scene of {n} instances is more than the {MAX_INSTANCES} instances a scene may hold"
        )));
    }
    Ok(())
}

/// Most triangles the merged mesh of several instances may hold (about 3 GB with a method's
/// structure): what the methods that render the merged mesh accept. `bvh` shares geometry and
/// has no such limit.
pub const MAX_MERGED_TRIANGLES: usize = 1 << 25;

/// A row-major affine 4x4 world-from-mesh transform: finite, last row `[0, 0, 0, 1]`, and an
/// invertible 3x3 part (checked by [`Transform::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform(pub [[f64; 4]; 4]);

impl Transform {
    pub const IDENTITY: Transform = Transform([
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]);

    /// A translation by `(x, y, z)` (finite, so always a valid transform).
    pub fn translation(x: f64, y: f64, z: f64) -> Transform {
        let mut m = Transform::IDENTITY.0;
        m[0][3] = x;
        m[1][3] = y;
        m[2][3] = z;
        Transform(m)
    }

    /// Checks the matrix; the error says what is wrong (the caller names the instance).
    pub fn new(m: [[f64; 4]; 4]) -> Result<Transform> {
        if !m.iter().flatten().all(|v| v.is_finite()) {
            return Err(Error::arg(format!(
                "transform has a non-finite entry: {m:?}"
            )));
        }
        if m[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(Error::arg(format!(
                "transform must be affine (last row [0, 0, 0, 1]), got last row {:?}",
                m[3]
            )));
        }
        let t = Transform(m);
        let det = t.determinant();
        // Relative to the scale of the rows, so that a tiny but well-shaped scale passes.
        let scale: f64 = (0..3)
            .map(|i| (0..3).map(|j| m[i][j] * m[i][j]).sum::<f64>().sqrt())
            .product();
        if det.abs() <= 1e-12 * scale || scale == 0.0 {
            return Err(Error::arg(format!(
                "transform is singular (determinant {det:e}): {m:?}"
            )));
        }
        Ok(t)
    }

    /// The determinant of the 3x3 part.
    pub fn determinant(&self) -> f64 {
        let m = &self.0;
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }

    pub fn is_identity(&self) -> bool {
        *self == Transform::IDENTITY
    }

    /// `M * [p, 1]`.
    #[inline]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        let m = &self.0;
        let row = |i: usize| m[i][0] * p.x + m[i][1] * p.y + m[i][2] * p.z + m[i][3];
        DVec3::new(row(0), row(1), row(2))
    }

    /// `self * o`: `o` applied first.
    pub fn then(&self, o: &Transform) -> Transform {
        let (a, b) = (&self.0, &o.0);
        let mut m = [[0.0; 4]; 4];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        Transform(m)
    }
}

/// One placed mesh.
#[derive(Clone, Debug)]
pub struct Instance {
    pub mesh: Arc<Mesh>,
    pub world_from_mesh: Transform,
}

/// Where each instance's triangles start in the merged mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InstanceMap {
    /// `first[k]`: the merged id of instance `k`'s triangle 0; ascending; one entry per
    /// instance.
    first: Vec<u32>,
}

impl InstanceMap {
    /// The map of `instances`, without merging them.
    pub fn of(instances: &Instances) -> InstanceMap {
        let mut next = 0u32;
        let first = instances
            .items()
            .iter()
            .map(|i| {
                let f = next;
                next += i.mesh.num_triangles() as u32;
                f
            })
            .collect();
        InstanceMap { first }
    }

    pub fn num_instances(&self) -> usize {
        self.first.len()
    }

    /// `(instance, triangle within its mesh)` of merged triangle `id` (which must be in range).
    #[inline]
    pub fn locate(&self, id: u32) -> (u32, u32) {
        // The last instance whose first triangle is <= id (empty instances are skipped over).
        let k = self.first.partition_point(|&f| f <= id) - 1;
        (k as u32, id - self.first[k])
    }

    /// Turns merged triangle ids (`-1` = miss) into local ones in place and returns the
    /// instance ids (`-1` = miss), in parallel. With one instance (or none) the ids are local
    /// already: only the instance ids are written, without a search per pixel.
    pub fn split(&self, triangle_id: &mut [i32]) -> Vec<i32> {
        let mut instance = Vec::new();
        let pixels = triangle_id.par_iter_mut().with_min_len(PARALLEL_PIXELS);
        if self.first.len() <= 1 {
            // `-1` for a miss, `0` for a hit: the id's sign spread over its bits.
            pixels.map(|id| *id >> 31).collect_into_vec(&mut instance);
        } else {
            pixels
                .map(|id| {
                    if *id < 0 {
                        return -1;
                    }
                    let (k, local) = self.locate(*id as u32);
                    *id = local as i32;
                    k as i32
                })
                .collect_into_vec(&mut instance);
        }
        instance
    }
}

/// Instances with checked transforms; the list may be empty.
#[derive(Clone, Debug, Default)]
pub struct Instances {
    items: Vec<Instance>,
}

impl Instances {
    /// Checks the number of instances (at most
    /// [`MAX_INSTANCES`]), the total size (at most
    /// [`MAX_SCENE_TRIANGLES`]), both before any copy, and the transforms.
    pub fn new(items: Vec<Instance>) -> Result<Instances> {
        check_instance_count(items.len())?;
        let total: usize = items.iter().map(|i| i.mesh.num_triangles()).sum();
        if total > MAX_SCENE_TRIANGLES {
            return Err(Error::arg(format!(
                "a scene of {} instances has {total} triangles, more than the {MAX_SCENE_TRIANGLES} \
                 a merged scene can hold",
                items.len()
            )));
        }
        for (k, it) in items.iter().enumerate() {
            Transform::new(it.world_from_mesh.0)
                .map_err(|e| Error::arg(format!("instance {k}: {e}")))?;
        }
        Ok(Instances { items })
    }

    /// One mesh with the identity transform.
    pub fn single(mesh: Arc<Mesh>) -> Instances {
        Instances {
            items: vec![Instance {
                mesh,
                world_from_mesh: Transform::IDENTITY,
            }],
        }
    }

    pub fn items(&self) -> &[Instance] {
        &self.items
    }

    pub fn num_triangles(&self) -> usize {
        self.items.iter().map(|i| i.mesh.num_triangles()).sum()
    }

    /// The bounding sphere of the instances' triangles in world space, as
    /// [`Mesh::bounding_sphere`] defines one (the bounding box's centre, the largest distance
    /// from it to a corner), computed in f64 without merging; `None` without triangles. It may
    /// differ in the last bits from the merged mesh's, which is measured on the merged
    /// positions rounded into their frame.
    pub fn world_bounding_sphere(&self) -> Option<BoundingSphere> {
        use rayon::prelude::*;
        let each = |it: &Instance, f: &mut dyn FnMut(DVec3)| {
            let world = it.mesh.world_positions();
            for t in it.mesh.triangles() {
                for &k in t {
                    f(it.world_from_mesh.apply(world.get(k as usize)));
                }
            }
        };
        let inf = DVec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let (lo, hi) = self
            .items
            .par_iter()
            .map(|it| {
                let (mut lo, mut hi) = (inf, inf * -1.0);
                each(it, &mut |p| (lo, hi) = (lo.min(p), hi.max(p)));
                (lo, hi)
            })
            .reduce(|| (inf, inf * -1.0), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        if lo.x > hi.x || lo.x.is_nan() {
            return None;
        }
        let center = (lo + hi) * 0.5;
        let r2 = self
            .items
            .par_iter()
            .map(|it| {
                let mut r2: f64 = 0.0;
                each(it, &mut |p| r2 = r2.max((p - center).dot(p - center)));
                r2
            })
            .reduce(|| 0.0, f64::max);
        Some(BoundingSphere {
            center,
            radius: r2.sqrt(),
        })
    }

    /// One instance with the identity transform: the merged mesh is that mesh.
    pub fn is_single_identity(&self) -> bool {
        matches!(self.items.as_slice(), [only] if only.world_from_mesh.is_identity())
    }

    /// Refuses a merged mesh over [`MAX_MERGED_TRIANGLES`], naming the method that needs it.
    pub fn check_mergeable(&self, method: &str) -> Result<()> {
        let total = self.num_triangles();
        if !self.is_single_identity() && total > MAX_MERGED_TRIANGLES {
            return Err(Error::arg(format!(
                "method {method} renders the merged mesh of a scene's instances, and this scene \
                 of {} instances merges into {total} triangles, more than its limit of \
                 {MAX_MERGED_TRIANGLES}; method bvh (or auto) shares geometry between \
                 instances and takes it",
                self.items.len()
            )));
        }
        Ok(())
    }

    /// The merged world-space mesh (instance order, each instance's world vertices transformed in
    /// f64 and kept in f64) and its map. One identity instance is returned as is.
    pub fn merged(&self) -> Result<(Arc<Mesh>, InstanceMap)> {
        if let [only] = self.items.as_slice() {
            if only.world_from_mesh.is_identity() {
                return Ok((only.mesh.clone(), InstanceMap { first: vec![0] }));
            }
        }
        let vertices: usize = self.items.iter().map(|i| i.mesh.positions().len()).sum();
        if vertices > u32::MAX as usize {
            return Err(Error::arg(format!(
                "a scene of {} instances has {vertices} vertices, more than 2^32",
                self.items.len()
            )));
        }
        let mut positions: Vec<[f64; 3]> = Vec::with_capacity(vertices);
        let mut triangles = Vec::with_capacity(self.num_triangles());
        let mut first = Vec::with_capacity(self.items.len());
        for it in &self.items {
            let base = positions.len() as u32;
            first.push(triangles.len() as u32);
            let m = &it.world_from_mesh;
            let world = it.mesh.world_positions();
            positions.extend((0..world.len()).map(|i| m.apply(world.get(i)).to_array()));
            triangles.extend(it.mesh.triangles().iter().map(|t| t.map(|i| i + base)));
        }
        let mesh = Mesh::from_f64(positions, triangles)
            .map_err(|e| Error::arg(format!("the merged scene: {e}")))?;
        Ok((Arc::new(mesh), InstanceMap { first }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transforms_are_checked() {
        let mut m = Transform::IDENTITY.0;
        m[0][0] = f64::NAN;
        assert!(Transform::new(m)
            .unwrap_err()
            .to_string()
            .contains("non-finite"));
        let mut m = Transform::IDENTITY.0;
        m[2][2] = 0.0;
        assert!(Transform::new(m)
            .unwrap_err()
            .to_string()
            .contains("singular"));
        let mut m = Transform::IDENTITY.0;
        m[3][0] = 1.0;
        assert!(Transform::new(m)
            .unwrap_err()
            .to_string()
            .contains("affine"));
        let small = Transform::new([
            [1e-6, 0.0, 0.0, 0.0],
            [0.0, 1e-6, 0.0, 0.0],
            [0.0, 0.0, 1e-6, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]);
        assert!(small.is_ok());
        let t = Transform::translation(1.0, 2.0, 3.0).then(&Transform::translation(1.0, 0.0, 0.0));
        assert_eq!(t.apply(DVec3::default()), DVec3::new(2.0, 2.0, 3.0));
    }

    #[test]
    fn map_locates_and_skips_empty_instances() {
        let tri = Arc::new(
            Mesh::new(
                vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                vec![[0, 1, 2]; 3],
            )
            .unwrap(),
        );
        let empty = Arc::new(Mesh::default());
        let inst = |mesh: &Arc<Mesh>, x| Instance {
            mesh: mesh.clone(),
            world_from_mesh: Transform::translation(x, 0.0, 0.0),
        };
        let s = Instances::new(vec![inst(&tri, 0.0), inst(&empty, 1.0), inst(&tri, 2.0)]).unwrap();
        let (mesh, map) = s.merged().unwrap();
        assert_eq!(mesh.num_triangles(), 6);
        assert_eq!(map.locate(2), (0, 2));
        assert_eq!(map.locate(3), (2, 0));
        assert_eq!(mesh.positions()[3], [2.0, 0.0, 0.0]);
        let mut ids = vec![-1, 0, 5];
        assert_eq!(map.split(&mut ids), vec![-1, 0, 2]);
        assert_eq!(ids, vec![-1, 0, 2]);
        // Across the chunks of the parallel pass, and with one instance (ids kept as they are).
        let n = 3 * PARALLEL_PIXELS + 5;
        let merged: Vec<i32> = (0..n as i32)
            .map(|i| if i % 7 == 0 { -1 } else { i % 6 })
            .collect();
        let mut ids = merged.clone();
        let inst_ids = map.split(&mut ids);
        for ((&m, &local), &k) in merged.iter().zip(&ids).zip(&inst_ids) {
            let want = if m < 0 {
                (-1, -1)
            } else {
                let (k, local) = map.locate(m as u32);
                (local as i32, k as i32)
            };
            assert_eq!((local, k), want, "merged id {m}");
        }
        let one = Instances::new(vec![inst(&tri, 0.0)]).unwrap();
        let (_, map1) = one.merged().unwrap();
        let mut ids = merged.iter().map(|&m| m.min(2)).collect::<Vec<_>>();
        let before = ids.clone();
        let inst_ids = map1.split(&mut ids);
        assert_eq!(ids, before);
        assert!(inst_ids
            .iter()
            .zip(&ids)
            .all(|(&k, &id)| k == if id < 0 { -1 } else { 0 }));
        let bad = Instance {
            mesh: tri,
            world_from_mesh: Transform([[0.0; 4]; 4]),
        };
        let e = Instances::new(vec![bad]).unwrap_err().to_string();
        assert!(e.contains("instance 0"), "{e}");
    }
}
