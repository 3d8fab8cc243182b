"""COLMAP's text model: ``cameras.txt`` (intrinsics) + ``images.txt`` (one pose per image).

One image per camera of the studio (e.g. a calibration frame of each view)::

    # cameras.txt: CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]
    1 OPENCV 640 480 560.0 560.0 320.0 240.0 -0.2 0.05 0.001 -0.001
    2 PINHOLE 640 480 560.0 560.0 320.0 240.0
    # images.txt: IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then a line of 2-D points (may be empty)
    1 0.7071 0.7071 0.0 0.0 0.0 -0.9 3.5 1 cam0.png

    2 0.5 0.5 0.5 0.5 0.0 -0.9 3.5 2 cam1.png

The quaternion (QW QX QY QZ) and T map world to camera coordinates, as in ``cameras.json``.
A camera is named after its image: the file name without extension, or the directory
of images named ``CAM/FRAME.png``. COLMAP puts the centre of the top-left pixel at
(0.5, 0.5), ``cameras.json`` at (0, 0): the principal point moves by half a pixel.
Models read: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV (with
k4 = k5 = k6 = 0); the writer uses PINHOLE, OPENCV or FULL_OPENCV (no skew).
"""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

import numpy as np

from ..core import Camera, Cameras
from ..errors import FormatError
from .atomic import atomic_write_text
from .common import reading

#: Parameter count and (fx, fy, cx, cy, k1, k2, p1, p2, k3) from the parameters, per model.
_MODELS = {
    "SIMPLE_PINHOLE": (3, lambda p: (p[0], p[0], p[1], p[2], 0, 0, 0, 0, 0)),
    "PINHOLE": (4, lambda p: (p[0], p[1], p[2], p[3], 0, 0, 0, 0, 0)),
    "SIMPLE_RADIAL": (4, lambda p: (p[0], p[0], p[1], p[2], p[3], 0, 0, 0, 0)),
    "RADIAL": (5, lambda p: (p[0], p[0], p[1], p[2], p[3], p[4], 0, 0, 0)),
    "OPENCV": (8, lambda p: (*p[:8], 0)),
    "FULL_OPENCV": (12, lambda p: (*p[:8], p[8])),
}


def read_colmap(cameras_txt: str | os.PathLike, images_txt: str | os.PathLike) -> Cameras:
    """Read COLMAP's ``cameras.txt`` and ``images.txt`` (pass the two files, or the model directory twice)."""
    cameras_txt, images_txt = Path(cameras_txt), Path(images_txt)
    if cameras_txt.is_dir():
        cameras_txt = cameras_txt / "cameras.txt"
    if images_txt.is_dir():
        images_txt = images_txt / "images.txt"
    intrinsics = _read_cameras_txt(cameras_txt)
    cams = []
    with reading(images_txt, "COLMAP images.txt"):
        for line_no, fields in _image_lines(images_txt):
            if len(fields) < 10:
                raise FormatError(f"{images_txt}: line {line_no}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got {' '.join(fields)!r:.80}")
            q, t, cam_id, name = np.array(fields[1:5], float), np.array(fields[5:8], float), fields[8], " ".join(fields[9:])
            if cam_id not in intrinsics:
                raise FormatError(f"{images_txt}: line {line_no}: CAMERA_ID {cam_id} is not in {cameras_txt}")
            width, height, K, dist = intrinsics[cam_id]
            try:  # the intrinsics come from cameras.txt: a bad K there shows only here, so both files are named
                cams.append(Camera(_camera_name(name), width, height, K, _quaternion_matrix(q / np.linalg.norm(q)), t, dist))
            except FormatError as exc:
                raise FormatError(f"{images_txt}: line {line_no}: camera {cam_id} (intrinsics from {cameras_txt}): {exc}") from exc
    if not cams:
        raise FormatError(f"{images_txt}: no images: every camera of the studio needs one image line")
    return Cameras(tuple(cams))


def write_colmap(cameras: Cameras, directory: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``DIRECTORY/cameras.txt`` and ``DIRECTORY/images.txt`` (one camera and one image per camera)."""
    from scipy.spatial.transform import Rotation

    cam_lines = ["# Camera list: CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"]
    img_lines = ["# Image list: IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME / POINTS2D[] as (X, Y, POINT3D_ID)\n"]
    for i, cam in enumerate(cameras, start=1):
        K = cam.K
        if abs(K[0, 1]) > 1e-12:
            raise FormatError(f"camera {cam.name!r}: COLMAP's models have no skew, but K[0, 1] = {K[0, 1]}")
        d = cam.dist if cam.dist is not None else np.zeros(5)
        params = [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5]
        model = "PINHOLE" if not np.any(d) else ("OPENCV" if d[4] == 0 else "FULL_OPENCV")
        params += [] if model == "PINHOLE" else list(d[:4]) + ([] if model == "OPENCV" else [d[4], 0, 0, 0])
        cam_lines.append(f"{i} {model} {cam.width} {cam.height} " + " ".join(repr(float(p)) for p in params) + "\n")
        x, y, z, w = Rotation.from_matrix(cam.R).as_quat()
        pose = " ".join(repr(float(v)) for v in (w, x, y, z, *cam.t))
        img_lines.append(f"{i} {pose} {i} {cam.name}.png\n\n")
    directory = Path(directory)
    return (atomic_write_text(directory / "cameras.txt", "".join(cam_lines)),
            atomic_write_text(directory / "images.txt", "".join(img_lines)))


def _read_cameras_txt(path: Path) -> dict[str, tuple[int, int, np.ndarray, np.ndarray | None]]:
    out = {}
    with reading(path, "COLMAP cameras.txt"):
        for line_no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            fields = line.split()
            if not fields or fields[0].startswith("#"):
                continue
            if len(fields) < 4 or fields[1] not in _MODELS:
                raise FormatError(f"{path}: line {line_no}: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS with MODEL one of "
                                  f"{list(_MODELS)}, got {line.strip()!r:.80}")
            count, convert = _MODELS[fields[1]]
            params = [float(v) for v in fields[4:]]
            if len(params) != count:
                raise FormatError(f"{path}: line {line_no}: a {fields[1]} camera has {count} parameters, got {len(params)}")
            if fields[1] == "FULL_OPENCV" and any(params[9:]):
                raise FormatError(f"{path}: line {line_no}: FULL_OPENCV's rational terms k4 k5 k6 must be 0 (OpenCV's k1 k2 p1 p2 k3 model)")
            fx, fy, cx, cy, *dist = convert(params)
            K = np.array([[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1.0]])
            out[fields[0]] = (int(fields[2]), int(fields[3]), K, np.array(dist, float) if any(dist) else None)
    return out


def _image_lines(path: Path):
    """(line number, fields) of each image line; the POINTS2D line after each (maybe empty) is skipped."""
    lines = [(n, line) for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
             if not line.startswith("#")]
    i = 0
    while i < len(lines):
        line_no, line = lines[i]
        if not line.strip():  # a stray blank line between entries
            i += 1
            continue
        yield line_no, line.split()
        i += 2


def _camera_name(image_name: str) -> str:
    p = PurePosixPath(image_name.replace("\\", "/"))
    return p.parent.name if p.parent.name else p.stem


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
