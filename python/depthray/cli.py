"""The ``depthray`` command line: ``render``, ``info``, ``batch``, ``retrieval``, ``paper``,
``bench``.

It parses arguments and calls the library; nothing else. View and render options are turned
into one :class:`depthray.RenderParams` (whose construction validates them), and every unset
option takes the core's default. Errors in the input (a bad mesh file, an unknown method, a
bad preset, an output folder that cannot be used) are reported as one line
``depthray: error: ...`` naming the file, with exit status 2; no traceback. Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Optional, Sequence

from . import _core
from ._core import __version__
from .api import (MAX_THREADS, METHODS, MESH_SUFFIXES, example_mesh_path, load_mesh, load_scene,
                  render_to_dir)
from ._core import RenderParams

_DEFAULTS = RenderParams()


def _size(s: str):
    try:
        w, h = s.lower().split("x", 1) if "x" in s.lower() else (s, s)
        w, h = int(w), int(h)
    except ValueError:
        w = h = 0
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size must be N or WxH with positive integers, got {s!r}")
    return w, h


def _count(s: str) -> int:
    try:
        n = int(s)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}")
    return n


def _threads(s: str) -> int:
    n = _count(s)
    if n > MAX_THREADS:
        raise argparse.ArgumentTypeError(f"at most {MAX_THREADS} threads, got {n} "
                                         f"(this machine has {os.cpu_count()} cores; 0 = all)")
    return n


def _out_dir(s: str) -> str:
    if not s.strip():
        raise argparse.ArgumentTypeError("the output directory must not be empty")
    return s


def _add_view_args(p: argparse.ArgumentParser) -> None:
    d = _DEFAULTS
    p.add_argument("--views", default=None,
                   help="view preset: front, cube, icosahedron, dodecahedron, fibonacci:N, ring:N "
                        f"(default: {d.views})")
    p.add_argument("--cameras", default=None, metavar="CAMERAS_JSON",
                   help="render the views of a cameras.json written by depthray instead of a "
                        "preset (at their own size and depth kind unless --size/--depth say "
                        "otherwise; --projection, --fov and --up do not apply)")
    p.add_argument("--size", type=_size, default=None,
                   help=f"image size N or WxH (default {d.width}x{d.height}, or the cameras')")
    p.add_argument("--projection", choices=["perspective", "orthographic"], default=None,
                   help=f"(default {d.projection})")
    p.add_argument("--fov", type=float, default=None,
                   help=f"vertical field of view in degrees, perspective only (default {d.fov:g})")
    p.add_argument("--up", choices=["y", "z"], default=None,
                   help=f"world up axis (default {d.up}); with z, 'front' looks along +y at the "
                        "mesh, z up in the image")
    p.add_argument("--method", default=None, choices=list(METHODS),
                   help=f"(default {d.method}: bvh or raster, whichever is faster for the job)")
    p.add_argument("--depth", choices=["z", "distance"], default=None,
                   help=f"depth along the optical axis or the ray (default {d.depth})")
    p.add_argument("--png-scale", type=float, default=None,
                   help="fixed png16 scale (value = depth * scale), e.g. 1000 for mm of a metre "
                        "mesh; default fits each view's depth range into 1..65535")
    p.add_argument("--max-triangles", type=_count, default=None,
                   help="refuse meshes with more triangles than this")


def _params(args, **extra) -> RenderParams:
    """The one parameter bundle of the options given (unset ones: the core's defaults)."""
    given = dict(views=args.views, size=args.size, projection=args.projection, fov=args.fov,
                 up=args.up, method=args.method, depth=args.depth, formats=args.format,
                 png_scale=args.png_scale, cameras=args.cameras, **extra)
    return RenderParams(**{k: v for k, v in given.items() if v is not None})


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="depthray", description="Depth images of triangle meshes.")
    ap.add_argument("--version", action="version", version=f"depthray {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    suffixes = " ".join(MESH_SUFFIXES)

    r = sub.add_parser("render", help="render depth images of one mesh")
    r.add_argument("mesh", nargs="?", help=f"mesh file ({suffixes}, optionally .gz); "
                                           "default: the bundled Spot")
    _add_view_args(r)
    r.add_argument("--format", default="npy,png16,preview",
                   help=f"comma-separated: {', '.join(_core.FORMATS)} (default npy,png16,preview)")
    r.add_argument("--triangle-ids", action="store_true", help="also write STEM_ids.npy (int32, -1 = miss)")
    r.add_argument("--stack", action="store_true", help="also write depth.npy, all views (V, H, W)")
    r.add_argument("--threads", type=_threads, default=0, help="threads (default 0 = all cores)")
    r.add_argument("--stats", action="store_true", help="gather and print statistics")
    r.add_argument("--overwrite", action="store_true",
                   help="replace an earlier depthray output in the output directory (a folder "
                        "holding anything else is always refused)")
    r.add_argument("-o", "--output", required=True, type=_out_dir,
                   help="output directory (absent, empty, or an earlier output with --overwrite)")

    i = sub.add_parser("info", help="counts, bounds, degeneracies and watertightness of a mesh")
    i.add_argument("mesh")
    i.add_argument("--json", action="store_true", help="print JSON")

    b = sub.add_parser("batch", help="render a dataset: many meshes, resumable, on all cores or "
                                     "a Dask cluster")
    b.add_argument("inputs", nargs="+", metavar="INPUT",
                   help=f"mesh files ({suffixes}, optionally .gz), directories (searched "
                        "recursively) or list files (@FILE or FILE.txt, one path a line)")
    b.add_argument("-o", "--output", required=True, type=_out_dir,
                   help="output directory; OUT/<relative path without extension>/ per mesh and "
                        "OUT/manifest.jsonl")
    _add_view_args(b)
    b.add_argument("--format", default="npy",
                   help=f"comma-separated: {', '.join(_core.FORMATS)} (default npy)")
    b.add_argument("--stack", action="store_true",
                   help="also write depth.npy per mesh: all views (V, H, W) float32")
    b.add_argument("--jobs", "-j", type=_threads, default=0,
                   help="worker processes, one mesh each at a time (default 0 = every core)")
    b.add_argument("--threads", type=_threads, default=None,
                   help="threads per render (default: cores // jobs, at least 1)")
    b.add_argument("--resume", action="store_true",
                   help="skip meshes already rendered with the same input bytes and parameters "
                        "(and those that failed with them: see --retry-failed)")
    b.add_argument("--retry-failed", action="store_true",
                   help="with --resume, render meshes that failed before again")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:PORT, or 'local' for a LocalCluster "
                        "of --jobs worker processes (needs depthray[dask])")
    b.add_argument("--retries", type=_count, default=2,
                   help="times a mesh is tried again when its worker dies (default 2)")
    b.add_argument("--quiet", "-q", action="store_true", help="no progress and no summary")
    b.add_argument("--progress-interval", type=float, default=10.0, metavar="SECONDS",
                   help="seconds between progress lines when stderr is not a terminal (default 10)")

    from .retrieval.command import add_arguments as add_retrieval_arguments

    add_retrieval_arguments(sub.add_parser(
        "retrieval", help="3D shape retrieval from depth views of a labelled dataset, scored as "
                          "SHREC scores it (NN, FT, ST, E, DCG, mAP)"))

    p = sub.add_parser("paper", help="reproduce the paper's Tables 1 and 2 and figures")
    p.add_argument("--meshes", default=None,
                   help="folder with the paper's meshes (default: ../shared/meshes beside the "
                        "checkout, or $DEPTHRAY_MESHES)")
    p.add_argument("--sample", type=_count, default=0,
                   help="naive RT traces every K-th row on meshes over 100k triangles and "
                        "scales up (default 0 = automatic: 16 there, 1 elsewhere)")
    p.add_argument("--size", type=_count, default=256)
    p.add_argument("--threads", type=_threads, default=0)
    p.add_argument("--framing", default="sphere",
                   help="sphere (bounding sphere fills the image) or box:F (the model's image-space "
                        "box fills the fraction F of the image); Table 2 also runs box:0.89")
    p.add_argument("-o", "--output", required=True, help="report path (Markdown); figures beside it")
    sub.add_parser("bench", help="benchmark the methods against Open3D, Embree, Mitsuba 3, trimesh",
                   add_help=False)
    return ap


def _cmd_info(args) -> int:
    t0 = time.perf_counter()
    mesh, report = load_mesh(args.mesh, report=True)
    load_s = time.perf_counter() - t0
    info = mesh.info()
    info.update({"file": args.mesh, "load_s": round(load_s, 4), "load_report": report})
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{args.mesh}")
    print(f"  format           {report['format']}{' (gzip)' if report['gzipped'] else ''}, "
          f"loaded in {load_s:.3f} s")
    print(f"  vertices         {info['vertices']:,} ({info['unreferenced_vertices']:,} unreferenced)")
    print(f"  triangles        {info['triangles']:,} ({info['degenerate_triangles']:,} zero-area)")
    lo, hi = info["bounds_min"], info["bounds_max"]
    print("  bounds           " + " .. ".join("(" + ", ".join(f"{c:.6g}" for c in b) + ")" for b in (lo, hi)))
    print(f"  watertight       {'yes' if info['watertight'] else 'no'} "
          f"({info['boundary_edges']:,} boundary edges, {info['nonmanifold_edges']:,} non-manifold)")
    if report["polygons_triangulated"] or report["faces_dropped"]:
        print(f"  loader fixed     {report['polygons_triangulated']:,} polygons fan-triangulated, "
              f"{report['faces_dropped']:,} faces with < 3 corners dropped")
    for n in report["notes"]:
        print(f"  note             {n}")
    return 0


def _cmd_render(args) -> int:
    from .dataset.placement import staged_output

    params = _params(args, triangle_ids=args.triangle_ids, stack=args.stack, stats=args.stats)
    path = args.mesh or str(example_mesh_path())
    # The file's instances (glTF nodes, OBJ groups), so that instance ids name them.
    instances = load_scene(path, max_triangles=args.max_triangles)
    with staged_output(args.output, overwrite=args.overwrite) as staging:
        summary = render_to_dir(instances, staging, params, threads=args.threads)
    print(f"{path}: {summary['views']} view(s) {summary['width']}x{summary['height']} with "
          f"{summary['method']}{' (auto)' if params.method == 'auto' else ''} in "
          f"{summary['render_s']:.3f} s -> {args.output}")
    if args.stats:
        s = summary["stats"]
        print(f"  rays {s['rays']:,}  hit pixels {s['hit_pixels']:,}  ray-triangle tests "
              f"{s['ray_triangle_tests']:,}  depth updates {s['depth_updates']:,}  bbox tests "
              f"{s['bbox_tests']:,}  nodes visited {s['nodes_visited']:,}  fragments "
              f"{s['fragments']:,}")
        print(f"  successful hit rate {100 * s['hit_rate']:.2f}%  build {summary['build_s']:.4f} s  "
              f"prepare {s['prepare_s']:.4f} s  search {s['search_s']:.4f} s  "
              f"trace {s['trace_s']:.4f} s")
    return 0


def _cmd_batch(args) -> int:
    """Exit status 0 when every mesh is ok, 1 when any failed (in this run, or before and
    skipped by --resume) or there was nothing to render, 130 when interrupted."""
    from .dataset import batch

    s = batch(args.inputs, args.output, _params(args, stack=args.stack), jobs=args.jobs,
              threads=args.threads, client=args.scheduler, resume=args.resume,
              retry_failed=args.retry_failed, retries=args.retries,
              max_triangles=args.max_triangles,
              progress="none" if args.quiet else "auto",
              progress_interval=args.progress_interval)
    if not args.quiet:
        print(f"depthray batch: {s}; manifest {s.manifest}")
    if s.interrupted:
        return 130
    if s.total == 0:
        print(f"depthray: error: no mesh files ({', '.join(MESH_SUFFIXES)}, optionally .gz) "
              f"found in {', '.join(args.inputs)}", file=sys.stderr)
        return 1
    return 0 if s.failed == 0 and s.failed_before == 0 else 1


def _cmd_retrieval(args) -> int:
    from .retrieval.command import main_from_args

    return main_from_args(args)


def _cmd_paper(args) -> int:
    from .paper import reproduce

    reproduce(meshes=args.meshes, output=args.output, size=args.size, sample=args.sample,
              threads=args.threads, framing=args.framing, log=print)
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["bench"]:
        from .bench import main as bench_main

        return bench_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return {"info": _cmd_info, "render": _cmd_render, "paper": _cmd_paper,
                "batch": _cmd_batch, "retrieval": _cmd_retrieval}[args.command](args)
    except (ValueError, OSError, MemoryError) as e:
        print(f"depthray: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("depthray: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
