"""The skeleton graph on realistic bodies: the anny body carved from 8 cameras.

The bundled sample (``reebpose.synth.sequence.sample_dir``: the project's keyframed
routine, 121 frames at 30 fps, 1 cm voxels) runs everywhere; the rendered CMU clip
(``cmu_sequence`` fixture) needs anny and is marked slow. Each frame's ground truth
records the 15 joints and the five body tips (crown, ends of the hands, ends of the
feet): the leaves must find the tips, the root the waist.
"""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from reebpose.core import JOINT_INDEX
from reebpose.geodesic import integral_geodesic
from reebpose.io.sequence import SequenceDir
from reebpose.reeb import reeb_graph
from reebpose.surface import extract_surface
from reebpose.synth.sequence import sample_dir

#: Frames of the routine: standing, arms raised, the turn (arms out), and a kick: every limb free.
FREE = (3, 15, 45, 66, 81)
HANDS_ON_HIPS = 30


def graph_of(seq: SequenceDir, i: int):
    mesh = extract_surface(seq.frame(i).voxels)
    return reeb_graph(mesh, integral_geodesic(mesh))


def tip_distances(graph, tips: np.ndarray) -> np.ndarray:
    """(matched tips,) distance from each tip to its own leaf (one leaf per tip, least total distance)."""
    leaves = graph.positions[list(graph.leaves)]
    dist = np.linalg.norm(tips[:, None] - leaves[None], axis=2)
    rows, cols = linear_sum_assignment(dist)
    return dist[rows, cols]


@pytest.fixture(scope="module")
def sample():
    seq = SequenceDir(sample_dir())
    return seq, seq.ground_truth


@pytest.mark.parametrize("frame", FREE)
def test_free_limbs_give_five_leaves_at_the_five_tips(sample, frame):
    seq, gt = sample
    graph = graph_of(seq, frame)
    near = tip_distances(graph, gt.tips[frame])
    assert len(near) == 5 and near.max() < 0.08  # measured 0.2-3.4 cm over the routine's free frames
    assert graph.loops == 0


@pytest.mark.parametrize("frame", FREE)
def test_root_is_the_waist_band_within_15_cm_of_the_pelvis(sample, frame):
    seq, gt = sample
    graph = graph_of(seq, frame)
    joints = gt.joints[frame]
    pelvis, neck = joints[JOINT_INDEX["pelvis"]], joints[JOINT_INDEX["neck"]]
    offset = graph.positions[graph.root] - pelvis
    assert np.linalg.norm(offset) < 0.15  # measured 9-12 cm on these frames
    axis = (neck - pelvis) / np.linalg.norm(neck - pelvis)
    assert offset @ axis > 0  # above the hip joints, up the trunk (near the navel)
    assert np.linalg.norm(offset - (offset @ axis) * axis) < 0.06  # on the trunk's axis, inside the body


def test_hands_on_hips_close_two_loops_and_keep_the_other_tips(sample):
    seq, gt = sample
    graph = graph_of(seq, HANDS_ON_HIPS)
    assert graph.loops == 2 and len(graph.stats["cycles"]) == 2
    tips = gt.tips[HANDS_ON_HIPS][[0, 3, 4]]  # crown and feet; the hands are on the hips
    assert tip_distances(graph, tips).max() < 0.08


@pytest.mark.slow
def test_cmu_dance_leaves_find_the_tips_in_every_frame(cmu_sequence):
    seq = SequenceDir(cmu_sequence)
    gt = seq.ground_truth
    for i in range(0, len(seq), 3):
        near = tip_distances(graph_of(seq, i), gt.tips[i])
        assert len(near) == 5 and near.max() < 0.08, f"frame {i}: {np.round(near, 3)}"  # measured <= 4.0 cm


def test_head_leaf_and_head_foot_height_on_the_routine(sample):
    from reebpose.body import body_from_joints, estimate_height
    from reebpose.config import BodyParams
    from reebpose.cylinders import VoxelCloud
    from reebpose.headleaf import head_leaf

    seq, gt = sample
    frames = list(range(0, len(seq), 10))
    voxels = [seq.frame(i).voxels for i in frames]
    graphs = [graph_of(seq, i) for i in frames]
    found = [head_leaf(g, VoxelCloud(v)) for g, v in zip(graphs, voxels)]
    crowns = [np.linalg.norm(g.positions[n] - gt.tips[i][0]) for g, n, i in zip(graphs, found, frames) if n is not None]
    assert len(crowns) >= 0.8 * len(frames) and max(crowns) < 0.05  # measured: 13 of 13 frames, 0.6-1.5 cm from the crown
    truth = body_from_joints(gt.joints).height
    height = estimate_height(voxels, graphs, seq.info.up_vector, BodyParams())
    assert height == pytest.approx(truth, rel=0.04)  # measured +1.5 % on these 13 frames (the raw path's: -1.3 %)


def test_torso_cross_section_gives_the_hip_line_on_the_routine(sample):
    from reebpose.body import default_body
    from reebpose.cylinders import VoxelCloud
    from reebpose.facing import lateral_from_torso

    seq, gt = sample
    body = default_body(1.65)
    angles = []
    for i in range(0, len(seq), 10):
        j = gt.joints[i]
        pelvis, neck = j[JOINT_INDEX["pelvis"]], j[JOINT_INDEX["neck"]]
        hips = j[JOINT_INDEX["right_hip"]] - j[JOINT_INDEX["left_hip"]]
        axis = lateral_from_torso(VoxelCloud(seq.frame(i).voxels), pelvis, neck - pelvis, body.lengths[1], body.radii[1])
        angles.append(np.degrees(np.arccos(abs(axis @ hips) / np.linalg.norm(hips))))
    assert max(angles) < 8, np.round(angles)  # measured 0-3 deg on these 13 frames (on the fitted torso of 160 CMU frames: median 9)


@pytest.mark.slow
def test_head_leaf_on_an_exact_body_shape(cmu_sequence):
    """A scan's exact shape (the rendered clip's body_voxels/) grows a face leaf below the crown; the head test takes
    the crown (``headleaf.outer_leaves``)."""
    from reebpose.body import body_from_joints
    from reebpose.cylinders import VoxelCloud
    from reebpose.headleaf import head_leaf
    from reebpose.io.voxels import read_npz

    seq = SequenceDir(cmu_sequence)
    gt = seq.ground_truth
    height = body_from_joints(gt.joints).height
    off = []
    for i in range(0, len(seq), 3):
        vox = read_npz(cmu_sequence / "body_voxels" / f"{i:06d}.npz")
        mesh = extract_surface(vox)
        graph = reeb_graph(mesh, integral_geodesic(mesh))
        n = head_leaf(graph, VoxelCloud(vox), height)
        off.append(np.inf if n is None else np.linalg.norm(graph.positions[n] - gt.tips[i][0]))
    # measured: 10 of 10 frames, 0.5-1.7 cm from the crown (without the merge: one frame took a face leaf 16 cm
    # below it, one found no head)
    assert max(off) < 0.05, np.round(off, 3)


def test_outer_leaves_keep_one_leaf_per_tip():
    from reebpose.core import ReebGraph
    from reebpose.headleaf import outer_leaves

    # root 0 (waist) > 1 (neck) > 2 (head) > 3 (crown leaf); 2 > 4 (face leaf, 16 cm below the crown); 1 > 5 > 6 (a
    # hand raised beside the head, 10 cm from the crown, reached down the arm); 0 > 7 (foot); 8: a piece cut off
    # beside the crown, 9: one cut off far away
    pos = np.array([[0, 0, 1.0], [0, 0, 1.45], [0, 0, 1.6], [0, 0, 1.75], [0, 0.08, 1.6], [0.3, 0, 1.45], [0.1, 0, 1.75],
                    [0, 0, 0.1], [0.02, 0, 1.7], [1.5, 0, 1.0]])
    edges = np.array([[0, 1], [1, 2], [2, 3], [2, 4], [1, 5], [5, 6], [0, 7]])
    g = ReebGraph(pos, np.linspace(0, 1, 10), np.zeros((10, 2)), np.ones(10), edges, 0, (3, 4, 6, 7, 8, 9))
    assert list(outer_leaves(g, 0.45)) == [3, 6, 7, 9]
    assert list(outer_leaves(g, 0.0)) == [3, 4, 6, 7, 8, 9]  # off: every leaf
    from_root, between = g.leaf_paths  # the graph distances, computed once per graph
    np.testing.assert_allclose(from_root[:4], [0.75, 0.68, 0.75 + np.hypot(0.2, 0.3), 0.9])
    assert np.isinf(from_root[4:]).all() and np.isinf(between[4, :4]).all() and between[4, 4] == 0
    np.testing.assert_allclose(between[0, 1], 0.15 + 0.08)
    assert g.leaf_paths is g.leaf_paths


def test_the_world_up_is_found_from_the_head_on_a_real_body():
    """The bundled routine's voxels (an anny body, z up), and the same with y and z exchanged (y up): the mean
    direction from the waist to the head leaf over nine frames spread over the clip."""
    from reebpose.config import BodyParams
    from reebpose.core import Voxels
    from reebpose.headleaf import up_from_head_leaves
    from reebpose.io.voxels import read_npz
    from reebpose.synth import sample_dir

    frames = [read_npz(sample_dir() / "voxels" / f"{i:06d}.npz") for i in range(0, 121, 15)]
    turned = [Voxels(v.occupancy.transpose(0, 2, 1), np.asarray(v.origin)[[0, 2, 1]], v.spacing) for v in frames]
    for voxels, axis in ((frames, 2), (turned, 1)):
        graphs = []
        for v in voxels:
            mesh = extract_surface(v)
            graphs.append(reeb_graph(mesh, integral_geodesic(mesh)))
        up, votes = up_from_head_leaves(graphs, voxels)
        # measured: 9 of 9 frames, 1.6 deg from z (2.5 from y turned: the graph is not the same on the turned grid)
        assert votes >= 7 and up[axis] > np.cos(np.radians(10)), (votes, up)
    none, votes = up_from_head_leaves(graphs[:2], turned[:2])
    assert none is None and votes <= 2  # too few frames to say
    assert up_from_head_leaves(graphs[:2], turned[:2], BodyParams(up_votes=2))[0] is not None
