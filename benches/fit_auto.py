"""Fits the cost model of the `auto` method (`crates/depthray/src/methods/auto.rs`) to a
`depthray bench` result, so that its constants come from a measured run, not from guesses.

    python benches/fit_auto.py out/bench/bench.json [more bench.json ...]

For `bvh` and for `raster`, the time per view of every job at the largest thread count (of every
run given: several runs average out the noise of a shared machine) is fitted
as `a*T + b*P + c*min(T, P)` (T triangles, P pixels), by least squares on the relative error
(each row divided by its measured time); the BVH build per triangle is the median over the jobs.
Jobs that `bvh` traces ray by ray (P * SINGLE_RAYS < T, `TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS` in
`methods/bvh/traverse.rs`) are fitted apart, as a time per ray (the median over them).
Prints the coefficients in nanoseconds, and the model against every measured job.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

SINGLE_RAYS = 12  # bvh's TRIANGLES_PER_PIXEL_FOR_SINGLE_RAYS


def pixels(r: dict) -> int:
    side = int(r["job"].split("x")[1].split("²")[0])
    return side * side


def single_rays(r: dict) -> bool:
    return r["runner"] == "bvh" and pixels(r) * SINGLE_RAYS < r["triangles"]


def fit(results: list, method: str, threads: int):
    rows = [r for r in results if r["kind"] == "depthray" and r["runner"] == method and r["threads"] == threads
            and not single_rays(r)]
    if len(rows) < 3:
        sys.exit(f"fit_auto: need at least 3 jobs of {method!r} at {threads} threads, found {len(rows)}")
    a, y, labels, builds = [], [], [], []
    for r in rows:
        t, p = r["triangles"], pixels(r)
        a.append([t, p, min(t, p)])
        y.append(r["per_view_s"])
        labels.append(f'{r["mesh"]:8} {r["job"]}')
        builds.append(r["build_s"] / t)
    a, y = np.array(a, float), np.array(y)
    coef, *_ = np.linalg.lstsq(a / y[:, None], np.ones(len(y)), rcond=None)
    return coef, float(np.median(builds)), labels, a @ coef, y


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bench_json", nargs="+", help="bench.json written by `depthray bench`")
    args = ap.parse_args(argv)
    results = []
    for path in args.bench_json:
        try:
            with open(path) as f:
                results += json.load(f)["results"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            sys.exit(f"fit_auto: cannot read {path}: {e}")
    threads = max(r["threads"] for r in results)
    for method in ("bvh", "raster"):
        coef, build, labels, pred, meas = fit(results, method, threads)
        print(f"{method} ({threads} threads): per triangle {coef[0] * 1e9:.2f} ns, per pixel {coef[1] * 1e9:.2f} ns, "
              f"per min(T, P) {coef[2] * 1e9:.2f} ns; build {build * 1e6:.3f} us per triangle")
        for lab, p, m in zip(labels, pred, meas):
            print(f"    {lab:28} measured {m * 1e3:7.2f} ms  model {p * 1e3:7.2f} ms  {100 * (p - m) / m:+6.1f} %")
    single = [r for r in results if r["kind"] == "depthray" and r["threads"] == threads and single_rays(r)]
    if single:
        per_ray = np.median([r["per_view_s"] / pixels(r) for r in single])
        print(f"bvh ray by ray ({threads} threads): {per_ray * 1e9:.1f} ns per ray (BVH_PER_SINGLE_RAY), from "
              + ", ".join(f'{r["mesh"]} {r["job"]}' for r in single))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
