//! The resolve of `raster`: for every covered pixel of a tile, the depth of the shared
//! ray–triangle test ([`crate::intersect::PreparedRay`]) of the triangle that won the z-test,
//! so that wherever `raster` and `naive` see the same triangle the depth is identical bit for
//! bit.
//!
//! Per tile: the covered pixels are packed into a list (bit masks per row), then each is
//! tested with a copy of [`PreparedRay::new`] and [`PreparedRay::intersect`] specialised to
//! the ray's axis permutation (the same f32 operations in the same order; a ray whose edge
//! function rounds to exactly zero takes the shared code and its f64 fallback). The winners'
//! corners are random accesses into the mesh (a tile's winners come from all over its index
//! range): they are prefetched 8 and 16 pixels ahead, and reused while consecutive pixels
//! share their winner.
//!
//! Dead ends: the test as 8-lane arrays (auto-vectorised, the permutation by selects; also
//! 16 lanes on AVX-512) took more instructions than the scalar code, gathering and transposing
//! the nine corner coordinates eating the gain; and in cluster order, the winners' corners
//! read from the order's copy through a mesh-to-order map, so that a tile's reads are
//! coherent, was no faster, the prefetches already hiding the scattered reads; and the rays'
//! shear constants made a tile row at a time in lane loops (their three divisions
//! vectorised), with the covered pixels packed eight at a time from a table of set bits, gave
//! the same time.

use super::frame::Frame;
use super::vocab::TILE;
use crate::camera::{Ray, RayGrid};
use crate::geom::Vec3;
use crate::image::DepthKind;
use crate::intersect::PreparedRay;
use crate::mesh::Mesh;
use crate::methods::interface::hit_depth;
use crate::simd::prefetch;

/// The output image, written tile by tile from several threads.
pub struct ImageOut {
    pub depth: *mut f32,
    pub id: *mut i32,
    pub width: usize,
    pub height: usize,
}

// SAFETY: tiles are disjoint rectangles of the image and each tile is written by one task
// only (see `Raster::render`), so no two threads write the same element, and nothing reads
// the image until every task has finished.
unsafe impl Sync for ImageOut {}
unsafe impl Send for ImageOut {}

/// What the resolve needs besides the tile's z-buffer.
pub struct Resolve<'a> {
    pub frame: &'a Frame,
    pub mesh: &'a Mesh,
    pub rays: &'a RayGrid,
    pub depth: DepthKind,
    pub out: &'a ImageOut,
}

/// Resolves the tile `(u0, u1, v0, v1)` (pixels `u0..u1` by `v0..v1`) from its z-buffer (`key`, `id`,
/// [`TILE`]-wide rows): every pixel of the tile is written, misses as `inf` and -1. `list`
/// is scratch of `TILE * TILE` entries. Returns the number of covered pixels.
#[inline(always)]
pub fn resolve_tile_body(
    res: &Resolve,
    (u0, u1, v0, v1): (usize, usize, usize, usize),
    key: &[f64],
    id: &[u32],
    list: &mut [u16],
) -> u64 {
    let out = res.out;
    for v in v0..v1 {
        let i = v * out.width;
        // SAFETY: row v, columns u0..u1 of tile t, which only this task writes (see
        // `ImageOut`), inside the image (u1 <= width, v1 <= height).
        let (depth, ids) = unsafe {
            (
                std::slice::from_raw_parts_mut(out.depth.add(i + u0), u1 - u0),
                std::slice::from_raw_parts_mut(out.id.add(i + u0), u1 - u0),
            )
        };
        // A whole row as one constant-size copy (`fill` became a loop of 8-byte stores).
        if let (Ok(d), Ok(t)) = (
            <&mut [f32; TILE]>::try_from(&mut *depth),
            <&mut [i32; TILE]>::try_from(&mut *ids),
        ) {
            *d = [f32::INFINITY; TILE];
            *t = [-1; TILE];
        } else {
            depth.fill(f32::INFINITY);
            ids.fill(-1);
        }
    }
    // The covered pixels, packed: a bit mask per tile row (a vector compare), then its set
    // bits (a branch-free packing loop over all 1024 pixels was a fifth of the resolve).
    let mut n = 0;
    for (row, ids) in id[..TILE * TILE].chunks_exact(TILE).enumerate() {
        let mut mask = 0u32;
        for (i, &t) in ids.iter().enumerate() {
            mask |= ((t != u32::MAX) as u32) << i;
        }
        while mask != 0 {
            list[n] = (row * TILE) as u16 + mask.trailing_zeros() as u16;
            n += 1;
            mask &= mask - 1;
        }
    }
    let list = &list[..n];
    let tris = res.mesh.triangles();
    let pos = res.mesh.positions();
    let rays = res.rays;
    let mut covered = 0;
    let mut last = u32::MAX;
    let mut q = [Vec3::default(); 3];
    for (i, &local) in list.iter().enumerate() {
        // Prefetch the index triple 16 pixels ahead and the positions 8 pixels ahead. (Dead
        // end: once per run of pixels with the same winner, a compare and a branch a pixel,
        // which made the resolve slower.)
        if let Some(&ahead) = list.get(i + 16) {
            prefetch(tris.as_ptr().wrapping_add(id[ahead as usize] as usize));
        }
        if let Some(&ahead) = list.get(i + 8) {
            for &k in &tris[id[ahead as usize] as usize] {
                prefetch(pos.as_ptr().wrapping_add(k as usize));
            }
        }
        let local = local as usize;
        let (u, v) = (u0 + local % TILE, v0 + local / TILE);
        let tri = id[local];
        if tri != last {
            // Neighbouring pixels mostly share their winner.
            q = res.mesh.corners(tri as usize);
            last = tri;
        }
        let ray = rays.ray(u as u32, v as u32);
        let hit = intersect(&ray, q);
        // If the 3D test misses the triangle the 2D test chose (a tie on its edge), the
        // interpolated depth stands in — unless it is not a usable depth (coordinates near
        // f32's range overflow it): then a miss.
        let hit = hit.or_else(|| {
            let z = res.frame.z_of_key(key[local]) as f32;
            (z.is_finite() && z > 0.0).then_some(z)
        });
        let Some(t) = hit else { continue };
        covered += 1;
        let depth = hit_depth(res.depth, t, || rays.distance_per_z(u as u32, v as u32));
        let i = v * out.width + u;
        debug_assert!(u < out.width && v < out.height);
        // SAFETY: (u, v) lies in this task's tile (see `ImageOut`), inside the image.
        unsafe {
            *out.depth.add(i) = depth;
            *out.id.add(i) = tri as i32;
        }
    }
    covered
}

/// `PreparedRay::new(ray).intersect(q[0], q[1], q[2])`, bit for bit: the axis permutation
/// chosen by the ray is dispatched to a copy of the test with constant axes (neighbouring
/// pixels share it, so the branch predicts), which keeps every value in registers; a ray
/// whose edge function rounds to exactly zero takes the shared code (its f64 fallback).
#[inline(always)]
fn intersect(ray: &Ray, q: [Vec3; 3]) -> Option<f32> {
    let d = ray.dir;
    let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
    // `PreparedRay::new`: kz the largest axis, (kx, ky) the next two, swapped when
    // d[kz] < 0 (keeping the sheared frame right-handed).
    let t = if ax > ay && ax > az {
        if d.x < 0.0 {
            sheared::<2, 1, 0>(ray, q)
        } else {
            sheared::<1, 2, 0>(ray, q)
        }
    } else if ay > az {
        if d.y < 0.0 {
            sheared::<0, 2, 1>(ray, q)
        } else {
            sheared::<2, 0, 1>(ray, q)
        }
    } else if d.z < 0.0 {
        sheared::<1, 0, 2>(ray, q)
    } else {
        sheared::<0, 1, 2>(ray, q)
    };
    match t {
        Sheared::Hit(t) => Some(t),
        Sheared::Miss => None,
        Sheared::Fallback => PreparedRay::new(ray).intersect(q[0], q[1], q[2]),
    }
}

enum Sheared {
    Hit(f32),
    Miss,
    /// An edge function is exactly zero in f32: decided by the shared test.
    Fallback,
}

/// [`PreparedRay::new`] and [`PreparedRay::intersect`] for the permutation `(KX, KY, KZ)`:
/// the same f32 operations in the same order.
#[inline(always)]
fn sheared<const KX: usize, const KY: usize, const KZ: usize>(ray: &Ray, q: [Vec3; 3]) -> Sheared {
    let d = ray.dir.to_array();
    let dz = d[KZ];
    let (sx, sy, sz) = (d[KX] / dz, d[KY] / dz, 1.0 / dz);
    let a = (q[0] - ray.origin).to_array();
    let b = (q[1] - ray.origin).to_array();
    let c = (q[2] - ray.origin).to_array();
    let (az, bz, cz) = (a[KZ], b[KZ], c[KZ]);
    let ax = a[KX] - sx * az;
    let ay = a[KY] - sy * az;
    let bx = b[KX] - sx * bz;
    let by = b[KY] - sy * bz;
    let cx = c[KX] - sx * cz;
    let cy = c[KY] - sy * cz;
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        return Sheared::Fallback;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return Sheared::Miss;
    }
    let det = u + v + w;
    if det == 0.0 {
        return Sheared::Miss;
    }
    let t = (u * az + v * bz + w * cz) * sz / det;
    if t > 0.0 && t.is_finite() {
        Sheared::Hit(t)
    } else {
        Sheared::Miss
    }
}
