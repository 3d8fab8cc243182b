"""``cameras.json``: a list of calibrated cameras (``formats.md``).

Each object has ``name``, ``width``, ``height``, ``K`` (3x3), ``R`` (3x3 world -> camera
rotation), ``t`` (3,) and optionally ``dist`` = [k1, k2, p1, p2, k3] (OpenCV).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..core import Camera, Cameras
from ..errors import FormatError
from .common import read_json, reading, require_field, require_list, write_json

_FIELDS = ("name", "width", "height", "K", "R", "t")


def read_cameras(path: str | os.PathLike) -> Cameras:
    """Read ``cameras.json``; errors name the file, the camera and the bad field."""
    path = Path(path)
    data = read_json(path, "cameras.json (a list of cameras)")
    with reading(path, "cameras.json"):
        require_list(data, "the top level")
        return Cameras(tuple(_camera(path, i, entry) for i, entry in enumerate(data)))


def _camera(path: Path, i: int, entry: object) -> Camera:
    if not isinstance(entry, dict):
        raise FormatError(f"{path}: camera {i} must be an object with {list(_FIELDS)}, got {type(entry).__name__}")
    name = entry.get("name")
    where = f"camera {i} ({name!r})" if isinstance(name, str) else f"camera {i}"
    values = {key: require_field(entry, key, where) for key in _FIELDS}
    if not isinstance(name, str) or not name:
        raise FormatError(f"{path}: {where}: 'name' must be a non-empty string, got {name!r:.60}")
    return Camera(**values, dist=entry.get("dist"))


def camera_record(cam: Camera) -> dict:
    """One camera as its ``cameras.json`` object."""
    record = {"name": cam.name, "width": cam.width, "height": cam.height, "K": cam.K, "R": cam.R, "t": cam.t}
    if cam.dist is not None:
        record["dist"] = cam.dist
    return record


def write_cameras(cameras: Cameras, path: str | os.PathLike) -> Path:
    """Write ``cameras.json`` atomically; numbers keep full float precision."""
    return write_json(path, [camera_record(c) for c in cameras], depth=2)
