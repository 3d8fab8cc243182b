"""The surface cut into mu bands: the pieces from which the Reeb graph's regions are made.

mu is linear inside each triangle, so the part of a triangle whose mu lies
in one range [bounds[l], bounds[l + 1]) is one convex piece. Two pieces of one
range touch when their triangles share an edge whose mu passes through the
range; a connected set of pieces is a region. Working with pieces rather than
with the vertices' own ranges keeps a band connected where it is narrower
than a mesh edge (at 2 cm cells and 32 ranges a band is 1-2 edges wide), and
never loses a band that no vertex falls in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import Mesh
from .halfedges import interior_edges, vertex_faces
from .mesh_kernels import cut_pieces, same_range_pairs, triangle_centroids


@dataclass(frozen=True, eq=False)
class Bands:
    """Triangle pieces, one per (face, mu range) the face's mu passes through."""

    level: np.ndarray  # (P,) int range index l, the piece's mu lies in [bounds[l], bounds[l + 1])
    face: np.ndarray  # (P,) int the triangle it is cut from
    area: np.ndarray  # (P,) m^2, the face's area shared by the length of mu range inside the piece
    centroid: np.ndarray  # (P, 3) metres, the face's centroid
    mu: np.ndarray  # (P,) the middle of the face's mu interval inside the range
    top: np.ndarray  # (P,) the largest mu inside the piece
    bottom: np.ndarray  # (P,) the smallest mu inside the piece
    same: np.ndarray  # (S, 2) pieces of one range that touch across a mesh edge
    step: np.ndarray  # (T, 2) pieces of one face in consecutive ranges (they touch along a level line)
    vertex_piece: np.ndarray  # (V,) a piece holding each vertex (all of a vertex's pieces join one region)


def level_bounds(levels: int, root_range: float = 0.0) -> np.ndarray:
    """Range boundaries over [0, 1]: a first range [0, root_range), then ``levels`` equal ones.

    ``root_range`` = 0 gives ``levels`` equal ranges. Either way, halving ``levels``
    merges the upper ranges pairwise: the aMRG parent resolution.
    """
    if root_range <= 0:
        return np.linspace(0.0, 1.0, levels + 1)
    return np.r_[0.0, np.linspace(root_range, 1.0, levels + 1)]


def cut_bands(mesh: Mesh, mu: np.ndarray, bounds: np.ndarray) -> Bands:
    """Cut ``mesh`` into pieces by the ranges [bounds[l], bounds[l + 1]) of ``mu`` (V,) in [0, 1]."""
    levels = len(bounds) - 1
    vlevel = np.clip(np.searchsorted(bounds, mu, side="right") - 1, 0, levels - 1)
    start, flo, level, face, share, lo_mu, hi_mu = cut_pieces(mesh.faces, mu, vlevel, bounds)
    first = np.flatnonzero(face[1:] == face[:-1])
    vertex_face = vertex_faces(mesh)
    a, b, f, g = interior_edges(mesh)
    return Bands(level=level, face=face, area=mesh.face_areas[face] * share, centroid=face_centroids(mesh)[face],
                 mu=(lo_mu + hi_mu) / 2, top=hi_mu, bottom=lo_mu, same=same_range_pairs(vlevel, start, flo, a, b, f, g),
                 step=np.stack([first, first + 1], axis=1), vertex_piece=start[vertex_face] + vlevel - flo[vertex_face])


def face_centroids(mesh: Mesh) -> np.ndarray:
    """(F, 3) triangle centroids, metres, computed once per mesh."""
    cached = mesh.__dict__.get("_face_centroids")  # Mesh is frozen; its cached properties live in __dict__ too
    if cached is None:
        cached = triangle_centroids(mesh.vertices, mesh.faces)
        mesh.__dict__["_face_centroids"] = cached
    return cached
