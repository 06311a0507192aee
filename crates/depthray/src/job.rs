//! One mesh, every view of a preset, written to a directory: the unit of work of the command
//! line's `render` and of batch jobs.
//!
//! Layout of the output directory: `STEM.npy` / `STEM.png` / `STEM.exr` / `STEM_preview.png`
//! (and `STEM_ids.npy`) per view, named by the view (`front`, `view_000`, ...); optionally
//! `depth.npy`, all views stacked `(V, H, W)`; and `cameras.json` last, so that its presence
//! means the directory is complete. Every file is written atomically.
//!
//! A job first checks its arguments and that the memory of its largest buffers can be had
//! ([`crate::memory`]), before it writes anything. It then removes a `cameras.json` already in
//! the directory (from an earlier render, whose views this one overwrites), so that the file's
//! presence always means one finished render. A job that fails part-way removes every file it
//! wrote, and the directory too when it made it: nothing of an unfinished render is left. The
//! same holds for a cancelled job ([`render_mesh_to_dir_until`]), which checks its token
//! between views and hands it to the methods for the checks inside a view.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::camera::{Camera, Projection};
use crate::cancel::{with_token, Cancel};
use crate::error::{Error, Result};
use crate::image::{DepthImage, DepthKind};
use crate::instanced::{InstancedScene, SceneRender};
use crate::instances::Instances;
use crate::mesh::BoundingSphere;
use crate::mesh::Mesh;
use crate::methods::auto::Plan;
use crate::methods::{Method, RenderOptions, Rendered};
use crate::output::{
    write_cameras_json, write_depth_stack_npy, write_view_with, OutputFormat, ViewExtras,
    ViewRecord,
};
use crate::scene::Scene;
use crate::stats::Stats;
use crate::surface::SurfaceRequest;
use crate::views::{UpAxis, View, ViewPreset};

/// File name of the stacked `(V, H, W)` depth array.
pub const STACK_FILE: &str = "depth.npy";
/// File name of the per-directory camera records.
pub const CAMERAS_FILE: &str = "cameras.json";

/// Bytes of views a job renders in one [`InstancedScene::render_many`] call.
const MANY_VIEWS_BYTES: usize = 16 << 20;

/// How many of `views` views of `width` x `height` one [`InstancedScene::render_many`] call
/// renders: as many as fit [`MANY_VIEWS_BYTES`] of depth, triangle and instance ids (12 bytes
/// a pixel), at least one. Every front end that renders views in groups (jobs, Python's
/// `render_views`) groups them so, which keeps the images in flight to about the size of
/// the stack of finished ones.
pub fn views_per_call(width: u32, height: u32, views: usize) -> usize {
    let per_view = 12 * width as usize * height as usize;
    (MANY_VIEWS_BYTES / per_view.max(1)).clamp(1, views.max(1))
}

/// The vertical field of view of fitted perspective views, in degrees, unless a job says
/// otherwise: the one default every front end (CLI, Python API, batch) takes from here.
pub const DEFAULT_FOV_Y_DEGREES: f64 = 40.0;

/// What to render and write for one mesh: the one bundle of view and render parameters.
/// [`RenderJob::default`] holds the defaults and [`RenderJob::validate`] the checks that do not
/// depend on the mesh, so that a valid job can only fail on its mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderJob {
    pub views: ViewPreset,
    pub width: u32,
    pub height: u32,
    pub projection: Projection,
    pub fov_y_degrees: f64,
    pub up: UpAxis,
    pub method: Method,
    pub depth: DepthKind,
    pub formats: Vec<OutputFormat>,
    /// Fixed png16 scale; `None` fits each view's depth range.
    pub png_scale: Option<f64>,
    pub triangle_ids: bool,
    /// Also write all views stacked into [`STACK_FILE`].
    pub stack: bool,
    pub stats: bool,
    /// Views given explicitly (those of a `cameras.json`) instead of [`RenderJob::views`]'s
    /// fitted ones: rendered at `width` x `height`, each camera [`Camera::resized`] to it, so
    /// `projection`, `fov_y_degrees` and `up` do not apply.
    pub cameras: Option<Arc<ExplicitViews>>,
}

/// The views of a `cameras.json` written by depthray, in file order, every camera bit for bit
/// as written: a render through them at their size repeats the one that wrote the file.
#[derive(Clone, Debug, PartialEq)]
pub struct ExplicitViews {
    pub path: PathBuf,
    pub views: Vec<View>,
    /// The depth kind the views were rendered with.
    pub depth: DepthKind,
    /// The views' image size (every view of a file has the same).
    pub width: u32,
    pub height: u32,
}

impl ExplicitViews {
    /// Reads `path`; a file without views, or whose views differ in size or depth kind, is an
    /// error naming it.
    pub fn read(path: &Path) -> Result<ExplicitViews> {
        let records = crate::output::read_cameras_json(path)?;
        let Some(first) = records.first() else {
            return Err(Error::parse(path, None, "the file lists no views"));
        };
        let (width, height, depth) = (first.camera.width, first.camera.height, first.depth_kind);
        if let Some(r) = records
            .iter()
            .find(|r| (r.camera.width, r.camera.height, r.depth_kind) != (width, height, depth))
        {
            return Err(Error::parse(
                path,
                None,
                format!(
                    "view {:?} is {}x{} {} but view {:?} is {width}x{height} {}: the views of \
                     one render share a size and a depth kind",
                    r.name,
                    r.camera.width,
                    r.camera.height,
                    r.depth_kind.name(),
                    first.name,
                    depth.name()
                ),
            ));
        }
        let views = records
            .into_iter()
            .map(|r| View {
                name: r.name,
                camera: r.camera,
            })
            .collect();
        Ok(ExplicitViews {
            path: path.to_path_buf(),
            views,
            depth,
            width,
            height,
        })
    }
}

impl Default for RenderJob {
    fn default() -> Self {
        RenderJob {
            views: ViewPreset::Front,
            width: 256,
            height: 256,
            projection: Projection::Perspective,
            fov_y_degrees: DEFAULT_FOV_Y_DEGREES,
            up: UpAxis::Y,
            method: Method::Auto,
            depth: DepthKind::Z,
            formats: vec![OutputFormat::Npy],
            png_scale: None,
            triangle_ids: false,
            stack: false,
            stats: false,
            cameras: None,
        }
    }
}

impl RenderJob {
    /// Checks every parameter that does not depend on the mesh: a positive image size, a field
    /// of view in (0, 180) degrees for perspective views, at least one output format, and a
    /// finite positive fixed png16 scale.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(Error::arg(format!(
                "image size must be positive, got {}x{}",
                self.width, self.height
            )));
        }
        let fov = self.fov_y_degrees;
        if self.projection == Projection::Perspective && !(fov > 0.0 && fov < 180.0) {
            return Err(Error::arg(format!(
                "vertical field of view must be in (0, 180) degrees, got {fov}"
            )));
        }
        if self.formats.is_empty() {
            return Err(Error::arg("at least one output format is needed"));
        }
        if let Some(s) = self.png_scale {
            crate::output::png16::check_fixed_scale(s)?;
        }
        Ok(())
    }

    /// The job's views of `mesh`: the explicit ones at the job's size, or the preset's fitted
    /// to the mesh's bounding sphere.
    pub fn views_of(&self, mesh: &Mesh) -> Result<Vec<View>> {
        if self.cameras.is_some() {
            return self.views_for(None);
        }
        self.views.cameras_up(
            mesh,
            self.width,
            self.height,
            self.projection,
            self.fov_y_degrees,
            self.up,
        )
    }

    /// How many views the job renders.
    pub fn view_count(&self) -> usize {
        match &self.cameras {
            Some(explicit) => explicit.views.len(),
            None => self.views.directions(self.up).len(),
        }
    }

    /// The job's views: the explicit ones at the job's size, or the preset's fitted to
    /// `sphere` (`None`: a scene without triangles, an error for a preset).
    pub fn views_for(&self, sphere: Option<BoundingSphere>) -> Result<Vec<View>> {
        match &self.cameras {
            Some(explicit) => explicit
                .views
                .iter()
                .map(|v| {
                    Ok(View {
                        name: v.name.clone(),
                        camera: v.camera.resized(self.width, self.height)?,
                    })
                })
                .collect(),
            None => self.views.cameras_for_sphere(
                sphere
                    .ok_or_else(|| Error::arg("cannot fit a camera to a mesh with no triangles"))?,
                self.width,
                self.height,
                self.projection,
                self.fov_y_degrees,
                self.up,
            ),
        }
    }
}

/// What a job did.
#[derive(Clone, Debug)]
pub struct JobSummary {
    pub records: Vec<ViewRecord>,
    /// The concrete method used (`auto` resolved).
    pub method: Method,
    /// Sum over the views.
    pub stats: Stats,
    /// Seconds to prepare the method for the mesh (once).
    pub build_s: f64,
    /// Seconds to render every view (without writing).
    pub render_s: f64,
    /// Seconds to write every file.
    pub write_s: f64,
}

/// Renders every view of `job` for `mesh` and writes the files into `out_dir` (created if
/// needed). The method is prepared once for all views.
pub fn render_mesh_to_dir(mesh: Arc<Mesh>, out_dir: &Path, job: &RenderJob) -> Result<JobSummary> {
    render_mesh_to_dir_until(mesh, out_dir, job, &Cancel::new())
}

/// [`render_mesh_to_dir`] for a scene of instances: the views are fitted to the merged scene,
/// and the `instance` format tells the instances apart.
pub fn render_instances_to_dir(
    instances: Instances,
    out_dir: &Path,
    job: &RenderJob,
) -> Result<JobSummary> {
    render_instances_to_dir_until(instances, out_dir, job, &Cancel::new())
}

/// Renders one view of `scene`, or [`Error::Cancelled`] when `cancel` was set before or during
/// the render (the methods check it inside the view, see [`crate::cancel`]).
pub fn render_until(
    scene: &Scene,
    camera: &Camera,
    opts: &RenderOptions,
    cancel: &Cancel,
) -> Result<Rendered> {
    cancel.check()?;
    let out = with_token(cancel, || scene.render(camera, opts))?;
    cancel.check()?;
    Ok(out)
}

/// [`render_until`] of an [`InstancedScene`], with the surface outputs of `want`.
pub fn render_full_until(
    scene: &InstancedScene,
    camera: &Camera,
    opts: &RenderOptions,
    want: &SurfaceRequest,
    cancel: &Cancel,
) -> Result<SceneRender> {
    cancel.check()?;
    let out = with_token(cancel, || scene.render_full(camera, opts, want))?;
    cancel.check()?;
    Ok(out)
}

/// [`render_mesh_to_dir`] that stops with [`Error::Cancelled`] soon after `cancel` is set,
/// leaving nothing of the unfinished render (see the module docs).
pub fn render_mesh_to_dir_until(
    mesh: Arc<Mesh>,
    out_dir: &Path,
    job: &RenderJob,
    cancel: &Cancel,
) -> Result<JobSummary> {
    render_instances_to_dir_until(Instances::single(mesh), out_dir, job, cancel)
}

/// [`render_instances_to_dir`] that stops with [`Error::Cancelled`] soon after `cancel` is set.
pub fn render_instances_to_dir_until(
    instances: Instances,
    out_dir: &Path,
    job: &RenderJob,
    cancel: &Cancel,
) -> Result<JobSummary> {
    // Every argument is checked before anything is written.
    job.validate()?;
    let (w, h) = (job.width, job.height);
    let plan = Plan {
        views: job.view_count(),
        width: w,
        height: h,
    };
    // The scene first: a scene whose instances share geometry is never merged (its views are
    // fitted to the instances' bounding sphere).
    let scene = InstancedScene::new(instances, job.method, plan)?;
    let cameras = job.views_for(scene.world_bounding_sphere())?;
    crate::memory::reserve(
        &format!("a {w}x{h} view"),
        crate::memory::render_bytes(w, h),
    )?;
    if job.stack {
        // The views' images kept for the stack, and the stack written from them.
        let bytes = cameras.len() as u64 * w as u64 * h as u64 * 12;
        crate::memory::reserve(&format!("{} stacked {w}x{h} views", cameras.len()), bytes)?;
    }
    let mut written = Written {
        dir: out_dir,
        made_dir: !out_dir.exists(),
        files: Vec::new(),
    };
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let result = render_views(&scene, out_dir, job, &cameras, cancel, &mut written);
    if result.is_err() {
        written.remove();
    }
    result
}

/// The files a job writes (or may have begun to), so that a failed job can take them back.
struct Written<'a> {
    dir: &'a Path,
    /// The directory did not exist before the job.
    made_dir: bool,
    files: Vec<PathBuf>,
}

impl Written<'_> {
    /// Removes the files (those that exist) and the directory when the job made it and it is
    /// now empty. Best effort: the job's own error is what the caller hears about.
    fn remove(&self) {
        for f in &self.files {
            let _ = std::fs::remove_file(f);
        }
        if self.made_dir {
            let _ = std::fs::remove_dir(self.dir);
        }
    }
}

fn render_views(
    scene: &InstancedScene,
    out_dir: &Path,
    job: &RenderJob,
    cameras: &[crate::views::View],
    cancel: &Cancel,
    written: &mut Written,
) -> Result<JobSummary> {
    let cameras_path = out_dir.join(CAMERAS_FILE);
    match std::fs::remove_file(&cameras_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(Error::io(&cameras_path, e))
        }
        _ => {}
    }
    let want = OutputFormat::needs_all(&job.formats);
    cancel.check()?;
    let opts = RenderOptions {
        depth: job.depth,
        stats: job.stats,
        row_stride: 1,
    };
    let (mut stats, mut render_s, mut write_s) = (Stats::default(), 0.0, 0.0);
    let mut records = Vec::with_capacity(cameras.len());
    let mut images: Vec<DepthImage> = Vec::new();
    // Without surface outputs the views render in groups through `render_many` (methods that
    // share work between views do so).
    let plain = !(want.normal || want.points || want.uv);
    let group = if plain {
        views_per_call(job.width, job.height, cameras.len())
    } else {
        1
    };
    for chunk in cameras.chunks(group) {
        let t0 = Instant::now();
        let outs = if chunk.len() == 1 {
            vec![render_full_until(
                scene,
                &chunk[0].camera,
                &opts,
                &want,
                cancel,
            )?]
        } else {
            let cams: Vec<Camera> = chunk.iter().map(|v| v.camera).collect();
            scene.render_many_until(&cams, &opts, cancel)?
        };
        render_s += t0.elapsed().as_secs_f64();
        for (view, out) in chunk.iter().zip(outs) {
            cancel.check()?;
            stats += out.stats;
            let t1 = Instant::now();
            written.files.extend(
                job.formats
                    .iter()
                    .map(|f| out_dir.join(f.file_name(&view.name))),
            );
            if job.formats.contains(&OutputFormat::Normal) {
                written
                    .files
                    .push(out_dir.join(crate::output::view::normal_preview_file_name(&view.name)));
            }
            if job.triangle_ids {
                written
                    .files
                    .push(out_dir.join(crate::output::view::triangle_ids_file_name(&view.name)));
            }
            let extras = ViewExtras {
                surface: Some(&out.surface),
                instance_id: Some(&out.instance_id),
            };
            let rec = write_view_with(
                out_dir,
                &view.name,
                &out.image,
                &view.camera,
                &job.formats,
                job.png_scale,
                job.triangle_ids,
                &extras,
            )?;
            records.push(rec);
            write_s += t1.elapsed().as_secs_f64();
            if job.stack {
                images.push(out.image);
            }
        }
    }
    let t1 = Instant::now();
    if job.stack {
        let refs: Vec<&DepthImage> = images.iter().collect();
        written.files.push(out_dir.join(STACK_FILE));
        write_depth_stack_npy(&out_dir.join(STACK_FILE), &refs)?;
    }
    written.files.push(cameras_path.clone());
    write_cameras_json(&cameras_path, &records)?;
    write_s += t1.elapsed().as_secs_f64();
    Ok(JobSummary {
        records,
        method: scene.method(),
        stats,
        build_s: scene.build_s,
        render_s,
        write_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::icosphere;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("depthray-job-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_cancelled_job_leaves_nothing() {
        let out = temp_dir("cancel");
        let mesh = Arc::new(icosphere(3, 1.0));
        let job = RenderJob {
            views: ViewPreset::parse("fibonacci:1000").unwrap(),
            width: 24,
            height: 24,
            ..RenderJob::default()
        };
        for method in [Method::Raster, Method::Bvh, Method::Naive] {
            let cancel = Cancel::new();
            let job = RenderJob {
                method,
                ..job.clone()
            };
            // Cancel once the job has written some views.
            let r = std::thread::scope(|s| {
                s.spawn(|| {
                    while std::fs::read_dir(&out).map_or(0, |d| d.count()) < 3 {
                        std::thread::yield_now();
                    }
                    cancel.cancel();
                });
                render_mesh_to_dir_until(mesh.clone(), &out, &job, &cancel)
            });
            assert!(matches!(r, Err(Error::Cancelled)), "{method:?}: {r:?}");
            assert!(!out.exists(), "{method:?}: the directory is left");
        }
        // Cancelled inside a view: an error, not a part-drawn image.
        let scene = Scene::new(mesh, Method::Bvh).unwrap();
        let cam = &ViewPreset::Front
            .cameras(scene.mesh(), 64, 64, Projection::Perspective, 40.0)
            .unwrap()[0]
            .camera;
        let cancel = Cancel::new();
        let opts = RenderOptions::default();
        assert!(render_until(&scene, cam, &opts, &cancel).is_ok());
        cancel.cancel();
        assert!(matches!(
            render_until(&scene, cam, &opts, &cancel),
            Err(Error::Cancelled)
        ));
    }

    #[test]
    fn a_job_too_large_for_memory_writes_nothing() {
        let out = temp_dir("oom");
        // 12 TiB of stacked views: more than any machine's address space.
        let job = RenderJob {
            views: ViewPreset::parse("fibonacci:1000").unwrap(),
            width: 32768,
            height: 32768,
            stack: true,
            ..RenderJob::default()
        };
        let e = render_mesh_to_dir(Arc::new(icosphere(1, 1.0)), &out, &job).unwrap_err();
        assert!(matches!(e, Error::OutOfMemory { .. }), "{e:?}");
        assert!(
            e.to_string().contains("1000 stacked 32768x32768 views"),
            "{e}"
        );
        assert!(!out.exists());
    }

    #[test]
    fn a_failed_job_takes_back_its_files_and_a_stale_cameras_json() {
        let out = temp_dir("fail");
        let mesh = Arc::new(icosphere(1, 1.0));
        let job = RenderJob {
            views: ViewPreset::parse("cube").unwrap(),
            width: 16,
            height: 16,
            ..RenderJob::default()
        };
        render_mesh_to_dir(mesh.clone(), &out, &job).unwrap();
        assert!(out.join(CAMERAS_FILE).is_file());
        // The stack file's name taken by a directory: the job fails after writing every view.
        std::fs::create_dir(out.join(STACK_FILE)).unwrap();
        std::fs::write(out.join("keep.txt"), b"not the job's").unwrap();
        let stacked = RenderJob { stack: true, ..job };
        assert!(render_mesh_to_dir(mesh, &out, &stacked).is_err());
        let mut left: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["depth.npy", "keep.txt"]);
        std::fs::remove_dir_all(&out).unwrap();
    }
}
