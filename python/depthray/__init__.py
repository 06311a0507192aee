"""depthray: depth images of triangle meshes.

Implements "Enhanced Ray Tracing Algorithm for Depth Image Generation" (Ahmed, Shedeed, Hegazy,
2015) — its Enhanced RT, naive ray tracing and naive z-buffer — next to fast exact methods.

This module only re-exports: the API is :mod:`depthray.api`, the core types come from the Rust
extension, and the dataset code (:mod:`depthray.dataset`: ``batch``, ``iter_views``) is
imported on first use, so ``import depthray`` costs little beyond numpy.

Example::

    import depthray
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    cam = depthray.Camera.fit(mesh, view_dir=[0, 0, -1], up=[0, 1, 0], width=256, height=256)
    depth = depthray.render(mesh, cam, method="enhanced")      # (256, 256) float32
    stack = depthray.render_views(mesh, views="fibonacci:8", size=128)   # (8, 128, 128)
    summary = depthray.batch("ModelNet40/", "out/", views="cube", size=64, resume=True)
"""

from __future__ import annotations

from typing import Any

from ._core import Camera, Mesh, RenderParams, __version__, lidar_rays
from .api import (DEFAULT_METHOD, MESH_SUFFIXES, METHODS, OUTPUTS, RenderResult, Scene, Stats,
                  as_mesh, depth_to_points, example_mesh_path, load_cameras, load_mesh,
                  load_scene, render, render_to_dir, render_views, view_cameras)

# Names of the dataset code, imported on first use (``depthray.batch`` is a function).
_LAZY = {"batch", "iter_views", "BatchSummary", "MeshViews"}

__all__ = [
    "Camera",
    "Mesh",
    "RenderParams",
    "Scene",
    "Stats",
    "BatchSummary",
    "MeshViews",
    "RenderResult",
    "DEFAULT_METHOD",
    "MESH_SUFFIXES",
    "METHODS",
    "OUTPUTS",
    "__version__",
    "as_mesh",
    "depth_to_points",
    "batch",
    "example_mesh_path",
    "iter_views",
    "lidar_rays",
    "load_cameras",
    "load_mesh",
    "load_scene",
    "render",
    "render_to_dir",
    "render_views",
    "view_cameras",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from . import dataset

        value = getattr(dataset, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'depthray' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | _LAZY)
