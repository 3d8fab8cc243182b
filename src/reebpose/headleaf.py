"""Which of the skeleton graph's leaves is the head, whichever way the body is turned.

The head is the thickest tip: a sphere around its leaf holds about twice the voxels
of one around a hand or a foot, and a sphere twice as wide holds 3-5 times as many
again (a head on a neck; two feet together grow less, a hand on the body more).
Used by the improved fit (the torso toward the head when it lies below the waist),
by the body estimate (the head-to-foot length along the graph) and, when a sequence does not
say which way is up, to find it (``up_from_head_leaves``).
"""

from __future__ import annotations

import numpy as np

from .config import BodyParams, FitParams
from .core import ReebGraph
from .cylinders import VoxelCloud


def head_leaf(graph: ReebGraph, cloud: VoxelCloud, height: float = 1.75, params: FitParams = FitParams()) -> int | None:
    """The node of ``graph`` that is the head's leaf, or None when no leaf is clearly the head.

    Parameters
    ----------
    graph : the frame's Reeb graph.
    cloud : its voxels, pooled (``cylinders.VoxelCloud``).
    height : the person's height, metres (scales ``params.head_cue_reach``).
    params : ``head_cue_reach``, ``head_cue_ratio`` (the head's voxels over any other tip's) and
        ``head_cue_growth`` (the range of the wider sphere's voxels over the sphere's).
    """
    leaves = outer_leaves(graph, params.head_cue_merge * height / 1.75)
    if leaves.size < 2:
        return None
    reach = params.head_cue_reach * height / 1.75
    held = np.array([cloud.weights[cloud.near(graph.positions[n], reach)].sum() for n in leaves])
    order = np.argsort(held)[::-1]
    if held[order[0]] <= 0 or held[order[0]] < params.head_cue_ratio * held[order[1]]:
        return None
    growth = cloud.weights[cloud.near(graph.positions[leaves[order[0]]], 2 * reach)].sum() / held[order[0]]
    if not params.head_cue_growth[0] <= growth <= params.head_cue_growth[1]:
        return None
    return int(leaves[order[0]])


def outer_leaves(graph: ReebGraph, within: float) -> np.ndarray:
    """The graph's leaves, less those of one tip but the outermost: of two leaves joined by a graph path shorter than
    ``within`` (m), the one nearer the root (graph distance) is dropped.

    An exact body shape (a scan's mesh, the voxels of a posed body) grows leaves on the face (nose, chin) 15-20 cm
    below the crown, where a visual hull's head is one round tip; the face leaf's sphere holds the head, the neck
    and the shoulders' top and outweighs the crown's. A hand near the head is a long path away (down the arm,
    across the shoulders), so it stays. A leaf the root cannot reach (a piece the graph left apart, seen on the
    face of an exact shape) is dropped too when a leaf the root reaches lies within ``within`` of it."""
    leaves = np.asarray(graph.leaves, dtype=int)
    if leaves.size < 2 or within <= 0:
        return leaves
    P = np.asarray(graph.positions, dtype=float)
    from_root, between = graph.leaf_paths
    near = np.linalg.norm(P[leaves][:, None] - P[leaves][None], axis=2) < within
    inner = [i for i in range(leaves.size) if any(
        (between[i, j] < within and from_root[j] > from_root[i])  # one tip, j the outer leaf
        or (not np.isfinite(from_root[i]) and np.isfinite(from_root[j]) and near[i, j])  # i cut off from the graph beside j
        for j in range(leaves.size) if j != i)]
    return np.delete(leaves, inner)


def up_from_head_leaves(graphs, voxels, params: BodyParams = BodyParams(), fit_params: FitParams = FitParams()
                        ) -> tuple[np.ndarray | None, int]:
    """The world's up from a few frames of one sequence: the mean direction from each graph's root (the waist) to
    its head leaf (``head_leaf``), and on how many frames the head test found the leaf. None when it did on fewer
    than ``params.up_votes`` frames or their directions disagree (their mean of unit vectors shorter than
    ``params.up_agreement``): a person stands, walks or bends most of the time, so the crown is above the waist on
    most frames, whatever the world's axes are."""
    votes = []
    for graph, vox in zip(graphs, voxels):
        node = head_leaf(graph, VoxelCloud(vox, fit_params.cell), params=fit_params)
        d = None if node is None else np.asarray(graph.positions[node], float) - graph.positions[graph.root]
        if d is not None and np.linalg.norm(d) > 0:
            votes.append(d / np.linalg.norm(d))
    if len(votes) < max(params.up_votes, 1):
        return None, len(votes)
    mean = np.mean(votes, axis=0)
    if np.linalg.norm(mean) < params.up_agreement:
        return None, len(votes)
    return mean / np.linalg.norm(mean), len(votes)
