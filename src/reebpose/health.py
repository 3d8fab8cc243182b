"""Before the fit: which connected part of the voxels is the person, and is the frame healthy?

A visual hull of a real studio holds more than one person-shaped part: carving specks,
a prop, a second person, the phantom volumes few cameras leave. Each face-connected part
(as ``surface`` counts them) is measured (volume, height) and called *plausible* when both
are in a person's range (``HealthParams``). One person is estimated per frame: the only
plausible part, or among several the one nearest the centre of the capture volume (a studio
is aimed at its performer), or with none the largest part (the frame is then flagged).
Small implausible parts next to the chosen one stay with it (a hand cut off by a hole).

The health record, per frame, compares the chosen part's volume with the body's expected
volume (``BMI x height^2 / density``), counts the parts, and for silhouette input says how
much of each camera's silhouette the hull of all cameras leaves unexplained; when some
camera is clearly unexplained, ``calibcheck``'s leave-one-out names the suspect camera.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .body import voxel_extent
from .config import CalibCheckParams, HealthParams
from .core import Cameras, Grid, Voxels
from .errors import InputError


@dataclass(frozen=True)
class Part:
    """One face-connected part of the voxels."""

    label: int  # its label in ``ndimage.label``'s array
    volume: float  # m^3
    height: float  # m, along up (or the part's long axis)
    centre: np.ndarray  # (3,) m, mean of its voxel centres
    lo: np.ndarray  # (3,) int, first voxel index of its box
    hi: np.ndarray  # (3,) int, one past its last
    plausible: bool
    why: str  # why it is or is not a person

    def record(self) -> dict:
        return {"volume_l": round(self.volume * 1e3, 2), "height_m": round(self.height, 3),
                "centre": [round(float(c), 3) for c in self.centre], "plausible": self.plausible, "why": self.why}


def measure_parts(voxels: Voxels, params: HealthParams = HealthParams(),
                  up: np.ndarray | None = None) -> tuple[np.ndarray, list[Part], int]:
    """Label the face-connected parts; measure those of at least ``min_part_share`` of the voxels.

    Returns
    -------
    labels : (X, Y, Z) int, 0 = empty.
    parts : the measured parts, largest first.
    count : how many parts there are in all (specks included).
    """
    labels, count = ndimage.label(voxels.occupancy)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    boxes = ndimage.find_objects(labels)
    big = [k + 1 for k in np.argsort(sizes[1:])[::-1] if sizes[k + 1] >= params.min_part_share * sizes[1:].sum()]
    parts = []
    for lab in big:
        box = boxes[lab - 1]
        idx = np.argwhere(labels[box] == lab) + [s.start for s in box]
        points = voxels.origin + voxels.spacing * idx
        volume, height = float(sizes[lab] * voxels.spacing**3), voxel_extent(points, up)
        ok, why = _plausible(volume, height, params)
        parts.append(Part(int(lab), volume, height, points.mean(axis=0), np.array([s.start for s in box]),
                          np.array([s.stop for s in box]), ok, why))
    return labels, parts, int(count)


def _plausible(volume: float, height: float, p: HealthParams) -> tuple[bool, str]:
    litres = f"{volume * 1e3:.1f} L"
    if volume < p.min_volume:
        return False, f"{litres} is less than a person ({p.min_volume * 1e3:.0f} L)"
    if volume > p.max_volume:
        return False, f"{litres} is more than one person ({p.max_volume * 1e3:.0f} L)"
    if height < p.min_height:
        return False, f"{height:.2f} m tall is shorter than a person ({p.min_height:.2f} m)"
    if height > p.max_height:
        return False, f"{height:.2f} m tall is taller than a person ({p.max_height:.2f} m)"
    return True, f"{litres}, {height:.2f} m tall: person-sized"


def select_person(voxels: Voxels, params: HealthParams = HealthParams(), centre: np.ndarray | None = None,
                  up: np.ndarray | None = None) -> tuple[Voxels, dict]:
    """The voxels of the one person to estimate, and the record of the choice.

    Parameters
    ----------
    voxels : the frame's voxels (non-empty).
    centre : (3,) the capture volume's centre; among several plausible parts the one
        horizontally nearest to it is chosen (None: the largest).
    up : world up, for the parts' heights and horizontal distances.

    Returns
    -------
    Voxels of the chosen part and the implausible parts within ``attach_distance`` of its box,
    cropped to them; and ``{"parts": n, "measured": [...], "chosen": k, "why": str}``.
    """
    labels, parts, count = measure_parts(voxels, params, up)
    check_units(parts, params)
    chosen, why = _choose(parts, centre, up)
    pick = parts[chosen]
    margin = int(np.ceil(params.attach_distance / voxels.spacing))
    keep = [pick] + [p for p in parts if not p.plausible and p is not pick
                     and np.all(p.lo <= pick.hi + margin) and np.all(p.hi >= pick.lo - margin)]
    lo = np.min([p.lo for p in keep], axis=0)
    hi = np.max([p.hi for p in keep], axis=0)
    lo, hi = np.maximum(lo - 1, 0), np.minimum(hi + 1, voxels.shape)
    block = tuple(slice(a, b) for a, b in zip(lo, hi))
    occ = np.isin(labels[block], [p.label for p in keep])
    record = {"parts": count, "measured": [p.record() for p in parts], "chosen": chosen,
              "kept_with_it": len(keep) - 1, "why": why}
    return Voxels(occ, voxels.origin + voxels.spacing * lo, voxels.spacing), record


def check_units(parts: Sequence[Part], params: HealthParams = HealthParams()) -> None:
    """An ``InputError`` when no part is person-sized and the largest is ``params.units_factor`` times too tall or too
    short for one: the voxels are not in metres (a scanner's millimetres), and every joint would be nonsense."""
    if not parts or any(p.plausible for p in parts):
        return
    height, k = parts[0].height, params.units_factor
    if params.min_height / k <= height <= params.max_height * k:
        return
    guess = next((f"to be in {name} (x {scale:g} gives metres)" for name, scale in (("millimetres", 1e-3), ("centimetres", 1e-2))
                  if params.min_height <= height * scale <= params.max_height), "not to be in metres")
    raise InputError(f"the largest part of the voxels is {height:.4g} m tall ({parts[0].volume * 1e3:.4g} L), no person in "
                     f"metres: world units are metres, and these look {guess}. Scale the input (its voxel spacing, "
                     f"origin or mesh vertices) to metres")


def _choose(parts: Sequence[Part], centre: np.ndarray | None, up: np.ndarray | None) -> tuple[int, str]:
    plausible = [i for i, p in enumerate(parts) if p.plausible]
    if not plausible:
        return 0, f"no part looks like a person; the largest ({parts[0].why}) was kept"
    if len(plausible) == 1:
        return plausible[0], f"the only person-sized part ({parts[plausible[0]].why})"
    if centre is None:
        return plausible[0], f"{len(plausible)} person-sized parts; the largest was chosen (no capture volume to centre on)"
    dist = [_horizontal(parts[i].centre - centre, up) for i in plausible]
    best = int(np.argmin(dist))
    others = ", ".join(f"{d:.2f}" for j, d in enumerate(dist) if j != best)
    return plausible[best], (f"{len(plausible)} person-sized parts: chose the one nearest the capture volume's centre "
                             f"({dist[best]:.2f} m; the others at {others} m); only one person is estimated")


def _horizontal(v: np.ndarray, up: np.ndarray | None) -> float:
    u = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float) / np.linalg.norm(up)
    return float(np.linalg.norm(v - np.dot(v, u) * u))


def expected_volume(height: float, params: HealthParams = HealthParams()) -> float:
    """m^3: an average body of ``height`` metres (``BMI x height^2 / density``)."""
    return params.body_mass_index * height**2 / params.body_density


def volume_check(voxels: Voxels, height: float, params: HealthParams = HealthParams()) -> dict:
    """The chosen voxels' volume against the expected body volume, with a warning when far off."""
    expected = expected_volume(height, params)
    ratio = voxels.count * voxels.spacing**3 / expected
    out = {"volume_l": round(voxels.count * voxels.spacing**3 * 1e3, 2), "expected_volume_l": round(expected * 1e3, 2),
           "volume_ratio": round(ratio, 3)}
    if ratio < params.volume_low:
        out["warning"] = f"the hull holds {ratio:.2f} of the expected body volume: parts carved away (holes, a bad camera?)"
    elif ratio > params.volume_high:
        out["warning"] = f"the hull holds {ratio:.2f}x the expected body volume: phantom volume (few cameras?) or clutter"
    return out


def bounds_check(voxels: Voxels, grid: Grid, up: np.ndarray | None = None) -> dict:
    """Which faces of the carving grid the chosen person's voxels reach ("x min", ..., "z max"), the floor's face
    (the one below, along the axis nearest ``up``; None: z) left out, with a warning when any: the capture volume
    (sequence.json's bounds) cuts them off there, and the cut parts are missing from the fit."""
    idx = voxels.indices
    if len(idx) == 0:
        return {"cut": []}
    u = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    floor = (int(np.argmax(np.abs(u))), "min" if u[int(np.argmax(np.abs(u)))] > 0 else "max")
    first = np.rint((np.asarray(voxels.origin) - grid.origin) / grid.spacing).astype(int)
    lo, hi = first + idx.min(axis=0), first + idx.max(axis=0)
    cut = [f"{axis} {end}" for k, axis in enumerate("xyz")
           for end, at in (("min", lo[k] <= 0), ("max", hi[k] >= grid.shape[k] - 1)) if at and (k, end) != floor]
    out: dict = {"cut": cut}
    if cut:
        out["warning"] = (f"the person reaches the capture volume's {', '.join(cut)} face{'s' if len(cut) > 1 else ''}: "
                          "sequence.json's bounds cut them off there (widen the bounds)")
    return out


def view_check(cameras: Cameras, masks: Sequence[np.ndarray], missing: Sequence[str] = ()) -> dict:
    """The cameras whose silhouette touches its image's edge, with a warning when any: the person may be cropped in
    that view, and the hull carves every part a camera does not see away (``HullParams.min_cameras`` lets a voxel
    miss that many cameras); and those ``missing`` from the frame (their files: carved without them), a warning too."""
    cropped = [name for name, m in zip(cameras.names, masks)
               if m.size and (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())]
    out: dict = {"cropped": cropped}
    warnings = []
    if missing:
        out["missing"] = list(missing)
        warnings.append(f"carved from {len(cameras)} cameras: the silhouette of {', '.join(missing)} is missing, and "
                        "fewer views leave more phantom volume")
    if cropped:
        warnings.append(f"the silhouette of {', '.join(cropped)} touches the image's edge: the person may be cropped "
                        "there, and the hull carves away what a camera does not see (--min-cameras 1 keeps it)")
    if warnings:
        out["warning"] = "; ".join(warnings)
    return out


def camera_check(cameras: Cameras, masks: Sequence[np.ndarray], grid: Grid,
                 params: HealthParams = HealthParams(), calib: CalibCheckParams = CalibCheckParams()) -> dict:
    """Each camera's share of silhouette the hull of all cameras leaves unexplained, and a suspect.

    The hull is carved at ``calib.voxel_size``; only when some camera has more than
    ``params.suspect_above`` unexplained is the leave-one-out check of ``calibcheck`` run
    (C more coarse carves), which names a camera when its absence clearly explains the others best.
    """
    from .calibcheck import check_calibration, coarse_grid, explained_shares
    from .hull import carve

    hull = carve(cameras, masks, coarse_grid(grid, calib.voxel_size))
    shares = explained_shares(hull, cameras, masks, params.camera_samples)
    out = {"unexplained": {n: round(1.0 - float(s), 4) for n, s in zip(cameras.names, shares)},
           "worst": cameras.names[int(np.argmin(shares))], "suspect": None}
    if 1.0 - shares.min() > params.suspect_above:
        report = check_calibration(cameras, [masks], grid, calib)
        out.update(suspect=report.suspect, message=report.message)
    return out


def frame_health(voxels: Voxels, frame, grid: Grid | None, height: float, params: HealthParams = HealthParams(),
                 up: np.ndarray | None = None) -> dict:
    """The health record of one frame: the volume check, for silhouette input the camera check and whether the
    capture volume cuts the person (``bounds_check``) or a camera's image does (``view_check``), and for mesh input
    whether the mesh was closed (``Mesh.boundary_edges``: an open one was voxelised by the three-axis vote).

    ``voxels`` are the chosen person's; ``frame`` is the ``core.FrameInput`` they came from.
    """
    out = {"volume": volume_check(voxels, height, params)}
    if frame.mesh is not None:
        open_edges = frame.mesh.boundary_edges  # counted once: voxelize_mesh chose its rays by it
        out["mesh"] = {"boundary_edges": open_edges,
                       "voxelised": "rays along x, y and z, two of three (an open mesh)" if open_edges else "rays along z (closed)"}
    if frame.voxels is None and frame.silhouettes is not None and grid is not None:  # carved: the grid is the volume
        out["bounds"] = bounds_check(voxels, grid, up)
    if frame.silhouettes is not None and frame.cameras is not None:
        out["views"] = view_check(frame.cameras, frame.silhouettes, frame.missing_views)
    if params.check_cameras and frame.silhouettes is not None and frame.cameras is not None and grid is not None:
        out["cameras"] = camera_check(frame.cameras, frame.silhouettes, grid, params)
    return out


def health_warnings(results: Sequence) -> dict[str, tuple[list[int], str]]:
    """{check: (the frames whose health record warns there, the first frame's warning)} over ``core.FrameResult``s
    (the record is the fit's ``"health"``: the volume, the capture volume's bounds, ...), for the run's notes."""
    out: dict[str, tuple[list[int], str]] = {}
    for r in results:
        record = r.fields.get("health")
        for name, check in (record.items() if isinstance(record, dict) else ()):
            if isinstance(check, dict) and check.get("warning"):
                out.setdefault(name, ([], str(check["warning"])))[0].append(int(r.index))
    return out
