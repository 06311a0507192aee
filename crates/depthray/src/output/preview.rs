//! Colourised 8-bit RGB preview PNG of depth, for people: viridis, near = bright, misses black.
//!
//! The view's finite depth range `[dmin, dmax]` maps onto viridis with `dmin` (near) at the
//! bright yellow end and `dmax` (far) at the dark purple end; misses are pure black, which
//! viridis never produces, so silhouettes stay visible against far surfaces. (Inferno and magma
//! were passed over for that reason: their dark end is near-black, like a miss.) A flat view is
//! drawn all bright. Not for measurement: use the npy, png16 or exr outputs.

use std::io;
use std::path::Path;

use crate::error::Result;
use crate::image::DepthImage;
use crate::output::atomic::write_atomic;

/// matplotlib's viridis sampled at 33 evenly spaced points (`viridis(i / 32)`, sRGB, rounded),
/// from dark (0) to bright (32); interpolated linearly between them.
const VIRIDIS: [[u8; 3]; 33] = [
    [68, 1, 84],
    [71, 13, 96],
    [72, 24, 106],
    [72, 35, 116],
    [71, 45, 123],
    [69, 55, 129],
    [66, 64, 134],
    [62, 73, 137],
    [59, 82, 139],
    [55, 91, 141],
    [51, 99, 141],
    [47, 107, 142],
    [44, 114, 142],
    [41, 122, 142],
    [38, 130, 142],
    [35, 137, 142],
    [33, 145, 140],
    [31, 152, 139],
    [31, 160, 136],
    [34, 167, 133],
    [40, 174, 128],
    [50, 182, 122],
    [63, 188, 115],
    [78, 195, 107],
    [94, 201, 98],
    [112, 207, 87],
    [132, 212, 75],
    [152, 216, 62],
    [173, 220, 48],
    [194, 223, 35],
    [216, 226, 25],
    [236, 229, 27],
    [253, 231, 37],
];

/// Viridis at `t` in `[0, 1]` (0 dark, 1 bright); `t` is clamped.
pub fn viridis(t: f64) -> [u8; 3] {
    let x = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|c| (a[c] as f64 + (b[c] as f64 - a[c] as f64) * f).round() as u8)
}

/// The preview's RGB bytes, row-major: near bright, far dark, misses black.
pub fn preview_rgb(image: &DepthImage) -> Vec<u8> {
    let (lo, hi) = image
        .depth_range()
        .map_or((0.0, 0.0), |(a, b)| (a as f64, b as f64));
    let span = hi - lo;
    image
        .depth
        .iter()
        .flat_map(|&d| {
            if !d.is_finite() {
                [0, 0, 0]
            } else if span > 0.0 {
                viridis(1.0 - (d as f64 - lo) / span)
            } else {
                viridis(1.0)
            }
        })
        .collect()
}

/// Writes the colourised preview of `image` to `path` as an 8-bit RGB PNG, atomically.
pub fn write_preview(path: &Path, image: &DepthImage) -> Result<()> {
    let rgb = preview_rgb(image);
    write_atomic(path, |w| {
        let mut e = png::Encoder::new(w, image.width, image.height);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        let mut writer = e.write_header().map_err(io::Error::other)?;
        writer.write_image_data(&rgb).map_err(io::Error::other)?;
        writer.finish().map_err(io::Error::other)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn luma(c: [u8; 3]) -> f64 {
        0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
    }

    #[test]
    fn viridis_ends_and_monotone_luma() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[32]);
        assert_eq!(viridis(2.0), VIRIDIS[32]);
        let mut last = -1.0;
        for i in 0..=256 {
            let l = luma(viridis(i as f64 / 256.0));
            assert!(l >= last - 0.5, "luma must not fall: {l} < {last} at {i}");
            last = l;
        }
    }
}
