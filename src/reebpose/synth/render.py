"""Silhouettes of a mesh seen by calibrated cameras: triangle rasterisation in numpy.

No depth buffer is needed: a silhouette is the union of the projected
triangles. Triangles are grouped by the size of their pixel bounding box and
tested against every pixel centre of their box at once (edge functions).
"""

from __future__ import annotations

import numpy as np

from ..core import Camera, Cameras, Mesh

_CHUNK = 2_000_000  # pixel tests per numpy batch: bounds the memory, about 50 MB


def render_silhouettes(mesh: Mesh, cameras: Cameras, conservative: bool = True) -> list[np.ndarray]:
    """One (H, W) bool mask per camera, in camera order (see :func:`render_silhouette`)."""
    outward = _outward(mesh)
    return [render_silhouette(mesh, cam, conservative, outward) for cam in cameras]


def render_silhouette(mesh: Mesh, camera: Camera, conservative: bool = True, outward: bool | None = None) -> np.ndarray:
    """The (H, W) bool mask of the pixels that see the mesh.

    Parameters
    ----------
    conservative : True: a pixel is set when the mesh covers any part of its
        square (as matting keeps partly covered edge pixels); False: only when
        its centre is covered. Pixel centres are at integer coordinates.
    outward : whether the faces wind counter-clockwise seen from outside (computed when None).
    """
    uv, in_front = camera.project(mesh.vertices)
    faces = mesh.faces[np.all(in_front[mesh.faces], axis=1)]
    tri = uv[faces]
    # A closed surface's silhouette is the union of its faces turned to the camera (the first hit
    # of every ray is one): half the work. Outward faces turned to the camera run clockwise in
    # the image (v down); a mesh wound the other way keeps its counter-clockwise faces instead.
    turned = _cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) <= 0
    if not (_outward(mesh) if outward is None else outward):
        turned = ~turned
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    for _, px, py in triangle_pixels(tri[turned], camera.width, camera.height, 0.5 if conservative else 0.0):
        mask[py, px] = True
    return mask


def _outward(mesh: Mesh) -> bool:
    """True when the faces wind counter-clockwise seen from outside (positive signed volume)."""
    v = mesh.vertices[mesh.faces]
    return bool(np.einsum("ij,ij->", v[:, 0], np.cross(v[:, 1], v[:, 2])) >= 0)


def triangle_pixels(tri: np.ndarray, width: int, height: int, pad: float = 0.0):
    """The integer grid points inside 2-D triangles, in batches.

    Parameters
    ----------
    tri : (T, 3, 2) triangle corners in grid units (either winding).
    width, height : the grid is 0..width-1 by 0..height-1.
    pad : dilate each triangle by a box of this half-size (0.5: any overlap with the pixel's square).

    Yields
    ------
    (t, x, y) : int arrays of equal length: triangle index and the grid point inside it.
    """
    lo = np.maximum(np.floor(tri.min(axis=1) - pad).astype(int), 0)
    hi = np.minimum(np.ceil(tri.max(axis=1) + pad).astype(int), [width - 1, height - 1])
    live = np.flatnonzero(np.all(hi >= lo, axis=1))
    size = np.max(hi[live] - lo[live] + 1, axis=1)
    bucket = np.ceil(np.log2(np.maximum(size, 1))).astype(int)
    for b in np.unique(bucket):
        sel = live[bucket == b]
        s = 2 ** int(b)
        step = max(1, _CHUNK // (s * s))
        for k in range(0, len(sel), step):
            part = sel[k:k + step]
            t, x, y = _box_hits(tri[part], lo[part], s, pad)
            ok = (x < width) & (y < height)
            yield part[t[ok]], x[ok], y[ok]


def _box_hits(tri: np.ndarray, lo: np.ndarray, s: int, pad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points of an s x s box from ``lo`` inside each triangle (dilated by ``pad``).

    Each edge function is affine in the grid offset (gx, gy): e = e0 + A gx + B gy,
    so a box costs two multiply-adds per point and edge.
    """
    gy, gx = (g.ravel().astype(float)[None] for g in np.mgrid[0:s, 0:s])  # float64: the winding numbers need exact ties
    area = _cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    sign = np.where(area >= 0, 1.0, -1.0)  # either winding: the interior is where all edges agree
    inside = None
    for i in range(3):
        a, b = tri[:, i], tri[:, (i + 1) % 3]
        ex, ey = sign * (b[:, 0] - a[:, 0]), sign * (b[:, 1] - a[:, 1])
        # e(p) = ex (py - ay) - ey (px - ax), at p = lo + (gx, gy); the pad widens it by pad (|ex| + |ey|)
        e0 = ex * (lo[:, 1] - a[:, 1]) - ey * (lo[:, 0] - a[:, 0]) + pad * (np.abs(ex) + np.abs(ey)) + 1e-9
        e = e0[:, None] + ex[:, None] * gy - ey[:, None] * gx
        inside = e >= 0 if inside is None else inside & (e >= 0)
    t, k = np.nonzero(inside)
    return t, lo[t, 0] + gx[0, k].astype(int), lo[t, 1] + gy[0, k].astype(int)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
