import json

import numpy as np
import pytest

from figure import posed_state
from reebpose.body import (
    PARENTS,
    PART_NAMES,
    BodyModel,
    body_from_joints,
    default_body,
    read_body,
    robust_body,
    write_body,
)
from reebpose.errors import FormatError, InputError
from reebpose.kinematics import PoseState


def test_default_body_adds_up_to_its_height():
    body = default_body(1.80)
    assert body.height == pytest.approx(1.80, abs=0.03)
    assert body.lengths[PART_NAMES.index("left_thigh")] == body.lengths[PART_NAMES.index("right_thigh")]
    assert PARENTS[PART_NAMES.index("left_forearm")] == PART_NAMES.index("left_upper_arm")


def test_default_body_rejects_impossible_heights():
    with pytest.raises(InputError, match="between 0.5 and 2.6 m"):
        default_body(4.0)


def test_write_then_read_gives_the_same_sizes(tmp_path):
    body = default_body(1.62).scaled(1.1)
    write_body(body, tmp_path / "b.json")
    back = read_body(tmp_path / "b.json")
    np.testing.assert_allclose(back.lengths, body.lengths)
    np.testing.assert_allclose(back.radii, body.radii)
    np.testing.assert_allclose(back.shoulder_offset, body.shoulder_offset)
    np.testing.assert_allclose(back.joint_offsets, body.joint_offsets)
    zero = read_body_dict(tmp_path, {**json.loads((tmp_path / "b.json").read_text()), "joint_offsets": [[0, 0, 0]] * 15})
    assert not zero.joint_offsets.any()  # a body file may ask for the cylinders' own joints


def read_body_dict(tmp_path, data: dict) -> BodyModel:
    (tmp_path / "d.json").write_text(json.dumps(data))
    return read_body(tmp_path / "d.json")


def test_read_body_accepts_sizes_by_part_name(tmp_path):
    body = default_body()
    data = {"format": "reebpose-body", "lengths": dict(zip(PART_NAMES, (body.lengths * 2).tolist())),
            "radii": body.radii.tolist()}
    (tmp_path / "b.json").write_text(json.dumps(data))
    np.testing.assert_allclose(read_body(tmp_path / "b.json").lengths, body.lengths * 2)


@pytest.mark.parametrize("data, match", [
    ({"format": "other"}, "expected a JSON object with \"format\": \"reebpose-body\""),
    ({"format": "reebpose-body", "radii": [0.1] * 11}, r"missing field\(s\) \['lengths'\]"),
    ({"format": "reebpose-body", "lengths": [0.3] * 10, "radii": [0.1] * 11}, "'lengths' must be 11 finite numbers"),
    ({"format": "reebpose-body", "lengths": {"pelvis": 0.1}, "radii": [0.1] * 11}, "must name every part"),
    ({"format": "reebpose-body", "lengths": [0.3] * 11, "radii": [-0.1] * 11}, "must be positive"),
    ({"format": "reebpose-body", "lengths": [0.3] * 11, "radii": [0.1] * 11, "joint_offsets": [0.0] * 15},
     "'joint_offsets' must be 15 x 3 finite numbers"),
])
def test_read_body_says_what_is_wrong_and_where(tmp_path, data, match):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError, match=match) as info:
        read_body(path)
    assert "bad.json" in str(info.value)


def test_read_body_missing_file(tmp_path):
    with pytest.raises(FormatError, match="body file not found"):
        read_body(tmp_path / "nope.json")


def test_body_from_joints_measures_the_bones_of_posed_figures():
    true = default_body(1.70)
    frames = np.stack([posed_state(true, name, facing_deg=deg).joints()
                       for name, deg in (("standing", 0), ("kick", 40), ("arms_up", 120))])
    est = body_from_joints(frames)
    exact = [2, 3, 4, 5, 6, 8, 10]  # the thighs run from the hip joints' tops, a little in front of the joints
    np.testing.assert_allclose(est.lengths[exact], true.lengths[exact], atol=1e-6)
    np.testing.assert_allclose(est.lengths[[7, 9]], np.hypot(true.lengths[[7, 9]], true.hip_joint_offset[1]), atol=2e-3)
    # the chest runs from the waist's centre, the pelvis joint sits a little behind it
    assert est.lengths[1] == pytest.approx(true.lengths[1], rel=0.02)
    np.testing.assert_allclose(est.shoulder_offset, true.shoulder_offset, atol=1e-6)
    np.testing.assert_allclose(est.hip_offset, true.hip_offset, atol=1e-6)


def test_robust_body_takes_medians():
    a, b, c = default_body(1.6), default_body(1.7), default_body(2.4)
    np.testing.assert_allclose(robust_body([a, b, c]).lengths, b.lengths)


def test_body_model_rejects_wrong_parts():
    body = default_body()
    with pytest.raises(FormatError, match="body parts must be"):
        BodyModel(body.lengths, body.radii, body.shoulder_offset, body.hip_offset, names=tuple(reversed(PART_NAMES)))


def test_pose_state_joints_follow_the_documented_frames():
    body = BodyModel(*_sizes(default_body(1.75)), joint_offsets=np.zeros((15, 3)))  # the cylinders' own joints
    s = PoseState(body, np.zeros(3))  # x right, y forward, z up
    s.dirs[1:] = [0, 0, 1.0]
    s.dirs[[3, 4, 5, 6, 7, 8, 9, 10]] = [0, 0, -1.0]
    j = s.joints()
    assert j[3][0] < 0 < j[6][0]  # left shoulder on -x (the person's left), right on +x
    assert j[9][0] < 0 < j[12][0]
    np.testing.assert_allclose(j[1], [0, 0, body.lengths[1]])
    s.swap_sides()
    np.testing.assert_allclose(s.joints()[3], j[6], atol=1e-12)


def _sizes(body: BodyModel) -> tuple:
    return body.lengths, body.radii, body.shoulder_offset, body.hip_offset, body.hip_joint_offset


@pytest.mark.parametrize("turn", ["facing", "upside_down"])
def test_joint_offsets_move_each_joint_in_the_bodys_own_frame(turn):
    from reebpose.kinematics import frame_from, joints_frame

    body = default_body(1.75)
    bare = BodyModel(*_sizes(body), joint_offsets=np.zeros((15, 3)))
    frames = []
    for R in (np.eye(3), frame_from([0, 0, 1.0], [0, 1.0, 0]) if turn == "facing" else frame_from([0, 0, -1.0], [-1.0, 0, 0])):
        states = [PoseState(b, np.array([0.2, -0.1, 1.0]), R) for b in (body, bare)]
        for s in states:
            s.dirs[1:] = R[:, 2]
            s.dirs[3:] = -R[:, 2]
        F = joints_frame(states[1].joints())
        np.testing.assert_allclose(states[0].joints() - states[1].joints(), body.joint_offsets @ F.T, atol=1e-12)
        assert np.all(np.einsum("ij,ij->j", F, R) > np.cos(np.radians(5)))  # x right, y forward, z up (the pelvis
        frames.append(F)  # joint sits behind the waist: z leans ~3 degrees)
    np.testing.assert_allclose(frames[1], R @ frames[0], atol=1e-12)  # turned with the body
    assert np.abs(body.joint_offsets).max() == pytest.approx(0.022 * body.height)  # the neck's: 3.9 cm lower at 1.75 m
    np.testing.assert_allclose(body.joint_offsets[0], (body.joint_offsets[9] + body.joint_offsets[12]) / 2, atol=1e-12)
    np.testing.assert_allclose(body.scaled(2.0).joint_offsets, 2 * body.joint_offsets)


def test_smoothed_length_drops_the_zig_zags_and_keeps_a_straight_path():
    from reebpose.body import smoothed_length

    t = np.linspace(0.0, 1.5, 31)  # a 1.5 m path with nodes every 5 cm, each 2 cm off the line, alternately
    zig = np.stack([np.where(np.arange(31) % 2, 0.02, -0.02), np.zeros(31), t], axis=1)
    raw = np.linalg.norm(np.diff(zig, axis=0), axis=1).sum()
    assert raw == pytest.approx(30 * np.hypot(0.05, 0.04))  # 1.92 m: 28 % too long
    assert smoothed_length(zig, 0.15) == pytest.approx(1.5, rel=0.02)
    straight = np.stack([np.zeros(31), np.zeros(31), t], axis=1)
    assert smoothed_length(straight, 0.15) == pytest.approx(1.5, rel=1e-6)  # the ends are held: nothing is cut off
    assert smoothed_length(zig, 0.0) == pytest.approx(raw, rel=0.03)  # no smoothing: the polyline resampled every cm
    bend = np.array([[0.0, 0, 0], [0, 0, 1.0], [0.5, 0, 1.0]])  # a right-angled knee: the corner is cut a little
    assert 1.4 < smoothed_length(bend, 0.15) < 1.5


def test_the_wrists_are_reported_back_along_the_forearms():
    body = default_body(1.75)
    assert body.wrist_joint_offset == pytest.approx(0.015 * body.height)
    bare = BodyModel(*_sizes(body), joint_offsets=body.joint_offsets, wrist_joint_offset=0.0)
    states = [PoseState(b, np.array([0.2, -0.1, 1.0])) for b in (body, bare)]
    for s in states:
        s.dirs[1:] = [0, 0, 1.0]
        s.dirs[4] = np.array([1.0, 2.0, -2.0]) / 3  # a left forearm pointing anywhere
        s.dirs[6] = [0, 0, -1.0]
    moved = states[0].joints() - states[1].joints()
    np.testing.assert_allclose(moved[5], -body.wrist_joint_offset * states[0].dirs[4], atol=1e-12)
    np.testing.assert_allclose(moved[8], [0, 0, body.wrist_joint_offset], atol=1e-12)
    assert not np.delete(moved, [5, 8], axis=0).any()  # no other joint moves
    assert body.scaled(2.0).wrist_joint_offset == pytest.approx(2 * body.wrist_joint_offset)


def test_the_neck_and_the_hips_move_with_the_head_and_the_thighs():
    body = default_body(1.75)
    assert body.neck_bend_offset == pytest.approx(0.045 * body.height)  # 7.9 cm at 1.75 m
    assert body.hip_bend_offset == pytest.approx(0.02 * body.height)  # 3.5 cm
    bare = BodyModel(*_sizes(body), joint_offsets=body.joint_offsets, wrist_joint_offset=body.wrist_joint_offset,
                     neck_bend_offset=0.0, hip_bend_offset=0.0)
    states = [PoseState(b, np.array([0.2, -0.1, 1.0])) for b in (body, bare)]
    t = np.radians(30)
    for s in states:
        s.dirs[1:] = [0, 0, 1.0]
        s.dirs[3:] = [0, 0, -1.0]
    straight = states[0].joints() - states[1].joints()
    assert not straight.any()  # the head along the chest, the thighs hanging: the cylinders' joints
    for s in states:
        s.dirs[2] = [0, np.sin(t), np.cos(t)]  # the head bent 30 degrees forward
        s.dirs[9] = [0, 1.0, 0]  # the right thigh raised forward, level
    moved = states[0].joints() - states[1].joints()
    # the neck bends ~8 cm below the cylinders' junction: the reported neck follows the head forward and down
    np.testing.assert_allclose(moved[1], body.neck_bend_offset * np.array([0, np.sin(t), np.cos(t) - 1]), atol=1e-12)
    assert moved[1][1] == pytest.approx(0.0394, abs=1e-4) and moved[1][2] == pytest.approx(-0.0106, abs=1e-4)
    # the raised thigh's hip forward and up by 3.5 cm each way, the pelvis (the hips' midpoint) by half that
    np.testing.assert_allclose(moved[12], body.hip_bend_offset * np.array([0, 1.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(moved[0], moved[12] / 2, atol=1e-12)
    assert not np.delete(moved, [0, 1, 12], axis=0).any()  # no other joint moves (the left hip neither)
    assert body.scaled(2.0).neck_bend_offset == pytest.approx(2 * body.neck_bend_offset)
    assert body.scaled(2.0).hip_bend_offset == pytest.approx(2 * body.hip_bend_offset)


def test_the_reported_hips_turn_with_the_chest_and_a_pose_gives_back_its_root_frame():
    from reebpose.body import HIP_LINE_CHEST_SHARE
    from reebpose.kinematics import state_from_pose

    body = default_body(1.75)
    s = PoseState(body, np.array([0.2, -0.1, 1.0]))
    s.dirs[1:] = [0, 0, 1.0]
    s.dirs[3:] = [0, 0, -1.0]
    hips = s.joints()[[9, 12]]
    np.testing.assert_allclose(s.hip_frame, s.R, atol=1e-12)  # chest along the root's up: the hips where they were
    t = np.radians(20)
    s.dirs[1] = [-np.sin(t), 0, np.cos(t)]  # the chest leaning 20 deg to the person's left (x is their right)
    j = s.joints()
    line = j[12] - j[9]
    # the hip line turns 0.75 x 20 = 15 deg about the forward axis: the right hip up, the left down
    tilt = np.degrees(np.arctan2(line[2], line[0]))
    assert HIP_LINE_CHEST_SHARE == 0.75 and tilt == pytest.approx(15.0, abs=1e-9)
    assert np.linalg.norm(line) == pytest.approx(np.linalg.norm(hips[1] - hips[0]), abs=1e-12)  # the same width
    np.testing.assert_allclose(s.start(9), s.root + s.R @ body.hip_offset, atol=1e-12)  # the thigh's top stays
    back = state_from_pose(body, s.to_pose(0.8))  # the root's frame from the thighs' tops, not the turned hips
    np.testing.assert_allclose(back.R, s.R, atol=1e-12)
    np.testing.assert_allclose(back.joints(), j, atol=1e-12)


@pytest.mark.parametrize("field", ["wrist_joint_offset", "neck_bend_offset", "hip_bend_offset"])
def test_the_scalar_offsets_round_trip_and_a_bad_one_is_named(tmp_path, field):
    body = BodyModel(*_sizes(default_body(1.6)), **{field: 0.031})
    write_body(body, tmp_path / "b.json")
    assert getattr(read_body(tmp_path / "b.json"), field) == pytest.approx(0.031)
    data = {**json.loads((tmp_path / "b.json").read_text()), field: [0.01, 0.02]}
    with pytest.raises(FormatError, match=f"'{field}' must be one finite number"):
        read_body_dict(tmp_path, data)
