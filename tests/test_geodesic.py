"""integral_geodesic: Hilaga et al.'s mu, checked against analytic shapes."""

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from reebpose import shapes
from reebpose.config import GeodesicParams
from reebpose.core import Mesh
from reebpose.errors import InputError
from reebpose.geodesic import (
    farthest_point_distances,
    geodesic_graph,
    integral_geodesic,
    integral_geodesic_raw,
    voronoi_areas,
)
from reebpose.surface import extract_surface


@pytest.fixture(scope="module")
def tube():
    """A long thin capsule along x: mu is close to the 1-D integral of |x - s|, i.e. x^2."""
    return extract_surface(shapes.capsule(1.6, 0.05, 0.02))


@pytest.fixture(scope="module")
def sphere():
    return extract_surface(shapes.capsules([((0, 0, 0), (0, 0, 0))], 0.3, 0.02))


def test_mu_of_a_thin_tube_is_the_parabola(tube):
    mu = integral_geodesic(tube)
    x2 = tube.vertices[:, 0] ** 2
    reference = (x2 - x2.min()) / (x2.max() - x2.min())
    assert mu.min() == 0.0 and mu.max() == 1.0
    assert np.abs(mu - reference).max() < 0.05  # measured 0.028: the caps and the girth add a little
    assert np.abs(tube.vertices[np.argmin(mu), 0]) < 0.05  # the geodesic centre is the middle
    assert np.abs(tube.vertices[np.argmax(mu), 0]) > 0.8  # the tips are the ends


@pytest.mark.parametrize("kind, bound", [("edges", 0.19), ("diagonals", 0.095)])
def test_graph_distances_on_a_sphere_match_great_circles(sphere, kind, bound):
    p = sphere.vertices
    radius = np.linalg.norm(p, axis=1).mean()
    u = p / np.linalg.norm(p, axis=1)[:, None]
    sources = np.arange(0, len(p), 101)
    graph = dijkstra(geodesic_graph(sphere, kind), indices=sources)
    exact = radius * np.arccos(np.clip(u[sources] @ u.T, -1, 1))
    far = exact > 0.1
    rel = graph[far] / exact[far] - 1
    assert rel.mean() > -0.01  # graph paths are never much shorter than the surface's geodesics
    assert np.percentile(np.abs(rel), 95) < bound  # measured 0.168 (edges), 0.085 (diagonals) at 95 %: half


def test_base_point_cells_cover_the_surface(tube):
    bases, dist = farthest_point_distances(geodesic_graph(tube), 24)
    assert len(set(bases.tolist())) == 24
    assert np.allclose(dist[np.arange(24), bases], 0.0)
    cells = voronoi_areas(dist, tube.vertex_areas)
    assert cells.sum() == pytest.approx(tube.area)
    # well spread: no cell is more than a few times the mean
    assert cells.max() < 4 * cells.mean()


def test_few_base_points_agree_with_every_vertex(tube):
    full = integral_geodesic(tube, GeodesicParams(base_points=0))
    fast = integral_geodesic(tube)
    assert np.abs(full - fast).max() < 0.03


def test_raw_mu_scales_with_size_cubed_and_normalised_mu_does_not():
    small = extract_surface(shapes.capsule(0.5, 0.05, 0.01))
    big = Mesh(small.vertices * 2.0, small.faces)
    on_mesh = GeodesicParams(cluster_size=0.0)  # clusters have a size in metres, the mesh's own graph has none
    raw_small, raw_big = integral_geodesic_raw(small, on_mesh), integral_geodesic_raw(big, on_mesh)
    assert raw_big.max() / raw_small.max() == pytest.approx(8.0, rel=1e-6)  # area x distance
    assert np.allclose(integral_geodesic(small, on_mesh), integral_geodesic(big, on_mesh))


@pytest.mark.parametrize("size, bound", [(0.03, 0.045), (0.04, 0.07)])
def test_clustered_mu_stays_close_to_mu_on_the_mesh(tube, size, bound):
    exact = integral_geodesic(tube, GeodesicParams(cluster_size=0.0, base_points=0))
    clustered = integral_geodesic(tube, GeodesicParams(cluster_size=size))
    assert np.abs(clustered - exact).max() < bound  # measured 0.035 and 0.057, at the tips' caps


def test_disconnected_mesh_is_an_input_error():
    a = extract_surface(shapes.capsule(0.3, 0.05, 0.02))
    both = Mesh(np.r_[a.vertices, a.vertices + 1.0], np.r_[a.faces, a.faces + len(a.vertices)])
    with pytest.raises(InputError, match="not connected"):
        integral_geodesic(both)


def test_unknown_graph_is_an_input_error(tube):
    with pytest.raises(InputError, match="must be one of"):
        geodesic_graph(tube, "heat")
