"""Our fit: the paper's, with the changes its own future work (section 5) asks for.

- A more reliable choice among the sphere intersections r_i: each candidate is
  first refined by the axis search, and scored on the voxels no part fitted
  before explains (``exclusive``) minus those in a ring around the cylinder
  (``shell_weight``: a score that looks at how the voxels spread, not only
  their count); candidates whose sub-skeleton runs over nodes another part
  already claimed are marked down.
- Backtracking: a limb's upper part keeps ``candidates`` alternatives; when the
  lower part fails (fills less than ``min_fill`` of its cylinder) the next
  alternative is tried, and the pair with the best total wins.
- A search that is faster and still works when v_t is far off: a pattern
  search on the sphere of directions (``search.pattern_search``) instead of
  the grid; without any graph intersection it starts from the parent's axis.
- The torso's facing from the widest direction of its cross-section (``facing.lateral_from_torso``),
  checked against the feet (``facing.lateral_from_feet``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .body import BodyModel
from .config import FitParams
from .core import ReebGraph
from .cylinders import VoxelCloud, cylinder_overlap
from .facing import facing_is_swapped, lateral_from_feet, lateral_from_girdles, lateral_from_limbs, lateral_from_torso
from .fit_paper import candidates, place_end
from .headleaf import head_leaf
from .kinematics import PoseState, cross, frame_from, unit
from .search import Score, fill, pattern_search
from .subskeleton import WorkGraph
from .torsocore import torso_core

#: Limb chains in the order they are fitted: head, legs, then arms (the most ambiguous last).
CHAINS: tuple[tuple[int, ...], ...] = ((2,), (7, 8), (9, 10), (3, 4), (5, 6))
#: The limbs' lower parts: forearms and shanks.
LOWER: tuple[int, ...] = (4, 6, 8, 10)
#: The forearms (left, right).
FOREARMS: tuple[int, ...] = (4, 6)


def centred(cloud: VoxelCloud, point: np.ndarray, radius: float, steps: int, across: bool = True,
            least: float = 0.0) -> np.ndarray:
    """(3,) ``point`` moved ``steps`` times toward the centroid of the voxels within ``radius`` (mean shift),
    across the torso only: along the long axis of the voxels within twice that reach it stays.

    The Reeb root is the centroid of the lowest-mu band, which takes in an arm where the arm
    touches the flank and then sits off the spine; the torso's own voxels pull it back.
    """
    p = np.asarray(point, dtype=float).copy()
    idx = cloud.near(p, 2 * radius)
    w = cloud.weights[idx]
    if steps <= 0 or w.sum() <= 0:
        return p
    q = cloud.points[idx] - (w[:, None] * cloud.points[idx]).sum(0) / w.sum()
    axis = np.linalg.eigh((w[:, None] * q).T @ q)[1][:, 2] if across else np.zeros(3)
    for step in range(steps):
        idx = cloud.near(p, radius)
        w = cloud.weights[idx]
        if w.sum() <= 0:
            break
        move = (w[:, None] * cloud.points[idx]).sum(0) / w.sum() - p
        move = move - (move @ axis) * axis
        if step == 0 and np.linalg.norm(move) < least:  # near enough the middle already: left where it is
            break
        p = p + move
    return p


def part_score(cloud: VoxelCloud, params: FitParams) -> Score:
    """The limbs' score: exclusive (``params.exclusive``), less the ring (``params.shell_weight``), its radius soft
    over ``params.soft_edge`` cells each way."""
    return Score(exclusive=params.exclusive, shell=params.shell_weight, edge=params.soft_edge * cloud.cell)


class Fitter:
    """One frame's improved fit: the cloud, the editable graph, the state and the score."""

    def __init__(self, graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams,
                 root: np.ndarray | None = None, state: PoseState | None = None) -> None:
        """``state``: the fit goes on from a copy of it (else the waist starts at the graph's root, or at ``root``)."""
        self.cloud, self.params, self.body = cloud, params, body
        self.wg = WorkGraph(graph)
        if root is not None:  # another start than the graph's root: the node nearest it on the graph
            self.wg.root = self.wg.attach(root)
        self.state = state.copy() if state is not None else PoseState(body, centred(
            cloud, self.wg.pos[self.wg.root], params.root_centring_reach * body.radii[1], params.root_centring,
            params.root_centring_across, params.root_centring_least * body.height / 1.75))
        self.score = part_score(cloud, params)
        self.plain = Score(edge=params.soft_edge * cloud.cell)  # every voxel counted, explained or not (the torso)
        self.ends: dict[int, int] = {}
        self.failed: list[str] = []
        self.inverted = False  # the chest sought pointing down (upside down, or toward a head leaf below the waist)
        self.head_node: int | None = None  # the graph's head leaf when headleaf.head_leaf found it (the crown's anchor)

    def search(self, i: int, v_t: np.ndarray, score: Score | None = None,
               limit: tuple[np.ndarray, float] | None = None, first: float | None = None) -> tuple[np.ndarray, float]:
        p = self.params
        start = self.state.start(i)
        return pattern_search(self.cloud, score or self.score, start, v_t, self.body.lengths[i], self.body.radii[i],
                              np.radians(first or p.first_step_deg), np.radians(p.last_step_deg), limit=limit)

    def options(self, i: int, start_node: int, score: Score | None = None, away_from: np.ndarray | None = None,
                limit: tuple[np.ndarray, float] | None = None) -> list[tuple[float, np.ndarray, tuple]]:
        """Refined candidates for part ``i``: (score, direction, hit), best first."""
        start, length, radius = self.state.start(i), self.body.lengths[i], self.body.radii[i]
        hits = candidates(self.wg, self.cloud, score or self.score, start, length, radius, away_from)
        out = []
        if limit is not None:
            hits = [h for h in hits if unit(h[1] - start) @ unit(limit[0]) >= np.cos(limit[1])]
        for hit in hits[: self.params.lower_candidates if i in LOWER else self.params.candidates]:
            d, s = self.search(i, hit[1] - start, score, limit)
            path = self.wg.shortest_path(start_node, hit[2])
            claimed = sum(self.wg.flag[n] for n in path[1:]) / (len(path) - 1) if len(path) > 1 else 0.0  # np.mean's value
            out.append((s * (1.0 - 0.5 * claimed), d, hit))
        prior = self.prior(i)
        if prior is not None and self.params.limb_prior:  # a hand on the body hides its branch: try the rest pose too
            d, s = self.search(i, prior, score, limit)
            out.append((s, d, None))
            if i in FOREARMS and self.params.forearm_folded:  # and a hand at the face: the forearm folded back
                d, s = self.search(i, -prior, score, limit)
                out.append((s, d, None))
        return sorted(out, key=lambda o: -o[0])

    def head_on_leaf(self) -> bool:
        """The head leaf lies within the head's length of the neck: the graph's head branch is there, only short."""
        if self.head_node is None:
            return False
        reach = float(np.linalg.norm(self.wg.pos[self.head_node] - self.state.start(2)))
        return reach <= self.body.lengths[2] * (1.0 + 1e-9)

    def prior(self, i: int) -> np.ndarray | None:
        """Where a limb hangs when the graph shows no branch for it: arms and legs down the spine, forearm and
        shank along their upper part."""
        if i in (3, 5, 7, 9):
            return -self.state.dirs[1]
        if i in LOWER:
            return self.state.dirs[i - 1]
        return None

    def accept(self, i: int, start_node: int, option: tuple[float, np.ndarray, tuple] | None, fallback: np.ndarray) -> None:
        """Set part ``i``'s axis, claim its sub-skeleton, mark its voxels explained.

        Without an option the part is searched in the voxels from ``fallback`` and named in ``failed``, unless it is
        the head whose crown was put on the head leaf (``head_anchor``): its branch is then shorter than the head by
        construction (41 % of the 420 CMU frames), no failure."""
        if option is None:
            if not (i == 2 and self.head_on_leaf()):
                self.failed.append(self.body.names[i])
            d, _ = self.search(i, fallback, first=45.0, limit=self.limit(i))
            self.state.dirs[i] = d
            self.ends[i] = self.wg.attach(self.state.end(i))
        elif option[2] is None:  # the rest-pose candidate: no sub-skeleton to claim
            self.state.dirs[i] = option[1]
            self.ends[i] = self.wg.attach(self.state.end(i))
        else:
            self.state.dirs[i] = option[1]
            n_e = place_end(self.wg, option[2])
            self.wg.claim_path(self.wg.shortest_path(start_node, n_e))
            self.ends[i] = n_e
        self.cloud.explain(self.state.start(i), self.state.end(i), self.body.radii[i])

    def torso(self, up: np.ndarray | None, upside_down: bool = False, lateral: np.ndarray | None = None) -> None:
        """Chest, pelvis and the facing; ``upside_down`` (with ``up``): the chest hypothesis pointing down;
        ``lateral``: the person's right, when known (else searched)."""
        root = self.wg.root
        chest = self.options(1, root, score=self.plain)
        if up is not None:  # a "chest" pointing down from the waist is usually the legs (and the phantom between them)
            sign = -1.0 if upside_down else 1.0
            chest = [o for o in chest if sign * (o[1] @ up) > np.cos(np.radians(self.params.chest_max_tilt_deg))]
        if up is not None and self.params.up_prior > 0:  # a weak prior: people are mostly upright
            d, sc = self.search(1, up, score=self.plain)  # and a candidate for when no branch goes up
            chest.append((sc, d, None))
            chest = sorted(((s * (1 + self.params.up_prior * float(d @ up)), d, h) for s, d, h in chest), key=lambda o: -o[0])
        fallback = np.array([0, 0, 1.0]) if up is None else -up if upside_down else up
        self.accept(1, root, chest[0] if chest else None, fallback)
        c = self.state.dirs[1]
        pelvis = self.options(0, root, score=self.plain, away_from=c, limit=self.limit(0))
        self.state.dirs[0] = pelvis[0][1] if pelvis else -c
        self.cloud.explain(self.state.start(0), self.state.end(0), self.body.radii[0])
        self.state.set_root_rotation(frame_from(-self.state.dirs[0], self.lateral() if lateral is None else lateral))

    def lateral(self) -> np.ndarray:
        """The torso's lateral axis searched (needs chest and pelvis): ``params.facing``."""
        if self.params.facing == "torso":
            s, b = self.state, self.body
            return lateral_from_torso(self.cloud, s.root, s.dirs[1], b.lengths[1], b.radii[1])
        if self.params.facing != "limbs":
            return lateral_from_girdles(self.cloud, self.state)
        coarse = VoxelCloud(self.cloud.voxels, 2 * self.cloud.cell)  # 2x coarser cells: 8x fewer to score, the turn is still found
        for i in (0, 1):
            coarse.explain(self.state.start(i), self.state.end(i), self.body.radii[i])
        return lateral_from_limbs(coarse, self.state)

    def limit(self, i: int) -> tuple[np.ndarray, float] | None:
        """The head stays within ``head_cone_deg`` of the chest's axis (a neck bends, it does not fold), the pelvis
        within ``pelvis_cone_deg`` of the chest's axis turned down."""
        if i == 2:
            return self.state.dirs[1], np.radians(self.params.head_cone_deg)
        if i == 0:
            return -self.state.dirs[1], np.radians(self.params.pelvis_cone_deg)
        return None

    def start_node(self, i: int) -> int:
        parent = self.body.parents[i]
        if i in (2, 4, 6, 8, 10) and parent in self.ends:
            return self.ends[parent]
        return self.wg.attach(self.state.start(i))

    def limb(self, chain: tuple[int, ...]) -> None:
        """Fit a one- or two-part chain, backtracking over the upper part's alternatives: each is accepted in turn
        (its voxels explained, its sub-skeleton claimed) and the lower part's options sought after it; the pair
        with the best total is kept, the first alternative at once when its lower part fills ``min_fill``."""
        upper = chain[0]
        fallback = self.state.dirs[self.body.parents[upper]]
        n_o = self.start_node(upper)
        opts = self.options(upper, n_o, limit=self.limit(upper))
        if len(chain) == 1 or not opts:
            self.accept(upper, n_o, opts[0] if opts else None, fallback)
            if len(chain) > 1:
                self.limb(chain[1:])
            return
        lower, before, best = chain[1], self.snapshot(), None
        for opt in opts:
            if best is not None:
                self.restore(before)
            self.accept(upper, n_o, opt, fallback)
            n_lo = self.start_node(lower)
            child = self.options(lower, n_lo)
            total = opt[0] + (child[0][0] if child else 0.0)
            ok = bool(child) and fill(self.cloud, child[0][0], self.body.lengths[lower], self.body.radii[lower]) >= self.params.min_fill
            if best is None or total > best[0]:
                best = (total, self.snapshot(), n_lo, child)
            if ok and opt is opts[0]:
                break
        _, after, n_lo, child = best
        self.restore(after)
        self.accept(lower, n_lo, child[0] if child else None, self.state.dirs[upper])

    def snapshot(self) -> tuple:
        """What the fit has done so far (graph, explained voxels, axes, far nodes, failures), for ``restore``."""
        return self.wg.copy(), self.cloud.marks(), self.state.dirs.copy(), dict(self.ends), list(self.failed)

    def restore(self, snap: tuple) -> None:
        wg, marks, dirs, ends, failed = snap
        self.wg, self.ends, self.failed = wg.copy(), dict(ends), list(failed)
        self.cloud.restore(marks)
        self.state.dirs[:] = dirs


def translation_scores(cloud: VoxelCloud, state: PoseState, offsets: np.ndarray) -> np.ndarray:
    """(T,) voxels inside the 11 cylinders (summed per part) with the whole body moved by each offset."""
    parts = range(len(state.body.names))
    return cloud.moved_scores(np.array([state.start(i) for i in parts]), np.array([state.end(i) for i in parts]),
                              state.body.radii, offsets)


def refine_root(f: Fitter) -> np.ndarray:
    """Move the whole fitted body to where its cylinders hold the most voxels; returns the move (3,).

    The Reeb graph's root is the centre of the lowest-mu band, which sits above the hip
    joints and climbs when the arms go up; the move is searched mostly along the spine.
    """
    p = f.params
    spine = unit(f.state.end(1) - f.state.root)
    u = unit(cross(spine, [1.0, 0, 0]) if abs(spine[0]) < 0.9 else cross(spine, [0, 1.0, 0]))
    w = cross(spine, u)
    s = np.arange(-p.root_search_down, p.root_search_up + 1e-9, p.root_search_step)
    a = np.array([-1.0, 0.0, 1.0]) * p.root_search_step * 1.5
    S, A, B = np.meshgrid(s, a, a, indexing="ij")
    offsets = S.reshape(-1, 1) * spine + A.reshape(-1, 1) * u + B.reshape(-1, 1) * w
    along = head_anchor(f, spine)
    if along is not None:  # the crown is the head branch's leaf: that fixes the height along the spine
        A2, B2 = np.meshgrid(a, a, indexing="ij")
        offsets = along * spine + A2.reshape(-1, 1) * u + B2.reshape(-1, 1) * w
    scores = translation_scores(f.cloud, f.state, offsets)
    return offsets[int(np.argmax(scores))]


def head_anchor(f: Fitter, spine: np.ndarray) -> float | None:
    """How far along the spine the head's end must move to reach the head leaf (None: no such leaf).

    The leaf the head test found (``f.head_node``) when it lies within reach of the crown, wherever the
    head's axis points (a head cylinder that found no branch points anywhere, and a raised hand's leaf can
    lie nearer the crown); else the nearest leaf within reach along the head's axis."""
    crown, axis = f.state.end(2), f.state.dirs[2]
    leaves = np.asarray(f.wg.leaves, dtype=int)
    if leaves.size == 0:
        return None
    d = f.wg.positions()[leaves] - crown
    dist = np.linalg.norm(d, axis=1)
    reach = f.params.inverted_anchor_down if f.inverted else f.params.root_search_down
    near = dist <= reach + f.params.tip_match_distance
    known = near & (leaves == f.head_node)
    ok = near & (np.abs(d @ axis) >= 0.7 * dist)
    if not (known.any() or ok.any()):
        return None
    k = int(np.argmax(known)) if known.any() else int(np.argmin(np.where(ok, dist, np.inf)))
    return float(np.clip(d[k] @ spine, -reach, f.params.root_search_up))


def refit_limbs(f: Fitter) -> None:
    """Search every part's axis again from where it is (after the root moved), exclusive scores afresh."""
    f.cloud.reset()
    for i in (1, 0, 2, 7, 8, 9, 10, 3, 4, 5, 6):
        if i == 0:
            d, _ = f.search(0, f.state.dirs[0], score=f.plain, limit=f.limit(0), first=10.0)
            f.state.set_root_rotation(frame_from(-d, f.state.R[:, 0]))
        else:
            d, _ = f.search(i, f.state.dirs[i], score=f.plain if i == 1 else None, first=10.0, limit=f.limit(i))
            f.state.dirs[i] = d
        f.cloud.explain(f.state.start(i), f.state.end(i), f.body.radii[i])


def knee_cue(params: FitParams, inverted: bool) -> tuple[float, float]:
    """The facing cue's knee weight and least bend (``facing.forward_cue``): ``params.inverted_knees`` with the
    chest pointing down, 1 otherwise."""
    return (params.inverted_knees if inverted else 1.0), params.knee_cue_least


def legs_crossed(state: PoseState) -> bool:
    """True when the knees lie the other way round along the root's lateral axis than the hips do."""
    return bool((state.end(9) - state.end(7)) @ state.R[:, 0] < 0)


def exchanged_legs(state: PoseState) -> PoseState:
    """A copy of ``state`` with each thigh pointing toward the other's knee and each shank toward the other's ankle."""
    s = state.copy()
    knees, ankles = (state.end(7), state.end(9)), (state.end(8), state.end(10))
    s.dirs[7], s.dirs[9] = unit(knees[1] - s.start(7)), unit(knees[0] - s.start(9))
    s.dirs[8], s.dirs[10] = unit(ankles[1] - s.end(7)), unit(ankles[0] - s.end(9))
    return s


def uncross_legs(f: Fitter) -> bool:
    """The legs exchanged (``exchanged_legs``), then every part's axis searched again (``refit_limbs``); kept,
    returning True, when the cylinders overlap the voxels more.

    The legs are fitted one after the other: in a cartwheel the first thigh can take the other leg, raised
    past the horizontal, when it holds more voxels, and the second is left the first's. Uncrossed, the two
    cover the same legs without each thigh passing in front of the other hip."""
    before = f.state
    f.state = exchanged_legs(before)
    refit_limbs(f)
    if overlap(f.cloud, f.state) > overlap(f.cloud, before):
        return True
    f.state = before
    return False


def second_pass(f: Fitter, graph: ReebGraph, move: np.ndarray,
                chains: tuple[tuple[int, ...], ...] = CHAINS, params: FitParams | None = None) -> Fitter:
    """Fit the limbs (``chains``) again from scratch (graph candidates, backtracking) on the moved torso, on a
    fresh graph (the head anchor, when it runs again, needs the head leaf and which way the chest points),
    with ``params`` (None: ``f``'s)."""
    g = Fitter(graph, f.cloud, f.body, params or f.params, state=f.state)
    g.inverted, g.head_node = f.inverted, f.head_node
    g.state.root = g.state.root + move
    g.state.dirs[2:] = np.nan
    f.cloud.reset()
    for i in (1, 0):
        f.cloud.explain(g.state.start(i), g.state.end(i), g.body.radii[i])
    g.ends = {}
    for chain in chains:
        g.limb(chain)
    return g


def overlap(cloud: VoxelCloud, state: PoseState) -> float:
    """Intersection over union of the state's cylinders and the voxels (``cylinders.cylinder_overlap``)."""
    return cylinder_overlap(cloud, state.cylinders())


def torso_up(graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams,
             up: np.ndarray | None) -> tuple[np.ndarray | None, str, int | None]:
    """The direction the chest is first sought along, what the head leaf said (``params.head_cue``):
    "below" (it gave the direction), "above" (the head is up: no torso-core start turned over) or "", and the
    head leaf's node (None: not found, or the cue is off)."""
    u = None if up is None else unit(up)
    if u is None or params.head_cue == "off":
        return u, "", None
    node = head_leaf(graph, cloud, body.height, params)
    head = None if node is None else graph.positions[node] - graph.positions[graph.root]
    if head is None or np.linalg.norm(head) == 0:
        return u, "", None
    if params.head_cue == "always" or head @ u < 0:
        return unit(head), "below", node
    return u, "above", node


def flip_margin(graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams, up: np.ndarray) -> float:
    """How much less overlap the upside-down fit may have and still win: ``params.flip_margin`` when a leaf
    below the waist passes the head test with a wider growth range (``params.flip_growth_max``; the arms
    beside a hanging head add to the wider sphere), else 0."""
    if params.flip_margin <= 0:
        return 0.0
    loose = replace(params, head_cue_growth=(params.head_cue_growth[0], params.flip_growth_max))
    node = head_leaf(graph, cloud, body.height, loose)
    if node is None or (graph.positions[node] - graph.positions[graph.root]) @ up >= 0:
        return 0.0
    return params.flip_margin


def fit_pose_improved(graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams,
                      up: np.ndarray | None = None, seeds: Sequence[PoseState] = ()) -> tuple[PoseState, dict]:
    """The improved whole fit; returns the state and what happened.

    With ``up`` known the chest is first taken pointing up, or toward the head leaf when that lies
    below the waist (``torso_up``); otherwise, with ``params.upside_down``, when that fit's cylinders
    overlap the voxels less than ``params.upside_down_below`` (``overlap``), the fit is also done with
    the chest pointing down (a cartwheel, a handstand) and the better one kept, also when the head leaf was
    found above the waist (a handstand's legs held together make the thickest tip).
    When the head leaf is known and that fit overlaps the voxels less than ``params.waist_from_head_below``,
    the fit is also done with the waist started from the head leaf (``waist_from_head``), kept if better.
    The fit is also done from the torso's core (``core_starts``: the voxels' thickest part, which the limbs
    do not move): along its axis the way the fit's spine points, when that start lies over
    ``params.torso_core_skip`` from the fit's waist (or the fit left a part without a sub-skeleton) and the fit
    overlaps less than ``params.torso_core_below``;
    the other way too when it overlaps less than ``params.upside_down_below`` and no head leaf said which
    way is up. Each hypothesis that overlaps more is kept, and the refits after it start where it did.
    Each of ``seeds`` (the fits of the frames around, for a frame the sequence found suspect:
    ``reseed.reseed_suspects``) is a start too: its waist, its spine's way and its facing, kept if better.
    When the feet say the person faces elsewhere than the fitted torso (more than
    ``params.facing_refit_deg``), the fit is done again turned to the feet's facing, kept if better.
    """
    u, head, node = torso_up(graph, cloud, body, params, up)
    cued = head == "below"
    how: dict = {"up": u, "inverted": cued and bool(u @ unit(up) < 0)}  # the kept fit's start: fit_once's arguments
    state, info = fit_once(graph, cloud, body, params, head_node=node, **how)
    tried = ["toward the head leaf" if cued else "upright" if u is not None else "as found"]
    value = None  # overlap(cloud, state), once it is needed

    def attempt(name: str, flag: dict, margin: float = 0.0, **start) -> None:
        """Fit again from ``start`` (fit_once's arguments); kept when it overlaps the voxels more (less ``margin``)."""
        nonlocal state, info, value, how
        tried.append(name)
        other, other_info = fit_once(graph, cloud, body, params, head_node=node, **start)
        other_value = overlap(cloud, other)
        if other_value > value - margin:
            state, info, value, how = other, {**other_info, **flag}, other_value, start

    start = waist_from_head(graph, node, body) if params.waist_from_head else None
    if start is not None and np.linalg.norm(start - state.root) > params.waist_from_head_skip:
        value = overlap(cloud, state)
        if value < params.waist_from_head_below:
            attempt("waist from the head", {"waist_from_head": True}, **how, root=start)
    if u is not None and params.upside_down and head != "below":  # a head leaf above can be a handstand's legs
        value = overlap(cloud, state) if value is None else value
        if value < params.upside_down_below:
            attempt("upside down", {}, flip_margin(graph, cloud, body, params, u), up=u, upside_down=True)
    if params.torso_core:  # the waist from the torso's core: its way along the spine, and the other when the fit is poor
        value = overlap(cloud, state) if value is None else value
        before, spine = value, unit(state.end(1) - state.root)
        if before < max(params.torso_core_below, params.upside_down_below):  # else neither is tried: no core needed
            for a, start in sorted(core_starts(cloud, body, params), key=lambda s: -float(s[0] @ spine)):
                down = up is not None and bool(a @ unit(up) < 0)
                if a @ spine >= 0:  # the way the fit points, unless its start lies near the fit's waist
                    if before < params.torso_core_below and (np.linalg.norm(start - state.root) > params.torso_core_skip
                                                             or info.get("failed_parts")):
                        attempt("from the torso's core", {"torso_core": True}, up=a, inverted=down, root=start)
                elif head == "" and before < params.upside_down_below:  # no head leaf said which way is up
                    attempt("from the torso's core, turned over", {"torso_core": True}, up=a, inverted=down, root=start)
    for k, seed in enumerate(seeds):
        value = overlap(cloud, state) if value is None else value
        spine = unit(seed.end(1) - seed.root)
        attempt("from a neighbour's fit", {"seeded_by": k}, up=spine, inverted=up is not None and bool(spine @ unit(up) < 0),
                root=seed.root, lateral=seed.R[:, 0])
    down = bool(how.get("upside_down") or how.get("inverted"))
    lateral = lateral_from_feet(cloud, state, *knee_cue(params, down))
    if lateral is not None and abs(lateral @ state.R[:, 0]) < np.cos(np.radians(params.facing_refit_deg)):
        tried.append("turned to the feet")
        turned, other_info = fit_once(graph, cloud, body, params, head_node=node, **{**how, "lateral": lateral})
        turned_value = overlap(cloud, turned)
        if params.facing_refit == "always" or turned_value > (overlap(cloud, state) if value is None else value):
            state, info, value = turned, {**other_info, "turned_by_feet": True}, turned_value
    value = overlap(cloud, state) if value is None else value
    if params.forearm_rescue:
        rescued, rescued_value = rescue_forearms(cloud, body, params, state)
        if rescued_value > value:
            state, info, value = rescued, {**info, "forearms_rescued": True}, rescued_value
    return state, {**info, **({"upside_down": True} if down else {}), "hypotheses": tried, "overlap": value}


def rescue_forearms(cloud: VoxelCloud, body: BodyModel, params: FitParams, state: PoseState) -> tuple[PoseState, float]:
    """A copy of ``state`` whose forearms that fill less than ``params.min_fill`` of their cylinders, every other
    part's voxels explained, are searched again from the body frame's six axes (the best axis kept when it scores
    more), and its overlap with the voxels (-inf: no forearm moved).

    A hand held before the belly lies 60-80 degrees from every graph branch and from the hanging and folded
    starts, and the search from those climbs to a local best while the true axis scores twice as high."""
    score, out, moved = part_score(cloud, params), state.copy(), False
    cloud.reset()
    for k in range(len(body.names)):
        if k not in FOREARMS:
            cloud.explain(out.start(k), out.end(k), body.radii[k])
    others = cloud.marks()  # every part's voxels but the forearms' (the marks are a union: the order does not matter)
    for i, other in zip(FOREARMS, FOREARMS[::-1]):
        cloud.restore(others)
        cloud.explain(out.start(other), out.end(other), body.radii[other])
        start, length, radius = out.start(i), body.lengths[i], body.radii[i]
        best = float(score(cloud, start, out.dirs[i][None], length, radius)[0])
        if fill(cloud, best, length, radius) >= params.min_fill:
            continue
        for axis in (*out.R.T, *-out.R.T):
            d, s = pattern_search(cloud, score, start, axis, length, radius, np.radians(params.first_step_deg),
                                  np.radians(params.last_step_deg))
            if s > best:
                best, out.dirs[i], moved = s, d, True
    cloud.reset()
    return out, (overlap(cloud, out) if moved else -np.inf)


def core_starts(cloud: VoxelCloud, body: BodyModel, params: FitParams) -> list[tuple[np.ndarray, np.ndarray]]:
    """The whole fit's starts from the torso's core (``torsocore.torso_core``): for each way along its axis
    (unit (3,), the chest's first direction), the waist ``params.torso_core_waist`` of the height below the
    core's centroid (3,); none when the voxels have no core."""
    core = torso_core(cloud, params.torso_core_depth * body.radii[1])
    if core is None:
        return []
    centre, axis = core
    return [(a, centre - params.torso_core_waist * body.height * a) for a in (axis, -axis)]


def waist_from_head(graph: ReebGraph, node: int | None, body: BodyModel) -> np.ndarray | None:
    """(3,) a waist placed from the head leaf ``node``: the crown-to-waist length (head + chest) from it, on
    the line toward the graph's root; None without a head leaf (or with the root on it).

    The graph's root is the middle of the lowest-mu band, which climbs toward the chest when the arms
    spread or one leg rises (40 cm above the hips on a CMU frame standing on one leg, arms out), where
    the chest fitted from it finds no room and takes an arm."""
    if node is None:
        return None
    head, reeb = graph.positions[node], graph.positions[graph.root]
    d = float(np.linalg.norm(reeb - head))
    return None if d <= 0 else head + (body.lengths[1] + body.lengths[2]) * (reeb - head) / d


def fit_once(graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams,
             up: np.ndarray | None, upside_down: bool = False, lateral: np.ndarray | None = None,
             inverted: bool = False, head_node: int | None = None, root: np.ndarray | None = None) -> tuple[PoseState, dict]:
    """One whole fit from the graph: torso, limbs, root refinement, facing; ``root``: where to start the
    waist instead of the graph's root. With ``params.root_pass_candidates`` the first limbs, fitted with fewer sphere
    intersections, only place the body (``refine_root``), and the limbs are always fitted again from the graph
    (``second_pass``)."""
    cloud.reset()
    placing = params.root_pass_candidates > 0 and params.refine_root and params.second_pass  # the first limbs only place the body
    first = replace(params, candidates=params.root_pass_candidates,
                    lower_candidates=params.root_pass_lower_candidates) if placing else params
    f = Fitter(graph, cloud, body, first, root)
    f.inverted = inverted or upside_down
    f.head_node = head_node
    f.torso(up, upside_down, lateral)
    chains = CHAINS
    if params.head_anchor_first:  # the head, then the crown on the head leaf, before the limbs
        f.limb(CHAINS[0])
        spine = unit(f.state.end(1) - f.state.root)
        along = head_anchor(f, spine)
        chains = CHAINS[1:]
        if along is not None and abs(along) > params.second_pass_move:
            f, chains = second_pass(f, graph, along * spine, chains=()), CHAINS
    for chain in chains:
        f.limb(chain)
    move = np.zeros(3)
    if params.refine_root:
        move = refine_root(f)
        if placing or (params.second_pass and np.linalg.norm(move) > params.second_pass_move):
            f = second_pass(f, graph, move, params=params)
        else:
            f.state.root = f.state.root + move
            if np.linalg.norm(move) >= params.refit_least_move:
                refit_limbs(f)
    uncrossed = params.uncross_legs and legs_crossed(f.state) and uncross_legs(f)
    if facing_is_swapped(cloud, f.state, *knee_cue(params, f.inverted)):
        f.state.swap_sides()
    return f.state, {"failed_parts": f.failed, "root_move": move.tolist(), **({"uncrossed": True} if uncrossed else {})}
