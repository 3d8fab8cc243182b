"""Suspect frames: a fit that overlaps its voxels clearly less than its sequence's other frames."""

import numpy as np

from figure import figure_voxels, posed_state
from reebpose.body import default_body
from reebpose.core import FrameResult, Pose
from reebpose.cylinders import VoxelCloud, cylinder_overlap
from reebpose.io.poses import frame_record, result_from_record
from reebpose.quality import frame_overlap, is_suspect, mark_suspect


def _result(index: int, overlap: float | None) -> FrameResult:
    if overlap is None:
        return FrameResult(index=index, status="failed", error="no person found")
    extras = {} if np.isnan(overlap) else {"overlap": overlap}
    return FrameResult(index=index, status="ok", pose=Pose(joints=np.zeros((15, 3)), cylinders=(), coverage=0.8, extras=extras))


def test_a_frame_far_below_the_sequences_median_overlap_is_suspect():
    values = [0.60, 0.61, 0.59, 0.62, 0.60, 0.50, 0.56, None, 0.60]  # median 0.60: floor 0.55 at a drop of 0.05
    marked = mark_suspect([_result(i, v) for i, v in enumerate(values)], drop=0.05)
    assert [r.index for r in marked if is_suspect(r)] == [5]  # 0.56 is within the drop; the failed frame is not judged
    assert [r.index for r in mark_suspect([_result(i, v) for i, v in enumerate(values)], drop=0.03)] == list(range(9))
    assert [r.index for r in mark_suspect([_result(i, v) for i, v in enumerate(values)], drop=0.03) if is_suspect(r)] == [5, 6]
    assert not any(is_suspect(r) for r in mark_suspect([_result(i, v) for i, v in enumerate(values)], drop=0.0))


def test_too_few_frames_with_an_overlap_mark_none():
    results = [_result(0, 0.6), _result(1, 0.3), _result(2, float("nan")), _result(3, 0.6), _result(4, 0.6)]
    assert frame_overlap(results[2]) != frame_overlap(results[2])  # nan: the fit did not say
    assert not any(is_suspect(r) for r in mark_suspect(results, drop=0.05))  # 4 overlaps known: no median to trust


def test_the_mark_survives_poses_json():
    marked = mark_suspect([_result(i, v) for i, v in enumerate([0.6, 0.6, 0.6, 0.6, 0.6, 0.4])], drop=0.05)
    back = [result_from_record(frame_record(r)) for r in marked]
    assert [is_suspect(r) for r in back] == [False] * 5 + [True]
    assert frame_overlap(back[5]) == 0.4


def test_the_overlap_of_a_figure_with_its_own_cylinders_and_with_them_moved():
    state = posed_state(default_body(1.75), "arms_up")
    cloud = VoxelCloud(figure_voxels(state, spacing=0.01), 0.02)
    own = cylinder_overlap(cloud, state.cylinders())
    moved = state.copy()
    moved.root = moved.root + np.array([0.05, 0.0, 0.0])
    assert own > 0.7  # the voxels are the cylinders; the volumes summed count where parts overlap twice (0.76)
    assert cylinder_overlap(cloud, moved.cylinders()) < own - 0.2


def test_assembled_poses_json_marks_and_the_notes_name_suspect_frames(tmp_path):
    from reebpose.config import SequenceParams
    from reebpose.core import SequenceInfo
    from reebpose.io.poses import read_poses_json
    from reebpose.sequence.store import FrameStore

    store = FrameStore(tmp_path)
    store.start("seq", 6, resume=False)
    for i, v in enumerate([0.6, 0.61, 0.45, 0.6, 0.59, 0.6]):
        store.write(_result(i, v))
    _, notes = store.assemble(range(6), SequenceInfo(frames=6), sequence=SequenceParams(suspect_drop=0.05))
    _, results = read_poses_json(tmp_path / "poses.json")
    assert [r.index for r in results if is_suspect(r)] == [2]
    assert any("1 frame marked suspect" in n and n.endswith(": 2") for n in notes)


def test_evaluate_compares_the_suspect_frames_with_the_others():
    from dataclasses import replace
    from types import SimpleNamespace

    from reebpose.commands.evaluate import suspect_line, suspect_summary

    marked = mark_suspect([_result(i, v) for i, v in enumerate([0.6, 0.6, 0.4, 0.6, 0.6, 0.45])], drop=0.05)
    ev = SimpleNamespace(frame_error_mm=[40.0, 50.0, 300.0, None, 30.0, 200.0])  # frame 3 failed
    line = suspect_line(suspect_summary(marked, ev), len(marked))
    assert line == "suspect frames: 2 marked, mean frame error 250.0 mm; the other 4 frames 40.0 mm"
    marked[5] = replace(marked[5], pose=replace(marked[5].pose, extras={"overlap": 0.45, "relabelled": "all"}))
    summary = suspect_summary(marked, ev)
    assert summary["renamed"] == [5]
    assert suspect_line(summary, len(marked)) == ("suspect frames: 2 marked (1 renamed left <-> right), mean frame error "
                                                  "250.0 mm; the other 4 frames 40.0 mm")
    none = suspect_summary(marked[:2], SimpleNamespace(frame_error_mm=[1.0, 2.0]))
    assert suspect_line(none, 2) == "suspect frames: none marked"


def test_evaluate_json_holds_the_suspect_frames_and_their_errors():
    from types import SimpleNamespace

    from reebpose.commands.evaluate import suspect_summary

    marked = mark_suspect([_result(i, v) for i, v in enumerate([0.6, 0.6, 0.4, 0.6, 0.6, 0.45])], drop=0.05)
    summary = suspect_summary(marked, SimpleNamespace(frame_error_mm=[40.0, 50.0, 300.0, None, 30.0, 200.0]))
    assert summary == {"frames": [2, 5], "mean_frame_error_mm": {"marked": 250.0, "others": 40.0}, "renamed": []}
