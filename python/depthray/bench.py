"""``depthray bench``: depthray's methods against the peers users would otherwise pick — Open3D's
``RaycastingScene`` and embreex (both Embree 4), Mitsuba 3 (``llvm_ad_rgb``), trimesh — on the
same meshes, cameras, image sizes and thread counts, in the same run, checking every image.

Install the peers with ``pip install 'depthray[bench]'`` (Open3D also needs ``libusb-1.0-0``
from the system). Peers that are not installed are skipped and the report says so.

Method, per mesh and thread count:

- every runner (depthray method or peer) is prepared once per mesh (the *build*: BVH build,
  scene commit) and renders every view of each job, one view at a time — or, for the
  ``... many`` runners, all of them in one ``Scene.render_many`` call; runners alternate
  within each of ``--repeat`` rounds (at least 3) after a warm-up round, and the median round
  is reported;
- a *floor* is timed in the same rounds: numpy reading the mesh's float32 positions and its
  indices once and writing one image, per view — what any renderer must at least move — and
  each runner's time per view is reported as a multiple of it;
- peers get the rays depthray's cameras define (origins and unit directions, made before
  the clock starts: "trace" times exclude making rays) and their hit distance is turned into
  depthray's z depth, so every image is compared pixel by pixel with Embree's (hit-mask
  mismatches, largest relative depth difference where both hit) and, on a sample of rows,
  with depthray's ``naive`` oracle;
- peak memory is measured in a fresh process per runner and mesh: the largest resident set
  (``VmHWM``) while it builds and renders one 1024² view, minus the resident set once the
  mesh is loaded, the runner's library imported and the rays made;
- ratios are depthray's time over the fastest peer's, for the same job, in the same run.

Benchmarks never fail on a number: they report.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

import depthray
from depthray import Scene, load_mesh, view_cameras
from depthray.bench_report import JOBS

MESHES = {"bunny": "bun_zipper.ply", "dragon": "dragon_vrip.ply.gz"}
# Methods also benchmarked through `Scene.render_many` (every view of a job in one call).
MANY = ["auto", "raster"]
# depthray methods benchmarked when present, with a cap on a job's rays x triangles (every
# view's pixels times the mesh's triangles) for the slow ones: the paper's method runs where a
# round takes seconds, not minutes (Bunny 20 x 256² and 100 x 64², Dragon 20 x 256² for
# enhanced-fast).
OURS = [("auto", None), ("bvh", None), ("raster", None), ("enhanced-fast", 1.2e12),
        ("enhanced", 1e11)]


# ---- rays -------------------------------------------------------------------------------

def camera_rays(cam) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Origins (N, 3), unit directions (N, 3) float32 of every pixel, and the factor
    |d_cam| (N,) that turns a distance along the unit direction into z depth."""
    K, T = np.array(cam.K), np.array(cam.world_from_camera)
    w, h = cam.width, cam.height
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    x = ((u - K[0, 2]) / K[0, 0]).ravel()
    y = ((v - K[1, 2]) / K[1, 1]).ravel()
    R, c = T[:3, :3], T[:3, 3]
    if cam.projection == "perspective":
        d_cam = np.stack([x, y, np.ones_like(x)], 1)
        norm = np.linalg.norm(d_cam, axis=1)
        dirs = (d_cam / norm[:, None]) @ R.T
        origins = np.broadcast_to(c, dirs.shape)
    else:
        norm = np.ones_like(x)
        origins = c + np.stack([x, y, np.zeros_like(x)], 1) @ R.T
        dirs = np.broadcast_to(R[:, 2], origins.shape)
    return (np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(dirs, np.float32),
            norm)


# ---- runners ----------------------------------------------------------------------------

@dataclass
class Runner:
    """Prepares a mesh once (``build(V, F, mesh, views, size)``: depthray's ``auto`` chooses for
    the job's views and size) and renders views: ``render(view) -> (z, ids)``."""
    name: str
    kind: str  # "depthray" or "peer"
    build: Callable[..., object]
    render: Callable[[object, dict], Tuple[np.ndarray, np.ndarray]]
    note: str = ""
    #: renders every view of a job in one call into a depth stack, when set (then ``render``
    #: is not used)
    render_all: Optional[Callable[[object, List[dict]], np.ndarray]] = None


def _ours(method: str, threads: int) -> Runner:
    def build(V, F, mesh, views=1, size=256):
        return Scene(mesh, method, views, size, size)

    def render(scene, view):
        r = scene.render(view["camera"], threads=threads, full=True)
        return r.depth, r.triangle_id
    return Runner(method, "depthray", build, render)


def _ours_many(method: str, threads: int) -> Runner:
    """``method`` rendering every view of a job in one ``Scene.render_many`` call (depth only:
    a pixel's id is 0 where it hits, -1 where it misses, enough for the mask comparisons)."""
    def build(V, F, mesh, views=1, size=256):
        return Scene(mesh, method, views, size, size)

    def render_all(scene, views):
        return scene.render_many([v["camera"] for v in views], threads=threads)
    return Runner(f"{method} many", "depthray", build,
                  lambda s, v: _with_ids(render_all(s, [v]))[0], render_all=render_all)


def _with_ids(stack: np.ndarray) -> List[Tuple[np.ndarray, np.ndarray]]:
    """The views of a depth stack as ``(z, ids)``, ids 0 at hits and -1 at misses."""
    return [(z, np.where(np.isfinite(z), 0, -1).astype(np.int32)) for z in stack]


def floor_per_view(V32: np.ndarray, F: np.ndarray, out: np.ndarray) -> float:
    """Seconds to read the positions and the indices once and write one image (numpy, one
    thread): the least a view of this mesh moves."""
    t0 = time.perf_counter()
    np.add.reduce(V32.ravel())
    np.bitwise_or.reduce(F.ravel())
    out.fill(np.inf)
    return time.perf_counter() - t0


def _peer_z(t: np.ndarray, hit: np.ndarray, view: dict) -> np.ndarray:
    z = np.where(hit, t / view["norm"], np.inf).astype(np.float32)
    return z.reshape(view["shape"])


def _peers(threads: int, only: Optional[str] = None) -> Tuple[List[Runner], List[str]]:
    """The installed peers (only the one named ``only``, if given: importing the others would
    count their libraries in a memory probe)."""
    runners, missing = [], []

    def wanted(name: str) -> bool:
        return only is None or only == name

    try:
        if not wanted("Open3D"):
            raise ImportError("not asked for")
        import open3d as o3d

        def b(V, F, mesh, views=1, size=256):
            s = o3d.t.geometry.RaycastingScene(nthreads=threads) if _accepts_nthreads(o3d) else o3d.t.geometry.RaycastingScene()
            s.add_triangles(o3d.core.Tensor(V), o3d.core.Tensor(F.astype(np.uint32)))
            s.cast_rays(o3d.core.Tensor(np.array([[0, 0, 0, 0, 0, 1]], np.float32)), nthreads=threads)
            return s

        def r(s, view):
            ans = s.cast_rays(view["o3d_rays"], nthreads=threads)
            t = ans["t_hit"].numpy()
            hit = np.isfinite(t)
            ids = np.where(hit, ans["primitive_ids"].numpy().astype(np.int64), -1)
            return _peer_z(t, hit, view), ids.reshape(view["shape"])
        runners.append(Runner("Open3D", "peer", b, r, f"RaycastingScene, nthreads={threads}"))
    except Exception as e:  # noqa: BLE001 - any import failure means "not installed here"
        missing.append(f"Open3D ({type(e).__name__}: {e})")
    try:
        if not wanted("embreex"):
            raise ImportError("not asked for")
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        def b(V, F, mesh, views=1, size=256):
            s = rtcs.EmbreeScene()
            TriangleMesh(s, V[F])
            s.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), output=1)
            return s

        def r(s, view):
            a = s.run(view["origins"], view["dirs"], output=1)
            hit = a["primID"] >= 0
            return _peer_z(a["tfar"], hit, view), a["primID"].reshape(view["shape"])
        runners.append(Runner("embreex", "peer", b, r, "Embree 4; thread count not settable (TBB default)"))
    except Exception as e:  # noqa: BLE001
        missing.append(f"embreex ({type(e).__name__}: {e})")
    try:
        if not wanted("Mitsuba 3"):
            raise ImportError("not asked for")
        import drjit as dr
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
        dr.set_thread_count(threads)

        def b(V, F, mesh, views=1, size=256):
            m = mi.Mesh("mesh", len(V), len(F))
            p = mi.traverse(m)
            p["vertex_positions"] = mi.Float(V.ravel())
            p["faces"] = mi.UInt32(F.ravel())
            p.update()
            return mi.load_dict({"type": "scene", "mesh": m})

        def r(s, view):
            pi = s.ray_intersect_preliminary(view["mi_ray"])
            # One kernel for both outputs: converting `t` and `prim_index` one after the other
            # traces the rays twice (each conversion evaluates its own lazy kernel), which made
            # an earlier harness measure Mitsuba at 2-3x its real cost.
            dr.eval(pi.t, pi.prim_index)
            t = np.array(pi.t)
            hit = np.isfinite(t)
            ids = np.where(hit, np.array(pi.prim_index).astype(np.int64), -1)
            return _peer_z(t, hit, view), ids.reshape(view["shape"])
        runners.append(Runner("Mitsuba 3", "peer", b, r, f"llvm_ad_rgb, {threads} threads"))
    except Exception as e:  # noqa: BLE001
        missing.append(f"Mitsuba 3 ({type(e).__name__}: {e})")
    try:
        if not wanted("trimesh"):
            raise ImportError("not asked for")
        import trimesh
        import embreex  # noqa: F401  (the backend the note names; without it trimesh needs rtree)

        def b(V, F, mesh, views=1, size=256):
            tm = trimesh.Trimesh(V, F, process=False)
            tm.ray.intersects_first(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
            return tm

        def r(tm, view):
            ids = tm.ray.intersects_first(view["origins"], view["dirs"])
            return np.full(view["shape"], np.nan, np.float32), ids.reshape(view["shape"])
        runners.append(Runner("trimesh", "peer", b, r, "ray.intersects_first (embree backend); ids only"))
    except Exception as e:  # noqa: BLE001
        missing.append(f"trimesh ({type(e).__name__}: {e})")
    return runners, missing


def _accepts_nthreads(o3d) -> bool:
    try:
        o3d.t.geometry.RaycastingScene(nthreads=1)
        return True
    except TypeError:
        return False


def _views(mesh, preset: str, size: int, projection: str, with_peers: Dict[str, bool]) -> List[dict]:
    views = []
    for name, cam in view_cameras(mesh, preset, size=size, projection=projection):
        o, d, norm = camera_rays(cam)
        v = {"name": name, "camera": cam, "origins": o, "dirs": d, "norm": norm, "shape": (size, size)}
        if with_peers.get("Open3D"):
            import open3d as o3d
            v["o3d_rays"] = o3d.core.Tensor(np.hstack([o, d]))
        if with_peers.get("Mitsuba 3"):
            import mitsuba as mi
            import drjit as dr
            ray = mi.Ray3f(mi.Point3f(o[:, 0], o[:, 1], o[:, 2]), mi.Vector3f(d[:, 0], d[:, 1], d[:, 2]))
            dr.eval(ray)  # the rays exist before timing starts, as for every other runner
            dr.sync_thread()
            v["mi_ray"] = ray
        views.append(v)
    return views


# ---- measuring --------------------------------------------------------------------------

@dataclass
class Result:
    mesh: str
    triangles: int
    job: str
    threads: int
    runner: str
    kind: str
    build_s: float
    per_view_s: float
    total_s: float
    mrays_s: float
    #: the floor's time per view (see :func:`floor_per_view`), median over the rounds
    floor_per_view_s: Optional[float] = None
    #: per_view_s / floor_per_view_s
    floor_multiple: Optional[float] = None
    mask_mismatch_vs_embree: Optional[int] = None
    max_rel_depth_err_vs_embree: Optional[float] = None
    # Pixels hit by both whose depths differ by more than DEPTH_DIFF_REL (relative).
    depth_diff_vs_embree: Optional[int] = None
    mask_mismatch_vs_naive: Optional[int] = None
    naive_rows: Optional[int] = None
    note: str = ""


# Pause before each runner is timed (see run_job).
RUNNER_PAUSE_S = 0.1

# Relative depth difference above which a pixel hit by both images counts as a different surface
# (f32 rounding of two correct tests is ~1e-6; a different triangle at a crack or a silhouette is
# far more).
DEPTH_DIFF_LABEL = "1e-4"  # as the report's column names it
DEPTH_DIFF_REL = float(DEPTH_DIFF_LABEL)


def _compare(a_z, a_ids, b_z, b_ids) -> Tuple[int, Optional[float], int]:
    """Hit-mask differences, the largest relative depth difference where both hit, and how many
    of those pixels differ by more than DEPTH_DIFF_REL."""
    am, bm = a_ids >= 0, b_ids >= 0
    mism = int((am != bm).sum())
    both = am & bm & np.isfinite(a_z) & np.isfinite(b_z)
    if not both.any():
        return mism, None, 0
    rel = np.abs(a_z[both] - b_z[both]) / np.maximum(b_z[both], 1e-30)
    return mism, float(np.max(rel)), int((rel > DEPTH_DIFF_REL).sum())


def run_job(mesh_name, mesh, V, F, job, threads, runners, repeat, log) -> List[Result]:
    label, preset, size, projection = job
    views = _views(mesh, preset, size, projection, {r.name: True for r in runners})
    n = len(views)
    rounds: Dict[str, List[Tuple[float, float]]] = {}
    images: Dict[str, List[Tuple[np.ndarray, np.ndarray]]] = {}
    V32 = np.ascontiguousarray(mesh.vertices if V is None else V, np.float32)
    F32 = np.ascontiguousarray(mesh.faces if F is None else F, np.int32)
    frame = np.empty((size, size), np.float32)
    floors: List[float] = []
    for rnd in range(max(3, repeat) + 1):  # round 0 is the warm-up
        # Each round starts with the next runner: the first of a round follows the previous
        # round's last (often a peer whose thread pool is still winding down), and a method
        # always in that place measured up to 15 % slower than the same method beside it.
        k = rnd % len(runners)
        floor = min(floor_per_view(V32, F32, frame) for _ in range(3))
        if rnd > 0:
            floors.append(floor)
        for r in runners[k:] + runners[:k]:
            # Let the previous runner's worker threads go idle first: thread pools that spin
            # after a parallel region (TBB under Embree and Open3D, Dr.Jit's) otherwise take a
            # core from whoever is timed next.
            time.sleep(RUNNER_PAUSE_S)
            t0 = time.perf_counter()
            state = r.build(V, F, mesh, n, size)
            build = time.perf_counter() - t0
            if r.render_all is not None:
                t1 = time.perf_counter()
                stack = r.render_all(state, views)
                t_views = time.perf_counter() - t1
                outs = _with_ids(stack)
            else:
                outs, t_views = [], 0.0
                for v in views:
                    t1 = time.perf_counter()
                    outs.append(r.render(state, v))
                    t_views += time.perf_counter() - t1
            del state
            if rnd == 0:
                images[r.name] = outs
                continue
            rounds.setdefault(r.name, []).append((build, t_views))
    # The median round by total time (build + views).
    best = {name: sorted(rs, key=sum)[len(rs) // 2] for name, rs in rounds.items()}
    floor_s = float(np.median(floors))
    # Agreement: with Embree (embreex, else Open3D) on every pixel, with naive on sampled rows
    # of the first view.
    ref_name = next((p for p in ("embreex", "Open3D") if p in images), None)
    naive_stride = max(1, int(np.ceil(mesh.num_triangles * size * size / 4e8)))
    ref = Scene(mesh, "naive").render(views[0]["camera"], row_stride=naive_stride, threads=threads,
                                      full=True)
    nd, nids = ref.depth, ref.triangle_id
    rows = slice(None, None, naive_stride)
    results = []
    for r in runners:
        build, t_views = best[r.name]
        res = Result(mesh_name, mesh.num_triangles, label, threads, r.name, r.kind, build,
                     t_views / n, build + t_views, n * size * size / t_views / 1e6,
                     floor_per_view_s=floor_s, floor_multiple=t_views / n / floor_s, note=r.note)
        if ref_name and r.name != ref_name:
            mm, err, far = 0, None, 0
            for (z, ids), (rz, rids) in zip(images[r.name], images[ref_name]):
                m, e, f = _compare(z, ids, rz, rids)
                mm += m
                far += f
                if e is not None and not np.isnan(e):
                    err = e if err is None else max(err, e)
            res.mask_mismatch_vs_embree, res.max_rel_depth_err_vs_embree = mm, err
            res.depth_diff_vs_embree = far
        z0, ids0 = images[r.name][0]
        res.mask_mismatch_vs_naive = int(((ids0[rows] >= 0) != (nids[rows] >= 0)).sum())
        res.naive_rows = len(range(0, size, naive_stride))
        results.append(res)
        log(f"  {label:16} {threads}T {r.name:14} build {build:8.4f} s  {1e3 * res.per_view_s:9.2f} ms/view  "
            f"total {res.total_s:8.4f} s  {res.floor_multiple:6.1f}x floor  mism(embree) {res.mask_mismatch_vs_embree}")
    return results


def _peak_mb() -> float:
    """Peak resident set of this process image (VmHWM). Not ``ru_maxrss``: Linux carries that
    across ``fork``/``exec`` from the parent, so a probe would report the driver's peak."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def reset_peak() -> None:
    """Resets VmHWM to the current resident set (Linux >= 4.0: ``clear_refs`` value 5), so the
    peak measured afterwards is the runner's, not the mesh loader's."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory_probe(runner_name: str, mesh_path: str, threads: int) -> dict:
    """In this (fresh) process: load, build, render one 1024² view; report peak memory."""
    mesh = load_mesh(mesh_path)
    V, F = np.ascontiguousarray(mesh.vertices, np.float32), mesh.faces.astype(np.int32)
    # The runner's libraries are imported before the baseline: what is measured is what it
    # allocates for this mesh (its scene and one render), plus the rays it is given.
    runners = [_ours(m, threads) for m, _ in OURS if m == runner_name] + _peers(threads, runner_name)[0]
    r = next(x for x in runners if x.name == runner_name)
    view = _views(mesh, "front", 1024, "perspective", {runner_name: True})[0]
    reset_peak()  # the rays' temporaries are not the runner's
    base = after_rays = _rss_mb()
    state = r.build(V, F, mesh, 1, 1024)
    r.render(state, view)
    peak = _peak_mb()
    return {"runner": runner_name, "baseline_mb": base, "rays_mb": after_rays - base,
            "peak_mb": peak, "increment_mb": peak - base}


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="depthray bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", default=None, help="folder with bun_zipper.ply and dragon_vrip.ply.gz")
    ap.add_argument("--models", default="bunny,dragon")
    ap.add_argument("--jobs", default="all", help="comma-separated job indices (0-6, see bench_report.JOBS) or 'all'")
    ap.add_argument("--threads", default=f"1,{os.cpu_count()}")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-memory", action="store_true")
    ap.add_argument("--memory-only", action="store_true", help="only the peak-memory probes")
    ap.add_argument("--memory-probe", nargs=3, metavar=("RUNNER", "MESH", "THREADS"), help=argparse.SUPPRESS)
    ap.add_argument("-o", "--output", default="out/bench")
    ap.add_argument("--write-md", metavar="PAGE", default=None,
                    help="also write the reader's page (e.g. BENCHMARKS.md) and, in benches/ "
                         "beside it, results.json and bench.png (needs matplotlib)")
    ap.add_argument("--from-json", metavar="RESULTS", default=None,
                    help="run nothing: write --write-md's page from a saved results JSON")
    a = ap.parse_args(argv)
    if a.from_json:
        from .bench_report import write_page

        if not a.write_md:
            raise SystemExit("depthray bench: --from-json needs --write-md PAGE")
        for p in write_page(json.loads(Path(a.from_json).read_text()), Path(a.write_md)):
            print(f"wrote {p}")
        return 0
    if a.memory_probe:
        print(json.dumps(memory_probe(a.memory_probe[0], a.memory_probe[1], int(a.memory_probe[2]))))
        return 0
    from .paper import default_meshes_dir
    from .paper.report import _cpu
    mdir = Path(a.meshes) if a.meshes else default_meshes_dir()
    if mdir is None:
        raise OSError("meshes folder not found (--meshes)")
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    jobs = JOBS if a.jobs == "all" else [JOBS[int(i)] for i in a.jobs.split(",")]
    threads_list = [int(t) for t in a.threads.split(",")]
    log = print
    results: List[Result] = []
    memory: List[dict] = []
    missing: List[str] = []
    for model in a.models.split(","):
        path = mdir / MESHES[model]
        mesh = load_mesh(path)
        V, F = np.ascontiguousarray(mesh.vertices, np.float32), mesh.faces.astype(np.int32)
        log(f"{model}: {mesh.num_triangles:,} triangles")
        for threads in [] if a.memory_only else threads_list:
            peers, missing = _peers(threads)
            for job in jobs:
                size = job[2]
                views = int(job[1].split(":")[1]) if ":" in job[1] else 1
                work = mesh.num_triangles * size * size * views
                ours = [_ours(m, threads) for m, cap in OURS if m in depthray.METHODS
                        and (cap is None or work < cap)]
                ours += [_ours_many(m, threads) for m in MANY]
                results += run_job(model, mesh, V, F, job, threads, ours + peers, a.repeat, log)
        if not a.no_memory:
            # The probe renders one 1024² view.
            names = [m for m, cap in OURS if m in depthray.METHODS
                     and (cap is None or mesh.num_triangles * 1024**2 < cap / 4)]
            names += [p.name for p in _peers(1)[0]]
            for name in names:
                p = subprocess.run([sys.executable, "-m", "depthray.bench", "--memory-probe", name, str(path),
                                    str(threads_list[-1])], capture_output=True, text=True)
                if p.returncode == 0:
                    rec = json.loads(p.stdout.strip().splitlines()[-1])
                    rec["mesh"] = model
                    memory.append(rec)
                    log(f"  memory {name:14} peak {rec['peak_mb']:8.1f} MB (+{rec['increment_mb']:.1f} over the loaded mesh)")
                else:
                    log(f"  memory {name}: probe failed: {p.stderr.strip()[-300:]}")
    from .bench_report import machine_extras, write_page

    report = {"machine": {"cpu": _cpu(), "cores": os.cpu_count(), "python": platform.python_version(),
                          "depthray": depthray.__version__, "date": time.strftime("%Y-%m-%d %H:%M"),
                          **machine_extras()},
              "run": {"argv": list(argv if argv is not None else sys.argv[1:]), "models": a.models.split(","),
                      "jobs": [j[0] for j in jobs], "threads": threads_list, "repeat": a.repeat,
                      "memory": not a.no_memory},
              "missing_peers": missing, "results": [asdict(r) for r in results], "memory": memory}
    (out / "bench.json").write_text(json.dumps(report, indent=2))
    (out / "bench.md").write_text(_markdown(report))
    log(f"wrote {out / 'bench.md'} and {out / 'bench.json'}")
    if a.write_md:
        for p in write_page(report, Path(a.write_md)):
            log(f"wrote {p}")
    return 0


def _markdown(rep: dict) -> str:
    m = rep["machine"]
    L = [f"Machine: {m['cpu']}, {m['cores']} cores; depthray {m['depthray']}, Python {m['python']}, {m['date']}.", ""]
    if rep["missing_peers"]:
        L += ["Peers not installed: " + "; ".join(rep["missing_peers"]), ""]
    res = rep["results"]
    keys = sorted({(r["mesh"], r["job"], r["threads"]) for r in res}, key=lambda k: (k[0], k[2], k[1]))
    L += [f"| mesh | job | threads | runner | build s | ms/view | total s | Mrays/s | ratio to fastest peer (total / per view) | × floor | mask ≠ Embree | max rel. depth err vs Embree | depth ≠ Embree (> {DEPTH_DIFF_LABEL}) | mask ≠ naive (rows) |",
          "|---|---|---:|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|"]
    for key in keys:
        rows = [r for r in res if (r["mesh"], r["job"], r["threads"]) == key]
        peers = [r for r in rows if r["kind"] == "peer"]
        fast_total = min((r["total_s"] for r in peers), default=None)
        fast_view = min((r["per_view_s"] for r in peers), default=None)
        for r in rows:
            ratio = (f"{r['total_s'] / fast_total:.2f} / {r['per_view_s'] / fast_view:.2f}"
                     if r["kind"] == "depthray" and fast_total else "")
            err = r["max_rel_depth_err_vs_embree"]
            fm = r.get("floor_multiple")
            floor = "" if fm is None else f"{fm:.1f}"
            L.append(f"| {r['mesh']} | {r['job']} | {r['threads']} | {r['runner']} | {r['build_s']:.4f} | "
                     f"{1e3 * r['per_view_s']:.2f} | {r['total_s']:.4f} | {r['mrays_s']:.1f} | {ratio} | "
                     f"{floor} | "
                     f"{'' if r['mask_mismatch_vs_embree'] is None else r['mask_mismatch_vs_embree']} | "
                     f"{'' if err is None else f'{err:.2e}'} | "
                     f"{'' if r.get('depth_diff_vs_embree') is None else r['depth_diff_vs_embree']} | "
                     f"{r['mask_mismatch_vs_naive']} ({r['naive_rows']}) |")
    if rep["memory"]:
        L += ["", "Peak memory (fresh process: load mesh, build, render one 1024² view):", "",
              "| mesh | runner | peak RSS MB | increment over the loaded mesh MB |", "|---|---|---:|---:|"]
        for r in rep["memory"]:
            L.append(f"| {r['mesh']} | {r['runner']} | {r['peak_mb']:.1f} | {r['increment_mb']:.1f} |")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.exit(main())
