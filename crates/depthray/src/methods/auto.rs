//! `auto`: picks the fastest exact method for the job — `bvh` or `raster` — from the mesh size,
//! the image size and the number of views, with a cost model measured on this project's
//! benchmark machine (`depthray bench`).
//!
//! Model (seconds, all threads), fitted by `benches/fit_auto.py` (least squares on relative
//! error) to runs of `depthray bench` on the Bunny and the Dragon at 256² and 1024², both
//! projections, with `M = min(T, P)` (T triangles, P pixels):
//!
//! - `bvh` = [`BVH_BUILD_PER_TRIANGLE`] × T + views × ([`BVH_PER_TRIANGLE_VIEW`] × T +
//!   [`BVH_PER_RAY`] × P + [`BVH_PER_MIN`] × M);
//! - `raster` = views × ([`RASTER_PER_TRIANGLE`] × T + [`RASTER_PER_PIXEL`] × P +
//!   [`RASTER_PER_MIN`] × M).
//!
//! `M` stands for the triangles big enough to reach pixel centres: when pixels are larger than
//! triangles most triangles cover no centre (`raster` drops them after a box test; the BVH's
//! leaves hold several per ray), when they are smaller each triangle costs a full setup and
//! its own leaf visits. Without it the fit is far off for `raster` on dense meshes at large
//! images. The fit is within about the spread between two benchmark runs themselves.
//!
//! With these, where `bvh` traces packets a view of it costs about as much as one of `raster`
//! on these meshes, so its build does not pay off: `raster` takes those jobs.
//!
//! `Scene::render_many` renders with the same choice: `raster`'s passes of several views
//! (dense meshes at low resolution, see [`super::raster`]) make such jobs cheaper per view.
//!
//! Images with fewer pixels than the mesh's triangles over
//! [`TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS`] are traced by `bvh` ray by ray (see
//! [`super::bvh`]), at a cost per ray that the terms above do not describe: there a view of
//! `bvh` is [`BVH_PER_SINGLE_RAY`] × P (about the same per ray on the Bunny at 64² and the
//! Dragon from 64² to 256², at every core), so `auto` takes `bvh` for enough views of a dense
//! mesh at a small size.
//!
//! The choice depends only on (T, P, views), never on timings taken at run time, so it is
//! deterministic: the same job always renders with the same method. Both methods agree with
//! `naive` (`bvh` bit for bit; `raster` except exact ties on an edge, see
//! [`super::Exactness::Coverage`]), so the choice never changes the image beyond the documented
//! tie rule. When the two estimates are within [`PREFER_BVH_WITHIN`] of each other, the bitwise
//! exact `bvh` is preferred. A new method takes no part in `auto` unless it is added here.

use super::bvh::TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS;

/// Seconds per triangle of a BVH build.
pub const BVH_BUILD_PER_TRIANGLE: f64 = 0.207e-6;
/// Seconds per triangle per view of BVH tracing.
pub const BVH_PER_TRIANGLE_VIEW: f64 = 5.47e-9;
/// Seconds per ray of BVH tracing.
pub const BVH_PER_RAY: f64 = 10.76e-9;
/// Seconds per `min(triangles, pixels)` of BVH tracing.
pub const BVH_PER_MIN: f64 = 6.44e-9;
/// Seconds per triangle of rasterising one view (transform, box test).
pub const RASTER_PER_TRIANGLE: f64 = 5.88e-9;
/// Seconds per pixel of rasterising one view (coverage, depth test, final ray test).
pub const RASTER_PER_PIXEL: f64 = 6.83e-9;
/// Seconds per `min(triangles, pixels)` of rasterising one view (setup, binning, fragments).
pub const RASTER_PER_MIN: f64 = 5.67e-9;
/// `bvh`'s time per ray where it traces ray by ray, all threads (see the module docs).
pub const BVH_PER_SINGLE_RAY: f64 = 82e-9;
/// Relative margin within which `bvh` is preferred over `raster`.
pub const PREFER_BVH_WITHIN: f64 = 0.1;

/// What a scene will be used for: how many views of which size. Lets `auto` choose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Plan {
    pub views: usize,
    pub width: u32,
    pub height: u32,
}

impl Default for Plan {
    fn default() -> Self {
        Plan {
            views: 1,
            width: 256,
            height: 256,
        }
    }
}

/// Estimated seconds of `bvh` and of `raster` for `triangles` and `plan`.
pub fn estimates(triangles: usize, plan: &Plan) -> (f64, f64) {
    let t = triangles.max(1) as f64;
    let p = plan.width as f64 * plan.height as f64;
    let v = plan.views.max(1) as f64;
    let m = t.min(p);
    let per_view = if p * (TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS as f64) < t {
        BVH_PER_SINGLE_RAY * p
    } else {
        BVH_PER_TRIANGLE_VIEW * t + BVH_PER_RAY * p + BVH_PER_MIN * m
    };
    let bvh = BVH_BUILD_PER_TRIANGLE * t + v * per_view;
    let raster = v * (RASTER_PER_TRIANGLE * t + RASTER_PER_PIXEL * p + RASTER_PER_MIN * m);
    (bvh, raster)
}

/// Whether `auto` stands for `bvh` (else `raster`) for this mesh size and plan (see
/// [`crate::Method::resolve`]).
pub fn prefers_bvh(triangles: usize, plan: &Plan) -> bool {
    let (bvh, raster) = estimates(triangles, plan);
    bvh <= raster * (1.0 + PREFER_BVH_WITHIN)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(views: usize, side: u32) -> Plan {
        Plan {
            views,
            width: side,
            height: side,
        }
    }

    #[test]
    fn the_benchmark_rasterises_and_only_many_views_of_a_very_dense_mesh_amortise_the_bvh() {
        let dragon = 871_414;
        for views in [1, 20] {
            assert!(!prefers_bvh(dragon, &plan(views, 256)));
        }
        for views in [1, 20, 200] {
            assert!(!prefers_bvh(dragon, &plan(views, 1024)));
        }
        // 64² and 128² are traced ray by ray: a hundred views amortise the build, one does not.
        for side in [64, 128] {
            assert!(prefers_bvh(dragon, &plan(100, side)));
            assert!(!prefers_bvh(dragon, &plan(1, side)));
        }
        let dense = 10_000_000;
        assert!(!prefers_bvh(dense, &plan(20, 256)));
        assert!(prefers_bvh(dense, &plan(1000, 256)));
        let (b, r) = estimates(dragon, &plan(20, 256));
        // Within a factor two of what `depthray bench` measures for this job.
        assert!(
            (0.18..0.74).contains(&b) && (0.075..0.3).contains(&r),
            "{b} {r}"
        );
    }
}
