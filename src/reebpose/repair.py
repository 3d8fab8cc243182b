"""Silhouette repair before carving: holes punched into a silhouette closed, small holes filled.

One camera's hole carves a tunnel through the whole visual hull, and a hole on a thin
limb's edge a notch that can sever the limb (``degrade --noise``: at 5 % the strict hull
lost a third of the body). ``repair_silhouette`` undoes both without knowing the noise
level: a morphological closing with a small disc bridges gaps narrower than the disc, and
enclosed holes that are small next to the silhouette are filled. A real gap (between an
arm and the body) is either wider than the disc and larger than the share, or one that
the other cameras carve anyway.

The closing is computed exactly as ``scipy.ndimage.binary_closing`` with the disc
``x^2 + y^2 <= r^2 + r``, but the disc is taken apart into r + 1 rectangles, each done
with separable 1-D max / min filters: 9 ms instead of 16 ms for a 640 x 480 mask at r = 3.
"""

from __future__ import annotations

import numpy as np


def disc_rectangles(radius: int) -> list[tuple[int, int]]:
    """Half-sizes ``(rows, cols)`` of rectangles whose union is the disc ``y^2 + x^2 <= r^2 + r``.

    Row offset ``y`` of the disc spans columns ``|x| <= floor(sqrt(r^2 + r - y^2))``; a
    rectangle ``[-y, y] x [-w(y), w(y)]`` per distinct width ``w`` covers them all.
    """
    r = int(radius)
    widths = [int(np.floor(np.sqrt(r * r + r - y * y) + 1e-9)) for y in range(r + 1)]
    return [(y, w) for y, w in enumerate(widths) if y == r or widths[y + 1] < w]


def close_mask(mask: np.ndarray, radius: int) -> np.ndarray:
    """(H, W) bool: ``mask`` closed (dilated, then eroded) with the disc of ``radius`` pixels.

    The mask is padded by ``radius`` with its edge values first, so a person touching the
    image border is not eroded there (as ``silhouettes.clean_mask``); unchanged when 0.
    """
    from scipy import ndimage

    out = np.asarray(mask, dtype=bool)
    r = int(radius)
    if r <= 0:
        return out.copy()
    padded = np.pad(out, r, mode="edge").view(np.uint8)
    rects = disc_rectangles(r)
    grown = np.zeros_like(padded)
    for dy, dx in rects:
        rows = ndimage.maximum_filter1d(padded, 2 * dx + 1, axis=1, mode="constant", cval=0)
        grown |= ndimage.maximum_filter1d(rows, 2 * dy + 1, axis=0, mode="constant", cval=0)
    shrunk = np.ones_like(padded)
    for dy, dx in rects:
        rows = ndimage.minimum_filter1d(grown, 2 * dx + 1, axis=1, mode="constant", cval=0)
        shrunk &= ndimage.minimum_filter1d(rows, 2 * dy + 1, axis=0, mode="constant", cval=0)
    return shrunk[r:-r, r:-r].astype(bool)


def fill_small_holes(mask: np.ndarray, share: float) -> np.ndarray:
    """``mask`` with its enclosed background holes (4-connected, not touching the image border)
    of at most ``share`` times the mask's area filled; unchanged when ``share`` is 0."""
    out = np.asarray(mask, dtype=bool)
    if share <= 0 or not out.any():
        return out.copy()
    from scipy import ndimage

    labels, n = ndimage.label(~out)
    small = np.bincount(labels.ravel(), minlength=n + 1) <= share * np.count_nonzero(out)
    small[0] = False
    small[np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))] = False
    return out | small[labels]


def noise_evidence(mask: np.ndarray, enough: int | None = None) -> int:
    """How noisy ``mask`` looks: its isolated foreground pixels (no foreground among the 8
    neighbours: speckle) plus its enclosed holes of 3 pixels to 0.5 % of its area.

    A clean render has at most 5 (measured on 912 masks of 20 synthetic sequences);
    ``degrade --noise`` gives about 10 at 0.001, >= 44 at 0.005 and ~500 at 0.05. When the
    specks alone reach ``enough`` the holes are not counted (the costly part). Works on the
    foreground's bounding box: 0.45 ms for a clean 640 x 480 mask.
    """
    m = np.asarray(mask, dtype=bool)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if len(rows) == 0:
        return 0
    box = np.pad(m[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1], 1)  # every pixel on, and every enclosed hole
    flat, width = box.ravel(), box.shape[1]
    on = np.flatnonzero(flat)  # no pixel of the pad is on, so every neighbour index is valid
    lonely = np.ones(len(on), dtype=bool)
    for step in (1, width - 1, width, width + 1):
        lonely &= ~flat[on - step] & ~flat[on + step]
    specks = int(np.count_nonzero(lonely))
    if enough is not None and specks >= enough:
        return specks
    from scipy import ndimage

    labels, n = ndimage.label(~box)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    sizes[labels[0, 0] - 1] = 0  # the background around the person
    return specks + int(np.count_nonzero((sizes >= 3) & (sizes <= 0.005 * len(on))))


def repair_silhouette(mask: np.ndarray, close_radius: int = 0, hole_share: float = 0.0) -> np.ndarray:
    """(H, W) bool: ``mask`` closed with a disc of ``close_radius`` pixels (``close_mask``), then
    with its enclosed holes of at most ``hole_share`` of its area filled (``fill_small_holes``).

    A hole of radius r needs ``close_radius`` > r (a disc fits its own hole); on an edge
    the closing leaves the rim a disc from outside still reaches (a notch gets shallower,
    a cut limb is joined again). Both 0: the mask unchanged.
    """
    return fill_small_holes(close_mask(mask, close_radius), hole_share)
