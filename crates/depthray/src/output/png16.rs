//! 16-bit grayscale PNG of depth: `depth = value / scale + offset`, value 0 = miss.
//!
//! Encoding: `value = round((depth - offset) * scale)`, clamped to `1..=65535` for hits (the
//! clamped pixels are counted), `0` for a miss (any non-finite depth).
//!
//! - Fitted (no fixed scale): the view's finite range `[dmin, dmax]` fills `1..=65535`:
//!   `scale = 65534 / (dmax - dmin)`, `offset = dmin - 1 / scale`, so `dmin -> 1` and
//!   `dmax -> 65535`. A flat view (`dmax == dmin`) uses `scale = 1`, `offset = dmin - 1`; a view
//!   with no hits `scale = 1`, `offset = 0`. Nothing is clamped.
//! - Fixed scale (e.g. `1000` for millimetres of a metre-unit mesh): `offset = 0`, one encoding
//!   for every view, depths outside `[1, 65535] / scale` clamped.
//!
//! The [`PngEncoding`] goes to `cameras.json`; it is also stored in the PNG itself as `tEXt`
//! chunks `depthray:scale`, `depthray:offset` and `depthray:decode`, so a lone file stays
//! decodable.

use std::io;
use std::path::Path;

use crate::error::{Error, Result};
use crate::image::DepthImage;
use crate::output::atomic::write_atomic;

/// How a 16-bit PNG's values map back to depth: `depth = value / scale + offset`, 0 = miss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PngEncoding {
    pub scale: f64,
    pub offset: f64,
    /// Hit pixels whose value fell outside `1..=65535` and was clamped (always 0 when fitted).
    pub clamped: u64,
}

impl PngEncoding {
    /// The depth a stored value stands for; `None` for a miss (value 0).
    pub fn decode(&self, value: u16) -> Option<f64> {
        (value != 0).then(|| value as f64 / self.scale + self.offset)
    }
}

/// A fixed png16 scale must be finite and positive.
pub fn check_fixed_scale(s: f64) -> Result<()> {
    if s.is_finite() && s > 0.0 {
        Ok(())
    } else {
        Err(Error::arg(format!(
            "png16 scale must be finite and > 0, got {s}"
        )))
    }
}

/// Chooses `(scale, offset)` for a view with finite depth range `range`: fitted to it, or
/// `fixed_scale` with offset 0.
fn choose_scale(range: Option<(f32, f32)>, fixed_scale: Option<f64>) -> Result<(f64, f64)> {
    if let Some(s) = fixed_scale {
        check_fixed_scale(s)?;
        return Ok((s, 0.0));
    }
    Ok(match range.map(|(lo, hi)| (lo as f64, hi as f64)) {
        None => (1.0, 0.0),
        Some((lo, hi)) if hi == lo => (1.0, lo - 1.0),
        Some((lo, hi)) => {
            let scale = 65534.0 / (hi - lo);
            (scale, lo - 1.0 / scale)
        }
    })
}

/// Encodes `image`'s depth into 16-bit values (row-major) and the encoding that decodes them.
pub fn encode_png16(
    image: &DepthImage,
    fixed_scale: Option<f64>,
) -> Result<(Vec<u16>, PngEncoding)> {
    let (scale, offset) = choose_scale(image.depth_range(), fixed_scale)?;
    let mut clamped = 0u64;
    let values = image
        .depth
        .iter()
        .map(|&d| {
            if !d.is_finite() {
                return 0;
            }
            let v = ((d as f64 - offset) * scale).round();
            if (1.0..=65535.0).contains(&v) {
                v as u16
            } else {
                clamped += 1;
                if v < 1.0 {
                    1
                } else {
                    65535
                }
            }
        })
        .collect();
    Ok((
        values,
        PngEncoding {
            scale,
            offset,
            clamped,
        },
    ))
}

/// Writes `image`'s depth as a 16-bit grayscale PNG at `path`, atomically, and returns its
/// encoding. `fixed_scale = None` fits the view's depth range (see the module docs).
pub fn write_png16(
    path: &Path,
    image: &DepthImage,
    fixed_scale: Option<f64>,
) -> Result<PngEncoding> {
    let (values, enc) = encode_png16(image, fixed_scale)?;
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    write_atomic(path, |w| {
        let mut e = png::Encoder::new(w, image.width, image.height);
        e.set_color(png::ColorType::Grayscale);
        e.set_depth(png::BitDepth::Sixteen);
        let text = [
            ("depthray:scale", format!("{:?}", enc.scale)),
            ("depthray:offset", format!("{:?}", enc.offset)),
            (
                "depthray:decode",
                "depth = value / scale + offset; 0 = miss".to_string(),
            ),
        ];
        for (k, v) in text {
            e.add_text_chunk(k.to_string(), v)
                .map_err(io::Error::other)?;
        }
        let mut writer = e.write_header().map_err(io::Error::other)?;
        writer.write_image_data(&bytes).map_err(io::Error::other)?;
        writer.finish().map_err(io::Error::other)
    })?;
    Ok(enc)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::DepthKind;

    fn encode(depth: &[f32], fixed_scale: Option<f64>) -> Result<(Vec<u16>, PngEncoding)> {
        let mut im = DepthImage::empty(depth.len() as u32, 1, DepthKind::Z);
        im.depth.copy_from_slice(depth);
        encode_png16(&im, fixed_scale)
    }

    #[test]
    fn fitted_range_maps_ends_to_1_and_65535() {
        let (v, e) = encode(&[2.0, 3.0, f32::INFINITY, 2.5], None).unwrap();
        assert_eq!(v, vec![1, 65535, 0, 32768]);
        assert_eq!(e.clamped, 0);
        assert!((e.decode(1).unwrap() - 2.0).abs() < 1e-12);
        assert!((e.decode(65535).unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(e.decode(0), None);
    }

    #[test]
    fn flat_and_empty_views() {
        let (v, e) = encode(&[4.0, 4.0], None).unwrap();
        assert_eq!((v, e.scale, e.offset), (vec![1, 1], 1.0, 3.0));
        let (v, e) = encode(&[f32::INFINITY], None).unwrap();
        assert_eq!((v, e.scale, e.offset), (vec![0], 1.0, 0.0));
    }

    #[test]
    fn fixed_scale_clamps_and_counts() {
        let (v, e) = encode(&[0.0001, 1.5, 70.0, f32::INFINITY], Some(1000.0)).unwrap();
        assert_eq!(v, vec![1, 1500, 65535, 0]);
        assert_eq!((e.offset, e.clamped), (0.0, 2));
        assert!(encode(&[1.0], Some(0.0)).is_err());
        assert!(encode(&[1.0], Some(f64::NAN)).is_err());
    }
}
