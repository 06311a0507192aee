"""Panoramic cameras from Python: equirectangular and fisheye renders, cameras.json round
trips through load_cameras, OpenGL poses, and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

import depthray
from depthray import _core
from test_scale import icosahedron


def test_equirectangular_inside_a_closed_mesh_hits_every_pixel():
    v, f = icosahedron()
    mesh = depthray.Mesh(v * 4, f)
    cam = depthray.Camera.equirectangular(64, 32, np.eye(4).tolist())
    assert cam.model == "equirectangular"
    for method in ["naive", "bvh", "auto"]:
        r = depthray.Scene(mesh, method).render(cam, depth="distance", full=True)
        d, ids = r.depth, r.triangle_id
        assert np.isfinite(d).all() and (ids >= 0).all()
        # The icosahedron's faces lie between its inradius and circumradius (here 4 * 0.951).
        assert d.min() > 4 * 0.951 * 0.79 and d.max() <= 4 * 0.951 + 1e-5
    with pytest.raises(ValueError, match="pinhole"):
        depthray.Scene(mesh, "raster").render(cam, depth="distance")
    with pytest.raises(ValueError, match="distance"):
        depthray.Scene(mesh, "bvh").render(cam)


def test_lidar_range_and_fisheye_and_opengl_pose():
    gl = np.eye(4)
    lidar = depthray.Camera.equirectangular(360, 40, gl.tolist(), azimuth_range=(-180, 180),
                                            elevation_range=(-25, 15), opengl=True)
    cv = depthray.Camera.equirectangular(360, 40, np.diag([1.0, -1, -1, 1]).tolist(),
                                         azimuth_range=(-180, 180), elevation_range=(-25, 15))
    assert lidar == cv
    fish = depthray.Camera.fisheye(32, 32, 200.0, np.eye(4).tolist())
    o, d = fish.rays()
    assert (np.linalg.norm(d, axis=2)[16, 16] - 1) < 1e-12
    assert (d[0, 0] == 0).all()  # outside the image circle: no ray


def test_cameras_json_round_trip(tmp_path):
    v, f = icosahedron()
    mesh = depthray.Mesh(v, f)
    cams = depthray.view_cameras(mesh, "fibonacci:2", size=16)
    assert all(c.model == "pinhole" for _, c in cams)
    path = tmp_path / "cameras.json"
    views = []
    for i, (_, c) in enumerate(cams):
        views.append({"name": f"v{i}", "index": i, "width": c.width, "height": c.height,
                      "projection": c.projection, "depth_kind": "z", "K": c.K,
                      "world_from_camera": c.world_from_camera, "files": {}})
    views.append({"name": "pano", "index": 2, "width": 8, "height": 4,
                  "projection": "perspective", "depth_kind": "distance",
                  "K": [[4.0, 0, 4.0], [0, 4.0, 2.0], [0, 0, 1]],
                  "world_from_camera": np.eye(4).tolist(), "files": {},
                  "model": "equirectangular", "azimuth_radians": [-np.pi, np.pi],
                  "elevation_radians": [-0.4363323129985824, 0.2617993877991494]})
    path.write_text(json.dumps({"views": views}))
    back = _core.load_cameras(str(path))
    assert [n for n, _ in back] == ["v0", "v1", "pano"]
    assert back[0][1] == cams[0][1] and back[1][1] == cams[1][1]
    assert back[2][1].model == "equirectangular"
    views[2]["elevation_radians"] = [-2.0, 0.2]
    path.write_text(json.dumps({"views": views}))
    with pytest.raises(ValueError, match="elevation"):
        _core.load_cameras(str(path))


def test_bad_camera_parameters_name_them():
    eye = np.eye(4).tolist()
    with pytest.raises(ValueError, match="elevation"):
        depthray.Camera.equirectangular(8, 8, eye, elevation_range=(-25, 95))
    with pytest.raises(ValueError, match="azimuth"):
        depthray.Camera.equirectangular(8, 8, eye, azimuth_range=(10, -10))
    with pytest.raises(ValueError, match="image size"):
        depthray.Camera.equirectangular(0, 8, eye)
    with pytest.raises(ValueError, match="field of view"):
        depthray.Camera.fisheye(8, 8, 0.0, eye)


def test_load_cameras_round_trips_a_rendered_folder(tmp_path):
    import depthray

    mesh = depthray.load_mesh(depthray.example_mesh_path())
    depthray.render_to_dir(mesh, tmp_path / "o", views="cube", size=(16, 12))
    cams = depthray.load_cameras(tmp_path / "o" / "cameras.json")
    want = depthray.view_cameras(mesh, "cube", size=(16, 12))
    assert [n for n, _ in cams] == [n for n, _ in want]
    for (_, a), (_, b) in zip(cams, want):
        assert a.K == b.K and a.world_from_camera == b.world_from_camera
        assert np.array_equal(depthray.render(mesh, a), depthray.render(mesh, b))
    import pytest

    with pytest.raises(OSError):
        depthray.load_cameras(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="bad.json"):
        depthray.load_cameras(tmp_path / "bad.json")


def _gl_perspective(yfov, aspect, near, far):
    """pyrender's PerspectiveCamera.get_projection_matrix (gluPerspective form)."""
    f = 1.0 / np.tan(yfov / 2)
    return np.array([[f / aspect, 0, 0, 0], [0, f, 0, 0],
                     [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
                     [0, 0, -1, 0]])


def _gl_frustum(l, r, b, t, n, f):
    return np.array([[2 * n / (r - l), 0, (r + l) / (r - l), 0],
                     [0, 2 * n / (t - b), (t + b) / (t - b), 0],
                     [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]])


def _gl_ortho(l, r, b, t, n, f):
    return np.array([[2 / (r - l), 0, 0, -(r + l) / (r - l)], [0, 2 / (t - b), 0, -(t + b) / (t - b)],
                     [0, 0, -2 / (f - n), -(f + n) / (f - n)], [0, 0, 0, 1]])


def test_from_matrices_equals_the_equivalent_camera():
    import depthray

    mesh = depthray.load_mesh(depthray.example_mesh_path())
    gl_world_from_camera = np.array(depthray.Camera.look_at_pose([0.3, 0.2, 2.5], [0, 0, 0],
                                                                  [0, 1, 0]))
    gl_world_from_camera[:3, 1:3] *= -1  # OpenCV (y down, z forward) -> OpenGL (y up, -z)
    view = np.linalg.inv(gl_world_from_camera)
    w, h = 64, 48
    # pyrender-style: vertical fov, aspect w/h -> same as Camera.from_fov
    cam = depthray.Camera.from_matrices(view.tolist(), _gl_perspective(np.radians(40), w / h, 0.1,
                                                                       10).tolist(), w, h)
    ref = depthray.Camera(w, h, *_fov_k(40, w, h), world_from_camera=gl_world_from_camera.tolist(),
                          opengl=True)
    assert np.allclose(cam.K, ref.K, rtol=1e-12) and cam.projection == "perspective"
    assert np.allclose(cam.world_from_camera, ref.world_from_camera, atol=1e-12)
    a, b = depthray.render(mesh, cam, method="naive"), depthray.render(mesh, ref, method="naive")
    assert np.isfinite(a).sum() > 100 and np.array_equal(np.isfinite(a), np.isfinite(b))
    # an off-centre frustum moves the principal point: l, r, b, t at the near plane
    n = 0.5
    off = depthray.Camera.from_matrices(view.tolist(), _gl_frustum(-0.2, 0.4, -0.1, 0.3, n, 5).tolist(),
                                        w, h)
    (fx, _, cx), (_, fy, cy), _ = off.K
    assert np.isclose(fx, n * w / 0.6) and np.isclose(cx, 0.2 / 0.6 * w)   # u of x=0
    assert np.isclose(fy, n * h / 0.4) and np.isclose(cy, 0.3 / 0.4 * h)   # row of y=0 from top
    # glOrtho: the rectangle [l, r] x [b, t] fills the image, y up
    ortho = depthray.Camera.from_matrices(view.tolist(), _gl_ortho(-1, 1, -0.75, 0.75, 0.1, 10).tolist(),
                                          w, h)
    (fx, _, cx), (_, fy, cy), _ = ortho.K
    assert ortho.projection == "orthographic"
    assert np.allclose([fx, cx, fy, cy], [w / 2, w / 2, h / 1.5, h / 2])
    assert np.isfinite(depthray.render(mesh, ortho, method="naive")).sum() > 100
    flipped = np.eye(4)
    flipped[3] = [0, 0, 1, 0]
    for bad_view, bad_proj, words in [(np.eye(4) * 2, np.eye(4), "view matrix: the last row"),
                                      (np.eye(4), flipped, "projection matrix: the last row"),
                                      (np.eye(3), np.eye(4), "view must be a 4x4"),
                                      (np.eye(4), np.full((4, 4), np.nan), "finite")]:
        with pytest.raises(ValueError, match=words):
            depthray.Camera.from_matrices(bad_view.tolist(), bad_proj.tolist(), w, h)


def _fov_k(fov_deg, w, h):
    fy = 0.5 * h / np.tan(np.radians(fov_deg) / 2)
    return fy, fy, w / 2, h / 2


def test_camera_takes_K_as_well_as_fx_fy_cx_cy():
    import depthray

    pose = depthray.Camera.look_at_pose([0, 0, 3], [0, 0, 0], [0, 1, 0])
    a = depthray.Camera(64, 48, fx=50, fy=55, cx=31.5, cy=24.5, world_from_camera=pose)
    K = np.array([[50, 0, 31.5], [0, 55, 24.5], [0, 0, 1]])
    b = depthray.Camera(64, 48, K=K.tolist(), world_from_camera=pose)
    assert a == b and b.K == K.tolist()
    with pytest.raises(ValueError, match="no skew"):
        depthray.Camera(64, 48, K=[[50, 1, 31.5], [0, 55, 24.5], [0, 0, 1]], world_from_camera=pose)
    with pytest.raises(TypeError, match="not both"):
        depthray.Camera(64, 48, fx=50, K=K.tolist(), world_from_camera=pose)
    with pytest.raises(TypeError, match="intrinsics"):
        depthray.Camera(64, 48, fx=50, world_from_camera=pose)
    with pytest.raises(TypeError, match="world_from_camera"):
        depthray.Camera(64, 48, K=K.tolist())


def _stems(folder):
    return sorted(p.name for p in folder.glob("*.npy"))


def test_render_cameras_json_repeats_the_views_bit_for_bit(tmp_path):
    """`depthray render --cameras` renders exactly the views of an earlier cameras.json; at
    another size each view keeps its field of view; other outputs can be asked for."""
    from depthray.cli import main

    spot = str(depthray.example_mesh_path())
    assert main(["render", spot, "--views", "icosahedron", "--size", "40x24", "--format", "npy",
                 "--projection", "orthographic", "-o", str(tmp_path / "a")]) == 0
    first = tmp_path / "a" / "cameras.json"
    assert main(["render", spot, "--cameras", str(first), "--format", "npy,mask",
                 "-o", str(tmp_path / "b")]) == 0
    stems = _stems(tmp_path / "a")
    assert len(stems) == 12 and stems == _stems(tmp_path / "b")
    for s in stems:
        a, b = np.load(tmp_path / "a" / s), np.load(tmp_path / "b" / s)
        assert a.tobytes() == b.tobytes(), s
    assert depthray.load_cameras(tmp_path / "b" / "cameras.json") == depthray.load_cameras(first)
    # Twice the size: the same silhouette, sampled twice as finely (the camera is resized,
    # not refitted: the hit fraction stays within sampling error).
    assert main(["render", spot, "--cameras", str(first), "--size", "80x48", "--format", "npy",
                 "-o", str(tmp_path / "c")]) == 0
    for s in stems:
        a, c = np.load(tmp_path / "a" / s), np.load(tmp_path / "c" / s)
        assert c.shape == (48, 80)
        assert abs(np.isfinite(a).mean() - np.isfinite(c).mean()) < 0.05, s
    for (_, ca), (_, cc) in zip(depthray.load_cameras(first),
                                depthray.load_cameras(tmp_path / "c" / "cameras.json")):
        assert cc.world_from_camera == ca.world_from_camera
        assert np.allclose(np.array(cc.K)[:2], np.array(ca.K)[:2] * 2)


def test_explicit_cameras_in_params_keep_their_model_and_depth_kind(tmp_path):
    v, f = icosahedron()
    mesh = depthray.Mesh(v * 4, f)
    pano = depthray.Camera.equirectangular(32, 16, np.eye(4).tolist(),
                                           elevation_range=(-25, 15))
    path = tmp_path / "cameras.json"
    views = [{"name": "lidar", "index": 0, "width": 32, "height": 16,
              "projection": "perspective", "depth_kind": "distance", "K": pano.K,
              "world_from_camera": pano.world_from_camera, "files": {},
              "model": "equirectangular", "azimuth_radians": [-np.pi, np.pi],
              "elevation_radians": [np.radians(-25), np.radians(15)]}]
    path.write_text(json.dumps({"views": views}))
    p = depthray.RenderParams(cameras=path)
    assert (p.size, p.depth, p.views, p.cameras) == ((32, 16), "distance", None, str(path))
    assert depthray.RenderParams(**p.as_dict()) == p
    import pickle

    assert pickle.loads(pickle.dumps(p)) == p
    stack = depthray.render_views(mesh, params=p)
    want = depthray.Scene(mesh, "bvh").render(pano, depth="distance")
    assert stack.shape == (1, 16, 32) and np.array_equal(stack[0], want)
    depthray.render_to_dir(mesh, tmp_path / "o", p)
    assert np.array_equal(np.load(tmp_path / "o" / "lidar.npy"), want)


def test_bad_explicit_cameras_name_the_file(tmp_path):
    with pytest.raises(ValueError, match="exclusive"):
        depthray.RenderParams(views="cube", cameras=tmp_path / "x.json")
    with pytest.raises(OSError):
        depthray.RenderParams(cameras=tmp_path / "missing.json")
    empty = tmp_path / "empty.json"
    empty.write_text(json.dumps({"views": []}))
    with pytest.raises(ValueError, match="empty.json.*no views"):
        depthray.RenderParams(cameras=empty)
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    depthray.render_to_dir(mesh, tmp_path / "o", views="cube", size=(16, 12))
    doc = json.loads((tmp_path / "o" / "cameras.json").read_text())
    doc["views"][1]["width"] = 17
    mixed = tmp_path / "mixed.json"
    mixed.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="mixed.json.*share a size"):
        depthray.RenderParams(cameras=mixed)


def _two_planes():
    """Two squares facing a camera at the origin that looks along +z: one at z = 2 covering
    x, y in [-2, 2], one at z = 5 covering [-4.5, 4.5] (both fill a view of half-angle
    tangent 0.8 or less)."""
    v, f = [], []
    for z, s in [(2.0, 2.0), (5.0, 4.5)]:
        k = len(v)
        v += [[-s, -s, z], [s, -s, z], [s, s, z], [-s, s, z]]
        f += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return np.array(v), np.array(f)


def test_clip_distances_cut_surfaces_away_in_every_method():
    v, f = _two_planes()
    mesh = depthray.Mesh(v, f)
    far_only = depthray.Mesh(v[4:], f[2:] - 4)
    cam = depthray.Camera(32, 32, K=[[20, 0, 16], [0, 20, 16], [0, 0, 1]],
                          world_from_camera=np.eye(4).tolist())
    assert (cam.near, cam.far) == (0.0, np.inf)
    whole = depthray.render(mesh, cam, method="naive")
    assert np.all(whole == np.float32(2.0))
    behind = depthray.render(far_only, cam, method="naive")
    for method in depthray.METHODS:
        scene = depthray.Scene(mesh, method)
        # The near plane cut away: the square behind shows, as if the first were not there.
        cut = scene.render(cam.clipped(near=3.0), full=True)
        assert np.array_equal(cut.depth, behind), method
        assert np.all(cut.triangle_id >= 2), method
        assert np.array_equal(scene.render(cam.clipped(0.5, 4.0)), whole), method
        assert np.isinf(scene.render(cam.clipped(3.0, 4.0))).all(), method
        assert np.isinf(scene.render(cam.clipped(near=5.5))).all(), method
        d = scene.render(cam.clipped(near=3.0), depth="distance")
        assert np.array_equal(d, depthray.render(far_only, cam, method="naive", depth="distance"))
    # Panoramic: clip distances along the ray.
    ico_v, ico_f = icosahedron()
    ball = depthray.Mesh(ico_v * 4, ico_f)
    pano = depthray.Camera.equirectangular(16, 8, np.eye(4).tolist())
    assert np.isfinite(depthray.render(ball, pano.clipped(far=4.0), depth="distance")).all()
    # The faces lie between the inradius (0.7947 of the circumradius) and the circumradius.
    r = 4 * 0.951
    assert np.isinf(depthray.render(ball, pano.clipped(near=r + 1e-3), depth="distance")).all()
    assert np.isinf(depthray.render(ball, pano.clipped(far=r * 0.79), depth="distance")).all()


def test_clip_distances_travel_with_the_camera(tmp_path):
    import pickle

    cam = depthray.Camera(8, 6, K=[[9, 0, 4], [0, 9, 3], [0, 0, 1]],
                          world_from_camera=np.eye(4).tolist()).clipped(0.25, 7.5)
    assert (cam.near, cam.far) == (0.25, 7.5)
    assert pickle.loads(pickle.dumps(cam)) == cam
    v, f = _two_planes()
    mesh = depthray.Mesh(v, f)
    out = depthray.render_views(mesh, [cam], return_cameras=True)
    path = tmp_path / "cameras.json"
    views = [{"name": "c", "index": 0, "width": 8, "height": 6, "projection": "perspective",
              "depth_kind": "z", "K": cam.K, "world_from_camera": cam.world_from_camera,
              "files": {}, "near": 0.25, "far": 7.5}]
    path.write_text(json.dumps({"views": views}))
    assert depthray.load_cameras(path) == [("c", cam)]
    depthray.render_to_dir(mesh, tmp_path / "o", depthray.RenderParams(cameras=path))
    doc = json.loads((tmp_path / "o" / "cameras.json").read_text())
    assert (doc["views"][0]["near"], doc["views"][0]["far"]) == (0.25, 7.5)
    assert np.array_equal(np.load(tmp_path / "o" / "c.npy"), out[0][0])
    unclipped = json.loads((tmp_path / "o" / "cameras.json").read_text())
    assert "near" in unclipped["views"][0]
    for near, far in [(-1.0, 2.0), (2.0, 1.0), (float("nan"), 1.0), (np.inf, np.inf)]:
        with pytest.raises(ValueError, match="near"):
            cam.clipped(near, far)


def test_from_matrices_takes_the_clip_planes():
    view = np.eye(4)
    persp = depthray.Camera.from_matrices(view.tolist(), _gl_perspective(np.radians(60), 1, 3.0,
                                                                         4.5).tolist(), 32, 32)
    assert np.isclose(persp.near, 3.0) and np.isclose(persp.far, 4.5)
    infinite = _gl_perspective(np.radians(60), 1, 0.5, 10.0)
    infinite[2] = [0, 0, -1, -1.0]  # the limit far -> inf: P22 = -1, P23 = -2 near
    inf_cam = depthray.Camera.from_matrices(view.tolist(), infinite.tolist(), 32, 32)
    assert np.isclose(inf_cam.near, 0.5) and inf_cam.far == np.inf
    ortho = depthray.Camera.from_matrices(view.tolist(), _gl_ortho(-1, 1, -1, 1, -2, 6).tolist(),
                                          32, 32)
    assert ortho.near == 0.0 and np.isclose(ortho.far, 6.0)
    # OpenGL looks along -z: the two planes mirrored behind the camera, seen through [3, 4.5].
    v, f = _two_planes()
    v[:, 2] *= -1
    mirrored = depthray.Mesh(v, f)
    assert np.isinf(depthray.render(mirrored, persp)).all()
    deeper = depthray.Camera.from_matrices(view.tolist(), _gl_perspective(np.radians(60), 1, 3.0,
                                                                          10.0).tolist(), 32, 32)
    assert np.allclose(depthray.render(mirrored, deeper), 5.0, rtol=1e-6)


def test_lidar_rays_are_an_equirectangular_cameras_rows_at_the_beam_elevations():
    pose = depthray.Camera.look_at_pose([0.5, 0.2, -0.3], [1, 0.4, 2], [0, 1, 0])
    rows, width = 8, 24
    pano = depthray.Camera.equirectangular(width, rows, pose, azimuth_range=(-90, 270),
                                           elevation_range=(-25, 15))
    # The equirectangular camera's row elevations, top row first.
    elevations = 15 - (np.arange(rows) + 0.5) * 40 / rows
    o, d = depthray.lidar_rays(pose, elevations.tolist(), width, azimuth_range=(-90, 270))
    po, pd = pano.rays()
    assert o.shape == d.shape == (rows, width, 3)
    assert np.array_equal(o, po) and np.allclose(d, pd, atol=1e-12)
    assert np.allclose(np.linalg.norm(d, axis=2), 1.0)


def test_lidar_range_image_of_a_ground_plane_and_a_ring_of_walls():
    """A sensor 2 m above a ground plane (y up in the world: OpenGL-style pose), beams at
    -30..+10 degrees: downward beams hit the ground at 2 / sin(-el); upward ones miss."""
    ground = depthray.Mesh(np.array([[-50, 0, -50], [50, 0, -50], [50, 0, 50], [-50, 0, 50]],
                                    float), np.array([[0, 1, 2], [0, 2, 3]]))
    sensor = np.eye(4)
    sensor[1, 3] = 2.0  # OpenGL camera frame: y up, looking along -z
    elevations = [-30.0, -20.0, -10.0, 5.0, 10.0]
    o, d = depthray.lidar_rays(sensor.tolist(), elevations, 36, opengl=True)
    hits = depthray.Scene(ground, "bvh").cast_rays(o.reshape(-1, 3), d.reshape(-1, 3))
    rng = hits.t.reshape(len(elevations), 36)
    for i, el in enumerate(elevations):
        if el < 0:
            assert np.allclose(rng[i], 2 / np.sin(np.radians(-el)), rtol=1e-5), el
        else:
            assert np.isinf(rng[i]).all(), el
    eye = np.eye(4).tolist()
    for args, words in [(([], 8), "beam elevations"), (([95.0], 8), "within"),
                        (([float("nan")], 8), "within"), (([0.0], 0), "steps")]:
        with pytest.raises(ValueError, match=words):
            depthray.lidar_rays(eye, *args)
    with pytest.raises(ValueError, match="azimuth"):
        depthray.lidar_rays(eye, [0.0], 8, azimuth_range=(10, -10))


def test_panoramic_surface_outputs_lie_on_their_triangles():
    """normal, points and uv for equirectangular and fisheye cameras: each point is its ray's
    origin plus the distance along the unit ray, lies on the hit triangle's plane, and
    depth_to_points gives it back; normals are the triangles' unit normals."""
    v, f = icosahedron()
    v = v * 4 + np.array([0.3, -0.2, 0.1])
    mesh = depthray.Mesh(v, f)
    pose = depthray.Camera.look_at_pose([0.2, 0.1, -0.3], [1, 0.5, 2], [0, 1, 0])
    for cam in [depthray.Camera.equirectangular(48, 24, pose, elevation_range=(-60, 60)),
                depthray.Camera.fisheye(24, 24, 220.0, pose)]:
        r = depthray.Scene(mesh, "bvh").render(cam, depth="distance",
                                                outputs=["normal", "points", "uv"])
        hit = r.triangle_id >= 0
        assert hit.sum() > 0.5 * hit.size, cam.model
        o, d = cam.rays()
        assert np.allclose(np.linalg.norm(d[hit], axis=1), 1.0)  # panoramic rays are unit
        with np.errstate(invalid="ignore"):  # inf depth times a fisheye's zero ray
            want = o + d * r.depth[..., None]
        assert np.allclose(r.points[hit], want[hit], atol=1e-5), cam.model
        tri = v[f[r.triangle_id[hit]]]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        assert np.allclose(np.abs((normal * r.normal[hit]).sum(axis=1)), 1.0, atol=1e-5)
        plane = ((r.points[hit] - tri[:, 0]) * normal).sum(axis=1)
        assert np.abs(plane).max() < 1e-5, cam.model
        back = depthray.depth_to_points(r.depth, cam, kind="distance")
        assert np.allclose(back[hit], r.points[hit], atol=1e-5), cam.model
        assert np.isnan(r.points[~hit]).all() and np.isnan(r.normal[~hit]).all()
