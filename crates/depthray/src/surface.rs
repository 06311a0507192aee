//! Per-pixel surface outputs of a rendered view — geometric normals, world points, barycentric
//! coordinates — and the inverse of rendering, [`depth_to_points`].
//!
//! They are computed after the render, the same way for every method, from what every method
//! returns: the triangle id of each pixel. Each hit pixel's ray ([`Camera::ray`], the ray the
//! methods traced) is tested again against its one triangle with the shared
//! [`PreparedRay::intersect_barycentric`], which gives the same `t` as the render's test and the
//! barycentric weights beside it. A depth-only render never comes here, so it costs what it
//! did.
//!
//! Conventions: normals are the unit geometric normal `(p1 - p0) x (p2 - p0)` of the hit
//! triangle, oriented by its winding (not flipped towards the camera), in the world frame or,
//! on request, the camera frame; points are `origin + t * dir` in world coordinates; `uv` are
//! the weights `(b1, b2)` of corners 1 and 2 (`p = (1 - u - v) p0 + u p1 + v p2`). Misses are
//! NaN in every output.

use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::geom::DVec3;
use crate::image::{DepthImage, DepthKind};
use crate::intersect::PreparedRay;
use crate::mesh::Mesh;

/// The frame normals are given in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NormalFrame {
    #[default]
    World,
    /// The camera's OpenCV frame (x right, y down, z forward).
    Camera,
}

impl NormalFrame {
    pub fn parse(s: &str) -> Result<NormalFrame> {
        match s {
            "world" => Ok(NormalFrame::World),
            "camera" => Ok(NormalFrame::Camera),
            _ => Err(Error::arg(format!(
                "unknown normal frame {s:?} (expected world or camera)"
            ))),
        }
    }
}

/// Which surface outputs to compute; all off costs nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SurfaceRequest {
    pub normal: bool,
    pub points: bool,
    pub uv: bool,
    pub normal_frame: NormalFrame,
}

impl SurfaceRequest {
    /// Every per-pixel output by name, in the order results list them. `depth`, `triangle_id`
    /// and `instance_id` come with every render; the others are computed only when named.
    pub const OUTPUTS: [&'static str; 6] = [
        "depth",
        "triangle_id",
        "instance_id",
        "normal",
        "points",
        "uv",
    ];

    /// The request for the named outputs (repeats allowed); an unknown name is an error that
    /// lists the valid ones.
    pub fn from_names<S: AsRef<str>>(names: &[S], normal_frame: NormalFrame) -> Result<Self> {
        let mut r = SurfaceRequest {
            normal_frame,
            ..Default::default()
        };
        for name in names {
            match name.as_ref() {
                "depth" | "triangle_id" | "instance_id" => {}
                "normal" => r.normal = true,
                "points" => r.points = true,
                "uv" => r.uv = true,
                other => {
                    return Err(Error::arg(format!(
                        "unknown output {other:?} (expected any of {})",
                        Self::OUTPUTS.join(", ")
                    )))
                }
            }
        }
        Ok(r)
    }

    pub fn any(&self) -> bool {
        self.normal || self.points || self.uv
    }
}

/// The outputs of [`surface`], row-major like the image, each present only when requested.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Surface {
    /// Unit geometric normals, NaN for a miss.
    pub normal: Option<Vec<[f32; 3]>>,
    /// World points of the hits, NaN for a miss.
    pub points: Option<Vec<[f32; 3]>>,
    /// Barycentric `(u, v)` of the hits, NaN for a miss.
    pub uv: Option<Vec<[f32; 2]>>,
}

const NAN3: [f32; 3] = [f32::NAN; 3];

/// What one hit pixel gives: normal, point, uv.
struct PixelSurface {
    normal: [f32; 3],
    point: [f32; 3],
    uv: [f32; 2],
}

impl PixelSurface {
    const MISS: PixelSurface = PixelSurface {
        normal: NAN3,
        point: NAN3,
        uv: [f32::NAN; 2],
    };
}

/// The requested outputs of `image`, rendered of `mesh` with `camera` (its triangle ids index
/// `mesh`). Errors when the image does not match the camera or names a triangle `mesh` lacks.
pub fn surface(
    mesh: &Mesh,
    camera: &Camera,
    image: &DepthImage,
    want: &SurfaceRequest,
) -> Result<Surface> {
    let corners = |id: usize| (mesh.corners(id), mesh.world_corners(id));
    surface_of(
        mesh.num_triangles(),
        mesh.frame(),
        corners,
        camera,
        image,
        want,
    )
}

/// [`surface`] of any `triangles` triangles traced in `frame`: `corners(id)` gives triangle
/// `id`'s traced corners (in `frame`) and its world corners (f64), as [`Mesh::corners`] and
/// [`Mesh::world_corners`] do.
pub fn surface_of(
    triangles: usize,
    frame: &crate::frame::Frame,
    corners: impl Fn(usize) -> ([crate::geom::Vec3; 3], [DVec3; 3]) + Sync,
    camera: &Camera,
    image: &DepthImage,
    want: &SurfaceRequest,
) -> Result<Surface> {
    let n = camera.num_pixels();
    if (image.width, image.height) != (camera.width, camera.height) || image.triangle_id.len() != n
    {
        return Err(Error::arg(format!(
            "image is {}x{}, camera is {}x{}",
            image.width, image.height, camera.width, camera.height
        )));
    }
    if !want.any() {
        return Ok(Surface::default());
    }
    let m = triangles;
    if let Some(&bad) = image
        .triangle_id
        .iter()
        .find(|&&id| id >= 0 && id as usize >= m)
    {
        return Err(Error::arg(format!(
            "triangle id {bad} is out of range for a mesh of {m} triangles"
        )));
    }
    let pose = camera.pose;
    // The methods traced the mesh's positions in its local frame with the camera mapped there;
    // the same rays find the same hits, mapped back to world units.
    let frame = *frame;
    let local = camera.in_frame(&frame)?;
    let w = camera.width as usize;
    let pixels: Vec<PixelSurface> = image
        .triangle_id
        .par_iter()
        .enumerate()
        .map(|(i, &id)| {
            if id < 0 {
                return PixelSurface::MISS;
            }
            let (u, v) = ((i % w) as u32, (i / w) as u32);
            let ray = local.ray(u, v);
            let ([p0, p1, p2], [w0, w1, w2]) = corners(id as usize);
            let n = (w1 - w0).cross(w2 - w0).normalized();
            let n = match want.normal_frame {
                NormalFrame::World => n,
                NormalFrame::Camera => {
                    DVec3::new(n.dot(pose.x_axis), n.dot(pose.y_axis), n.dot(pose.z_axis))
                }
            };
            let (point, uv) = match PreparedRay::new(&ray).intersect_barycentric(p0, p1, p2) {
                Some(h) => {
                    let p = frame.to_world(ray.origin.as_f64() + ray.dir.as_f64() * h.t as f64);
                    (p.as_f32().to_array(), [h.barycentric[1], h.barycentric[2]])
                }
                // The pixel's method chose a triangle its ray does not pass through (the
                // pixel-centre test of `zbuffer-naive`, or a tie at an edge of `raster`): the
                // point from the depth, no barycentrics.
                None => {
                    let p = point_from_depth(camera, u, v, image.depth[i], image.kind);
                    (p.map_or(NAN3, |p| p.as_f32().to_array()), [f32::NAN; 2])
                }
            };
            PixelSurface {
                normal: n.as_f32().to_array(),
                point,
                uv,
            }
        })
        .collect();
    Ok(Surface {
        normal: want
            .normal
            .then(|| pixels.iter().map(|p| p.normal).collect()),
        points: want
            .points
            .then(|| pixels.iter().map(|p| p.point).collect()),
        uv: want.uv.then(|| pixels.iter().map(|p| p.uv).collect()),
    })
}

/// The world point seen at pixel (u, v) at depth `depth` of kind `kind`, `None` for a miss
/// (a depth that is not finite and positive). Works from the pixel's [`Camera::ray`] alone:
/// `t` is the depth over the ray's camera-frame z component (z depth) or over its length
/// (distance), so every camera model that gives rays inverts the same way.
pub fn point_from_depth(
    camera: &Camera,
    u: u32,
    v: u32,
    depth: f32,
    kind: DepthKind,
) -> Option<DVec3> {
    if !(depth.is_finite() && depth > 0.0) {
        return None;
    }
    let ray = camera.ray(u, v);
    let (o, d) = (ray.origin.as_f64(), ray.dir.as_f64());
    let per_t = match kind {
        DepthKind::Z => d.dot(camera.pose.z_axis),
        DepthKind::Distance => d.length(),
    };
    // The origin's own z (non-zero only for cameras whose rays start off the camera centre's
    // plane) is subtracted so that z depth stays measured from the camera centre.
    let start = match kind {
        DepthKind::Z => (o - camera.pose.center).dot(camera.pose.z_axis),
        DepthKind::Distance => 0.0,
    };
    let t = (depth as f64 - start) / per_t;
    t.is_finite().then(|| o + d * t)
}

/// Back-projects a depth image (row-major, `camera`'s size) to world points: the inverse of
/// rendering (see [`point_from_depth`]); misses (`inf`) give NaN.
pub fn depth_to_points(depth: &[f32], kind: DepthKind, camera: &Camera) -> Result<Vec<[f32; 3]>> {
    if depth.len() != camera.num_pixels() {
        return Err(Error::arg(format!(
            "depth has {} values, the {}x{} camera has {} pixels",
            depth.len(),
            camera.width,
            camera.height,
            camera.num_pixels()
        )));
    }
    let w = camera.width as usize;
    Ok(depth
        .par_iter()
        .enumerate()
        .map(|(i, &d)| {
            point_from_depth(camera, (i % w) as u32, (i / w) as u32, d, kind)
                .map_or(NAN3, |p| p.as_f32().to_array())
        })
        .collect())
}
