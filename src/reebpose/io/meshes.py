"""Triangle meshes: ``.ply``, ``.obj``, ``.off``, ``.stl`` (through trimesh).

Vertices are read as they are stored (no merging or reordering), except STL, which stores
each triangle's corners separately: those are merged so the mesh is indexed.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ..core import Mesh, Voxels
from ..errors import FormatError
from .atomic import atomic_write_bytes
from .common import reading

MESH_SUFFIXES = (".ply", ".obj", ".off", ".stl")


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise FormatError(f"{path}: unknown mesh format {path.suffix!r}; expected one of {list(MESH_SUFFIXES)}")
    return suffix


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read a triangle mesh (world coordinates, metres); a file without triangles is an error."""
    import trimesh

    path = Path(path)
    suffix = _suffix(path)
    with reading(path, f"{suffix[1:].upper()} triangle mesh"):
        with open(path, "rb") as f, warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # trimesh casting garbage numbers; checked below
            tm = trimesh.load(f, file_type=suffix[1:], force="mesh", process=False)
            if not isinstance(tm, trimesh.Trimesh) or len(tm.faces) == 0:
                raise FormatError(f"{path}: expected a triangle mesh, found no triangles")
            if suffix == ".stl" and np.all(np.isfinite(tm.vertices)):
                tm.merge_vertices()
        return Mesh(np.asarray(tm.vertices, dtype=float), np.asarray(tm.faces, dtype=np.int64))


def write_mesh(mesh: Mesh, path: str | os.PathLike) -> Path:
    """Write a mesh in the format of ``path``'s suffix, atomically (binary PLY and OBJ/OFF keep full precision; STL is float32)."""
    import trimesh

    path = Path(path)
    suffix = _suffix(path)
    if suffix == ".ply":
        return atomic_write_bytes(path, _ply_bytes(mesh))
    tm = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=False)
    options = {"digits": 17} if suffix in (".obj", ".off") else {}
    data = tm.export(file_type=suffix[1:], **options)
    return atomic_write_bytes(path, data if isinstance(data, bytes) else data.encode("utf-8"))


def _ply_bytes(mesh: Mesh) -> bytes:
    """Binary PLY with double vertices (trimesh's exporter rounds them to float32)."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment reebpose\n"
        f"element vertex {len(mesh.vertices)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    faces = np.zeros(len(mesh.faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"], faces["v"] = 3, mesh.faces
    return header.encode("ascii") + np.asarray(mesh.vertices, dtype="<f8").tobytes() + faces.tobytes()


def read_mesh_voxels(path: str | os.PathLike, voxel_size: float | None, grid=None) -> tuple[Mesh, Voxels]:
    """A mesh file as an input frame: the mesh, and its voxels at ``voxel_size`` (or on ``grid``).

    An empty result (a mesh smaller than a voxel, or outside ``grid``) is an ``InputError`` naming the file.
    """
    from ..voxelize import voxelize_mesh

    path = Path(path)
    if voxel_size is None:
        raise FormatError(f"{path}: a mesh input is voxelised at a voxel size: give one (--voxel-size)")
    mesh = read_mesh(path)
    with reading(path, "mesh"):
        return mesh, voxelize_mesh(mesh, voxel_size, grid).require_nonempty()
