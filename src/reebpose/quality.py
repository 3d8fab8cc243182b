"""After the fit, over a sequence: which frames' poses look wrong.

Each fit reports ``overlap`` (``fit.fit_pose``): how well its cylinders match the voxels, as an
intersection over union. Its level depends on the capture (cameras, voxel size, the body's build),
so a frame is judged against its own sequence: one whose overlap lies more than ``drop`` below the
sequence's median is marked ``suspect``. Measured on 630 CMU frames (three clips, four anny bodies,
1 cm, 8 cameras; 24 of them fitted with a mean joint error over 100 mm): a drop of 0.05 marks 20
frames, 15 of them among the 24 (0.04: 37 and 18; 0.06: 13 and 12). The paper's coverage E_f says
much less: its lowest 20 % of frames held 15 of the 24, the overlap's lowest 5 % held 17.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .config import SequenceParams
from .core import FrameResult


def frame_overlap(result: FrameResult) -> float:
    """The fit's ``overlap`` of a frame's result (nan when it has no pose or the fit did not say)."""
    value = result.pose.extras.get("overlap") if result.ok and result.pose is not None else None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else float("nan")


def suspect_mask(overlaps: Sequence[float] | np.ndarray, drop: float = SequenceParams().suspect_drop) -> np.ndarray:
    """(F,) True where a frame's overlap (nan: unknown) lies more than ``drop`` below the median of the known
    ones; all False with fewer than 5 known or ``drop`` <= 0."""
    values = np.asarray(overlaps, dtype=float)
    known = values[np.isfinite(values)]
    if drop <= 0 or known.size < 5:
        return np.zeros(values.shape, dtype=bool)
    return values < float(np.median(known)) - drop  # nan compares False: never suspect


def mark_suspect(results: Sequence[FrameResult], drop: float = SequenceParams().suspect_drop) -> list[FrameResult]:
    """The results with ``extras["suspect"] = True`` on each frame ``suspect_mask`` picks from their overlaps."""
    mask = suspect_mask([frame_overlap(r) for r in results], drop)
    return [replace(r, extras={**r.extras, "suspect": True}) if mask[k] else r for k, r in enumerate(results)]


def is_suspect(result: FrameResult) -> bool:
    """True if the frame was marked ``suspect`` (in its extras, or its pose's once read back from poses.json)."""
    pose_extras = result.pose.extras if result.pose is not None else {}
    return bool(result.extras.get("suspect") or pose_extras.get("suspect"))
