"""Half-edge helpers shared by the mesh steps (geodesic graph, Reeb-graph bands).

Half-edge ``3 * f + k`` of face ``f`` runs from corner ``k`` to corner ``k + 1``;
its opposite vertex is corner ``k + 2``.
"""

from __future__ import annotations

import numpy as np

from .core import Mesh


def half_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3F,) start, end and opposite vertex of every half-edge."""
    return faces.ravel(), faces[:, [1, 2, 0]].ravel(), faces[:, [2, 0, 1]].ravel()


def mesh_twins(mesh: Mesh) -> np.ndarray:
    """:func:`twins` of a mesh's half-edges, computed once per mesh (both mesh steps need them)."""
    cached = mesh.__dict__.get("_half_edge_twins")  # Mesh is frozen; its cached properties live in __dict__ too
    if cached is None:
        src, dst, _ = half_edges(mesh.faces)
        cached = twins(src, dst, len(mesh.vertices))
        mesh.__dict__["_half_edge_twins"] = cached
    return cached


def twins(src: np.ndarray, dst: np.ndarray, n: int) -> np.ndarray:
    """(3F,) for each half-edge src->dst, the index of a half-edge dst->src (-1 on a border)."""
    undirected = np.minimum(src, dst) * n + np.maximum(src, dst)
    order = np.argsort(undirected, kind="stable")
    first, second = order[0::2], order[1::2]
    if len(order) % 2 == 0 and np.array_equal(undirected[first], undirected[second]) \
            and np.all(src[first] == dst[second]):
        out = np.empty(len(src), dtype=np.int64)  # closed manifold: every edge has exactly two half-edges
        out[first], out[second] = second, first
        return out
    key = src * n + dst
    order = np.argsort(key)
    sorted_key = key[order]
    want = dst * n + src
    pos = np.clip(np.searchsorted(sorted_key, want), 0, len(key) - 1)
    return np.where(sorted_key[pos] == want, order[pos], -1)
