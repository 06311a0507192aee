"""Byte-identical outputs whatever the thread count and the SIMD level chosen at run time."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import depthray


def digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("method", [m for m in depthray.METHODS if m not in ("naive",)])
def test_threads_and_simd_levels_give_identical_bytes(tmp_path, method):
    outs = []
    for threads, simd in [("1", "auto"), ("2", "auto"), ("2", "scalar"), ("1", "avx2")]:
        out = tmp_path / f"{threads}-{simd}"
        env = dict(os.environ, DEPTHRAY_SIMD=simd)
        r = subprocess.run([sys.executable, "-m", "depthray.cli", "render", "--views", "fibonacci:3",
                            "--size", "64", "--method", method, "--format", "npy,png16,exr,preview",
                            "--triangle-ids", "--stack", "--threads", threads, "-o", str(out)],
                           capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr
        outs.append(digest(out))
    assert len(outs[0]) > 10
    for o in outs[1:]:
        assert o == outs[0]
