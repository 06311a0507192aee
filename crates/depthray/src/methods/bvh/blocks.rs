//! The wide BVH with its leaf triangles regrouped as structure-of-arrays blocks of four, for
//! single rays (ray queries): one ray against a leaf's triangles at once.
//!
//! The packet traversal tests one triangle against many rays and reads [`super::LeafTri`]
//! records; a single ray tests many triangles, and records in that layout leave the leaf test
//! gathering each lane's coordinates one by one under the ray's axis permutation. Here each
//! leaf owns `ceil(n / 4)` consecutive [`TriBlock`]s, each coordinate of each corner a row of
//! four lanes, so the permutation picks whole rows
//! ([`crate::intersect::PreparedRay::intersect_block`]). The inner nodes are the [`Bvh`]'s,
//! with each leaf code's `first` turned into the leaf's first block.

use super::wide::{advise_huge_pages, huge_copy, leaf_of, Bvh, WideNode, COUNT_SHIFT, LEAF};
use crate::geom::Vec3;
use crate::mesh::Mesh;

/// Lanes of a [`TriBlock`].
pub const BLOCK: usize = 4;

/// Up to [`BLOCK`] triangles of one leaf: `p[corner][axis][lane]` and the triangles' indices
/// in the mesh. Lanes past the leaf's count hold NaN corners (never hit) and index
/// `u32::MAX`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct TriBlock {
    pub p: [[[f32; BLOCK]; 3]; 3],
    pub index: [u32; BLOCK],
}

// Five 32-byte halves of a cache line: 144 bytes of corners and 16 of indices.
const _: () = assert!(std::mem::size_of::<TriBlock>() == 160);

impl TriBlock {
    /// The corners of lane `l`.
    pub fn corners(&self, l: usize) -> [Vec3; 3] {
        let p = &self.p;
        [0, 1, 2].map(|c| Vec3::new(p[c][0][l], p[c][1][l], p[c][2][l]))
    }
}

const EMPTY_BLOCK: TriBlock = TriBlock {
    p: [[[f32::NAN; BLOCK]; 3]; 3],
    index: [u32::MAX; BLOCK],
};

/// Inner nodes as in [`Bvh`] (leaf codes: `LEAF | count << COUNT_SHIFT | first block`) and the
/// leaf blocks.
pub struct BlockBvh {
    /// Node 0 is the root (absent for an empty mesh).
    pub nodes: Vec<WideNode>,
    pub blocks: Vec<TriBlock>,
}

impl BlockBvh {
    /// Builds the [`Bvh`] of `mesh` and regroups its leaves.
    pub fn build(mesh: &Mesh) -> BlockBvh {
        BlockBvh::from_bvh(Bvh::build(mesh))
    }

    /// Regroups the leaves of `bvh` into blocks, in the order the nodes name them.
    pub fn from_bvh(bvh: Bvh) -> BlockBvh {
        let Bvh {
            mut nodes, tris, ..
        } = bvh;
        let leaves: usize = nodes
            .iter()
            .flat_map(|n| n.child.iter())
            .filter_map(|&c| leaf_of(c))
            .map(|(_, n)| n.div_ceil(BLOCK))
            .sum();
        let mut blocks = Vec::with_capacity(leaves);
        advise_huge_pages(&blocks);
        for node in nodes.iter_mut() {
            for code in node.child.iter_mut() {
                let Some((first, n)) = leaf_of(*code) else {
                    continue;
                };
                let at = blocks.len();
                for chunk in tris[first..first + n].chunks(BLOCK) {
                    let mut b = EMPTY_BLOCK;
                    for (l, t) in chunk.iter().enumerate() {
                        for c in 0..3 {
                            for a in 0..3 {
                                b.p[c][a][l] = t.p[3 * c + a];
                            }
                        }
                        b.index[l] = t.index;
                    }
                    blocks.push(b);
                }
                *code = LEAF | (n as u32) << COUNT_SHIFT | at as u32;
            }
        }
        drop(tris);
        BlockBvh {
            nodes: huge_copy(nodes),
            blocks,
        }
    }

    /// Bytes held by the nodes and the blocks.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<WideNode>()
            + self.blocks.len() * std::mem::size_of::<TriBlock>()
    }
}
