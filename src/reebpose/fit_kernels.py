"""The compiled inner loops of the cylinder fit (numba): neighbourhoods, cylinder scores, the pattern search.

Each kernel does what a numpy expression in ``cylinders.py`` / ``search.py`` did, with the
same floating-point steps where it matters: a 3-vector dot product is written as numpy's
BLAS computes it (``_dot``: two fused multiply-adds) and a squared length as numpy's
``einsum`` does (``_sq``: x*x + z*z first). Scores are sums of whole voxel counts (times 1
or 0.5), exact in float64 whatever the order, so a kernel's score equals numpy's; the only
possible difference is a cell lying within one rounding step of a cylinder's surface, where
numpy's own matrix-vector product rounds differently by row (no such case on the dev set).

Cells are those of ``cylinders.VoxelCloud``: ``points`` (M, 3) centroids, ``weights`` (M,)
voxels per cell, ``explained`` (M,) 0/1, and the cell grid ``lookup`` (-1 = empty) with
its ``origin`` and edge ``cell``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (the CPU's fused multiply-add, as OpenBLAS uses it)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True, nogil=True, inline="always")
def _dot(ax, ay, az, bx, by, bz):
    """a . b as numpy's ``@`` computes it for 3-vectors."""
    return _fma(az, bz, _fma(ay, by, ax * bx))


@njit(cache=True, nogil=True, inline="always")
def _sq(x, y, z):
    """x*x + y*y + z*z as numpy's ``einsum('ij,ij->i')`` sums it."""
    return (x * x + z * z) + y * y


@njit(cache=True, nogil=True)
def near_rows(lookup, origin, cell, points, centre, reach):
    """Rows of the cells whose centroid is within ``reach`` of ``centre`` (``VoxelCloud.near``), (R,) int64."""
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for a in range(3):
        n = lookup.shape[a]
        lo[a] = min(max(int(math.floor((centre[a] - reach - origin[a]) / cell)) - 1, 0), n)
        hi[a] = min(max(int(math.ceil((centre[a] + reach - origin[a]) / cell)) + 2, 0), n)
    size = max(hi[0] - lo[0], 0) * max(hi[1] - lo[1], 0) * max(hi[2] - lo[2], 0)
    out = np.empty(size, np.int64)
    r2 = reach * reach
    k = 0
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for m in range(lo[2], hi[2]):
                row = lookup[i, j, m]
                if row >= 0:
                    dx, dy, dz = points[row, 0] - centre[0], points[row, 1] - centre[1], points[row, 2] - centre[2]
                    if _sq(dx, dy, dz) <= r2:
                        out[k] = row
                        k += 1
    return out[:k]


@njit(cache=True, nogil=True)
def gather(points, weights, explained, rows, start, exclusive):
    """The cells ``rows`` relative to ``start``: p (R, 3), |p|^2 (R,), weights to count (R,), all weights (R,)."""
    n = rows.shape[0]
    p = np.empty((n, 3))
    pp = np.empty(n)
    w = np.empty(n)
    w_all = np.empty(n)
    for k in range(n):
        r = rows[k]
        for a in range(3):
            p[k, a] = points[r, a] - start[a]
        pp[k] = _sq(p[k, 0], p[k, 1], p[k, 2])
        w_all[k] = weights[r]
        w[k] = weights[r] * (1.0 - explained[r]) if exclusive else weights[r]
    return p, pp, w, w_all


@njit(cache=True, nogil=True)
def score_dirs(p, pp, w, w_all, dirs, length, r2, o2, shell):
    """(K,) voxels inside the cylinder from the origin along each of ``dirs`` minus ``shell`` x those in the
    ring r2 < d^2 <= o2 (``cylinders.Around.scores``)."""
    K = dirs.shape[0]
    inside = np.zeros(K)
    ring = np.zeros(K)
    for i in range(p.shape[0]):
        px, py, pz, q = p[i, 0], p[i, 1], p[i, 2], pp[i]
        for j in range(K):
            t = _dot(px, py, pz, dirs[j, 0], dirs[j, 1], dirs[j, 2])
            if t >= 0 and t <= length:
                d2 = q - t * t
                if d2 <= r2:
                    inside[j] += w[i]
                elif d2 <= o2:
                    ring[j] += w_all[i]
    if shell > 0:
        return inside - shell * ring
    return inside


@njit(cache=True, nogil=True)
def _ring(c, cos_a, sin_a, ring_cos, ring_sin, out):
    """``kinematics.ring_directions(c, a, n)[1:]`` into ``out`` (n, 3), the same float steps."""
    n = math.sqrt(_dot(c[0], c[1], c[2], c[0], c[1], c[2]))
    cx, cy, cz = c[0] / n, c[1] / n, c[2] / n
    if abs(cz) < 0.9:
        ux, uy, uz = cy, -cx, 0.0
    else:
        ux, uy, uz = 0.0, cz, -cy
    m = math.sqrt(_dot(ux, uy, uz, ux, uy, uz))
    ux, uy, uz = ux / m, uy / m, uz / m
    wx, wy, wz = cy * uz - cz * uy, cz * ux - cx * uz, cx * uy - cy * ux
    for k in range(ring_cos.shape[0]):
        out[k, 0] = cos_a * cx + sin_a * (ring_cos[k] * ux + ring_sin[k] * wx)
        out[k, 1] = cos_a * cy + sin_a * (ring_cos[k] * uy + ring_sin[k] * wy)
        out[k, 2] = cos_a * cz + sin_a * (ring_cos[k] * uz + ring_sin[k] * wz)
    return cx, cy, cz


@njit(cache=True, nogil=True)
def _ring_scores(p, pp, rad, w, w_all, c, cand, ok, step, length, r2, o2, outer, shell, out):
    """Scores of the ring ``cand`` (where ``ok``) around unit ``c`` at angle ``step``.

    A cell inside a cylinder along d lies within outer + |p| |c - d| <= outer + |p| step of
    the line along c, and no further than |p| step behind the origin along c: other cells are
    skipped without changing any score (the bound has 1e-7 m of slack for rounding).
    """
    K = cand.shape[0]
    inside = np.zeros(K)
    ring = np.zeros(K)
    for i in range(p.shape[0]):
        px, py, pz, q = p[i, 0], p[i, 1], p[i, 2], pp[i]
        tc = _dot(px, py, pz, c[0], c[1], c[2])
        reach = rad[i] * step + 1e-7
        if tc < -reach or tc > length + reach:
            continue
        bound = outer + reach
        if q - tc * tc > bound * bound:
            continue
        for j in range(K):
            if not ok[j]:
                continue
            t = _dot(px, py, pz, cand[j, 0], cand[j, 1], cand[j, 2])
            if t >= 0 and t <= length:
                d2 = q - t * t
                if d2 <= r2:
                    inside[j] += w[i]
                elif d2 <= o2:
                    ring[j] += w_all[i]
    for j in range(K):
        out[j] = inside[j] - shell * ring[j] if shell > 0 else inside[j]


@njit(cache=True, nogil=True)
def pattern_search(p, pp, w, w_all, best0, length, radius, outer, shell, cos_steps, sin_steps, steps,
                   ring_cos, ring_sin, limit_axis, cos_limit, has_limit, max_iter):
    """``search.pattern_search`` on gathered cells: (best direction (3,), its score).

    ``steps`` (L,) the ring angles in the order they are tried (each half the last), with their
    cosines and sines as numpy computes them.
    """
    r2, o2 = radius * radius, outer * outer
    rad = np.sqrt(pp)
    best = best0.copy()
    best_s = score_dirs(p, pp, w, w_all, best.reshape(1, 3), length, r2, o2, shell)[0]
    K = ring_cos.shape[0]
    cand = np.empty((K, 3))
    ok = np.ones(K, np.bool_)
    s = np.empty(K)
    c = np.empty(3)
    level = 0
    for _ in range(max_iter):
        cx, cy, cz = _ring(best, cos_steps[level], sin_steps[level], ring_cos, ring_sin, cand)
        c[0], c[1], c[2] = cx, cy, cz
        n_ok = K
        if has_limit:
            n_ok = 0
            for j in range(K):
                ok[j] = _dot(cand[j, 0], cand[j, 1], cand[j, 2], limit_axis[0], limit_axis[1], limit_axis[2]) >= cos_limit
                n_ok += ok[j]
        k = -1
        if n_ok:
            _ring_scores(p, pp, rad, w, w_all, c, cand, ok, steps[level], length, r2, o2, outer, shell, s)
            for j in range(K):
                if ok[j] and (k < 0 or s[j] > s[k]):
                    k = j
        if k >= 0 and s[k] > best_s + 1e-9:
            best[0], best[1], best[2] = cand[k, 0], cand[k, 1], cand[k, 2]
            best_s = s[k]
        elif level + 1 < steps.shape[0]:
            level += 1
        else:
            break
    return best, best_s


@njit(cache=True, nogil=True)
def explain(lookup, origin, cell, points, explained, start, axis, length, centre, reach, radius):
    """Set ``explained`` to 1 for the cells near ``centre`` inside the cylinder (``VoxelCloud.explain``)."""
    rows = near_rows(lookup, origin, cell, points, centre, reach)
    r2 = radius * radius
    for k in range(rows.shape[0]):
        r = rows[k]
        px, py, pz = points[r, 0] - start[0], points[r, 1] - start[1], points[r, 2] - start[2]
        q = _sq(px, py, pz)
        if length == 0:
            inside = q <= r2
        else:
            t = _dot(px, py, pz, axis[0], axis[1], axis[2])
            inside = t >= 0 and t <= length and q - t * t <= r2
        if inside:
            explained[r] = 1.0


@njit(cache=True, nogil=True)
def translation_scores(lookup, origin, cell, points, weights, starts, axes, lengths, radii, centres, reaches, offsets):
    """(T,) voxels inside all the cylinders (summed per part) with the whole body moved by each offset."""
    T = offsets.shape[0]
    total = np.zeros(T)
    for i in range(starts.shape[0]):
        rows = near_rows(lookup, origin, cell, points, centres[i], reaches[i])
        a, ax, length, r2 = starts[i], axes[i], lengths[i], radii[i] * radii[i]
        for k in range(T):
            s = 0.0
            for m in range(rows.shape[0]):
                r = rows[m]
                px = (points[r, 0] - offsets[k, 0]) - a[0]
                py = (points[r, 1] - offsets[k, 1]) - a[1]
                pz = (points[r, 2] - offsets[k, 2]) - a[2]
                t = _dot(px, py, pz, ax[0], ax[1], ax[2])
                if t >= 0 and t <= length and _sq(px, py, pz) - t * t <= r2:
                    s += weights[r]
            total[k] += s
    return total


@njit(cache=True, nogil=True)
def cover_block(occupancy, out, lo, hi, origin, spacing, start, axis, length, radius):
    """Mark ``out`` where a grid cell of the block lo..hi has its centre inside the cylinder (``covered_grid``)."""
    r2 = radius * radius
    for i in range(lo[0], hi[0]):
        px = (origin[0] + spacing * i) - start[0]
        for j in range(lo[1], hi[1]):
            py = (origin[1] + spacing * j) - start[1]
            for m in range(lo[2], hi[2]):
                if out[i, j, m]:
                    continue
                pz = (origin[2] + spacing * m) - start[2]
                q = _sq(px, py, pz)
                if length == 0:
                    inside = q <= r2
                else:
                    t = _dot(px, py, pz, axis[0], axis[1], axis[2])
                    inside = t >= 0 and t <= length and q - t * t <= r2
                if inside:
                    out[i, j, m] = True
