"""The core types: frozen dataclasses, validated once, derived data cached.

Every step of the pipeline takes and returns these (or plain numpy arrays).
World units are metres throughout (``formats.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .errors import FormatError, InputError

#: The 15 output joints, in the order of ``formats.md``, everywhere.
JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "neck", "head",
    "left_shoulder", "left_elbow", "left_wrist",
    "right_shoulder", "right_elbow", "right_wrist",
    "left_hip", "left_knee", "left_ankle",
    "right_hip", "right_knee", "right_ankle",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

#: The five body tips the Reeb graph's leaves should find (recorded by the synthetic data).
TIP_NAMES: tuple[str, ...] = ("head_tip", "left_hand_tip", "right_hand_tip", "left_foot_tip", "right_foot_tip")

UP_AXES: tuple[str, ...] = ("x", "y", "z")  # sequence.json's "up" (formats.md: the positive axes)
#: The world's up a run may take where sequence.json gives none (--up, or found): any axis either way, as a world
#: calibrated with y or z pointing down has it.
WORLD_AXES: tuple[str, ...] = (*UP_AXES, "-x", "-y", "-z")


def axis_vector(axis: str) -> np.ndarray:
    """(3,) the unit vector of a world axis name (``WORLD_AXES``: "x", "-y", ...)."""
    if axis not in WORLD_AXES:
        raise FormatError(f"an up axis must be one of {list(WORLD_AXES)}, got {axis!r}")
    return (-1.0 if axis.startswith("-") else 1.0) * np.eye(3)[UP_AXES.index(axis[-1])]


def axis_name(v: np.ndarray) -> str:
    """The world axis either way (``WORLD_AXES``) nearest the direction ``v`` (3,): its largest component's."""
    k = int(np.argmax(np.abs(v)))
    return ("-" if v[k] < 0 else "") + UP_AXES[k]


def _array(value: Any, what: str, shape: tuple[int | None, ...], dtype=float) -> np.ndarray:
    """Validate an array's shape (None = any size) and finiteness; return it read-only."""
    try:
        arr = np.array(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{what} must be numbers of shape {_fmt_shape(shape)}, got {value!r:.80}") from exc
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise FormatError(f"{what} must have shape {_fmt_shape(shape)}, got {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise FormatError(f"{what} must be finite, got {arr.tolist()!r:.120}")
    arr.setflags(write=False)
    return arr


def vector_length(v) -> float:
    """|v| of one vector: ``np.linalg.norm``'s very steps (the square root of ``v.dot(v)``) without its overhead,
    which the fit's hot loops paid thousands of times a frame."""
    v = np.asarray(v, dtype=float)
    return math.sqrt(float(v.dot(v)))


def _fmt_shape(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"


#: The most voxels a grid may hold (3 GB as bools): a person's capture volume at 1 cm holds ~2e7, and a 3 x 3 x 2.2 m
#: studio at 2 mm ~2.5e9; far more means the input's units are not metres.
MAX_GRID_VOXELS = 3_000_000_000


@dataclass(frozen=True)
class Grid:
    """A regular voxel grid: ``origin`` is the centre of voxel [0, 0, 0]."""

    origin: np.ndarray  # (3,) metres
    spacing: float  # metres
    shape: tuple[int, int, int]

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", _array(self.origin, "grid origin", (3,)))
        if not np.isfinite(self.spacing) or self.spacing <= 0:
            raise FormatError(f"grid spacing must be a positive number, got {self.spacing}")
        object.__setattr__(self, "spacing", float(self.spacing))
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))
        voxels = math.prod(self.shape)
        if voxels > MAX_GRID_VOXELS:  # before any array of that size is asked for (a millimetre mesh: petabytes)
            extent = " x ".join(f"{n * self.spacing:.4g}" for n in self.shape)
            raise InputError(f"a voxel grid of {' x '.join(map(str, self.shape))} voxels ({voxels:.3g}) at {self.spacing:g} m "
                             f"spans {extent} m, far more than a person: world units are metres. Is the input in "
                             f"millimetres or centimetres? Scale it to metres, or check --voxel-size (or the sequence's "
                             f"voxel_size and bounds)")

    @classmethod
    def from_bounds(cls, bounds: np.ndarray, spacing: float) -> Grid:
        """The grid of voxel centres covering ``bounds`` = [[min xyz], [max xyz]]."""
        b = _array(bounds, "bounds", (2, 3))
        if np.any(b[1] <= b[0]):
            raise FormatError(f"bounds must be [[min x, y, z], [max x, y, z]] with max > min, got {b.tolist()}")
        if not np.isfinite(spacing) or spacing <= 0:
            raise FormatError(f"voxel_size must be a positive number, got {spacing}")
        shape = np.maximum(np.floor((b[1] - b[0]) / spacing).astype(int), 1)
        return cls(origin=b[0] + spacing / 2, spacing=spacing, shape=tuple(shape))

    def centres(self) -> np.ndarray:
        """(X, Y, Z, 3) world positions of every voxel centre."""
        axes = [self.origin[a] + self.spacing * np.arange(self.shape[a]) for a in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


@dataclass(frozen=True, eq=False)
class Voxels:
    """A person's shape as occupied voxels (``formats.md`` voxels/NNNNNN.npz)."""

    occupancy: np.ndarray  # (X, Y, Z) bool; True = inside the person
    origin: np.ndarray  # (3,) world position of voxel [0, 0, 0]'s centre
    spacing: float  # metres

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 3 or occ.dtype != np.bool_:
            hint = "; save it as bool (occupancy != 0)" if occ.ndim == 3 and occ.dtype.kind in "uif" else ""
            raise FormatError(f"'occupancy' must be a 3-D bool array, got {occ.dtype} {occ.shape}{hint}")
        occ = np.array(occ, copy=True)
        occ.setflags(write=False)
        object.__setattr__(self, "occupancy", occ)
        object.__setattr__(self, "origin", _array(self.origin, "'origin'", (3,)))
        try:
            spacing = float(np.asarray(self.spacing).reshape(()))
        except (TypeError, ValueError) as exc:
            raise FormatError(f"'spacing' must be one positive number, got {self.spacing!r:.60}") from exc
        if not np.isfinite(spacing) or spacing <= 0:
            raise FormatError(f"'spacing' must be a positive number, got {spacing}")
        object.__setattr__(self, "spacing", spacing)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.occupancy.shape  # type: ignore[return-value]

    @property
    def grid(self) -> Grid:
        return Grid(self.origin, self.spacing, self.shape)

    @cached_property
    def indices(self) -> np.ndarray:
        """(N, 3) int indices of the occupied voxels (np.argwhere's array, built in half its time)."""
        return np.stack(np.unravel_index(np.flatnonzero(self.occupancy), self.occupancy.shape), axis=1)

    @cached_property
    def points(self) -> np.ndarray:
        """(N, 3) world positions of the occupied voxels' centres."""
        return self.origin + self.spacing * self.indices

    @property
    def count(self) -> int:
        return int(self.indices.shape[0])

    @property
    def volume(self) -> float:
        """Occupied volume in cubic metres."""
        return self.count * self.spacing**3

    def require_nonempty(self, where: str = "") -> Voxels:
        if self.count == 0:
            prefix = f"{where}: " if where else ""
            raise InputError(f"{prefix}no person found: the voxel grid is empty")
        return self


def _is_rotation(R: np.ndarray) -> bool:
    return bool(np.allclose(R @ R.T, np.eye(3), atol=1e-4) and abs(np.linalg.det(R) - 1.0) < 1e-4)


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera: ``[u*w, v*w, w] = K (R X + t)``, optional OpenCV distortion."""

    name: str
    width: int
    height: int
    K: np.ndarray  # (3, 3)
    R: np.ndarray  # (3, 3) world -> camera rotation
    t: np.ndarray  # (3,)
    dist: np.ndarray | None = None  # (5,) k1 k2 p1 p2 k3, or None for a pinhole

    def __post_init__(self) -> None:
        where = f"camera {self.name!r}"
        for attr in ("width", "height"):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise FormatError(f"{where}: '{attr}' must be a positive integer, got {value!r}")
            object.__setattr__(self, attr, int(value))
        K = _array(self.K, f"{where}: 'K'", (3, 3))
        if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
            raise FormatError(f"{where}: 'K' must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {K.tolist()}")
        R = _array(self.R, f"{where}: 'R'", (3, 3))
        if not _is_rotation(R):
            raise FormatError(f"{where}: 'R' must be a rotation matrix (orthonormal, det +1), got {R.tolist()}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", _array(self.t, f"{where}: 't'", (3,)))
        if self.dist is not None:
            d = np.asarray(self.dist, dtype=float).ravel()
            if d.size not in (4, 5, 8):
                raise FormatError(f"{where}: 'dist' must be [k1, k2, p1, p2, k3], got {d.size} numbers")
            object.__setattr__(self, "dist", _array(np.pad(d, (0, max(0, 5 - d.size)))[:5], f"{where}: 'dist'", (5,)))

    @property
    def centre(self) -> np.ndarray:
        """(3,) the optical centre in world coordinates."""
        return -self.R.T @ self.t

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) camera coordinates ``R X + t``."""
        return np.asarray(points, dtype=float) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points to pixels.

        Returns
        -------
        uv : (N, 2) float pixel coordinates (u right, v down, pixel centres at integers).
        in_front : (N,) bool, True where the point is in front of the camera.
        """
        pc = self.to_camera(points)
        z = pc[:, 2]
        in_front = z > 1e-9
        zs = np.where(in_front, z, 1.0)
        x, y = pc[:, 0] / zs, pc[:, 1] / zs
        if self.dist is not None:
            x, y = distort(x, y, self.dist)
        K = self.K
        u = K[0, 0] * x + K[0, 1] * y + K[0, 2]
        v = K[1, 1] * y + K[1, 2]
        return np.stack([u, v], axis=1), in_front


def distort(x: np.ndarray, y: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV radial-tangential distortion of normalised coordinates (as ``projectPoints``)."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


@dataclass(frozen=True, eq=False)
class Cameras:
    """The calibrated cameras of one studio, in order."""

    cameras: tuple[Camera, ...]

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        if not cams:
            raise FormatError("cameras: the list is empty; at least one camera is needed")
        names = [c.name for c in cams]
        if len(set(names)) != len(names):
            raise FormatError(f"cameras: names must be unique, got {names}")
        object.__setattr__(self, "cameras", cams)

    def __iter__(self):
        return iter(self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, key: int | str) -> Camera:
        if isinstance(key, str):
            for cam in self.cameras:
                if cam.name == key:
                    return cam
            raise KeyError(key)
        return self.cameras[key]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle surface in world coordinates."""

    vertices: np.ndarray  # (V, 3) float, metres
    faces: np.ndarray  # (F, 3) int, counter-clockwise seen from outside

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", _array(self.vertices, "mesh vertices", (None, 3)))
        faces = _array(self.faces, "mesh faces", (None, 3), dtype=np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= len(self.vertices)):
            raise FormatError(f"mesh faces must index the {len(self.vertices)} vertices, got indices {faces.min()}..{faces.max()}")
        object.__setattr__(self, "faces", faces)

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas in square metres."""
        from .mesh_kernels import triangle_areas  # compiled: the mesh steps have a per-frame time budget

        return triangle_areas(self.vertices, self.faces)

    @cached_property
    def vertex_areas(self) -> np.ndarray:
        """(V,) one third of the area of the faces around each vertex (sums to the total area)."""
        # bincount, not np.add.at: ~10x faster, and the mesh steps have a per-frame time budget
        return np.bincount(self.faces.ravel(), weights=np.repeat(self.face_areas / 3.0, 3), minlength=len(self.vertices))

    @cached_property
    def boundary_edges(self) -> int:
        """How many edges are not shared by an even number of triangles (0: closed, every ray's parity holds; counted
        once per mesh: ``voxelize_mesh`` chooses its rays by it and the frame's health reports it)."""
        f = self.faces
        if len(f) == 0:
            return 0
        e = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, counts = np.unique(e[:, 0] * (int(f.max()) + 1) + e[:, 1], return_counts=True)
        return int(np.count_nonzero(counts % 2))

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) unique undirected edges, smaller index first."""
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        return np.unique(e, axis=0)

    @property
    def area(self) -> float:
        return float(self.face_areas.sum())


@dataclass(frozen=True, eq=False)
class ReebGraph:
    """A skeleton graph of a surface: nodes are connected regions of one mu range.

    ``vertex_node`` maps each mesh vertex to its node, so regions can be drawn.
    """

    positions: np.ndarray  # (N, 3) node centroids, metres
    mu: np.ndarray  # (N,) mean mu of each node's region, in [0, 1]
    mu_range: np.ndarray  # (N, 2) the mu interval of each node's level
    area: np.ndarray  # (N,) surface area of each node's region, m^2
    edges: np.ndarray  # (E, 2) int node pairs whose regions touch
    root: int  # the node of lowest mu (the waist)
    leaves: tuple[int, ...]  # nodes of locally maximal mu (the tips)
    loops: int = 0  # independent cycles (first Betti number of the graph)
    vertex_node: np.ndarray | None = None  # (V,) node index per mesh vertex
    stats: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return int(len(self.positions))

    @cached_property
    def leaf_paths(self) -> tuple[np.ndarray, np.ndarray]:
        """Graph distances (m, along the edges; inf where no path): (L,) from the root to each of ``leaves`` and
        (L, L) between them. Computed once per graph (the head test asks twice on a frame it is unsure of)."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        leaves = np.asarray(self.leaves, dtype=int)
        P = np.asarray(self.positions, dtype=float)
        e = np.asarray(self.edges, dtype=int).reshape(-1, 2)
        w = np.linalg.norm(P[e[:, 0]] - P[e[:, 1]], axis=1) + 1e-12  # a zero weight would read as no edge
        adjacency = coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(len(P),) * 2)
        dist = dijkstra(adjacency.tocsr(), indices=np.r_[self.root, leaves])
        return dist[0, leaves], dist[1:, leaves]

    def neighbours(self) -> list[list[int]]:
        """Adjacency lists, one per node."""
        adj: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for a, b in np.asarray(self.edges, dtype=int).reshape(-1, 2).tolist():  # Python ints: ~5x faster than rows
            adj[a].append(b)
            adj[b].append(a)
        return adj


@dataclass(frozen=True, eq=False)
class Cylinder:
    """One fitted body part: the axis from ``start`` (near joint) to ``end`` (far joint)."""

    name: str
    start: np.ndarray  # (3,)
    end: np.ndarray  # (3,)
    radius: float

    @property
    def length(self) -> float:
        return vector_length(np.subtract(self.end, self.start))


@dataclass(frozen=True, eq=False)
class Pose:
    """One frame's result: the 15 joints of ``JOINT_NAMES`` and the fitted cylinders."""

    joints: np.ndarray  # (15, 3) metres
    cylinders: tuple[Cylinder, ...] = ()
    coverage: float = float("nan")  # paper eq. 11, E_f = V_f / V
    extras: dict = field(default_factory=dict)  # timings, Reeb-graph stats, ...

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", _array(self.joints, "pose joints", (len(JOINT_NAMES), 3)))

    def joint(self, name: str) -> np.ndarray:
        return self.joints[JOINT_INDEX[name]]


@dataclass(frozen=True)
class FrameResult:
    """What happened to one frame of a sequence: a pose, or the reason it failed."""

    index: int
    status: str  # "ok" or "failed"
    pose: Pose | None = None
    error: str = ""
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def fields(self) -> dict:
        """The frame's record fields beyond the core ones, merged as ``io.poses.frame_record`` writes them (its
        pose's extras over its own): the same whether the result is fresh or read back from a frame file."""
        return {**self.extras, **(self.pose.extras if self.pose is not None else {})}


@dataclass(frozen=True)
class SequenceInfo:
    """The contents of ``sequence.json``."""

    frames: int
    fps: float = 30.0
    up: str | None = None
    voxel_size: float | None = None
    bounds: np.ndarray | None = None  # (2, 3)
    extras: dict = field(default_factory=dict)  # unknown fields, kept on rewrite

    def __post_init__(self) -> None:
        if isinstance(self.frames, bool) or not isinstance(self.frames, (int, np.integer)) or self.frames < 0:
            raise FormatError(f"'frames' must be a non-negative integer, got {self.frames!r}")
        object.__setattr__(self, "frames", int(self.frames))
        if not (isinstance(self.fps, (int, float)) and not isinstance(self.fps, bool)) or not np.isfinite(self.fps) or self.fps <= 0:
            raise FormatError(f"'fps' must be a positive number, got {self.fps!r}")
        object.__setattr__(self, "fps", float(self.fps))
        if self.up is not None and self.up not in UP_AXES:
            raise FormatError(f"'up' must be one of {list(UP_AXES)} or absent, got {self.up!r}")
        if self.voxel_size is not None:
            if isinstance(self.voxel_size, bool) or not isinstance(self.voxel_size, (int, float)) or not self.voxel_size > 0:
                raise FormatError(f"'voxel_size' must be a positive number, got {self.voxel_size!r}")
            object.__setattr__(self, "voxel_size", float(self.voxel_size))
        if self.bounds is not None:
            bounds = _array(self.bounds, "'bounds'", (2, 3))
            if np.any(bounds[1] <= bounds[0]):
                raise FormatError(f"'bounds' must be [[min x, y, z], [max x, y, z]] with max > min, got {bounds.tolist()}")
            object.__setattr__(self, "bounds", bounds)

    @property
    def grid(self) -> Grid | None:
        """The carving grid, when both voxel_size and bounds are given."""
        if self.voxel_size is None or self.bounds is None:
            return None
        return Grid.from_bounds(self.bounds, self.voxel_size)

    @property
    def up_vector(self) -> np.ndarray | None:
        return None if self.up is None else axis_vector(self.up)


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """True joints per frame (``ground_truth.json``), and optionally the five body tips."""

    joints: np.ndarray  # (F, 15, 3) metres, in JOINT_NAMES order
    tips: np.ndarray | None = None  # (F, 5, 3) in TIP_NAMES order (crown, hand ends, foot ends)
    extras: dict = field(default_factory=dict)  # unknown fields, kept on rewrite

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", _array(self.joints, "ground-truth joints", (None, len(JOINT_NAMES), 3)))
        if self.tips is not None:
            tips = _array(self.tips, "ground-truth tips", (len(self.joints), len(TIP_NAMES), 3))
            object.__setattr__(self, "tips", tips)

    @property
    def frames(self) -> int:
        return int(len(self.joints))


@dataclass(frozen=True, eq=False)
class FrameInput:
    """One frame's input as read from disk: voxels, or silhouettes (with cameras), or a mesh."""

    index: int
    voxels: Voxels | None = None
    silhouettes: tuple[np.ndarray, ...] | None = None  # one (H, W) bool mask per camera, in camera order
    cameras: Cameras | None = None
    mesh: Mesh | None = None
    source: str = ""  # the file(s) it came from, for error messages
    missing_views: tuple[str, ...] = ()  # the cameras whose silhouette file is missing: carved without them
