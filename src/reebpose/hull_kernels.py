"""The compiled inner loops of the visual hull (numba): one octree level, and the exact per-centre test.

Both loops walk the (cell, camera) pairs a level has left undecided, stop testing a
cell as soon as more than ``limit`` cameras see it outside, and update the per-cell
state in place. The maths is documented in ``reebpose.hull``; ``cams`` is its
per-camera table (columns ``CAM_*``) and ``ints`` its integer table (``INT_*``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .core import distort

# Columns of the float table: R (row-major), t, K (fx, s, cx, fy, cy), dist (k1 k2 p1 p2 k3), |R row 2|_1, distorted.
CAM_R, CAM_T, CAM_K, CAM_DIST, CAM_SPREAD, CAM_DISTORTED, CAM_COLUMNS = 0, 9, 12, 17, 22, 23, 24
# Columns of the int table: width, height, row0, row1, col0, col1 (the silhouette's box, exclusive ends),
# where the camera's summed-area table starts in ``tables`` and its mask (cropped to the box) in ``crops``.
INT_COLUMNS = 8
Z_MIN = 1e-9  # as Camera.project: a point is in front of a camera when its depth exceeds this
SLACK_PX = 1e-6  # widens every box so float rounding never makes a bound too tight


_distort_xy = njit(cache=True, nogil=True)(distort)  # the very formula of Camera.project, compiled


@njit(cache=True, nogil=True)
def _distort(cams, c, x, y):
    d = CAM_DIST
    return _distort_xy(x, y, (cams[c, d], cams[c, d + 1], cams[c, d + 2], cams[c, d + 3], cams[c, d + 4]))


@njit(cache=True, nogil=True)
def _lipschitz(cams, c, radius):
    """Bound of the distortion Jacobian's spectral norm on the disc |m| <= radius (see hull.py)."""
    k1, k2, p1, p2, k3 = (abs(cams[c, CAM_DIST]), abs(cams[c, CAM_DIST + 1]), abs(cams[c, CAM_DIST + 2]),
                          abs(cams[c, CAM_DIST + 3]), abs(cams[c, CAM_DIST + 4]))
    r2 = radius * radius
    return 1.0 + r2 * (3 * k1 + r2 * (5 * k2 + 7 * k3 * r2)) + 12.0 * (p1 + p2) * radius


@njit(cache=True, nogil=True)
def _pixel(coord, limit, slack):
    return int(math.floor(min(max(coord, -2.0), limit + 2.0) + 0.5 + slack))


@njit(cache=True, nogil=True)
def _count(ints, k, tables, lo_r, hi_r, lo_c, hi_c):
    """Silhouette pixels in the inclusive pixel box [lo_r, hi_r] x [lo_c, hi_c] (summed-area table)."""
    r0, r1, c0, c1, start = ints[k, 2], ints[k, 3], ints[k, 4], ints[k, 5], ints[k, 6]
    a = min(max(lo_r - r0, 0), r1 - r0)
    b = min(max(hi_r + 1 - r0, 0), r1 - r0)
    c = min(max(lo_c - c0, 0), c1 - c0)
    d = min(max(hi_c + 1 - c0, 0), c1 - c0)
    stride = c1 - c0 + 1
    a, b = start + a * stride, start + b * stride
    return tables[b + d] - tables[a + d] - tables[b + c] + tables[a + c]


@njit(cache=True, nogil=True)
def _classify(cams, ints, k, tables, px, py, pz, half):
    """-1: every voxel centre of the cube is outside; 1: every one inside; 0: undecided."""
    spread = half * cams[k, CAM_SPREAD]
    if pz + spread <= Z_MIN:
        return -1
    if pz - spread <= Z_MIN:
        return 0
    zmin = pz - spread
    mx, my = px / pz, py / pz
    ex = ey = 0.0
    for j in range(3):  # |R0 - m_x R2|_1 and |R1 - m_y R2|_1
        ex += abs(cams[k, j] - mx * cams[k, 6 + j])
        ey += abs(cams[k, 3 + j] - my * cams[k, 6 + j])
    ex, ey = ex * half / zmin, ey * half / zmin
    if cams[k, CAM_DISTORTED] != 0:
        reach = math.sqrt(ex * ex + ey * ey)
        lip = _lipschitz(cams, k, math.sqrt(mx * mx + my * my) + reach)
        mx, my = _distort(cams, k, mx, my)
        ex = ey = lip * reach
    fx, s, cx = cams[k, CAM_K], cams[k, CAM_K + 1], cams[k, CAM_K + 2]
    fy, cy = cams[k, CAM_K + 3], cams[k, CAM_K + 4]
    uc, vc = fx * mx + s * my + cx, fy * my + cy
    du, dv = (fx * ex + abs(s) * ey) * (1 + 1e-9), fy * ey * (1 + 1e-9)
    width, height = ints[k, 0], ints[k, 1]
    lo_c, hi_c = _pixel(uc - du, width, -SLACK_PX), _pixel(uc + du, width, SLACK_PX)
    lo_r, hi_r = _pixel(vc - dv, height, -SLACK_PX), _pixel(vc + dv, height, SLACK_PX)
    count = _count(ints, k, tables, lo_r, hi_r, lo_c, hi_c)
    if count == 0:
        return -1
    if lo_c >= 0 and hi_c < width and lo_r >= 0 and hi_r < height and count == (hi_r - lo_r + 1) * (hi_c - lo_c + 1):
        return 1
    return 0


@njit(cache=True, nogil=True)
def _inside(cams, ints, k, crops, px, py, pz):
    """The exact test of one point (camera coordinates): its pixel is a silhouette pixel."""
    if not pz > Z_MIN:
        return False
    x, y = px / pz, py / pz
    if cams[k, CAM_DISTORTED] != 0:
        x, y = _distort(cams, k, x, y)
    u = cams[k, CAM_K] * x + cams[k, CAM_K + 1] * y + cams[k, CAM_K + 2]
    v = cams[k, CAM_K + 3] * y + cams[k, CAM_K + 4]
    col, row = _pixel(u, ints[k, 0], 0.0), _pixel(v, ints[k, 1], 0.0)
    r0, r1, c0, c1 = ints[k, 2], ints[k, 3], ints[k, 4], ints[k, 5]
    if row < r0 or row >= r1 or col < c0 or col >= c1:  # outside the silhouette's box (or the image)
        return False
    return crops[ints[k, 7] + (row - r0) * (c1 - c0) + col - c0] != 0


@njit(cache=True, nogil=True)
def carve_level(centres, half, undecided, outs, limit, cams, ints, tables, crops):
    """Test every undecided (cell, camera) pair of one level in place.

    centres : (N, 3) cube centres (world); half : the cubes' half-extent (0 = single voxels, exact test).
    undecided : (N, C) bool, cleared where a camera decides; outs : (N,) int, +1 per camera deciding "outside".
    """
    n, ncam = undecided.shape
    for i in range(n):
        X, Y, Z = centres[i, 0], centres[i, 1], centres[i, 2]
        for c in range(ncam):
            if outs[i] > limit:
                break
            if not undecided[i, c]:
                continue
            px = cams[c, 0] * X + cams[c, 1] * Y + cams[c, 2] * Z + cams[c, CAM_T]
            py = cams[c, 3] * X + cams[c, 4] * Y + cams[c, 5] * Z + cams[c, CAM_T + 1]
            pz = cams[c, 6] * X + cams[c, 7] * Y + cams[c, 8] * Z + cams[c, CAM_T + 2]
            if half == 0.0:
                verdict = 1 if _inside(cams, ints, c, crops, px, py, pz) else -1
            else:
                verdict = _classify(cams, ints, c, tables, px, py, pz, half)
            if verdict != 0:
                undecided[i, c] = False
                if verdict < 0:
                    outs[i] += 1


def camera_tables(cameras, boxes, starts, crop_starts) -> tuple[np.ndarray, np.ndarray]:
    """The float (C, CAM_COLUMNS) and int (C, INT_COLUMNS) tables of ``carve_level``."""
    cams = np.zeros((len(cameras), CAM_COLUMNS))
    ints = np.zeros((len(cameras), INT_COLUMNS), dtype=np.int64)
    for i, (cam, box, start, crop) in enumerate(zip(cameras, boxes, starts, crop_starts)):
        cams[i, CAM_R : CAM_R + 9] = cam.R.ravel()
        cams[i, CAM_T : CAM_T + 3] = cam.t
        cams[i, CAM_K : CAM_K + 5] = [cam.K[0, 0], cam.K[0, 1], cam.K[0, 2], cam.K[1, 1], cam.K[1, 2]]
        if cam.dist is not None and np.any(cam.dist != 0):
            cams[i, CAM_DIST : CAM_DIST + 5] = cam.dist
            cams[i, CAM_DISTORTED] = 1.0
        cams[i, CAM_SPREAD] = np.abs(cam.R[2]).sum()
        ints[i] = [cam.width, cam.height, *box, start, crop]
    return cams, ints


@njit(cache=True, nogil=True)
def next_level(cells, undecided, outs, limit, shape, size):
    """Sort one level's tested cells into the full ones and the 8 children of each undecided one.

    cells : (N, 3) cell coordinates at edge ``size`` voxels. A cell is dropped when more than
    ``limit`` cameras see it outside, full when even its undecided cameras could not push it
    past ``limit``, and split otherwise; children past ``shape`` (voxels) are dropped.

    Returns
    -------
    full : (F, 3) the full cells. kids, kid_undecided, kid_outs : the next level's state.
    """
    n, ncam = undecided.shape
    state = np.zeros(n, dtype=np.int8)  # 0 dropped, 1 full, 2 split
    n_full = n_kids = 0
    half = size // 2
    for i in range(n):
        if outs[i] > limit:
            continue
        open_cams = 0
        for c in range(ncam):
            open_cams += undecided[i, c]
        if outs[i] + open_cams <= limit:
            state[i] = 1
            n_full += 1
        else:
            state[i] = 2
            n_kids += 8
    full = np.empty((n_full, 3), dtype=np.int64)
    kids = np.empty((n_kids, 3), dtype=np.int64)
    kid_undecided = np.empty((n_kids, ncam), dtype=np.bool_)
    kid_outs = np.empty(n_kids, dtype=np.int64)
    f = k = 0
    for i in range(n):
        if state[i] == 1:
            full[f] = cells[i]
            f += 1
        elif state[i] == 2:
            for child in range(8):
                a, b, c = 2 * cells[i, 0] + (child >> 2), 2 * cells[i, 1] + ((child >> 1) & 1), 2 * cells[i, 2] + (child & 1)
                if a * half >= shape[0] or b * half >= shape[1] or c * half >= shape[2]:
                    continue
                kids[k, 0], kids[k, 1], kids[k, 2] = a, b, c
                for cam in range(ncam):
                    kid_undecided[k, cam] = undecided[i, cam]
                kid_outs[k] = outs[i]
                k += 1
    return full, kids[:k], kid_undecided[:k], kid_outs[:k]


@njit(cache=True, nogil=True)
def fill(occ, lo, cells, size):
    """Set the voxels of ``cells`` (edge ``size``) in ``occ``, a block of the grid starting at voxel ``lo``."""
    sx, sy, sz = occ.shape
    for i in range(len(cells)):
        a0, b0, c0 = cells[i, 0] * size - lo[0], cells[i, 1] * size - lo[1], cells[i, 2] * size - lo[2]
        for a in range(max(a0, 0), min(a0 + size, sx)):
            for b in range(max(b0, 0), min(b0 + size, sy)):
                for c in range(max(c0, 0), min(c0 + size, sz)):
                    occ[a, b, c] = True


def silhouette_table(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box (row0, row1, col0, col1; exclusive ends) of a mask's True pixels, and its summed-area table.

    The table is (row1 - row0 + 1, col1 - col0 + 1) int32 with a zero first row and column;
    an empty mask gives the box (0, 0, 0, 0) and a (1, 1) table.
    """
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.shape[1] % 8:
        mask = np.pad(mask, ((0, 0), (0, 8 - mask.shape[1] % 8)))
    words = mask.view(np.uint64)
    box = _box(words if np.little_endian else words.byteswap())
    if box[1] == 0:
        return box, np.zeros((1, 1), dtype=np.int32)
    return box, _table(mask, box)


@njit(cache=True, nogil=True)
def _box(words):
    """Bounding box of the non-zero bytes of a mask seen as (H, W / 8) uint64 words (8 pixels each)."""
    h, n = words.shape
    acc = np.zeros(n, dtype=np.uint64)
    r0 = r1 = 0
    found = False
    for r in range(h):
        row = np.uint64(0)
        for j in range(n):
            row |= words[r, j]
            acc[j] |= words[r, j]
        if row != 0:
            if not found:
                r0, found = r, True
            r1 = r + 1
    box = np.zeros(4, dtype=np.int64)
    if not found:
        return box
    c0, c1 = 8 * n, 0
    for j in range(n):
        for k in range(8):  # little-endian: byte k of word j is column 8 j + k
            if (acc[j] >> np.uint64(8 * k)) & np.uint64(0xFF):
                c0, c1 = min(c0, 8 * j + k), max(c1, 8 * j + k + 1)
    box[0], box[1], box[2], box[3] = r0, r1, c0, c1
    return box


@njit(cache=True, nogil=True)
def _table(mask, box):
    r0, r1, c0, c1 = box[0], box[1], box[2], box[3]
    table = np.zeros((r1 - r0 + 1, c1 - c0 + 1), dtype=np.int32)
    for r in range(r0, r1):
        run = 0
        for c in range(c0, c1):
            run += mask[r, c]
            table[r - r0 + 1, c - c0 + 1] = table[r - r0, c - c0 + 1] + run
    return table
