"""Benchmark (not a test): what the per-pixel surface outputs cost beside depth.

    python benches/outputs.py [--meshes DIR] [--size 512] [--rounds 7] [-o benches/outputs.json]

For Spot (bundled) and the Stanford Bunny and Dragon (from ``--meshes``, default
``shared/meshes`` beside the checkout, skipped when absent): one prepared ``auto`` scene per
mesh, the ``front`` view at ``--size``², rendered as depth only (``Scene.render``), with
``outputs=["normal", "points"]`` and with every output (normal, points, uv). The three
alternate within each round; the median of ``--rounds`` rounds after a warm-up is reported,
with the ratio to depth only measured in the same rounds. Every output's depth is checked to
equal the depth-only image bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import depthray

ROOT = Path(__file__).resolve().parents[1]
MESHES = {"bunny": "bun_zipper.ply", "dragon": "dragon_vrip.ply.gz"}
VARIANTS = {"depth": None, "normal+points": ["normal", "points"],
            "all": ["normal", "points", "uv"]}


def measure(mesh, size: int, rounds: int) -> dict:
    _, cam = depthray.view_cameras(mesh, "front", size=size)[0]
    scene = depthray.Scene(mesh, "auto", 1, size, size)
    depth = scene.render(cam)
    times = {k: [] for k in VARIANTS}
    for r in range(rounds + 1):
        for name, outputs in VARIANTS.items():
            t0 = time.perf_counter()
            out = scene.render(cam) if outputs is None else scene.render(cam, outputs=outputs)
            dt = time.perf_counter() - t0
            d = out if outputs is None else out.depth
            if d.tobytes() != depth.tobytes():
                raise SystemExit(f"outputs bench: {name} changed the depth image")
            if r:
                times[name].append(dt)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"triangles": mesh.num_triangles, "method": scene.method, "size": size,
            "ms": {k: 1000 * v for k, v in med.items()},
            "ratio": {k: med[k] / med["depth"] for k in VARIANTS}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=Path, default=Path(os.environ.get(
        "DEPTHRAY_MESHES", ROOT.parent / "shared" / "meshes")))
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "benches" / "outputs.json")
    a = ap.parse_args()
    meshes = {"spot": depthray.example_mesh_path()}
    meshes.update({k: a.meshes / v for k, v in MESHES.items() if (a.meshes / v).is_file()})
    load0 = os.getloadavg()
    results = {}
    for name, path in meshes.items():
        results[name] = measure(depthray.load_mesh(path), a.size, a.rounds)
        r = results[name]
        print(f"{name:8} {r['triangles']:>9,} {r['method']:7} "
              + "  ".join(f"{k} {r['ms'][k]:.2f} ms ({r['ratio'][k]:.2f}x)" for k in VARIANTS))
    doc = {"command": "python benches/outputs.py " + " ".join(sys.argv[1:]),
           "date": time.strftime("%Y-%m-%d %H:%M"), "cores": os.cpu_count(),
           "python": platform.python_version(),
           "load_avg_start": [round(x, 2) for x in load0],
           "load_avg_end": [round(x, 2) for x in os.getloadavg()],
           "rounds": a.rounds, "results": results}
    a.output.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
