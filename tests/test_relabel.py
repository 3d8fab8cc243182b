"""Left/right names over a sequence: a suspect frame with its sides exchanged is renamed from the frames around it."""

import numpy as np
import pytest

from figure import posed_state
from reebpose.body import default_body
from reebpose.config import SequenceParams
from reebpose.core import JOINT_INDEX, FrameResult, Pose, SequenceInfo
from reebpose.metrics import swap_left_right
from reebpose.relabel import NAMINGS, linked_step, naming_of, relabel_sides, renamed, side_namings


def _kick_turning(frames: int = 12) -> list:
    """A kick (the right leg forward, the left arm out: no two sides alike) turning 5 degrees and moving 3 cm a frame."""
    body = default_body(1.75)
    return [posed_state(body, "kick", facing_deg=5.0 * t, root=(0.03 * t, 0.0, 1.0)) for t in range(frames)]


def _exchanged(joints: np.ndarray, naming: str) -> np.ndarray:
    return joints[NAMINGS[naming]]


def test_namings_exchange_exactly_their_joints():
    j = np.arange(45.0).reshape(15, 3)
    assert np.array_equal(_exchanged(j, "all"), swap_left_right(j))
    legs = _exchanged(j, "legs")
    assert np.array_equal(legs[JOINT_INDEX["left_knee"]], j[JOINT_INDEX["right_knee"]])
    assert np.array_equal(legs[JOINT_INDEX["left_wrist"]], j[JOINT_INDEX["left_wrist"]])  # the arms keep theirs
    arms = _exchanged(j, "arms")
    assert np.array_equal(arms[JOINT_INDEX["right_shoulder"]], j[JOINT_INDEX["left_shoulder"]])
    assert np.array_equal(arms[JOINT_INDEX["left_hip"]], j[JOINT_INDEX["left_hip"]])
    for naming in NAMINGS:  # each is its own inverse
        assert np.array_equal(_exchanged(_exchanged(j, naming), naming), j)


def test_suspect_frames_with_exchanged_sides_get_the_names_of_the_frames_around_them():
    joints = np.stack([s.joints() for s in _kick_turning()])
    fitted = joints.copy()
    fitted[5] = _exchanged(joints[5], "all")
    fitted[8], fitted[9] = _exchanged(joints[8], "legs"), _exchanged(joints[9], "legs")  # two frames in a row
    marked = np.zeros(12, bool)
    marked[[2, 5, 8, 9]] = True  # frame 2 is marked but fitted right
    namings = side_namings(fitted, marked, margin=0.02, others=np.inf)
    assert namings == ["", "", "", "", "", "all", "", "", "legs", "legs", "", ""]
    back = np.stack([f[NAMINGS[n]] for f, n in zip(fitted, namings)])
    assert np.array_equal(back, joints)
    assert side_namings(fitted, np.zeros(12, bool), others=np.inf) == [""] * 12  # frames not marked keep the fit's names...
    assert side_namings(fitted, marked, margin=10.0, others=np.inf) == [""] * 12  # renaming costs more than any move saves
    # ...unless the others may be renamed too, at a cost: then the unmarked exchanged frames are named right as well
    assert side_namings(fitted, np.zeros(12, bool), 0.02, others=0.1) == namings
    assert side_namings(fitted, np.zeros(12, bool), 0.02, others=10.0) == [""] * 12
    assert side_namings(fitted, np.zeros(12, bool)) == namings  # the default: SequenceParams.relabel_others


def test_a_failed_frame_breaks_the_path_and_keeps_no_name():
    joints = np.stack([s.joints() for s in _kick_turning()])
    fitted = joints.copy()
    fitted[4] = np.nan
    fitted[5] = _exchanged(joints[5], "all")  # the first frame after the failed one: only the frames after it judge
    marked = np.zeros(12, bool)
    marked[[4, 5]] = True
    assert side_namings(fitted, marked, others=np.inf) == ["", "", "", "", "", "all"] + [""] * 6
    assert side_namings(fitted, marked) == ["", "", "", "", "", "all"] + [""] * 6  # the default cost for the others
    with pytest.raises(ValueError, match=r"\(F, 15, 3\) joints and \(F,\) renamable"):
        side_namings(fitted[:, :14], marked)


def test_frames_further_apart_in_time_than_the_gap_are_not_compared():
    assert [linked_step(fps) for fps in (60.0, 30.0, 10.0, 5.0, 4.0, 10 / 3, 1.0)] == [15, 7, 2, 1, 1, 0, 0]
    assert linked_step(None) == 1 and linked_step(30.0, 0.0) == 0 and linked_step(30.0, 0.1) == 3
    with pytest.raises(ValueError, match="relabel-max-gap >= 0"):
        linked_step(30.0, -0.1)
    with pytest.raises(ValueError, match="fps > 0"):
        linked_step(0.0)
    joints = np.stack([s.joints() for s in _kick_turning()])
    fitted = joints.copy()
    fitted[5] = _exchanged(joints[5], "all")
    marked = np.zeros(12, bool)
    marked[5] = True
    renamed_5 = ["", "", "", "", "", "all"] + [""] * 6
    assert side_namings(fitted, marked) == renamed_5  # frames in a row: compared
    spread = np.arange(12) * 3  # every 3rd frame of the sequence
    assert side_namings(fitted, marked, index=spread, max_step=3) == renamed_5
    assert side_namings(fitted, marked, index=spread, max_step=2) == [""] * 12  # too far apart: each keeps its names
    # a gap before frame 5 only: as after a failed frame, the frames after it judge it alone
    gap = np.array([0, 1, 2, 3, 4, 20, 21, 22, 23, 24, 25, 26])
    assert side_namings(fitted, marked, index=gap) == renamed_5
    late = fitted.copy()
    late[5] = joints[5]
    late[6:] = np.stack([_exchanged(j, "all") for j in joints[6:]])  # the frames after the gap all named the other way
    # frame 5 takes the names of the frames after the gap, and those before it keep theirs (in a row, they were renamed
    # all with it: six frames renamed cost less than one jump)
    assert side_namings(late, marked, index=gap) == renamed_5
    assert side_namings(late, marked) == ["all"] * 6 + [""] * 6


def test_a_renamed_pose_keeps_its_geometry_and_names_its_cylinders_again():
    state = _kick_turning()[0]
    pose = state.to_pose(0.8, {"overlap": 0.6})
    legs = renamed(pose, "legs")
    assert np.array_equal(legs.joints, _exchanged(pose.joints, "legs"))
    by_name = {c.name: c for c in pose.cylinders}
    for c in legs.cylinders:
        was = c.name.replace("left_", "@").replace("right_", "left_").replace("@", "right_") if c.name.endswith(("thigh", "shank")) else c.name
        assert np.array_equal(c.start, by_name[was].start) and np.array_equal(c.end, by_name[was].end)
    assert legs.extras == {"overlap": 0.6, "relabelled": "legs"} and legs.coverage == 0.8
    assert renamed(pose, "") is pose
    with pytest.raises(ValueError, match="naming must be one of"):
        renamed(pose, "hands")


def test_relabel_sides_renames_only_suspect_results(tmp_path):
    from reebpose.io.poses import read_poses_json
    from reebpose.sequence.store import FrameStore

    states = _kick_turning(8)
    poses = [s.to_pose(0.8, {"overlap": 0.6}) for s in states]
    poses[3] = Pose(_exchanged(poses[3].joints, "all"), (), 0.8, {"overlap": 0.4})  # suspect: far below the median
    results = [FrameResult(index=i, status="ok", pose=p) for i, p in enumerate(poses)]
    store = FrameStore(tmp_path)
    store.start("seq", 8, resume=False)
    for r in results:
        store.write(r)
    _, notes = store.assemble(range(8), SequenceInfo(frames=8), sequence=SequenceParams(smooth_hz=0))  # the names only
    _, back = read_poses_json(tmp_path / "poses.json")
    assert back[3].pose.extras.get("relabelled") == "all"
    assert np.allclose(back[3].pose.joints, states[3].joints())
    assert any(n.startswith("1 frame renamed") and n.endswith(": 3") for n in notes)
    assert store.read(3).pose.extras.get("relabelled") is None  # the frame file keeps the fit's names
    store.assemble(range(8), SequenceInfo(frames=8), sequence=SequenceParams(relabel_sides=False, smooth_hz=0))
    _, kept = read_poses_json(tmp_path / "poses.json")
    assert np.allclose(kept[3].pose.joints, poses[3].joints)
    _, notes = store.assemble(range(8), SequenceInfo(frames=8, fps=2.0), sequence=SequenceParams(smooth_hz=0))
    _, apart = read_poses_json(tmp_path / "poses.json")  # at 2 fps the frames lie 0.5 s apart: not compared
    assert apart[3].pose.extras.get("relabelled") is None and np.allclose(apart[3].pose.joints, poses[3].joints)
    assert "left/right names not compared from frame to frame: at 2 fps the frames lie over 0.25 s apart (--relabel-max-gap)" in notes
    assert not any("renamed" in n for n in notes)
    assert [naming_of(r) for r in relabel_sides(results, max_step=0)] == [""] * 8
    unmarked = relabel_sides(results, others=np.inf)  # not marked suspect (no mark_suspect), the others kept: none renamed
    assert all(a is b for a, b in zip(unmarked, results))
    confident = relabel_sides(results)  # by default any frame may be renamed at 10 cm: frame 3's exchange is clear
    assert [naming_of(r) for r in confident] == ["", "", "", "all", "", "", "", ""]


def test_the_fit_bench_counts_the_joints_as_poses_json_names_them(monkeypatch):
    from reebpose import bench_fit, fit

    states = _kick_turning(8)
    poses = [s.to_pose(0.8, {"overlap": 0.6}) for s in states]
    poses[3] = Pose(_exchanged(poses[3].joints, "legs"), (), 0.8, {"overlap": 0.4})  # suspect, its legs' names exchanged
    monkeypatch.setattr(fit, "fit_pose", lambda graph, voxels, *args, **kw: poses[voxels])
    out = bench_fit.fit_sequence(list(range(8)), [None] * 8, default_body(1.75), "improved", None)
    assert out["relabelled"] == ["", "", "", "legs", "", "", "", ""]
    np.testing.assert_allclose(out["joints"], np.stack([s.joints() for s in states]))
    kept = bench_fit.fit_sequence(list(range(8)), [None] * 8, default_body(1.75), "improved", None,
                                  sequence=SequenceParams(relabel_sides=False))
    assert kept["relabelled"] == [""] * 8 and np.array_equal(kept["joints"][3], poses[3].joints)


@pytest.mark.slow
def test_a_real_sequence_a_second_apart_keeps_each_frames_names(synth_sequence, tmp_path, capsys):
    from reebpose import cli
    from reebpose.io.poses import read_poses_json
    from reebpose.io.sequence import SequenceDir
    from reebpose.metrics import joint_errors, stack_results

    src = synth_sequence("cmu_55_01", slice(0, 90, 30))  # 3 frames at 1 fps: the dancer turns between them
    out = tmp_path / "out"
    assert cli.main(["estimate", str(src), "-o", str(out), "--workers", "1", "--no-scene"]) == 0
    err = capsys.readouterr().err
    assert "left/right names not compared from frame to frame: at 1 fps" in err and "renamed left <-> right" not in err
    _, results = read_poses_json(out / "poses.json")
    joints, _ = stack_results(results)
    errors = joint_errors(joints, SequenceDir(src).ground_truth.joints).mean(axis=1)
    # measured: 40 / 32 / 38 mm; when a frame a second away could rename it, frame 2 came out with every side's
    # name exchanged, 389 mm
    assert errors.max() < 0.06, errors
