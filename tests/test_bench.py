"""The benchmark harness's own logic (no peers needed): its image comparison, a job run with
depthray's methods on the bundled Spot, and the Markdown report."""

from __future__ import annotations

import numpy as np

import depthray
from depthray import bench


def test_compare_counts_mask_and_depth_differences():
    z = np.array([[1.0, 2.0, np.inf], [4.0, 5.0, 6.0]], np.float32)
    ids = np.array([[0, 1, -1], [3, 4, 5]], np.int32)
    rz, rids = z.copy(), ids.copy()
    assert bench._compare(z, ids, rz, rids) == (0, 0.0, 0)
    rids[0, 2], rz[0, 2] = 9, 3.0  # a hit the other image misses
    rz[1, 0] = 4.0 * (1 + 1e-6)  # f32 rounding: not counted as a different surface
    rz[1, 1] = 4.0  # another surface: 25 % off
    mism, err, far = bench._compare(z, ids, rz, rids)
    assert mism == 1 and far == 1
    assert abs(err - 0.25) < 1e-6


def test_run_job_times_and_checks_every_depthray_method():
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    runners = [bench._ours(m, 1) for m in ("auto", "bvh", "raster")]
    job = ("3 x 48² persp", "fibonacci:3", 48, "perspective")
    res = bench.run_job("spot", mesh, None, None, job, 1, runners, 1, lambda _: None)
    assert [r.runner for r in res] == ["auto", "bvh", "raster"]
    for r in res:
        assert r.per_view_s > 0 and r.total_s >= r.per_view_s and r.mrays_s > 0
        # Spot is a closed mesh seen from outside: no exact ties on edges in 3 x 48² views.
        assert r.mask_mismatch_vs_naive == 0 and r.naive_rows == 48
        assert r.mask_mismatch_vs_embree is None  # no peer among the runners: nothing to compare
    md = bench._markdown({"machine": {"cpu": "test", "cores": 1, "depthray": "x", "python": "3", "date": "d"},
                          "missing_peers": ["all"], "results": [vars(r) for r in res], "memory": []})
    table = [ln for ln in md.splitlines() if ln.startswith("|")]
    # Header, separator and one row per runner, every row as wide as the header.
    assert len(table) == 2 + len(res)
    assert len({ln.count("|") for ln in table}) == 1


def test_run_job_times_render_many_runners_against_a_floor():
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    runners = [bench._ours("raster", 1), bench._ours_many("raster", 1)]
    job = ("4 x 32² persp", "fibonacci:4", 32, "perspective")
    res = bench.run_job("spot", mesh, None, None, job, 1, runners, 1, lambda _: None)
    assert [r.runner for r in res] == ["raster", "raster many"]
    for r in res:
        assert r.mask_mismatch_vs_naive == 0
        assert r.floor_per_view_s > 0 and r.floor_multiple == r.per_view_s / r.floor_per_view_s
