"""Voxels -> the person's surface as a triangle mesh (marching cubes, world coordinates).

The paper's mu lives on the surface S of the voxel shape (section 2.1.1).
Only the person is kept: the largest face-connected part of the voxels, with
enclosed cavities filled, so specks of carving noise and small holes inside
the body give no extra surface. When the voxels are finer than
``SurfaceParams.mesh_spacing`` the occupancy is block-averaged first: mu is
smooth, a 2 cm surface holds the body's topology (a forearm is 4 cells
across) and it keeps the later steps inside their time budget.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .config import SurfaceParams
from .core import Mesh, Voxels
from .errors import InputError


def extract_surface(voxels: Voxels, params: SurfaceParams = SurfaceParams()) -> Mesh:
    """The surface of the largest connected part of ``voxels``.

    Parameters
    ----------
    voxels : the occupied voxels; ``origin`` is voxel [0, 0, 0]'s centre, ``spacing`` in metres.
    params : component filter, cavity filling and the mesh resolution.

    Returns
    -------
    Mesh in world coordinates (metres), faces counter-clockwise seen from outside,
    one connected piece. Vertices lie on the 0.5 level of the occupancy, or on the
    ``coarse_level`` of its resampling to ``mesh_spacing`` cells when the voxels are finer.

    Raises
    ------
    InputError if the grid holds no occupied voxel.
    """
    occ, offset = person_occupancy(voxels.require_nonempty("extract_surface").occupancy, params)
    factor = coarsening_factor(voxels.spacing, params.mesh_spacing)
    field, before = _block_mean(occ, factor)
    # a block's centre sits (factor - 1) / 2 fine voxels past its first voxel's centre
    origin = voxels.origin + voxels.spacing * (offset - before + (factor - 1) / 2.0)
    spacing = np.full(3, voxels.spacing * factor)
    rest = params.mesh_spacing / (voxels.spacing * factor)
    if rest > 1.01:  # the rest of the way by linear interpolation; zoom keeps the corner samples in place
        zoomed = ndimage.zoom(field, 1.0 / rest, order=1, grid_mode=False)
        spacing *= (np.array(field.shape) - 1) / np.maximum(np.array(zoomed.shape) - 1, 1)
        field = zoomed
    level = params.coarse_level if factor > 1 or rest > 1.01 else 0.5
    return largest_component(marching_cubes(field, origin, spacing, level), params.min_component_share)


def coarsening_factor(voxel_spacing: float, mesh_spacing: float) -> int:
    """How many voxels per side are block-averaged into one cell (1 = none): the whole part of the ratio."""
    if mesh_spacing <= 0:
        return 1
    return max(1, int(np.floor(mesh_spacing / voxel_spacing + 1e-6)))


def person_occupancy(occupancy: np.ndarray, params: SurfaceParams) -> tuple[np.ndarray, np.ndarray]:
    """The largest face-connected part, cavities filled, cropped and padded by one empty voxel.

    Returns
    -------
    occ : (X', Y', Z') bool, the cropped grid.
    offset : (3,) index of occ[0, 0, 0] in the input grid (may be -1: the padding).
    """
    labels, n = ndimage.label(occupancy)
    sizes = np.bincount(labels[labels > 0], minlength=n + 1)[1:]  # only the occupied voxels counted: a tenth of the grid
    keep = sizes >= params.min_component_share * sizes.max() if params.min_component_share > 0 else sizes < 0
    keep[np.argmax(sizes)] = True
    box = ndimage.find_objects(labels)
    lo = np.min([[s.start for s in box[i]] for i in np.flatnonzero(keep)], axis=0)
    hi = np.max([[s.stop for s in box[i]] for i in np.flatnonzero(keep)], axis=0)
    crop = labels[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
    occ = np.isin(crop, np.flatnonzero(keep) + 1) if n > 1 else crop > 0
    if params.fill_cavities:
        occ = fill_cavities(occ)
    return np.pad(occ, 1), lo - 1


def fill_cavities(occ: np.ndarray) -> np.ndarray:
    """``occ`` with every empty region that does not reach the grid's border filled (face-connected, as
    ``ndimage.binary_fill_holes``, which gives the same voxels: one labelling of the empty space instead of
    its growth from the border, 13 instead of 50 ms on a 1 cm person's grid)."""
    empty, _ = ndimage.label(~np.pad(occ, 1))
    inner = (slice(1, -1),) * occ.ndim
    return (empty != empty[(0,) * occ.ndim])[inner]


def _block_mean(occ: np.ndarray, factor: int) -> tuple[np.ndarray, int]:
    """The share of occupied voxels in each factor^3 block, as float32.

    Returns the coarse field and how many fine voxels before ``occ[0, 0, 0]`` its first block starts.
    """
    if factor == 1:
        return occ.astype(np.float32), 0
    # whole blocks plus one empty block all round, so the coarse surface stays closed
    shape = [(-(-s // factor) + 2) * factor for s in occ.shape]
    counts = np.zeros(shape, dtype=np.uint8 if factor ** 3 <= 255 else np.uint32)
    counts[factor:factor + occ.shape[0], factor:factor + occ.shape[1], factor:factor + occ.shape[2]] = occ
    for axis in range(3):  # each block's count, one axis at a time: its factor strided slices added
        step = [(slice(None),) * axis + (slice(k, None, factor),) for k in range(factor)]
        counts = sum((counts[s] for s in step[1:]), counts[step[0]].copy())
    return counts.astype(np.float32) / np.float32(factor ** 3), factor  # exactly the blocks' float32 means


def marching_cubes(field: np.ndarray, origin: np.ndarray, spacing, level: float = 0.5) -> Mesh:
    """The ``level`` iso-surface of a 3-D field whose [0, 0, 0] sample is at ``origin``; ``spacing``: (3,) or one, metres."""
    from skimage import measure

    data = np.ascontiguousarray(field, dtype=np.float32)
    if data.max() < level:
        raise InputError(f"extract_surface: no surface at level {level}: the shape is thinner than one cell of {np.max(spacing):.3g} m")
    verts, faces, _, _ = measure.marching_cubes(data, level, allow_degenerate=False)
    # skimage orders faces clockwise seen from outside for a field that is high inside: flip to CCW
    world = np.asarray(origin, dtype=float) + np.broadcast_to(np.asarray(spacing, dtype=float), (3,)) * verts.astype(float)
    return Mesh(world, faces[:, ::-1].astype(np.int64))


def largest_component(mesh: Mesh, min_share: float = 0.0) -> Mesh:
    """The connected piece of largest area, plus any piece of at least ``min_share`` of its area."""
    faces = mesh.faces
    n = len(mesh.vertices)
    adj = coo_matrix((np.ones(2 * len(faces)), (faces[:, [0, 1]].ravel(), faces[:, [1, 2]].ravel())), shape=(n, n))
    count, labels = connected_components(adj, directed=False)
    if count == 1:
        return mesh
    area = np.bincount(labels[faces[:, 0]], weights=mesh.face_areas, minlength=count)
    keep = (area >= min_share * area.max()) if min_share > 0 else np.zeros(count, bool)
    keep[np.argmax(area)] = True
    used = keep[labels]
    new_index = np.cumsum(used) - 1
    kept_faces = faces[used[faces[:, 0]]]
    return Mesh(mesh.vertices[used], new_index[kept_faces])
