//! `bvh`: a binned-SAH BVH built once per mesh, flattened to 8-wide SIMD nodes, traversed by
//! 4x4 packets of primary rays; exact (the same image as `naive`, bit for bit). Rays with no
//! coherence go one at a time ([`single`]).

mod build;
mod packet;
mod single;
mod traverse;
mod wide;

pub use build::{BinNode, BinaryBvh, BuildStats, BINS, MAX_LEAF, MAX_TRIANGLES};
pub use packet::{LANES, PACKET_H, PACKET_W};
pub(crate) use single::Want;
pub use single::{RayBounds, SingleStats};
pub use traverse::{BvhMethod, TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS};
pub use wide::{leaf_of, Bvh, LeafTri, WideNode, WIDTH};
