//! PyO3 bindings of depthray: conversions between numpy and the core types, and GIL release
//! around every render. No algorithm logic lives here.

use std::path::PathBuf;
use std::sync::Arc;

use depthray::camera::{Camera as CoreCamera, Intrinsics, Model, Pose, Projection};
use depthray::cancel::{run_polling, POLL_INTERVAL};
use depthray::geom::DVec3;
use depthray::instanced::InstancedScene;
use depthray::instances::{Instance, Instances, Transform};
use depthray::job::{
    render_instances_to_dir_until, ExplicitViews, RenderJob, DEFAULT_FOV_Y_DEGREES,
};
use depthray::mesh::WorldPositions;
use depthray::output::OutputFormat;
use depthray::query::{LentRows, RayHits as CoreRayHits};
use depthray::surface::{NormalFrame, SurfaceRequest};
use depthray::views::{UpAxis, ViewPreset};
use depthray::{DepthImage, DepthKind, Error, Method, RenderOptions};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLike2, PyArrayMethods,
    PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// Core errors as Python exceptions, with the core's message (which names the file and line):
/// a file that cannot be read or written (`Io`, `Output`: a missing file, a full or read-only
/// disk) is `OSError`, everything else (bad content, bad arguments) `ValueError`.
fn err(e: Error) -> PyErr {
    match e {
        Error::Io { .. } | Error::Output { .. } => PyOSError::new_err(e.to_string()),
        Error::OutOfMemory { .. } => pyo3::exceptions::PyMemoryError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The rows of an (n, 3) array.
fn rows3<T: Copy + Default + Send + Sync>(
    a: &numpy::ndarray::ArrayView2<'_, T>,
    what: &str,
) -> PyResult<Vec<[T; 3]>> {
    if a.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what} must be an (n, 3) array, got shape {:?}",
            a.shape()
        )));
    }
    if let Some(flat) = a.as_slice() {
        // C-contiguous (the usual case): one pass over the buffer, by all threads (with the
        // GIL held, so that no Python thread writes the array meanwhile).
        return Ok(depthray::mesh::rows3(flat));
    }
    Ok(a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// An (n, 3) array of numbers as float64 rows; a `ValueError` naming `what` otherwise.
fn array3(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let a = obj
        .extract::<PyArrayLike2<'_, f64, AllowTypeChange>>()
        .map_err(|e| {
            PyValueError::new_err(format!("{what} must be an (n, 3) array of numbers: {e}"))
        })?;
    rows3(&a.as_array(), what)
}

/// Runs pending Python signal handlers (Ctrl-C raises `KeyboardInterrupt` here); the poll of
/// `depthray::cancel::run_polling`, which waits without the GIL.
fn check_signals() -> PyResult<()> {
    Python::attach(|py| py.check_signals())
}

/// A triangle mesh (see `depthray.Mesh`).
#[pyclass(module = "depthray._core", frozen)]
#[derive(Clone)]
struct Mesh(Arc<depthray::Mesh>);

#[pymethods]
impl Mesh {
    /// `vertices` (n, 3) and `faces` (m, 3): float32 vertices are kept as float32, anything
    /// else as float64 (never rounded to float32 first); faces converted to uint32 if needed
    /// (one copy into the Rust-owned mesh, so renders can run without the GIL).
    #[new]
    fn new(
        vertices: &Bound<'_, PyAny>,
        faces: PyArrayLike2<'_, u32, AllowTypeChange>,
    ) -> PyResult<Self> {
        let f = faces.as_array();
        if f.ncols() != 3 {
            return Err(PyValueError::new_err(format!(
                "faces must be (m, 3); got {:?}",
                f.shape()
            )));
        }
        let triangles = f.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
        let mesh = if let Ok(v) = vertices.extract::<PyReadonlyArray2<'_, f32>>() {
            let positions = rows3(&v.as_array(), "vertices")?;
            depthray::Mesh::new(positions, triangles)
        } else {
            let positions = array3(vertices, "vertices")?;
            depthray::Mesh::from_f64(positions, triangles)
        };
        Ok(Mesh(Arc::new(mesh.map_err(err)?)))
    }

    /// The vertices as given: (n, 3) float32 or float64.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.0.positions().len();
        Ok(match self.0.world_positions() {
            WorldPositions::F32(p) => {
                let flat: Vec<f32> = p.iter().flatten().copied().collect();
                flat.into_pyarray(py).reshape([n, 3])?.into_any()
            }
            WorldPositions::F64(p) => {
                let flat: Vec<f64> = p.iter().flatten().copied().collect();
                flat.into_pyarray(py).reshape([n, 3])?.into_any()
            }
        })
    }

    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let flat: Vec<u32> = self.0.triangles().iter().flatten().copied().collect();
        flat.into_pyarray(py).reshape([self.0.triangles().len(), 3])
    }

    #[getter]
    fn num_triangles(&self) -> usize {
        self.0.num_triangles()
    }

    #[getter]
    fn num_vertices(&self) -> usize {
        self.0.positions().len()
    }

    /// Pickles as `(Mesh, (vertices, faces))`: two plain arrays, rebuilt (and re-checked)
    /// where it lands.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let m = slf.get();
        let args = PyTuple::new(py, [m.vertices(py)?.into_any(), m.faces(py)?.into_any()])?;
        Ok((py.get_type::<Mesh>().into_any(), args))
    }

    /// Immutable: a copy is the same object.
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    /// The vertices' dtype as given: "float32" or "float64".
    #[getter]
    fn dtype(&self) -> &'static str {
        match self.0.world_positions() {
            WorldPositions::F32(_) => "float32",
            WorldPositions::F64(_) => "float64",
        }
    }

    /// Counts, bounds, degeneracies and watertightness as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = py.detach(|| self.0.info());
        let d = PyDict::new(py);
        d.set_item("vertices", i.vertices)?;
        d.set_item("triangles", i.triangles)?;
        d.set_item("unreferenced_vertices", i.unreferenced_vertices)?;
        d.set_item("degenerate_triangles", i.degenerate_triangles)?;
        d.set_item("boundary_edges", i.boundary_edges)?;
        d.set_item("nonmanifold_edges", i.nonmanifold_edges)?;
        d.set_item("watertight", i.watertight)?;
        let (lo, hi) = i
            .bounds
            .map_or(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(a, b)| {
                (a.to_array(), b.to_array())
            });
        d.set_item("bounds_min", lo)?;
        d.set_item("bounds_max", hi)?;
        Ok(d)
    }
}

/// Loads a mesh file; returns `(mesh, report)` where the report says what was fixed.
#[pyfunction]
#[pyo3(signature = (path, max_triangles=None))]
fn load_mesh<'py>(
    py: Python<'py>,
    path: PathBuf,
    max_triangles: Option<usize>,
) -> PyResult<(Mesh, Bound<'py, PyDict>)> {
    let limits = depthray::io::LoadLimits {
        max_triangles,
        ..Default::default()
    };
    let loaded = py
        .detach(|| depthray::io::load_with(&path, &limits))
        .map_err(err)?;
    let d = report_dict(py, &loaded.report)?;
    Ok((Mesh(Arc::new(loaded.mesh)), d))
}

/// A loader's report as a dict.
fn report_dict<'py>(py: Python<'py>, r: &depthray::io::LoadReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("format", r.format.map(|f| format!("{f:?}").to_lowercase()))?;
    d.set_item("gzipped", r.gzipped)?;
    d.set_item("polygons_triangulated", r.polygons_triangulated)?;
    d.set_item("faces_dropped", r.faces_dropped)?;
    d.set_item("notes", r.notes.clone())?;
    Ok(d)
}

/// Loads a file's instances (glTF nodes, OBJ groups, or the one mesh): `(instances, names,
/// report)`, the instances a list of `(Mesh, 4x4 world-from-mesh)`.
#[pyfunction]
#[pyo3(signature = (path, max_triangles=None))]
fn load_scene<'py>(
    py: Python<'py>,
    path: PathBuf,
    max_triangles: Option<usize>,
) -> PyResult<(Vec<PlacedMesh>, Vec<String>, Bound<'py, PyDict>)> {
    let limits = depthray::io::LoadLimits {
        max_triangles,
        ..Default::default()
    };
    let loaded = py
        .detach(|| depthray::io::load_scene_with(&path, &limits))
        .map_err(err)?;
    let d = report_dict(py, &loaded.report)?;
    Ok((placed(py, loaded.instances.items())?, loaded.names, d))
}

fn mat4(m: [[f64; 4]; 4]) -> Vec<Vec<f64>> {
    m.iter().map(|r| r.to_vec()).collect()
}

fn to_mat4(rows: Vec<Vec<f64>>) -> PyResult<[[f64; 4]; 4]> {
    to_named_mat4(rows, "world_from_camera")
}

/// A 4x4 matrix argument, or a `ValueError` naming it.
fn to_named_mat4(rows: Vec<Vec<f64>>, name: &str) -> PyResult<[[f64; 4]; 4]> {
    let mut m = [[0.0; 4]; 4];
    if rows.len() != 4 || rows.iter().any(|r| r.len() != 4) {
        return Err(PyValueError::new_err(format!(
            "{name} must be a 4x4 matrix"
        )));
    }
    for (i, r) in rows.iter().enumerate() {
        m[i].copy_from_slice(r);
    }
    Ok(m)
}

/// A world-from-camera pose from a 4x4 matrix, OpenCV or (with `opengl`) OpenGL axes.
fn pose_of(world_from_camera: Vec<Vec<f64>>, opengl: bool) -> PyResult<Pose> {
    let m = to_mat4(world_from_camera)?;
    if opengl {
        Pose::from_opengl_matrix(m)
    } else {
        Pose::from_matrix(m)
    }
    .map_err(err)
}

/// The cameras of a `cameras.json`: a list of `(name, Camera)`, bit for bit as written.
#[pyfunction]
fn load_cameras(path: PathBuf) -> PyResult<Vec<(String, Camera)>> {
    let records = depthray::output::read_cameras_json(&path).map_err(err)?;
    Ok(records
        .into_iter()
        .map(|r| (r.name, Camera(r.camera)))
        .collect())
}

/// A camera (see `depthray.Camera`).
#[pyclass(module = "depthray._core", frozen)]
#[derive(Clone)]
struct Camera(CoreCamera);

#[pymethods]
impl Camera {
    /// A pinhole or orthographic camera from intrinsics — `fx, fy, cx, cy`, or `K` (3x3) —
    /// and a world-from-camera pose (OpenCV frame, or OpenGL with `opengl=True`).
    #[new]
    #[pyo3(signature = (width, height, fx=None, fy=None, cx=None, cy=None, world_from_camera=None,
                        projection="perspective", opengl=false, K=None))]
    #[allow(clippy::too_many_arguments, non_snake_case)]
    fn new(
        width: u32,
        height: u32,
        fx: Option<f64>,
        fy: Option<f64>,
        cx: Option<f64>,
        cy: Option<f64>,
        world_from_camera: Option<Vec<Vec<f64>>>,
        projection: &str,
        opengl: bool,
        K: Option<[[f64; 3]; 3]>,
    ) -> PyResult<Self> {
        let world_from_camera = world_from_camera
            .ok_or_else(|| PyTypeError::new_err("Camera() needs world_from_camera (a 4x4 pose)"))?;
        let pose = pose_of(world_from_camera, opengl)?;
        let k = match (K, fx, fy, cx, cy) {
            (Some(k), None, None, None, None) => Intrinsics::from_matrix(k).map_err(err)?,
            (None, Some(fx), Some(fy), Some(cx), Some(cy)) => Intrinsics { fx, fy, cx, cy },
            (Some(_), ..) => {
                return Err(PyTypeError::new_err(
                    "Camera(): give either K or fx, fy, cx, cy, not both",
                ))
            }
            _ => {
                return Err(PyTypeError::new_err(
                    "Camera() needs the intrinsics: fx, fy, cx, cy, or K",
                ))
            }
        };
        let proj = Projection::parse(projection).map_err(err)?;
        Ok(Camera(
            CoreCamera::new(width, height, proj, k, pose).map_err(err)?,
        ))
    }

    #[staticmethod]
    fn look_at_pose(eye: [f64; 3], target: [f64; 3], up: [f64; 3]) -> PyResult<Vec<Vec<f64>>> {
        let p = Pose::look_at(
            DVec3::from_array(eye),
            DVec3::from_array(target),
            DVec3::from_array(up),
        )
        .map_err(err)?;
        Ok(mat4(p.matrix()))
    }

    #[staticmethod]
    fn from_fov(
        width: u32,
        height: u32,
        fov_y_degrees: f64,
        world_from_camera: Vec<Vec<f64>>,
    ) -> PyResult<Self> {
        let pose = Pose::from_matrix(to_mat4(world_from_camera)?).map_err(err)?;
        Ok(Camera(
            CoreCamera::perspective_fov(width, height, fov_y_degrees, pose).map_err(err)?,
        ))
    }

    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn from_ortho(
        width: u32,
        height: u32,
        left: f64,
        right: f64,
        top: f64,
        bottom: f64,
        world_from_camera: Vec<Vec<f64>>,
    ) -> PyResult<Self> {
        let pose = Pose::from_matrix(to_mat4(world_from_camera)?).map_err(err)?;
        Ok(Camera(
            CoreCamera::orthographic(width, height, left, right, top, bottom, pose).map_err(err)?,
        ))
    }

    #[staticmethod]
    #[pyo3(signature = (mesh, view_dir, up, width, height, projection="perspective", fov_y_degrees=DEFAULT_FOV_Y_DEGREES))]
    fn fit(
        mesh: &Mesh,
        view_dir: [f64; 3],
        up: [f64; 3],
        width: u32,
        height: u32,
        projection: &str,
        fov_y_degrees: f64,
    ) -> PyResult<Self> {
        let sphere = mesh.0.world_bounding_sphere().ok_or_else(|| {
            PyValueError::new_err("cannot fit a camera to a mesh with no triangles")
        })?;
        let proj = Projection::parse(projection).map_err(err)?;
        let c = CoreCamera::fit(
            sphere,
            DVec3::from_array(view_dir),
            DVec3::from_array(up),
            width,
            height,
            proj,
            fov_y_degrees,
        )
        .map_err(err)?;
        Ok(Camera(c))
    }

    /// A camera from OpenGL `view` (camera-from-world) and `projection` 4x4 matrices, as
    /// pyrender, trimesh and Blender give them (see `depthray::Camera::from_opengl_matrices`).
    #[staticmethod]
    fn from_matrices(
        view: Vec<Vec<f64>>,
        projection: Vec<Vec<f64>>,
        width: u32,
        height: u32,
    ) -> PyResult<Self> {
        let v = to_named_mat4(view, "view")?;
        let p = to_named_mat4(projection, "projection")?;
        Ok(Camera(
            CoreCamera::from_opengl_matrices(v, p, width, height).map_err(err)?,
        ))
    }

    /// An equirectangular (spherical / LiDAR range image) camera: column `u` at azimuth
    /// `az0 + (u + 0.5) (az1 - az0) / width` (0 = the optical axis, growing to the right), row
    /// `v` at elevation `el1 - (v + 0.5) (el1 - el0) / height` (row 0 on top), degrees. Renders
    /// `distance` depth with `naive`, `bvh` or `auto`.
    #[staticmethod]
    #[pyo3(signature = (width, height, world_from_camera, azimuth_range=(-180.0, 180.0),
                        elevation_range=(-90.0, 90.0), opengl=false))]
    fn equirectangular(
        width: u32,
        height: u32,
        world_from_camera: Vec<Vec<f64>>,
        azimuth_range: (f64, f64),
        elevation_range: (f64, f64),
        opengl: bool,
    ) -> PyResult<Self> {
        let pose = pose_of(world_from_camera, opengl)?;
        let (a, e) = (azimuth_range, elevation_range);
        Ok(Camera(
            CoreCamera::equirectangular(width, height, [a.0, a.1], [e.0, e.1], pose)
                .map_err(err)?,
        ))
    }

    /// An equidistant fisheye camera whose inscribed image circle spans `fov_degrees` (up to
    /// 360). Renders `distance` depth with `naive`, `bvh` or `auto`.
    #[staticmethod]
    #[pyo3(signature = (width, height, fov_degrees, world_from_camera, opengl=false))]
    fn fisheye(
        width: u32,
        height: u32,
        fov_degrees: f64,
        world_from_camera: Vec<Vec<f64>>,
        opengl: bool,
    ) -> PyResult<Self> {
        let pose = pose_of(world_from_camera, opengl)?;
        Ok(Camera(
            CoreCamera::fisheye(width, height, fov_degrees, pose).map_err(err)?,
        ))
    }

    /// "pinhole", "equirectangular" or "fisheye".
    #[getter]
    fn model(&self) -> &'static str {
        self.0.model.name()
    }

    fn __eq__(&self, other: &Camera) -> bool {
        self.0 == other.0
    }

    #[getter]
    fn width(&self) -> u32 {
        self.0.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.0.height
    }
    #[getter]
    fn projection(&self) -> &'static str {
        self.0.projection.name()
    }
    /// Intrinsics `K` as a 3x3 nested list.
    #[getter(K)]
    fn k(&self) -> Vec<Vec<f64>> {
        self.0
            .intrinsics
            .matrix()
            .iter()
            .map(|r| r.to_vec())
            .collect()
    }
    /// Row-major 4x4 world-from-camera matrix (OpenCV frame).
    #[getter]
    fn world_from_camera(&self) -> Vec<Vec<f64>> {
        mat4(self.0.pose.matrix())
    }
    /// Near clip distance (0 = none).
    #[getter]
    fn near(&self) -> f64 {
        self.0.near
    }
    /// Far clip distance (inf = none).
    #[getter]
    fn far(&self) -> f64 {
        self.0.far
    }
    /// This camera with clip distances: surfaces nearer than `near` or farther than `far`
    /// (z depth for pinhole cameras, distance for panoramic ones) are cut away.
    #[pyo3(signature = (near=0.0, far=f64::INFINITY))]
    fn clipped(&self, near: f64, far: f64) -> PyResult<Camera> {
        Ok(Camera(self.0.with_clip(near, far).map_err(err)?))
    }

    /// Pickles as `_camera(width, height, fx, fy, cx, cy, world_from_camera, projection,
    /// model, angles, (near, far))`, which rebuilds the same camera bit for bit, every model.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let c = &slf.get().0;
        let k = c.intrinsics;
        let angles: Vec<f64> = match c.model {
            Model::Pinhole => vec![],
            Model::Equirectangular { azimuth, elevation } => {
                vec![azimuth[0], azimuth[1], elevation[0], elevation[1]]
            }
            Model::Fisheye { fov } => vec![fov],
        };
        let args = (
            c.width,
            c.height,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            mat4(c.pose.matrix()),
            c.projection.name(),
            c.model.name(),
            angles,
            (c.near, c.far),
        )
            .into_pyobject(py)?;
        let rebuild = py.import("depthray._core")?.getattr("_camera")?;
        Ok((rebuild, args))
    }

    /// Immutable: a copy is the same object.
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    /// Every pixel's ray: `(origins (H, W, 3) float64, directions (H, W, 3) float64)`, world
    /// frame. Directions are not normalised: their camera-frame z is 1, so `cast_rays`'s `t` is
    /// the z depth (orthographic: unit optical axis from the pixel's point on the image plane).
    #[allow(clippy::type_complexity)]
    fn rays<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
        let cam = self.0;
        let (o, d) = py.detach(|| cam.rays());
        let shape = [cam.height as usize, cam.width as usize, 3];
        let flat = |v: Vec<[f64; 3]>| v.into_iter().flatten().collect::<Vec<f64>>();
        Ok((
            flat(o).into_pyarray(py).reshape(shape)?,
            flat(d).into_pyarray(py).reshape(shape)?,
        ))
    }

    fn __repr__(&self) -> String {
        let (c, k) = (&self.0, self.0.intrinsics);
        let model = if c.model.is_panoramic() {
            c.model.name()
        } else {
            c.projection.name()
        };
        let clip = if c.is_clipped() {
            format!(", near={}, far={}", c.near, c.far)
        } else {
            String::new()
        };
        format!(
            "Camera({}x{}, {model}, fx={:.3}, fy={:.3}, cx={:.3}, cy={:.3}, eye={:?}{clip})",
            c.width,
            c.height,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            c.pose.center.to_array()
        )
    }
}

/// A spinning LiDAR's rays (see `depthray::camera::lidar_rays`): `(origins, directions)`,
/// each (beams, steps, 3) float64, world frame, unit directions.
#[pyfunction]
#[pyo3(signature = (world_from_sensor, elevations, steps, azimuth_range=(-180.0, 180.0),
                    opengl=false))]
#[allow(clippy::type_complexity)]
fn lidar_rays<'py>(
    py: Python<'py>,
    world_from_sensor: Vec<Vec<f64>>,
    elevations: Vec<f64>,
    steps: u32,
    azimuth_range: (f64, f64),
    opengl: bool,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
    let pose = pose_of(world_from_sensor, opengl)?;
    let a = [azimuth_range.0, azimuth_range.1];
    let (o, d) = depthray::camera::lidar_rays(&pose, &elevations, a, steps).map_err(err)?;
    let shape = [elevations.len(), steps as usize, 3];
    let flat = |v: Vec<[f64; 3]>| v.into_iter().flatten().collect::<Vec<f64>>();
    Ok((
        flat(o).into_pyarray(py).reshape(shape)?,
        flat(d).into_pyarray(py).reshape(shape)?,
    ))
}

/// The cameras of `params` for a mesh (the preset's fitted to it, or the explicit ones at
/// the parameters' size): a list of `(name, Camera)`.
#[pyfunction]
fn view_cameras(mesh: &Mesh, params: &RenderParams) -> PyResult<Vec<(String, Camera)>> {
    let views = params.0.views_of(&mesh.0).map_err(err)?;
    Ok(views
        .into_iter()
        .map(|v| (v.name, Camera(v.camera)))
        .collect())
}

/// What `Scene.cast_rays` returns: `t` (N,) float32 (inf = miss), `triangle_id` (N,) int32
/// (-1 = miss), `uv` (N, 2) float32 barycentrics, `normal` (N, 3) float32 unit geometric
/// normals (world frame).
#[pyclass(module = "depthray._core", frozen)]
struct RayHits {
    #[pyo3(get)]
    t: Py<PyArray1<f32>>,
    #[pyo3(get)]
    triangle_id: Py<PyArray1<i32>>,
    #[pyo3(get)]
    uv: Py<PyArray2<f32>>,
    #[pyo3(get)]
    normal: Py<PyArray2<f32>>,
    rays: usize,
    hits: usize,
}

#[pymethods]
impl RayHits {
    fn __len__(&self) -> usize {
        self.rays
    }
    fn __repr__(&self) -> String {
        format!("RayHits({} rays, {} hits)", self.rays, self.hits)
    }
}

fn ray_hits(py: Python<'_>, h: CoreRayHits) -> PyResult<RayHits> {
    let n = h.t.len();
    let hits = h.triangle.iter().filter(|&&i| i >= 0).count();
    let flat2: Vec<f32> = h.uv.into_flattened();
    let flat3: Vec<f32> = h.normal.into_flattened();
    Ok(RayHits {
        t: h.t.into_pyarray(py).unbind(),
        triangle_id: h.triangle.into_pyarray(py).unbind(),
        uv: flat2.into_pyarray(py).reshape([n, 2])?.unbind(),
        normal: flat3.into_pyarray(py).reshape([n, 3])?.unbind(),
        rays: n,
        hits,
    })
}

/// An (N, 3) array of coordinates as ray queries read it: in place (no copy) when NumPy
/// gives it as float64 or float32 in C order, else converted by NumPy to float64 first.
enum Coords<'py> {
    F64(PyReadonlyArray2<'py, f64>),
    F32(PyReadonlyArray2<'py, f32>),
}

impl Coords<'_> {
    /// How many rows.
    fn rows(&self) -> usize {
        match self {
            Coords::F64(a) => a.shape()[0],
            Coords::F32(a) => a.shape()[0],
        }
    }

    /// The rows, lent to the query: read while the GIL is released, so a Python thread could
    /// write the array meanwhile; `LentRows` reads each value once, and such a write changes
    /// only the answers for its rows.
    fn lend(&self) -> LentRows<'_> {
        // SAFETY: `coords` made the array C-contiguous (N, 3) and aligned; the borrow held by
        // `self` keeps it alive and unresized for as long as the rows are lent.
        unsafe {
            match self {
                Coords::F64(a) => LentRows::f64(a.data(), self.rows()),
                Coords::F32(a) => LentRows::f32(a.data(), self.rows()),
            }
        }
    }
}

/// Origins and directions: (N, 3) each, or (..., 3) of the same shape (flattened, as Open3D
/// keeps the leading shape of its inputs); and `W` when both are (H, W, 3) arrays (a grid of
/// rays, as `Camera.rays()` gives).
fn ray_arrays<'py>(
    origins: &Bound<'py, PyAny>,
    directions: &Bound<'py, PyAny>,
) -> PyResult<(Coords<'py>, Coords<'py>, Option<usize>)> {
    let ((o, so), (d, sd)) = (
        coords(origins, "origins")?,
        coords(directions, "directions")?,
    );
    let (no, nd) = (o.rows(), d.rows());
    if no != nd {
        return Err(PyValueError::new_err(format!(
            "origins and directions must have the same number of rays, got {no} and {nd}"
        )));
    }
    let width = (so.len() == 3 && so == sd).then(|| so[1]);
    Ok((o, d, width))
}

/// An (..., 3) array as [`Coords`] of its rows, and the array's shape.
fn coords<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<(Coords<'py>, Vec<usize>)> {
    let np = obj.py().import("numpy")?;
    let a = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    if shape.last() != Some(&3) {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (N, 3) (or (..., 3)), got {shape:?}"
        )));
    }
    // A view where NumPy can make one.
    let flat = a.call_method1("reshape", ((-1i64, 3i64),))?;
    if let Ok(x) = flat.extract::<PyReadonlyArray2<'py, f64>>() {
        if x.is_c_contiguous() && x.data().is_aligned() {
            return Ok((Coords::F64(x), shape));
        }
    } else if let Ok(x) = flat.extract::<PyReadonlyArray2<'py, f32>>() {
        if x.is_c_contiguous() && x.data().is_aligned() {
            return Ok((Coords::F32(x), shape));
        }
    }
    // A new float64 array in C order (aligned, as NumPy allocates).
    let kw = PyDict::new(obj.py());
    kw.set_item("dtype", "float64")?;
    kw.set_item("order", "C")?;
    let c = np
        .call_method("array", (flat,), Some(&kw))
        .and_then(|c| c.extract::<PyReadonlyArray2<'py, f64>>())
        .map_err(|e| {
            PyValueError::new_err(format!("{what} must be an (N, 3) array of numbers: {e}"))
        })?;
    Ok((Coords::F64(c), shape))
}

/// A scene prepared for one method; `render` once per view (see `depthray.Scene`, the Python
/// class over this one).
#[pyclass(module = "depthray._core", frozen, subclass)]
struct Scene(InstancedScene);

fn stats_dict<'py>(py: Python<'py>, s: &depthray::Stats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rays", s.rays)?;
    d.set_item("hit_pixels", s.hit_pixels)?;
    d.set_item("ray_triangle_tests", s.ray_triangle_tests)?;
    d.set_item("depth_updates", s.depth_updates)?;
    d.set_item("bbox_tests", s.bbox_tests)?;
    d.set_item("nodes_visited", s.nodes_visited)?;
    d.set_item("fragments", s.fragments)?;
    d.set_item("hit_rate", s.hit_rate())?;
    d.set_item("prepare_s", s.prepare_s)?;
    d.set_item("search_s", s.search_s)?;
    d.set_item("trace_s", s.trace_s)?;
    Ok(d)
}

/// One instance as Python sees it: the mesh and its row-major 4x4 world-from-mesh transform.
type PlacedMesh = (Py<Mesh>, Vec<Vec<f64>>);

/// Instances as Python sees them; instances of one mesh share one `Mesh` object.
fn placed(py: Python<'_>, items: &[Instance]) -> PyResult<Vec<PlacedMesh>> {
    let mut seen: Vec<(*const depthray::Mesh, Py<Mesh>)> = Vec::new();
    let mut out = Vec::with_capacity(items.len());
    for i in items {
        let ptr = Arc::as_ptr(&i.mesh);
        let obj = match seen.iter().find(|(p, _)| *p == ptr) {
            Some((_, o)) => o.clone_ref(py),
            None => {
                let o = Py::new(py, Mesh(i.mesh.clone()))?;
                seen.push((ptr, o.clone_ref(py)));
                o
            }
        };
        out.push((obj, mat4(i.world_from_mesh.0)));
    }
    Ok(out)
}

/// Instances from a `Mesh` or a list of `(Mesh, transforms)` pairs, `transforms` one 4x4
/// world-from-mesh matrix or an (N, 4, 4) float64 array of N (read in place: a million
/// instances need no Python list of matrices).
fn instances(obj: &Bound<'_, PyAny>) -> PyResult<Instances> {
    if let Ok(m) = obj.extract::<PyRef<'_, Mesh>>() {
        return Ok(Instances::single(m.0.clone()));
    }
    let kind =
        || PyTypeError::new_err("a scene is a Mesh or a list of (Mesh, 4x4 transform) pairs");
    let pairs: Vec<(PyRef<'_, Mesh>, Bound<'_, PyAny>)> = obj.extract().map_err(|_| kind())?;
    let mut items = Vec::with_capacity(pairs.len());
    for (k, (mesh, t)) in pairs.into_iter().enumerate() {
        let bad = |what: &str| PyValueError::new_err(format!("scene item {k}: {what}"));
        let place = |m: [[f64; 4]; 4]| Instance {
            mesh: mesh.0.clone(),
            world_from_mesh: Transform(m),
        };
        if let Ok(a) = t.extract::<PyReadonlyArray3<'_, f64>>() {
            let a = a.as_array();
            if a.shape()[1..] != [4, 4] {
                return Err(bad(&format!(
                    "an array of transforms must be (N, 4, 4), got {:?}",
                    a.shape()
                )));
            }
            for m in a.outer_iter() {
                items.push(place(std::array::from_fn(|i| {
                    std::array::from_fn(|j| m[[i, j]])
                })));
            }
        } else {
            let rows: Vec<Vec<f64>> = t.extract().map_err(|_| bad("the transform must be 4x4"))?;
            items.push(place(
                to_mat4(rows).map_err(|_| bad("the transform must be 4x4"))?,
            ));
        }
    }
    Instances::new(items).map_err(err)
}

/// A (H, W, C) float32 array from per-pixel rows.
fn pixel_array<'py, const C: usize>(
    py: Python<'py>,
    shape: [usize; 2],
    v: Option<Vec<[f32; C]>>,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    v.map(|v| {
        let flat: Vec<f32> = v.into_iter().flatten().collect();
        Ok(flat
            .into_pyarray(py)
            .reshape([shape[0], shape[1], C])?
            .into_any())
    })
    .transpose()
}

#[pymethods]
impl Scene {
    /// `method` prepared for `instances` (a Mesh, or a list of `(Mesh, 4x4)` pairs merged into
    /// one world-space mesh); `auto` is resolved for `views` views of `width` x `height`.
    #[new]
    #[pyo3(signature = (instances, method="auto", views=1, width=256, height=256))]
    fn new(
        py: Python<'_>,
        instances: &Bound<'_, PyAny>,
        method: &str,
        views: usize,
        width: u32,
        height: u32,
    ) -> PyResult<Self> {
        let m = Method::parse(method).map_err(err)?;
        let plan = depthray::methods::auto::Plan {
            views,
            width,
            height,
        };
        let inst = self::instances(instances)?;
        Ok(Scene(
            py.detach(|| InstancedScene::new(inst, m, plan))
                .map_err(err)?,
        ))
    }

    #[getter]
    fn method(&self) -> &'static str {
        self.0.method().name()
    }

    /// The method as asked for (`auto` unresolved).
    #[getter]
    fn requested_method(&self) -> &'static str {
        self.0.requested.name()
    }

    /// `(views, width, height)` the scene was prepared for.
    #[getter]
    fn plan(&self) -> (usize, u32, u32) {
        let p = &self.0.plan;
        (p.views, p.width, p.height)
    }

    /// The instances: a list of `(Mesh, 4x4 world-from-mesh)`; instances of one mesh share
    /// one `Mesh` object (so a pickle holds each mesh once).
    #[getter]
    fn instances(&self, py: Python<'_>) -> PyResult<Vec<PlacedMesh>> {
        placed(py, self.0.instances().items())
    }

    /// The instances merged in world space: the mesh the method renders, or whose image a
    /// scene sharing geometry renders (merged on first use).
    #[getter]
    fn mesh(&self, py: Python<'_>) -> PyResult<Mesh> {
        Ok(Mesh(py.detach(|| self.0.mesh()).map_err(err)?))
    }

    /// Whether the instances share geometry (`bvh`), rather than being merged.
    #[getter]
    fn shares_geometry(&self) -> bool {
        self.0.is_shared()
    }

    #[getter]
    fn build_s(&self) -> f64 {
        self.0.build_s
    }

    /// Renders one view: a dict of `depth` (H, W) float32, `triangle_id` and `instance_id`
    /// (H, W) int32, `normal` and `points` (H, W, 3) float32 and `uv` (H, W, 2) float32 (None
    /// unless named in `outputs`), and `stats` (a dict).
    #[pyo3(signature = (camera, depth="z", stats=false, row_stride=1, threads=0, outputs=Vec::new(), normal_frame="world"))]
    #[allow(clippy::too_many_arguments)]
    fn _render<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        depth: &str,
        stats: bool,
        row_stride: u32,
        threads: usize,
        outputs: Vec<String>,
        normal_frame: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let opts = RenderOptions {
            depth: DepthKind::parse(depth).map_err(err)?,
            stats,
            row_stride,
        };
        let frame = NormalFrame::parse(normal_frame).map_err(err)?;
        let want = SurfaceRequest::from_names(&outputs, frame).map_err(err)?;
        let cam = camera.0;
        let out = py
            .detach(|| {
                run_polling(threads, POLL_INTERVAL, check_signals, |c| {
                    depthray::job::render_full_until(&self.0, &cam, &opts, &want, c)
                })
            })
            .map_err(err)??
            .map_err(err)?;
        let shape = [out.image.height as usize, out.image.width as usize];
        let d = PyDict::new(py);
        d.set_item("depth", out.image.depth.into_pyarray(py).reshape(shape)?)?;
        d.set_item(
            "triangle_id",
            out.image.triangle_id.into_pyarray(py).reshape(shape)?,
        )?;
        d.set_item(
            "instance_id",
            out.instance_id.into_pyarray(py).reshape(shape)?,
        )?;
        d.set_item("normal", pixel_array(py, shape, out.surface.normal)?)?;
        d.set_item("points", pixel_array(py, shape, out.surface.points)?)?;
        d.set_item("uv", pixel_array(py, shape, out.surface.uv)?)?;
        d.set_item("stats", stats_dict(py, &out.stats)?)?;
        Ok(d)
    }

    /// Renders several views of one size at once: a dict of `depth` (V, H, W) float32 and
    /// `stats` (a list of V dicts). The GIL is released while rendering.
    #[pyo3(signature = (cameras, depth="z", stats=false, row_stride=1, threads=0))]
    fn _render_many<'py>(
        &self,
        py: Python<'py>,
        cameras: Vec<PyRef<'py, Camera>>,
        depth: &str,
        stats: bool,
        row_stride: u32,
        threads: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let opts = RenderOptions {
            depth: DepthKind::parse(depth).map_err(err)?,
            stats,
            row_stride,
        };
        let cams: Vec<_> = cameras.iter().map(|c| c.0).collect();
        // The stack is made on the render's own pool, and the views' images freed there.
        let (flat, stats) = py
            .detach(|| {
                run_polling(threads, POLL_INTERVAL, check_signals, |c| {
                    let views = self.0.render_many_until(&cams, &opts, c)?;
                    let images: Vec<_> = views.iter().map(|v| &v.image).collect();
                    let flat = DepthImage::depth_stack(&images);
                    let stats: Vec<_> = views.into_iter().map(|v| v.stats).collect();
                    Ok::<_, Error>((flat, stats))
                })
            })
            .map_err(err)??
            .map_err(err)?;
        let (h, w) = cams
            .first()
            .map_or((0, 0), |c| (c.height as usize, c.width as usize));
        let list = PyList::empty(py);
        for st in &stats {
            list.append(stats_dict(py, st)?)?;
        }
        let d = PyDict::new(py);
        d.set_item("depth", flat.into_pyarray(py).reshape([cams.len(), h, w])?)?;
        d.set_item("stats", list)?;
        Ok(d)
    }

    /// The nearest hit of each ray `origin + t * direction` with `t_min <= t <= t_max`
    /// (`t` in units of the direction's length). Origins and directions (N, 3) (any float
    /// dtype; float64 and float32 in C order read in place, see [`Coords`]); returns a
    /// `RayHits`. Works whatever the scene's method (a BVH is built on the first ray query).
    /// The GIL is released while tracing.
    #[pyo3(signature = (origins, directions, t_min=0.0, t_max=f64::INFINITY))]
    fn cast_rays(
        &self,
        py: Python<'_>,
        origins: &Bound<'_, PyAny>,
        directions: &Bound<'_, PyAny>,
        t_min: f64,
        t_max: f64,
    ) -> PyResult<RayHits> {
        // An (H, W, 3) grid is passed as rows of W rays.
        let (o, d, width) = ray_arrays(origins, directions)?;
        let (o, d) = (o.lend(), d.lend());
        let h = py
            .detach(|| {
                self.0.ray_query().and_then(|q| match width {
                    Some(w) => q.cast_rows(&o, &d, w, t_min, t_max),
                    None => q.cast(&o, &d, t_min, t_max),
                })
            })
            .map_err(err)?;
        ray_hits(py, h)
    }

    /// Whether each ray hits anything with `t_min <= t <= t_max`: (N,) bool.
    #[pyo3(signature = (origins, directions, t_max=f64::INFINITY, t_min=0.0))]
    fn occluded<'py>(
        &self,
        py: Python<'py>,
        origins: &Bound<'py, PyAny>,
        directions: &Bound<'py, PyAny>,
        t_max: f64,
        t_min: f64,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let (o, d, _) = ray_arrays(origins, directions)?;
        let (o, d) = (o.lend(), d.lend());
        let r = py
            .detach(|| {
                self.0
                    .ray_query()
                    .and_then(|q| q.occluded(&o, &d, t_min, t_max))
            })
            .map_err(err)?;
        Ok(r.into_pyarray(py))
    }

    /// How many triangles each ray hits at `t > 0`: (N,) int32.
    fn count_intersections<'py>(
        &self,
        py: Python<'py>,
        origins: &Bound<'py, PyAny>,
        directions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i32>>> {
        let (o, d, _) = ray_arrays(origins, directions)?;
        let (o, d) = (o.lend(), d.lend());
        let r = py
            .detach(|| {
                self.0
                    .ray_query()
                    .and_then(|q| q.count_intersections(&o, &d))
            })
            .map_err(err)?;
        let r: Vec<i32> = r
            .into_iter()
            .map(|c| c.min(i32::MAX as u32) as i32)
            .collect();
        Ok(r.into_pyarray(py))
    }

    /// Whether each point (N, 3) is inside the mesh: (N,) bool (a vote of three ray parities;
    /// meaningful for closed meshes).
    fn contains<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let p = coords(points, "points")?.0;
        let p = p.lend();
        let r = py
            .detach(|| self.0.ray_query().and_then(|q| q.contains(&p)))
            .map_err(err)?;
        Ok(r.into_pyarray(py))
    }
}

/// How many of `views` views of `width` x `height` one `render_many` call renders
/// (`depthray::job::views_per_call`).
#[pyfunction]
fn views_per_call(width: u32, height: u32, views: usize) -> usize {
    depthray::job::views_per_call(width, height, views)
}

/// The instances (a list of `(Mesh, 4x4)` pairs) merged into one world-space mesh.
#[pyfunction]
fn merge_instances(py: Python<'_>, instances: &Bound<'_, PyAny>) -> PyResult<Mesh> {
    let inst = self::instances(instances)?;
    let (mesh, _) = py.detach(|| inst.merged()).map_err(err)?;
    Ok(Mesh(mesh))
}

/// Back-projects a depth array (H, W) of kind `depth` ("z" or "distance") rendered with
/// `camera` to world points (H, W, 3) float32; misses (inf) give NaN.
#[pyfunction]
#[pyo3(signature = (depth, camera, kind="z"))]
fn depth_to_points<'py>(
    py: Python<'py>,
    depth: PyArrayLike2<'_, f32, AllowTypeChange>,
    camera: &Camera,
    kind: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let a = depth.as_array();
    let shape = [a.nrows(), a.ncols()];
    if (shape[1], shape[0]) != (camera.0.width as usize, camera.0.height as usize) {
        return Err(PyValueError::new_err(format!(
            "depth is {}x{} (W x H), the camera is {}x{}",
            shape[1], shape[0], camera.0.width, camera.0.height
        )));
    }
    let kind = DepthKind::parse(kind).map_err(err)?;
    let values: Vec<f32> = a.iter().copied().collect();
    let cam = camera.0;
    let points = py
        .detach(|| depthray::surface::depth_to_points(&values, kind, &cam))
        .map_err(err)?;
    Ok(pixel_array(py, shape, Some(points))?.expect("requested"))
}

/// The view and render parameters of a job, frozen: built once by the command line, the
/// Python API and the dataset code from keyword arguments, the missing ones taken from the
/// core's defaults (`RenderJob::default`), and validated when made (`RenderJob::validate`).
#[pyclass(module = "depthray._core", frozen, eq)]
#[derive(Clone, PartialEq)]
struct RenderParams(RenderJob);

/// An image size from `int` (square) or `(width, height)`; any integer type (numpy's too).
fn image_size(size: &Bound<'_, PyAny>) -> PyResult<(u32, u32)> {
    let pair = || -> Option<(i64, i64)> {
        let v: Vec<i64> = size.extract().ok()?;
        (v.len() == 2).then(|| (v[0], v[1]))
    };
    let (w, h) = match size.extract::<i64>() {
        Ok(n) => (n, n),
        Err(_) => pair().ok_or_else(|| {
            PyTypeError::new_err(format!(
                "size must be an integer or a (width, height) pair of integers, got {}",
                size.repr().map(|r| r.to_string()).unwrap_or_default()
            ))
        })?,
    };
    let ok = |n: i64| (1..=u32::MAX as i64).contains(&n);
    if !ok(w) || !ok(h) {
        return Err(PyValueError::new_err(format!(
            "size must be positive, got {w}x{h}"
        )));
    }
    Ok((w as u32, h as u32))
}

#[pymethods]
impl RenderParams {
    #[new]
    #[pyo3(signature = (*, views=None, size=None, method=None, depth=None, projection=None,
                        fov=None, up=None, formats=None, png_scale=None, triangle_ids=None,
                        stack=None, stats=None, cameras=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        views: Option<&str>,
        size: Option<&Bound<'_, PyAny>>,
        method: Option<&str>,
        depth: Option<&str>,
        projection: Option<&str>,
        fov: Option<f64>,
        up: Option<&str>,
        formats: Option<&str>,
        png_scale: Option<f64>,
        triangle_ids: Option<bool>,
        stack: Option<bool>,
        stats: Option<bool>,
        cameras: Option<PathBuf>,
    ) -> PyResult<Self> {
        let d = RenderJob::default();
        if views.is_some() && cameras.is_some() {
            return Err(PyValueError::new_err(
                "views and cameras are exclusive: give a view preset or a cameras.json",
            ));
        }
        let explicit = cameras
            .map(|p| ExplicitViews::read(&p).map(Arc::new))
            .transpose()
            .map_err(err)?;
        // Explicit views default to their own size and depth kind.
        let (d_size, d_depth) = match &explicit {
            Some(e) => ((e.width, e.height), e.depth),
            None => ((d.width, d.height), d.depth),
        };
        let (width, height) = match size {
            Some(s) => image_size(s)?,
            None => d_size,
        };
        let job = RenderJob {
            views: views
                .map(ViewPreset::parse)
                .transpose()
                .map_err(err)?
                .unwrap_or(d.views),
            width,
            height,
            projection: projection
                .map(Projection::parse)
                .transpose()
                .map_err(err)?
                .unwrap_or(d.projection),
            fov_y_degrees: fov.unwrap_or(d.fov_y_degrees),
            up: up
                .map(UpAxis::parse)
                .transpose()
                .map_err(err)?
                .unwrap_or(d.up),
            method: method
                .map(Method::parse)
                .transpose()
                .map_err(err)?
                .unwrap_or(d.method),
            depth: depth
                .map(DepthKind::parse)
                .transpose()
                .map_err(err)?
                .unwrap_or(d_depth),
            formats: formats
                .map(OutputFormat::parse)
                .transpose()
                .map_err(err)?
                .unwrap_or(d.formats),
            png_scale: png_scale.or(d.png_scale),
            triangle_ids: triangle_ids.unwrap_or(d.triangle_ids),
            stack: stack.unwrap_or(d.stack),
            stats: stats.unwrap_or(d.stats),
            cameras: explicit,
        };
        job.validate().map_err(err)?;
        Ok(RenderParams(job))
    }

    /// The view preset's name (`None` with explicit `cameras`).
    #[getter]
    fn views(&self) -> Option<String> {
        self.0.cameras.is_none().then(|| self.0.views.name())
    }
    /// The `cameras.json` whose views are rendered, or `None` (the preset's views).
    #[getter]
    fn cameras(&self) -> Option<String> {
        let path = self.0.cameras.as_ref()?;
        Some(path.path.to_string_lossy().into_owned())
    }
    #[getter]
    fn size(&self) -> (u32, u32) {
        (self.0.width, self.0.height)
    }
    #[getter]
    fn width(&self) -> u32 {
        self.0.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.0.height
    }
    #[getter]
    fn method(&self) -> &'static str {
        self.0.method.name()
    }
    #[getter]
    fn depth(&self) -> &'static str {
        self.0.depth.name()
    }
    #[getter]
    fn projection(&self) -> &'static str {
        self.0.projection.name()
    }
    #[getter]
    fn fov(&self) -> f64 {
        self.0.fov_y_degrees
    }
    #[getter]
    fn up(&self) -> &'static str {
        self.0.up.name()
    }
    /// The output formats, comma-separated, in the order given.
    #[getter]
    fn formats(&self) -> String {
        let names: Vec<_> = self.0.formats.iter().map(|f| f.name()).collect();
        names.join(",")
    }
    #[getter]
    fn png_scale(&self) -> Option<f64> {
        self.0.png_scale
    }
    #[getter]
    fn triangle_ids(&self) -> bool {
        self.0.triangle_ids
    }
    #[getter]
    fn stack(&self) -> bool {
        self.0.stack
    }
    #[getter]
    fn stats(&self) -> bool {
        self.0.stats
    }

    /// The parameters as keyword arguments: `RenderParams(**p.as_dict()) == p`. This dict is
    /// what a batch's manifest records (and compares when resuming).
    fn as_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("views", self.views())?;
        d.set_item("size", [self.0.width, self.0.height])?;
        d.set_item("method", self.method())?;
        d.set_item("depth", self.depth())?;
        d.set_item("projection", self.projection())?;
        d.set_item("fov", self.fov())?;
        d.set_item("up", self.up())?;
        d.set_item("formats", self.formats())?;
        d.set_item("png_scale", self.png_scale())?;
        d.set_item("triangle_ids", self.triangle_ids())?;
        d.set_item("stack", self.stack())?;
        d.set_item("stats", self.stats())?;
        d.set_item("cameras", self.cameras())?;
        Ok(d)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.as_dict(py)?;
        let parts: Vec<String> = d
            .iter()
            .map(|(k, v)| Ok(format!("{}={}", k, v.repr()?)))
            .collect::<PyResult<_>>()?;
        Ok(format!("RenderParams({})", parts.join(", ")))
    }

    /// Pickles by its keyword arguments (worker processes rebuild and re-validate it).
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let rebuild = py.import("depthray._core")?.getattr("_render_params")?;
        Ok((rebuild, (slf.get().as_dict(py)?,)))
    }
}

/// The unpickler of [`Camera`]: a camera of the given model, its angles in radians as the core
/// keeps them (`[az0, az1, el0, el1]`, `[fov]` or none).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn _camera(
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    world_from_camera: Vec<Vec<f64>>,
    projection: &str,
    model: &str,
    angles: Vec<f64>,
    clip: (f64, f64),
) -> PyResult<Camera> {
    let pose = Pose::from_matrix(to_mat4(world_from_camera)?).map_err(err)?;
    let proj = Projection::parse(projection).map_err(err)?;
    let mut c =
        CoreCamera::new(width, height, proj, Intrinsics { fx, fy, cx, cy }, pose).map_err(err)?;
    c.model = match (model, angles.as_slice()) {
        ("pinhole", []) => Model::Pinhole,
        ("equirectangular", &[a0, a1, e0, e1]) => Model::Equirectangular {
            azimuth: [a0, a1],
            elevation: [e0, e1],
        },
        ("fisheye", &[fov]) => Model::Fisheye { fov },
        _ => {
            return Err(PyValueError::new_err(format!(
                "unknown camera model {model:?} with angles {angles:?}"
            )))
        }
    };
    Ok(Camera(c.with_clip(clip.0, clip.1).map_err(err)?))
}

/// `RenderParams(**kwargs)`: the unpickler of [`RenderParams`].
#[pyfunction]
fn _render_params<'py>(kwargs: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    kwargs
        .py()
        .get_type::<RenderParams>()
        .call((), Some(kwargs))
}

/// Renders every view of `params` for `mesh` (a Mesh or a list of `(Mesh, 4x4)` instances)
/// and writes the files and `cameras.json` into `out_dir` (see `depthray::job`); returns a
/// summary dict.
#[pyfunction]
#[pyo3(signature = (mesh, out_dir, params, threads=0))]
fn render_to_dir<'py>(
    py: Python<'py>,
    mesh: &Bound<'py, PyAny>,
    out_dir: PathBuf,
    params: &RenderParams,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let job = params.0.clone();
    let inst = instances(mesh)?;
    let s = py
        .detach(|| {
            run_polling(threads, POLL_INTERVAL, check_signals, |c| {
                render_instances_to_dir_until(inst, &out_dir, &job, c)
            })
        })
        .map_err(err)??
        .map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("views", s.records.len())?;
    d.set_item("method", s.method.name())?;
    d.set_item(
        "names",
        s.records.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item("width", params.0.width)?;
    d.set_item("height", params.0.height)?;
    d.set_item("build_s", s.build_s)?;
    d.set_item("render_s", s.render_s)?;
    d.set_item("write_s", s.write_s)?;
    d.set_item("stats", stats_dict(py, &s.stats)?)?;
    Ok(d)
}

/// Writes one depth array (H, W) float32 (inf = miss) as `format` (npy, png16, exr, preview)
/// with the core's writers; returns `(scale, offset)` for png16, else `None`.
#[pyfunction]
#[pyo3(signature = (path, depth, format, png_scale=None))]
fn write_image(
    py: Python<'_>,
    path: PathBuf,
    depth: PyArrayLike2<'_, f32, AllowTypeChange>,
    format: &str,
    png_scale: Option<f64>,
) -> PyResult<Option<(f64, f64)>> {
    let a = depth.as_array();
    let (h, w) = (a.nrows() as u32, a.ncols() as u32);
    let values: Vec<f32> = a.iter().copied().collect();
    let ids = values
        .iter()
        .map(|d| if d.is_finite() { 0 } else { -1 })
        .collect();
    let image = DepthImage {
        width: w,
        height: h,
        kind: DepthKind::Z,
        depth: values,
        triangle_id: ids,
    };
    let format = OutputFormat::from_name(format).map_err(err)?;
    py.detach(|| match format {
        OutputFormat::Npy => depthray::output::write_depth_npy(&path, &image).map(|_| None),
        OutputFormat::Png16 => depthray::output::write_png16(&path, &image, png_scale)
            .map(|e| Some((e.scale, e.offset))),
        OutputFormat::Exr => depthray::output::write_exr(&path, &image).map(|_| None),
        OutputFormat::Preview => depthray::output::write_preview(&path, &image).map(|_| None),
        other => Err(Error::arg(format!(
            "write_image writes a depth array (npy, png16, exr or preview), not {:?}: the \
             surface formats come from render_to_dir",
            other.name()
        ))),
    })
    .map_err(err)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Mesh>()?;
    m.add_class::<Camera>()?;
    m.add_class::<Scene>()?;
    m.add_class::<RayHits>()?;
    m.add_class::<RenderParams>()?;
    m.add_function(wrap_pyfunction!(_render_params, m)?)?;
    m.add_function(wrap_pyfunction!(_camera, m)?)?;
    m.add_function(wrap_pyfunction!(load_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(load_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(lidar_rays, m)?)?;
    m.add_function(wrap_pyfunction!(view_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(render_to_dir, m)?)?;
    m.add_function(wrap_pyfunction!(write_image, m)?)?;
    m.add_function(wrap_pyfunction!(depth_to_points, m)?)?;
    m.add_function(wrap_pyfunction!(merge_instances, m)?)?;
    m.add_function(wrap_pyfunction!(views_per_call, m)?)?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add("OUTPUTS", SurfaceRequest::OUTPUTS.to_vec())?;
    m.add(
        "FORMATS",
        OutputFormat::ALL
            .iter()
            .map(|f| f.name())
            .collect::<Vec<_>>(),
    )?;
    m.add(
        "METHODS",
        Method::ALL.iter().map(|m| m.name()).collect::<Vec<_>>(),
    )?;
    m.add(
        "MESH_SUFFIXES",
        depthray::io::MESH_EXTENSIONS
            .map(|e| format!(".{e}"))
            .to_vec(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
