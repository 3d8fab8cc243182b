"""Biovision hierarchy (BVH) motion files: reader, forward kinematics, resampling.

The reader is general: any hierarchy, any channel count and order per joint,
``End Site`` leaves, tokens split by any whitespace (some exporters put
``CHANNELS`` on the ``JOINT`` line). Position channels REPLACE the joint's
OFFSET on the axes they name, as Blender and MotionBuilder write them (the
root's too). Rotation channels compose in the order listed:
``Zrotation Xrotation Yrotation`` is ``R = Rz @ Rx @ Ry``.

Files carry no units and no up axis; :func:`guess_scale` and :func:`guess_up`
read them off the rest skeleton, and :func:`to_world` turns file coordinates
into the project's world (metres, z up).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import FormatError

#: One CMU database length unit in metres (the database's own documentation).
CMU_UNIT = 0.056444
_CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_END = "_end_site"


@dataclass(frozen=True, eq=False)
class BvhMotion:
    """A parsed BVH file, its numbers as written (file units, file axes, degrees).

    Joints are in file order (depth first); ``End Site`` leaves are joints
    without channels, named ``<parent>_end_site`` and flagged in ``end_site``.
    """

    names: tuple[str, ...]  # (J,) joint names
    parents: np.ndarray  # (J,) int parent index, -1 for the root
    offsets: np.ndarray  # (J, 3) OFFSET of each joint from its parent, file units
    channels: tuple[tuple[str, ...], ...]  # (J,) channel names per joint, as in the file
    motion: np.ndarray  # (F, C) channel values per frame, C = total channel count
    frame_time: float  # seconds per frame
    end_site: np.ndarray  # (J,) bool, True for End Site leaves
    source: str = ""  # the file it came from, for messages

    @property
    def frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second; snapped to a whole number when the file's frame time is one rounded (0.008333 -> 120)."""
        fps = 1.0 / self.frame_time
        return float(round(fps)) if abs(fps - round(fps)) < 1e-3 * fps else fps

    @property
    def channel_start(self) -> np.ndarray:
        """(J,) index of each joint's first channel in a motion row."""
        counts = np.array([len(c) for c in self.channels], dtype=int)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.source or 'BVH'}: no joint named {name!r}; joints are {list(self.names)}") from None

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == j)]


def read_bvh(path: str | Path) -> BvhMotion:
    """Read a BVH file (any hierarchy and channel layout)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise FormatError(f"{path}: cannot read the BVH file ({exc.strerror})") from exc
    return parse_bvh(text, source=str(path))


def parse_bvh(text: str, source: str = "") -> BvhMotion:
    """Parse the text of a BVH file; ``source`` names it in error messages."""
    where = source or "BVH"
    head, sep, tail = text.partition("MOTION")
    if not sep:
        raise FormatError(f"{where}: expected a HIERARCHY section then 'MOTION', found no 'MOTION'")
    tokens = head.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise FormatError(f"{where}: expected the file to start with 'HIERARCHY', got {tokens[:1]}")
    joints = _parse_hierarchy(tokens[1:], where)
    names, parents, offsets, channels, ends = (list(x) for x in zip(*joints))
    motion, frame_time = _parse_motion(tail, sum(len(c) for c in channels), where)
    return BvhMotion(
        names=tuple(names), parents=np.array(parents, dtype=int), offsets=np.array(offsets, dtype=float),
        channels=tuple(tuple(c) for c in channels), motion=motion, frame_time=frame_time,
        end_site=np.array(ends, dtype=bool), source=source,
    )


def _parse_hierarchy(tokens: list[str], where: str) -> list[tuple]:
    """Joints as (name, parent, offset, channels, is_end) in depth-first order."""
    joints: list[tuple] = []
    stack: list[int] = []
    i = 0
    while i < len(tokens):
        word = tokens[i]
        if word in ("ROOT", "JOINT", "End"):
            parent_name = joints[stack[-1]][0] if stack else "root"
            (name, offset, chans), i = _parse_joint(tokens, i, parent_name, where)
            joints.append((name, stack[-1] if stack else -1, offset, chans, word == "End"))
            stack.append(len(joints) - 1)
        elif word == "}":
            if not stack:
                raise FormatError(f"{where}: unbalanced '}}' in the HIERARCHY (token {i})")
            stack.pop()
            i += 1
        else:
            raise FormatError(f"{where}: unexpected {word!r} in the HIERARCHY (token {i}); expected ROOT, JOINT, End Site or '}}'")
    if stack or not joints:
        raise FormatError(f"{where}: the HIERARCHY is empty or its braces are unbalanced")
    return joints


def _parse_joint(tokens: list[str], i: int, parent_name: str, where: str) -> tuple[tuple, int]:
    """``ROOT name {`` / ``JOINT name {`` / ``End Site {`` then OFFSET and CHANNELS, from token ``i``.

    Returns (name, offset, channels) and the index of the token after them.
    """

    def expect(k: int, word: str) -> None:
        if k >= len(tokens) or tokens[k] != word:
            got = tokens[k] if k < len(tokens) else "end of hierarchy"
            raise FormatError(f"{where}: expected {word!r} in the HIERARCHY, got {got!r} (token {k})")

    end = tokens[i] == "End"
    if end:
        expect(i + 1, "Site")
    name = parent_name + _END if end else (tokens[i + 1] if i + 1 < len(tokens) else "")
    i += 2
    expect(i, "{")
    expect(i + 1, "OFFSET")
    try:
        offset = [float(t) for t in tokens[i + 2:i + 5]]
    except ValueError as exc:
        raise FormatError(f"{where}: joint {name!r}: OFFSET must be 3 numbers, got {tokens[i + 2:i + 5]}") from exc
    i += 5
    chans: list[str] = []
    if not end and i < len(tokens) and tokens[i] == "CHANNELS":
        n = int(tokens[i + 1]) if i + 1 < len(tokens) and tokens[i + 1].isdigit() else -1
        if n < 0:
            raise FormatError(f"{where}: joint {name!r}: CHANNELS must be followed by a count, got {tokens[i + 1:i + 2]}")
        chans = tokens[i + 2:i + 2 + n]
        bad = [c for c in chans if c not in _CHANNEL_NAMES]
        if bad or len(chans) != n:
            raise FormatError(f"{where}: joint {name!r}: unknown channels {bad or chans}; expected names from {_CHANNEL_NAMES}")
        i += 2 + n
    return (name, offset, chans), i


def _parse_motion(text: str, n_channels: int, where: str) -> tuple[np.ndarray, float]:
    frames_m = re.search(r"Frames:\s*(\d+)", text)
    time_m = re.search(r"Frame Time:\s*([-+0-9.eE]+)", text)
    if not frames_m or not time_m:
        raise FormatError(f"{where}: expected 'Frames: N' and 'Frame Time: T' after MOTION")
    n_frames, frame_time = int(frames_m.group(1)), float(time_m.group(1))
    if not frame_time > 0:
        raise FormatError(f"{where}: 'Frame Time' must be positive, got {frame_time}")
    try:
        values = np.array(text[time_m.end():].split(), dtype=float)
    except ValueError as exc:
        raise FormatError(f"{where}: the MOTION values must be numbers ({exc})") from exc
    if values.size != n_frames * n_channels:
        raise FormatError(
            f"{where}: expected {n_frames} frames x {n_channels} channels = {n_frames * n_channels} numbers, got {values.size}"
        )
    return values.reshape(n_frames, n_channels), frame_time


def euler_matrices(angles_deg: np.ndarray, axes: str) -> np.ndarray:
    """Rotation matrices of intrinsic Euler angles in the order of ``axes``.

    Parameters
    ----------
    angles_deg : (F, k) degrees, one column per letter of ``axes`` (e.g. "ZXY").

    Returns
    -------
    (F, 3, 3) ``R = R_axes[0] @ R_axes[1] @ ...``.
    """
    R = np.broadcast_to(np.eye(3), (len(angles_deg), 3, 3)).copy()
    for k, axis in enumerate(axes):
        R = R @ _axis_rotation(np.radians(angles_deg[:, k]), "XYZ".index(axis))
    return R


def _axis_rotation(theta: np.ndarray, axis: int) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((len(theta), 3, 3))
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    R[:, axis, axis] = 1.0
    R[:, a, a], R[:, a, b], R[:, b, a], R[:, b, b] = c, -s, s, c
    return R


def local_transforms(motion: BvhMotion, frames: np.ndarray | slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's rotation and translation relative to its parent.

    Returns
    -------
    rotations : (F, J, 3, 3)
    translations : (F, J, 3) file units: the OFFSET, replaced by position channels where present.
    """
    rows = motion.motion[frames if frames is not None else slice(None)]
    rows = rows.reshape(-1, motion.motion.shape[1])
    n, J = len(rows), len(motion.names)
    rot = np.broadcast_to(np.eye(3), (n, J, 3, 3)).copy()
    trans = np.broadcast_to(motion.offsets, (n, J, 3)).copy()
    for j, (chans, start) in enumerate(zip(motion.channels, motion.channel_start)):
        rcols = [k for k, c in enumerate(chans) if c.endswith("rotation")]
        if rcols:
            rot[:, j] = euler_matrices(rows[:, start + np.array(rcols)], "".join(chans[k][0] for k in rcols))
        for k, c in enumerate(chans):
            if c.endswith("position"):
                trans[:, j, "XYZ".index(c[0])] = rows[:, start + k]
    return rot, trans


def forward_kinematics(motion: BvhMotion, frames: np.ndarray | slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions and rotations of every joint, in file units and axes.

    Returns
    -------
    positions : (F, J, 3)
    rotations : (F, J, 3, 3) each joint's global orientation.
    """
    rot, trans = local_transforms(motion, frames)
    return _chain(motion.parents, rot, trans)


def rest_positions(motion: BvhMotion) -> np.ndarray:
    """(J, 3) the skeleton with every rotation zero and the OFFSETs as written (file units)."""
    n = len(motion.names)
    rot = np.broadcast_to(np.eye(3), (1, n, 3, 3))
    pos, _ = _chain(motion.parents, rot, motion.offsets[None])
    return pos[0]


def _chain(parents: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    glob_r = np.empty_like(rot)
    glob_p = np.empty_like(trans)
    for j, p in enumerate(parents):  # depth-first order: parents come first
        if p < 0:
            glob_r[:, j], glob_p[:, j] = rot[:, j], trans[:, j]
        else:
            glob_r[:, j] = glob_r[:, p] @ rot[:, j]
            glob_p[:, j] = glob_p[:, p] + np.einsum("fij,fj->fi", glob_r[:, p], trans[:, j])
    return glob_p, glob_r


def resample(motion: BvhMotion, fps: float) -> BvhMotion:
    """The motion at ``fps`` frames per second over the same duration.

    Positions are interpolated linearly and rotations by slerp, then written
    back as Euler angles in each joint's own channel order; frames that fall
    on an original frame copy its numbers exactly.
    """
    from scipy.spatial.transform import Rotation

    if not fps > 0:
        raise FormatError(f"resample: fps must be positive, got {fps}")
    pos = np.arange(0.0, motion.frames - 1 + 1e-9, motion.fps / fps)  # in source frames
    i0 = np.minimum(np.floor(pos + 1e-6).astype(int), motion.frames - 1)
    i1 = np.minimum(i0 + 1, motion.frames - 1)
    alpha = np.clip(pos - i0, 0.0, 1.0)
    alpha[alpha < 1e-6] = 0.0
    a, b = motion.motion[i0], motion.motion[i1]
    out = a + alpha[:, None] * (b - a)
    for chans, start in zip(motion.channels, motion.channel_start):
        rcols = start + np.array([k for k, c in enumerate(chans) if c.endswith("rotation")], dtype=int)
        if rcols.size == 0:
            continue
        seq = "".join(chans[k - start][0] for k in rcols)
        ra, rb = Rotation.from_euler(seq, a[:, rcols], degrees=True), Rotation.from_euler(seq, b[:, rcols], degrees=True)
        mid = ra * Rotation.from_rotvec(alpha[:, None] * (ra.inv() * rb).as_rotvec())
        moving = alpha > 0
        if np.any(moving):
            out[np.ix_(moving, rcols)] = mid[moving].as_euler(seq, degrees=True)
        out[np.ix_(~moving, rcols)] = a[np.ix_(~moving, rcols)]
    return replace(motion, motion=out, frame_time=1.0 / fps)


def _joint_matching(motion: BvhMotion, *words: str) -> list[int]:
    return [j for j, n in enumerate(motion.names) if any(w in n.lower() for w in words) and not motion.end_site[j]]


def guess_up(motion: BvhMotion) -> str:
    """The file's up axis, "x", "y" or "z" (with a sign prefix "-" when down is positive).

    Read off the rest skeleton: the axis from the feet to the head; without
    joints named so, the axis of the skeleton's largest extent.
    """
    rest = rest_positions(motion)
    heads = _joint_matching(motion, "head")
    feet = _joint_matching(motion, "foot", "ankle", "toe")
    if heads and feet:
        v = rest[heads].mean(0) - rest[feet].mean(0)
    else:
        extent = rest.max(0) - rest.min(0)
        v = np.eye(3)[int(np.argmax(extent))] * np.sign(np.sum(rest[:, int(np.argmax(extent))] - rest[0, int(np.argmax(extent))]) or 1)
    axis = int(np.argmax(np.abs(v)))
    return ("" if v[axis] > 0 else "-") + "xyz"[axis]


def guess_scale(motion: BvhMotion, height_m: float = 1.7) -> float:
    """Metres per file unit: the common unit (m, cm, mm, inch, CMU) that makes the rest skeleton closest to ``height_m`` tall."""
    rest = rest_positions(motion)
    axis = "xyz".index(guess_up(motion)[-1])
    height = float(rest[:, axis].max() - rest[:, axis].min())
    if not height > 0:
        raise FormatError(f"{motion.source or 'BVH'}: the rest skeleton has no height; cannot guess its units")
    units = np.array([1.0, 0.01, 0.001, 0.0254, CMU_UNIT])
    return float(units[np.argmin(np.abs(np.log(height * units / height_m)))])


def up_rotation(up: str) -> np.ndarray:
    """(3, 3) the proper rotation taking the file's ``up`` axis ("y", "-z", ...) to world +z."""
    src = (-1.0 if up.startswith("-") else 1.0) * np.eye(3)["xyz".index(up[-1])]
    return rotation_between(src[None], np.array([[0.0, 0.0, 1.0]]))[0]


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotations taking directions ``a`` to directions ``b``.

    Parameters
    ----------
    a, b : (N, 3) non-zero vectors (any length).

    Returns
    -------
    (N, 3, 3) rotations R with ``R @ a / |a| = b / |b|``; for opposite vectors,
    a half turn about an axis perpendicular to ``a``.
    """
    a = np.asarray(a, float) / np.linalg.norm(a, axis=-1, keepdims=True)
    b = np.asarray(b, float) / np.linalg.norm(b, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis, axis=-1), np.sum(a * b, axis=-1)
    k = axis / np.where(s > 1e-12, s, 1.0)[:, None]
    flip = (s <= 1e-12) & (c < 0)
    if np.any(flip):  # any axis perpendicular to a will do
        perp = np.cross(a[flip], np.eye(3)[np.argmin(np.abs(a[flip]), axis=-1)])
        k[flip] = perp / np.linalg.norm(perp, axis=-1, keepdims=True)
    angle = np.arctan2(s, c)
    K = np.zeros((len(a), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K = K - K.transpose(0, 2, 1)
    sin, cos = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + sin * K + (1 - cos) * (K @ K)


def to_world(points: np.ndarray, up: str, scale: float) -> np.ndarray:
    """(..., 3) file coordinates -> world metres with z up."""
    return scale * np.asarray(points) @ up_rotation(up).T
