//! `cameras.json`: every view's camera, depth kind, files and png16 encoding, with the conventions.
//!
//! Enough to back-project any pixel of any output to a world point without reading the code:
//! the file carries a `conventions` block spelling out the frame, pixel centres, the
//! back-projection formula (the one in [`crate::camera`]), how to turn `distance` into `z`, and
//! how to decode png16 values. [`read_cameras_json`] parses the views back, validating the
//! cameras as [`Camera::new`] and [`Pose::from_matrix`] do, so a batch can resume from it.
//!
//! Floats are written shortest-round-trip and parsed exactly (serde_json's `float_roundtrip`),
//! so a written and re-read camera is bit-identical.

use std::collections::HashSet;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::camera::{Camera, Intrinsics, Model, Pose, Projection};
use crate::error::{Error, Result};
use crate::image::DepthKind;
use crate::output::atomic::write_atomic;
use crate::output::png16::PngEncoding;

/// The output files of one view, as names relative to the directory holding `cameras.json`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ViewFiles {
    /// `(H, W)` float32 depth, `inf` = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub npy: Option<String>,
    /// 16-bit PNG, decoded with the view's png16 scale and offset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub png16: Option<String>,
    /// Float32 OpenEXR, channel `Z`, `inf` = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exr: Option<String>,
    /// 8-bit colourised preview, for viewing only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preview: Option<String>,
    /// `(H, W)` int32 triangle ids, `-1` = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub triangle_ids: Option<String>,
    /// `(H, W, 3)` float32 unit geometric normals (world frame), NaN = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<String>,
    /// 8-bit RGB preview of the normals, for viewing only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal_preview: Option<String>,
    /// `(H, W, 3)` float32 world points, NaN = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<String>,
    /// Binary little-endian PLY point cloud of the hit pixels with normals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ply: Option<String>,
    /// 8-bit PNG, 255 = hit, 0 = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// 16-bit PNG of instance id + 1, 0 = miss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
}

/// One view as recorded in `cameras.json`. Its `index` in the file is its position in the list.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewRecord {
    /// Unique within one `cameras.json`; the stem of the view's file names.
    pub name: String,
    pub camera: Camera,
    pub depth_kind: DepthKind,
    pub files: ViewFiles,
    /// Present when a png16 file was written.
    pub png16: Option<PngEncoding>,
}

impl ViewRecord {
    /// A record with no files yet.
    pub fn new(name: impl Into<String>, camera: Camera, depth_kind: DepthKind) -> ViewRecord {
        ViewRecord {
            name: name.into(),
            camera,
            depth_kind,
            files: ViewFiles::default(),
            png16: None,
        }
    }
}

/// The `conventions` block: fixed text written into every `cameras.json`.
#[derive(Serialize)]
struct Conventions {
    frame: &'static str,
    pixel_centre: &'static str,
    row0: &'static str,
    units: &'static str,
    #[serde(rename = "K")]
    k: &'static str,
    world_from_camera: &'static str,
    depth: &'static str,
    back_projection: &'static str,
    distance_to_z: &'static str,
    png16: &'static str,
    miss: &'static str,
    arrays: &'static str,
    surface: &'static str,
    models: &'static str,
}

const CONVENTIONS: Conventions = Conventions {
    frame: "OpenCV: x right, y down, z forward",
    pixel_centre: "pixel (u, v) (u = column, v = row, 0-based) has its centre at (u+0.5, v+0.5)",
    row0: "top",
    units: "depths and translations are in the mesh's world units",
    k: "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; pixels for perspective, pixels per world unit for \
        orthographic (whose image plane is the camera's z = 0 plane)",
    world_from_camera: "row-major 4x4 rigid transform taking camera-frame points to world points; \
        columns 0..2 are the camera's x, y, z axes in world coordinates, column 3 its centre",
    depth: "depth_kind 'z': camera-frame z (along the optical axis); 'distance': Euclidean \
        distance from the ray origin (the camera centre for perspective, the pixel's point on the \
        z = 0 image plane for orthographic) to the hit",
    back_projection: "x_c = (u + 0.5 - cx) / fx * s, y_c = (v + 0.5 - cy) / fy * s, \
        p_c = (x_c, y_c, z) with s = z for perspective and s = 1 for orthographic; \
        p_world = world_from_camera @ [x_c, y_c, z, 1]",
    distance_to_z: "perspective: z = distance / sqrt(((u + 0.5 - cx) / fx)^2 + \
        ((v + 0.5 - cy) / fy)^2 + 1); orthographic: z = distance",
    png16: "depth = value / png16_scale + png16_offset; value 0 = miss; png16_clamped counts hit \
        pixels clamped into 1..65535",
    miss: "inf in float outputs (npy, exr), 0 in png16, black in the preview, -1 in triangle ids",
    arrays: "npy depth (H, W) float32 and triangle ids (H, W) int32, row-major, row 0 at the top; \
        exr: one FLOAT channel 'Z'",
    surface: "normal npy (H, W, 3) float32: unit geometric normal (p1 - p0) x (p2 - p0) of the \
        hit triangle, world frame, NaN = miss; normal preview RGB = round((n + 1) / 2 * 255); \
        points npy (H, W, 3) float32 world points, NaN = miss; ply: binary little-endian \
        float x y z nx ny nz per hit pixel, row-major; mask png 255 = hit; instance png \
        (16-bit) instance id + 1, 0 = miss",
    models: "model 'pinhole' (or absent): K and projection as above. 'equirectangular': column u \
        looks at azimuth az = azimuth_radians[0] + (u + 0.5) * (azimuth_radians[1] - \
        azimuth_radians[0]) / width, row v at elevation el = elevation_radians[1] - (v + 0.5) * \
        (elevation_radians[1] - elevation_radians[0]) / height; camera-frame direction \
        (cos el sin az, -sin el, cos el cos az) (azimuth 0 = +z, growing towards +x; elevation up \
        = -y). 'fisheye' (equidistant): (dx, dy) = (u + 0.5 - width / 2, v + 0.5 - height / 2), \
        r = |(dx, dy)|, theta = r * fov_radians / min(width, height), direction (sin theta dx / r, \
        sin theta dy / r, cos theta); pixels with theta > fov_radians / 2 are always misses. \
        Panoramic rays start at the camera centre with unit directions: depth is the distance, \
        p_world = world_from_camera @ [distance * direction, 1]; K is unused",
};

/// One view as it appears in the file.
#[derive(Serialize, Deserialize)]
struct ViewJson {
    name: String,
    index: usize,
    width: u32,
    height: u32,
    projection: String,
    depth_kind: String,
    #[serde(rename = "K")]
    k: [[f64; 3]; 3],
    world_from_camera: [[f64; 4]; 4],
    /// Absent for pinhole cameras.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    azimuth_radians: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    elevation_radians: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fov_radians: Option<f64>,
    /// Clip distances ([`Camera::near`]); absent when they clip nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    near: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    far: Option<f64>,
    files: ViewFiles,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    png16_scale: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    png16_offset: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    png16_clamped: Option<u64>,
}

impl ViewJson {
    fn from_record(index: usize, r: &ViewRecord) -> ViewJson {
        let c = &r.camera;
        ViewJson {
            name: r.name.clone(),
            index,
            width: c.width,
            height: c.height,
            projection: c.projection.name().to_string(),
            depth_kind: r.depth_kind.name().to_string(),
            k: c.intrinsics.matrix(),
            world_from_camera: c.pose.matrix(),
            model: c.model.is_panoramic().then(|| c.model.name().to_string()),
            azimuth_radians: match c.model {
                Model::Equirectangular { azimuth, .. } => Some(azimuth),
                _ => None,
            },
            elevation_radians: match c.model {
                Model::Equirectangular { elevation, .. } => Some(elevation),
                _ => None,
            },
            fov_radians: match c.model {
                Model::Fisheye { fov } => Some(fov),
                _ => None,
            },
            near: (c.near > 0.0).then_some(c.near),
            far: c.far.is_finite().then_some(c.far),
            files: r.files.clone(),
            png16_scale: r.png16.map(|e| e.scale),
            png16_offset: r.png16.map(|e| e.offset),
            png16_clamped: r.png16.map(|e| e.clamped),
        }
    }

    fn into_record(self, position: usize) -> std::result::Result<ViewRecord, String> {
        let what = |m: String| format!("view {position} ({:?}): {m}", self.name);
        if self.index != position {
            return Err(what(format!(
                "index is {}, expected its position {position}",
                self.index
            )));
        }
        let k = self.k;
        if k[0][1] != 0.0 || k[1][0] != 0.0 || k[2] != [0.0, 0.0, 1.0] {
            return Err(what(format!(
                "K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {k:?}"
            )));
        }
        let projection = Projection::parse(&self.projection).map_err(|e| what(e.to_string()))?;
        let depth_kind = DepthKind::parse(&self.depth_kind).map_err(|e| what(e.to_string()))?;
        let pose = Pose::from_matrix(self.world_from_camera).map_err(|e| what(e.to_string()))?;
        let intrinsics = Intrinsics {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
        };
        let mut camera = Camera::new(self.width, self.height, projection, intrinsics, pose)
            .map_err(|e| what(e.to_string()))?;
        camera.model = model_of(
            self.model.as_deref(),
            self.azimuth_radians,
            self.elevation_radians,
            self.fov_radians,
        )
        .map_err(what)?;
        let camera = camera
            .with_clip(self.near.unwrap_or(0.0), self.far.unwrap_or(f64::INFINITY))
            .map_err(|e| what(e.to_string()))?;
        let png16 = match (self.png16_scale, self.png16_offset) {
            (Some(scale), Some(offset)) => Some(PngEncoding {
                scale,
                offset,
                clamped: self.png16_clamped.unwrap_or(0),
            }),
            (None, None) => None,
            _ => {
                return Err(what(
                    "png16_scale and png16_offset must come together".into(),
                ))
            }
        };
        Ok(ViewRecord {
            name: self.name,
            camera,
            depth_kind,
            files: self.files,
            png16,
        })
    }
}

/// The camera model of a view record, checked as [`Camera::equirectangular`] and
/// [`Camera::fisheye`] check theirs.
fn model_of(
    name: Option<&str>,
    azimuth: Option<[f64; 2]>,
    elevation: Option<[f64; 2]>,
    fov: Option<f64>,
) -> std::result::Result<Model, String> {
    use std::f64::consts::{FRAC_PI_2, PI, TAU};
    match (name, azimuth, elevation, fov) {
        (None | Some("pinhole"), None, None, None) => Ok(Model::Pinhole),
        (Some("equirectangular"), Some(a), Some(e), None) => {
            if !(a[0] < a[1] && a[1] - a[0] <= TAU && a[0] >= -TAU && a[1] <= TAU) {
                return Err(format!("azimuth_radians {a:?} out of range"));
            }
            if !(e[0] < e[1] && e[0] >= -FRAC_PI_2 && e[1] <= FRAC_PI_2) {
                return Err(format!("elevation_radians {e:?} out of range"));
            }
            Ok(Model::Equirectangular {
                azimuth: a,
                elevation: e,
            })
        }
        (Some("fisheye"), None, None, Some(f)) if f > 0.0 && f <= 2.0 * PI => {
            Ok(Model::Fisheye { fov: f })
        }
        _ => Err(format!(
            "model {name:?} with azimuth_radians {azimuth:?}, elevation_radians {elevation:?}, \
             fov_radians {fov:?}: expected pinhole (no angles), equirectangular (azimuth and \
             elevation) or fisheye (fov in (0, 2 pi])"
        )),
    }
}

#[derive(Serialize)]
struct CamerasOut<'a> {
    depthray_version: &'a str,
    conventions: &'a Conventions,
    views: Vec<ViewJson>,
}

#[derive(Deserialize)]
struct CamerasIn {
    views: Vec<ViewJson>,
}

/// Writes `views` to `path` (conventionally `DIR/cameras.json`) as pretty JSON, atomically.
/// View names must be unique.
pub fn write_cameras_json(path: &Path, views: &[ViewRecord]) -> Result<()> {
    let mut seen = HashSet::new();
    if let Some(dup) = views.iter().find(|v| !seen.insert(v.name.as_str())) {
        return Err(Error::output(
            path,
            format!("view name {:?} appears twice", dup.name),
        ));
    }
    let doc = CamerasOut {
        depthray_version: env!("CARGO_PKG_VERSION"),
        conventions: &CONVENTIONS,
        views: views
            .iter()
            .enumerate()
            .map(|(i, v)| ViewJson::from_record(i, v))
            .collect(),
    };
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &doc)?;
        w.write_all(b"\n")
    })
}

/// Reads the views of a `cameras.json` written by [`write_cameras_json`], in file order.
pub fn read_cameras_json(path: &Path) -> Result<Vec<ViewRecord>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let doc: CamerasIn = serde_json::from_str(&text)
        .map_err(|e| Error::parse(path, Some(e.line()), e.to_string()))?;
    doc.views
        .into_iter()
        .enumerate()
        .map(|(i, v)| v.into_record(i).map_err(|m| Error::parse(path, None, m)))
        .collect()
}
