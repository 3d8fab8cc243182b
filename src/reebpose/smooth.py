"""After the fit, over a sequence: the joints' trajectories low-pass filtered.

Each frame is fitted on its own, so nothing carries from one frame to the next, and the joints
jitter from frame to frame by a few centimetres where the fit of a part moves between two
near-equal overlaps. Motion capture is filtered for this as a matter of course: a zero-lag
Butterworth low-pass (Winter, *Biomechanics and Motor Control of Human Movement*: second order
run forward and back, fourth order in effect, no delay) after a short running median that takes
out single-frame outliers. Both have a finite reach in time, so a frame's error still never
spreads over the sequence: it is shared with the frames within a fraction of a second.

Only runs of consecutive good frames are filtered, each on its own: a failed frame, or a gap in
the frame indices, ends a run. The frame files keep the fit's own joints; poses.json/csv/bvh
get the filtered ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .config import SequenceParams
from .core import FrameResult
from .errors import InputError
from .metrics import stack_results


def good_runs(ok: np.ndarray, index: np.ndarray | None = None) -> list[slice]:
    """The runs of consecutive good frames: slices of rows where ``ok`` (F,) holds and the frame indices
    ``index`` (F,) (None: 0 .. F-1) go up by one."""
    ok = np.asarray(ok, dtype=bool)
    index = np.arange(len(ok)) if index is None else np.asarray(index)
    runs, start = [], None
    for k in range(len(ok) + 1):
        joined = k < len(ok) and ok[k] and start is not None and index[k] == index[k - 1] + 1
        if start is not None and not joined:
            runs.append(slice(start, k))
            start = None
        if k < len(ok) and ok[k] and start is None:
            start = k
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
    """Frames in a running median ``seconds`` wide at ``fps``: the nearest odd number, 1 (none) below 1.5 frames."""
    n = int(round(seconds * fps))
    return max(1, n if n % 2 else n - 1)


def smooth_joints(joints: np.ndarray, fps: float, cutoff_hz: float, median_s: float = 0.0,
                  index: np.ndarray | None = None, jump_speed: float = np.inf) -> np.ndarray:
    """Each good run (``good_runs``) of ``joints`` filtered, less an end frame that jumps faster than ``jump_speed``
    m/s (``end_jumps``): a running median ``median_s`` seconds wide
    (``median_width``; its ends repeat the first and last frames), then a second-order Butterworth low-pass at
    ``cutoff_hz`` run forward and back (no delay; the ends padded by their odd reflection, as
    ``scipy.signal.filtfilt`` does). A cut-off at or over the Nyquist frequency (fps / 2) filters nothing;
    runs of fewer than 4 frames only get the median.

    Parameters
    ----------
    joints : (F, J, 3) metres in frame order; rows with any nan are failed frames.
    fps : frames per second.
    index : (F,) the frames' indices (None: consecutive).

    Returns
    -------
    (F, J, 3) the filtered joints (failed rows as they came).
    """
    from scipy.ndimage import median_filter
    from scipy.signal import butter, filtfilt

    J = np.asarray(joints, dtype=float)
    if J.ndim != 3 or J.shape[2] != 3:
        raise InputError(f"smooth_joints needs (F, J, 3) joints, got shape {J.shape}")
    if not (np.isfinite(fps) and fps > 0 and np.isfinite(cutoff_hz) and cutoff_hz > 0 and median_s >= 0):
        raise InputError(f"smooth_joints needs fps > 0, a cut-off > 0 Hz and a median >= 0 s, got {fps}, {cutoff_hz}, {median_s}")
    out = J.copy()
    width = median_width(fps, median_s)
    low = cutoff_hz < fps / 2
    b, a = butter(2, cutoff_hz / (fps / 2)) if low else (None, None)
    for run in good_runs(np.isfinite(J).all(axis=(1, 2)), index):
        first, last = end_jumps(J[run], fps, jump_speed)
        run = slice(run.start + first, run.stop - last)
        x = J[run]
        if width > 1:
            x = median_filter(x, size=(width, 1, 1), mode="nearest")
        if low and len(x) >= 4:
            x = filtfilt(b, a, x, axis=0, padlen=min(3 * max(len(a), len(b)), len(x) - 1))
        out[run] = x
    return out


def check_params(params: SequenceParams) -> None:
    """Refuse smoothing settings that cannot work, before a run starts (not once its frames are done)."""
    hz, median, speed = params.smooth_hz, params.smooth_median, params.smooth_jump_speed
    if not (np.isfinite(hz) and hz >= 0 and np.isfinite(median) and median >= 0 and speed > 0):
        raise InputError(f"--smooth-hz must be >= 0 Hz (0 = off), --smooth-median >= 0 s and --smooth-jump-speed > 0 m/s, "
                         f"got {hz:g}, {median:g} and {speed:g}")


def smooth_results(results: Sequence[FrameResult], fps: float, params: SequenceParams = SequenceParams()) -> list[FrameResult]:
    """The results with their poses' joints filtered over the sequence (``smooth_joints`` at
    ``params.smooth_hz`` with a ``params.smooth_median`` s median; the cylinders stay as fitted), each marked
    ``extras["smoothed_hz"]``; as they came when ``params.smooth_hz`` is 0."""
    if params.smooth_hz <= 0:
        return list(results)
    joints, _ = stack_results(results)
    index = np.array([r.index for r in results], dtype=int)
    smoothed = smooth_joints(joints, fps, params.smooth_hz, params.smooth_median, index, params.smooth_jump_speed)
    out = []
    for r, j in zip(results, smoothed):
        if r.ok and r.pose is not None:
            r = replace(r, pose=replace(r.pose, joints=j, extras={**r.pose.extras, "smoothed_hz": params.smooth_hz}))
        out.append(r)
    return out

