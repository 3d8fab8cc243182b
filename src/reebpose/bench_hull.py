"""Benchmark of the visual hull: milliseconds per frame on one core (``reebpose bench`` calls ``benchmark``).

The scene is ``studio.capsule_person`` in a few poses, seen by a ring of cameras; the
silhouettes are exact (ray-cast), rendered once before timing; or a sequence's own
silhouettes and cameras. Run it alone with ``python -m reebpose.bench_hull [SEQ]``.
"""

from __future__ import annotations

import os
import time

import numpy as np

from . import studio
from .config import HullParams
from .core import Grid
from .hull import carve

BOUNDS = np.array([[-1.5, -1.5, 0.0], [1.5, 1.5, 2.2]])  # formats.md's example capture volume


def benchmark(cameras: int = 8, width: int = 640, height: int = 480, voxel_size: float = 0.01,
              poses: int = 4, repeats: int = 10, params: HullParams = HullParams(), one_core: bool = True,
              sequence: str | None = None) -> dict:
    """Time ``hull.carve`` on ``poses`` different frames, ``repeats`` times each.

    With ``sequence`` (a sequence directory with silhouettes/) its cameras and first
    ``poses`` frames are carved instead of the capsule person (``cameras``, ``width`` and
    ``height`` are then the sequence's).

    Returns
    -------
    dict with ``median_ms``, ``p90_ms``, ``min_ms`` (wall time per frame), ``cpu_median_ms``
    (process CPU time), ``grid_shape``, ``voxels`` (mean count kept), ``cameras``, ``image``,
    ``frames_timed`` and ``one_core`` (whether the process was pinned to one core).
    """
    rig, frames = _scene(cameras, width, height, poses) if sequence is None else _sequence(sequence, poses)
    grid = Grid.from_bounds(BOUNDS, voxel_size)
    counts = [carve(rig, masks, grid, params).count for masks in frames]  # also compiles the kernels
    pinned = _pin_to_one_core() if one_core else None
    try:
        wall, cpu = [], []
        for _ in range(repeats):
            for masks in frames:
                w0, c0 = time.perf_counter(), time.process_time()
                carve(rig, masks, grid, params)
                wall.append(time.perf_counter() - w0)
                cpu.append(time.process_time() - c0)
    finally:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)
    wall_ms, cpu_ms = 1000 * np.array(wall), 1000 * np.array(cpu)
    return {
        "median_ms": float(np.median(wall_ms)), "p90_ms": float(np.percentile(wall_ms, 90)),
        "min_ms": float(wall_ms.min()), "cpu_median_ms": float(np.median(cpu_ms)),
        "grid_shape": list(grid.shape), "voxels": int(np.mean(counts)), "cameras": len(rig),
        "image": [rig[0].width, rig[0].height], "frames_timed": len(wall), "one_core": pinned is not None,
        "scene": sequence or "capsule person",
    }


def _scene(cameras: int, width: int, height: int, poses: int):
    rig = studio.ring_cameras(cameras, width=width, height=height, focal=560.0 * width / 640)
    frames = []
    for i in range(poses):
        person = studio.capsule_person(arm_raise=0.2 + 0.4 * i, stride=0.1 + 0.1 * i, turn=0.7 * i)
        frames.append([studio.render_capsules(cam, person) for cam in rig])
    return rig, frames


def _sequence(path: str, poses: int):
    from .io.sequence import SequenceDir

    seq = SequenceDir(path, source="silhouettes")
    return seq.cameras, [seq.frame(i).silhouettes for i in range(min(poses, len(seq)))]


def _pin_to_one_core():
    """Restrict this process (and its BLAS threads) to one core; returns the old set, or None where unsupported."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(old)})
    return old


def format_report(result: dict) -> str:
    return (
        f"hull: {result['cameras']} cameras {result['image'][0]}x{result['image'][1]}, grid "
        f"{'x'.join(map(str, result['grid_shape']))}, ~{result['voxels']} voxels kept: "
        f"median {result['median_ms']:.1f} ms, p90 {result['p90_ms']:.1f} ms, min {result['min_ms']:.1f} ms per frame "
        f"(cpu median {result['cpu_median_ms']:.1f} ms; {result['frames_timed']} frames of {result['scene']}"
        f"{', one core' if result['one_core'] else ''})"
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m reebpose.bench_hull [SEQ]``: the capsule studio, or a sequence's own silhouettes."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m reebpose.bench_hull", description=main.__doc__)
    parser.add_argument("sequence", nargs="?", default=None, help="a sequence directory with silhouettes/ (default: "
                        "8 synthetic cameras of 640x480 watching a capsule person, into a 1 cm grid)")
    args = parser.parse_args(argv)
    print(format_report(benchmark(sequence=args.sequence)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
