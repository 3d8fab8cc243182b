"""The paper's Fig. 10 for one frame: voxels | skeleton graph | fitted cylinders (3 panels)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import Pose, ReebGraph, Voxels
from ..errors import require
from .plots import upright

#: Colours of the 11 parts: torso grey, head gold, left warm, right cool (as the viewer).
PART_COLOURS = ("#777777", "#999999", "#d4a017", "#d62728", "#ff7f0e", "#1f77b4", "#17becf",
                "#c2185b", "#ff9896", "#2ca02c", "#98df8a")


def _cylinder_mesh(start: np.ndarray, end: np.ndarray, radius: float, n: int = 14):
    axis = end - start
    length = np.linalg.norm(axis)
    a = axis / max(length, 1e-12)
    u = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(a, u)
    phi = np.linspace(0, 2 * np.pi, n)
    ring = radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    t = np.array([0.0, 1.0])
    pts = start + t[:, None, None] * axis + ring[None]
    return pts[..., 0], pts[..., 1], pts[..., 2]


def plot_fig10(voxels: Voxels, graph: ReebGraph | None, pose: Pose, path: str | Path, up: str = "z",
               azimuth: float = -60.0, truth: np.ndarray | None = None, title: str = "", max_points: int = 6000) -> Path:
    """Write a PNG: voxels (left), the Reeb graph on them (middle), the fitted cylinders and joints (right).

    Parameters
    ----------
    voxels : the frame (metres).
    graph : its Reeb graph (root black square, leaves red triangles), or None.
    pose : the fitted pose (cylinders coloured per part; joints as dots).
    up : the world's up axis (``core.WORLD_AXES``: "z", "y", "-y", ...), drawn upwards.
    truth : (15, 3) true joints to draw as crosses, optional.
    """
    matplotlib = require("matplotlib", "viz")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = upright(up)  # the world's up onto the plot's z
    every = shown(voxels.points)
    P = every if len(every) <= max_points else every[np.random.default_rng(0).choice(len(every), max_points, replace=False)]
    fig = plt.figure(figsize=(13, 5.5), dpi=100)
    lo, hi = every.min(0), every.max(0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 + 0.05
    titles = ("voxels", "skeleton graph (Reeb)", f"fitted cylinders  E_f = {pose.coverage:.2f}")
    for k in range(3):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        ax.scatter(P[:, 0], P[:, 1], P[:, 2], s=1, c="#4a90d9" if k == 0 else "#cccccc", alpha=0.5 if k == 0 else 0.15,
                   depthshade=False)
        if k == 1 and graph is not None:
            G = shown(graph.positions)
            for a, b in np.asarray(graph.edges, int):
                ax.plot(*G[[a, b]].T, color="k", lw=1.5)
            ax.scatter(*G.T, s=8, c="k")
            ax.scatter(*G[[graph.root]].T, s=60, c="k", marker="s")
            if graph.leaves:
                ax.scatter(*G[list(graph.leaves)].T, s=60, c="r", marker="^")
        if k == 2:
            for c, colour in zip(pose.cylinders, PART_COLOURS):
                X = _cylinder_mesh(shown(c.start), shown(c.end), c.radius)
                ax.plot_surface(*X, color=colour, alpha=0.55, linewidth=0)
            J = shown(pose.joints)
            ax.scatter(*J.T, s=14, c="k", depthshade=False)
            if truth is not None:
                T = shown(truth)
                ax.scatter(*T.T, s=30, c="m", marker="x", depthshade=False)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=12, azim=azimuth)
        ax.set_title(titles[k], fontsize=10)
        ax.set_xticklabels([]), ax.set_yticklabels([]), ax.set_zticklabels([])
    return save_figure(fig, path, title)


def save_figure(fig, path: str | Path, title: str = "") -> Path:
    """Title, tighten, write the PNG, free the figure."""
    import matplotlib.pyplot as plt

    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
