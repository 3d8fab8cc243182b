"""Reading and writing every format of ``formats.md``: one registry, ``load`` and ``save``.

``load(path)`` picks the reader by the file's suffix (a directory with ``sequence.json``
is a sequence); ``.json`` files are told apart by their ``"format"`` field (a bare list is
``cameras.json``). ``save(obj, path)`` picks the writer by suffix and the object's type.
Readers return core types and compute nothing; every writer is atomic.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..core import Cameras, FrameInput, FrameResult, GroundTruth, Mesh, SequenceInfo, Voxels
from ..errors import FormatError
from .cameras import read_cameras, write_cameras
from .common import read_json
from .ground_truth import read_ground_truth, write_ground_truth
from .images import read_mask, write_mask
from .meshes import MESH_SUFFIXES, read_mesh, read_mesh_voxels, write_mesh
from .poses import read_poses_csv, read_poses_json, write_poses_csv, write_poses_json
from .sequence import SequenceDir, read_sequence_info, write_sequence_info
from .voxels import read_binvox, read_npy, read_npz, write_binvox, write_npy, write_npz


def _read_json_any(path: Path, **options: Any) -> Any:
    data = read_json(path, "reebpose JSON file")
    if isinstance(data, list):
        return read_cameras(path)
    kind = data.get("format") if isinstance(data, dict) else None
    if kind not in JSON_READERS:
        raise FormatError(f"{path}: unknown JSON file: expected \"format\" one of {list(JSON_READERS)} (or a list of cameras), found {kind!r:.60}")
    return JSON_READERS[kind](path, **options)


#: ``.json`` readers by their "format" field.
JSON_READERS: dict[str, Callable[..., Any]] = {
    "reebpose-sequence": read_sequence_info,
    "reebpose-joints": read_ground_truth,
    "reebpose-poses": read_poses_json,
}

#: Readers by lower-case suffix. Options of ``load`` (e.g. ``voxel_size``) go to the reader.
READERS: dict[str, Callable[..., Any]] = {
    ".npz": read_npz,
    ".npy": lambda path, voxel_size=None, origin=(0.0, 0.0, 0.0): read_npy(path, voxel_size, origin),
    ".binvox": read_binvox,
    **{suffix: read_mesh for suffix in MESH_SUFFIXES},
    ".png": lambda path, width=None, height=None: read_mask(path, width, height),
    ".json": _read_json_any,
    ".csv": read_poses_csv,
}

#: Writers by (lower-case suffix, type of the object). A list of FrameResult counts as FrameResult.
WRITERS: dict[tuple[str, type], Callable[..., Any]] = {
    (".npz", Voxels): write_npz,
    (".npy", Voxels): write_npy,
    (".binvox", Voxels): write_binvox,
    **{(suffix, Mesh): write_mesh for suffix in MESH_SUFFIXES},
    (".png", np.ndarray): write_mask,
    (".json", SequenceInfo): write_sequence_info,
    (".json", Cameras): write_cameras,
    (".json", GroundTruth): write_ground_truth,
    (".json", FrameResult): lambda results, path, fps=30.0: write_poses_json(results, path, fps),
    (".csv", FrameResult): write_poses_csv,
}

#: Single-frame inputs of ``reebpose estimate`` (``load_frame``); .npy and meshes need ``voxel_size``.
FRAME_SUFFIXES = (".npz", ".npy", ".binvox", *MESH_SUFFIXES)


def load(path: str | os.PathLike, **options: Any) -> Any:
    """Read any file of ``formats.md``, or open a sequence directory (``SequenceDir``)."""
    path = Path(path)
    if path.is_dir():
        if not (path / "sequence.json").is_file():
            raise FormatError(f"{path}: a directory is read as a sequence, but it has no sequence.json")
        return SequenceDir(path, **options)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise FormatError(f"{path}: unknown file type {path.suffix!r}; expected a sequence directory or one of {sorted(READERS)}")
    return reader(path, **options)


def save(obj: Any, path: str | os.PathLike, **options: Any) -> Path:
    """Write ``obj`` in the format of ``path``'s suffix (``fps=`` for poses.json)."""
    path = Path(path)
    kind = FrameResult if isinstance(obj, (list, tuple)) and all(isinstance(r, FrameResult) for r in obj) else type(obj)
    writer = WRITERS.get((path.suffix.lower(), kind))
    if writer is None:
        known = sorted({f"{s} ({t.__name__})" for s, t in WRITERS})
        raise FormatError(f"{path}: cannot save a {type(obj).__name__} as {path.suffix!r}; known: {known}")
    return Path(writer(obj, path, **options))


def load_frame(path: str | os.PathLike, voxel_size: float | None = None) -> FrameInput:
    """One frame of ``reebpose estimate`` from a single file, with its voxels.

    A ``.npy`` grid and a mesh need ``voxel_size`` (metres): the mesh is voxelised at it
    (``reebpose.voxelize.voxelize_mesh``); an empty result is an ``InputError``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FRAME_SUFFIXES:
        what = "not a single-frame input" if path.exists() else "no such file or directory"
        raise FormatError(f"{path}: {what}; expected one of {list(FRAME_SUFFIXES)} or a sequence directory")
    if suffix not in MESH_SUFFIXES:
        options = {"voxel_size": voxel_size} if suffix == ".npy" else {}
        return FrameInput(index=0, voxels=load(path, **options), source=str(path))
    mesh, voxels = read_mesh_voxels(path, voxel_size)
    return FrameInput(index=0, voxels=voxels, mesh=mesh, source=str(path))


__all__ = [
    "JSON_READERS", "READERS", "WRITERS", "SequenceDir", "load", "load_frame", "save",
    "read_binvox", "read_cameras", "read_ground_truth", "read_mask", "read_mesh", "read_npy", "read_npz",
    "read_poses_csv", "read_poses_json", "read_sequence_info", "write_binvox", "write_cameras",
    "write_ground_truth", "write_mask", "write_mesh", "write_npy", "write_npz", "write_poses_csv",
    "write_poses_json", "write_sequence_info",
]
