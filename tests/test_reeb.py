"""reeb_graph: known skeletons of analytic shapes (capsule, stars, torus, stick figures)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from reebpose import shapes
from reebpose.config import GeodesicParams, ReebParams
from reebpose.errors import InputError
from reebpose.geodesic import integral_geodesic
from reebpose.reeb import reeb_graph
from reebpose.surface import extract_surface


def skeleton(voxels, params=ReebParams(), geodesic=GeodesicParams()):
    mesh = extract_surface(voxels)
    mu = integral_geodesic(mesh, geodesic)
    return mesh, mu, reeb_graph(mesh, mu, params)


def nearest(points, targets):
    """For each target, the distance to the closest of ``points``."""
    return cKDTree(points).query(targets)[0]


@pytest.fixture(scope="module")
def capsule():
    return skeleton(shapes.capsule(1.0, 0.1, 0.02))


def test_capsule_has_two_leaves_at_its_tips_and_its_root_in_the_middle(capsule):
    _, _, graph = capsule
    leaves = graph.positions[list(graph.leaves)]
    assert len(graph.leaves) == 2 and graph.loops == 0
    assert np.all(nearest(leaves, [[-0.6, 0, 0], [0.6, 0, 0]]) < 0.05)
    assert np.linalg.norm(graph.positions[graph.root]) < 0.05
    # a chain: every node but the two ends has two neighbours
    degree = np.bincount(graph.edges.ravel(), minlength=graph.n_nodes)
    assert sorted(degree)[:2] == [1, 1] and np.all(np.sort(degree)[2:] == 2)


def test_nodes_cover_the_surface_and_edges_join_touching_ranges(capsule):
    mesh, mu, graph = capsule
    assert graph.vertex_node.shape == (len(mesh.vertices),)
    assert set(np.unique(graph.vertex_node)) == set(range(graph.n_nodes))  # every node holds vertices
    assert graph.area.sum() == pytest.approx(mesh.area, rel=1e-6)
    lo, hi = graph.mu_range[graph.edges[:, 0]], graph.mu_range[graph.edges[:, 1]]
    assert np.all((lo[:, 0] <= hi[:, 1] + 1e-9) & (hi[:, 0] <= lo[:, 1] + 1e-9))  # touching ranges
    assert np.all((graph.mu >= graph.mu_range[:, 0] - 1e-9) & (graph.mu <= graph.mu_range[:, 1] + 1e-9))
    # centroids of bands lie on the axis, inside the body
    assert np.all(np.hypot(graph.positions[:, 1], graph.positions[:, 2]) < 0.1)


@pytest.mark.parametrize("arms", [3, 5, 6])
def test_star_of_n_capsules_has_n_leaves_at_the_tips_and_its_root_at_the_centre(arms):
    _, _, graph = skeleton(shapes.star(arms, 0.5, 0.06, 0.02))
    assert len(graph.leaves) == arms and graph.loops == 0
    assert np.all(nearest(graph.positions[list(graph.leaves)], shapes.star_tips(arms)) < 0.06)
    assert np.linalg.norm(graph.positions[graph.root]) < 0.03


def test_torus_has_one_loop():
    _, _, graph = skeleton(shapes.torus(0.3, 0.08, 0.02))
    assert graph.loops == 1
    (cycle,) = graph.stats["cycles"]
    # the cycle goes round the hole: its nodes surround the z axis
    angles = np.arctan2(graph.positions[cycle, 1], graph.positions[cycle, 0])
    assert np.ptp(np.unwrap(np.sort(angles))) > 1.5 * np.pi


def test_free_stick_figure_finds_the_five_tips_and_the_waist():
    voxels, points = shapes.stick_figure(0.02)
    _, _, graph = skeleton(voxels)
    tips = np.array([points[n] for n in ("head_tip", "left_hand_tip", "right_hand_tip", "left_foot_tip", "right_foot_tip")])
    assert len(graph.leaves) == 5 and graph.loops == 0
    assert np.all(nearest(graph.positions[list(graph.leaves)], tips) < 0.08)
    assert np.linalg.norm(graph.positions[graph.root] - points["pelvis"]) < 0.15


@pytest.mark.parametrize("spacing", [0.02, 0.01])
def test_hands_on_hips_close_two_loops(spacing):
    voxels, points = shapes.stick_figure(spacing, hands_on_hips=True)
    _, _, graph = skeleton(voxels)
    assert graph.loops == 2 and len(graph.stats["cycles"]) == 2
    # the loops run hip - forearm - (elbow) - chest - trunk: both forearms lie on a cycle
    on_cycles = graph.positions[sorted({n for c in graph.stats["cycles"] for n in c})]
    forearms = [(points[f"{s}_elbow"] + points[f"{s}_hand"]) / 2 for s in "lr"]
    assert np.all(nearest(on_cycles, forearms) < 0.05)
    # the hands are no tips any more; the crown and the feet still are
    tips = [points[n] for n in ("head_tip", "left_foot_tip", "right_foot_tip")]
    assert np.all(nearest(graph.positions[list(graph.leaves)], tips) < 0.08)
    hands = [points[n] for n in ("left_hand_tip", "right_hand_tip")]
    assert np.all(nearest(graph.positions[list(graph.leaves)], hands) > 0.1)


def test_a_small_bump_is_pruned_and_kept_without_pruning():
    bumpy = shapes.capsules([((-0.5, 0, 0), (0.5, 0, 0)), ((0.2, 0, 0.1), (0.2, 0, 0.12))], [0.1, 0.05], 0.02)
    _, _, pruned = skeleton(bumpy)
    _, _, kept = skeleton(bumpy, ReebParams(prune_mu=0.0))
    assert len(pruned.leaves) == 2 and pruned.stats["pruned_branches"] >= 1
    assert len(kept.leaves) == 3
    bump = kept.positions[[i for i in kept.leaves if abs(kept.positions[i, 0]) < 0.4]]
    assert np.linalg.norm(bump - [0.2, 0, 0.16], axis=1).min() < 0.04  # the bump's cap, 7 cm proud


def test_coarser_resolution_has_fewer_nodes_and_the_same_topology(capsule):
    mesh, mu, fine = capsule
    coarse = reeb_graph(mesh, mu, ReebParams(levels=8))
    assert coarse.n_nodes < fine.n_nodes / 2
    assert len(coarse.leaves) == 2 and coarse.loops == 0


def test_mu_of_the_wrong_length_or_range_is_an_input_error(capsule):
    mesh, mu, _ = capsule
    with pytest.raises(InputError, match="one value per mesh vertex"):
        reeb_graph(mesh, mu[:-1])
    with pytest.raises(InputError, match=r"in \[0, 1\]"):
        reeb_graph(mesh, mu * 2)


def test_plot_draws_the_shape_coloured_by_mu_and_the_leaves(capsule, tmp_path):
    from PIL import Image

    from reebpose.viz.reeb_plot import plot_reeb

    mesh, mu, graph = capsule
    path = plot_reeb(mesh, mu, graph, tmp_path / "reeb.png", up=2, views=(-90.0,))
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    assert image.shape[1] == 550  # one 5-inch panel at 110 dpi
    red = (image[..., 0] > 200) & (image[..., 1] < 60) & (image[..., 2] < 60)  # the leaf markers
    blue = (image[..., 2] > 150) & (image[..., 0] < 150)  # low mu in the jet colour map
    assert red.sum() > 20 and blue.sum() > 200
