//! The result of a render: a depth image with its triangle ids.

use rayon::prelude::*;

use crate::error::{Error, Result};

/// What a depth value measures. Both are in world units.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum DepthKind {
    /// Distance along the camera's optical axis (camera-frame z). The default.
    #[default]
    Z,
    /// Euclidean distance from the ray's origin to the hit (for orthographic cameras the origin
    /// lies on the image plane, so this equals `Z`).
    Distance,
}

impl DepthKind {
    pub fn name(self) -> &'static str {
        match self {
            DepthKind::Z => "z",
            DepthKind::Distance => "distance",
        }
    }
    pub fn parse(s: &str) -> Result<DepthKind> {
        match s {
            "z" => Ok(DepthKind::Z),
            "distance" => Ok(DepthKind::Distance),
            _ => Err(Error::arg(format!(
                "unknown depth kind {s:?} (expected z or distance)"
            ))),
        }
    }
}

/// A `height x width` depth image, row 0 at the top, row-major.
///
/// `depth[i]` is `f32::INFINITY` where the pixel's ray misses; `triangle_id[i]` is the index of
/// the triangle seen at the pixel, `-1` for a miss.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub kind: DepthKind,
    pub depth: Vec<f32>,
    pub triangle_id: Vec<i32>,
}

/// Pixels from which a pass over an image runs in parallel, and the fewest per task: the
/// fill of [`filled`], [`DepthImage::hit_count`], and `crate::instances::InstanceMap::split`.
pub(crate) const PARALLEL_PIXELS: usize = 1 << 16;

/// `vec![v; n]`, filled in parallel when `n` is large: a fresh buffer's pages are first
/// touched where it is filled, which for a 1024² image costs as much as the fill itself, and
/// one thread doing both leaves the others waiting.
fn filled<T: Copy + Send + Sync>(v: T, n: usize) -> Vec<T> {
    if n < PARALLEL_PIXELS {
        return vec![v; n];
    }
    let mut out = Vec::with_capacity(n);
    out.par_extend(rayon::iter::repeat_n(v, n).with_min_len(PARALLEL_PIXELS));
    out
}

impl DepthImage {
    /// An image where every pixel misses, a large one filled in parallel ([`filled`]).
    pub fn empty(width: u32, height: u32, kind: DepthKind) -> DepthImage {
        let n = width as usize * height as usize;
        DepthImage {
            width,
            height,
            kind,
            depth: filled(f32::INFINITY, n),
            triangle_id: filled(-1, n),
        }
    }

    /// The depths of `images`, all of one size, one after the other: a `(V, H, W)` stack,
    /// copied in parallel (the stack's pages are first touched by the threads that fill
    /// them, not by one thread while the others wait).
    pub fn depth_stack(images: &[&DepthImage]) -> Vec<f32> {
        let n = images.first().map_or(0, |i| i.depth.len());
        debug_assert!(images.iter().all(|i| i.depth.len() == n));
        let mut stack = vec![0f32; images.len() * n];
        if n != 0 {
            stack
                .par_chunks_mut(n)
                .zip(images)
                .for_each(|(out, img)| out.copy_from_slice(&img.depth));
        }
        stack
    }

    /// Number of pixels whose ray hits the mesh.
    pub fn hit_count(&self) -> usize {
        let hit = |&&id: &&i32| id >= 0;
        if self.triangle_id.len() < PARALLEL_PIXELS {
            return self.triangle_id.iter().filter(hit).count();
        }
        self.triangle_id
            .par_iter()
            .with_min_len(PARALLEL_PIXELS)
            .filter(hit)
            .count()
    }

    /// Smallest and largest finite depth, `None` when nothing was hit.
    pub fn depth_range(&self) -> Option<(f32, f32)> {
        let mut r: Option<(f32, f32)> = None;
        for &d in self.depth.iter().filter(|d| d.is_finite()) {
            r = Some(match r {
                None => (d, d),
                Some((lo, hi)) => (lo.min(d), hi.max(d)),
            });
        }
        r
    }
}
