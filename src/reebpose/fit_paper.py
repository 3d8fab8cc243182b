"""The paper's fit, as written (section 3): waist at the root node, parts fitted outward.

For each part: the sphere of radius = its length around its fixed joint is
intersected with the skeleton graph; the intersection whose direction holds
the most voxels (eq. 4) becomes the far node n_e, inserted into the graph;
the shortest path to it is the part's sub-skeleton (eqs. 5-7), whose shared
nodes are duplicated (steps 1-6); the axis is then searched on a grid within
+-delta_eps of v_t (eqs. 8-10) for the most voxels inside (eqs. 2-3). After
the whole body, the five tips are matched to their nearest leaves and the
chain of the best-matched tip is fitted again from that tip toward the waist.

Where the paper is silent we chose, and say so: the chest (the biggest part)
is fitted before the pelvis, the pelvis among intersections on the other side
of the waist; the root's facing is the torso cross-section's wide axis; the
limbs' left/right labels follow the feet (``facing.py``).
"""

from __future__ import annotations

import numpy as np

from .body import PARENTS, TIP_PARTS, BodyModel
from .config import FitParams
from .core import ReebGraph
from .cylinders import VoxelCloud
from .facing import facing_is_swapped, lateral_from_torso
from .kinematics import PoseState, frame_from, unit
from .search import Score, grid_search
from .subskeleton import WorkGraph

PLAIN = Score()
#: The order parts are fitted in from the waist (chest first: see the module doc).
OUTWARD: tuple[int, ...] = (1, 0, 2, 3, 4, 5, 6, 7, 8, 9, 10)


def candidates(wg: WorkGraph, cloud: VoxelCloud, score: Score, start: np.ndarray, length: float, radius: float,
               away_from: np.ndarray | None = None, allowed: set[int] | None = None
               ) -> list[tuple[float, np.ndarray, int, int]]:
    """Sphere-graph intersections r_i scored by eq. 4, best first: (E, point, a, b) (a == b: a node).

    ``allowed``: only edges with an end among these nodes count, unless none does.
    """
    hits = wg.sphere_intersections(start, length)
    if allowed is not None:
        hits = [h for h in hits if h[1] in allowed or h[2] in allowed] or hits
    if not hits:  # the branch is shorter than the bone: the farthest node within reach
        P = wg.positions()
        d = np.linalg.norm(P - start, axis=1)
        ok = np.array([allowed is None or k in allowed for k in range(len(P))])
        inside = np.flatnonzero((d <= length) & (d > 0.2 * length) & ok)
        hits = [(P[k], int(k), int(k)) for k in inside[np.argsort(-d[inside])][:3]]
    if away_from is not None:  # the pelvis: below the waist, not along the chest
        hits = [h for h in hits if unit(h[0] - start) @ away_from < -0.5]
    if not hits:
        return []
    dirs = unit(np.array([h[0] for h in hits]) - start)
    e = score(cloud, start, dirs, length, radius)
    order = np.argsort(-e, kind="stable")
    return [(float(e[k]), hits[k][0], hits[k][1], hits[k][2]) for k in order]


def place_end(wg: WorkGraph, hit: tuple[float, np.ndarray, int, int]) -> int:
    """Insert the chosen intersection as node n_e (or take the node itself)."""
    _, point, a, b = hit
    return a if a == b else wg.insert_on_edge(a, b, point)


def fit_part(i: int, state: PoseState, wg: WorkGraph, cloud: VoxelCloud, start_node: int, params: FitParams,
             away_from: np.ndarray | None = None) -> int | None:
    """Fit part ``i`` from its fixed joint; returns its far node n_e (None when the graph gives nothing)."""
    body = state.body
    start, length, radius = state.start(i), body.lengths[i], body.radii[i]
    allowed = {n for n in range(wg.n_nodes) if not wg.flag[n]}  # flag F: no part has claimed it yet
    hits = candidates(wg, cloud, PLAIN, start, length, radius, away_from, allowed)
    if not hits:
        return None
    n_e = place_end(wg, hits[0])
    wg.claim_path(wg.shortest_path(start_node, n_e))
    v_t = wg.pos[n_e] - start  # eq. 8 (from the fixed joint itself)
    d, _ = grid_search(cloud, PLAIN, start, v_t, length, radius,
                       np.radians(params.search_half_angle_deg), np.radians(params.search_step_deg))
    state.dirs[i] = d
    return n_e


def _start_node(i: int, state: PoseState, wg: WorkGraph, ends: dict[int, int]) -> int:
    if i in (0, 1):
        return wg.root
    if i in (2, 4, 6, 8, 10) and PARENTS[i] in ends:
        return ends[PARENTS[i]]
    return wg.attach(state.start(i))


def fit_outward(state: PoseState, wg: WorkGraph, cloud: VoxelCloud, params: FitParams,
                parts: tuple[int, ...] = OUTWARD) -> tuple[dict[int, int], list[str]]:
    """Fit ``parts`` in order from the waist; returns far nodes per part and the parts that failed."""
    ends: dict[int, int] = {}
    failed: list[str] = []
    for i in parts:
        if i == 0:
            n_e = fit_part(0, state, wg, cloud, wg.root, params, away_from=state.dirs[1])
            if n_e is None:  # no graph branch below the waist: the pelvis continues the spine
                state.dirs[0], n_e = -state.dirs[1], wg.root
            up = -state.dirs[0]
            lateral = lateral_from_torso(cloud, state.root, state.dirs[1], state.body.lengths[1], state.body.radii[1])
            state.set_root_rotation(frame_from(up, lateral))
        else:
            n_e = fit_part(i, state, wg, cloud, _start_node(i, state, wg, ends), params)
        if n_e is None:
            failed.append(state.body.names[i])
            if np.any(np.isnan(state.dirs[i])):
                state.dirs[i] = state.dirs[PARENTS[i]] if PARENTS[i] >= 0 else -state.R[:, 2]
        else:
            ends[i] = n_e
    return ends, failed


def chain_to_root(tip_part: int) -> list[int]:
    chain = [tip_part]
    while PARENTS[chain[-1]] > 0:
        chain.append(PARENTS[chain[-1]])
    return chain  # e.g. left hand: [4, 3, 1]; left foot: [8, 7]


def refit_from_tip(state: PoseState, graph: ReebGraph, cloud: VoxelCloud, params: FitParams,
                   tip_part: int, tip_point: np.ndarray) -> PoseState:
    """Fit the chain of ``tip_part`` again from ``tip_point`` toward the waist, then the rest outward."""
    new = state.copy()
    wg = WorkGraph(graph)
    body = state.body
    far = np.asarray(tip_point, float)
    node = wg.attach(far)
    chain = chain_to_root(tip_part)
    for i in chain:
        allowed = {n for n in range(wg.n_nodes) if not wg.flag[n]}
        hits = candidates(wg, cloud, PLAIN, far, body.lengths[i], body.radii[i], allowed=allowed)
        if hits:
            n_near = place_end(wg, hits[0])
            wg.claim_path(wg.shortest_path(node, n_near))
            u, _ = grid_search(cloud, PLAIN, far, wg.pos[n_near] - far, body.lengths[i], body.radii[i],
                               np.radians(params.search_half_angle_deg), np.radians(params.search_step_deg))
            node = n_near
        else:
            u = -state.dirs[i]
        new.dirs[i] = -u
        near = far + body.lengths[i] * u
        far = _parent_far_joint(new, i, near)
    new.root = far
    rest = tuple(i for i in OUTWARD if i not in chain and i != 0)
    fit_outward(new, wg, cloud, params, rest)
    return new


def _parent_far_joint(state: PoseState, i: int, near: np.ndarray) -> np.ndarray:
    """Where the next part up the chain ends, given part ``i``'s near joint (the root after chest/thigh)."""
    b = state.body
    side = np.array([-1.0, 1, 1]) if i in (3, 7) else np.ones(3)
    if i in (3, 5):
        return near - state.chest_frame @ (b.shoulder_offset * side)
    if i in (7, 9):
        return near - state.R @ (b.hip_offset * side)
    return near


def match_tips(state: PoseState, graph: ReebGraph, max_distance: float) -> list[tuple[float, int, int]]:
    """(distance, tip part, leaf node) for each fitted tip whose nearest leaf is within ``max_distance``."""
    if not graph.leaves:
        return []
    leaves = np.asarray(graph.leaves, dtype=int)
    P = np.asarray(graph.positions)[leaves]
    out = []
    for part in TIP_PARTS:
        d = np.linalg.norm(P - state.end(part), axis=1)
        k = int(np.argmin(d))
        if d[k] <= max_distance:
            out.append((float(d[k]), part, int(leaves[k])))
    return sorted(out)


def fit_pose_paper(graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams) -> tuple[PoseState, dict]:
    """The paper's whole fit; returns the state and what happened (failed parts, matched tips)."""
    wg = WorkGraph(graph)
    state = PoseState(body, wg.pos[wg.root])
    _, failed = fit_outward(state, wg, cloud, params)
    matched = match_tips(state, graph, params.tip_match_distance)
    if matched:
        _, part, leaf = matched[0]
        state = refit_from_tip(state, graph, cloud, params, part, graph.positions[leaf])
    if facing_is_swapped(cloud, state):
        state.swap_sides()
    return state, {"failed_parts": failed, "matched_tips": len(matched)}
