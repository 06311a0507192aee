"""Batch rendering of datasets: many meshes, every view of a preset each, resumable, on all cores
of one machine or on a Dask cluster (:mod:`depthray.dask_batch`).

Inputs (``depthray batch INPUT...``, or the ``inputs`` of :func:`batch` / :func:`iter_views`):

- a mesh file (``.off .ply .obj .stl``, each optionally ``.gz``, any case): output
  ``OUT/<name without extension>/``;
- a directory: every supported mesh below it, recursively, in sorted order; hidden files and
  directories (names starting with ``.``) are skipped and symlinked directories are not
  followed (symlinked files are). Output ``OUT/<path relative to the directory without
  extension>/``, so ModelNet's ``class/train/name.off`` goes to ``OUT/class/train/name/``;
- a list file, ``@FILE`` (any name) or a file ending in ``.txt``: one path per line (blank lines
  and lines starting with ``#`` ignored), each a mesh file or a directory; relative paths are
  relative to the list file's directory and keep their relative layout under ``OUT``; absolute
  paths inside that directory are made relative to it, others keep their full path under
  ``OUT`` (without the leading ``/``).

Output names are sanitised component by component: control characters, ``/`` and ``\\`` become
``_``,
``.`` components are dropped, ``..`` becomes ``__`` and a leading ``.`` becomes ``_`` (so no name
can climb out of ``OUT`` or hide in it). Before writing, every existing component of the output
path is checked: a symlink whose target lies outside ``OUT`` is refused (the mesh is recorded
as an error), as is a symlink in place of the output directory itself. Two inputs mapping to the
same output directory: the later one is recorded as an error (``output: null``).

Each mesh is one task: hash the input (sha256 of the bytes), load it once, prepare the method
once, render every view into a staging directory ``OUT/.depthray/staging/...`` with the core's
atomic writers (:func:`depthray.output.render_to_dir`, ``cameras.json`` last), then rename the
staging directory into place (replacing an older one). So an output directory is either absent
or complete — never half-written — whatever is killed when, and stale staging directories are
removed when the next batch starts. Only then is the mesh's record appended to
``OUT/manifest.jsonl`` (schema and durability in :mod:`depthray.manifest`).

``resume=True`` skips a mesh whose latest manifest record is ``ok``, has the same input hash and
the same render parameters, and whose output files all exist; everything else is (re)rendered.
Without ``resume`` every mesh is rendered again and new records are appended (the latest wins).

Parallelism on one machine: ``jobs`` worker processes (default: the number of cores available
to this process), each rendering one mesh at a time with ``threads`` threads (default
``max(1, cores // jobs)``, so ``jobs × threads ≈ cores``). Many small meshes parallelise best
across processes (the default gives one thread each); few large meshes are better served by
fewer jobs and more threads (``--jobs 1`` uses every core inside each render). A worker holds
one mesh at a time; inputs are listed lazily (once to count them for the progress bar, once to
render) and at most ``2 × jobs`` tasks are queued, so memory does not grow with the dataset
(apart from one short key per mesh, kept to detect clashes, and the previous manifest's records
when resuming). A worker process that dies takes the meshes in flight with it: they are retried
on a fresh pool up to ``retries`` times, then recorded as errors.

A first Ctrl-C (SIGINT) stops handing out meshes and lets those in flight finish and be
recorded; a second one kills the workers at once. Either way the output stays consistent and
``--resume`` carries on.
"""

from __future__ import annotations

import errno
import hashlib
import multiprocessing
import os
import re
import shutil
import signal
import socket
import threading
import time
import uuid
import warnings
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from typing import (Any, Callable, Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple,
                    Union)

from . import DEFAULT_METHOD, METHODS, __version__, _core, load_mesh, render_views
from .manifest import MANIFEST_NAME, SCHEMA_VERSION, ManifestWriter, latest_records
from .progress import Progress

__all__ = ["BatchSummary", "MeshInput", "MeshViews", "batch", "iter_inputs", "iter_views",
           "mesh_stem", "MESH_SUFFIXES"]

MESH_SUFFIXES = (".off", ".ply", ".obj", ".stl")
#: Directory under OUT for the batch's own files (staging directories).
CONTROL_DIR = ".depthray"

PathArg = Union[str, "os.PathLike[str]"]

# --------------------------------------------------------------------------------------------
# Listing inputs


@dataclass(frozen=True)
class MeshInput:
    """One mesh of a batch: ``path`` (absolute) to read, ``output`` its directory relative to
    OUT (``/``-separated, sanitised)."""

    path: str
    output: str


def mesh_stem(name: str) -> Optional[str]:
    """``name`` without its mesh extension (``dragon.ply.gz`` -> ``dragon``), or None when it is
    not a supported mesh file name."""
    low = name.lower()
    base = name
    if low.endswith(".gz"):
        base, low = name[:-3], low[:-3]
    for ext in MESH_SUFFIXES:
        if low.endswith(ext) and len(base) > len(ext):
            return base[: -len(ext)]
    return None


_UNSAFE_CHARS = re.compile(r"[\x00-\x1f\x7f\\/]")


def _clean_part(part: str) -> Optional[str]:
    part = _UNSAFE_CHARS.sub("_", part)
    if part in ("", "."):
        return None
    if part == "..":
        return "__"
    if part.startswith("."):
        part = "_" + part[1:]
    return part


def _output_key(dir_parts: Iterable[str], file_name: Optional[str]) -> str:
    """The sanitised ``/``-joined output path for a mesh ``file_name`` below ``dir_parts``."""
    parts = [c for c in (_clean_part(p) for p in dir_parts) if c is not None]
    if file_name is not None:
        stem = mesh_stem(file_name) or os.path.splitext(file_name)[0] or file_name
        last = _clean_part(stem)
        parts.append(last if last is not None else "_")
    return "/".join(parts) if parts else "_"


def _split(path: str) -> List[str]:
    parts = path.replace(os.sep, "/").split("/")
    if os.altsep:
        parts = [q for p in parts for q in p.split(os.altsep)]
    return parts


def _is_list_file(arg: str) -> bool:
    return arg.startswith("@") or (arg.lower().endswith(".txt") and os.path.isfile(arg))


def _walk(root: str, prefix: List[str]) -> Iterator[MeshInput]:
    """Supported meshes below ``root`` in sorted order, lazily."""
    try:
        entries = sorted(os.scandir(root), key=lambda e: e.name)
    except OSError as e:
        raise OSError(e.errno, f"{root}: cannot list directory: {e.strerror}") from None
    for e in entries:
        if e.name.startswith("."):
            continue
        if e.is_dir(follow_symlinks=False):
            yield from _walk(e.path, prefix + [e.name])
        elif mesh_stem(e.name) is not None and e.is_file():
            yield MeshInput(os.path.abspath(e.path), _output_key(prefix, e.name))


def _list_file_entries(list_path: str) -> Iterator[MeshInput]:
    base = os.path.dirname(os.path.abspath(list_path))
    with open(list_path, encoding="utf-8") as f:
        for raw in f:
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            if os.path.isabs(line):
                path = os.path.abspath(line)
                inside = path == base or path.startswith(base.rstrip(os.sep) + os.sep)
                rel = os.path.relpath(path, base) if inside else path
            else:
                path, rel = os.path.abspath(os.path.join(base, line)), line
            parts = _split(rel)
            if os.path.isdir(path):
                yield from _walk(path, parts)
            else:  # a missing or unsupported file is recorded as that mesh's error
                yield MeshInput(path, _output_key(parts[:-1], parts[-1]))


def iter_inputs(inputs: Union[PathArg, Iterable[PathArg]]) -> Iterator[MeshInput]:
    """The meshes named by ``inputs`` (files, directories, list files; see the module doc), in
    order, lazily. Raises ``FileNotFoundError`` for an argument that does not exist (entries of
    list files are yielded anyway and fail as meshes)."""
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    for arg in inputs:
        arg = os.fspath(arg)
        if _is_list_file(arg):
            list_path = arg[1:] if arg.startswith("@") else arg
            if not os.path.isfile(list_path):
                raise FileNotFoundError(errno.ENOENT, f"{list_path}: no such list file")
            yield from _list_file_entries(list_path)
        elif os.path.isdir(arg):
            yield from _walk(arg, [])
        elif os.path.exists(arg):
            yield MeshInput(os.path.abspath(arg), _output_key([], os.path.basename(arg)))
        else:
            raise FileNotFoundError(errno.ENOENT, f"{arg}: no such file or directory")


# --------------------------------------------------------------------------------------------
# One mesh (runs in a worker process, local or Dask)


@dataclass
class MeshTask:
    """What a worker needs for one mesh (picklable)."""

    input: str
    output: str
    out_root: str
    params: Dict[str, Any]
    #: threads for the render; 0 = every core
    threads: int
    #: the latest manifest record of this output when resuming, else None
    previous: Optional[Dict[str, Any]] = None
    #: Dask: threads per worker address (overrides ``threads``); unknown workers get 1
    threads_by_worker: Optional[Dict[str, int]] = None
    #: Dask: let output errors (OSError) propagate, so that the task is retried elsewhere
    raise_output_errors: bool = False


class UnsafeOutput(ValueError):
    """An output path that would leave OUT (through a symlink) or replace a non-directory."""


def _within(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip(os.sep) + os.sep)


def _safe_dir(root: str, parts: List[str], create: bool) -> Optional[str]:
    """The directory ``root/parts...`` with every existing component checked: symlinks must
    resolve inside ``root``. Creates missing components if ``create``; otherwise returns None
    when a component does not exist yet (nothing below it can escape)."""
    cur = root
    for p in parts:
        nxt = os.path.join(cur, p)
        if os.path.islink(nxt):
            target = os.path.realpath(nxt)
            if not _within(target, root):
                raise UnsafeOutput(f"{nxt} is a symlink to {target}, outside the output "
                                   f"directory {root}; refusing to write through it")
            nxt = target
        if not os.path.lexists(nxt):
            if not create:
                return None
            try:
                os.mkdir(nxt)
            except FileExistsError:
                pass
            if os.path.islink(nxt):  # appeared meanwhile: check it on the next try
                raise UnsafeOutput(f"{nxt} became a symlink while being created")
        if not os.path.isdir(nxt):
            raise UnsafeOutput(f"{nxt} exists and is not a directory")
        cur = nxt
    return cur


def _final_dir(root: str, output: str, create: bool) -> Optional[str]:
    parts = output.split("/")
    parent = _safe_dir(root, parts[:-1], create)
    if parent is None:
        return None
    final = os.path.join(parent, parts[-1])
    if os.path.islink(final):
        raise UnsafeOutput(f"{final} is a symlink; refusing to replace it with an output")
    if os.path.lexists(final) and not os.path.isdir(final):
        raise UnsafeOutput(f"{final} exists and is not a directory")
    return final


def _fsync_dir(path: str) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


_OUTPUT_SUFFIXES = (".npy", ".png", ".exr", ".json")


def _replaceable(final: str) -> None:
    """An existing ``final`` may only be replaced if it is an earlier output of ours: plain
    files a render writes (``cameras.json`` among them) and nothing else — never a directory
    that holds inputs or anything else, which would be lost with it."""
    try:
        entries = list(os.scandir(final))
    except FileNotFoundError:
        return
    if not entries:
        return
    names = {e.name for e in entries}
    foreign = [e.name for e in entries
               if not (e.is_file(follow_symlinks=False) and e.name.endswith(_OUTPUT_SUFFIXES))]
    if foreign or "cameras.json" not in names:
        shown = ", ".join(sorted(foreign)[:3]) or "no cameras.json"
        raise UnsafeOutput(f"{final} exists and is not a depthray output directory ({shown}); "
                           "refusing to replace it")


def _place(staging: str, final: str) -> None:
    """Renames the complete ``staging`` directory to ``final``, replacing an older ``final``
    (only an earlier output: see :func:`_replaceable`). Between moving the old one aside and
    moving the new one in, ``final`` is briefly absent (never partial)."""
    _replaceable(final)
    for attempt in range(8):
        try:
            os.rename(staging, final)  # also replaces an empty directory
            break
        except OSError as e:
            if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
        old = f"{staging}.old{attempt}"
        try:
            os.rename(final, old)
        except FileNotFoundError:
            continue  # another writer moved it meanwhile: try again
        try:
            os.rename(staging, final)
        except OSError as e:
            if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
            continue  # another writer got in first: move theirs aside too
        finally:
            shutil.rmtree(old, ignore_errors=True)
        break
    else:
        raise OSError(errno.EBUSY, f"{final}: could not move the new output into place")
    _fsync_dir(os.path.dirname(final))


def _sha256(path: str) -> Tuple[str, int]:
    h, n = hashlib.sha256(), 0
    with open(path, "rb") as f:
        while True:
            b = f.read(1 << 20)
            if not b:
                break
            h.update(b)
            n += len(b)
    return h.hexdigest(), n


def _message(path: str, e: BaseException) -> str:
    text = str(e) or type(e).__name__
    text = " ".join(text.split())  # one line
    return text if path in text else f"{path}: {text}"


def _task_threads(task: MeshTask) -> int:
    if task.threads_by_worker is None:
        return task.threads
    try:
        from distributed import get_worker

        return int(task.threads_by_worker.get(get_worker().address, 1))
    except (ImportError, ValueError):
        return 1


def _new_record(task: MeshTask) -> Dict[str, Any]:
    return {
        "v": SCHEMA_VERSION, "input": task.input, "output": task.output, "status": "error",
        "error": None, "sha256": None, "bytes": None, "triangles": None, "vertices": None,
        "views": 0, "width": task.params["width"], "height": task.params["height"],
        "outputs": [], "params": task.params, "loader": None,
        "seconds": 0.0, "load_s": 0.0, "build_s": 0.0, "render_s": 0.0, "write_s": 0.0,
        "worker": f"{socket.gethostname()}:{os.getpid()}", "finished": None,
        "version": __version__,
    }


def _finish(rec: Dict[str, Any], t0: float, error: Optional[str] = None) -> Dict[str, Any]:
    if error is not None:
        rec["status"], rec["error"] = "error", error
    rec["seconds"] = round(time.perf_counter() - t0, 6)
    rec["finished"] = datetime.now(timezone.utc).isoformat(timespec="milliseconds")
    return rec


def _up_to_date(task: MeshTask, sha256: str) -> bool:
    prev = task.previous
    if not prev or prev.get("status") != "ok" or prev.get("sha256") != sha256:
        return False
    if prev.get("params") != task.params:
        return False
    outputs = prev.get("outputs")
    if not isinstance(outputs, list) or not outputs:
        return False
    try:
        final = _final_dir(task.out_root, task.output, create=False)
    except UnsafeOutput:
        return False
    return final is not None and all(
        isinstance(o, str) and "/" not in o and os.path.isfile(os.path.join(final, o))
        for o in outputs)


def _staging_dir(root: str, output: str) -> str:
    name = _clean_part(output.replace("/", "%"))[-80:]
    return os.path.join(root, CONTROL_DIR, "staging",
                        f"{name}.{os.getpid()}.{uuid.uuid4().hex[:12]}")


def render_one(task: MeshTask) -> Dict[str, Any]:
    """Renders one mesh into ``OUT/<output>/`` and returns its manifest record (or a record
    with status ``skipped`` when resuming and it is up to date). Errors of the mesh are
    returned as a record with status ``error``; nothing half-written is ever left in place.
    Only output errors with ``task.raise_output_errors`` (Dask: retry elsewhere) raise."""
    try:
        return _render_one(task)
    except BaseException as e:  # a Rust panic is a BaseException (pyo3's PanicException)
        if isinstance(e, (KeyboardInterrupt, SystemExit, GeneratorExit)):
            raise
        if task.raise_output_errors and isinstance(e, OSError):
            raise
        return error_record(task, _message(task.input, e))


def _render_one(task: MeshTask) -> Dict[str, Any]:
    from .output import render_to_dir

    t0 = time.perf_counter()
    rec = _new_record(task)
    try:
        rec["sha256"], rec["bytes"] = _sha256(task.input)
    except OSError as e:
        return _finish(rec, t0, _message(task.input, e))
    if task.previous is not None and _up_to_date(task, rec["sha256"]):
        return {"status": "skipped", "input": task.input, "output": task.output}
    t = time.perf_counter()
    try:
        mesh, report = load_mesh(task.input, report=True)
    except (OSError, ValueError) as e:
        return _finish(rec, t0, _message(task.input, e))
    rec["load_s"] = round(time.perf_counter() - t, 6)
    rec["triangles"], rec["vertices"] = mesh.num_triangles, mesh.num_vertices
    rec["loader"] = {k: report[k] for k in
                     ("format", "gzipped", "polygons_triangulated", "faces_dropped")}
    try:
        _final_dir(task.out_root, task.output, create=False)  # fail before rendering
    except UnsafeOutput as e:
        return _finish(rec, t0, _message(task.input, e))
    p = task.params
    staging = _staging_dir(task.out_root, task.output)
    try:
        os.makedirs(staging)
        s = render_to_dir(
            mesh, staging, views=p["views"], size=(p["width"], p["height"]),
            method=p["method"], depth=p["depth"], projection=p["projection"],
            fov=p["fov_y_degrees"], up=p["up"], formats=p["formats"],
            png_scale=p["png_scale"], stack=p["stack"], threads=_task_threads(task),
        )
        outputs = sorted(os.listdir(staging))
        _place(staging, _final_dir(task.out_root, task.output, create=True))
    except ValueError as e:  # the mesh cannot be rendered (no triangles...), or an unsafe path
        return _finish(rec, t0, _message(task.input, e))
    except OSError as e:
        if task.raise_output_errors:
            raise
        return _finish(rec, t0, _message(task.input, e))
    finally:
        if os.path.lexists(staging):
            shutil.rmtree(staging, ignore_errors=True)
    rec.update(status="ok", views=s["views"], outputs=outputs,
               build_s=round(s["build_s"], 6), render_s=round(s["render_s"], 6),
               write_s=round(s["write_s"], 6))
    return _finish(rec, t0)


def error_record(task: MeshTask, message: str) -> Dict[str, Any]:
    """A record for a mesh whose task failed outside :func:`render_one` (a dead worker)."""
    return _finish(_new_record(task), time.perf_counter(), message)


# --------------------------------------------------------------------------------------------
# The driver


@dataclass
class BatchSummary:
    """What a batch did. ``done``: meshes rendered by this run; ``skipped``: up to date
    (``resume``); ``failed``: recorded as errors; ``total``: meshes listed (None when the inputs
    were a one-shot iterator); ``seconds``: wall time of the run."""

    output: str
    manifest: str
    total: Optional[int] = None
    done: int = 0
    failed: int = 0
    skipped: int = 0
    views: int = 0
    seconds: float = 0.0
    interrupted: bool = False
    #: the first 100 error messages
    errors: List[str] = field(default_factory=list)

    @property
    def meshes_per_s(self) -> float:
        """Meshes rendered (``done``) per second of wall time."""
        return self.done / self.seconds if self.seconds > 0 else 0.0

    @property
    def views_per_s(self) -> float:
        return self.views / self.seconds if self.seconds > 0 else 0.0

    @property
    def ok(self) -> bool:
        return self.failed == 0 and not self.interrupted

    def as_dict(self) -> Dict[str, Any]:
        d = asdict(self)
        d.update(meshes_per_s=self.meshes_per_s, views_per_s=self.views_per_s, ok=self.ok)
        return d

    def __str__(self) -> str:
        s = (f"{self.done} rendered, {self.failed} failed, {self.skipped} skipped in "
             f"{self.seconds:.2f} s ({self.meshes_per_s:.2f} meshes/s, "
             f"{self.views_per_s:.1f} views/s) -> {self.output}")
        return s + (" (interrupted)" if self.interrupted else "")


def available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _params(views, size, method, depth, projection, fov, up, formats, png_scale, stack) -> dict:
    w, h = (size, size) if isinstance(size, int) else (int(size[0]), int(size[1]))
    fmts = sorted({f.strip().lower() for f in formats.split(",") if f.strip()})
    return {"views": views, "width": w, "height": h, "method": method, "depth": depth,
            "projection": projection, "fov_y_degrees": float(fov), "up": up,
            "formats": ",".join(fmts), "png_scale": None if png_scale is None else float(png_scale),
            "stack": bool(stack)}


def _validate(p: dict) -> None:
    """Raises ValueError for parameters that would fail every mesh (before any work)."""
    if p["width"] <= 0 or p["height"] <= 0:
        raise ValueError(f"image size must be positive, got {p['width']}x{p['height']}")
    if p["method"] not in METHODS:
        raise ValueError(f"unknown method {p['method']!r} (expected one of {', '.join(METHODS)})")
    if p["depth"] not in ("z", "distance"):
        raise ValueError(f"depth must be 'z' or 'distance', got {p['depth']!r}")
    bad = [f for f in p["formats"].split(",") if f not in _core.FORMATS]
    if bad or not p["formats"]:
        raise ValueError(f"unknown format(s) {bad} (expected {', '.join(_core.FORMATS)})")
    tri = _core.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    _core.view_cameras(tri, p["views"], p["width"], p["height"], p["projection"],
                       p["fov_y_degrees"], p["up"])


class _Interrupts:
    """SIGINT while a batch runs: the first sets ``stopping`` (finish what is in flight), the
    second raises KeyboardInterrupt (abort). Only installed in the main thread."""

    def __init__(self):
        self.count = 0
        self._old = None

    @property
    def stopping(self) -> bool:
        return self.count > 0

    def _handler(self, signum, frame):
        self.count += 1
        if self.count >= 2:
            raise KeyboardInterrupt
        self.on_first()

    def on_first(self) -> None:  # replaced by the driver (a message)
        pass

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent_pid:
            os._exit(1)  # the driver is gone (killed): stop rendering for nobody


def _worker_init(parent_pid: int) -> None:
    # Ctrl-C in a terminal reaches the whole process group: the driver decides what happens.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _terminate(ex: ProcessPoolExecutor) -> None:
    # ProcessPoolExecutor has no public way to stop running tasks before Python 3.14
    # (terminate_workers); _processes has been there since 3.2.
    for p in list((getattr(ex, "_processes", None) or {}).values()):
        try:
            p.terminate()
        except (OSError, AttributeError):
            pass
    ex.shutdown(wait=False, cancel_futures=True)


Item = Union[MeshTask, Dict[str, Any]]


def _run_local(items: Iterator[Item], jobs: int, retries: int,
               handle: Callable[[Dict[str, Any]], None], interrupts: _Interrupts) -> None:
    """Runs the tasks on ``jobs`` processes (in this process when ``jobs == 1``); ready records
    (dicts) in ``items`` are handled as they come."""
    if jobs == 1:
        for item in items:
            if interrupts.stopping:
                return
            handle(item if isinstance(item, dict) else render_one(item))
        return
    ctx = multiprocessing.get_context("spawn")
    window = 2 * jobs
    pending: deque = deque()  # tasks whose worker died, to run again first
    tries: Dict[str, int] = {}
    exhausted = False
    while True:
        ex = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_worker_init,
                                 initargs=(os.getpid(),))
        inflight: Dict[Any, MeshTask] = {}
        broken = False
        try:
            while True:
                while not broken and not interrupts.stopping and len(inflight) < window:
                    if pending:
                        task = pending.popleft()
                    else:
                        item = next(items, None)
                        if item is None:
                            exhausted = True
                            break
                        if isinstance(item, dict):
                            handle(item)
                            continue
                        task = item
                    try:
                        inflight[ex.submit(render_one, task)] = task
                    except BrokenProcessPool:
                        pending.appendleft(task)
                        broken = True
                if not inflight:
                    break
                done, _ = wait(list(inflight), timeout=0.25, return_when=FIRST_COMPLETED)
                for f in done:
                    task = inflight.pop(f)
                    try:
                        rec = f.result()
                    except BrokenProcessPool:
                        broken = True
                        n = tries[task.output] = tries.get(task.output, 0) + 1
                        if n > retries:
                            handle(error_record(task, f"{task.input}: the worker process died "
                                                      f"while rendering it ({n} tries)"))
                        else:
                            pending.append(task)
                    except Exception as e:  # noqa: BLE001 - recorded, the batch goes on
                        handle(error_record(task, _message(task.input, e)))
                    else:
                        handle(rec)
        except BaseException:  # Ctrl-C twice, or an input that cannot be listed
            _terminate(ex)
            raise
        ex.shutdown(wait=True)
        if broken and not interrupts.stopping and (pending or not exhausted):
            continue  # a fresh pool for the rest
        return


def _clean_staging(root: str) -> None:
    """Removes staging directories left by killed runs (the caller holds the manifest lock)."""
    control = os.path.join(root, CONTROL_DIR)
    if os.path.islink(control) or (os.path.lexists(control) and not os.path.isdir(control)):
        raise UnsafeOutput(f"{control} must be a directory of depthray's own")
    staging = os.path.join(control, "staging")
    if os.path.isdir(staging):
        for name in os.listdir(staging):
            shutil.rmtree(os.path.join(staging, name), ignore_errors=True)


def _remove_empty_control_dir(root: str) -> None:
    for d in (os.path.join(root, CONTROL_DIR, "staging"), os.path.join(root, CONTROL_DIR)):
        try:
            os.rmdir(d)
        except OSError:
            pass


def batch(
    inputs: Union[PathArg, Iterable[PathArg]],
    out: PathArg,
    *,
    views: str = "front",
    size: Union[int, Tuple[int, int]] = 256,
    method: str = DEFAULT_METHOD,
    depth: str = "z",
    projection: str = "perspective",
    fov: float = 40.0,
    up: str = "y",
    formats: str = "npy",
    png_scale: Optional[float] = None,
    stack: bool = False,
    jobs: Optional[int] = None,
    threads: Optional[int] = None,
    client: Any = None,
    resume: bool = False,
    retries: int = 2,
    progress: Union[bool, str] = False,
    progress_interval: float = 10.0,
    on_record: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> BatchSummary:
    """Renders every mesh of ``inputs`` (files, directories, list files) from every view of
    ``views`` into ``out/<relative path>/`` and records each in ``out/manifest.jsonl``.

    The render parameters are those of :func:`depthray.output.render_to_dir` (``size`` is ``W``
    or ``(W, H)``; ``formats`` comma-separated npy, png16, exr, preview; ``stack`` also writes
    ``depth.npy`` ``(V, H, W)``). ``jobs`` worker processes (default: every core) with
    ``threads`` threads each (default ``max(1, cores // jobs)``). ``client``: a
    ``dask.distributed.Client``, a scheduler address ``"tcp://host:port"``, or ``"local"`` (a
    ``LocalCluster`` of ``jobs`` single-threaded worker processes) runs one task per mesh on
    the cluster instead, with ``retries`` retries of a task that raised; ``out`` must then be
    the same path on every worker. ``resume`` skips meshes that are up to date (module doc).
    ``progress``: False, True / ``"auto"`` (a bar on a terminal, lines otherwise), ``"bar"``,
    ``"lines"``, on stderr. ``on_record(record)`` is called in this process for every mesh's
    record as it is written (and for skipped ones, with status ``skipped``).

    With ``jobs > 1`` the workers are started with multiprocessing's ``spawn``: a script that
    calls this must guard its top level with ``if __name__ == "__main__":``.

    Returns a :class:`BatchSummary`; meshes that failed are in it and in the manifest, they do
    not raise. Raises ``ValueError`` / ``OSError`` for bad parameters, and for missing inputs
    (before rendering anything when ``inputs`` is a path or a list; as they come for other
    iterables). The same file named twice is rendered once (the second counts as skipped).

    Example::

        import depthray
        s = depthray.batch("ModelNet40/", "out/", views="dodecahedron", size=128, resume=True)
        print(s.done, s.failed, s.meshes_per_s)
    """
    t_start = time.perf_counter()
    params = _params(views, size, method, depth, projection, fov, up, formats, png_scale, stack)
    _validate(params)
    if retries < 0:
        raise ValueError("retries must be >= 0")
    cores = available_cores()
    if jobs is None or jobs <= 0:
        jobs = cores
    threads_given = threads is not None
    if threads is None:
        threads = max(1, cores // jobs)
    reiterable = isinstance(inputs, (str, os.PathLike, list, tuple))
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    if reiterable:
        inputs = list(inputs)
        total: Optional[int] = sum(1 for _ in iter_inputs(inputs))  # also checks they exist
    else:
        total = None

    root = os.path.realpath(os.path.abspath(os.fspath(out)))
    os.makedirs(root, exist_ok=True)
    manifest_path = os.path.join(root, MANIFEST_NAME)
    summary = BatchSummary(output=root, manifest=manifest_path, total=total)
    dask_client, close_client = None, None
    with ManifestWriter(manifest_path) as writer:
        _clean_staging(root)
        os.makedirs(os.path.join(root, CONTROL_DIR, "staging"), exist_ok=True)
        previous: Dict[str, dict] = {}
        if resume:
            previous = {k: {f: r.get(f) for f in ("status", "sha256", "params", "outputs")}
                        for k, r in latest_records(manifest_path).items()}
        threads_by_worker = None
        if client is not None:
            from . import dask_batch

            dask_client, close_client = dask_batch.connect(client, jobs)
            try:
                if not threads_given:
                    threads_by_worker = dask_batch.threads_by_worker(dask_client)
            except BaseException:
                if close_client is not None:
                    close_client()
                raise
        mode = "none" if progress is False else ("auto" if progress is True else progress)
        bar = Progress(total, mode, interval=progress_interval)

        def handle(rec: Dict[str, Any]) -> None:
            status = rec.get("status")
            if status == "skipped":
                summary.skipped += 1
            else:
                writer.append(rec)
                if status == "ok":
                    summary.done += 1
                    summary.views += int(rec.get("views") or 0)
                else:
                    summary.failed += 1
                    if len(summary.errors) < 100:
                        summary.errors.append(str(rec.get("error")))
                    bar.message(f"depthray: error: {rec.get('error')}")
            bar.update(status if status in ("ok", "skipped") else "error",
                       int(rec.get("views") or 0))
            if on_record is not None:
                on_record(rec)

        def items() -> Iterator[Item]:
            seen: Dict[str, str] = {}  # output -> the input that has it
            for m in iter_inputs(inputs):
                first = seen.get(m.output)
                if first is None:
                    seen[m.output] = m.path
                elif first == m.path:  # the same file named twice: rendered once
                    yield {"status": "skipped", "input": m.path, "output": m.output}
                    continue
                else:
                    t = MeshTask(m.path, None, root, params, threads)  # type: ignore[arg-type]
                    yield error_record(t, f"{m.path}: its output directory {m.output!r} is "
                                          f"already used by {first}")
                    continue
                yield MeshTask(m.path, m.output, root, params, threads,
                               previous.get(m.output) if resume else None,
                               threads_by_worker, raise_output_errors=dask_client is not None)

        interrupts = _Interrupts()
        interrupts.on_first = lambda: bar.message(
            "depthray: interrupted: finishing the meshes in flight (Ctrl-C again to abort)")
        try:
            with interrupts:
                if dask_client is not None:
                    from . import dask_batch

                    dask_batch.run(dask_client, items(), retries, handle, interrupts)
                else:
                    _run_local(items(), jobs, retries, handle, interrupts)
            summary.interrupted = interrupts.stopping
        except KeyboardInterrupt:
            summary.interrupted = True
        finally:
            bar.close()
            if close_client is not None:
                close_client()
            _clean_staging(root)  # what dead or killed workers of this run left
            _remove_empty_control_dir(root)
    summary.seconds = time.perf_counter() - t_start
    return summary


# --------------------------------------------------------------------------------------------
# Without touching disk


class MeshViews(NamedTuple):
    """One mesh of :func:`iter_views`: ``path``, ``depth`` ``(V, H, W)`` float32 (inf = miss),
    ``cameras`` ``[(name, Camera), ...]`` in the same order."""

    path: str
    depth: Any
    cameras: List[Tuple[str, Any]]


def iter_views(
    inputs: Union[PathArg, Iterable[PathArg]],
    *,
    views: str = "fibonacci:20",
    size: Union[int, Tuple[int, int]] = 256,
    method: str = DEFAULT_METHOD,
    depth: str = "z",
    projection: str = "perspective",
    fov: float = 40.0,
    up: str = "y",
    threads: int = 0,
    on_error: str = "raise",
) -> Iterator[MeshViews]:
    """Yields ``(path, depth_stack, cameras)`` (a :class:`MeshViews`) for every mesh of
    ``inputs`` (files, directories, list files, as for :func:`batch`), in order, rendered in
    this process with :func:`depthray.render_views` — nothing is written to disk. One mesh is
    loaded at a time. ``on_error="skip"`` warns and goes on when a mesh cannot be loaded or
    rendered; ``"raise"`` (default) raises.

    Example (a PyTorch-style loader)::

        for path, depth, cameras in depthray.iter_views("ModelNet40/", views="cube", size=64):
            ...  # depth: (6, 64, 64) float32
    """
    if on_error not in ("raise", "skip"):
        raise ValueError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
    for m in iter_inputs(inputs):
        try:
            stack, cams = render_views(m.path, views, size=size, method=method, depth=depth,
                                       projection=projection, fov=fov, up=up, threads=threads,
                                       return_cameras=True)
        except (OSError, ValueError) as e:
            if on_error == "raise":
                raise
            warnings.warn(f"depthray.iter_views: skipped {_message(m.path, e)}", stacklevel=2)
            continue
        yield MeshViews(m.path, stack, cams)


# --------------------------------------------------------------------------------------------
# Command line: `depthray batch` (wired into cli.py)


def add_arguments(p) -> None:
    """Adds the arguments of ``depthray batch`` to the argparse (sub)parser ``p``."""
    from .cli import _add_view_args

    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="mesh files (.off .ply .obj .stl, optionally .gz), directories "
                        "(searched recursively) or list files (@FILE or FILE.txt, one path a line)")
    p.add_argument("-o", "--output", required=True,
                   help="output directory; OUT/<relative path without extension>/ per mesh and "
                        "OUT/manifest.jsonl")
    _add_view_args(p)
    p.add_argument("--method", default=DEFAULT_METHOD, choices=list(METHODS))
    p.add_argument("--depth", choices=["z", "distance"], default="z")
    p.add_argument("--format", default="npy",
                   help="comma-separated: npy, png16, exr, preview (default npy)")
    p.add_argument("--png-scale", type=float, default=None,
                   help="fixed png16 scale (value = depth * scale); default fits each view")
    p.add_argument("--stack", action="store_true",
                   help="also write depth.npy per mesh: all views (V, H, W) float32")
    p.add_argument("--jobs", "-j", type=int, default=0,
                   help="worker processes, one mesh each at a time (default 0 = every core)")
    p.add_argument("--threads", type=int, default=None,
                   help="threads per render (default: cores // jobs, at least 1)")
    p.add_argument("--resume", action="store_true",
                   help="skip meshes already rendered with the same input bytes and parameters")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:PORT, or 'local' for a LocalCluster "
                        "of --jobs worker processes (needs depthray[dask])")
    p.add_argument("--retries", type=int, default=2,
                   help="times a mesh is tried again when its worker dies (default 2)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress and no summary")
    p.add_argument("--progress-interval", type=float, default=10.0, metavar="SECONDS",
                   help="seconds between progress lines when stderr is not a terminal (default 10)")


def run_command(args) -> int:
    """``depthray batch``: exit status 0 when every mesh is ok, 1 when any failed, 130 when
    interrupted (2 for bad arguments, from cli.main)."""
    s = batch(
        args.inputs, args.output, views=args.views, size=args.size, method=args.method,
        depth=args.depth, projection=args.projection, fov=args.fov, up=args.up,
        formats=args.format, png_scale=args.png_scale, stack=args.stack, jobs=args.jobs,
        threads=args.threads, client=args.scheduler, resume=args.resume, retries=args.retries,
        progress="none" if args.quiet else "auto", progress_interval=args.progress_interval,
    )
    if not args.quiet:
        print(f"depthray batch: {s}; manifest {s.manifest}")
    if s.interrupted:
        return 130
    return 0 if s.failed == 0 else 1
