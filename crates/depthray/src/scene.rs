//! A scene: one mesh with one method prepared for it, rendered view after view.

use std::sync::Arc;
use std::time::Instant;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::image::{DepthImage, DepthKind};
use crate::mesh::Mesh;
use crate::methods::auto::Plan;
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
        let renderer = method.renderer(mesh.clone(), plan);
        Ok(Scene {
            mesh,
            method,
            requested,
            renderer,
            build_s: start.elapsed().as_secs_f64(),
            rays: std::sync::OnceLock::new(),
        })
    }

    pub fn mesh(&self) -> &Arc<Mesh> {
        &self.mesh
    }

    /// Ray queries on the scene's mesh (see [`crate::query`]), whatever its method: the BVH
    /// they need is built once, on first use, by whichever thread asks first.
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
}

/// One view of a prepared renderer that traces `frame`'s coordinates, for any scene: the
/// checks, then a panoramic camera through [`render_panoramic`], else the camera mapped into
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
    if camera.model.is_panoramic() {
        return render_panoramic(requested, query, camera, opts);
    }
    if frame.is_identity() {
        return Ok(renderer.render(camera, opts));
    }
    let mut out = renderer.render(&camera.in_frame(frame)?, opts);
    frame.image_to_world(&mut out.image);
    Ok(out)
}

/// A panoramic camera ([`crate::camera::Model`]): its rays through the ray query (the BVH,
/// one ray at a time, `naive`'s hits bit for bit). Methods that need a pinhole projection
/// (`raster`, `enhanced`, `enhanced-fast`, `zbuffer-naive`) refuse; `auto` uses the ray
/// query whatever it resolved to. Depth is `distance` only. `requested` is the method asked
/// for; `query` gives the ray query of the scene's (merged) mesh, asked for only when the
/// camera is accepted.
fn render_panoramic<'a>(
    requested: Method,
    query: impl FnOnce() -> Result<&'a crate::query::RayQuery>,
    camera: &Camera,
    opts: &RenderOptions,
) -> Result<Rendered> {
    let model = camera.model.name();
    if !matches!(requested, Method::Naive | Method::Bvh | Method::Auto) {
        return Err(Error::arg(format!(
            "method {} needs a pinhole (perspective or orthographic) camera; a {model} \
             camera renders with naive, bvh or auto",
            requested.name()
        )));
    }
    if opts.depth != DepthKind::Distance {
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
    let hits = query()?.cast(&o, &d, 0.0, f64::INFINITY)?;
    for (k, &i) in traced.iter().enumerate() {
        image.depth[i] = hits.t[k];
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
