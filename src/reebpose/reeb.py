"""Mesh + mu -> the Reeb graph of mu: the body's skeleton graph (paper section 2.1.1).

In the spirit of aMRG (Tung & Schmitt 2005, after Hilaga et al. 2001) the
range [0, 1] of mu is cut into ranges: a first one [0, ``root_range``) and
``ReebParams.levels`` equal ones above it. The surface is cut into regions,
one per connected piece of the surface whose mu falls in one range (mu is
linear on each triangle and triangles are cut along the range boundaries,
``reebpose.bands``). A coarser resolution (half the levels) is the same
construction with ranges merged pairwise, so ``reeb_graph(mesh, mu,
ReebParams(levels=L // 2))`` is the parent resolution of ``levels=L``.
Before cutting, mu is smoothed a little (``smooth_iterations``) and regions
smaller than ``min_region_area`` are merged into a neighbour: both only
against the jaggedness of graph distances.

What a node is
    One region: a connected piece of the surface whose mu lies in one range
    (``mu_range``; a pruned branch widens its junction's range);
    ``vertex_node`` maps every mesh vertex to the node holding it. ``mu`` and
    ``mu_range`` are in the lightly smoothed mu the surface was cut by. ``positions`` is the area-weighted
    centroid of the region's surface: for a band around a limb or the trunk it
    lies on the part's axis, inside the body. A leaf is placed at the centroid
    of its highest mu range only: its tip's cap, a few cm under the tip (a
    leaf that absorbed pruned branches, a palm with its fingers, would
    otherwise sit mid-hand). ``mu`` is the region's area-weighted mean
    mu, ``area`` its surface area (m^2).

What an edge is
    Two regions that touch: across a triangle edge, or along a range boundary
    inside a triangle. Along a limb the graph is a chain of nodes of rising mu,
    2-4 cm apart at 32 ranges.

Root, leaves, loops
    ``root`` is the node of lowest mean mu: a band around the trunk near the
    navel (mu is flat around the pelvis, so no single vertex would do), on
    the trunk's axis 6-11 cm above the hip joints with the arms down, 15-19 cm
    with the arms raised (README).
    ``leaves`` are the nodes none of whose neighbours has a higher mean mu
    (the tips: crown, hands, feet). ``loops`` is the graph's first Betti
    number E - N + C; touching limbs (a hand on a hip) make real loops and
    they are kept; ``stats["cycles"]`` lists one node cycle per loop.
    A tip branch whose mu rises less than ``ReebParams.prune_mu`` above its
    junction is noise: its regions are merged into the junction node. So is
    a loop whose nodes span less than ``prune_mu`` in mu (a cutting artefact
    at a saddle): its nodes become one. ``stats`` counts both.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .bands import Bands, cut_bands, level_bounds
from .config import ReebParams
from .core import Mesh, ReebGraph
from .errors import InputError
from .halfedges import mesh_half_edges
from .mesh_kernels import component_labels, group_extremes


def reeb_graph(mesh: Mesh, mu: np.ndarray, params: ReebParams = ReebParams()) -> ReebGraph:
    """The Reeb graph of ``mu`` over ``mesh`` (module docstring: what nodes and edges mean).

    Parameters
    ----------
    mesh : (V vertices) a connected surface in metres.
    mu : (V,) the normalised integral geodesic, in [0, 1].
    params : number of mu ranges, smoothing, speck size and the noise-branch threshold.

    Returns
    -------
    ReebGraph with positions (N, 3) m, mu (N,), mu_range (N, 2), area (N,) m^2,
    edges (E, 2), root, leaves, loops, vertex_node (V,), stats.
    """
    mu = _check_mu(mesh, mu)
    src, dst = _mesh_edges(mesh)
    bounds = level_bounds(params.levels, params.root_range)
    bands = cut_bands(mesh, _normalise(smooth(mu, src, dst, params.smooth_iterations)), bounds)
    a, b = np.concatenate([bands.same, bands.step]).T
    area = bands.area + 1e-12  # a piece cut on a level line has no area but must still weigh something
    region = component_labels(len(area), bands.same[:, 0], bands.same[:, 1])[1]
    region, links = _absorb_specks(region, _region_links(region, a, b), area, params.min_region_area)
    node_of, merged = _prune(region, links, bands, area, params.prune_mu)
    return _assemble(bands, bounds, area, node_of[region], _relink(links, node_of)[:, :2], params, merged)


def _check_mu(mesh: Mesh, mu: np.ndarray) -> np.ndarray:
    mu = np.asarray(mu, dtype=float)
    if mu.shape != (len(mesh.vertices),):
        raise InputError(f"reeb_graph: mu must have one value per mesh vertex, shape ({len(mesh.vertices)},), got {mu.shape}")
    if not np.all(np.isfinite(mu)) or mu.min() < -1e-9 or mu.max() > 1 + 1e-9:
        raise InputError(f"reeb_graph: mu must be finite and in [0, 1] (geodesic.integral_geodesic), got {mu.min():.3g}..{mu.max():.3g}")
    return np.clip(mu, 0.0, 1.0)


def _normalise(values: np.ndarray) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    return (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)


def _mesh_edges(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Each undirected mesh edge once (as the half-edge going from the smaller index)."""
    src, dst, _ = mesh_half_edges(mesh)
    one = src < dst
    return src[one], dst[one]


def _absorb_specks(region: np.ndarray, links: np.ndarray, areas: np.ndarray, min_area: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge each region smaller than ``min_area`` (m^2) into the neighbour it shares most mesh edges with.

    ``links`` are the regions' :func:`_region_links`; returns the new (P,) region label and its links.
    """
    for _ in range(8):  # a speck inside a speck needs a second pass; a few passes always suffice
        count = int(region.max()) + 1
        area = np.bincount(region, weights=areas, minlength=count)
        lo, hi, shared = links.T
        small, other, shared = np.r_[lo, hi], np.r_[hi, lo], np.r_[shared, shared]
        keep = area[small] < min_area
        if not keep.any():
            break
        by_key = np.argsort(small[keep] * count + other[keep], kind="stable")
        small, other, shared = small[keep][by_key], other[keep][by_key], shared[keep][by_key]
        # prefer the neighbour sharing most edges, then the larger one
        order = np.lexsort((area[other], shared, small))
        target = np.arange(count)
        target[small[order]] = other[order]  # the last write per speck is its best neighbour
        # two specks pointing at each other: let the smaller index win, so no cycle is left
        swap = target[target] == np.arange(count)
        target[swap & (target > np.arange(count))] = np.flatnonzero(swap & (target > np.arange(count)))
        new_id = np.unique(_find_roots(target), return_inverse=True)[1]
        region, links = new_id[region], _relink(links, new_id)
    return region, links


def _region_links(label: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(E, 3) each pair of labels joined by piece pairs a-b once: smaller, larger, how many pairs join them."""
    la, lb = label[a], label[b]
    cross = la != lb
    return _count_links(np.minimum(la[cross], lb[cross]), np.maximum(la[cross], lb[cross]), None, int(label.max()) + 1)


def _relink(links: np.ndarray, new_id: np.ndarray) -> np.ndarray:
    """The links after relabelling by ``new_id`` (old label -> new): merged labels' links add up."""
    la, lb = new_id[links[:, 0]], new_id[links[:, 1]]
    cross = la != lb
    return _count_links(np.minimum(la[cross], lb[cross]), np.maximum(la[cross], lb[cross]), links[cross, 2],
                        int(new_id.max()) + 1)


def _count_links(lo: np.ndarray, hi: np.ndarray, weight: np.ndarray | None, count: int) -> np.ndarray:
    """(E, 3) unique (lo, hi) in rising order with their summed weight (1 each when None)."""
    key, inverse = np.unique(lo * count + hi, return_inverse=True)
    total = np.bincount(inverse, weights=weight, minlength=len(key)).astype(np.int64)
    return np.stack([key // count, key % count, total], axis=1).astype(np.int64)


def smooth(values: np.ndarray, a: np.ndarray, b: np.ndarray, iterations: int) -> np.ndarray:
    """Average each vertex with its neighbours along the edges a-b, ``iterations`` times (uniform weights)."""
    n = len(values)
    ends = np.concatenate([a, b])
    degree = np.bincount(ends, minlength=n) + 1.0
    for _ in range(iterations):
        values = (values + np.bincount(a, values[b], n) + np.bincount(b, values[a], n)) / degree
    return values


def _region_means(label: np.ndarray, values: np.ndarray, weights: np.ndarray, count: int) -> np.ndarray:
    total = np.bincount(label, weights=weights, minlength=count)
    return np.bincount(label, weights=weights * values, minlength=count) / np.maximum(total, 1e-300)


def _prune(region, links, bands: Bands, areas, prune_mu: float) -> tuple[np.ndarray, dict]:
    """Merge noise loops and noise tip branches; returns the node of each region and what was merged.

    A loop whose nodes' mu spans less than ``prune_mu`` is a cutting artefact at a saddle
    (two pieces of one range meeting two of the next): its nodes become one. A real loop
    (a hand on the hip) spans far more, from the trunk up the arm.
    """
    count = int(region.max()) + 1
    node_mu = _region_means(region, bands.mu, areas, count)
    bottom, top = group_extremes(region, bands.bottom, bands.top, count)
    adj = [set() for _ in range(count)]
    for p, q in links[:, :2]:
        adj[p].add(int(q))
        adj[q].add(int(p))
    parent = np.arange(count)
    merged = {"pruned_branches": 0, "pruned_loops": 0}
    while (loop := _smallest_loop(adj, node_mu, prune_mu)) is not None:
        keep = min(loop, key=lambda n: node_mu[n])
        _merge(adj, parent, (top, bottom), set(loop) - {keep}, keep)
        merged["pruned_loops"] += 1
    while (branch := _weakest_branch(adj, node_mu, top, bottom, prune_mu)) is not None:
        _merge(adj, parent, (top, bottom), *branch)
        merged["pruned_branches"] += 1
    alive = np.flatnonzero(parent == np.arange(count))
    new_id = np.full(count, -1)
    new_id[alive] = np.arange(len(alive))
    return new_id[_find_roots(parent)], merged


def _merge(adj: list[set], parent: np.ndarray, extent: tuple[np.ndarray, np.ndarray], nodes: set, into: int) -> None:
    """Fold ``nodes`` into node ``into``: its neighbours become ``into``'s; ``extent`` = (top, bottom) mu widen."""
    for n in nodes:
        parent[n] = into
        for m in adj[n] - nodes - {into}:
            adj[m].discard(n)
            adj[m].add(into)
            adj[into].add(m)
        adj[n] = set()
    adj[into] -= nodes
    top, bottom = extent
    top[into] = max(top[into], max(top[n] for n in nodes))
    bottom[into] = min(bottom[into], min(bottom[n] for n in nodes))


def _smallest_loop(adj: list[set], node_mu: np.ndarray, prune_mu: float) -> list[int] | None:
    """The basis cycle of least mu span, if that span is below ``prune_mu``."""
    edges = np.array([(p, q) for p in range(len(adj)) for q in adj[p] if p < q], dtype=np.int64).reshape(-1, 2)
    if len(edges) < len(adj):  # a tree (or a forest) has no loop
        return None
    spans = [(float(np.ptp(node_mu[c])), c) for c in cycle_basis([sorted(n) for n in adj], edges)]
    small = [sc for sc in spans if sc[0] < prune_mu]
    return min(small, key=lambda sc: sc[0])[1] if small else None


def _find_roots(parent: np.ndarray) -> np.ndarray:
    root = parent.copy()
    while True:
        nxt = root[root]
        if np.array_equal(nxt, root):
            return root
        root = nxt


def _weakest_branch(adj, node_mu, top, bottom, prune_mu: float):
    """The tip branch of least persistence below ``prune_mu``: (its nodes, its junction), or None.

    A tip branch runs from a leaf of degree 1 through nodes of degree 2 to a
    junction (degree >= 3); a leaf touching several lower nodes (a cap over two
    bands) is a branch of its own, merged into its highest neighbour. The
    persistence is how far mu rises along the branch, from the lowest mu of its
    nodes to its tip (not from the junction's mean: the root's range is wide).
    """
    best = None
    for leaf in range(len(adj)):
        if not adj[leaf] or any(node_mu[m] > node_mu[leaf] for m in adj[leaf]):
            continue
        chain, junction = _branch(adj, leaf, node_mu)
        if junction is None:
            continue  # the whole graph is one chain (a capsule): no junction to merge into
        persistence = top[leaf] - min(bottom[n] for n in chain)
        if persistence < prune_mu and (best is None or persistence < best[0]):
            best = (persistence, set(chain), junction)
    return None if best is None else best[1:]


def _branch(adj, leaf: int, node_mu) -> tuple[list[int], int | None]:
    """The nodes from ``leaf`` down to its junction, and the junction (None when there is none)."""
    if len(adj[leaf]) > 1:
        return [leaf], max(adj[leaf], key=lambda m: node_mu[m])
    chain, prev, cur = [leaf], leaf, next(iter(adj[leaf]))
    while len(adj[cur]) == 2:
        chain.append(cur)
        prev, cur = cur, next(m for m in adj[cur] if m != prev)
    return chain, (cur if len(adj[cur]) >= 3 else None)


def _assemble(bands: Bands, bounds: np.ndarray, area: np.ndarray, node, edges, params: ReebParams,
              merged: dict) -> ReebGraph:
    """The ReebGraph of the final (P,) node label of each piece and the (E, 2) node pairs that touch."""
    count = int(node.max()) + 1
    node_area = np.bincount(node, weights=area, minlength=count)
    positions = np.stack([_region_means(node, bands.centroid[:, k], area, count) for k in range(3)], axis=1)
    node_mu = _region_means(node, bands.mu, area, count)
    level = bands.level.astype(float)
    lo, hi = (x.astype(np.int64) for x in group_extremes(node, level, level, count))
    adj = [[] for _ in range(count)]
    for p, q in edges:
        adj[p].append(int(q))
        adj[q].append(int(p))
    leaves = tuple(i for i in range(count) if adj[i] and all(node_mu[m] < node_mu[i] for m in adj[i]))
    positions[list(leaves)] = _tops(bands, area, node, hi, leaves)
    components = connected_components(
        coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(count, count)), directed=False)[0]
    stats = {"levels": params.levels, "nodes": count, "edges": int(len(edges)), **merged,
             "cycles": cycle_basis(adj, edges)}
    return ReebGraph(positions=positions, mu=node_mu, mu_range=np.stack([bounds[lo], bounds[hi + 1]], axis=1),
                     area=node_area, edges=edges, root=int(np.argmin(node_mu)), leaves=leaves,
                     loops=int(len(edges) - count + components), vertex_node=node[bands.vertex_piece], stats=stats)


def _tops(bands: Bands, area: np.ndarray, node: np.ndarray, hi: np.ndarray, leaves: tuple[int, ...]) -> np.ndarray:
    """(len(leaves), 3) the centroid of each leaf's pieces in its highest mu range (its tip's cap)."""
    is_leaf = np.zeros(len(hi), dtype=bool)
    is_leaf[list(leaves)] = True
    top = is_leaf[node] & (bands.level == hi[node])
    count = len(hi)
    cap = np.stack([_region_means(node[top], bands.centroid[top, k], area[top], count) for k in range(3)], axis=1)
    return cap[list(leaves)]


def cycle_basis(adj: list[list[int]], edges: np.ndarray) -> list[list[int]]:
    """One node cycle per independent loop: each edge off a BFS spanning tree closes one."""
    n = len(adj)
    parent = np.full(n, -1)
    depth = np.full(n, -1)
    for start in range(n):
        if depth[start] >= 0:
            continue
        depth[start] = 0
        queue = [start]
        for cur in queue:
            for m in adj[cur]:
                if depth[m] < 0:
                    depth[m], parent[m] = depth[cur] + 1, cur
                    queue.append(m)
    cycles = []
    for p, q in edges:
        if parent[p] == q or parent[q] == p:
            continue
        left, right = [int(p)], [int(q)]
        while left[-1] != right[-1]:
            if depth[left[-1]] >= depth[right[-1]]:
                left.append(int(parent[left[-1]]))
            else:
                right.append(int(parent[right[-1]]))
        cycles.append(left + right[-2::-1])
    return cycles
