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
- The torso's facing from the shoulder and hip lines (``facing.lateral_from_girdles``).
"""

from __future__ import annotations

import numpy as np

from .body import BodyModel
from .config import FitParams
from .core import ReebGraph
from .cylinders import VoxelCloud
from .facing import facing_is_swapped, lateral_from_girdles
from .fit_paper import candidates, place_end
from .kinematics import PoseState, frame_from, unit
from .search import Score, fill, pattern_search
from .subskeleton import WorkGraph

#: Limb chains in the order they are fitted: head, legs, then arms (the most ambiguous last).
CHAINS: tuple[tuple[int, ...], ...] = ((2,), (7, 8), (9, 10), (3, 4), (5, 6))


class Fitter:
    """One frame's improved fit: the cloud, the editable graph, the state and the score."""

    def __init__(self, graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams) -> None:
        self.cloud, self.params, self.body = cloud, params, body
        self.wg = WorkGraph(graph)
        self.state = PoseState(body, self.wg.pos[self.wg.root])
        self.score = Score(exclusive=params.exclusive, shell=params.shell_weight)
        self.ends: dict[int, int] = {}
        self.failed: list[str] = []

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
        allowed = None if start_node == self.wg.root else self.wg.downstream(start_node, self.params.downstream_slack)
        hits = candidates(self.wg, self.cloud, score or self.score, start, length, radius, away_from, allowed)
        out = []
        for hit in hits[: self.params.candidates]:
            d, s = self.search(i, hit[1] - start, score, limit)
            path = self.wg.shortest_path(start_node, hit[2])
            claimed = np.mean([self.wg.flag[n] for n in path[1:]]) if len(path) > 1 else 0.0
            out.append((s * (1.0 - 0.5 * claimed), d, hit))
        return sorted(out, key=lambda o: -o[0])

    def accept(self, i: int, start_node: int, option: tuple[float, np.ndarray, tuple] | None, fallback: np.ndarray) -> None:
        """Set part ``i``'s axis, claim its sub-skeleton, mark its voxels explained."""
        if option is None:
            self.failed.append(self.body.names[i])
            d, _ = self.search(i, fallback, first=45.0)
            self.state.dirs[i] = d
            self.ends[i] = self.wg.attach(self.state.end(i))
        else:
            self.state.dirs[i] = option[1]
            n_e = place_end(self.wg, option[2])
            self.wg.claim_path(self.wg.shortest_path(start_node, n_e))
            self.ends[i] = n_e
        self.cloud.explain(self.state.start(i), self.state.end(i), self.body.radii[i])

    def torso(self, up: np.ndarray | None) -> None:
        root = self.wg.root
        chest = self.options(1, root, score=Score())
        self.accept(1, root, chest[0] if chest else None, up if up is not None else np.array([0, 0, 1.0]))
        c = self.state.dirs[1]
        pelvis = self.options(0, root, score=Score(), away_from=c, limit=(-c, np.radians(60)))
        self.state.dirs[0] = pelvis[0][1] if pelvis else -c
        lateral = lateral_from_girdles(self.cloud, self.state)
        self.state.set_root_rotation(frame_from(-self.state.dirs[0], lateral))
        self.cloud.explain(self.state.start(0), self.state.end(0), self.body.radii[0])

    def start_node(self, i: int) -> int:
        parent = self.body.parents[i]
        if i in (2, 4, 6, 8, 10) and parent in self.ends:
            return self.ends[parent]
        return self.wg.attach(self.state.start(i))

    def limb(self, chain: tuple[int, ...]) -> None:
        """Fit a one- or two-part chain, backtracking over the upper part's alternatives."""
        upper = chain[0]
        fallback = self.state.dirs[self.body.parents[upper]]
        n_o = self.start_node(upper)
        opts = self.options(upper, n_o)
        if len(chain) == 1 or not opts:
            self.accept(upper, n_o, opts[0] if opts else None, fallback)
            if len(chain) > 1:
                self.limb(chain[1:])
            return
        best = None
        for opt in opts:
            trial = self.state.dirs[upper].copy()
            self.state.dirs[upper] = opt[1]
            child = self.options(chain[1], self.wg.attach(self.state.end(upper)))
            self.state.dirs[upper] = trial
            total = opt[0] + (child[0][0] if child else 0.0)
            ok = bool(child) and fill(self.cloud, child[0][0], self.body.lengths[chain[1]], self.body.radii[chain[1]]) >= self.params.min_fill
            if best is None or total > best[0]:
                best = (total, opt)
            if ok and opt is opts[0]:
                break
        self.accept(upper, n_o, best[1], fallback)
        lower = chain[1]
        n_lo = self.start_node(lower)
        child = self.options(lower, n_lo)
        self.accept(lower, n_lo, child[0] if child else None, self.state.dirs[upper])


def fit_pose_improved(graph: ReebGraph, cloud: VoxelCloud, body: BodyModel, params: FitParams,
                      up: np.ndarray | None = None) -> tuple[PoseState, dict]:
    """The improved whole fit; returns the state and what happened."""
    cloud.reset()
    f = Fitter(graph, cloud, body, params)
    f.torso(None if up is None else unit(up))
    for chain in CHAINS:
        f.limb(chain)
    if facing_is_swapped(cloud, f.state):
        f.state.swap_sides()
    return f.state, {"failed_parts": f.failed}
