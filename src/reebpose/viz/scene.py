"""Per-frame scene files for the viewer: what the pipeline saw, made small enough for a browser.

The pipeline calls :func:`write_scene_frame` once per frame; ``reebpose view`` reads them back
with :func:`read_scene_frame` / :func:`read_scene_dir` and draws them under the fitted pose.

Format (version 1): ``OUT/scene/NNNNNN.json``, one file per frame (written atomically, so a
resumable sequence run can write them frame by frame), every part optional::

    {"format": "reebpose-scene", "version": 1, "index": 7,
     "voxels": {"origin": [x, y, z], "spacing": 0.02, "ijk": [[i, j, k], ...],
                "source_spacing": 0.01, "source_count": 41230},
     "mesh": {"vertices": [[x, y, z], ...], "faces": [[a, b, c], ...], "source_faces": 80412},
     "graph": {"positions": [[x, y, z], ...], "mu": [...], "mu_range": [[lo, hi], ...],
               "area": [...], "edges": [[a, b], ...], "root": 0, "leaves": [3, 9], "loops": 0},
     "pose": {"index": 7, "status": "ok", "joints": [[x, y, z], ... 15], "coverage": 0.91,
              "cylinders": [{"name": "torso", "start": [...], "end": [...], "radius": 0.12}, ...]}}

- ``voxels``: the SHELL (occupied voxels with an empty 6-neighbour) of the occupancy
  downsampled by an integer factor (a coarse voxel is occupied when at least half of its
  block is), the factor being the smallest that keeps at most ``SceneParams.max_voxels``.
  Coarse voxel ``[i, j, k]`` has its centre at ``origin + spacing * (i, j, k)``, as in
  ``voxels/NNNNNN.npz``; ``spacing`` is the coarse edge length, ``source_*`` describe the input.
- ``mesh``: the surface, decimated by vertex clustering to at most ``SceneParams.max_faces``
  triangles (world coordinates, metres).
- ``graph``: the Reeb graph's nodes (centroids, mean mu, mu interval, area in m^2), its edges,
  root (the waist) and leaves (the tips); ``vertex_node`` is not stored.
- ``pose``: the frame's pose as a ``poses.json`` frame record (``reebpose.io.poses.frame_record``):
  joints in ``JOINT_NAMES`` order, coverage, cylinders, extras.
Coordinates, but the pose's, are rounded to ``SceneParams.decimals`` decimals.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from ..config import SceneParams
from ..core import FrameResult, Mesh, Pose, ReebGraph, Voxels
from ..io.atomic import atomic_write_text
from ..io.common import check_header, read_json, reading, to_jsonable
from ..io.poses import frame_record, result_from_record

FORMAT = "reebpose-scene"
VERSION = 1
SCENE_DIR = "scene"


@dataclass(frozen=True, eq=False)
class SceneFrame:
    """One frame's scene as read back: any part may be missing (None)."""

    index: int
    voxel_ijk: np.ndarray | None = None  # (N, 3) int indices of the coarse shell voxels
    voxel_origin: np.ndarray | None = None  # (3,) metres, centre of coarse voxel [0, 0, 0]
    voxel_size: float = float("nan")  # metres, the coarse voxel edge
    mesh: Mesh | None = None
    graph: ReebGraph | None = None
    pose: Pose | None = None

    @property
    def voxel_points(self) -> np.ndarray | None:
        """(N, 3) world centres of the coarse shell voxels, metres."""
        if self.voxel_ijk is None:
            return None
        return self.voxel_origin + self.voxel_size * self.voxel_ijk

    def voxels(self) -> Voxels | None:
        """The coarse shell voxels as ``Voxels`` (for drawing), or None."""
        if self.voxel_ijk is None or not len(self.voxel_ijk):
            return None
        occ = np.zeros(tuple(self.voxel_ijk.max(axis=0) + 1), dtype=bool)
        occ[tuple(self.voxel_ijk.T)] = True
        return Voxels(occ, self.voxel_origin, self.voxel_size)


def scene_path(out_dir: str | os.PathLike, index: int) -> Path:
    """``OUT/scene/NNNNNN.json``."""
    return Path(out_dir) / SCENE_DIR / f"{int(index):06d}.json"


# --- making things small ------------------------------------------------------------------
def coarse_shell(voxels: Voxels, max_voxels: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Downsample ``voxels`` by the smallest integer factor whose shell has at most ``max_voxels``.

    Returns
    -------
    ijk : (N, 3) int coarse indices of the shell voxels.
    origin : (3,) metres, centre of coarse voxel [0, 0, 0].
    spacing : metres, the coarse edge length (factor * ``voxels.spacing``).
    """
    occ, lo = _crop(voxels.occupancy)  # a person fills ~5 % of a studio's grid: work on their box only
    factor = 1
    while True:
        coarse = _block_occupancy(occ, factor)
        shell = coarse & ~ndimage.binary_erosion(coarse, border_value=0)
        if shell.sum() <= max_voxels or factor >= max(occ.shape):
            break
        factor += 1
    origin = voxels.origin + voxels.spacing * (lo + (factor - 1) / 2.0)
    return np.argwhere(shell), origin, voxels.spacing * factor


def _crop(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of the occupied voxels, and (3,) int index of its first corner."""
    spans = [np.flatnonzero(occ.any(axis=tuple(b for b in range(3) if b != a))) for a in range(3)]
    if not all(len(s) for s in spans):
        return occ[:1, :1, :1], np.zeros(3, dtype=int)
    lo, hi = np.array([s[0] for s in spans]), np.array([s[-1] + 1 for s in spans])
    return occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], lo


def _block_occupancy(occ: np.ndarray, factor: int) -> np.ndarray:
    """(X/f, Y/f, Z/f) bool: a block is occupied when at least half of it is (any, if that empties it)."""
    if factor == 1:
        return occ
    pad = [(0, (-s) % factor) for s in occ.shape]
    blocks = np.pad(occ, pad).reshape(
        occ.shape[0] // factor + bool(pad[0][1]), factor,
        occ.shape[1] // factor + bool(pad[1][1]), factor,
        occ.shape[2] // factor + bool(pad[2][1]), factor,
    ).mean(axis=(1, 3, 5))
    coarse = blocks >= 0.5
    return coarse if coarse.any() or not occ.any() else blocks > 0


def decimate_mesh(mesh: Mesh, max_faces: int) -> Mesh:
    """Vertex-clustering decimation to at most ``max_faces`` triangles (the mesh itself if it has no more).

    Vertices falling into one cubic cell are merged at their mean; the cell grows by 20 %
    until few enough non-degenerate, distinct triangles remain.
    """
    faces = np.asarray(mesh.faces)
    if len(faces) <= max_faces:
        return mesh
    verts = np.asarray(mesh.vertices)
    edge = float(np.linalg.norm(verts[faces[:, 1]] - verts[faces[:, 0]], axis=1).mean())
    cell = max(edge * np.sqrt(len(faces) / max_faces) * 0.7, 1e-9)
    while True:
        out = _cluster(verts, faces, cell)
        if len(out.faces) <= max_faces:
            return out
        cell *= 1.2


def _cluster(verts: np.ndarray, faces: np.ndarray, cell: float) -> Mesh:
    keys = _pack(np.floor((verts - verts.min(axis=0)) / cell).astype(np.int64))
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    sums = np.stack([np.bincount(inverse, weights=verts[:, a], minlength=len(counts)) for a in range(3)], axis=1)
    f = inverse[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    _, first = np.unique(_pack(np.sort(f, axis=1)), return_index=True)
    f = f[np.sort(first)]
    used, f_compact = np.unique(f, return_inverse=True)
    return Mesh(vertices=(sums / counts[:, None])[used], faces=f_compact.reshape(-1, 3))


def _pack(rows: np.ndarray) -> np.ndarray:
    """(N, 3) non-negative ints -> (N,) int64 keys, equal exactly when the rows are equal."""
    span = rows.max(axis=0) + 1 if len(rows) else np.ones(3, dtype=np.int64)
    return (rows[:, 0] * span[1] + rows[:, 1]) * span[2] + rows[:, 2]


# --- writing ------------------------------------------------------------------------------
def write_scene_frame(
    out_dir: str | os.PathLike,
    index: int,
    voxels: Voxels | None = None,
    mesh: Mesh | None = None,
    graph: ReebGraph | None = None,
    pose: Pose | None = None,
    params: SceneParams = SceneParams(),
) -> Path:
    """Write ``OUT/scene/NNNNNN.json`` for frame ``index`` (atomically) and return its path."""
    record: dict = {"format": FORMAT, "version": VERSION, "index": int(index)}
    d = params.decimals
    if voxels is not None:
        ijk, origin, spacing = coarse_shell(voxels, params.max_voxels)
        record["voxels"] = {"origin": _round(origin, d), "spacing": round(spacing, 9), "ijk": ijk.tolist(),
                            "source_spacing": voxels.spacing, "source_count": voxels.count}
    if mesh is not None:
        small = decimate_mesh(mesh, params.max_faces)
        record["mesh"] = {"vertices": _round(small.vertices, d), "faces": small.faces.tolist(),
                          "source_faces": int(len(mesh.faces))}
    if graph is not None:
        record["graph"] = graph_record(graph, d)
    if pose is not None:
        record["pose"] = frame_record(FrameResult(index=int(index), status="ok", pose=pose))
    return atomic_write_text(scene_path(out_dir, index), json.dumps(to_jsonable(record), separators=(",", ":")))


def graph_record(graph: ReebGraph, decimals: int = 4) -> dict:
    """The JSON object of a Reeb graph (without ``vertex_node``)."""
    return {
        "positions": _round(graph.positions, decimals), "mu": _round(graph.mu, 6),
        "mu_range": _round(graph.mu_range, 6), "area": _round(graph.area, 8),
        "edges": np.asarray(graph.edges, dtype=int).reshape(-1, 2).tolist(),
        "root": int(graph.root), "leaves": [int(n) for n in graph.leaves], "loops": int(graph.loops),
    }


def _round(values, decimals: int):
    return np.round(np.asarray(values, dtype=float), decimals).tolist()


# --- reading ------------------------------------------------------------------------------
def read_scene_frame(path: str | os.PathLike) -> SceneFrame:
    """Read one ``OUT/scene/NNNNNN.json``; raise FormatError naming the file when it does not fit."""
    path = Path(path)
    record = check_header(path, read_json(path, "reebpose scene file"), FORMAT)
    with reading(path, "reebpose scene file"):
        return _frame_from_record(record)


def _frame_from_record(record: dict) -> SceneFrame:
    parts: dict = {"index": int(record["index"])}
    if (vox := record.get("voxels")) is not None:
        ijk = np.asarray(vox["ijk"], dtype=np.int64).reshape(-1, 3)
        origin = np.asarray(vox["origin"], dtype=float).reshape(3)
        parts.update(voxel_ijk=ijk, voxel_origin=origin, voxel_size=float(vox["spacing"]))
    if (m := record.get("mesh")) is not None:
        parts["mesh"] = Mesh(vertices=np.asarray(m["vertices"], dtype=float).reshape(-1, 3),
                             faces=np.asarray(m["faces"], dtype=np.int64).reshape(-1, 3))
    if (g := record.get("graph")) is not None:
        parts["graph"] = ReebGraph(
            positions=np.asarray(g["positions"], dtype=float).reshape(-1, 3), mu=np.asarray(g["mu"], dtype=float),
            mu_range=np.asarray(g["mu_range"], dtype=float).reshape(-1, 2), area=np.asarray(g["area"], dtype=float),
            edges=np.asarray(g["edges"], dtype=np.int64).reshape(-1, 2), root=int(g["root"]),
            leaves=tuple(int(n) for n in g["leaves"]), loops=int(g.get("loops", 0)),
        )
    if (p := record.get("pose")) is not None:
        parts["pose"] = result_from_record(p).pose
    return SceneFrame(**parts)


def read_scene_dir(out_dir: str | os.PathLike) -> dict[int, SceneFrame]:
    """Every ``OUT/scene/NNNNNN.json``, by frame index ({} when there is no scene folder)."""
    folder = Path(out_dir) / SCENE_DIR
    if not folder.is_dir():
        return {}
    frames = {}
    for path in sorted(folder.glob("[0-9]*.json")):
        frame = read_scene_frame(path)
        frames[frame.index] = frame
    return frames
