"""Batches on a real Dask LocalCluster (worker processes on loopback): the outputs of a local
run, and a worker killed mid-batch does not lose or duplicate a mesh."""

from __future__ import annotations

import os
import signal

import pytest

import depthray
from batch_helpers import (FAST, assert_consistent, assert_same_outputs, records, run_batch,
                           shared_meshes)

distributed = pytest.importorskip("distributed")

ARGS = [*FAST, "--format", "npy,png16", "--stack"]


@pytest.fixture(scope="module")
def small_meshes():
    # everything but the 871k-triangle Dragon keeps each test well under a minute
    return [p for p in shared_meshes() if not p.name.startswith("dragon")]


@pytest.fixture(scope="module")
def reference(small_meshes, tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "out"
    run_batch(*small_meshes, "-o", out, *ARGS, "--jobs", "2", check_rc=0)
    return out


@pytest.fixture()
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def test_dask_cli_matches_a_local_run(small_meshes, reference, client, tmp_path):
    address = client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    out = tmp_path / "out"
    r = run_batch(*small_meshes, "-o", out, *ARGS, "--scheduler", address, check_rc=0)
    assert f"{len(small_meshes)} rendered, 0 failed" in r.stdout
    assert_consistent(out)
    assert_same_outputs(out, reference)
    # and the work was spread over both workers
    pids = set(client.run(os.getpid).values())
    assert {int(r["worker"].rsplit(":", 1)[1]) for r in records(out)} == pids


def test_dask_worker_killed_mid_batch(small_meshes, reference, client, tmp_path):
    pids = client.run(os.getpid)  # worker address -> pid
    victim = sorted(pids.values())[0]
    killed = []

    def kill_one_worker(rec):
        if not killed and len(killed_after) >= 3:
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)
        killed_after.append(rec)

    killed_after: list = []
    bad = tmp_path / "bad.off"
    bad.write_bytes(b"OFF\n3 1 0\n0 0 0\n")  # truncated
    s = depthray.batch([*small_meshes, bad], tmp_path / "out", views="cube", size=32,
                       method="zbuffer-naive", formats="npy,png16", stack=True, client=client,
                       retries=2, on_record=kill_one_worker)
    assert killed == [victim]
    assert (s.done, s.failed) == (len(small_meshes), 1), s.errors
    assert "bad.off" in s.errors[0]
    recs = records(tmp_path / "out")
    outputs = [r["output"] for r in recs]
    assert sorted(outputs) == sorted([p.name.split(".")[0] for p in small_meshes] + ["bad"])
    (tmp_path / "out" / "manifest.jsonl").write_text(
        "".join(line for line in open(tmp_path / "out" / "manifest.jsonl")
                if '"output": "bad"' not in line))
    assert_consistent(tmp_path / "out")
    assert_same_outputs(tmp_path / "out", reference)


def test_scheduler_local(small_meshes, tmp_path, reference):
    two = small_meshes[:2]
    out = tmp_path / "out"
    run_batch(*two, "-o", out, *ARGS, "--scheduler", "local", "--jobs", "1", "--quiet",
              check_rc=0)
    for p in two:
        stem = p.name.split(".")[0]
        assert (out / stem / "depth.npy").read_bytes() == \
            (reference / stem / "depth.npy").read_bytes()
