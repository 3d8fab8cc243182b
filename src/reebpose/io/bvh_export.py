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
from ..core import JOINT_INDEX, UP_AXES, FrameResult
from ..errors import EstimationError, FormatError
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
    for what, axis in (("world up", world_up), ("BVH up", up)):
        if axis not in UP_AXES:
            raise FormatError(f"{what} axis must be one of {list(UP_AXES)}, got {axis!r}")
    e = np.eye(3)
    to_y = {"z": np.array([e[0], e[2], -e[1]]), "y": e, "x": np.array([e[1], e[0], -e[2]])}[world_up]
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


def _swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation taking unit vector ``a`` to the direction of ``b``."""
    norm = np.linalg.norm(b)
    if norm < 1e-12:
        return np.eye(3)
    b = b / norm
    axis, c = np.cross(a, b), float(np.dot(a, b))
    s = np.linalg.norm(axis)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        other = np.eye(3)[np.argmin(np.abs(a))]  # half turn about an axis square to a
        k = np.cross(a, other)
        k /= np.linalg.norm(k)
        return 2 * np.outer(k, k) - np.eye(3)
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def _root_frame(j: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """(3, 3) the root's rotation: rest axes (left, up, forward) onto the pelvis's current ones."""
    left = j[JOINT_INDEX["left_hip"]] - j[JOINT_INDEX["right_hip"]]
    up = j[JOINT_INDEX["neck"]] - j[JOINT_INDEX["pelvis"]]
    if np.linalg.norm(left) < 1e-9:
        return np.eye(3)
    x = left / np.linalg.norm(left)
    y = up - np.dot(up, x) * x
    y = y / np.linalg.norm(y) if np.linalg.norm(y) > 1e-9 else rest[1]
    current = np.stack([x, y, np.cross(x, y)], axis=1)
    return current @ rest.T


def solve_rotations(joints: np.ndarray, rest_axes: np.ndarray) -> np.ndarray:
    """(F, J, 3, 3) local rotation of each BVH joint per frame, for joints (F, 15, 3) in BVH coordinates.

    ``rest_axes`` (3, 3) has rows left, up, forward of the rest pose in BVH coordinates.
    """
    rest_dirs = _REST_DIR @ rest_axes
    local = np.zeros((len(joints), len(SKELETON), 3, 3))
    for f, jf in enumerate(joints):
        world = [None] * len(SKELETON)
        for j, parent in enumerate(_PARENT):
            if parent is None:
                local[f, j] = world[j] = _root_frame(jf, rest_axes)
                continue
            bone = jf[_AIM[j]] - jf[_AT[j]]
            local[f, j] = _swing(rest_dirs[j], world[parent].T @ bone)
            world[j] = world[parent] @ local[f, j]
    return local


def forward_kinematics(root: np.ndarray, local: np.ndarray, bones: np.ndarray) -> np.ndarray:
    """(F, 15, 3) body joints from root positions (F, 3), local rotations (F, J, 3, 3) and rest bones (J, 3).

    ``bones[j]`` is the rest vector from BVH joint j to the joint it aims at (its children's
    OFFSET, or its End Site); the root's is zero.
    """
    F, J = len(root), len(SKELETON)
    pos, world = np.zeros((F, J, 3)), np.zeros((F, J, 3, 3))
    out = np.zeros((F, len(JOINT_INDEX), 3))
    for j, parent in enumerate(_PARENT):
        if parent is None:
            pos[:, j], world[:, j] = root, local[:, j]
        else:
            pos[:, j] = pos[:, parent] + np.einsum("fab,b->fa", world[:, parent], bones[parent])
            world[:, j] = world[:, parent] @ local[:, j]
        out[:, _AT[j]] = pos[:, j]
        if _AIM[j] is not None:
            out[:, _AIM[j]] = pos[:, j] + np.einsum("fab,b->fa", world[:, j], bones[j])
    return out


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

    Returns the text, the largest FK error in metres (file vs ``joints``) and the (J,) rest lengths.
    """
    if units not in UNITS:
        raise FormatError(f"BVH units must be one of {list(UNITS)}, got {units!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise FormatError(f"BVH frame rate must be a positive number of frames per second, got {fps!r}")
    joints = np.asarray(joints, dtype=float)
    M = world_to_bvh(world_up, up)
    rest_axes = to_y_to(up).T  # rows: left, up, forward in the file's frame
    local_joints = joints @ M.T
    lengths = rest_lengths(local_joints)
    bones = (_REST_DIR @ rest_axes) * lengths[:, None]
    local = solve_rotations(local_joints, rest_axes)
    root = local_joints[:, JOINT_INDEX["pelvis"]]
    fk_error = float(np.max(np.linalg.norm(forward_kinematics(root, local, bones) - local_joints, axis=-1)))
    scale = UNITS[units]
    angles = _euler_zxy(local)
    lines = _hierarchy_lines(bones * scale)
    lines += ["MOTION", f"Frames: {len(joints)}", f"Frame Time: {1.0 / fps:.8f}"]
    for f in range(len(joints)):
        lines.append(_fmt(root[f] * scale) + " " + _fmt(angles[f], 5))
    return "\n".join(lines) + "\n", fk_error, lengths


def write_poses_bvh(results: Sequence[FrameResult], path: str | Path, fps: float, world_up: str | None = "z",
                    params: BvhParams = BvhParams()) -> BvhExport:
    """Write ``poses.bvh``: one BVH frame per result, failed frames filled with the nearest good pose.

    Parameters
    ----------
    results : the frames in order (``FrameResult.pose.joints`` (15, 3), metres, are the cylinders' ends).
    fps : frames per second of the sequence.
    world_up : the up axis of the poses' world ("x", "y", "z"; None = "z", the studio default).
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
