"""Scene.cast_rays and friends: a camera's rays give the rendered image bit for bit, known
answers on a box, inside tests on a sphere, and clear errors for bad rays."""

from __future__ import annotations

import numpy as np
import pytest

import depthray
from test_scale import icosahedron


def box():
    v = np.array([[x, y, z] for z in (-0.5, 0.5) for y in (-0.5, 0.5) for x in (-0.5, 0.5)],
                 np.float32)
    q = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    f = np.array([t for a, b, c, d in q for t in ([a, b, c], [a, c, d])], np.uint32)
    return depthray.Mesh(v, f)


@pytest.mark.parametrize("method", ["naive", "enhanced", "enhanced-fast", "bvh"])
@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_camera_rays_give_the_rendered_image(method, projection):
    mesh = depthray.Mesh(*icosahedron())
    scene = depthray.Scene(mesh, method)
    for _, cam in depthray.view_cameras(mesh, "fibonacci:3", size=(40, 32), projection=projection):
        r = scene.render(cam, full=True)
        depth, ids = r.depth, r.triangle_id
        o, d = cam.rays()
        assert o.shape == (32, 40, 3) and d.shape == (32, 40, 3) and o.dtype == np.float64
        hits = scene.cast_rays(o.reshape(-1, 3), d.reshape(-1, 3))
        assert hits.t.dtype == np.float32 and hits.triangle_id.dtype == np.int32
        assert hits.uv.shape == (1280, 2) and hits.normal.shape == (1280, 3)
        np.testing.assert_array_equal(hits.t.view(np.uint32), depth.reshape(-1).view(np.uint32))
        np.testing.assert_array_equal(hits.triangle_id, ids.reshape(-1))


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_a_grid_of_rays_equals_the_same_rays_as_rows(projection):
    # An (H, W, 3) grid is traced in 4x4 packets where the mesh is coarse against it: every
    # answer equals the (N, 3) call's, which traces ray by ray. 37 x 29 leaves partial tiles.
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    scene = depthray.Scene(mesh, "bvh")
    for _, cam in depthray.view_cameras(mesh, "fibonacci:2", size=(37, 29), projection=projection):
        o, d = cam.rays()
        grid = scene.cast_rays(o, d)
        rows = scene.cast_rays(o.reshape(-1, 3), d.reshape(-1, 3))
        assert (grid.triangle_id >= 0).sum() > 100
        for name in ("t", "uv", "normal"):
            np.testing.assert_array_equal(getattr(grid, name).view(np.uint32),
                                          getattr(rows, name).view(np.uint32))
        np.testing.assert_array_equal(grid.triangle_id, rows.triangle_id)


def test_every_array_layout_gives_the_same_answers():
    # float64 and float32 in C order are read in place; strided, Fortran-order, misaligned
    # and integer arrays are converted first. Every layout of the same values answers alike.
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    scene = depthray.Scene(mesh, "bvh")
    rng = np.random.default_rng(3)
    v = np.asarray(mesh.vertices, np.float64)
    o32 = rng.uniform(-2, 2, (500, 3)).astype(np.float32)
    d32 = (rng.uniform(v.min(0), v.max(0), (500, 3)) - o32).astype(np.float32)
    want = scene.cast_rays(o32.astype(np.float64), d32.astype(np.float64))
    assert (want.triangle_id >= 0).sum() > 100
    buf = np.empty(500 * 3 * 8 + 1, np.uint8)
    misaligned = np.frombuffer(buf.data, np.float64, 1500, offset=1).reshape(500, 3)
    misaligned[:] = d32
    layouts = {
        "float32": (o32, d32),
        "strided": (np.repeat(o32, 2, axis=0)[::2], np.repeat(d32, 2, axis=0)[::2]),
        "fortran": (np.asfortranarray(o32), np.asfortranarray(d32.astype(np.float64))),
        "misaligned": (o32, misaligned),
        "leading shape": (o32.reshape(5, 10, 10, 3), d32.reshape(5, 10, 10, 3)),
    }
    for name, (o, d) in layouts.items():
        got = scene.cast_rays(o, d)
        for field in ("t", "triangle_id", "uv", "normal"):
            np.testing.assert_array_equal(getattr(got, field), getattr(want, field), name)
        np.testing.assert_array_equal(scene.occluded(o, d), want.triangle_id >= 0, name)
    ints = np.array([[0, 0, -3], [5, 5, -3]])
    hits = scene.cast_rays(np.array([[0.0, 0.0, -3.0], [5.0, 5.0, -3.0]]), ints * 0 + [0, 0, 1])
    np.testing.assert_array_equal(scene.cast_rays(ints, ints * 0 + [0, 0, 1]).t, hits.t)
    np.testing.assert_array_equal(scene.contains(o32), scene.contains(o32.astype(np.float64)))


def test_known_answers_on_a_box():
    scene = depthray.Scene(box(), "raster")
    o = np.array([[0.1, 0.2, -5.0], [3.0, 3.0, -5.0], [0.0, 0.1, 0.2]])
    d = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    h = scene.cast_rays(o, d)
    np.testing.assert_array_equal(h.t, [2.25, np.inf, 0.5])
    assert h.triangle_id[1] == -1 and h.triangle_id[0] >= 0
    np.testing.assert_array_equal(h.normal[0], [0, 0, -1])
    np.testing.assert_array_equal(np.abs(h.normal[2]), [1, 0, 0])
    assert len(h) == 3
    far = scene.cast_rays(o, d, t_min=2.5)
    assert far.t[0] == 2.75 and far.t[2] == np.inf
    np.testing.assert_array_equal(scene.occluded(o, d, t_max=2.25), [True, False, True])
    np.testing.assert_array_equal(scene.occluded(o, d, t_max=2.0), [False, False, True])
    np.testing.assert_array_equal(scene.count_intersections(o, d), [2, 0, 1])


def test_contains_on_a_closed_mesh():
    scene = depthray.Scene(box())
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (5000, 3))
    inside = scene.contains(p)
    away = np.abs(np.abs(p).max(axis=1) - 0.5) > 1e-6
    np.testing.assert_array_equal(inside[away], (np.abs(p).max(axis=1) < 0.5)[away])


def test_bad_rays_raise_value_error_naming_the_argument():
    scene = depthray.Scene(box())
    good = np.zeros((2, 3))
    up = np.tile([0.0, 0.0, 1.0], (2, 1))
    with pytest.raises(ValueError, match="origins"):
        scene.cast_rays(np.full((2, 3), np.nan), up)
    with pytest.raises(ValueError, match="directions"):
        scene.cast_rays(good, np.full((2, 3), np.inf))
    with pytest.raises(ValueError, match="zero-length"):
        scene.cast_rays(good, good)
    with pytest.raises(ValueError, match="origins"):
        scene.cast_rays(np.zeros((2, 2)), up)
    with pytest.raises(ValueError, match="directions"):
        scene.cast_rays(good, [["a", "b", "c"]] * 2)
    with pytest.raises(ValueError, match="same number"):
        scene.cast_rays(good, up[:1])
    with pytest.raises(ValueError, match="t_max"):
        scene.cast_rays(good, up, t_min=2.0, t_max=1.0)
    with pytest.raises(ValueError, match="points"):
        scene.contains(np.zeros((3, 4)))
