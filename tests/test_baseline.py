import numpy as np

from figure import figure_voxels, posed_state
from reebpose.baseline import fit_from_previous, standard_pose, track
from reebpose.body import default_body
from reebpose.cylinders import VoxelCloud
from reebpose.kinematics import unit

UP = np.array([0, 0, 1.0])


def test_standard_pose_stands_on_the_data():
    state = posed_state(default_body(1.75), "standing")
    cloud = VoxelCloud(figure_voxels(state, spacing=0.02))
    start = standard_pose(cloud, state.body, UP)
    assert abs(start.root[2] - state.root[2]) < 0.05  # one leg above the soles
    np.testing.assert_allclose(start.dirs[1], UP)


def test_first_frame_from_the_standard_pose_finds_a_standing_figure():
    state = posed_state(default_body(1.75), "standing")
    pose = fit_from_previous(figure_voxels(state, spacing=0.02), state.body, None, up=UP)
    err = np.linalg.norm(pose.joints - state.joints(), axis=1)
    assert err.mean() < 0.09, err.round(3)
    assert pose.extras["started_from"] == "standard pose"


def test_tracking_follows_a_slow_arm_raise_from_the_true_start():
    body = default_body(1.75)
    frames, truths, states = [], [], []
    for k in range(4):  # the right arm rises 8 degrees a frame
        s = posed_state(body, "standing")
        right, down = s.R[:, 0], np.array([0, 0, -1.0])
        a = np.radians(50 + 8 * k)  # clear of the torso: a voxel-only fit is drawn into it otherwise
        s.dirs[5] = s.dirs[6] = unit(np.cos(a) * down + np.sin(a) * right)
        frames.append(figure_voxels(s, spacing=0.02))
        truths.append(s.joints())
        states.append(s)
    previous = states[0].to_pose(float("nan"))
    poses = []
    for vox in frames[1:]:
        previous = fit_from_previous(vox, body, previous, up=UP)
        poses.append(previous)
    wrist = [np.linalg.norm(p.joints[8] - t[8]) for p, t in zip(poses, truths[1:])]
    assert max(wrist) < 0.05, np.round(wrist, 3)
    assert poses[0].extras["started_from"] == "previous frame"


def test_track_runs_a_sequence_from_the_standard_pose():
    state = posed_state(default_body(1.75), "standing")
    vox = figure_voxels(state, spacing=0.03)
    poses = list(track([vox, vox], state.body, up=UP))
    assert [p.extras["started_from"] for p in poses] == ["standard pose", "previous frame"]
    assert 0.4 < poses[1].coverage <= 1.0
