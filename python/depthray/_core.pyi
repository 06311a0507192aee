"""Type stubs of the Rust extension module (PyO3). Arrays: vertices (n, 3) float32, faces
(m, 3) uint32, depth (H, W) float32 with inf for a miss, triangle ids (H, W) int32 with -1."""

from os import PathLike
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
METHODS: List[str]
FORMATS: List[str]
MESH_SUFFIXES: List[str]

Matrix4 = List[List[float]]

class Mesh:
    """An immutable indexed triangle mesh, shared safely between threads and scenes.

    ``vertices`` ``(n, 3)`` and ``faces`` ``(m, 3)`` (indices into ``vertices``) are converted
    to float32 / uint32 if needed and copied once into the Rust-owned mesh, so that renders run
    without the GIL. Raises ``ValueError`` for other shapes or a face index out of range. Files
    are loaded with ``depthray.load_mesh``; other objects converted with ``depthray.as_mesh``.
    """

    def __init__(self, vertices: npt.ArrayLike, faces: npt.ArrayLike) -> None: ...
    @property
    def vertices(self) -> npt.NDArray[np.floating]:
        """``(n, 3)`` float32 vertex positions (a copy)."""
    @property
    def faces(self) -> npt.NDArray[np.uint32]:
        """``(m, 3)`` uint32 vertex indices of the triangles (a copy)."""
    @property
    def num_triangles(self) -> int:
        """Number of triangles ``m``."""
    @property
    def num_vertices(self) -> int:
        """Number of vertices ``n``."""
    def info(self) -> Dict[str, object]:
        """What ``depthray info`` prints: ``vertices``, ``triangles``, ``unreferenced_vertices``,
        ``degenerate_triangles`` (zero area), ``boundary_edges``, ``nonmanifold_edges``,
        ``watertight``, ``bounds_min`` and ``bounds_max``."""

class Camera:
    """An immutable camera: image size, intrinsics ``K``, a pose and a projection.

    OpenCV frame (x right, y down, z forward); pixel ``(u, v)`` has its centre at
    ``(u + 0.5, v + 0.5)``; row 0 is the top row. ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``
    in pixels, or for ``projection="orthographic"`` in pixels per world unit, with the image
    plane on the camera's z = 0 plane. ``world_from_camera`` is a 4x4 rigid transform (rows of
    floats): columns 0..2 are the camera's axes in world coordinates, column 3 its centre.
    ``opengl=True`` reads it as an OpenGL / Blender pose (x right, y up, looking along -z) and
    converts it. The intrinsics are ``fx, fy, cx, cy`` or ``K=`` (3x3, no skew), not both.
    Raises ``ValueError`` for a size outside 1..32768, ``fx`` or ``fy`` not positive, a skewed
    ``K``, or a pose that is not rigid, and ``TypeError`` for missing intrinsics or pose.
    """

    def __init__(
        self,
        width: int,
        height: int,
        fx: Optional[float] = None,
        fy: Optional[float] = None,
        cx: Optional[float] = None,
        cy: Optional[float] = None,
        world_from_camera: Optional[Sequence[Sequence[float]]] = None,
        projection: str = "perspective",
        opengl: bool = False,
        K: Optional[Sequence[Sequence[float]]] = None,
    ) -> None: ...
    @staticmethod
    def look_at_pose(eye: Sequence[float], target: Sequence[float], up: Sequence[float]) -> Matrix4:
        """The OpenCV ``world_from_camera`` of a camera at ``eye`` looking at ``target``: z
        towards the target, x = z × up (right), y = z × x (down), so ``up`` is at the top of
        the image. Raises ``ValueError`` when ``eye == target`` or ``up`` is parallel to the
        viewing direction."""
    @staticmethod
    def from_fov(width: int, height: int, fov_y_degrees: float, world_from_camera: Sequence[Sequence[float]]) -> Camera:
        """A perspective camera with a vertical field of view in (0, 180) degrees, square
        pixels (``fx = fy = (height / 2) / tan(fov_y / 2)``) and the principal point at the image
        centre."""
    @staticmethod
    def from_ortho(
        width: int, height: int, left: float, right: float, top: float, bottom: float,
        world_from_camera: Sequence[Sequence[float]],
    ) -> Camera:
        """An orthographic camera showing the camera-frame rectangle ``x in [left, right]``,
        ``y in [top, bottom]`` (y down, so ``top < bottom``) in world units."""
    @staticmethod
    def fit(
        mesh: Mesh, view_dir: Sequence[float], up: Sequence[float], width: int, height: int,
        projection: str = "perspective", fov_y_degrees: float = 40.0,
    ) -> Camera:
        """A camera looking along ``view_dir`` at the centre of the mesh's bounding sphere, which
        just fills the image (it touches the nearer pair of borders). ``up`` is the image's up.
        Orthographic cameras ignore ``fov_y_degrees`` and stand two radii from the centre."""
    @property
    def width(self) -> int:
        """Image width in pixels."""
    @property
    def height(self) -> int:
        """Image height in pixels."""
    @property
    def projection(self) -> str:
        """``"perspective"`` or ``"orthographic"``."""
    @property
    def K(self) -> List[List[float]]:
        """Intrinsics ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
    @property
    def world_from_camera(self) -> Matrix4:
        """Row-major 4x4 world-from-camera matrix, in the OpenCV frame (also when the camera
        was made from an OpenGL pose)."""
    @property
    def near(self) -> float:
        """Near clip distance (``0.0``: none)."""
    @property
    def far(self) -> float:
        """Far clip distance (``inf``: none)."""
    def clipped(self, near: float = 0.0, far: float = ...) -> "Camera":
        """This camera with clip distances: only surfaces with ``near <= t <= far`` are seen,
        ``t`` being the z depth for pinhole cameras (OpenGL's near and far planes) and the
        distance along the ray for panoramic ones; what lies nearer or farther is cut away and
        what is behind it shows. ``0 <= near < far`` (``far`` may be ``inf``), else
        ``ValueError``. A clipped view is traced by ray queries (``naive``'s hits with the clip
        interval, bit for bit) whatever the scene's method. :meth:`from_matrices` takes the
        clip distances from the projection matrix."""
    @property
    def model(self) -> str:
        """``"pinhole"``, ``"equirectangular"`` or ``"fisheye"``."""
    @staticmethod
    def from_matrices(
        view: Sequence[Sequence[float]], projection: Sequence[Sequence[float]], width: int,
        height: int,
    ) -> Camera:
        """A camera from OpenGL 4x4 matrices as pyrender, trimesh and Blender give them:
        ``view`` camera-from-world (OpenGL frame), ``projection`` perspective
        (``gluPerspective`` / ``glFrustum`` form) or orthographic (``glOrtho``). Its near and
        far planes become the camera's clip distances (:meth:`clipped`; an infinite far plane
        stays infinite, an orthographic near plane behind the camera is taken as 0)."""
    @staticmethod
    def equirectangular(
        width: int, height: int, world_from_camera: Sequence[Sequence[float]],
        azimuth_range: Tuple[float, float] = (-180.0, 180.0),
        elevation_range: Tuple[float, float] = (-90.0, 90.0), opengl: bool = False,
    ) -> Camera:
        """Spherical / LiDAR range-image camera (degrees); renders ``distance`` depth."""
    @staticmethod
    def fisheye(
        width: int, height: int, fov_degrees: float, world_from_camera: Sequence[Sequence[float]],
        opengl: bool = False,
    ) -> Camera:
        """Equidistant fisheye, inscribed circle spanning ``fov_degrees`` (up to 360)."""
    def rays(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Origins and directions (H, W, 3) float64, world frame; ``t`` along them is the z
        depth (pinhole) or the distance (panoramic, unit directions)."""

class RayHits:
    t: npt.NDArray[np.float32]
    triangle_id: npt.NDArray[np.int32]
    uv: npt.NDArray[np.float32]
    normal: npt.NDArray[np.float32]
    def __len__(self) -> int: ...

Instance = Tuple[Mesh, Matrix4]

class Scene:
    """The core of ``depthray.Scene`` (a Python subclass, which is what users make): a Mesh,
    or a list of ``(Mesh, transforms)`` instances (a 4x4 world-from-mesh matrix or an (N, 4, 4)
    float64 array of them), prepared once for one method (``bvh`` shares each mesh's geometry
    between its instances, the other methods render the instances merged into one world-space
    mesh).

    Preparing is the BVH build for ``bvh``, the cluster order for ``raster``, nothing for
    ``naive``. ``auto`` picks ``bvh`` or ``raster`` for a job of ``views`` views of
    ``width`` x ``height`` pixels; the scene then renders any camera. Immutable: one scene can
    render from several Python threads at once (the GIL is released while rendering). Raises
    ``ValueError`` for an unknown method, naming the valid ones, or a bad transform, naming the
    instance.
    """

    def __init__(self, instances: Union[Mesh, Sequence[Tuple[Mesh, Sequence[Sequence[float]]]]],
                 method: str = "auto", views: int = 1, width: int = 256, height: int = 256) -> None: ...
    @property
    def method(self) -> str:
        """The method this scene renders with (what ``auto`` chose)."""
    @property
    def requested_method(self) -> str:
        """The method as asked for (``auto`` unresolved)."""
    @property
    def plan(self) -> Tuple[int, int, int]:
        """``(views, width, height)`` that ``auto`` was resolved for."""
    @property
    def instances(self) -> List[Instance]:
        """The instances; instances of one mesh share one ``Mesh`` object."""
    @property
    def mesh(self) -> Mesh:
        """The merged world-space mesh: the one the method renders, or whose image a scene that
        shares geometry renders (then merged on first use)."""
    @property
    def shares_geometry(self) -> bool:
        """Whether the instances share geometry (``bvh``) rather than being merged."""
    @property
    def build_s(self) -> float:
        """Seconds spent preparing the method for the mesh."""
    def _render(
        self, camera: Camera, depth: str = "z", stats: bool = False, row_stride: int = 1,
        threads: int = 0, outputs: Sequence[str] = (), normal_frame: str = "world",
    ) -> Dict[str, object]:
        """Renders one view: a dict of ``depth``, ``triangle_id``, ``instance_id`` (H, W),
        ``normal``, ``points`` (H, W, 3) and ``uv`` (H, W, 2) (None unless named in
        ``outputs``) and ``stats`` (a dict); ``depthray.Scene.render`` wraps it."""
    def _render_many(
        self, cameras: Sequence[Camera], depth: str = "z", stats: bool = False,
        row_stride: int = 1, threads: int = 0,
    ) -> Dict[str, object]:
        """Renders several views of one size at once: a dict of ``depth`` (V, H, W) float32
        and ``stats`` (a list of V dicts); ``depthray.Scene.render_many`` wraps it."""
    def cast_rays(
        self, origins: npt.ArrayLike, directions: npt.ArrayLike, t_min: float = 0.0,
        t_max: float = ...,
    ) -> RayHits:
        """The nearest hit of each ray; (N, 3) or (..., 3) arrays (float64 and float32 in C
        order are read in place while the GIL is released: no other thread may write them
        meanwhile). An (H, W, 3) grid (as ``Camera.rays()`` gives) is traced in 4x4 packets of
        neighbours where that is faster: the same answers."""
    def occluded(
        self, origins: npt.ArrayLike, directions: npt.ArrayLike, t_max: float = ...,
        t_min: float = 0.0,
    ) -> npt.NDArray[np.bool_]: ...
    def count_intersections(self, origins: npt.ArrayLike, directions: npt.ArrayLike) -> npt.NDArray[np.int32]: ...
    def contains(self, points: npt.ArrayLike) -> npt.NDArray[np.bool_]: ...

def load_scene(path: Union[str, PathLike[str]], max_triangles: Optional[int] = None) -> Tuple[List[Instance], List[str], Dict[str, object]]:
    """A file's instances, their names and the loader's report. See ``depthray.load_scene``."""

def merge_instances(instances: Sequence[Tuple[Mesh, Sequence[Sequence[float]]]]) -> Mesh:
    """The instances merged into one world-space mesh."""

def views_per_call(width: int, height: int, views: int) -> int:
    """How many of ``views`` views of ``width`` x ``height`` one ``render_many`` call renders:
    as many as fit 16 MiB of depth and ids, at least one (the grouping of jobs and
    ``render_views``)."""

def depth_to_points(depth: npt.ArrayLike, camera: Camera, kind: str = "z") -> npt.NDArray[np.float32]:
    """World points (H, W, 3) of a depth array rendered with ``camera``; NaN for misses."""

OUTPUTS: List[str]


def load_cameras(path: Union[str, PathLike[str]]) -> List[Tuple[str, Camera]]: ...
def lidar_rays(
    world_from_sensor: Sequence[Sequence[float]], elevations: Sequence[float], steps: int,
    azimuth_range: Tuple[float, float] = (-180.0, 180.0), opengl: bool = False,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The rays of a spinning LiDAR: ``(origins, directions)``, each ``(beams, steps, 3)``
    float64, world frame, unit directions. Row ``i`` is the beam at ``elevations[i]``
    (degrees, in the order given, each within [-90, 90]); column ``u`` looks at azimuth
    ``az0 + (u + 0.5) (az1 - az0) / steps`` (degrees; 0 = the sensor's optical axis, growing to
    the right), as :meth:`Camera.equirectangular`'s columns do. ``Scene.cast_rays`` of them
    gives the range image: ``hits.t.reshape(beams, steps)`` (``inf`` = no return). Bad
    elevations, ranges or step counts raise ``ValueError`` naming them."""
def load_mesh(path: Union[str, PathLike[str]], max_triangles: Optional[int] = None) -> Tuple[Mesh, Dict[str, object]]:
    """Loads a mesh file: ``(mesh, report)``, the report saying what the loader fixed. See
    ``depthray.load_mesh``."""

class RenderParams:
    """The view and render parameters of a job, frozen and validated when made; unset keyword
    arguments take the core's defaults.

    Defaults: ``views="front"``, ``size=256`` (``W`` or ``(W, H)``), ``method="auto"``,
    ``depth="z"``, ``projection="perspective"``, ``fov=40.0`` (vertical, degrees),
    ``up="y"``, ``formats="npy"`` (comma-separated npy, png16, exr, preview),
    ``png_scale=None`` (fitted per view), ``triangle_ids=False``, ``stack=False``,
    ``stats=False``, ``cameras=None``.

    ``cameras`` (a path to a ``cameras.json`` written by depthray) replaces the preset: its
    views, every camera bit for bit, rendered at their own size and depth kind unless ``size``
    or ``depth`` are given (a camera at another size keeps its field of view: ``K`` is scaled);
    ``projection``, ``fov`` and ``up`` do not apply, and ``views`` may not be given with it.
    The file is read when the parameters are made (a worker that unpickles them reads it
    again, so the path must exist there).

    Raises ``ValueError`` for an unknown name (the message lists the valid
    ones), a ``cameras.json`` that is not valid (naming the file), a size that is not positive, a field of view outside (0, 180) degrees for
    perspective views, or no output format. Equal parameters compare equal;
    ``RenderParams(**p.as_dict()) == p``; it pickles, so worker processes get the same
    parameters.
    """

    def __init__(
        self, *, views: Optional[str] = None, size: Union[int, Tuple[int, int], None] = None,
        method: Optional[str] = None, depth: Optional[str] = None,
        projection: Optional[str] = None, fov: Optional[float] = None, up: Optional[str] = None,
        formats: Optional[str] = None, png_scale: Optional[float] = None,
        triangle_ids: Optional[bool] = None, stack: Optional[bool] = None,
        stats: Optional[bool] = None, cameras: Union[str, PathLike[str], None] = None,
    ) -> None: ...
    @property
    def views(self) -> Optional[str]:
        """The view preset's name, e.g. ``"fibonacci:20"`` (``None`` with ``cameras``)."""
    @property
    def cameras(self) -> Optional[str]:
        """The ``cameras.json`` whose views are rendered, or ``None``."""
    @property
    def size(self) -> Tuple[int, int]:
        """``(width, height)`` in pixels."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def method(self) -> str: ...
    @property
    def depth(self) -> str:
        """``"z"`` or ``"distance"``."""
    @property
    def projection(self) -> str: ...
    @property
    def fov(self) -> float:
        """Vertical field of view in degrees (perspective views)."""
    @property
    def up(self) -> str:
        """The world's up axis, ``"y"`` or ``"z"``."""
    @property
    def formats(self) -> str:
        """The output formats, comma-separated, in the order given."""
    @property
    def png_scale(self) -> Optional[float]: ...
    @property
    def triangle_ids(self) -> bool: ...
    @property
    def stack(self) -> bool: ...
    @property
    def stats(self) -> bool: ...
    def as_dict(self) -> Dict[str, object]:
        """The parameters as keyword arguments; what a batch's manifest records (and compares
        when resuming)."""

def view_cameras(mesh: Mesh, params: RenderParams) -> List[Tuple[str, Camera]]:
    """The ``(name, camera)`` pairs of ``params``' view preset fitted to ``mesh``. See
    ``depthray.view_cameras``."""
def render_to_dir(
    mesh: Mesh, out_dir: Union[str, PathLike[str]], params: RenderParams, threads: int = 0,
) -> Dict[str, object]:
    """Renders every view of ``params`` and writes the files and ``cameras.json``. See
    ``depthray.render_to_dir``."""
def write_image(
    path: Union[str, PathLike[str]], depth: npt.ArrayLike, format: str,
    png_scale: Optional[float] = None,
) -> Optional[Tuple[float, float]]:
    """Writes one ``(H, W)`` float32 depth array (``inf`` = miss) as ``format`` (npy, png16,
    exr, preview) with the core's atomic writers; returns ``(scale, offset)`` for png16."""
