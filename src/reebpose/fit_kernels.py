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
its ``origin`` and edge ``cell`` as column pointers (see ``near_rows``).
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
def pool(idx, k, dims):
    """Voxel indices (N, 3) pooled into cells of k^3 voxels on a grid ``dims``: the occupied cells' flat
    indices (M,) in increasing order, their voxel counts (M,) and the sums of their voxel indices (M, 3)."""
    n = idx.shape[0]
    size = max(dims[0], dims[1], dims[2]) * k
    cell_of = np.empty(size, np.int64)  # voxel index -> cell index (a table: // by a variable is slow)
    for i in range(size):
        cell_of[i] = i // k
    key = np.empty(n, np.int64)
    row = np.zeros(dims[0] * dims[1] * dims[2], np.int64)
    for v in range(n):
        key[v] = (cell_of[idx[v, 0]] * dims[1] + cell_of[idx[v, 1]]) * dims[2] + cell_of[idx[v, 2]]
        row[key[v]] = 1
    m = 0
    for c in range(row.shape[0]):  # rows in increasing flat index
        if row[c]:
            row[c] = m
            m += 1
    used = np.empty(m, np.int64)
    counts = np.zeros(m, np.int64)
    sums = np.zeros((m, 3), np.int64)
    for v in range(n):
        r = row[key[v]]
        used[r] = key[v]
        counts[r] += 1
        sums[r, 0] += idx[v, 0]
        sums[r, 1] += idx[v, 1]
        sums[r, 2] += idx[v, 2]
    return used, counts, sums


@njit(cache=True, nogil=True)
def near_rows(colptr, cell_m, shape, origin, cell, points, centre, reach):
    """Rows of the cells whose centroid is within ``reach`` of ``centre`` (``VoxelCloud.near``), (R,) int64.

    The rows are sorted by their cell's flat index, so the cells of one (x, y) column of the cell grid
    are the rows ``colptr[col]:colptr[col + 1]`` in increasing z: only occupied cells of the crop
    ``lo..hi`` around ``centre`` are visited, in the crop's C order.
    """
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for a in range(3):
        n = shape[a]
        lo[a] = min(max(int(math.floor((centre[a] - reach - origin[a]) / cell)) - 1, 0), n)
        hi[a] = min(max(int(math.ceil((centre[a] + reach - origin[a]) / cell)) + 2, 0), n)
    out = np.empty(points.shape[0], np.int64)
    r2 = reach * reach
    half = 0.5 * cell + 1e-6  # a centroid lies within half a cell (+ rounding slack) of its cell's centre
    k = 0
    for i in range(lo[0], hi[0]):
        gx = max(abs(centre[0] - (origin[0] + cell * i)) - half, 0.0)
        for j in range(lo[1], hi[1]):
            gy = max(abs(centre[1] - (origin[1] + cell * j)) - half, 0.0)
            room = r2 - gx * gx - gy * gy
            if room < 0:  # no centroid of this column is within reach
                continue
            dz = math.sqrt(room) + half
            z0 = max(lo[2], int(math.floor((centre[2] - dz - origin[2]) / cell)))
            z1 = min(hi[2], int(math.ceil((centre[2] + dz - origin[2]) / cell)) + 1)
            col = i * shape[1] + j
            a, b = colptr[col], colptr[col + 1]
            while a < b:  # the first row of the column at z >= z0 (rows go up in z)
                mid = (a + b) // 2
                if cell_m[mid] < z0:
                    a = mid + 1
                else:
                    b = mid
            for row in range(a, colptr[col + 1]):
                if cell_m[row] >= z1:
                    break
                dx, dy, dz2 = points[row, 0] - centre[0], points[row, 1] - centre[1], points[row, 2] - centre[2]
                if _sq(dx, dy, dz2) <= r2:
                    out[k] = row
                    k += 1
    return out[:k]


@njit(cache=True, nogil=True)
def gather(points, weights, explained, rows, start, exclusive):
    """The cells ``rows`` relative to ``start``: ``cells`` (5, R) rows x, y, z, |p|^2, |p| and ``counts``
    (2, R) int32 rows voxels to count, all voxels (weights are whole voxel counts, ``explained`` 0 or 1; int32
    lets ``_count`` run on 8 vector lanes where a CPU has no 64-bit vector multiply, AVX2)."""
    n = rows.shape[0]
    cells = np.empty((5, n))
    counts = np.empty((2, n), np.int32)
    for k in range(n):
        r = rows[k]
        x, y, z = points[r, 0] - start[0], points[r, 1] - start[1], points[r, 2] - start[2]
        q = _sq(x, y, z)
        cells[0, k], cells[1, k], cells[2, k], cells[3, k], cells[4, k] = x, y, z, q, math.sqrt(q)
        counts[0, k] = int(weights[r] * (1.0 - explained[r])) if exclusive else int(weights[r])
        counts[1, k] = int(weights[r])
    return cells, counts


#: Fixed-point steps of a cell's share inside a soft-edged cylinder: integer sums stay exact in any order.
SHARE_STEPS = 64


@njit(cache=True, nogil=True)
def _count(x, y, z, pp, w, w_all, n, dx, dy, dz, length, r2, o2, lo2, hi2):
    """(voxels inside, voxels in the ring out to d^2 <= o2) of the cylinder along unit (dx, dy, dz), first
    ``n`` cells, both in ``SHARE_STEPS`` of a voxel.

    With ``hi2 > lo2`` the edge is soft: a cell whose squared distance from the axis lies between ``lo2`` and
    ``hi2`` counts inside by the share its distance leaves (linear in the squared distance, rounded to
    1 / SHARE_STEPS) and in the ring (out to o2) by the rest; otherwise a cell is inside when d^2 <= r2
    (eq. 2).
    The one branch, ``soft``, is the same for every cell, so the loop stays free of per-cell branches and runs
    on vector lanes; integer sums, so the order does not matter. Each cell's terms are int32 (a cell's voxels
    times at most SHARE_STEPS), summed in int64: without AVX-512 a 64-bit share and product kept the loop off
    the vector lanes (1.6x slower on an AMD EPYC with AVX2, the same sums).
    """
    inside = 0
    ring = 0
    soft = hi2 > lo2
    scale = SHARE_STEPS / (hi2 - lo2) if soft else 0.0
    for i in range(n):
        t = _dot(x[i], y[i], z[i], dx, dy, dz)
        along = (t >= 0.0) & (t <= length)
        d2 = pp[i] - t * t
        if soft:
            share = np.int32(min(max((hi2 - d2) * scale, 0.0), float(SHARE_STEPS)) + 0.5)
        else:
            share = np.int32(SHARE_STEPS * (d2 <= r2))
        inside += np.int32(w[i] * along * share)
        ring += np.int32(w_all[i] * (along & (d2 <= o2)) * (np.int32(SHARE_STEPS) - share))
    return inside, ring


@njit(cache=True, nogil=True, inline="always")
def _value(inside, ring, shell):
    """The score in voxels of ``_count``'s sums: inside minus ``shell`` x the ring."""
    return (inside - shell * ring if shell > 0 else float(inside)) / SHARE_STEPS


@njit(cache=True, nogil=True)
def score_dirs(cells, counts, dirs, length, r2, o2, shell, lo2=0.0, hi2=0.0):
    """(K,) voxels inside the cylinder from the origin along each of ``dirs`` minus ``shell`` x those in the
    ring out to d^2 <= o2 (``cylinders.Around.scores``; the edge soft between ``lo2`` and ``hi2``, ``_count``),
    on gathered ``cells`` / ``counts``."""
    out = np.empty(dirs.shape[0])
    n = cells.shape[1]
    for j in range(dirs.shape[0]):
        inside, ring = _count(cells[0], cells[1], cells[2], cells[3], counts[0], counts[1], n,
                              dirs[j, 0], dirs[j, 1], dirs[j, 2], length, r2, o2, lo2, hi2)
        out[j] = _value(float(inside), float(ring), shell)
    return out


@njit(cache=True, nogil=True)
def best_scores(colptr, cell_m, shape, origin, cell, points, weights, explained, starts, dirs, lengths, radii,
                outers, reaches, exclusive, shell):
    """(S,) for each fixed joint ``starts[s]``: the best of ``dirs``' scores (``score_dirs``) of the cylinder
    lengths[s], radii[s] (ring out to outers[s]) on the cells within reaches[s]."""
    out = np.empty(starts.shape[0])
    for i in range(starts.shape[0]):
        rows = near_rows(colptr, cell_m, shape, origin, cell, points, starts[i], reaches[i])
        cells, counts = gather(points, weights, explained, rows, starts[i], exclusive)
        out[i] = score_dirs(cells, counts, dirs, lengths[i], radii[i] * radii[i], outers[i] * outers[i], shell).max()
    return out


@njit(cache=True, nogil=True)
def _ring(c, cos_a, sin_a, ring_cos, ring_sin, out):
    """``kinematics.ring_directions(c, a, n)[1:]`` into ``out`` (n, 3), the same float steps; returns unit c."""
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
def _select(cells, counts, n_cells, cx, cy, cz, step, length, outer, out, out_counts):
    """Copy into ``out`` / ``out_counts`` the first ``n_cells`` cells that can lie in a cylinder whose axis
    is within ``step`` of unit c; returns how many.

    Such a cell lies within outer + |p| |c - d| <= outer + |p| step of the line along c and no
    further than |p| step behind the origin along it (1e-7 m of slack for rounding); the
    others hold no voxel of any ring direction's cylinder. Only the kept cells are written: on the
    searches of 10 CMU frames (median 3156 cells) the whole search ran 1.3x faster than writing
    every cell branch-free, with the same results.
    """
    n = 0
    for i in range(n_cells):
        x, y, z, q, r = cells[0, i], cells[1, i], cells[2, i], cells[3, i], cells[4, i]
        tc = _dot(x, y, z, cx, cy, cz)
        reach = r * step + 1e-7
        bound = outer + reach
        if (tc >= -reach) & (tc <= length + reach) & (q - tc * tc <= bound * bound):
            out[0, n], out[1, n], out[2, n], out[3, n], out[4, n] = x, y, z, q, r
            out_counts[0, n], out_counts[1, n] = counts[0, i], counts[1, i]
            n += 1
    return n


@njit(cache=True, nogil=True)
def pattern_search(cells, counts, best0, length, radius, outer, shell, cos_steps, sin_steps, steps,
                   ring_cos, ring_sin, limit_axis, cos_limit, has_limit, max_iter, lo2=0.0, hi2=0.0, span=0.0):
    """``search.pattern_search`` on gathered cells: (best direction (3,), its score).

    ``steps`` (L,) the ring angles in the order they are tried (each half the last), with their
    cosines and sines as numpy computes them; ``limit_axis`` / ``cos_limit``: ring directions
    with a smaller cosine to the axis are not taken (when ``has_limit``). Each ring is scored on
    the cells ``_select`` keeps for it; when the step halves around the same centre, they are
    picked from the last ring's. ``lo2`` / ``hi2``: the soft edge (``_count``); ``span``: how far from the
    axis cells count at all when the soft edge reaches past ``outer``.
    """
    r2, o2 = radius * radius, outer * outer
    bound = max(outer, span)
    M = cells.shape[1]
    best = best0.copy()
    best_s = score_dirs(cells, counts, best.reshape(1, 3), length, r2, o2, shell, lo2, hi2)[0]
    K = ring_cos.shape[0]
    cand = np.empty((K, 3))
    ok = np.ones(K, np.bool_)
    s = np.empty(K)
    pick, spare = np.empty((5, M)), np.empty((5, M))
    pick_counts, spare_counts = np.empty((2, M), np.int32), np.empty((2, M), np.int32)
    n = -1  # cells in the pick, made around the current best (-1: none)
    level = 0
    for _ in range(max_iter):
        cx, cy, cz = _ring(best, cos_steps[level], sin_steps[level], ring_cos, ring_sin, cand)
        n_ok = K
        if has_limit:
            n_ok = 0
            for j in range(K):
                ok[j] = _dot(cand[j, 0], cand[j, 1], cand[j, 2], limit_axis[0], limit_axis[1], limit_axis[2]) >= cos_limit
                n_ok += ok[j]
        k = -1
        if n_ok:
            if n < 0:
                n = _select(cells, counts, M, cx, cy, cz, steps[level], length, bound, pick, pick_counts)
            else:  # the same centre, a smaller step: the last pick holds every cell this ring can reach
                n = _select(pick, pick_counts, n, cx, cy, cz, steps[level], length, bound, spare, spare_counts)
                pick, spare, pick_counts, spare_counts = spare, pick, spare_counts, pick_counts
            for j in range(K):
                if ok[j]:
                    inside, ring = _count(pick[0], pick[1], pick[2], pick[3], pick_counts[0], pick_counts[1], n,
                                          cand[j, 0], cand[j, 1], cand[j, 2], length, r2, o2, lo2, hi2)
                    s[j] = _value(float(inside), float(ring), shell)
                    if k < 0 or s[j] > s[k]:
                        k = j
        if k >= 0 and s[k] > best_s + 1e-9:
            best[0], best[1], best[2] = cand[k, 0], cand[k, 1], cand[k, 2]
            best_s = s[k]
            n = -1
        elif level + 1 < steps.shape[0]:
            level += 1
        else:
            break
    return best, best_s


@njit(cache=True, nogil=True)
def sphere_crossings(P, edges, centre, r2):
    """The edges (a, b) that cross the sphere |x - centre|^2 = r2 between their ends: their rows (H,) and the
    two roots t (H, 2) of the quadratic in t, as ``WorkGraph.sphere_intersections`` computes them with numpy."""
    n = edges.shape[0]
    hit = np.empty(n, np.int64)
    roots = np.empty((n, 2))
    h = 0
    for k in range(n):
        p, q = edges[k, 0], edges[k, 1]
        ax, ay, az = P[p, 0] - centre[0], P[p, 1] - centre[1], P[p, 2] - centre[2]
        dx, dy, dz = P[q, 0] - P[p, 0], P[q, 1] - P[p, 1], P[q, 2] - P[p, 2]
        A = _sq(dx, dy, dz)
        B = 2 * ((ax * dx + az * dz) + ay * dy)  # einsum's order, as in _sq
        C = _sq(ax, ay, az) - r2
        disc = B * B - 4 * A * C
        if disc >= 0 and A > 0:
            root = math.sqrt(disc)
            t1, t2 = (-B - root) / (2 * A), (-B + root) / (2 * A)
            if (0 <= t1 <= 1) or (0 <= t2 <= 1):
                hit[h], roots[h, 0], roots[h, 1] = k, t1, t2
                h += 1
    return hit[:h], roots[:h]


@njit(cache=True, nogil=True)
def nearest_edge(P, edges, point):
    """The edge closest to ``point`` and the closest point on it, as ``WorkGraph.nearest_on_graph``
    computes them with numpy (its sums' orders; the first of equal distances)."""
    best, best_d = -1, np.inf
    q = np.empty(3)
    for k in range(edges.shape[0]):
        p, e = edges[k, 0], edges[k, 1]
        ax, ay, az = P[p, 0], P[p, 1], P[p, 2]
        dx, dy, dz = P[e, 0] - ax, P[e, 1] - ay, P[e, 2] - az
        vx, vy, vz = point[0] - ax, point[1] - ay, point[2] - az
        t = ((vx * dx + vz * dz) + vy * dy) / max(_sq(dx, dy, dz), 1e-12)
        t = min(max(t, 0.0), 1.0)
        qx, qy, qz = ax + t * dx, ay + t * dy, az + t * dz
        ex, ey, ez = qx - point[0], qy - point[1], qz - point[2]
        dist = math.sqrt((ex * ex + ey * ey) + ez * ez)  # np.linalg.norm(axis=1)'s order
        if dist < best_d:
            best, best_d = k, dist
            q[0], q[1], q[2] = qx, qy, qz
    return best, q


@njit(cache=True, nogil=True, inline="always")
def _before(d1, n1, d2, n2):
    return d1 < d2 or (d1 == d2 and n1 < n2)


@njit(cache=True, nogil=True)
def shortest_path(P, edges, src, dst):
    """Nodes of the shortest path src .. dst over ``edges`` (E, 2) with Euclidean lengths (as
    ``np.linalg.norm`` computes them), empty if unreachable: ``WorkGraph.shortest_path``'s Dijkstra,
    whose heap pops (distance, node) in lexicographic order, so any heap pops them alike."""
    N = P.shape[0]
    deg = np.zeros(N + 1, np.int64)
    for k in range(edges.shape[0]):
        deg[edges[k, 0] + 1] += 1
        deg[edges[k, 1] + 1] += 1
    for i in range(N):
        deg[i + 1] += deg[i]
    nbr = np.empty(deg[N], np.int64)
    fill = deg[:N].copy()
    for k in range(edges.shape[0]):
        a, b = edges[k, 0], edges[k, 1]
        nbr[fill[a]] = b
        fill[a] += 1
        nbr[fill[b]] = a
        fill[b] += 1
    dist = np.full(N, np.inf)
    prev = np.full(N, -1, np.int64)
    hd = np.empty(deg[N] + 1)
    hn = np.empty(deg[N] + 1, np.int64)
    dist[src], hd[0], hn[0], size = 0.0, 0.0, src, 1
    while size:
        d, n = hd[0], hn[0]
        size -= 1
        hd[0], hn[0] = hd[size], hn[size]
        i = 0
        while True:  # sift down
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and _before(hd[c + 1], hn[c + 1], hd[c], hn[c]):
                c += 1
            if not _before(hd[c], hn[c], hd[i], hn[i]):
                break
            hd[i], hn[i], hd[c], hn[c] = hd[c], hn[c], hd[i], hn[i]
            i = c
        if n == dst:
            break
        if d > dist[n]:
            continue
        for e in range(deg[n], deg[n + 1]):
            m = nbr[e]
            x, y, z = P[m, 0] - P[n, 0], P[m, 1] - P[n, 1], P[m, 2] - P[n, 2]
            nd = d + math.sqrt(_dot(x, y, z, x, y, z))
            if nd < dist[m]:
                dist[m], prev[m] = nd, n
                i = size  # push, sift up
                hd[i], hn[i] = nd, m
                size += 1
                while i > 0:
                    up = (i - 1) // 2
                    if not _before(hd[i], hn[i], hd[up], hn[up]):
                        break
                    hd[i], hn[i], hd[up], hn[up] = hd[up], hn[up], hd[i], hn[i]
                    i = up
    if dist[dst] == np.inf:
        return np.empty(0, np.int64)
    count, n = 1, dst
    while n != src:
        n = prev[n]
        count += 1
    path = np.empty(count, np.int64)
    n = dst
    for i in range(count - 1, -1, -1):
        path[i] = n
        n = prev[n]
    return path


@njit(cache=True, nogil=True, inline="always")
def _in_cylinder(px, py, pz, axis, length, r2):
    """``cylinders.cylinder_mask``'s test of p (relative to the start) for a unit ``axis`` (a ball when length is 0)."""
    q = _sq(px, py, pz)
    if length == 0:
        return q <= r2
    t = _dot(px, py, pz, axis[0], axis[1], axis[2])
    return t >= 0 and t <= length and q - t * t <= r2


@njit(cache=True, nogil=True)
def explain(colptr, cell_m, shape, origin, cell, points, explained, start, axis, length, centre, reach, radius):
    """Set ``explained`` to 1 for the cells near ``centre`` inside the cylinder (``VoxelCloud.explain``)."""
    rows = near_rows(colptr, cell_m, shape, origin, cell, points, centre, reach)
    r2 = radius * radius
    for k in range(rows.shape[0]):
        r = rows[k]
        px, py, pz = points[r, 0] - start[0], points[r, 1] - start[1], points[r, 2] - start[2]
        if _in_cylinder(px, py, pz, axis, length, r2):
            explained[r] = 1.0


@njit(cache=True, nogil=True)
def translation_scores(colptr, cell_m, shape, origin, cell, points, weights, starts, axes, lengths, radii, centres,
                       reaches, offsets, move):
    """(T,) voxels inside all the cylinders (summed per part) with the whole body moved by each offset
    (``weights`` whole voxel counts; ``move`` >= every offset's length).

    A move changes a cell's distance along an axis by at most the moves' largest component along it, and
    its distance from the axis by at most their largest across it: cells further than that (+ 1e-7 m)
    outside a cylinder unmoved are never inside it and are skipped.
    """
    T = offsets.shape[0]
    total = np.zeros(T)
    for i in range(starts.shape[0]):
        rows = near_rows(colptr, cell_m, shape, origin, cell, points, centres[i], reaches[i])
        a, ax, length, r2 = starts[i], axes[i], lengths[i], radii[i] * radii[i]
        along, across = 0.0, 0.0
        for k in range(T):
            o = _dot(offsets[k, 0], offsets[k, 1], offsets[k, 2], ax[0], ax[1], ax[2])
            along = max(along, abs(o))
            across = max(across, math.sqrt(max(_sq(offsets[k, 0], offsets[k, 1], offsets[k, 2]) - o * o, 0.0)))
        slack = min(along, move) + 1e-7
        far = radii[i] + min(across, move) + 1e-7
        n = 0
        x, y, z, wt = np.empty(rows.shape[0]), np.empty(rows.shape[0]), np.empty(rows.shape[0]), np.empty(rows.shape[0], np.int64)
        for m in range(rows.shape[0]):
            r = rows[m]
            px, py, pz = points[r, 0] - a[0], points[r, 1] - a[1], points[r, 2] - a[2]
            t = _dot(px, py, pz, ax[0], ax[1], ax[2])
            keep = (t >= -slack) & (t <= length + slack) & (_sq(px, py, pz) - t * t <= far * far)
            x[n], y[n], z[n], wt[n] = points[r, 0], points[r, 1], points[r, 2], int(weights[r])
            n += keep
        for k in range(T):
            ox, oy, oz = offsets[k, 0], offsets[k, 1], offsets[k, 2]
            s = 0
            for m in range(n):
                px, py, pz = (x[m] - ox) - a[0], (y[m] - oy) - a[1], (z[m] - oz) - a[2]
                t = _dot(px, py, pz, ax[0], ax[1], ax[2])
                s += wt[m] * ((t >= 0) & (t <= length) & (_sq(px, py, pz) - t * t <= r2))
            total[k] += s
    return total


@njit(cache=True, nogil=True, inline="always")
def _column_span(px, py, axis, length, radius, a2, z0, spacing, lo, hi):
    """The grid rows lo <= m < hi of one column (x, y offsets px, py from the start; row m at z0 + spacing * m)
    that can lie inside the cylinder: where the column meets the infinite cylinder and the slab 0 <= t <= length,
    one row wider each way (the exact test then decides, so the rows outside are only never visited)."""
    if length == 0 or a2 < 1e-9:  # a ball, or an axis along the column: the block's rows
        return lo, hi
    c0 = px * axis[0] + py * axis[1]
    b = -2.0 * c0 * axis[2]
    c = px * px + py * py - c0 * c0 - radius * radius
    disc = b * b - 4.0 * a2 * c
    if disc < 0:
        return lo, lo
    root = math.sqrt(disc)
    zlo, zhi = (-b - root) / (2.0 * a2), (-b + root) / (2.0 * a2)
    if abs(axis[2]) > 1e-12:  # 0 <= c0 + z axis_z <= length
        t0, t1 = -c0 / axis[2], (length - c0) / axis[2]
        zlo, zhi = max(zlo, min(t0, t1)), min(zhi, max(t0, t1))
    if zhi < zlo:
        return lo, lo
    m0 = max(lo, int(math.floor((zlo - z0) / spacing)) - 1)
    m1 = min(hi, int(math.ceil((zhi - z0) / spacing)) + 2)
    return m0, max(m0, m1)


@njit(cache=True, nogil=True)
def cover_block(out, occupancy, lo, hi, origin, spacing, start, axis, length, radius):
    """Mark ``out`` where a grid cell of the block lo..hi has its centre inside the cylinder (``covered_grid``);
    only where ``occupancy`` is set, when it is given (not None). Returns how many cells it marked."""
    r2 = radius * radius
    a2 = 1.0 - axis[2] * axis[2]  # the squared distance from the axis is a2 z^2 + b z + c along a grid column
    marked = 0
    for i in range(lo[0], hi[0]):
        px = (origin[0] + spacing * i) - start[0]
        for j in range(lo[1], hi[1]):
            py = (origin[1] + spacing * j) - start[1]
            m0, m1 = _column_span(px, py, axis, length, radius, a2, origin[2] - start[2], spacing, lo[2], hi[2])
            for m in range(m0, m1):
                if out[i, j, m] or (occupancy is not None and not occupancy[i, j, m]):
                    continue
                pz = (origin[2] + spacing * m) - start[2]
                if _in_cylinder(px, py, pz, axis, length, r2):
                    out[i, j, m] = True
                    marked += 1
    return marked


@njit(cache=True, nogil=True)
def cover_grid(out, occupancy, origin, spacing, starts, ends, radii):
    """``cover_block`` for each cylinder starts[c]..ends[c] (C, 3), radii (C,), on the block of the grid ``out``
    around its bounding box; returns how many cells they marked (``covered_grid``, ``coverage``)."""
    marked = 0
    lo, hi, axis = np.empty(3, np.int64), np.empty(3, np.int64), np.empty(3)
    for c in range(starts.shape[0]):
        r = radii[c]
        empty = False
        for a in range(3):
            s, e = starts[c, a], ends[c, a]
            lo[a] = min(max(int(math.floor((min(s, e) - r - origin[a]) / spacing)), 0), out.shape[a])
            hi[a] = min(max(int(math.ceil((max(s, e) + r - origin[a]) / spacing)) + 1, 0), out.shape[a])
            empty = empty or hi[a] <= lo[a]
            axis[a] = e - s
        if empty:
            continue
        length = math.sqrt(_sq(axis[0], axis[1], axis[2]))
        if length:
            for a in range(3):
                axis[a] /= length
        marked += cover_block(out, occupancy, lo, hi, origin, spacing, starts[c], axis, length, r)
    return marked
