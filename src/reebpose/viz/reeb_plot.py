"""A picture of the skeleton graph: the surface coloured by mu, the Reeb graph drawn over it.

As the paper's Fig. 2 (mu on a body) and Fig. 10 middle (the graph on the shape).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import Mesh, ReebGraph
from ..errors import require


def plot_reeb(mesh: Mesh, mu: np.ndarray, graph: ReebGraph, path: str | Path, up: int = 2,
              views: tuple[float, ...] = (-90.0, 0.0), title: str = "") -> Path:
    """Write a PNG: one panel per azimuth in ``views`` (degrees), mesh coloured by mu, graph on top.

    Parameters
    ----------
    mesh, mu : the surface (V vertices, metres) and its (V,) mu in [0, 1].
    graph : its Reeb graph; the root is drawn as a black square, leaves as red triangles.
    path : the PNG to write.
    up : the world axis (0, 1, 2) drawn upwards.
    """
    matplotlib = require("matplotlib", "viz")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    order = [(up + 1) % 3, (up + 2) % 3, up]
    verts = mesh.vertices[:, order]
    nodes = graph.positions[:, order]
    fig = plt.figure(figsize=(5 * len(views), 6), dpi=110)
    colours = plt.get_cmap("jet")(mu[mesh.faces].mean(axis=1))
    for k, azim in enumerate(views):
        ax = fig.add_subplot(1, len(views), k + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(verts[mesh.faces], facecolors=colours, edgecolors="none", alpha=0.25))
        for p, q in graph.edges:
            ax.plot(*nodes[[p, q]].T, color="k", lw=1.2)
        ax.scatter(*nodes.T, s=6, c="k", depthshade=False)
        if graph.leaves:
            ax.scatter(*nodes[list(graph.leaves)].T, s=50, c="r", marker="^", depthshade=False)
        ax.scatter(*nodes[graph.root], s=60, c="k", marker="s", depthshade=False)
        _equal_axes(ax, verts)
        ax.view_init(elev=10, azim=azim)
        ax.set_axis_off()
    fig.suptitle(title or f"mu and Reeb graph: {graph.n_nodes} nodes, {len(graph.leaves)} leaves, {graph.loops} loops")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def _equal_axes(ax, points: np.ndarray) -> None:
    centre = (points.max(axis=0) + points.min(axis=0)) / 2
    half = (points.max(axis=0) - points.min(axis=0)).max() / 2
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
