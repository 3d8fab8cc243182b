"""The project's own motion: a short keyframed dance routine, ours to redistribute.

Rendered on the anny body it is the bundled sample of ``reebpose demo``. It
holds the poses that make the paper's method struggle: hands on hips, arms
crossed, feet together (touching limbs merge Reeb-graph branches), beside
raised arms, a turn, a kick and a crouch.

Poses are authored as the world direction of each body segment in the
body's own frame (x = the person's left, -y = forward, z = up); each bone
takes the smallest rotation from its rest direction, the keys are slerped
to the frame rate, and the root is lowered or raised every frame so that
the lowest foot point stays on the floor.
"""

from __future__ import annotations

import numpy as np

from ..io.bvh import BvhMotion, forward_kinematics, resample, rotation_between

_ROT = ("Zrotation", "Xrotation", "Yrotation")
#: The skeleton (MotionBuilder names, metres, z up, facing -y, T-pose): joint -> (parent, offset).
_SKELETON: dict[str, tuple[str | None, tuple[float, float, float]]] = {
    "Hips": (None, (0.0, 0.0, 0.95)),
    "LowerBack": ("Hips", (0.0, 0.0, 0.05)), "Spine": ("LowerBack", (0.0, 0.0, 0.14)),
    "Spine1": ("Spine", (0.0, 0.0, 0.13)), "Neck": ("Spine1", (0.0, 0.0, 0.17)),
    "Neck1": ("Neck", (0.0, 0.0, 0.05)), "Head": ("Neck1", (0.0, 0.0, 0.05)),
    **{k: v for S, s in (("Left", 1.0), ("Right", -1.0)) for k, v in {
        f"{S[0]}HipJoint": ("Hips", (0.0, 0.0, 0.0)), f"{S}UpLeg": (f"{S[0]}HipJoint", (s * 0.10, 0.0, -0.06)),
        f"{S}Leg": (f"{S}UpLeg", (0.0, 0.0, -0.41)), f"{S}Foot": (f"{S}Leg", (0.0, 0.0, -0.40)),
        f"{S}ToeBase": (f"{S}Foot", (0.0, -0.13, -0.05)),
        f"{S}Shoulder": ("Spine1", (s * 0.02, 0.0, 0.10)), f"{S}Arm": (f"{S}Shoulder", (s * 0.14, 0.0, -0.02)),
        f"{S}ForeArm": (f"{S}Arm", (s * 0.27, 0.0, 0.0)), f"{S}Hand": (f"{S}ForeArm", (s * 0.25, 0.0, 0.0)),
        f"{S}FingerBase": (f"{S}Hand", (s * 0.03, 0.0, 0.0)), f"{S}HandIndex1": (f"{S}FingerBase", (s * 0.06, 0.0, 0.0)),
    }.items()},
}
_ENDS = {"Head": (0.0, 0.0, 0.15), "LeftToeBase": (0.0, -0.04, 0.0), "RightToeBase": (0.0, -0.04, 0.0),
         "LeftHandIndex1": (0.04, 0.0, 0.0), "RightHandIndex1": (-0.04, 0.0, 0.0)}
#: Which child gives a joint's segment direction (the rest are single-child chains).
_SEGMENT_CHILD = {"Spine1": "Neck", "Hips": "LowerBack"}

_FLAT_FOOT = (0.0, -0.93, -0.36)
_STAND = {"UpLeg": (0.03, 0.0, -1.0), "Leg": (0.03, 0.0, -1.0), "Foot": _FLAT_FOOT}


def _sides(**segments) -> dict[str, tuple[float, float, float]]:
    """Left-side directions (x = the person's left) for both sides, mirrored; 'L_'/'R_' prefixes set one side."""
    out = {}
    for key, d in segments.items():
        if key.startswith(("L_", "R_")):
            out[("Left" if key[0] == "L" else "Right") + key[2:]] = d
        elif key in ("Spine", "Neck", "Head"):
            out.update({"LowerBack": d, "Spine": d, "Spine1": d} if key == "Spine" else {"Neck": d, "Neck1": d} if key == "Neck" else {"Head": d})
        else:
            out[f"Left{key}"] = d
            out[f"Right{key}"] = (-d[0], d[1], d[2])
    return out


_DOWN_ARMS = {"Arm": (0.25, 0.0, -1.0), "ForeArm": (0.15, -0.12, -1.0), "Hand": (0.15, -0.12, -1.0)}
#: (time s, heading deg, (x, y) m, segment directions). Times are on a 2 Hz key grid.
KEYS: list[tuple[float, float, tuple[float, float], dict]] = [
    (0.0, 0.0, (0.0, 0.0), _sides(**_STAND, **_DOWN_ARMS)),
    (0.5, 0.0, (0.0, 0.0), _sides(**_STAND, Arm=(0.5, 0.0, 1.0), ForeArm=(0.4, -0.1, 1.0), Hand=(0.4, -0.1, 1.0))),  # raised arms
    (1.0, 0.0, (0.0, 0.0), _sides(**_STAND, Arm=(0.7, 0.15, -0.7), ForeArm=(-0.6, -0.12, -0.79), Hand=(-0.3, 0.0, -1.0))),  # hands on hips
    (1.5, 90.0, (0.05, 0.0), _sides(**_STAND, Arm=(1.0, 0.0, 0.05), ForeArm=(1.0, 0.0, 0.05), Hand=(1.0, 0.0, 0.05))),  # turn
    (2.0, 180.0, (0.1, 0.0), _sides(**_STAND, Arm=(0.15, -0.6, -0.75), L_ForeArm=(-1.0, -0.15, 0.25), L_Hand=(-1.0, -0.15, 0.25),
                                    R_ForeArm=(1.0, -0.3, 0.05), R_Hand=(1.0, -0.3, 0.05))),  # arms crossed
    (2.5, 180.0, (0.1, 0.1), _sides(L_UpLeg=(0.05, 0.05, -1.0), L_Leg=(0.05, 0.05, -1.0), L_Foot=_FLAT_FOOT,
                                    R_UpLeg=(0.0, -0.85, -0.5), R_Leg=(0.0, -0.95, -0.3), R_Foot=(0.0, -1.0, -0.1),
                                    Spine=(0.0, 0.15, 1.0), Arm=(0.9, -0.2, 0.2), ForeArm=(0.9, -0.3, 0.3), Hand=(0.9, -0.3, 0.3))),  # kick
    (3.0, 180.0, (0.1, 0.0), _sides(UpLeg=(-0.05, 0.0, -1.0), Leg=(-0.04, 0.0, -1.0), Foot=_FLAT_FOOT,
                                    Arm=(0.08, 0.0, -1.0), ForeArm=(0.02, 0.0, -1.0), Hand=(0.02, 0.0, -1.0))),  # feet together
    (3.5, 180.0, (0.1, 0.0), _sides(UpLeg=(0.2, -0.9, -0.35), Leg=(0.1, 0.45, -0.9), Foot=_FLAT_FOOT, Spine=(0.0, -0.45, 0.9),
                                    Neck=(0.0, -0.3, 1.0), Arm=(0.3, -0.9, 0.1), ForeArm=(0.2, -1.0, 0.1), Hand=(0.2, -1.0, 0.1))),  # crouch
    (4.0, 180.0, (0.1, 0.0), _sides(**_STAND, **_DOWN_ARMS)),
]


def routine(fps: float = 30.0) -> BvhMotion:
    """The keyframed routine (4 s) as a BVH motion at ``fps``: metres, z up, CMU/MotionBuilder joint names."""
    names, parents, offsets, ends = _hierarchy()
    key_rate = 1.0 / (KEYS[1][0] - KEYS[0][0])
    rows = np.stack([_key_row(names, parents, offsets, ends, key) for key in KEYS])
    channels = tuple(("Xposition", "Yposition", "Zposition", *_ROT) if p < 0 else () if e else _ROT
                     for p, e in zip(parents, ends))
    keyed = BvhMotion(names=tuple(names), parents=np.array(parents), offsets=np.array(offsets), channels=channels,
                      motion=rows, frame_time=1.0 / key_rate, end_site=np.array(ends), source="reebpose routine")
    motion = resample(keyed, fps)
    return _grounded(motion)


def _hierarchy() -> tuple[list[str], list[int], list[tuple], list[bool]]:
    """Depth-first joints with End Sites: names, parents, offsets, end flags."""
    names, parents, offsets, ends = [], [], [], []

    def visit(joint: str, parent: int) -> None:
        names.append(joint)
        parents.append(parent)
        offsets.append(_SKELETON[joint][1])
        ends.append(False)
        me = len(names) - 1
        for child, (p, _) in _SKELETON.items():
            if p == joint:
                visit(child, me)
        if joint in _ENDS:
            names.append(joint + "_end_site")
            parents.append(me)
            offsets.append(_ENDS[joint])
            ends.append(True)

    visit("Hips", -1)
    return names, parents, offsets, ends


def _key_row(names, parents, offsets, ends, key) -> np.ndarray:
    """One motion row: root position + ZXY Euler angles per joint for a key pose."""
    from scipy.spatial.transform import Rotation

    _, heading, (x, y), dirs = key
    H = Rotation.from_euler("z", heading, degrees=True).as_matrix()
    glob = np.empty((len(names), 3, 3))
    row = [x, y, _SKELETON["Hips"][1][2]]
    for j, name in enumerate(names):
        if ends[j]:
            continue
        p = parents[j]
        if name in dirs:
            child = _SEGMENT_CHILD.get(name) or next(n for n, q in zip(names, parents) if q == j)
            rest = np.asarray(offsets[names.index(child)], float)
            glob[j] = H @ rotation_between(rest[None], np.asarray(dirs[name], float)[None])[0]
        else:
            glob[j] = H if p < 0 else glob[p]
        local = glob[j] if p < 0 else glob[p].T @ glob[j]
        row += list(Rotation.from_matrix(local).as_euler("ZXY", degrees=True))
    return np.array(row)


def _grounded(motion: BvhMotion) -> BvhMotion:
    """Move the root up or down every frame so that the lowest foot point is at z = 0."""
    pos, _ = forward_kinematics(motion)
    feet = [j for j, n in enumerate(motion.names) if "Foot" in n or "ToeBase" in n]
    rows = motion.motion.copy()
    rows[:, 2] -= pos[:, feet, 2].min(axis=1)
    return BvhMotion(motion.names, motion.parents, motion.offsets, motion.channels, rows, motion.frame_time,
                     motion.end_site, motion.source)
