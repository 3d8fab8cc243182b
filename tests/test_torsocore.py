from dataclasses import replace

import numpy as np
import pytest

from figure import _rot
from reebpose import shapes
from reebpose.body import default_body
from reebpose.config import FitParams
from reebpose.core import Voxels
from reebpose.cylinders import VoxelCloud
from reebpose.fit import fit_pose
from reebpose.torsocore import torso_core


def _figure(rotation, spacing):
    """The stick figure (trunk radius 13 cm, head 10, limbs 4-6.5) turned by ``rotation`` about its pelvis."""
    _, p = shapes.stick_figure(spacing)
    turn = {k: p["pelvis"] + rotation @ (v - p["pelvis"]) for k, v in p.items()}
    bones = [("pelvis", "neck", 0.13), ("neck", "head", 0.1)]
    for s in "lr":
        bones += [(f"{s}_hip", f"{s}_ankle", 0.065), (f"{s}_shoulder", f"{s}_elbow", 0.045), (f"{s}_elbow", f"{s}_hand", 0.04)]
    return shapes.capsules([(turn[a], turn[b]) for a, b, _ in bones], [r for *_, r in bones], spacing), turn


@pytest.mark.parametrize("spacing", [0.01, 0.02])
@pytest.mark.parametrize("axis,deg", [((1, 0, 0), 0.0), ((1, 0, 0), 135.0), ((0, 1, 1), 70.0), ((0, 1, 0), 180.0)])
def test_the_core_is_the_trunk_whichever_way_the_body_is_turned(spacing, axis, deg):
    vox, p = _figure(_rot(axis, deg), spacing)
    centre, spine = torso_core(VoxelCloud(vox, 0.02), depth=0.11)  # deeper than the head (10 cm) and every limb
    trunk = p["neck"] - p["pelvis"]
    assert abs(spine @ trunk) / np.linalg.norm(trunk) > np.cos(np.radians(4))
    assert np.linalg.norm(centre - (p["pelvis"] + p["neck"]) / 2) < 0.03  # the trunk's middle


def test_the_core_does_not_follow_the_limbs():
    up = _figure(np.eye(3), 0.02)[0]
    _, p = shapes.stick_figure(0.02)
    # one leg raised to the side and both arms straight up: the voxels' own middle moves, the core stays
    bones = [(p["pelvis"], p["neck"], 0.13), (p["neck"], p["head"], 0.1), (p["l_hip"], p["l_ankle"], 0.065),
             (p["r_hip"], p["r_hip"] + [-0.6, 0, 0.5], 0.065)]
    bones += [(p[f"{s}_shoulder"], p[f"{s}_shoulder"] + [0, 0, 0.55], 0.045) for s in "lr"]
    spread = shapes.capsules([(a, b) for a, b, _ in bones], [r for *_, r in bones], 0.02)
    for vox in (up, spread):
        centre, spine = torso_core(VoxelCloud(vox, 0.02), depth=0.11)
        assert abs(spine[2]) > np.cos(np.radians(4))
        assert np.linalg.norm(centre - (p["pelvis"] + p["neck"]) / 2) < 0.03
    assert np.linalg.norm(spread.points.mean(0) - up.points.mean(0)) > 0.05


def test_a_shape_without_a_thick_part_has_no_core():
    assert torso_core(VoxelCloud(shapes.star(arms=5, radius=0.06)), depth=0.11) is None
    assert torso_core(VoxelCloud(Voxels(np.zeros((4, 4, 4), bool), np.zeros(3), 0.01)), depth=0.01) is None


def test_a_handstand_whose_graph_root_is_at_the_neck_is_fitted_from_the_torso_core():
    from test_fit import _stick_figure

    vox, graph, _, points = _stick_figure(flip=True)  # a handstand, head down
    top = vox.origin[2] * 2 + (vox.shape[2] - 1) * vox.spacing
    pelvis, neck = (points[k] * [1, 1, -1] + [0, 0, top] for k in ("pelvis", "neck"))
    neckish = int(np.argmin(np.linalg.norm(graph.positions - neck, axis=1)))
    high = replace(graph, root=neckish)  # the lowest-mu node where a cartwheel's spread can put it
    body, up = default_body(1.75), np.array([0, 0, 1.0])
    # no head cue (the head hidden between the arms): neither the head leaf nor the waist from it help
    base = FitParams(head_cue="off", upside_down_below=1.0)
    waist = lambda pose: pose.cylinders[1].start  # noqa: E731  the chest starts at the waist joint
    plain = fit_pose(high, vox, body, replace(base, torso_core=False), up=up)
    cored = fit_pose(high, vox, body, base, up=up)
    assert cored.extras.get("torso_core") is True and "from the torso's core" in cored.extras["hypotheses"]
    assert np.linalg.norm(waist(cored) - pelvis) < 0.1
    assert np.linalg.norm(waist(plain) - pelvis) > np.linalg.norm(waist(cored) - pelvis) + 0.05
    assert (cored.cylinders[1].end - cored.cylinders[1].start) @ up < 0  # the chest points down
    # the starts themselves: the waist torso_core_waist of the height from the core's middle, either way
    from reebpose.fit_improved import core_starts

    starts = core_starts(VoxelCloud(vox, 0.02), body, base)
    assert len(starts) == 2 and np.allclose(starts[0][0], -starts[1][0])
    middle = (starts[0][1] + starts[1][1]) / 2
    assert np.linalg.norm(starts[0][1] - middle) == pytest.approx(base.torso_core_waist * body.height)


def test_a_fit_with_a_part_that_found_no_sub_skeleton_also_tries_the_core_start_near_its_waist(monkeypatch):
    """The core's start is skipped when it lies within ``torso_core_skip`` of the fit's waist (it mostly ends
    there too), unless the fit left a part without a sub-skeleton: then its waist says little."""
    import reebpose.fit_improved as fi
    from test_fit import _stick_figure

    vox, graph, _, _ = _stick_figure()
    body, up = default_body(1.75), np.array([0, 0, 1.0])
    params = FitParams(torso_core_skip=10.0, torso_core_below=1.0, waist_from_head=False, upside_down=False)
    plain = fit_pose(graph, vox, body, params, up=up)
    assert "from the torso's core" not in plain.extras["hypotheses"] and not plain.extras["failed_parts"]
    fit_once, calls = fi.fit_once, []

    def first_fails(*args, **kwargs):  # the first whole fit reports its head without a sub-skeleton
        state, info = fit_once(*args, **kwargs)
        calls.append(kwargs)
        return state, ({**info, "failed_parts": ["head"]} if len(calls) == 1 else info)

    monkeypatch.setattr(fi, "fit_once", first_fails)
    failed = fit_pose(graph, vox, body, params, up=up)
    assert "from the torso's core" in failed.extras["hypotheses"] and len(calls) >= 2
