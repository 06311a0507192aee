"""Shape retrieval on the SHREC'07 watertight subset: every pipeline, its PSB scores and time.

Runs each descriptor alone (its own renders, its own distances), then the default fusion; each
is scored with and without k-reciprocal re-ranking. Time is wall-clock for the whole run of that
pipeline (load, CPCA, render, describe, distances, re-ranking) and CPU seconds of this process,
with the ratio of each pipeline's time to the depth buffer's (the baseline, measured in the same
run). A benchmark, not a test: it never fails on a number.

    .venv/bin/python benches/retrieval.py [--data DIR] [--size 64] [--views 20] [--jobs 2]
                                          [--lfd-count 2] [--out OUT]

``--data`` defaults to ``../shared/datasets/shrec07-subset`` beside the checkout. ``--out``
keeps the default pipeline's files (metrics.json, distances.npy, plot, report.md).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from depthray import retrieval
from depthray.retrieval import metrics

ROOT = Path(__file__).resolve().parents[1]
PIPELINES = ("dbd", "lfd", "bof", retrieval.DEFAULT_PIPELINE)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "datasets"
                    / "shrec07-subset")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--views", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--lfd-count", type=int, default=1,
                    help="light fields per model (also runs lfd with this count if > 1)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the rows as JSON (benches/retrieval.json is what "
                         "`depthray bench --write-md` shows on the benchmark page)")
    args = ap.parse_args()
    if not (args.data / "labels.csv").is_file():
        print(f"retrieval bench: {args.data}/labels.csv not found", file=sys.stderr)
        return 2
    runs = [(p, 1) for p in PIPELINES]
    if args.lfd_count > 1:
        runs.insert(2, ("lfd", args.lfd_count))
    rows = []
    for spec, count in runs:
        t, c = time.perf_counter(), time.process_time()
        out = args.out if spec == retrieval.DEFAULT_PIPELINE else None
        r = retrieval.run(args.data, args.data / "labels.csv", out, views=args.views,
                          size=args.size, pipeline=spec, lfd_count=count, jobs=args.jobs)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        base = spec.split(":")[0]
        for name in (base, base + ":rerank"):
            label = name + (f" ({count} light fields)" if count > 1 else "")
            rows.append((label, r.variants[name], wall, cpu, len(r.labels)))
    base_wall = rows[0][2]
    n = rows[0][4]
    print(f"{args.data.name}: {n} models, {args.size}x{args.size} images, {args.views} bof "
          f"views, jobs {args.jobs}, {os.cpu_count()} cores")
    head = f"{'pipeline':<34}" + "".join(f"{m:>7}" for m in metrics.METRICS)
    print(head + f"{'wall s':>9}{'cpu s':>8}{'x dbd':>7}{'ms/mesh':>9}")
    for label, m, wall, cpu, _ in rows:
        print(f"{label:<34}" + "".join(f"{m[k]:7.3f}" for k in metrics.METRICS)
              + f"{wall:9.1f}{cpu:8.1f}{wall / base_wall:7.1f}{1000 * wall / n:9.0f}")
    print("(wall and cpu: the whole run of that pipeline; the two rows of a pipeline share "
          "one run; re-ranking is a few ms)")
    if args.json is not None:
        doc = {"command": "python benches/retrieval.py " + " ".join(sys.argv[1:]),
               "date": time.strftime("%Y-%m-%d"), "dataset": args.data.name, "models": n,
               "size": args.size, "views": args.views, "jobs": args.jobs,
               "metrics": list(metrics.METRICS),
               "rows": [{"pipeline": label, **{k: float(m[k]) for k in metrics.METRICS},
                         "wall_s": wall, "cpu_s": cpu} for label, m, wall, cpu, _ in rows]}
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        os.replace(tmp, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
