//! Cameras in the OpenCV convention: x right, y down, z forward; pixel (u, v) has its centre at
//! (u + 0.5, v + 0.5) in continuous image coordinates; row 0 is the top row.
//!
//! A camera is intrinsics `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` (pixels), a projection
//! (perspective or orthographic), an image size and a rigid `world_from_camera` pose. For an
//! orthographic camera `fx`, `fy` are pixels per world unit and the image plane is the camera's
//! z = 0 plane, so a pixel's ray starts there and runs along +z.
//!
//! Back-projection of pixel (u, v) with depth `z` (the default depth kind):
//! `x_c = (u + 0.5 - cx) / fx * s`, `y_c = (v + 0.5 - cy) / fy * s`, `p_c = (x_c, y_c, z)` with
//! `s = z` (perspective) or `s = 1` (orthographic), then `p_world = world_from_camera * p_c`.

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::geom::{DVec3, Vec3};
use crate::mesh::BoundingSphere;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Projection {
    Perspective,
    Orthographic,
}

impl Projection {
    pub fn name(self) -> &'static str {
        match self {
            Projection::Perspective => "perspective",
            Projection::Orthographic => "orthographic",
        }
    }
    pub fn parse(s: &str) -> Result<Projection> {
        match s {
            "perspective" | "pinhole" => Ok(Projection::Perspective),
            "orthographic" | "ortho" => Ok(Projection::Orthographic),
            _ => Err(Error::arg(format!(
                "unknown projection {s:?} (expected perspective or orthographic)"
            ))),
        }
    }
}

/// Pinhole intrinsics in pixels (perspective) or pixels per world unit (orthographic).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// From `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` (row-major); a skewed `K` or another
    /// last row is an error (the sign and size of `fx`, `fy` are checked by [`Camera::new`]).
    pub fn from_matrix(k: [[f64; 3]; 3]) -> Result<Intrinsics> {
        if k[0][1] != 0.0 || k[1][0] != 0.0 || k[2] != [0.0, 0.0, 1.0] {
            return Err(Error::arg(format!(
                "K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), got {k:?}"
            )));
        }
        Ok(Intrinsics {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
        })
    }

    /// `K` as a row-major 3x3 matrix.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }
}

/// A rigid pose: rotation (columns are the camera's x, y, z axes in world coordinates) and the
/// camera centre in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub x_axis: DVec3,
    pub y_axis: DVec3,
    pub z_axis: DVec3,
    pub center: DVec3,
}

impl Pose {
    /// The camera at the world origin with its axes on the world's: looking along +z, x right,
    /// y down.
    pub const IDENTITY: Pose = Pose {
        x_axis: DVec3::new(1.0, 0.0, 0.0),
        y_axis: DVec3::new(0.0, 1.0, 0.0),
        z_axis: DVec3::new(0.0, 0.0, 1.0),
        center: DVec3::new(0.0, 0.0, 0.0),
    };

    /// OpenCV look-at: z towards `target`, x = z × up (right), y = z × x (down).
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3) -> Result<Pose> {
        let z = (target - eye).normalized();
        if z == DVec3::default() {
            return Err(Error::arg("look-at: eye and target coincide"));
        }
        let x = z.cross(up);
        if x.length() < 1e-9 * up.length().max(1e-300) || up.length() == 0.0 {
            return Err(Error::arg(format!(
                "look-at: up vector {:?} is parallel to the viewing direction {:?}",
                up.to_array(),
                z.to_array()
            )));
        }
        let x = x.normalized();
        let y = z.cross(x);
        Ok(Pose {
            x_axis: x,
            y_axis: y,
            z_axis: z,
            center: eye,
        })
    }

    /// From a row-major 4x4 world-from-camera matrix in the OpenCV frame. The rotation must be
    /// orthonormal and right-handed within 1e-5.
    pub fn from_matrix(m: [[f64; 4]; 4]) -> Result<Pose> {
        let col = |j: usize| DVec3::new(m[0][j], m[1][j], m[2][j]);
        let pose = Pose {
            x_axis: col(0),
            y_axis: col(1),
            z_axis: col(2),
            center: col(3),
        };
        let all_finite = m.iter().flatten().all(|v| v.is_finite());
        let ortho = [
            pose.x_axis.dot(pose.x_axis) - 1.0,
            pose.y_axis.dot(pose.y_axis) - 1.0,
            pose.z_axis.dot(pose.z_axis) - 1.0,
            pose.x_axis.dot(pose.y_axis),
            pose.y_axis.dot(pose.z_axis),
            pose.x_axis.dot(pose.z_axis),
        ]
        .iter()
        .all(|e| e.abs() < 1e-5);
        let right_handed = (pose.x_axis.cross(pose.y_axis) - pose.z_axis).length() < 1e-5;
        let bottom = m[3] == [0.0, 0.0, 0.0, 1.0];
        if !(all_finite && ortho && right_handed && bottom) {
            return Err(Error::arg(
                "world_from_camera must be a rigid transform: orthonormal right-handed rotation, \
                 finite translation, last row [0, 0, 0, 1]",
            ));
        }
        Ok(pose)
    }

    /// From an OpenGL / Blender camera pose (x right, y up, z backward).
    pub fn from_opengl_matrix(m: [[f64; 4]; 4]) -> Result<Pose> {
        let mut cv = m;
        for row in cv.iter_mut().take(3) {
            row[1] = -row[1];
            row[2] = -row[2];
        }
        Pose::from_matrix(cv)
    }

    /// Row-major 4x4 world-from-camera matrix.
    pub fn matrix(&self) -> [[f64; 4]; 4] {
        let (x, y, z, c) = (self.x_axis, self.y_axis, self.z_axis, self.center);
        [
            [x.x, y.x, z.x, c.x],
            [x.y, y.y, z.y, c.y],
            [x.z, y.z, z.z, c.z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// A world point in camera coordinates.
    #[inline]
    pub fn camera_from_world(&self, p: DVec3) -> DVec3 {
        let d = p - self.center;
        DVec3::new(d.dot(self.x_axis), d.dot(self.y_axis), d.dot(self.z_axis))
    }

    /// A camera-frame point in world coordinates.
    #[inline]
    pub fn world_from_camera(&self, p: DVec3) -> DVec3 {
        self.center + self.x_axis * p.x + self.y_axis * p.y + self.z_axis * p.z
    }

    /// A camera-frame direction in world coordinates.
    #[inline]
    pub fn world_direction(&self, d: DVec3) -> DVec3 {
        self.x_axis * d.x + self.y_axis * d.y + self.z_axis * d.z
    }
}

/// The camera-frame unit direction at azimuth `az` and elevation `el` (radians), as
/// [`Model::Equirectangular`] defines them: `(cos el sin az, -sin el, cos el cos az)`.
#[inline]
fn spherical_direction(az: f64, el: f64) -> DVec3 {
    DVec3::new(el.cos() * az.sin(), -el.sin(), el.cos() * az.cos())
}

/// Checks an azimuth range in degrees: `min < max` within `[-360, 360]`, spanning at most 360.
fn check_azimuth(azimuth_degrees: [f64; 2]) -> Result<()> {
    let [a0, a1] = azimuth_degrees;
    if !(a0 < a1 && a1 - a0 <= 360.0 && a0 >= -360.0 && a1 <= 360.0) {
        return Err(Error::arg(format!(
            "azimuth range must be min < max within [-360, 360] degrees spanning at most 360, \
             got {azimuth_degrees:?}"
        )));
    }
    Ok(())
}

/// The rays of a spinning LiDAR at `pose`: one row per beam, at `elevations_degrees` in the
/// order given (row 0 first; each within `[-90, 90]`), and `steps` columns spanning
/// `azimuth_degrees` as an equirectangular camera's columns do (column `u` at azimuth
/// `az0 + (u + 0.5) (az1 - az0) / steps`, 0 = the sensor's +z, growing towards +x; elevation
/// growing towards -y: see [`Model`]). Row-major origins (all the sensor's centre) and unit
/// directions, world frame, for [`crate::query`]'s casts: the hits' `t` is the range.
#[allow(clippy::type_complexity)]
pub fn lidar_rays(
    pose: &Pose,
    elevations_degrees: &[f64],
    azimuth_degrees: [f64; 2],
    steps: u32,
) -> Result<(Vec<[f64; 3]>, Vec<[f64; 3]>)> {
    check_azimuth(azimuth_degrees)?;
    let beams = elevations_degrees.len();
    if beams == 0 || beams > MAX_IMAGE_SIDE as usize {
        return Err(Error::arg(format!(
            "a LiDAR needs 1..={MAX_IMAGE_SIDE} beam elevations, got {beams}"
        )));
    }
    if let Some(e) = elevations_degrees
        .iter()
        .find(|e| !(**e >= -90.0 && **e <= 90.0))
    {
        return Err(Error::arg(format!(
            "beam elevations must lie within [-90, 90] degrees, got {e}"
        )));
    }
    if steps == 0 || steps > MAX_IMAGE_SIDE {
        return Err(Error::arg(format!(
            "azimuth steps must be in 1..={MAX_IMAGE_SIDE}, got {steps}"
        )));
    }
    let [a0, a1] = azimuth_degrees.map(f64::to_radians);
    let n = beams * steps as usize;
    let origins = vec![pose.center.to_array(); n];
    let mut dirs = Vec::with_capacity(n);
    for el in elevations_degrees.iter().map(|e| e.to_radians()) {
        for u in 0..steps {
            let az = a0 + (u as f64 + 0.5) * (a1 - a0) / steps as f64;
            dirs.push(pose.world_direction(spherical_direction(az, el)).to_array());
        }
    }
    Ok((origins, dirs))
}

/// A camera: size, projection, intrinsics and pose. See the module docs for the conventions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    /// For [`Model::Pinhole`] cameras; ignored by panoramic ones.
    pub projection: Projection,
    /// For [`Model::Pinhole`] cameras; ignored by panoramic ones.
    pub intrinsics: Intrinsics,
    pub pose: Pose,
    /// How a pixel maps to a ray.
    pub model: Model,
    /// Clip distances: only surfaces with `near <= t <= far` are seen, where `t` is the z
    /// depth for pinhole cameras (OpenGL's near and far planes) and the distance along the ray
    /// for panoramic ones; nearer and farther surfaces are cut away (what lies behind them
    /// shows). `0` and `inf` (the default) clip nothing. See [`Camera::with_clip`].
    pub near: f64,
    pub far: f64,
}

/// How a pixel maps to a ray. Every model uses the OpenCV camera frame (x right, y down,
/// z forward) and pixel centres at `(u + 0.5, v + 0.5)`.
///
/// - `Pinhole`: `K` and [`Projection`] (see the module docs).
/// - `Equirectangular`: column `u` looks at azimuth
///   `az = az_min + (u + 0.5) (az_max - az_min) / width`, row `v` at elevation
///   `el = el_max - (v + 0.5) (el_max - el_min) / height` (row 0 at the top). Azimuth 0 is the
///   optical axis +z and grows towards +x (right); elevation grows towards -y (up). The ray's
///   camera-frame direction is `(cos el sin az, -sin el, cos el cos az)`, unit length. The full
///   sphere (`az` in `[-180, 180]`, `el` in `[-90, 90]` degrees) puts azimuth 0 at the image's
///   centre column boundary `u = width / 2`.
/// - `Fisheye` (equidistant): pixel (u, v) at `(dx, dy) = (u + 0.5 - width / 2, v + 0.5 -
///   height / 2)`, `r = |(dx, dy)|`, looks at `theta = r / f` from the optical axis with
///   `f = min(width, height) / fov` (the inscribed circle spans `fov`), towards
///   `(dx, dy) / r`: direction `(sin theta dx / r, sin theta dy / r, cos theta)`, unit length.
///   Pixels with `theta > fov / 2` have no ray (always a miss). `fov` may exceed 180 degrees
///   (up to 360).
///
/// Panoramic rays start at the camera centre and are unit vectors, so a depth is the distance
/// along the ray; their `z` depth is not defined (renders ask for `distance`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    Pinhole,
    /// Angles in radians.
    Equirectangular {
        azimuth: [f64; 2],
        elevation: [f64; 2],
    },
    /// Full field of view across the inscribed circle, radians.
    Fisheye {
        fov: f64,
    },
}

impl Model {
    pub fn name(&self) -> &'static str {
        match self {
            Model::Pinhole => "pinhole",
            Model::Equirectangular { .. } => "equirectangular",
            Model::Fisheye { .. } => "fisheye",
        }
    }

    pub fn is_panoramic(&self) -> bool {
        !matches!(self, Model::Pinhole)
    }
}

/// A primary ray in world coordinates. `dir` is not normalised: its camera-frame z component is
/// 1, so the ray parameter `t` at a hit *is* the hit's z depth; `dir_cam_length` (the length of
/// `dir`) turns it into the distance along the ray for perspective cameras.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

/// [`Camera::ray`] with its per-column (`x_axis * x_c`) and per-row (`y_axis * y_c`) products
/// tabulated: the same f64 operations in the same order, so the same rays bit for bit.
#[derive(Clone, Debug)]
pub struct RayGrid {
    /// `col[axis][u]`, `row[axis][v]`: one array per axis, so a run of pixels vectorises.
    col: [Vec<f64>; 3],
    row: [Vec<f64>; 3],
    perspective: bool,
    /// `z_axis` (perspective: added last to the direction) or `center` (orthographic: the
    /// origin's first term).
    base: [f64; 3],
    /// The constant part of every ray: the origin (perspective) or the direction (orthographic).
    fixed: [f32; 3],
    /// `x_c(u)^2` and `y_c(v)^2`, for [`RayGrid::distance_per_z`].
    xx: Vec<f64>,
    yy: Vec<f64>,
}

impl RayGrid {
    fn new(camera: &Camera) -> RayGrid {
        let p = &camera.pose;
        let xc: Vec<f64> = (0..camera.width)
            .map(|u| camera.pixel_to_camera_xy(u, 0).0)
            .collect();
        let yc: Vec<f64> = (0..camera.height)
            .map(|v| camera.pixel_to_camera_xy(0, v).1)
            .collect();
        // Axis `a` of `axis * c` for every `c`: the products `Camera::ray` forms.
        let terms = |axis: DVec3, cs: &[f64]| -> [Vec<f64>; 3] {
            let t: Vec<DVec3> = cs.iter().map(|&c| axis * c).collect();
            [
                t.iter().map(|a| a.x).collect(),
                t.iter().map(|a| a.y).collect(),
                t.iter().map(|a| a.z).collect(),
            ]
        };
        let (perspective, base, fixed) = match camera.projection {
            Projection::Perspective => (true, p.z_axis, p.center),
            Projection::Orthographic => (false, p.center, p.z_axis),
        };
        RayGrid {
            col: terms(p.x_axis, &xc),
            row: terms(p.y_axis, &yc),
            perspective,
            base: [base.x, base.y, base.z],
            fixed: fixed.as_f32().to_array(),
            xx: xc.iter().map(|x| x * x).collect(),
            yy: yc.iter().map(|y| y * y).collect(),
        }
    }

    /// [`Camera::distance_per_z`], bit for bit.
    #[inline(always)]
    pub fn distance_per_z(&self, u: u32, v: u32) -> f64 {
        if self.perspective {
            (self.xx[u as usize] + self.yy[v as usize] + 1.0).sqrt()
        } else {
            1.0
        }
    }

    /// Whether every ray starts at the same point (a perspective camera).
    pub fn common_origin(&self) -> bool {
        self.perspective
    }

    /// The varying part of a ray along `axis` from its column term `x` and row term `y`: the
    /// direction (perspective) or the origin (orthographic). `(x + y) + z` and `(c + x) + y`
    /// are `Camera::ray`'s sums.
    #[inline(always)]
    fn term(&self, axis: usize, x: f64, y: f64) -> f32 {
        (if self.perspective {
            x + y + self.base[axis]
        } else {
            self.base[axis] + x + y
        }) as f32
    }

    /// The ray through the centre of pixel (u, v), as [`Camera::ray`] gives it.
    #[inline(always)]
    pub fn ray(&self, u: u32, v: u32) -> Ray {
        let (u, v) = (u as usize, v as usize);
        let t = |a: usize| self.term(a, self.col[a][u], self.row[a][v]);
        let varying = Vec3::new(t(0), t(1), t(2));
        let fixed = Vec3::from_array(self.fixed);
        if self.perspective {
            Ray {
                origin: fixed,
                dir: varying,
            }
        } else {
            Ray {
                origin: varying,
                dir: fixed,
            }
        }
    }

    /// The rays of the `N` pixels `(u0 + i, v)`, which must lie in the image, per axis:
    /// `(origins[axis][i], dirs[axis][i])`, each equal to [`Camera::ray`]'s. Written as lane
    /// loops, so a row of a packet costs a few vector additions.
    #[inline(always)]
    pub fn span<const N: usize>(&self, u0: u32, v: u32) -> ([[f32; N]; 3], [[f32; N]; 3]) {
        let (u0, v) = (u0 as usize, v as usize);
        let mut varying = [[0.0f32; N]; 3];
        let mut fixed = [[0.0f32; N]; 3];
        for a in 0..3 {
            let col = &self.col[a][u0..u0 + N];
            let y = self.row[a][v];
            for i in 0..N {
                varying[a][i] = self.term(a, col[i], y);
                fixed[a][i] = self.fixed[a];
            }
        }
        if self.perspective {
            (fixed, varying)
        } else {
            (varying, fixed)
        }
    }
}

/// Largest image side accepted (keeps `width * height` far from overflow).
pub const MAX_IMAGE_SIDE: u32 = 1 << 15;

impl Camera {
    /// Checks the size and intrinsics. Every constructor goes through here.
    pub fn new(
        width: u32,
        height: u32,
        projection: Projection,
        intrinsics: Intrinsics,
        pose: Pose,
    ) -> Result<Camera> {
        if width == 0 || height == 0 || width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
            return Err(Error::arg(format!(
                "image size {width}x{height} is out of range (1..={MAX_IMAGE_SIDE} per side)"
            )));
        }
        let k = intrinsics;
        let positive = k.fx > 0.0 && k.fy > 0.0;
        let finite = [k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite());
        if !(positive && finite) {
            return Err(Error::arg(format!(
                "intrinsics must have finite fx > 0, fy > 0, cx, cy (got {k:?})"
            )));
        }
        Ok(Camera {
            width,
            height,
            projection,
            intrinsics,
            pose,
            model: Model::Pinhole,
            near: 0.0,
            far: f64::INFINITY,
        })
    }

    /// This camera with clip distances `near` and `far` (see [`Camera::near`]): `0 <= near <
    /// far`, `near` finite, `far` possibly infinite.
    pub fn with_clip(mut self, near: f64, far: f64) -> Result<Camera> {
        if !(near >= 0.0 && near.is_finite() && far > near) {
            return Err(Error::arg(format!(
                "clip distances need 0 <= near < far with a finite near, got near={near} \
                 far={far}"
            )));
        }
        self.near = near;
        self.far = far;
        Ok(self)
    }

    /// Whether the clip distances cut anything away.
    pub fn is_clipped(&self) -> bool {
        self.near > 0.0 || self.far < f64::INFINITY
    }

    /// An equirectangular (spherical, LiDAR range image) camera: see [`Model`]. Angles in
    /// degrees: `azimuth` within `[-360, 360]` with `min < max` and a span of at most 360,
    /// `elevation` within `[-90, 90]` with `min < max`.
    pub fn equirectangular(
        width: u32,
        height: u32,
        azimuth_degrees: [f64; 2],
        elevation_degrees: [f64; 2],
        pose: Pose,
    ) -> Result<Camera> {
        check_azimuth(azimuth_degrees)?;
        let [a0, a1] = azimuth_degrees;
        let [e0, e1] = elevation_degrees;
        if !(e0 < e1 && e0 >= -90.0 && e1 <= 90.0) {
            return Err(Error::arg(format!(
                "elevation range must be min < max within [-90, 90] degrees, got \
                 {elevation_degrees:?}"
            )));
        }
        let mut c = Camera::perspective_fov(width, height, 90.0, pose)?;
        c.model = Model::Equirectangular {
            azimuth: [a0.to_radians(), a1.to_radians()],
            elevation: [e0.to_radians(), e1.to_radians()],
        };
        Ok(c)
    }

    /// An equidistant fisheye camera whose inscribed image circle spans `fov_degrees` in
    /// `(0, 360]`: see [`Model`].
    pub fn fisheye(width: u32, height: u32, fov_degrees: f64, pose: Pose) -> Result<Camera> {
        if !(fov_degrees > 0.0 && fov_degrees <= 360.0) {
            return Err(Error::arg(format!(
                "fisheye field of view must be in (0, 360] degrees, got {fov_degrees}"
            )));
        }
        let mut c = Camera::perspective_fov(width, height, 90.0, pose)?;
        c.model = Model::Fisheye {
            fov: fov_degrees.to_radians(),
        };
        Ok(c)
    }

    /// Pinhole camera from a vertical field of view (degrees), square pixels, centred principal
    /// point.
    pub fn perspective_fov(
        width: u32,
        height: u32,
        fov_y_degrees: f64,
        pose: Pose,
    ) -> Result<Camera> {
        if !(fov_y_degrees > 0.0 && fov_y_degrees < 180.0) {
            return Err(Error::arg(format!(
                "vertical field of view must be in (0, 180) degrees, got {fov_y_degrees}"
            )));
        }
        let fy = 0.5 * height as f64 / (0.5 * fov_y_degrees.to_radians()).tan();
        let k = Intrinsics {
            fx: fy,
            fy,
            cx: 0.5 * width as f64,
            cy: 0.5 * height as f64,
        };
        Camera::new(width, height, Projection::Perspective, k, pose)
    }

    /// A camera from OpenGL matrices as pyrender, trimesh and Blender exports give them:
    /// `view` is camera-from-world (OpenGL frame: x right, y up, looking along -z; rigid) and
    /// `projection` maps that frame to clip space, either perspective (last row `0 0 -1 0`,
    /// `glFrustum` / `gluPerspective` form) or orthographic (last row `0 0 0 1`, `glOrtho`).
    /// The image spans NDC `[-1, 1]` on both axes, NDC y up = row 0: with `P` the projection,
    /// perspective `fx = P00 W/2`, `cx = (1 - P02) W/2`, `fy = P11 H/2`, `cy = (1 + P12) H/2`;
    /// orthographic `fx = P00 W/2`, `cx = (1 + P03) W/2`, `fy = P11 H/2`, `cy = (1 - P13) H/2`.
    /// The near and far planes of `projection` become the camera's clip distances
    /// ([`Camera::with_clip`]): perspective `near = P23 / (P22 - 1)`, `far = P23 / (P22 + 1)`
    /// (infinite when `P22 = -1`); orthographic `near = (P23 + 1) / P22`, `far = (P23 - 1) /
    /// P22`, a negative near taken as 0 (rays start on the camera's z = 0 plane).
    pub fn from_opengl_matrices(
        view: [[f64; 4]; 4],
        projection: [[f64; 4]; 4],
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        let all_finite = |m: &[[f64; 4]; 4]| m.iter().flatten().all(|v| v.is_finite());
        if !all_finite(&view) || !all_finite(&projection) {
            return Err(Error::arg("view and projection matrices must be finite"));
        }
        if view[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(Error::arg(format!(
                "view matrix: the last row must be 0 0 0 1 (a rigid camera-from-world), got {:?}",
                view[3]
            )));
        }
        // world_from_camera = view^-1 = [R^T | -R^T t] for a rigid view (checked by the pose).
        let mut inv = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                inv[i][j] = view[j][i];
            }
            inv[i][3] = -(0..3).map(|k| view[k][i] * view[k][3]).sum::<f64>();
        }
        inv[3][3] = 1.0;
        let pose = Pose::from_opengl_matrix(inv)?;
        let p = projection;
        let (w, h) = (width as f64, height as f64);
        let (projection, k, near, far) = if p[3] == [0.0, 0.0, -1.0, 0.0] {
            let k = Intrinsics {
                fx: p[0][0] * w / 2.0,
                fy: p[1][1] * h / 2.0,
                cx: (1.0 - p[0][2]) * w / 2.0,
                cy: (1.0 + p[1][2]) * h / 2.0,
            };
            let far = if p[2][2] == -1.0 {
                f64::INFINITY
            } else {
                p[2][3] / (p[2][2] + 1.0)
            };
            (Projection::Perspective, k, p[2][3] / (p[2][2] - 1.0), far)
        } else if p[3] == [0.0, 0.0, 0.0, 1.0] {
            let k = Intrinsics {
                fx: p[0][0] * w / 2.0,
                fy: p[1][1] * h / 2.0,
                cx: (1.0 + p[0][3]) * w / 2.0,
                cy: (1.0 - p[1][3]) * h / 2.0,
            };
            let near = ((p[2][3] + 1.0) / p[2][2]).max(0.0);
            (Projection::Orthographic, k, near, (p[2][3] - 1.0) / p[2][2])
        } else {
            return Err(Error::arg(format!(
                "projection matrix: the last row must be 0 0 -1 0 (perspective) or 0 0 0 1 \
                 (orthographic), got {:?}",
                p[3]
            )));
        };
        let skew = [p[0][1], p[1][0]];
        if skew != [0.0, 0.0] {
            return Err(Error::arg(format!(
                "projection matrix: skewed projections are not supported (P01, P10 = {skew:?})"
            )));
        }
        Camera::new(width, height, projection, k, pose)?
            .with_clip(near, far)
            .map_err(|e| Error::arg(format!("projection matrix: {e}")))
    }

    /// Orthographic camera showing the camera-frame rectangle `x in [left, right]`,
    /// `y in [top, bottom]` (y down, so `top < bottom`).
    pub fn orthographic(
        width: u32,
        height: u32,
        left: f64,
        right: f64,
        top: f64,
        bottom: f64,
        pose: Pose,
    ) -> Result<Camera> {
        if !(right > left && bottom > top) {
            return Err(Error::arg(format!(
                "orthographic view rectangle needs left < right and top < bottom (y down), got \
                 left={left} right={right} top={top} bottom={bottom}"
            )));
        }
        let fx = width as f64 / (right - left);
        let fy = height as f64 / (bottom - top);
        let k = Intrinsics {
            fx,
            fy,
            cx: -left * fx,
            cy: -top * fy,
        };
        Camera::new(width, height, Projection::Orthographic, k, pose)
    }

    /// A camera looking along `view_dir` whose image the bounding sphere just fills (it touches
    /// the nearer pair of image borders). Perspective uses `fov_y_degrees`; orthographic ignores it.
    pub fn fit(
        sphere: BoundingSphere,
        view_dir: DVec3,
        up: DVec3,
        width: u32,
        height: u32,
        projection: Projection,
        fov_y_degrees: f64,
    ) -> Result<Camera> {
        let r = if sphere.radius > 0.0 {
            sphere.radius
        } else {
            1.0
        };
        let dir = view_dir.normalized();
        match projection {
            Projection::Perspective => {
                // Half-angle of the narrower side: the sphere is tangent to those borders.
                let half_y = 0.5 * fov_y_degrees.to_radians();
                let half_x = (half_y.tan() * width as f64 / height as f64).atan();
                let half = half_x.min(half_y);
                let dist = r / half.sin();
                let pose = Pose::look_at(sphere.center - dir * dist, sphere.center, up)?;
                Camera::perspective_fov(width, height, fov_y_degrees, pose)
            }
            Projection::Orthographic => {
                let pose = Pose::look_at(sphere.center - dir * (2.0 * r), sphere.center, up)?;
                let s = width.min(height) as f64 / (2.0 * r); // pixels per unit
                let (hw, hh) = (0.5 * width as f64 / s, 0.5 * height as f64 / s);
                Camera::orthographic(width, height, -hw, hw, -hh, hh, pose)
            }
        }
    }

    /// The same camera at another image size: the same pose, model and field of view, `K`
    /// scaled by `width / self.width` and `height / self.height` (for an orthographic camera,
    /// the same view rectangle). At the camera's own size it is the camera, bit for bit.
    pub fn resized(&self, width: u32, height: u32) -> Result<Camera> {
        if (width, height) == (self.width, self.height) {
            return Ok(*self);
        }
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        let k = self.intrinsics;
        let scaled = Intrinsics {
            fx: k.fx * sx,
            fy: k.fy * sy,
            cx: k.cx * sx,
            cy: k.cy * sy,
        };
        let mut c = Camera::new(width, height, self.projection, scaled, self.pose)?;
        c.model = self.model;
        c.with_clip(self.near, self.far)
    }

    pub fn num_pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The camera-frame direction (perspective) or offset (orthographic) of pixel (u, v)'s centre:
    /// `((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy)`.
    #[inline]
    pub fn pixel_to_camera_xy(&self, u: u32, v: u32) -> (f64, f64) {
        let k = &self.intrinsics;
        (
            (u as f64 + 0.5 - k.cx) / k.fx,
            (v as f64 + 0.5 - k.cy) / k.fy,
        )
    }

    /// The primary ray through the centre of pixel (u, v). Every method gets its rays here, so
    /// their images can be compared bit for bit.
    #[inline]
    pub fn ray(&self, u: u32, v: u32) -> Ray {
        let (origin, dir) = self.ray_f64(u, v);
        Ray {
            origin: origin.as_f32(),
            dir: dir.as_f32(),
        }
    }

    /// [`Camera::ray`] before rounding to f32: `(origin, direction)` in world coordinates. The
    /// direction is not normalised: its camera-frame z is 1, so a ray parameter `t` is the
    /// hit's z depth (perspective: `(x_c, y_c, 1)` rotated; orthographic: the unit optical
    /// axis, from the pixel's point on the z = 0 image plane).
    ///
    /// Panoramic models ([`Model`]) give unit directions from the centre, and a zero direction
    /// for a fisheye pixel outside its image circle (such a ray never hits).
    #[inline]
    pub fn ray_f64(&self, u: u32, v: u32) -> (DVec3, DVec3) {
        let p = &self.pose;
        if let Some(d) = self.panoramic_direction(u, v) {
            return (p.center, p.world_direction(d));
        }
        let (xc, yc) = self.pixel_to_camera_xy(u, v);
        match self.projection {
            Projection::Perspective => (p.center, p.x_axis * xc + p.y_axis * yc + p.z_axis),
            Projection::Orthographic => (p.center + p.x_axis * xc + p.y_axis * yc, p.z_axis),
        }
    }

    /// This camera as seen from a mesh's local `frame` (see [`crate::frame`]): the same pixels
    /// and rays, the centre mapped in f64, orthographic pixels-per-unit scaled, perspective
    /// intrinsics unchanged.
    pub fn in_frame(&self, frame: &Frame) -> Result<Camera> {
        let mut c = *self;
        c.pose.center = frame.to_local(self.pose.center);
        if self.projection == Projection::Orthographic {
            c.intrinsics.fx *= frame.scale();
            c.intrinsics.fy *= frame.scale();
        }
        let mut local = Camera::new(c.width, c.height, c.projection, c.intrinsics, c.pose)?;
        local.model = self.model;
        (local.near, local.far) = (self.near, self.far);
        Ok(local)
    }

    /// The camera-frame unit direction of pixel (u, v) for a panoramic [`Model`] (zero outside
    /// a fisheye's circle); `None` for a pinhole camera.
    pub fn panoramic_direction(&self, u: u32, v: u32) -> Option<DVec3> {
        let (w, h) = (self.width as f64, self.height as f64);
        let (x, y) = (u as f64 + 0.5, v as f64 + 0.5);
        match self.model {
            Model::Pinhole => None,
            Model::Equirectangular { azimuth, elevation } => {
                let az = azimuth[0] + x * (azimuth[1] - azimuth[0]) / w;
                let el = elevation[1] - y * (elevation[1] - elevation[0]) / h;
                Some(spherical_direction(az, el))
            }
            Model::Fisheye { fov } => {
                let (dx, dy) = (x - 0.5 * w, y - 0.5 * h);
                let r = (dx * dx + dy * dy).sqrt();
                let theta = r * fov / w.min(h);
                if theta > 0.5 * fov {
                    return Some(DVec3::default());
                }
                if r == 0.0 {
                    return Some(DVec3::new(0.0, 0.0, 1.0));
                }
                let s = theta.sin() / r;
                Some(DVec3::new(s * dx, s * dy, theta.cos()))
            }
        }
    }

    /// Every pixel's [`Camera::ray_f64`], row-major (`v * width + u`): origins and directions.
    pub fn rays(&self) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        (0..self.height)
            .flat_map(|v| (0..self.width).map(move |u| (u, v)))
            .map(|(u, v)| {
                let (o, d) = self.ray_f64(u, v);
                (o.to_array(), d.to_array())
            })
            .unzip()
    }

    /// The per-column and per-row terms of [`Camera::ray`], computed once per image, so that a
    /// renderer tracing many rays pays six f64 additions per ray instead of two divisions and
    /// six multiplications. [`RayGrid::ray`] equals [`Camera::ray`] bit for bit.
    pub fn ray_grid(&self) -> RayGrid {
        RayGrid::new(self)
    }

    /// Factor turning a hit's ray parameter (= z depth) into the distance along the ray.
    #[inline]
    pub fn distance_per_z(&self, u: u32, v: u32) -> f64 {
        match self.projection {
            Projection::Perspective => {
                let (xc, yc) = self.pixel_to_camera_xy(u, v);
                (xc * xc + yc * yc + 1.0).sqrt()
            }
            Projection::Orthographic => 1.0,
        }
    }

    /// Continuous image coordinates of a world point and its camera-frame z (the depth). For a
    /// perspective camera the image coordinates are meaningless when `z <= 0`.
    #[inline]
    pub fn project(&self, p: DVec3) -> (f64, f64, f64) {
        let c = self.pose.camera_from_world(p);
        let k = &self.intrinsics;
        match self.projection {
            Projection::Perspective => (k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy, c.z),
            Projection::Orthographic => (k.fx * c.x + k.cx, k.fy * c.y + k.cy, c.z),
        }
    }

    /// Back-projects pixel (u, v) at z depth `z` to a world point.
    pub fn unproject(&self, u: u32, v: u32, z: f64) -> DVec3 {
        let (xc, yc) = self.pixel_to_camera_xy(u, v);
        let s = match self.projection {
            Projection::Perspective => z,
            Projection::Orthographic => 1.0,
        };
        self.pose.world_from_camera(DVec3::new(xc * s, yc * s, z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_down_minus_z_is_opencv() {
        let p = Pose::look_at(
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0),
        )
        .unwrap();
        assert_eq!(p.x_axis, DVec3::new(1.0, 0.0, 0.0));
        assert_eq!(p.y_axis, DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(p.z_axis, DVec3::new(0.0, 0.0, -1.0));
        assert!(Pose::look_at(
            DVec3::new(0.0, 5.0, 0.0),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0)
        )
        .is_err());
        let back = Pose::from_matrix(p.matrix()).unwrap();
        assert_eq!(back, p);
    }

    /// The tabulated rays are `Camera::ray`'s bit for bit, perspective and orthographic, with
    /// off-centre principal points and a tilted pose.
    #[test]
    fn ray_grid_equals_camera_ray() {
        let pose = Pose::look_at(
            DVec3::new(0.3, -2.0, 7.5),
            DVec3::new(0.1, 0.2, -0.3),
            DVec3::new(0.2, 1.0, 0.1),
        )
        .unwrap();
        for projection in [Projection::Perspective, Projection::Orthographic] {
            let k = Intrinsics {
                fx: 91.7,
                fy: 88.3,
                cx: 31.2,
                cy: 20.9,
            };
            let cam = Camera::new(57, 41, projection, k, pose).unwrap();
            let grid = cam.ray_grid();
            assert_eq!(grid.common_origin(), projection == Projection::Perspective);
            for v in 0..cam.height {
                for u0 in 0..cam.width - 3 {
                    let (o, d) = grid.span::<4>(u0, v);
                    for i in 0..4 {
                        let r = cam.ray(u0 + i as u32, v);
                        for a in 0..3 {
                            assert_eq!(o[a][i].to_bits(), r.origin.to_array()[a].to_bits());
                            assert_eq!(d[a][i].to_bits(), r.dir.to_array()[a].to_bits());
                        }
                    }
                }
                for u in 0..cam.width {
                    assert_eq!(
                        grid.distance_per_z(u, v).to_bits(),
                        cam.distance_per_z(u, v).to_bits()
                    );
                    let (a, b) = (grid.ray(u, v), cam.ray(u, v));
                    assert_eq!(
                        a.origin.to_array().map(f32::to_bits),
                        b.origin.to_array().map(f32::to_bits)
                    );
                    assert_eq!(
                        a.dir.to_array().map(f32::to_bits),
                        b.dir.to_array().map(f32::to_bits)
                    );
                }
            }
        }
    }

    /// A resized camera sees the same world point at the same fraction of the image (the
    /// field of view is kept), for both projections and an off-centre principal point; a
    /// panoramic camera keeps its angles; at its own size a camera is unchanged.
    #[test]
    fn resized_keeps_the_field_of_view() {
        let pose = Pose::look_at(
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0),
        )
        .unwrap();
        let k = Intrinsics {
            fx: 70.0,
            fy: 65.0,
            cx: 30.5,
            cy: 20.25,
        };
        let p = DVec3::new(0.2, -0.1, 0.3);
        for projection in [Projection::Perspective, Projection::Orthographic] {
            let cam = Camera::new(64, 48, projection, k, pose).unwrap();
            assert_eq!(cam.resized(64, 48).unwrap(), cam);
            let big = cam.resized(256, 96).unwrap();
            let (u, v, z) = cam.project(p);
            let (u2, v2, z2) = big.project(p);
            assert!((u / 64.0 - u2 / 256.0).abs() < 1e-12, "{u} {u2}");
            assert!((v / 48.0 - v2 / 96.0).abs() < 1e-12, "{v} {v2}");
            assert_eq!(z, z2);
        }
        let pano = Camera::equirectangular(90, 30, [-180.0, 180.0], [-25.0, 15.0], pose).unwrap();
        let half = pano.resized(45, 15).unwrap();
        assert_eq!((half.width, half.height, half.model), (45, 15, pano.model));
        assert!(pano.resized(0, 10).is_err());
    }

    #[test]
    fn project_unproject_round_trip() {
        let pose = Pose::look_at(
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0),
        )
        .unwrap();
        for cam in [
            Camera::perspective_fov(64, 48, 40.0, pose).unwrap(),
            Camera::orthographic(64, 48, -1.0, 1.0, -0.75, 0.75, pose).unwrap(),
        ] {
            let w = cam.unproject(10, 20, 2.5);
            let (u, v, z) = cam.project(w);
            assert!((u - 10.5).abs() < 1e-9 && (v - 20.5).abs() < 1e-9 && (z - 2.5).abs() < 1e-9);
        }
    }

    #[test]
    fn rejects_bad_cameras() {
        let pose = Pose::look_at(
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::default(),
            DVec3::new(0.0, 1.0, 0.0),
        )
        .unwrap();
        assert!(Camera::perspective_fov(0, 10, 40.0, pose).is_err());
        assert!(Camera::perspective_fov(10, 10, 180.0, pose).is_err());
        assert!(Camera::orthographic(10, 10, 1.0, -1.0, -1.0, 1.0, pose).is_err());
        let mut m = pose.matrix();
        m[0][0] = 2.0;
        assert!(Pose::from_matrix(m).is_err());
    }
}
