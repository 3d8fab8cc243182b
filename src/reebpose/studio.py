"""A small analytic studio: a ring of cameras and exact silhouettes of spheres and capsules.

Used by the hull's tests and benchmark, and by the calibration and silhouette tests:
each mask pixel is True exactly where the ray through that pixel's centre (after
undoing the camera's lens distortion, when it has one) hits the shape, so the
visual hull of these masks is known without any rasterisation error of our own.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .core import Camera, Cameras, distort

#: A capsule: segment end points a, b (metres) and radius.
Capsule = tuple[np.ndarray, np.ndarray, float]


def look_at(name: str, centre, target, width: int, height: int, focal: float, up=(0.0, 0.0, 1.0), dist=None) -> Camera:
    """A camera at ``centre`` looking at ``target`` (image v axis along -up), principal point at the image centre."""
    centre, target, up = (np.asarray(v, dtype=float) for v in (centre, target, up))
    forward = (target - centre) / np.linalg.norm(target - centre)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.stack([right, down, forward])
    K = [[focal, 0.0, (width - 1) / 2.0], [0.0, focal, (height - 1) / 2.0], [0.0, 0.0, 1.0]]
    return Camera(name, width, height, K, R, -R @ centre, dist)


def ring_cameras(n: int = 8, width: int = 640, height: int = 480, radius: float = 3.5, elevation: float = 1.6,
                 target=(0.0, 0.0, 0.9), focal: float = 560.0, jitter: float = 0.0, seed: int = 0) -> Cameras:
    """``n`` cameras on a horizontal circle (z up) around ``target``; ``jitter`` randomises positions (metres)."""
    rng = np.random.default_rng(seed)
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n + 0.1
        centre = np.array([radius * np.cos(a), radius * np.sin(a), elevation]) + rng.normal(0, jitter, 3)
        cams.append(look_at(f"cam{i}", centre, target, width, height, focal * (1 + 0.02 * rng.normal() * (jitter > 0))))
    return Cameras(tuple(cams))


def undistort_normalised(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray, iterations: int = 40):
    """Invert ``core.distort`` by Newton's method (to ~1e-14 for the distortions of real lenses)."""
    x, y = np.array(xd, dtype=float), np.array(yd, dtype=float)
    h = 1e-7
    for _ in range(iterations):
        fx, fy = distort(x, y, dist)
        rx, ry = fx - xd, fy - yd
        ax, ay = distort(x + h, y, dist)
        bx, by = distort(x, y + h, dist)
        j11, j21, j12, j22 = (ax - fx) / h, (ay - fy) / h, (bx - fx) / h, (by - fy) / h
        det = j11 * j22 - j12 * j21
        x, y = x - (j22 * rx - j12 * ry) / det, y - (j11 * ry - j21 * rx) / det
    return x, y


def pixel_rays(camera: Camera) -> np.ndarray:
    """(H, W, 3) unit world directions of the rays through every pixel centre."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(float)
    K = camera.K
    y = (v - K[1, 2]) / K[1, 1]
    x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0]
    if camera.dist is not None:
        x, y = undistort_normalised(x, y, camera.dist)
    d = np.stack([x, y, np.ones_like(x)], axis=-1) @ camera.R
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def render_capsules(camera: Camera, capsules: Sequence[Capsule]) -> np.ndarray:
    """(H, W) bool: pixels whose centre ray meets any capsule (the exact silhouette)."""
    d = pixel_rays(camera).reshape(-1, 3)
    origin = camera.centre
    hit = np.zeros(len(d), dtype=bool)
    for a, b, r in capsules:
        a, b = np.asarray(a, float), np.asarray(b, float)
        hit |= _ray_segment_distance(origin, d, a, b) <= r
    return hit.reshape(camera.height, camera.width)


def _ray_segment_distance(origin: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) distance between the lines through ``origin`` along unit ``d`` (N, 3) and the segment [a, b]."""
    w0 = a - origin
    e = b - a
    w_perp = w0[None] - (d @ w0)[:, None] * d
    e_perp = e[None] - (d @ e)[:, None] * d
    ee = np.einsum("ij,ij->i", e_perp, e_perp)
    s = np.where(ee > 1e-15, -np.einsum("ij,ij->i", w_perp, e_perp) / np.maximum(ee, 1e-15), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = w_perp + s[:, None] * e_perp
    dist = np.linalg.norm(closest, axis=1)
    behind = (d @ w0) + s * (d @ e) < 0  # the closest point is behind the camera: no hit
    return np.where(behind, np.inf, dist)


def capsule_person(arm_raise: float = 0.3, stride: float = 0.15, turn: float = 0.0) -> list[Capsule]:
    """A standing person of about 1.75 m as 11 capsules (torso, head, arms, legs), feet on z = 0.

    ``arm_raise`` lifts the arms from the sides (radians), ``stride`` swings the legs (radians),
    ``turn`` rotates the whole body about z (radians).
    """
    c, s = np.cos(turn), np.sin(turn)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    parts: list[tuple[list[float], list[float], float]] = [
        ([0, 0, 0.95], [0, 0, 1.35], 0.14),  # torso
        ([0, 0, 1.35], [0, 0, 1.48], 0.06),  # neck
        ([0, 0, 1.58], [0, 0, 1.64], 0.10),  # head
    ]
    for side in (-1, 1):
        sh = np.array([0, side * 0.20, 1.40])
        arm = np.array([0, side * np.sin(arm_raise), -np.cos(arm_raise)])
        parts += [(sh, sh + 0.30 * arm, 0.045), (sh + 0.30 * arm, sh + 0.56 * arm, 0.037)]
        hip = np.array([0, side * 0.10, 0.92])
        leg = np.array([side * np.sin(stride), 0, -np.cos(stride)])
        parts += [(hip, hip + 0.43 * leg, 0.07), (hip + 0.43 * leg, hip + 0.84 * leg, 0.05)]
    return [(rot @ np.asarray(a, float), rot @ np.asarray(b, float), r) for a, b, r in parts]
