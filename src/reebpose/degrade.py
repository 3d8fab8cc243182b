"""Degradations of clean studio data: what real captures do to silhouettes and calibrations.

Pure functions on masks, cameras and meshes (``reebpose.synth.degraded`` applies them to a
sequence directory). Every random choice comes from the ``numpy.random.Generator`` given,
so a degradation is repeatable.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .core import Camera, Cameras, Mesh


def spread_cameras(cameras: Cameras, count: int) -> list[int]:
    """Indices of ``count`` cameras spread evenly round the rig (every other one of 8 for 4)."""
    n = len(cameras)
    if not 0 < count <= n:
        raise ValueError(f"cannot keep {count} of {n} cameras")
    return sorted({int(i) for i in np.floor(np.arange(count) * n / count)})


def noisy_mask(mask: np.ndarray, rate: float, rng: np.random.Generator, hole_radius: int = 2) -> np.ndarray:
    """Holes in the silhouette and speckle in the background, each ``rate`` of the silhouette's area.

    Parameters
    ----------
    mask : (H, W) bool silhouette.
    rate : share of the silhouette's pixels punched out as holes (discs of ``hole_radius``
        pixels centred on silhouette pixels; discs may overlap, so the share removed is at most
        ``rate``), and the same number of background pixels switched on one by one.

    Returns
    -------
    (H, W) bool, a new mask.
    """
    mask = np.asarray(mask, dtype=bool)
    out = mask.copy()
    area = int(np.count_nonzero(mask))
    if rate <= 0 or area == 0:
        return out
    disc = _disc(hole_radius)
    inside = np.flatnonzero(mask.ravel())
    holes = rng.choice(inside, size=max(1, int(round(rate * area / disc.sum()))), replace=True)
    dy, dx = np.nonzero(disc)
    rows = (holes[:, None] // mask.shape[1] + dy[None] - hole_radius).ravel()
    cols = (holes[:, None] % mask.shape[1] + dx[None] - hole_radius).ravel()
    ok = (rows >= 0) & (rows < mask.shape[0]) & (cols >= 0) & (cols < mask.shape[1])
    out[rows[ok], cols[ok]] = False
    outside = np.flatnonzero(~mask.ravel())
    specks = rng.choice(outside, size=min(len(outside), int(round(rate * area))), replace=False)
    out.ravel()[specks] = True
    return out


def _disc(radius: int) -> np.ndarray:
    r = max(0, int(radius))
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    return x * x + y * y <= r * r + r  # r = 1: a plus sign; r = 2: a 13-pixel disc


def perturb_camera(camera: Camera, angle_deg: float, offset_m: float, rng: np.random.Generator) -> Camera:
    """The camera with its orientation turned ``angle_deg`` about a random axis and its centre
    moved ``offset_m`` metres in a random direction (a slightly wrong calibration)."""
    axis, shift = _unit(rng), _unit(rng) * offset_m
    R = _rotation(axis, np.radians(angle_deg)) @ camera.R
    centre = camera.centre + shift
    return Camera(camera.name, camera.width, camera.height, camera.K, R, -R @ centre, camera.dist)


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` radians about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def perturb_cameras(cameras: Cameras, angle_deg: float, offset_m: float, which: int,
                    rng: np.random.Generator) -> Cameras:
    """``cameras`` with camera ``which`` perturbed (``-1``: every camera, each its own way)."""
    pick = range(len(cameras)) if which < 0 else [which]
    cams = list(cameras)
    for i in pick:
        cams[i] = perturb_camera(cams[i], angle_deg, offset_m, rng)
    return Cameras(tuple(cams))


def ball_mesh(centre: Sequence[float], radius: float, subdivisions: int = 3) -> Mesh:
    """A closed sphere of ``radius`` metres at ``centre`` (an icosphere, faces wound outward)."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return Mesh(np.asarray(sphere.vertices) + np.asarray(centre, dtype=float), np.asarray(sphere.faces))


def moved(mesh: Mesh, shift: Sequence[float]) -> Mesh:
    """``mesh`` translated by ``shift`` metres."""
    return Mesh(mesh.vertices + np.asarray(shift, dtype=float), mesh.faces)


def add_object(masks: Sequence[np.ndarray], cameras: Cameras, mesh: Mesh) -> list[np.ndarray]:
    """The silhouettes with ``mesh`` in the volume too: each camera's mask OR the mesh's silhouette.

    No occlusion is modelled, as in the silhouettes of a real studio: whatever is in front
    of the background is foreground.
    """
    from .synth.render import render_silhouettes

    return [np.asarray(m, dtype=bool) | extra for m, extra in zip(masks, render_silhouettes(mesh, cameras))]
