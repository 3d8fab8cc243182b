"""The compiled mesh kernels give the answers of the numpy / scipy code they replace, and known values."""

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from reebpose.mesh_kernels import (
    component_labels,
    cut_pieces,
    farthest_point_dijkstra,
    group_extremes,
    half_edge_twins,
    length_graph,
    patch_labels,
    spread_to_vertices,
    triangle_areas,
    triangle_centroids,
)
from reebpose.shapes import capsule
from reebpose.surface import extract_surface


def numpy_twins(src, dst, n):
    """The sort-based version the kernel replaced."""
    undirected = np.minimum(src, dst) * n + np.maximum(src, dst)
    order = np.argsort(undirected, kind="stable")
    keys = undirected[order]
    starts = np.r_[True, keys[1:] != keys[:-1]]
    sizes = np.diff(np.r_[np.flatnonzero(starts), len(keys)])
    first = np.flatnonzero(starts)[sizes == 2]
    a, b = order[first], order[first + 1]
    opposite = src[a] == dst[b]
    out = np.full(len(src), -1, dtype=np.int64)
    out[a[opposite]], out[b[opposite]] = b[opposite], a[opposite]
    return out


def capsule_mesh():
    return extract_surface(capsule(0.4, 0.1, 0.04))


def random_graph(n=300, m=700, seed=0):
    rng = np.random.default_rng(seed)
    return rng.integers(0, n, m), rng.integers(0, n, m)


def test_twins_pair_opposite_half_edges_and_skip_edges_of_three_faces():
    # a closed tetrahedron, plus a third face on its edge 0-1: that edge then has three faces
    faces = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [0, 2, 3], [1, 0, 4]])
    src, dst = faces.ravel(), faces[:, [1, 2, 0]].ravel()
    twin = half_edge_twins(src, dst, 5)
    np.testing.assert_array_equal(twin, numpy_twins(src, dst, 5))
    shared = (np.minimum(src, dst) == 0) & (np.maximum(src, dst) == 1)
    paired = twin >= 0
    assert np.all(twin[shared] == -1) and paired.sum() == 10  # the tetrahedron's other 5 edges; 0-4 and 4-1 are open
    np.testing.assert_array_equal(src[twin[paired]], dst[paired])


def test_twins_on_a_closed_mesh_match_the_sort_based_version():
    mesh = capsule_mesh()
    src, dst = mesh.faces.ravel(), mesh.faces[:, [1, 2, 0]].ravel()
    twin = half_edge_twins(src, dst, len(mesh.vertices))
    assert np.all(twin >= 0)
    np.testing.assert_array_equal(twin, numpy_twins(src, dst, len(mesh.vertices)))


def test_component_labels_number_components_as_scipy_does():
    a, b = random_graph()
    n = 300
    expected = connected_components(csr_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
    count, label = component_labels(n, a, b)
    assert count == expected[0]
    np.testing.assert_array_equal(label, expected[1])


def test_patch_labels_keep_only_edges_inside_one_key():
    a, b = random_graph(seed=1)
    key = np.arange(300) % 7
    inside = key[a] == key[b]
    np.testing.assert_array_equal(patch_labels(key, a, b)[1], component_labels(300, a[inside], b[inside])[1])


def test_length_graph_joins_each_pair_once_with_its_length():
    rng = np.random.default_rng(2)
    points = rng.normal(size=(40, 3))
    node = rng.integers(0, 40, 200)  # 200 "vertices" in 40 clusters
    src, dst = rng.integers(0, 200, 900), rng.integers(0, 200, 900)
    indptr, indices, lengths = length_graph(points, src, dst, node)
    got = csr_matrix((lengths, indices, indptr), shape=(40, 40)).toarray()
    a, b = node[src], node[dst]
    want = np.zeros((40, 40))
    keep = a != b
    want[a[keep], b[keep]] = np.linalg.norm(points[a[keep]] - points[b[keep]], axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert len(indices) == np.count_nonzero(want)


def test_farthest_point_dijkstra_matches_scipy_runs():
    rng = np.random.default_rng(3)
    n = 200
    a, b = np.r_[np.arange(n - 1), rng.integers(0, n, 400)], np.r_[np.arange(1, n), rng.integers(0, n, 400)]
    points = rng.uniform(size=(n, 3))
    indptr, indices, lengths = length_graph(points, np.r_[a, b], np.r_[b, a], np.arange(n))
    graph = csr_matrix((lengths, indices, indptr), shape=(n, n))
    bases, dist = farthest_point_dijkstra(indptr, indices, lengths, 12, 0)
    nearest = np.full(n, np.inf)
    current = 0
    for i in range(12):
        assert bases[i] == current
        row = dijkstra(graph, indices=current)
        np.testing.assert_allclose(dist[i], row, rtol=1e-12)
        nearest = np.minimum(nearest, row)
        current = int(np.argmax(nearest))


def test_spread_to_vertices_is_the_softened_inverse_square_mean_of_the_one_ring():
    mesh = capsule_mesh()
    rng = np.random.default_rng(4)
    label = rng.integers(0, 30, len(mesh.vertices))
    points = rng.normal(size=(30, 3)) * 0.1
    values = rng.uniform(size=30)
    src, dst = mesh.faces.ravel(), mesh.faces[:, [1, 2, 0]].ravel()
    vertex = np.r_[np.arange(len(label)), src]
    cluster = np.r_[label, label[dst]]
    gap = mesh.vertices[vertex] - points[cluster]
    w = 1.0 / (np.einsum("ij,ij->i", gap, gap) + 0.01 ** 2)
    n = len(label)
    want = np.bincount(vertex, w * values[cluster], n) / np.bincount(vertex, w, n)
    np.testing.assert_allclose(spread_to_vertices(mesh.vertices, src, dst, label, points, values, 0.01 ** 2), want, rtol=1e-12)


def test_a_triangle_from_mu_0_to_1_is_cut_into_four_quarter_pieces():
    faces = np.array([[0, 1, 2]])
    mu = np.array([0.0, 0.5, 1.0])
    bounds = np.linspace(0.0, 1.0, 5)
    vlevel = np.clip(np.searchsorted(bounds, mu, side="right") - 1, 0, 3)
    start, flo, level, face, share, lo_mu, hi_mu = cut_pieces(faces, mu, vlevel, bounds)
    np.testing.assert_array_equal(level, [0, 1, 2, 3])
    np.testing.assert_array_equal(face, [0, 0, 0, 0])
    np.testing.assert_allclose(share, [0.25] * 4)
    np.testing.assert_allclose(lo_mu, [0, 0.25, 0.5, 0.75])
    np.testing.assert_allclose(hi_mu, [0.25, 0.5, 0.75, 1.0])


def test_group_extremes_match_ufunc_at():
    rng = np.random.default_rng(5)
    label = rng.integers(0, 50, 1000)
    lo_v, hi_v = rng.normal(size=1000), rng.normal(size=1000)
    low, high = group_extremes(label, lo_v, hi_v, 50)
    want_low, want_high = np.full(50, np.inf), np.full(50, -np.inf)
    np.minimum.at(want_low, label, lo_v)
    np.maximum.at(want_high, label, hi_v)
    np.testing.assert_array_equal(low, want_low)
    np.testing.assert_array_equal(high, want_high)


@pytest.mark.parametrize("scale", [1.0, 0.02])
def test_triangle_areas_and_centroids_of_a_right_triangle(scale):
    vertices = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]]) * scale
    faces = np.array([[0, 1, 2]])
    assert triangle_areas(vertices, faces)[0] == pytest.approx(6.0 * scale**2)
    np.testing.assert_allclose(triangle_centroids(vertices, faces)[0], np.array([1.0, 4 / 3, 0.0]) * scale)
