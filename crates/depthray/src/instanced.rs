//! A method prepared for a scene of several meshes, with the map back to (instance, triangle
//! within its mesh) and the per-pixel surface outputs of a view.
//!
//! Which method shares geometry: `bvh` (and `auto` wherever it resolves to `bvh`) traces the
//! instances through one BVH per distinct mesh ([`SharedBvh`]) and never merges them. The
//! methods that project every triangle of the mesh per view (`raster`, `naive`, `enhanced`,
//! `enhanced-fast`, `zbuffer-naive`) render the merged mesh ([`crate::instances`]), up to
//! [`MAX_MERGED_TRIANGLES`] triangles, and refuse a larger merge with an error naming the
//! limit; `auto` then takes `bvh` wherever it would have taken `raster` over that limit.
//! Streaming the instances through these methods per view would keep their memory to one
//! mesh, but their per-view structures (raster's bins, `enhanced`'s sorted boxes) are sized
//! by the triangles in view, so the saving would hold only for scenes mostly out of view.
//!
//! Both render the merged mesh's image bit for bit. A shared scene makes the merged mesh only
//! when asked for it whole ([`InstancedScene::mesh`]): ray queries, panoramic and clipped
//! cameras go through the shared BVH ([`crate::query`] over [`SharedBvh`]), and surface
//! outputs (normals, points, uv) are computed from the triangles made as in the merge
//! ([`SharedBvh::triangle`]).

use std::sync::{Arc, OnceLock};

use crate::camera::Camera;
use crate::cancel::{with_token, Cancel};
use crate::error::Result;
use crate::image::DepthImage;
use crate::instances::{InstanceMap, Instances, MAX_MERGED_TRIANGLES};
use crate::mesh::Mesh;
use crate::methods::instanced_bvh::SharedBvh;
use crate::methods::{auto::Plan, Method, RenderOptions, Rendered};
use crate::query::RayQuery;
use crate::scene::Scene;
use crate::stats::Stats;
use crate::surface::{surface, surface_of, Surface, SurfaceRequest};

/// A method prepared for some instances, with what rebuilds it: the instances, the method
/// asked for and the plan `auto` was resolved for.
pub struct InstancedScene {
    traced: Traced,
    pub map: InstanceMap,
    /// The method as asked (`auto` unresolved).
    pub requested: Method,
    pub plan: Plan,
    /// Seconds spent preparing the method (BVH builds).
    pub build_s: f64,
    /// The merged mesh of a shared scene, made on first need.
    merged: OnceLock<Arc<Mesh>>,
    /// Ray queries of a shared scene (through its shared BVH), made on first need.
    rays: OnceLock<RayQuery>,
}

/// How the scene is traced.
enum Traced {
    /// The merged mesh and a method prepared for it.
    Merged { scene: Scene, instances: Instances },
    /// `bvh` over shared geometry.
    Shared(Arc<SharedBvh>),
}

/// A view of an [`InstancedScene`]: the image (triangle ids local to their mesh), the instance
/// of each pixel (`-1` = miss), the requested surface outputs and the statistics (the surface
/// outputs' time is not counted in them).
#[derive(Clone, Debug)]
pub struct SceneRender {
    pub image: DepthImage,
    pub instance_id: Vec<i32>,
    pub surface: Surface,
    pub stats: Stats,
}

/// The concrete method for `instances`: `auto` resolved for the scene's total triangles, and
/// `bvh` instead of `raster` where the merge would exceed [`MAX_MERGED_TRIANGLES`].
fn resolve(instances: &Instances, method: Method, plan: &Plan) -> Method {
    let total = instances.num_triangles();
    match method.resolve(total, plan) {
        Method::Raster if method == Method::Auto && total > MAX_MERGED_TRIANGLES => Method::Bvh,
        m => m,
    }
}

/// Whether `method` (resolved) traces `instances` with shared geometry.
fn shares(instances: &Instances, method: Method) -> bool {
    method == Method::Bvh && !instances.is_single_identity()
}

impl InstancedScene {
    pub fn new(instances: Instances, method: Method, plan: Plan) -> Result<InstancedScene> {
        let concrete = resolve(&instances, method, &plan);
        if shares(&instances, concrete) {
            return InstancedScene::shared(instances, None, method, plan);
        }
        instances.check_mergeable(method.name())?;
        let merged = instances.merged()?;
        InstancedScene::with_merged(instances, merged, method, plan)
    }

    /// [`InstancedScene::new`] with the instances already merged (`instances.merged()`).
    pub fn with_merged(
        instances: Instances,
        (mesh, map): (Arc<Mesh>, InstanceMap),
        method: Method,
        plan: Plan,
    ) -> Result<InstancedScene> {
        let concrete = resolve(&instances, method, &plan);
        if shares(&instances, concrete) {
            return InstancedScene::shared(instances, Some(mesh), method, plan);
        }
        instances.check_mergeable(method.name())?;
        let scene = Scene::with_plan(mesh, method, &plan)?;
        Ok(InstancedScene {
            build_s: scene.build_s,
            traced: Traced::Merged { scene, instances },
            map,
            requested: method,
            plan,
            merged: OnceLock::new(),
            rays: OnceLock::new(),
        })
    }

    fn shared(
        instances: Instances,
        merged: Option<Arc<Mesh>>,
        method: Method,
        plan: Plan,
    ) -> Result<InstancedScene> {
        let map = InstanceMap::of(&instances);
        let bvh = Arc::new(SharedBvh::new(instances)?);
        let cell = OnceLock::new();
        if let Some(m) = merged {
            let _ = cell.set(m);
        }
        Ok(InstancedScene {
            build_s: bvh.build_s,
            traced: Traced::Shared(bvh),
            map,
            requested: method,
            plan,
            merged: cell,
            rays: OnceLock::new(),
        })
    }

    pub fn instances(&self) -> &Instances {
        match &self.traced {
            Traced::Merged { instances, .. } => instances,
            Traced::Shared(bvh) => bvh.instances(),
        }
    }

    /// The concrete method in use (`auto` resolved).
    pub fn method(&self) -> Method {
        match &self.traced {
            Traced::Merged { scene, .. } => scene.method(),
            Traced::Shared(_) => Method::Bvh,
        }
    }

    /// Whether the instances share geometry (see the module docs).
    pub fn is_shared(&self) -> bool {
        matches!(self.traced, Traced::Shared(_))
    }

    /// The merged mesh: the one the method renders, or for a shared scene the one its image
    /// equals, made on first call (it costs what merging costs).
    pub fn mesh(&self) -> Result<Arc<Mesh>> {
        match &self.traced {
            Traced::Merged { scene, .. } => Ok(scene.mesh().clone()),
            Traced::Shared(bvh) => {
                if let Some(m) = self.merged.get() {
                    return Ok(m.clone());
                }
                let (m, _) = bvh.instances().merged()?;
                Ok(self.merged.get_or_init(|| m).clone())
            }
        }
    }

    /// Whether the merged mesh exists: always for a scene that renders it, for a shared scene
    /// only once [`InstancedScene::mesh`] was asked for.
    pub fn has_merged(&self) -> bool {
        match &self.traced {
            Traced::Merged { .. } => true,
            Traced::Shared(_) => self.merged.get().is_some(),
        }
    }

    /// The bounding sphere views are fitted to: the merged mesh's where the scene renders it,
    /// else the instances' (computed without merging, see [`Instances::world_bounding_sphere`]).
    pub fn world_bounding_sphere(&self) -> Option<crate::mesh::BoundingSphere> {
        match &self.traced {
            Traced::Merged { scene, .. } => scene.mesh().world_bounding_sphere(),
            Traced::Shared(bvh) => bvh.instances().world_bounding_sphere(),
        }
    }

    /// Ray queries on the scene (see [`crate::query`]): the merged mesh's answers, for a
    /// shared scene through its shared BVH, without merging.
    pub fn ray_query(&self) -> Result<&RayQuery> {
        match &self.traced {
            Traced::Merged { scene, .. } => Ok(scene.ray_query()),
            Traced::Shared(bvh) => Ok(self.rays.get_or_init(|| RayQuery::shared(bvh.clone()))),
        }
    }

    /// One view: depth and merged triangle ids.
    pub fn render(&self, camera: &Camera, opts: &RenderOptions) -> Result<Rendered> {
        let bvh = match &self.traced {
            Traced::Merged { scene, .. } => return scene.render(camera, opts),
            Traced::Shared(bvh) => bvh,
        };
        // As `Scene::render`, in the merged mesh's frame.
        let query = || self.ray_query();
        crate::scene::render_view(&**bvh, bvh.frame(), self.requested, query, camera, opts)
    }

    /// Renders one view and computes the requested surface outputs from it.
    pub fn render_full(
        &self,
        camera: &Camera,
        opts: &RenderOptions,
        want: &SurfaceRequest,
    ) -> Result<SceneRender> {
        let out = self.render(camera, opts)?;
        let mut image = out.image;
        let surface = match &self.traced {
            Traced::Merged { scene, .. } => surface(scene.mesh(), camera, &image, want)?,
            Traced::Shared(bvh) => {
                let corners = |id: usize| bvh.triangle(id as u32);
                let n = self.instances().num_triangles();
                surface_of(n, bvh.frame(), corners, camera, &image, want)?
            }
        };
        let instance_id = self.map.split(&mut image.triangle_id);
        Ok(SceneRender {
            image,
            instance_id,
            surface,
            stats: out.stats,
        })
    }

    /// Renders several views of one size at once ([`Scene::render_many`]), triangle ids
    /// local to their mesh and each pixel's instance, without surface outputs.
    pub fn render_many(
        &self,
        cameras: &[Camera],
        opts: &RenderOptions,
    ) -> Result<Vec<SceneRender>> {
        let views = match &self.traced {
            Traced::Merged { scene, .. } => scene.render_many(cameras, opts)?,
            // One view after another: the shared traversal shares no work between views.
            Traced::Shared(_) => {
                crate::scene::check_many(cameras, opts)?;
                let one = |c: &Camera| self.render(c, opts);
                cameras.iter().map(one).collect::<Result<Vec<_>>>()?
            }
        };
        Ok(views
            .into_iter()
            .map(|out| {
                let mut image = out.image;
                let instance_id = self.map.split(&mut image.triangle_id);
                SceneRender {
                    image,
                    instance_id,
                    surface: Surface::default(),
                    stats: out.stats,
                }
            })
            .collect())
    }

    /// [`InstancedScene::render_many`] that stops with [`crate::Error::Cancelled`] soon
    /// after `cancel` is set.
    pub fn render_many_until(
        &self,
        cameras: &[Camera],
        opts: &RenderOptions,
        cancel: &Cancel,
    ) -> Result<Vec<SceneRender>> {
        cancel.check()?;
        let out = with_token(cancel, || self.render_many(cameras, opts))?;
        cancel.check()?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::DVec3;
    use crate::instances::{Instance, Transform};
    use crate::test_util;

    #[test]
    fn every_method_renders_instances_like_the_merged_mesh() {
        let sphere = Arc::new(test_util::icosphere(2, 0.6));
        let items: Vec<Instance> = (0..3)
            .map(|k| Instance {
                mesh: sphere.clone(),
                world_from_mesh: Transform::translation(
                    k as f64 * 1.5 - 1.5,
                    0.2 * k as f64,
                    -(k as f64),
                ),
            })
            .collect();
        let instances = Instances::new(items).unwrap();
        let (merged, _) = instances.merged().unwrap();
        let cam = Camera::fit(
            merged.bounding_sphere().unwrap(),
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(0.0, 1.0, 0.0),
            48,
            40,
            crate::camera::Projection::Perspective,
            40.0,
        )
        .unwrap();
        let opts = RenderOptions::default();
        for method in Method::ALL {
            let s = InstancedScene::new(instances.clone(), method, Plan::default()).unwrap();
            let r = s
                .render_full(&cam, &opts, &SurfaceRequest::default())
                .unwrap();
            let plain = Scene::new(merged.clone(), method).unwrap();
            let expect = plain.render(&cam, &opts).unwrap().image;
            assert_eq!(r.image.depth, expect.depth, "{}", method.name());
            let per = sphere.num_triangles() as i32;
            for ((&id, &k), &merged_id) in r
                .image
                .triangle_id
                .iter()
                .zip(&r.instance_id)
                .zip(&expect.triangle_id)
            {
                assert_eq!(if k < 0 { -1 } else { k * per + id }, merged_id);
            }
            let seen: std::collections::HashSet<_> = r.instance_id.iter().collect();
            if method != Method::ZbufferNaive {
                // (`zbuffer-naive` covers no pixel of these small triangles.)
                assert_eq!(seen.len(), 4, "{}: {seen:?}", method.name());
            }
        }
    }
}
