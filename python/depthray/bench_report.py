"""The benchmark page: BENCHMARKS.md, its results JSON and its plot, written from one
``depthray bench`` report (the dict that ``bench.json`` holds), so no number is typed by hand.

``depthray bench --write-md BENCHMARKS.md`` runs the benchmark and writes the page;
``depthray bench --from-json benches/results.json --write-md BENCHMARKS.md`` writes it again
from saved results. The results JSON and the plot go to ``benches/`` beside the page.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

#: Peers' distribution names on PyPI, as the page lists their versions.
PEER_PACKAGES = {"Open3D": "open3d", "embreex": "embreex", "Mitsuba 3": "mitsuba",
                 "trimesh": "trimesh"}


def machine_extras() -> Dict[str, object]:
    """What the page says about the machine beyond the CPU model and core count: total memory
    (GiB), the operating system, and the installed peers' versions."""
    import platform

    mem_gib = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem_gib = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    versions = {}
    for name, dist in PEER_PACKAGES.items():
        try:
            versions[name] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {"memory_gib": mem_gib, "os": f"{platform.system()} {platform.release()}",
            "peer_versions": versions, "load_avg_1_5_15_min": load}



#: The page's results JSON and plot, relative to the page's folder.
RESULTS_JSON = Path("benches") / "results.json"
#: The retrieval benchmark's results (``benches/retrieval.py --json``), shown when present.
RETRIEVAL_JSON = Path("benches") / "retrieval.json"
#: The other benchmarks whose results the page shows when present (``--json`` of
#: ``benches/cast_rays.py`` and of ``benches/instances.py``).
CAST_RAYS_JSON = Path("benches") / "cast_rays.json"
INSTANCES_JSON = Path("benches") / "instances.json"
OUTPUTS_JSON = Path("benches") / "outputs.json"
PLOT_PNG = Path("benches") / "bench.png"

#: The harness's jobs (name, view preset, image size, projection), in the page's order.
JOBS = [
    ("20 x 256² persp", "fibonacci:20", 256, "perspective"),
    ("4 x 1024² persp", "fibonacci:4", 1024, "perspective"),
    ("20 x 256² ortho", "fibonacci:20", 256, "orthographic"),
    ("4 x 1024² ortho", "fibonacci:4", 1024, "orthographic"),
    ("100 x 64² persp", "fibonacci:100", 64, "perspective"),
    ("100 x 128² persp", "fibonacci:100", 128, "perspective"),
    # Read by its total (build + views) as much as per view.
    ("100 x 256² persp", "fibonacci:100", 256, "perspective"),
]

# depthray's methods that the summary compares with the peers; `enhanced` and `enhanced-fast`
# (the paper's method) are reported in the tables but not taken as depthray's best.
FAST_METHODS = ("auto", "bvh", "raster", "auto many", "raster many")


def _job_sort_key(job: str, order: Sequence[str]) -> Tuple:
    """Jobs in the order the run listed them (``run.jobs``), unknown ones after, by name."""
    return (order.index(job), "") if job in order else (len(order), job)


def _fmt_ms(s: Optional[float]) -> str:
    return "" if s is None else f"{1e3 * s:.2f}"


def _ratio(a: float, b: float) -> str:
    if not b > 0:
        return ""
    x = a / b
    return f"{x:.2f}" if x >= 0.1 else f"{x:.2g}"


def _groups(results: Sequence[dict]) -> Dict[Tuple[str, str, int], List[dict]]:
    out: Dict[Tuple[str, str, int], List[dict]] = {}
    for r in results:
        out.setdefault((r["job"], r["mesh"], r["threads"]), []).append(r)
    return out


def _peer_names(results: Sequence[dict]) -> List[str]:
    names: List[str] = []
    for r in results:
        if r["kind"] == "peer" and r["runner"] not in names:
            names.append(r["runner"])
    return names


def _job_table(job: str, groups, peers: List[str]) -> List[str]:
    head = ["mesh", "threads", "runner", "build s", "ms/view", "total s", "Mrays/s", "× floor"]
    head += [f"÷ {p}" for p in peers]
    L = ["| " + " | ".join(head) + " |",
         "|" + "|".join(["---"] * 3 + ["---:"] * (len(head) - 3)) + "|"]
    for (j, mesh, threads), rows in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][2])):
        if j != job:
            continue
        by_peer = {r["runner"]: r for r in rows if r["kind"] == "peer"}
        for r in rows:
            cells = [mesh, str(threads), f"`{r['runner']}`" if r["kind"] == "depthray" else r["runner"],
                     f"{r['build_s']:.4f}", _fmt_ms(r["per_view_s"]), f"{r['total_s']:.4f}",
                     f"{r['mrays_s']:.1f}",
                     f"{r['floor_multiple']:.1f}" if r.get("floor_multiple") else ""]
            for p in peers:
                q = by_peer.get(p)
                if r["kind"] != "depthray" or q is None:
                    cells.append("")
                else:
                    cells.append(f"{_ratio(r['per_view_s'], q['per_view_s'])} / "
                                 f"{_ratio(r['total_s'], q['total_s'])}")
            L.append("| " + " | ".join(cells) + " |")
    return L


def _threads(n: int) -> str:
    return "1 thread" if n == 1 else f"{n} threads"


def _slow_list(groups, order: Sequence[str]) -> List[str]:
    """Where depthray's fastest method is slower per view than the fastest peer, and where its
    total (prepare + render) is; both from the numbers of this run."""
    L = []
    for (job, mesh, threads), rows in sorted(groups.items(),
                                              key=lambda kv: (kv[0][1], _job_sort_key(kv[0][0], order), kv[0][2])):
        ours = [r for r in rows if r["kind"] == "depthray" and r["runner"] in FAST_METHODS]
        peers = [r for r in rows if r["kind"] == "peer"]
        if not ours or not peers:
            continue
        best = min(ours, key=lambda r: r["per_view_s"])
        peer = min(peers, key=lambda r: r["per_view_s"])
        best_t = min(ours, key=lambda r: r["total_s"])
        peer_t = min(peers, key=lambda r: r["total_s"])
        if best["per_view_s"] > peer["per_view_s"]:
            L.append(f"- {mesh.capitalize()}, {job}, {_threads(threads)}: per view, depthray's "
                     f"fastest (`{best['runner']}`, {_fmt_ms(best['per_view_s'])} ms) takes "
                     f"{best['per_view_s'] / peer['per_view_s']:.2f}× {peer['runner']}'s "
                     f"({_fmt_ms(peer['per_view_s'])} ms); with the build counted, "
                     f"`{best_t['runner']}` takes {best_t['total_s'] / peer_t['total_s']:.2f}× "
                     f"the fastest peer's total ({peer_t['runner']}).")
        elif best_t["total_s"] > peer_t["total_s"]:
            L.append(f"- {mesh.capitalize()}, {job}, {_threads(threads)}: build + render, "
                     f"depthray's fastest (`{best_t['runner']}`, {best_t['total_s']:.3f} s) takes "
                     f"{best_t['total_s'] / peer_t['total_s']:.2f}× {peer_t['runner']}'s.")
    return L


def _paper_methods(groups) -> List[str]:
    """The paper's method against the fastest peer, per view (it is exact, not fast)."""
    L = []
    for name in ("enhanced-fast", "enhanced"):
        ratios = []
        for (job, mesh, threads), rows in groups.items():
            r = next((x for x in rows if x["runner"] == name), None)
            peers = [x for x in rows if x["kind"] == "peer"]
            if r is not None and peers:
                ratios.append(r["per_view_s"] / min(p["per_view_s"] for p in peers))
        if ratios:
            L.append(f"- `{name}` (the paper's method{'' if name == 'enhanced' else ', bucketed'}): "
                     f"{min(ratios):.1f}–{max(ratios):.1f}× the fastest peer's time per view in "
                     f"the jobs where it ran.")
    return L


def _agreement(results: Sequence[dict]) -> List[str]:
    L = ["| runner | hit-mask differences vs Embree | depths differing > 1e-4 (relative) | "
         "largest relative depth difference | hit-mask differences vs `naive` (sampled rows) |",
         "|---|---:|---:|---:|---:|"]
    runners: Dict[str, List[dict]] = {}
    for r in results:
        runners.setdefault(r["runner"], []).append(r)
    reference = next((p for p in ("embreex", "Open3D") if p in runners), None)
    for name, rows in runners.items():
        mm = [r["mask_mismatch_vs_embree"] for r in rows if r["mask_mismatch_vs_embree"] is not None]
        far = [r["depth_diff_vs_embree"] for r in rows if r.get("depth_diff_vs_embree") is not None]
        err = [r["max_rel_depth_err_vs_embree"] for r in rows
               if r["max_rel_depth_err_vs_embree"] is not None]
        nv = [r["mask_mismatch_vs_naive"] for r in rows if r["mask_mismatch_vs_naive"] is not None]
        shown = f"`{name}`" if rows[0]["kind"] == "depthray" else name
        L.append(f"| {shown} | {sum(mm) if mm else ('(reference)' if name == reference else '')} | {sum(far) if far else ''} | "
                 f"{f'{max(err):.1e}' if err else ''} | {sum(nv) if nv else ''} |")
    return L


def _plot(results: Sequence[dict], path: Path) -> bool:
    """ms per view against mesh size (left) and image size (right), perspective, the most
    threads of the run; one line per runner. False when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    except ImportError:
        return False
    persp = [r for r in results if "persp" in r["job"]]
    if not persp:
        return False
    threads = max(r["threads"] for r in persp)
    persp = [r for r in persp if r["threads"] == threads]

    def size_of(job: str) -> Optional[int]:  # "20 x 256² persp" -> 256
        m = re.search(r"(\d+)²", job)
        return int(m.group(1)) if m else None

    runners = list(dict.fromkeys(r["runner"] for r in persp))
    colours = {name: plt.get_cmap("tab10")(i % 10) for i, name in enumerate(runners)}
    sizes = sorted({s for s in (size_of(r["job"]) for r in persp) if s})
    meshes = sorted({(r["triangles"], r["mesh"]) for r in persp})
    small, big = (sizes[0] if sizes else None), (meshes[-1][1] if meshes else None)
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.6))
    for name in runners:
        rows = [r for r in persp if r["runner"] == name]
        peer = rows[0]["kind"] == "peer"
        style = dict(color=colours[name], marker="o", ls="--" if peer else "-",
                     label=name if peer else f"depthray {name}")
        pts = sorted((r["triangles"], r["per_view_s"]) for r in rows if size_of(r["job"]) == small)
        if pts:
            a.plot([p[0] for p in pts], [1e3 * p[1] for p in pts], **style)
        pts = sorted((size_of(r["job"]) ** 2, r["per_view_s"]) for r in rows
                     if r["mesh"] == big and size_of(r["job"]))
        if pts:
            b.plot([p[0] for p in pts], [1e3 * p[1] for p in pts], **style)
    plain = FuncFormatter(lambda y, _: f"{y:g}")
    for ax in (a, b):
        ax.set(xscale="log", yscale="log", ylabel="ms per view")
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(plain)
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    a.set_xticks([t for t, _ in meshes], [f"{n}\n{t:,}" for t, n in meshes])
    a.set(xlabel="triangles", title=f"{small}² perspective views, {threads} threads")
    b.set_xticks([s * s for s in sizes], [f"{s}²" for s in sizes])
    b.set(xlabel="pixels per view", title=f"{big}, perspective views, {threads} threads")
    handles, labels = [], []
    for ax in (a, b):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="center right", fontsize=9)
    fig.tight_layout(rect=(0, 0, 0.84, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)
    return True


def _shown_argv(argv: Sequence[str]) -> List[str]:
    """The run's arguments less those that name this machine's folders (``--meshes``, ``-o``)
    and the page's own (``--write-md``)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in ("--meshes", "-o", "--output", "--write-md"):
            skip = True
            continue
        if a.split("=", 1)[0] in ("--meshes", "--output", "--write-md"):
            continue
        out.append(a)
    return out


_SUBSET = ("The fusion weights and the `bof` ring radii were chosen on this same subset, so "
           "its scores are optimistic.")
_FULL_BENCHMARK = ("These are the 400 models of the SHREC 2007 watertight benchmark (20 classes of "
                   "20); the fusion weights and the `bof` ring radii were chosen on its 100-model "
                   "subset (5 of each class).")


def _retrieval_section(doc: dict) -> List[str]:
    """The shape-retrieval table of ``benches/retrieval.py --json``'s results."""
    metrics = doc["metrics"]
    L = ["## Shape retrieval", "",
         f"`{doc['command']}`, run {doc['date']}: {doc['models']} models of "
         f"{doc['dataset']}, {doc['size']}² depth images, {doc['views']} views for `bof`, "
         f"{doc['jobs']} jobs. Scores as the Princeton Shape Benchmark defines them (the "
         "query excluded); time is the whole run of a pipeline (load, pose, render, describe, "
         "distances) and its ratio to the depth buffer's in the same run. "
         + (_FULL_BENCHMARK if doc["models"] >= 400 else _SUBSET)
         + " The two rows of a pipeline share one run.", "",
         "| pipeline | " + " | ".join(metrics) + " | wall s | CPU s | × dbd |",
         "|---|" + "---:|" * (len(metrics) + 3)]
    base = doc["rows"][0]["wall_s"] or 1.0
    for r in doc["rows"]:
        L.append(f"| `{r['pipeline']}` | " + " | ".join(f"{r[m]:.3f}" for m in metrics)
                 + f" | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['wall_s'] / base:.1f} |")
    return L + [""]


def instances_section(doc: dict) -> List[str]:
    """The section on scenes whose instances share geometry, from ``benches/instances.py``'s
    results (``benches/instances.json``): peak memory of one mesh against many instances of
    it, and the per-view time of the shared scene against the merged mesh."""
    cases, sp = doc["cases"], doc["speed"]
    one = next(c for c in cases if c["case"] == "one")
    L = ["## Scenes of instances", "",
         f"`{doc['command']}`, run {doc['date']} (load {doc['machine']['load']:.1f} on "
         f"{doc['machine']['cores']} cores): instances of {doc['mesh']} on a grid, rotated and "
         f"scaled, `bvh`, one {doc['size']}² view. A fresh process per row; peak is the "
         "process's peak resident set (VmHWM), *added* what it grew past the loaded mesh.", "",
         "| scene | triangles | geometry | peak MB | added MB | × one mesh | build s | view s |",
         "|---|---:|---|---:|---:|---:|---:|---:|"]
    for c in cases:
        name = "the mesh" if c["case"] == "one" else f"{c['instances']} instances"
        kind = "shared" if c["shares_geometry"] else ("merged" if c["case"] == "merged" else "one")
        L.append(f"| {name} | {c['triangles']:,} | {kind} | {c['peak_mb']:.0f} | "
                 f"{c['increment_mb']:.0f} | {c['peak_mb'] / one['peak_mb']:.2f} | "
                 f"{c['build_s']:.2f} | {c['render_s']:.2f} |")
    L += ["", f"Per view, {sp['instances']} instances at {sp['size']}², median of {sp['rounds']} "
          f"alternating rounds in one process: shared {sp['shared_ms']:.0f} ms, merged "
          f"{sp['merged_ms']:.0f} ms (× {sp['ratio']:.2f}); builds {sp['build_shared_s']:.2f} s "
          f"and {sp['build_merged_s']:.2f} s. Every image of the shared scene equals the merged "
          "mesh's bit for bit.", ""]
    return L


def outputs_section(doc: dict) -> List[str]:
    """The cost of the surface outputs beside depth, from ``benches/outputs.py``'s results."""
    la0, la1 = doc["load_avg_start"], doc["load_avg_end"]
    rows = doc["results"]
    size = next(iter(rows.values()))["size"] if rows else 0
    L = ["## Surface outputs", "",
         f"`{doc['command']}`, run {doc['date']} (load average {', '.join(map(str, la0))} at "
         f"the start, {', '.join(map(str, la1))} at the end, {doc['cores']} cores): the "
         f"`front` view at {size}² of one prepared `auto` scene, depth only against "
         "`outputs=[\"normal\", \"points\"]` and every output (normal, points, uv), alternating, "
         f"median of {doc['rounds']} rounds; the depth of every output render equals the "
         "depth-only image bit for bit.", "",
         "| mesh | triangles | method | depth ms | normal+points ms | × depth | all ms | × depth |",
         "|---|---:|---|---:|---:|---:|---:|---:|"]
    for name, r in rows.items():
        ms, x = r["ms"], r["ratio"]
        L.append(f"| {name} | {r['triangles']:,} | `{r['method']}` | {ms['depth']:.2f} | "
                 f"{ms['normal+points']:.2f} | {x['normal+points']:.2f} | {ms['all']:.2f} | "
                 f"{x['all']:.2f} |")
    return L + [""]


def cast_rays_section(doc: dict) -> List[str]:
    """The "cast_rays" section of ``benches/cast_rays.py --json``'s results: rays per second of
    ``Scene.cast_rays`` and Open3D's ``RaycastingScene.cast_rays`` on the same rays, per mesh
    and thread count, and a camera's rays through ``cast_rays`` against the packet renderer."""
    la0, la1 = doc.get("load_avg_start"), doc.get("load_avg_end")
    load = (f" Load average (1, 5, 15 min) {', '.join(map(str, la0))} at the start and "
            f"{', '.join(map(str, la1))} at the end, on {doc.get('cores')} cores."
            if la0 and la1 else "")
    rows = doc["results"]
    size = rows[0]["size"] if rows else 0
    L = ["## cast_rays", "",
         f"`{doc['command']}`, run {doc['date']}.{load} Incoherent rays: origins on a sphere "
         "of twice the bounding radius, targets uniform in the bounding box; camera rays: the "
         f"`front` view's {size}² pixels, as the (H, W, 3) grid `Camera.rays()` gives (traced "
         "in 4x4 packets) and as (N, 3) rows (traced ray by ray). Each mesh and thread count "
         "in a fresh process, the runners alternating, median of the rounds; hits checked against Open3D's and the "
         "camera's rays against its rendered image bit for bit. *× Open3D* is depthray's "
         "rays/s over Open3D's (above 1: depthray is faster).", "",
         "| mesh | threads | incoherent Mrays/s | Open3D Mrays/s | × Open3D | camera Mrays/s "
         "| camera as (N, 3) Mrays/s | packet render Mrays/s | Open3D camera Mrays/s "
         "| × Open3D camera |",
         "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def rate(n, t):
        return f"{n / t / 1e6:.2f}" if t else "–"

    for r in rows:
        inc, cam = r["incoherent_s"], r["camera_s"]
        n, m = r["rays"], r["size"] ** 2
        o3, o3c = inc.get("open3d"), cam.get("open3d")
        L.append(f"| {r['mesh']} | {r['threads']} | {rate(n, inc['depthray'])} | {rate(n, o3)} | "
                 + (f"{o3 / inc['depthray']:.2f}" if o3 else "–")
                 + f" | {rate(m, cam['depthray'])} | {rate(m, cam.get('depthray flat'))}"
                 + f" | {rate(m, cam['packet'])} | {rate(m, o3c)} | "
                 + (f"{o3c / cam['depthray']:.2f}" if o3c else "–") + " |")
    return L + [""]


def page(report: dict, plot_rel: Optional[str], json_rel: str,
         retrieval: Optional[dict] = None, cast_rays: Optional[dict] = None,
         instances: Optional[dict] = None, outputs: Optional[dict] = None) -> str:
    """The Markdown of the benchmark page for ``report``."""
    m, run = report["machine"], report.get("run", {})
    results = report["results"]
    order = list(run.get("jobs", []))
    groups = _groups(results)
    peers = _peer_names(results)
    jobs = sorted({r["job"] for r in results}, key=lambda j: _job_sort_key(j, order))
    meshes = sorted({(r["mesh"], r["triangles"]) for r in results}, key=lambda x: x[1])
    threads = sorted({r["threads"] for r in results})
    argv = " ".join(_shown_argv(run.get("argv", [])))
    pv = m.get("peer_versions", {})
    L = ["# Benchmarks", "",
         f"<!-- Written by `depthray bench --write-md` from {json_rel}; edit the generator "
         "(python/depthray/bench_report.py), not this page. -->", "",
         "depthray's methods against the libraries people would otherwise use — Open3D's "
         "`RaycastingScene` and embreex (both Embree 4), Mitsuba 3 and trimesh — on the same "
         "meshes, cameras, image sizes and thread counts, in one run, with every image checked.",
         "",
         "## Reproduce", "",
         "```sh",
         "pip install 'depthray[bench]'      # the peers; Open3D also needs libusb-1.0-0 (apt)",
         f"depthray bench {argv + ' ' if argv else ''}--write-md BENCHMARKS.md",
         f"depthray bench --from-json {json_rel} --write-md BENCHMARKS.md   # this page again, "
         "without running",
         "```", "",
         f"The first command is the one that measured this page. It writes this page, "
         f"`{json_rel}` (every number below, and more columns) and "
         f"`{PLOT_PNG.as_posix()}`. Without `--models`, `--jobs`, `--threads` and `--repeat` it "
         "runs every job on the Bunny and the Dragon at one thread and at every core, the median "
         "of 3 rounds; the meshes come from `--meshes` (default: `shared/meshes` beside the "
         "checkout).", "",
         "## What is measured", "",
         "- Every runner (a depthray method or a peer) prepares the mesh once per job — the "
         "*build*: BVH build, scene commit, cluster order — and renders every view of the job. "
         "*ms/view* is the render time per view, *total* the build plus every view.",
         "- Runners alternate within each round, after a warm-up round, each after a 0.1 s pause; "
         "each round starts with the next runner; the median round (by total time) is kept.",
         "- *× floor*: the time per view over the floor measured in the same rounds — reading the "
         "mesh's positions and indices once and writing one image (numpy), the least a method "
         "that passes over the mesh for every view can cost. A BVH traversal reads only what its "
         "rays reach, so at small images it can go below it.",
         "- The peers get the rays depthray's cameras define (origins and unit directions, made "
         "before the clock starts) and their hit distances are turned into z depth.",
         "- Every image is compared with Embree's (embreex) pixel by pixel, and on sampled rows of "
         "the first view with depthray's `naive` oracle (Agreement, below).",
         "- Ratios are depthray's time over a peer's, in the same job of the same run: "
         "*per view / total*; below 1 means depthray is faster.",
         "- Peak memory: in a fresh process per runner and mesh, the largest resident set while it "
         "builds and renders one 1024² view, minus the resident set once the mesh is loaded, the "
         "library imported and the rays made.",
         "- Benchmarks never fail on a number. Absolute times on a shared machine move between "
         "runs; compare ratios within one run.", "",
         "## Machine and run", "",
         "| what | value |", "|---|---|",
         f"| CPU | {m['cpu']} |",
         f"| cores | {m['cores']} |"]
    if m.get("memory_gib"):
        L.append(f"| memory | {m['memory_gib']} GiB |")
    if m.get("os"):
        L.append(f"| system | {m['os']}, Python {m['python']} |")
    if m.get("load_avg_1_5_15_min"):
        la = m["load_avg_1_5_15_min"]
        L.append(f"| load average at the end (1, 5, 15 min) | {la[0]}, {la[1]}, {la[2]} |")
    L += [f"| date | {m['date']} |",
          f"| depthray | {m['depthray']} |"]
    if pv:
        L.append("| peers | " + ", ".join(f"{k} {v}" for k, v in pv.items()) + " |")
    L.append("| meshes | " + ", ".join(f"{n} ({t:,} triangles)" for n, t in meshes) + " |")
    L.append("| jobs | " + ", ".join(jobs) + " |")
    L.append("| threads | " + ", ".join(str(t) for t in threads) + " |")
    if run.get("repeat") is not None:
        L.append(f"| rounds | median of {run['repeat']}, after a warm-up round |")
    if report.get("missing_peers"):
        L.append("| peers not installed | " + "; ".join(report["missing_peers"]) + " |")
    L.append("")
    la = m.get("load_avg_1_5_15_min")
    if la and la[2] > m["cores"]:
        L += [f"Other processes shared the machine during this run (a 15-minute load average of "
              f"{la[2]} on {m['cores']} cores): absolute times are inflated and vary between "
              "runners more than on an idle machine; ratios within a job are the numbers to "
              "read.", ""]
    slow = _slow_list(groups, order) + _paper_methods(groups)
    L += ["## Known to be slow", "",
          "From the numbers below: where depthray's fastest method (`auto`, `bvh` or `raster`) "
          "loses to the fastest peer, and the paper's method.", ""]
    L += slow if slow else ["- Nothing in this run: depthray's fastest method beats every peer "
                            "per view and in total in every job."]
    L.append("")
    if plot_rel:
        L += ["## Plot", "", f"![ms per view against mesh size and image size]({plot_rel})", ""]
    L += ["## Results", "",
          "One table per job. Each `÷ peer` cell is *per view / total* of the depthray row over "
          "that peer's row, in the same mesh and thread count.", ""]
    for job in jobs:
        L += [f"### {job}", ""] + _job_table(job, groups, peers) + [""]
    L += ["## Agreement", "",
          "Summed over every view of every job and thread count. A different surface at a "
          "silhouette or a crack shows as a depth difference above 1e-4; two correct tests of "
          "the same surface differ by about 1e-6.", ""] + _agreement(results) + [""]
    if report.get("memory"):
        L += ["## Peak memory", "",
              "A fresh process per runner: load the mesh, build, render one 1024² view.", "",
              "| mesh | runner | peak resident set MB | over the loaded mesh MB |",
              "|---|---|---:|---:|"]
        for r in report["memory"]:
            L.append(f"| {r['mesh']} | {r['runner']} | {r['peak_mb']:.1f} | {r['increment_mb']:.1f} |")
        L.append("")
    if cast_rays is not None:
        L += cast_rays_section(cast_rays)
    if instances is not None:
        L += instances_section(instances)
    if outputs is not None:
        L += outputs_section(outputs)
    if retrieval is not None:
        L += _retrieval_section(retrieval)
    L += ["## Other benchmarks", "",
          "Not part of this page's run:", "",
          "- `benches/batch_throughput.py`: `depthray batch` over every shared mesh against a "
          "Python loop over Open3D's `RaycastingScene`, files on disk.",
          "- `benches/large_mesh.py`: a generated 10-million-triangle mesh, one 1024² view, "
          "build time and peak memory.",
          "- `benches/fit_auto.py RESULTS.json`: refits the cost model of `auto` to a bench run.",
          "- `benches/culling_bound.py`: `raster` on only what each view's final image does not "
          "prove hidden (clusters, winning triangles, what two-phase occlusion culling would "
          "draw), each as a mesh of its own: the time occlusion culling could reach if it cost "
          "nothing.",
          ""]
    return "\n".join(L)


def write_page(report: dict, page_path: Path) -> List[Path]:
    """Writes ``page_path`` and, in ``benches/`` beside it, the results JSON and the plot.
    Returns the paths written."""
    page_path = Path(page_path)
    base = page_path.parent
    json_path = base / RESULTS_JSON
    json_path.parent.mkdir(parents=True, exist_ok=True)
    written = []
    if not (json_path.exists() and json.loads(json_path.read_text()) == report):
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    written.append(json_path)
    plot_rel = None
    if _plot(report["results"], base / PLOT_PNG):
        plot_rel = PLOT_PNG.as_posix()
        written.append(base / PLOT_PNG)
    tmp = page_path.with_name(page_path.name + ".tmp")
    docs = [json.loads((base / p).read_text()) if (base / p).is_file() else None
            for p in (RETRIEVAL_JSON, CAST_RAYS_JSON, INSTANCES_JSON, OUTPUTS_JSON)]
    tmp.write_text(page(report, plot_rel, RESULTS_JSON.as_posix(), *docs))
    os.replace(tmp, page_path)
    written.append(page_path)
    return written
