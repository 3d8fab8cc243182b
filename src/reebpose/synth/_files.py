"""Writers of the sequence-directory files (formats.md), until ``reebpose.io`` lands on main.

Kept small and private on purpose: the io developer owns the formats; once
``reebpose.io`` is merged, :mod:`reebpose.synth.sequence` switches to it and
this module goes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..core import JOINT_NAMES, TIP_NAMES, Cameras, Voxels


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_sequence_json(path: Path, frames: int, fps: float, voxel_size: float, bounds: np.ndarray, **extra) -> None:
    doc = {"format": "reebpose-sequence", "version": 1, "frames": int(frames), "fps": float(fps), "up": "z",
           "voxel_size": float(voxel_size), "bounds": np.round(bounds, 6).tolist(), **extra}
    _atomic_text(path, json.dumps(doc, indent=1))


def write_cameras_json(path: Path, cameras: Cameras) -> None:
    doc = [{"name": c.name, "width": c.width, "height": c.height, "K": c.K.tolist(), "R": c.R.tolist(), "t": c.t.tolist()}
           for c in cameras]
    _atomic_text(path, json.dumps(doc, indent=1))


def write_ground_truth_json(path: Path, joints: np.ndarray, tips: np.ndarray) -> None:
    doc = {"format": "reebpose-joints", "version": 1, "joint_names": list(JOINT_NAMES),
           "frames": np.round(joints, 5).tolist(), "tip_names": list(TIP_NAMES), "tips": np.round(tips, 5).tolist()}
    _atomic_text(path, json.dumps(doc))


def write_mask_png(path: Path, mask: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray(np.asarray(mask, dtype=bool)).convert("1").save(path, optimize=True)


def write_voxels_npz(path: Path, voxels: Voxels) -> None:
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, occupancy=voxels.occupancy, origin=voxels.origin, spacing=np.float64(voxels.spacing))
    os.replace(tmp, path)
