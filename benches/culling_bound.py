"""Benchmark (not a test): how fast `raster` would render a view if it skipped, at no cost,
what the view's final image proves hidden: a bound on what occlusion culling can buy.

    python benches/culling_bound.py [--meshes PATH ...] [--size 256] [--views 20]
                                    [--clusters 16 64] [--group 64] [--repeat 5] [--json PATH]

Per mesh, for every view of `fibonacci:V` at one thread (each time the best of `--repeat`
renders, the scene prepared before the clock starts), the time of `raster` rendering:

- *full*: the whole mesh, in a scene made for the V views (as `render_views` makes it);
- *visible C-clusters*: only the clusters (runs of C triangles in the Morton order of their
  centroids) that the final depth image does not prove hidden. A cluster with every corner in
  front of the camera is hidden when its screen box (its corners' projections) holds no pixel
  centre, or when every centre in it has a final depth nearer than its nearest corner;
- *winning triangles*: only the triangles that win a pixel of the final image;
- *two-phase*: with the views in a nearest-neighbour chain of viewing directions, the clusters
  two-phase occlusion culling would draw: those of the groups (runs of `--group` triangles in
  the same order) that won a pixel of the previous view, and the clusters that the depth image
  of these alone does not prove hidden (the first view of the chain is left out).

Each subset renders as a mesh of its own (its vertices renumbered), so what is timed is only
the drawing of what a culling scheme keeps; the culling itself is free. Every subset's image is
compared with the full image (pixels whose depth differs: a subset that dropped a winner would
show here; ties between triangles at one depth can differ too).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import depthray

SHARED = Path(os.environ.get("DEPTHRAY_SHARED", Path(__file__).resolve().parents[1] / ".." / "shared"))
MESHES = [SHARED / "meshes" / "bun_zipper.ply", SHARED / "meshes" / "dragon_vrip.ply.gz"]


def _spread(x):
    """The 10 bits of each `x` spread to every third bit (Morton code, one axis)."""
    x = x & 0x3FF
    x = (x | (x << 16)) & 0x30000FF
    x = (x | (x << 8)) & 0x300F00F
    x = (x | (x << 4)) & 0x30C30C3
    return (x | (x << 2)) & 0x9249249


def morton_order(v, f):
    """Triangle indices sorted by the Morton code of their centroids (ties in mesh order)."""
    c = v[f].mean(1)
    lo, hi = c.min(0), c.max(0)
    q = ((c - lo) / max((hi - lo).max(), 1e-300) * 1023).astype(np.uint64)
    code = _spread(q[:, 0]) | (_spread(q[:, 1]) << 1) | (_spread(q[:, 2]) << 2)
    return np.argsort(code, kind="stable")


def range_max_table(a):
    """`t[i][j][r, c]`: the largest of `a[r:r + 2**i, c:c + 2**j]` (clipped to `a`)."""
    rows = [a]
    while (1 << len(rows)) <= a.shape[0]:
        p, s = rows[-1], 1 << (len(rows) - 1)
        n = p.copy()
        n[:-s] = np.maximum(p[:-s], p[s:])
        rows.append(n)
    table = []
    for r in rows:
        cols = [r]
        while (1 << len(cols)) <= a.shape[1]:
            p, s = cols[-1], 1 << (len(cols) - 1)
            n = p.copy()
            n[:, :-s] = np.maximum(p[:, :-s], p[:, s:])
            cols.append(n)
        table.append(cols)
    return table


def unhidden(v, f, order, size, cam, depth):
    """The triangles of every cluster (`size` consecutive triangles of `order`) that `depth`
    (the view's z image, misses inf) does not prove hidden, as a mask over the triangles."""
    w2c = np.linalg.inv(np.asarray(cam.world_from_camera))
    k = np.asarray(cam.K)
    pc = v @ w2c[:3, :3].T + w2c[:3, 3]
    u = k[0, 0] * pc[:, 0] / pc[:, 2] + k[0, 2]
    w = k[1, 1] * pc[:, 1] / pc[:, 2] + k[1, 2]
    n = len(order)
    padded = np.concatenate([order, np.repeat(order[-1:], (-n) % size)])
    corners = f[padded].reshape(-1, size * 3)
    h, wd = depth.shape
    c0 = np.clip(np.ceil(u[corners].min(1) - 0.5), 0, wd).astype(int)
    c1 = np.clip(np.floor(u[corners].max(1) - 0.5), -1, wd - 1).astype(int)
    r0 = np.clip(np.ceil(w[corners].min(1) - 0.5), 0, h).astype(int)
    r1 = np.clip(np.floor(w[corners].max(1) - 0.5), -1, h - 1).astype(int)
    nearest = pc[corners, 2].min(1)
    # Projections say nothing of a cluster with a corner at or behind the eye: kept.
    front = nearest > 0
    some = (c0 <= c1) & (r0 <= r1) & front
    table = range_max_table(np.where(np.isfinite(depth), depth, np.inf).astype(np.float64))
    kr = np.floor(np.log2(np.maximum(r1 - r0 + 1, 1))).astype(int)
    kc = np.floor(np.log2(np.maximum(c1 - c0 + 1, 1))).astype(int)
    top = np.full(len(c0), np.inf)
    for i in np.unique(kr[some]):
        for j in np.unique(kc[some & (kr == i)]):
            sel = some & (kr == i) & (kc == j)
            t = table[i][j]
            a, b = r0[sel], r1[sel] - (1 << i) + 1
            c, d = c0[sel], c1[sel] - (1 << j) + 1
            top[sel] = np.maximum(np.maximum(t[a, c], t[b, c]), np.maximum(t[a, d], t[b, d]))
    keep = np.zeros(n, bool)
    keep[padded.reshape(-1, size)[~front | (some & ~(top < nearest))].ravel()] = True
    return keep


def submesh(v, f, mask):
    used, inv = np.unique(f[mask], return_inverse=True)
    return depthray.Mesh(v[used].astype(np.float32), inv.reshape(-1, 3).astype(np.uint32))


def best_render(scene, cam, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = scene.render(cam, threads=1, full=True)
        best = min(best, time.perf_counter() - t)
    return best, out


def chain(cams):
    """The cameras in a greedy nearest-neighbour chain of viewing directions, from the first."""
    d = np.array([np.asarray(c.world_from_camera)[:3, 2] for c in cams])
    left, order = list(range(1, len(cams))), [0]
    while left:
        j = max(left, key=lambda k: d[order[-1]] @ d[k])
        order.append(j)
        left.remove(j)
    return [cams[i] for i in order]


def run_mesh(path, args):
    mesh = depthray.load_mesh(path)
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    cams = chain([c for _, c in depthray.view_cameras(mesh, f"fibonacci:{args.views}", size=args.size)])
    plan = (args.views, args.size, args.size)
    full = depthray.Scene(mesh, "raster", *plan)
    order = morton_order(v, f)
    position = np.empty(len(f), np.int64)
    position[order] = np.arange(len(f))
    visible = {c: f"visible {c}-clusters" for c in args.clusters}
    two_phase = f"two-phase ({args.clusters[0]}-clusters, {args.group}-groups)"
    rows = {"full": []} | {name: [] for name in visible.values()}
    rows |= {"winning triangles": [], two_phase: []}
    kept = {k: [] for k in rows}
    differ = {k: 0 for k in rows}
    previous = None

    def subset(name, cam, mask, image):
        t, out = best_render(depthray.Scene(submesh(v, f, mask), "raster", *plan), cam, args.repeat)
        rows[name].append(t)
        kept[name].append(mask.mean())
        differ[name] += int((np.asarray(out.depth) != image).sum())

    for cam in cams:
        t, out = best_render(full, cam, args.repeat)
        image, ids = np.asarray(out.depth), np.asarray(out.triangle_id)
        rows["full"].append(t)
        kept["full"].append(1.0)
        for c in args.clusters:
            subset(visible[c], cam, unhidden(v, f, order, c, cam, image), image)
        winners = np.zeros(len(f), bool)
        winners[np.unique(ids[ids >= 0])] = True
        subset("winning triangles", cam, winners, image)
        if previous is not None:
            first = np.zeros(len(f), bool)
            first[order[previous[np.arange(len(f)) // args.group]]] = True
            z1 = np.asarray(depthray.Scene(submesh(v, f, first), "raster").render(cam, threads=1))
            drawn = first | unhidden(v, f, order, args.clusters[0], cam, z1)
            subset(two_phase, cam, drawn, image)
        previous = np.zeros(-(-len(f) // args.group), bool)
        previous[position[np.unique(ids[ids >= 0])] // args.group] = True
    return {
        "mesh": Path(path).name,
        "triangles": len(f),
        "size": args.size,
        "views": args.views,
        "rows": [{"subset": k, "ms_per_view": 1e3 * float(np.mean(rows[k])),
                  "triangles_kept": float(np.mean(kept[k])), "pixels_differing": differ[k]}
                 for k in rows],
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", nargs="+", default=[str(m) for m in MESHES])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--views", type=int, default=20)
    ap.add_argument("--clusters", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--group", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    missing = [m for m in args.meshes if not Path(m).is_file()]
    if missing:
        sys.exit(f"culling_bound: no such mesh file: {', '.join(missing)}")
    results = []
    for path in args.meshes:
        r = run_mesh(path, args)
        results.append(r)
        print(f"{r['mesh']} ({r['triangles']:,} triangles), {r['views']} views at {r['size']}², "
              "one thread, ms a view (mean over the views of the best of each):")
        for row in r["rows"]:
            print(f"  {row['subset']:<34} {row['ms_per_view']:7.2f}   {row['triangles_kept']:6.1%} "
                  f"of the triangles, {row['pixels_differing']} pixels differ")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
