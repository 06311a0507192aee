//! `raster`: an exact, hole-free rasterizer for primary visibility — the correct z-buffer that
//! the paper's `zbuffer-naive` baseline is not.
//!
//! Pipeline, per view (times in [`crate::Stats`]: `prepare_s` for 1–3, `trace_s` for 4–5):
//!
//! 1. [`frame`]: every vertex is moved to camera space (f64), projected, and snapped to a
//!    fixed-point screen frame with [`frame::Frame::sub_bits`] sub-pixel bits (16 for images
//!    up to 8192 px a side, fewer above, so that coordinates stay below 2^30 and every edge
//!    function fits in an `i64`).
//! 2. [`clip`]: a triangle with a vertex behind the near plane (perspective: z = `z_near`, a
//!    millionth of the scene's depth; orthographic: z = 0, since rays start on the image plane
//!    and need t > 0) or outside the guard band (2^(30 - sub_bits) px from the image centre) is
//!    clipped in camera space (Sutherland–Hodgman) and fan-triangulated.
//! 3. [`setup`]: triangles whose bounding box holds no pixel centre are dropped at once (most of
//!    them on dense meshes); the others get their oriented fixed-point corners and a depth plane,
//!    and are binned to [`setup::TILE`]-pixel square tiles.
//! 4. [`tile`]: tiles in parallel (rayon). Coverage at pixel centres `(u + 0.5, v + 0.5)` —
//!    the point `Camera::ray(u, v)` passes through — by integer edge functions (Pineda 1988)
//!    with the top-left fill rule (Direct3D 10 / OpenGL), so a centre on an edge shared by two
//!    triangles is covered exactly once. Visibility by a perspective-correct depth: `-1/z`
//!    (perspective) or `z` (orthographic), affine in screen space, interpolated in f64; nearest
//!    wins, ties to the lower triangle index.
//! 5. [`render`]: resolve. The depth written for a pixel is the shared ray–triangle test
//!    ([`crate::intersect::PreparedRay::intersect`]) of the winning triangle with the pixel's
//!    ray, so wherever `raster` and `naive` see the same triangle the depth is identical bit for
//!    bit (depth tolerance 0). Where the 2D and 3D tests disagree on the winner's coverage (a
//!    centre within ~1e-5 px of its edge) the interpolated depth is written instead.
//!
//! Why the ray test rather than interpolated depth: it makes every pixel where the two methods
//! agree on the triangle an exact match, so the agreement tests can demand equality and every
//! remaining difference is a coverage tie that can be explained one by one. It costs one ray
//! test per covered pixel (not per fragment): about a quarter of a Bunny render at 1024² in
//! `perf` (single thread), mostly the divisions of `Camera::ray` and `PreparedRay::new`.
//!
//! Open (measured on a shared 2-core machine under load 4–7, so timings are inflated and
//! noisy; see the `raster_stats` example): the per-triangle setup pass dominates on the Dragon
//! (871k triangles), then the per-vertex transform, then the resolve. Done: the transform in
//! lane arrays per SIMD level, with per-vertex pixel-centre cells; an early reject 16
//! triangles at a time on those cells when triangles outnumber pixels (Dragon 256²: ~15-25%
//! faster per view, 1 and 2 threads, same session); small triangles (<= 4 centres in one
//! tile) rasterized straight into 16-byte fragments in the setup pass, their depth plane
//! computed only when a centre is covered (Dragon 1024²: trace ~30% faster, setup slower,
//! total about even, within the noise of the shared machine). Open: the setup pass at
//! 1024² (three gathers per survivor: cell, xy, key — pack xy and key per vertex), and ray
//! directions per row in the resolve.
//!
//! Exactness ([`crate::methods::Exactness::Coverage`]): not bit-identical to `naive` at exact
//! ties — a pixel centre within the f32 rounding of the watertight 3D test (~1e-5 px) of an
//! edge or vertex, where the fixed-point 2D test and the 3D test may pick different triangles,
//! or two surfaces at the same depth within f32 precision.

pub mod clip;
pub mod frame;
pub mod render;
pub mod resolve;
pub mod setup;
pub mod tile;

pub use render::{coverage_counts, Raster};
