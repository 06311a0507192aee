"""``Scene.render_many``: every view bit for bit what ``Scene.render`` gives alone, for every
method (and ``auto`` exactly what its choice renders); ``render_views`` goes through it; bad
input is a ValueError naming the argument."""

from __future__ import annotations

import numpy as np
import pytest

import depthray

from conftest import shared_meshes_dir


def _mixed_cameras(mesh, size):
    """Cameras of one size in both projections and several poses, interleaved."""
    persp = [c for _, c in depthray.view_cameras(mesh, "fibonacci:6", size=size)]
    ortho = [c for _, c in depthray.view_cameras(mesh, "cube", size=size, projection="orthographic")]
    return [c for pair in zip(persp, ortho) for c in pair]


def _assert_many_is_each(scene, cams, **kw):
    stack = scene.render_many(cams, **kw)
    assert stack.shape == (len(cams), cams[0].height, cams[0].width) and stack.dtype == np.float32
    for k, cam in enumerate(cams):
        one = scene.render(cam, **kw)
        assert np.array_equal(stack[k].view(np.uint32), one.view(np.uint32)), (scene.method, k)
    # (``zbuffer-naive`` covers no pixel of triangles smaller than a pixel.)
    assert scene.method == "zbuffer-naive" or np.isfinite(stack).any()


@pytest.mark.parametrize("method", depthray.METHODS)
def test_render_many_equals_each_view_alone_for_every_method(method):
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    for size in (24, 64):
        scene = depthray.Scene(mesh, method, 12, size, size)
        _assert_many_is_each(scene, _mixed_cameras(mesh, size), depth="distance")


@pytest.mark.parametrize("size", [64, 128])
def test_render_many_equals_each_view_alone_on_the_dragon(size):
    mesh = depthray.load_mesh(shared_meshes_dir() / "dragon_vrip.ply.gz")
    cams = _mixed_cameras(mesh, size)
    for method in ("raster", "auto"):
        scene = depthray.Scene(mesh, method, len(cams), size, size)
        _assert_many_is_each(scene, cams)
    stack, stats = scene.render_many(cams, stats=True)
    assert len(stats) == len(cams) and all(isinstance(s, depthray.Stats) for s in stats)
    assert [s.hit_pixels for s in stats] == [int(np.isfinite(z).sum()) for z in stack]


def test_auto_renders_many_views_exactly_as_its_choice():
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    cams = _mixed_cameras(mesh, 48)
    auto = depthray.Scene(mesh, "auto", len(cams), 48, 48)
    chosen = depthray.Scene(mesh, auto.method, len(cams), 48, 48)
    assert np.array_equal(auto.render_many(cams), chosen.render_many(cams))


def test_render_views_stacks_what_render_gives():
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    stack, cams = depthray.render_views(mesh, "fibonacci:10", size=40, method="raster",
                                        return_cameras=True)
    scene = depthray.Scene(mesh, "raster")
    for k, (_, cam) in enumerate(cams):
        assert np.array_equal(stack[k], scene.render(cam))


def test_render_many_refuses_bad_input():
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    scene = depthray.Scene(mesh, "raster")
    (_, a), = depthray.view_cameras(mesh, "front", size=32)
    (_, b), = depthray.view_cameras(mesh, "front", size=(32, 16))
    with pytest.raises(ValueError, match="cameras is an empty list"):
        scene.render_many([])
    with pytest.raises(ValueError, match=r"cameras\[2\] is 32x16 but cameras\[0\] is 32x32"):
        scene.render_many([a, a, b])
    with pytest.raises((TypeError, ValueError), match=r"cameras\[1\]"):
        scene.render_many([a, "front"])
    with pytest.raises(ValueError, match="depth"):
        scene.render_many([a], depth="nope")


def test_render_to_dir_renders_groups_of_views_as_it_renders_each_alone(tmp_path):
    """Without surface outputs a job renders its views in groups (render_many); with them one
    by one: the depth files are the same bits either way, for a dense mesh where raster shares
    its pass between views and for the bundled Spot."""
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=5)  # 20,480 triangles on ~100 pixel centres
    dense = depthray.Mesh(np.asarray(ball.vertices, np.float32), np.asarray(ball.faces, np.uint32))
    spot = depthray.load_mesh(depthray.example_mesh_path())
    for name, mesh in [("spot", spot), ("ico", dense)]:
        for method in ["raster", "bvh", "auto"]:
            a, b = tmp_path / f"{name}-{method}-a", tmp_path / f"{name}-{method}-b"
            depthray.render_to_dir(mesh, a, views="fibonacci:12", size=16, method=method,
                                   formats="npy", stack=True)
            depthray.render_to_dir(mesh, b, views="fibonacci:12", size=16, method=method,
                                   formats="npy,normal")
            stack = np.load(a / "depth.npy")
            for i in range(12):
                one = np.load(b / f"view_{i:03d}.npy")
                assert one.tobytes() == np.load(a / f"view_{i:03d}.npy").tobytes()
                assert one.tobytes() == stack[i].tobytes()
