"""Forward kinematics of the 11-cylinder model: root + rotation + axis directions -> joints.

See ``body.py`` for the frames. A ``PoseState`` is filled part by part while
fitting (``dirs`` rows stay nan until a part is fitted) and turned into a
``core.Pose`` at the end.
"""

from __future__ import annotations

import math

import numpy as np

from .body import HIP_LINE_CHEST_SHARE, MIRROR, PART_NAMES, BodyModel
from .core import Cylinder, Pose, vector_length

_SIDE = np.array([-1.0, 1.0, 1.0])  # the left side mirrors the right's x offset


def unit(v: np.ndarray) -> np.ndarray:
    """``v`` over its length along the last axis (zero vectors stay zero)."""
    v = np.asarray(v, dtype=float)
    if v.shape == (3,):  # the fit's common case, ~6x faster than np.linalg.norm and the same float steps
        x, y, z = float(v[0]), float(v[1]), float(v[2])
        n = math.sqrt(x * x + y * y + z * z)
        return v / (n if n > 0 else 1.0)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def cross(a, b) -> np.ndarray:
    """(3,) ``np.cross(a, b)`` of two 3-vectors, the same float steps (numpy's pairs of products, each less the
    other) without its axis handling, which cost ~20x the arithmetic in the fit's hot loops."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) turning unit vector ``a`` onto unit vector ``b`` (no twist)."""
    a, b = unit(a), unit(b)
    v, c = cross(a, b), float(a @ b)
    if c < -1 + 1e-9:
        perp = unit(cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else cross(a, [0, 1.0, 0]))
        return 2 * np.outer(perp, perp) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def turned_toward(a: np.ndarray, b: np.ndarray, share: float) -> np.ndarray:
    """The unit vector ``share`` of the way from unit ``a`` to unit ``b`` along the great circle (0: a, 1: b;
    ``a`` when they are opposite, where no way is shorter)."""
    a, b = unit(a), unit(b)
    angle = math.atan2(vector_length(cross(a, b)), float(a @ b))
    if angle < 1e-12 or angle > math.pi - 1e-9:
        return a
    return (math.sin((1 - share) * angle) * a + math.sin(share * angle) * b) / math.sin(angle)


def frame_from(up: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Rotation with columns (right, forward, up): ``up`` kept, ``right`` made orthogonal to it."""
    z = unit(up)
    x = np.asarray(right, float) - (np.asarray(right, float) @ z) * z
    if vector_length(x) < 1e-9:
        x = cross(z, [0, 0, 1.0]) if abs(z[2]) < 0.9 else cross(z, [0, 1.0, 0])
    x = unit(x)
    return np.stack([x, cross(z, x), z], axis=1)


def cone_directions(centre: np.ndarray, half_angle: float, step: float) -> np.ndarray:
    """Directions (K, 3) on a (theta, delta) grid within +-half_angle of ``centre`` (paper eqs. 9-10).

    The angles are measured in a frame where ``centre`` lies on the equator, so
    the grid does not degenerate near the world's poles. Radians.
    """
    n = max(0, int(np.floor(half_angle / step + 1e-9)))
    a = np.arange(-n, n + 1) * step
    th, de = np.meshgrid(a, a, indexing="ij")
    local = np.stack([np.cos(de) * np.cos(th), np.cos(de) * np.sin(th), np.sin(de)], axis=-1).reshape(-1, 3)
    c = unit(centre)
    u = unit(cross(c, [0, 0, 1.0]) if abs(c[2]) < 0.9 else cross(c, [1.0, 0, 0]))
    w = cross(c, u)
    return local @ np.stack([c, u, w])


_CIRCLES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _perp(c: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit ``c`` (cross product written out: this runs thousands of times)."""
    if abs(c[2]) < 0.9:
        u = np.array([c[1], -c[0], 0.0])
    else:
        u = np.array([0.0, c[2], -c[1]])
    return u / np.sqrt(u @ u)


def circle(count: int) -> tuple[np.ndarray, np.ndarray]:
    """(count, 1) cosines and sines of ``count`` angles evenly round a circle (computed once per count)."""
    if count not in _CIRCLES:
        phi = np.arange(count) * 2 * np.pi / count
        _CIRCLES[count] = (np.cos(phi)[:, None], np.sin(phi)[:, None])
    return _CIRCLES[count]


def ring_directions(centre: np.ndarray, angle: float, count: int) -> np.ndarray:
    """``count`` directions at ``angle`` radians around ``centre``, plus the centre itself first."""
    c = np.asarray(centre, dtype=float)
    c = c / np.sqrt(c @ c)
    u = _perp(c)
    w = np.array([c[1] * u[2] - c[2] * u[1], c[2] * u[0] - c[0] * u[2], c[0] * u[1] - c[1] * u[0]])
    cos, sin = circle(count)
    ring = np.cos(angle) * c + np.sin(angle) * (cos * u + sin * w)
    return np.vstack([c, ring])


def joints_frame(joints: np.ndarray) -> np.ndarray:
    """(3, 3) the joints' own frame, columns (right, forward, up): right along the hip line (left hip to right),
    up from the pelvis toward the neck (made orthogonal to it)."""
    x = unit(joints[12] - joints[9])
    z = joints[1] - joints[0]
    z = unit(z - (z @ x) * x)
    return np.stack([x, cross(z, x), z], axis=1)


def offset_joints(joints: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(15, 3) ``joints`` each moved by its row of ``offsets`` (15, 3), given in ``joints_frame(joints)``."""
    return joints + np.asarray(offsets, float) @ joints_frame(joints).T


class PoseState:
    """A pose under construction: root position, root rotation (x right, y forward, z up), part axes."""

    def __init__(self, body: BodyModel, root: np.ndarray, R: np.ndarray | None = None) -> None:
        self.body = body
        self.root = np.asarray(root, dtype=float).copy()
        self.R = np.eye(3) if R is None else np.asarray(R, dtype=float).copy()
        self.dirs = np.full((len(PART_NAMES), 3), np.nan)
        self.dirs[0] = -self.R[:, 2]

    def copy(self) -> PoseState:
        s = PoseState(self.body, self.root, self.R)
        s.dirs = self.dirs.copy()
        return s

    def set_root_rotation(self, R: np.ndarray) -> None:
        self.R = np.asarray(R, dtype=float).copy()
        self.dirs[0] = -self.R[:, 2]

    @property
    def chest_frame(self) -> np.ndarray:
        d = self.dirs[1]
        key = (self.R.tobytes(), d.tobytes())  # R and dirs change in place: remember the last frame by value
        cached = getattr(self, "_chest", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        if np.any(np.isnan(d)):
            return self.R
        frame = rotation_between(self.R[:, 2], d) @ self.R
        frame.setflags(write=False)
        self._chest = (key, frame)
        return frame

    @property
    def hip_frame(self) -> np.ndarray:
        """(3, 3) the frame the reported hips hang in: the root's turned ``body.HIP_LINE_CHEST_SHARE`` of the way
        toward the chest's axis (the root's own before the chest is fitted)."""
        d = self.dirs[1]
        if np.any(np.isnan(d)):
            return self.R
        return rotation_between(self.R[:, 2], turned_toward(self.R[:, 2], d, HIP_LINE_CHEST_SHARE)) @ self.R

    def _joints_memo(self) -> dict:
        """Joints already computed for the current root, R and dirs (which change in place: compared by value)."""
        key = (self.root.tobytes(), self.R.tobytes(), self.dirs.tobytes())
        if getattr(self, "_memo_key", None) != key:
            self._memo_key, self._memo = key, {}
        return self._memo

    def start(self, i: int) -> np.ndarray:
        """(3,) the near joint of part ``i`` (needs its parents fitted)."""
        if i in (0, 1):
            return self.root
        memo = self._joints_memo()
        if i not in memo:
            memo[i] = self._start(i)
        return memo[i].copy()

    def _start(self, i: int) -> np.ndarray:
        b = self.body
        if i == 2:
            return self.end(1)
        if i in (3, 5):
            side = _SIDE if i == 3 else np.ones(3)
            return self.end(1) + self.chest_frame @ (b.shoulder_offset * side)
        if i in (7, 9):
            side = _SIDE if i == 7 else np.ones(3)
            return self.root + self.R @ (b.hip_offset * side)
        return self.end(i - 1)

    def end(self, i: int) -> np.ndarray:
        memo = self._joints_memo()
        if -1 - i not in memo:  # ends under negative keys
            memo[-1 - i] = self.start(i) + self.body.lengths[i] * self.dirs[i]
        return memo[-1 - i].copy()

    def hip_joint(self, i: int, frame: np.ndarray | None = None) -> np.ndarray:
        """(3,) the hip joint centre of thigh ``i`` (7 left, 9 right): ``body.hip_joint_offset`` from the thigh's top,
        both offsets in ``hip_frame`` (the thigh's cylinder starts at ``body.hip_offset`` in the root's own); ``frame``:
        ``hip_frame`` when the caller has it already."""
        side = _SIDE if i == 7 else np.ones(3)
        return self.root + (self.hip_frame if frame is None else frame) @ ((self.body.hip_offset + self.body.hip_joint_offset) * side)

    def joints(self) -> np.ndarray:
        """(15, 3) in core.JOINT_NAMES order: the cylinders' joints, the wrists ``body.wrist_joint_offset`` back along
        the forearms, moved by ``body.joint_offsets`` (``offset_joints``); then each joint where a limb bends below
        or above the cylinders' junction follows it: the neck ``body.neck_bend_offset`` times the head's axis less the
        chest's, each hip ``body.hip_bend_offset`` times its thigh's axis less the way down the chest (the pelvis
        staying the hips' midpoint). The hips hang in ``hip_frame`` (``hip_joint``)."""
        s, e = self.start, self.end
        frame = self.hip_frame
        left, right = self.hip_joint(7, frame), self.hip_joint(9, frame)
        pelvis = (left + right) / 2  # formats.md: the midpoint of the hips
        w = float(self.body.wrist_joint_offset)
        wrists = [e(i) - w * self.dirs[i] for i in (4, 6)]
        raw = np.array([pelvis, e(1), e(2), s(3), e(3), wrists[0], s(5), e(5), wrists[1], left, e(7), e(8), right, e(9), e(10)])
        out = offset_joints(raw, self.body.joint_offsets)
        d = self.dirs
        out[1] += float(self.body.neck_bend_offset) * (d[2] - d[1])
        hip = float(self.body.hip_bend_offset)
        out[9] += hip * (d[7] + d[1])
        out[12] += hip * (d[9] + d[1])
        out[0] = (out[9] + out[12]) / 2
        return out

    def cylinder(self, i: int) -> Cylinder:
        return Cylinder(PART_NAMES[i], self.start(i), self.end(i), float(self.body.radii[i]))

    def cylinders(self) -> tuple[Cylinder, ...]:
        return tuple(self.cylinder(i) for i in range(len(PART_NAMES)))

    def swap_sides(self) -> None:
        """Relabel left <-> right: the frame turns 180 degrees about the spine, limbs trade names."""
        self.R = self.R @ np.diag([-1.0, -1.0, 1.0])
        self.dirs = self.dirs[list(MIRROR)]

    def to_pose(self, coverage: float, extras: dict | None = None) -> Pose:
        return Pose(self.joints(), self.cylinders(), coverage, dict(extras or {}))


def state_from_pose(body: BodyModel, pose: Pose) -> PoseState:
    """Recover root, root rotation and part axes from a pose made by ``PoseState.to_pose``."""
    j = pose.joints
    pel = [c for c in pose.cylinders if c.name == "pelvis"]
    state = PoseState(body, np.asarray(pel[0].start) if pel else j[0])
    up = -unit(np.asarray(pel[0].end) - pel[0].start) if pel else unit(j[1] - j[0])
    tops = {c.name: np.asarray(c.start, float) for c in pose.cylinders}
    thighs = PART_NAMES[9], PART_NAMES[7]  # their tops lie along the root's right (the reported hips turn with the chest)
    right = tops[thighs[0]] - tops[thighs[1]] if all(n in tops for n in thighs) else j[12] - j[9]
    state.set_root_rotation(frame_from(up, right))
    ends = {1: (0, 1), 2: (1, 2), 3: (3, 4), 4: (4, 5), 5: (6, 7), 6: (7, 8), 7: (9, 10), 8: (10, 11), 9: (12, 13), 10: (13, 14)}
    axes = {c.name: np.asarray(c.end, float) - tops[c.name] for c in pose.cylinders}
    for i, (a, b) in ends.items():  # the cylinders' own axes where the pose has them (the hip joints sit off the thighs')
        state.dirs[i] = unit(axes[PART_NAMES[i]] if PART_NAMES[i] in axes else j[b] - j[a])
    return state


def fit_to_joints(body: BodyModel, joints: np.ndarray, start: PoseState | None = None) -> PoseState:
    """The model with ``body``'s sizes posed to lie nearest ``joints`` (15, 3): the root, its rotation and the ten
    part axes whose ``PoseState.joints`` are nearest them (least squares, metres), searched from ``start`` (default:
    read off the joints, ``state_from_pose``). The best any fit with these sizes can do on a frame whose true joints
    are ``joints`` (``metrics.error_sources``)."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    target = np.asarray(joints, dtype=float)
    s0 = start if start is not None else state_from_pose(body, Pose(target))
    R0 = s0.R

    def posed(x: np.ndarray) -> PoseState:
        s = PoseState(body, x[:3], Rotation.from_rotvec(x[3:6]).as_matrix() @ R0)
        s.dirs[1:] = unit(x[6:].reshape(-1, 3))
        return s

    x0 = np.concatenate([s0.root, np.zeros(3), np.nan_to_num(s0.dirs[1:], nan=0.0).ravel() + 1e-9])
    best = least_squares(lambda x: (posed(x).joints() - target).ravel(), x0, x_scale="jac", jac_sparsity=_JOINTS_MOVED)
    return posed(best.x)


def _joints_moved() -> np.ndarray:
    """(45, 36) which joint coordinates each of ``fit_to_joints``' unknowns can move (the root's place, its rotation,
    the ten axes' three components): the root, its rotation and the chest move every joint (the joints' own frame,
    ``offset_joints``, hangs on the hips and the neck); an axis moves the joints below it, a head's the neck too
    (``neck_bend_offset``), a thigh's its hip and the pelvis (``hip_bend_offset``). Told to the solver, it needs 15
    evaluations of the joints per step instead of 36."""
    moved = {1: range(15), 2: (1, 2), 3: (4, 5), 4: (5,), 5: (7, 8), 6: (8,), 7: (0, 9, 10, 11), 8: (11,),
             9: (0, 12, 13, 14), 10: (14,)}
    out = np.zeros((15, 3, 12, 3), bool)  # joint, xyz; unknown (root, rotation, axes 1-10), component
    out[:, :, :2] = True
    for part, joints in moved.items():
        out[list(joints), :, part + 1] = True
    return out.reshape(45, 36)


_JOINTS_MOVED = _joints_moved()
