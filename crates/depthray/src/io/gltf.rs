//! glTF 2.0 loader (`.gltf` with its buffers, `.glb`), through the `gltf` crate: the default
//! scene's node hierarchy, each node's world transform (parent times local), and the triangle
//! primitives of each node's mesh. One [`Mesh`] per glTF mesh (its primitives concatenated),
//! shared by every node that uses it.
//!
//! Buffers come from the GLB's binary chunk, `data:` URIs (base64) or files beside the
//! `.gltf`. Every accessor read is checked against its buffer view and buffer first, so a
//! truncated or short buffer is an error naming the file and the accessor, never a panic.
//! Sparse accessors (with or without a base view) are read with their substitutions, whose
//! indices are checked to increase and stay in range first.
//! Errors also name the node for a non-finite or singular transform and the mesh for
//! non-triangle primitives. Materials, textures, skins and morph targets are ignored.

use std::path::Path;
use std::sync::Arc;

use base64::Engine;

use super::LoadReport;
use crate::error::{Error, Result};
use crate::instances::{Instance, Transform};
use crate::mesh::Mesh;

/// A glTF node's instance: its name (or `node N`) and the instance.
pub(crate) type NamedInstance = (String, Instance);

/// The instances of a glTF file: one per node with a mesh, in depth-first scene order.
pub(crate) fn parse_scene(
    path: &Path,
    data: &[u8],
    report: &mut LoadReport,
) -> Result<Vec<NamedInstance>> {
    let fail = |m: String| Error::parse(path, None, m);
    let gltf = gltf::Gltf::from_slice(data).map_err(|e| fail(format!("not valid glTF: {e}")))?;
    let buffers = gltf
        .buffers()
        .map(|b| buffer_data(path, &gltf, &b))
        .collect::<Result<Vec<_>>>()?;
    let mut meshes: Vec<Option<Arc<Mesh>>> = vec![None; gltf.meshes().len()];
    let roots: Vec<gltf::Node> = match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            report
                .notes
                .push("no scene: every root node was loaded".into());
            let mut child = vec![false; gltf.nodes().len()];
            for n in gltf.nodes() {
                for c in n.children() {
                    child[c.index()] = true;
                }
            }
            gltf.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    let mut out = Vec::new();
    let mut stack: Vec<(gltf::Node, Transform, usize)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, Transform::IDENTITY, 0))
        .collect();
    while let Some((node, parent, depth)) = stack.pop() {
        let name = match node.name() {
            Some(n) => format!("node {} ({n:?})", node.index()),
            None => format!("node {}", node.index()),
        };
        if depth > 256 {
            return Err(fail(format!(
                "{name}: the node hierarchy is deeper than 256"
            )));
        }
        let local = node_transform(&node).map_err(|e| fail(format!("{name}: {e}")))?;
        let world = parent.then(&local);
        Transform::new(world.0).map_err(|e| fail(format!("{name}: its world transform: {e}")))?;
        if let Some(mesh) = node.mesh() {
            let k = mesh.index();
            if meshes[k].is_none() {
                meshes[k] = Some(Arc::new(read_mesh(path, &mesh, &buffers, report)?));
            }
            out.push((
                name,
                Instance {
                    mesh: meshes[k].clone().expect("just read"),
                    world_from_mesh: world,
                },
            ));
        }
        for c in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((c, world, depth + 1));
        }
    }
    if out.iter().all(|(_, i)| i.mesh.is_empty()) {
        return Err(fail(
            "no triangles: no node of the scene has a triangle mesh".into(),
        ));
    }
    Ok(out)
}

/// A node's local transform, row-major, checked to be finite (`gltf` gives it column-major).
fn node_transform(node: &gltf::Node) -> std::result::Result<Transform, String> {
    let c = node.transform().matrix();
    let mut m = [[0.0f64; 4]; 4];
    for (j, col) in c.iter().enumerate() {
        for (i, v) in col.iter().enumerate() {
            m[i][j] = *v as f64;
        }
    }
    if !m.iter().flatten().all(|v| v.is_finite()) {
        return Err(format!("its transform has a non-finite entry: {m:?}"));
    }
    // A local transform may be anything finite; the product is checked for singularity.
    m[3] = [0.0, 0.0, 0.0, 1.0];
    Ok(Transform(m))
}

/// The bytes of one buffer, at least as long as it declares.
fn buffer_data(path: &Path, gltf: &gltf::Gltf, b: &gltf::Buffer) -> Result<Vec<u8>> {
    let what = format!("buffer {}", b.index());
    let fail = |m: String| Error::parse(path, None, format!("{what}: {m}"));
    let data = match b.source() {
        gltf::buffer::Source::Bin => gltf
            .blob
            .clone()
            .ok_or_else(|| fail("the GLB has no binary chunk".into()))?,
        gltf::buffer::Source::Uri(uri) => {
            if let Some(rest) = uri.strip_prefix("data:") {
                let (_, b64) = rest
                    .split_once(";base64,")
                    .ok_or_else(|| fail("a data URI that is not base64".into()))?;
                base64::engine::general_purpose::STANDARD
                    .decode(b64)
                    .map_err(|e| fail(format!("bad base64 data: {e}")))?
            } else {
                let file = path.parent().unwrap_or(Path::new(".")).join(uri);
                std::fs::read(&file)
                    .map_err(|e| fail(format!("cannot read its file {}: {e}", file.display())))?
            }
        }
    };
    if data.len() < b.length() {
        return Err(fail(format!(
            "truncated: {} bytes, {} declared",
            data.len(),
            b.length()
        )));
    }
    Ok(data)
}

/// Checks that every element of `a` lies inside its buffer view and buffer, and for a sparse
/// accessor its substitutions too (see [`check_sparse`]).
fn check_accessor(path: &Path, a: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<()> {
    let fail = |m: String| Error::parse(path, None, format!("accessor {}: {m}", a.index()));
    let elem = a.size();
    match (a.view(), a.sparse()) {
        (Some(view), _) => check_range(&fail, &view, a.offset(), a.count(), elem, buffers, "")?,
        // A sparse accessor without a view starts from zeros.
        (None, Some(_)) => {}
        (None, None) => return Err(fail("has no buffer view".into())),
    }
    if let Some(sparse) = a.sparse() {
        check_sparse(&fail, a.count(), &sparse, elem, buffers)?;
    }
    Ok(())
}

/// Checks that `count` elements of `elem` bytes from `offset` in `view` (at the view's stride)
/// lie inside the view and the view inside its buffer; `what` names the array in errors.
fn check_range(
    fail: &impl Fn(String) -> Error,
    view: &gltf::buffer::View,
    offset: usize,
    count: usize,
    elem: usize,
    buffers: &[Vec<u8>],
    what: &str,
) -> Result<()> {
    let buf = &buffers[view.buffer().index()];
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|e| e > buf.len()) {
        return Err(fail(format!(
            "{what}its buffer view ({} bytes at {}) runs past its buffer of {} bytes",
            view.length(),
            view.offset(),
            buf.len()
        )));
    }
    let stride = view.stride().unwrap_or(elem);
    let need = match count {
        0 => Some(0),
        n => (n - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(elem))
            .and_then(|x| x.checked_add(offset)),
    };
    if need.is_none_or(|n| n > view.length()) {
        return Err(fail(format!(
            "{what}{count} elements of {elem} bytes do not fit its buffer view of {} bytes",
            view.length()
        )));
    }
    Ok(())
}

/// Checks a sparse accessor's substitutions (glTF 2.0, 3.6.2.3): at least one and at most the
/// accessor's `count`, index and value arrays inside their views and buffers, indices strictly
/// increasing and below `count`. The reader applies an index only where it meets the element
/// it is at, so out-of-order or out-of-range indices would be skipped without a word.
fn check_sparse(
    fail: &impl Fn(String) -> Error,
    count: usize,
    sparse: &gltf::accessor::sparse::Sparse,
    elem: usize,
    buffers: &[Vec<u8>],
) -> Result<()> {
    let n = sparse.count();
    if n == 0 || n > count || count == 0 {
        return Err(fail(format!(
            "sparse: {n} substitutions for {count} elements (1 to {count} allowed)"
        )));
    }
    let (idx, values) = (sparse.indices(), sparse.values());
    let size = idx.index_type().size();
    let view = idx.view();
    check_range(
        fail,
        &view,
        idx.offset(),
        n,
        size,
        buffers,
        "sparse indices: ",
    )?;
    check_range(
        fail,
        &values.view(),
        values.offset(),
        n,
        elem,
        buffers,
        "sparse values: ",
    )?;
    let buf = &buffers[view.buffer().index()];
    let stride = view.stride().unwrap_or(size);
    let start = view.offset() + idx.offset();
    let mut last: Option<u64> = None;
    for k in 0..n {
        let b = &buf[start + k * stride..start + k * stride + size];
        let i = b.iter().rev().fold(0u64, |v, &x| v << 8 | x as u64);
        if i >= count as u64 || last.is_some_and(|l| i <= l) {
            return Err(fail(format!(
                "sparse index {k} is {i}: indices must increase strictly and stay below {count}"
            )));
        }
        last = Some(i);
    }
    Ok(())
}

/// The triangles of every primitive of `mesh`, concatenated.
fn read_mesh(
    path: &Path,
    mesh: &gltf::Mesh,
    buffers: &[Vec<u8>],
    report: &mut LoadReport,
) -> Result<Mesh> {
    let name = match mesh.name() {
        Some(n) => format!("mesh {} ({n:?})", mesh.index()),
        None => format!("mesh {}", mesh.index()),
    };
    let fail = |m: String| Error::parse(path, None, format!("{name}: {m}"));
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    for (k, prim) in mesh.primitives().enumerate() {
        if prim.mode() != gltf::mesh::Mode::Triangles {
            return Err(fail(format!(
                "primitive {k} has mode {:?}; only triangle primitives are supported",
                prim.mode()
            )));
        }
        let pos = prim
            .get(&gltf::Semantic::Positions)
            .ok_or_else(|| fail(format!("primitive {k} has no POSITION")))?;
        check_accessor(path, &pos, buffers)?;
        if let Some(ind) = prim.indices() {
            check_accessor(path, &ind, buffers)?;
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
        let base = positions.len() as u64;
        let before = positions.len();
        positions.extend(
            reader
                .read_positions()
                .ok_or_else(|| fail(format!("primitive {k}: unreadable POSITION")))?,
        );
        let n = (positions.len() - before) as u64;
        if let Some((i, p)) = positions[before..]
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(fail(format!(
                "primitive {k}: vertex {i} has a non-finite coordinate {p:?}"
            )));
        }
        if base + n > u32::MAX as u64 {
            return Err(fail("more vertices than 32-bit indices can address".into()));
        }
        let idx: Vec<u32> = match reader.read_indices() {
            Some(r) => r.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if idx.len() % 3 != 0 {
            report.notes.push(format!(
                "{name} primitive {k}: {} indices, not a multiple of 3; the last {} ignored",
                idx.len(),
                idx.len() % 3
            ));
        }
        for t in idx.chunks_exact(3) {
            if let Some(&bad) = t.iter().find(|&&i| i as u64 >= n) {
                return Err(fail(format!(
                    "primitive {k}: index {bad} out of range ({n} vertices)"
                )));
            }
            triangles.push([t[0], t[1], t[2]].map(|i| i + base as u32));
        }
    }
    Mesh::new(positions, triangles).map_err(|e| fail(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal glTF (JSON, one base64 buffer) with one triangle mesh used by two nodes.
    fn gltf_text(matrix: &str, mode: u32, buffer_len: usize) -> String {
        // Three f32 vertices (36 bytes) and three u16 indices (6 bytes).
        let mut bytes = Vec::new();
        for v in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            for c in v {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        for i in [0u16, 1, 2] {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
        bytes.truncate(buffer_len);
        let b64 = base64::engine::general_purpose::STANDARD.encode(&bytes);
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
            "nodes":[{{"children":[1],"translation":[1,0,0]}},{{"name":"leaf","mesh":0,"matrix":{matrix}}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":{mode}}}]}}],
            "accessors":[
              {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
              {{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
            "buffers":[{{"byteLength":42,"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#
        )
    }

    /// A glTF whose POSITION accessor is sparse: two substitutions at `idx` with the values
    /// (2, 0, 0) and (0, 3, 0), over the base (0, 0, 0), (1, 0, 0), (0, 1, 0) or, without
    /// `base`, over zeros; `values_len` is the byte length of the values' view (24 in full).
    fn gltf_sparse(base: bool, idx: [u16; 2], values_len: usize) -> String {
        let mut bytes = Vec::new();
        let f32s = |b: &mut Vec<u8>, v: &[f32]| v.iter().for_each(|c| b.extend(c.to_le_bytes()));
        f32s(&mut bytes, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        for i in [0u16, 1, 2, idx[0], idx[1], 0] {
            bytes.extend(i.to_le_bytes());
        }
        f32s(&mut bytes, &[2.0, 0.0, 0.0, 0.0, 3.0, 0.0]);
        let b64 = base64::engine::general_purpose::STANDARD.encode(&bytes);
        let view = if base { r#""bufferView":0,"# } else { "" };
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
            "nodes":[{{"mesh":0}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
            "accessors":[
              {{{view}"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[2,3,0],
                "sparse":{{"count":2,"indices":{{"bufferView":2,"componentType":5123}},
                           "values":{{"bufferView":3}}}}}},
              {{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}},
              {{"buffer":0,"byteOffset":42,"byteLength":4}},{{"buffer":0,"byteOffset":48,"byteLength":{values_len}}}],
            "buffers":[{{"byteLength":72,"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#
        )
    }

    #[test]
    fn sparse_accessors_substitute_their_values() {
        let mut r = LoadReport::default();
        let p = Path::new("sparse.gltf");
        for base in [true, false] {
            let text = gltf_sparse(base, [1, 2], 24);
            let out = parse_scene(p, text.as_bytes(), &mut r).unwrap();
            let m = &out[0].1.mesh;
            let got: Vec<[f64; 3]> = (0..3)
                .map(|i| m.world_positions().get(i).to_array())
                .collect();
            assert_eq!(
                got,
                [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0]],
                "base {base}"
            );
        }
        for (idx, len, want) in [
            ([2, 1], 24, "increase strictly"),
            ([1, 3], 24, "below 3"),
            ([1, 2], 12, "sparse values"),
        ] {
            let text = gltf_sparse(true, idx, len);
            let e = parse_scene(p, text.as_bytes(), &mut r)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("sparse.gltf") && e.contains("accessor 0") && e.contains(want),
                "{e}"
            );
        }
    }

    const SCALE2: &str = "[2,0,0,0, 0,2,0,0, 0,0,2,0, 0,0,5,1]";

    #[test]
    fn hierarchy_transforms_compose() {
        let mut r = LoadReport::default();
        let text = gltf_text(SCALE2, 4, 42);
        let out = parse_scene(Path::new("t.gltf"), text.as_bytes(), &mut r).unwrap();
        assert_eq!(out.len(), 1);
        let (name, inst) = &out[0];
        assert!(name.contains("leaf"), "{name}");
        assert_eq!(inst.mesh.num_triangles(), 1);
        // parent translation (1, 0, 0) after the leaf's scale 2 and translation z 5
        let p = inst
            .world_from_mesh
            .apply(crate::geom::DVec3::new(1.0, 1.0, 0.0));
        assert_eq!(p, crate::geom::DVec3::new(3.0, 2.0, 5.0));
    }

    #[test]
    fn bad_input_names_the_node_or_accessor() {
        let mut r = LoadReport::default();
        let p = Path::new("bad.gltf");
        let singular = gltf_text("[0,0,0,0, 0,0,0,0, 0,0,0,0, 0,0,0,1]", 4, 42);
        let e = parse_scene(p, singular.as_bytes(), &mut r)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.gltf") && e.contains("leaf") && e.contains("singular"),
            "{e}"
        );
        let lines = gltf_text(SCALE2, 1, 42);
        let e = parse_scene(p, lines.as_bytes(), &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("mesh 0") && e.contains("triangle"), "{e}");
        let short = gltf_text(SCALE2, 4, 30);
        let e = parse_scene(p, short.as_bytes(), &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("buffer 0") && e.contains("truncated"), "{e}");
        let e = parse_scene(p, b"{not json", &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not valid glTF"), "{e}");
        let e = parse_scene(p, br#"{"asset":{"version":"2.0"}}"#, &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no triangles"), "{e}");
        let missing = gltf_text(SCALE2, 4, 42)
            .replace("data:application/octet-stream;base64,", "missing.bin#");
        let e = parse_scene(p, missing.as_bytes(), &mut r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot read"), "{e}");
    }
}
