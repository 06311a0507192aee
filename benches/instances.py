"""Benchmark (not a test): memory and speed of scenes whose instances share geometry.

    python benches/instances.py [--mesh PATH] [--size 512] [--instances 100] [--merged 10]
                                [--rounds 5] [-o benches/instances.json]

Memory: each case in a fresh process (peak resident set, VmHWM): load the mesh, build a `bvh`
scene, render one view. Cases: the mesh alone; `--instances` instances of it (shared
geometry); `--merged` instances shared and the same instances merged into one mesh (what
`bvh` cost before it shared geometry; a hundred merged Dragons need about 8 GB, so the merged
case is measured at `--merged` instances). Speed: in one process, the shared scene and the
merged mesh of `--merged` instances, views alternating, median of `--rounds`, every image
checked bit for bit against the other. The instances are rotated about y, scaled and moved on
a grid, and the camera looks at the whole grid.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from depthray.bench import _peak_mb as peak_mb, _rss_mb as rss_mb, reset_peak

DEFAULT_MESH = Path(os.environ.get("DEPTHRAY_MESHES", Path(__file__).resolve().parents[1].parent
                                   / "shared" / "meshes")) / "dragon_vrip.ply.gz"


def layout(mesh, n: int):
    """`n` transforms on a grid (rotated about y, scaled) and a camera over the grid."""
    import depthray
    v = mesh.vertices.astype(np.float64)
    lo, hi = v.min(0), v.max(0)
    side = float((hi - lo).max())
    centre = 0.5 * (lo + hi)
    cols = int(np.ceil(np.sqrt(n)))
    items = []
    for k in range(n):
        a, s = 0.37 * k, 1.0 + 0.05 * (k % 5)
        m = np.eye(4)
        m[:3, :3] = s * np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        m[:3, 3] = -m[:3, :3] @ centre + [1.3 * side * (k % cols), 0.0, -1.3 * side * (k // cols)]
        items.append(m)
    span = 1.3 * side * max(cols - 1, 0) + side
    target = np.array([0.5 * (span - side), 0.0, -0.5 * (span - side)])
    eye = target + np.array([0.0, 0.8, 1.0]) * 1.1 * span
    pose = depthray.Camera.look_at_pose(eye.tolist(), target.tolist(), [0, 1, 0])
    return items, pose


def camera(pose, size: int):
    import depthray
    f = 0.5 * size / np.tan(np.radians(25))
    return depthray.Camera(size, size, f, f, size / 2, size / 2, world_from_camera=pose)


def probe(case: str, path: str, n: int, size: int) -> dict:
    import depthray
    mesh = depthray.load_mesh(path)
    transforms, pose = layout(mesh, n)
    cam = camera(pose, size)
    items = [(mesh, m) for m in transforms]
    reset_peak()
    base = rss_mb()
    t0 = time.perf_counter()
    if case == "merged":
        scene = depthray.Scene(depthray._core.merge_instances(items), "bvh")
    elif case == "one":
        scene = depthray.Scene(mesh, "bvh")
    else:
        scene = depthray.Scene(items, "bvh")
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    depth = scene.render(cam)
    render = time.perf_counter() - t1
    peak = peak_mb()
    return {"case": case, "instances": n, "triangles": n * mesh.num_triangles,
            "shares_geometry": bool(scene.shares_geometry), "build_s": build, "render_s": render,
            "hits": int(np.isfinite(depth).sum()), "loaded_mb": base, "peak_mb": peak,
            "increment_mb": peak - base}


def speed(path: str, n: int, size: int, rounds: int) -> dict:
    import depthray
    mesh = depthray.load_mesh(path)
    transforms, pose = layout(mesh, n)
    cam = camera(pose, size)
    items = [(mesh, m) for m in transforms]
    shared = depthray.Scene(items, "bvh")
    merged = depthray.Scene(depthray._core.merge_instances(items), "bvh")
    times = {"shared": [], "merged": []}
    for r in range(rounds + 1):  # round 0 warms up
        out = {}
        for name, scene in (("shared", shared), ("merged", merged)) if r % 2 else \
                (("merged", merged), ("shared", shared)):
            t = time.perf_counter()
            out[name] = scene.render(cam, full=True)
            if r:
                times[name].append(time.perf_counter() - t)
        a, b = out["shared"], out["merged"]
        assert np.array_equal(a.depth.view(np.uint32), b.depth.view(np.uint32)), "depth differs"
        hit = a.instance_id >= 0
        assert np.array_equal(a.instance_id[hit] * mesh.num_triangles + a.triangle_id[hit],
                              b.triangle_id[hit]), "triangle ids differ"
    ms = {k: 1e3 * statistics.median(v) for k, v in times.items()}
    return {"instances": n, "size": size, "rounds": rounds, "shared_ms": ms["shared"],
            "merged_ms": ms["merged"], "ratio": ms["shared"] / ms["merged"],
            "build_shared_s": shared.build_s, "build_merged_s": merged.build_s,
            "identical": True}


def run_probe(args: list) -> dict:
    p = subprocess.run([sys.executable, __file__, *map(str, args)], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{args}: failed: {p.stderr.strip()[-800:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mesh", default=str(DEFAULT_MESH))
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--instances", type=int, default=100)
    ap.add_argument("--merged", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--probe", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("-o", "--output", default="benches/instances.json")
    a = ap.parse_args()
    if a.probe == "speed":
        print(json.dumps(speed(a.mesh, a.n, a.size, a.rounds)))
        return 0
    if a.probe:
        print(json.dumps(probe(a.probe, a.mesh, a.n, a.size)))
        return 0
    common = ["--mesh", a.mesh, "--size", a.size]
    cases = []
    for case, n in (("one", 1), ("shared", a.instances), ("shared", a.merged),
                    ("merged", a.merged)):
        rec = run_probe(["--probe", case, "--n", n, *common])
        cases.append(rec)
        print(f"{case:6} x{n:<4} {rec['triangles']:>11,} triangles: peak {rec['peak_mb']:.0f} MB "
              f"(+{rec['increment_mb']:.0f} over the loaded mesh), build {rec['build_s']:.2f} s, "
              f"{a.size}² view {rec['render_s']:.2f} s")
    sp = run_probe(["--probe", "speed", "--n", a.merged, "--rounds", a.rounds, *common])
    print(f"speed x{a.merged}: shared {sp['shared_ms']:.0f} ms, merged {sp['merged_ms']:.0f} ms "
          f"per view (x{sp['ratio']:.2f}), images identical")
    doc = {"command": "python benches/instances.py " + " ".join(sys.argv[1:]),
           "date": time.strftime("%Y-%m-%d"), "mesh": Path(a.mesh).name, "size": a.size,
           "machine": {"cpu": platform.processor() or platform.machine(),
                       "cores": os.cpu_count(), "load": os.getloadavg()[0]},
           "cases": cases, "speed": sp}
    Path(a.output).parent.mkdir(parents=True, exist_ok=True)
    Path(a.output).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
