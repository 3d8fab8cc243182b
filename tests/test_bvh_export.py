"""poses.bvh: forward kinematics gives the fitted joints back; Blender imports it upright and agrees."""

import json
import shutil
import subprocess

import numpy as np
import pytest

from _poses import TRUTH, moving_poses
from reebpose.config import BvhParams
from reebpose.core import JOINT_INDEX, FrameResult, Pose
from reebpose.errors import EstimationError, FormatError
from reebpose.io import bvh_export as bx
from reebpose.io.bvh import read_bvh


def results_of(joints, failed=()):
    return [FrameResult(i, "failed", error="no person") if i in failed else FrameResult(i, "ok", Pose(j))
            for i, j in enumerate(joints)]


def test_the_rotations_reproduce_a_moving_person_exactly():
    joints = moving_poses(12)
    text, fk_error, lengths = bx.bvh_text(joints, fps=30.0)
    assert fk_error < 1e-5  # read back from the text: 6 decimals of metres, 5 of degrees
    named = dict(zip(bx.BVH_NAMES, lengths))
    assert named["LeftArm"] == pytest.approx(0.30) and named["RightLeg"] == pytest.approx(0.45)
    assert named["Spine"] == pytest.approx(0.5) and named["LeftHipJoint"] == pytest.approx(0.1)
    assert text.count("JOINT ") == 14 and text.count("ROOT Hips") == 1 and text.count("End Site") == 5
    assert "Frames: 12\n" in text and "Frame Time: 0.03333333\n" in text
    motion = text.split("Frame Time: 0.03333333\n")[1].split("\n")[:-1]
    assert len(motion) == 12 and all(len(line.split()) == 6 + 3 * 14 for line in motion)


def test_the_rest_pose_stands_upright_in_the_file_frame():
    text, _, _ = bx.bvh_text(TRUTH[None], fps=25.0)
    # Spine (pelvis -> neck, 0.5 m) points up +Y; the first frame of a standing person has no rotation
    assert "JOINT Head\n    {\n      OFFSET 0.000000 0.500000 0.000000" in text
    first = np.array(text.rstrip().split("\n")[-1].split(), dtype=float)
    assert np.allclose(first[:3], [0.0, 1.0, 0.0])  # world z up -> file y up
    legs = [bx.BVH_NAMES.index(n) for n in ("LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg")]
    angles = first[3:].reshape(-1, 3)
    assert np.allclose(angles[legs], 0.0) and np.allclose(angles[0], 0.0)


@pytest.mark.parametrize("up", ["x", "y", "z"])
def test_a_standing_person_needs_no_rotation_whatever_the_files_up_axis(up):
    text, _, _ = bx.bvh_text(TRUTH[None], fps=25.0, up=up)
    angles = np.array(text.rstrip().split("\n")[-1].split(), dtype=float)[3:].reshape(-1, 3)
    legs_and_spine = [bx.BVH_NAMES.index(n) for n in ("Hips", "Spine", "Head", "LeftUpLeg", "LeftLeg", "RightUpLeg")]
    assert np.allclose(angles[legs_and_spine], 0.0, atol=1e-4)


def test_up_axis_and_units_options():
    joints = moving_poses(4)
    text, fk_error, _ = bx.bvh_text(joints, fps=30.0, up="z", units="cm")
    assert fk_error < 1e-5
    assert "JOINT Head\n    {\n      OFFSET 0.000000 0.000000 50.000000" in text
    first = np.array(text.rstrip().split("\n")[-4].split(), dtype=float)
    assert np.allclose(first[:3], [0.0, 0.0, 100.0])  # pelvis 1 m up, in centimetres
    with pytest.raises(FormatError, match=r"units must be one of \['m', 'cm', 'mm', 'in'\], got 'km'"):
        bx.bvh_text(joints, fps=30.0, units="km")
    with pytest.raises(FormatError, match="up axis must be one of"):
        bx.bvh_text(joints, fps=30.0, world_up="w")
    with pytest.raises(FormatError, match=r"BVH up axis must be one of \['x', 'y', 'z'\]"):
        bx.bvh_text(joints, fps=30.0, up="-y")


@pytest.mark.parametrize("world_up", ["x", "y", "-x", "-y", "-z"])
def test_a_world_up_either_way_writes_the_same_file_as_z_up(world_up):
    """The moving poses (z up) turned so that ``world_up`` is up (a proper rotation): the same BVH text, and it reads
    back onto the turned joints."""
    from reebpose.core import axis_vector
    from reebpose.io.bvh import parse_bvh

    joints = moving_poses(4)
    turn = bx.world_to_bvh(world_up, "z").T  # world_up -> z, so its inverse takes the z-up poses into that world
    assert np.allclose(turn @ turn.T, np.eye(3)) and np.isclose(np.linalg.det(turn), 1.0)
    assert np.allclose(turn @ [0, 0, 1.0], axis_vector(world_up))
    turned = joints @ turn.T
    text, _, _ = bx.bvh_text(turned, fps=30.0, world_up=world_up)
    assert text == bx.bvh_text(joints, fps=30.0, world_up="z")[0]
    back = bx.joints_from_motion(parse_bvh(text), world_up)
    assert np.abs(back - turned).max() < 1e-5


def test_failed_frames_copy_the_nearest_good_frame(tmp_path):
    joints = moving_poses(6)
    export = bx.write_poses_bvh(results_of(joints, failed={1, 2, 5}), tmp_path / "poses.bvh", fps=30.0)
    assert export.filled == {1: 0, 2: 3, 5: 4}
    assert export.frames == 6 and export.max_fk_error < 1e-5
    motion = (tmp_path / "poses.bvh").read_text().rstrip().split("\n")[-6:]
    assert motion[1] == motion[0] and motion[2] == motion[3] and motion[5] == motion[4]
    from reebpose.io.poses import read_poses_json, write_poses_json

    write_poses_json(bx.mark_filled(results_of(joints, failed={1, 2, 5}), export.filled), tmp_path / "poses.json", 30.0)
    _, back = read_poses_json(tmp_path / "poses.json")
    assert [r.extras.get("bvh_filled_from") for r in back] == [None, 0, 3, None, None, 4]
    assert [r.status for r in back] == ["ok", "failed", "failed", "ok", "ok", "failed"]
    with pytest.raises(EstimationError, match="none of the 2 frames has a pose"):
        bx.write_poses_bvh(results_of(joints[:2], failed={0, 1}), tmp_path / "x.bvh", fps=30.0)


@pytest.mark.parametrize("params", [BvhParams(), BvhParams(up="z", units="cm"), BvhParams(units="in")],
                         ids=["y-m", "z-cm", "y-in"])
def test_round_trip_through_our_bvh_reader_within_1_mm(tmp_path, params):
    joints = moving_poses(10)
    bx.write_poses_bvh(results_of(joints), tmp_path / "poses.bvh", fps=30.0, params=params)
    back = bx.joints_from_motion(read_bvh(tmp_path / "poses.bvh"), "z", params)
    assert np.abs(back - joints).max() < 0.001


def test_a_bone_opposite_its_rest_direction_and_a_bone_of_no_length_stay_exact():
    folded = TRUTH.copy()
    folded[JOINT_INDEX["left_ankle"]] = folded[JOINT_INDEX["left_knee"]] + [0, 0, 0.45]  # shank straight up
    _, fk_error, _ = bx.bvh_text(np.stack([TRUTH, folded]), fps=30.0)
    assert fk_error < 1e-5
    flat = TRUTH.copy()
    flat[JOINT_INDEX["head"]] = flat[JOINT_INDEX["neck"]]  # no head at all
    text, fk_error, _ = bx.bvh_text(flat[None], fps=30.0)
    assert fk_error < 1e-5 and "nan" not in text


def _blender_joints(bone_ends: dict) -> np.ndarray:
    """(15, 3) body joints from Blender's bone heads (joints) and End-Site tails."""
    out = np.zeros((15, 3))
    for name, _parent, at, aim, _ in bx.SKELETON:
        head, tail = bone_ends[name]
        out[JOINT_INDEX[at]] = head
        if aim is not None:
            out[JOINT_INDEX[aim]] = tail
    return out


@pytest.mark.skipif(shutil.which("blender") is None,
                    reason="Blender is not installed (apt-get install blender; .ci/run tries it)")
def test_blender_imports_poses_bvh_upright_and_agrees_on_every_frame(tmp_path):
    joints = moving_poses(8)
    bx.write_poses_bvh(results_of(joints, failed={3}), tmp_path / "poses.bvh", fps=30.0)
    expected = joints.copy()
    expected[3] = joints[2]  # the failed frame is filled from its nearest good neighbour (earlier on a tie)
    script = str(__import__("pathlib").Path(__file__).with_name("blender_bvh_joints.py"))
    proc = subprocess.run(["blender", "-b", "--factory-startup", "--python", script, "--",
                           str(tmp_path / "poses.bvh"), str(tmp_path / "blender.json")],
                          capture_output=True, text=True, timeout=240)
    assert (tmp_path / "blender.json").exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    got = json.loads((tmp_path / "blender.json").read_text())
    assert len(got["frames"]) == 8
    rest = got["rest"]
    assert rest["Head"][1][2] > rest["Spine"][0][2] + 0.7  # crown 0.75 m above the pelvis: upright, Z up
    assert rest["LeftLeg"][1][2] < rest["Hips"][0][2] - 0.85  # feet below
    for f, bones in enumerate(got["frames"]):
        err = np.linalg.norm(_blender_joints(bones) - expected[f], axis=1)
        assert err.max() < 0.01, f"frame {f}: Blender's joints are {err.max() * 1000:.1f} mm off"


def test_the_root_turns_the_rest_axes_onto_the_joints_own_frame_and_stays_put_when_degenerate():
    rest = np.eye(3)  # rows left, up, forward
    j = TRUTH.copy()
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    R = bx._root_frame(j @ turn.T, rest)
    left = j[JOINT_INDEX["left_hip"]] - j[JOINT_INDEX["right_hip"]]
    assert R[:, 0] == pytest.approx(turn @ (left / np.linalg.norm(left)))  # the rest's left onto the turned hips' left
    assert np.linalg.det(R) == pytest.approx(1.0) and R.T @ R == pytest.approx(np.eye(3))
    same_hips = j.copy()
    same_hips[JOINT_INDEX["right_hip"]] = same_hips[JOINT_INDEX["left_hip"]]
    assert bx._root_frame(same_hips, rest) == pytest.approx(np.eye(3))
