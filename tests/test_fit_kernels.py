"""The fit's numba kernels against the numpy code they replaced (kept here as references) and known answers."""

import numpy as np
import pytest

from reebpose import fit_kernels
from reebpose.core import Cylinder, Voxels
from reebpose.cylinders import VoxelCloud, coverage, covered_grid, covered_mask, cylinder_mask
from reebpose.kinematics import PoseState, cone_directions, ring_directions, rotation_between, unit
from reebpose.search import Score, pattern_search
from reebpose.subskeleton import WorkGraph


def _bar_voxels(spacing=0.01):
    """A 6 x 6 x 40 cm bar along x from the origin plus a 10 cm cube of clutter off its side."""
    occ = np.zeros((50, 30, 30), bool)
    occ[2:42, 12:18, 12:18] = True
    occ[10:20, 0:10, 20:30] = True
    return Voxels(occ, origin=[-0.02, -0.15, -0.15], spacing=spacing)


def _numpy_near(cloud, centre, reach):
    d = cloud.points - centre
    return np.flatnonzero(np.einsum("ij,ij->i", d, d) <= reach * reach)


def _numpy_scores(p, w, w_all, dirs, length, radius, outer, shell, edge=0.0):
    """The numpy ``Around.scores`` of main (without its cone pre-filter, which changes no count); with ``edge``
    each cell's share inside falls linearly in d^2 from radius - edge to radius + edge, in 64ths."""
    t = p @ dirs.T
    d2 = np.einsum("ij,ij->i", p, p)[:, None] - t * t
    along = (t >= 0) & (t <= length)
    if edge > 0:
        lo2, hi2 = (radius - edge) ** 2, (radius + edge) ** 2
        share = np.floor(np.clip((hi2 - d2) * (64 / (hi2 - lo2)), 0, 64) + 0.5) / 64
        inside = along * share
        ring = along * (d2 <= outer * outer) * (1 - share)
        return w @ inside - (shell * (w_all @ ring) if shell > 0 else 0.0)
    score = w @ (along & (d2 <= radius * radius))
    if shell > 0:
        score = score - shell * (w_all @ (along & (d2 > radius * radius) & (d2 <= outer * outer)))
    return score


def _numpy_pattern_search(cloud, start, v_t, length, radius, exclusive, shell, first, last, limit=None, edge=0.0):
    """main's ``search.pattern_search`` on main's numpy scores."""
    outer = radius * (1.5 if shell > 0 else 1.0)
    idx = _numpy_near(cloud, start, np.hypot(length, max(outer, radius + edge)))
    w_all = cloud.weights[idx]
    w = w_all * (1 - cloud.explained[idx]) if exclusive else w_all
    p = cloud.points[idx] - start
    best = unit(v_t)
    best_s = float(_numpy_scores(p, w, w_all, best[None], length, radius, outer, shell, edge)[0])
    step = first
    for _ in range(40):
        cand = ring_directions(best, step, 8)[1:]
        if limit is not None:
            cand = cand[cand @ unit(limit[0]) >= np.cos(limit[1])]
        s = _numpy_scores(p, w, w_all, cand, length, radius, outer, shell, edge) if len(cand) else np.zeros(0)
        if len(s) and s.max() > best_s + 1e-9:
            k = int(np.argmax(s))
            best, best_s = cand[k], float(s[k])
        elif step * 0.5 >= last:
            step *= 0.5
        else:
            break
    return best, best_s


def test_pooled_cells_match_bincount_pooling():
    vox = _bar_voxels()
    cloud = VoxelCloud(vox, 0.02)
    idx = vox.indices
    dims = np.array(vox.shape) // 2 + 1
    key = np.ravel_multi_index((idx // 2).T, dims)
    counts = np.bincount(key, minlength=int(np.prod(dims)))
    used = np.flatnonzero(counts)
    sums = np.stack([np.bincount(key, weights=idx[:, a], minlength=len(counts))[used] for a in range(3)], 1)
    np.testing.assert_array_equal(cloud.weights, counts[used])
    np.testing.assert_array_equal(cloud.points, vox.origin + vox.spacing * sums / counts[used][:, None])
    assert cloud.total == vox.count == 40 * 36 + 1000


@pytest.mark.parametrize("cell", [0.01, 0.02, 0.04])
def test_near_rows_are_the_cells_within_reach_in_order(cell):
    cloud = VoxelCloud(_bar_voxels(), cell)
    rng = np.random.default_rng(1)
    for centre, reach in [(np.zeros(3), 0.1), (np.array([0.2, 0.0, 0.0]), 0.05), (np.array([5.0, 0, 0]), 0.3)] + [
            (rng.uniform(-0.2, 0.5, 3), rng.uniform(0.01, 0.4)) for _ in range(20)]:
        np.testing.assert_array_equal(cloud.near(centre, reach), _numpy_near(cloud, centre, reach))
    assert cloud.near(np.array([5.0, 0, 0]), 0.3).size == 0


def test_score_dirs_count_the_bar_and_match_numpy():
    vox = _bar_voxels()
    cloud = VoxelCloud(vox, 0.01)
    start = np.array([0.0, 0.0, 0.0]) + vox.origin + vox.spacing * np.array([2, 14.5, 14.5])
    # along the bar: all 40 x 36 bar voxels lie within 4.3 cm of its axis and 0..0.395 m along it
    assert cloud.scores(start, np.array([[1.0, 0, 0]]), 0.4, 0.043)[0] == 40 * 36
    # across (+y): the 3 voxel layers on that side, each with x^2 + z^2 <= 4.3^2 cm^2 at x = 0..4 cm: 6+6+6+6+4
    assert cloud.scores(start, np.array([[0, 1.0, 0]]), 0.4, 0.043)[0] == 3 * 28
    rng = np.random.default_rng(2)
    dirs = unit(rng.normal(size=(40, 3)))
    cloud.explain(start, start + np.array([0.1, 0, 0]), 0.05)
    for exclusive, shell, edge in [(False, 0.0, 0.0), (True, 0.0, 0.0), (True, 0.5, 0.0), (False, 0.5, 0.0),
                                   (False, 0.0, 0.02), (True, 0.5, 0.02), (True, 0.5, 0.01)]:
        outer = 0.05 * (1.5 if shell > 0 else 1.0)
        idx = _numpy_near(cloud, start, np.hypot(0.3, max(outer, 0.05 + edge)))
        w_all = cloud.weights[idx]
        w = w_all * (1 - cloud.explained[idx]) if exclusive else w_all
        want = _numpy_scores(cloud.points[idx] - start, w, w_all, dirs, 0.3, 0.05, outer, shell, edge)
        np.testing.assert_allclose(cloud.scores(start, dirs, 0.3, 0.05, exclusive, shell, edge), want, rtol=0, atol=1e-9)


def test_a_soft_edge_counts_each_cell_by_its_share_across_the_radius():
    # one voxel per cell at distances 0, r - h, r, r + h/2 and r + h from the axis (x): shares 1, 1, ~1/2, ~1/4, 0
    r, h = 0.05, 0.02
    ys = [0.0, r - h, r, r + h / 2, r + h]
    pts = np.array([[0.1, y, 0.0] for y in ys])  # relative to the fixed joint, 10 cm along the axis
    lo2, hi2 = (r - h) ** 2, (r + h) ** 2
    cells = np.vstack([pts.T, (pts ** 2).sum(1), np.linalg.norm(pts, axis=1)])
    counts = np.ones((2, len(ys)), np.int64)
    got = fit_kernels.score_dirs(cells, counts, np.array([[1.0, 0, 0]]), 0.3, r * r, (1.5 * r) ** 2, 0.0, lo2, hi2)[0]
    share = [1.0, 1.0, round(((r + h) ** 2 - r * r) / (hi2 - lo2) * 64) / 64,
             round(((r + h) ** 2 - (r + h / 2) ** 2) / (hi2 - lo2) * 64) / 64, 0.0]
    assert got == pytest.approx(sum(share))
    assert 0.5 < share[2] < 0.6 and 0.2 < share[3] < 0.35  # linear in d^2: a little past half at the radius
    hard = fit_kernels.score_dirs(cells, counts, np.array([[1.0, 0, 0]]), 0.3, r * r, (1.5 * r) ** 2, 0.0)[0]
    assert hard == 3  # without the edge the cells at 0, r - h and r count whole, the others not
    # the ring takes the rest of each share: with a shell the score is inside - shell x (ring out to 1.5 r)
    shelled = fit_kernels.score_dirs(cells, counts, np.array([[1.0, 0, 0]]), 0.3, r * r, (1.5 * r) ** 2, 0.5, lo2, hi2)[0]
    assert shelled == pytest.approx(sum(share) - 0.5 * sum(1 - s for s in share))


def test_explain_marks_the_cells_inside_the_cylinder():
    cloud = VoxelCloud(_bar_voxels(), 0.02)
    a, b = np.array([0.0, 0, 0]), np.array([0.2, 0.01, 0.0])
    cloud.explain(a, b, 0.04)
    np.testing.assert_array_equal(cloud.explained, cylinder_mask(cloud.points, a, b, 0.04).astype(float))
    cloud.explain(a, a, 0.05)  # a zero-length cylinder is a ball
    ball = np.einsum("ij,ij->i", cloud.points - a, cloud.points - a) <= 0.05**2
    assert np.all(cloud.explained[ball] == 1.0)
    cloud.reset()
    assert not cloud.explained.any()


@pytest.mark.parametrize("exclusive,shell,limit,edge", [(False, 0.0, None, 0.0), (True, 0.5, None, 0.0), (True, 0.5, 40.0, 0.0),
                                                         (False, 0.0, None, 0.02), (True, 0.5, 40.0, 0.02)])
def test_pattern_search_finds_the_bar_exactly_as_numpy(exclusive, shell, limit, edge):
    cloud = VoxelCloud(_bar_voxels(), 0.02)
    start = np.array([0.0, 0.0, 0.0])
    cloud.explain(np.array([0.1, -0.1, 0.1]), np.array([0.1, -0.05, 0.1]), 0.05)  # some cells explained
    lim = None if limit is None else (np.array([1.0, 0.3, 0]), np.radians(limit))
    for v_t in ([0.8, 0.5, 0.2], [0.3, -0.9, 0.4], [1.0, 0, 0]):
        got = pattern_search(cloud, Score(exclusive, shell, edge), start, np.array(v_t), 0.35, 0.04,
                             np.radians(20), np.radians(1.5), limit=lim)
        want = _numpy_pattern_search(cloud, start, np.array(v_t), 0.35, 0.04, exclusive, shell,
                                     np.radians(20), np.radians(1.5), lim, edge)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1] == want[1]
        if v_t != [0.3, -0.9, 0.4]:
            assert got[0] @ [1.0, 0, 0] > np.cos(np.radians(5))  # it climbs onto the bar's axis


def test_ring_kernel_makes_the_same_directions_as_kinematics():
    out = np.empty((8, 3))
    cos, sin = (a[:, 0].copy() for a in __import__("reebpose.kinematics", fromlist=["circle"]).circle(8))
    for c in (np.array([0.3, -0.2, 0.9]), np.array([0.0, 0.0, 1.0]), unit(np.array([1.0, 2.0, -0.5]))):
        for angle in (np.radians(20), np.radians(20) * 0.25):
            centre = fit_kernels._ring(c, np.cos(angle), np.sin(angle), cos, sin, out)
            want = ring_directions(c, angle, 8)
            np.testing.assert_array_equal(out, want[1:])
            np.testing.assert_array_equal(centre, want[0])


def test_translation_scores_match_numpy_and_peak_at_no_move():
    cloud = VoxelCloud(_bar_voxels(), 0.02)
    s = np.arange(-0.1, 0.1001, 0.02)
    offsets = np.stack([0 * s, s, 0.5 * s], 1)
    for starts, ends, radii in [  # the bar's own cylinder (its cells' centroids sit at y = z = -5 mm), and two parts
            (np.array([[0.0, -0.005, -0.005]]), np.array([[0.4, -0.005, -0.005]]), np.array([0.04])),
            (np.array([[0.0, 0, 0], [0.1, -0.1, 0.05]]), np.array([[0.4, 0, 0], [0.1, -0.05, 0.1]]), np.array([0.04, 0.06]))]:
        got = cloud.moved_scores(starts, ends, radii, offsets)
        want = np.zeros(len(offsets))
        for a, b, r in zip(starts, ends, radii):
            p = cloud.points[:, None, :] - offsets[None] - a
            length = float(np.linalg.norm(b - a))
            t = p @ ((b - a) / length)
            d2 = np.einsum("mtk,mtk->mt", p, p) - t * t
            want += cloud.weights @ ((t >= 0) & (t <= length) & (d2 <= r * r))
        np.testing.assert_array_equal(got, want)
    one = cloud.moved_scores(np.array([[0.0, -0.005, -0.005]]), np.array([[0.4, -0.005, -0.005]]), [0.04], offsets)
    assert one[5] == 40 * 36 and np.argmax(one) == 5  # unmoved, the cylinder holds the whole bar
    assert one[4] == one[6] == 960 and one[0] == one[-1] == 0  # 2 cm aside loses the same either way


def test_best_scores_are_the_maxima_of_scores():
    cloud = VoxelCloud(_bar_voxels(), 0.04)
    dirs = cone_directions(np.array([1.0, 0, 0]), np.radians(60), np.radians(20))
    starts = np.array([[0.0, 0, 0], [0.1, 0.0, 0.0], [0.1, -0.1, 0.1]])
    lengths, radii = np.array([0.3, 0.2, 0.1]), np.array([0.04, 0.05, 0.03])
    got = cloud.best_scores(starts, dirs, lengths, radii, exclusive=True, shell=0.5)
    want = [cloud.scores(a, dirs, n, r, True, 0.5).max() for a, n, r in zip(starts, lengths, radii)]
    np.testing.assert_array_equal(got, want)


def test_cloud_covered_matches_covered_mask_on_its_cells():
    cloud = VoxelCloud(_bar_voxels(), 0.02)
    cyls = [Cylinder("a", np.array([0.0, 0, 0]), np.array([0.3, 0.02, 0.01]), 0.04),
            Cylinder("b", np.array([0.1, -0.1, 0.1]), np.array([0.1, -0.1, 0.1]), 0.05),  # zero length: a ball
            Cylinder("c", np.array([0.12, -0.12, 0.2]), np.array([0.1, 0.0, 0.02]), 0.06)]
    want = covered_mask(cloud.points, cyls)  # a KD tree of the cells, numpy's test
    assert 0 < want.sum() < len(want)
    np.testing.assert_array_equal(cloud.covered(cyls), want)
    np.testing.assert_array_equal(cloud.covered([]), np.zeros(len(want), bool))
    assert not cloud.explained.any()  # marking coverage leaves the explained cells alone


def test_covered_grid_matches_cylinder_mask_on_every_cell():
    vox = _bar_voxels()
    cyls = [Cylinder("a", np.array([0.0, 0, 0]), np.array([0.3, 0.02, 0.01]), 0.04),
            Cylinder("b", np.array([0.1, -0.1, 0.1]), np.array([0.1, -0.1, 0.1]), 0.05),  # zero length: a ball
            Cylinder("c", np.array([0.05, -0.05, -0.1]), np.array([0.2, 0.05, 0.12]), 0.03),  # oblique, rising
            Cylinder("d", np.array([0.3, -0.12, 0.08]), np.array([0.12, 0.0, -0.04]), 0.045),  # oblique, falling
            Cylinder("e", np.array([0.2, 0.0, 0.13]), np.array([0.2, 0.0, -0.12]), 0.03),  # along the grid's columns
            Cylinder("f", np.array([0.0, 0.1, 0.05]), np.array([0.3, 0.1, 0.05]), 0.03),  # across them
            Cylinder("g", np.array([5.0, 5.0, 5.0]), np.array([5.2, 5.0, 5.0]), 0.03)]  # off the grid: marks nothing
    grid_points = np.stack(np.meshgrid(*[vox.origin[a] + vox.spacing * np.arange(vox.shape[a]) for a in range(3)],
                                       indexing="ij"), -1).reshape(-1, 3)
    want = np.zeros(len(grid_points), bool)
    for c in cyls:
        want |= cylinder_mask(grid_points, c.start, c.end, c.radius)
    np.testing.assert_array_equal(covered_grid(vox, cyls).ravel(), want)
    np.testing.assert_array_equal(covered_grid(vox, cyls, occupied_only=True).ravel(), want & vox.occupancy.ravel())
    assert coverage(vox, cyls) == np.count_nonzero(want & vox.occupancy.ravel()) / vox.count


def test_workgraph_caches_follow_the_graph_edits():
    from reebpose.core import ReebGraph

    g = ReebGraph(np.array([[0, 0, 0], [0, 0, 1.0], [0, 1.0, 1], [1.0, 0, 1]]), np.linspace(0, 1, 4), np.zeros((4, 2)),
                  np.ones(4), np.array([[0, 1], [1, 2], [1, 3]]), root=0, leaves=(2, 3))
    wg = WorkGraph(g)
    assert wg.edge_list().tolist() == [[0, 1], [1, 2], [1, 3]]
    n = wg.insert_on_edge(1, 2, np.array([0, 0.5, 1.0]))
    assert sorted(map(tuple, wg.edge_list().tolist())) == [(0, 1), (1, 3), (1, n), (2, n)]
    assert wg.positions()[n].tolist() == [0, 0.5, 1.0]
    assert wg.shortest_path(0, 2) == [0, 1, n, 2]
    assert wg.length(1, n) == 0.5
    wg.positions()[0] = 9.0  # a caller's copy: the graph is unchanged
    assert wg.positions()[0].tolist() == [0, 0, 0]


def test_chest_frame_follows_in_place_edits():
    from reebpose.body import default_body

    state = PoseState(default_body(), np.zeros(3))
    state.dirs[1] = [0, 0, 1.0]
    np.testing.assert_array_equal(state.chest_frame, np.eye(3))
    state.dirs[1] = unit(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(state.chest_frame, rotation_between([0, 0, 1.0], state.dirs[1]))
    assert state.chest_frame[:, 2] @ state.dirs[1] == pytest.approx(1.0)


def test_graph_kernels_match_the_numpy_sphere_and_nearest_point():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(30, 3))
    edges = np.array(sorted({tuple(sorted(e)) for e in rng.integers(0, 30, (50, 2)) if e[0] != e[1]}))
    for _ in range(20):
        centre, radius = rng.normal(size=3), rng.uniform(0.2, 2.0)
        a, d = P[edges[:, 0]] - centre, P[edges[:, 1]] - P[edges[:, 0]]
        A, B = np.einsum("ij,ij->i", d, d), 2 * np.einsum("ij,ij->i", a, d)
        C = np.einsum("ij,ij->i", a, a) - radius * radius
        disc = B * B - 4 * A * C
        ok = np.flatnonzero((disc >= 0) & (A > 0))
        root = np.sqrt(disc[ok])
        t = np.stack([(-B[ok] - root) / (2 * A[ok]), (-B[ok] + root) / (2 * A[ok])], 1)
        between = ((t >= 0) & (t <= 1)).any(1)
        hit, roots = fit_kernels.sphere_crossings(P, edges, centre, radius * radius)
        np.testing.assert_array_equal(hit, ok[between])
        np.testing.assert_array_equal(roots, t[between])
        point = rng.normal(size=3)
        a = P[edges[:, 0]]
        t = np.clip(np.einsum("ij,ij->i", point - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1)
        q = a + t[:, None] * d
        k = int(np.argmin(np.linalg.norm(q - point, axis=1)))
        k2, q2 = fit_kernels.nearest_edge(P, edges, point)
        assert k2 == k
        np.testing.assert_array_equal(q2, q[k])
    # known answer: the unit sphere about the origin crosses the edge (0,0,0)-(0,0,2) at t = 1/2
    hit, roots = fit_kernels.sphere_crossings(np.array([[0, 0, 0], [0, 0, 2.0]]), np.array([[0, 1]]), np.zeros(3), 1.0)
    assert hit.tolist() == [0] and roots.tolist() == [[-0.5, 0.5]]


def _python_shortest_path(wg, src, dst):
    """main's Dijkstra of ``WorkGraph.shortest_path`` (heapq, dicts)."""
    import heapq

    dist, prev, heap = {src: 0.0}, {}, [(0.0, src)]
    while heap:
        d, n = heapq.heappop(heap)
        if n == dst:
            break
        if d > dist.get(n, np.inf):
            continue
        for m in wg.adj[n]:
            nd = d + float(np.linalg.norm(wg.pos[m] - wg.pos[n]))
            if nd < dist.get(m, np.inf):
                dist[m], prev[m] = nd, n
                heapq.heappush(heap, (nd, m))
    if dst not in dist:
        return []
    path = [dst]
    while path[-1] != src:
        path.append(prev[path[-1]])
    return path[::-1]


def test_shortest_path_kernel_is_the_heapq_dijkstra():
    from reebpose.core import ReebGraph

    rng = np.random.default_rng(4)
    pos = np.round(rng.uniform(0, 1, (40, 3)), 1)  # a coarse lattice: many paths of equal length, ties to break alike
    edges = np.array(sorted({tuple(sorted(e)) for e in rng.integers(0, 40, (70, 2)) if e[0] != e[1]}))
    wg = WorkGraph(ReebGraph(pos, np.zeros(40), np.zeros((40, 2)), np.ones(40), edges, root=0, leaves=()))
    for a in range(40):
        for b in range(0, 40, 3):
            assert wg.shortest_path(a, b) == _python_shortest_path(wg, a, b)
    line = WorkGraph(ReebGraph(np.array([[0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [5.0, 5, 5]]), np.zeros(4), np.zeros((4, 2)),
                               np.ones(4), np.array([[0, 1], [1, 2]]), root=0, leaves=(2,)))
    assert line.shortest_path(0, 2) == [0, 1, 2] and line.shortest_path(0, 3) == [] and line.shortest_path(1, 1) == [1]


def test_joint_memo_follows_in_place_edits_and_hands_out_copies():
    from reebpose.body import default_body

    body = default_body()
    state = PoseState(body, np.zeros(3))
    state.dirs[1:] = [0, 0, 1.0]
    elbow = state.end(3)
    np.testing.assert_allclose(elbow, state.end(1) + state.chest_frame @ (body.shoulder_offset * [-1, 1, 1])
                               + body.lengths[3] * np.array([0, 0, 1.0]))
    elbow[:] = 99.0  # a caller's copy
    assert state.end(3)[0] != 99.0
    state.dirs[3] = [1.0, 0, 0]  # in place
    np.testing.assert_allclose(state.end(3), state.start(3) + body.lengths[3] * np.array([1.0, 0, 0]))
    state.root = state.root + [0, 0, 1.0]
    assert state.start(7)[2] == pytest.approx(1.0 + body.hip_offset[2])
    fresh = PoseState(body, state.root, state.R)
    fresh.dirs = state.dirs.copy()
    np.testing.assert_array_equal(fresh.joints(), state.joints())
