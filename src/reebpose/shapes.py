"""Analytic voxel shapes with known skeletons: capsules, stars, tori, a stick figure.

They give the surface, geodesic and Reeb-graph steps answers known in
advance (a capsule has two tips, a torus one loop, ...), and a stand-in
body for the benchmarks when no rendered sequence is at hand.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .core import Voxels


def _grid_points(lo: np.ndarray, hi: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """(N, 3) voxel centres covering [lo, hi], their origin and the grid shape."""
    shape = tuple(int(s) for s in np.ceil((hi - lo) / spacing).astype(int) + 1)
    axes = [lo[a] + spacing * np.arange(shape[a]) for a in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return pts, lo, shape


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) distance from each point to the segment a-b."""
    ab = b - a
    t = np.clip((points - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def capsules(segments: Sequence[tuple[Sequence[float], Sequence[float]]], radii: Sequence[float] | float,
             spacing: float, margin: float = 0.05) -> Voxels:
    """The union of capsules (segment a-b swept by a ball), voxelised.

    Parameters
    ----------
    segments : K pairs of (3,) end points, metres.
    radii : K radii (or one for all), metres.
    spacing : voxel size, metres.
    margin : empty space kept around the shape, metres.
    """
    segs = np.asarray(segments, dtype=float).reshape(-1, 2, 3)
    r = np.broadcast_to(np.asarray(radii, dtype=float), (len(segs),))
    lo = (segs.min(axis=(0, 1)) - r.max() - margin)
    hi = (segs.max(axis=(0, 1)) + r.max() + margin)
    pts, origin, shape = _grid_points(lo, hi, spacing)
    inside = np.zeros(len(pts), dtype=bool)
    for (a, b), radius in zip(segs, r):
        inside |= _segment_distance(pts, a, b) <= radius
    return Voxels(inside.reshape(shape), origin, spacing)


def capsule(length: float = 1.0, radius: float = 0.1, spacing: float = 0.02) -> Voxels:
    """One capsule along x, centred on the origin: two tips at x = +-(length/2 + radius)."""
    half = length / 2
    return capsules([((-half, 0, 0), (half, 0, 0))], radius, spacing)


def star(arms: int = 5, length: float = 0.5, radius: float = 0.06, spacing: float = 0.02) -> Voxels:
    """``arms`` capsules from the origin, evenly spread in the xy plane; tips at distance length + radius."""
    angles = 2 * np.pi * np.arange(arms) / arms
    ends = np.stack([np.cos(angles), np.sin(angles), np.zeros(arms)], axis=1) * length
    return capsules([((0, 0, 0), tuple(e)) for e in ends], radius, spacing)


def star_tips(arms: int = 5, length: float = 0.5, radius: float = 0.06) -> np.ndarray:
    """(arms, 3) the tips of :func:`star`."""
    angles = 2 * np.pi * np.arange(arms) / arms
    return np.stack([np.cos(angles), np.sin(angles), np.zeros(arms)], axis=1) * (length + radius)


def torus(major: float = 0.3, minor: float = 0.08, spacing: float = 0.02, margin: float = 0.05) -> Voxels:
    """A solid torus around z: ring radius ``major``, tube radius ``minor``, metres."""
    ext = major + minor + margin
    pts, origin, shape = _grid_points(np.array([-ext, -ext, -minor - margin]), np.array([ext, ext, minor + margin]), spacing)
    ring = np.hypot(pts[:, 0], pts[:, 1]) - major
    return Voxels((ring**2 + pts[:, 2] ** 2 <= minor**2).reshape(shape), origin, spacing)


#: A 1.75 m stick figure (z up, facing -y): named points of its capsules.
_FIGURE = {
    "pelvis": (0.0, 0.0, 0.95), "neck": (0.0, 0.0, 1.45), "head": (0.0, 0.0, 1.62),
    "l_hip": (0.1, 0.0, 0.9), "r_hip": (-0.1, 0.0, 0.9),
    "l_ankle": (0.12, 0.0, 0.1), "r_ankle": (-0.12, 0.0, 0.1),
    "l_shoulder": (0.15, 0.0, 1.4), "r_shoulder": (-0.15, 0.0, 1.4),
}


def stick_figure(spacing: float = 0.02, hands_on_hips: bool = False) -> tuple[Voxels, dict[str, np.ndarray]]:
    """A crude person of capsules (z up) and its named points, including the five tips.

    With ``hands_on_hips`` the elbows bend out and both hands rest on the hips,
    closing two loops (arm + flank) as in the paper's section 2.1.2.
    """
    p = {k: np.array(v) for k, v in _FIGURE.items()}
    for side, s in (("l", 1.0), ("r", -1.0)):
        if hands_on_hips:
            p[f"{side}_elbow"] = p[f"{side}_shoulder"] + (s * 0.2, 0.0, -0.2)
            p[f"{side}_hand"] = np.array([s * 0.155, 0.0, 0.98])  # 1.5 cm into the trunk
        else:
            p[f"{side}_elbow"] = p[f"{side}_shoulder"] + (s * 0.25, 0.0, -0.12)
            p[f"{side}_hand"] = p[f"{side}_elbow"] + (s * 0.25, 0.0, -0.12)
    bones = [("pelvis", "neck", 0.13), ("neck", "head", 0.1)]
    for side in "lr":
        bones += [(f"{side}_hip", f"{side}_ankle", 0.065), (f"{side}_shoulder", f"{side}_elbow", 0.045),
                  (f"{side}_elbow", f"{side}_hand", 0.04)]
    vox = capsules([(p[a], p[b]) for a, b, _ in bones], [r for *_, r in bones], spacing)
    tips = {"head_tip": p["head"] + (0, 0, 0.1)}
    for side, name in (("l", "left"), ("r", "right")):
        direction = p[f"{side}_hand"] - p[f"{side}_elbow"]
        tips[f"{name}_hand_tip"] = p[f"{side}_hand"] + 0.04 * direction / np.linalg.norm(direction)
        tips[f"{name}_foot_tip"] = p[f"{side}_ankle"] - (0, 0, 0.065)
    return vox, {**p, **tips}
