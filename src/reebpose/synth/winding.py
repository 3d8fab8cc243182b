"""Winding numbers of a closed mesh on a voxel grid, by vertical ray crossings.

Each column of voxel centres is a ray going up; every triangle it crosses
adds +1 (entering, normal pointing down) or -1 (leaving). The running sum is
the winding number at each voxel centre: 1 inside the body, 0 outside, and
2 or more where two parts of the body overlap (a self-intersection, e.g.
thighs pushed into each other). Exact for any closed, consistently outward
oriented surface, in one pass over the triangles.
"""

from __future__ import annotations

import numpy as np

from ..core import Grid, Mesh
from .render import triangle_pixels

_JITTER = np.array([1.3e-6, 0.7e-6])  # grid units: keeps rays off shared edges and vertices (no double counts)


def winding_numbers(mesh: Mesh, grid: Grid) -> np.ndarray:
    """(X, Y, Z) int16 winding number of ``mesh`` at every voxel centre of ``grid``."""
    v = (mesh.vertices - grid.origin) / grid.spacing  # grid units: voxel centres at integers
    tri = v[mesh.faces]
    nx, ny, nz = grid.shape
    delta = np.zeros((nx, ny, nz + 1), dtype=np.int16)
    for t, x, y in triangle_pixels(tri[:, :, :2] - _JITTER, nx, ny):
        z = _height(tri[t], x + _JITTER[0], y + _JITTER[1])
        d = tri[t, 1, :2] - tri[t, 0, :2], tri[t, 2, :2] - tri[t, 0, :2]
        step = np.where(d[0][:, 0] * d[1][:, 1] - d[0][:, 1] * d[1][:, 0] > 0, -1, 1).astype(np.int16)  # normal up: leaving
        k = np.clip(np.ceil(z).astype(int), 0, nz)
        np.add.at(delta, (x, y, k), step)
    return np.cumsum(delta, axis=2, dtype=np.int16)[:, :, :nz]


def _height(tri: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """z of the planes of triangles (T, 3, 3) above the points (x, y)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    det = np.where(np.abs(det) > 1e-12, det, 1e-12)
    wb = ((x - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (y - a[:, 1])) / det
    wc = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
    return a[:, 2] + wb * (b[:, 2] - a[:, 2]) + wc * (c[:, 2] - a[:, 2])
