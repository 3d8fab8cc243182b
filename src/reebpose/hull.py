"""Visual hull: calibrated cameras + silhouettes -> Voxels (shape from silhouette).

A voxel is kept when its CENTRE projects inside the silhouette of every camera
(all but ``HullParams.min_cameras`` of them). The projection is
``core.Camera.project`` (pinhole, plus OpenCV distortion when the camera has
``dist``); the projected point (u, v) falls in the pixel of row ``floor(v + 0.5)``
and column ``floor(u + 0.5)`` (pixel centres at integers, ``formats.md``).
A centre that projects outside an image, or lies behind a camera, counts as
outside that camera's silhouette: the person is assumed fully in view of every
camera, so a studio whose cameras crop the person carves the cropped parts away.

Before carving, a silhouette that shows noise (``repair.noise_evidence``: isolated specks
and small enclosed holes, at least ``HullParams.noise_evidence`` of them) is repaired
(``repair.repair_silhouette``: closed with a disc of ``close_radius`` pixels, its enclosed holes
up to ``hole_share`` of its area filled): one camera's hole would carve a tunnel through the
whole hull. Clean masks are carved as they come.

``carve`` gives exactly the voxels of ``carve_naive`` (which projects every voxel
centre), but fast: an octree of cells is carved coarse to fine. A cell's voxel
centres project into a pixel box bounded analytically (tight per-axis bounds for
the pinhole, a Lipschitz bound of the distortion polynomial on top); a summed-area
table of the silhouette counts the silhouette pixels in that box, so a cell is
decided for one camera when the box holds no silhouette pixel (all out) or only
silhouette pixels (all in). Only cells still undecided are split, and each child
re-tests only the cameras its parent left undecided; single voxels take the exact
per-centre test. The loops are compiled with numba (``hull_kernels``): the first call
in a fresh install compiles them (seconds) and caches the result in ``__pycache__``.

Measured (``python -m reebpose.bench_hull``: 8 cameras 640x480, a 300x300x220 grid of
1 cm, a capsule person, one core of a shared, loaded machine): 6.9 ms CPU per frame
(median), wall median 12.3 ms / p90 16.6 ms / min 6.1 ms. The best pure-numpy version
of the same scheme took 34 ms CPU.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import hull_kernels as kernels
from .config import HullParams
from .core import Camera, Cameras, Grid, Voxels
from .errors import FormatError
from .repair import noise_evidence, repair_silhouette

_TOP_CELLS = 10  # the coarsest level has about this many cells along the grid's longest axis


def carve(cameras: Cameras, silhouettes: Sequence[np.ndarray], grid: Grid, params: HullParams = HullParams()) -> Voxels:
    """The visual hull of ``silhouettes`` seen by ``cameras``, carved into ``grid``.

    Parameters
    ----------
    cameras : the calibrated cameras, in the order of ``silhouettes``.
    silhouettes : one (H, W) bool mask per camera (True = person), the size its camera declares.
    grid : the voxel grid to carve (``Grid.from_bounds(bounds, voxel_size)``).
    params : ``min_cameras``: a voxel survives when at most this many cameras see it outside;
        ``crop``: return only the block of ``grid`` around the hull (see ``assemble``);
        ``close_radius``, ``hole_share``, ``noise_evidence``: the repair of noisy silhouettes
        (``prepare_silhouettes``).

    Returns
    -------
    Voxels on ``grid``'s lattice, the same voxels as ``carve_naive``.
    """
    masks = prepare_silhouettes(cameras, silhouettes, params)
    boxes, tables = zip(*(kernels.silhouette_table(mask) for mask in masks))
    crops = [mask[b[0] : b[1], b[2] : b[3]].ravel() for mask, b in zip(masks, boxes)]
    starts, crop_starts = (np.cumsum([0] + [a.size for a in arrays[:-1]]) for arrays in (tables, crops))
    cams, ints = kernels.camera_tables(list(cameras), boxes, starts, crop_starts)
    flat, crops = np.concatenate([t.ravel() for t in tables]), np.concatenate(crops).view(np.uint8)
    shape = np.array(grid.shape, dtype=np.int64)
    top = max(0, int(np.ceil(np.log2(max(grid.shape) / _TOP_CELLS))))
    cells = np.indices(-(-shape // (1 << top))).reshape(3, -1).T.astype(np.int64)
    undecided = np.ones((len(cells), len(cams)), dtype=bool)
    outs = np.zeros(len(cells), dtype=np.int64)
    kept = []
    for level in range(top, -1, -1):
        size = 1 << level
        centres = grid.origin + grid.spacing * (cells * size + (size - 1) / 2.0)
        half = grid.spacing * (size - 1) / 2.0
        kernels.carve_level(centres, half, undecided, outs, params.min_cameras, cams, ints, flat, crops)
        full, cells, undecided, outs = kernels.next_level(cells, undecided, outs, params.min_cameras, shape, size)
        kept.append((full, size))
    return assemble(kept, grid, params.crop)


def carve_naive(cameras: Cameras, silhouettes: Sequence[np.ndarray], grid: Grid, params: HullParams = HullParams()) -> Voxels:
    """The reference hull: project every voxel centre into every camera (slow; for tests and small grids)."""
    masks = prepare_silhouettes(cameras, silhouettes, params)
    cells = np.indices(grid.shape).reshape(3, -1).T
    points = grid.origin + grid.spacing * cells
    outs = np.zeros(len(points), dtype=np.int64)
    for cam, mask in zip(cameras, masks):
        outs += ~inside_silhouette(cam, mask, points)
    return assemble([(cells[outs <= params.min_cameras], 1)], grid, params.crop)


def assemble(kept: Sequence[tuple[np.ndarray, int]], grid: Grid, crop: bool) -> Voxels:
    """Voxels from kept cubes ``(cells (N, 3) int, edge in voxels)``, on ``grid`` or cropped from it.

    Cropped, the result is the block of ``grid`` holding the hull plus one empty voxel
    on every side where the grid has room (a (1, 1, 1) empty block at voxel 0 when
    nothing is kept); its ``origin`` is that block's first voxel centre.
    """
    shape = np.array(grid.shape, dtype=np.int64)
    kept = [(cells, size) for cells, size in kept if len(cells)]
    lo, hi = np.zeros(3, np.int64), shape.copy()
    if crop:
        lo, hi = np.zeros(3, np.int64), np.ones(3, np.int64)
        if kept:
            lo = np.min([c.min(axis=0) * s for c, s in kept], axis=0)
            hi = np.max([c.max(axis=0) * s + s for c, s in kept], axis=0)
            lo, hi = np.maximum(lo - 1, 0), np.minimum(hi + 1, shape)
    occ = np.zeros(tuple(hi - lo), dtype=bool)
    for cells, size in kept:
        kernels.fill(occ, lo, cells, size)
    return Voxels(occ, grid.origin + grid.spacing * lo, grid.spacing)


def check_silhouettes(cameras: Cameras, silhouettes: Sequence[np.ndarray]) -> list[np.ndarray]:
    """One 2-D bool mask per camera, each of its camera's size, or a FormatError saying which is wrong."""
    masks = list(silhouettes)
    if len(masks) != len(cameras):
        raise FormatError(f"hull: {len(cameras)} cameras {cameras.names} need {len(cameras)} silhouettes, got {len(masks)}")
    out = []
    for cam, mask in zip(cameras, masks):
        mask = np.asarray(mask)
        if mask.shape != (cam.height, cam.width):
            got = "x".join(map(str, mask.shape[::-1])) if mask.ndim == 2 else f"of shape {mask.shape}"
            raise FormatError(
                f"hull: camera {cam.name!r} is {cam.width}x{cam.height} (width x height) but its silhouette is {got}; "
                f"a (H, W) = ({cam.height}, {cam.width}) mask is expected"
            )
        out.append(mask if mask.dtype == np.bool_ else mask != 0)
    return out


def prepare_silhouettes(cameras: Cameras, silhouettes: Sequence[np.ndarray], params: HullParams) -> list[np.ndarray]:
    """The masks the hull carves with: checked (``check_silhouettes``), despeckled, and repaired
    (``repair.repair_silhouette``) where a mask shows noise (``repair.noise_evidence``)."""
    out = []
    for mask in check_silhouettes(cameras, silhouettes):
        clean = despeckle(mask, params.speck_area)
        out.append(repair_silhouette(clean, params.close_radius, params.hole_share) if _repairs(mask, params) else clean)
    return out


def _repairs(mask: np.ndarray, params: HullParams) -> bool:
    """Whether ``mask`` is repaired: a repair is set and the mask shows noise (or every mask is repaired)."""
    if params.close_radius <= 0 and params.hole_share <= 0:
        return False
    return params.noise_evidence == 0 or noise_evidence(mask, params.noise_evidence) >= params.noise_evidence


def despeckle(mask: np.ndarray, max_area: int) -> np.ndarray:
    """``mask`` without foreground specks of at most ``max_area`` pixels (8-connected) and with
    background holes of at most ``max_area`` pixels (4-connected) filled; unchanged when 0.

    One camera's hole carves a tunnel through the whole hull, and a speck is harmless only
    while no other camera has one on the same ray; neither is the size of a body part.
    """
    if max_area <= 0:
        return mask
    from scipy import ndimage

    out = mask.copy()
    for value, structure in ((True, np.ones((3, 3))), (False, None)):
        labels, n = ndimage.label(out == value, structure=structure)
        if n:
            small = np.flatnonzero(np.bincount(labels.ravel())[1:] <= max_area) + 1
            out[np.isin(labels, small)] = not value
    return out


def inside_silhouette(camera: Camera, mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) bool: the exact test, each point's pixel (``Camera.project``) is a silhouette pixel.

    A point behind the camera or projecting outside the image is outside.
    """
    uv, front = camera.project(points)
    col = np.floor(np.clip(uv[:, 0], -2.0, camera.width + 2.0) + 0.5).astype(np.int64)
    row = np.floor(np.clip(uv[:, 1], -2.0, camera.height + 2.0) + 0.5).astype(np.int64)
    ok = front & (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
    hit = np.zeros(len(points), dtype=bool)
    hit[ok] = mask[row[ok], col[ok]]
    return hit
