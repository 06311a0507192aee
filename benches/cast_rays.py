"""Benchmark (not a test): `Scene.cast_rays` against Open3D's `RaycastingScene.cast_rays` on the
same rays in the same run, and a camera's rays through `cast_rays` against the packet renderer.

    python benches/cast_rays.py [--meshes PATH ...] [--rays 1000000] [--threads 1 2]
                                [--size 512] [--repeat 5] [--json benches/cast_rays.json]

Incoherent rays: origins uniform on a sphere of twice the mesh's bounding radius, targets
uniform in its bounding box, directions target - origin (not normalised). Coherent rays: the
`front` camera's pixels (`Camera.rays()`, an (H, W, 3) grid), through `cast_rays` as the grid
(4x4 packets) and as (N, 3) rows (single rays), through Open3D, and rendered by
`Scene("bvh").render`.

Each mesh and thread count runs in a fresh process (`RAYON_NUM_THREADS` for depthray, Open3D's
`nthreads`), so that both libraries get the same number of threads. Within it the runners
alternate (the first runner of a round rotates), after one warm-up call each; each timing is
the median of `--repeat` rounds. The answers are checked before anything is reported: hit masks
and `t` against Open3D's, and the camera's `cast_rays` against its rendered image bit for bit.
The load average (1, 5, 15 min) is recorded at the start and the end of the run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SHARED = Path(os.environ.get("DEPTHRAY_SHARED", Path(__file__).resolve().parents[1] / ".." / "shared"))
MESHES = [SHARED / "meshes" / "bun_zipper.ply", SHARED / "meshes" / "dragon_vrip.ply.gz"]


def incoherent_rays(mesh, n, seed=0):
    v = np.asarray(mesh.vertices, np.float64)
    lo, hi = v.min(0), v.max(0)
    c, r = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(n, 3))
    origins = c + 2 * r * s / np.linalg.norm(s, axis=1, keepdims=True)
    targets = rng.uniform(lo, hi, (n, 3))
    return origins, targets - origins


def alternate(runners, repeat):
    """Median time of each runner over `repeat` rounds (after one warm-up call each) and the
    answer of its last call."""
    out = {k: f() for k, f in runners.items()}
    times = {k: [] for k in runners}
    names = list(runners)
    for r in range(repeat):
        for k in names[r % len(names):] + names[:r % len(names)]:
            t0 = time.perf_counter()
            out[k] = runners[k]()
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}, out


def check_against_open3d(t_dr, t_o3d, what):
    agree = float(np.mean(np.isfinite(t_o3d) == np.isfinite(t_dr)))
    both = np.isfinite(t_o3d) & np.isfinite(t_dr)
    rel = float(np.median(np.abs(t_o3d[both] - t_dr[both]) / t_dr[both])) if both.any() else 0.0
    assert agree > 0.999, f"{what}: hit masks agree on only {agree:.4%} of rays"
    return agree, rel


def worker(a):
    """One mesh at one thread count; prints one JSON object."""
    import depthray

    threads = a.threads[0]

    mesh = depthray.load_mesh(a.mesh)
    scene = depthray.Scene(mesh, "bvh")
    o, d = incoherent_rays(mesh, a.rays)
    scene.cast_rays(o[:1], d[:1])  # builds the query BVH outside the timings
    cam = depthray.view_cameras(mesh, "front", size=a.size)[0][1]
    co, cd = cam.rays()  # (H, W, 3): cast_rays traces the grid in 4x4 packets where that pays
    res = {"mesh": Path(a.mesh).name, "triangles": mesh.num_triangles, "threads": threads,
           "rays": a.rays, "size": a.size}
    inc = {"depthray": lambda: scene.cast_rays(o, d)}
    fo, fd = co.reshape(-1, 3), cd.reshape(-1, 3)
    coh = {"depthray": lambda: scene.cast_rays(co, cd),
           "depthray flat": lambda: scene.cast_rays(fo, fd),
           "packet": lambda: scene.render(cam, threads=threads)}
    try:
        import open3d as o3d
    except ImportError:
        o3d = None
    if o3d is not None:
        o3s = o3d.t.geometry.RaycastingScene()
        o3s.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                          o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
        rays = o3d.core.Tensor(np.concatenate([o, d], 1).astype(np.float32))
        crays = o3d.core.Tensor(np.concatenate([co, cd], -1).reshape(-1, 6).astype(np.float32))
        inc["open3d"] = lambda: o3s.cast_rays(rays, nthreads=threads)
        coh["open3d"] = lambda: o3s.cast_rays(crays, nthreads=threads)
        res["open3d"] = o3d.__version__
    t, out = alternate(inc, a.repeat)
    res["incoherent_s"] = t
    if "open3d" in out:
        res["incoherent_agree"], res["incoherent_rel_t"] = check_against_open3d(
            out["depthray"].t, out["open3d"]["t_hit"].numpy(), "incoherent")
    t, out = alternate(coh, a.repeat)
    res["camera_s"] = t
    assert np.array_equal(out["depthray"].t.view(np.uint32),
                          np.asarray(out["packet"]).reshape(-1).view(np.uint32)), \
        "camera rays through cast_rays differ from the rendered image"
    for name in ("t", "triangle_id", "uv", "normal"):
        assert np.array_equal(getattr(out["depthray"], name), getattr(out["depthray flat"], name)), \
            f"the camera's rays as a grid and as (N, 3) rows differ in {name}"
    if "open3d" in out:
        res["camera_agree"], _ = check_against_open3d(
            out["depthray"].t, out["open3d"]["t_hit"].numpy(), "camera")
    print(json.dumps(res))


def show(r):
    inc, cam = r["incoherent_s"], r["camera_s"]
    print(f"{r['mesh']} ({r['triangles']} triangles), {r['threads']} thread(s)")
    for k, t in inc.items():
        print(f"  incoherent {k:9s} {t * 1e3:8.1f} ms  {r['rays'] / t / 1e6:6.2f} Mrays/s")
    if "open3d" in inc:
        print(f"  incoherent depthray / open3d time: {inc['depthray'] / inc['open3d']:.2f}")
    n = r["size"] ** 2
    for k, t in cam.items():
        print(f"  camera {r['size']}² {k:9s} {t * 1e3:8.1f} ms  {n / t / 1e6:6.2f} Mrays/s")
    print(f"  camera cast_rays / packet time: {cam['depthray'] / cam['packet']:.2f}"
          + (f", / open3d: {cam['depthray'] / cam['open3d']:.2f}" if "open3d" in cam else ""))
    if "depthray flat" in cam:
        print(f"  camera as (N, 3) rows / packet time: {cam['depthray flat'] / cam['packet']:.2f}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", nargs="+", default=[str(m) for m in MESHES])
    ap.add_argument("--rays", type=int, default=1_000_000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mesh", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a)
        return
    load_start = os.getloadavg()
    results = []
    for m in a.meshes:
        for n in a.threads:
            cmd = [sys.executable, __file__, "--worker", "--mesh", m, "--threads", str(n),
                   "--rays", str(a.rays), "--size", str(a.size), "--repeat", str(a.repeat)]
            env = dict(os.environ, RAYON_NUM_THREADS=str(n))
            p = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit(f"cast_rays.py: {m} at {n} thread(s) failed:\n{p.stderr[-3000:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            results.append(r)
            show(r)
    load_end = os.getloadavg()
    print(f"load average (1, 5, 15 min): start {load_start}, end {load_end}")
    if a.json:
        import depthray
        doc = {"command": "python benches/cast_rays.py " + " ".join(sys.argv[1:]),
               "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "cores": os.cpu_count(), "depthray": depthray.__version__,
               "load_avg_start": [round(x, 2) for x in load_start],
               "load_avg_end": [round(x, 2) for x in load_end],
               "results": results}
        Path(a.json).write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
