"""``ground_truth.json``: the true 15 joints per frame, and optionally the 5 body tips.

``{"format": "reebpose-joints", "version": 1, "joint_names": [...], "frames": [[[x, y, z], ...], ...]}``;
the extra fields ``"tip_names"`` / ``"tips"`` carry the crown, hand and foot ends
(``TIP_NAMES``). Names may come in any order; they are reordered to ``JOINT_NAMES``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core import JOINT_NAMES, TIP_NAMES, GroundTruth
from ..errors import FormatError
from .common import (
    FORMAT_VERSION,
    check_header,
    name_order,
    read_json,
    reading,
    require_field,
    require_list,
    write_json,
)

FORMAT = "reebpose-joints"
_KNOWN = ("format", "version", "joint_names", "frames", "tip_names", "tips")


def read_ground_truth(path: str | os.PathLike) -> GroundTruth:
    """Read ``ground_truth.json`` into (F, 15, 3) joints (and (F, 5, 3) tips when present)."""
    path = Path(path)
    data = check_header(path, read_json(path, "ground_truth.json"), FORMAT)
    with reading(path, "ground_truth.json"):
        joints = named_points(data, "joint_names", "frames", JOINT_NAMES)
        tips = named_points(data, "tip_names", "tips", TIP_NAMES) if "tips" in data else None
        extras = {k: v for k, v in data.items() if k not in _KNOWN}
        return GroundTruth(joints=joints, tips=tips, extras=extras)


def named_points(data: dict, names_key: str, frames_key: str, wanted: tuple[str, ...]) -> np.ndarray:
    """(F, len(wanted), 3) points from a per-frame list, columns picked by name (use inside ``reading``).

    An empty frame list gives shape (0, len(wanted), 3).
    """
    order = name_order(data, names_key, wanted)
    names = data[names_key]
    frames = require_list(require_field(data, frames_key), f'"{frames_key}"')
    if not frames:
        return np.zeros((0, len(wanted), 3))
    try:
        points = np.array(frames, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"\"{frames_key}\" must be frames of [x, y, z] per name, got {str(frames)[:80]}") from exc
    if points.ndim != 3 or points.shape[1:] != (len(names), 3):
        raise FormatError(f"\"{frames_key}\" must have shape (frames, {len(names)}, 3) to match \"{names_key}\", got {points.shape}")
    return points[:, order]


def write_ground_truth(gt: GroundTruth, path: str | os.PathLike) -> Path:
    """Write ``ground_truth.json`` atomically (one frame a line)."""
    data = {"format": FORMAT, "version": FORMAT_VERSION, **{k: v for k, v in gt.extras.items() if k not in _KNOWN}}
    data.update(joint_names=list(JOINT_NAMES), frames=gt.joints)
    if gt.tips is not None:
        data.update(tip_names=list(TIP_NAMES), tips=gt.tips)
    return write_json(path, data, depth=2)
