"""metrics.py against hand-computed answers on a simple standing skeleton."""

import numpy as np
import pytest

from _poses import TRUTH
from reebpose import metrics
from reebpose.core import JOINT_INDEX, JOINT_NAMES, FrameResult, Pose
from reebpose.errors import FormatError


def frames(*poses):
    return np.stack(poses)


def test_a_pose_off_by_a_known_offset():
    truth = frames(TRUTH)
    ev = metrics.evaluate(truth + [0.036, 0.048, 0.0], truth)  # |offset| = 60 mm exactly
    assert ev.mpjpe_mm == pytest.approx(60.0)
    assert all(v == pytest.approx(60.0) for v in ev.per_joint_mm.values())
    assert ev.per_joint_bias_mm["head"] == pytest.approx([36.0, 48.0, 0.0])  # a constant offset is all bias
    assert ev.pck == {"50mm": 0.0, "100mm": 1.0, "150mm": 1.0}
    # every limb's ends are 60 mm off; the shortest limb (head, 0.25 m) allows 125 mm
    assert ev.pcp == 1.0 and ev.failed == 0
    assert ev.swapped == {"arms": 0, "legs": 0}


def test_one_joint_off_counts_in_its_joint_and_its_limb():
    pred = TRUTH.copy()
    pred[JOINT_INDEX["left_wrist"]] += [0, 0.3, 0]  # 300 mm
    ev = metrics.evaluate(frames(pred), frames(TRUTH))
    assert ev.mpjpe_mm == pytest.approx(300.0 / 15)
    assert ev.per_joint_mm["left_wrist"] == pytest.approx(300.0)
    assert ev.per_joint_mm["left_elbow"] == 0.0
    assert ev.pck["150mm"] == pytest.approx(14 / 15)
    # forearm: mean end error 150 mm > half of 250 mm; every other limb is exact
    assert ev.per_limb_pcp["left_forearm"] == 0.0
    assert ev.pcp == pytest.approx(0.9)


def test_a_left_right_swap_is_detected_and_scored():
    ev = metrics.evaluate(frames(metrics.swap_left_right(TRUTH)), frames(TRUTH))
    assert ev.swapped == {"arms": 1, "legs": 1} and ev.swapped_frames == {"arms": [0], "legs": [0]}
    # arm joints 0.4 m off (shoulders 0.4 apart), leg joints 0.2 m, the 3 mid joints 0
    assert ev.mpjpe_mm == pytest.approx((6 * 400 + 6 * 200) / 15)
    assert ev.per_joint_bias_mm["left_wrist"] == pytest.approx([-400.0, 0.0, 0.0])
    # legs: 200 mm mean end error <= 225 mm (half of 0.45 m) pass; arms fail; torso and head pass
    assert ev.per_limb_pcp["left_thigh"] == 1.0 and ev.per_limb_pcp["left_upper_arm"] == 0.0
    assert ev.pcp == pytest.approx(0.6)


def test_a_swapped_arm_pair_only_flags_the_arms():
    pred = TRUTH.copy()
    arms = [JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("shoulder", "elbow", "wrist")]
    pred[arms] = metrics.swap_left_right(TRUTH)[arms]
    assert metrics.detect_swaps(frames(pred), frames(TRUTH)).tolist() == [[True, False]]


def test_a_failed_frame_counts_as_wrong_but_not_in_mpjpe():
    pred = frames(TRUTH + [0, 0, 0.01], np.full_like(TRUTH, np.nan), TRUTH)
    ev = metrics.evaluate(pred, frames(TRUTH, TRUTH, TRUTH), frame_coverage=[0.8, np.nan, 0.9], indices=[10, 11, 12])
    assert ev.failed == 1
    assert ev.mpjpe_mm == pytest.approx(10.0 / 2)  # frames 10 (10 mm) and 12 (0 mm)
    assert ev.pck["50mm"] == pytest.approx(2 / 3)
    assert ev.pcp == pytest.approx(2 / 3)
    assert np.isnan(ev.worst[0]["error_mm"])
    assert [w["index"] for w in ev.worst] == [11, 10, 12]
    assert ev.coverage_min == pytest.approx(0.8) and ev.coverage_median == pytest.approx(0.85)
    d = ev.to_dict()
    assert d["worst"][0]["error_mm"] is None and d["frame_error_mm"][1] is None
    assert d["frame_error_mm"][0] == pytest.approx(10.0)


def test_stack_results_marks_failed_frames_with_nan():
    results = [FrameResult(0, "ok", Pose(TRUTH, coverage=0.7)), FrameResult(1, "failed", error="empty grid")]
    pred, cov = metrics.stack_results(results)
    assert np.array_equal(pred[0], TRUTH) and np.isnan(pred[1]).all()
    assert cov[0] == 0.7 and np.isnan(cov[1])


def test_mismatched_shapes_say_what_came():
    with pytest.raises(FormatError, match=r"\(frames, 15, 3\), got \(2, 15, 3\) and \(1, 15, 3\)"):
        metrics.joint_errors(frames(TRUTH, TRUTH), frames(TRUTH))


def test_swap_order_is_an_involution_that_keeps_the_middle():
    order = metrics.SWAP_ORDER
    assert np.array_equal(order[order], np.arange(15))
    assert [JOINT_NAMES[i] for i in order[:3]] == ["pelvis", "neck", "head"]
    assert JOINT_NAMES[order[JOINT_INDEX["left_knee"]]] == "right_knee"


def test_evaluate_results_matches_frames_by_index():
    from reebpose.core import GroundTruth

    truth = GroundTruth(np.stack([TRUTH, TRUTH + [0, 0, 0.5], TRUTH]))
    results = [FrameResult(1, "ok", Pose(TRUTH + [0, 0, 0.52])), FrameResult(2, "failed", error="x")]
    ev = metrics.evaluate_results(results, truth)
    assert ev.frames == 2 and ev.failed == 1 and ev.mpjpe_mm == pytest.approx(20.0)
    with pytest.raises(FormatError, match=r"frames \[3\] that the ground truth \(frames 0..2\) lacks"):
        metrics.evaluate_results([FrameResult(3, "ok", Pose(TRUTH))], truth)


def test_coverage_is_the_share_of_voxels_inside_the_cylinders():
    from reebpose.core import Cylinder, Voxels

    voxels = Voxels(np.ones((10, 10, 20), bool), origin=(0.0, 0.0, 0.0), spacing=0.01)  # z centres 0 .. 0.19
    lower = Cylinder("lower", np.array([0.045, 0.045, -0.005]), np.array([0.045, 0.045, 0.0945]), radius=1.0)
    assert metrics.coverage(voxels, [lower]) == pytest.approx(0.5)  # layers z = 0 .. 0.09 of 20
    assert metrics.coverage(voxels, []) == 0.0


def _known_state(name="kick"):
    from figure import posed_state
    from reebpose.body import default_body

    return posed_state(default_body(1.75), name)


def test_the_model_posed_to_its_own_joints_finds_them():
    from reebpose.kinematics import fit_to_joints

    state = _known_state()
    got = fit_to_joints(state.body, state.joints())  # started from the joints alone
    assert np.linalg.norm(got.joints() - state.joints(), axis=1).max() < 1e-4
    np.testing.assert_allclose(got.root, state.root, atol=1e-4)


def test_error_sources_name_what_the_fit_got_wrong():
    from reebpose.kinematics import rotation_between

    truth_state = _known_state()
    truth = truth_state.joints()
    moved = truth_state.copy()
    moved.root = moved.root + [0.03, 0.0, 0.0]  # the whole body 3 cm aside: every joint 30 mm off
    got = metrics.error_sources(moved, truth)
    assert abs(got["fit"] - 0.03) < 1e-6 and got["floor"] < 1e-4 and abs(got["root"] - 0.03) < 1e-4
    assert all(abs(v) < 1e-4 for k, v in got.items() if k not in ("fit", "root", "torso"))
    assert abs(got["torso"] - 0.03) < 1e-4
    bent = truth_state.copy()
    bent.dirs[8] = rotation_between([0, 0, 1.0], [0, np.sin(0.2), np.cos(0.2)]) @ bent.dirs[8]  # the left shank 11 deg off
    got = metrics.error_sources(bent, truth)
    assert got["left_shank"] > 0.004 and abs(got["left_shank"] - got["fit"]) < 1e-4  # only the ankle moved
    assert abs(got["root"]) < 1e-4 and abs(got["left_thigh"]) < 1e-4 and abs(got["torso"]) < 1e-4
    assert abs(got["limbs"] - got["left_shank"]) < 1e-9
