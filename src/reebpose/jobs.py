"""Whole jobs: a sequence directory or a single-frame file -> an output directory.

This is the glue between io (reading frames), the pipeline (one frame) and the
sequence runner (many frames in parallel, resumable). The per-frame task is a
small picklable object, so only a path and a frame index cross process borders.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np

from .body import BodyModel, estimate_body, read_body
from .config import BvhParams, SceneParams, SequenceParams
from .core import FrameInput, FrameResult, SequenceInfo, axis_name, axis_vector
from .errors import InputError, ReebposeError
from .pipeline import PipelineParams, Stages, result_of, run_stages, skeleton_stages
from .sequence import FrameStore, RunSummary, require_frames, rerun_frames, run_sequence
from .sequence.task import open_sequence, run_frame


@dataclass(frozen=True)
class EstimateTask:
    """``task(source, index)``: estimate frame ``index`` of the sequence at ``source``.

    With ``scene`` set, also writes the viewer's scene file (voxels, surface, graph, pose).
    """

    body: BodyModel
    params: PipelineParams = PipelineParams()
    out_dir: str | None = None
    scene: bool = True
    scene_params: SceneParams = SceneParams()
    frame_source: str | None = None  # voxels, silhouettes or meshes; None = the sequence's default
    up: tuple[float, float, float] | None = None  # the world's up when sequence.json does not say (sequence_setup)

    def __call__(self, source: str, index: int) -> FrameResult:
        seq = open_sequence(source, self.frame_source)
        frame = seq.frame(index)
        return self.finish(index, run_stages(frame, self.body, self.params, seq.info.grid, self.world_up(seq)))

    def world_up(self, seq=None) -> np.ndarray | None:
        """sequence.json's up (``seq``: the sequence, None for a single file), else the one the run found or was told
        (``up``), else None."""
        up = None if seq is None else seq.info.up_vector
        return up if up is not None or self.up is None else np.asarray(self.up, dtype=float)

    def finish(self, index: int, stages: Stages) -> FrameResult:
        """Write the frame's scene file for the viewer (when asked) and return its result."""
        if self.scene and self.out_dir is not None:
            from .viz.scene import write_scene_frame

            write_scene_frame(self.out_dir, index, stages.voxels, stages.mesh, stages.graph, stages.pose,
                              self.scene_params)
        return result_of(index, stages)


@dataclass(frozen=True)
class ReseedTask:
    """``task(source, index)``: frame ``index`` estimated again with its neighbours' fits as seeds (``reseed``).

    ``seeds`` {frame: the neighbours' poses}, ``around`` {frame: their indices}, ``before`` {frame: its first
    fit's overlap}. The result carries ``reseed`` = {"from": the neighbours, "kept": whether a neighbour's start
    won (the overlap rose)}, so a resumed run does not fit the frame a third time.
    """

    inner: EstimateTask
    seeds: dict
    around: dict
    before: dict

    def __call__(self, source: str, index: int) -> FrameResult:
        task = self.inner
        seq = open_sequence(source, task.frame_source)
        stages = run_stages(seq.frame(index), task.body, task.params, seq.info.grid, task.world_up(seq),
                            seeds=self.seeds[index])
        result = task.finish(index, stages)
        from .reseed import reseed_won

        kept = reseed_won(stages.pose, self.before[index])
        return replace(result, extras={**result.extras, "reseed": {"from": list(self.around[index]), "kept": kept}})


def reseed_sequence(source: str, out: Path, task: EstimateTask, sequence: SequenceParams = SequenceParams(),
                    scheduler: str | None = None, progress: bool = True, bvh: BvhParams = BvhParams()) -> tuple[list[int], list[str]]:
    """Fit the run's suspect frames again from their neighbours' first fits (``reseed.reseed_targets``), on the
    workers, each new fit replacing its frame's file (kept there only when its overlap is higher: the same fit
    plus the seeds' starts); frames already tried (``reseed`` in their record) are not tried again.
    Returns the frames whose neighbours' start won and the notes."""
    from .quality import frame_overlap
    from .reseed import reseed_of, reseed_targets

    store = FrameStore(out)
    frames = open_sequence(source, task.frame_source).info.frames
    results = store.collect(range(frames))
    overlaps = [frame_overlap(r) for r in results]
    targets = {k: around for k, around in reseed_targets(overlaps, sequence.suspect_drop).items() if not reseed_of(results[k])}
    if not targets:
        return [], []
    seeds = {k: tuple(results[j].pose for j in around) for k, around in targets.items()}
    rerun = ReseedTask(task, seeds, targets, {k: overlaps[k] for k in targets})
    written, failures, notes = rerun_frames(source, out, rerun, sorted(targets), sequence, scheduler, progress, bvh,
                                            label="suspect frames from their neighbours")
    kept = [k for k in written if reseed_of(store.read(k)).get("kept")]
    notes = [f"{len(targets)} suspect frame{'s' if len(targets) != 1 else ''} fitted again from the fits of the frames "
             f"around: {len(kept)} kept the new fit (\"reseed\" in poses.json)" + (f": {', '.join(map(str, kept[:20]))}" if kept else ""),
             *(f"frame {k} could not be fitted again (its first fit is kept): {why}" for k, why in sorted(failures.items())),
             *notes]
    return kept, notes


def sequence_body(source: str, body_file: str | None, params: PipelineParams,
                  frame_source: str | None = None) -> BodyModel:
    """The body model of a run: the user's file, or one estimated from a few frames spread over the sequence."""
    return sequence_setup(source, body_file, params, frame_source)[0]


def layout_note(source: str, frame_source: str | None = None, up: np.ndarray | None = None) -> str:
    """A note on the cameras when a sequence carved from its silhouettes has a wide gap between their lines of sight
    (``calibcheck.camera_layout``; "" otherwise, and for voxel or mesh input)."""
    from .calibcheck import camera_layout

    seq = open_sequence(source, frame_source)
    if seq.source != "silhouettes" or seq.cameras is None or seq.info.grid is None:
        return ""
    return camera_layout(seq.cameras, seq.info.grid, up, only_warning=True)


def sequence_setup(source: str, body_file: str | None, params: PipelineParams,
                   frame_source: str | None = None, up_axis: str | None = None) -> tuple[BodyModel, np.ndarray | None, str]:
    """A run's body model (the user's file, or estimated from ``params.body.sample_frames`` frames spread over the
    sequence), the world's up, and a note on it ("" when sequence.json gives the up). With no "up" there, it is
    ``up_axis`` (the user's, ``--up``) or found from the head's direction on those frames
    (``headleaf.up_from_head_leaves``), or None if they do not say. An ``up_axis`` other than sequence.json's is an
    ``InputError``."""
    seq = open_sequence(source, frame_source)
    up = seq.info.up_vector
    if up_axis is not None and seq.info.up not in (None, up_axis):
        raise InputError(f"--up {up_axis}, but {Path(source) / 'sequence.json'} says \"up\": \"{seq.info.up}\"; "
                         "give the same, or leave --up out")
    if up is None and up_axis is not None:
        up, note = axis_vector(up_axis), f"sequence.json gives no \"up\": {up_axis} is up (--up)"
    else:
        note = ""
    if body_file and up is not None:
        return read_body(body_file), up, note
    picks = np.unique(np.linspace(0, max(seq.info.frames - 1, 0), params.body.sample_frames).round().astype(int))
    voxels, graphs = frame_skeletons((partial(seq.frame, int(i)) for i in picks), params, seq.info.grid)
    if up is None:
        from .headleaf import up_from_head_leaves

        up, votes = up_from_head_leaves(graphs, voxels, params.body, params.fit)
        axis = nearest_axis(up, params.body.up_snap_deg)
        note = ("sequence.json gives no \"up\": " + (
            f"the fit takes ({up[0]:.2f}, {up[1]:.2f}, {up[2]:.2f}), the direction from the waist to the head on {votes} "
            f"of {len(voxels)} frames" if up is not None else
            f"the head was found on {votes} of {len(voxels)} frames, too few to say which way is up: the fit runs without one")
            + (f"; poses.bvh is written with {axis} up" if axis else
               "; poses.bvh is written as if z were up (give \"up\" in sequence.json, or --up)"))
    body = read_body(body_file) if body_file else estimate_body(voxels, graphs, up, params.body, params.fit)
    return body, up, note


def nearest_axis(up: np.ndarray | None, within_deg: float) -> str | None:
    """The world axis either way (``core.WORLD_AXES``: "x", ..., "-z") within ``within_deg`` of ``up``, or None."""
    if up is None:
        return None
    axis = axis_name(up)
    return axis if axis_vector(axis) @ up >= np.cos(np.radians(within_deg)) * np.linalg.norm(up) else None


def _given(frame: FrameInput) -> FrameInput:
    return frame


def frame_skeletons(readers: Iterable[Callable[[], FrameInput]], params: PipelineParams, grid=None) -> tuple[list, list]:
    """The voxels and Reeb graphs (``pipeline.skeleton_stages``) of the frames ``readers`` read; a frame that cannot be
    read or fails is left out, and none left is an ``InputError``."""
    voxels, graphs, first = [], [], None
    for read in readers:
        frame = None
        try:
            frame = read()
            stages = skeleton_stages(frame, params, grid)
        except ReebposeError as exc:
            first = first or (f"frame {frame.index}: {exc}" if frame is not None else str(exc))
            continue
        voxels.append(stages.voxels)
        graphs.append(stages.graph)
    if not voxels:
        raise InputError(f"no frame could be read to measure the person's size from ({first or 'none given'}); "
                         "mend that, or give --body BODY.json")
    return voxels, graphs


def body_from_frames(frames: Iterable[FrameInput], params: PipelineParams, grid=None, up=None) -> BodyModel:
    """``body.estimate_body`` over the frames' voxels and Reeb graphs; a frame that fails just doesn't vote."""
    return estimate_body(*frame_skeletons([partial(_given, f) for f in frames], params, grid), up, params.body, params.fit)


def estimate_sequence(source: str | Path, out_dir: str | Path, params: PipelineParams = PipelineParams(),
                      body_file: str | None = None, sequence: SequenceParams = SequenceParams(),
                      scheduler: str | None = None, resume: bool = False, progress: bool = True,
                      scene: bool = True, bvh: BvhParams = BvhParams(), frame_source: str | None = None,
                      up_axis: str | None = None) -> RunSummary:
    """Every frame of a sequence directory -> ``out_dir`` (poses.json/csv/bvh, frames/, scene/, body.json).

    ``frame_source`` picks the input of a directory that has several (voxels, silhouettes, meshes); ``up_axis`` the
    world's up where sequence.json gives none (else it is found: ``sequence_setup``).
    """
    began = time.perf_counter()
    source = str(Path(source).resolve())
    out = Path(out_dir)
    require_frames(source, sequence, frame_source)  # missing files stop the run now, unless --skip-missing
    body, up, up_note = sequence_setup(source, body_file, params, frame_source, up_axis)
    setup_notes = [n for n in (up_note, layout_note(source, frame_source, up)) if n]
    if progress:
        for note in setup_notes:
            print(f"  note: {note}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    from .body import write_body

    write_body(body, out / "body.json")
    own = open_sequence(source, frame_source).info.up is None  # the run's own up, for the fit and poses.bvh (run.json)
    task = EstimateTask(body=body, params=params, out_dir=str(out), scene=scene, frame_source=frame_source,
                        up=tuple(float(x) for x in up) if own and up is not None else None)
    axis = nearest_axis(up, params.body.up_snap_deg) if own else None
    if params.fit.method == "baseline":
        summary = _track_sequence(source, out, task, resume, progress, bvh, sequence, axis)
    else:
        summary = run_sequence(source, out, task, sequence, scheduler=scheduler, resume=resume, progress=progress,
                               bvh=bvh, up=axis)
        if params.fit.method == "improved" and sequence.reseed_suspects:
            _, notes = reseed_sequence(source, out, task, sequence, scheduler, progress, bvh)
            if notes:
                if progress:  # the run's summary printed the first assembly's notes: only what is new
                    print("\n".join(f"  note: {n}" for n in notes if n not in summary.notes), file=sys.stderr)
                summary = replace(summary, notes=tuple(notes), seconds=time.perf_counter() - began)
    if setup_notes:
        summary = replace(summary, notes=(*setup_notes, *summary.notes))
    write_run_report(source, out, params.fit.method)
    return summary


def write_run_report(source: str, out: Path, method: str) -> Path:
    """OUT/report.html: summary, coverage and error per frame (with ground truth), a few fitted frames."""
    from .io.poses import read_poses_json
    from .viz.report import write_report
    from .viz.scene import read_scene_frame, scene_path

    seq = open_sequence(source)
    fps, results = read_poses_json(out / "poses.json")

    def voxels_of(index: int):
        path = scene_path(out, index)
        return read_scene_frame(path).voxels() if path.exists() else None

    up = FrameStore(out).run_up(seq.info) or "z"  # the run's own when sequence.json has none
    return write_report(out, results, fps, seq.ground_truth, voxels_of, label=method, up=up,
                        title=f"reebpose: {Path(source).name} ({method})")


def _track_sequence(source: str, out: Path, inner: EstimateTask, resume: bool, progress: bool,
                    bvh: BvhParams, sequence: SequenceParams, up: str | None = None) -> RunSummary:
    """The baseline is a tracker: frames in order, each from the previous pose, so one process."""
    from tqdm import tqdm

    start = time.perf_counter()
    seq = open_sequence(source)
    store = FrameStore(out)
    store.start(source, seq.info.frames, resume, up)
    task = _TrackTask(inner)
    failures = {}
    bar = tqdm(range(seq.info.frames), desc="baseline", unit="frame", disable=not (progress and sys.stderr.isatty()))
    for i in bar:
        result = run_frame(task, source, i)
        store.write(result)
        if not result.ok:
            failures[i] = result.error
    outputs, notes = store.assemble(range(seq.info.frames), seq.info, bvh, sequence)
    summary = RunSummary(frames=seq.info.frames, done=seq.info.frames - len(failures), failed=len(failures), skipped=0,
                         seconds=time.perf_counter() - start, out_dir=out, failures=failures, outputs=tuple(outputs),
                         notes=tuple(notes))
    if progress:
        print(summary.format(), file=sys.stderr)
    return summary


class _TrackTask:
    """The baseline's per-frame task: it keeps the previous frame's pose (a failed frame restarts it)."""

    def __init__(self, inner: EstimateTask) -> None:
        self.inner = inner
        self.previous = None

    def __call__(self, source: str, index: int) -> FrameResult:
        seq = open_sequence(source, self.inner.frame_source)
        try:
            stages = run_stages(seq.frame(index), self.inner.body, self.inner.params, seq.info.grid,
                                self.inner.world_up(seq), previous=self.previous)
        except Exception:
            self.previous = None
            raise
        self.previous = stages.pose
        return self.inner.finish(index, stages)


def estimate_file(path: str | Path, out_dir: str | Path, params: PipelineParams = PipelineParams(),
                  body_file: str | None = None, voxel_size: float | None = None, scene: bool = True,
                  bvh: BvhParams = BvhParams(), up_axis: str | None = None) -> FrameResult:
    """One single-frame file (.npz, .npy, .binvox, mesh) -> ``out_dir`` with a one-frame poses.json/csv/bvh;
    ``up_axis``: the world's up (``core.WORLD_AXES``; a file does not say: None fits without one, poses.bvh as if z).

    A file that cannot be read raises (the CLI reports it); a frame that cannot be fitted is a failed frame.
    """
    from .body import write_body
    from .io import load_frame

    out = Path(out_dir)
    frame = load_frame(path, voxel_size=voxel_size)
    up = None if up_axis is None else axis_vector(up_axis)
    body = read_body(body_file) if body_file else body_from_frames([frame], params, up=up)
    store = FrameStore(out)
    store.start(str(Path(path).resolve()), 1, resume=False, up=up_axis)  # poses.bvh stands on it (run.json)
    task = _SingleFrame(frame, EstimateTask(body, params, str(out), scene, up=None if up is None else tuple(up)))
    result = run_frame(task, str(path), 0)
    store.write(result)
    store.assemble([0], SequenceInfo(frames=1, fps=30.0), bvh)
    write_body(body, out / "body.json")
    return result


@dataclass(frozen=True)
class _SingleFrame:
    frame: FrameInput
    inner: EstimateTask

    def __call__(self, source: str, index: int) -> FrameResult:
        return self.inner.finish(index, run_stages(self.frame, self.inner.body, self.inner.params, up=self.inner.world_up()))
