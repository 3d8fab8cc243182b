"""Frames on a Dask distributed cluster: one task per frame, results as they finish.

The cluster is someone else's, already running (``dask scheduler`` and
``dask worker`` processes); this module only connects to it. Workers must see
the sequence directory at the same path (a shared file system) and be able to
import reebpose. A worker that dies has its frame rescheduled by the scheduler,
up to its ``distributed.scheduler.allowed-failures`` setting; after that the
frame is failed with Dask's ``KilledWorker`` reason.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable, Iterator

from ..core import FrameResult
from ..errors import InputError, require
from .task import FrameTask, describe_exception, run_frame


def run_dask(task: FrameTask, source: str, indices: Iterable[int], address: str,
             retries: int = 1, connect_timeout: float = 20.0) -> Iterator[FrameResult]:
    """Run ``task(source, i)`` for every frame index on the cluster at ``address``; yield results as they finish.

    At most two frames per worker thread are submitted at a time, so a long
    sequence never piles up in the scheduler or in this process.
    """
    distributed = require("distributed", "dask")
    try:
        client = distributed.Client(address, timeout=connect_timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from exc
    run_id = uuid.uuid4().hex[:8]
    try:
        window = 2 * max(1, sum(client.nthreads().values()))
        todo = iter(indices)
        frame_of = {}

        def submit():
            index = next(todo, None)
            if index is None:
                return None
            future = client.submit(run_frame, task, source, index, key=f"reebpose-frame-{index:06d}-{run_id}",
                                   retries=retries, pure=False)
            frame_of[future.key] = index
            return future

        first = [f for f in (submit() for _ in range(window)) if f is not None]
        if not first:
            return
        pending = distributed.as_completed(first, loop=client.loop)
        for future in pending:
            yield _result(future, frame_of.pop(future.key))
            future.release()
            following = submit()
            if following is not None:
                pending.add(following)
    finally:
        client.close()


def _result(future, index: int) -> FrameResult:
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - KilledWorker, or a task that could not even start
        if type(exc).__name__ == "KilledWorker":
            error = f"the Dask workers running this frame died ({exc})"
        else:
            error = describe_exception(exc)
        return FrameResult(index=index, status="failed", error=error)
