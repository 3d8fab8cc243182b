"""Left/right names over a sequence: a suspect frame with its sides exchanged is renamed from the frames around it."""

import numpy as np
import pytest

from figure import posed_state
from reebpose.body import default_body
from reebpose.config import SequenceParams
from reebpose.core import JOINT_INDEX, FrameResult, Pose, SequenceInfo
from reebpose.metrics import swap_left_right
from reebpose.relabel import NAMINGS, naming_of, relabel_sides, renamed, side_namings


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
