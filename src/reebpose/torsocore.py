"""The torso's core from the voxels' thickness: where the waist is, whichever way the body is turned.

The trunk is the body's thickest part: the voxels lying deeper inside the shape than a share of
the chest's radius are the trunk's core (thighs, arms and the head are thinner), and the core's
long axis is the spine. Unlike the Reeb graph's root (the lowest-mu band's middle, which climbs
toward the shoulders when the arms and legs spread: 21-46 cm from the pelvis in a cartwheel), the
core does not move with the limbs. Over 420 CMU frames (4 cm cells, depth 0.7 of the chest's
radius) its axis lay 3 degrees from the true pelvis-to-neck line (median; 7 at the 90th
percentile, at most 14 on the upside-down frames) and the pelvis 0.118 of the height below its
centroid (median absolute deviation 0.013) and 26 mm off the axis (median); on 149 other frames
(other CMU frames, the bundled routine, 4 cameras, colour-extracted masks) 0.101-0.126.
Used by the improved fit as one more start of the whole fit (``fit_improved``).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .cylinders import VoxelCloud


def torso_core(cloud: VoxelCloud, depth: float, coarsen: int = 2, least: int = 10) -> tuple[np.ndarray, np.ndarray] | None:
    """The centroid and long axis of the cells lying deeper than ``depth`` inside the shape.

    Parameters
    ----------
    cloud : the frame's voxels pooled into cells (``cylinders.VoxelCloud``); a cell is full when at least
        half its voxels are.
    depth : metres from the nearest cell that is not full (a share of the chest's radius: the trunk's core).
    coarsen : the cloud's cells pooled again this many to a side (full: half full) before the erosion:
        at 2 cm cells, 2 (4 cm cells) and the core is as good (measured with a distance transform, which
        took 14 ms at 2 cm, 2 at 4 cm; the erosion by a ball gives the same cells in 0.4).
    least : fewer core cells than this say nothing (None).

    Returns
    -------
    (centre (3,), axis (3,) unit, its sign arbitrary), or None.
    """
    vox, k = cloud.voxels, cloud.per_cell
    full = cloud.cells[cloud.weights * 2 >= k**3]
    if not len(full):
        return None
    n = max(1, int(coarsen))
    shape = full.max(axis=0) // n + 3  # a border of empty cells: outside the person
    flat = np.ravel_multi_index(tuple((full // n + 1).T), shape)
    grid = (np.bincount(flat, minlength=int(np.prod(shape))) * 2 >= n**3).reshape(shape)
    reach = depth / (n * cloud.cell)  # the core: no empty cell nearer than ``depth`` (an erosion by that ball)
    o = np.arange(-int(np.ceil(reach)), int(np.ceil(reach)) + 1)
    ball = (o[:, None, None] ** 2 + o[None, :, None] ** 2 + o[None, None, :] ** 2) < reach**2
    core = np.argwhere(ndimage.binary_erosion(grid, structure=ball, border_value=0)) - 1
    if len(core) < least:
        return None
    points = vox.origin + vox.spacing * (core * (n * k) + (n * k - 1) / 2)
    centre = points.mean(axis=0)
    q = points - centre
    axis = np.linalg.eigh(q.T @ q)[1][:, 2]
    return centre, axis / np.linalg.norm(axis)
