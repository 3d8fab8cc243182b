"""Plain 3x4 projection matrices, one text file per camera: ``P = K [R | t]``.

A directory of ``NAME.txt`` files (the camera is named after the file), each holding
the 12 numbers of ``P`` row by row, in any whitespace; a leading non-numeric line
(e.g. ``CONTOUR`` in Middlebury / VisualSFM ``.txt`` files) and ``#`` comments are skipped::

    # top.txt: a 320x240 camera 3.5 m above the origin, looking down
    280.0     0.0  -159.5  558.25
      0.0  -280.0  -119.5  418.25
      0.0     0.0    -1.0    3.5

``P`` is decomposed by an RQ factorisation into an upper-triangular ``K`` with a positive
diagonal and ``K[2, 2] = 1`` and a rotation ``R`` (det +1); ``P`` is defined up to scale,
and the scale's sign is fixed so the points in front of the camera have positive depth.
The files carry no image size and no lens distortion: pass ``size``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core import Camera, Cameras
from ..errors import FormatError
from .atomic import atomic_write_text
from .common import reading

Size = tuple[int, int]  # (width, height) pixels


def read_projections(source: str | os.PathLike | Sequence[str | os.PathLike], size: Size | dict[str, Size]) -> Cameras:
    """Read projection matrices: a directory of ``*.txt`` files (sorted by name) or a list of files.

    ``size`` is (width, height) of every camera, or a dict by camera name (the file's stem).
    """
    if isinstance(source, (str, os.PathLike)) and Path(source).is_dir():
        files = sorted(Path(source).glob("*.txt"))
        if not files:
            raise FormatError(f"{source}: no *.txt projection matrix files in this directory")
    else:
        files = [Path(f) for f in ([source] if isinstance(source, (str, os.PathLike)) else source)]
    cams = []
    for path in files:
        P = read_projection_matrix(path)
        each = size.get(path.stem) if isinstance(size, dict) else size
        if each is None:
            raise FormatError(f"{path}: no image size given for camera {path.stem!r}")
        K, R, t = decompose_projection(P, str(path))
        with reading(path, "a 3x4 projection matrix"):
            cams.append(Camera(path.stem, int(each[0]), int(each[1]), K, R, t))
    return Cameras(tuple(cams))


def read_projection_matrix(path: Path) -> np.ndarray:
    """The (3, 4) matrix of one text file."""
    with reading(path, "a 3x4 projection matrix (12 numbers)"):
        numbers = []
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines()):
            line = line.split("#", 1)[0].strip()
            if not line or (i == 0 and not _numeric(line)):
                continue
            numbers += [float(v) for v in line.replace(",", " ").split()]
        if len(numbers) != 12:
            raise FormatError(f"{path}: a projection matrix has 12 numbers (3 rows of 4), got {len(numbers)}")
        return np.array(numbers).reshape(3, 4)


def decompose_projection(P: np.ndarray, where: str = "projection matrix") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P = s K [R | t]`` -> (K, R, t) with K upper triangular, positive diagonal, K[2, 2] = 1, det R = +1."""
    from scipy.linalg import rq

    P = np.asarray(P, dtype=float)
    M = P[:, :3]
    if abs(np.linalg.det(M)) < 1e-12 * max(1.0, np.abs(M).max() ** 3):
        raise FormatError(f"{where}: the left 3x3 block of P is singular; not a finite camera")
    if np.linalg.det(M) < 0:  # P is defined up to scale: pick the sign that makes det R = +1
        P, M = -P, -M
    K, R = rq(M)
    signs = np.diag(np.sign(np.diag(K)))  # RQ is unique up to these signs; make K's diagonal positive
    K, R = K @ signs, signs @ R
    t = np.linalg.solve(K, P[:, 3])
    return K / K[2, 2], R, t


def write_projections(cameras: Cameras, directory: str | os.PathLike) -> list[Path]:
    """Write ``DIRECTORY/NAME.txt`` with ``P = K [R | t]`` for each camera (pinhole cameras only)."""
    paths = []
    for cam in cameras:
        if cam.dist is not None and np.any(cam.dist != 0):
            raise FormatError(f"camera {cam.name!r} has lens distortion {cam.dist.tolist()}, which a projection matrix cannot hold")
        P = cam.K @ np.column_stack([cam.R, cam.t])
        text = f"# camera {cam.name}: P = K [R | t] ({cam.width}x{cam.height} pixels)\n"
        text += "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in P)
        paths.append(atomic_write_text(Path(directory) / f"{cam.name}.txt", text))
    return paths


def _numeric(line: str) -> bool:
    try:
        [float(v) for v in line.replace(",", " ").split()]
        return True
    except ValueError:
        return False
