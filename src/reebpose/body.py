"""The articulated 11-cylinder body model (paper section 2.2, Fig. 4).

Parts, in tree order (``parents`` as in smplx's kinematic tree; -1 = root)::

    0 pelvis  1 chest  2 head
    3 left_upper_arm  4 left_forearm  5 right_upper_arm  6 right_forearm
    7 left_thigh  8 left_shank  9 right_thigh  10 right_shank

Each part is a cylinder of a known length and radius whose axis has 2
degrees of freedom (no twist). The root (waist joint, the ``pelvis`` joint)
carries a position and a rotation (facing about the spine + tilt): its local
frame has x = the person's right, y = forward, z = up along the spine. The
pelvis cylinder points along -z from the root and carries the two hips at
``root + R (+-hip_offset)`` (x mirrored; the pelvis joint is their midpoint, a little behind the root); the chest cylinder runs from the root to the
neck and carries the two shoulders at ``neck + R_chest (+-shoulder_offset)``
(``R_chest`` = the root frame turned, without twist, onto the chest axis).
The offsets are given for the person's RIGHT side; the left mirrors x.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import BodyParams, FitParams
from .core import JOINT_INDEX
from .errors import FormatError, InputError

PART_NAMES: tuple[str, ...] = (
    "pelvis", "chest", "head",
    "left_upper_arm", "left_forearm", "right_upper_arm", "right_forearm",
    "left_thigh", "left_shank", "right_thigh", "right_shank",
)
PART_INDEX: dict[str, int] = {n: i for i, n in enumerate(PART_NAMES)}
PARENTS: tuple[int, ...] = (-1, 0, 1, 1, 3, 1, 5, 0, 7, 0, 9)
#: (near joint, far joint) of each part in core.JOINT_NAMES; None where the joint is not one of the 15.
PART_JOINTS: tuple[tuple[str | None, str | None], ...] = (
    ("pelvis", None), ("pelvis", "neck"), ("neck", "head"),
    ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
    ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
    ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
)
#: The part whose far end is each body tip (core.TIP_NAMES order: head, left hand, right hand, left foot, right foot).
TIP_PARTS: tuple[int, ...] = (2, 4, 6, 8, 10)
#: Left part index -> right part index (and back): how a left/right swap relabels the limbs.
MIRROR: tuple[int, ...] = (0, 1, 2, 5, 6, 3, 4, 9, 10, 7, 8)

# Proportions of standing height (adult averages, Winter's anthropometry rounded; joint-centre to joint-centre).
_LENGTH_SHARE = (0.05, 0.34, 0.14, 0.17, 0.145, 0.17, 0.145, 0.24, 0.235, 0.24, 0.235)
_RADIUS_SHARE = (0.085, 0.075, 0.05, 0.027, 0.022, 0.027, 0.022, 0.045, 0.032, 0.045, 0.032)
_SHOULDER_SHARE = (0.10, 0.0, -0.03)  # right shoulder from the neck, chest frame
# right hip from the waist joint, root frame. (The anny body's true hips sit 7-9 cm behind our fitted
# root on cmu_05_06; moving the model's hips back by that made the legs' fit worse: 74 -> 121 mm.)
_HIP_SHARE = (0.05, 0.0, 0.0)
# Where the hip joint centres sit from the thigh cylinders' tops (root frame, right side): behind them, because a
# thigh's flesh, which the cylinder follows, lies in front of its joint (the voxels in a 6 cm slab around anny's true
# hips centre 1-4 cm in front of them; fitted hips sat 2.2-7.3 cm in front of the true ones on 7 sequences). Only the
# reported joints move, not the cylinders (moving the cylinders back made the legs' fit worse: 100.3 -> 121 mm).
# 0.02 measured: dev set 84 CMU frames 100.3 -> 97.6 mm, the routine 62.8 -> 61.9 (0.015: 98.1 / 61.6; 0.03: 97.3 / 63.1).
_HIP_JOINT_SHARE = (0.0, -0.02, 0.0)
# Where each reported joint sits from the point the cylinders give it (shares of the height; x the person's right,
# y forward, z up in the joints' own frame: x along the hip line, z from the pelvis to the neck; core.JOINT_NAMES
# order; left and right mirror x; the pelvis stays the hips' midpoint). Medians, made symmetric, of (true - fitted)
# over the 478 well-fitted frames (frame error < 12 cm) of 84 + 420 CMU frames on two anny bodies: the crown lies
# behind and below the head cylinder's end (a face in front, the leaf's band above the skull), the neck below the
# chest's end, the shoulders' joint centres inside and in front of the upper arms' tops, the ankles below and in
# front of the shanks' ends. Held out: 420 frames 71.3 -> 67.0 mm with the shares measured on the 84 alone, the 84
# 76.6 -> 72.9 with the 420's; the routine (another motion, 21 frames) 92.4 -> 91.2 (its bench, 121 frames: 76.4 ->
# 74.4); the paper's fit and the baseline unchanged (339.8 -> 339.2, 949 -> 948 mm). In the limbs' own frames the
# CMU frames gained 2 mm more but the routine lost 3-8 (the along-limb part only makes up for the limbs' lengths).
# Measured again (the residual medians taken off) once the height came from the smoothed path, whose bodies sit
# 1-2 cm higher in the hips and legs: 420 frames 65.3 -> 64.9 mm, 84 dev 59.7 -> 58.8, the routine 57.4 -> 56.2.
# Measured again at 4f2f689 (the waist from the head, the wrists back along the forearms; 480 well-fitted frames of
# the 420 + 84): the neck 0.6 % of the height lower, the wrists 0.7 % further forward, the hips 0.25 % forward and
# 0.3 % lower: 420 frames 59.0 -> 58.5 mm, 84 dev 60.3 -> 59.6; held out: the routine's 21 47.7 -> 46.1, cmu_55_01
# on 4 + 8 cameras 51.7 -> 50.3, colour-extracted + clean 44.0 -> 41.7.
_JOINT_SHARE = (
    (0.0, -0.011, -0.006), (0.0, 0.002, -0.022), (0.0, -0.016, -0.011),  # pelvis (the hips' midpoint), neck, head
    (0.009, 0.009, -0.01), (-0.003, -0.007, 0.005), (0.0, 0.005, -0.003),  # left shoulder, elbow, wrist
    (-0.009, 0.009, -0.01), (0.003, -0.007, 0.005), (0.0, 0.005, -0.003),  # right shoulder, elbow, wrist
    (-0.009, -0.011, -0.006), (0.003, 0.002, -0.008), (0.006, 0.009, -0.018),  # left hip, knee, ankle
    (0.009, -0.011, -0.006), (-0.003, 0.002, -0.008), (-0.006, 0.009, -0.018),  # right hip, knee, ankle
)
# How far the reported wrist sits back from the forearm cylinder's end, along the forearm (a share of the height):
# the cylinder reaches into the hand's voxels, and the fitted wrists overshot the true ones along the forearm by
# 15-50 mm (median per sequence, 6 CMU sequences x 2 anny bodies; the routine 31 mm). Measured on dev copies at
# 9fd5d23: 0.015 took 420 CMU frames 59.9 -> 59.0 mm, 84 dev 61.1 -> 60.3, the routine's 21 48.1 -> 47.7, cmu_55_01
# on 4 + 8 cameras 52.2 -> 51.8 (0.01: 59.2 / 60.4 / 47.7 / 51.8; 0.02: 59.0 / 60.4 / 47.9 / 51.8; the elbows moved
# back along the upper arm as well: no better, 59.1 / 60.5 / 48.7 / 51.4).
_WRIST_SHARE = 0.015
# How far the reported neck moves with the head's bend (a share of the height, times the head's axis less the
# chest's): the true neck moves with the head as if the head bent ~8 cm below the chest cylinder's end, where the
# head cylinder starts. Found by regressing the neck's error (joints' frame) on the fitted head's direction: a free
# regression's gains came out 40-80 per mille per unit of direction on each axis and held across motions (fitted on
# two of the three CMU clips, tested on the third: the neck 41.5 -> 41.6, 48.2 -> 37.9, 38.6 -> 28.0 mm, where the
# same free regression for the shoulders, elbows, hips and knees made the left-out clip worse); as one gain on
# (head axis - chest axis) it came out 29-52 per mille on the three splits. Measured on dev copies at
# c7626ad (body estimated): 420 CMU frames 47.1 -> 46.3 mm (the neck 40 -> 27), held-out bodies 58.5 -> 57.5;
# 0.03: 420 + 210 pooled 50.1 mm, 0.06: 50.2, 0.08: 50.9 (0.045: 50.0, without: 50.9).
_NECK_SHARE = 0.045
# The same for each reported hip with its thigh (times the thigh's axis less the way down the chest; the pelvis,
# the hips' midpoint, moves with them): as if each thigh bent ~3.5 cm above the hip the cylinders give it. The
# one-parameter gain fitted on two CMU clips and tested on the third came out 15-22 per mille each way (the hips'
# error there 46.9 -> 44.7, 60.3 -> 56.5, 49.0 -> 48.0, 45.9 -> 46.1, 41.1 -> 37.0, 37.1 -> 35.7 mm); the same
# model for the knees, elbows, shoulders and ankles made some held-out clip worse. Dev copies (after the neck's):
# 420 + 210 held-out-body frames 50.0 -> 49.5 mm, each clip better (70.4 -> 69.5, 41.8 -> 41.5, 37.8 -> 37.4; the
# pelvis 42 -> 39, the hips 49 / 52 -> 47 / 49); 0.03: 49.6, 0.012: 49.6.
_HIP_BEND_SHARE = 0.02
# Each reported hip hangs in the root's frame turned this share of the way toward the chest's axis (``PoseState.hip_frame``;
# the thighs' cylinders still start in the root's own frame, the fit is unchanged). The root's frame tilts with the
# pelvis cylinder, short and fat, whose axis the voxels barely fix: on 420 CMU frames the fitted hip line's tilt off the
# spine's perpendicular had a std of 11.2 deg where the truth's is 7.1 (correlation 0.15), the error's 12.4; the chest's
# axis is held by the whole trunk. Dev copies at 1db5fbc (420 CMU frames / two held-out bodies, 420 / five more, 1050;
# the frames whose true spine is upright): 0: 36.28 / 40.02 / 37.42 mm; 0.5: 35.92 / 39.32 / 36.96; 0.75: 35.81 /
# 39.21 / 36.92; 1: 35.92 / 39.03 / 36.99. At 0.75 with the seeds' root frame read off the thighs' tops
# (``kinematics.state_from_pose``), all frames: 39.78 -> 39.71 (upside down 106 -> 115), 43.41 -> 42.61,
# 41.43 -> 40.98; the routine 37.81 -> 37.72, the first frames 29.00 -> 28.95, the cartwheel at 30 fps 91.44 -> 92.00.
# Narrowing the pelvis's cone instead (``FitParams.pelvis_cone_deg`` 15) moved the fit itself: upright frames
# 36.28 -> 35.60 / 40.02 -> 38.86 / 37.42 -> 36.69, but upside down 106 -> 118 / 108 -> 184 / 117 -> 127 mm.
HIP_LINE_CHEST_SHARE = 0.75
# Measured on the anny body (fit2, 11:20, improved fit, 3 CMU seqs x 10 frames + the sample): true hip joints
# 204 mm apart, fitted 140-150 mm, the fitted pelvis 45-55 mm in front of the true one; yet hip x share
# 0.062 made the sample worse (100.5 -> 105.9 mm). Body scale search by IoU (0.94..1.06) helped CMU
# (135 -> 91.5 mm) and hurt the sample (100.5 -> 116.3 mm); radius_quantile 0.95: coverage 0.79 -> 0.83, MPJPE 100.5 -> 117.6.

FORMAT = "reebpose-body"

#: Every size of a ``BodyModel`` and its shape, in field (and body file) order; each is in metres, so all scale alike.
_SIZE_SHAPES = {"lengths": (11,), "radii": (11,), "shoulder_offset": (3,), "hip_offset": (3,), "hip_joint_offset": (3,),
                "joint_offsets": (15, 3), "wrist_joint_offset": (), "neck_bend_offset": (), "hip_bend_offset": ()}
#: The optional sizes and their defaults, as shares of the height.
_DEFAULT_SHARES = {"hip_joint_offset": _HIP_JOINT_SHARE, "joint_offsets": _JOINT_SHARE, "wrist_joint_offset": _WRIST_SHARE,
                   "neck_bend_offset": _NECK_SHARE, "hip_bend_offset": _HIP_BEND_SHARE}


@dataclass(frozen=True, eq=False)
class BodyModel:
    """Sizes of the 11 cylinders (metres), and where shoulders and hips sit."""

    lengths: np.ndarray  # (11,) axis lengths, PART_NAMES order
    radii: np.ndarray  # (11,) cylinder radii
    shoulder_offset: np.ndarray  # (3,) right shoulder from the neck in the chest frame (x right, y fwd, z up)
    hip_offset: np.ndarray  # (3,) right hip from the waist joint in the root frame
    hip_joint_offset: np.ndarray | None = None  # (3,) right hip joint centre from the thigh's top, root frame (None: the default share of the height)
    joint_offsets: np.ndarray | None = None  # (15, 3) each reported joint from its cylinder point, the joints' own frame (None: the default shares)
    wrist_joint_offset: float | None = None  # m: each reported wrist this far back from its forearm's end, along the forearm (None: the default share)
    neck_bend_offset: float | None = None  # m: the reported neck moves this much times (head axis - chest axis) (None: the default share)
    hip_bend_offset: float | None = None  # m: each reported hip moves this much times (its thigh's axis + the chest's) (None: the default share)
    names: tuple[str, ...] = PART_NAMES
    parents: tuple[int, ...] = PARENTS

    def __post_init__(self) -> None:
        for attr, shape in _SIZE_SHAPES.items():
            if attr in _DEFAULT_SHARES and getattr(self, attr) is None:
                object.__setattr__(self, attr, np.multiply(_DEFAULT_SHARES[attr], self.height_of(self.lengths, self.hip_offset)))
            arr = np.array(getattr(self, attr), dtype=float)
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                what = " x ".join(map(str, shape)) + " finite numbers" if shape else "one finite number"
                raise FormatError(f"body '{attr}' must be {what}, got {np.asarray(getattr(self, attr)).tolist()!r:.120}")
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)
        if np.any(self.lengths <= 0) or np.any(self.radii <= 0):
            raise FormatError(f"body lengths and radii must be positive, got lengths {self.lengths.tolist()} radii {self.radii.tolist()}")
        if tuple(self.names) != PART_NAMES or tuple(self.parents) != PARENTS:
            raise FormatError(f"body parts must be {list(PART_NAMES)} with parents {list(PARENTS)}, got {list(self.names)}")

    @property
    def height(self) -> float:
        """Standing height implied by the sizes: ankle..hip..neck..crown plus a foot's height."""
        return self.height_of(self.lengths, self.hip_offset)

    @staticmethod
    def height_of(lengths: np.ndarray, hip_offset: np.ndarray) -> float:
        lengths, hip_offset = np.asarray(lengths, float), np.asarray(hip_offset, float)
        legs = max(lengths[7] + lengths[8], lengths[9] + lengths[10])
        return float(legs + lengths[1] + lengths[2] - hip_offset[2] + 0.045 * legs / 0.475)

    def scaled(self, factor: float) -> BodyModel:
        return BodyModel(**{attr: getattr(self, attr) * factor for attr in _SIZE_SHAPES})


def default_body(height: float = 1.75) -> BodyModel:
    """An average adult of standing ``height`` metres (proportions of height)."""
    if not np.isfinite(height) or not 0.5 < height < 2.6:
        raise InputError(f"body height must be between 0.5 and 2.6 m, got {height}")
    h = float(height)
    return BodyModel(np.multiply(_LENGTH_SHARE, h), np.multiply(_RADIUS_SHARE, h),
                     np.multiply(_SHOULDER_SHARE, h), np.multiply(_HIP_SHARE, h))


def body_from_joints(joints: np.ndarray, radii: np.ndarray | None = None) -> BodyModel:
    """Sizes measured from joint positions over frames (e.g. motion capture): medians per bone.

    Parameters
    ----------
    joints : (F, 15, 3) or (15, 3) metres, core.JOINT_NAMES order.
    radii : (11,) metres, or None for the default proportions of the implied height.
    """
    J = np.asarray(joints, dtype=float)
    J = J[None] if J.ndim == 2 else J
    if J.ndim != 3 or J.shape[1:] != (15, 3):
        raise InputError(f"joints must be (F, 15, 3), got {J.shape}")

    def dist(a: str, b: str) -> np.ndarray:
        return np.linalg.norm(J[:, JOINT_INDEX[a]] - J[:, JOINT_INDEX[b]], axis=1)

    lengths = np.empty(11)
    for i, (a, b) in enumerate(PART_JOINTS):
        if b is not None:
            lengths[i] = np.nanmedian(dist(a, b))
    shoulders = np.nanmedian(dist("left_shoulder", "right_shoulder")) / 2
    hips = np.nanmedian(dist("left_hip", "right_hip")) / 2
    mid = (J[:, JOINT_INDEX["left_shoulder"]] + J[:, JOINT_INDEX["right_shoulder"]]) / 2
    drop = np.nanmedian(np.linalg.norm(mid - J[:, JOINT_INDEX["neck"]], axis=1))
    base = default_body(float(np.clip(lengths[1] / _LENGTH_SHARE[1], 0.6, 2.5)))
    lengths[0] = base.lengths[0]
    return BodyModel(lengths, base.radii if radii is None else radii, (shoulders, 0.0, -drop), (hips, base.hip_offset[1], 0.0))


def body_to_dict(body: BodyModel) -> dict:
    return {"format": FORMAT, "version": 1, "parts": list(PART_NAMES), "parents": list(PARENTS),
            **{attr: getattr(body, attr).tolist() for attr in _SIZE_SHAPES}}


def body_from_dict(data: object, where: str = "body") -> BodyModel:
    """The inverse of ``body_to_dict``; ``lengths``/``radii`` may also be objects keyed by part name."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise FormatError(f"{where}: expected a JSON object with \"format\": \"{FORMAT}\", got {got!r}")
    missing = [k for k in ("lengths", "radii") if k not in data]
    if missing:
        raise FormatError(f"{where}: missing field(s) {missing}; expected lengths and radii of the parts {list(PART_NAMES)}")
    base = default_body(1.75)
    values = {}
    for key in ("lengths", "radii"):
        v = data[key]
        if isinstance(v, dict):
            unknown = sorted(set(v) - set(PART_NAMES))
            if unknown or set(v) != set(PART_NAMES):
                raise FormatError(f"{where}: '{key}' must name every part of {list(PART_NAMES)}, got {sorted(v)}")
            v = [v[n] for n in PART_NAMES]
        values[key] = v
    try:
        return BodyModel(values["lengths"], values["radii"],
                         data.get("shoulder_offset", base.shoulder_offset), data.get("hip_offset", base.hip_offset),
                         **{attr: data.get(attr) for attr in _DEFAULT_SHARES})
    except (FormatError, TypeError, ValueError) as exc:
        raise FormatError(f"{where}: {exc}") from exc


def read_body(path: str | Path) -> BodyModel:
    """Read a body file (JSON, ``body_to_dict`` layout)."""
    from .io.common import read_json

    p = Path(path)
    if not p.exists():
        raise FormatError(f"{p}: body file not found")
    return body_from_dict(read_json(p, "JSON body file"), str(p))  # read_json: bad bytes and bad JSON name the file


def write_body(body: BodyModel, path: str | Path) -> None:
    Path(path).write_text(json.dumps(body_to_dict(body), indent=1) + "\n")


def robust_body(bodies: Sequence[BodyModel]) -> BodyModel:
    """Per-size medians over several per-frame estimates."""
    if not bodies:
        raise InputError("robust_body: no per-frame body estimates given")
    med = lambda a: np.median(np.stack([getattr(b, a) for b in bodies]), axis=0)  # noqa: E731
    return BodyModel(**{attr: med(attr) for attr in _SIZE_SHAPES})


def voxel_extent(points: np.ndarray, up: np.ndarray | None = None) -> float:
    """How tall the voxels stand: their extent along ``up``, or along their long axis (metres)."""
    p = np.asarray(points, dtype=float)
    if up is None:
        centred = p - p.mean(0)
        up = np.linalg.eigh(centred.T @ centred)[1][:, 2]
    t = p @ (np.asarray(up, float) / np.linalg.norm(up))
    return float(np.percentile(t, 99.9) - np.percentile(t, 0.1))


#: Median graph distance between two of the five leaves, over standing height: measured 1.22 on the
#: anny body (cmu_05_06, 30 frames, any pose; hands and feet as a person's) and 1.10-1.17 on capsule figures.
GRAPH_HEIGHT_RATIO = 1.21


def graph_height(graph) -> float:
    """Standing height from a Reeb graph, whatever the pose (nan unless it has exactly 5 leaves).

    Of the ten leaf-to-leaf paths (head, 2 hands, 2 feet) along the graph, the median is
    about one body height: foot-foot and head-hand are shorter, hand-foot longer.
    """
    from .subskeleton import WorkGraph

    leaves = list(graph.leaves)
    if len(leaves) != 5:  # a hand on the body hides its leaf and the median shifts (cmu_131_03: 1.24 m)
        return float("nan")
    wg = WorkGraph(graph)
    d = [wg.distances(a)[b] for i, a in enumerate(leaves) for b in leaves[i + 1:]]
    d = [x for x in d if np.isfinite(x)]
    return float(np.median(d) / GRAPH_HEIGHT_RATIO) if d else float("nan")


#: The lower quartile over frames of the graph distance from the head's leaf to the leaf farthest from it
#: (a foot), over standing height, for the raw path (``BodyParams.head_foot_smoothing`` 0): 1.12-1.23 per sequence
#: on the anny bodies (6 CMU clips x bodies, the routine, other CMU frames): zig-zags between the graph's nodes and the
#: foot's turn at the ankle depend on the motion. ``BodyParams.head_foot_ratio`` is the smoothed path's.
HEAD_FOOT_RATIO = 1.16


def head_foot_length(graph, voxels, fit_params: FitParams = FitParams(), smoothing: float = 0.0) -> float:
    """The graph distance from the head's leaf (``headleaf.head_leaf`` with ``fit_params``' head test) to the
    farthest leaf (nan: no head leaf); with ``smoothing`` > 0 the length of that path smoothed by a moving
    average ``smoothing`` x its length wide on each side (``smoothed_length``)."""
    from .cylinders import VoxelCloud
    from .headleaf import head_leaf
    from .subskeleton import WorkGraph

    if len(graph.leaves) < 3 or not voxels.count:
        return float("nan")
    head = head_leaf(graph, VoxelCloud(voxels, fit_params.cell), params=fit_params)
    if head is None:
        return float("nan")
    wg = WorkGraph(graph)
    dist = wg.distances(head)
    far = [n for n in graph.leaves if n != head and np.isfinite(dist[n])]
    if not far:
        return float("nan")
    foot = max(far, key=lambda n: dist[n])
    if smoothing <= 0:
        return float(dist[foot])
    return smoothed_length(graph.positions[wg.shortest_path(head, foot)], smoothing * float(dist[foot]))


def smoothed_length(points: np.ndarray, half_width: float, step: float = 0.01) -> float:
    """Length (m) of the polyline ``points`` (N, 3) resampled every ``step`` m and smoothed by a moving average
    ``half_width`` m on each side, so zig-zags narrower than that stop counting (the ends are extended by point
    reflection, so a straight path keeps its length)."""
    P = np.asarray(points, dtype=float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    if s[-1] <= 0:  # fewer than two points, or all at one place
        return 0.0
    t = np.arange(0.0, s[-1] + 1e-12, step)
    Q = np.stack([np.interp(t, s, P[:, k]) for k in range(3)], axis=1)
    k = int(round(half_width / step))
    if k < 1:
        return float(np.linalg.norm(np.diff(Q, axis=0), axis=1).sum())
    k = min(k, len(Q) - 1)
    padded = np.vstack([2 * Q[0] - Q[k:0:-1], Q, 2 * Q[-1] - Q[-2:-k - 2:-1]])
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(padded, axis=0)])
    S = (csum[2 * k + 1:] - csum[:-2 * k - 1]) / (2 * k + 1)
    return float(np.linalg.norm(np.diff(S, axis=0), axis=1).sum())


def estimate_height(voxels: Sequence, graphs: Sequence | None, up: np.ndarray | None, params: BodyParams,
                    fit_params: FitParams = FitParams()) -> float:
    """Standing height (metres) from a sequence, by ``params.height_from``: "head_foot" (the head-to-foot path's lower
    quartile, smoothed by ``params.head_foot_smoothing``, over ``params.head_foot_ratio``; raw, over ``HEAD_FOOT_RATIO``), else the graphs' leaf-to-leaf median (``graph_height``), else the voxels' extent.
    Each needs a fifth of the frames to say something, or the next one is used; ``fit_params``: the head
    leaf's test (``head_cue_*``) and the cells the voxels are pooled in, as the fit uses them."""
    enough = max(1, 0.2 * len(voxels))
    if graphs is not None and params.height_from == "head_foot":
        lengths = [head_foot_length(g, v, fit_params, params.head_foot_smoothing) for g, v in zip(graphs, voxels)]
        lengths = [x for x in lengths if np.isfinite(x)]
        if len(lengths) >= enough:
            ratio = params.head_foot_ratio if params.head_foot_smoothing > 0 else HEAD_FOOT_RATIO
            return float(np.percentile(lengths, 25) / ratio)
    heights = [h for h in (graph_height(g) for g in graphs or []) if np.isfinite(h)]
    if len(heights) >= enough:
        return float(np.median(heights))
    return float(np.percentile([voxel_extent(v.points, up) for v in voxels if v.count], 50))


def estimate_body(voxels: Sequence, graphs: Sequence | None = None, up: np.ndarray | None = None,
                  params: BodyParams = BodyParams(), fit_params: FitParams = FitParams()) -> BodyModel:
    """One person's sizes from a sequence: the height (``estimate_height``), the radii the fit measures.

    Parameters
    ----------
    voxels : the frames' ``core.Voxels``.
    graphs : their Reeb graphs; when given, they give the height, and each length scale of ``params.scales`` is fitted
        (``fit_params``) on up to ``params.fit_frames`` evenly spread frames and the scale whose
        cylinders best overlap the voxels (median intersection-over-union) wins.
    up : world up, optional.
    params : ``config.BodyParams``; each part's radius holds ``params.radius_quantile`` of the voxels
        nearest its axis (medians over the fitted frames; lengths keep the proportions of the height).

    Returns
    -------
    BodyModel : the default proportions at the estimated height, radii measured (medians over frames).
    """
    if not len(voxels):
        raise InputError("estimate_body: no frames given")
    base = default_body(float(np.clip(estimate_height(voxels, graphs, up, params, fit_params), 0.6, 2.5)))
    if graphs is None:
        return base
    scales = [float(x) for x in params.scales.split(",")]
    pick = np.unique(np.linspace(0, len(voxels) - 1, min(params.fit_frames, len(voxels))).astype(int))
    best, best_poses = best_scale(base, scales, [(voxels[k], graphs[k], k) for k in pick], up, params, fit_params)
    if not best_poses:
        return best
    radii = np.median([part_radii(voxels[k], pose.cylinders, params.radius_quantile) for k, pose in best_poses], axis=0)
    radii = np.where(np.isfinite(radii), radii, best.radii)
    radii = np.minimum(radii, radii[list(MIRROR)])  # one person, two equal sides: the slimmer side's
    k = params.length_bias if len(scales) > 1 else 1.0
    return BodyModel(best.lengths * k, np.clip(radii, 0.8 * best.radii, 1.4 * best.radii), best.shoulder_offset * k, best.hip_offset * k)


def best_scale(base: BodyModel, scales: Sequence[float], frames: Sequence, up: np.ndarray | None,
               params: BodyParams, fit_params: FitParams) -> tuple[BodyModel, list]:
    """The body (``base``'s lengths times one of ``scales``) whose fitted cylinders best overlap the voxels of
    ``frames`` ((voxels, graph, index) triples; median IoU, another scale than 1.0 must win by
    ``params.scale_margin``), and its fitted poses [(index, Pose)]."""
    from .cylinders import covered_grid
    from .fit import fit_pose

    best, best_iou, best_poses = base, -1.0, []
    for s in scales:  # lengths only: thicker cylinders always overlap more (the IoU grew with the radii on every sequence)
        body = BodyModel(base.lengths * s, base.radii, base.shoulder_offset * s, base.hip_offset * s)
        ious, poses = [], []
        for vox, graph, k in frames:
            try:
                pose = fit_pose(graph, vox, body, fit_params, up)
            except Exception:  # noqa: BLE001 - a frame the fit cannot do says nothing about the size
                continue
            inside = covered_grid(vox, pose.cylinders)
            ious.append(np.count_nonzero(inside & vox.occupancy) / max(np.count_nonzero(inside | vox.occupancy), 1))
            poses.append((k, pose))
        if not ious:
            continue
        value = float(np.median(ious)) - (0.0 if abs(s - 1.0) < 1e-9 else params.scale_margin)
        if value > best_iou:
            best, best_iou, best_poses = body, value, poses
    return best, best_poses


def part_radii(voxels, cylinders, quantile: float = 0.9) -> np.ndarray:
    """(11,) per part, the radius holding ``quantile`` of the voxels nearest its axis (nan: none).

    Each voxel goes to the cylinder whose surface is nearest (segment distance minus radius);
    only voxels beside the axis (between its ends) measure the radius.
    """
    p = voxels.points
    dist = np.full((len(cylinders), len(p)), np.inf)
    beside = np.zeros((len(cylinders), len(p)), bool)
    for i, c in enumerate(cylinders):
        a, b = np.asarray(c.start, float), np.asarray(c.end, float)
        d = b - a
        t = (p - a) @ d / max(float(d @ d), 1e-12)
        dist[i] = np.linalg.norm(p - (a + np.clip(t, 0, 1)[:, None] * d), axis=1)
        beside[i] = (t >= 0.15) & (t <= 0.85)  # away from the joints, where hands, feet and the torso join
    radii = np.array([c.radius for c in cylinders])
    nearest = np.argmin(dist - radii[:, None], axis=0)  # the nearest surface: the torso's voxels stay the torso's
    out = np.full(len(cylinders), np.nan)
    for i in range(len(cylinders)):
        mine = (nearest == i) & beside[i]
        if mine.sum() >= 20:
            out[i] = np.quantile(dist[i, mine], quantile)
    return out
