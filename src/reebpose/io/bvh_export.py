"""Write fitted poses as a Biovision hierarchy (``poses.bvh``), importable by Blender.

The hierarchy is the 11-part body model (pelvis, chest, head, upper arms, forearms, thighs,
shanks) plus four short links (the collars from the neck to each shoulder, and the hip links
from the pelvis to each hip) so that every joint's rotation aims exactly one bone. The rest
skeleton is a T-pose (Y up, facing +Z, the person's left along +X) built from the median
segment lengths; each frame's rotations turn every bone from its rest direction to its fitted
direction with the smallest rotation relative to its parent (no twist about the bone, which
the cylinder model does not define), so forward kinematics gives back the fitted joints
exactly when the segment lengths stay constant, as they do for one fitted body model.
The root's rotation is the pelvis frame: hip line, and the spine made square to it.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..config import BvhParams
from ..core import JOINT_INDEX, UP_AXES, WORLD_AXES, FrameResult
from ..errors import EstimationError, FormatError
from ..kinematics import joints_frame
from .atomic import atomic_write_text

#: BVH joints: (name, parent, the body joint it sits on, the body joint its bone aims at, rest direction).
#: Rest directions are in the Y-up frame; a bone whose aim has no further joint ends in an End Site.
SKELETON: tuple[tuple[str, str | None, str, str | None, tuple[float, float, float]], ...] = (
    ("Hips", None, "pelvis", None, (0, 0, 0)),
    ("Spine", "Hips", "pelvis", "neck", (0, 1, 0)),
    ("Head", "Spine", "neck", "head", (0, 1, 0)),
    ("LeftShoulder", "Spine", "neck", "left_shoulder", (1, 0, 0)),
    ("LeftArm", "LeftShoulder", "left_shoulder", "left_elbow", (1, 0, 0)),
    ("LeftForeArm", "LeftArm", "left_elbow", "left_wrist", (1, 0, 0)),
    ("RightShoulder", "Spine", "neck", "right_shoulder", (-1, 0, 0)),
    ("RightArm", "RightShoulder", "right_shoulder", "right_elbow", (-1, 0, 0)),
    ("RightForeArm", "RightArm", "right_elbow", "right_wrist", (-1, 0, 0)),
    ("LeftHipJoint", "Hips", "pelvis", "left_hip", (1, 0, 0)),
    ("LeftUpLeg", "LeftHipJoint", "left_hip", "left_knee", (0, -1, 0)),
    ("LeftLeg", "LeftUpLeg", "left_knee", "left_ankle", (0, -1, 0)),
    ("RightHipJoint", "Hips", "pelvis", "right_hip", (-1, 0, 0)),
    ("RightUpLeg", "RightHipJoint", "right_hip", "right_knee", (0, -1, 0)),
    ("RightLeg", "RightUpLeg", "right_knee", "right_ankle", (0, -1, 0)),
)
BVH_NAMES: tuple[str, ...] = tuple(s[0] for s in SKELETON)
_PARENT = [None if s[1] is None else BVH_NAMES.index(s[1]) for s in SKELETON]
_AT = np.array([JOINT_INDEX[s[2]] for s in SKELETON])
_AIM = [None if s[3] is None else JOINT_INDEX[s[3]] for s in SKELETON]
_REST_DIR = np.array([s[4] for s in SKELETON], dtype=float)
_HAS_CHILD = [any(p == j for p in _PARENT) for j in range(len(SKELETON))]

UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0, "in": 1.0 / 0.0254}
ROTATION_ORDER = "ZXY"  # the channel order of CMU's and most BVH files


@dataclass(frozen=True)
class BvhExport:
    """What ``write_poses_bvh`` wrote."""

    path: Path
    frames: int
    filled: dict[int, int] = field(default_factory=dict)  # failed frame index -> index of the good frame copied
    max_fk_error: float = 0.0  # metres: largest joint distance between FK of the file and the fitted joints
    lengths: dict[str, float] = field(default_factory=dict)  # rest bone lengths, metres, by BVH joint name


def world_to_bvh(world_up: str, up: str = "y") -> np.ndarray:
    """(3, 3) rotation taking world coordinates (up axis ``world_up``) to the BVH file's (up axis ``up``)."""
    for what, axis, allowed in (("world up", world_up, WORLD_AXES), ("BVH up", up, UP_AXES)):
        if axis not in allowed:
            raise FormatError(f"{what} axis must be one of {list(allowed)}, got {axis!r}")
    e = np.eye(3)
    to_y = {"z": np.array([e[0], e[2], -e[1]]), "y": e, "x": np.array([e[1], e[0], -e[2]]),  # rows: the world's axes
            "-z": np.array([e[0], -e[2], e[1]]), "-y": np.array([e[0], -e[1], -e[2]]), "-x": np.array([e[1], -e[0], e[2]])}[world_up]
    return to_y if up == "y" else to_y_to(up) @ to_y


def to_y_to(up: str) -> np.ndarray:
    """(3, 3) rotation taking a Y-up frame (left +X) to one with ``up`` as up and X kept where it can be."""
    if up == "y":
        return np.eye(3)
    if up == "z":
        return np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # +90 deg about X: +Y -> +Z
    return np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])  # -90 deg about Z: +Y -> +X


def fill_failed(results: Sequence[FrameResult]) -> tuple[np.ndarray, dict[int, int]]:
    """(F, 15, 3) joints of every result, a failed frame copying the nearest good one (earlier on a tie).

    Returns the joints and ``{failed frame index: index of the frame copied}``.
    """
    good = [i for i, r in enumerate(results) if r.ok and r.pose is not None]
    if not good:
        raise EstimationError(f"poses.bvh: none of the {len(results)} frames has a pose, so there is nothing to export")
    good_arr = np.array(good)
    joints, filled = [], {}
    for i, r in enumerate(results):
        src = i if i in good else int(good_arr[np.argmin(np.abs(good_arr - i))])
        if src != i:
            filled[r.index] = results[src].index
        joints.append(results[src].pose.joints)
    return np.array(joints), filled


def rest_lengths(joints: np.ndarray) -> np.ndarray:
    """(J,) median length over the frames of the bone each BVH joint aims (0 for the root)."""
    out = np.zeros(len(SKELETON))
    for j, aim in enumerate(_AIM):
        if aim is not None:
            out[j] = np.median(np.linalg.norm(joints[:, aim] - joints[:, _AT[j]], axis=-1))
    return out


#: Columns (right, forward, up) of ``kinematics.joints_frame`` to the BVH root's (left, up, forward).
_TO_LEFT_UP_FORWARD = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def _root_frame(j: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """(3, 3) the root's rotation: rest axes (left, up, forward) onto the pelvis's current ones (the joints' own
    frame, ``kinematics.joints_frame``); no turn when the hips coincide or the spine lies along the hip line."""
    current = joints_frame(j) @ _TO_LEFT_UP_FORWARD
    if abs(np.linalg.det(current)) < 0.5:  # degenerate: a zero axis leaves the frame singular
        return np.eye(3)
    return current @ rest  # takes each rest axis (a row of rest) to the current one (a column of current)


def solve_rotations(joints: np.ndarray, rest_axes: np.ndarray) -> np.ndarray:
    """(F, J, 3, 3) local rotation of each BVH joint per frame, for joints (F, 15, 3) in BVH coordinates.

    ``rest_axes`` (3, 3) has rows left, up, forward of the rest pose in BVH coordinates. Each bone
    turns from its rest direction by the smallest rotation in its parent's frame (no twist).
    """
    from .bvh import rotation_between

    rest_dirs = _REST_DIR @ rest_axes
    F, J = len(joints), len(SKELETON)
    local, world = np.zeros((F, J, 3, 3)), np.zeros((F, J, 3, 3))
    for j, parent in enumerate(_PARENT):
        if parent is None:
            local[:, j] = world[:, j] = [_root_frame(jf, rest_axes) for jf in joints]
            continue
        bone = joints[:, _AIM[j]] - joints[:, _AT[j]]
        in_parent = np.einsum("fba,fb->fa", world[:, parent], bone)  # world[parent].T @ bone
        rest = np.broadcast_to(rest_dirs[j], in_parent.shape)
        zero = np.linalg.norm(in_parent, axis=1) < 1e-12  # a bone of no length keeps its rest direction
        local[:, j] = rotation_between(rest, np.where(zero[:, None], rest, in_parent))
        world[:, j] = world[:, parent] @ local[:, j]
    return local


def joints_from_motion(motion, world_up: str = "z", params: BvhParams = BvhParams()) -> np.ndarray:
    """(F, 15, 3) world joints (metres) of a parsed ``poses.bvh`` (``reebpose.io.bvh.BvhMotion``).

    ``world_up`` and ``params`` must be those it was written with (a BVH file records neither).
    """
    from .bvh import forward_kinematics

    pos, _ = forward_kinematics(motion)
    out = np.zeros((motion.frames, len(JOINT_INDEX), 3))
    for j, (name, _parent, at, aim, _rest) in enumerate(SKELETON):
        out[:, JOINT_INDEX[at]] = pos[:, motion.index(name)]
        if aim is not None and not _HAS_CHILD[j]:
            out[:, JOINT_INDEX[aim]] = pos[:, motion.index(f"{name}_end_site")]
    return (out / UNITS[params.units]) @ world_to_bvh(world_up, params.up)  # file -> world: M is a rotation


def _euler_zxy(local: np.ndarray) -> np.ndarray:
    """(F, J, 3) BVH angles in degrees (Z, X, Y) with R = Rz Rx Ry, from (F, J, 3, 3)."""
    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock still gives the same matrix
        angles = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_euler(ROTATION_ORDER, degrees=True)
    return angles.reshape(local.shape[0], local.shape[1], 3)


def _hierarchy_lines(bones: np.ndarray) -> list[str]:
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int, offset: np.ndarray) -> None:
        pad = "  " * depth
        kind = "ROOT" if _PARENT[j] is None else "JOINT"
        channels = "6 Xposition Yposition Zposition" if _PARENT[j] is None else "3"
        lines.extend([f"{pad}{kind} {BVH_NAMES[j]}", f"{pad}{{", f"{pad}  OFFSET {_fmt(offset)}",
                      f"{pad}  CHANNELS {channels} Zrotation Xrotation Yrotation"])
        for child in (c for c, p in enumerate(_PARENT) if p == j):
            emit(child, depth + 1, bones[j])
        if not _HAS_CHILD[j]:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {_fmt(bones[j])}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(0, 0, np.zeros(3))
    return lines


def _fmt(values: np.ndarray, digits: int = 6) -> str:
    rounded = np.round(np.asarray(values, dtype=float).ravel(), digits) + 0.0  # + 0.0 turns -0.0 into 0.0
    return " ".join(f"{v:.{digits}f}" for v in rounded)


def bvh_text(joints: np.ndarray, fps: float, world_up: str = "z", up: str = "y", units: str = "m"
             ) -> tuple[str, float, np.ndarray]:
    """The BVH file of poses (F, 15, 3) in world metres; every frame must have a pose.

    Returns the text, the largest error in metres of the joints that the project's BVH reader gets
    back from the text (``reebpose.io.bvh``: its rounding included) and the (J,) rest lengths.
    """
    if units not in UNITS:
        raise FormatError(f"BVH units must be one of {list(UNITS)}, got {units!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise FormatError(f"BVH frame rate must be a positive number of frames per second, got {fps!r}")
    from .bvh import parse_bvh

    joints = np.asarray(joints, dtype=float)
    M = world_to_bvh(world_up, up)
    rest_axes = to_y_to(up).T  # rows: left, up, forward in the file's frame
    local_joints = joints @ M.T
    lengths = rest_lengths(local_joints)
    scale = UNITS[units]
    local = solve_rotations(local_joints, rest_axes)
    lines = _hierarchy_lines((_REST_DIR @ rest_axes) * lengths[:, None] * scale)
    lines += ["MOTION", f"Frames: {len(joints)}", f"Frame Time: {1.0 / fps:.8f}"]
    root, angles = local_joints[:, JOINT_INDEX["pelvis"]] * scale, _euler_zxy(local)
    lines += [_fmt(root[f]) + " " + _fmt(angles[f], 5) for f in range(len(joints))]
    text = "\n".join(lines) + "\n"
    back = joints_from_motion(parse_bvh(text, "poses.bvh"), world_up, BvhParams(up, units))
    return text, float(np.max(np.linalg.norm(back - joints, axis=-1))), lengths


def write_poses_bvh(results: Sequence[FrameResult], path: str | Path, fps: float, world_up: str | None = "z",
                    params: BvhParams = BvhParams()) -> BvhExport:
    """Write ``poses.bvh``: one BVH frame per result, failed frames filled with the nearest good pose.

    Parameters
    ----------
    results : the frames in order (``FrameResult.pose.joints`` (15, 3), metres, are the cylinders' ends).
    fps : frames per second of the sequence.
    world_up : the up axis of the poses' world ("x", "y", "z", or "-x", "-y", "-z" for a world whose axis points down; None = "z", the studio default).
    params : the file's up axis and units (``BvhParams``: Y up and metres suit Blender's defaults).

    Returns what was written; ``filled`` says which failed frames copy which good one, for poses.json.
    """
    joints, filled = fill_failed(results)
    text, fk_error, lengths = bvh_text(joints, fps, world_up or "z", params.up, params.units)
    path = atomic_write_text(path, text)
    return BvhExport(path, len(joints), filled, fk_error, {n: float(v) for n, v in zip(BVH_NAMES, lengths) if v})


def mark_filled(results: Sequence[FrameResult], filled: dict[int, int]) -> list[FrameResult]:
    """The results with ``extras["bvh_filled_from"]`` set on each failed frame that poses.bvh filled.

    ``poses.json`` writes ``FrameResult.extras`` beside each record, so the mark is kept there.
    """
    return [replace(r, extras={**r.extras, "bvh_filled_from": filled[r.index]}) if r.index in filled else r
            for r in results]
