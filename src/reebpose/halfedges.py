"""Half-edge helpers shared by the mesh steps (geodesic graph, Reeb-graph bands).

Half-edge ``3 * f + k`` of face ``f`` runs from corner ``k`` to corner ``k + 1``;
its opposite vertex is corner ``k + 2``.
"""

from __future__ import annotations

import numpy as np

from .core import Mesh
from .mesh_kernels import half_edge_twins


def half_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3F,) start, end and opposite vertex of every half-edge."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    return faces.ravel(), np.roll(faces, -1, axis=1).ravel(), np.roll(faces, -2, axis=1).ravel()


def mesh_half_edges(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`half_edges` of a mesh, computed once per mesh (several mesh steps walk them)."""
    cached = mesh.__dict__.get("_half_edges")  # Mesh is frozen; its cached properties live in __dict__ too
    if cached is None:
        cached = half_edges(mesh.faces)
        mesh.__dict__["_half_edges"] = cached
    return cached


def mesh_twins(mesh: Mesh) -> np.ndarray:
    """:func:`twins` of a mesh's half-edges, computed once per mesh (both mesh steps need them)."""
    cached = mesh.__dict__.get("_half_edge_twins")  # Mesh is frozen; its cached properties live in __dict__ too
    if cached is None:
        src, dst, _ = mesh_half_edges(mesh)
        cached = twins(src, dst, len(mesh.vertices))
        mesh.__dict__["_half_edge_twins"] = cached
    return cached


def interior_edges(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each interior edge once: its two end vertices and its two faces ((E,) each), computed once per mesh."""
    cached = mesh.__dict__.get("_interior_edges")
    if cached is None:
        src, dst, _ = mesh_half_edges(mesh)
        twin = mesh_twins(mesh)
        h = np.flatnonzero(twin > np.arange(len(twin)))
        cached = (src[h], dst[h], h // 3, twin[h] // 3)
        mesh.__dict__["_interior_edges"] = cached
    return cached


def vertex_faces(mesh: Mesh) -> np.ndarray:
    """(V,) one face around each vertex, computed once per mesh."""
    cached = mesh.__dict__.get("_vertex_face")
    if cached is None:
        cached = np.zeros(len(mesh.vertices), dtype=np.int64)
        cached[mesh.faces.ravel()] = np.repeat(np.arange(len(mesh.faces)), 3)
        mesh.__dict__["_vertex_face"] = cached
    return cached


def twins(src: np.ndarray, dst: np.ndarray, n: int) -> np.ndarray:
    """(3F,) for each half-edge src->dst, the half-edge dst->src of the face across (-1 if none).

    An edge shared by more than two faces (marching cubes pinches two parts that
    touch along one voxel edge) gets no twin: the surface is not joined across it.
    """
    return half_edge_twins(np.ascontiguousarray(src, dtype=np.int64), np.ascontiguousarray(dst, dtype=np.int64), int(n))
