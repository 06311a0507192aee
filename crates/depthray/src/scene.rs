//! A scene: one mesh with one method prepared for it, rendered view after view.

use std::sync::Arc;
use std::time::Instant;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::image::{DepthImage, DepthKind};
use crate::mesh::Mesh;
use crate::methods::auto::Plan;
use crate::methods::interface::hit_depth;
use crate::methods::{Method, RenderOptions, Rendered, Renderer};
use crate::stats::Stats;

/// A mesh with a prepared method.
pub struct Scene {
    mesh: Arc<Mesh>,
    /// The concrete method (`auto` resolved).
    method: Method,
    /// The method asked for (`auto` kept): what panoramic cameras may use.
    requested: Method,
    renderer: Box<dyn Renderer>,
    /// Seconds spent preparing the method for this mesh (a per-mesh build).
    pub build_s: f64,
    /// What ray queries need (a BVH), built on the first query.
    rays: std::sync::OnceLock<crate::query::RayQuery>,
}

impl Scene {
    /// Prepares `method` for `mesh`; `auto` is resolved for one 256x256 view
    /// (see [`Scene::with_plan`]).
    pub fn new(mesh: Arc<Mesh>, method: Method) -> Result<Scene> {
        Scene::with_plan(mesh, method, &Plan::default())
    }

    /// Prepares `method` for `mesh`, resolving `auto` for how the scene will be used.
    pub fn with_plan(mesh: Arc<Mesh>, method: Method, plan: &Plan) -> Result<Scene> {
        crate::memory::reserve(
            "the method's build",
            crate::memory::build_bytes(mesh.num_triangles()),
        )?;
        let start = Instant::now();
        let requested = method;
        let method = method.resolve(mesh.num_triangles(), plan);
        let (renderer, bvh) = method.prepare(mesh.clone(), plan);
        let rays = std::sync::OnceLock::new();
        if let Some(bvh) = bvh {
            let _ = rays.set(crate::query::RayQuery::with_bvh(mesh.clone(), bvh));
        }
        Ok(Scene {
            mesh,
            method,
            requested,
            renderer,
            build_s: start.elapsed().as_secs_f64(),
            rays,
        })
    }

    pub fn mesh(&self) -> &Arc<Mesh> {
        &self.mesh
    }

    /// Ray queries on the scene's mesh (see [`crate::query`]), whatever its method: through
    /// the `bvh` method's own BVH, or for other methods a BVH built once, on first use, by
    /// whichever thread asks first.
    pub fn ray_query(&self) -> &crate::query::RayQuery {
        self.rays
            .get_or_init(|| crate::query::RayQuery::new(self.mesh.clone()))
    }

    /// The concrete method in use (`auto` resolved).
    pub fn method(&self) -> Method {
        self.method
    }

    pub fn render(&self, camera: &Camera, opts: &RenderOptions) -> Result<Rendered> {
        let query = || Ok(self.ray_query());
        let frame = self.mesh.frame();
        render_view(&*self.renderer, frame, self.requested, query, camera, opts)
    }

    /// Renders the views of `cameras` (at least one, all of one size) at once, in their order:
    /// each image bit for bit what [`Scene::render`] gives for its camera alone. Methods that
    /// share work between views ([`Renderer::render_many`]) make this faster than one view
    /// after the other; panoramic and clipped cameras render one by one.
    pub fn render_many(&self, cameras: &[Camera], opts: &RenderOptions) -> Result<Vec<Rendered>> {
        check_many(cameras, opts)?;
        if cameras
            .iter()
            .any(|c| c.model.is_panoramic() || c.is_clipped())
        {
            return cameras.iter().map(|c| self.render(c, opts)).collect();
        }
        let frame = self.mesh.frame();
        if frame.is_identity() {
            return Ok(self.renderer.render_many(cameras, opts));
        }
        let mapped = cameras
            .iter()
            .map(|c| c.in_frame(frame))
            .collect::<Result<Vec<_>>>()?;
        let mut out = self.renderer.render_many(&mapped, opts);
        for r in &mut out {
            frame.image_to_world(&mut r.image);
        }
        Ok(out)
    }
}

/// The checks of a call rendering several views: at least one camera, all of one size, a
/// valid row stride, and the memory of every view's image.
pub(crate) fn check_many(cameras: &[Camera], opts: &RenderOptions) -> Result<()> {
    let Some(first) = cameras.first() else {
        return Err(Error::arg("cameras is empty: give at least one camera"));
    };
    if opts.row_stride == 0 {
        return Err(Error::arg("row_stride must be at least 1"));
    }
    let (w, h) = (first.width, first.height);
    if let Some((i, c)) = cameras
        .iter()
        .enumerate()
        .find(|(_, c)| (c.width, c.height) != (w, h))
    {
        return Err(Error::arg(format!(
            "cameras[{i}] is {}x{} but cameras[0] is {w}x{h}: the views of one call must \
             share one size",
            c.width, c.height
        )));
    }
    crate::memory::reserve(
        &format!("{} views of {w}x{h}", cameras.len()),
        crate::memory::render_bytes(w, h).saturating_mul(cameras.len() as u64),
    )
}

/// One view of a prepared renderer that traces `frame`'s coordinates, for any scene: the
/// checks, then a panoramic or clipped camera through [`render_by_rays`], else the camera mapped into
/// the frame once and the depths mapped back (see [`crate::frame`]): no method sees world
/// coordinates.
pub(crate) fn render_view<'a>(
    renderer: &dyn Renderer,
    frame: &crate::frame::Frame,
    requested: Method,
    query: impl FnOnce() -> Result<&'a crate::query::RayQuery>,
    camera: &Camera,
    opts: &RenderOptions,
) -> Result<Rendered> {
    if opts.row_stride == 0 {
        return Err(Error::arg("row_stride must be at least 1"));
    }
    crate::memory::reserve(
        &format!("a {}x{} view", camera.width, camera.height),
        crate::memory::render_bytes(camera.width, camera.height),
    )?;
    if camera.model.is_panoramic() || camera.is_clipped() {
        return render_by_rays(requested, query, camera, opts);
    }
    if frame.is_identity() {
        return Ok(renderer.render(camera, opts));
    }
    let mut out = renderer.render(&camera.in_frame(frame)?, opts);
    frame.image_to_world(&mut out.image);
    Ok(out)
}

/// A panoramic camera ([`crate::camera::Model`]) or a clipped one ([`Camera::near`]): its rays
/// through the ray query (the BVH, one ray at a time, `naive`'s hits bit for bit) with the
/// camera's clip distances as the ray interval (camera-frame z of 1 for pinhole rays, so a
/// pinhole camera clips in z). For panoramic cameras the methods that need a pinhole
/// projection (`raster`, `enhanced`, `enhanced-fast`, `zbuffer-naive`) refuse, `auto` uses the
/// ray query whatever it resolved to, and depth is `distance` only; a clipped pinhole view is
/// traced this way whatever the scene's method. `requested` is the method asked for; `query`
/// gives the scene's ray query, asked for only when the camera is
/// accepted.
fn render_by_rays<'a>(
    requested: Method,
    query: impl FnOnce() -> Result<&'a crate::query::RayQuery>,
    camera: &Camera,
    opts: &RenderOptions,
) -> Result<Rendered> {
    let model = camera.model.name();
    let panoramic = camera.model.is_panoramic();
    if panoramic && !matches!(requested, Method::Naive | Method::Bvh | Method::Auto) {
        return Err(Error::arg(format!(
            "method {} needs a pinhole (perspective or orthographic) camera; a {model} \
             camera renders with naive, bvh or auto",
            requested.name()
        )));
    }
    if panoramic && opts.depth != DepthKind::Distance {
        return Err(Error::arg(format!(
            "depth kind {:?} is not defined for a {model} camera; use depth \"distance\"",
            opts.depth.name()
        )));
    }
    let start = Instant::now();
    let mut image = DepthImage::empty(camera.width, camera.height, opts.depth);
    let (origins, dirs) = camera.rays();
    let w = camera.width as usize;
    let stride = opts.row_stride as usize;
    let traced: Vec<usize> = (0..dirs.len())
        .filter(|&i| (i / w) % stride == 0 && dirs[i] != [0.0; 3])
        .collect();
    let o: Vec<[f64; 3]> = traced.iter().map(|&i| origins[i]).collect();
    let d: Vec<[f64; 3]> = traced.iter().map(|&i| dirs[i]).collect();
    let hits = query()?.cast(&o, &d, camera.near, camera.far)?;
    for (k, &i) in traced.iter().enumerate() {
        let (u, v) = ((i % w) as u32, (i / w) as u32);
        image.depth[i] = if panoramic || !hits.t[k].is_finite() {
            hits.t[k]
        } else {
            hit_depth(opts.depth, hits.t[k], || camera.distance_per_z(u, v))
        };
        image.triangle_id[i] = hits.triangle[k];
    }
    let stats = Stats {
        rays: traced.len() as u64,
        hit_pixels: image.hit_count() as u64,
        trace_s: start.elapsed().as_secs_f64(),
        ..Stats::default()
    };
    Ok(Rendered { image, stats })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `bvh` scene's ray queries run through the method's own BVH (one build, one copy in
    /// memory): the query exists as soon as the scene does. Other methods build it on demand.
    #[test]
    fn bvh_scenes_share_their_bvh_with_ray_queries() {
        let mesh = Arc::new(crate::test_util::icosphere(2, 1.0));
        let s = Scene::new(mesh.clone(), Method::Bvh).unwrap();
        assert!(s.rays.get().is_some());
        let hits = s
            .ray_query()
            .cast(&[[0.0, 0.0, -3.0]], &[[0.0, 0.0, 1.0]], 0.0, f64::INFINITY)
            .unwrap();
        assert!(hits.triangle[0] >= 0);
        let n = Scene::new(mesh, Method::Naive).unwrap();
        assert!(n.rays.get().is_none());
        let again = n
            .ray_query()
            .cast(&[[0.0, 0.0, -3.0]], &[[0.0, 0.0, 1.0]], 0.0, f64::INFINITY)
            .unwrap();
        assert_eq!(hits, again);
    }
}
