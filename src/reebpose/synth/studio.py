"""A virtual multi-camera studio: pinhole cameras on a ring around the capture volume."""

from __future__ import annotations

import numpy as np

from ..core import Cameras
from ..errors import InputError
from ..studio import look_at


def camera_ring(
    bounds: np.ndarray, n: int = 8, width: int = 640, height: int = 480,
    clearance: float = 2.5, camera_height: float = 2.0, margin_px: float = 12.0,
) -> Cameras:
    """``n`` cameras evenly on a horizontal ring around ``bounds``, all looking at its centre.

    Parameters
    ----------
    bounds : (2, 3) min and max corners of the capture volume, metres.
    clearance : metres from the volume's horizontal half-diagonal to the ring.
    camera_height : metres above the floor (z = 0).
    margin_px : the whole volume projects at least this far inside every image.

    All cameras share one focal length, the largest that keeps the volume in view.
    """
    if n < 1:
        raise InputError(f"the studio needs at least one camera, got {n}")
    b = np.asarray(bounds, float)
    target = b.mean(axis=0)
    radius = 0.5 * np.linalg.norm(b[1, :2] - b[0, :2]) + clearance
    angles = 2 * np.pi * np.arange(n) / n
    centres = np.stack([target[0] + radius * np.cos(angles), target[1] + radius * np.sin(angles),
                        np.full(n, camera_height)], axis=1)
    cams = [look_at(f"cam{i}", c, target, width, height, 1.0) for i, c in enumerate(centres)]
    corners = np.array(np.meshgrid(*b.T, indexing="ij")).reshape(3, -1).T
    extent = 0.0
    for cam in cams:
        pc = cam.to_camera(corners)
        if np.any(pc[:, 2] <= 0.05):
            raise InputError(f"camera {cam.name} at {np.round(cam.centre, 2)} is inside the capture volume; raise the clearance")
        xy = np.abs(pc[:, :2] / pc[:, 2:])
        extent = max(extent, np.max(xy[:, 0]) / (width / 2 - margin_px), np.max(xy[:, 1]) / (height / 2 - margin_px))
    focal = 1.0 / extent
    return Cameras(tuple(look_at(c.name, c.centre, target, width, height, focal) for c in cams))
