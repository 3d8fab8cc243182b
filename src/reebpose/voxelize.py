"""A triangle mesh -> the voxels whose centres lie inside it.

Inside test by ray parity: from below each (x, y) column of voxel centres a ray goes up
along +z; a centre is inside when the ray has crossed the surface an odd number of times
under it. Rays that pass exactly through a shared edge or vertex are counted once, by
the rule of a symbolic perturbation of the ray (Edelsbrunner & Muecke's simulation of
simplicity): the column point is taken as (x + eps, y + eps^2), so it never lies on an
edge, and the test is evaluated the same way by both triangles of an edge.

A scanner's mesh is often open (holes at the crown, the soles, the armpits): a ray through
a hole misses one crossing, and every centre beyond it flips, a streak of voxels out into
the air. An open mesh (an edge not shared by an even number of triangles, ``Mesh.boundary_edges``)
is therefore tested along x, y and z and a centre kept where at least two of the three
agree it is inside (the vote of Nooruddin and Turk's volumetric repair): a hole only
misleads the rays that pass through it. Where a ray's whole line crosses the surface an odd
number of times it surely passed a hole, and it only votes where no such line is left.
Measured with ten holes of 10 cm cut into anny meshes (two frames of cmu_05_06, against the
closed mesh's voxels): z parity alone IoU 0.91 / 0.88, the vote 0.988 / 0.986; the routine's body
surface with ten 8 cm holes (``tests/test_voxelize.py``): 0.85-0.92 and 0.995-0.998, the air
voxels 3200-5700 and 40-110. A closed mesh is tested along z alone, as before (the vote gives
it the same voxels); the vote takes 2-3x the time (60-130 ms for a 27k-triangle body at 1 cm).
"""

from __future__ import annotations

import numpy as np

from .core import Grid, Mesh, Voxels
from .errors import InputError

_PAIRS_PER_CHUNK = 2_000_000  # (triangle, column) candidates held at once: ~100 MB of temporaries


def voxelize_mesh(mesh: Mesh, spacing: float, grid: Grid | None = None, vote: bool | None = None) -> Voxels:
    """The voxels of ``grid`` whose centres are inside the surface ``mesh``.

    Parameters
    ----------
    mesh : a triangle mesh (winding does not matter), world coordinates in metres; closed, or open
        with holes (module doc).
    spacing : voxel edge in metres; ignored when ``grid`` is given.
    grid : the grid to fill; by default voxel centres on multiples of ``spacing``,
        covering the mesh's bounding box with one empty voxel of margin.
    vote : True: rays along x, y and z, a centre inside where two of them say so; False: along z
        alone (exact for a closed mesh); None: the vote for an open mesh only.

    Returns
    -------
    Voxels : (X, Y, Z) occupancy on ``grid``.
    """
    if len(mesh.faces) == 0:
        raise InputError("cannot voxelise a mesh without triangles")
    grid = grid or mesh_grid(mesh, spacing)
    tri = mesh.vertices[mesh.faces]  # (F, 3 corners, 3 xyz)
    if vote is None:
        vote = mesh.boundary_edges > 0
    if not vote:
        return Voxels(_parity(tri, grid)[0], grid.origin, grid.spacing)
    inside, trusted = zip(*(_parity_along(tri, grid, axis) for axis in (0, 1, 2)))
    ins = np.stack(inside).astype(np.int8)
    ok = np.stack([np.broadcast_to(t, grid.shape) for t in trusted]).astype(np.int8)
    n_ok, yes = ok.sum(0), (ins * ok).sum(0)
    occupancy = np.where(n_ok > 0, 2 * yes >= n_ok, ins.sum(0) >= 2)  # ties between two trusted rays: inside
    return Voxels(occupancy, grid.origin, grid.spacing)


def _parity_along(tri: np.ndarray, grid: Grid, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """``_parity`` with the rays along ``axis`` (the coordinates turned so that axis is the third, and back): the
    (X, Y, Z) parity and where a ray's whole line crossed an even number of times (broadcastable to the grid)."""
    order = [(1, 2, 0), (2, 0, 1), (0, 1, 2)][axis]  # the axes as _parity sees them; the last is the ray's
    turned = Grid(origin=np.asarray(grid.origin)[list(order)], spacing=grid.spacing,
                  shape=tuple(grid.shape[k] for k in order))
    parity, even = _parity(tri[:, :, list(order)], turned)
    back = np.argsort(order)
    return np.transpose(parity, back), np.transpose(even[:, :, None], back)


def _parity(tri: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """(X, Y, Z) bool: the centres whose upward (+z) ray has crossed the triangles ``tri`` (F, 3, 3) an odd number of
    times; and (X, Y) bool: the columns whose line crossed them an even number of times, as every line through a
    closed surface does (an odd count: the line passed a hole, and its parities beyond it are wrong)."""
    nx, ny, nz = grid.shape
    flips = np.zeros(nx * ny * (nz + 1), dtype=np.int64)
    for chunk in _chunks(tri, grid):
        i, j, z = _crossings(tri[chunk[0]], chunk[1], chunk[2], grid)
        # a crossing at height z toggles every voxel centre above it: the first is k = ceil((z - oz) / s)
        k = np.clip(np.ceil((z - grid.origin[2]) / grid.spacing), 0, nz).astype(np.int64)
        flips += np.bincount((i * ny + j) * (nz + 1) + k, minlength=flips.size)
    running = np.cumsum(flips.reshape(nx, ny, nz + 1) & 1, axis=2)
    return (running[:, :, :nz] & 1).astype(bool), (running[:, :, nz] & 1) == 0


def mesh_grid(mesh: Mesh, spacing: float) -> Grid:
    """Centres on multiples of ``spacing`` covering the mesh, with one voxel of margin on each side."""
    if not np.isfinite(spacing) or spacing <= 0:
        raise InputError(f"voxel size must be a positive number, got {spacing}")
    lo = np.floor(mesh.vertices.min(axis=0) / spacing) - 1
    hi = np.ceil(mesh.vertices.max(axis=0) / spacing) + 1
    return Grid(origin=lo * spacing, spacing=spacing, shape=tuple((hi - lo + 1).astype(int)))


def _chunks(tri: np.ndarray, grid: Grid):
    """Yield (triangle ids, column i, column j) for every column centre in a triangle's xy box."""
    lo = np.ceil((tri[:, :, :2].min(axis=1) - grid.origin[:2]) / grid.spacing).astype(np.int64)
    hi = np.floor((tri[:, :, :2].max(axis=1) - grid.origin[:2]) / grid.spacing).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, np.array(grid.shape[:2]) - 1)
    size = np.maximum(hi - lo + 1, 0)
    count = size[:, 0] * size[:, 1]
    ends = np.cumsum(count)
    start = 0
    while start < len(tri):
        base = ends[start] - count[start]
        stop = max(int(np.searchsorted(ends, base + _PAIRS_PER_CHUNK, side="right")), start + 1)
        c = count[start:stop]
        ids = np.repeat(np.arange(start, stop), c)
        local = np.arange(ids.size) - np.repeat(np.cumsum(c) - c, c)
        yield ids, lo[ids, 0] + local // size[ids, 1], lo[ids, 1] + local % size[ids, 1]
        start = stop


def _crossings(tri: np.ndarray, i: np.ndarray, j: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The columns (i, j) whose ray crosses its triangle, and the z of each crossing."""
    px = grid.origin[0] + grid.spacing * i
    py = grid.origin[1] + grid.spacing * j
    w = [_edge_side(tri[:, a], tri[:, b], px, py) for a, b in ((1, 2), (2, 0), (0, 1))]
    sides = np.stack([s for s, _ in w])
    inside = (np.abs(sides.sum(axis=0)) == 3)
    weights = np.stack([v for _, v in w])[:, inside]  # barycentric weights (unnormalised) of corners 0, 1, 2
    total = weights.sum(axis=0)
    ok = total != 0
    z = (weights * tri[inside][:, :, 2].T).sum(axis=0)[ok] / total[ok]
    return i[inside][ok], j[inside][ok], z


def _edge_side(a: np.ndarray, b: np.ndarray, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Side (+1 / -1) of the perturbed point (px + eps, py + eps^2) from edge a -> b, and the edge function.

    The edge function is evaluated from the lexicographically smaller endpoint, so the two
    triangles of an edge get exactly opposite values (bit for bit) and never both count a ray.
    """
    swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
    p = np.where(swap[:, None], b, a)
    q = np.where(swap[:, None], a, b)
    dx, dy = q[:, 0] - p[:, 0], q[:, 1] - p[:, 1]
    value = dx * (py - p[:, 1]) - dy * (px - p[:, 0])
    # where the point is exactly on the edge's line, the perturbation decides: d/d(eps) = -dy, then dx
    tie = np.where(dy != 0, -np.sign(dy), np.sign(dx))
    side = np.where(value != 0, np.sign(value), tie)
    sign = np.where(swap, -1.0, 1.0)
    return sign * side, sign * value
