"""Sub-skeletons on the Reeb graph (paper section 3.3 and 3.3.1).

``WorkGraph`` is an editable copy of a ``core.ReebGraph``: nodes can be
inserted on edges (the far joint's node n_e), each node carries the paper's
flag (False = F, True = T: already part of a body part's sub-skeleton), and
``claim_path`` runs the paper's steps 1-6 that duplicate shared nodes so that
every body part ends up with its own independent path.
"""

from __future__ import annotations

import heapq

import numpy as np

from . import fit_kernels
from .core import ReebGraph


class WorkGraph:
    """An editable skeleton graph with per-node flags."""

    def __init__(self, graph: ReebGraph) -> None:
        self.pos: list[np.ndarray] = [np.asarray(p, dtype=float) for p in graph.positions]
        self.adj: list[set[int]] = [set(a) for a in graph.neighbours()]
        self.flag: list[bool] = [False] * len(self.pos)
        self.original: list[int] = list(range(len(self.pos)))  # which input node a node copies
        self.root = int(graph.root)
        self.leaves = tuple(int(n) for n in graph.leaves)
        self._lengths: dict[tuple[int, int], float] = {}  # edge lengths as computed (node positions never move)
        self._cache: dict[str, np.ndarray] = {}  # the edge list until the graph changes
        self._P = np.array(self.pos, dtype=float).reshape(-1, 3)  # rows 0 .. _rows - 1: pos as one array (room to grow)
        self._rows = len(self.pos)

    def copy(self) -> WorkGraph:
        """An independent copy (nodes, edges, flags; the positions' arrays are shared: they never change)."""
        g = WorkGraph.__new__(WorkGraph)
        g.pos, g.adj, g.flag, g.original = list(self.pos), [set(a) for a in self.adj], list(self.flag), list(self.original)
        g.root, g.leaves = self.root, self.leaves
        g._lengths, g._cache = dict(self._lengths), dict(self._cache)
        g._P, g._rows = self._P[: self._rows].copy(), self._rows
        return g

    @property
    def n_nodes(self) -> int:
        return len(self.pos)

    def positions(self) -> np.ndarray:
        return self._positions().copy()

    def edge_list(self) -> np.ndarray:
        return self._edges().copy()

    def _positions(self) -> np.ndarray:
        """(n_nodes, 3), the nodes added since last time appended to one array (read only: ``positions`` hands
        out copies)."""
        n = len(self.pos)
        if self._rows < n:
            if len(self._P) < n:
                grown = np.empty((max(2 * len(self._P), n), 3))
                grown[: self._rows] = self._P[: self._rows]
                self._P = grown
            self._P[self._rows: n] = self.pos[self._rows: n]
            self._rows = n
        return self._P[:n]

    def _edges(self) -> np.ndarray:
        """(E, 2) the edges a < b in node order, kept until the graph changes."""
        if "edges" not in self._cache:
            flat: list[int] = []  # a flat list: numpy reads it ~2x faster than a list of pairs
            for a, near in enumerate(self.adj):
                for b in near:
                    if a < b:
                        flat += (a, b)
            self._cache["edges"] = np.array(flat, dtype=int).reshape(-1, 2)
        return self._cache["edges"]

    def length(self, n: int, m: int) -> float:
        """|pos[m] - pos[n]|, computed once per edge."""
        key = (n, m)
        if key not in self._lengths:
            self._lengths[key] = float(np.linalg.norm(self.pos[m] - self.pos[n]))
        return self._lengths[key]

    def add_node(self, point: np.ndarray, copy_of: int | None = None) -> int:
        self.pos.append(np.asarray(point, dtype=float).copy())
        self.adj.append(set())
        self.flag.append(False)
        self.original.append(self.original[copy_of] if copy_of is not None else -1)
        self._cache.pop("edges", None)
        return self.n_nodes - 1

    def connect(self, a: int, b: int) -> None:
        if a != b:
            self.adj[a].add(b)
            self.adj[b].add(a)
            self._cache.pop("edges", None)

    def disconnect(self, a: int, b: int) -> None:
        self.adj[a].discard(b)
        self.adj[b].discard(a)
        self._cache.pop("edges", None)

    def insert_on_edge(self, a: int, b: int, point: np.ndarray) -> int:
        """Split edge (a, b) at ``point``; a node there inherits a flag only if both ends carry it."""
        if _allclose(point, self.pos[a]):
            return a
        if _allclose(point, self.pos[b]):
            return b
        n = self.add_node(point)
        self.disconnect(a, b)
        self.connect(a, n)
        self.connect(n, b)
        self.flag[n] = self.flag[a] and self.flag[b]
        return n

    def sphere_intersections(self, centre: np.ndarray, radius: float) -> list[tuple[np.ndarray, int, int]]:
        """Points where the sphere |x - centre| = radius crosses an edge: (point, a, b) per crossing."""
        edges = self._edges()
        if edges.size == 0:
            return []
        P = self._positions()
        # |a + t d|^2 = r^2  ->  (d.d) t^2 + 2 (a.d) t + (a.a - r^2) = 0, a = P[e0] - centre, d = P[e1] - P[e0]
        hit, roots = fit_kernels.sphere_crossings(P, edges, np.ascontiguousarray(centre, float), radius * radius)
        out = []
        for k, (t1, t2) in zip(hit.tolist(), roots.tolist()):
            for t in {t1, t2}:  # a set, as the roots always were: a double root counts once, in set order
                if 0 <= t <= 1:
                    p0 = P[edges[k, 0]]
                    out.append((p0 + t * (P[edges[k, 1]] - p0), int(edges[k, 0]), int(edges[k, 1])))
        return out

    def nearest_on_graph(self, point: np.ndarray) -> tuple[np.ndarray, int, int]:
        """The closest point of any edge to ``point``: (closest point, a, b)."""
        edges = self._edges()
        P = self._positions()
        if edges.size == 0:
            k = int(np.argmin(np.linalg.norm(P - point, axis=1)))
            return P[k].copy(), k, k
        k, q = fit_kernels.nearest_edge(P, edges, np.ascontiguousarray(point, float))
        return q, int(edges[k, 0]), int(edges[k, 1])

    def attach(self, point: np.ndarray) -> int:
        """The node at the graph point closest to ``point`` (inserted on its edge when needed)."""
        q, a, b = self.nearest_on_graph(np.asarray(point, float))
        return a if a == b else self.insert_on_edge(a, b, q)

    def distances(self, src: int) -> np.ndarray:
        """(n_nodes,) graph distance (Euclidean edge lengths) from ``src``; inf where unreachable."""
        dist = np.full(self.n_nodes, np.inf)
        dist[src] = 0.0
        heap = [(0.0, src)]
        while heap:
            d, n = heapq.heappop(heap)
            if d > dist[n]:
                continue
            for m in self.adj[n]:
                nd = d + self.length(n, m)
                if nd < dist[m]:
                    dist[m] = nd
                    heapq.heappush(heap, (nd, m))
        return dist

    def downstream(self, start: int, slack: float = 0.0, toward_root: bool = False) -> set[int]:
        """Nodes reached from ``start`` without stepping closer to the root than ``start`` (less ``slack``).

        The paper views the graph as a tree from the root n_r to the leaves (Fig. 6): a
        part's far joint lies beyond its near joint, not back toward the waist.
        """
        from_root = self.distances(self.root)
        sign = -1.0 if toward_root else 1.0  # toward_root: the chain from a tip back to the waist
        floor = sign * from_root[start] - slack
        seen, todo = {start}, [start]
        while todo:
            n = todo.pop()
            for m in self.adj[n]:
                if m not in seen and sign * from_root[m] >= floor:
                    seen.add(m)
                    todo.append(m)
        return seen

    def shortest_path(self, src: int, dst: int) -> list[int]:
        """Nodes of the shortest (Euclidean edge length) path src .. dst, [] if unreachable (eqs. 5-7).

        Dijkstra (``fit_kernels.shortest_path``): the nearest unsettled node first, ties to the
        lower node number.
        """
        return fit_kernels.shortest_path(self._positions(), self._edges(), int(src), int(dst)).tolist()

    def claim_path(self, path: list[int]) -> list[int]:
        """The paper's steps 1-6: duplicate nodes already flagged T, rewire, flag the path T.

        The first node (the fixed joint's node, legitimately shared with the parent
        part) is kept as it is. Returns the part's own path (copies where nodes were
        shared).
        """
        if not path:
            return []
        own = [path[0]]
        for i in range(1, len(path)):  # steps 1-2: i = 2 .. k
            prev, node = path[i - 1], path[i]
            copied_prev = own[-1] != prev  # n'_{i-1} exists (F_{i-1} = T, not the start node)
            if self.flag[node]:  # step 3 -> 4: a copy at the same position
                copy = self.add_node(self.pos[node], copy_of=node)
                if not self.flag[prev]:  # step 5, F_{i-1} = F: move the edge onto the copy
                    self.disconnect(prev, node)
                self.connect(own[-1], copy)
                own.append(copy)
            else:  # step 6: F_{i-1} = T moves the edge from n_{i-1} to its copy
                if copied_prev:
                    self.disconnect(prev, node)
                self.connect(own[-1], node)
                own.append(node)
        for n in own:
            self.flag[n] = True
        return own


def _allclose(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose(a, b)`` for finite points (its very test, |a - b| <= 1e-8 + 1e-5 |b|, without its overhead)."""
    return all(abs(x - y) <= 1e-8 + 1e-5 * abs(y) for x, y in zip(np.asarray(a, float).tolist(), np.asarray(b, float).tolist()))  # the same steps
