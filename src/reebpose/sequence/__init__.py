"""Many frames: every frame is solved on its own, so a sequence runs frame-parallel.

``run_sequence`` hands frame indices to a local pool of supervised processes
(``local.py``) or to a Dask cluster (``cluster.py``), writes each result to its
own file as it arrives (``store.py``) and assembles poses.json, poses.csv and
poses.bvh from those files. It knows nothing of the algorithm: it is given a
picklable per-frame task ``task(source, index)`` that reads its own frame.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ..config import BvhParams, SequenceParams
from ..errors import FormatError, InputError
from ..smooth import check_params as check_smoothing
from .cluster import run_dask
from .local import default_workers, run_local
from .store import MANIFEST, FrameStore
from .task import RUN_KEY, FrameTask, OnFrameInput, open_sequence, read_frame, run_frame

__all__ = [
    "RUN_KEY", "FrameStore", "FrameTask", "OnFrameInput", "RunSummary", "assemble_outputs", "read_frame", "run_frame",
    "require_frames", "rerun_frames", "run_sequence",
]


@dataclass(frozen=True)
class RunSummary:
    """What a sequence run did."""

    frames: int  # frames asked for
    done: int  # estimated in this run
    failed: int  # failed in this run (their reasons in ``failures``)
    skipped: int  # already done before, skipped by resume
    seconds: float  # wall time
    out_dir: Path
    failures: dict[int, str] = field(default_factory=dict)
    outputs: tuple[Path, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def frames_per_second(self) -> float:
        return (self.done + self.failed) / self.seconds if self.seconds > 0 else float("nan")

    def format(self, max_failures: int = 10) -> str:
        lines = [f"{self.frames} frames: {self.done} done, {self.failed} failed, {self.skipped} skipped (resume), "
                 f"{self.seconds:.1f} s ({self.frames_per_second:.2f} frames/s) -> {self.out_dir}"]
        for index in sorted(self.failures)[:max_failures]:
            lines.append(f"  frame {index} failed: {self.failures[index]}")
        if len(self.failures) > max_failures:
            lines.append(f"  ... and {len(self.failures) - max_failures} more failed frames (see poses.json)")
        lines.extend(f"  note: {note}" for note in self.notes)
        return "\n".join(lines)


def require_frames(source: str | Path, params: SequenceParams = SequenceParams(), frames_from: str | None = None):
    """The sequence at ``source`` (``open_sequence``), unless frame files are missing and ``params.skip_missing`` is
    not set: then a ``FormatError`` says which and what to do, before any frame is estimated."""
    seq = open_sequence(str(source), frames_from)
    if seq.missing and not params.skip_missing:
        raise FormatError(f"{seq.missing}; mend the files or \"frames\", or give --skip-missing to estimate the others "
                          "(each missing frame fails, named in poses.json)")
    return seq


def run_sequence(source: str | Path, out_dir: str | Path, frame_fn: FrameTask, params: SequenceParams = SequenceParams(),
                 scheduler: str | None = None, resume: bool = False, progress: bool = True,
                 frames: Iterable[int] | None = None, bvh: BvhParams = BvhParams(), up: str | None = None) -> RunSummary:
    """Run ``frame_fn(source, i)`` on every frame of the sequence directory ``source``; write ``out_dir``.

    Parameters
    ----------
    source : a sequence directory (``sequence.json``); only its path reaches the workers.
    out_dir : gets ``frames/NNNNNN.json`` (one per frame, written as it finishes), ``poses.json``,
        ``poses.csv`` and ``poses.bvh`` (unless no frame has a pose; ``RunSummary.notes`` says so).
    frame_fn : picklable ``(source: str, index: int) -> FrameResult | Pose``; it reads frame
        ``index`` itself, inside the worker (``read_frame``). ``OnFrameInput(fn)`` makes one of a
        ``fn(FrameInput) -> FrameResult | Pose``. Exceptions fail only their frame.
    params : workers (0 = all cores), retries after a worker died, process start method.
    scheduler : a Dask scheduler address (``tcp://host:8786``) to run on that cluster instead.
    resume : keep the frames ``out_dir`` already holds as done and run only the rest.
    progress : a progress bar on stderr (when it is a terminal) and the summary at the end.
    frames : a subset of frame indices (default: all).
    bvh : the up axis and units of poses.bvh.
    up : the world's up axis where sequence.json gives none ("x", "y", "z"; kept in run.json, poses.bvh is
        written with it).
    """
    if not callable(frame_fn):
        raise InputError(f"frame_fn must be callable as frame_fn(source, index), got {type(frame_fn).__name__}")
    check_smoothing(params)
    start = time.perf_counter()
    source = str(Path(source).resolve())
    info = require_frames(source, params).info  # fails now, not once per frame, when frame files are missing
    indices = _indices(frames, info.frames, source)
    store = FrameStore(out_dir)
    store.start(source, info.frames, resume, up)
    skipped = store.done(indices) if resume else set()
    todo = [i for i in indices if i not in skipped]
    results = _execute(frame_fn, source, todo, params, scheduler)
    done, failures = _consume(results, store, len(indices), len(skipped), progress, params.assemble_every,
                              lambda: store.assemble(indices, info, bvh, params))
    outputs, notes = store.assemble(indices, info, bvh, params)
    summary = RunSummary(frames=len(indices), done=done, failed=len(failures), skipped=len(skipped),
                         seconds=time.perf_counter() - start, out_dir=Path(out_dir), failures=failures,
                         outputs=tuple(outputs), notes=tuple(notes))
    if progress:
        print(summary.format(), file=sys.stderr)
    return summary


def rerun_frames(source: str | Path, out_dir: str | Path, frame_fn: FrameTask, frames: Iterable[int],
                 params: SequenceParams = SequenceParams(), scheduler: str | None = None, progress: bool = True,
                 bvh: BvhParams = BvhParams(), label: str = "again") -> tuple[list[int], dict[int, str], list[str]]:
    """Run ``frame_fn`` again on ``frames`` of the run in ``out_dir``, locally or on the Dask cluster as
    ``run_sequence`` does; each frame whose new result is ok replaces its file as it arrives (a frame that fails
    again keeps the file it had: no work is lost), and poses.* are assembled again at the end.
    Returns the frames rewritten, the failures' reasons and the assembly's notes."""
    source = str(Path(source).resolve())
    info = open_sequence(source).info
    store = FrameStore(out_dir)
    if store.manifest() is None:
        raise InputError(f"{out_dir}: not the output of a sequence run (no {store.out_dir / MANIFEST})")
    todo = _indices(frames, info.frames, source)
    _, failures = _consume(_execute(frame_fn, source, todo, params, scheduler), store, len(todo), 0, progress, 0.0,
                           lambda: None, keep_failed=True, label=label)
    _, notes = store.assemble(range(info.frames), info, bvh, params)
    return [i for i in todo if i not in failures], failures, notes


def _execute(frame_fn: FrameTask, source: str, todo: list[int], params: SequenceParams, scheduler: str | None):
    """The results of the frames ``todo``, as they finish, from the Dask cluster or local processes."""
    if not todo:
        return iter(())
    if scheduler:
        return run_dask(frame_fn, source, todo, scheduler, retries=params.retries)
    workers = min(default_workers(params.workers), len(todo))
    return run_local(frame_fn, source, todo, workers, retries=params.retries, start_method=params.start_method)


def _indices(frames: Iterable[int] | None, count: int, source: str) -> list[int]:
    if frames is None:
        return list(range(count))
    indices = sorted(set(int(i) for i in frames))
    bad = [i for i in indices if not 0 <= i < count]
    if bad:
        raise InputError(f"{source}: frames {bad[:5]} are outside the sequence's 0..{count - 1}")
    return indices


def _consume(results, store: FrameStore, total: int, skipped: int, progress: bool, assemble_every: float,
             assemble: Callable[[], object], keep_failed: bool = False, label: str | None = None) -> tuple[int, dict[int, str]]:
    """Write each result as it arrives (with ``keep_failed`` only the ok ones: a failed frame keeps the file it had);
    count them; keep only the failures' reasons; ``assemble()`` now and then; ``label``: the progress bar's."""
    from tqdm import tqdm

    done, failures = 0, {}
    last_assembly, took = time.monotonic(), 0.0
    enabled = progress and sys.stderr.isatty()
    with tqdm(total=total, initial=skipped, desc=label, unit="frame", file=sys.stderr, disable=not enabled,
              dynamic_ncols=True, smoothing=0.1) as bar:
        for result in _closing(results):
            if result.ok or not keep_failed:
                store.write(result)
            if result.ok:
                done += 1
            else:
                failures[result.index] = result.error
                bar.set_postfix(failed=len(failures), refresh=False)
            bar.update(1)
            if assemble_every > 0 and time.monotonic() - last_assembly > max(assemble_every, 20 * took):
                began = time.monotonic()
                assemble()  # the workers wait meanwhile: at most 1/20 of the time goes here
                last_assembly, took = time.monotonic(), time.monotonic() - began
    return done, failures


def _closing(results):
    """Iterate ``results`` and close the generator however the loop ends, so workers stop at once."""
    try:
        yield from results
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()


def assemble_outputs(out_dir: str | Path) -> tuple[list[Path], list[str]]:
    """(Re)write poses.json/csv/bvh of ``out_dir`` from its frame files, e.g. while a run goes on."""
    store = FrameStore(out_dir)
    manifest = store.manifest()
    if manifest is None:
        raise InputError(f"{out_dir}: not the output of a sequence run (no {store.out_dir / 'run.json'})")
    return store.assemble(range(manifest["frames"]), open_sequence(manifest["source"]).info)
