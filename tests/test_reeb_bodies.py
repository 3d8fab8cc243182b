"""The skeleton graph on realistic bodies: rendered CMU frames (``reebpose.synth``, needs anny).

Each frame's ground truth records the 15 joints and the five body tips
(crown, ends of the hands, ends of the feet); the Reeb graph's leaves must
find the tips and its root the waist.
"""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from reebpose.core import JOINT_INDEX
from reebpose.geodesic import integral_geodesic
from reebpose.reeb import reeb_graph
from reebpose.surface import extract_surface

synth = pytest.importorskip("reebpose.synth", reason="needs the synthetic-data module (synth branch)")
pytestmark = pytest.mark.slow

#: cmu_55_01 starts in a T-pose: every limb free.
CLIP, FRAMES = "cmu_55_01", slice(0, 3)


@pytest.fixture(scope="module")
def frames():
    from reebpose.io.sequence import SequenceDir

    seq = SequenceDir(synth.cached_sequence(CLIP, FRAMES, voxel_size=0.01))
    gt = seq.ground_truth
    if gt is None or gt.tips is None:
        pytest.skip("the rendered sequence records no tips")
    out = []
    for i in range(len(seq)):
        mesh = extract_surface(seq.frame(i).voxels)
        out.append((reeb_graph(mesh, integral_geodesic(mesh)), gt.joints[i], gt.tips[i]))
    return out


def test_five_leaves_lie_within_8_cm_of_the_five_tips(frames):
    for graph, _, tips in frames:
        leaves = graph.positions[list(graph.leaves)]
        dist = np.linalg.norm(tips[:, None] - leaves[None], axis=2)  # (5 tips, leaves)
        rows, cols = linear_sum_assignment(dist)  # one leaf per tip
        assert len(rows) == 5, f"only {len(graph.leaves)} leaves"
        assert dist[rows, cols].max() < 0.08, f"tip-to-leaf distances {np.round(dist[rows, cols], 3)}"


def test_root_lies_within_15_cm_of_the_pelvis(frames):
    for graph, joints, _ in frames:
        offset = graph.positions[graph.root] - joints[JOINT_INDEX["pelvis"]]
        assert np.linalg.norm(offset) < 0.15, f"root - pelvis = {np.round(offset, 3)} m"


def test_free_limbs_make_no_loops(frames):
    assert all(graph.loops == 0 for graph, _, _ in frames)
