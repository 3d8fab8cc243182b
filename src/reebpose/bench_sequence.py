"""Benchmark of the sequence runner: frames per second on 1 and 2 local workers and on a
2-worker Dask cluster, and the peak memory of every worker over a long sequence.

The per-frame cost is the frame task's: pass the pipeline's task as ``frame_fn``.
Without one, a synthetic workload stands in (``voxel_workload``): it reads a
person-sized voxel frame lazily and runs a Euclidean distance transform over it.
It measures the runner, not pose estimation, and says so in its results.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Iterator
from functools import partial
from pathlib import Path

import numpy as np

from .config import SequenceParams
from .core import JOINT_NAMES, FrameInput, Pose, SequenceInfo, Voxels
from .errors import ReebposeError
from .io.sequence import frame_name, read_sequence_info, write_frame_voxels, write_sequence_info
from .sequence import RUN_KEY, FrameStore, FrameTask, OnFrameInput, run_sequence
from .sequence.task import open_sequence

#: Where each joint sits relative to the voxels' centroid in the synthetic workload (metres).
WORKLOAD_OFFSETS = np.linspace([-0.3, -0.2, -0.7], [0.3, 0.2, 0.7], len(JOINT_NAMES))

_VOLUME = (0.6, 0.4, 2.0)  # metres: the capture volume of the synthetic sequence


def grid_shape(voxel_size: float) -> tuple[int, int, int]:
    """The voxel grid covering the synthetic capture volume at ``voxel_size``."""
    return tuple(int(round(extent / voxel_size)) for extent in _VOLUME)  # type: ignore[return-value]


def box_of_frame(index: int, shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The occupied box of synthetic frame ``index``: voxel index ranges [lo, hi) per axis, swaying along x."""
    nx, ny, nz = shape
    shift = int(round(nx / 6 * np.sin(index / 10.0)))
    lo = np.array([nx // 3 + shift, ny // 4, nz // 10])
    hi = np.array([2 * nx // 3 + shift, 3 * ny // 4, 9 * nz // 10])
    return lo, hi


def expected_centroid(index: int, voxel_size: float) -> np.ndarray:
    """(3,) the exact centroid of synthetic frame ``index``'s voxels, in metres."""
    lo, hi = box_of_frame(index, grid_shape(voxel_size))
    return voxel_size * (lo + hi - 1) / 2.0


def write_synthetic_sequence(seq_dir: str | Path, frames: int, voxel_size: float = 0.01, empty: tuple[int, ...] = (),
                             fps: float = 30.0) -> Path:
    """A sequence directory of ``frames`` voxel frames (formats.md): one swaying box each; ``empty`` frames have none."""
    seq_dir = Path(seq_dir)
    shape = grid_shape(voxel_size)
    for index in range(frames):
        occ = np.zeros(shape, bool)
        if index not in empty:
            lo, hi = box_of_frame(index, shape)
            occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
        write_frame_voxels(seq_dir, index, Voxels(occ, np.zeros(3), voxel_size))
    write_sequence_info(SequenceInfo(frames=frames, fps=fps, voxel_size=voxel_size), seq_dir)
    return seq_dir


def voxel_workload(frame: FrameInput, passes: int = 1) -> Pose:
    """The synthetic per-frame work: ``passes`` distance transforms of the voxels; joints at the centroid + offsets.

    Not pose estimation: it stands in for the pipeline's cost when measuring the runner.
    """
    from scipy import ndimage

    voxels = frame.voxels.require_nonempty(frame.source)
    depth = None
    for _ in range(passes):
        depth = ndimage.distance_transform_edt(voxels.occupancy)
    centre = voxels.points.mean(axis=0)
    coverage = float((depth > 1).mean()) if depth is not None else float("nan")
    return Pose(joints=centre + WORKLOAD_OFFSETS, coverage=coverage)


def _synthetic(seq_dir: Path, frames: int, voxel_size: float) -> Path:
    """The synthetic sequence, written unless ``seq_dir`` already holds this one."""
    try:
        info = open_sequence(str(seq_dir)).info
        if info.frames == frames and info.voxel_size == voxel_size:
            return seq_dir
    except ReebposeError:
        pass
    return write_synthetic_sequence(seq_dir, frames, voxel_size)


def cycled_sequence(template: str | Path, seq_dir: str | Path, frames: int) -> Path:
    """A ``frames``-long sequence made of a short one's voxel frames over and over (symlinks, no copies).

    With a rendered clip as ``template`` the pipeline pays its real per-frame cost over as many
    frames as wanted, without rendering them all.
    """
    template, seq_dir = Path(template).resolve(), Path(seq_dir)
    info = read_sequence_info(template)
    (seq_dir / "voxels").mkdir(parents=True, exist_ok=True)
    for i in range(frames):
        link = seq_dir / "voxels" / frame_name(i, ".npz")
        if not link.is_symlink():
            link.symlink_to(template / "voxels" / frame_name(i % info.frames, ".npz"))
    write_sequence_info(dataclasses.replace(info, frames=frames), seq_dir)
    return seq_dir


def pipeline_task(seq_dir: str | Path) -> FrameTask:
    """The real per-frame task of ``reebpose estimate`` (no viewer scene files), its body sized from the sequence."""
    from .jobs import EstimateTask, sequence_body
    from .pipeline import PipelineParams

    return EstimateTask(body=sequence_body(str(Path(seq_dir).resolve()), None, PipelineParams()), scene=False)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dask_cluster(workers: int = 2, nthreads: int = 1, log_dir: str | Path | None = None,
                 timeout: float = 60.0) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """A real Dask cluster on loopback: ``dask scheduler`` and ``workers`` x ``dask worker`` processes.

    Yields (scheduler address, the worker processes); stops them all on exit. Workers
    run without a nanny, so killing one kills it for good (as a crashed machine would).
    """
    distributed = __import__("distributed")
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="reebpose-dask-"))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(Path(__file__).parents[1]), os.environ.get("PYTHONPATH")])))
    address = f"tcp://127.0.0.1:{free_port()}"
    dask = [sys.executable, "-m", "dask"]
    procs: list[subprocess.Popen] = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(log_dir / f"{name}.log", "wb")  # noqa: SIM115 - closed with the process
        procs.append(subprocess.Popen([*dask, *args], env=env, stdout=log, stderr=subprocess.STDOUT))
        log.close()
        return procs[-1]

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard")
        worker_procs = [start(f"worker{i}", "worker", address, "--nthreads", str(nthreads), "--no-dashboard", "--no-nanny",
                              "--host", "127.0.0.1", "--death-timeout", "30") for i in range(workers)]
        with distributed.Client(address, timeout=timeout, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=timeout)
        yield address, worker_procs
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)


def memory_per_worker(out_dir: str | Path, frames: int) -> dict[str, dict[str, float]]:
    """Per worker (host:pid): frames run, peak RSS (MB) after its first tenth of frames and at the end."""
    store = FrameStore(out_dir)
    seen: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for result in store.collect(range(frames)):
        run = _runner(result)
        if "worker" in run:
            seen[run["worker"]].append((result.index, run["peak_rss_mb"]))
    report = {}
    for worker, rows in seen.items():
        rows.sort()
        early = rows[: max(1, len(rows) // 10)]
        report[worker] = {"frames": len(rows), "peak_rss_mb_first_tenth": max(r for _, r in early),
                          "peak_rss_mb_end": max(r for _, r in rows)}
    return report


def _measure(label: str, frame_fn: FrameTask, seq: Path, out: Path, frames: int, workers: int, **kw) -> dict:
    """One timed run. ``busy`` = the workers' summed frame time / (wall time x workers): near 1 when
    the runner keeps every worker busy, whatever else loads the machine (see ``load_before``);
    ``cpu_share_of_frame_time`` < 1 says the frames waited for a core (other processes had it)."""
    load = os.getloadavg()[0]
    summary = run_sequence(seq, out, frame_fn, progress=False, **kw)
    runs = [_runner(r) for r in FrameStore(out).collect(range(frames))]
    busy = sum(r.get("seconds", 0.0) for r in runs)
    cpu = sum(r.get("cpu_seconds", 0.0) for r in runs)
    return {"run": label, "frames": summary.frames, "done": summary.done, "failed": summary.failed,
            "seconds": round(summary.seconds, 2), "frames_per_second": round(summary.frames_per_second, 2),
            "busy": round(busy / (summary.seconds * workers), 3), "cpu_share_of_frame_time": round(cpu / busy, 3),
            "load_before": round(load, 2),
            "workers": memory_per_worker(out, frames)}


def _runner(result) -> dict:
    return (result.pose.extras if result.pose is not None else result.extras).get(RUN_KEY, {})


def run(frame_fn: FrameTask | None = None, frames: int = 1000, voxel_size: float = 0.01, workers: tuple[int, ...] = (1, 2),
        dask_workers: int = 2, seq_dir: str | Path | None = None, work_dir: str | Path | None = None) -> dict:
    """Frames per second of the runner on 1..N local workers and a Dask cluster, and memory per worker.

    ``seq_dir`` defaults to a synthetic sequence of ``frames`` frames written into ``work_dir``
    (a temporary directory by default); ``frame_fn`` to ``voxel_workload``.
    """
    work = Path(work_dir or tempfile.mkdtemp(prefix="reebpose-bench-"))
    seq = Path(seq_dir) if seq_dir else _synthetic(work / "sequence", frames, voxel_size)
    frame_fn = frame_fn or OnFrameInput(partial(voxel_workload, passes=1))
    name = frame_fn
    while hasattr(name, "func") or hasattr(name, "fn"):  # partial / OnFrameInput: name the function inside
        name = getattr(name, "func", None) or name.fn
    name = name if hasattr(name, "__qualname__") else type(name)  # a task object: its class
    report = {"frame_fn": f"{name.__module__}.{name.__qualname__}", "sequence": str(seq), "frames": frames, "voxel_size": voxel_size,
              "cpu_count": os.cpu_count(), "runs": []}
    for n in workers:
        params = SequenceParams(workers=n, assemble_every=0)
        report["runs"].append(_measure(f"local, {n} worker(s)", frame_fn, seq, work / f"out-local-{n}", frames, n, params=params))
    if dask_workers:
        with dask_cluster(dask_workers, log_dir=work) as (address, _):
            report["runs"].append(_measure(f"dask, {dask_workers} worker(s)", frame_fn, seq, work / "out-dask", frames,
                                           dask_workers, params=SequenceParams(assemble_every=0), scheduler=address))
    fps = {r["run"]: r["frames_per_second"] for r in report["runs"]}
    if len(workers) >= 2:
        report["speedup"] = round(fps[f"local, {workers[-1]} worker(s)"] / fps[f"local, {workers[0]} worker(s)"], 2)
    return report


README_START, README_END = "<!-- bench-sequence:start -->", "<!-- bench-sequence:end -->"


def markdown(report: dict) -> str:
    """The report as a README section: one row per run."""
    m = report.get("machine", {})
    lines = [f"`{report.get('command', 'python -m reebpose.bench_sequence')}` on {m.get('cpu', '?')} "
             f"({report['cpu_count']} cores, commit {m.get('commit', '?')}), {report.get('date', '')}: "
             f"{report['frames']} frames at {report['voxel_size'] * 100:g} cm, frame task `{report['frame_fn']}`.", "",
             "| run | frames/s | wall s | speedup | workers busy | CPU share of frame time | load before "
             "| peak RSS per worker, MB (first tenth -> end) |", "|---|---|---|---|---|---|---|---|"]
    base = next((r["frames_per_second"] for r in report["runs"] if r["run"] == "local, 1 worker(s)"), None)
    for r in report["runs"]:
        rss = ", ".join(f"{w['peak_rss_mb_first_tenth']:.0f} -> {w['peak_rss_mb_end']:.0f}" for w in r["workers"].values())
        speedup = f"{r['frames_per_second'] / base:.2f}x" if base else "n/a"
        lines.append(f"| {r['run']} | {r['frames_per_second']:.2f} | {r['seconds']:.1f} | {speedup} "
                     f"| {r['busy']:.2f} | {r['cpu_share_of_frame_time']:.2f} | {r['load_before']:.1f} | {rss} |")
    return "\n".join(lines) + "\n"


FOOTNOTE = ("*speedup*: frames/s over the 1-worker run's; *workers busy*: the workers' summed frame time / "
            "(wall time x workers), 1 = never idle; *CPU share*: CPU time / wall time inside the frames, below 1 "
            "when other processes had the cores (the load average before the run says how many were runnable).\n")


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m reebpose.bench_sequence", description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--voxel-size", type=float, default=0.01)
    parser.add_argument("--passes", type=int, default=1, help="distance transforms per frame of the synthetic workload")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--dask-workers", type=int, default=2, help="0 = skip the Dask run")
    parser.add_argument("--work-dir", default=None, help="keeps the synthetic sequence: a second run reuses it")
    parser.add_argument("--update-readme", nargs="?", const="README.md", metavar="README",
                        help="rewrite the README section between the bench-sequence markers (default: README.md)")
    parser.add_argument("--pipeline", metavar="SEQ", help="time the real pipeline on the voxel frames of the sequence "
                        "directory SEQ (repeated to --frames) instead of the synthetic workload")
    parser.add_argument("--from-json", metavar="REPORT", nargs="+", help="do not measure: render saved reports")
    args = parser.parse_args(argv)
    if args.from_json:
        reports = [json.loads(Path(p).read_text()) for p in args.from_json]
    else:
        reports = [_measured(args, " ".join(["python -m reebpose.bench_sequence", *(argv if argv is not None else sys.argv[1:])]))]
        print(json.dumps(reports[0], indent=1))
    if args.update_readme:
        from .commands.bench import update_readme

        update_readme(Path(args.update_readme), "\n".join([*(markdown(r) for r in reports), FOOTNOTE]), README_START, README_END,
                      heading="## Long sequences: frame-parallel, resumable")
    return 0


def _measured(args, command: str) -> dict:
    import datetime

    from reebpose.bench_sequence import voxel_workload as workload  # by its module name, not __main__, for pickling

    from .commands.bench import machine_info

    started = time.perf_counter()
    work = Path(args.work_dir or tempfile.mkdtemp(prefix="reebpose-bench-"))
    if args.pipeline:
        seq = cycled_sequence(args.pipeline, work / "pipeline-sequence", args.frames)
        task, voxel_size = pipeline_task(seq), read_sequence_info(seq).voxel_size
    else:
        seq, task, voxel_size = None, OnFrameInput(partial(workload, passes=args.passes)), args.voxel_size
    report = run(task, args.frames, voxel_size, tuple(args.workers), args.dask_workers, seq_dir=seq, work_dir=work)
    report.update(bench_seconds=round(time.perf_counter() - started, 1), command=command, machine=machine_info(),
                  date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"))
    return report


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
