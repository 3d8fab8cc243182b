"""Frames on a local pool of processes, each process supervised on its own.

Every worker has its own pipe and holds at most one frame, so when a worker
dies (killed, out of memory, a crash in native code) the runner knows exactly
which frame it was running: that frame alone is retried, on a fresh worker,
and the others carry on. ``concurrent.futures.ProcessPoolExecutor`` cannot do
this: one dead worker breaks the whole pool and every frame in flight with it.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import time
from collections import Counter, deque
from collections.abc import Iterable, Iterator
from multiprocessing.connection import wait

from ..core import FrameResult
from ..errors import InputError
from .task import RUN_KEY, FrameTask, describe_exception, run_frame


def _worker_loop(conn, task: FrameTask, source: str) -> None:
    """The worker process: frame indices in, ``FrameResult`` out, until told to stop or orphaned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    conn.send(_READY)
    while True:
        try:
            index = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if index is None:
            return
        result = run_frame(task, source, index)
        try:
            conn.send(result)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:  # pickling fails before anything is sent
            conn.send(FrameResult(index=index, status="failed",
                                  error=f"the frame's result could not be sent back: {describe_exception(exc)}"))


_READY = "ready"
_START_TIMEOUT = 900.0  # seconds a live worker may take to import the task's modules (torch, numba kernels compiling on a loaded machine); a worker that dies is seen at once


class _Worker:
    """One supervised worker process and the frame it is running (or None)."""

    def __init__(self, ctx, task: FrameTask, source: str) -> None:
        self.method = ctx.get_start_method()
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_loop, args=(child, task, source), daemon=True)
        try:
            self.process.start()
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            raise InputError(f"the frame task must be picklable (a module-level function or a partial of one): {exc}") from exc
        finally:
            child.close()
        self.index: int | None = None

    def wait_ready(self) -> None:
        """Block until the worker has started and unpickled its task; raise when it could not."""
        deadline = time.monotonic() + _START_TIMEOUT
        try:
            while time.monotonic() < deadline:
                if self.conn.poll(1.0):
                    if self.conn.recv() == _READY:
                        return
                    break
                if not self.process.is_alive():
                    break
        except (EOFError, OSError):
            pass
        how = self.death() if not self.process.is_alive() else f"gave no sign of life in {_START_TIMEOUT:.0f} s"
        self.stop()
        raise InputError(f"a worker process could not start ({how}); its error is on stderr. With the "
                         f"{self.method!r} start method a script must put its code under `if __name__ == '__main__':` "
                         "and the frame task must be importable (not defined in __main__)")

    def give(self, index: int) -> bool:
        """Hand the worker a frame; False when it is already dead."""
        self.index = index
        try:
            self.conn.send(index)
        except (BrokenPipeError, OSError):
            return False
        return True

    def take(self) -> FrameResult | None:
        """The finished frame's result, or None when the worker died running it."""
        if not self.conn.poll(0):
            return None
        try:
            result = self.conn.recv()
        except Exception:  # noqa: BLE001 - a message cut short by the worker's death
            return None
        self.index = None
        return result

    def death(self) -> str:
        """How the process ended, in words."""
        self.process.join(timeout=5)
        code = self.process.exitcode
        if code is None:
            return "stopped answering"
        if code < 0:
            name = signal.Signals(-code).name
            hint = ": killed, or out of memory" if -code == signal.SIGKILL else ""
            return f"killed by signal {-code} ({name}{hint})"
        return f"exited with code {code}"

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.process.join(timeout=2)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=2)
        self.conn.close()


def run_local(task: FrameTask, source: str, indices: Iterable[int], workers: int,
              retries: int = 1, start_method: str = "forkserver") -> Iterator[FrameResult]:
    """Run ``task(source, i)`` for every frame index on ``workers`` processes; yield results as they finish.

    A frame whose worker dies is retried ``retries`` times on a fresh worker, then
    yielded as failed with how the worker died. Indices are drawn lazily, one per
    idle worker, so nothing but the frames in flight is ever held.
    """
    ctx = multiprocessing.get_context(start_method)
    todo = iter(indices)
    again: deque[int] = deque()
    deaths: Counter[int] = Counter()
    pool: list[_Worker] = []
    try:
        pool.extend(_Worker(ctx, task, source) for _ in range(max(1, workers)))
        for worker in pool:
            worker.wait_ready()
        while True:
            _hand_out(pool, todo, again)
            busy = [w for w in pool if w.index is not None]
            if not busy:
                return
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for slot, worker in enumerate(pool):
                if worker.index is None or not ({worker.conn, worker.process.sentinel} & ready):
                    continue
                result = worker.take()
                if result is not None:
                    yield result
                    continue
                lost = _replace(pool, slot, ctx, task, source)
                deaths[lost[0]] += 1
                if deaths[lost[0]] <= retries:
                    again.append(lost[0])
                else:
                    yield _died(lost, deaths[lost[0]])
    finally:
        for worker in pool:
            worker.stop()


def _hand_out(pool: list[_Worker], todo: Iterator[int], again: deque[int]) -> None:
    for worker in pool:
        if worker.index is not None:
            continue
        index = again.popleft() if again else next(todo, None)
        if index is None:
            return
        worker.give(index)  # a worker already dead shows up in wait() through its sentinel


def _replace(pool: list[_Worker], slot: int, ctx, task: FrameTask, source: str) -> tuple[int, str]:
    """Swap the dead worker at ``slot`` for a fresh one; return (its frame, how it died)."""
    dead = pool[slot]
    lost = (dead.index, dead.death())
    dead.conn.close()
    pool[slot] = _Worker(ctx, task, source)
    pool[slot].wait_ready()
    return lost  # type: ignore[return-value]


def _died(lost: tuple[int, str], attempts: int) -> FrameResult:
    index, how = lost
    return FrameResult(index=index, status="failed",
                       error=f"the worker process died running this frame, {attempts} times (last: {how})",
                       extras={RUN_KEY: {"worker_deaths": attempts}})


def default_workers(workers: int) -> int:
    """``workers``, with 0 meaning all cores."""
    if workers < 0:
        raise InputError(f"workers must be 0 (all cores) or a positive number, got {workers}")
    return workers or os.cpu_count() or 1
