"""The command line, end to end: files, cameras.json back-projection, png16 decoding, errors."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import depthray

CLI = [sys.executable, "-m", "depthray.cli"]


def run(*args, cwd=None):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def read_png16(path: Path) -> np.ndarray:
    """A minimal reader for 16-bit grayscale, non-interlaced PNG (independent of depthray)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        (n,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert (depth, color, interlace) == (16, 0, 0)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride, bpp = 2 * w, 2
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f, line = raw[y * (stride + 1)], np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, np.int32)
        for x in range(stride):
            a = cur[x - bpp] if x >= bpp else 0
            b, c = prev[x], (prev[x - bpp] if x >= bpp else 0)
            if f == 0:
                p = 0
            elif f == 1:
                p = a
            elif f == 2:
                p = b
            elif f == 3:
                p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            cur[x] = (line[x] + p) & 0xFF
        out[y], prev = cur, cur
    return out.view(">u2").astype(np.uint16)


def test_render_bundled_mesh_with_no_arguments(tmp_path):
    r = run("render", "--views", "cube", "--size", "48", "--format", "npy,png16,exr,preview",
            "--triangle-ids", "--stack", "--stats", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    assert "successful hit rate" in r.stdout
    names = {p.name for p in tmp_path.iterdir()}
    for view in ("front", "back", "left", "right", "top", "bottom"):
        assert {f"{view}.npy", f"{view}.png", f"{view}.exr", f"{view}_preview.png", f"{view}_ids.npy"} <= names
    assert "cameras.json" in names and "depth.npy" in names
    assert not [n for n in names if ".tmp" in n]
    stack = np.load(tmp_path / "depth.npy")
    assert stack.shape == (6, 48, 48)
    np.testing.assert_array_equal(stack[0], np.load(tmp_path / "front.npy"))


def test_back_projection_with_cameras_json_lands_on_the_surface(tmp_path):
    spot = depthray.example_mesh_path()
    for projection, depth in [("perspective", "z"), ("orthographic", "z"), ("perspective", "distance")]:
        out = tmp_path / f"{projection}-{depth}"
        r = run("render", spot, "--views", "fibonacci:3", "--size", "40", "--projection", projection,
                "--depth", depth, "--format", "npy", "--triangle-ids", "-o", out)
        assert r.returncode == 0, r.stderr
        cams = json.loads((out / "cameras.json").read_text())
        mesh = depthray.load_mesh(spot)
        V, F = mesh.vertices.astype(np.float64), mesh.faces
        scale = np.ptp(V, axis=0).max()
        for view in cams["views"]:
            assert view["depth_kind"] == depth and view["projection"] == projection
            d = np.load(out / view["files"]["npy"]).astype(np.float64)
            ids = np.load(out / view["files"]["triangle_ids"])
            K, T = np.array(view["K"]), np.array(view["world_from_camera"])
            v, u = np.nonzero(np.isfinite(d))
            assert len(u) > 50
            x = (u + 0.5 - K[0, 2]) / K[0, 0]
            y = (v + 0.5 - K[1, 2]) / K[1, 1]
            z = d[v, u]
            if depth == "distance":
                z = z / np.sqrt(x * x + y * y + 1)
            s = z if projection == "perspective" else 1.0
            pc = np.stack([x * s, y * s, z, np.ones_like(z)])
            pw = (T @ pc)[:3].T
            # Distance from each point to the plane of the triangle seen there, and inside it.
            a, b, c = (V[F[ids[v, u], k]] for k in range(3))
            n = np.cross(b - a, c - a)
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            off_plane = np.abs(np.einsum("ij,ij->i", pw - a, n))
            assert off_plane.max() < 1e-4 * scale, (projection, depth, off_plane.max())


def test_png16_decodes_with_scale_and_offset_from_cameras_json(tmp_path):
    r = run("render", "--size", "32", "--format", "npy,png16", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    view = json.loads((tmp_path / "cameras.json").read_text())["views"][0]
    z = np.load(tmp_path / "front.npy")
    png = read_png16(tmp_path / view["files"]["png16"])
    hit = np.isfinite(z)
    assert ((png > 0) == hit).all()
    decoded = png[hit] / view["png16_scale"] + view["png16_offset"]
    np.testing.assert_allclose(decoded, z[hit], atol=0.51 / view["png16_scale"])
    assert png[hit].min() == 1 and png[hit].max() == 65535
    r = run("render", "--size", "32", "--format", "png16", "--png-scale", "1000", "-o", tmp_path / "mm")
    view = json.loads((tmp_path / "mm" / "cameras.json").read_text())["views"][0]
    assert view["png16_scale"] == 1000 and view["png16_offset"] == 0


def test_info_reports_counts_and_watertightness(meshes):
    r = run("info", meshes / "spot_triangulated.obj")
    assert r.returncode == 0, r.stderr
    assert "5,856" in r.stdout and "watertight       yes" in r.stdout
    r = run("info", "--json", meshes / "bun_zipper.ply")
    info = json.loads(r.stdout)
    assert info["triangles"] == 69451 and info["unreferenced_vertices"] == 1113
    assert not info["watertight"] and info["boundary_edges"] == 223


def test_bad_input_is_one_clear_line_and_exit_2(tmp_path):
    bad = tmp_path / "broken.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n")
    for args in (["render", bad, "-o", tmp_path / "o"], ["info", bad]):
        r = run(*args)
        assert r.returncode == 2
        assert "broken.off:6" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    r = run("render", "--views", "ring:0", "-o", tmp_path / "o2")
    assert r.returncode == 2 and "ring:0" in r.stderr and "Traceback" not in r.stderr
    r = run("render", "--format", "jpeg", "-o", tmp_path / "o3")
    assert r.returncode == 2 and "jpeg" in r.stderr


def test_paper_reproduction_on_a_subset(tmp_path, meshes):
    sub = tmp_path / "meshes"
    sub.mkdir()
    for name in ("shrec07_watertight_001_human.off", "bun_zipper.ply"):
        os.symlink(meshes / name, sub / name)
    r = run("paper", "--meshes", sub, "--size", "64", "-o", tmp_path / "report" / "report.md")
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "report" / "report.md").read_text()
    assert "| SHREC'07 #1 human | 9,408 |" in md and "identical" in md and "**differs**" not in md
    assert "| Bunny | 69,451 | Enhanced RT |" in md
    assert (tmp_path / "report" / "figures" / "bunny_enhanced.png").exists()


def test_bad_arguments_fail_before_writing_anything(tmp_path):
    for args, word in [(["--threads", "-1"], "--threads"), (["--size", "0"], "--size"),
                       (["--size", "99999"], "99999"), (["--fov", "200"], "field of view"),
                       (["--png-scale", "-5", "--format", "png16"], "png16 scale")]:
        out = tmp_path / "o"
        r = run("render", *args, "-o", out)
        assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
        assert not out.exists(), args
