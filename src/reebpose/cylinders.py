"""Voxels inside cylinders: the paper's fit score (eq. 2) and coverage E_f (eq. 11).

``VoxelCloud`` is the solver object of one frame: it pools the voxels into
coarse weighted cells once and keeps a KD-tree, so scoring many candidate
axis directions only touches the cells near the fixed joint.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

from . import fit_kernels
from .core import Cylinder, Voxels, vector_length


def cylinder_mask(points: np.ndarray, start: np.ndarray, end: np.ndarray, radius: float) -> np.ndarray:
    """Which points lie inside the closed cylinder with axis ``start``..``end`` (paper eq. 2's test).

    Parameters
    ----------
    points : (N, 3) metres.
    start, end : (3,) the axis end points, metres.
    radius : metres.

    Returns
    -------
    inside : (N,) bool.
    """
    p = np.asarray(points, dtype=float) - np.asarray(start, dtype=float)
    axis = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
    length = float(np.linalg.norm(axis))
    if length == 0:
        return np.einsum("ij,ij->i", p, p) <= radius * radius
    t = p @ (axis / length)
    d2 = np.einsum("ij,ij->i", p, p) - t * t
    return (t >= 0) & (t <= length) & (d2 <= radius * radius)


def covered_mask(points: np.ndarray, cylinders: Sequence[Cylinder], tree: cKDTree | None = None,
                 near: Callable[[np.ndarray, float], np.ndarray] | None = None) -> np.ndarray:
    """(N,) bool: points inside at least one cylinder (only points near each cylinder are tested).

    ``near(centre, reach)`` gives the indices of the points within ``reach`` of ``centre``
    (default: a KD tree of the points, ``tree`` if given; ``VoxelCloud.near`` for its cells).
    """
    pts = np.asarray(points, dtype=float)
    inside = np.zeros(len(pts), bool)
    if len(pts) == 0:
        return inside
    if near is None:
        tree = cKDTree(pts) if tree is None else tree
        near = lambda centre, reach: np.asarray(tree.query_ball_point(centre, reach), dtype=int)  # noqa: E731
    for c in cylinders:
        start, end = np.asarray(c.start, float), np.asarray(c.end, float)
        reach = np.hypot(0.5 * vector_length(end - start), c.radius)
        idx = near((start + end) / 2, reach)
        if idx.size:
            inside[idx[cylinder_mask(pts[idx], start, end, c.radius)]] = True
    return inside


def covered_grid(voxels: Voxels, cylinders: Sequence[Cylinder], occupied_only: bool = False) -> np.ndarray:
    """(X, Y, Z) bool: grid cells whose centre is inside at least one cylinder (only occupied cells
    when ``occupied_only``).

    Each cylinder only visits the block of the grid around its bounding box.
    """
    return _cover(voxels, cylinders, occupied_only)[0]


def _cover(voxels: Voxels, cylinders: Sequence[Cylinder], occupied_only: bool) -> tuple[np.ndarray, int]:
    """``covered_grid`` and how many cells it holds."""
    out = np.zeros(voxels.shape, bool)
    if not len(cylinders):
        return out, 0
    ends = np.array([(c.start, c.end) for c in cylinders], dtype=float)
    marked = fit_kernels.cover_grid(out, voxels.occupancy if occupied_only else None, _vec(voxels.origin),
                                    float(voxels.spacing), ends[:, 0].copy(), ends[:, 1].copy(),
                                    np.array([c.radius for c in cylinders], dtype=float))
    return out, marked


def coverage(voxels: Voxels, cylinders: Sequence[Cylinder]) -> float:
    """Paper eq. 11: E_f = V_f / V, the share of voxels inside at least one cylinder (nan if no voxels)."""
    if voxels.count == 0:
        return float("nan")
    return float(_cover(voxels, cylinders, occupied_only=True)[1] / voxels.count)


def cylinder_overlap(cloud: VoxelCloud, cylinders: Sequence[Cylinder]) -> float:
    """Intersection over union of ``cylinders`` and the voxels of ``cloud`` (its cells, weighted by their voxels;
    the cylinders' volumes summed, as voxels): 1 when the cylinders are exactly the voxels."""
    inside = cloud.covered(cylinders)
    volume = sum(np.pi * c.radius ** 2 * c.length for c in cylinders)
    hit = float(cloud.weights[inside].sum())
    return hit / max(cloud.total + volume / cloud.voxels.spacing ** 3 - hit, 1e-9)


class VoxelCloud:
    """One frame's voxels pooled into coarse weighted cells, for fast cylinder scores.

    Parameters
    ----------
    voxels : the frame.
    cell : coarse cell edge in metres (rounded to a whole number of voxels; <= spacing keeps every voxel).
    """

    def __init__(self, voxels: Voxels, cell: float = 0.02) -> None:
        self.voxels = voxels
        k = max(1, int(round(cell / voxels.spacing)))
        idx = voxels.indices
        dims = np.array(voxels.shape) // k + 1
        used, counts, sums = fit_kernels.pool(np.asarray(idx, np.int64), k, dims.astype(np.int64))
        sums = sums.astype(float)
        self.weights = counts.astype(float)  # (M,) voxels per cell
        self.points = voxels.origin + voxels.spacing * sums / self.weights[:, None]  # (M, 3) cell centroids
        self.cell = k * voxels.spacing
        self.unit = voxels.spacing**3  # m^3 per voxel
        self.per_cell = k  # voxels to a cell's side
        self.cells = np.array(np.unravel_index(used, dims)).T.astype(np.int64)  # (M, 3) each row's cell on the grid
        self.shape = dims.astype(np.int64)  # the coarse cell grid; rows are sorted by flat cell index
        self.cell_z = self.cells[:, 2]  # each row's z cell
        self.colptr = np.searchsorted(used // dims[2], np.arange(dims[0] * dims[1] + 1))  # (x, y) column -> first row
        self.lookup_origin = voxels.origin + voxels.spacing * (k - 1) / 2
        self.explained = np.zeros(len(self.points))  # share of each cell already inside a fitted part
        self._arounds: dict[tuple, Around] = {}  # neighbourhoods gathered since ``explained`` last changed

    @property
    def _grid(self) -> tuple:
        """The cell grid as the kernels take it (``fit_kernels.near_rows``)."""
        return self.colptr, self.cell_z, self.shape, self.lookup_origin, self.cell

    @property
    def total(self) -> float:
        return float(self.weights.sum())

    def near(self, centre: np.ndarray, reach: float) -> np.ndarray:
        """Rows of the cells whose centroid lies within ``reach`` of ``centre`` (a crop of the cell grid)."""
        return fit_kernels.near_rows(*self._grid, self.points, _vec(centre), float(reach))

    def scores(self, start: np.ndarray, dirs: np.ndarray, length: float, radius: float,
               exclusive: bool = False, shell: float = 0.0, edge: float = 0.0) -> np.ndarray:
        """Voxel counts inside the cylinders from ``start`` along each of ``dirs`` (eq. 2, vectorised).

        Parameters
        ----------
        start : (3,) the fixed joint.
        dirs : (K, 3) unit axis directions.
        exclusive : count only voxels not yet explained by parts marked with ``explain``.
        shell : > 0 subtracts this weight times the voxels in the ring radius..1.5 radius around the
            cylinder (a limb in free space has an empty ring; an axis buried in the torso has a full one).
        edge : > 0 (m): the radius soft by this much each way (``Around``).

        Returns
        -------
        scores : (K,) float, in voxels.
        """
        return self.around(start, length, radius, exclusive, shell, edge).scores(dirs)

    def around(self, start: np.ndarray, length: float, radius: float, exclusive: bool = False,
               shell: float = 0.0, edge: float = 0.0) -> Around:
        """The cells any cylinder from ``start`` can reach, ready to score many directions.

        Gathered once per (start, length, radius, exclusive, shell, edge) until ``explain`` or ``reset``
        change what is explained (a part's candidates and its searches share one).
        """
        start = _vec(start)
        key = (start.tobytes(), float(length), float(radius), bool(exclusive), float(shell), float(edge))
        near = self._arounds.get(key)
        if near is None:
            outer = radius * (1.5 if shell > 0 else 1.0)
            rows = self.near(start, np.hypot(length, max(outer, radius + edge)))
            cells, counts = fit_kernels.gather(self.points, self.weights, self.explained, rows, start, bool(exclusive))
            near = self._arounds[key] = Around(cells, counts, length, radius, outer, shell, edge)
        return near

    def best_scores(self, starts: np.ndarray, dirs: np.ndarray, lengths: np.ndarray, radii: np.ndarray,
                    exclusive: bool = False, shell: float = 0.0) -> np.ndarray:
        """(S,) for each of ``starts`` (S, 3) the best score over ``dirs`` (K, 3) of the cylinder
        ``lengths[s]``, ``radii[s]``: ``scores(starts[s], dirs, ...).max()`` in one call."""
        radii = np.asarray(radii, float)
        outers = radii * (1.5 if shell > 0 else 1.0)
        reaches = np.array([np.hypot(n, o) for n, o in zip(lengths, outers)])
        return fit_kernels.best_scores(*self._grid, self.points, self.weights, self.explained,
                                       np.ascontiguousarray(starts, float), np.ascontiguousarray(dirs, float),
                                       np.asarray(lengths, float), radii, outers, reaches, bool(exclusive), float(shell))

    def moved_scores(self, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """(T,) voxels inside the cylinders (summed per cylinder) with all of them moved by each of ``offsets``.

        Parameters
        ----------
        starts, ends : (C, 3) the cylinders' axis end points, metres.
        radii : (C,) metres.
        offsets : (T, 3) moves, metres.
        """
        starts, ends = np.asarray(starts, float), np.asarray(ends, float)
        reach = float(np.linalg.norm(offsets, axis=1).max())
        lengths = np.array([float(np.linalg.norm(b - a)) for a, b in zip(starts, ends)])
        axes = np.array([(b - a) / max(n, 1e-12) for a, b, n in zip(starts, ends, lengths)])
        reaches = np.array([np.hypot(n / 2, r) + reach for n, r in zip(lengths, radii)])
        return fit_kernels.translation_scores(*self._grid, self.points, self.weights,
                                              starts, axes.reshape(-1, 3), lengths, np.asarray(radii, float),
                                              (starts + ends) / 2, reaches, np.ascontiguousarray(offsets, float), reach)

    def capacity(self, length: float, radius: float) -> float:
        """Voxels a completely filled cylinder holds."""
        return float(np.pi * radius * radius * length / self.unit)

    def explain(self, start: np.ndarray, end: np.ndarray, radius: float) -> None:
        """Mark the cells inside this cylinder as explained (for ``exclusive`` scores)."""
        self._arounds.clear()
        self._mark(self.explained, start, end, radius)

    def covered(self, cylinders: Sequence[Cylinder]) -> np.ndarray:
        """(M,) bool: the cells whose centroid lies inside at least one of ``cylinders`` (``covered_mask`` on the
        cells, the same test)."""
        inside = np.zeros(len(self.points))
        for c in cylinders:
            self._mark(inside, c.start, c.end, c.radius)
        return inside > 0

    def _mark(self, out: np.ndarray, start: np.ndarray, end: np.ndarray, radius: float) -> None:
        """Set ``out`` (M,) to 1 on the cells whose centroid lies inside the cylinder (``cylinder_mask``'s test)."""
        start, end = _vec(start), _vec(end)
        centre = (start + end) / 2
        axis = end - start
        length = vector_length(axis)
        reach = np.hypot(0.5 * length, radius)
        fit_kernels.explain(*self._grid, self.points, out, start,
                            axis / length if length else axis, length, centre, float(reach), float(radius))

    def reset(self) -> None:
        self._arounds.clear()
        self.explained[:] = 0.0

    def marks(self) -> tuple[np.ndarray, dict]:
        """What is explained, to ``restore`` later: a copy of the marks and the neighbourhoods gathered on them."""
        return self.explained.copy(), dict(self._arounds)

    def restore(self, marks: tuple[np.ndarray, dict]) -> None:
        """Explained again what was when ``marks`` were taken."""
        self.explained[:] = marks[0]
        self._arounds = dict(marks[1])


class Around:
    """The cells near one fixed joint, relative to it; ``scores`` evaluates candidate axes.

    ``cells`` (5, M) rows x, y, z relative to the joint, squared distance, distance; ``counts``
    (2, M) int rows the voxels to count, all the voxels (for the shell). ``edge`` (m) > 0: a soft radius,
    a cell's share inside falling linearly in d^2 from 1 at ``radius - edge`` to 0 at ``radius + edge``
    (``fit_kernels._count``); ``span``: how far from the axis the cells count at all (the ring's ``outer`` or
    the soft edge's reach, the larger).
    """

    def __init__(self, cells: np.ndarray, counts: np.ndarray, length: float, radius: float, outer: float,
                 shell: float, edge: float = 0.0) -> None:
        self.cells, self.counts = cells, counts
        self.length, self.radius, self.outer, self.shell = float(length), float(radius), float(outer), float(shell)
        self.r2, self.o2 = radius * radius, outer * outer
        self.lo2, self.hi2 = (max(radius - edge, 0.0) ** 2, (radius + edge) ** 2) if edge > 0 else (0.0, 0.0)
        self.span = max(self.outer, self.radius + float(edge))

    def scores(self, dirs: np.ndarray) -> np.ndarray:
        dirs = np.ascontiguousarray(np.atleast_2d(dirs), dtype=float)
        return fit_kernels.score_dirs(self.cells, self.counts, dirs, self.length, float(self.r2), float(self.o2),
                                      self.shell, self.lo2, self.hi2)


def _vec(x: np.ndarray) -> np.ndarray:
    """A point as the kernels take it: contiguous float64 (no copy when it already is)."""
    return np.ascontiguousarray(x, dtype=np.float64)
