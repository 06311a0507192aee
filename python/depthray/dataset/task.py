"""One mesh of a batch, run in a worker process (local or Dask): hash the input, load it,
render every view into a staging directory, move it into place, and return the manifest
record. A mesh's own errors become its record; nothing half-written is ever left in place."""

from __future__ import annotations

import hashlib
import os
import shutil
import socket
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any, Dict, Optional, Tuple

from .._core import __version__
from ..api import load_scene, render_to_dir
from .._core import RenderParams
from .manifest import SCHEMA_VERSION
from .placement import UnsafeOutput, final_dir, place, staging_dir

__all__ = ["MeshTask", "error_record", "message", "render_one"]


@dataclass
class MeshTask:
    """What a worker needs for one mesh (picklable)."""

    input: str
    output: str
    out_root: str
    #: the render parameters, ``RenderParams.as_dict()`` (what the manifest records)
    params: Dict[str, Any]
    #: threads for the render; 0 = every core
    threads: int
    #: the latest manifest record of this output when resuming, else None
    previous: Optional[Dict[str, Any]] = None
    #: Dask: threads per worker address (overrides ``threads``); unknown workers get 1
    threads_by_worker: Optional[Dict[str, int]] = None
    #: Dask: let output errors (OSError) propagate, so that the task is retried elsewhere
    raise_output_errors: bool = False
    #: meshes with more triangles are recorded as errors
    max_triangles: Optional[int] = None
    #: resuming: render a mesh whose latest record is a failure with the same input and
    #: parameters again (else it is skipped: the same input fails the same way)
    retry_failed: bool = False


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


def message(path: str, e: BaseException) -> str:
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
        "views": 0, "width": task.params["size"][0], "height": task.params["size"][1],
        "outputs": [], "params": task.params, "loader": None,
        "seconds": 0.0, "load_s": 0.0, "build_s": 0.0, "render_s": 0.0, "write_s": 0.0,
        "worker": f"{socket.gethostname()}:{os.getpid()}", "finished": None,
        "version": __version__, "max_triangles": task.max_triangles,
    }


def _finish(rec: Dict[str, Any], t0: float, error: Optional[str] = None) -> Dict[str, Any]:
    if error is not None:
        rec["status"], rec["error"] = "error", error
    rec["seconds"] = round(time.perf_counter() - t0, 6)
    rec["finished"] = datetime.now(timezone.utc).isoformat(timespec="milliseconds")
    return rec


def _up_to_date(task: MeshTask, sha256: str) -> bool:
    """Resuming: whether the latest record of this output already answers this task — an
    ``ok`` whose files are all there, or (unless ``retry_failed``) an ``error`` of the same
    input bytes, parameters and limits, which would only fail again."""
    prev = task.previous
    if not prev or prev.get("sha256") != sha256 or prev.get("params") != task.params:
        return False
    if prev.get("status") == "error":
        return not task.retry_failed and prev.get("max_triangles") == task.max_triangles
    if prev.get("status") != "ok":
        return False
    outputs = prev.get("outputs")
    if not isinstance(outputs, list) or not outputs:
        return False
    try:
        final = final_dir(task.out_root, task.output, create=False)
    except UnsafeOutput:
        return False
    return final is not None and all(
        isinstance(o, str) and "/" not in o and os.path.isfile(os.path.join(final, o))
        for o in outputs)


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
        return error_record(task, message(task.input, e))


def _render_one(task: MeshTask) -> Dict[str, Any]:
    t0 = time.perf_counter()
    rec = _new_record(task)
    try:
        rec["sha256"], rec["bytes"] = _sha256(task.input)
    except OSError as e:
        return _finish(rec, t0, message(task.input, e))
    if task.previous is not None and _up_to_date(task, rec["sha256"]):
        return {"status": "skipped", "input": task.input, "output": task.output,
                "failed_before": task.previous.get("status") == "error"}
    t = time.perf_counter()
    try:
        # The file's instances (glTF nodes, OBJ groups), so that instance ids name them.
        instances, _, report = load_scene(task.input, report=True, max_triangles=task.max_triangles)
    except (OSError, ValueError) as e:
        return _finish(rec, t0, message(task.input, e))
    rec["load_s"] = round(time.perf_counter() - t, 6)
    rec["triangles"] = sum(m.num_triangles for m, _ in instances)
    rec["vertices"] = sum(m.num_vertices for m, _ in instances)
    rec["loader"] = {k: report[k] for k in
                     ("format", "gzipped", "polygons_triangulated", "faces_dropped")}
    try:
        final_dir(task.out_root, task.output, create=False)  # fail before rendering
    except UnsafeOutput as e:
        return _finish(rec, t0, message(task.input, e))
    staging = staging_dir(task.out_root, task.output)
    try:
        os.makedirs(staging)
        s = render_to_dir(instances, staging, RenderParams(**task.params),
                          threads=_task_threads(task))
        outputs = sorted(os.listdir(staging))
        place(staging, final_dir(task.out_root, task.output, create=True))
    except ValueError as e:  # the mesh cannot be rendered (no triangles...), or an unsafe path
        return _finish(rec, t0, message(task.input, e))
    except OSError as e:
        if task.raise_output_errors:
            raise
        return _finish(rec, t0, message(task.input, e))
    finally:
        if os.path.lexists(staging):
            shutil.rmtree(staging, ignore_errors=True)
    rec.update(status="ok", views=s["views"], outputs=outputs,
               build_s=round(s["build_s"], 6), render_s=round(s["render_s"], 6),
               write_s=round(s["write_s"], 6))
    return _finish(rec, t0)


def error_record(task: MeshTask, text: str) -> Dict[str, Any]:
    """A record for a mesh whose task failed outside :func:`render_one` (a dead worker)."""
    return _finish(_new_record(task), time.perf_counter(), text)
