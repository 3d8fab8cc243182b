"""A sequence directory (``formats.md``): ``sequence.json`` plus per-frame files.

::

    SEQ/sequence.json                 required
    SEQ/cameras.json                  with silhouettes/
    SEQ/silhouettes/CAM/NNNNNN.png
    SEQ/voxels/NNNNNN.npz             optional when silhouettes/ is there
    SEQ/meshes/NNNNNN.(ply|obj|off|stl)
    SEQ/ground_truth.json             optional

``SequenceDir`` checks at open that every frame file 0 .. frames-1 exists (by listing
the directories, not reading them) and reads frames lazily, one at a time.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from functools import cached_property
from pathlib import Path

import numpy as np

from ..core import Cameras, FrameInput, GroundTruth, Mesh, SequenceInfo, Voxels
from ..errors import FormatError
from .cameras import read_cameras
from .common import FORMAT_VERSION, check_header, read_json, reading, require_field, write_json
from .ground_truth import read_ground_truth
from .images import read_mask, write_mask
from .meshes import MESH_SUFFIXES, read_mesh_voxels, write_mesh
from .voxels import read_npz, write_npz

FORMAT = "reebpose-sequence"
SOURCES = ("voxels", "silhouettes", "meshes")  # what a frame is read from; the first present wins
_INFO_FIELDS = ("frames", "fps", "up", "voxel_size", "bounds")


def frame_name(index: int, suffix: str) -> str:
    """``NNNNNN<suffix>``: frame files are numbered with six digits from 000000."""
    return f"{index:06d}{suffix}"


def _info_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    return path if path.suffix == ".json" else path / "sequence.json"


def read_sequence_info(path: str | os.PathLike) -> SequenceInfo:
    """Read ``sequence.json`` (``path`` is the file, or the sequence directory)."""
    path = _info_path(path)
    data = check_header(path, read_json(path, "sequence.json"), FORMAT)
    with reading(path, "sequence.json"):
        require_field(data, "frames")
        given = {k: data[k] for k in _INFO_FIELDS if k in data and (k == "frames" or data[k] is not None)}
        extras = {k: v for k, v in data.items() if k not in _INFO_FIELDS + ("format", "version")}
        return SequenceInfo(**given, extras=extras)


def write_sequence_info(info: SequenceInfo, path: str | os.PathLike) -> Path:
    """Write ``sequence.json`` (``path`` is the file, or the sequence directory), atomically."""
    data = {"format": FORMAT, "version": FORMAT_VERSION, "frames": info.frames, "fps": info.fps}
    optional = {"up": info.up, "voxel_size": info.voxel_size, "bounds": info.bounds}
    data.update({k: v for k, v in optional.items() if v is not None})
    data.update({k: v for k, v in info.extras.items() if k not in data})
    return write_json(_info_path(path), data, depth=1)


#: A frame some cameras' silhouettes are missing from (with ``missing_ok``) is carved from the others when at least this
#: many, and over half of the cameras, have it: a hull from fewer holds too much phantom volume to fit.
MIN_VIEWS = 3

#: More missing frame files than this share of the frames (and than ``MISSING_FILES_LEAST``) is not a studio's dropped
#: frames but a wrong ``"frames"`` in sequence.json: ``reebpose check`` stops on it instead of listing every frame as bad.
MISSING_FILES_SHARE = 0.5
MISSING_FILES_LEAST = 1000


class SequenceDir:
    """A sequence directory, opened lazily: ``len(seq)`` frames, ``seq.frame(i)`` reads one.

    Parameters
    ----------
    path : the directory holding ``sequence.json``.
    source : "voxels", "silhouettes" or "meshes"; by default the first of these present.
    missing_ok : open it though frame files are missing (``missing``: what is; reading such a frame raises,
        naming its file), else that raises at once.
    """

    def __init__(self, path: str | os.PathLike, source: str | None = None, missing_ok: bool = False) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise FormatError(f"{self.path}: not a sequence directory (expected a directory with sequence.json)")
        self.info: SequenceInfo = read_sequence_info(self.path / "sequence.json")
        self.source = source or self._default_source()
        if self.source not in SOURCES:
            raise FormatError(f"{self.path}: unknown frame source {self.source!r}; expected one of {list(SOURCES)}")
        if self.source == "silhouettes":
            if self.info.grid is None:
                raise FormatError(f"{self.path / 'sequence.json'}: silhouettes need \"voxel_size\" and \"bounds\" (the grid to carve them into)")
            _ = self.cameras  # required: read (and checked) at open
        if self.source == "meshes" and self.info.voxel_size is None:
            raise FormatError(f"{self.path / 'sequence.json'}: a sequence of meshes needs \"voxel_size\" to voxelise them")
        self._mesh_suffix: dict[int, str] = {}
        self._have: list[tuple[Path, str, dict[int, str]]] = []
        self.missing = self._check_frame_files()
        if self.missing and not missing_ok:
            raise FormatError(self.missing)

    def _default_source(self) -> str:
        for source in SOURCES:
            if (self.path / source).is_dir():
                return source
        raise FormatError(f"{self.path}: no frames: expected a voxels/, silhouettes/ (with cameras.json) or meshes/ directory")

    def _check_frame_files(self) -> str:
        """"" when every frame's files are there, else what is missing: how many files and the first."""
        n = self.info.frames
        if self.source == "meshes":
            self._mesh_suffix = _frame_files_in(self.path / "meshes", MESH_SUFFIXES + tuple(s.upper() for s in MESH_SUFFIXES), n)
            groups = [(Path("meshes"), ".(ply|obj|off|stl)", self._mesh_suffix)]
        elif self.source == "voxels":
            groups = [(Path("voxels"), ".npz", _frame_files_in(self.path / "voxels", (".npz",), n))]
        else:
            rels = [Path("silhouettes") / name for name in self.cameras.names]  # type: ignore[union-attr]
            groups = [(rel, ".png", _frame_files_in(self.path / rel, (".png",), n)) for rel in rels]
        self._have = groups
        gaps = [(n - len(have), rel / frame_name(_first_gap(have), suffix)) for rel, suffix, have in groups if len(have) < n]
        self.missing_files = sum(g[0] for g in gaps)
        if not gaps:
            return ""
        return (f"{self.path}: {self.missing_files} frame file(s) missing, first {gaps[0][1]}; "
                f"sequence.json says \"frames\": {n} (files 000000 .. {frame_name(n - 1, '')})")

    def frames_count_wrong(self) -> bool:
        """True when so many frame files are missing (``MISSING_FILES_SHARE``, ``MISSING_FILES_LEAST``) that sequence.json's
        ``"frames"`` must be wrong."""
        return self.missing_files > max(MISSING_FILES_SHARE * len(self), MISSING_FILES_LEAST)

    def __len__(self) -> int:
        return self.info.frames

    def __repr__(self) -> str:
        return f"SequenceDir({str(self.path)!r}, source={self.source!r}, frames={len(self)})"

    def __iter__(self) -> Iterator[FrameInput]:
        return (self.frame(i) for i in range(len(self)))

    def frame_files(self, i: int) -> list[Path]:
        """The files frame ``i`` is read from (one per camera for silhouettes)."""
        if not 0 <= i < len(self):
            raise IndexError(f"frame {i} is out of range: the sequence has {len(self)} frames")
        if self.source == "voxels":
            return [self.path / "voxels" / frame_name(i, ".npz")]
        if self.source == "meshes":
            return [self.path / "meshes" / frame_name(i, self._mesh_suffix[i])]
        return [self.path / "silhouettes" / cam.name / frame_name(i, ".png") for cam in self.cameras]  # type: ignore[union-attr]

    def frame(self, i: int) -> FrameInput:
        """Read frame ``i``; a bad or missing file raises a ``ReebposeError`` naming it (other frames are unaffected)."""
        lost = [self.path / rel / frame_name(i, suffix) for rel, suffix, have in self._have if 0 <= i < len(self) and i not in have]
        fewer_views = self.source == "silhouettes" and len(self._have) - len(lost) >= max(MIN_VIEWS, len(self._have) // 2 + 1)
        if lost and not fewer_views:
            raise FormatError(f"{lost[0]}: missing" + (f" (and {len(lost) - 1} more of this frame's files)" if len(lost) > 1 else "")
                              + f"; sequence.json says \"frames\": {len(self)}")
        files = [f for f in self.frame_files(i) if f not in lost]  # a camera that dropped the frame: carved without it
        source = ", ".join(str(f) for f in files)
        if self.source == "voxels":
            return FrameInput(index=i, voxels=read_npz(files[0]), source=source)
        if self.source == "meshes":
            mesh, voxels = read_mesh_voxels(files[0], self.info.voxel_size, self.info.grid)
            return FrameInput(index=i, voxels=voxels, mesh=mesh, source=source)
        missing = {f.parent.name for f in lost}
        kept = [cam for cam in self.cameras if cam.name not in missing]  # type: ignore[union-attr]
        masks = tuple(read_mask(f, cam.width, cam.height, cam.name) for f, cam in zip(files, kept))
        return FrameInput(index=i, silhouettes=masks, cameras=Cameras(tuple(kept)) if missing else self.cameras, source=source,
                          missing_views=tuple(c.name for c in self.cameras if c.name in missing))  # type: ignore[union-attr]

    @cached_property
    def cameras(self) -> Cameras | None:
        """``cameras.json``: read at open for silhouettes, else when first asked for (None if absent)."""
        path = self.path / "cameras.json"
        if self.source != "silhouettes" and not path.exists():
            return None
        cameras = read_cameras(path)
        _check_camera_names(path, cameras)
        return cameras

    @cached_property
    def ground_truth(self) -> GroundTruth | None:
        """``ground_truth.json`` when present (its frame count must match ``sequence.json``)."""
        path = self.path / "ground_truth.json"
        if not path.exists():
            return None
        gt = read_ground_truth(path)
        if gt.frames != self.info.frames:
            raise FormatError(f"{path}: has {gt.frames} frames, but sequence.json says \"frames\": {self.info.frames}")
        return gt


def _check_camera_names(path: Path, cameras: Cameras) -> None:
    """Camera names become directory names: refuse ones that would leave silhouettes/."""
    for name in cameras.names:
        if name in (".", "..") or any(c in name for c in "/\\\0"):
            raise FormatError(f"{path}: camera name {name!r} cannot be a directory name under silhouettes/")


def _frame_files_in(directory: Path, suffixes: tuple[str, ...], frames: int) -> dict[int, str]:
    """Frame index -> file suffix of the frame files ``NNNNNN<suffix>`` below ``frames``, from one listing."""
    found: dict[int, str] = {}
    names = sorted(os.listdir(directory)) if directory.is_dir() else []
    for name in names:
        stem, suffix = os.path.splitext(name)
        if suffix in suffixes and stem.isdigit() and int(stem) < frames and stem == frame_name(int(stem), ""):
            found.setdefault(int(stem), suffix)
    return found


def _first_gap(have: dict[int, str]) -> int:
    """The smallest frame index without a file (at most ``len(have)``, so huge frame counts stay cheap)."""
    return next(i for i in range(len(have) + 1) if i not in have)


def write_frame_voxels(seq_dir: str | os.PathLike, i: int, voxels: Voxels) -> Path:
    """Write ``SEQ/voxels/NNNNNN.npz`` for frame ``i``."""
    return write_npz(voxels, Path(seq_dir) / "voxels" / frame_name(i, ".npz"))


def write_frame_silhouettes(seq_dir: str | os.PathLike, i: int, cameras: Cameras, masks: Sequence[np.ndarray]) -> list[Path]:
    """Write ``SEQ/silhouettes/CAM/NNNNNN.png``, one mask per camera in camera order."""
    if len(masks) != len(cameras):
        raise FormatError(f"frame {i}: {len(masks)} silhouettes given for {len(cameras)} cameras")
    _check_camera_names(Path(seq_dir) / "cameras.json", cameras)
    paths = []
    for cam, mask in zip(cameras, masks):
        path = Path(seq_dir) / "silhouettes" / cam.name / frame_name(i, ".png")
        if np.shape(mask) != (cam.height, cam.width):
            raise FormatError(f"{path}: mask is {np.shape(mask)} (H, W), but camera {cam.name!r} is {(cam.height, cam.width)}")
        paths.append(write_mask(mask, path))
    return paths


def write_frame_mesh(seq_dir: str | os.PathLike, i: int, mesh: Mesh, suffix: str = ".ply") -> Path:
    """Write ``SEQ/meshes/NNNNNN<suffix>`` for frame ``i``."""
    return write_mesh(mesh, Path(seq_dir) / "meshes" / frame_name(i, suffix))
