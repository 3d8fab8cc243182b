"""Picklable frame tasks for the sequence runner's tests (importable by worker processes).

They run the synthetic voxel workload (joints at the voxels' centroid plus known
offsets) and, on chosen frames, misbehave the way real frames can: raise a bug,
take time, or kill their own worker process.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from reebpose.bench_sequence import voxel_workload
from reebpose.sequence import read_frame


def frame_task(source: str, index: int, delay: float = 0.0, raise_on: tuple[int, ...] = (),
               kill_once: tuple[int, ...] = (), kill_always: tuple[int, ...] = (), marker_dir: str = "", started_dir: str = "") -> object:
    if started_dir:
        (Path(started_dir) / f"started-{index}-{os.getpid()}").touch()
    if index in raise_on:
        return {}[f"no such key {index}"]  # a plain bug: KeyError
    if index in kill_always:
        os.kill(os.getpid(), signal.SIGKILL)
    if index in kill_once:
        marker = Path(marker_dir) / f"killed-{index}"
        if not marker.exists():
            marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
    if delay:
        time.sleep(delay)
    return voxel_workload(read_frame(source, index), passes=0)
