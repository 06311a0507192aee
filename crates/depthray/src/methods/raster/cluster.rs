//! Clusters of `raster`: the mesh's triangles in a spatially coherent order, cut into clusters
//! of [`CLUSTER`] consecutive triangles, so that a cluster hidden behind what a tile has
//! already drawn is skipped before any of its triangles is set up (occlusion culling).
//!
//! When: for views with at least as many pixel centres as the mesh has triangles (the
//! Dragon's 871k triangles at 1024², not at 256²; below, a cluster covers a few centres, and
//! deferring it costs about what skipping it saves), in a scene made for at least
//! [`super::CLUSTER_MIN_VIEWS`] views, or from the scene's 16th such view on: the order costs
//! about what 15–20 views of the Dragon at 1024² save (~30 ms against 1.5–2 ms a view), so a
//! few views render faster without it.
//!
//! Order (once per mesh, [`Order::new`]): triangles sorted by the Morton code of their centroids
//! (10 bits an axis over the vertices' bounding cube; ties in mesh order), vertices renumbered
//! by first use. Scanned meshes come in slice order (a run of 16 of the Dragon's triangles
//! spans ~370 px of a 1024² view and 5 rows); in Morton order a cluster spans ~7x7 px. The
//! Dragon's order takes ~30 ms at two threads (~50 at one), and costs a copy of the mesh
//! (16 bytes a triangle, 12 a vertex: ~19 MB).
//!
//! Per view, the setup pass computes every block's centre boxes as before. An unclipped
//! cluster with a survivor that faces away from the camera (the sum of its triangles' signed
//! areas on screen, by [`Order::outward`]) and whose box overlaps at most
//! [`MAX_DEFER_TILES`] tiles is *deferred*: binned to those tiles as a 16-byte
//! [`ClusterRef`] (its box and the least key of its survivors' corners) instead of being set
//! up. Each tile rasterizes what was set up for it, the clusters facing the camera among it,
//! then its deferred clusters; one whose bound is above every key already in its box cannot
//! win a pixel there and is skipped ([`super::tile::Sink::occluded`], against a coarse
//! z-buffer of 4x4-pixel cells kept lazily); the others are set up in the tile and drawn at
//! once. On a closed surface the clusters facing away are behind those facing the camera:
//! on the Dragon at 1024² about half the clusters are deferred (41–42k cluster-tile pairs a
//! view) and 80–91% of the pairs are skipped (`front` and the four `fibonacci:4` views).
//!
//! Exact: culling never changes the image. A fragment's key is the depth plane's value
//! clamped below to its triangle's least corner key rounded down to f32 (see
//! [`super::setup::Setup::kmin`]; the plane alone is a convex combination of the corner keys
//! only up to rounding, which for a sliver can be large), so every fragment of a cluster has
//! a key of at least its bound; a skipped cluster's bound is strictly above every key in its
//! box at the test, keys there only decrease later, and a fragment with a greater key loses
//! whatever its index. Which clusters are deferred, and in what order tiles draw them, does
//! not matter either: the z-test is a minimum over (key, index) pairs. A mesh wound
//! inconsistently, or open, only culls less.
//!
//! Dead ends, measured (Dragon 1024², `raster_stats`; one thread unless said):
//! - every cluster deferred, those facing the camera too, drawn front to back: 52% of the
//!   cluster-tile pairs skipped, but a drawn cluster pays its box pass twice and a cluster
//!   overlaps 1.5 tiles, so as many box passes ran as before and the render got slower
//!   (38–40 against 35 ms); deferring only the clusters facing away is what pays;
//! - deferred clusters drawn sorted by bound rather than in memory order: no more culling
//!   (those facing the camera are drawn already), and a sort;
//! - the occlusion test over the box's pixels (masked 8-lane rows) rather than 4x4 cells:
//!   ~30M instructions a view, more than it saved;
//! - vertices ordered by their own Morton code (36.1 against 34.7 ms with first use) or
//!   triangles ordered by their least corner in that order (35.7 against 33.3 ms);
//! - no vertex renumbering (the mesh's vertex order): 36.3 against 33.5 ms.

use rayon::prelude::*;

use super::cull::{cluster_boxes, ClusterBox};
use crate::geom::Vec3;
use crate::mesh::Mesh;

/// Triangles per cluster: one block of the setup pass's lane kernels.
pub const CLUSTER: usize = 16;

/// Most tiles a deferred cluster may overlap; a cluster with a larger box is set up once in
/// the setup pass (a deferred cluster's box pass and kernel run again in every tile it
/// overlaps).
pub const MAX_DEFER_TILES: i32 = 4;

/// The mesh in cluster order (a copy: 12 bytes a triangle, 4 for its index, 12 a vertex).
#[derive(Default)]
pub struct Order {
    /// Triangles in Morton order, corners numbered into `positions`.
    pub tris: Vec<[u32; 3]>,
    /// Mesh index of each triangle of `tris` (the id written to the image; ties go to the
    /// lower mesh index, whatever the order).
    pub index: Vec<u32>,
    /// The vertices that triangles use, in order of first use by `tris`.
    pub positions: Vec<[f32; 3]>,
    /// The mesh's signed volume is not negative: its triangles are wound counter-clockwise
    /// seen from outside (as most meshes are), so those facing the camera have a negative
    /// doubled area on screen (what decides which clusters are deferred).
    pub outward: bool,
    /// Every cluster's box and normals, for deferring it before the box pass
    /// ([`super::cull`]).
    pub boxes: Vec<ClusterBox>,
}

/// Triangles per task of the key pass.
const KEY_CHUNK: usize = 1 << 14;

/// Bits of the Morton code per axis.
const MORTON_BITS: u32 = 10;

/// `keys` (a 30-bit Morton code in the high half, a distinct index in the low half) sorted:
/// two passes of a least-significant-digit radix sort on the code, 15 bits each (stable, so
/// equal codes stay in index order: the same result as sorting the keys).
fn radix_sort_codes(mut keys: Vec<u64>) -> Vec<u64> {
    const BITS: u32 = 15;
    let mut tmp = vec![0u64; keys.len()];
    for pass in 0..2 {
        let shift = 32 + pass * BITS;
        let digit = |k: u64| ((k >> shift) & ((1 << BITS) - 1)) as usize;
        let mut start = vec![0u32; (1 << BITS) + 1];
        for &k in &keys {
            start[digit(k) + 1] += 1;
        }
        for d in 0..1 << BITS {
            start[d + 1] += start[d];
        }
        for &k in &keys {
            let at = &mut start[digit(k)];
            tmp[*at as usize] = k;
            *at += 1;
        }
        std::mem::swap(&mut keys, &mut tmp);
    }
    keys
}

/// `x` (below 2^10) with two zero bits after every bit.
fn spread3(x: u32) -> u32 {
    let mut x = x & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    (x | x << 2) & 0x0924_9249
}

impl Order {
    pub fn new(mesh: &Mesh) -> Order {
        let (tris, pos) = (mesh.triangles(), mesh.positions());
        if tris.is_empty() {
            return Order::default();
        }
        // The bounding cube of the vertices (all of them: an unused vertex far away only
        // coarsens the grid).
        let empty = || ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let grow = |(lo, hi): ([f32; 3], [f32; 3]), p: &[f32; 3]| {
            (
                [0, 1, 2].map(|i| lo[i].min(p[i])),
                [0, 1, 2].map(|i| hi[i].max(p[i])),
            )
        };
        let (lo, hi) = pos
            .par_iter()
            .fold(empty, grow)
            .reduce(empty, |a, b| grow(grow(a, &b.0), &b.1));
        let side = (0..3)
            .map(|i| hi[i] as f64 - lo[i] as f64)
            .fold(0.0, f64::max);
        let top = ((1u32 << MORTON_BITS) - 1) as f64;
        // Centroids times 3 against 3 * lo.
        let scale = if side > 0.0 { top / (3.0 * side) } else { 0.0 };
        let cell = |c: f64, a: usize| ((c - 3.0 * lo[a] as f64) * scale).clamp(0.0, top) as u32;
        // The keys, and six times the signed volume (divergence theorem: the sum of
        // det(p0, p1, p2)) in the same pass over the corners.
        let mut keys = vec![0u64; tris.len()];
        let volume: f64 = keys
            .par_chunks_mut(KEY_CHUNK)
            .zip(tris.par_chunks(KEY_CHUNK))
            .enumerate()
            .map(|(n, (keys, tris))| {
                let mut volume = 0.0;
                for (j, (key, t)) in keys.iter_mut().zip(tris).enumerate() {
                    let [a, b, c] = t.map(|k| Vec3::from_array(pos[k as usize]).as_f64());
                    volume += a.dot(b.cross(c));
                    let s = a + b + c;
                    let code = spread3(cell(s.x, 0))
                        | spread3(cell(s.y, 1)) << 1
                        | spread3(cell(s.z, 2)) << 2;
                    *key = (code as u64) << 32 | (n * KEY_CHUNK + j) as u64;
                }
                volume
            })
            .sum();
        let keys = radix_sort_codes(keys);
        let index: Vec<u32> = keys.iter().map(|&k| k as u32).collect();
        drop(keys);
        // Vertices renumbered by first use (the triangles gathered in parallel first, so that
        // the serial pass reads them in order).
        let mut out: Vec<[u32; 3]> = index.par_iter().map(|&i| tris[i as usize]).collect();
        let mut new_id = vec![u32::MAX; pos.len()];
        let mut old_of = Vec::with_capacity(pos.len());
        for t in out.iter_mut() {
            for v in t.iter_mut() {
                let id = &mut new_id[*v as usize];
                if *id == u32::MAX {
                    *id = old_of.len() as u32;
                    old_of.push(*v);
                }
                *v = *id;
            }
        }
        let positions: Vec<[f32; 3]> = old_of.par_iter().map(|&v| pos[v as usize]).collect();
        let boxes = cluster_boxes(&out, &positions);
        Order {
            tris: out,
            index,
            positions,
            outward: volume >= 0.0,
            boxes,
        }
    }
}

/// The triangles that a view sets up: the mesh as it is, or in cluster order (then
/// clusters facing away may be deferred).
#[derive(Clone, Copy)]
pub struct Source<'a> {
    pub tris: &'a [[u32; 3]],
    pub positions: &'a [[f32; 3]],
    /// Mesh index of `tris[k]`: `index[k]`, or `k` itself in the mesh's order.
    pub index: Option<&'a [u32]>,
    /// Clusters facing away are deferred to the tiles (see the module's documentation).
    pub defer: bool,
    /// [`Order::outward`].
    pub outward: bool,
    /// [`Order::boxes`] (empty in the mesh's order).
    pub boxes: &'a [ClusterBox],
}

impl<'a> Source<'a> {
    /// The mesh in its own order, nothing deferred.
    pub fn mesh(mesh: &'a Mesh) -> Source<'a> {
        Source {
            tris: mesh.triangles(),
            positions: mesh.positions(),
            index: None,
            defer: false,
            outward: true,
            boxes: &[],
        }
    }

    /// The mesh in cluster order, clusters facing away deferred.
    pub fn clusters(order: &'a Order) -> Source<'a> {
        Source {
            tris: &order.tris,
            positions: &order.positions,
            index: Some(&order.index),
            defer: true,
            outward: order.outward,
            boxes: &order.boxes,
        }
    }

    /// Mesh index of `tris[k]`.
    #[inline(always)]
    pub fn index(&self, k: usize) -> u32 {
        match self.index {
            Some(ix) => ix[k],
            None => k as u32,
        }
    }
}

/// A deferred cluster, binned to the tiles its box overlaps.
#[derive(Clone, Copy, Debug)]
pub struct ClusterRef {
    /// No fragment of the cluster has a smaller key: the least corner key of its triangles
    /// whose boxes hold a pixel centre, rounded down to f32 (as [`super::setup::Setup::kmin`]).
    pub bound: f32,
    /// Its first triangle in [`Order::tris`] (it has [`CLUSTER`], fewer at the end).
    pub first: u32,
    /// The union of its triangles' boxes of pixel centres, inclusive.
    pub u0: u16,
    pub u1: u16,
    pub v0: u16,
    pub v1: u16,
}

/// `x` rounded towards minus infinity to an f32 (a NaN stays NaN). Branch-free: whether the
/// conversion rounded up is a coin toss.
#[inline(always)]
pub fn round_down_f32(x: f64) -> f32 {
    let f = x as f32;
    let b = f.to_bits();
    // The next f32 towards minus infinity, for `f` not minus infinity or NaN.
    let below = if f > 0.0 {
        b - 1
    } else if f < 0.0 {
        b + 1
    } else {
        0x8000_0001
    };
    if f as f64 > x {
        f32::from_bits(below)
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{flipped, icosphere};

    #[test]
    fn order_is_a_permutation_with_the_same_corners() {
        let mesh = icosphere(3, 1.0);
        let o = Order::new(&mesh);
        assert_eq!(o.tris.len(), mesh.num_triangles());
        let mut seen = vec![false; mesh.num_triangles()];
        for (t, &i) in o.tris.iter().zip(&o.index) {
            assert!(!seen[i as usize]);
            seen[i as usize] = true;
            let want = mesh.triangles()[i as usize].map(|k| mesh.positions()[k as usize]);
            assert_eq!(t.map(|k| o.positions[k as usize]), want);
        }
        assert!(o.positions.len() <= mesh.positions().len());
        assert!(o.outward);
        assert!(!Order::new(&flipped(&mesh)).outward);
    }

    #[test]
    fn round_down_is_a_lower_bound() {
        for x in [
            0.1f64,
            -0.1,
            1.0,
            -1e-40,
            3.4e38 * 2.0,
            -3.4e38 * 2.0,
            1e-300,
        ] {
            let f = round_down_f32(x);
            assert!(f as f64 <= x, "{x}");
            assert!(f.next_up() as f64 > x || f == f32::MAX, "{x}");
        }
        assert!(round_down_f32(f64::NAN).is_nan());
    }
}
