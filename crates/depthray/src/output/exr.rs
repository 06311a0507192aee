//! OpenEXR writer: one `FLOAT` channel `Z`, uncompressed scanlines, misses stored as `+inf`.
//!
//! Decision: a small hand-written writer, not the `exr` crate. What depthray writes is the
//! simplest file OpenEXR defines — single part, scanline, one 32-bit float channel, no
//! compression — about 80 lines here, whereas `exr` and its dependency tree (half, zune-inflate,
//! multiversion, zerocopy, ...) would be compiled by every build of the core on 2-core
//! machines. The file is checked against the independent `exr` crate, a dev-dependency only, in
//! `tests/output_roundtrip.rs`. Uncompressed costs 4 bytes per pixel plus 12 per row, the same
//! as `.npy`; ZIP compression (zlib over predicted, byte-interleaved 16-row blocks) is the
//! natural next step if files must shrink, as `flate2` is already a dependency.
//!
//! Layout (OpenEXR "Technical Introduction", "File Layout"): magic `20000630` and version 2
//! with no flags; the header as `name\0 type\0 size value` attributes — the eight required ones,
//! in alphabetical order as the reference library writes them — ended by a `0` byte; the offset
//! table (one absolute `u64` file offset per chunk); then one chunk per scanline: `i32 y`,
//! `i32 byte count`, `width` little-endian `f32`s. Rows run top to bottom (`INCREASING_Y`), the
//! same order as the depth image.

use std::io::{self, Write};
use std::path::Path;

use crate::error::{Error, Result};
use crate::image::DepthImage;
use crate::output::atomic::write_atomic;

const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];
/// Version 2, single-part scanline file, no flags (not tiled, short names, no deep data).
const VERSION: [u8; 4] = [2, 0, 0, 0];
/// OpenEXR's pixel type FLOAT (32-bit IEEE).
const PIXEL_TYPE_FLOAT: i32 = 2;
/// The OpenEXR channel name for depth.
pub const DEPTH_CHANNEL: &str = "Z";

fn attribute(out: &mut Vec<u8>, name: &str, type_name: &str, value: &[u8]) {
    out.extend_from_slice(name.as_bytes());
    out.push(0);
    out.extend_from_slice(type_name.as_bytes());
    out.push(0);
    out.extend_from_slice(&(value.len() as i32).to_le_bytes());
    out.extend_from_slice(value);
}

fn le_bytes<const N: usize>(values: [i32; N]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Magic, version and header of a `width x height` single-channel float image, ending with the
/// header's terminating `0` byte.
fn header(width: u32, height: u32) -> Vec<u8> {
    let mut h = Vec::with_capacity(400);
    h.extend_from_slice(&MAGIC);
    h.extend_from_slice(&VERSION);

    // chlist: name\0, pixel type, pLinear, 3 reserved bytes, x/y sampling; then a 0 byte.
    let mut chlist = Vec::new();
    chlist.extend_from_slice(DEPTH_CHANNEL.as_bytes());
    chlist.push(0);
    chlist.extend_from_slice(&PIXEL_TYPE_FLOAT.to_le_bytes());
    chlist.extend_from_slice(&[0, 0, 0, 0]);
    chlist.extend_from_slice(&le_bytes([1, 1]));
    chlist.push(0);

    let window = le_bytes([0, 0, width as i32 - 1, height as i32 - 1]);
    attribute(&mut h, "channels", "chlist", &chlist);
    attribute(&mut h, "compression", "compression", &[0]); // NO_COMPRESSION
    attribute(&mut h, "dataWindow", "box2i", &window);
    attribute(&mut h, "displayWindow", "box2i", &window);
    attribute(&mut h, "lineOrder", "lineOrder", &[0]); // INCREASING_Y
    attribute(&mut h, "pixelAspectRatio", "float", &1f32.to_le_bytes());
    attribute(&mut h, "screenWindowCenter", "v2f", &[0u8; 8]);
    attribute(&mut h, "screenWindowWidth", "float", &1f32.to_le_bytes());
    h.push(0);
    h
}

/// Encodes a row-major `width x height` float image (`+inf` and all other values kept as is).
fn encode(w: &mut impl Write, width: u32, height: u32, depth: &[f32]) -> io::Result<()> {
    let header = header(width, height);
    let row_bytes = 4 * width as usize;
    let chunk_len = 8 + row_bytes;
    let table_end = header.len() + 8 * height as usize;
    w.write_all(&header)?;
    for y in 0..height as usize {
        w.write_all(&((table_end + y * chunk_len) as u64).to_le_bytes())?;
    }
    let mut chunk = Vec::with_capacity(chunk_len);
    for (y, row) in depth.chunks_exact(width as usize).enumerate() {
        chunk.clear();
        chunk.extend_from_slice(&(y as i32).to_le_bytes());
        chunk.extend_from_slice(&(row_bytes as i32).to_le_bytes());
        chunk.extend(row.iter().flat_map(|v| v.to_le_bytes()));
        w.write_all(&chunk)?;
    }
    Ok(())
}

/// Writes `image`'s depth to `path` as a single-channel (`Z`) float32 OpenEXR, atomically.
/// Misses stay `+inf`.
pub fn write_exr(path: &Path, image: &DepthImage) -> Result<()> {
    let n = image.width as usize * image.height as usize;
    if image.depth.len() != n || n == 0 {
        return Err(Error::output(
            path,
            format!(
                "depth has {} values for a {}x{} image (need a non-empty, matching image)",
                image.depth.len(),
                image.width,
                image.height
            ),
        ));
    }
    write_atomic(path, |w| encode(w, image.width, image.height, &image.depth))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_starts_with_magic_and_ends_with_zero() {
        let h = header(3, 2);
        assert_eq!(&h[..8], &[0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0]);
        assert_eq!(*h.last().unwrap(), 0);
        let mut out = Vec::new();
        encode(&mut out, 3, 2, &[1.0; 6]).unwrap();
        assert_eq!(out.len(), h.len() + 2 * 8 + 2 * (8 + 12));
    }
}
