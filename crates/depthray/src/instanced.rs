//! A method prepared for a scene of several meshes: the instances merged into one mesh
//! ([`crate::instances`]), a [`Scene`] over it, and the map back to (instance, triangle within
//! its mesh), with the per-pixel surface outputs of a view.

use std::sync::Arc;

use crate::camera::Camera;
use crate::cancel::{with_token, Cancel};
use crate::error::Result;
use crate::image::DepthImage;
use crate::instances::{InstanceMap, Instances};
use crate::mesh::Mesh;
use crate::methods::{auto::Plan, Method, RenderOptions};
use crate::scene::Scene;
use crate::stats::Stats;
use crate::surface::{surface, Surface, SurfaceRequest};

/// A method prepared for the merged mesh of some instances, with what rebuilds it: the
/// instances, the method asked for and the plan `auto` was resolved for.
pub struct InstancedScene {
    pub scene: Scene,
    pub instances: Instances,
    pub map: InstanceMap,
    /// The method as asked (`auto` unresolved).
    pub requested: Method,
    pub plan: Plan,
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

/// The prepared method's own interface (`mesh`, `method`, `render` of depth and merged ids).
impl std::ops::Deref for InstancedScene {
    type Target = Scene;
    fn deref(&self) -> &Scene {
        &self.scene
    }
}

impl InstancedScene {
    pub fn new(instances: Instances, method: Method, plan: Plan) -> Result<InstancedScene> {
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
        let scene = Scene::with_plan(mesh, method, &plan)?;
        Ok(InstancedScene {
            scene,
            instances,
            map,
            requested: method,
            plan,
        })
    }

    /// Renders one view and computes the requested surface outputs from it.
    pub fn render_full(
        &self,
        camera: &Camera,
        opts: &RenderOptions,
        want: &SurfaceRequest,
    ) -> Result<SceneRender> {
        let out = self.scene.render(camera, opts)?;
        let mut image = out.image;
        let surface = surface(self.scene.mesh(), camera, &image, want)?;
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
        let views = self.scene.render_many(cameras, opts)?;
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
