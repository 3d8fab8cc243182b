"""Retarget BVH motion onto the anny body's ``cmu_mb`` rig.

Each mapped anny bone takes the world rotation of its BVH joint (from the
BVH rest pose), after a rest-pose correction (the smallest rotation taking
the anny rest bone onto the BVH rest segment: T-pose vs A-pose), then a
final smallest rotation that lays it exactly along the BVH segment of that
frame (the segments of files whose position channels move joints). Bones
without a BVH partner follow their parent rigidly.

The pelvis offset bones (``LHipJoint``/``RHipJoint``, Hips -> hip joint) are
NOT aligned by default: anny's hip joints sit at other offsets from the
pelvis than the actor's, and laying the offset bones along the actor's
swings anny's thighs inward into each other (``align_hip_offsets=True``
shows it; :func:`reebpose.synth.inside.overlap_volume` measures it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.bvh import BvhMotion, forward_kinematics, guess_scale, guess_up, rest_positions, rotation_between, up_rotation
from .body import Body

#: 3ds Max / CMU-ASF-style names -> the MotionBuilder-style names of the cmu_mb rig (both sides).
_MAX_STYLE = {
    "{S}Hip": "{S}UpLeg", "{S}Knee": "{S}Leg", "{S}Ankle": "{S}Foot", "{S}Toe": "{S}ToeBase",
    "{S}Collar": "{S}Shoulder", "{S}Shoulder": "{S}Arm", "{S}Elbow": "{S}ForeArm", "{S}Wrist": "{S}Hand",
    "{s}hand": "{S}FingerBase", "{s}Fingers": "{S}HandIndex1",
    "lowerback": "LowerBack", "Chest": "Spine", "Chest2": "Spine1", "lowerneck": "Neck", "Neck": "Neck1",
}
#: anny bone -> (BVH joint, candidate BVH segment ends): the first end present and at least
#: MIN_SEGMENT away wins; None = the joint's only child. Blender exports give some joints
#: zero-length segments (Spine1 -> Neck, LeftHand -> LeftFingerBase in cmu_55_01).
BONE_MAP: dict[str, tuple[str, tuple[str | None, ...]]] = {
    "LowerBack": ("LowerBack", ("Spine",)), "Spine": ("Spine", ("Spine1",)), "Spine1": ("Spine1", ("Neck",)),
    "Neck": ("Neck", ("Neck1",)), "Neck1": ("Neck1", ("Head",)), "Head": ("Head", (None,)),
    **{f"{S}{b}": (f"{S}{b}", tuple(None if c is None else f"{S}{c}" for c in ends)) for S in ("Left", "Right") for b, ends in (
        ("Shoulder", ("Arm",)), ("Arm", ("ForeArm",)), ("ForeArm", ("Hand",)), ("Hand", ("FingerBase", "HandIndex1")),
        ("UpLeg", ("Leg",)), ("Leg", ("Foot",)), ("Foot", ("ToeBase",)), ("ToeBase", (None,)))},
}
HIP_OFFSETS = {"LHipJoint": ("LHipJoint", (None,)), "RHipJoint": ("RHipJoint", (None,))}
MIN_SEGMENT = 0.01  # metres: a BVH segment shorter than this gives no direction


@dataclass(frozen=True, eq=False)
class Retargeted:
    """The anny rig posed by a BVH clip, frame by frame (world metres, z up)."""

    rotations: np.ndarray  # (F, B, 3, 3) each anny bone's world rotation from its rest pose
    root: np.ndarray  # (F, 3) the anny root bone's head (Hips)
    mapped: tuple[str, ...]  # the anny bones laid along BVH segments
    directions: np.ndarray  # (F, M, 3) unit BVH segment direction of each mapped bone
    bvh_joints: np.ndarray  # (F, J, 3) the BVH joints, moved and scaled like the body
    bvh_names: tuple[str, ...]  # (J,) the BVH's own joint names
    scale: float  # anny leg length / actor leg length


def canonical_names(motion: BvhMotion) -> dict[str, int]:
    """MotionBuilder-style joint name -> BVH joint index, whatever convention the file uses."""
    bare = {n.split(":")[-1]: j for j, n in enumerate(motion.names) if not motion.end_site[j]}
    if "LeftForeArm" in bare or "LeftElbow" not in bare:
        return bare
    table = {}
    for S, s in (("Left", "l"), ("Right", "r")):
        table.update({k.format(S=S, s=s): v.format(S=S, s=s) for k, v in _MAX_STYLE.items()})
    return {table.get(n, n): j for n, j in bare.items()}


def retarget(motion: BvhMotion, body: Body, align_hip_offsets: bool = False, frames=None) -> Retargeted:
    """Pose ``body`` by ``motion`` (all frames, or ``frames``: a slice or indices).

    The body stands on the floor z = 0 (its feet's lowest point over the whole
    clip, 1st percentile), and its root moves like the actor's, scaled by
    the ratio of the leg lengths.
    """
    names = canonical_names(motion)
    missing = [n for n in ("Hips", "LeftUpLeg", "RightUpLeg", "LeftLeg", "LeftFoot") if n not in names]
    if missing:
        raise InputError(f"{motion.source}: cannot retarget: no joints for {missing}; joints are {list(motion.names)}")
    A, unit = up_rotation(guess_up(motion)), guess_scale(motion)
    pos_f, rot_f = forward_kinematics(motion)
    pos = unit * pos_f @ A.T
    rest = unit * rest_positions(motion) @ A.T
    pairs = _pairs(motion, rest, body, names, {**BONE_MAP, **(HIP_OFFSETS if align_hip_offsets else {})})
    R, dirs = _rotations(body, pairs, A @ rot_f @ A.T, pos, rest, names)  # BVH rotations from its rest pose, world axes
    leg = ("LeftUpLeg", "LeftLeg", "LeftFoot")
    scale = _leg_length(body.rest_heads, [body.bone(n) for n in leg]) / _leg_length(rest, [names[n] for n in leg])
    hips = pos[:, names["Hips"]]
    root = scale * hips
    root[:, 2] -= _floor(body, R, root)
    sel = np.arange(motion.frames)[frames if frames is not None else slice(None)]
    bvh_joints = root[sel, None] + scale * (pos[sel] - hips[sel, None])
    return Retargeted(R[sel], root[sel], tuple(b for b, _, _ in pairs), dirs[sel], bvh_joints, motion.names, float(scale))


def _rotations(body: Body, pairs: list, G_bvh: np.ndarray, pos: np.ndarray, rest: np.ndarray, names: dict) -> tuple:
    """(F, B, 3, 3) anny bone rotations and (F, M, 3) the BVH directions of the mapped bones."""
    C0 = _facing_correction(body, rest, names)
    n_f, n_b = len(pos), len(body.bone_names)
    R = np.empty((n_f, n_b, 3, 3))
    R[:, 0] = G_bvh[:, names["Hips"]] @ C0
    dirs = np.empty((n_f, len(pairs), 3))
    mapped = {b: (m, j, k) for m, (b, j, k) in enumerate(pairs)}
    for b in range(1, n_b):  # the rig is ordered parents first
        if body.bone_names[b] not in mapped:
            R[:, b] = R[:, body.parents[b]]
            continue
        m, j, k = mapped[body.bone_names[b]]
        r_anny = body.rest_tails[b] - body.rest_heads[b]
        Rb = G_bvh[:, j] @ rotation_between((C0 @ r_anny)[None], (rest[k] - rest[j])[None])[0] @ C0
        d = pos[:, k] - pos[:, j]
        d = np.where(np.linalg.norm(d, axis=1, keepdims=True) > 1e-9, d, Rb @ r_anny)  # a collapsed segment: keep Rb
        dirs[:, m] = d / np.linalg.norm(d, axis=1, keepdims=True)
        R[:, b] = rotation_between(Rb @ r_anny, d) @ Rb
    return R, dirs


def rig_points(body: Body, rotations: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Posed bone heads and tails (F, B, 3) by forward kinematics alone (no skinning)."""
    heads = np.empty(rotations.shape[:2] + (3,))
    heads[:, 0] = root
    for b in range(1, len(body.bone_names)):
        p = body.parents[b]
        heads[:, b] = heads[:, p] + rotations[:, p] @ (body.rest_heads[b] - body.rest_heads[p])
    tails = heads + np.einsum("fbij,bj->fbi", rotations, body.rest_tails - body.rest_heads)
    return heads, tails


_FOOT_POINTS = [(f"{S}{b}", e) for S in ("Left", "Right") for b, e in (("Foot", 0), ("ToeBase", 0), ("ToeBase", 1))]


def _floor(body: Body, rotations: np.ndarray, root: np.ndarray) -> float:
    """The floor's height under the posed rig: the feet's lowest points, less their rest height above the soles."""
    heads, tails = rig_points(body, rotations, root)
    idx = [body.bone(n) for n, _ in _FOOT_POINTS]
    ends = np.array([e for _, e in _FOOT_POINTS], dtype=bool)
    pts = np.where(ends[None, :, None], tails[:, idx], heads[:, idx])
    rest = np.where(ends[:, None], body.rest_tails[idx], body.rest_heads[idx])
    lift = pts[..., 2] - (rest[:, 2] - body.rest_vertices[:, 2].min())  # where each point's sole would be
    return float(np.percentile(lift.min(axis=1), 1.0))


def _pairs(motion: BvhMotion, rest: np.ndarray, body: Body, names: dict[str, int], table: dict) -> list[tuple[str, int, int]]:
    out = []
    for bone, (joint, ends) in table.items():
        if bone not in body.bone_names or joint not in names:
            continue
        j = names[joint]
        for end in ends:
            kids = motion.children(j)
            k = (kids[0] if len(kids) == 1 else None) if end is None else names.get(end)
            if k is not None and np.linalg.norm(rest[k] - rest[j]) >= MIN_SEGMENT:
                out.append((bone, j, k))
                break
    return out


def _facing_correction(body: Body, rest: np.ndarray, names: dict[str, int]) -> np.ndarray:
    """(3, 3) the turn about z taking anny's rest facing to the actor's rest facing (hip to hip)."""
    a = body.rest_heads[body.bone("LeftUpLeg")] - body.rest_heads[body.bone("RightUpLeg")]
    b = rest[names["LeftUpLeg"]] - rest[names["RightUpLeg"]]
    a[2] = b[2] = 0.0
    return rotation_between(a[None], b[None])[0]


def _leg_length(points: np.ndarray, chain: list[int]) -> float:
    return float(sum(np.linalg.norm(points[b] - points[a]) for a, b in zip(chain[:-1], chain[1:])))
