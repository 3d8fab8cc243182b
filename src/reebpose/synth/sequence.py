"""Render a sequence directory (formats.md) from motion: BVH clip -> anny body -> studio.

Written per sequence: ``sequence.json``, ``cameras.json``,
``silhouettes/CAM/NNNNNN.png`` (1-bit), ``voxels/NNNNNN.npz`` (the visual
hull carved from the silhouettes, when ``reebpose.hull`` is installed),
``ground_truth.json`` (15 joints + the 5 body tips), and beside the format:
``meshes/NNNNNN.ply`` and ``body_voxels/NNNNNN.npz`` (the posed body and its
exact voxels on the carving grid), ``synth.json`` (what was rendered, the
per-frame self-intersection volume) and ``contact_sheet.png``; with
``SynthParams.color`` also ``images/CAM/NNNNNN.png`` (shaded colour frames, see
synth.shade) and ``backgrounds/CAM.png`` (each camera's clean plate), the input
of ``reebpose silhouettes SEQ --images SEQ/images --backgrounds SEQ/backgrounds``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ..config import ShadeParams, SynthParams
from ..core import JOINT_INDEX, Grid, GroundTruth, Mesh, SequenceInfo, Voxels
from ..errors import FormatError, InputError
from ..io.atomic import atomic_write_text
from ..io.bvh import BvhMotion, read_bvh, resample
from ..io.cameras import write_cameras
from ..io.ground_truth import write_ground_truth
from ..io.sequence import write_frame_mesh, write_frame_silhouettes, write_frame_voxels, write_sequence_info
from ..io.voxels import write_npz
from .body import Body, Posed, cache_dir, load_body
from .render import render_silhouettes
from .retarget import retarget
from .studio import camera_ring
from .winding import winding_numbers

CACHE_VERSION = 1  # part of the cache key, with the source of synth/ and io/bvh.py: a change re-renders


def mocap_dir() -> Path:
    """The shared CMU clips: ``$REEBPOSE_MOCAP``, else the first ``shared/data/mocap`` above this package."""
    env = os.environ.get("REEBPOSE_MOCAP")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        candidate = parent / "shared" / "data" / "mocap"
        if candidate.is_dir():
            return candidate
    raise InputError("cannot find the mocap clips: set REEBPOSE_MOCAP to the directory holding cmu_*.bvh")


def sample_dir() -> Path:
    """The bundled sample sequence (the keyframed routine; ``reebpose demo`` uses it)."""
    return Path(__file__).resolve().parents[1] / "data" / "sample"


def clip_path(name: str) -> Path:
    path = mocap_dir() / (name if name.endswith(".bvh") else name + ".bvh")
    if not path.is_file():
        raise InputError(f"no clip {name!r}: {path} does not exist")
    return path


def render_sequence(source: str | Path | BvhMotion, out_dir: str | Path, params: SynthParams = SynthParams(),
                    frames: slice | None = None, progress: bool = False, shade: ShadeParams = ShadeParams()) -> Path:
    """Render ``source`` (a BVH file or a parsed one) at ``params.fps`` into the sequence directory ``out_dir``.

    ``frames`` selects frames of the resampled motion (e.g. ``slice(0, 60)``); with a step, the sequence's fps is
    ``params.fps`` over it (``slice(0, 210, 3)`` of a 30 fps motion: 10 fps), so its times stay the motion's.
    """
    motion = source if isinstance(source, BvhMotion) else read_bvh(source)
    motion = resample(motion, params.fps)
    if frames is not None and not range(motion.frames)[frames]:  # said before the body model takes seconds to load
        raise InputError(f"{motion.source}: frames {_slice_text(frames)} select nothing of its {motion.frames} frames at "
                         f"{params.fps:g} fps (0:{motion.frames} is all of them)")
    body = load_body(params.body)
    rt = retarget(motion, body, params.align_hip_offsets, frames)
    if len(rt.root) == 0:
        raise InputError(f"{motion.source}: no frames to render")
    posed = body.pose(rt.rotations, rt.root)
    shift = np.array([*-posed.joints[:, 0, :2].mean(axis=0), 0.0])  # centre the dancing area on the studio
    posed = Posed(*(a + shift for a in (posed.vertices, posed.heads, posed.tails, posed.joints, posed.tips)))
    meta = {"source": Path(motion.source).name, "frames_selected": _slice_text(frames), "body": body.name,
            "phenotype": body.phenotype, "retarget_scale": rt.scale, "params": asdict(params)}
    step = (frames.step or 1) if frames is not None else 1  # every step-th frame: the sequence runs at fps / step
    return write_sequence(posed, body, out_dir, replace(params, fps=params.fps / step), meta, progress, shade)


def write_sequence(posed: Posed, body: Body, out_dir: str | Path, params: SynthParams, meta: dict,
                   progress: bool = False, shade: ShadeParams = ShadeParams()) -> Path:
    """Write the posed frames as a sequence directory (see the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bounds = volume_bounds(posed.vertices, params.volume_margin, params.voxel_size)
    cameras = camera_ring(bounds, params.cameras, params.width, params.height, params.ring_clearance, params.camera_height)
    grid = Grid.from_bounds(bounds, params.voxel_size)
    carve = _carver()
    write_cameras(cameras, out / "cameras.json")
    colour = _colour_writer(out, cameras, body, bounds, shade) if params.color else None
    overlap, timing = [], {"render": 0.0, "voxelise": 0.0, "carve": 0.0, "shade": 0.0}
    for i in _progress(range(len(posed.vertices)), progress, out.name):
        mesh = Mesh(posed.vertices[i], body.faces)
        t0 = time.perf_counter()
        masks = render_silhouettes(mesh, cameras, params.conservative_silhouettes)
        t1 = time.perf_counter()
        voxels, overlap_m3 = _body_voxels(mesh, grid)
        t2 = time.perf_counter()
        overlap.append(round(overlap_m3 * 1e6, 1))
        write_frame_silhouettes(out, i, cameras, masks)
        if carve is not None:
            write_frame_voxels(out, i, carve(cameras, masks, grid))
        t3 = time.perf_counter()
        if params.write_meshes:
            write_frame_mesh(out, i, mesh)
            write_npz(voxels, out / "body_voxels" / f"{i:06d}.npz")
        if colour is not None:
            colour(mesh, i)
        for key, dt in zip(timing, (t1 - t0, t2 - t1, t3 - t2, time.perf_counter() - t3)):
            timing[key] += dt
    write_ground_truth(GroundTruth(posed.joints, posed.tips), out / "ground_truth.json")
    n = len(posed.vertices)
    meta = {**meta, "shade": asdict(shade)} if params.color else meta
    report = {**meta, "frames": n, "self_overlap_cm3": overlap, "carved": carve is not None,
              "seconds_per_frame": {k: round(v / n, 3) for k, v in timing.items()}}
    atomic_write_text(out / "synth.json", json.dumps(report, indent=1, default=float))
    write_sequence_info(SequenceInfo(frames=n, fps=params.fps, up="z", voxel_size=params.voxel_size, bounds=bounds), out)
    from .contact import contact_sheet

    contact_sheet(out, _facing_camera(cameras, posed.joints[0]).name, posed.joints)
    return out


def _facing_camera(cameras, joints: np.ndarray):
    """The camera that sees the person's front in this pose (joints (15, 3))."""
    left = joints[JOINT_INDEX["left_hip"]] - joints[JOINT_INDEX["right_hip"]]
    forward = np.cross(left, [0.0, 0.0, 1.0])  # facing f with z up, one's left is z x f, so f = left x z
    return max(cameras, key=lambda c: float(np.dot(c.centre[:2] - joints[0, :2], forward[:2])) / np.linalg.norm(c.centre[:2] - joints[0, :2]))


def volume_bounds(vertices: np.ndarray, margin: float, spacing: float) -> np.ndarray:
    """(2, 3) the capture volume: every frame's body plus ``margin``, on whole voxels, floor at z = 0 or below."""
    lo = vertices.reshape(-1, 3).min(axis=0) - margin
    hi = vertices.reshape(-1, 3).max(axis=0) + margin
    lo[2] = min(0.0, lo[2] + margin - spacing)
    return np.stack([np.floor(lo / spacing) * spacing, np.ceil(hi / spacing) * spacing])


def _body_voxels(mesh: Mesh, grid: Grid) -> tuple[Voxels, float]:
    """The body's voxels on a crop of ``grid`` around the mesh, and the volume it overlaps itself (m^3)."""
    lo = np.maximum(np.floor((mesh.vertices.min(axis=0) - grid.origin) / grid.spacing).astype(int) - 1, 0)
    hi = np.minimum(np.ceil((mesh.vertices.max(axis=0) - grid.origin) / grid.spacing).astype(int) + 2, grid.shape)
    sub = Grid(grid.origin + lo * grid.spacing, grid.spacing, tuple(hi - lo))
    w = winding_numbers(mesh, sub)
    return Voxels(w >= 1, sub.origin, sub.spacing), float(np.count_nonzero(w >= 2) * grid.spacing**3)


def _colour_writer(out: Path, cameras, body: Body, bounds: np.ndarray, shade: ShadeParams):
    """Write the clean plates now; return ``write(mesh, i)`` for each frame's colour images."""
    from ..io.sequence import frame_name
    from .shade import ColourStudio, body_albedo, write_image

    studio = ColourStudio(cameras, body_albedo(body), bounds.mean(axis=0), shade)
    for cam, plate in zip(cameras, studio.plates()):
        write_image(plate, out / "backgrounds" / f"{cam.name}.png")

    def write(mesh: Mesh, i: int) -> None:
        for cam, image in zip(cameras, studio.frame(mesh, i)):
            write_image(image, out / "images" / cam.name / frame_name(i, ".png"))

    return write


def _carver():
    try:
        from ..hull import carve
    except ImportError:  # the hull lands on main separately; without it, no voxels/ are written
        return None
    return carve


def _write_ply(path: Path, mesh: Mesh) -> None:
    import trimesh

    tmp = path.with_name(path.name + ".tmp.ply")
    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(tmp)
    os.replace(tmp, path)


def _progress(items, enabled: bool, label: str):
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=f"synth {label}", unit="frame")


def _slice_text(frames: slice | None) -> str:
    return "all" if frames is None else f"{frames.start or 0}:{'' if frames.stop is None else frames.stop}:{frames.step or 1}"


def cached_sequence(clip_name: str, frames: slice = slice(0, 24), body: str = "default", voxel_size: float = 0.01,
                    cameras: int = 8, **params) -> Path:
    """The sequence directory of a shared CMU clip (``cmu_05_06``, ``cmu_131_03``, ``cmu_55_01``), rendered once.

    Parameters
    ----------
    frames : frames of the clip resampled to ``SynthParams.fps`` (30).
    params : any other ``SynthParams`` field.

    Rendered into ``$REEBPOSE_CACHE/sequences/<key>`` (default ``~/.cache/reebpose``)
    the first time, atomically (a temporary directory renamed when complete),
    so concurrent test processes never see half a sequence.
    """
    p = replace(SynthParams(), body=body, voxel_size=voxel_size, cameras=cameras, **params)
    source = clip_path(clip_name)
    key = json.dumps([CACHE_VERSION, _code_digest(), source.name, source.stat().st_size, _slice_text(frames), asdict(p),
                      _carver() is not None] + ([asdict(ShadeParams())] if p.color else []))
    digest = hashlib.sha1(key.encode()).hexdigest()[:12]
    final = cache_dir() / "sequences" / f"{Path(clip_name).stem}_{body}_{_slice_text(frames).replace(':', '-')}_{digest}"
    if (final / "sequence.json").is_file():
        return final
    tmp = final.with_name(final.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    render_sequence(source, tmp, p, frames)
    try:
        os.replace(tmp, final)
    except OSError:  # another process finished first
        shutil.rmtree(tmp, ignore_errors=True)
        if not (final / "sequence.json").is_file():
            raise FormatError(f"{final}: could not store the rendered sequence in the cache") from None
    return final


def _code_digest() -> str:
    """A digest of the code that renders (this package, the BVH reader, the hull)."""
    here = Path(__file__).resolve().parent
    files = sorted(here.glob("*.py")) + [here.parent / "io" / "bvh.py"] + sorted(here.parent.glob("hull*.py"))
    return hashlib.sha1(b"".join(f.read_bytes() for f in files)).hexdigest()[:12]
