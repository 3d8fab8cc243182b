"""After the fit, over a sequence: the joints' trajectories low-pass filtered.

Each frame is fitted on its own, so nothing carries from one frame to the next, and the joints
jitter from frame to frame by a few centimetres where the fit of a part moves between two
near-equal overlaps. Motion capture is filtered for this as a matter of course: a zero-lag
Butterworth low-pass (Winter, *Biomechanics and Motor Control of Human Movement*: second order
run forward and back, fourth order in effect, no delay) after a short running median that takes
out single-frame outliers. Both have a finite reach in time, so a frame's error still never
spreads over the sequence: it is shared with the frames within a fraction of a second.

Only runs of consecutive good frames are filtered, each on its own: a failed frame, or a gap in
the frame indices, ends a run. A frame the fit got wrong (a limb taken for another: its joints far
from the filtered trajectory) has its joints interpolated from the frames around it, and the run
is filtered again. The frame files keep the fit's own joints; poses.json/csv/bvh get the
filtered ones.

Measured (docs/measurements.md): the 420 CMU frames at 10 fps 41.1 -> 39.8 mm, cmu_05_06's cartwheel at 30 fps
117 -> 91 mm, the held-out bodies at 10 fps 48.8 -> 43.4 mm; chosen on 30 fps clips only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .config import SequenceParams
from .core import FrameResult
from .errors import InputError
from .metrics import stack_results


def joined(ok: np.ndarray, index: np.ndarray | None = None, max_step: int = 1) -> np.ndarray:
    """(F,) bool: row k is good (``ok``) and continues row k - 1's run, the frame indices ``index`` (F,) (None:
    0 .. F-1) going up by at most ``max_step`` (0: no row continues another)."""
    ok = np.asarray(ok, dtype=bool)
    index = np.arange(len(ok)) if index is None else np.asarray(index)
    out = np.zeros(len(ok), dtype=bool)
    if len(ok) > 1:
        out[1:] = ok[1:] & ok[:-1] & (np.diff(index) >= 1) & (np.diff(index) <= max_step)
    return out


def good_runs(ok: np.ndarray, index: np.ndarray | None = None) -> list[slice]:
    """The runs of consecutive good frames: slices of rows where ``ok`` (F,) holds and the frame indices
    ``index`` (F,) (None: 0 .. F-1) go up by one (``joined``)."""
    ok = np.asarray(ok, dtype=bool)
    link = joined(ok, index)
    runs = []
    for a in np.flatnonzero(ok & ~link):
        b = a + 1
        while b < len(ok) and link[b]:
            b += 1
        runs.append(slice(int(a), int(b)))
    return runs


def end_jumps(run: np.ndarray, fps: float, speed: float) -> tuple[bool, bool]:
    """Whether the first and the last frame of ``run`` (N, J, 3) jump to the pose the frames next to them keep:
    the joints' mean move to the next frame faster than ``speed`` m/s, and from that frame to the one after no
    faster. The running median cannot take out an outlier at a run's end (there it repeats the end frame), so such
    a frame is left out of the filter: a CMU clip's first frame is a calibration pose 0.36-0.39 m from the second
    (mean over the joints: 11 m/s at 30 fps), where the clips' motion moves the joints at most 3.9 m/s on average."""
    if len(run) < 3:
        return False, False
    step = speed / fps
    move = lambda a, b: float(np.linalg.norm(run[b] - run[a], axis=-1).mean())  # noqa: E731
    return move(0, 1) > step >= move(1, 2), move(-1, -2) > step >= move(-2, -3)


def median_width(fps: float, seconds: float) -> int:
    """Frames in a running median ``seconds`` wide at ``fps``: the nearest whole number, made odd by one less
    (0.1 s: 3 frames at 30 fps, 5 at 60, 1 (none) at 10 or 20)."""
    n = int(round(seconds * fps))
    return max(1, n if n % 2 else n - 1)


def smooth_joints(joints: np.ndarray, fps: float, cutoff_hz: float, median_s: float = 0.0,
                  index: np.ndarray | None = None, jump_speed: float = np.inf, outlier: float = 0.0,
                  outlier_ratio: float = SequenceParams().smooth_outlier_ratio) -> tuple[np.ndarray, np.ndarray]:
    """Each good run (``good_runs``) of ``joints`` filtered, less an end frame that jumps faster than ``jump_speed``
    m/s (``end_jumps``): a running median ``median_s`` seconds wide (``median_width``; its ends repeat the first
    and last frames), then a second-order Butterworth low-pass at ``cutoff_hz`` run forward and back (no delay;
    the ends padded by their odd reflection, as ``scipy.signal.filtfilt`` does). A cut-off at or over the Nyquist
    frequency (fps / 2) filters nothing; runs of fewer than 4 frames only get the median.

    With ``outlier`` > 0 (m), a frame whose joints lie on average further than that, and ``outlier_ratio`` times
    the run's median, from the filtered trajectory is taken for a misfit: its joints are replaced by the
    interpolation, joint by joint in time, of the run's other frames, and the run is filtered again (a fit
    that took a limb for another lies 0.2-0.6 m off, the filter alone only shares that with its neighbours).

    Parameters
    ----------
    joints : (F, J, 3) metres in frame order; rows with any nan are failed frames.
    fps : frames per second.
    index : (F,) the frames' indices (None: consecutive).

    Returns
    -------
    joints : (F, J, 3) the filtered joints (failed rows as they came).
    replaced : (F,) bool, the frames taken for misfits.
    """
    J = np.asarray(joints, dtype=float)
    if J.ndim != 3 or J.shape[2] != 3:
        raise InputError(f"smooth_joints needs (F, J, 3) joints, got shape {J.shape}")
    if not (np.isfinite(fps) and fps > 0 and np.isfinite(cutoff_hz) and cutoff_hz > 0 and median_s >= 0):
        raise InputError(f"smooth_joints needs fps > 0, a cut-off > 0 Hz and a median >= 0 s, got {fps}, {cutoff_hz}, {median_s}")
    out, replaced = J.copy(), np.zeros(len(J), dtype=bool)
    filtered = _run_filter(fps, cutoff_hz, median_s)
    for run in good_runs(np.isfinite(J).all(axis=(1, 2)), index):
        first, last = end_jumps(J[run], fps, jump_speed)
        run = slice(run.start + first, run.stop - last)
        x = J[run]
        y = filtered(x)
        if outlier > 0 and len(x) >= 3:
            off = np.linalg.norm(x - y, axis=2).mean(axis=1)
            bad = off > max(outlier, outlier_ratio * float(np.median(off)))
            keep = np.flatnonzero(~bad)
            if bad.any() and len(keep) >= 2:
                flat = x.reshape(len(x), -1).copy()  # one column per joint coordinate
                lost = np.flatnonzero(bad)
                for c in range(flat.shape[1]):
                    flat[lost, c] = np.interp(lost, keep, flat[keep, c])
                x = flat.reshape(x.shape)
                y = filtered(x)
                replaced[run] = bad
        out[run] = y
    return out, replaced


def _run_filter(fps: float, cutoff_hz: float, median_s: float):
    """The median then the low-pass of ``smooth_joints``, as one function of a run (N, J, 3)."""
    from scipy.ndimage import median_filter
    from scipy.signal import butter, filtfilt

    width = median_width(fps, median_s)
    low = cutoff_hz < fps / 2
    b, a = butter(2, cutoff_hz / (fps / 2)) if low else (None, None)

    def run(x: np.ndarray) -> np.ndarray:
        if width > 1:
            x = median_filter(x, size=(width, 1, 1), mode="nearest")
        if low and len(x) >= 4:
            x = filtfilt(b, a, x, axis=0, padlen=min(3 * max(len(a), len(b)), len(x) - 1))
        return x

    return run


def sequence_smoothing(joints: np.ndarray, fps: float, params: SequenceParams = SequenceParams(),
                       index: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``smooth_joints`` with the settings of ``params`` (``smooth_*``), as poses.json gets it."""
    return smooth_joints(joints, fps, params.smooth_hz, params.smooth_median, index, params.smooth_jump_speed,
                         params.smooth_outlier, params.smooth_outlier_ratio)


def check_params(params: SequenceParams) -> None:
    """Refuse smoothing settings that cannot work, before a run starts (not once its frames are done)."""
    hz, median, speed = params.smooth_hz, params.smooth_median, params.smooth_jump_speed
    outlier, ratio = params.smooth_outlier, params.smooth_outlier_ratio
    if not (np.isfinite(hz) and hz >= 0 and np.isfinite(median) and median >= 0 and speed > 0 and outlier >= 0 and ratio >= 0):
        raise InputError(f"--smooth-hz must be >= 0 Hz (0 = off), --smooth-median >= 0 s, --smooth-jump-speed > 0 m/s and "
                         f"--smooth-outlier, --smooth-outlier-ratio >= 0, got {hz:g}, {median:g}, {speed:g}, {outlier:g} and {ratio:g}")


def smooth_results(results: Sequence[FrameResult], fps: float, params: SequenceParams = SequenceParams()) -> list[FrameResult]:
    """The results with their poses' joints filtered over the sequence (``sequence_smoothing``; the cylinders stay
    as fitted), each marked ``extras["smoothed_hz"]`` and the frames taken for misfits ``extras["interpolated"]``;
    as they came when ``params.smooth_hz`` is 0."""
    if params.smooth_hz <= 0:
        return list(results)
    joints, _ = stack_results(results)
    index = np.array([r.index for r in results], dtype=int)
    smoothed, replaced = sequence_smoothing(joints, fps, params, index)
    out = []
    for r, j, interpolated in zip(results, smoothed, replaced):
        if r.ok and r.pose is not None:
            extras = {**r.pose.extras, "smoothed_hz": params.smooth_hz, **({"interpolated": True} if interpolated else {})}
            r = replace(r, pose=replace(r.pose, joints=j, extras=extras))
        out.append(r)
    return out

