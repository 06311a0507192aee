//! The methods, all behind one [`Renderer`] interface, chosen by [`Method`] name once per scene.
//!
//! | name | module | what |
//! |---|---|---|
//! | `naive` | [`naive`] | every ray against every triangle (paper's Algorithm 2); the oracle |
//! | `enhanced` | [`enhanced`] | the paper's Algorithm 1, faithfully |
//! | `enhanced-fast` | [`enhanced_fast`] | its idea with the scan bounded from below |
//! | `zbuffer-naive` | [`zbuffer_naive`] | the paper's Algorithm 3: leaves holes |
//! | `raster` | [`raster`] | exact rasterizer: fixed point, top-left rule, tiles in parallel |
//! | `bvh` | [`bvh`] | binned-SAH BVH, 8-wide SIMD nodes, 4x4 ray packets; built once per mesh |
//!
//! Every ray-based method gets its rays from [`crate::Camera::ray`] and tests them with the shared
//! [`crate::intersect::PreparedRay::intersect`] under the shared tie rule, so their images are
//! identical bit for bit (depth and triangle id). How close each method is to `naive` is its
//! [`Exactness`].

pub mod auto;
pub mod bvh;
pub mod enhanced;
pub mod enhanced_fast;
pub mod instanced_bvh;
pub mod interface;
pub mod naive;
pub mod raster;
pub mod registry;
pub mod zbuffer_naive;

pub use crate::threads::with_threads;
pub use interface::{Exactness, RenderOptions, Rendered, Renderer};
pub use registry::Method;
