"""Analytic test figures: voxelised capsule people with known joints, and ideal Reeb graphs.

A figure is posed with the model's own kinematics (``PoseState``), then
voxelised as capsules (slightly fatter than the model's cylinders, plus feet,
hands and a round head), so the truth is known exactly: its joints are the
cylinders' own (the body's measured ``joint_offsets``, which move a real
person's joints from the cylinders, are zero on a figure).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from reebpose.body import BodyModel, default_body
from reebpose.core import ReebGraph, Voxels
from reebpose.kinematics import PoseState, frame_from, unit


def _rot(axis: np.ndarray, deg: float) -> np.ndarray:
    a = unit(axis)
    t = np.radians(deg)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


POSES = ("standing", "arms_up", "kick", "hands_on_hips", "t_pose", "crouch", "arms_crossed", "feet_together")


def posed_state(body: BodyModel, name: str, facing_deg: float = 30.0, root=(0.1, -0.2, 1.0)) -> PoseState:
    """A named pose; the person faces ``facing_deg`` from +y about +z (world up = +z)."""
    body = replace(body, joint_offsets=np.zeros((15, 3)), wrist_joint_offset=0.0, neck_bend_offset=0.0,
                   hip_bend_offset=0.0)
    R = _rot([0, 0, 1], facing_deg) @ np.eye(3)
    down, up = np.array([0, 0, -1.0]), np.array([0, 0, 1.0])
    fwd, right = R[:, 1], R[:, 0]
    s = PoseState(body, np.array(root, float), R)
    s.dirs[1] = up
    s.dirs[2] = up
    arm_l, arm_r = unit(down - 0.25 * right), unit(down + 0.25 * right)
    d = {3: arm_l, 4: arm_l, 5: arm_r, 6: arm_r, 7: down, 8: down, 9: down, 10: down}
    if name == "arms_up":
        d.update({3: unit(up - 0.3 * right), 4: unit(up - 0.2 * right), 5: unit(up + 0.3 * right), 6: unit(up + 0.2 * right)})
    elif name == "kick":
        d.update({9: unit(fwd - 0.2 * up), 10: unit(fwd * 0.9 + down * 0.4), 3: unit(-right + 0.2 * fwd), 4: unit(-right + fwd)})
    elif name == "hands_on_hips":
        d.update({3: unit(down - 0.9 * right - 0.5 * fwd), 4: unit(right * 0.6 + down * 0.5 + fwd * 0.3),
                  5: unit(down + 0.9 * right - 0.5 * fwd), 6: unit(-right * 0.6 + down * 0.5 + fwd * 0.3)})
    elif name == "t_pose":
        d.update({3: -right, 4: -right, 5: right, 6: right})
    elif name == "crouch":
        s.set_root_rotation(_rot(right, 25) @ R)
        s.root = s.root - [0, 0, 0.3]
        s.dirs[1] = unit(up + 0.5 * fwd)
        d.update({7: unit(fwd + 0.3 * down), 8: unit(down - 0.4 * fwd), 9: unit(fwd + 0.3 * down), 10: unit(down - 0.4 * fwd)})
    elif name == "arms_crossed":
        d.update({3: unit(down + 0.6 * fwd - 0.1 * right), 4: unit(right + 0.2 * up + 0.1 * fwd),
                  5: unit(down + 0.6 * fwd + 0.1 * right), 6: unit(-right + 0.3 * up + 0.2 * fwd)})
    elif name == "feet_together":
        d.update({7: unit(down + 0.1 * right), 8: down, 9: unit(down - 0.1 * right), 10: down})
    for i, v in d.items():
        s.dirs[i] = v
    return s


def _capsules(state: PoseState, fat: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    b = state.body
    caps = [(state.start(i), state.end(i), b.radii[i] * fat) for i in range(11)]
    caps[2] = (state.start(2), state.end(2) - b.radii[2] * fat * state.dirs[2], b.radii[2] * fat)  # crown = top of the head
    fwd = state.R[:, 1]
    cf = state.chest_frame
    for sign in (-1, 1):  # torsos are wider than deep: two more capsules beside the spine
        caps.append((state.root + sign * 0.06 * cf[:, 0] * fat, state.end(1) - 0.05 * cf[:, 2] + sign * 0.08 * cf[:, 0], 0.1 * fat))
        caps.append((state.root + sign * 0.07 * state.R[:, 0], state.end(0) + sign * 0.06 * state.R[:, 0], 0.11 * fat))
    for shank in (8, 10):  # feet: from the ankle forward and down to the toes
        ankle = state.end(shank)
        caps.append((ankle - 0.04 * fwd + 0.03 * state.dirs[shank], ankle + 0.15 * fwd + 0.05 * state.dirs[shank], 0.035))
    for fore in (4, 6):  # hands
        caps.append((state.end(fore), state.end(fore) + 0.08 * state.dirs[fore], 0.03))
    return caps


def figure_voxels(state: PoseState, spacing: float = 0.01, fat: float = 1.05) -> Voxels:
    """Voxelise the posed figure's capsules (and hands, feet) on a grid of ``spacing`` metres."""
    caps = _capsules(state, fat)
    ends = np.array([p for c in caps for p in c[:2]])
    lo, hi = ends.min(0) - 0.2, ends.max(0) + 0.2
    origin = np.floor(lo / spacing) * spacing
    shape = np.ceil((hi - origin) / spacing).astype(int) + 1
    axes = [origin[a] + spacing * np.arange(shape[a]) for a in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    occ = np.zeros(len(X), bool)
    for a, b, r in caps:
        d = b - a
        t = np.clip((X - a) @ d / max(d @ d, 1e-12), 0, 1)
        occ |= np.linalg.norm(X - (a + t[:, None] * d), axis=1) <= r
    return Voxels(occ.reshape(shape), origin, spacing)


def figure_graph(state: PoseState, step: float = 0.05, noise: float = 0.0, contacts=(), seed: int = 0) -> ReebGraph:
    """An ideal skeleton graph: nodes every ``step`` along each bone, root at the waist, leaves at the tips.

    ``contacts``: pairs of named joints (e.g. ("left_wrist", "left_hip")) joined by an extra edge, the loop
    a touching limb makes in a real Reeb graph.
    """
    rng = np.random.default_rng(seed)
    nodes: list[np.ndarray] = [state.root.copy()]
    edges: list[tuple[int, int]] = []
    named: dict[str, int] = {"pelvis": 0}
    fwd = state.R[:, 1]

    def chain(a: int, b_point: np.ndarray, name: str | None = None) -> int:
        a_point = nodes[a]
        n = max(1, int(np.ceil(np.linalg.norm(b_point - a_point) / step)))
        prev = a
        for k in range(1, n + 1):
            nodes.append(a_point + (b_point - a_point) * k / n)
            edges.append((prev, len(nodes) - 1))
            prev = len(nodes) - 1
        if name:
            named[name] = prev
        return prev

    j = dict(zip(("pelvis", "neck", "head", "left_shoulder", "left_elbow", "left_wrist", "right_shoulder",
                  "right_elbow", "right_wrist", "left_hip", "left_knee", "left_ankle", "right_hip", "right_knee",
                  "right_ankle"), state.joints()))
    neck = chain(0, j["neck"], "neck")
    head = chain(neck, j["head"], "head")
    leaves = [head]
    for side, fore in (("left", 4), ("right", 6)):
        sh = chain(neck, j[f"{side}_shoulder"], f"{side}_shoulder")
        chain(sh, j[f"{side}_elbow"], f"{side}_elbow")
        wr = chain(named[f"{side}_elbow"], j[f"{side}_wrist"], f"{side}_wrist")
        leaves.append(chain(wr, j[f"{side}_wrist"] + 0.07 * state.dirs[fore]))
    for side, thigh in (("left", 7), ("right", 9)):
        # the legs branch where their capsules start, in the root's frame (the reported hips turn toward the chest)
        flip = np.array([-1.0, 1, 1]) if side == "left" else np.ones(3)
        hip = chain(0, state.start(thigh) + state.R @ (state.body.hip_joint_offset * flip), f"{side}_hip")
        chain(hip, j[f"{side}_knee"], f"{side}_knee")
        an = chain(named[f"{side}_knee"], j[f"{side}_ankle"], f"{side}_ankle")
        leaves.append(chain(an, j[f"{side}_ankle"] + 0.14 * fwd))
    for a, b in contacts:
        edges.append((named[a], named[b]))
    P = np.array(nodes) + rng.normal(0, noise, (len(nodes), 3)) * (np.arange(len(nodes)) > 0)[:, None]
    mu = np.linalg.norm(P - P[0], axis=1)
    mu = mu / mu.max()
    return ReebGraph(positions=P, mu=mu, mu_range=np.stack([mu, mu], 1), area=np.ones(len(P)),
                     edges=np.array(edges), root=0, leaves=tuple(leaves), loops=len(contacts))


def make_figure(name: str = "standing", height: float = 1.75, facing_deg: float = 30.0, spacing: float = 0.01, **graph):
    """(voxels, graph, truth joints (15, 3), true body) of a named pose."""
    state = posed_state(default_body(height), name, facing_deg)
    return figure_voxels(state, spacing), figure_graph(state, **graph), state.joints(), state.body


__all__ = ["POSES", "make_figure", "posed_state", "figure_voxels", "figure_graph", "frame_from"]
