"""Writing depth images to disk: one mesh, every view of a preset, into one directory.

The layout (``STEM.npy``, ``STEM.png``, ``STEM.exr``, ``STEM_preview.png``, ``STEM_ids.npy``,
``depth.npy`` for the stack, and ``cameras.json``) is documented in the README; the writers are
the Rust core's and write every file atomically.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Tuple, Union

from . import DEFAULT_METHOD, _core, as_mesh


def render_to_dir(
    mesh: Any,
    out_dir: Union[str, os.PathLike],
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
    triangle_ids: bool = False,
    stack: bool = False,
    threads: int = 0,
    stats: bool = False,
) -> dict:
    """Renders ``mesh`` (a Mesh or a path) from every view of ``views`` and writes ``formats``
    (comma-separated: npy, png16, exr, preview) and ``cameras.json`` into ``out_dir``. Returns a
    summary dict (views, names, timings, summed stats)."""
    w, h = (size, size) if isinstance(size, int) else size
    return _core.render_to_dir(
        as_mesh(mesh), os.fspath(out_dir), views=views, width=w, height=h, method=method,
        depth=depth, projection=projection, fov_y_degrees=fov, up=up, formats=formats,
        png_scale=png_scale, triangle_ids=triangle_ids, stack=stack, threads=threads, stats=stats,
    )
