"""Figures of a sequence: error per frame, coverage per frame (the paper's Fig. 11), fitted frames (Fig. 10).

Each function draws one PNG with matplotlib's Agg backend (no display needed) to ``path`` (a file
name, or an open binary file such as ``io.BytesIO``) and returns ``path``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core import JOINT_INDEX, Cylinder

#: Bones drawn between joints when a pose has no cylinders.
BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "neck"), ("neck", "head"),
    ("neck", "left_shoulder"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("neck", "right_shoulder"), ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
    ("pelvis", "left_hip"), ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
    ("pelvis", "right_hip"), ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only: no display on servers and CI
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path):
    """Save as PNG to a path (parents created) or to an open binary file (``io.BytesIO``)."""
    if not hasattr(path, "write"):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, format="png")
    _pyplot().close(fig)
    return path


def _suspect_bands(ax, suspect: Sequence[int]) -> None:
    """A light band over each run of consecutive suspect frames (one legend entry for all)."""
    frames = sorted(set(int(i) for i in suspect))
    runs = [[f, f] for f in frames[:1]]
    for f in frames[1:]:
        if f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    for k, (first, last) in enumerate(runs):
        ax.axvspan(first - 0.5, last + 0.5, color="tab:orange", alpha=0.25, linewidth=0, zorder=0,
                   label="suspect (fit overlaps the voxels least)" if k == 0 else None)


def _failed_marks(ax, x: np.ndarray, failed: np.ndarray, top: float) -> None:
    if failed.any():
        ax.scatter(x[failed], np.full(int(failed.sum()), top), marker="x", color="tab:red",
                   label=f"failed ({int(failed.sum())})", zorder=3)


def plot_error_per_frame(frame_error_mm: Sequence[float | None] | dict[str, Sequence[float | None]], path: str | Path,
                         indices: Sequence[int] | None = None, title: str = "", suspect: Sequence[int] = ()) -> Path:
    """Mean joint error (mm) of each frame; failed frames (None or NaN) as red crosses at the top.

    ``frame_error_mm`` is one series, or a dict of labelled series drawn together; the frames ``suspect``
    (indices, ``quality.mark_suspect``) are shaded.
    """
    plt = _pyplot()
    series = frame_error_mm if isinstance(frame_error_mm, dict) else {"mean joint error": frame_error_mm}
    errs = {k: np.array([np.nan if e is None else e for e in v], dtype=float) for k, v in series.items()}
    finite = [e[np.isfinite(e)] for e in errs.values()]
    top = max((float(f.max()) for f in finite if f.size), default=1.0 / 1.05) * 1.05
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for label, err in errs.items():
        x = np.arange(len(err)) if indices is None else np.asarray(indices)
        ax.plot(x, err, marker=".", label=label)
        _failed_marks(ax, x, ~np.isfinite(err), top)
    _suspect_bands(ax, suspect)
    ax.set(xlabel="frame", ylabel="error (mm)", title=title or "Error per frame", ylim=(0, top * 1.08))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_coverage_per_frame(coverage: Sequence[float] | dict[str, Sequence[float]], path: str | Path,
                            indices: Sequence[int] | None = None, title: str = "", suspect: Sequence[int] = ()) -> Path:
    """E_f = V_f / V of each frame (paper eq. 11, Fig. 11); failed frames (NaN) as red crosses.

    ``coverage`` is one series, or a dict of labelled series drawn together (e.g. our method
    against the baseline, as in the paper's Fig. 11); the frames ``suspect`` (indices) are shaded.
    """
    plt = _pyplot()
    series = coverage if isinstance(coverage, dict) else {"E_f": coverage}
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.axhspan(0.8, 0.9, color="0.85", label="paper's range (0.8-0.9)", zorder=0)
    markers = iter(["+", "x", ".", "^", "s"])
    for label, values in series.items():
        cov = np.asarray(values, dtype=float)
        x = np.arange(len(cov)) if indices is None else np.asarray(indices)
        ax.plot(x, cov, marker=next(markers, "."), linestyle="-", linewidth=0.8, label=label)
        _failed_marks(ax, x, ~np.isfinite(cov), 1.0)
    _suspect_bands(ax, suspect)
    ax.set(xlabel="frame", ylabel="E_f = V_f / V", title=title or "Coverage per frame", ylim=(0, 1.05))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _draw_pose(ax, joints: np.ndarray | None, cylinders: Sequence[Cylinder], points: np.ndarray | None,
               truth: np.ndarray | None) -> None:
    if points is not None and len(points):
        step = max(1, len(points) // 4000)  # a few thousand voxels show the shape
        p = points[::step]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=2, color="0.55", alpha=0.35)
    segments = [(c.start, c.end, c.radius) for c in cylinders]
    if not segments and joints is not None:
        segments = [(joints[JOINT_INDEX[a]], joints[JOINT_INDEX[b]], 0.03) for a, b in BONES]
    for start, end, radius in segments:
        s, e = np.asarray(start), np.asarray(end)
        ax.plot(*np.stack([s, e]).T, color="tab:orange", linewidth=max(1.5, radius * 120), alpha=0.8)
    if joints is not None:
        ax.scatter(*joints.T, s=12, color="tab:red", depthshade=False)
    if truth is not None:
        ax.scatter(*np.asarray(truth).T, s=12, color="tab:blue", marker="^", depthshade=False)


def upright(up: str):
    """``shown(a)``: world points (..., 3) in a plot's coordinates, the world's up axis (``core.WORLD_AXES``) on z (a
    rotation: nothing mirrored)."""
    from ..io.bvh_export import world_to_bvh

    turn = world_to_bvh(up, "z")
    return lambda a: np.asarray(a, dtype=float) @ turn.T


def plot_frames(frames: Sequence[dict], path: str | Path, up: str = "z") -> Path:
    """Several frames side by side, as the paper's Fig. 10: voxels (grey), cylinders, joints (red).

    Each item of ``frames`` is a dict with ``index`` and any of ``joints`` (15, 3), ``cylinders``,
    ``points`` (N, 3) voxel centres, ``truth`` (15, 3) true joints (blue triangles), ``failed`` (bool). ``up``: the
    world's up axis, either way (``core.WORLD_AXES``).
    """
    plt = _pyplot()
    shown = upright(up)
    fig = plt.figure(figsize=(2.6 * max(1, len(frames)), 5.0))
    for k, item in enumerate(frames):
        ax = fig.add_subplot(1, max(1, len(frames)), k + 1, projection="3d")
        joints, points, truth = (None if item.get(key) is None else shown(item[key]) for key in ("joints", "points", "truth"))
        cylinders = [Cylinder(c.name, shown(c.start), shown(c.end), c.radius) for c in item.get("cylinders", ())]
        _draw_pose(ax, joints, cylinders, points, truth)
        _equal_axes(ax, [a for a in (joints, points, truth) if a is not None])
        label = f"frame {item['index']}" + (" (failed)" if item.get("failed") else "")
        ax.set_title(label, fontsize=9)
        ax.view_init(elev=10, azim=-70)
        ax.set_box_aspect((1, 1, 1), zoom=1.6)
        ax.set_axis_off()
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92, wspace=0)
    return _save(fig, path)


def _equal_axes(ax, arrays: list) -> None:
    pts = np.concatenate([np.asarray(a).reshape(-1, 3) for a in arrays]) if arrays else np.zeros((1, 3))
    centre, half = pts.mean(axis=0), max(0.5 * float(np.ptp(pts, axis=0).max()), 0.5)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
