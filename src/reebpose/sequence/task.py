"""The worker side of a sequence run: call the per-frame task, never let it escape.

Whatever the task does (returns a pose, raises, runs out of patience), the
worker hands back a ``FrameResult``; only a dying process loses a frame, and
the runner deals with that. Local workers and Dask workers share this code.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import resource
import socket
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from ..core import FrameInput, FrameResult, Pose
from ..errors import ReebposeError

#: The per-frame task: ``task(source, index)`` reads frame ``index`` of the sequence directory
#: ``source`` itself (lazily, inside the worker) and returns its ``FrameResult`` or ``Pose``.
#: It must be picklable (a module-level function or a ``functools.partial`` of one).
FrameTask = Callable[[str, int], FrameResult | Pose]

#: The ``FrameResult.extras`` field where the runner records how the frame ran (seconds, worker, memory);
#: in poses.json it is a field of the frame's record, and reading puts it in ``Pose.extras`` of ok frames.
RUN_KEY = "runner"


def run_frame(task: FrameTask, source: str, index: int) -> FrameResult:
    """Run ``task(source, index)`` and return its result, or a failed result saying why.

    A ``ReebposeError`` fails the frame with its message; any other exception with
    its type, message and the line that raised it, so one bad frame never stops others.
    ``extras["runner"]`` records the wall and CPU seconds taken, the worker (host:pid) and its peak memory.
    """
    start, cpu = time.perf_counter(), time.process_time()
    try:
        result = _as_result(task(source, index), index)
    except ReebposeError as exc:
        result = FrameResult(index=index, status="failed", error=str(exc))
    except Exception as exc:  # noqa: BLE001 - the frame's failure is recorded, the run goes on
        result = FrameResult(index=index, status="failed", error=describe_exception(exc))
    run = {"seconds": round(time.perf_counter() - start, 6), "cpu_seconds": round(time.process_time() - cpu, 6), "worker": f"{socket.gethostname()}:{os.getpid()}",
           "peak_rss_mb": peak_rss_mb(), "rss_mb": rss_mb()}
    return dataclasses.replace(result, extras={**result.extras, RUN_KEY: run})


def open_sequence(source: str, frames_from: str | None = None):
    """The ``SequenceDir`` at ``source``, opened once per process while its sequence.json is unchanged.

    Opening lists every frame file, so a worker does it once, not once per frame; a long-lived
    (Dask) worker still sees a sequence rewritten in place. ``frames_from`` picks the frames'
    input (voxels, silhouettes or meshes; None = the directory's default).
    """
    try:
        stamp = os.stat(Path(source) / "sequence.json").st_mtime_ns
    except OSError:
        stamp = None  # SequenceDir says what is missing
    return _open_sequence(source, stamp, frames_from)


@functools.lru_cache(maxsize=4)
def _open_sequence(source: str, stamp: int | None, frames_from: str | None):
    from ..io.sequence import SequenceDir

    return SequenceDir(source, source=frames_from, missing_ok=True)  # the runner decides (require_frames)


def read_frame(source: str, index: int) -> FrameInput:
    """Frame ``index`` of the sequence directory ``source``, read now (lazily, in the worker)."""
    return open_sequence(source).frame(index)


@dataclasses.dataclass(frozen=True)
class OnFrameInput:
    """A frame task made of a function of one frame: ``OnFrameInput(fn)(source, i) = fn(read_frame(source, i))``.

    ``fn(frame: FrameInput) -> FrameResult | Pose`` must be picklable; so is this wrapper.
    """

    fn: Callable[[FrameInput], FrameResult | Pose]

    def __call__(self, source: str, index: int) -> FrameResult | Pose:
        return self.fn(read_frame(source, index))


def _as_result(value: FrameResult | Pose, index: int) -> FrameResult:
    if isinstance(value, Pose):
        return FrameResult(index=index, status="ok", pose=value)
    if isinstance(value, FrameResult):
        if value.index != index:
            raise ReebposeError(f"the frame task was asked for frame {index} but returned frame {value.index}")
        return value
    raise ReebposeError(f"the frame task must return a FrameResult or a Pose, got {type(value).__name__}")


def describe_exception(exc: BaseException) -> str:
    """``"TypeName: message (at file.py:12 in func)"``: enough to find an unexpected error."""
    where = ""
    frames = traceback.extract_tb(exc.__traceback__)
    if frames:
        last = frames[-1]
        where = f" (at {Path(last.filename).name}:{last.lineno} in {last.name})"
    return f"{type(exc).__name__}: {exc}{where}"


def peak_rss_mb() -> float:
    """This process's peak resident memory so far, in MB (Linux reports KB)."""
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


def rss_mb() -> float | None:
    """This process's resident memory now, in MB, where /proc tells it."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):  # pragma: no cover - not Linux
        return None
    return round(pages * os.sysconf("SC_PAGE_SIZE") / 2**20, 1)
