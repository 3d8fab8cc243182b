"""Half-edge helpers shared by the mesh steps (geodesic graph, Reeb-graph bands).

Half-edge ``3 * f + k`` of face ``f`` runs from corner ``k`` to corner ``k + 1``;
its opposite vertex is corner ``k + 2``.
"""

from __future__ import annotations

import numpy as np


def half_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3F,) start, end and opposite vertex of every half-edge."""
    return faces.ravel(), faces[:, [1, 2, 0]].ravel(), faces[:, [2, 0, 1]].ravel()


def twins(src: np.ndarray, dst: np.ndarray, n: int) -> np.ndarray:
    """(3F,) for each half-edge src->dst, the index of a half-edge dst->src (-1 on a border)."""
    key = src * n + dst
    order = np.argsort(key)
    sorted_key = key[order]
    want = dst * n + src
    pos = np.clip(np.searchsorted(sorted_key, want), 0, len(key) - 1)
    return np.where(sorted_key[pos] == want, order[pos], -1)
