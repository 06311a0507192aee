"""Loading from Python: real meshes, and clear errors (file and line) for bad files."""

from __future__ import annotations

import gzip

import pytest

import depthray


def test_shared_meshes_load_with_reported_fixes(meshes):
    m, rep = depthray.load_mesh(meshes / "suzanne.obj", report=True)
    assert m.num_triangles == 968 and rep["polygons_triangulated"] == 468
    d, rep = depthray.load_mesh(meshes / "dragon_vrip.ply.gz", report=True)
    assert d.num_triangles == 871_414 and rep["gzipped"]


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("trunc.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n", "trunc.off"),
        ("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "range.off:6"),
        ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "nan.obj:2"),
        ("word.obj", "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "word.obj:2"),
        ("empty.ply", "", "empty.ply"),
        ("nofaces.obj", "v 0 0 0\nv 1 0 0\n", "no triangles"),
        ("notamesh.stl", "hello world, not a mesh\n", "notamesh.stl"),
        ("mesh.xyz", "1 2 3\n", "extension"),
    ],
)
def test_bad_files_raise_clear_errors(tmp_path, name, text, message):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        depthray.load_mesh(p)


def test_missing_file_and_bad_gzip(tmp_path):
    with pytest.raises(OSError, match="missing.off"):
        depthray.load_mesh(tmp_path / "missing.off")
    p = tmp_path / "bad.off.gz"
    p.write_bytes(gzip.compress(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")[:-12])
    with pytest.raises(ValueError, match="bad.off.gz"):
        depthray.load_mesh(p)
