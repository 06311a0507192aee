//! `naive`: every primary ray against every triangle — the paper's Algorithm 2 and the oracle
//! that every other method is tested against.

use std::sync::Arc;
use std::time::Instant;

use super::{trace_rows, Counters, Method, RenderOptions, Rendered, Renderer};
use crate::camera::Camera;
use crate::intersect::{Hit, PreparedRay};
use crate::mesh::Mesh;

pub struct Naive {
    mesh: Arc<Mesh>,
}

impl Naive {
    pub fn new(mesh: Arc<Mesh>) -> Naive {
        Naive { mesh }
    }

    fn pixel<const STATS: bool>(&self, camera: &Camera, u: u32, v: u32, c: &mut Counters) -> Hit {
        let ray = PreparedRay::new(&camera.ray(u, v));
        let mut hit = Hit::NONE;
        for i in 0..self.mesh.num_triangles() {
            let [p0, p1, p2] = self.mesh.corners(i);
            if let Some(t) = ray.intersect(p0, p1, p2) {
                hit.update(t, i as u32);
            }
        }
        if STATS {
            c.rays += 1;
            c.ray_triangle_tests += self.mesh.num_triangles() as u64;
        }
        hit
    }
}

impl Renderer for Naive {
    fn method(&self) -> Method {
        Method::Naive
    }

    fn render(&self, camera: &Camera, opts: &RenderOptions) -> Rendered {
        let start = Instant::now();
        let (image, counters) = if opts.stats {
            trace_rows(camera, opts, |u, v, c| self.pixel::<true>(camera, u, v, c))
        } else {
            trace_rows(camera, opts, |u, v, c| self.pixel::<false>(camera, u, v, c))
        };
        let mut stats = counters.into_stats(&image);
        stats.trace_s = start.elapsed().as_secs_f64();
        Rendered { image, stats }
    }
}
