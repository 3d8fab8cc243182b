"""Calibration check: does the visual hull explain every camera's silhouette? Which camera is off?

The hull's reprojection into a camera covers part of that camera's silhouette; the share
covered is the share of silhouette pixels the hull *explains*. With every camera well
calibrated, the hull explains (nearly) all of every silhouette. A camera whose pose is off
carves away what the other cameras see, so every camera loses share at once, and the ones
facing the same way as the bad one lose as much as it does: the share alone cannot name it.
So each camera is also left out in turn: the hull of the others is reprojected into the
others. Leaving out a good camera keeps the bad one in, and the others stay unexplained;
leaving out the bad one makes the rest agree again. The suspect is the camera whose
absence explains the other cameras best, clearly better than any other camera's absence.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .config import CalibCheckParams, HullParams
from .core import Camera, Cameras, Grid, Voxels
from .hull import carve, check_silhouettes


@dataclass(frozen=True)
class CalibrationReport:
    """Per-camera shares (in camera order) and the verdict."""

    names: tuple[str, ...]
    explained: np.ndarray  # (C,) share of each camera's silhouette pixels explained by the hull of all cameras
    explained_without: np.ndarray  # (C,) mean share of the OTHER cameras' silhouettes explained when this camera is left out
    suspect: str | None  # the camera whose calibration looks off, or None when all agree (or none stands out)
    message: str

    def table(self) -> str:
        rows = [f"{'camera':<16} {'explained':>9} {'others explained without it':>28}"]
        rows += [f"{n:<16} {e:9.3f} {w:28.3f}" for n, e, w in zip(self.names, self.explained, self.explained_without)]
        return "\n".join(rows + [self.message])


def check_calibration(cameras: Cameras, frames: Sequence[Sequence[np.ndarray]], grid: Grid,
                      params: CalibCheckParams = CalibCheckParams()) -> CalibrationReport:
    """Check ``cameras`` against the silhouettes of one or more frames (each: one mask per camera).

    ``grid`` is the capture volume; it is carved at ``params.voxel_size``.
    """
    frames = [check_silhouettes(cameras, masks) for masks in frames]
    coarse = coarse_grid(grid, params.voxel_size)
    n = len(cameras)
    explained = np.zeros((len(frames), n))
    without = np.zeros((len(frames), n))
    for f, masks in enumerate(frames):
        explained[f] = explained_shares(carve(cameras, masks, coarse, HullParams()), cameras, masks)
        for c in range(n):
            keep = [i for i in range(n) if i != c]
            others = Cameras(tuple(cameras[i] for i in keep))
            hull = carve(others, [masks[i] for i in keep], coarse, HullParams())
            without[f, c] = float(np.mean(explained_shares(hull, others, [masks[i] for i in keep])))
    return _verdict(tuple(cameras.names), explained.mean(axis=0), without.mean(axis=0), params)


def coarse_grid(grid: Grid, voxel_size: float) -> Grid:
    """The capture volume of ``grid`` on a grid of ``voxel_size`` metres."""
    return Grid.from_bounds(np.stack([grid.origin - grid.spacing / 2,
                                      grid.origin + grid.spacing * (np.array(grid.shape) - 0.5)]), voxel_size)


def explained_shares(voxels: Voxels, cameras: Cameras, masks: Sequence[np.ndarray], max_samples: int = 5) -> np.ndarray:
    """(C,) share of each silhouette's pixels covered by the reprojection of ``voxels`` (1 for an empty mask)."""
    points = surface_samples(voxels, cameras, max_samples)
    out = []
    for cam, mask in zip(cameras, masks):
        total = int(np.count_nonzero(mask))
        out.append(1.0 if total == 0 else np.count_nonzero(reproject(points, cam) & mask) / total)
    return np.array(out)


def surface_samples(voxels: Voxels, cameras: Cameras, max_samples: int = 5) -> np.ndarray:
    """(N, 3) points filling the surface voxels of ``voxels``, dense enough for every camera.

    Each surface voxel is sampled on a k x k x k sub-grid, k chosen so neighbouring samples
    land less than about one pixel apart at the nearest voxel of any camera (at most ``max_samples``).
    """
    from scipy import ndimage

    occ = voxels.occupancy
    centres = voxels.origin + voxels.spacing * np.argwhere(occ & ~ndimage.binary_erosion(occ))
    if len(centres) == 0:
        return centres
    footprint = 0.0
    for cam in cameras:
        depth = cam.to_camera(centres)[:, 2]
        if np.any(depth > 1e-9):
            footprint = max(footprint, voxels.spacing * max(cam.K[0, 0], cam.K[1, 1]) / depth[depth > 1e-9].min())
    k = int(min(max_samples, max(1, np.ceil(footprint / 0.8))))
    offsets = (np.indices((k, k, k)).reshape(3, -1).T + 0.5) / k - 0.5
    return (centres[:, None, :] + voxels.spacing * offsets[None]).reshape(-1, 3)


@dataclass(frozen=True)
class SightLine:
    """Cameras that look at the capture volume along (nearly) one line (``sight_lines``)."""

    cameras: tuple[str, ...]
    azimuth_deg: float | None  # the line's direction round the up axis, 0-180 deg; None: looking down or up at it


def sight_lines(cameras: Cameras, target: np.ndarray, up: np.ndarray | None = None,
                tolerance_deg: float = CalibCheckParams.sight_line_deg) -> list[SightLine]:
    """The cameras grouped by their line of sight through ``target`` (the capture volume's centre), in camera order.

    A silhouette bounds the person across its line of sight, so two cameras whose lines of sight point the same way
    round ``up``, from the same side or from opposite sides, see nearly the same or mirror-image outlines and carve
    little more than one of them (looking down on the person from either side changes little). Lines are compared by
    their direction round ``up`` (default: the axis of the camera centres' ring, their plane's normal; z for fewer than
    3 cameras), within ``tolerance_deg``; a camera looking more than 60 deg down or up from the ring's plane is
    compared by its full direction. A ring of 8 evenly spaced cameras has 4 lines, 4 of them spread round it only 2.
    Each camera joins the first group whose first camera's line is that close to its own.
    """
    target = np.asarray(target, dtype=float)
    centres = np.array([cam.centre for cam in cameras], dtype=float)
    if up is None:
        if len(centres) >= 3:
            spread = centres - centres.mean(axis=0)
            up = np.linalg.eigh(spread.T @ spread)[1][:, 0]  # the ring's axis: the least spread direction
        else:
            up = np.array([0.0, 0.0, 1.0])
    up = np.asarray(up, dtype=float) / max(float(np.linalg.norm(up)), 1e-12)
    u = np.cross(up, [1.0, 0, 0] if abs(up[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(up, u)
    cos_tol = np.cos(np.radians(tolerance_deg))
    groups: list[tuple[np.ndarray, float | None, list[str]]] = []
    for cam, centre in zip(cameras, centres):
        d = target - centre
        d = d / max(float(np.linalg.norm(d)), 1e-12)
        across = d - (d @ up) * up
        azimuth = None
        if np.linalg.norm(across) >= 0.5:  # within 60 deg of the ring's plane: its direction round up
            d = across / np.linalg.norm(across)
            azimuth = float(np.degrees(np.arctan2(d @ w, d @ u)) % 180.0)
        for line, _, names in groups:
            if abs(float(line @ d)) >= cos_tol:
                names.append(cam.name)
                break
        else:
            groups.append((d, azimuth, [cam.name]))
    return [SightLine(tuple(names), azimuth) for _, azimuth, names in groups]


def widest_gap(lines: Sequence[SightLine]) -> float:
    """The widest angle (deg) round the up axis between neighbouring lines of sight (180 with one line or none): the
    directions across which no camera bounds the person, where the hull keeps phantom volume."""
    azimuths = sorted(line.azimuth_deg for line in lines if line.azimuth_deg is not None)
    if len(azimuths) < 2:
        return 180.0
    return float(max(np.diff(azimuths + [azimuths[0] + 180.0])))


def layout_message(lines: Sequence[SightLine], params: CalibCheckParams = CalibCheckParams()) -> str:
    """One line on ``sight_lines``: how many distinct lines, which cameras share one, the widest gap between them, and a
    warning when that gap is over ``params.max_sight_gap_deg``."""
    count = sum(len(line.cameras) for line in lines)
    shared = [" + ".join(line.cameras) for line in lines if len(line.cameras) > 1]
    gap = widest_gap(lines)
    text = (f"{count} cameras on {len(lines)} distinct line{'s' if len(lines) != 1 else ''} of sight through the capture "
            f"volume's centre (within {params.sight_line_deg:g} deg round the up axis)")
    if shared:
        text += f"; sharing a line: {', '.join(shared)}"
    text += f"; widest gap between lines {gap:.0f} deg"
    if gap > params.max_sight_gap_deg:
        text += (f". Warning: across a gap over {params.max_sight_gap_deg:g} deg no camera bounds the person and the hull "
                 "keeps much phantom volume (4 cameras with a 90 deg gap fitted 47-53 mm off where 4 adjacent ones, "
                 "45 deg apart, fitted 40); move a camera into the gap, off another's line")
    return text


def camera_layout(cameras: Cameras, grid: Grid, up: np.ndarray | None = None, params: CalibCheckParams = CalibCheckParams(),
                  only_warning: bool = False) -> str:
    """``layout_message`` for ``cameras`` around the middle of the capture volume ``grid`` (``up``: the world's, if known);
    with ``only_warning``, "" unless the widest gap between the lines is over ``params.max_sight_gap_deg``."""
    middle = grid.origin + grid.spacing * (np.asarray(grid.shape, dtype=float) - 1) / 2
    lines = sight_lines(cameras, middle, up, params.sight_line_deg)
    if only_warning and widest_gap(lines) <= params.max_sight_gap_deg:
        return ""
    return layout_message(lines, params)


def reproject(points: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) bool: the pixels that ``points`` (e.g. ``surface_samples``) project into."""
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    uv, ahead = camera.project(points)
    col = np.floor(np.clip(uv[:, 0], -2, camera.width + 2) + 0.5).astype(np.int64)
    row = np.floor(np.clip(uv[:, 1], -2, camera.height + 2) + 0.5).astype(np.int64)
    ok = ahead & (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
    mask[row[ok], col[ok]] = True
    return mask


def _verdict(names, explained, without, params: CalibCheckParams) -> CalibrationReport:
    if explained.min() >= params.consistent_share:
        return CalibrationReport(names, explained, without, None,
                                 f"all cameras agree: the hull explains >= {explained.min():.3f} of every silhouette")
    order = np.argsort(without)[::-1]
    best, second = int(order[0]), int(order[1]) if len(order) > 1 else int(order[0])
    if len(order) > 1 and 1 - without[best] <= params.unexplained_ratio * (1 - without[second]):
        return CalibrationReport(names, explained, without, names[best],
                                 f"camera {names[best]!r} looks miscalibrated: without it the other cameras are explained "
                                 f"{without[best]:.3f}, without any other camera at most {without[second]:.3f}")
    return CalibrationReport(names, explained, without, None,
                             f"the cameras disagree (the hull explains only {explained.min():.3f} of camera "
                             f"{names[int(np.argmin(explained))]!r}), but no single camera stands out: check the "
                             "silhouettes, or several calibrations")
