//! Clusters of `raster`: the mesh's triangles in a spatially coherent order, cut into clusters
//! of [`CLUSTER`] consecutive triangles, so that a cluster hidden behind what a tile has
//! already drawn is skipped before any of its triangles is set up (occlusion culling).
//!
//! When: for views with at least as many pixel centres as the mesh has triangles (below, a
//! cluster covers a few centres, and deferring it costs about what skipping it saves), in a
//! scene made for at least [`super::CLUSTER_MIN_VIEWS`] views, or from the scene's
//! [`super::CLUSTER_MIN_VIEWS`]-th such view on. Making the order and its boxes costs about
//! what a few large views save (the coherent order also misses the caches less), so a scene
//! for fewer views renders faster without it; `examples/job_time.rs` measures the break-even.
//!
//! Order (once per mesh, [`Order::new`]): triangles sorted by the Morton code of their
//! centroids (10 bits an axis over the vertices' bounding cube; ties in mesh order), vertices
//! renumbered by first use. Scanned meshes come in slice order (a run of 16 of the Dragon's
//! triangles spans hundreds of pixels of a 1024² view); in Morton order a cluster spans a few
//! pixels a side. The order costs a copy of the mesh (16 bytes a triangle, 12 a vertex).
//!
//! Making it, in parallel but for two short serial steps: a key pass (codes, the signed volume,
//! per chunk a count of the codes' top 10 bits); the triangles and their indices distributed
//! to those 1024 buckets (stable, each chunk writing its share of each bucket: the copy's
//! pages are first touched here, which is much of the cost on a fresh mesh); each bucket
//! sorted in cache by the codes' low 20 bits (two radix passes), its triangles permuted, and
//! the vertices it uses listed in order of first use in it; serially, the lists keep the
//! vertices that no bucket before uses, numbered in order; then positions gathered and
//! corners renumbered. With the order come the clusters' boxes ([`cluster_boxes`]), for
//! judging them in 3D ([`super::cull`]).
//!
//! Per view, the setup pass computes every block's centre boxes. An unclipped cluster with a
//! survivor that faces away from the camera (the sum of its triangles' signed areas on screen,
//! by [`Order::outward`]) and whose box overlaps at most [`super::vocab::MAX_DEFER_TILES`]
//! tiles is *deferred* ([`super::defer`]): binned to those tiles as a 16-byte
//! [`super::vocab::ClusterRef`] (its box and the least key of its survivors' corners) instead
//! of being set up. Each tile rasterizes what was set up for it, the clusters facing the camera
//! among it, then its deferred clusters; one whose bound is above every key already in its box
//! cannot win a pixel there and is skipped ([`super::tile::Sink::occluded`], against a coarse
//! z-buffer of 4x4-pixel cells kept lazily); the others are set up in the tile and drawn at
//! once. On a closed surface the clusters facing away are behind those facing the camera: on
//! the Dragon at 1024² about half the clusters are deferred and most of those are skipped.
//!
//! Exact: culling never changes the image. A fragment's key is the depth plane's value
//! clamped below to its triangle's least corner key rounded down to f32 (see
//! [`super::vocab::Setup::kmin`]; the plane alone is a convex combination of the corner keys
//! only up to rounding, which for a sliver can be large), so every fragment of a cluster has
//! a key of at least its bound; a skipped cluster's bound is strictly above every key in its
//! box at the test, keys there only decrease later, and a fragment with a greater key loses
//! whatever its index. Which clusters are deferred, and in what order tiles draw them, does
//! not matter either: the z-test is a minimum over (key, index) pairs. A mesh wound
//! inconsistently, or open, only culls less.
//!
//! Dead ends of deferral (one sentence each):
//! - every cluster deferred, those facing the camera too, drawn front to back: a drawn cluster
//!   pays its box pass again in every tile it overlaps, so the render got slower;
//! - deferred clusters drawn sorted by bound rather than in memory order: no more culling,
//!   since those facing the camera are drawn already, and the sort costs what it saves;
//! - the occlusion test over the box's pixels rather than 4x4 cells: it cost more than it saved;
//! - a local order (Morton order within windows of the mesh's own order) instead of a global
//!   one: cheaper to make, but slower views;
//! - a scratch pool shared by all scenes, so that a new scene's first view pays no page
//!   faults: no gain, the allocator reuses the freed memory anyway.
//! - in `render_many`, the views in a nearest-neighbour chain and every cluster that won no
//!   pixel of the previous view deferred (two-phase occlusion culling, the order forced at the
//!   Dragon's 256² views): a third of the clusters set up, four in ten of the deferred ones
//!   tested drawn in their tiles, and the view half again slower, the 3D judge costing more a
//!   cluster than its box pass and a cluster drawn in a tile more than one set up.
//!
//! Dead ends in making the order (one sentence each):
//! - vertices ordered by their own Morton code, or triangles by their least corner in that
//!   order, or no vertex renumbering: slower views than first use;
//! - first uses as an atomic minimum per vertex: the locked read-modify-writes stall the other
//!   loads;
//! - the buckets sorted by comparisons (`sort_unstable`): several times slower than the two
//!   radix passes;
//! - only the indices distributed, each bucket's triangles then gathered from the mesh: reads
//!   all over it, slower than permuting each bucket in cache;
//! - first uses against a bit set rather than a byte a vertex: slower, since vertices close in
//!   number share a word and each insertion waits for the one before;
//! - `spread3` computed per cell rather than looked up: a slower key pass.

use rayon::prelude::*;

use super::vocab::{ClusterBox, CLUSTER};
use crate::geom::Vec3;
use crate::mesh::{Aabb, Mesh};

/// The mesh in cluster order (a copy: 12 bytes a triangle, 4 for its index, 12 a vertex, 32 a
/// cluster for its box).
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

/// Clusters per task when the boxes are made.
const BOX_TASK: usize = 1 << 10;

/// The [`ClusterBox`] of every cluster of `tris` (consecutive runs of [`CLUSTER`]).
pub fn cluster_boxes(tris: &[[u32; 3]], positions: &[[f32; 3]]) -> Vec<ClusterBox> {
    let mut boxes = vec![ClusterBox::default(); tris.len().div_ceil(CLUSTER)];
    boxes
        .par_chunks_mut(BOX_TASK)
        .zip(tris.par_chunks(CLUSTER * BOX_TASK))
        .for_each(|(out, tris)| boxes_task(out, tris, positions));
    boxes
}

crate::simd_dispatch! {
    /// The boxes of one task's clusters, compiled per SIMD level (f32 operations, no FMA
    /// contraction: every level gives the same boxes).
    fn boxes_task(out: &mut [ClusterBox], tris: &[[u32; 3]], positions: &[[f32; 3]]) -> () {
        for (o, c) in out.iter_mut().zip(tris.chunks(CLUSTER)) {
            *o = cluster_box(c, positions);
        }
    }
}

/// One cluster's box (exact) and normal sums (f32: they only steer deferral), in one pass
/// over its corners: the offset is summed about the first corner `a0` and moved to the box's
/// centre `m` at the end (`n . (a - m) = n . (a - a0) + n . (a0 - m)`). Dead end: the corners
/// transposed into 16-lane arrays first (vectorised min, max and cross products) took more
/// instructions a triangle than this.
#[inline(always)]
fn cluster_box(tris: &[[u32; 3]], positions: &[[f32; 3]]) -> ClusterBox {
    let last = positions.len() - 1;
    let corner = |k: u32| positions[(k as usize).min(last)];
    let a0 = corner(tris[0][0]);
    let (mut lo, mut hi) = (a0, a0);
    let (mut normal, mut offset) = ([0f32; 3], 0f32);
    for t in tris {
        let [a, b, c] = t.map(corner);
        // Plain comparisons: corners are finite (`Mesh::new` rejects others), and
        // `f32::min`'s NaN handling costs more.
        for p in [a, b, c] {
            for i in 0..3 {
                lo[i] = if p[i] < lo[i] { p[i] } else { lo[i] };
                hi[i] = if p[i] > hi[i] { p[i] } else { hi[i] };
            }
        }
        let e1 = [0, 1, 2].map(|i| b[i] - a[i]);
        let e2 = [0, 1, 2].map(|i| c[i] - a[i]);
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        for i in 0..3 {
            normal[i] += n[i];
            offset += n[i] * (a[i] - a0[i]);
        }
    }
    for i in 0..3 {
        offset += normal[i] * (a0[i] - (lo[i] + hi[i]) * 0.5);
    }
    ClusterBox {
        lo,
        hi,
        normal,
        offset,
    }
}

/// Triangles per task of the key pass.
const KEY_CHUNK: usize = 1 << 16;

/// Bits of the Morton code per axis.
const MORTON_BITS: u32 = 10;

/// [`spread3`] of every cell of an axis.
static SPREAD3: [u32; 1 << MORTON_BITS] = {
    let mut table = [0; 1 << MORTON_BITS];
    let mut x = 0;
    while x < table.len() {
        table[x] = spread3(x as u32);
        x += 1;
    }
    table
};

/// `x` (below 2^10) with two zero bits after every bit.
const fn spread3(x: u32) -> u32 {
    let mut x = x & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    (x | x << 2) & 0x0924_9249
}

/// Bits of the Morton code that the sort's first pass distributes by (its top bits).
const TOP_BITS: u32 = 10;

/// Buckets of the sort's first pass.
const BUCKETS: usize = 1 << TOP_BITS;

/// Triangles per task of the corners' renumbering.
const RENUMBER_CHUNK: usize = 1 << 16;

/// The bucket of the sort's first pass of a key.
#[inline(always)]
fn top_digit(code: u32) -> usize {
    (code >> (3 * MORTON_BITS - TOP_BITS)) as usize
}

/// The Morton grid: 2^[`MORTON_BITS`] cells an axis over the vertices' bounding cube (all of
/// them: an unused vertex far away only coarsens the grid).
struct Grid {
    /// Three times the cube's low corner (centroids are taken times 3).
    lo3: [f64; 3],
    /// Cells per unit of a centroid times 3.
    scale: f64,
}

impl Grid {
    fn new(pos: &[[f32; 3]]) -> Grid {
        let b = Aabb::of_points(pos);
        let (lo, hi) = (b.min.to_array(), b.max.to_array());
        let side = (0..3)
            .map(|i| hi[i] as f64 - lo[i] as f64)
            .fold(0.0, f64::max);
        let scale = if side > 0.0 {
            Grid::TOP / (3.0 * side)
        } else {
            0.0
        };
        Grid {
            lo3: lo.map(|l| 3.0 * l as f64),
            scale,
        }
    }

    /// The last cell of an axis.
    const TOP: f64 = ((1u32 << MORTON_BITS) - 1) as f64;

    /// The Morton code of the cell of `s`, a centroid times 3.
    #[inline(always)]
    fn code(&self, s: [f64; 3]) -> u32 {
        let cell = |a: usize| ((s[a] - self.lo3[a]) * self.scale).clamp(0.0, Grid::TOP) as usize;
        SPREAD3[cell(0)] | SPREAD3[cell(1)] << 1 | SPREAD3[cell(2)] << 2
    }
}

/// What the key pass makes.
struct Keys {
    /// Each triangle's Morton code.
    codes: Vec<u32>,
    /// Per chunk of [`KEY_CHUNK`] triangles, how many fall in each bucket ([`top_digit`]).
    counts: Vec<Vec<u32>>,
    /// Six times the mesh's signed volume (divergence theorem: the sum of det(p0, p1, p2)).
    volume: f64,
}

impl Keys {
    /// The codes, the first pass's counts and the volume in one pass over the corners, in
    /// parallel over chunks of [`KEY_CHUNK`] triangles.
    fn new(tris: &[[u32; 3]], pos: &[[f32; 3]], grid: &Grid) -> Keys {
        let mut codes = vec![0u32; tris.len()];
        let (counts, volumes): (Vec<Vec<u32>>, Vec<f64>) = codes
            .par_chunks_mut(KEY_CHUNK)
            .zip(tris.par_chunks(KEY_CHUNK))
            .map(|(codes, tris)| {
                let mut counts = vec![0u32; BUCKETS];
                let mut volume = 0.0;
                for (code, t) in codes.iter_mut().zip(tris) {
                    let [a, b, c] = t.map(|k| Vec3::from_array(pos[k as usize]).as_f64());
                    volume += a.dot(b.cross(c));
                    let s = a + b + c;
                    *code = grid.code([s.x, s.y, s.z]);
                    counts[top_digit(*code)] += 1;
                }
                (counts, volume)
            })
            .unzip();
        Keys {
            codes,
            counts,
            volume: volumes.iter().sum(),
        }
    }

    /// The triangles and their indices distributed to their buckets (stable: each chunk
    /// writes its share of every bucket, in its order), in parallel over the chunks.
    fn distribute(&self, tris: &[[u32; 3]]) -> Buckets {
        let n = tris.len();
        let mut b = Buckets {
            tris: vec![[0; 3]; n],
            index: vec![0; n],
            starts: Vec::with_capacity(BUCKETS + 1),
        };
        // Bucket by bucket, each chunk's share of it.
        let chunks = self.counts.len();
        let lens: Vec<usize> = (0..BUCKETS)
            .flat_map(|d| self.counts.iter().map(move |c| c[d] as usize))
            .collect();
        let mut at = 0;
        for bucket in lens.chunks(chunks) {
            b.starts.push(at);
            at += bucket.iter().sum::<usize>();
        }
        b.starts.push(at);
        let mut shares: Vec<Vec<Share>> =
            (0..chunks).map(|_| Vec::with_capacity(BUCKETS)).collect();
        let parts = split_lens(&mut b.tris, lens.iter().copied())
            .into_iter()
            .zip(split_lens(&mut b.index, lens.iter().copied()));
        for (j, part) in parts.enumerate() {
            shares[j % chunks].push(part);
        }
        self.codes
            .par_chunks(KEY_CHUNK)
            .zip(tris.par_chunks(KEY_CHUNK))
            .zip(shares)
            .enumerate()
            .for_each(|(n, ((codes, tris), mut share))| {
                for ((code, t), k) in codes.iter().zip(tris).zip(n * KEY_CHUNK..) {
                    let (slot, slot_i) = &mut share[top_digit(*code)];
                    let (first, tail) = std::mem::take(slot).split_first_mut().unwrap();
                    let (first_i, tail_i) = std::mem::take(slot_i).split_first_mut().unwrap();
                    (*first, *first_i) = (*t, k as u32);
                    (*slot, *slot_i) = (tail, tail_i);
                }
            });
        b
    }
}

/// Where a chunk writes its triangles of a bucket, and their indices.
type Share<'a> = (&'a mut [[u32; 3]], &'a mut [u32]);

/// `s` cut into consecutive parts of the lengths `lens` (summing to at most its length).
fn split_lens<T>(mut s: &mut [T], lens: impl IntoIterator<Item = usize>) -> Vec<&mut [T]> {
    lens.into_iter()
        .map(|len| {
            let (part, tail) = std::mem::take(&mut s).split_at_mut(len);
            s = tail;
            part
        })
        .collect()
}

/// The triangles and their mesh indices in order of the top digits of their codes.
struct Buckets {
    tris: Vec<[u32; 3]>,
    index: Vec<u32>,
    /// Where each bucket starts, and the end.
    starts: Vec<usize>,
}

impl Buckets {
    /// Each bucket sorted by the low bits of its codes (then index), in parallel over the
    /// buckets; per bucket, the vertices that its triangles use, in order of first use in it.
    fn sort(&mut self, codes: &[u32], vertices: usize) -> Vec<Vec<u32>> {
        let lens = || {
            self.starts
                .windows(2)
                .map(|w| w[1] - w[0])
                .filter(|&len| len > 0)
        };
        let buckets: Vec<Share> = split_lens(&mut self.tris, lens())
            .into_iter()
            .zip(split_lens(&mut self.index, lens()))
            .collect();
        buckets
            .into_par_iter()
            .map_init(
                || Scratch::new(vertices),
                |s, (tris, index)| {
                    // The low bits of the code, and the place in the bucket (in mesh order).
                    s.keys.clear();
                    s.keys.extend(
                        index
                            .iter()
                            .zip(0u64..)
                            .map(|(&k, j)| ((codes[k as usize] & LOW_MASK) as u64) << 32 | j),
                    );
                    sort_low(&mut s.keys, &mut s.tmp);
                    s.tris.clear();
                    s.tris.extend_from_slice(tris);
                    s.index.clear();
                    s.index.extend_from_slice(index);
                    for ((&key, t), i) in s.keys.iter().zip(tris.iter_mut()).zip(index) {
                        let j = key as u32 as usize;
                        (*t, *i) = (s.tris[j], s.index[j]);
                    }
                    s.seen.first_uses(tris.as_flattened())
                },
            )
            .collect()
    }
}

/// What a task of the sort keeps from one bucket to the next.
struct Scratch {
    keys: Vec<u64>,
    tmp: Vec<u64>,
    tris: Vec<[u32; 3]>,
    index: Vec<u32>,
    seen: Seen,
}

impl Scratch {
    fn new(vertices: usize) -> Scratch {
        Scratch {
            keys: Vec::new(),
            tmp: Vec::new(),
            tris: Vec::new(),
            index: Vec::new(),
            seen: Seen::new(vertices),
        }
    }
}

/// A set of vertices (a byte each rather than a bit: nearby vertices share no word, so
/// that an insertion does not wait for the one before).
struct Seen(Vec<bool>);

impl Seen {
    fn new(n: usize) -> Seen {
        Seen(vec![false; n])
    }

    /// Adds `v`; whether it was in the set.
    #[inline(always)]
    fn insert(&mut self, v: u32) -> bool {
        std::mem::replace(&mut self.0[v as usize], true)
    }

    /// The vertices of `corners` in order of first use (left out of the set after).
    fn first_uses(&mut self, corners: &[u32]) -> Vec<u32> {
        let mut list = Vec::with_capacity(corners.len());
        // Branch-free: every corner is written to `buf`, and kept if new.
        let mut buf = [0u32; 256];
        let mut len = 0;
        for &v in corners {
            buf[len] = v;
            len += !self.insert(v) as usize;
            if len == buf.len() {
                list.extend_from_slice(&buf);
                len = 0;
            }
        }
        list.extend_from_slice(&buf[..len]);
        for &v in &list {
            self.0[v as usize] = false;
        }
        list
    }
}

/// Bits of the code below the top digit.
const LOW_BITS: u32 = 3 * MORTON_BITS - TOP_BITS;

/// Those bits.
const LOW_MASK: u32 = (1 << LOW_BITS) - 1;

/// Buckets smaller than this are sorted by comparisons rather than by radix.
const SMALL_BUCKET: usize = 256;

/// `keys` (low bits of a code in the high half, a distinct index in the low half) sorted:
/// two passes of a least-significant-digit radix sort on the code (stable, so the same result
/// as sorting the keys), or a comparison sort for few keys.
fn sort_low(keys: &mut Vec<u64>, tmp: &mut Vec<u64>) {
    const BITS: u32 = LOW_BITS / 2;
    if keys.len() < SMALL_BUCKET {
        keys.sort_unstable();
        return;
    }
    tmp.resize(keys.len(), 0);
    for pass in 0..2 {
        let shift = 32 + pass * BITS;
        let digit = |k: u64| ((k >> shift) & ((1 << BITS) - 1)) as usize;
        let mut start = [0u32; (1 << BITS) + 1];
        for &k in keys.iter() {
            start[digit(k) + 1] += 1;
        }
        for d in 0..1 << BITS {
            start[d + 1] += start[d];
        }
        for &k in keys.iter() {
            let at = &mut start[digit(k)];
            tmp[*at as usize] = k;
            *at += 1;
        }
        std::mem::swap(keys, tmp);
    }
}

/// `tris`' vertices renumbered by first use, in place, and their positions. `lists` (per
/// run of triangles, in order, the vertices that it uses in order of first use in it) keep
/// the vertices that no list before uses, numbered in order; then the positions are gathered
/// and every corner renumbered, in parallel. `new_id` is memory to reuse (its contents do not
/// matter).
fn renumber(
    tris: &mut [[u32; 3]],
    mut lists: Vec<Vec<u32>>,
    pos: &[[f32; 3]],
    mut new_id: Vec<u32>,
) -> Vec<[f32; 3]> {
    // Only the entries of used vertices are read, each after it is written.
    new_id.resize(pos.len(), 0);
    let mut seen = Seen::new(pos.len());
    let mut next = 0;
    for list in &mut lists {
        list.retain(|&v| {
            let first = !seen.insert(v);
            if first {
                new_id[v as usize] = next;
                next += 1;
            }
            first
        });
    }
    drop(seen);
    let mut positions = vec![[0f32; 3]; next as usize];
    let parts = split_lens(&mut positions, lists.iter().map(Vec::len));
    lists.par_iter().zip(parts).for_each(|(list, part)| {
        for (&v, p) in list.iter().zip(part) {
            *p = pos[v as usize];
        }
    });
    drop(lists);
    tris.as_flattened_mut()
        .par_chunks_mut(3 * RENUMBER_CHUNK)
        .for_each(|corners| {
            for v in corners {
                *v = new_id[*v as usize];
            }
        });
    positions
}

impl Order {
    /// `mesh` in cluster order (the steps: the module's documentation).
    pub fn new(mesh: &Mesh) -> Order {
        let (tris, pos) = (mesh.triangles(), mesh.positions());
        if tris.is_empty() {
            return Order::default();
        }
        let grid = Grid::new(pos);
        let keys = Keys::new(tris, pos, &grid);
        let mut buckets = keys.distribute(tris);
        let lists = buckets.sort(&keys.codes, pos.len());
        let (mut out, index) = (buckets.tris, buckets.index);
        let positions = renumber(&mut out, lists, pos, keys.codes);
        let boxes = cluster_boxes(&out, &positions);
        Order {
            tris: out,
            index,
            positions,
            outward: keys.volume >= 0.0,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{flipped, hash01, icosphere};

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

    /// The order as first written (serial radix sort, serial renumbering): what
    /// [`Order::new`] must reproduce bit for bit.
    fn order_reference(mesh: &Mesh) -> Order {
        {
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

    /// `Order::new` against the reference, bit for bit.
    fn assert_same_order(mesh: &Mesh, what: &str) {
        let (new, old) = (Order::new(mesh), order_reference(mesh));
        assert!(new.tris == old.tris, "{what}: tris");
        assert!(new.index == old.index, "{what}: index");
        assert!(new.positions == old.positions, "{what}: positions");
        assert_eq!(new.outward, old.outward, "{what}: outward");
        assert!(new.boxes == old.boxes, "{what}: boxes");
    }

    /// `mesh`'s triangles in a pseudo-random order.
    fn shuffled(mesh: &Mesh) -> Mesh {
        let mut tris = mesh.triangles().to_vec();
        for i in (1..tris.len()).rev() {
            tris.swap(i, (hash01(i as u64) * (i + 1) as f64) as usize);
        }
        Mesh::new(mesh.positions().to_vec(), tris).unwrap()
    }

    /// `mesh` with an unused vertex before every third one, and a few far away after them.
    fn with_unused_vertices(mesh: &Mesh) -> Mesh {
        let mut pos = Vec::new();
        let mut new_id = Vec::new();
        for (i, &p) in mesh.positions().iter().enumerate() {
            if i % 3 == 0 {
                pos.push([p[1], p[2], p[0]]);
            }
            new_id.push(pos.len() as u32);
            pos.push(p);
        }
        pos.extend([[5.0, -7.0, 2.0], [-3.0, 4.0, 9.0]]);
        let tris = mesh
            .triangles()
            .iter()
            .map(|t| t.map(|k| new_id[k as usize]))
            .collect();
        Mesh::new(pos, tris).unwrap()
    }

    #[test]
    fn order_is_the_reference_order() {
        let small = icosphere(2, 1.0);
        let big = icosphere(6, 1.0);
        assert!(
            big.num_triangles() > KEY_CHUNK,
            "several chunks of the key pass"
        );
        assert_same_order(&small, "icosphere(2)");
        assert_same_order(&big, "icosphere(6)");
        assert_same_order(&flipped(&big), "flipped icosphere(6)");
        assert_same_order(&shuffled(&big), "shuffled icosphere(6)");
        assert_same_order(&with_unused_vertices(&shuffled(&big)), "unused vertices");
        assert_same_order(&Mesh::new(vec![], vec![]).unwrap(), "empty");
        let tri = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert_same_order(
            &Mesh::new(tri.clone(), vec![[0, 1, 2]]).unwrap(),
            "one triangle",
        );
        // Repeated corners, and every vertex at one point (one cell: ties in mesh order).
        let corners = vec![[2, 2, 1], [0, 1, 0], [1, 1, 1], [2, 0, 2], [0, 2, 1]];
        assert_same_order(
            &Mesh::new(tri, corners.clone()).unwrap(),
            "repeated corners",
        );
        let point = vec![[0.5, 0.25, 1.0]; 3];
        let many: Vec<[u32; 3]> = (0..3000).map(|i| corners[i % 5]).collect();
        assert_same_order(&Mesh::new(point, many).unwrap(), "one point");
        if let Some(dir) = crate::test_util::shared_meshes_dir() {
            let bunny = crate::io::load(&dir.join("bun_zipper.ply")).unwrap().mesh;
            assert_same_order(&bunny, "bun_zipper.ply");
        }
    }
}
