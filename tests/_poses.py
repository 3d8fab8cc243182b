"""Known poses for the output tests: a standing person and a sequence that moves with fixed bone lengths."""

import numpy as np

from reebpose.core import JOINT_INDEX, JOINT_NAMES

# z up, person's left at +x, facing -y. Upper arm 0.30, forearm 0.25, thigh 0.45, shank 0.45,
# torso 0.5, head 0.25, shoulders 0.2 and hips 0.1 from the mid line (m).
STANDING = {
    "pelvis": (0, 0, 1.0), "neck": (0, 0, 1.5), "head": (0, 0, 1.75),
    "left_shoulder": (0.2, 0, 1.5), "left_elbow": (0.2, 0, 1.2), "left_wrist": (0.2, 0, 0.95),
    "right_shoulder": (-0.2, 0, 1.5), "right_elbow": (-0.2, 0, 1.2), "right_wrist": (-0.2, 0, 0.95),
    "left_hip": (0.1, 0, 1.0), "left_knee": (0.1, 0, 0.55), "left_ankle": (0.1, 0, 0.1),
    "right_hip": (-0.1, 0, 1.0), "right_knee": (-0.1, 0, 0.55), "right_ankle": (-0.1, 0, 0.1),
}
TRUTH = np.array([STANDING[n] for n in JOINT_NAMES], dtype=float)


def rotation(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _turn(j: np.ndarray, names: list[str], about: str, axis, angle: float) -> None:
    idx = [JOINT_INDEX[n] for n in names]
    c = j[JOINT_INDEX[about]]
    j[idx] = (j[idx] - c) @ rotation(axis, angle).T + c


def moving_poses(frames: int = 12) -> np.ndarray:
    """(F, 15, 3) a person who walks along x, turns about z, raises the left arm, bends the right knee
    and leans forward: every bone keeps its length (each change is a rigid turn of a sub-chain)."""
    out = []
    for f in range(frames):
        t = f / max(frames - 1, 1)
        j = TRUTH.copy()
        _turn(j, ["left_elbow", "left_wrist"], "left_shoulder", (0, 1, 0), 2.6 * t)
        _turn(j, ["left_wrist"], "left_elbow", (1, 0, 0), -1.2 * t)
        _turn(j, ["right_ankle"], "right_knee", (1, 0, 0), -1.4 * t)
        _turn(j, ["right_knee", "right_ankle"], "right_hip", (1, 0, 0), 0.7 * t)
        upper = ["neck", "head", "left_shoulder", "left_elbow", "left_wrist",
                 "right_shoulder", "right_elbow", "right_wrist"]
        _turn(j, upper, "pelvis", (1, 0.3, 0), -0.5 * t)
        _turn(j, ["head"], "neck", (0, 1, 0), 0.4 * t)
        _turn(j, list(JOINT_NAMES), "pelvis", (0, 0, 1), 3.0 * t)
        out.append(j + [0.8 * t, 0.1 * t, 0.0])
    return np.array(out)
