"""Mesh -> the normalised integral geodesic mu (paper eq. 1; Hilaga et al. 2001).

mu(v) = integral over p in S of g(v, p) dS, with g the geodesic distance.
As Hilaga et al. do it, the integral is a sum over well-spread base points
b_i, each weighted by the area s_i of the surface it stands for (its
geodesic Voronoi cell): mu(v) = sum_i s_i g(v, b_i). The base points are
chosen by geodesic farthest-point sampling, so each Dijkstra run both places
the next base point and gives one row of distances; nothing is computed twice.

Geodesic distances are shortest paths on the mesh's edge graph augmented
with the diagonal of every pair of adjacent triangles ("quad diagonals"):
against exact geodesics the plain edge graph runs 9 % long on average, the
augmented one 1.3 %; mu's error against the exact all-pairs mu drops from
0.065 to 0.022 (max) for twice the cost, as good as the heat method at a
tenth of its cost (``reebpose.bench_reeb.mu_accuracy``, README). By default
the graph is built on 3.5 cm vertex clusters (``GeodesicParams.cluster_size``)
and mu is spread back to the vertices: 3x faster, max error 0.04.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .config import GeodesicParams
from .core import Mesh
from .errors import InputError
from .halfedges import mesh_half_edges, mesh_twins
from .mesh_kernels import farthest_point_dijkstra, length_graph, patch_labels, spread_to_vertices

#: The graphs ``GeodesicParams.graph`` may name.
GRAPHS: tuple[str, ...] = ("edges", "diagonals")


def integral_geodesic(mesh: Mesh, params: GeodesicParams = GeodesicParams()) -> np.ndarray:
    """Normalised integral geodesic mu (paper eq. 1; Hilaga et al. 2001).

    Parameters
    ----------
    mesh : one connected surface, metres (``surface.extract_surface``).
    params : base-point count and the distance graph.

    Returns
    -------
    mu : (V,) float in [0, 1]; 0 at the body's geodesic centre, 1 at the farthest tip.
    """
    raw = integral_geodesic_raw(mesh, params)
    return normalise(raw)


def integral_geodesic_raw(mesh: Mesh, params: GeodesicParams = GeodesicParams()) -> np.ndarray:
    """(V,) the unnormalised sum_i s_i g(v, b_i), in m^3 (area times distance)."""
    if len(mesh.faces) == 0:
        raise InputError("integral_geodesic: the mesh has no faces")
    if params.cluster_size > 0:
        label, points, areas, graph = cluster_graph(mesh, params.cluster_size, params.graph)
    else:
        label, points, areas, graph = None, mesh.vertices, mesh.vertex_areas, geodesic_graph(mesh, params.graph)
    count = len(points) if params.base_points <= 0 else params.base_points
    _, dist = farthest_point_distances(graph, count)
    if not np.all(np.isfinite(dist)):
        raise InputError("integral_geodesic: the mesh is not connected; pass it through surface.largest_component")
    mu = voronoi_areas(dist, areas) @ dist
    return mu if label is None else _interpolate(mesh, label, points, mu, params.cluster_size)


def cluster_graph(mesh: Mesh, size: float, kind: str = "diagonals") -> tuple[np.ndarray, np.ndarray, np.ndarray, csr_matrix]:
    """Vertex clustering: the mesh's connected patches inside each cube of side ``size`` (metres).

    Splitting a cube's vertices by connectivity keeps two surfaces that pass
    through one cube (two legs a few cm apart) apart.

    Returns
    -------
    label : (V,) cluster of each vertex.  points : (C, 3) area-weighted centroids, metres.
    areas : (C,) surface area of each cluster, m^2.
    graph : (C, C) centroid distances of clusters joined by a pair of the vertex graph ``kind``.
    """
    v = mesh.vertices
    cell = np.floor((v - v.min(axis=0)) / size).astype(np.int64)
    dims = cell.max(axis=0) + 1
    cell_id = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    src, dst, _ = mesh_half_edges(mesh)
    count, label = patch_labels(cell_id, src, dst)
    w = mesh.vertex_areas
    areas = np.bincount(label, weights=w, minlength=count)
    points = np.stack([np.bincount(label, weights=w * v[:, k], minlength=count) for k in range(3)], axis=1)
    points /= np.maximum(areas, 1e-300)[:, None]
    a, b = _graph_pairs(mesh, kind)
    return label, points, areas, _length_graph(points, a, b, label)


def _interpolate(mesh: Mesh, label: np.ndarray, points: np.ndarray, values: np.ndarray, size: float) -> np.ndarray:
    """(V,) cluster values spread back to the vertices: inverse-square-distance mean over the clusters of each 1-ring."""
    src, dst, _ = mesh_half_edges(mesh)
    return spread_to_vertices(mesh.vertices, src, dst, label, points, values, (0.25 * size) ** 2)


def normalise(mu: np.ndarray) -> np.ndarray:
    """Scale to [0, 1] (Hilaga et al.: scale independence); a constant mu becomes all zeros."""
    lo, hi = float(mu.min()), float(mu.max())
    return (mu - lo) / (hi - lo) if hi > lo else np.zeros_like(mu)


def geodesic_graph(mesh: Mesh, kind: str = "diagonals") -> csr_matrix:
    """(V, V) sparse directed graph of Euclidean edge lengths (metres), symmetric.

    ``kind`` = "edges": the triangle edges; "diagonals": plus, for each edge, the
    segment joining the two vertices opposite it (the diagonal of the two triangles' quad).
    """
    src, dst = _graph_pairs(mesh, kind)
    return _length_graph(mesh.vertices, src, dst, np.arange(len(mesh.vertices)))


def _graph_pairs(mesh: Mesh, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """The directed vertex pairs of the graph ``kind`` (each pair once per direction on a closed mesh)."""
    if kind not in GRAPHS:
        raise InputError(f"geodesic graph must be one of {list(GRAPHS)}, got {kind!r}")
    src, dst, opposite = mesh_half_edges(mesh)
    if kind == "diagonals":
        twin = mesh_twins(mesh)
        ok = twin >= 0
        src, dst = np.concatenate([src, opposite[ok]]), np.concatenate([dst, opposite[twin[ok]]])
    return src, dst


def _length_graph(points: np.ndarray, src: np.ndarray, dst: np.ndarray, node: np.ndarray) -> csr_matrix:
    """(n, n) graph of Euclidean lengths between ``points`` (n, 3) joined by pairs node[src] - node[dst]; each arc once."""
    indptr, indices, lengths = length_graph(points, src, dst, node)
    return csr_matrix((lengths, indices, indptr), shape=(len(points),) * 2)


def farthest_point_distances(graph: csr_matrix, count: int, start: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic farthest-point sampling of ``count`` base points.

    Returns
    -------
    bases : (K,) vertex indices, K = min(count, V).
    dist : (K, V) graph distances from each base point, metres.
    """
    n = graph.shape[0]
    k = min(int(count), n)
    if k == n:
        return np.arange(n), dijkstra(graph, directed=True)
    return farthest_point_dijkstra(graph.indptr.astype(np.int64), graph.indices.astype(np.int64),
                                   graph.data.astype(np.float64), k, int(start))


def voronoi_areas(dist: np.ndarray, vertex_areas: np.ndarray) -> np.ndarray:
    """(K,) the area (m^2) of each base point's geodesic Voronoi cell: Hilaga's s_i."""
    owner = np.argmin(dist, axis=0)
    return np.bincount(owner, weights=vertex_areas, minlength=dist.shape[0])
