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
//! 3. [`setup`]: triangle chunks in parallel. The centre boxes of 16 triangles at a time
//!    (vectorised) drop those whose bounding box holds no pixel centre (most of them on dense
//!    meshes); for a block with survivors, one 16-lane kernel finds every triangle's
//!    orientation and the covered centres of the small ones (box of at most 4 centres in one
//!    tile), which become 16-byte fragments at once; a larger one gets its oriented
//!    fixed-point corners and a depth plane and is copied into the bins of the
//!    [`setup::TILE`]-pixel square tiles it overlaps. For views with at least as many pixel
//!    centres as triangles, in scenes made for several views ([`CLUSTER_MIN_VIEWS`]), the
//!    mesh is set up in [`cluster`] order, and a block (a cluster) facing away from the
//!    camera is binned to its tiles as a reference instead: judged from its box in world
//!    space before any of its corners is read ([`cull`]), or else after the box pass.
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
//! Why the ray test rather than interpolated depth: it makes every pixel where the two methods
//! agree on the triangle an exact match, so the agreement tests can demand equality and every
//! remaining difference is a coverage tie that can be explained one by one. It costs one ray
//! test per covered pixel (not per fragment): about a third of a Bunny render at 1024² in
//! `perf` (single thread).
//!
//! Speed. Every change keeps the output bit for bit (`tests/raster_reference.rs` pins hashes
//! of the first implementation). Measured with `raster_stats` (`--bvh` times `bvh` on the same
//! cameras in the same run) on the shared 2-core machine, under a load of 3–4 from other jobs,
//! so "2 threads" got about one core: best-of-7 per view, the previous raster → this one, with
//! `bvh` in the same runs: Dragon 1024² 71–75 ms (`bvh` 73–79) → 48–53 ms (`bvh` 75–77); Bunny
//! 1024² 23–32 ms (`bvh` 48–55) → 15–18 ms (`bvh` 47–48); Dragon 20 views at 256² 17.6–19.3
//! ms a view (`bvh` 16.2–17.2) → 14.3–16.6 ms (`bvh` 16.0–17.7). What changed (the timings
//! are single-thread CPU times, best of interleaved runs; instruction and misprediction
//! counts from `callgrind`, which runs the AVX2 code):
//! - the first restructuring — per-tile z-buffers in L1 resolved at once, the image written
//!   by the tiles in parallel and never pre-filled (was: a 12 MB tile-major z-buffer filled,
//!   rasterized, then read again by a row-major resolve, and an 8 MB image filled serially),
//!   no `u32 % stride` divisions in the hot loops when every row is sampled: Dragon 1024²
//!   ~90 → ~66 ms in that run;
//! - the raster's row segments as 8 lanes, the z-test as lane masks and bit selects (with
//!   `bool` lanes LLVM kept eight scalar compares and branches; it vectorised only once the
//!   tile pass took slices rather than the `Vec`s of its scratch: checked in the assembly);
//! - the centre boxes of 16 triangles at a time as lane arrays with the masks in locals (in
//!   the returned struct they carried a store-to-load dependency and stayed scalar), the
//!   orientation swap by selects, the small path's edge functions at eight candidate centres
//!   by additions of shifted steps, its box mask from a table (a `match` compiled to an
//!   indirect jump): setup pass 444 → 277 M instructions a view; small and large survivors in
//!   separate loops: 1.37 → 1.26 M mispredicted branches a view;
//! - the resolve: rays from per-column and per-row parts, the test specialised to the ray's
//!   axis permutation, covered pixels packed by row masks, corners prefetched and reused
//!   (Bunny 1024²: 20.8 → 19.7 ms); the vertices of the block after next prefetched in the
//!   setup pass (~3%);
//! - the `i32` two-row raster of triangles of at most 32 px (Bunny 17.8 → 16.0 ms);
//! - vertex positions and keys in separate arrays, and `Frame::inside` without its zero
//!   coefficients (Dragon 256²: 14.9 → 13.3 ms a view; 1024²: 48 → 46 ms);
//! - the small path as a 16-lane block kernel in `i32` (`setup::block_cover`; it was the
//!   same integers in `i64`, one triangle after another, after a second gather of the
//!   corners), lane masks by one multiplication rather than a scalar loop of shifts, and
//!   `tile::raster_pairs`'s lanes set up in `i32` (its `i64` lane products are emulated
//!   without AVX-512 DQ): Dragon 1024² setup pass 242M → 167M instructions a view, tile
//!   pass 142M → 115M, whole render 538M → 436M; Bunny 1024² 222M → 201M; at one thread
//!   46.8 → 38.5 ms (Dragon 1024²) and 14.6 → 13.4 ms a view (Dragon 256²). Running the
//!   kernel on blocks without a survivor cost the 256² setup pass a quarter more
//!   instructions: it runs only where a box holds a centre.
//!
//! Dead ends, measured and rejected (details beside the code): the resolve as 8-lane arrays
//! (more instructions than scalar code); the small path branch-free (fewer mispredictions,
//! more instructions, slower); the small path widened to 4x4 boxes in an `i32` grid (Dragon
//! 1024² 47 → 53 ms, 58 ms vectorised); vertex position and key in one 16-byte record (twice
//! the lines in the box pass). Neutral, within the noise: skipping empty row segments in the
//! raster, loading keys only for small triangles that cover a centre, nested loops instead of
//! `flat_map` in the binning; in the tile pass, prefetching the first setup and fragment of
//! the tile two chunks ahead (Dragon 1024², one thread, best of 9, three alternating runs:
//! 35.7–37.1 → 36.3–38.4 ms) or the fragment z-test as lane masks and bit selects (LLVM
//! compiles it to a branch; 36.3–37.1 → 36.4–36.6 ms); chunks of 2^15 triangles instead of
//! 2^14 (two threads, best of six alternating runs 18.8 against 19.2 ms, each spreading over
//! 19–27 ms); the large setups' triangle-order buffer kept per thread (hot in L2) instead of
//! per chunk (best of five, two threads: 18.0 → 17.9 ms; one thread 35.6 → 35.2 ms); the
//! resolve as 16-lane arrays on AVX-512 (the divisions vectorised, bit-identical; tried again
//! after the 8-lane dead end above, by wall time): Dragon 1024², two threads, 16.4 against
//! 16.5 ms, the resolve waiting on the winners' corners. Back-face culling is not allowed (the
//! methods are double-sided); culling clusters that face away *where they are hidden* is:
//! [`cluster`] (its own dead ends are listed there). With clusters, the z-buffer's ids as
//! positions in cluster order (so that the resolve reads the winners' corners in a coherent
//! order; exact ties then look up mesh indices in the z-test): one thread, best of 5
//! alternating, 32.1 → 35.7 ms, the tie check in the span z-test costing more than the
//! resolve gained.
//!
//! - clusters ([`cluster`]): the mesh in Morton order, the clusters facing away deferred to
//!   their tiles and skipped where hidden (80–91% of them on the Dragon at 1024²). Dragon
//!   1024², `front`, two threads, best of 15, three alternating runs: 18.0–22.1 → 16.3–16.5
//!   ms, `bvh` 19.6–20.5 ms in the same runs; one thread, best of 5 alternating: 34.3 → 31.5 ms (setup and tile
//!   passes 283M → 230M instructions, AVX2 path); the four views of the benchmark's 1024²
//!   job, best of 7 each, mean 16.5–16.9 → 15.1–15.2 ms. It is not used at 256² views of the
//!   Dragon (fewer centres than triangles: there it saved nothing), nor in scenes for fewer
//!   than [`CLUSTER_MIN_VIEWS`] views: the order costs more than they save.
//! - clusters judged in 3D ([`cull`]): a cluster facing away deferred from its world-space
//!   box, its corners never gathered in the setup pass (Dragon 1024² `front`, clusters on,
//!   `callgrind`: setup pass 127.7M → 102.8M instructions a view, tile pass 101.1M →
//!   105.6M); with the order made in parallel buckets (31 → 17 ms at two threads), the order
//!   pays from about four views (was sixteen): the benchmark's 4-view job at 1024² now uses
//!   it.
//!
//! Open: with clusters, a Dragon 1024² render is a third each setup pass, tile pass and resolve
//! (`perf`, two threads: 19.6, 19.1 and 19.6% of the samples; without, the setup pass ~34%).
//! The resolve reads the winners' corners in the mesh's order, scattered (the z-buffer's ids
//! as cluster positions were a dead end, above). A tile-coherent order was tried as a probe
//! (the Dragon's triangles sorted by the Morton code of their centroids, vertices renumbered by first use,
//! before the scene was made): 46.6 → 45.1 ms at one thread, within the noise, so the
//! gathers of the vertices do not wait on memory much (the Dragon's own order is coherent
//! already); at 256² (20 views, another job loading the machine) 13.1–15.0 → 11.0–13.1 ms
//! CPU a view. Not built then, for ~2 ms a view at 256² and nothing at 1024² against a sort
//! and a copy of the mesh (about 19 MB for the Dragon); built since, in [`cluster`], where
//! the order makes the clusters that occlusion culling skips. What remains in the setup
//! pass is the box pass's gathers and the depth plane's two divisions (changing those
//! changes the keys' bits, so the reference hashes).
//!
//! Against `bvh` (`depthray bench`, both threads, BENCHMARKS.md). Session 5 (the cluster order
//! in the 4-view jobs, its boxes judged in 3D): Dragon 1024² perspective 0.80–0.91 of `bvh`'s
//! time in six of seven runs (20.8 against 26.1 ms in the full run of 19:20; 15.3 against 18.7
//! at best), a tie (23.8 against 23.4) in one where everything was slow; orthographic
//! 0.67–0.94. Session 4 (no order in a 4-view job): perspective 20.2 against 19.9 ms, a tie;
//! with the order, 0.89–0.90. Of the Dragon job's four views `bvh` wins the one from below
//! (few pixels covered, where the BVH touches only the leaves near its rays), by less since
//! the 3D judge: 12.5–16.7 against 12.1–13.2 ms (best of 8 fresh scenes, two runs; the
//! other three views 14.3–20.4 against 19.2–22.6).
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

pub mod clip;
pub mod cluster;
pub mod cull;
pub mod frame;
pub mod render;
pub mod resolve;
pub mod setup;
pub mod tile;

pub use render::{coverage_counts, Raster, CLUSTER_MIN_VIEWS};
