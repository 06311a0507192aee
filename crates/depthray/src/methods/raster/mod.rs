//! `raster`: an exact, hole-free rasterizer for primary visibility — the correct z-buffer that
//! the paper's `zbuffer-naive` baseline is not.
//!
//! Pipeline, per view (times in [`crate::Stats`]: `prepare_s` for 1–3, `trace_s` for 4–5):
//!
//! 1. [`vertex`]: every vertex is moved to camera space (f64), projected, and snapped to a
//!    fixed-point screen frame ([`frame`]) with [`frame::Frame::sub_bits`] sub-pixel bits (16
//!    for images up to 8192 px a side, fewer above, so that coordinates stay below 2^30 and
//!    every edge function fits in an `i64`).
//! 2. [`clip`]: a triangle with a vertex behind the near plane (perspective: z = `z_near`, a
//!    millionth of the scene's depth; orthographic: z = 0, since rays start on the image plane
//!    and need t > 0) or outside the guard band (2^(30 - sub_bits) px from the image centre) is
//!    clipped in camera space (Sutherland–Hodgman) and fan-triangulated.
//! 3. [`setup`]: triangle chunks in parallel. The box pass ([`boxes`]) computes the centre
//!    boxes of 16 triangles at a time as lane arrays and drops those whose bounding box holds
//!    no pixel centre (most of them on dense meshes); for a block with survivors, one 16-lane
//!    kernel finds every triangle's orientation and the covered centres of the small ones
//!    (box of at most 4 centres in one tile), which become 16-byte fragments at once. In views
//!    with many triangles per pixel centre ([`setup::GATHER_TRIANGLES_PER_PIXEL`]), where most
//!    blocks keep one or two, the survivors of successive blocks are gathered into full
//!    blocks first, so the kernel runs once per 16 survivors. A larger
//!    triangle gets its oriented fixed-point corners and a depth plane ([`triangle`]) and is
//!    copied into the bins ([`bin`]) of the [`vocab::TILE`]-pixel square tiles it overlaps.
//!    For views with at least as many pixel centres as triangles, in scenes made for several
//!    views ([`CLUSTER_MIN_VIEWS`]), the mesh is set up in [`cluster`] order, and a block (a
//!    cluster) facing away from the camera is binned to its tiles as a reference instead
//!    ([`defer`]): judged from its box in world space before any of its corners is read
//!    ([`cull`]), or else after the box pass.
//! 4. [`tile`]: tiles in parallel (rayon). Coverage at pixel centres `(u + 0.5, v + 0.5)` —
//!    the point `Camera::ray(u, v)` passes through — by integer edge functions (Pineda 1988)
//!    with the top-left fill rule (Direct3D 10 / OpenGL), so a centre on an edge shared by two
//!    triangles is covered exactly once; 8 centres of a row at a time, two rows at a time in
//!    `i32` for triangles of at most 32 px. Visibility by a perspective-correct depth: `-1/z`
//!    (perspective) or `z` (orthographic), affine in screen space, interpolated in f64;
//!    nearest wins, ties to the lower triangle index. The tile's z-buffer (12 KiB) stays in
//!    L1 and is resolved at once, so no full-screen z-buffer is written or read. Then the
//!    tile's deferred clusters: those hidden behind what is drawn are skipped, the others set
//!    up and drawn in the tile (occlusion culling, exact: see [`cluster`]).
//! 5. [`resolve`]: the depth written for a pixel is the shared ray–triangle test
//!    ([`crate::intersect::PreparedRay::intersect`]) of the winning triangle with the pixel's
//!    ray, so wherever `raster` and `naive` see the same triangle the depth is identical bit for
//!    bit (depth tolerance 0). Where the 2D and 3D tests disagree on the winner's coverage (a
//!    centre within ~1e-5 px of its edge) the interpolated depth is written instead. Every
//!    pixel of the image is written by its tile (misses as `inf` and -1), in parallel.
//!
//! Several views at once ([`crate::methods::Renderer::render_many`]): views of one size with
//! at least [`render::SHARED_PASS_TRIANGLES_PER_PIXEL`] triangles per pixel centre render in
//! passes of up to [`vertex::VIEWS`]: step 1 for all of them in one read of the positions,
//! interleaved per vertex ([`vertex::transform_views`]); step 3 takes each chunk of triangles
//! once, a box test with the views as lanes ([`boxes::view_masks`]) drops every block that a
//! view's box pass would drop whole, before its corners are gathered, and each view sets up
//! the blocks it keeps; steps 4–5 per view. The same operations on the same values: the
//! images are those of one view at a time, bit for bit. Below that density most blocks hold a
//! centre in every view and the pass costs more than it shares, so views render one by one.
//!
//! Why the ray test rather than interpolated depth: it makes every pixel where the two methods
//! agree on the triangle an exact match, so the agreement tests can demand equality and every
//! remaining difference is a coverage tie that can be explained one by one. It costs one ray
//! test per covered pixel, not per fragment.
//!
//! Modules, bottom up (each imports only those before it; `tests/module_layers.rs` checks
//! that there is no circle): [`vocab`] holds what the passes exchange (tile and cluster
//! sizes, [`vocab::Setup`], [`vocab::Fragment`], [`vocab::ClusterRef`]); [`frame`], [`clip`],
//! [`vertex`] and [`triangle`] the geometry of one view; [`tile`] the inner loop; [`boxes`],
//! [`cluster`], [`cull`], [`defer`] and [`bin`] the parts of the setup pass, which [`setup`]
//! drives; [`resolve`] the final ray test; [`render`] the renderer.
//!
//! Speed. Every change keeps the output bit for bit (`tests/raster_reference.rs` pins hashes
//! of the images). The hot loops are written so that LLVM vectorises them, and checked in the
//! assembly: lane arrays with masks in locals rather than per-triangle branches, selects
//! rather than branches on a triangle's orientation, `i32` rather than `i64` where the bounds
//! allow (64-bit lane products are emulated without AVX-512 DQ), vertex positions and depth
//! keys in separate arrays (the box pass reads positions only), and small and large survivors
//! in separate loops. With clusters, a large render's time splits about evenly between the
//! setup pass, the tile pass and the resolve; what remains in the setup pass is the box pass's
//! gathers and the depth plane's two divisions (changing those changes the keys' bits, so the
//! reference hashes). Measured times, and against `bvh`, are in BENCHMARKS.md
//! (`examples/raster_stats.rs` times one view, `examples/job_time.rs` a whole job).
//!
//! Back-face culling is not allowed (the methods are double-sided); culling clusters that face
//! away *where they are hidden* is ([`cluster`]). Dead ends are noted beside the code they
//! concern; two that concern the whole: a tile-coherent order of the mesh's own triangles
//! (without clusters) gained too little for a copy of the mesh, and the z-buffer's ids as
//! positions in cluster order (so that the resolve reads the winners' corners in order) cost
//! more in the z-test's tie check than the resolve gained.
//!
//! Exactness ([`crate::methods::Exactness::Coverage`]): not bit-identical to `naive` at exact
//! ties — a pixel centre within the f32 rounding of the watertight 3D test (~1e-5 px) of an
//! edge or vertex, where the fixed-point 2D test and the 3D test may pick different triangles,
//! or two surfaces at the same depth within f32 precision (`test_util::coverage_tally` is the
//! rule the tests apply). Where f32 runs out, coverage is decided on the same f32 positions
//! projected in f64, so `raster` can differ from `naive` beyond those ties
//! (`tests/hard_geometry.rs`, `extreme_coordinates`): where the watertight test's products
//! underflow or overflow f32 (a sphere of radius 1e-30 or 1e18) or the geometry is below
//! f32's spacing at its coordinates (radius 1e-6 at x = 1e3, radius 1 at 1e7), `naive` sees
//! nothing or noise and `raster` sees the surface (through the interpolated depth); and at
//! large coordinates the tie width is f32's spacing there (8 epsilons of the largest
//! coordinate, in pixels at the surface: `test_util::f32_tie_px`), ~1e-3 px for a unit sphere
//! at 1e4.

// Layered bottom-up; each module imports only those above it in this list
// (`tests/module_layers.rs` checks that the imports form no circle).
pub mod bin;
pub mod boxes;
pub mod clip;
pub mod cluster;
pub mod cull;
pub mod defer;
pub mod frame;
pub mod render;
pub mod resolve;
pub mod setup;
pub mod tile;
pub mod triangle;
pub mod vertex;
pub mod vocab;

pub use render::{coverage_counts, Raster, CLUSTER_MIN_VIEWS};
