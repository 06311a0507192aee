//! Mesh loaders: OFF, PLY, OBJ, STL, each optionally gzip-compressed. They produce only [`Mesh`].

use std::path::Path;

use crate::error::Result;
use crate::mesh::Mesh;

/// A supported mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Off,
    Ply,
    Obj,
    Stl,
}

/// What a loader fixed or dropped on the way; never silent.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadReport {
    /// Format detected (from the extension, the `.gz` stripped).
    pub format: Option<Format>,
    /// The file was gzip-compressed.
    pub gzipped: bool,
    /// Polygons with more than three corners that were fan-triangulated.
    pub polygons_triangulated: usize,
    /// Faces dropped because they had fewer than three corners.
    pub faces_dropped: usize,
    /// Human-readable notes on anything else that was fixed.
    pub notes: Vec<String>,
}

/// A loaded mesh with its report.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub mesh: Mesh,
    pub report: LoadReport,
}

/// Loads a mesh file; the format comes from the extension (`.off`, `.ply`, `.obj`, `.stl`, each
/// optionally followed by `.gz`).
pub fn load(path: &Path) -> Result<Loaded> {
    let _ = path;
    unimplemented!("io::load is being written")
}
