"""After the fit, over a sequence: the suspect frames fitted again from their neighbours' fits.

Every frame is first solved on its own. A frame whose fit overlaps the voxels much less than the
sequence's median (``quality.suspect_mask``) is then fitted again with the fits of the nearest frames
before and after it as extra starts (``fit.fit_pose``'s ``seeds``): their waist, the way their spine
points and their facing. The new fit is kept only when its cylinders overlap the frame's voxels more,
so a good neighbour can rescue a frame and a bad one cannot spoil it; no frame is ever started only
from another's, so errors do not pile up as a tracker's do. The poses seeded from are always the
first pass's, so the frames can be fitted again in any order, on any worker.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .core import FrameResult, Pose
from .quality import suspect_mask


def reseed_of(result: FrameResult) -> dict:
    """The frame's ``reseed`` record, {"from": [neighbour indices], "kept": whether the new fit won}; {} when the
    frame was not fitted again."""
    value = result.fields.get("reseed")
    return value if isinstance(value, dict) else {}


def reseed_won(pose: Pose, before: float) -> bool:
    """Whether a frame's fit with its neighbours' seeds overlaps its voxels more than its first fit (``before``):
    then a neighbour's start won and the new fit replaces the first (the sequence runner, the fit bench)."""
    return bool(pose.extras.get("overlap", -np.inf) > before)


def reseed_targets(overlaps: Sequence[float] | np.ndarray, drop: float) -> dict[int, list[int]]:
    """{frame position: the positions to seed it from} for every suspect frame (``quality.suspect_mask`` with
    ``drop``): the nearest frames before and after it that have a fit (a finite overlap); a suspect frame
    with no such neighbour is left out."""
    values = np.asarray(overlaps, dtype=float)
    known = np.flatnonzero(np.isfinite(values))
    targets = {}
    for k in np.flatnonzero(suspect_mask(values, drop)):
        before, after = known[known < k], known[known > k]
        seeds = ([int(before[-1])] if len(before) else []) + ([int(after[0])] if len(after) else [])
        if seeds:
            targets[int(k)] = seeds
    return targets
