"""reebpose evaluate on files written by hand in the formats.md layout, against hand-computed figures."""

import json

import numpy as np
import pytest

from _poses import TRUTH
from reebpose import cli, metrics
from reebpose.core import JOINT_NAMES


def _write_inputs(tmp_path):
    pytest.importorskip("reebpose.io.poses", reason="needs reebpose.io.poses (the poses.json reader, io branch)")
    pytest.importorskip("reebpose.io.ground_truth", reason="needs reebpose.io.ground_truth (io branch)")
    out, seq = tmp_path / "out", tmp_path / "seq"
    out.mkdir(), seq.mkdir()
    frames = [
        {"index": 0, "status": "ok", "joints": (TRUTH + [0.036, 0.048, 0.0]).tolist(), "coverage": 0.84},  # 60 mm off
        {"index": 1, "status": "ok", "joints": metrics.swap_left_right(TRUTH).tolist(), "coverage": 0.81},
        {"index": 2, "status": "failed", "error": "no person found: the voxel grid is empty"},
    ]
    (out / "poses.json").write_text(json.dumps({"format": "reebpose-poses", "version": 1,
                                                "joint_names": list(JOINT_NAMES), "fps": 30.0, "frames": frames}))
    (seq / "ground_truth.json").write_text(json.dumps({"format": "reebpose-joints", "version": 1,
                                                       "joint_names": list(JOINT_NAMES), "frames": [TRUTH.tolist()] * 3}))
    return out, seq


def test_evaluate_prints_and_writes_the_hand_computed_figures(tmp_path, capsys):
    out, seq = _write_inputs(tmp_path)
    assert cli.main(["evaluate", str(out), str(seq), "--json", str(tmp_path / "ev.json")]) == 0
    text = capsys.readouterr().out
    # frame 0: 60 mm everywhere; frame 1 (swapped): arm joints 400 mm, leg joints 200 mm, the mid three 0
    assert "MPJPE   150.0 mm" in text and "failed 1" in text
    assert "@50mm   6.7%  @100mm  40.0%  @150mm  40.0%" in text  # 3, 18 and 18 of 45 joints
    assert "PCP    53.3%" in text  # 10 + 6 of 30 limbs
    assert "arms in 1 frames, legs in 1" in text and "worst frames: 2 (failed), 1 (240 mm), 0 (60 mm)" in text
    ev = json.loads((tmp_path / "ev.json").read_text())
    assert ev["mpjpe_mm"] == pytest.approx(150.0) and ev["failed"] == 1
    assert ev["per_joint_mm"]["left_wrist"] == pytest.approx(230.0) and ev["per_joint_mm"]["head"] == pytest.approx(30.0)
    assert ev["coverage_min"] == pytest.approx(0.81) and ev["coverage_median"] == pytest.approx(0.825)
    assert ev["frame_error_mm"][2] is None and ev["worst"][0] == {"index": 2, "error_mm": None}
    assert (out / "error_per_frame.png").stat().st_size > 5000


def test_evaluate_refuses_poses_beyond_the_ground_truth(tmp_path, capsys):
    out, seq = _write_inputs(tmp_path)
    gt = json.loads((seq / "ground_truth.json").read_text())
    gt["frames"] = gt["frames"][:2]
    (seq / "ground_truth.json").write_text(json.dumps(gt))
    assert cli.main(["evaluate", str(out / "poses.json"), str(seq / "ground_truth.json"), "--no-plot"]) == 1
    assert "frames [2] that the ground truth (frames 0..1) lacks" in capsys.readouterr().err
    assert not (out / "error_per_frame.png").exists()


def test_hand_values_hold_without_the_files():
    pred = np.stack([TRUTH + [0.036, 0.048, 0.0], metrics.swap_left_right(TRUTH), np.full_like(TRUTH, np.nan)])
    ev = metrics.evaluate(pred, np.stack([TRUTH] * 3))
    assert ev.mpjpe_mm == pytest.approx(150.0) and ev.pcp == pytest.approx(16 / 30)


def test_evaluate_says_where_the_error_comes_from(tmp_path, capsys):
    """A run whose cylinders sit 2 cm aside of the truth on every frame: all of it is the waist's place."""
    from figure import posed_state
    from reebpose.body import default_body, write_body
    from reebpose.core import FrameResult, GroundTruth
    from reebpose.io.ground_truth import write_ground_truth
    from reebpose.io.poses import write_poses_json

    states = [posed_state(default_body(1.75), name) for name in ("kick", "arms_up")]
    truth = np.stack([s.joints() for s in states])
    results = []
    for k, s in enumerate(states):
        s = s.copy()
        s.root = s.root + [0.0, 0.02, 0.0]
        results.append(FrameResult(k, "ok", s.to_pose(0.8)))
    out = tmp_path / "out"
    out.mkdir()
    write_poses_json(results, out / "poses.json", 30.0)
    write_ground_truth(GroundTruth(truth), tmp_path / "ground_truth.json")
    assert cli.main(["evaluate", str(out), str(tmp_path), "--sources", "--no-plot"]) == 1  # no body.json: says so
    assert "--sources needs the body the run fitted" in capsys.readouterr().err
    write_body(states[0].body, out / "body.json")
    assert cli.main(["evaluate", str(out), str(tmp_path), "--sources", "--no-plot", "--json", str(tmp_path / "ev.json")]) == 0
    text = capsys.readouterr().out
    sources = json.loads((tmp_path / "ev.json").read_text())["sources"]
    assert sources["frames"] == sources["of"] == 2 and sources["mm"]["root"] == pytest.approx(20.0, abs=0.01)
    assert "| where the error comes from (fitted cylinders, 2 of 2 frames within 100 mm) | mm |" in text
    assert "| the fit (its own joints) | 20.0 |" in text and "| + the fit's root alone | +20.0 |" in text
    assert "| + the fit's chest axis alone | +0.0 |" in text
