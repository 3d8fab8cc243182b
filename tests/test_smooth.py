"""The joints' trajectories filtered over a sequence: known signals in, known answers out."""

import numpy as np
import pytest

from reebpose.config import SequenceParams
from reebpose.core import FrameResult, Pose
from reebpose.errors import InputError
from reebpose.smooth import (
    check_params,
    end_jumps,
    good_runs,
    median_width,
    sequence_smoothing,
    smooth_joints,
    smooth_results,
)

FPS = 30.0


def _trajectory(frames: int = 90, hz: float = 0.5, noise: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(F, 2, 3) two joints on a slow sine (0.1 m, ``hz``) and the same with white noise of ``noise`` m."""
    t = np.arange(frames) / FPS
    clean = np.zeros((frames, 2, 3))
    clean[:, 0, 0] = 0.1 * np.sin(2 * np.pi * hz * t)
    clean[:, 1] = clean[:, 0] + [0.0, 0.3, 1.0]
    return clean, clean + noise * np.random.default_rng(seed).standard_normal(clean.shape)


def test_runs_are_consecutive_good_frames_broken_by_a_failure_or_a_gap_in_the_indices():
    ok = np.array([True, True, False, True, True, True, True])
    assert good_runs(ok) == [slice(0, 2), slice(3, 7)]
    assert good_runs(ok, np.array([0, 1, 2, 3, 4, 8, 9])) == [slice(0, 2), slice(3, 5), slice(5, 7)]
    assert good_runs(np.zeros(3, bool)) == [] and good_runs(np.ones(1, bool)) == [slice(0, 1)]


def test_the_median_is_a_whole_odd_number_of_frames_wide():
    assert (median_width(30, 0.1), median_width(10, 0.1), median_width(60, 0.1), median_width(20, 0.1), median_width(30, 0)) == (3, 1, 5, 1, 1)


def test_a_slow_motion_passes_and_the_jitter_goes():
    clean, noisy = _trajectory(noise=0.02)
    out = smooth_joints(noisy, FPS, 4.0, 0.1)[0]
    rms = lambda a: float(np.sqrt(np.mean((a - clean) ** 2)))  # noqa: E731
    assert rms(out) < 0.55 * rms(noisy)  # white noise spreads over 0-15 Hz at 30 fps: about sqrt(4 / 15) = 0.52 passes 4 Hz
    passed = smooth_joints(clean, FPS, 4.0, 0.1)[0]
    assert np.abs(passed - clean).max() < 0.002  # a 0.5 Hz sine of 10 cm moves by under 2 mm, ends included


def test_a_single_frame_outlier_is_taken_out_not_spread():
    clean, _ = _trajectory()
    spiked = clean.copy()
    spiked[40, 0] += [0.5, 0.0, 0.0]  # one frame 50 cm off
    with_median = smooth_joints(spiked, FPS, 4.0, 0.1)[0]
    assert np.abs(with_median - clean).max() < 0.005
    without = smooth_joints(spiked, FPS, 4.0, 0.0)[0]  # the low-pass alone shares it with the frames around
    assert np.abs(without[37:44, 0, 0] - clean[37:44, 0, 0]).min() > 0.01  # 3 frames each way



def test_a_first_frame_in_another_pose_is_left_out_not_spread_into_the_next():
    clean, _ = _trajectory()
    calibrated = clean.copy()
    calibrated[0] += [0.0, 0.0, 0.4]  # a clip's calibration pose: 40 cm from the motion's first frame, 12 m/s
    assert end_jumps(calibrated, FPS, 6.0) == (True, False) and end_jumps(clean, FPS, 6.0) == (False, False)
    out = smooth_joints(calibrated, FPS, 4.0, 0.1, jump_speed=6.0)[0]
    np.testing.assert_array_equal(out[0], calibrated[0])
    np.testing.assert_allclose(out[1:], smooth_joints(clean[1:], FPS, 4.0, 0.1)[0])
    spread = smooth_joints(calibrated, FPS, 4.0, 0.1)[0]  # without the test the jump leaks into the frames after it
    assert np.abs(spread[1:4, :, 2] - clean[1:4, :, 2]).max() > 0.05

def test_failed_frames_stay_failed_and_each_run_is_filtered_on_its_own():
    clean, _ = _trajectory(60)
    stepped = clean.copy()
    stepped[30:] += [0.0, 0.0, 0.4]  # the person jumps 40 cm while frame 29 failed
    stepped[29] = np.nan
    out = smooth_joints(stepped, FPS, 4.0, 0.1)[0]
    assert np.isnan(out[29]).all()
    np.testing.assert_allclose(out[:29], smooth_joints(stepped[:29], FPS, 4.0, 0.1)[0])
    np.testing.assert_allclose(out[30:], smooth_joints(stepped[30:], FPS, 4.0, 0.1)[0])
    assert np.abs(out[30:, :, 2] - stepped[30:, :, 2]).max() < 0.002  # no frame of the run before leaks into it


def test_a_cut_off_over_the_nyquist_frequency_only_takes_the_median_and_bad_values_are_refused():
    _, noisy = _trajectory(noise=0.02)
    np.testing.assert_array_equal(smooth_joints(noisy, 10.0, 6.0, 0.0)[0], noisy)  # 6 Hz >= 10 fps / 2
    with pytest.raises(InputError, match=r"\(F, J, 3\) joints, got shape \(90, 6\)"):
        smooth_joints(noisy.reshape(90, 6), FPS, 4.0)[0]
    with pytest.raises(InputError, match="a cut-off > 0 Hz"):
        smooth_joints(noisy, FPS, 0.0)[0]


def test_results_get_filtered_joints_and_a_mark_the_failed_and_the_cylinders_stay():
    _, noisy = _trajectory(12, noise=0.01)
    joints = np.repeat(noisy[:, :1], 15, axis=1)
    results = [FrameResult(index=i, status="ok", pose=Pose(joints[i], (), 0.8, {"overlap": 0.6})) for i in range(12)]
    results[5] = FrameResult(index=5, status="failed", error="no person found")
    params = SequenceParams(smooth_hz=4.0, smooth_median=0.1)
    out = smooth_results(results, FPS, params)
    want = sequence_smoothing(np.where(np.arange(12)[:, None, None] == 5, np.nan, joints), FPS, params)[0]
    for r, w in zip(out, want):
        if r.index == 5:
            assert r.status == "failed" and r.pose is None
        else:
            np.testing.assert_allclose(r.pose.joints, w)
            assert r.pose.extras == {"overlap": 0.6, "smoothed_hz": 4.0} and r.pose.cylinders == ()
    assert smooth_results(results, FPS, SequenceParams(smooth_hz=0)) == results


def test_settings_that_cannot_work_are_refused_before_a_run():
    check_params(SequenceParams())
    check_params(SequenceParams(smooth_hz=0))
    for bad in ({"smooth_hz": -1.0}, {"smooth_median": -0.1}, {"smooth_jump_speed": 0.0}, {"smooth_hz": float("nan")},
                {"smooth_outlier": -0.1}):
        with pytest.raises(InputError, match="--smooth-hz must be >= 0 Hz"):
            check_params(SequenceParams(**bad))


def test_a_misfit_run_of_frames_is_replaced_by_the_trajectory_around_it():
    clean, noisy = _trajectory(90, noise=0.005)
    wrong = noisy.copy()
    wrong[44:47] += [0.4, 0.0, 0.0]  # three frames fitted 40 cm off: more than a 3-frame median takes out
    out, replaced = smooth_joints(wrong, FPS, 4.0, 0.1, outlier=0.1)
    # the three, and the frame either side that the filtered trajectory was pulled from (interpolated from the rest)
    assert np.flatnonzero(replaced).tolist() == [43, 44, 45, 46, 47]
    assert np.abs(out - clean).max() < 0.02
    spread, none = smooth_joints(wrong, FPS, 4.0, 0.1)  # the filter alone shares the 40 cm with the frames around
    assert not none.any() and np.abs(spread[42:49, 0, 0] - clean[42:49, 0, 0]).max() > 0.1
    kept, _ = smooth_joints(noisy, FPS, 4.0, 0.1, outlier=0.1)  # nothing that far off: the same as without the test
    np.testing.assert_array_equal(kept, smooth_joints(noisy, FPS, 4.0, 0.1)[0])
    joints, marked = sequence_smoothing(wrong, FPS, SequenceParams(smooth_hz=4.0, smooth_median=0.1, smooth_outlier=0.1))
    np.testing.assert_array_equal(joints, out)
    np.testing.assert_array_equal(marked, replaced)


def test_the_store_writes_the_filtered_joints_and_names_the_misfits(tmp_path):
    from reebpose.core import SequenceInfo
    from reebpose.io.poses import read_poses_json
    from reebpose.sequence.store import FrameStore

    _, noisy = _trajectory(40, noise=0.005)
    joints = np.repeat(noisy[:, :1], 15, axis=1)
    joints[20] += [0.5, 0.0, 0.0]  # one frame fitted 50 cm off
    joints[21] += [0.5, 0.0, 0.0]  # and the next: more than the median takes out
    store = FrameStore(tmp_path)
    store.start("seq", 40, resume=False)
    for i in range(40):
        store.write(FrameResult(index=i, status="ok", pose=Pose(joints[i], (), 0.8, {"overlap": 0.6})))
    _, notes = store.assemble(range(40), SequenceInfo(frames=40, fps=FPS), sequence=SequenceParams(relabel_sides=False))
    _, back = read_poses_json(tmp_path / "poses.json")
    marked = [r.index for r in back if r.pose.extras.get("interpolated")]
    assert {20, 21} <= set(marked) and len(marked) <= 4
    assert any(n.startswith(f"{len(marked)} frames taken for misfits") for n in notes)
    assert all(r.pose.extras["smoothed_hz"] == 4.0 for r in back)
    assert np.abs(back[20].pose.joints[:, 0] - noisy[20, 0, 0]).max() < 0.05
    np.testing.assert_array_equal(store.read(20).pose.joints, joints[20])  # the frame file keeps the fit's
