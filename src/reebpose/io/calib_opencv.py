"""OpenCV ``cv2.FileStorage`` YAML calibration: the ``intri.yml`` / ``extri.yml`` pair.

The pair used by popular open-source multi-view capture tools (EasyMocap and its
descendants). Both files list the camera names, then hold one matrix per camera::

    # intri.yml                              # extri.yml
    %YAML:1.0                                %YAML:1.0
    ---                                      ---
    names:                                   names:
       - "01"                                   - "01"
    K_01: !!opencv-matrix                    R_01: !!opencv-matrix     # Rodrigues vector (3x1)
       rows: 3                                  rows: 3
       cols: 3                                  cols: 1
       dt: d                                    dt: d
       data: [ 1000., 0., 639.5,                data: [ 0.1, -1.2, 0.05 ]
               0., 1000., 359.5, 0., 0., 1. ]  Rot_01: !!opencv-matrix  # the same rotation, 3x3 (optional)
    dist_01: !!opencv-matrix                    ...
       rows: 1                               T_01: !!opencv-matrix     # translation (3x1), metres
       cols: 5                                  rows: 3
       dt: d                                    cols: 1
       data: [ -0.2, 0.05, 0., 0., 0. ]         dt: d
    H_01: 720                                   data: [ 0.1, 1.4, 3.2 ]
    W_01: 1280

``R X + T`` maps a world point into camera coordinates, as in ``cameras.json``. When
both ``Rot_`` and ``R_`` are present ``Rot_`` is used; ``R_`` may also be a 3x3 matrix.
The image size (``H_``/``W_``) is optional in these files; without it pass ``size``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..core import Camera, Cameras
from ..errors import FormatError, ReebposeError
from .atomic import atomic_write_text
from .common import reading

Size = tuple[int, int]  # (width, height) pixels


def read_opencv(intri: str | os.PathLike, extri: str | os.PathLike, size: Size | dict[str, Size] | None = None) -> Cameras:
    """Read an ``intri.yml`` / ``extri.yml`` pair.

    Parameters
    ----------
    size : (width, height) of every camera, or a dict by camera name; used where the
        files give no ``W_``/``H_`` of their own.
    """
    intri, extri = Path(intri), Path(extri)
    inn, ext = read_filestorage(intri), read_filestorage(extri)
    names = _names(intri, inn)
    cams = []
    for name in names:
        with reading(intri, "OpenCV intrinsics (intri.yml)"):
            K = _matrix(intri, inn, f"K_{name}", (3, 3))
            dist = _matrix(intri, inn, f"dist_{name}", None) if f"dist_{name}" in inn else None
            width, height = _size(intri, inn, name, size)
        with reading(extri, "OpenCV extrinsics (extri.yml)"):
            R = _rotation(extri, ext, name)
            t = _matrix(extri, ext, f"T_{name}", (3, 1)).ravel()
        if dist is not None and dist.size not in (4, 5):
            raise FormatError(f"{intri}: 'dist_{name}' must hold 4 or 5 numbers (k1 k2 p1 p2 [k3]), got {dist.size}")
        try:
            cams.append(Camera(name, width, height, K, R, t, None if dist is None else dist.ravel()))
        except ReebposeError as exc:  # K is in intri, R and t in extri: name both
            raise FormatError(f"{intri} + {extri}: {exc}") from exc
    return Cameras(tuple(cams))


def write_opencv(cameras: Cameras, intri: str | os.PathLike, extri: str | os.PathLike) -> tuple[Path, Path]:
    """Write the pair as ``cv2.FileStorage`` would (K, dist, H, W; R as a Rodrigues vector, Rot, T)."""
    from scipy.spatial.transform import Rotation

    head = "%YAML:1.0\n---\nnames:\n" + "".join(f'   - "{c.name}"\n' for c in cameras)
    inn, ext = [head], [head]
    for c in cameras:
        dist = c.dist if c.dist is not None else np.zeros(5)
        inn += [_format(f"K_{c.name}", c.K), _format(f"dist_{c.name}", dist[None]), f"H_{c.name}: {c.height}\n",
                f"W_{c.name}: {c.width}\n"]
        rvec = Rotation.from_matrix(c.R).as_rotvec()
        ext += [_format(f"R_{c.name}", rvec[:, None]), _format(f"Rot_{c.name}", c.R), _format(f"T_{c.name}", c.t[:, None])]
    return atomic_write_text(intri, "".join(inn)), atomic_write_text(extri, "".join(ext))


def read_filestorage(path: Path) -> dict:
    """Parse a ``cv2.FileStorage`` YAML file: ``!!opencv-matrix`` nodes become float arrays."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def matrix(loader, node):
        m = loader.construct_mapping(node, deep=True)
        data = np.asarray(m.get("data", []), dtype=float)
        rows, cols = int(m.get("rows", -1)), int(m.get("cols", -1))
        if data.size != rows * cols:
            raise FormatError(f"{path}: an opencv-matrix of {rows}x{cols} holds {data.size} numbers")
        return data.reshape(rows, cols)

    Loader.add_constructor("tag:yaml.org,2002:opencv-matrix", matrix)
    with reading(path, "OpenCV FileStorage YAML (%YAML:1.0)"):
        text = path.read_text(encoding="utf-8")
        text = re.sub(r"^%YAML[: ]1\.\d+\s*\n", "", text)  # OpenCV's "%YAML:1.0" is not a YAML directive
        data = yaml.load(text, Loader=Loader)
        if not isinstance(data, dict):
            raise FormatError(f"{path}: expected a YAML mapping of named matrices, got {type(data).__name__}")
        return data


def _names(path: Path, data: dict) -> list[str]:
    names = data.get("names")
    if not isinstance(names, list) or not names:
        raise FormatError(f"{path}: missing 'names' (the list of camera names), got {names!r:.60}")
    return [str(n) for n in names if str(n) != "none"]  # OpenCV 3.4 writes "none" around list items


def _matrix(path: Path, data: dict, key: str, shape: tuple[int, int] | None) -> np.ndarray:
    if key not in data:
        raise FormatError(f"{path}: missing '{key}'")
    value = np.asarray(data[key], dtype=float)
    if shape is not None and value.size == shape[0] * shape[1]:
        value = value.reshape(shape)
    if shape is not None and value.shape != shape:
        raise FormatError(f"{path}: '{key}' must be a {shape[0]}x{shape[1]} matrix, got shape {value.shape}")
    return value


def _rotation(path: Path, data: dict, name: str) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    if f"Rot_{name}" in data:
        return _matrix(path, data, f"Rot_{name}", (3, 3))
    value = np.asarray(_matrix(path, data, f"R_{name}", None), dtype=float)
    if value.size == 9:
        return value.reshape(3, 3)
    if value.size == 3:
        return Rotation.from_rotvec(value.ravel()).as_matrix()
    raise FormatError(f"{path}: 'R_{name}' must be a Rodrigues vector (3x1) or a 3x3 matrix, got {value.size} numbers")


def _size(path: Path, data: dict, name: str, size: Size | dict[str, Size] | None) -> Size:
    if f"W_{name}" in data and f"H_{name}" in data:
        return int(data[f"W_{name}"]), int(data[f"H_{name}"])
    if isinstance(size, dict):
        size = size.get(name)
    if size is None:
        raise FormatError(f"{path}: no image size for camera {name!r} (no W_{name}/H_{name}); give the size (width, height)")
    return int(size[0]), int(size[1])


def _format(key: str, m: np.ndarray) -> str:
    m = np.atleast_2d(np.asarray(m, dtype=float))
    data = ", ".join(repr(float(v)) for v in m.ravel())
    return f"{key}: !!opencv-matrix\n   rows: {m.shape[0]}\n   cols: {m.shape[1]}\n   dt: d\n   data: [ {data} ]\n"
