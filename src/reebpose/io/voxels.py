"""Voxel grids: ``voxels/NNNNNN.npz``, bare ``.npy`` bool grids, and ``.binvox``.

The ``.npz`` keys are ``occupancy`` (X, Y, Z) bool, ``origin`` (3,) the world centre of
voxel [0, 0, 0], and ``spacing`` the voxel edge (``formats.md``). Voxel [i, j, k] has its
centre at ``origin + spacing * (i, j, k)``.

Every reader here is an *input* reader: a grid with no occupied voxel is an
``InputError`` ("no person found"), naming the file.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..core import Voxels
from ..errors import FormatError
from .atomic import atomic_write_bytes
from .common import reading

_NPZ_KEYS = ("occupancy", "origin", "spacing")
_MAX_VOXELS = 2**31  # refuse headers claiming grids larger than any capture volume (8 GB of bools)


def read_npz(path: str | os.PathLike) -> Voxels:
    """Read a voxel ``.npz``; corrupt or incomplete files raise ``FormatError`` naming the file."""
    path = Path(path)
    with reading(path, "voxel .npz (numpy savez with occupancy, origin, spacing)"):
        with open(path, "rb") as f:  # our own handle: np.load leaks its file when the archive is corrupt
            data = np.load(f, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise FormatError(f"{path}: expected a .npz archive with {list(_NPZ_KEYS)}, found a bare .npy array")
            missing = [k for k in _NPZ_KEYS if k not in data.files]
            if missing:
                raise FormatError(f"{path}: missing array(s) {missing}; found {sorted(data.files)}")
            arrays = {k: data[k] for k in _NPZ_KEYS}
        return Voxels(**arrays).require_nonempty(str(path))


def write_npz(voxels: Voxels, path: str | os.PathLike) -> Path:
    """Write a voxel ``.npz`` (compressed), atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, occupancy=voxels.occupancy, origin=voxels.origin, spacing=np.float64(voxels.spacing))
    return atomic_write_bytes(path, buf.getvalue())


def read_npy(path: str | os.PathLike, voxel_size: float | None, origin=(0.0, 0.0, 0.0)) -> Voxels:
    """Read a bare (X, Y, Z) bool ``.npy`` grid; it carries no geometry, so ``voxel_size`` is needed.

    Parameters
    ----------
    voxel_size : the voxel edge in metres (the CLI's ``--voxel-size``).
    origin : (3,) world centre of voxel [0, 0, 0], metres.
    """
    path = Path(path)
    if voxel_size is None:
        raise FormatError(f"{path}: a bare .npy grid has no voxel size: give one (--voxel-size)")
    with reading(path, "bool .npy grid (numpy save)"):
        with open(path, "rb") as f:
            occupancy = np.load(f, allow_pickle=False)
        if not isinstance(occupancy, np.ndarray):
            raise FormatError(f"{path}: expected a bare .npy array, found a .npz archive")
        return Voxels(occupancy, origin, voxel_size).require_nonempty(str(path))


def write_npy(voxels: Voxels, path: str | os.PathLike) -> Path:
    """Write the occupancy alone as a ``.npy`` (origin and spacing are not stored)."""
    buf = io.BytesIO()
    np.save(buf, voxels.occupancy)
    return atomic_write_bytes(path, buf.getvalue())


# --- binvox -----------------------------------------------------------------
# https://www.patrickmin.com/binvox/binvox.html: an ASCII header ("#binvox 1", "dim d w h",
# "translate tx ty tz", "scale s", "data"), then (value, count) byte pairs. The y index runs
# fastest, then z, then x. Voxel (i, j, k) has its centre at translate + scale * (ijk + 0.5) / d.
# binvox grids are cubic; for other shapes we write "dim X Y Z" and use d = max(X, Y, Z).


def read_binvox(path: str | os.PathLike) -> Voxels:
    """Read a ``.binvox`` file (version 1, or 2 where any non-zero value is occupied)."""
    path = Path(path)
    with reading(path, "binvox file"):
        raw = path.read_bytes()
        dims, translate, scale, start = _binvox_header(path, raw)
        pairs = np.frombuffer(raw, dtype=np.uint8, offset=start)
        if pairs.size % 2:
            raise FormatError(f"{path}: binvox data is truncated: an odd number ({pairs.size}) of run bytes")
        values, counts = pairs[0::2], pairs[1::2].astype(np.int64)
        n = int(np.prod(dims))
        if int(counts.sum()) != n:
            raise FormatError(f"{path}: binvox data holds {int(counts.sum())} voxels, but dim {' '.join(map(str, dims))} needs {n}")
        flat = np.repeat(values != 0, counts)
        occupancy = flat.reshape(dims[0], dims[2], dims[1]).transpose(0, 2, 1)
        spacing = scale / max(dims)
        return Voxels(occupancy, translate + spacing / 2, spacing).require_nonempty(str(path))


def _binvox_header(path: Path, raw: bytes) -> tuple[tuple[int, int, int], np.ndarray, float, int]:
    """Parse the ASCII header; returns dims, translate, scale and the offset of the data."""
    end = raw.find(b"\ndata\n")
    if not raw.startswith(b"#binvox") or end < 0:
        raise FormatError(f"{path}: not a binvox file: expected a '#binvox 1' header ending in a 'data' line")
    lines = raw[:end].decode("ascii").splitlines()
    version = lines[0].split()[1:] or ["?"]
    if version[0] not in ("1", "2"):
        raise FormatError(f"{path}: unknown binvox version: expected 1 or 2, found {version[0]!r}")
    fields = {line.split()[0]: line.split()[1:] for line in lines[1:] if line.split()}
    if "dim" not in fields or len(fields["dim"]) != 3:
        raise FormatError(f"{path}: binvox header needs a 'dim d w h' line, got {fields.get('dim')}")
    dims = tuple(int(d) for d in fields["dim"])
    if min(dims) <= 0 or np.prod(dims, dtype=float) > _MAX_VOXELS:
        raise FormatError(f"{path}: binvox dim must be 3 positive sizes of at most {_MAX_VOXELS} voxels in all, got {dims}")
    translate = np.array([float(t) for t in fields.get("translate", ["0", "0", "0"])])
    scale = float(fields.get("scale", ["1"])[0])
    if translate.shape != (3,) or not np.all(np.isfinite(translate)) or not (np.isfinite(scale) and scale > 0):
        raise FormatError(f"{path}: binvox 'translate' must be 3 finite numbers and 'scale' a positive number, got {fields.get('translate')} {scale}")
    return dims, translate, scale, end + len(b"\ndata\n")  # type: ignore[return-value]


def write_binvox(voxels: Voxels, path: str | os.PathLike) -> Path:
    """Write a ``.binvox`` (version 1) whose translate/scale reproduce ``origin``/``spacing``."""
    dims = voxels.shape
    scale = voxels.spacing * max(dims)
    tx, ty, tz = (float(v) for v in voxels.origin - voxels.spacing / 2)
    header = (
        "#binvox 1\n"
        f"dim {dims[0]} {dims[1]} {dims[2]}\n"
        f"translate {tx!r} {ty!r} {tz!r}\n"
        f"scale {float(scale)!r}\n"
        "data\n"
    )
    return atomic_write_bytes(path, header.encode("ascii") + _rle(voxels.occupancy.transpose(0, 2, 1).ravel()))


def _rle(flat: np.ndarray) -> bytes:
    """binvox run-length code: (value, count) byte pairs, runs cut at 255."""
    if flat.size == 0:
        return b""
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [flat.size]]))
    pieces = (lengths + 254) // 255
    values = np.repeat(flat[starts].astype(np.uint8), pieces)
    counts = np.full(int(pieces.sum()), 255, dtype=np.int64)
    last = np.cumsum(pieces) - 1
    counts[last] = lengths - 255 * (pieces - 1)
    return np.stack([values, counts.astype(np.uint8)], axis=1).tobytes()
