"""Shared fixtures: the real meshes beside the checkout, skipped cleanly when absent (but under
CI=true absence is a failure), and small generated meshes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def shared_meshes_dir() -> Path:
    d = Path(os.environ.get("DEPTHRAY_MESHES", ROOT.parent / "shared" / "meshes"))
    if not d.is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{d} is missing, and CI=true requires the shared meshes")
        pytest.skip(f"{d} not found")
    return d


@pytest.fixture
def meshes() -> Path:
    return shared_meshes_dir()


def square(h=1.0, z=0.0):
    v = np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]], np.float32)
    f = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    return v, f


def identity():
    return np.eye(4).tolist()
