"""The compiled inner loops of the mesh steps (numba): half-edge twins, graph building, Dijkstra.

Each kernel replaces a numpy / scipy.sparse sequence that made several passes
over the mesh (a sort of every half-edge, a sparse matrix built only to be
converted, one scipy call per Dijkstra source) by one pass; the results are
the same (``tests/test_mesh_kernels.py`` checks them against the numpy/scipy
versions). The maths is documented in ``reebpose.halfedges``, ``reebpose.geodesic``
and ``reebpose.reeb``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _by_start(src: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Counting sort of the half-edges by start vertex: (n + 1,) row starts and (H,) half-edge order."""
    start = np.zeros(n + 1, dtype=np.int64)
    for h in range(len(src)):
        start[src[h] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    order = np.empty(len(src), dtype=np.int64)
    for h in range(len(src)):
        order[fill[src[h]]] = h
        fill[src[h]] += 1
    return start, order


@njit(cache=True, nogil=True)
def half_edge_twins(src: np.ndarray, dst: np.ndarray, n: int) -> np.ndarray:
    """(H,) for each half-edge src->dst the one half-edge dst->src, -1 unless the edge has exactly those two."""
    start, order = _by_start(src, n)
    out = np.full(len(src), -1, dtype=np.int64)
    for h in range(len(src)):
        s, d = src[h], dst[h]
        if s > d:
            continue  # its twin, if any, is found from the other side
        same, back, twin = 0, 0, -1
        for k in range(start[s], start[s + 1]):
            if dst[order[k]] == d:
                same += 1
        for k in range(start[d], start[d + 1]):
            if dst[order[k]] == s:
                back += 1
                twin = order[k]
        if same == 1 and back == 1:
            out[h], out[twin] = twin, h
    return out


@njit(cache=True, nogil=True)
def _root(parent: np.ndarray, v: int) -> int:
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@njit(cache=True, nogil=True)
def _number(parent: np.ndarray) -> tuple[int, np.ndarray]:
    """Label the union-find trees in order of their smallest node."""
    label = np.full(len(parent), -1, dtype=np.int64)
    count = 0
    for v in range(len(parent)):
        r = _root(parent, v)
        if label[r] < 0:
            label[r] = count
            count += 1
        label[v] = label[r]
    return count, label


@njit(cache=True, nogil=True)
def component_labels(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the graph on n nodes with edges a-b, numbered in order of their smallest node.

    The numbering is scipy.sparse.csgraph.connected_components' for an undirected graph.
    """
    parent = np.arange(n)
    for e in range(len(a)):
        ra, rb = _root(parent, a[e]), _root(parent, b[e])
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return _number(parent)


@njit(cache=True, nogil=True)
def patch_labels(key: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    """As :func:`component_labels` on the nodes of ``key`` (n,), with only the edges a-b inside one key."""
    parent = np.arange(len(key))
    for e in range(len(a)):
        if key[a[e]] == key[b[e]]:
            ra, rb = _root(parent, a[e]), _root(parent, b[e])
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    return _number(parent)


@njit(cache=True, nogil=True)
def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) the area of each triangle, m^2 (half the norm of the cross product of two sides)."""
    out = np.empty(len(faces))
    for f in range(len(faces)):
        i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
        a0, a1, a2 = vertices[j, 0] - vertices[i, 0], vertices[j, 1] - vertices[i, 1], vertices[j, 2] - vertices[i, 2]
        b0, b1, b2 = vertices[k, 0] - vertices[i, 0], vertices[k, 1] - vertices[i, 1], vertices[k, 2] - vertices[i, 2]
        c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        out[f] = 0.5 * np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    return out


@njit(cache=True, nogil=True)
def triangle_centroids(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) the centroid of each triangle, metres."""
    out = np.empty((len(faces), 3))
    for f in range(len(faces)):
        for c in range(3):
            out[f, c] = (vertices[faces[f, 0], c] + vertices[faces[f, 1], c] + vertices[faces[f, 2], c]) / 3.0
    return out


@njit(cache=True, nogil=True)
def length_graph(points: np.ndarray, src: np.ndarray, dst: np.ndarray, node: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR (indptr (n + 1,), indices, lengths) of the arcs node[src] -> node[dst], each pair once, no self-loops.

    ``node`` maps the pairs' ends to the n graph nodes (clusters; ``arange`` for the vertices themselves);
    a length is the distance between the two nodes' ``points`` (metres, at least 1e-12).
    A row lists its arcs in the order they first come (not sorted: Dijkstra does not care).
    """
    n = len(points)
    a = np.empty(len(src), dtype=np.int64)
    for h in range(len(src)):
        a[h] = node[src[h]]
    start, order = _by_start(a, n)
    seen = np.full(n, -1, dtype=np.int64)
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(len(src), dtype=np.int64)
    lengths = np.empty(len(src))
    count = 0
    for v in range(n):
        for k in range(start[v], start[v + 1]):
            d = node[dst[order[k]]]
            if d != v and seen[d] != v:
                seen[d] = v
                indices[count] = d
                g0, g1, g2 = points[v, 0] - points[d, 0], points[v, 1] - points[d, 1], points[v, 2] - points[d, 2]
                lengths[count] = max(np.sqrt(g0 * g0 + g1 * g1 + g2 * g2), 1e-12)
                count += 1
        indptr[v + 1] = count
    return indptr, indices[:count].copy(), lengths[:count].copy()


@njit(cache=True, nogil=True)
def _dijkstra(indptr, indices, weights, source, dist, heap_d, heap_v) -> None:
    """Shortest path lengths from ``source`` into ``dist`` (filled with inf); binary heap, lazy deletion."""
    dist[source] = 0.0
    size = 1
    heap_d[0], heap_v[0] = 0.0, source
    while size > 0:
        d, v = heap_d[0], heap_v[0]
        size -= 1
        _sift_down(heap_d, heap_v, size)
        if d > dist[v]:
            continue
        for k in range(indptr[v], indptr[v + 1]):
            w = indices[k]
            nd = d + weights[k]
            if nd < dist[w]:
                dist[w] = nd
                heap_d[size], heap_v[size] = nd, w
                _sift_up(heap_d, heap_v, size)
                size += 1


@njit(cache=True, nogil=True)
def _sift_up(heap_d, heap_v, i) -> None:
    d, v = heap_d[i], heap_v[i]
    while i > 0:
        p = (i - 1) >> 1
        if heap_d[p] <= d:
            break
        heap_d[i], heap_v[i] = heap_d[p], heap_v[p]
        i = p
    heap_d[i], heap_v[i] = d, v


@njit(cache=True, nogil=True)
def _sift_down(heap_d, heap_v, size) -> None:
    """Move the last entry (index ``size``) to the top and sift it down a heap of ``size`` entries."""
    if size == 0:
        return
    d, v = heap_d[size], heap_v[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and heap_d[c + 1] < heap_d[c]:
            c += 1
        if heap_d[c] >= d:
            break
        heap_d[i], heap_v[i] = heap_d[c], heap_v[c]
        i = c
    heap_d[i], heap_v[i] = d, v


@njit(cache=True, nogil=True)
def farthest_point_dijkstra(indptr, indices, weights, count: int, start: int) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic farthest-point sampling: (K,) base points and (K, n) graph distances from each.

    Each run's source is the node farthest from all earlier sources (the first one: ``start``).
    """
    n = len(indptr) - 1
    heap_d = np.empty(len(indices) + 1)
    heap_v = np.empty(len(indices) + 1, dtype=np.int64)
    bases = np.empty(count, dtype=np.int64)
    dist = np.full((count, n), np.inf)
    nearest = np.full(n, np.inf)
    current = start
    for i in range(count):
        bases[i] = current
        _dijkstra(indptr, indices, weights, current, dist[i], heap_d, heap_v)
        best, current = -1.0, 0
        for v in range(n):
            if dist[i, v] < nearest[v]:
                nearest[v] = dist[i, v]
            if nearest[v] > best:
                best, current = nearest[v], v
    return bases, dist


@njit(cache=True, nogil=True)
def spread_to_vertices(vertices, src, dst, label, points, values, soft2) -> np.ndarray:
    """(V,) inverse-square-distance mean of ``values`` over the clusters of each vertex's own label and 1-ring.

    Each half-edge v->w adds w's cluster once (as in ``geodesic._interpolate``); ``soft2`` softens the weights (m^2).
    """
    n = len(label)
    num = np.zeros(n)
    den = np.zeros(n)
    for h in range(-n, len(src)):
        v = h + n if h < 0 else src[h]
        c = label[v] if h < 0 else label[dst[h]]
        g0, g1, g2 = vertices[v, 0] - points[c, 0], vertices[v, 1] - points[c, 1], vertices[v, 2] - points[c, 2]
        w = 1.0 / (g0 * g0 + g1 * g1 + g2 * g2 + soft2)
        num[v] += w * values[c]
        den[v] += w
    return num / den


@njit(cache=True, nogil=True)
def cut_pieces(faces, mu, vlevel, bounds):
    """The pieces of ``reebpose.bands.cut_bands``: one per (face, range) the face's mu passes through.

    Returns (start (F,), flo (F,), level, face, share, lo_mu, hi_mu): pieces of face f are
    start[f] .. start[f] + fhi - flo, in rising range; ``share`` of the face's area, mu interval inside the range.
    """
    nf = len(faces)
    start = np.empty(nf, dtype=np.int64)
    flo = np.empty(nf, dtype=np.int64)
    total = 0
    for f in range(nf):
        a, b, c = vlevel[faces[f, 0]], vlevel[faces[f, 1]], vlevel[faces[f, 2]]
        flo[f] = min(a, b, c)
        start[f] = total
        total += max(a, b, c) - flo[f] + 1
    level = np.empty(total, dtype=np.int64)
    face = np.empty(total, dtype=np.int64)
    share = np.empty(total)
    lo_mu = np.empty(total)
    hi_mu = np.empty(total)
    for f in range(nf):
        m0, m1, m2 = mu[faces[f, 0]], mu[faces[f, 1]], mu[faces[f, 2]]
        fmin, fmax = min(m0, m1, m2), max(m0, m1, m2)
        count = (start[f + 1] if f + 1 < nf else total) - start[f]
        for k in range(count):
            p, lvl = start[f] + k, flo[f] + k
            level[p], face[p] = lvl, f
            lo, hi = max(fmin, bounds[lvl]), min(fmax, bounds[lvl + 1])
            lo_mu[p], hi_mu[p] = lo, hi
            share[p] = 1.0 if count == 1 else max(hi - lo, 0.0) / max(fmax - fmin, 1e-12)
    return start, flo, level, face, share, lo_mu, hi_mu


@njit(cache=True, nogil=True)
def same_range_pairs(vlevel, start, flo, a, b, f, g) -> np.ndarray:
    """(S, 2) pieces (f, l) and (g, l) for every interior edge a-b between faces f, g and every range l it passes."""
    total = 0
    for e in range(len(a)):
        total += abs(vlevel[a[e]] - vlevel[b[e]]) + 1
    out = np.empty((total, 2), dtype=np.int64)
    i = 0
    for e in range(len(a)):
        lo, hi = min(vlevel[a[e]], vlevel[b[e]]), max(vlevel[a[e]], vlevel[b[e]])
        for lvl in range(lo, hi + 1):
            out[i, 0] = start[f[e]] + lvl - flo[f[e]]
            out[i, 1] = start[g[e]] + lvl - flo[g[e]]
            i += 1
    return out


@njit(cache=True, nogil=True)
def group_extremes(label, low_values, high_values, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(count,) the least ``low_values`` and the greatest ``high_values`` of each label (inf / -inf if none).

    One pass, as ``np.minimum.at`` / ``np.maximum.at`` (which take 10-100x longer on 20k pieces).
    """
    low = np.full(count, np.inf)
    high = np.full(count, -np.inf)
    for i in range(len(label)):
        k = label[i]
        if low_values[i] < low[k]:
            low[k] = low_values[i]
        if high_values[i] > high[k]:
            high[k] = high_values[i]
    return low, high
