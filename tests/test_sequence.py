import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from reebpose.bench_sequence import (
    WORKLOAD_OFFSETS,
    cycled_sequence,
    dask_cluster,
    expected_centroid,
    free_port,
    markdown,
    voxel_workload,
    write_synthetic_sequence,
)
from reebpose.commands.sequence_flags import add_sequence_arguments, sequence_options
from reebpose.config import SequenceParams
from reebpose.errors import FormatError, InputError
from reebpose.sequence import RUN_KEY, OnFrameInput, RunSummary, assemble_outputs, run_sequence
from reebpose.sequence.cluster import run_dask
from sequence_tasks import frame_task

SRC = Path(__file__).parents[1] / "src"
TESTS = Path(__file__).parent
FAST = SequenceParams(workers=2, assemble_every=0, smooth_hz=0)  # the runner's mechanics: the fit's own joints


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    """12 voxel frames of a swaying box at 2 cm; frame 4 is empty."""
    return write_synthetic_sequence(tmp_path_factory.mktemp("seq") / "walk", 12, voxel_size=0.02, empty=(4,))


def poses_without_timings(out: Path) -> list[dict]:
    doc = json.loads((out / "poses.json").read_text())
    frames = doc["frames"]
    for frame in frames:
        frame.pop(RUN_KEY, None)
    return frames


def test_parallel_run_equals_serial_and_finds_the_known_centroids(seq, tmp_path):
    on_frames = OnFrameInput(partial(voxel_workload, passes=0))  # the same work, as a function of one FrameInput
    serial = run_sequence(seq, tmp_path / "serial", on_frames, SequenceParams(workers=1, assemble_every=0, smooth_hz=0), progress=False)
    parallel = run_sequence(seq, tmp_path / "parallel", frame_task, FAST, progress=False)
    assert (serial.done, serial.failed, parallel.done, parallel.failed) == (11, 1, 11, 1)
    frames = poses_without_timings(tmp_path / "parallel")
    assert frames == poses_without_timings(tmp_path / "serial")
    assert [f["index"] for f in frames] == list(range(12))
    for f in frames:
        if f["index"] != 4:
            np.testing.assert_allclose(f["joints"], expected_centroid(f["index"], 0.02) + WORKLOAD_OFFSETS, atol=1e-9)
    assert frames[4]["status"] == "failed" and "no person found" in frames[4]["error"]
    workers = {json.loads(p.read_text())[RUN_KEY]["worker"] for p in (tmp_path / "parallel" / "frames").glob("*.json")}
    assert len(workers) == 2 and str(os.getpid()) not in {w.split(":")[1] for w in workers}
    rows = (tmp_path / "parallel" / "poses.csv").read_text().splitlines()
    assert rows[0].startswith("index,status,coverage,pelvis_x,pelvis_y,pelvis_z,neck_x")
    assert len(rows) == 13 and rows[5].startswith("4,failed,")
    pelvis = [float(v) for v in rows[1].split(",")[3:6]]
    np.testing.assert_allclose(pelvis, expected_centroid(0, 0.02) + WORKLOAD_OFFSETS[0], atol=1e-6)



def test_poses_get_the_joints_filtered_over_the_sequence_and_the_frame_files_keep_the_fits(seq, tmp_path):
    from reebpose.io.sequence import SequenceDir
    from reebpose.smooth import sequence_smoothing

    params = SequenceParams(workers=1, assemble_every=0, smooth_hz=2.0, smooth_median=0.1)
    run_sequence(seq, tmp_path / "out", OnFrameInput(partial(voxel_workload, passes=0)), params, progress=False)
    frames = poses_without_timings(tmp_path / "out")
    fitted = np.full((12, 15, 3), np.nan)
    for f in frames:
        if f["index"] != 4:
            fitted[f["index"]] = json.loads((tmp_path / "out" / "frames" / f"{f['index']:06d}.json").read_text())["joints"]
            assert f["smoothed_hz"] == 2.0
    np.testing.assert_allclose(fitted[3], expected_centroid(3, 0.02) + WORKLOAD_OFFSETS, atol=1e-9)  # the fit's own
    want, _ = sequence_smoothing(fitted, SequenceDir(seq).info.fps, params)  # frame 4 failed: frames 0-3 and 5-11 are two runs
    for f in frames:
        if f["index"] != 4:
            np.testing.assert_allclose(f["joints"], want[f["index"]], atol=1e-9)
    assert not np.allclose(want[[0, 1, 2, 3, 5, 6]], fitted[[0, 1, 2, 3, 5, 6]], atol=1e-4)  # it did filter
    assert frames[4]["status"] == "failed"

def test_a_frame_with_a_bug_fails_alone_and_the_summary_says_so(seq, tmp_path):
    summary = run_sequence(seq, tmp_path, partial(frame_task, raise_on=(2,)), FAST, progress=False, frames=[0, 2, 4, 5])
    assert (summary.frames, summary.done, summary.failed, summary.skipped) == (4, 2, 2, 0)
    assert summary.failures[2].startswith("KeyError: 'no such key 2' (at sequence_tasks.py:")
    text = summary.format()
    assert text.startswith("4 frames: 2 done, 2 failed, 0 skipped (resume), ")
    assert "frame 4 failed: " in text and "000004.npz: no person found" in text
    frames = json.loads((tmp_path / "poses.json").read_text())["frames"]
    assert [f["index"] for f in frames] == [0, 2, 4, 5]
    assert tmp_path / "poses.bvh" in summary.outputs and "Frames: 4" in (tmp_path / "poses.bvh").read_text()
    assert [f.get("bvh_filled_from") for f in frames] == [None, 0, 5, None]  # the nearest good frame

def test_a_killed_worker_costs_only_its_frame_which_is_retried(seq, tmp_path):
    task = partial(frame_task, kill_once=(3, 7), marker_dir=str(tmp_path))
    summary = run_sequence(seq, tmp_path / "out", task, FAST, progress=False)
    assert sorted(summary.failures) == [4] and summary.done == 11
    assert (tmp_path / "killed-3").exists() and (tmp_path / "killed-7").exists()
    rerun = json.loads((tmp_path / "out" / "frames" / "000003.json").read_text())
    assert rerun[RUN_KEY]["worker"].split(":")[1] != (tmp_path / "killed-3").read_text()


def test_a_frame_whose_worker_dies_twice_is_failed_with_the_reason(seq, tmp_path):
    summary = run_sequence(seq, tmp_path, partial(frame_task, kill_always=(5,)), FAST, progress=False)
    assert sorted(summary.failures) == [4, 5] and summary.done == 10
    assert summary.failures[5] == ("the worker process died running this frame, 2 times "
                                   "(last: killed by signal 9 (SIGKILL: killed, or out of memory))")


def _wait_for_files(directory: Path, count: int, timeout: float, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout
    while len(list(directory.glob("[0-9]*.json"))) < count:
        if time.monotonic() > deadline or (proc is not None and proc.poll() is not None):
            raise AssertionError(f"{directory}: fewer than {count} frame files after {timeout} s")
        time.sleep(0.02)


def test_a_run_killed_part_way_resumes_to_the_same_poses(seq, tmp_path):
    run_sequence(seq, tmp_path / "whole", frame_task, FAST, progress=False)
    out = tmp_path / "crashed"
    script = ("import sys; from functools import partial; from sequence_tasks import frame_task; "
              "from reebpose.config import SequenceParams; from reebpose.sequence import run_sequence; "
              "run_sequence(sys.argv[1], sys.argv[2], partial(frame_task, delay=0.3), SequenceParams(workers=2, assemble_every=0.1, smooth_hz=0), "
              "progress=False)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), str(TESTS)]))
    proc = subprocess.Popen([sys.executable, "-c", script, str(seq), str(out)], env=env, start_new_session=True)
    try:
        _wait_for_files(out / "frames", 4, timeout=30, proc=proc)
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its workers, at once: as a power cut would
    finally:
        proc.kill()
        proc.wait(timeout=10)
    kept = len(list((out / "frames").glob("[0-9]*.json")))
    assert 4 <= kept < 12 and not list((out / "frames").glob(".*"))  # no half-written file left behind
    mid_run = json.loads((out / "poses.json").read_text())["frames"]  # assembled while the run went on
    assert len(mid_run) == 12 and 1 <= sum(f["status"] == "ok" for f in mid_run) <= kept
    assert "not estimated: the run stopped before this frame" in {f.get("error") for f in mid_run}
    summary = run_sequence(seq, out, frame_task, FAST, resume=True, progress=False)
    assert summary.skipped + summary.done + summary.failed == 12 and summary.skipped >= kept - 1
    assert poses_without_timings(out) == poses_without_timings(tmp_path / "whole")


def test_resume_refuses_an_output_of_another_sequence(seq, tmp_path):
    other = write_synthetic_sequence(tmp_path / "other", 3, voxel_size=0.02)
    run_sequence(other, tmp_path / "out", frame_task, FAST, progress=False)
    with pytest.raises(InputError, match=r"cannot resume: it holds a run of .*other. \(3 frames\)"):
        run_sequence(seq, tmp_path / "out", frame_task, FAST, resume=True, progress=False)


def test_missing_frame_files_stop_the_run_before_it_starts(tmp_path):
    seq = write_synthetic_sequence(tmp_path / "seq", 3, voxel_size=0.02)
    (seq / "voxels" / "000001.npz").unlink()
    with pytest.raises(FormatError, match=r"1 frame file\(s\) missing, first voxels/000001.npz; .* give --skip-missing"):
        run_sequence(seq, tmp_path / "out", frame_task, FAST, progress=False)
    assert not (tmp_path / "out" / "frames").exists()


def test_a_dropped_frame_fails_alone_when_asked_to_skip_missing_files(tmp_path, capsys):
    """A studio's dropped frame: with --skip-missing the others are estimated (the body measured on the frames that
    are there) and the missing one fails, its file named; `reebpose check` names it as a bad frame."""
    from reebpose import cli

    seq = write_synthetic_sequence(tmp_path / "seq", 4, voxel_size=0.02)
    (seq / "voxels" / "000001.npz").unlink()
    summary = run_sequence(seq, tmp_path / "out", frame_task, replace(FAST, skip_missing=True), progress=False)
    assert summary.done == 3 and list(summary.failures) == [1]
    assert summary.failures[1] == f"{seq / 'voxels' / '000001.npz'}: missing; sequence.json says \"frames\": 4"
    frames = json.loads((tmp_path / "out" / "poses.json").read_text())["frames"]
    assert [f["status"] for f in frames] == ["ok", "failed", "ok", "ok"]
    out = tmp_path / "estimated"
    assert cli.main(["estimate", str(seq), "-o", str(out), "--skip-missing", "--workers", "1", "--no-progress", "--no-scene"]) == 0
    frames = json.loads((out / "poses.json").read_text())["frames"]
    assert [f["status"] for f in frames] == ["ok", "failed", "ok", "ok"] and "000001.npz: missing" in frames[1]["error"]
    assert cli.main(["estimate", str(seq), "-o", str(tmp_path / "stopped"), "--no-progress"]) == 1
    assert "give --skip-missing" in capsys.readouterr().err
    assert cli.main(["check", str(seq)]) == 1
    err = capsys.readouterr().err
    assert "frame 1: " in err and "000001.npz: missing" in err and "unless given --skip-missing" in err
    # an unreadable frame the body is measured on (the first always is) fails alone too: it stopped the run before
    (seq / "voxels" / "000000.npz").write_bytes(b"not an npz")
    assert cli.main(["estimate", str(seq), "-o", str(out), "--skip-missing", "--workers", "1", "--no-progress", "--no-scene"]) == 0
    frames = json.loads((out / "poses.json").read_text())["frames"]
    assert [f["status"] for f in frames] == ["failed", "failed", "ok", "ok"] and "not a valid voxel .npz" in frames[0]["error"]


def test_outputs_assembled_mid_run_list_the_frames_not_done_yet(seq, tmp_path):
    run_sequence(seq, tmp_path, frame_task, FAST, progress=False, frames=[0, 1])
    (tmp_path / "frames" / "000001.json").unlink()  # as if frame 1 were still running
    written, _ = assemble_outputs(tmp_path)
    frames = json.loads(written[0].read_text())["frames"]
    assert [(f["index"], f["status"]) for f in frames[:3]] == [(0, "ok"), (1, "failed"), (2, "failed")]
    assert frames[1]["error"] == "not estimated: the run stopped before this frame" and len(frames) == 12
    (tmp_path / "frames" / "000000.json").unlink()
    written, notes = assemble_outputs(tmp_path)
    assert notes == ["poses.bvh not written: poses.bvh: none of the 12 frames has a pose, so there is nothing to export"]
    assert not (tmp_path / "poses.bvh").exists() and tmp_path / "poses.bvh" not in written


def test_a_task_that_cannot_start_in_a_worker_is_an_error_not_failed_frames(seq, tmp_path):
    with pytest.raises(InputError, match="must be picklable"):
        run_sequence(seq, tmp_path, lambda source, index: None, FAST, progress=False)


def test_the_flags_build_the_run_options():
    parser = argparse.ArgumentParser()
    add_sequence_arguments(parser)
    opts = sequence_options(parser.parse_args(["--workers", "3", "--scheduler", "tcp://127.0.0.1:8786", "--resume"]))
    assert opts == {"params": SequenceParams(workers=3), "scheduler": "tcp://127.0.0.1:8786", "resume": True, "progress": True}
    assert sequence_options(parser.parse_args([]))["params"] == SequenceParams()


def test_a_dask_cluster_losing_a_worker_mid_run_gets_every_frame(seq, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(SRC), str(TESTS)]))
    with dask_cluster(workers=2, log_dir=tmp_path) as (address, workers):
        out = tmp_path / "out"
        killer = threading.Thread(target=_kill_after, args=(out / "frames", 3, workers[0]), daemon=True)
        killer.start()
        task = partial(frame_task, delay=0.2, started_dir=str(tmp_path))
        summary = run_sequence(seq, out, task, FAST, scheduler=address, progress=False)
        killer.join(timeout=30)
        assert workers[0].poll() == -signal.SIGKILL
    assert isinstance(summary, RunSummary) and sorted(summary.failures) == [4] and summary.done == 11
    ran_on = {int(p.stem): json.loads(p.read_text())[RUN_KEY]["worker"].split(":")[1] for p in (out / "frames").glob("*.json")}
    killed = str(workers[0].pid)
    lost = [int(p.name.split("-")[1]) for p in tmp_path.glob(f"started-*-{killed}")]
    assert killed in ran_on.values()  # the killed worker had finished frames before
    assert any(ran_on[i] != killed for i in lost)  # ... and the frame it was running was done by the other one


def _kill_after(frames_dir: Path, count: int, proc: subprocess.Popen) -> None:
    _wait_for_files(frames_dir, count, timeout=60)
    proc.send_signal(signal.SIGKILL)


def test_an_unreachable_scheduler_is_an_error_naming_it():
    pytest.importorskip("distributed")
    address = f"tcp://127.0.0.1:{free_port()}"
    with pytest.raises(InputError, match=f"cannot reach the Dask scheduler at '{address}'"):
        next(run_dask(frame_task, "unused", [0], address, connect_timeout=1.0))


def test_a_cycled_sequence_repeats_the_template_frames(seq, tmp_path):
    long = cycled_sequence(seq, tmp_path / "long", 30)
    assert json.loads((long / "sequence.json").read_text())["frames"] == 30
    assert (long / "voxels" / "000025.npz").resolve() == (seq / "voxels" / "000001.npz").resolve()


def test_bench_figures_are_rendered_from_the_report():
    run = {"frames": 10, "done": 10, "failed": 0, "busy": 0.9, "cpu_share_of_frame_time": 0.5, "load_before": 1.0,
           "workers": {"h:1": {"frames": 10, "peak_rss_mb_first_tenth": 90.2, "peak_rss_mb_end": 91.0}}}
    report = {"frames": 10, "voxel_size": 0.01, "cpu_count": 2, "frame_fn": "f", "runs": [
        {**run, "run": "local, 1 worker(s)", "seconds": 10.0, "frames_per_second": 1.0},
        {**run, "run": "local, 2 worker(s)", "seconds": 5.5, "frames_per_second": 1.82}]}
    rows = markdown(report).splitlines()
    assert rows[-1] == "| local, 2 worker(s) | 1.82 | 5.5 | 1.82x | 0.90 | 0.50 | 1.0 | 90 -> 91 |"


def test_frames_run_again_replace_only_the_files_of_those_that_come_out_ok(seq, tmp_path):
    from reebpose.sequence import rerun_frames

    out = tmp_path / "out"
    run_sequence(seq, out, frame_task, FAST, progress=False)
    before = {i: (out / "frames" / f"{i:06d}.json").read_text() for i in range(12)}
    # frame 2 raises this time, frame 4 (empty) fails again: both keep the files they had
    written, failures, notes = rerun_frames(seq, out, partial(frame_task, raise_on=(2,)), [1, 2, 4], FAST, progress=False)
    assert written == [1] and sorted(failures) == [2, 4] and "KeyError" in failures[2]
    after = {i: (out / "frames" / f"{i:06d}.json").read_text() for i in range(12)}
    assert after[1] != before[1]  # rewritten (its runner record is new)...
    assert json.loads(after[1])["joints"] == json.loads(before[1])["joints"]  # ...with the same pose
    assert all(after[i] == before[i] for i in range(12) if i != 1)
    assert [f["status"] for f in json.loads((out / "poses.json").read_text())["frames"]][:5] == ["ok"] * 4 + ["failed"]
    with pytest.raises(InputError, match="not the output of a sequence run"):
        rerun_frames(seq, tmp_path / "nothing", frame_task, [1], FAST, progress=False)


def test_a_runs_up_is_sequence_jsons_else_its_own(tmp_path):
    """``FrameStore.run_up``: what sequence.json says, else the up the run found or was told (run.json), else the
    source's sequence.json (for commands given only OUT, as `reebpose figure`), else None."""
    from reebpose.core import SequenceInfo
    from reebpose.io.sequence import read_sequence_info, write_sequence_info
    from reebpose.sequence.store import FrameStore

    seq = write_synthetic_sequence(tmp_path / "seq", 2, voxel_size=0.02)
    write_sequence_info(replace(read_sequence_info(seq), up="z"), seq)
    store = FrameStore(tmp_path / "out")
    assert store.run_up() is None  # no run yet
    store.start(str(seq), 2, resume=False, up="-y")
    assert store.run_up() == "-y" and store.run_up(SequenceInfo(frames=2, up="x")) == "x"
    store.start(str(seq), 2, resume=False)
    assert store.run_up() == "z"  # read from the source's sequence.json
    store.start(str(tmp_path / "gone"), 2, resume=False)
    assert store.run_up() is None
