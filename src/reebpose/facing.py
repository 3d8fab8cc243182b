"""The torso's facing and the person's own left and right.

The paper's model needs no facing; ours does, because the hips and shoulders
sit beside the spine. The lateral axis comes from the torso's shape (its
cross-section is wider than deep) or, better, from a search for the shoulder
and hip lines; whether that axis points to the person's right or left comes
from the feet (toes point forward of the ankles) and the knees (a bent knee
points forward).
"""

from __future__ import annotations

import numpy as np

from .core import vector_length
from .cylinders import VoxelCloud, cylinder_mask
from .kinematics import PoseState, cross, frame_from, unit


def _perp_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = unit(axis)
    u = unit(cross(a, [0, 0, 1.0]) if abs(a[2]) < 0.9 else cross(a, [1.0, 0, 0]))
    return u, cross(a, u)


def lateral_from_torso(cloud: VoxelCloud, root: np.ndarray, chest_dir: np.ndarray, length: float, radius: float) -> np.ndarray:
    """(3,) unit lateral axis (sign arbitrary): the widest direction of the torso's cross-section."""
    end = root + length * unit(chest_dir)
    idx = cloud.near((root + end) / 2, np.hypot(length / 2, 1.6 * radius))
    p = cloud.points[idx]
    keep = cylinder_mask(p, root, end, 1.6 * radius)
    u, w = _perp_basis(chest_dir)
    q = p[keep] - root
    xy = np.stack([q @ u, q @ w], 1)
    wt = cloud.weights[idx][keep]
    if wt.sum() <= 0:
        return u
    xy = xy - (wt[:, None] * xy).sum(0) / wt.sum()
    cov = (wt[:, None, None] * xy[:, :, None] * xy[:, None, :]).sum(0)
    vals, vecs = np.linalg.eigh(cov)
    major = vecs[:, 1]
    return unit(major[0] * u + major[1] * w)


def lateral_from_girdles(cloud: VoxelCloud, state: PoseState, steps: int = 36) -> np.ndarray:
    """(3,) unit lateral axis (sign arbitrary) whose shoulder and hip lines hold the most voxels.

    Needs the chest and pelvis axes. Each candidate axis turns about the spine; the score is the
    voxels in a thin cylinder through both shoulders plus one through both hips.
    """
    b = state.body
    up = -state.dirs[0]
    u, w = _perp_basis(up)
    phi = np.arange(steps) * np.pi / steps
    total = np.zeros(steps)
    chest_up = state.chest_frame[:, 2]
    for centre, axis, half, r in (
        (state.end(1) + b.shoulder_offset[2] * chest_up, chest_up, b.shoulder_offset[0] + b.radii[3], b.radii[3]),
        (state.root + b.hip_offset[2] * up, up, b.hip_offset[0] + b.radii[7], b.radii[7]),
    ):
        cu, cw = _perp_basis(axis)
        trial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w
        trial = unit(trial - (trial @ axis)[:, None] * axis)  # the same turn, on this girdle's own plane
        idx = cloud.near(centre, np.hypot(half, r))
        p = cloud.points[idx] - centre
        t = p @ trial.T
        d2 = np.einsum("ij,ij->i", p, p)[:, None] - t * t
        total += cloud.weights[idx] @ ((np.abs(t) <= half) & (d2 <= r * r))
    k = int(np.argmax(total))
    return unit(np.cos(phi[k]) * u + np.sin(phi[k]) * w)


def forward_cue(cloud: VoxelCloud, state: PoseState, knees: float = 1.0, least: float = 0.0) -> np.ndarray:
    """(3,) a vector pointing roughly to the person's front: toes beyond the ankles, bent knees (weighted
    ``knees``); a knee counts only by how far its bend (its offset off the hip-ankle line) exceeds ``least``
    x the height: on straight legs the fitted knee's offset is the fit's scatter, not a bend."""
    b = state.body
    total = np.zeros(3)
    for thigh, shank in ((7, 8), (9, 10)):
        ankle, d = state.end(shank), state.dirs[shank]
        idx = cloud.near(ankle, 0.25 * b.height / 1.75)
        if idx.size:
            q = cloud.points[idx] - ankle
            t = q @ d
            keep = t > -0.03 * b.height / 1.75
            radial = q[keep] - t[keep, None] * d
            wt = cloud.weights[idx][keep]
            total += (wt[:, None] * radial).sum(0) / max(wt.sum(), 1.0) * 5.0
        hip, knee = state.start(thigh), state.end(thigh)
        line = unit(ankle - hip)
        off = (knee - hip) - ((knee - hip) @ line) * line
        bend = vector_length(off)
        if bend > least * b.height:
            total += off * (5.0 * knees * (1.0 - least * b.height / bend))
    return total


def lateral_from_feet(cloud: VoxelCloud, state: PoseState, knees: float = 1.0, least: float = 0.0) -> np.ndarray | None:
    """(3,) the person's right from the feet and knees (``forward_cue``), or None when they say nothing."""
    up = unit(state.end(1) - state.root)
    fwd = forward_cue(cloud, state, knees, least)
    fwd = fwd - (fwd @ up) * up
    if np.linalg.norm(fwd) < 1e-6:
        return None
    return unit(cross(fwd, up))


def facing_is_swapped(cloud: VoxelCloud, state: PoseState, knees: float = 1.0, least: float = 0.0) -> bool:
    """True if the state's 'right' is the person's left (by the forward cue, its knees weighted ``knees``
    beyond a bend of ``least`` x the height)."""
    right = lateral_from_feet(cloud, state, knees, least)
    return right is not None and bool(right @ state.R[:, 0] < 0)


def lateral_from_limbs(cloud: VoxelCloud, state: PoseState, exclusive: bool = True, steps: int = 18) -> np.ndarray:
    """(3,) unit lateral axis (sign arbitrary) from which both shoulders and both hips grow the best limbs.

    For each candidate turn about the spine the four limb roots are placed, and from each the best
    upper-arm / thigh axis is picked among directions spread over the sphere; the turn whose four
    best limbs hold the most voxels (not yet explained by the torso) wins. Needs chest and pelvis.
    """
    from .kinematics import ring_directions

    b = state.body
    up = -state.dirs[0]
    u, w = _perp_basis(up)
    dirs = np.vstack([ring_directions(up, a, 8)[1:] for a in np.radians([35, 70, 110, 145])] + [up[None], -up[None]])
    phi = np.arange(steps) * np.pi / steps
    limbs = (3, 5, 7, 9)
    starts = np.empty((steps, len(limbs), 3))
    for k, ang in enumerate(phi):
        trial = state.copy()
        trial.set_root_rotation(frame_from(up, np.cos(ang) * u + np.sin(ang) * w))
        starts[k] = [trial.start(i) for i in limbs]
    best = cloud.best_scores(starts.reshape(-1, 3), dirs, np.tile(b.lengths[list(limbs)], steps),
                             np.tile(b.radii[list(limbs)], steps), exclusive=exclusive, shell=0.5)
    total = best.reshape(steps, len(limbs)).sum(1)  # whole (half) voxel counts: exact in any order
    k = int(np.argmax(total))
    return unit(np.cos(phi[k]) * u + np.sin(phi[k]) * w)
