"""Interim writers of the poses formats, used only until ``reebpose.io.poses`` lands on main.

They follow ``formats.md`` (poses.json, poses.csv) and the per-frame record
the io module will own. Delete this file once ``reebpose.io.poses`` and
``reebpose.io.atomic`` exist: ``store.py`` switches to them by itself.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core import JOINT_NAMES, Cylinder, FrameResult, Pose
from ..errors import FormatError


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the new one, never half of it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def frame_record(result: FrameResult) -> dict:
    """One frame's entry of poses.json (``formats.md``), with cylinders and extras."""
    record: dict = {"index": int(result.index), "status": result.status}
    if result.pose is not None:
        pose = result.pose
        record["joints"] = _plain(pose.joints)
        record["coverage"] = _plain(float(pose.coverage))
        record["cylinders"] = [{"name": c.name, "start": _plain(c.start), "end": _plain(c.end), "radius": float(c.radius)}
                               for c in pose.cylinders]
        if pose.extras:
            record["pose_extras"] = _plain(pose.extras)
    if result.error:
        record["error"] = result.error
    if result.extras:
        record["extras"] = _plain(result.extras)
    return record


def result_from_record(record: dict) -> FrameResult:
    """The ``FrameResult`` of one poses.json frame entry."""
    try:
        pose = None
        if record.get("joints") is not None:
            coverage = record.get("coverage")
            cylinders = tuple(Cylinder(c["name"], np.asarray(c["start"], float), np.asarray(c["end"], float),
                                       float(c["radius"])) for c in record.get("cylinders", ()))
            pose = Pose(joints=record["joints"], cylinders=cylinders,
                        coverage=float("nan") if coverage is None else float(coverage),
                        extras=record.get("pose_extras", {}))
        return FrameResult(index=int(record["index"]), status=str(record["status"]), pose=pose,
                           error=record.get("error", ""), extras=record.get("extras", {}))
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"a frame record must have 'index', 'status' and, when ok, 15 'joints': {exc}") from exc


def write_poses_json(results: Sequence[FrameResult], path: str | Path, fps: float) -> None:
    doc = {"format": "reebpose-poses", "version": 1, "joint_names": list(JOINT_NAMES), "fps": float(fps),
           "frames": [frame_record(r) for r in results]}
    atomic_write_text(path, json.dumps(doc, separators=(",", ":")))


def write_poses_csv(results: Sequence[FrameResult], path: str | Path) -> None:
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["index", "status", "coverage"] + [f"{j}_{a}" for j in JOINT_NAMES for a in "xyz"])
    for r in results:
        if r.pose is None:
            out.writerow([r.index, r.status, ""] + [""] * (3 * len(JOINT_NAMES)))
        else:
            out.writerow([r.index, r.status, f"{r.pose.coverage:.6g}"] + [f"{v:.6f}" for v in r.pose.joints.ravel()])
    atomic_write_text(path, buf.getvalue())
