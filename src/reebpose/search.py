"""Axis-direction searches for one cylinder with a fixed joint (paper eqs. 3, 4, 8-10).

``grid_search`` is the paper's: every direction of a (theta, delta) grid within
+-delta_eps of the initial direction v_t. ``pattern_search`` is ours: a ring of
directions around the current best, the ring shrinking when nothing better is
found; it starts wide, so it still finds the limb when v_t is far off, and
needs far fewer scores than the grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import fit_kernels
from .cylinders import VoxelCloud
from .kinematics import circle, cone_directions, unit


@dataclass(frozen=True)
class Score:
    """How to score a cylinder: plain voxel count (paper eq. 2) or our variants."""

    exclusive: bool = False  # count only voxels no fitted part explains yet
    shell: float = 0.0  # weight of the voxels in the ring around the cylinder, subtracted
    edge: float = 0.0  # m: > 0, the radius soft by this much each way (cylinders.Around)

    def __call__(self, cloud: VoxelCloud, start: np.ndarray, dirs: np.ndarray, length: float, radius: float) -> np.ndarray:
        return cloud.scores(start, dirs, length, radius, exclusive=self.exclusive, shell=self.shell, edge=self.edge)

    def around(self, cloud: VoxelCloud, start: np.ndarray, length: float, radius: float):
        return cloud.around(start, length, radius, exclusive=self.exclusive, shell=self.shell, edge=self.edge)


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
    cos_steps, sin_steps, steps = _steps(float(first_step), float(last_step))
    ring_cos, ring_sin = _circle(ring)
    axis = unit(limit[0]) if limit is not None else np.zeros(3)
    cos_limit = float(np.cos(limit[1])) if limit is not None else -2.0
    best, best_s = fit_kernels.pattern_search(near.cells, near.counts, unit(v_t), near.length, near.radius, near.outer,
                                              near.shell, cos_steps, sin_steps, steps, ring_cos, ring_sin, axis,
                                              cos_limit, limit is not None, max_iter, near.lo2, near.hi2, near.span)
    return best, float(best_s)


@lru_cache(maxsize=8)
def _circle(count: int) -> tuple[np.ndarray, np.ndarray]:
    """``kinematics.circle`` as two contiguous (count,) arrays."""
    return tuple(np.ascontiguousarray(a[:, 0]) for a in circle(count))


@lru_cache(maxsize=64)
def _steps(first_step: float, last_step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ring angles a search tries (each half the last, down to ``last_step``), their cosines and sines."""
    steps = [np.float64(first_step)]
    while steps[-1] * 0.5 >= last_step:
        steps.append(steps[-1] * 0.5)
    return (np.array([np.cos(a) for a in steps]), np.array([np.sin(a) for a in steps]), np.array(steps))


def fill(cloud: VoxelCloud, value: float, length: float, radius: float) -> float:
    """A score as a share of what a completely filled cylinder would hold."""
    return value / max(cloud.capacity(length, radius), 1e-9)
