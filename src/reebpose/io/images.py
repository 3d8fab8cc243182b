"""Silhouette masks: ``silhouettes/CAM/NNNNNN.png``.

A pixel belongs to the person where its value is non-zero: 1-bit, 8/16-bit grey, or
RGB/RGBA with any channel non-zero (``formats.md``). Masks are written as 1-bit PNGs.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..errors import FormatError
from .atomic import atomic_write_bytes
from .common import reading


def read_mask(
    path: str | os.PathLike, width: int | None = None, height: int | None = None, camera: str = ""
) -> np.ndarray:
    """Read a silhouette image as an (H, W) bool mask, True = person.

    Parameters
    ----------
    width, height : the size the image must have (its camera's), checked before decoding.
    camera : the camera's name, for the error message when the size differs.
    """
    from PIL import Image

    path = Path(path)
    with reading(path, "PNG silhouette image"), Image.open(path) as img:
        if width is not None and height is not None and img.size != (width, height):
            of = f" of camera {camera!r}" if camera else ""
            raise FormatError(
                f"{path}: silhouette is {img.size[0]}x{img.size[1]} pixels, but the image{of} "
                f"must be {width}x{height} (width x height, from cameras.json)"
            )
        img.load()
        if img.mode == "P":
            img = img.convert("RGBA" if "transparency" in img.info else "RGB")
        pixels = np.asarray(img)
        mask = pixels.any(axis=2) if pixels.ndim == 3 else pixels != 0
        return np.ascontiguousarray(mask)


def write_mask(mask: np.ndarray, path: str | os.PathLike) -> Path:
    """Write an (H, W) mask (non-zero = person) as a 1-bit PNG, atomically."""
    from PIL import Image

    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.size == 0:
        raise FormatError(f"{path}: a silhouette mask must be a non-empty 2-D array, got {mask.dtype} {mask.shape}")
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(mask != 0)).save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())
