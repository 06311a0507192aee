"""Scenes of several meshes: instances render like their merged mesh for every method; glTF /
GLB and OBJ groups load as instances; trimesh and Open3D objects convert."""

from __future__ import annotations

import numpy as np
import pytest

import depthray

ALL_METHODS = list(depthray.METHODS)


@pytest.fixture(scope="module")
def spot():
    return depthray.load_mesh(depthray.example_mesh_path())


def moved(x, y=0.0, z=0.0, scale=1.0, turn=0.0):
    c, s = np.cos(turn), np.sin(turn)
    m = np.array([[c * scale, 0, s * scale, x], [0, scale, 0, y], [-s * scale, 0, c * scale, z],
                  [0, 0, 0, 1]])
    return m


def merged_by_hand(items):
    vs, fs, n = [], [], 0
    for mesh, m in items:
        v = mesh.vertices.astype(np.float64)
        vs.append(v @ m[:3, :3].T + m[:3, 3])
        fs.append(mesh.faces.astype(np.int64) + n)
        n += len(v)
    return depthray.Mesh(np.vstack(vs).astype(np.float32), np.vstack(fs))


@pytest.mark.parametrize("method", ALL_METHODS)
def test_instances_render_like_the_merged_mesh(spot, method):
    items = [(spot, moved(0)), (spot, moved(0.8, 0.1, -0.5, 0.7, 0.6)), (spot, moved(-0.9, z=0.3))]
    scene = depthray.Scene(items, method)
    plain = depthray.Scene(merged_by_hand(items), method)
    n = spot.num_triangles
    for _, cam in depthray.view_cameras(scene.mesh, "cube", size=(48, 40))[:3]:
        r = scene.render(cam, full=True)
        e = plain.render(cam, full=True)
        np.testing.assert_array_equal(r.depth, e.depth)
        hit = r.instance_id >= 0
        np.testing.assert_array_equal(hit, e.triangle_id >= 0)
        np.testing.assert_array_equal(r.instance_id[hit] * n + r.triangle_id[hit], e.triangle_id[hit])
        assert (r.triangle_id[hit] < n).all()
    if method != "zbuffer-naive":
        assert set(np.unique(r.instance_id)) == {-1, 0, 1, 2}


def test_bad_transforms_name_the_instance(spot):
    with pytest.raises(ValueError, match="instance 1.*singular"):
        depthray.Scene([spot, (spot, np.diag([1.0, 0.0, 1.0, 1.0]))])
    with pytest.raises(ValueError, match="instance 0.*non-finite"):
        depthray.Scene([(spot, np.full((4, 4), np.nan))])
    with pytest.raises(TypeError, match="scene item 1"):
        depthray.Scene([spot, 42])


def test_obj_groups_load_as_instances(tmp_path):
    obj = tmp_path / "two.obj"
    obj.write_text("o first\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\n"
                   "g second part\nv 2 0 0\nv 3 0 0\nv 2 1 0\nf 5 6 7\nf 4 5 6\n")
    inst, names, rep = depthray.load_scene(obj, report=True)
    assert names == ["first", "second part"] and rep["format"] == "obj"
    assert [m.num_triangles for m, _ in inst] == [1, 2]
    assert inst[0][0].num_vertices == 3 and inst[1][0].num_vertices == 4
    merged, flat = depthray.load_mesh(obj), depthray.Scene(inst, "naive").mesh
    np.testing.assert_array_equal(flat.vertices[flat.faces], merged.vertices[merged.faces])


@pytest.fixture(scope="module")
def glb(tmp_path_factory, spot):
    trimesh = pytest.importorskip("trimesh")
    s = trimesh.Scene()
    tm = trimesh.Trimesh(spot.vertices, spot.faces, process=False)
    box = trimesh.creation.box(extents=[0.5, 0.3, 0.4])
    s.add_geometry(tm, node_name="spot_a", geom_name="spot", transform=moved(0.2, 0, 0, 1.0, 0.3))
    s.add_geometry(tm, node_name="spot_b", geom_name="spot", transform=moved(-1.0, 0.2, -0.4, 0.6))
    s.add_geometry(box, node_name="box", geom_name="box", transform=moved(0.9, -0.5, 0.2))
    path = tmp_path_factory.mktemp("glb") / "scene.glb"
    s.export(path)
    return path, s


def test_glb_written_by_trimesh_loads_every_triangle_and_renders_like_trimesh(glb, spot):
    path, tscene = glb
    inst, names, rep = depthray.load_scene(path, report=True)
    assert rep["format"] == "gltf" and len(inst) == 3
    assert sum(m.num_triangles for m, _ in inst) == 2 * spot.num_triangles + 12
    np.testing.assert_array_equal(inst[0][0].vertices, inst[1][0].vertices)
    np.testing.assert_allclose(inst[1][1], moved(-1.0, 0.2, -0.4, 0.6), atol=1e-6)
    flat = tscene.to_geometry() if hasattr(tscene, "to_geometry") else tscene.dump(concatenate=True)
    mesh = depthray.load_mesh(path)
    assert mesh.num_triangles == len(flat.faces)
    for obj in (path, tscene):
        scene = depthray.Scene(obj if not isinstance(obj, type(path)) else inst, "bvh")
        cam = depthray.view_cameras(scene.mesh, "fibonacci:2", size=(56, 48))[1][1]
        expect = depthray.render(flat, cam, method="bvh")
        got = scene.render(cam)
        hit = np.isfinite(expect)
        np.testing.assert_array_equal(np.isfinite(got), hit)
        np.testing.assert_allclose(got[hit], expect[hit], rtol=1e-5)
    # as_mesh flattens a trimesh.Scene with its node transforms
    np.testing.assert_allclose(depthray.as_mesh(tscene).vertices[depthray.as_mesh(tscene).faces].reshape(-1, 3).min(0),
                               flat.vertices[flat.faces].reshape(-1, 3).min(0), atol=1e-5)


def test_a_batch_takes_glb_files(glb, tmp_path):
    from batch_helpers import run_batch

    path, _ = glb
    assert ".glb" in depthray.MESH_SUFFIXES and ".gltf" in depthray.MESH_SUFFIXES
    out = tmp_path / "out"
    run_batch(path, "-o", out, "--views", "front", "--size", "16", "--format", "npy,mask",
              check_rc=0)
    assert list(out.rglob("front_mask.png")) and list(out.rglob("cameras.json"))


def test_batch_and_render_of_a_glb_write_one_instance_id_per_node(glb, tmp_path):
    """The instance PNG of a scene file names its nodes (it once held instance 0 everywhere:
    the file was loaded merged), and its depth is the merged mesh's."""
    from batch_helpers import run_batch
    from test_cli import read_png16

    path, _ = glb
    inst = depthray.load_scene(path)
    cam_out = tmp_path / "b"
    run_batch(path, "-o", cam_out, "--views", "front", "--size", "48", "--format", "npy,instance",
              check_rc=0)
    (png,) = cam_out.rglob("front_instance.png")
    ids = read_png16(png).astype(np.int64)
    assert set(np.unique(ids)) == {0, 1, 2, 3}
    depth = np.load(png.parent / "front.npy")
    np.testing.assert_array_equal(ids > 0, np.isfinite(depth))
    cams = depthray.load_cameras(png.parent / "cameras.json")
    r = depthray.Scene(inst, "auto").render(cams[0][1], full=True)
    np.testing.assert_array_equal(ids - 1, r.instance_id)
    np.testing.assert_array_equal(depth, r.depth)
    out = tmp_path / "r"
    from depthray.cli import main

    assert main(["render", str(path), "-o", str(out), "--views", "front", "--size", "48",
                 "--format", "instance"]) == 0
    np.testing.assert_array_equal(read_png16(out / "front_instance.png"), ids)


def test_bad_gltf_names_the_file(tmp_path):
    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00" + b"\x00" * 12)
    with pytest.raises(ValueError, match="broken.glb"):
        depthray.load_scene(bad)
    with pytest.raises(ValueError, match="broken.glb"):
        depthray.load_mesh(bad)


class _Vec:
    """A stand-in for Open3D's Vector3dVector / Tensor: converts with np.asarray / .numpy()."""

    def __init__(self, a):
        self._a = np.asarray(a)

    def __array__(self, dtype=None, copy=None):
        return self._a if dtype is None else self._a.astype(dtype)

    def numpy(self):
        return self._a


class LegacyTriangleMesh:
    def __init__(self, v, f):
        self.vertices, self.triangles = _Vec(v), _Vec(f)


class _Attrs:
    def __init__(self, **kw):
        self.__dict__.update(kw)


class TensorTriangleMesh:
    def __init__(self, v, f):
        self.vertex = _Attrs(positions=_Vec(v))
        self.triangle = _Attrs(indices=_Vec(f))


def test_open3d_meshes_convert(spot):
    for cls in (LegacyTriangleMesh, TensorTriangleMesh):
        m = depthray.as_mesh(cls(spot.vertices.astype(np.float64), spot.faces.astype(np.int64)))
        np.testing.assert_array_equal(m.vertices, spot.vertices)
        np.testing.assert_array_equal(m.faces, spot.faces)


def test_bvh_shares_geometry_and_renders_every_output_like_the_merged_mesh(spot):
    """``bvh`` traces instances through one BVH per mesh: the depth, ids, surface outputs and
    ray queries of a scene of rotated, scaled and overlapping copies are the merged mesh's."""
    items = [(spot, moved(0.1 * k, 0.05 * k, -0.2 * k, 1.0 + 0.1 * k, 0.4 * k)) for k in range(6)]
    items.append(items[0])  # an exact overlap: every hit of it ties and instance 0 wins
    scene = depthray.Scene(items, "bvh")
    assert scene.shares_geometry and scene.method == "bvh"
    assert not depthray.Scene(items, "raster").shares_geometry
    assert not depthray.Scene(spot, "bvh").shares_geometry  # one mesh: nothing to share
    merged = depthray.as_mesh(depthray.Scene(items, "naive"))
    oracle = depthray.Scene(merged, "naive")
    n = spot.num_triangles
    for _, cam in depthray.view_cameras(merged, "fibonacci:3", size=40):
        r = scene.render(cam, outputs=["normal", "points", "uv"], depth="distance")
        e = oracle.render(cam, outputs=["normal", "points", "uv"], depth="distance")
        np.testing.assert_array_equal(r.depth, e.depth)
        hit = r.instance_id >= 0
        assert hit.sum() > 100 and 6 not in set(np.unique(r.instance_id))
        np.testing.assert_array_equal(r.instance_id[hit] * n + r.triangle_id[hit],
                                      e.triangle_id[hit])
        for name in ("normal", "points", "uv"):
            np.testing.assert_array_equal(getattr(r, name), getattr(e, name))
        o, d = cam.rays()
        got = scene.cast_rays(o.reshape(-1, 3), d.reshape(-1, 3))
        np.testing.assert_array_equal(got.triangle_id, e.triangle_id.ravel())
    np.testing.assert_array_equal(scene.mesh.vertices, merged.vertices)


def test_render_to_dir_of_a_shared_scene_fits_views_to_its_instances(spot, tmp_path):
    """A job over instances that share geometry (bvh) fits its views to the instances'
    bounding sphere without merging them: the cameras frame the whole scene (within rounding
    of the merged mesh's fit) and every image equals the merged mesh's, rendered by naive
    through the cameras the job wrote."""
    items = [(spot, moved(1.5 * k, 0.1 * k, -0.4 * k, 1.0 + 0.2 * k, 0.5 * k)) for k in range(4)]
    out = tmp_path / "shared"
    depthray.render_to_dir(items, out, views="cube", size=32, method="bvh", formats="npy")
    merged = depthray.as_mesh(depthray.Scene(items, "naive"))
    oracle = depthray.Scene(merged, "naive")
    fitted = depthray.view_cameras(merged, "cube", size=32)
    for (name, cam), (_, want) in zip(depthray.load_cameras(out / "cameras.json"), fitted):
        assert np.allclose(cam.world_from_camera, want.world_from_camera, rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(np.load(out / f"{name}.npy"), oracle.render(cam))


def test_the_benchmark_section_on_instances_shows_every_case():
    from depthray.bench_report import instances_section

    case = {"case": "one", "instances": 1, "triangles": 10, "shares_geometry": False,
            "build_s": 0.5, "render_s": 0.1, "peak_mb": 100.0, "increment_mb": 40.0}
    doc = {"command": "python benches/instances.py", "date": "d", "mesh": "m.ply", "size": 64,
           "machine": {"load": 1.0, "cores": 2},
           "cases": [case, dict(case, case="shared", instances=100, triangles=1000,
                                shares_geometry=True, peak_mb=120.0)],
           "speed": {"instances": 10, "size": 64, "rounds": 3, "shared_ms": 30.0,
                     "merged_ms": 10.0, "ratio": 3.0, "build_shared_s": 0.5,
                     "build_merged_s": 5.0}}
    text = "\n".join(instances_section(doc))
    assert "| 100 instances | 1,000 | shared | 120 | 40 | 1.20 |" in text
    assert "× 3.00" in text and text.startswith("## Scenes of instances")


def test_an_array_of_transforms_places_a_mesh_many_times(spot):
    """``(mesh, (N, 4, 4) array)`` is N instances, the same scene as N pairs; a bad shape or a
    bad matrix in the array is an error naming the item or the instance."""
    ts = np.stack([moved(0.9 * k, 0.1 * k, -0.3 * k, 1.0 - 0.05 * k, 0.3 * k) for k in range(5)])
    a = depthray.Scene([(spot, ts)], "bvh")
    b = depthray.Scene([(spot, t) for t in ts], "bvh")
    one = depthray.Scene((spot, ts), "bvh")  # one pair needs no list
    assert len(a.instances) == len(one.instances) == 5
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    for _, cam in depthray.view_cameras(b.mesh, "cube", size=32)[:2]:
        r = a.render(cam, full=True)
        np.testing.assert_array_equal(r.instance_id, b.render(cam, full=True).instance_id)
        np.testing.assert_array_equal(r.depth, one.render(cam))
    assert set(np.unique(r.instance_id)) >= {0, 4}
    with pytest.raises(ValueError, match=r"scene item 0.*\(N, 4, 4\)"):
        depthray._core.Scene([(spot, np.zeros((3, 4, 3)))], "bvh")
    for bad_shape in (np.zeros((3, 4, 3)), np.zeros((2, 3, 4)), np.zeros(16)):
        with pytest.raises(ValueError, match=r"scene item 0: the transforms must be .*\(N, 4, 4\)"):
            depthray.Scene((spot, bad_shape))
    assert len(depthray.Scene((spot, spot), "bvh").instances) == 2  # a tuple of meshes
    bad = ts.copy()
    bad[3, 1, 1] = np.nan
    with pytest.raises(ValueError, match="instance 3.*non-finite"):
        depthray.Scene([(spot, bad)])
    # Many instances from one array: a tetrahedron placed 200,000 times.
    tet = depthray.Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32),
                        np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    many = np.tile(np.eye(4), (200_000, 1, 1))
    many[:, 0, 3] = np.arange(200_000) * 2.0
    s = depthray.Scene((tet, many), "bvh")
    assert s.shares_geometry
    hits = s.cast_rays(np.array([[1e5 + 0.2, 0.2, -1.0]]), np.array([[0.0, 0.0, 1.0]]))
    assert hits.triangle_id[0] >= 0 and np.isclose(hits.t[0], 1.0)
