"""Interrupting a batch (SIGINT, SIGKILL, a dead worker) and resuming gives the outputs of an
uninterrupted run, byte for byte; so does another input order."""

from __future__ import annotations

import signal
import subprocess
import time

import psutil
import pytest

import depthray
from batch_helpers import (FAST, assert_consistent, assert_same_outputs, cli, records,
                           run_batch, shared_meshes)

ARGS = [*FAST, "--format", "npy,png16", "--stack", "--jobs", "2"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run over every shared mesh."""
    meshes = shared_meshes()
    out = tmp_path_factory.mktemp("reference") / "out"
    run_batch(meshes[0].parent, "-o", out, *ARGS, check_rc=0)
    assert_consistent(out)
    return meshes, out


def _start_and_kill(meshes, out, sig) -> int:
    """Starts the CLI, sends ``sig`` once a few meshes are recorded, returns the exit status
    after every process of the batch has gone."""
    p = subprocess.Popen(cli(meshes[0].parent, "-o", out, *ARGS), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        if manifest.exists() and len(records(out)) >= 3:
            break
        time.sleep(0.01)
    assert p.poll() is None, "the batch ended before it could be interrupted"
    family = psutil.Process(p.pid).children(recursive=True)
    p.send_signal(sig)
    rc = p.wait(timeout=120)
    p.stdout.close()
    p.stderr.close()
    _, alive = psutil.wait_procs(family, timeout=30)  # workers notice the driver is gone
    assert not alive, f"worker processes outlived the driver: {alive}"
    return rc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_interrupt_then_resume_equals_uninterrupted(reference, tmp_path, sig):
    meshes, ref = reference
    out = tmp_path / "out"
    rc = _start_and_kill(meshes, out, sig)
    assert rc == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    done = [r["output"] for r in records(out)]
    assert 3 <= len(done) < len(meshes), done
    r = run_batch(meshes[0].parent, "-o", out, *ARGS, "--resume", check_rc=0)
    assert f"{len(meshes) - len(done)} rendered, 0 failed, {len(done)} skipped" in r.stdout
    assert_consistent(out)
    assert_same_outputs(out, ref)
    # every mesh recorded ok exactly once over the two runs
    assert sorted(r["output"] for r in records(out)) == sorted(
        p.name.split(".")[0] for p in meshes)


def test_other_input_order_gives_the_same_outputs(reference, tmp_path):
    meshes, ref = reference
    out = tmp_path / "out"
    run_batch(*reversed(meshes), "-o", out, *ARGS, check_rc=0)
    assert_same_outputs(out, ref)


def test_dead_local_worker_is_replaced_and_its_meshes_retried(reference, tmp_path):
    """A worker process killed mid-batch (as the OOM killer would): the meshes in flight are
    run again on a fresh pool and the batch completes."""
    meshes, ref = reference
    killed, first_pool = [], set()

    def kill_a_worker(rec):
        if len(killed) == 0 and rec["status"] == "ok":
            workers = [w for w in psutil.Process().children()
                       if "spawn_main" in " ".join(w.cmdline())]
            first_pool.update(w.pid for w in workers)
            workers[0].kill()
            killed.append(workers[0].pid)

    s = depthray.batch(meshes[0].parent, tmp_path / "out", views="cube", size=32,
                       method="zbuffer-naive", formats="npy,png16", stack=True, jobs=2,
                       on_record=kill_a_worker)
    assert killed
    assert (s.done, s.failed) == (len(meshes), 0), s.errors
    pids = {int(r["worker"].rsplit(":", 1)[1]) for r in records(tmp_path / "out")}
    assert pids - first_pool, pids  # the broken pool was replaced by a fresh one
    assert_consistent(tmp_path / "out")
    assert_same_outputs(tmp_path / "out", ref)
