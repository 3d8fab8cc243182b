"""A degraded copy of a sequence directory: fewer cameras, noisy silhouettes, a wrong
calibration, a prop or a second person in the volume (``reebpose degrade``).

The added objects are rendered with the TRUE cameras (the sequence's own), before any
camera is dropped or its calibration perturbed; the written ``cameras.json`` holds the
kept, perturbed calibrations and ``voxels/`` is carved from the written silhouettes with
them, as a studio with that calibration would. ``ground_truth.json`` (the first person)
is copied; ``degrade.json`` records what was done.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import degrade
from ..config import DegradeParams, HullParams
from ..core import Cameras, Grid, SequenceInfo
from ..errors import InputError
from ..io.atomic import atomic_write_text
from ..io.cameras import write_cameras
from ..io.meshes import read_mesh
from ..io.sequence import SequenceDir, frame_name, write_frame_silhouettes, write_frame_voxels, write_sequence_info


def degrade_sequence(source: str | Path, out_dir: str | Path, params: DegradeParams = DegradeParams()) -> Path:
    """Write the degraded copy of the sequence at ``source`` (silhouettes + cameras) to ``out_dir``."""
    seq = SequenceDir(source, source="silhouettes")
    if seq.info.bounds is None:
        raise InputError(f"{seq.path / 'sequence.json'}: degrading needs the capture volume's \"bounds\"")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(params.seed)
    true_cams = seq.cameras
    keep = degrade.spread_cameras(true_cams, params.cameras or len(true_cams))
    cams = Cameras(tuple(true_cams[i] for i in keep))
    if params.perturb_deg or params.perturb_cm:
        cams = degrade.perturb_cameras(cams, params.perturb_deg, params.perturb_cm / 100.0, params.perturb_camera, rng)
    bounds, extras = _scene_objects(seq, params)
    grid = Grid.from_bounds(bounds, seq.info.voxel_size)
    write_cameras(cams, out / "cameras.json")
    from ..hull import carve

    for i in range(len(seq)):
        masks = list(seq.frame(i).silhouettes)
        for mesh_of in extras:
            masks = degrade.add_object(masks, true_cams, mesh_of(i))
        masks = [masks[k] for k in keep]
        if params.noise > 0:
            masks = [degrade.noisy_mask(m, params.noise, rng, params.hole_radius) for m in masks]
        write_frame_silhouettes(out, i, cams, masks)
        write_frame_voxels(out, i, carve(cams, masks, grid, HullParams()))
    info = seq.info
    write_sequence_info(SequenceInfo(info.frames, info.fps, info.up, info.voxel_size, bounds, dict(info.extras)), out)
    for name in ("ground_truth.json", "synth.json"):
        if (seq.path / name).is_file():
            shutil.copyfile(seq.path / name, out / name)
    record = {"source": str(seq.path), "params": asdict(params), "cameras_kept": [true_cams[i].name for i in keep],
              "perturbed": _perturbed_names(cams, params), "bounds": bounds.tolist()}
    atomic_write_text(out / "degrade.json", json.dumps(record, indent=1))
    return out


def _perturbed_names(cams: Cameras, params: DegradeParams) -> list[str]:
    if not (params.perturb_deg or params.perturb_cm):
        return []
    return list(cams.names) if params.perturb_camera < 0 else [cams[params.perturb_camera].name]


def _scene_objects(seq: SequenceDir, params: DegradeParams):
    """The enlarged capture volume (2, 3), and per added object a function frame -> Mesh.

    The volume grows symmetrically, so its centre stays on the first person's area: the
    second person stands beside it along x, the ball beside it along y, on the floor.
    """
    lo, hi = np.array(seq.info.bounds[0], float), np.array(seq.info.bounds[1], float)
    size, centre = hi - lo, (lo + hi) / 2
    grow, objects = np.zeros(3), []
    if params.second_person:
        shift = np.array([size[0], 0.0, 0.0])  # the two dancing areas (each inside its margin) never meet
        objects.append(lambda i, s=shift: degrade.moved(_mesh(seq, (i + max(1, len(seq) // 2)) % len(seq)), s))
        grow[0] = size[0]
    if params.clutter:
        r = params.clutter_radius
        ball = degrade.ball_mesh([centre[0], hi[1] + r + 0.05, max(lo[2], 0.0) + r], r)
        objects.append(lambda i, b=ball: b)
        grow[1] = 2 * r + 0.1
    return np.stack([lo - grow, hi + grow]), objects


def _mesh(seq: SequenceDir, i: int):
    path = seq.path / "meshes" / frame_name(i, ".ply")
    if not path.is_file():
        raise InputError(f"{path}: a second person needs the sequence's meshes/ (render it with write_meshes)")
    return read_mesh(path)
