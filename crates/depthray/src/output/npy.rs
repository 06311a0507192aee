//! NumPy `.npy` (format version 1.0) writer and reader for little-endian `f32` / `i32` C-order arrays.
//!
//! Layout, per the NumPy format spec (`numpy.lib.format`): the magic `\x93NUMPY`, version bytes
//! `1 0`, a little-endian `u16` header length, then an ASCII Python dict literal
//! `{'descr': '<f4', 'fortran_order': False, 'shape': (H, W), }` padded with spaces and ended by
//! `\n` so that the data starts at a multiple of 64 bytes, then the raw little-endian data.
//!
//! The header is byte-for-byte what `numpy.save` writes (checked against NumPy 2.4), including
//! the spare spaces NumPy adds after the dict so the first axis can later grow in place:
//! `21 - len(repr(shape[0]))` of them for a non-empty shape.
//!
//! Shapes: `(H, W)` for one view's depth or triangle ids, `(V, H, W)` for a stack of views.

use std::io::{self, Write};
use std::path::Path;

use crate::error::{Error, Result};
use crate::image::DepthImage;
use crate::output::atomic::write_atomic;

const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// The data offset is a multiple of this (`numpy.lib.format.ARRAY_ALIGN`).
const ARRAY_ALIGN: usize = 64;
/// `numpy.lib.format.GROWTH_AXIS_MAX_DIGITS`: spare room for the growth axis in the header.
const GROWTH_AXIS_MAX_DIGITS: usize = 21;

/// An element type that `.npy` files here can hold: 4-byte little-endian scalars.
pub trait NpyElement: Copy {
    /// The NumPy dtype string, e.g. `<f4`.
    const DESCR: &'static str;
    fn to_le(self) -> [u8; 4];
    fn from_le(b: [u8; 4]) -> Self;
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn to_le(self) -> [u8; 4] {
        self.to_le_bytes()
    }
    fn from_le(b: [u8; 4]) -> Self {
        f32::from_le_bytes(b)
    }
}

impl NpyElement for i32 {
    const DESCR: &'static str = "<i4";
    fn to_le(self) -> [u8; 4] {
        self.to_le_bytes()
    }
    fn from_le(b: [u8; 4]) -> Self {
        i32::from_le_bytes(b)
    }
}

/// The shape as Python's `repr` of a tuple: `()`, `(5,)`, `(2, 3)`.
fn shape_repr(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// The complete header (magic through the final `\n`) for a C-order array, exactly as
/// `numpy.save` writes it. Its length is a multiple of 64.
pub fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let mut dict = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}",
        shape_repr(shape)
    );
    if let Some(first) = shape.first() {
        let spare = GROWTH_AXIS_MAX_DIGITS.saturating_sub(first.to_string().len());
        dict.push_str(&" ".repeat(spare));
    }
    // As numpy's `_wrap_header`: padlen is in 1..=64, never 0, so an already aligned header still
    // gets a full 64 bytes of padding.
    let hlen = dict.len() + 1; // + '\n'
    let padlen = ARRAY_ALIGN - (MAGIC.len() + 2 + 2 + hlen) % ARRAY_ALIGN;
    let total_hlen = hlen + padlen;
    // A dict this long would need format 2.0; no image shape comes near (it needs ~5000 axes).
    assert!(
        total_hlen <= u16::MAX as usize,
        "npy header too long for format 1.0"
    );
    let mut out = Vec::with_capacity(10 + total_hlen);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(total_hlen as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(out.len() + padlen, b' ');
    out.push(b'\n');
    out
}

/// Writes the array body in little-endian order, in chunks so no full copy is made.
fn write_le_data<T: NpyElement>(w: &mut impl Write, data: &[T]) -> io::Result<()> {
    let mut buf = Vec::with_capacity(4 * data.len().min(1 << 14));
    for chunk in data.chunks(1 << 14) {
        buf.clear();
        buf.extend(chunk.iter().flat_map(|v| v.to_le()));
        w.write_all(&buf)?;
    }
    Ok(())
}

/// Checks that `shape` describes exactly `len` elements.
fn check_shape(path: &Path, shape: &[usize], len: usize) -> Result<()> {
    let n = shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
    if n != Some(len) {
        return Err(Error::output(
            path,
            format!(
                "npy shape {} does not match {len} elements",
                shape_repr(shape)
            ),
        ));
    }
    Ok(())
}

/// Writes a C-order array of `shape` to `path` as `.npy`, atomically.
pub fn write_npy<T: NpyElement>(path: &Path, shape: &[usize], data: &[T]) -> Result<()> {
    check_shape(path, shape, data.len())?;
    write_atomic(path, |w| {
        w.write_all(&npy_header(T::DESCR, shape))?;
        write_le_data(w, data)
    })
}

/// Writes one view's depth as an `(H, W)` `float32` array (`inf` = miss).
pub fn write_depth_npy(path: &Path, image: &DepthImage) -> Result<()> {
    write_npy(
        path,
        &[image.height as usize, image.width as usize],
        &image.depth,
    )
}

/// Writes one view's triangle ids as an `(H, W)` `int32` array (`-1` = miss).
pub fn write_triangle_ids_npy(path: &Path, image: &DepthImage) -> Result<()> {
    write_npy(
        path,
        &[image.height as usize, image.width as usize],
        &image.triangle_id,
    )
}

/// Writes the depths of several views of one size as a `(V, H, W)` `float32` stack, streaming
/// each view's data (no concatenated copy).
pub fn write_depth_stack_npy(path: &Path, images: &[&DepthImage]) -> Result<()> {
    let (h, w) = match images.first() {
        Some(im) => (im.height, im.width),
        None => (0, 0),
    };
    if let Some(bad) = images.iter().find(|im| (im.height, im.width) != (h, w)) {
        return Err(Error::output(
            path,
            format!(
                "views differ in size ({w}x{h} and {}x{}): cannot stack",
                bad.width, bad.height
            ),
        ));
    }
    let shape = [images.len(), h as usize, w as usize];
    for im in images {
        check_shape(path, &shape[1..], im.depth.len())?;
    }
    write_atomic(path, |out| {
        out.write_all(&npy_header(f32::DESCR, &shape))?;
        images
            .iter()
            .try_for_each(|im| write_le_data(out, &im.depth))
    })
}

/// An array read back from a `.npy` file.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray<T> {
    pub shape: Vec<usize>,
    /// C order.
    pub data: Vec<T>,
}

/// The value after `'key':` in a header dict, up to the next top-level `,` or `}`.
fn dict_value<'a>(dict: &'a str, key: &str) -> Option<&'a str> {
    let start = dict.find(&format!("'{key}':"))? + key.len() + 3;
    let rest = &dict[start..];
    let mut depth = 0i32;
    for (i, c) in rest.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' | '}' if depth == 0 => return Some(rest[..i].trim()),
            _ => {}
        }
    }
    None
}

/// Parses the header dict; returns (descr, fortran_order, shape).
fn parse_header_dict(dict: &str) -> std::result::Result<(String, bool, Vec<usize>), String> {
    let descr = dict_value(dict, "descr").ok_or("header has no 'descr'")?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"').to_string();
    let fortran = match dict_value(dict, "fortran_order").ok_or("header has no 'fortran_order'")? {
        "False" => false,
        "True" => true,
        other => return Err(format!("bad fortran_order {other:?}")),
    };
    let shape_s = dict_value(dict, "shape").ok_or("header has no 'shape'")?;
    let inner = shape_s
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("bad shape {shape_s:?}"))?;
    let shape = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("bad shape {shape_s:?}"))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok((descr, fortran, shape))
}

/// Parses `.npy` bytes holding a little-endian C-order array of `T` (format 1.0, 2.0 or 3.0).
pub fn parse_npy<T: NpyElement>(bytes: &[u8]) -> std::result::Result<NpyArray<T>, String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not a .npy file (bad magic)".into());
    }
    let (hlen, hstart) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy version {v}.{}", bytes[7])),
    };
    let dict = bytes
        .get(hstart..hstart + hlen)
        .ok_or("truncated header")
        .and_then(|h| std::str::from_utf8(h).map_err(|_| "header is not text"))?;
    let (descr, fortran, shape) = parse_header_dict(dict)?;
    if descr != T::DESCR {
        return Err(format!("dtype {descr:?}, expected {:?}", T::DESCR));
    }
    if fortran {
        return Err("Fortran-order arrays are not supported".into());
    }
    let n = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or("shape overflows")?;
    let body = &bytes[hstart + hlen..];
    if body.len() != 4 * n {
        return Err(format!(
            "data is {} bytes, shape {} needs {}",
            body.len(),
            shape_repr(&shape),
            4 * n
        ));
    }
    let data = body
        .chunks_exact(4)
        .map(|c| T::from_le([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(NpyArray { shape, data })
}

/// Reads a `.npy` file of little-endian C-order `T`.
pub fn read_npy<T: NpyElement>(path: &Path) -> Result<NpyArray<T>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_npy(&bytes).map_err(|m| Error::parse(path, None, m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_repr_is_python_tuple() {
        assert_eq!(shape_repr(&[]), "()");
        assert_eq!(shape_repr(&[5]), "(5,)");
        assert_eq!(shape_repr(&[2, 3, 4]), "(2, 3, 4)");
    }

    #[test]
    fn header_parse_round_trip() {
        for shape in [vec![], vec![7], vec![3, 480, 640]] {
            let h = npy_header("<i4", &shape);
            assert_eq!(h.len() % 64, 0);
            assert!(
                parse_npy::<i32>(&h).is_err(),
                "header without data must not parse"
            );
            let mut bytes = h.clone();
            let n: usize = shape.iter().product();
            bytes.extend((0..n as i32).flat_map(|v| v.to_le_bytes()));
            let back = parse_npy::<i32>(&bytes).unwrap();
            assert_eq!(back.shape, shape);
            assert_eq!(back.data, (0..n as i32).collect::<Vec<_>>());
            assert!(parse_npy::<f32>(&bytes).is_err(), "dtype must be checked");
        }
    }
}
