//! Writing one view's chosen formats in one call, returning its `cameras.json` record.
//!
//! File names for a view with stem `STEM`: `STEM.npy` (depth), `STEM.png` (png16), `STEM.exr`,
//! `STEM_preview.png`, and `STEM_ids.npy` (triangle ids).

use std::fmt;
use std::path::Path;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::image::DepthImage;
use crate::output::cameras::ViewRecord;
use crate::output::exr::write_exr;
use crate::output::npy::{write_depth_npy, write_triangle_ids_npy};
use crate::output::png16::write_png16;
use crate::output::preview::write_preview;

/// An output format of a view's depth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OutputFormat {
    /// `(H, W)` float32 `.npy`, `inf` = miss.
    Npy,
    /// 16-bit grayscale PNG, `depth = value / scale + offset`, 0 = miss.
    Png16,
    /// Float32 OpenEXR, channel `Z`, `inf` = miss.
    Exr,
    /// Colourised 8-bit RGB PNG for viewing.
    Preview,
}

impl OutputFormat {
    pub const ALL: [OutputFormat; 4] = [
        OutputFormat::Npy,
        OutputFormat::Png16,
        OutputFormat::Exr,
        OutputFormat::Preview,
    ];

    pub fn name(self) -> &'static str {
        match self {
            OutputFormat::Npy => "npy",
            OutputFormat::Png16 => "png16",
            OutputFormat::Exr => "exr",
            OutputFormat::Preview => "preview",
        }
    }

    /// One format by name: `npy`, `png16`, `exr` or `preview`.
    pub fn from_name(s: &str) -> Result<OutputFormat> {
        OutputFormat::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                Error::arg(format!(
                    "unknown output format {s:?} (expected npy, png16, exr or preview)"
                ))
            })
    }

    /// A comma-separated list such as `"npy,png16,exr,preview"`, in the given order, repeats
    /// dropped. Blanks around names are ignored; an empty list is an error.
    pub fn parse(list: &str) -> Result<Vec<OutputFormat>> {
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim) {
            if name.is_empty() {
                return Err(Error::arg(format!(
                    "empty name in output format list {list:?} (expected e.g. \"npy,png16\")"
                )));
            }
            let f = OutputFormat::from_name(name)?;
            if !out.contains(&f) {
                out.push(f);
            }
        }
        Ok(out)
    }

    /// The file name this format gets for a view with stem `stem`.
    pub fn file_name(self, stem: &str) -> String {
        match self {
            OutputFormat::Npy => format!("{stem}.npy"),
            OutputFormat::Png16 => format!("{stem}.png"),
            OutputFormat::Exr => format!("{stem}.exr"),
            OutputFormat::Preview => format!("{stem}_preview.png"),
        }
    }
}

impl fmt::Display for OutputFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The triangle-id file name for a view with stem `stem`.
pub fn triangle_ids_file_name(stem: &str) -> String {
    format!("{stem}_ids.npy")
}

/// Writes `image` in each of `formats` (and its triangle ids as `STEM_ids.npy` when
/// `triangle_ids`) into the existing directory `dir`, each file atomically, and returns the
/// view's record for `cameras.json`, named `stem`.
///
/// `png_scale` fixes the png16 scale (offset 0) instead of fitting the view's depth range.
/// `image` must have been rendered with `camera` (same size).
pub fn write_view(
    dir: &Path,
    stem: &str,
    image: &DepthImage,
    camera: &Camera,
    formats: &[OutputFormat],
    png_scale: Option<f64>,
    triangle_ids: bool,
) -> Result<ViewRecord> {
    let n = image.width as usize * image.height as usize;
    if (image.width, image.height) != (camera.width, camera.height)
        || image.depth.len() != n
        || image.triangle_id.len() != n
    {
        return Err(Error::arg(format!(
            "view {stem:?}: image is {}x{} with {} depths and {} ids, camera is {}x{}",
            image.width,
            image.height,
            image.depth.len(),
            image.triangle_id.len(),
            camera.width,
            camera.height
        )));
    }
    if stem.is_empty() || stem.contains(['/', '\\']) {
        return Err(Error::arg(format!(
            "view stem {stem:?} must be a non-empty plain file name"
        )));
    }
    let mut record = ViewRecord::new(stem, *camera, image.kind);
    for &format in formats {
        let name = format.file_name(stem);
        let path = dir.join(&name);
        match format {
            OutputFormat::Npy => {
                write_depth_npy(&path, image)?;
                record.files.npy = Some(name);
            }
            OutputFormat::Png16 => {
                record.png16 = Some(write_png16(&path, image, png_scale)?);
                record.files.png16 = Some(name);
            }
            OutputFormat::Exr => {
                write_exr(&path, image)?;
                record.files.exr = Some(name);
            }
            OutputFormat::Preview => {
                write_preview(&path, image)?;
                record.files.preview = Some(name);
            }
        }
    }
    if triangle_ids {
        let name = triangle_ids_file_name(stem);
        write_triangle_ids_npy(&dir.join(&name), image)?;
        record.files.triangle_ids = Some(name);
    }
    Ok(record)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_formats() {
        use OutputFormat::*;
        assert_eq!(
            OutputFormat::parse("npy,png16,exr,preview").unwrap(),
            vec![Npy, Png16, Exr, Preview]
        );
        assert_eq!(
            OutputFormat::parse(" exr , npy,exr").unwrap(),
            vec![Exr, Npy]
        );
        let e = OutputFormat::parse("npy,tiff").unwrap_err().to_string();
        assert!(e.contains("\"tiff\"") && e.contains("png16"), "{e}");
        assert!(OutputFormat::parse("").is_err());
        assert!(OutputFormat::parse("npy,").is_err());
    }
}
