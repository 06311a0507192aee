"""The Python API of depthray: loading meshes, fitting cameras, rendering one view, many views,
or every view of a preset into a directory.

Conventions (see ``docs/conventions.md``): OpenCV camera frame (x right, y down, z forward);
pixel (u, v) has its centre at (u + 0.5, v + 0.5); row 0 is the top row; depth ``"z"`` (along
the optical axis, the default) or ``"distance"`` (along the ray), in world units; misses are
``inf`` in depth arrays and ``-1`` in triangle-id arrays.

View and render parameters (view preset, image size, method, depth kind, projection, field of
view, up axis, output formats) are one :class:`RenderParams` bundle made by the core: every
function here that takes them builds one from its keyword arguments, so the defaults live in
one place (the core's ``RenderJob::default``) and a bad value fails before any work with a
``ValueError`` naming it.
"""

from __future__ import annotations

import errno
import operator
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from ._core import Camera, Mesh, RenderParams

__all__ = [
    "METHODS",
    "MESH_SUFFIXES",
    "OUTPUTS",
    "RenderResult",
    "Scene",
    "Stats",
    "as_mesh",
    "depth_to_points",
    "load_scene",
    "example_mesh_path",
    "load_cameras",
    "load_mesh",
    "render",
    "render_to_dir",
    "render_views",
    "view_cameras",
]

#: The method names, in the core's order (``auto`` is the default).
METHODS: Tuple[str, ...] = tuple(_core.METHODS)
DEFAULT_METHOD: str = RenderParams().method
#: The preset of :func:`render_views` and :func:`depthray.iter_views` when none is given.
MANY_VIEWS = "fibonacci:20"

PathArg = Union[str, "os.PathLike[str]"]
Size = Union[int, Tuple[int, int]]


#: More threads than this is a mistake, not a request (each costs a stack and a start).
MAX_THREADS = 1024


def _threads(value: Any) -> int:
    """A thread count: 0 (every core) up to :data:`MAX_THREADS`."""
    n = _count(value, "threads")
    if n > MAX_THREADS:
        raise ValueError(f"threads must be at most {MAX_THREADS} (0 = every core), got {n}")
    return n


def _count(value: Any, name: str) -> int:
    """A non-negative integer argument (numpy integers too), or a clear error naming it."""
    if isinstance(value, bool):
        raise TypeError(f"{name} must be an integer, got a bool")
    try:
        n = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}") from None
    if n < 0:
        raise ValueError(f"{name} must be >= 0, got {n}")
    return n


@dataclass(frozen=True)
class Stats:
    """What one render counted and how long it took (the paper's Tables 1 and 2 columns).

    Counters are zero unless the render was asked for ``stats=True``; times are always set.
    ``hit_rate`` is the paper's "successful hit rate": hit pixels / ray–triangle tests;
    ``depth_updates``: tests whose hit became the pixel's nearest so far (Algorithm 1, line 13).
    """

    rays: int
    hit_pixels: int
    ray_triangle_tests: int
    depth_updates: int
    bbox_tests: int
    nodes_visited: int
    fragments: int
    hit_rate: float
    prepare_s: float
    search_s: float
    trace_s: float

    @classmethod
    def from_dict(cls, d: dict) -> "Stats":
        return cls(**{f.name: d[f.name] for f in fields(cls)})

    @property
    def total_s(self) -> float:
        return self.prepare_s + self.search_s + self.trace_s


#: The per-pixel outputs a render can return, by name (see :class:`RenderResult`).
OUTPUTS: Tuple[str, ...] = tuple(_core.OUTPUTS)


@dataclass(frozen=True)
class RenderResult:
    """One rendered view, from :func:`render` (``full=True`` or ``outputs=``) and
    :meth:`Scene.render` alike.

    - ``depth`` (H, W) float32, ``inf`` = miss;
    - ``triangle_id`` (H, W) int32, the triangle within its mesh, ``-1`` = miss;
    - ``instance_id`` (H, W) int32, which instance of the scene (0 for a single mesh), ``-1`` =
      miss;
    - ``normal`` (H, W, 3) float32: the unit geometric normal of the hit triangle, oriented by
      its winding, in the world frame (or the camera's, ``normal_frame="camera"``);
    - ``points`` (H, W, 3) float32: the world point seen at each pixel;
    - ``uv`` (H, W, 2) float32: barycentric weights of the hit triangle's corners 1 and 2;
    - ``stats``: :class:`Stats`.

    ``normal``, ``points`` and ``uv`` are NaN at misses, and ``None`` unless asked for in
    ``outputs``: they are computed after the render from the triangle ids, the same way for
    every method.
    """

    depth: np.ndarray
    triangle_id: np.ndarray
    stats: Stats
    instance_id: np.ndarray
    normal: Optional[np.ndarray] = None
    points: Optional[np.ndarray] = None
    uv: Optional[np.ndarray] = None

    @classmethod
    def _from_core(cls, d: dict) -> "RenderResult":
        return cls(stats=Stats.from_dict(d.pop("stats")), **d)


def _outputs(outputs: Optional[Sequence[str]]) -> List[str]:
    if outputs is None:
        return []
    if isinstance(outputs, str):
        outputs = [outputs]
    names = list(outputs)
    for name in names:
        if name not in OUTPUTS:
            raise ValueError(f"unknown output {name!r} (expected any of {', '.join(OUTPUTS)})")
    return names


def _is_transform(m: Any) -> bool:
    """A 4x4 matrix or an (N, 4, 4) array of them."""
    try:
        shape = np.asarray(m, dtype=np.float64).shape
    except (TypeError, ValueError):
        return False
    return shape == (4, 4) or (len(shape) == 3 and shape[1:] == (4, 4))


def _is_trimesh_scene(obj: Any) -> bool:
    return hasattr(obj, "graph") and hasattr(obj, "geometry") and not hasattr(obj, "faces")


def _trimesh_scene_instances(scene: Any) -> List[Tuple[Mesh, List[List[float]]]]:
    """The instances of a ``trimesh.Scene``: one per node that holds a triangle mesh, with the
    node's world transform; nodes sharing a geometry share one :class:`Mesh`. Geometry without
    faces (paths, point clouds) is skipped."""
    meshes: dict = {}
    out = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        if not hasattr(geom, "faces") or len(geom.faces) == 0:
            continue
        if name not in meshes:
            meshes[name] = as_mesh(geom)
        out.append((meshes[name], np.asarray(transform, dtype=np.float64).tolist()))
    return out


def _instances(obj: Any) -> Union[Mesh, List[Tuple[Mesh, np.ndarray]]]:
    """What :class:`Scene` is made of: a Mesh, or a list of ``(Mesh, 4x4)`` instances."""
    if isinstance(obj, Scene):
        return obj.instances
    if _is_trimesh_scene(obj):
        return _trimesh_scene_instances(obj)
    if isinstance(obj, tuple) and len(obj) == 2 and (
            _is_transform(obj[1]) or (isinstance(obj[0], Mesh) and isinstance(obj[1], np.ndarray))):
        obj = [obj]  # one (mesh, transforms) pair
    if isinstance(obj, list) or (isinstance(obj, tuple) and not _is_mesh_pair(obj)):
        out = []
        for i, item in enumerate(obj):
            if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], Mesh) \
                    and isinstance(item[1], np.ndarray) and not _is_transform(item[1]):
                raise ValueError(f"scene item {i}: the transforms must be a 4x4 matrix or an (N, 4, 4) "
                                 f"array, got an array of shape {item[1].shape}")
            if isinstance(item, tuple) and len(item) == 2 and _is_transform(item[1]):
                m, t = item
                out.append((as_mesh(m), np.ascontiguousarray(t, dtype=np.float64)))
            elif _is_trimesh_scene(item):
                out.extend(_trimesh_scene_instances(item))
            else:
                try:
                    out.append((as_mesh(item), np.eye(4).tolist()))
                except TypeError as e:
                    raise TypeError(f"scene item {i}: {e}") from None
        return out
    return as_mesh(obj)


def _is_mesh_pair(obj: tuple) -> bool:
    """A ``(vertices (n, 3), faces (m, 3))`` pair rather than a tuple of scene items."""
    if len(obj) != 2 or isinstance(obj[0], (Mesh, tuple)) or _is_transform(obj[1]):
        return False
    try:
        return np.asarray(obj[1]).ndim == 2 and np.asarray(obj[0]).ndim == 2
    except (TypeError, ValueError):
        return False


class Scene(_core.Scene):
    """One method prepared for a mesh or a scene of several: ``render`` once per view.

    ``Scene(obj, method="auto", views=1, width=256, height=256)``: ``obj`` is anything
    :func:`as_mesh` takes, a ``trimesh.Scene`` (its instances kept), or a list whose items are
    meshes or ``(mesh, transforms)`` pairs, ``transforms`` one 4x4 world-from-mesh matrix or an
    ``(N, 4, 4)`` array placing the mesh N times (read in place, so a million instances cost
    the array, not a Python list of matrices); one pair alone needs no list. ``auto`` is
    resolved for ``views`` views of ``width`` x ``height``.

    Every method renders a scene bit for bit like the one world-space mesh its instances make
    (the merged mesh). ``bvh`` shares geometry: one BVH per distinct mesh under one over the
    instances, so a hundred instances of a mesh cost little more than one
    (``shares_geometry`` is true). The other methods render the merged mesh itself, a copy of
    every instance's triangles, and refuse one of more than 2**25 triangles; ``auto`` takes
    ``bvh`` there. ``triangle_id`` is the triangle within its instance's mesh and
    ``instance_id`` the instance's index. On a shared scene only ``mesh`` makes the merged
    mesh (on first use); ray queries (``cast_rays``...), panoramic and clipped cameras trace
    the shared BVH and answer as the merged mesh, bit for bit.

    A scene pickles as its meshes (each once), its transforms, method and plan, and is
    prepared again where it is unpickled: rebuilding a BVH takes a fraction of a second per
    million triangles, less than shipping it would cost, and keeps the pickle independent of
    the structure's layout.
    """

    def __new__(cls, obj: Any, method: str = DEFAULT_METHOD, views: int = 1, width: int = 256,
                height: int = 256):
        return super().__new__(cls, _instances(obj), method, views, width, height)

    def render(
        self,
        camera: Camera,
        *,
        depth: Optional[str] = None,
        stats: bool = False,
        row_stride: int = 1,
        threads: int = 0,
        full: bool = False,
        outputs: Optional[Sequence[str]] = None,
        normal_frame: str = "world",
    ) -> Union[np.ndarray, RenderResult]:
        """Renders one view: the (H, W) depth array, or a :class:`RenderResult` with
        ``full=True`` or when ``outputs`` names any of :data:`OUTPUTS` (e.g.
        ``("depth", "normal")``; only those named are computed). ``stats=True`` gathers the
        counters. The GIL is released while rendering."""
        names = _outputs(outputs)
        d = self._render(_check_camera(camera), depth=_params(None, depth=depth).depth,
                         stats=stats, row_stride=_count(row_stride, "row_stride"),
                         threads=_threads(threads), outputs=names,
                         normal_frame=normal_frame)
        if not (full or outputs is not None):
            return d["depth"]
        return RenderResult._from_core(d)

    def render_many(
        self,
        cameras: Sequence[Camera],
        *,
        depth: Optional[str] = None,
        stats: bool = False,
        row_stride: int = 1,
        threads: int = 0,
    ) -> Union[np.ndarray, Tuple[np.ndarray, List["Stats"]]]:
        """Renders several views of one size at once: a ``(V, H, W)`` float32 depth stack, each
        view bit for bit what :meth:`render` gives for its camera alone (methods that can share
        work between views, such as ``raster``, take one pass over the mesh for several). With
        ``stats=True`` returns ``(stack, [Stats, ...])``. Raises ``ValueError`` for an empty
        list or cameras of different sizes. The GIL is released while rendering."""
        cams = list(cameras)
        if not cams:
            raise ValueError("cameras is an empty list: give at least one camera")
        cams = [_check_camera(c, f"cameras[{i}]") for i, c in enumerate(cams)]
        d = self._render_many(cams, depth=_params(None, depth=depth).depth, stats=stats,
                              row_stride=_count(row_stride, "row_stride"),
                              threads=_threads(threads))
        if not stats:
            return d["depth"]
        return d["depth"], [Stats.from_dict(s) for s in d["stats"]]

    def __reduce__(self):
        views, width, height = self.plan
        return (_rebuild_scene, (self.instances, self.requested_method, views, width, height))

    def __repr__(self) -> str:
        n = len(self.instances)
        return f"Scene({n} instance{'s' * (n != 1)}, method={self.method!r})"


def _rebuild_scene(instances, method, views, width, height) -> Scene:
    """The unpickler of :class:`Scene`."""
    return Scene(instances, method, views, width, height)


def depth_to_points(depth: Any, camera: Camera, kind: str = "z") -> np.ndarray:
    """World points (H, W, 3) float32 of a depth array (H, W) rendered with ``camera``, depth
    ``kind`` ``"z"`` or ``"distance"``: the inverse of rendering, for every camera model (it
    follows each pixel's ray). Misses (``inf``) give NaN."""
    return _core.depth_to_points(np.asarray(depth, dtype=np.float32), _check_camera(camera), kind)


def example_mesh_path() -> Path:
    """Path of the bundled example mesh: Keenan Crane's Spot (public domain)."""
    return Path(__file__).parent / "data" / "spot.obj.gz"


#: Mesh file extensions the loaders read (each also gzipped, ``.gz``), from the core.
MESH_SUFFIXES: Tuple[str, ...] = tuple(getattr(_core, "MESH_SUFFIXES", (".off", ".ply", ".obj", ".stl")))


def _mesh_file(path: Any, max_triangles: Any) -> Tuple[str, Optional[int]]:
    """A loader's checked arguments: the path as a str (not a directory) and the limit."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    if max_triangles is not None:
        max_triangles = _count(max_triangles, "max_triangles")
    path = os.fspath(path)
    if os.path.isdir(path):
        raise IsADirectoryError(errno.EISDIR, f"{path}: is a directory, not a mesh file")
    return path, max_triangles


def load_mesh(path: PathArg, *, report: bool = False, max_triangles: Optional[int] = None):
    """Loads an OFF, PLY, OBJ, STL, glTF or GLB file (optionally ``.gz``); a file of several
    objects (glTF nodes, OBJ groups) gives them merged, with their transforms applied.

    Returns the :class:`Mesh`, or ``(mesh, report)`` with ``report=True`` where the report
    dict says what the loader fixed (polygons triangulated, faces dropped). Raises ``OSError``
    when the file cannot be read (a directory, a missing file), ``ValueError`` naming the file
    and line when it is not a valid mesh, is larger than the size limit (also once inflated),
    or has more than ``max_triangles``.
    """
    mesh, rep = _core.load_mesh(*_mesh_file(path, max_triangles))
    return (mesh, rep) if report else mesh


def load_scene(path: PathArg, *, report: bool = False, max_triangles: Optional[int] = None):
    """Loads a file's instances: a list of ``(Mesh, 4x4 world-from-mesh)`` pairs, ready for
    :class:`Scene`. A glTF / GLB gives one per node with a mesh (the node's world transform;
    nodes of one mesh share its Mesh), an OBJ one per ``o`` / ``g`` group with triangles
    (identity transforms), any other file its one mesh. With ``report=True`` returns
    ``(instances, names, report)``, ``names`` naming each instance's node or group.
    :func:`load_mesh` of the same file gives the instances merged. Errors as for
    :func:`load_mesh`, naming the node for a bad transform."""
    instances, names, rep = _core.load_scene(*_mesh_file(path, max_triangles))
    return (instances, names, rep) if report else instances


def as_mesh(obj: Any) -> Mesh:
    """A :class:`Mesh` from a depthray Mesh, a path, a ``(vertices, faces)`` pair, a
    ``trimesh.Trimesh`` (``.vertices``/``.faces``), a ``trimesh.Scene`` (flattened: every
    node's mesh with its world transform, merged), a :class:`Scene` (its merged mesh), an
    Open3D legacy ``TriangleMesh`` (``.vertices``/``.triangles``) or an Open3D tensor
    ``TriangleMesh`` (``.vertex.positions``/``.triangle.indices``)."""
    if isinstance(obj, Mesh):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        return load_mesh(obj)
    if isinstance(obj, Scene):
        return obj.mesh
    if _is_trimesh_scene(obj):
        instances = _trimesh_scene_instances(obj)
        if not instances:
            raise ValueError("the trimesh.Scene holds no triangle mesh")
        return _core.merge_instances(instances)
    if isinstance(obj, tuple) and len(obj) == 2:
        v, f = obj
    elif hasattr(obj, "vertices") and hasattr(obj, "faces"):
        v, f = obj.vertices, obj.faces
    elif hasattr(obj, "vertices") and hasattr(obj, "triangles"):
        v, f = obj.vertices, obj.triangles
    elif hasattr(obj, "vertex") and hasattr(obj, "triangle"):
        v, f = _tensor_numpy(obj.vertex, "positions"), _tensor_numpy(obj.triangle, "indices")
    else:
        raise TypeError(f"cannot make a mesh from {type(obj).__name__}")
    v = np.asarray(v); v = np.ascontiguousarray(v, dtype=np.float32 if v.dtype == np.float32 else np.float64)
    f = np.asarray(f)
    if f.size and (f.min() < 0 or f.max() >= 2**32):
        raise ValueError("face indices must be in 0..2**32")
    return Mesh(v.reshape(-1, 3), np.ascontiguousarray(f, dtype=np.uint32).reshape(-1, 3))


def _tensor_numpy(attrs: Any, name: str) -> np.ndarray:
    """An Open3D tensor geometry attribute (``mesh.vertex.positions``) as a numpy array."""
    t = getattr(attrs, name, None)
    if t is None:
        try:
            t = attrs[name]
        except (KeyError, TypeError):
            raise TypeError(f"the Open3D tensor mesh has no {name!r} attribute") from None
    return t.numpy() if hasattr(t, "numpy") else np.asarray(t)


def _params(params: Optional[RenderParams], **kwargs: Any) -> RenderParams:
    """``params``, or a new bundle of the keyword arguments that were given (None = default)."""
    given = {k: v for k, v in kwargs.items() if v is not None}
    if params is None:
        return RenderParams(**given)
    if not isinstance(params, RenderParams):
        raise TypeError(f"params must be a RenderParams, got {type(params).__name__}")
    if given:
        return RenderParams(**{**params.as_dict(), **given})
    return params


def _check_camera(camera: Any, name: str = "camera") -> Camera:
    if not isinstance(camera, Camera):
        raise TypeError(f"{name} must be a depthray.Camera, got {type(camera).__name__}")
    return camera


def render(
    mesh: Any,
    camera: Camera,
    *,
    method: Optional[str] = None,
    depth: Optional[str] = None,
    threads: int = 0,
    full: bool = False,
    outputs: Optional[Sequence[str]] = None,
    normal_frame: str = "world",
) -> Union[np.ndarray, RenderResult]:
    """Renders one view of a mesh, a :class:`Scene` or anything :class:`Scene` takes. Returns
    the (H, W) float32 depth array, or with ``full=True`` (or ``outputs=``) a
    :class:`RenderResult` (counters gathered); ``outputs`` names the per-pixel outputs to
    compute beyond depth and ids (``"normal"``, ``"points"``, ``"uv"``). ``method`` and
    ``depth`` default to :class:`RenderParams`' (``auto``, ``z``); ``threads=0`` uses every
    core. The GIL is released while rendering."""
    p = _params(None, method=method, depth=depth)
    camera = _check_camera(camera)
    scene = mesh if isinstance(mesh, Scene) else Scene(mesh, p.method, 1, camera.width,
                                                       camera.height)
    return scene.render(camera, depth=p.depth, stats=full or outputs is not None,
                        threads=threads, full=full, outputs=outputs, normal_frame=normal_frame)


def view_cameras(
    mesh: Any,
    views: Optional[str] = None,
    *,
    size: Optional[Size] = None,
    projection: Optional[str] = None,
    fov: Optional[float] = None,
    up: Optional[str] = None,
    params: Optional[RenderParams] = None,
) -> List[Tuple[str, Camera]]:
    """``(name, camera)`` for each view of a preset (``front``, ``cube``, ``icosahedron``,
    ``dodecahedron``, ``fibonacci:N``, ``ring:N``), fitted to the mesh's bounding sphere.
    ``size`` is ``W`` (square) or ``(W, H)``. Unset arguments come from ``params`` or the
    defaults of :class:`RenderParams` (``front``, 256, perspective, 40°, ``y`` up)."""
    p = _params(params, views=views, size=size, projection=projection, fov=fov, up=up)
    return _core.view_cameras(as_mesh(mesh), p)


def render_views(
    mesh: Any,
    views: Union[str, Sequence[Camera], None] = None,
    *,
    size: Optional[Size] = None,
    method: Optional[str] = None,
    depth: Optional[str] = None,
    projection: Optional[str] = None,
    fov: Optional[float] = None,
    up: Optional[str] = None,
    threads: int = 0,
    return_cameras: bool = False,
    params: Optional[RenderParams] = None,
):
    """Renders every view of a preset (or a list of cameras, all of one size) into a
    ``(V, H, W)`` float32 stack. ``views`` defaults to ``params``' preset, or to
    :data:`MANY_VIEWS` (``fibonacci:20``) without ``params``. The method is prepared once for
    the mesh. With ``return_cameras=True`` returns ``(stack, [(name, camera), ...])``."""
    threads = _threads(threads)
    m = as_mesh(mesh)
    if views is None or isinstance(views, str):
        if views is None and params is None:
            views = MANY_VIEWS
        p = _params(params, views=views, size=size, method=method, depth=depth,
                    projection=projection, fov=fov, up=up)
        cams = _core.view_cameras(m, p)
    else:
        p = _params(params, method=method, depth=depth)
        cams = list(views)
        if not cams:
            raise ValueError("views is an empty list of cameras: give at least one")
        width = max(3, len(str(max(1, len(cams) - 1))))
        cams = [(f"view_{i:0{width}}", _check_camera(c, f"views[{i}]")) for i, c in enumerate(cams)]
        sizes = {(c.width, c.height) for _, c in cams}
        if len(sizes) > 1:
            raise ValueError(f"views: the cameras must all have one size to stack, got "
                             f"{', '.join(f'{w}x{h}' for w, h in sorted(sizes))}")
    w, h = cams[0][1].width, cams[0][1].height
    scene = Scene(m, p.method, len(cams), w, h)
    group = _core.views_per_call(w, h, len(cams))  # the job's grouping, from the core
    stack = np.empty((len(cams), h, w), np.float32)
    for i in range(0, len(cams), group):
        part = [c for _, c in cams[i:i + group]]
        stack[i:i + len(part)] = scene.render_many(part, depth=p.depth, threads=threads)
    return (stack, cams) if return_cameras else stack


def load_cameras(path: PathArg) -> List[Tuple[str, Camera]]:
    """The ``(name, camera)`` pairs of a ``cameras.json`` written by depthray, every camera
    model bit for bit as it was written (so a view can be rendered again at another size or
    with other outputs). Raises ``OSError`` when the file cannot be read and ``ValueError``
    naming the file when it is not a valid ``cameras.json``."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    return _core.load_cameras(os.fspath(path))


def render_to_dir(
    mesh: Any,
    out_dir: PathArg,
    params: Optional[RenderParams] = None,
    *,
    threads: int = 0,
    **kwargs: Any,
) -> dict:
    """Renders ``mesh`` (a Mesh, a path, or a scene as :class:`Scene` takes it) from every view
    of the parameters and writes their formats (npy, png16, exr, preview; normal, points, ply,
    mask, instance) and ``cameras.json`` into ``out_dir``. The parameters are
    ``params`` (a :class:`RenderParams`) and/or its keyword arguments (``views=``, ``size=``,
    ``formats=``, ...). Returns a summary dict (views, names, timings, summed stats). The
    layout is documented in the README; every file is written atomically by the core, and
    ``cameras.json`` last."""
    return _core.render_to_dir(_instances(mesh), os.fspath(out_dir), _params(params, **kwargs),
                               _threads(threads))
