"""The paper's baseline: the cylinder model fitted from the voxels alone (section 4.2, ref. 1).

Each frame starts from the previous frame's pose; the first from a standard
pose (arms and legs down) placed on the data: root at the voxels' centroid,
spine along the given up axis or the voxels' long axis. Every part's axis is
then searched within +-``baseline_half_angle_deg`` of where it was, in tree
order, for the most voxels inside (eq. 2). No skeleton graph: errors pile up
from frame to frame, which is what the paper's Fig. 11 shows.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator

import numpy as np

from .body import BodyModel
from .config import FitParams
from .core import Pose, Voxels
from .cylinders import VoxelCloud, cylinder_mask
from .facing import facing_is_swapped, lateral_from_torso
from .fit import pose_of
from .kinematics import PoseState, frame_from, rotation_between, state_from_pose, unit
from .search import Score, grid_search

#: Tree order from the waist.
ORDER: tuple[int, ...] = (1, 0, 2, 3, 4, 5, 6, 7, 8, 9, 10)


def _long_axis(cloud: VoxelCloud, centre: np.ndarray, up: np.ndarray | None) -> np.ndarray:
    if up is not None:
        return unit(up)
    p = cloud.points - centre
    cov = (cloud.weights[:, None, None] * p[:, :, None] * p[:, None, :]).sum(0)
    axis = np.linalg.eigh(cov)[1][:, 2]
    # the torso is heavier than the legs: more voxels near the axis on the upper side
    t = p @ axis
    near = np.linalg.norm(p - t[:, None] * axis, axis=1) < 0.12
    upper = cloud.weights[near & (t > 0.15)].sum()
    lower = cloud.weights[near & (t < -0.15)].sum()
    return axis if upper >= lower else -axis


def standard_pose(cloud: VoxelCloud, body: BodyModel, up: np.ndarray | None = None) -> PoseState:
    """Arms and legs down, placed on the data (centroid, long axis, torso's wide axis as lateral)."""
    centre = (cloud.weights[:, None] * cloud.points).sum(0) / cloud.total
    z = _long_axis(cloud, centre, up)
    # the waist stands one leg (and a foot's height) above the lowest voxel
    sole = float(((cloud.points - centre) @ z).min())
    legs = body.lengths[7] + body.lengths[8]
    root = centre + (sole + legs * 1.095) * z
    lateral = lateral_from_torso(cloud, root, z, body.lengths[1], body.radii[1])
    state = PoseState(body, root, frame_from(z, lateral))
    state.dirs[1] = state.dirs[2] = z
    x = state.R[:, 0]
    for i, side in ((3, -1), (4, -1), (5, 1), (6, 1)):
        state.dirs[i] = unit(-z + 0.45 * side * x)  # an A-pose: arms start clear of the torso
    state.dirs[[7, 8, 9, 10]] = -z
    return state


def _recentre(cloud: VoxelCloud, state: PoseState) -> None:
    """Move the root across the spine onto the centre of the voxels around the torso's axis."""
    b = state.body
    for _ in range(3):
        start, end = state.root, state.end(1)
        idx = cloud.near((start + end) / 2, np.hypot(b.lengths[1] / 2, 1.3 * b.radii[1]))
        keep = idx[cylinder_mask(cloud.points[idx], start, end, 1.3 * b.radii[1])]
        if keep.size == 0:
            return
        axis = unit(end - start)
        c = (cloud.weights[keep, None] * cloud.points[keep]).sum(0) / cloud.weights[keep].sum() - start
        state.root = state.root + (c - (c @ axis) * axis)


def fit_state_from_previous(cloud: VoxelCloud, body: BodyModel, previous: PoseState | None, params: FitParams,
                            up: np.ndarray | None = None) -> tuple[PoseState, dict]:
    state = standard_pose(cloud, body, up) if previous is None else previous.copy()
    _recentre(cloud, state)
    half, step = np.radians(params.baseline_half_angle_deg), np.radians(2 * params.search_step_deg)
    score = Score()
    for i in ORDER:
        if i == 0:
            d, _ = grid_search(cloud, score, state.root, state.dirs[0], body.lengths[0], body.radii[0], half, step)
            state.set_root_rotation(rotation_between(state.R[:, 2], -d) @ state.R)
            continue
        d, _ = grid_search(cloud, score, state.start(i), state.dirs[i], body.lengths[i], body.radii[i], half, step)
        state.dirs[i] = d
    if previous is None and facing_is_swapped(cloud, state):
        state.swap_sides()
    return state, {"failed_parts": [], "started_from": "standard pose" if previous is None else "previous frame"}


def fit_from_previous(voxels: Voxels, body: BodyModel, previous: Pose | None, params: FitParams = FitParams(),
                      up: np.ndarray | None = None) -> Pose:
    """One baseline frame: start from ``previous`` (or the standard pose when None) and refine on ``voxels``."""
    voxels.require_nonempty("baseline fit")
    t0 = time.perf_counter()
    cloud = VoxelCloud(voxels, params.cell)
    prev = None if previous is None else state_from_pose(body, previous)
    state, info = fit_state_from_previous(cloud, body, prev, params, up)
    seconds = time.perf_counter() - t0
    return pose_of(state, voxels, cloud, {"status": "ok", "method": "baseline", "fit_seconds": seconds, **info})


def track(frames: Iterable[Voxels], body: BodyModel, params: FitParams = FitParams(),
          up: np.ndarray | None = None) -> Iterator[Pose]:
    """The baseline over a sequence, each frame from the one before (the first from the standard pose)."""
    previous = None
    for voxels in frames:
        previous = fit_from_previous(voxels, body, previous, params, up)
        yield previous
