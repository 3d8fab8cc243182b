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

#: A limb joint's word (lower case, no separators or side) -> its part in the MotionBuilder-style names of the
#: cmu_mb rig, whatever convention the file uses: MotionBuilder (LeftUpLeg, LeftArm), 3ds Max / Biovision
#: (LeftHip, LeftElbow, LeftUpArm), CMU's ASF (lfemur, lhumerus), SMPL (L_Knee, left_wrist), Unity (LeftUpperLeg),
#: Blender's rigify (thigh.L, upper_arm.L). "shoulder", "hand" and "foot" depend on the file (``_limb_names``).
_LIMB_WORDS = {
    "upleg": "UpLeg", "upperleg": "UpLeg", "thigh": "UpLeg", "femur": "UpLeg", "hip": "UpLeg",
    "leg": "Leg", "lowerleg": "Leg", "lowleg": "Leg", "knee": "Leg", "shin": "Leg", "calf": "Leg", "tibia": "Leg",
    "ankle": "Foot", "foot": "Foot", "toebase": "ToeBase", "toe": "ToeBase", "toes": "ToeBase",
    "collar": "Shoulder", "clavicle": "Shoulder", "shoulder": "Shoulder",
    "arm": "Arm", "uparm": "Arm", "upperarm": "Arm", "humerus": "Arm",
    "forearm": "ForeArm", "lowarm": "ForeArm", "lowerarm": "ForeArm", "elbow": "ForeArm", "radius": "ForeArm",
    "wrist": "Hand", "hand": "Hand", "hipjoint": "HipJoint",
}
#: The limbs' parts the rig needs by name (``retarget`` refuses a file without them; with them the names are read as they are).
_MB_LIMBS = ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftArm", "LeftForeArm", "RightUpLeg", "RightLeg", "RightFoot")
_ROOT_WORDS = ("hips", "pelvis", "hip", "root")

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
    """MotionBuilder-style joint name -> BVH joint index, whatever convention the file uses.

    A file with the MotionBuilder limbs' names (``_MB_LIMBS``, after any ``namespace:`` prefix) is read as it is.
    Otherwise each limb joint is told by its side (a ``left`` / ``l`` / ``right`` / ``r`` before or after the word)
    and its word (``_LIMB_WORDS``); the root is the joint named hips, pelvis, hip or root (else the file's first),
    the head the joint named head, and the joints between them are the spine (the neck where named so), laid on
    the rig's LowerBack, Spine, Spine1, Neck, Neck1 (``_spine_names``). Joints not told keep their own names.
    """
    bare = {n.split(":")[-1].split("|")[-1]: j for j, n in enumerate(motion.names) if not motion.end_site[j]}
    if all(n in bare for n in _MB_LIMBS):
        return bare
    told = _limb_names(bare)
    root = next((j for w in _ROOT_WORDS for n, j in bare.items() if n.lower() == w), min(bare.values(), default=0))
    head = next((j for n, j in bare.items() if _squash(n) == "head"), None)
    spine = {} if head is None else _spine_names(motion, root, head)
    named = {*told.values(), *spine.values(), root, *(() if head is None else (head,))}
    out = {n: j for n, j in bare.items() if j not in named}  # a told joint answers to its rig name only
    out.update(told)
    out.update(spine)
    out["Hips"] = root
    if head is not None:
        out["Head"] = head
    return out


def _squash(name: str) -> str:
    """A joint name in lower case, without separators."""
    return "".join(c for c in name.lower() if c.isalnum())


def _side_word(name: str) -> tuple[str, str] | None:
    """("Left" | "Right", limb word) when ``name`` is a side and a ``_LIMB_WORDS`` word (either order)."""
    low = _squash(name)
    for side, marks in (("Left", ("left", "l")), ("Right", ("right", "r"))):
        for mark in marks:
            if low.startswith(mark) and low[len(mark):] in _LIMB_WORDS:
                return side, low[len(mark):]
            if low.endswith(mark) and low[: -len(mark)] in _LIMB_WORDS:
                return side, low[: -len(mark)]
    return None


def _limb_names(bare: dict[str, int]) -> dict[str, int]:
    """The limb joints' rig names. "shoulder" is the upper arm where the side has no other upper-arm word (3ds Max,
    SMPL: shoulder, elbow, wrist), else the clavicle; "hand" is the fingers' base where a wrist is named, and
    "foot" the toes where an ankle is."""
    words: dict[str, dict[str, int]] = {"Left": {}, "Right": {}}
    for n, j in bare.items():
        sw = _side_word(n)
        if sw is not None:
            words[sw[0]].setdefault(sw[1], j)
    out = {}
    for side, got in words.items():
        for word, j in got.items():
            part = _LIMB_WORDS[word]
            if word == "shoulder" and not any(_LIMB_WORDS[w] == "Arm" for w in got if w != "shoulder"):
                part = "Arm"
            elif word == "hand" and "wrist" in got:
                part = "FingerBase"
            elif word == "foot" and "ankle" in got:
                part = "ToeBase"
            name = (side[0] if part == "HipJoint" else side) + part  # the rig's hip offsets: LHipJoint, RHipJoint
            out.setdefault(name, j)
    return out


def _spine_names(motion: BvhMotion, root: int, head: int) -> dict[str, int]:
    """The joints from ``root`` up to ``head`` on the rig's spine: the ones named neck on Neck and Neck1 (one neck:
    both, so the neck bends as one), the rest on LowerBack, Spine and Spine1 (first, middle, last)."""
    path, j = [], int(motion.parents[head])
    while j >= 0 and j != root:
        path.append(j)
        j = int(motion.parents[j])
    if j != root:
        return {}
    path = path[::-1]
    necks = [j for j in path if "neck" in _squash(motion.names[j])]
    trunk = [j for j in path if j not in necks]
    out = {}
    if trunk:
        out.update(LowerBack=trunk[0], Spine=trunk[(len(trunk) - 1) // 2] if len(trunk) > 2 else trunk[0], Spine1=trunk[-1])
    if necks:
        out.update(Neck=necks[0], Neck1=necks[-1])
    return out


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
