"""The outputs ``OUT/poses.json`` and ``OUT/poses.csv`` (``formats.md``).

``poses.json``: ``{"format": "reebpose-poses", "version": 1, "joint_names": [...], "fps": ...,
"frames": [record, ...]}``, one record per input frame, in order, failed frames included.
A record (``frame_record``) has ``index``, ``status`` ("ok" / "failed"), ``joints`` (15 x 3)
and ``coverage`` when there is a pose, ``error`` when it failed, ``cylinders`` as
``{name, start, end, radius}`` objects, and the ``Pose.extras`` and ``FrameResult.extras``
fields (timings, Reeb-graph stats, ...) flat beside them; reading puts those extra fields
back in ``Pose.extras`` (or ``FrameResult.extras`` when there is no pose).

``poses.csv``: one row per frame, columns ``index, status, coverage, <joint>_x, _y, _z ...``
in ``JOINT_NAMES`` order, then ``error``; a failed frame has empty numbers.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core import JOINT_NAMES, Cylinder, FrameResult, Pose, _array
from ..errors import FormatError
from .atomic import atomic_write_text
from .common import (
    FORMAT_VERSION,
    check_header,
    dumps,
    name_order,
    positive_number,
    read_json,
    reading,
    require_field,
    require_list,
    to_jsonable,
)

FORMAT = "reebpose-poses"
_CORE = ("index", "status", "error", "joints", "coverage", "cylinders")
CSV_COLUMNS: tuple[str, ...] = (
    "index", "status", "coverage", *(f"{j}_{a}" for j in JOINT_NAMES for a in "xyz"), "error",
)


def frame_record(result: FrameResult) -> dict:
    """One frame's ``poses.json`` record, as plain JSON values (also the per-frame file format)."""
    record: dict[str, Any] = {"index": int(result.index), "status": result.status}
    if result.error or not result.ok:
        record["error"] = result.error
    pose = result.pose
    if pose is not None:
        record["joints"] = pose.joints
        record["coverage"] = float(pose.coverage)
        if pose.cylinders:
            record["cylinders"] = [
                {"name": c.name, "start": c.start, "end": c.end, "radius": float(c.radius)} for c in pose.cylinders
            ]
        record.update({k: v for k, v in pose.extras.items() if k not in _CORE})
    record.update({k: v for k, v in result.extras.items() if k not in record and k not in _CORE})
    return to_jsonable(record)


def result_from_record(record: Any, order: Sequence[int] | None = None) -> FrameResult:
    """The ``FrameResult`` of one record; ``order`` picks the JOINT_NAMES rows from stored joints."""
    if not isinstance(record, dict):
        raise FormatError(f"a frame record must be an object with \"index\" and \"status\", got {str(record)[:60]}")
    index, status = record.get("index"), record.get("status")
    if isinstance(index, bool) or not isinstance(index, int) or not isinstance(status, str):
        raise FormatError(f"a frame record needs an integer \"index\" and a string \"status\", got {index!r:.30} and {status!r:.30}")
    error = record.get("error", "")
    if not isinstance(error, str):
        raise FormatError(f"frame {index}: \"error\" must be a string, got {error!r:.60}")
    extras = {k: v for k, v in record.items() if k not in _CORE}
    if "joints" not in record:
        return FrameResult(index=index, status=status, error=error, extras=extras)
    joints = _array(record["joints"], f"frame {index}: \"joints\"", (None, 3))
    if order is not None:
        joints = joints[list(order)] if len(joints) > max(order, default=-1) else joints
    coverage = record.get("coverage")
    if coverage is not None and (isinstance(coverage, bool) or not isinstance(coverage, (int, float))):
        raise FormatError(f"frame {index}: \"coverage\" must be a number, got {coverage!r:.60}")
    cylinders = _cylinders(require_list(record.get("cylinders", []), f"frame {index}: \"cylinders\""), index)
    pose = Pose(joints=joints, cylinders=cylinders, coverage=math.nan if coverage is None else float(coverage), extras=extras)
    return FrameResult(index=index, status=status, pose=pose, error=error)


def _cylinders(values: list, index: int) -> tuple[Cylinder, ...]:
    """The fitted cylinders of one record, validated together (one array for all their ends)."""
    keys = ("name", "start", "end", "radius")
    for value in values:
        if not isinstance(value, dict) or not all(k in value for k in keys):
            raise FormatError(f"frame {index}: cylinder must be an object with name, start, end, radius, got {str(value)[:60]}")
    if not values:
        return ()
    ends = _array([[v["start"], v["end"]] for v in values], f"frame {index}: cylinder \"start\"/\"end\"", (None, 2, 3))
    radii = [v["radius"] for v in values]
    if any(isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r < 0 for r in radii):
        raise FormatError(f"frame {index}: cylinder \"radius\" must be non-negative numbers, got {radii}"[:200])
    return tuple(Cylinder(str(v["name"]), e[0], e[1], float(r)) for v, e, r in zip(values, ends, radii))


def write_poses_json(results: Sequence[FrameResult], path: str | os.PathLike, fps: float) -> Path:
    """Write ``poses.json`` atomically, one frame record a line."""
    with reading(path, "poses.json"):
        fps = positive_number(fps, "'fps'")
    data = {"format": FORMAT, "version": FORMAT_VERSION, "joint_names": list(JOINT_NAMES), "fps": fps}
    data["frames"] = [frame_record(r) for r in results]  # already plain JSON: skip write_json's conversion
    return atomic_write_text(path, dumps(data, depth=2) + "\n")


def read_poses_json(path: str | os.PathLike) -> tuple[float, list[FrameResult]]:
    """Read ``poses.json``: (fps, one ``FrameResult`` per frame, joints in ``JOINT_NAMES`` order)."""
    path = Path(path)
    data = check_header(path, read_json(path, "poses.json"), FORMAT)
    with reading(path, "poses.json"):
        order = name_order(data, "joint_names", JOINT_NAMES)
        fps = positive_number(require_field(data, "fps"), '"fps"')
        frames = require_list(require_field(data, "frames"), '"frames"')
        return fps, [result_from_record(r, order) for r in frames]


def _number(value: float) -> str:
    return repr(float(value)) if math.isfinite(value) else ""


def write_poses_csv(results: Sequence[FrameResult], path: str | os.PathLike) -> Path:
    """Write ``poses.csv`` atomically; numbers keep full float precision."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for r in results:
        numbers = [""] * (1 + 3 * len(JOINT_NAMES))
        if r.pose is not None:
            numbers = [_number(r.pose.coverage)] + [_number(v) for v in r.pose.joints.ravel()]
        writer.writerow([int(r.index), r.status, *numbers, r.error])
    return atomic_write_text(path, buf.getvalue())


def read_poses_csv(path: str | os.PathLike) -> list[FrameResult]:
    """Read ``poses.csv`` (joints, coverage, status and error; no cylinders or extras)."""
    path = Path(path)
    with reading(path, "poses.csv"):
        rows = list(csv.reader(io.StringIO(path.read_bytes().decode("utf-8"), newline="")))
        if not rows or tuple(rows[0][: len(CSV_COLUMNS) - 1]) != CSV_COLUMNS[:-1]:
            raise FormatError(f"{path}: expected the header {','.join(CSV_COLUMNS[:4])},...; got {','.join(rows[0][:4]) if rows else 'an empty file'},...")
        header = rows[0]
        return [_csv_row(path, n, dict(zip(header, row))) for n, row in enumerate(rows[1:], start=2) if row]


def _csv_row(path: Path, line: int, row: dict[str, str]) -> FrameResult:
    def number(column: str) -> float:
        text = row.get(column, "")
        try:
            return float(text) if text.strip() else math.nan
        except ValueError:
            raise FormatError(f"{path}: line {line}: column {column!r} must be a number, got {text!r:.40}") from None

    index = number("index")
    if not math.isfinite(index) or index != int(index):
        raise FormatError(f"{path}: line {line}: column 'index' must be an integer, got {row.get('index')!r:.40}")
    joints = np.array([number(c) for c in CSV_COLUMNS[3:-1]]).reshape(len(JOINT_NAMES), 3)
    status, error = row.get("status", ""), row.get("error", "") or ""
    if np.all(np.isnan(joints)):
        return FrameResult(index=int(index), status=status, error=error)
    if not np.all(np.isfinite(joints)):
        raise FormatError(f"{path}: line {line}: the joint columns must all be numbers, or all empty for a failed frame")
    return FrameResult(index=int(index), status=status, pose=Pose(joints, coverage=number("coverage")), error=error)


def write_frame_result(result: FrameResult, path: str | os.PathLike) -> Path:
    """One frame's record as its own JSON file, atomically (a resumable run's per-frame output)."""
    return atomic_write_text(path, dumps(frame_record(result), depth=1) + "\n")


def read_frame_result(path: str | os.PathLike) -> FrameResult:
    """Read a file of ``write_frame_result``; a truncated or corrupt one raises ``FormatError`` naming it."""
    path = Path(path)
    record = read_json(path, "frame record (JSON object)")
    with reading(path, "frame record"):
        return result_from_record(record)
