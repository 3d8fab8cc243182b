from dataclasses import replace

import numpy as np
import pytest

from figure import figure_graph, figure_voxels, make_figure, posed_state
from reebpose.body import default_body
from reebpose.config import FitParams
from reebpose.core import JOINT_INDEX, Cylinder, ReebGraph, Voxels
from reebpose.cylinders import VoxelCloud, coverage, cylinder_mask
from reebpose.errors import EstimationError, InputError
from reebpose.fit import fit_pose
from reebpose.kinematics import cone_directions, unit
from reebpose.subskeleton import WorkGraph


def test_cylinder_mask_known_points():
    pts = np.array([[0, 0, 0.5], [0.09, 0, 0.5], [0.11, 0, 0.5], [0, 0, 1.01], [0, 0, -0.01], [0.05, 0.05, 1.0]])
    inside = cylinder_mask(pts, np.zeros(3), np.array([0, 0, 1.0]), 0.1)
    assert inside.tolist() == [True, True, False, False, False, True]


def _block(n=20, spacing=0.01):
    occ = np.zeros((n, n, n), bool)
    occ[5:15, 5:15, :] = True  # a 10 cm square bar along z
    return Voxels(occ, origin=[0, 0, 0], spacing=spacing)


def test_coverage_is_the_share_of_voxels_inside():
    vox = _block()
    # a cylinder around the bar's axis, radius 5 cm: its disc holds 76 of the 100 voxel centres of a section
    axis = Cylinder("c", np.array([0.095, 0.095, -0.01]), np.array([0.095, 0.095, 0.2]), 0.05)
    ctr = vox.points[:, :2] - 0.095
    expected = np.mean(np.einsum("ij,ij->i", ctr, ctr) <= 0.05**2)
    assert coverage(vox, [axis]) == pytest.approx(expected)
    half = Cylinder("c", axis.start, np.array([0.095, 0.095, 0.095]), 0.05)
    assert coverage(vox, [half]) == pytest.approx(expected / 2, abs=0.01)
    assert coverage(vox, [axis, half]) == pytest.approx(expected)


def test_cloud_scores_count_exactly_with_one_voxel_cells():
    vox = _block()
    cloud = VoxelCloud(vox, cell=0.01)
    start = np.array([0.095, 0.095, 0.0])
    dirs = cone_directions(np.array([0, 0, 1.0]), np.radians(30), np.radians(10))
    got = cloud.scores(start, dirs, 0.15, 0.04)
    want = [cylinder_mask(vox.points, start, start + 0.15 * d, 0.04).sum() for d in dirs]
    np.testing.assert_allclose(got, want)
    pooled = VoxelCloud(vox, cell=0.02).scores(start, dirs, 0.15, 0.04)
    assert np.abs(pooled - want).max() <= 0.12 * max(want)


def test_cone_directions_stay_within_the_range():
    c = np.array([0.3, -0.2, 0.9])
    dirs = cone_directions(c, np.radians(15), np.radians(3))
    assert len(dirs) == 121
    ang = np.degrees(np.arccos(np.clip(dirs @ (c / np.linalg.norm(c)), -1, 1)))
    assert ang.max() <= 15 * np.sqrt(2) + 1e-6 and ang.min() < 1e-6


def _y_graph():
    # root 0 at the origin; a trunk up to 2 and a fork 2 -> 3, 2 -> 4
    pos = np.array([[0, 0, 0], [0, 0, 0.5], [0, 0, 1.0], [0.5, 0, 1.5], [-0.5, 0, 1.5]], float)
    edges = np.array([[0, 1], [1, 2], [2, 3], [2, 4]])
    return ReebGraph(pos, np.linspace(0, 1, 5), np.zeros((5, 2)), np.ones(5), edges, root=0, leaves=(3, 4))


def test_sphere_meets_the_graph_where_expected():
    wg = WorkGraph(_y_graph())
    hits = wg.sphere_intersections(np.zeros(3), 0.75)
    np.testing.assert_allclose([h[0] for h in hits], [[0, 0, 0.75]])
    hits = wg.sphere_intersections(np.array([0, 0, 1.0]), np.sqrt(0.125))
    got = np.array(sorted(tuple(h[0]) for h in hits))
    np.testing.assert_allclose(got, [(-0.25, 0, 1.25), (0, 0, 1 - np.sqrt(0.125)), (0.25, 0, 1.25)], atol=1e-9)


def test_inserted_node_splits_its_edge_and_paths_run_through_it():
    wg = WorkGraph(_y_graph())
    point, a, b = wg.sphere_intersections(np.zeros(3), 0.75)[0]
    n = wg.insert_on_edge(a, b, point)
    assert wg.adj[n] == {1, 2} and 2 not in wg.adj[1]
    assert wg.shortest_path(0, 3) == [0, 1, n, 2, 3]


def test_claim_path_duplicates_shared_nodes_steps_1_to_6():
    wg = WorkGraph(_y_graph())
    first = wg.claim_path(wg.shortest_path(0, 3))  # part A claims 0-1-2-3
    assert first == [0, 1, 2, 3] and all(wg.flag[n] for n in first)
    second = wg.claim_path(wg.shortest_path(0, 4))  # part B runs over 1 and 2, already T
    c1, c2 = second[1], second[2]
    assert second[0] == 0 and second[-1] == 4 and c1 >= 5 and c2 >= 5
    np.testing.assert_allclose(wg.pos[c1], wg.pos[1])
    np.testing.assert_allclose(wg.pos[c2], wg.pos[2])
    assert wg.original[c1] == 1 and wg.original[c2] == 2
    assert wg.adj[c1] == {0, c2} and wg.adj[c2] == {c1, 4}  # B's own path
    assert wg.adj[2] == {1, 3}  # A keeps its path; the edge 2-4 moved to the copy (step 6)
    assert all(wg.flag[n] for n in second)


def test_a_graph_copy_and_the_explained_marks_come_back_as_they_were():
    wg = WorkGraph(_y_graph())
    saved = wg.copy()
    wg.claim_path(wg.shortest_path(0, 3))
    wg.claim_path(wg.shortest_path(0, 4))  # copies nodes 1 and 2, rewires 2-4
    assert wg.n_nodes == 7 and saved.n_nodes == 5 and not any(saved.flag)
    assert saved.adj[2] == {1, 3, 4} and saved.shortest_path(0, 4) == [0, 1, 2, 4]
    np.testing.assert_array_equal(saved.positions(), _y_graph().positions)
    cloud = VoxelCloud(figure_voxels(posed_state(default_body(1.75), "standing"), spacing=0.02), 0.02)
    start, axis = np.array(cloud.points[0]), np.array([0, 0, 1.0])
    before = cloud.scores(start, axis[None], 0.4, 0.1, exclusive=True)
    marks = cloud.marks()
    cloud.explain(start, start + 0.4 * axis, 0.1)
    assert cloud.scores(start, axis[None], 0.4, 0.1, exclusive=True)[0] < before[0]
    cloud.restore(marks)
    assert cloud.scores(start, axis[None], 0.4, 0.1, exclusive=True)[0] == before[0]
    assert not cloud.explained.any()


@pytest.mark.parametrize("method, name", [("paper", "standing"), ("paper", "kick"), ("paper", "t_pose"),
                                          ("improved", "standing"), ("improved", "kick"), ("improved", "t_pose"),
                                          ("improved", "hands_on_hips"), ("improved", "crouch")])
def test_fit_on_an_ideal_graph_finds_the_true_joints(method, name):
    state = posed_state(default_body(1.75), name)
    vox = figure_voxels(state, spacing=0.02)
    graph = figure_graph(state)
    pose = fit_pose(graph, vox, state.body, FitParams(method=method))
    err = np.linalg.norm(pose.joints - state.joints(), axis=1)
    assert err.mean() < 0.02 and err.max() < 0.06, (name, method, err.round(3))
    assert pose.extras["status"] == "ok" and 0.6 < pose.coverage <= 1.0


def test_improved_fit_survives_a_noisy_graph_with_a_hand_loop():
    vox, graph, truth, body = make_figure("hands_on_hips", spacing=0.02, noise=0.015,
                                          contacts=(("left_wrist", "left_hip"), ("right_wrist", "right_hip")))
    pose = fit_pose(graph, vox, body, FitParams(method="improved"))
    err = np.linalg.norm(pose.joints - truth, axis=1)
    assert err.mean() < 0.06, err.round(3)  # measured 0.044 (shoulders ~9 cm: the facing on 2 cm voxels)
    # no left/right swap: the left wrist is nearer the true left wrist than the true right one
    lw = pose.joints[JOINT_INDEX["left_wrist"]]
    assert np.linalg.norm(lw - truth[JOINT_INDEX["left_wrist"]]) < np.linalg.norm(lw - truth[JOINT_INDEX["right_wrist"]])


def test_fit_rejects_an_empty_graph_and_unknown_methods():
    vox, graph, _, body = make_figure("standing", spacing=0.03)
    empty = ReebGraph(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2), int), 0, ())
    with pytest.raises(EstimationError, match="the Reeb graph is empty"):
        fit_pose(empty, vox, body, FitParams(method="paper"))
    with pytest.raises(InputError, match="fit method must be one of"):
        fit_pose(graph, vox, body, FitParams(method="magic"))


def test_paper_fit_takes_the_wrong_arm_when_hands_touch_the_hips():
    """The paper's known failure (its section 5): eq. 4 picks a wrong intersection; ours does not."""
    state = posed_state(default_body(1.75), "hands_on_hips")
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(state)
    errs = {m: np.linalg.norm(fit_pose(graph, vox, state.body, FitParams(method=m)).joints - state.joints(), axis=1)
            for m in ("paper", "improved")}
    assert errs["paper"].max() > 0.2 and errs["improved"].max() < 0.06


def test_fig10_and_the_fig11_curves_draw(tmp_path):
    from PIL import Image

    from reebpose.viz.fig10 import plot_fig10
    from reebpose.viz.plots import plot_coverage_per_frame, plot_error_per_frame

    vox, graph, truth, body = make_figure("t_pose", spacing=0.03)
    pose = fit_pose(graph, vox, body, FitParams(method="improved"))
    png = plot_fig10(vox, graph, pose, tmp_path / "fig10.png", truth=truth)
    img = np.asarray(Image.open(png).convert("L"))
    assert img.shape[1] > 2 * img.shape[0] and img.std() > 10  # three panels, not blank
    curves = plot_coverage_per_frame({"improved": [0.85, 0.86], "baseline": [0.8, 0.6]}, tmp_path / "fig11.png")
    errors = plot_error_per_frame({"improved": [30.0, 35.0], "baseline": [40.0, 120.0]}, tmp_path / "err.png")
    for png in (curves, errors):
        assert np.asarray(Image.open(png).convert("L")).std() > 10


def test_estimated_body_fits_the_figure_it_was_measured_on():
    from reebpose.body import estimate_body

    state = posed_state(default_body(1.75), "t_pose")
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(state)
    from reebpose.body import part_radii
    from reebpose.config import BodyParams

    for how in ("head_foot", "graph"):  # capsule figures have no feet and straight paths: both read them a little short
        body = estimate_body([vox], [graph], up=np.array([0, 0, 1.0]), params=BodyParams(height_from=how))
        assert body.height == pytest.approx(1.75, rel=0.1), how
    # capsules 5 % fatter than the model's cylinders; the radius holding 90 % of a full disc is sqrt(0.9) of it
    radii = part_radii(vox, state.cylinders(), 0.9)
    assert np.median(radii / state.body.radii) == pytest.approx(1.05 * np.sqrt(0.9), rel=0.05)
    assert np.median(body.radii / state.body.radii) == pytest.approx(1.05 * np.sqrt(0.9), rel=0.1)


def test_hard_frames_are_told_from_the_true_joints():
    from reebpose.bench_fit import hard_frames

    body = default_body(1.75)
    names = ["standing", "hands_on_hips", "arms_crossed", "feet_together", "crouch"]
    truth = np.stack([posed_state(body, n).joints() for n in names])
    tags = hard_frames(truth, np.array([0, 0, 1.0]))
    for k, name in enumerate(names):
        expected = {t for t in tags if t == name}
        assert {t for t, m in tags.items() if m[k]} == expected, (name, {t: m[k] for t, m in tags.items()})


def _upside_down(state):
    """The same figure turned 180 degrees about a horizontal axis through its root (a handstand)."""
    flip = np.diag([1.0, -1.0, -1.0])
    s = state.copy()
    s.set_root_rotation(flip @ state.R)
    s.dirs = state.dirs @ flip.T
    return s


def test_improved_fit_finds_a_handstand_only_with_the_upside_down_hypothesis():
    state = _upside_down(posed_state(default_body(1.75), "t_pose"))
    vox, graph, truth = figure_voxels(state, spacing=0.02), figure_graph(state), state.joints()
    up = np.array([0, 0, 1.0])
    # the capsule figure fills its cylinders far better than a body does: try the flip whatever the overlap
    pose = fit_pose(graph, vox, state.body, FitParams(upside_down_below=1.0, head_cue="off"), up=up)
    err = np.linalg.norm(pose.joints - truth, axis=1)
    assert err.mean() < 0.03, err.round(3)
    assert pose.extras.get("upside_down") is True
    upright_only = fit_pose(graph, vox, state.body, FitParams(upside_down=False, torso_core=False, head_cue="off"), up=up)
    assert np.linalg.norm(upright_only.joints - truth, axis=1).mean() > 0.3  # the chest sent down the legs' way
    # the head leaf below the waist says so without the second fit
    cued = fit_pose(graph, vox, state.body, FitParams(upside_down=False), up=up)
    assert np.linalg.norm(cued.joints - truth, axis=1).mean() < 0.03
    assert cued.extras["hypotheses"] == ["toward the head leaf"] and cued.extras.get("upside_down") is True


def test_the_upside_down_chest_without_a_graph_branch_is_sought_pointing_down(monkeypatch):
    import reebpose.fit_improved as fi

    # a cartwheel's root band can sit so near the hands and head that no branch reaches a chest's length down
    state = _upside_down(posed_state(default_body(1.75), "t_pose"))
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(state)
    monkeypatch.setattr(fi, "candidates", lambda *args: [])
    up = np.array([0, 0, 1.0])
    f = fi.Fitter(graph, VoxelCloud(vox, 0.02), state.body, FitParams())
    f.torso(up, upside_down=True)
    assert "chest" in f.failed
    assert f.state.dirs[1] @ state.dirs[1] > np.cos(np.radians(10))  # down the true chest, not up the legs


def test_a_torso_turned_the_wrong_way_is_turned_back_by_the_feet(monkeypatch):
    import reebpose.fit_improved as fi

    state = posed_state(default_body(1.75), "standing", facing_deg=30.0)
    vox, graph, truth = figure_voxels(state, spacing=0.02), figure_graph(state), state.joints()
    forward = state.R[:, 1]
    monkeypatch.setattr(fi, "lateral_from_torso", lambda *args: forward)  # the facing search 90 degrees off
    pose = fit_pose(graph, vox, state.body, FitParams())
    err = np.linalg.norm(pose.joints - truth, axis=1)
    assert pose.extras.get("turned_by_feet") is True
    assert err.mean() < 0.035, err.round(3)  # measured 0.029 with hard scores, 0.031 with the soft edge (0.255 not refitted)
    off = fit_pose(graph, vox, state.body, FitParams(facing_refit_deg=180.0))  # never refit: the turn stays wrong
    assert np.linalg.norm(off.joints - truth, axis=1).mean() > err.mean() + 0.02


def _stick_figure(flip: bool = False):
    """``shapes.stick_figure`` at 2 cm, or mirrored top to bottom (a handstand): voxels, Reeb graph, cloud, points."""
    from reebpose import shapes
    from test_reeb import skeleton

    vox, points = shapes.stick_figure(0.02)
    if flip:
        vox = Voxels(vox.occupancy[:, :, ::-1].copy(), vox.origin, vox.spacing)
    return vox, skeleton(vox)[2], VoxelCloud(vox, 0.02), points


@pytest.mark.parametrize("flip", [False, True])
def test_head_leaf_is_the_thickest_tip_whichever_way_up(flip):
    from reebpose.headleaf import head_leaf

    vox, graph, cloud, points = _stick_figure(flip)
    node = head_leaf(graph, cloud)
    crown = points["head_tip"] * ([1, 1, -1] if flip else 1) + ([0, 0, vox.origin[2] * 2 + (vox.shape[2] - 1) * vox.spacing] if flip else 0)
    assert node is not None and np.linalg.norm(graph.positions[node] - crown) < 0.08
    # a hand would have to hold 3x a foot's voxels to count as the head: no tip qualifies then
    assert head_leaf(graph, cloud, params=FitParams(head_cue_ratio=3.0)) is None


def test_root_centring_moves_across_the_torso_not_along_it():
    from reebpose import shapes
    from reebpose.fit_improved import centred

    # a trunk (radius 15 cm, axis x = y = 0) and an arm hanging against its flank
    vox = shapes.capsules([((0, 0, 0.8), (0, 0, 1.4)), ((0.2, 0, 0.9), (0.2, 0, 1.4))], [0.15, 0.05], 0.02)
    cloud = VoxelCloud(vox, 0.02)
    start = np.array([0.12, 0.03, 1.1])  # where a band centroid lands when it takes in the arm
    p = centred(cloud, start, 0.18, 10)
    assert np.hypot(p[0], p[1]) < 0.02 < np.hypot(start[0], start[1]) - 0.08
    assert p[2] == pytest.approx(start[2], abs=0.01)  # along the trunk it stays
    assert np.array_equal(centred(cloud, start, 0.18, 0), start)


def test_torso_lateral_axis_is_its_widest_direction():
    from reebpose import shapes
    from reebpose.facing import lateral_from_torso

    side = np.array([np.cos(np.radians(30)), np.sin(np.radians(30)), 0.0])  # the person's right, 30 deg off x
    trunk = [((0.1 * s * side[0], 0.1 * s * side[1], 0.9), (0.1 * s * side[0], 0.1 * s * side[1], 1.4)) for s in (-1, 1)]
    vox = shapes.capsules(trunk, [0.1, 0.1], 0.02)  # 40 cm wide, 20 cm deep
    axis = lateral_from_torso(VoxelCloud(vox, 0.02), np.array([0, 0, 0.9]), np.array([0, 0, 1.0]), 0.5, 0.15)
    assert abs(axis @ side) > np.cos(np.radians(3))


def test_a_head_leaf_above_the_waist_still_lets_a_poor_fit_try_the_flip_and_keeps_the_upright_one():
    vox, graph, _, points = _stick_figure()
    body, up = default_body(1.75), np.array([0, 0, 1.0])
    always = FitParams(upside_down_below=1.0)  # try the flip whatever the overlap
    # a handstand's legs held together can make the thickest tip above the waist: the head leaf above rules nothing
    # out (cmu_05_06's cartwheel frames fitted upright at IoU 0.46-0.51 were never flipped)...
    pose = fit_pose(graph, vox, body, always, up=up)
    assert "upside down" in pose.extras["hypotheses"]
    # ...and on an upright figure the upright fit overlaps more and is kept: the head stays at the top
    assert not pose.extras.get("upside_down")
    assert np.linalg.norm(pose.joint("head") - points["head_tip"]) < 0.08  # measured 4.3 cm (the joint sits below the crown)


def test_an_inverted_body_may_move_further_to_put_its_crown_on_the_head_leaf():
    from reebpose.fit_improved import Fitter, head_anchor
    from reebpose.headleaf import head_leaf

    _, graph, cloud, _ = _stick_figure(flip=True)  # a handstand
    leaf = graph.positions[head_leaf(graph, cloud)]
    body, down = default_body(1.75), np.array([0, 0, -1.0])
    f = Fitter(graph, cloud, body, FitParams())
    f.state.root = leaf - (body.lengths[1] + body.lengths[2] - 0.33) * down  # the root band 33 cm too near the head
    f.state.dirs[1] = f.state.dirs[2] = down
    assert head_anchor(f, down) == pytest.approx(-FitParams().root_search_down)  # upright rules: clipped
    f.inverted = True
    assert head_anchor(f, down) == pytest.approx(-0.33, abs=1e-6)  # the crown lands on the leaf


def _stick_fitter():
    """A ``Fitter`` on the stick figure (1.75 m body), its head leaf's node and position, and up."""
    from reebpose.fit_improved import Fitter
    from reebpose.headleaf import head_leaf

    _, graph, cloud, _ = _stick_figure()
    node = head_leaf(graph, cloud)
    body = default_body(1.75)
    return Fitter(graph, cloud, body, FitParams()), body, node, graph.positions[node], np.array([0, 0, 1.0])


def test_the_head_leaf_anchors_the_crown_even_when_the_head_cylinder_points_astray():
    from reebpose.fit_improved import head_anchor

    f, body, node, leaf, up = _stick_fitter()
    f.state.dirs[1] = up
    f.state.dirs[2] = [1.0, 0, 0]  # a head that found no branch (4 cameras' phantoms), lying sideways
    f.state.root = leaf - body.lengths[1] * up - body.lengths[2] * f.state.dirs[2] + 0.1 * up  # the crown 10 cm high
    crown_offset = (leaf - f.state.end(2)) @ up
    assert crown_offset == pytest.approx(-0.1)
    assert head_anchor(f, up) is None  # no leaf lies along that head's axis
    f.head_node = node  # the head test found it: it anchors the height
    assert head_anchor(f, up) == pytest.approx(crown_offset)


def test_a_head_like_leaf_below_the_waist_lets_the_upside_down_fit_win_by_less():
    from reebpose.fit_improved import flip_margin

    up, body = np.array([0, 0, 1.0]), default_body(1.75)
    for flip, expected in ((False, 0.0), (True, FitParams().flip_margin)):
        _, graph, cloud, _ = _stick_figure(flip)
        assert flip_margin(graph, cloud, body, FitParams(), up) == expected
    assert flip_margin(graph, cloud, body, FitParams(flip_margin=0.0), up) == 0.0  # the handstand, margin off


def test_the_waist_from_the_head_lies_the_crown_to_waist_length_from_the_leaf_toward_the_graph_root():
    from reebpose.fit_improved import waist_from_head
    from reebpose.headleaf import head_leaf

    _, graph, cloud, _ = _stick_figure()
    node, body = head_leaf(graph, cloud), default_body(1.75)
    head = graph.positions[node]
    high = replace(graph, positions=graph.positions.copy())
    high.positions[graph.root] = head - [0.05, 0.0, 0.2]  # a root band climbed to the neck (arms spread)
    start = waist_from_head(high, node, body)
    length = body.lengths[1] + body.lengths[2]
    assert np.linalg.norm(start - head) == pytest.approx(length)
    assert np.allclose(unit(start - head), unit(high.positions[graph.root] - head))
    assert waist_from_head(high, None, body) is None  # no head leaf
    on_head = replace(graph, positions=graph.positions.copy())
    on_head.positions[graph.root] = head
    assert waist_from_head(on_head, node, body) is None  # no direction to go


def test_a_graph_root_at_the_neck_is_rescued_by_the_waist_from_the_head():
    from reebpose.headleaf import head_leaf

    vox, graph, cloud, points = _stick_figure()
    node = head_leaf(graph, cloud)
    neckish = int(np.argmin(np.linalg.norm(graph.positions - points["neck"], axis=1)))
    high = replace(graph, root=neckish)  # the lowest-mu node where a spread of the arms can put it
    body, up = default_body(1.75), np.array([0, 0, 1.0])
    waist = lambda pose: pose.cylinders[1].start  # noqa: E731  the chest starts at the waist joint
    alone = FitParams(torso_core=False)  # the torso's core rescues it too (test_torsocore): this hypothesis alone
    plain = fit_pose(high, vox, body, replace(alone, waist_from_head=False), up=up)
    rescued = fit_pose(high, vox, body, alone, up=up)
    assert node is not None and rescued.extras.get("waist_from_head")
    assert np.linalg.norm(waist(rescued) - points["pelvis"]) < np.linalg.norm(waist(plain) - points["pelvis"])
    assert np.linalg.norm(waist(rescued) - points["pelvis"]) < 0.1


def test_the_facing_cue_weighs_the_knees_as_asked():
    from reebpose.facing import forward_cue

    state = posed_state(default_body(1.75), "crouch")  # knees bent forward, toes forward of the ankles
    cloud = VoxelCloud(figure_voxels(state, spacing=0.02), 0.02)
    feet, both = forward_cue(cloud, state, knees=0.0), forward_cue(cloud, state)
    knees = np.zeros(3)
    for thigh, shank in ((7, 8), (9, 10)):
        hip, knee, ankle = state.start(thigh), state.end(thigh), state.end(shank)
        line = unit(ankle - hip)
        knees += (knee - hip) - ((knee - hip) @ line) * line
    fwd = state.R[:, 1]
    assert np.allclose(both - feet, 5.0 * knees)
    assert feet @ fwd > 0 and knees @ fwd > 0.05  # each says forward on their own
    assert np.allclose(forward_cue(cloud, state, knees=0.5), feet + 2.5 * knees)


def test_a_knee_counts_in_the_facing_only_beyond_a_bend_of_least():
    from reebpose.facing import facing_is_swapped, forward_cue

    body = default_body(1.75)
    state = posed_state(body, "stand")  # straight legs, each knee 5 cm behind its hip-ankle line: fit scatter
    fwd, down = state.R[:, 1], np.array([0, 0, -1.0])
    for thigh, shank in ((7, 8), (9, 10)):
        state.dirs[thigh], state.dirs[shank] = unit(down - 0.12 * fwd), unit(down + 0.12 * fwd)
    cloud = VoxelCloud(figure_voxels(state, spacing=0.02), 0.02)
    feet = forward_cue(cloud, state, knees=0.0)
    assert feet @ fwd > 0.2  # the toes say forward
    assert facing_is_swapped(cloud, state)  # every bend counted: the knees outweigh the feet
    assert np.allclose(forward_cue(cloud, state, least=0.045), feet)  # a bend of 0.028 x the height: nothing
    assert not facing_is_swapped(cloud, state, least=0.045)
    crouch = posed_state(body, "crouch")  # bends far beyond 0.045: each counts by its excess
    cloud = VoxelCloud(figure_voxels(crouch, spacing=0.02), 0.02)
    excess = np.zeros(3)
    for thigh, shank in ((7, 8), (9, 10)):
        hip, knee, ankle = crouch.start(thigh), crouch.end(thigh), crouch.end(shank)
        line = unit(ankle - hip)
        off = (knee - hip) - ((knee - hip) @ line) * line
        assert np.linalg.norm(off) > 0.045 * body.height
        excess += off * (1 - 0.045 * body.height / np.linalg.norm(off))
    assert np.allclose(forward_cue(cloud, crouch, least=0.045), forward_cue(cloud, crouch, knees=0.0) + 5.0 * excess)


def _legs_posed(kind: str):
    """A standing figure with its legs in a split (the right one raised past the horizontal) or truly crossed;
    returns the state, its graph and cloud, and the same state with the legs exchanged (each thigh toward the
    other's knee, each shank toward the other's ankle)."""
    from reebpose.fit_improved import exchanged_legs

    state = posed_state(default_body(1.75), "standing")
    right, fwd, down = state.R[:, 0], state.R[:, 1], np.array([0, 0, -1.0])
    left_leg, right_leg = ((unit(down - 0.9 * right), unit(1.3 * right - 0.3 * down)) if kind == "split"
                           else (unit(down + 0.3 * right + 0.2 * fwd), unit(down - 0.3 * right)))
    state.dirs[7] = state.dirs[8] = left_leg
    state.dirs[9] = state.dirs[10] = right_leg
    return state, figure_graph(state), VoxelCloud(figure_voxels(state, spacing=0.02), 0.02), exchanged_legs(state)


def test_legs_fitted_crossed_in_a_split_are_uncrossed():
    import reebpose.fit_improved as fi

    truth, graph, cloud, crossed = _legs_posed("split")
    assert not fi.legs_crossed(truth) and fi.legs_crossed(crossed)
    f = fi.Fitter(graph, cloud, truth.body, FitParams())
    f.state = crossed
    assert fi.uncross_legs(f)
    assert not fi.legs_crossed(f.state)
    assert max(np.linalg.norm(f.state.end(i) - truth.end(i)) for i in (7, 8, 9, 10)) < 0.03  # knees, ankles
    assert fi.overlap(cloud, f.state) > fi.overlap(cloud, crossed) + 0.05


def test_legs_truly_crossed_stay_crossed():
    import reebpose.fit_improved as fi

    truth, graph, cloud, _ = _legs_posed("crossed")
    assert fi.legs_crossed(truth)
    f = fi.Fitter(graph, cloud, truth.body, FitParams())
    f.state = truth.copy()
    assert not fi.uncross_legs(f)  # refitted uncrossed they overlap the voxels less
    assert np.array_equal(f.state.dirs, truth.dirs)


def test_the_pelvis_follows_its_voxels_only_within_its_cone_of_the_chest():
    import reebpose.fit_improved as fi
    from figure import _rot

    # a pelvis bent 45 deg sideways from the chest (a cartwheel's pelvis cylinder falls into a spread thigh)
    state = posed_state(default_body(1.75), "standing")
    state.set_root_rotation(_rot(state.R[:, 1], 45.0) @ state.R)
    state.dirs[0] = -state.R[:, 2]
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(state)
    for cone, low, high in ((60.0, 40.0, 50.0), (35.0, 0.0, 35.5)):
        f = fi.Fitter(graph, VoxelCloud(vox, 0.02), state.body, FitParams(pelvis_cone_deg=cone))
        f.torso(np.array([0, 0, 1.0]))
        tilt = np.degrees(np.arccos(np.clip(-f.state.dirs[0] @ f.state.dirs[1], -1, 1)))
        assert low <= tilt <= high, (cone, tilt)
        for chain in fi.CHAINS:
            f.limb(chain)
        fi.refit_limbs(f)
        assert np.degrees(np.arccos(np.clip(-f.state.dirs[0] @ f.state.dirs[1], -1, 1))) <= cone + 0.5


def test_a_forearm_folded_to_the_shoulder_without_a_graph_branch_is_found_folded():
    body = default_body(1.75)
    state = posed_state(body, "standing")
    fwd, right, up = state.R[:, 1], state.R[:, 0], np.array([0, 0, 1.0])
    state.dirs[5] = unit(-up + 0.5 * fwd + 0.2 * right)  # the right upper arm down and forward
    state.dirs[6] = unit(up - 0.1 * fwd)  # its forearm folded back up (24 deg off the upper arm reversed): the hand at the shoulder
    hanging = posed_state(body, "standing")  # the graph shows the arm hanging, where no voxel is (the hand's loop hid its branch)
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(hanging)
    wrist = JOINT_INDEX["right_wrist"]
    errors = {}
    for folded in (False, True):
        pose = fit_pose(graph, vox, state.body, FitParams(forearm_folded=folded))
        errors[folded] = np.linalg.norm(pose.joints - state.joints(), axis=1)
    # measured: folded, the wrist 1.0 cm off (every joint 1 cm, the capsules' fat). Without the folded start the
    # wrist was 43 cm off (the forearm hung) while the forearm's options were sought before the upper arm's voxels
    # were explained; sought after them (``Fitter.limb``), the search from the hanging branch climbs to it too (1.4 cm)
    assert errors[True][wrist] < 0.05 and errors[True].mean() < 0.03, errors[True].round(3)
    assert errors[False][wrist] < 0.05, errors[False].round(3)


def test_a_forearm_held_before_the_belly_without_a_graph_branch_is_rescued_from_the_body_axes():
    body = default_body(1.75)
    state = posed_state(body, "standing")
    fwd, right = state.R[:, 1], state.R[:, 0]
    state.dirs[6] = unit(fwd + 0.35 * right)  # the right forearm level and forward: a hand held before the belly
    hanging = posed_state(body, "standing")  # the graph shows the arm hanging (the hand's contact hid its branch)
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(hanging)
    # where the forearm would hang, something thinner than it (the flank of a thigh, a prop): a poorer fit nearby
    grid = np.stack(np.meshgrid(*[vox.origin[a] + vox.spacing * np.arange(vox.shape[a]) for a in range(3)],
                                indexing="ij"), -1).reshape(-1, 3)
    elbow = hanging.start(6)
    thin = cylinder_mask(grid, elbow + 0.06 * hanging.dirs[6], hanging.end(6), 0.5 * body.radii[6]).reshape(vox.shape)
    vox = Voxels(vox.occupancy | thin, vox.origin, vox.spacing)
    wrist = JOINT_INDEX["right_wrist"]
    poses = {rescue: fit_pose(graph, vox, state.body, FitParams(forearm_rescue=rescue)) for rescue in (False, True)}
    errors = {k: np.linalg.norm(p.joints - state.joints(), axis=1) for k, p in poses.items()}
    # measured: rescued from the body's axes the wrist 0.8 cm off (every joint 1.1 cm); without, 35 cm (the forearm
    # on the thin part: hanging, folded, every start 70-110 deg off)
    assert errors[True][wrist] < 0.05 and errors[True].mean() < 0.03, errors[True].round(3)
    assert errors[False][wrist] > 0.15, errors[False].round(3)
    assert poses[True].extras.get("forearms_rescued") and not poses[False].extras.get("forearms_rescued")
    assert poses[True].extras["overlap"] > poses[False].extras["overlap"]
    left = [JOINT_INDEX[n] for n in ("left_shoulder", "left_elbow", "left_wrist")]  # the other arm filled: not moved
    np.testing.assert_allclose(poses[True].joints[left], poses[False].joints[left], atol=1e-9)


def test_a_lower_part_keeps_lower_candidates_sphere_hits_and_an_upper_part_candidates(monkeypatch):
    import reebpose.fit_improved as fi

    state = posed_state(default_body(1.75), "standing")
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(state)
    f = fi.Fitter(graph, VoxelCloud(vox, 0.02), state.body, FitParams(candidates=3, lower_candidates=2))
    f.state = state.copy()
    node = f.wg.attach(state.start(4))

    def hits(wg, cloud, score, start, length, radius, away_from=None):  # four sphere hits, best first
        return [(10.0 - k, start + length * unit(state.dirs[4] + 0.1 * k * state.R[:, 0]), node, node) for k in range(4)]

    monkeypatch.setattr(fi, "candidates", hits)
    lower, upper = f.options(4, node), f.options(3, node)
    # each kept hit is refined by a search and listed with its hit; the hanging (and, for a forearm, the folded)
    # start adds options without one
    assert sum(o[2] is not None for o in lower) == 2 and len(lower) == 4
    assert sum(o[2] is not None for o in upper) == 3 and len(upper) == 4


@pytest.mark.parametrize("move, second", [(0.05, True), (0.03, False)])
def test_a_root_move_over_second_pass_move_fits_the_limbs_again_from_the_graph(monkeypatch, move, second):
    import reebpose.fit_improved as fi

    state = posed_state(default_body(1.75), "standing")
    vox, graph = figure_voxels(state, spacing=0.02), figure_graph(state)
    calls = {"second_pass": 0, "refit_limbs": 0}
    for name in calls:
        def spy(*args, _name=name, _real=getattr(fi, name), **kw):
            if _name != "second_pass" or kw.get("chains") != ():  # the head anchor's move starts no limbs
                calls[_name] += 1
            return _real(*args, **kw)
        monkeypatch.setattr(fi, name, spy)
    monkeypatch.setattr(fi, "refine_root", lambda f: move * f.state.R[:, 0])  # the whole body moved sideways
    fi.fit_once(graph, VoxelCloud(vox, 0.02), state.body, FitParams(second_pass_move=0.04, head_anchor_first=False), None)
    assert calls == ({"second_pass": 1, "refit_limbs": 0} if second else {"second_pass": 0, "refit_limbs": 1}), calls


def test_with_a_root_pass_the_first_limbs_only_place_the_body_and_the_limbs_are_fitted_again(monkeypatch):
    import reebpose.fit_improved as fi

    state = posed_state(default_body(1.75), "standing")
    vox, graph, truth = figure_voxels(state, spacing=0.02), figure_graph(state), state.joints()
    seen = []

    def spy(f, graph, move, chains=fi.CHAINS, params=None):
        seen.append(((params or f.params).candidates, f.params.candidates, chains == ()))
        return real(f, graph, move, chains=chains, params=params)

    real = fi.second_pass
    monkeypatch.setattr(fi, "second_pass", spy)
    params = FitParams(root_pass_candidates=1, candidates=3, second_pass_move=0.04)
    pose = fit_pose(graph, vox, state.body, params)
    # every whole fit ends with one second pass over the limbs with the full count, after a first fit with 1
    limb_passes = [s for s in seen if not s[2]]
    assert limb_passes and all(s[:2] == (3, 1) for s in limb_passes), seen
    assert len(limb_passes) == len(pose.extras["hypotheses"])
    assert np.linalg.norm(pose.joints - truth, axis=1).mean() < 0.03
    seen.clear()
    fit_pose(graph, vox, state.body, replace(params, root_pass_candidates=0))
    assert all(s[0] == 3 for s in seen)  # off: the first fit is the full one (a second pass only after a big move)


def test_a_head_whose_branch_is_short_only_because_its_crown_sits_on_the_leaf_is_no_failure():
    f, body, node, leaf, up = _stick_fitter()
    f.state.dirs[1] = f.state.dirs[2] = up
    f.state.root = leaf - (body.lengths[1] + body.lengths[2] - 0.02) * up  # the leaf 2 cm short of the head's length
    assert not f.head_on_leaf()  # no head leaf known yet
    f.head_node = node
    assert f.head_on_leaf()
    f.accept(2, f.wg.root, None, up)  # no sphere crossing: searched in the voxels, not named a failure
    assert f.failed == []
    f.state.root = leaf - (body.lengths[1] + body.lengths[2] + 0.05) * up  # the leaf out of the head's reach
    assert not f.head_on_leaf()
    f.accept(2, f.wg.root, None, up)
    assert f.failed == ["head"]
