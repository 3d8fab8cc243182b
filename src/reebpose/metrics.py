"""Accuracy measures of estimated poses against true joints: pure functions over arrays.

Conventions
-----------
- ``pred`` and ``truth`` are (F, 15, 3) arrays in metres, joints in ``JOINT_NAMES`` order.
- A failed frame is a frame of ``pred`` filled with NaN (``stack_results`` does it). It has no
  error to average, so MPJPE is over the frames that have a pose, and the failed count is
  reported beside it; for PCK and PCP a failed frame counts as wrong (every joint, every limb).
- Errors are returned in metres; ``Evaluation`` reports millimetres, as the papers do.
- ``coverage(voxels, cylinders)`` (the paper's E_f, eq. 11) is ``reebpose.cylinders.coverage``,
  re-exported here so every measure is found in one place.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .core import JOINT_INDEX, JOINT_NAMES, FrameResult, GroundTruth
from .cylinders import coverage  # noqa: F401 - paper eq. 11 lives beside the cylinder scores; one copy
from .errors import FormatError

#: The 10 limbs of PCP: (name, near joint, far joint).
LIMBS: tuple[tuple[str, str, str], ...] = (
    ("left_upper_arm", "left_shoulder", "left_elbow"),
    ("left_forearm", "left_elbow", "left_wrist"),
    ("right_upper_arm", "right_shoulder", "right_elbow"),
    ("right_forearm", "right_elbow", "right_wrist"),
    ("left_thigh", "left_hip", "left_knee"),
    ("left_shank", "left_knee", "left_ankle"),
    ("right_thigh", "right_hip", "right_knee"),
    ("right_shank", "right_knee", "right_ankle"),
    ("pelvis_neck", "pelvis", "neck"),
    ("neck_head", "neck", "head"),
)
LIMB_NAMES: tuple[str, ...] = tuple(name for name, _, _ in LIMBS)
_LIMB_ENDS = np.array([[JOINT_INDEX[a], JOINT_INDEX[b]] for _, a, b in LIMBS])

#: PCK thresholds of the benchmark, metres.
PCK_THRESHOLDS: tuple[float, ...] = (0.05, 0.10, 0.15)

def mirror_name(name: str) -> str:
    """A joint's or part's name with left and right exchanged ("left_knee" -> "right_knee"; "neck" stays)."""
    return name.replace("left_", "@").replace("right_", "left_").replace("@", "right_")


#: Joint order with left and right exchanged (a person seen from the wrong side).
SWAP_ORDER: np.ndarray = np.array([JOINT_INDEX[mirror_name(n)] for n in JOINT_NAMES])
#: The joints each swap group exchanges (``detect_swaps``; ``relabel.NAMINGS``).
SWAP_JOINTS: dict[str, np.ndarray] = {
    "arms": np.array([JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("shoulder", "elbow", "wrist")]),
    "legs": np.array([JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("hip", "knee", "ankle")]),
}
SWAP_GROUPS: tuple[str, ...] = tuple(SWAP_JOINTS)


def _check_pair(pred: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred, truth = np.asarray(pred, dtype=float), np.asarray(truth, dtype=float)
    want = (len(JOINT_NAMES), 3)
    if pred.shape[-2:] != want or truth.shape != pred.shape:
        raise FormatError(f"poses and ground truth must both be (frames, 15, 3), got {pred.shape} and {truth.shape}")
    if not np.all(np.isfinite(truth)):
        raise FormatError("ground-truth joints must be finite numbers")
    return pred, truth


def stack_results(results: Sequence[FrameResult]) -> tuple[np.ndarray, np.ndarray]:
    """The joints and coverage of each result, NaN where the frame failed.

    Returns
    -------
    pred : (F, 15, 3) float, metres; NaN rows for failed frames.
    coverage : (F,) float E_f; NaN for failed frames or where it was not computed.
    """
    pred = np.full((len(results), len(JOINT_NAMES), 3), np.nan)
    cov = np.full(len(results), np.nan)
    for i, r in enumerate(results):
        if r.ok and r.pose is not None:
            pred[i] = r.pose.joints
            cov[i] = r.pose.coverage
    return pred, cov


def joint_errors(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(F, 15) Euclidean distance of each estimated joint to its true position, metres (NaN = failed)."""
    pred, truth = _check_pair(pred, truth)
    return np.linalg.norm(pred - truth, axis=-1)


def frame_errors(errors: np.ndarray) -> np.ndarray:
    """(F,) mean joint error of each frame, metres; NaN for a failed frame."""
    errors = np.asarray(errors, dtype=float)
    out = np.full(errors.shape[0], np.nan)
    ok = np.all(np.isfinite(errors), axis=1)
    out[ok] = errors[ok].mean(axis=1)
    return out


def mpjpe(errors: np.ndarray) -> float:
    """Mean per-joint position error over the frames that have a pose, metres (NaN when none has)."""
    fe = frame_errors(errors)
    return float(np.nanmean(fe)) if np.any(np.isfinite(fe)) else float("nan")


def per_joint_mpjpe(errors: np.ndarray) -> np.ndarray:
    """(15,) mean error of each joint over the frames that have a pose, metres."""
    errors = np.asarray(errors, dtype=float)
    ok = np.all(np.isfinite(errors), axis=1)
    return errors[ok].mean(axis=0) if ok.any() else np.full(errors.shape[1], np.nan)


def per_joint_bias(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(15, 3) mean of (estimate - truth) per joint over the frames that have a pose, metres.

    Random errors average out; what stays is a systematic offset (e.g. another definition of a joint).
    """
    pred, truth = _check_pair(pred, truth)
    ok = np.all(np.isfinite(pred), axis=(1, 2))
    return (pred[ok] - truth[ok]).mean(axis=0) if ok.any() else np.full(pred.shape[1:], np.nan)


def pck(errors: np.ndarray, threshold: float) -> float:
    """Share of all joints (of all frames) within ``threshold`` metres; failed frames count as wrong."""
    errors = np.asarray(errors, dtype=float)
    if errors.size == 0:
        return float("nan")
    return float(np.mean(np.nan_to_num(errors, nan=np.inf) <= threshold))


def limb_correct(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(F, 10) PCP: a limb is correct when the mean error of its two ends is <= half its true length.

    Limbs in ``LIMBS`` order; every limb of a failed frame is wrong.
    """
    errors = np.nan_to_num(joint_errors(pred, truth), nan=np.inf)
    truth = np.asarray(truth, dtype=float)
    length = np.linalg.norm(truth[:, _LIMB_ENDS[:, 1]] - truth[:, _LIMB_ENDS[:, 0]], axis=-1)
    end_error = 0.5 * (errors[:, _LIMB_ENDS[:, 0]] + errors[:, _LIMB_ENDS[:, 1]])
    return end_error <= 0.5 * length


def pcp(pred: np.ndarray, truth: np.ndarray) -> float:
    """Percentage of correct parts over the 10 limbs and all frames, as a share in [0, 1]."""
    correct = limb_correct(pred, truth)
    return float(correct.mean()) if correct.size else float("nan")


def swap_left_right(joints: np.ndarray) -> np.ndarray:
    """(..., 15, 3) the same joints with every left and right joint exchanged."""
    return np.asarray(joints)[..., SWAP_ORDER, :]


def detect_swaps(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(F, 2) True where the arms (column 0) or legs (column 1) fit the truth better swapped.

    A group is swapped when exchanging its left and right joints lowers its mean error; failed
    frames are never swapped.
    """
    pred, truth = _check_pair(pred, truth)
    swapped = swap_left_right(pred)
    out = np.zeros((pred.shape[0], len(SWAP_JOINTS)), dtype=bool)
    for g, idx in enumerate(SWAP_JOINTS.values()):
        as_is = np.linalg.norm(pred[:, idx] - truth[:, idx], axis=-1).mean(axis=1)
        crossed = np.linalg.norm(swapped[:, idx] - truth[:, idx], axis=-1).mean(axis=1)
        out[:, g] = np.nan_to_num(crossed, nan=np.inf) < np.nan_to_num(as_is, nan=np.inf)
    return out


def error_sources(fitted, truth: np.ndarray) -> dict[str, float]:
    """Where one frame's joint error comes from (metres, mean over the 15 joints): ``"fit"`` the fitted state's own
    error; ``"floor"`` the error of the model posed to the true joints with the same sizes
    (``kinematics.fit_to_joints``: what no fit with this body can beat); and for the root's place (``"root"``), its
    rotation (``"rotation"``) and each part's axis (``body.PART_NAMES``) how much the error of that posed model rises
    with the fit's value put in alone; ``"torso"``: the root, its rotation and the chest's axis put in together (their
    errors partly cancel: a waist off to one side with the chest leaning back), ``"limbs"``: the head's and the eight
    limbs' axes together.

    ``fitted``: a ``kinematics.PoseState`` (``state_from_pose`` of a fitted Pose); ``truth``: (15, 3) joints.
    """
    from .body import PART_NAMES
    from .kinematics import fit_to_joints

    truth = np.asarray(truth, dtype=float)
    best = fit_to_joints(fitted.body, truth, fitted)

    def error(state) -> float:
        return float(np.linalg.norm(state.joints() - truth, axis=1).mean())

    def put(names) -> float:
        s = best.copy()
        for name in names:
            if name == "root":
                s.root = fitted.root.copy()
            elif name == "rotation":
                s.set_root_rotation(fitted.R)
            else:
                k = PART_NAMES.index(name)
                s.dirs[k] = fitted.dirs[k]
        return error(s) - floor

    floor = error(best)
    out = {"fit": error(fitted), "floor": floor}
    out.update({name: put([name]) for name in ("root", "rotation", *PART_NAMES[1:])})
    out["torso"] = put(["root", "rotation", "chest"])  # the three together: their errors partly cancel
    out["limbs"] = put([n for n in PART_NAMES[2:]])  # the head and the eight limb axes together
    return out


def mean_sources(frames: Sequence[tuple], below: float = 0.1) -> tuple[dict[str, float], int, int]:
    """``error_sources`` averaged (mm) over the frames whose fit's own joints are within ``below`` (m, mean over the
    joints) of the truth; with how many frames that was and how many had a pose. ``frames``: (body, Pose or None,
    true joints (15, 3)) per frame; the dict is empty when no frame is within."""
    from .kinematics import state_from_pose

    rows, total = [], 0
    for body, pose, truth in frames:
        if pose is None:
            continue
        total += 1
        if np.linalg.norm(pose.joints - truth, axis=1).mean() < below:
            rows.append(error_sources(state_from_pose(body, pose), truth))
    mean = {k: float(np.mean([r[k] for r in rows])) * 1000 for k in rows[0]} if rows else {}
    return mean, len(rows), total


def sources_table(mean: dict[str, float], used: int, total: int, label: str = "improved", below: float = 0.1) -> list[str]:
    """Markdown rows of ``mean_sources``: the fit's error, the floor, and how much each of the fit's values adds
    alone; [] when no frame was within ``below``."""
    from .body import PART_NAMES

    if not mean:
        return []
    signed = lambda name: f"{round(mean[name], 1) + 0.0:+.1f}"  # noqa: E731 - no "-0.0"
    return [f"| where the error comes from ({label}, {used} of {total} frames within {below * 1000:.0f} mm) | mm |",
            "|---|---|", f"| the fit (its own joints) | {mean['fit']:.1f} |",
            f"| the model posed to the true joints, the same body (the floor) | {mean['floor']:.1f} |",
            *(f"| + the fit's {name.replace('_', ' ')}{' axis' if name in PART_NAMES else ''} alone | {signed(name)} |"
              for name in ("root", "rotation", *PART_NAMES[1:])),
            f"| + the fit's root, rotation and chest axis together | {signed('torso')} |",
            f"| + the fit's head and limb axes together | {signed('limbs')} |"]


def worst_frames(frame_error: np.ndarray, count: int = 5) -> list[int]:
    """Positions of the ``count`` worst frames: failed ones first, then by falling error."""
    fe = np.nan_to_num(np.asarray(frame_error, dtype=float), nan=np.inf)
    order = np.argsort(-fe, kind="stable")
    return [int(i) for i in order[:count]]


@dataclass(frozen=True)
class Evaluation:
    """All accuracy figures of one sequence (errors in millimetres, shares in [0, 1])."""

    frames: int
    failed: int
    mpjpe_mm: float
    per_joint_mm: dict[str, float]
    per_joint_bias_mm: dict[str, list[float]]  # mean (estimate - truth) vector: a large one is a convention mismatch
    pck: dict[str, float]  # "50mm" -> share of joints within 50 mm
    pcp: float
    per_limb_pcp: dict[str, float]
    swapped: dict[str, int]  # "arms"/"legs" -> frames whose left and right are exchanged
    swapped_frames: dict[str, list[int]]  # "arms"/"legs" -> those frames' indices
    coverage_min: float
    coverage_median: float
    worst: list[dict]  # [{"index": frame index, "error_mm": float or None (failed)}]
    frame_error_mm: list[float | None]  # per frame; None = failed

    def to_dict(self) -> dict:
        """A JSON-ready dict (NaN becomes None)."""
        from dataclasses import asdict

        return json_ready(asdict(self))


def json_ready(value):
    """``value`` with every non-finite float replaced by None (JSON has no NaN), containers copied."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _mm(x: float) -> float:
    return float(x) * 1000.0


def evaluate(pred: np.ndarray, truth: np.ndarray, frame_coverage: np.ndarray | None = None,
             indices: Sequence[int] | None = None, worst: int = 5) -> Evaluation:
    """Every figure of ``reebpose evaluate`` for one sequence.

    Parameters
    ----------
    pred, truth : (F, 15, 3) metres; NaN rows of ``pred`` are failed frames.
    frame_coverage : (F,) E_f per frame (NaN where unknown), or None.
    indices : (F,) the frame numbers to report (worst frames), default 0..F-1.
    worst : how many worst frames to list.
    """
    errors = joint_errors(pred, truth)
    fe = frame_errors(errors)
    indices = list(range(len(fe))) if indices is None else [int(i) for i in indices]
    cov = np.full(len(fe), np.nan) if frame_coverage is None else np.asarray(frame_coverage, dtype=float)
    finite_cov = cov[np.isfinite(cov)]
    limbs = limb_correct(pred, truth)
    swaps = detect_swaps(pred, truth)
    return Evaluation(
        frames=len(fe),
        failed=int(np.sum(~np.isfinite(fe))),
        mpjpe_mm=_mm(mpjpe(errors)),
        per_joint_mm={n: _mm(e) for n, e in zip(JOINT_NAMES, per_joint_mpjpe(errors))},
        per_joint_bias_mm={n: [_mm(c) for c in b] for n, b in zip(JOINT_NAMES, per_joint_bias(pred, truth))},
        pck={f"{round(t * 1000)}mm": pck(errors, t) for t in PCK_THRESHOLDS},
        pcp=float(limbs.mean()) if limbs.size else float("nan"),
        per_limb_pcp={n: float(c) for n, c in zip(LIMB_NAMES, limbs.mean(axis=0))} if limbs.size else {},
        swapped={g: int(swaps[:, k].sum()) for k, g in enumerate(SWAP_GROUPS)},
        swapped_frames={g: [indices[i] for i in np.flatnonzero(swaps[:, k])] for k, g in enumerate(SWAP_GROUPS)},
        coverage_min=float(finite_cov.min()) if finite_cov.size else float("nan"),
        coverage_median=float(np.median(finite_cov)) if finite_cov.size else float("nan"),
        worst=[{"index": indices[i], "error_mm": _mm(fe[i])} for i in worst_frames(fe, worst)],
        frame_error_mm=[_mm(e) for e in fe],
    )


def evaluate_results(results: Sequence[FrameResult], truth: GroundTruth, worst: int = 5) -> Evaluation:
    """``evaluate`` for a sequence's results; each result is compared with truth frame ``result.index``."""
    indices = [r.index for r in results]
    outside = [i for i in indices if not 0 <= i < truth.frames]
    if outside:
        raise FormatError(f"the poses have frames {outside[:5]} that the ground truth (frames 0..{truth.frames - 1}) lacks")
    pred, cov = stack_results(results)
    return evaluate(pred, truth.joints[indices], cov, indices=indices, worst=worst)
