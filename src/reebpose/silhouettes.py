"""Silhouettes from raw camera images: background subtraction against a clean plate.

Each pixel's colour ``I`` is compared with the background's ``B`` in a brightness /
chromaticity model (Horprasert, Harwood & Davis 1999): the brightness ratio
``a = I.B / B.B`` says how much lighter or darker the pixel is, the chromaticity
distortion ``|I - a B| / |B|`` how much its colour changed. A shadow darkens the
background without changing its colour (``shadow_low <= a < 1``, small distortion), so
it stays background; the person changes the colour, or the brightness beyond the
shadow range. Where the background is too dark for colour to mean anything, the
absolute difference decides. Then a morphological opening removes specks, a closing
fills cracks, and only large connected components are kept.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from .config import SilhouetteParams
from .errors import FormatError, InputError, MissingDependencyError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".mpg", ".mpeg")


def subtract_background(image: np.ndarray, background: np.ndarray, params: SilhouetteParams = SilhouetteParams()) -> np.ndarray:
    """The person's silhouette in ``image`` given the clean plate ``background``.

    Parameters
    ----------
    image, background : (H, W, 3) or (H, W) images of the same size; uint8, uint16, or float in [0, 1].

    Returns
    -------
    (H, W) bool mask, True = person.
    """
    img, bg = as_rgb(image), as_rgb(background)
    if img.shape != bg.shape:
        raise InputError(f"image is {img.shape[1]}x{img.shape[0]} but its background is {bg.shape[1]}x{bg.shape[0]} (width x height)")
    return clean_mask(foreground(img, bg, params), params)


def foreground(img: np.ndarray, bg: np.ndarray, params: SilhouetteParams = SilhouetteParams()) -> np.ndarray:
    """(H, W) bool: pixels that are not background or its shadow (before clean-up); images as ``as_rgb`` gives."""
    bb = np.einsum("ijk,ijk->ij", bg, bg)
    alpha = np.einsum("ijk,ijk->ij", img, bg) / np.maximum(bb, 1e-6)
    chroma = np.linalg.norm(img - alpha[..., None] * bg, axis=2) / np.maximum(np.sqrt(bb), 1e-6)
    person = (chroma > params.chroma_threshold) | (alpha < params.shadow_low) | (alpha > params.bright_high)
    dark = np.sqrt(bb / 3.0) < params.dark_level
    person[dark] = (np.abs(img - bg).mean(axis=2) > params.dark_threshold)[dark]
    return person


def clean_mask(mask: np.ndarray, params: SilhouetteParams = SilhouetteParams()) -> np.ndarray:
    """Opening, closing, large components only (and optionally hole filling)."""
    from scipy import ndimage

    out = np.asarray(mask, dtype=bool)
    if params.open_radius > 0:
        out = ndimage.binary_opening(out, _disc(params.open_radius))
    if params.close_radius > 0:  # pad so the closing does not erode a person touching the border
        r = params.close_radius
        out = ndimage.binary_closing(np.pad(out, r, mode="edge"), _disc(r))[r:-r, r:-r]
    labels, n = ndimage.label(out, structure=np.ones((3, 3)))
    if n > 1:
        sizes = np.bincount(labels.ravel())[1:]
        keep = np.flatnonzero(sizes >= params.min_component_share * sizes.max()) + 1
        out = np.isin(labels, keep)
    if params.fill_holes:
        out = ndimage.binary_fill_holes(out)
    return out


def as_rgb(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 in grey levels 0-255 from uint8, uint16, float [0, 1], grey or RGBA images."""
    a = np.asarray(image)
    if a.ndim == 2:
        a = a[..., None].repeat(3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise InputError(f"an image must be (H, W), (H, W, 3) or (H, W, 4), got shape {a.shape}")
    a = a[..., :3]
    if a.dtype == np.uint8:
        return a.astype(np.float32)
    if a.dtype == np.uint16:
        return a.astype(np.float32) / 257.0
    if a.dtype.kind == "f":
        return np.clip(a.astype(np.float32), 0.0, 1.0) * 255.0
    raise InputError(f"images must be uint8, uint16 or float in [0, 1], got {a.dtype}")


def median_background(frames: Sequence[np.ndarray]) -> np.ndarray:
    """A clean plate from frames of a moving person: the per-pixel median (the person rarely stays put)."""
    if len(frames) == 0:
        raise InputError("no frames to estimate a background from")
    return np.median(np.stack([as_rgb(f) for f in frames]), axis=0).astype(np.float32)


def frame_source(path: str | os.PathLike) -> list[Path] | Path:
    """A camera's frames: a folder of images (sorted by name) or one video file."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise FormatError(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        return files
    if path.suffix.lower() in VIDEO_SUFFIXES and path.is_file():
        return path
    raise FormatError(f"{path}: expected a folder of images or a video file ({', '.join(VIDEO_SUFFIXES)})")


def read_frames(source: list[Path] | Path) -> Iterator[np.ndarray]:
    """Yield the frames of ``frame_source(...)`` one at a time, as arrays."""
    if isinstance(source, list):
        for path in source:
            yield read_image(path)
        return
    try:
        import imageio.v3 as iio
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError("reading video files needs imageio and a video plugin: pip install 'reebpose[video]'") from exc
    try:
        yield from iio.imiter(source)
    except (ImportError, OSError, ValueError) as exc:  # no plugin for this container, or a damaged file
        raise MissingDependencyError(f"{source}: cannot decode this video ({exc}); pip install 'reebpose[video]' "
                                     "(imageio-ffmpeg), or extract the frames to a folder of images") from exc


def read_image(path: str | os.PathLike) -> np.ndarray:
    """(H, W, 3) uint8 (or uint16) array of an image file."""
    from PIL import Image

    from .io.common import reading

    path = Path(path)
    with reading(path, "an image (png, jpg, ...)"), Image.open(path) as img:
        if img.mode not in ("RGB", "I;16", "L"):
            img = img.convert("RGB")
        return np.asarray(img)


def _disc(radius: int) -> np.ndarray:
    y, x = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    return x * x + y * y <= radius * radius + radius  # + radius: a rounder small disc (r=1 gives the 3x3 cross+corners)
