"""Axis-direction searches for one cylinder with a fixed joint (paper eqs. 3, 4, 8-10).

``grid_search`` is the paper's: every direction of a (theta, delta) grid within
+-delta_eps of the initial direction v_t. ``pattern_search`` is ours: a ring of
directions around the current best, the ring shrinking when nothing better is
found; it starts wide, so it still finds the limb when v_t is far off, and
needs far fewer scores than the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cylinders import VoxelCloud
from .kinematics import cone_directions, ring_directions, unit


@dataclass(frozen=True)
class Score:
    """How to score a cylinder: plain voxel count (paper eq. 2) or our variants."""

    exclusive: bool = False  # count only voxels no fitted part explains yet
    shell: float = 0.0  # weight of the voxels in the ring around the cylinder, subtracted

    def __call__(self, cloud: VoxelCloud, start: np.ndarray, dirs: np.ndarray, length: float, radius: float) -> np.ndarray:
        return cloud.scores(start, dirs, length, radius, exclusive=self.exclusive, shell=self.shell)

    def around(self, cloud: VoxelCloud, start: np.ndarray, length: float, radius: float):
        return cloud.around(start, length, radius, exclusive=self.exclusive, shell=self.shell)


def grid_search(cloud: VoxelCloud, score: Score, start: np.ndarray, v_t: np.ndarray, length: float, radius: float,
                half_angle: float, step: float) -> tuple[np.ndarray, float]:
    """The best direction on the paper's grid around ``v_t`` (angles in radians); (direction, score)."""
    dirs = cone_directions(v_t, half_angle, step)
    s = score(cloud, start, dirs, length, radius)
    k = int(np.argmax(s))
    return dirs[k], float(s[k])


def pattern_search(cloud: VoxelCloud, score: Score, start: np.ndarray, v_t: np.ndarray, length: float, radius: float,
                   first_step: float, last_step: float, ring: int = 8, max_iter: int = 40,
                   limit: tuple[np.ndarray, float] | None = None) -> tuple[np.ndarray, float]:
    """Hill-climb on the sphere of directions from ``v_t``: a ring of ``ring`` directions at the current step.

    ``limit`` = (axis, max angle): directions further than max angle from axis are not taken.
    Returns (direction, score).
    """
    near = score.around(cloud, start, length, radius)
    best = unit(v_t)
    best_s = float(near.scores(best[None])[0])
    step = first_step
    for _ in range(max_iter):
        cand = ring_directions(best, step, ring)[1:]
        if limit is not None:
            cand = cand[cand @ unit(limit[0]) >= np.cos(limit[1])]
        s = near.scores(cand) if len(cand) else np.zeros(0)
        if len(s) and s.max() > best_s + 1e-9:
            k = int(np.argmax(s))
            best, best_s = cand[k], float(s[k])
        elif step * 0.5 >= last_step:
            step *= 0.5
        else:
            break
    return best, best_s


def fill(cloud: VoxelCloud, value: float, length: float, radius: float) -> float:
    """A score as a share of what a completely filled cylinder would hold."""
    return value / max(cloud.capacity(length, radius), 1e-9)
