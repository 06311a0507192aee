//! `auto`: picks the fastest exact method for the job — `bvh` or `raster` — from the mesh size,
//! the image size and the number of views, with a cost model measured on this project's
//! benchmark machine (2-core AMD EPYC, both threads; `depthray bench`).
//!
//! Model (seconds): `bvh` = build + views × per-view trace, `raster` = views × per-view raster;
//!
//! - build ≈ [`BVH_BUILD_PER_TRIANGLE`] × T;
//! - trace ≈ P × ([`BVH_PER_RAY`] + [`BVH_PER_RAY_LEVEL`] × log2 T);
//! - raster ≈ [`RASTER_PER_TRIANGLE`] × T + [`RASTER_PER_PIXEL`] × P.
//!
//! The choice depends only on (T, P, views), never on timings taken at run time, so it is
//! deterministic: the same job always renders with the same method. Both methods agree with
//! `naive` (`bvh` bit for bit; `raster` except exact ties on an edge, see
//! [`super::Exactness::Coverage`]), so the choice never changes the image beyond the documented
//! tie rule. When the two estimates are within [`PREFER_BVH_WITHIN`] of each other, the bitwise
//! exact `bvh` is preferred.

use super::Method;

/// Seconds per triangle of a BVH build (Dragon: 0.24 s / 871k).
pub const BVH_BUILD_PER_TRIANGLE: f64 = 0.28e-6;
/// Seconds per ray of BVH tracing, constant part.
pub const BVH_PER_RAY: f64 = 10e-9;
/// Seconds per ray per tree level (log2 T) of BVH tracing.
pub const BVH_PER_RAY_LEVEL: f64 = 3.5e-9;
/// Seconds per triangle of rasterising one view (transform, setup, binning).
pub const RASTER_PER_TRIANGLE: f64 = 35e-9;
/// Seconds per pixel of rasterising one view (coverage, depth test, final ray test).
pub const RASTER_PER_PIXEL: f64 = 27e-9;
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
    let bvh =
        BVH_BUILD_PER_TRIANGLE * t + v * p * (BVH_PER_RAY + BVH_PER_RAY_LEVEL * t.log2().max(1.0));
    let raster = v * (RASTER_PER_TRIANGLE * t + RASTER_PER_PIXEL * p);
    (bvh, raster)
}

/// The method `auto` stands for, for this mesh size and plan.
pub fn choose(triangles: usize, plan: &Plan) -> Method {
    let (bvh, raster) = estimates(triangles, plan);
    if bvh <= raster * (1.0 + PREFER_BVH_WITHIN) {
        Method::Bvh
    } else {
        Method::Raster
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn many_views_amortise_the_build_one_view_of_a_big_mesh_rasterises() {
        let dragon = 871_414;
        assert_eq!(
            choose(
                dragon,
                &Plan {
                    views: 20,
                    width: 256,
                    height: 256
                }
            ),
            Method::Bvh
        );
        assert_eq!(
            choose(
                dragon,
                &Plan {
                    views: 1,
                    width: 256,
                    height: 256
                }
            ),
            Method::Raster
        );
        let (b, r) = estimates(
            dragon,
            &Plan {
                views: 20,
                width: 256,
                height: 256,
            },
        );
        assert!(b > 0.0 && r > 0.0 && b.is_finite() && r.is_finite());
    }
}
