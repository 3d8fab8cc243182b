"""Health check and person selection: known volumes, known parts, a known bad camera."""

from __future__ import annotations

import re

import numpy as np
import pytest

from reebpose import studio
from reebpose.config import HealthParams
from reebpose.core import Camera, Cameras, FrameInput, Grid, Voxels
from reebpose.errors import InputError
from reebpose.health import camera_check, expected_volume, frame_health, measure_parts, select_person, volume_check

UP = np.array([0.0, 0.0, 1.0])


def _scene(shape=(300, 120, 200), spacing=0.01) -> np.ndarray:
    return np.zeros(shape, bool)


def _box(occ, lo, hi):
    occ[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = True


def test_a_box_of_known_volume_and_height():
    occ = _scene()
    _box(occ, (10, 10, 0), (40, 30, 170))  # 30 x 20 x 170 cm = 102 L, voxel centres span 1.69 m
    labels, parts, count = measure_parts(Voxels(occ, np.zeros(3), 0.01), up=UP)
    assert count == 1 and parts[0].volume == pytest.approx(0.102)
    assert parts[0].height == pytest.approx(1.69, abs=0.005) and parts[0].plausible


def test_a_person_and_a_prop_give_two_parts_and_the_person_is_chosen():
    occ = _scene()
    _box(occ, (200, 40, 0), (240, 60, 40))  # a 40 cm crate (32 L): person-sized volume, not height
    _box(occ, (10, 10, 0), (40, 30, 170))  # the person
    occ[150, 100, 100] = True  # one speck: counted, not measured
    vox = Voxels(occ, np.zeros(3), 0.01)
    person, record = select_person(vox, centre=np.array([1.5, 0.6, 1.0]), up=UP)
    assert record["parts"] == 3 and len(record["measured"]) == 2
    assert [p["plausible"] for p in record["measured"]] == [True, False]
    assert "shorter than a person" in record["measured"][1]["why"] and "only person-sized" in record["why"]
    assert person.count == 30 * 20 * 170
    assert np.allclose(person.points.min(axis=0), [0.10, 0.10, 0.0])  # still in world coordinates


def test_of_two_people_the_one_nearest_the_volume_centre_is_chosen():
    occ = _scene()
    _box(occ, (10, 10, 0), (40, 30, 170))  # person A at x ~ 0.25 m
    _box(occ, (200, 10, 0), (240, 40, 160))  # person B (larger) at x ~ 2.2 m
    vox = Voxels(occ, np.zeros(3), 0.01)
    person, record = select_person(vox, centre=np.array([0.5, 0.2, 1.0]), up=UP)
    assert person.count == 30 * 20 * 170 and "nearest the capture volume's centre" in record["why"]
    person, record = select_person(vox, centre=np.array([2.0, 0.2, 1.0]), up=UP)
    assert person.count == 40 * 30 * 160 and "only one person is estimated" in record["why"]


def test_a_hand_cut_off_by_a_hole_stays_with_its_person_but_a_far_prop_does_not():
    occ = _scene()
    _box(occ, (10, 10, 0), (40, 30, 170))
    _box(occ, (45, 10, 100), (50, 15, 110))  # 5 cm from the body: a detached hand
    _box(occ, (200, 40, 0), (240, 60, 40))  # a crate 1.6 m away
    person, record = select_person(Voxels(occ, np.zeros(3), 0.01), up=UP,
                                   params=HealthParams(min_part_share=0.0001))
    assert record["kept_with_it"] == 1 and person.count == 30 * 20 * 170 + 5 * 5 * 10


def test_no_plausible_part_keeps_the_largest_and_says_so():
    occ = _scene()
    _box(occ, (10, 10, 0), (20, 20, 10))
    person, record = select_person(Voxels(occ, np.zeros(3), 0.01), up=UP)
    assert person.count == 1000 and record["why"].startswith("no part looks like a person")


@pytest.mark.parametrize("scale, units", [(1000.0, "to be in millimetres"), (100.0, "to be in centimetres"),
                                          (1e6, "not to be in metres")])
def test_voxels_in_other_units_than_metres_are_refused_with_the_likely_units(scale, units):
    occ = _scene()
    _box(occ, (10, 10, 0), (40, 30, 170))  # a 1.69 m person-sized box, then in mm / cm / km-ish units
    with pytest.raises(InputError, match=re.escape(f"{1.69 * scale:.4g} m tall") + f".*look {units}"):
        select_person(Voxels(occ, np.zeros(3), 0.01 * scale), up=UP)
    person, _ = select_person(Voxels(occ, np.zeros(3), 0.01), up=UP)  # in metres: the person
    assert person.count == 30 * 20 * 170


def test_volume_check_against_the_expected_body():
    assert expected_volume(1.7) == pytest.approx(22 * 1.7**2 / 1010)  # 62.9 L
    occ = _scene()
    _box(occ, (0, 0, 0), (30, 20, 105))  # 63 L
    good = volume_check(Voxels(occ, np.zeros(3), 0.01), 1.7)
    assert good["volume_ratio"] == pytest.approx(0.063 / expected_volume(1.7), abs=1e-3) and "warning" not in good
    occ[:, :, :] = False
    _box(occ, (0, 0, 0), (30, 20, 50))
    thin = volume_check(Voxels(occ, np.zeros(3), 0.01), 1.7)
    assert "carved away" in thin["warning"]


@pytest.fixture(scope="module")
def rig_and_masks():
    rig = studio.ring_cameras(8, width=320, height=240, focal=280.0)
    masks = [studio.render_capsules(c, studio.capsule_person(arm_raise=0.4, stride=0.15)) for c in rig]
    return rig, masks, Grid.from_bounds(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]), 0.01)


def test_a_true_rig_has_no_suspect(rig_and_masks):
    rig, masks, grid = rig_and_masks
    out = camera_check(rig, masks, grid)
    assert out["suspect"] is None and max(out["unexplained"].values()) < 0.03


def test_a_camera_turned_by_two_degrees_is_named(rig_and_masks):
    from scipy.spatial.transform import Rotation

    rig, masks, grid = rig_and_masks
    c = rig[3]
    dR = Rotation.from_rotvec(np.radians(2.0) * np.array([0.0, 1.0, 0.0])).as_matrix()
    bad = Cameras(tuple(Camera(c.name, c.width, c.height, c.K, dR @ c.R, dR @ c.t) if i == 3 else cam
                        for i, cam in enumerate(rig)))
    out = camera_check(bad, masks, grid)
    assert out["suspect"] == "cam3" and "miscalibrated" in out["message"]


def test_frame_health_reports_cameras_only_for_silhouette_input(rig_and_masks):
    rig, masks, grid = rig_and_masks
    occ = _scene((40, 30, 170))
    vox = Voxels(occ | True, np.zeros(3), 0.01)
    assert set(frame_health(vox, FrameInput(0, voxels=vox), grid, 1.7)) == {"volume"}
    both = frame_health(vox, FrameInput(0, silhouettes=tuple(masks), cameras=rig), grid, 1.7)
    assert set(both) == {"volume", "cameras", "bounds", "views"} and set(both["cameras"]["unexplained"]) == set(rig.names)


def test_a_person_cropped_by_a_cameras_image_is_named(rig_and_masks):
    from reebpose.health import view_check

    rig, masks, _ = rig_and_masks
    assert view_check(rig, masks) == {"cropped": []}
    cut = [m.copy() for m in masks]
    cut[2][np.flatnonzero(masks[2].any(axis=1)), 0] = True  # in camera 2 the person reaches the image's left edge
    got = view_check(rig, cut)
    assert got["cropped"] == [rig.names[2]] and "touches the image's edge" in got["warning"]
    # a camera whose silhouette file is missing (the frame carved from the others): named, with the crop too
    both = view_check(rig, cut, missing=["cam9"])
    assert both["missing"] == ["cam9"] and both["warning"].startswith(f"carved from {len(rig)} cameras: the silhouette of cam9 is missing")
    assert "touches the image's edge" in both["warning"]


def test_frame_health_says_whether_a_mesh_input_was_closed():
    import trimesh

    from reebpose.core import Mesh

    box = trimesh.creation.box(extents=(0.4, 0.3, 1.7))
    closed, holed = Mesh(box.vertices, box.faces), Mesh(box.vertices, box.faces[1:])
    vox = Voxels(np.ones((4, 4, 4), bool), np.zeros(3), 0.1)
    assert frame_health(vox, FrameInput(0, voxels=vox, mesh=closed), None, 1.7)["mesh"]["boundary_edges"] == 0
    got = frame_health(vox, FrameInput(0, voxels=vox, mesh=holed), None, 1.7)["mesh"]
    assert got["boundary_edges"] == 3 and "two of three" in got["voxelised"]


def test_the_pipeline_fits_the_person_not_the_ball_and_records_the_health_check(rig_and_masks):
    from reebpose import degrade
    from reebpose.body import default_body
    from reebpose.pipeline import PipelineParams, estimate_frame

    rig, masks, _ = rig_and_masks
    grid = Grid.from_bounds(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]), 0.02)  # 2 cm: the fit in a few seconds
    with_ball = degrade.add_object(masks, rig, degrade.ball_mesh([0.7, 0.6, 0.2], 0.2))
    params = PipelineParams(health=HealthParams(suspect_above=1.0))  # the leave-one-out has its own test
    result = estimate_frame(FrameInput(0, silhouettes=tuple(with_ball), cameras=rig), default_body(1.75), params, grid, UP)
    assert result.ok, result.error
    health = result.extras["health"]
    measured = health["person"]["measured"]
    assert health["person"]["parts"] >= 2 and [p["plausible"] for p in measured[:2]] == [True, False]
    assert abs(measured[1]["volume_l"] - 4 / 3 * np.pi * 0.2**3 * 1e3) < 8  # the ball's hull: a bit more than the ball
    assert result.pose.joints[:, 0].max() < 0.5  # no joint went to the ball at x = 0.7
    assert set(health["cameras"]["unexplained"]) == set(rig.names) and "volume_ratio" in health["volume"]


def test_an_empty_hull_says_why(rig_and_masks):
    """Carving that leaves nothing names the cause the masks show: all empty, some empty, or cameras that disagree
    (here every camera's t in millimetres against bounds in metres)."""
    from dataclasses import replace

    from reebpose.pipeline import skeleton_stages

    rig, masks, grid = rig_and_masks
    frame = FrameInput(0, silhouettes=tuple(masks), cameras=rig)
    assert skeleton_stages(frame, grid=grid, with_graph=False).voxels.count > 0
    far = Cameras(tuple(replace(c, t=np.asarray(c.t) * 1000) for c in rig))
    blank = [np.zeros_like(m) for m in masks]
    for cameras, silhouettes, why in (
            (far, masks, "no voxel of the grid lies inside every camera's silhouette: check that cameras.json"),
            (rig, blank, "every camera's silhouette is empty"),
            (rig, [blank[0], *masks[1:]], f"the silhouettes of {rig.names[0]} are empty")):
        with pytest.raises(InputError, match=re.escape(f"8 silhouettes: no person found: {why}")):
            skeleton_stages(FrameInput(0, silhouettes=tuple(silhouettes), cameras=cameras), grid=grid, with_graph=False)


def test_bounds_that_cut_the_person_are_named_but_the_floor_is_not(rig_and_masks, tmp_path):
    from reebpose.core import FrameResult, Pose, SequenceInfo
    from reebpose.health import bounds_check, health_warnings
    from reebpose.pipeline import skeleton_stages
    from reebpose.sequence import FrameStore

    rig, masks, _ = rig_and_masks
    low = Grid.from_bounds(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.5]]), 0.01)  # a ceiling at 1.5 m
    frame = FrameInput(0, silhouettes=tuple(masks), cameras=rig)
    person = skeleton_stages(frame, grid=low, with_graph=False).voxels
    got = frame_health(person, frame, low, 1.8, HealthParams(check_cameras=False), up=UP)["bounds"]
    assert got["cut"] == ["z max"] and "widen the bounds" in got["warning"]  # the feet on the floor (z min) are not cut
    assert bounds_check(person, low, up=-UP)["cut"] == []  # with -z up the floor is the z max face
    tall = Grid.from_bounds(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.2]]), 0.01)
    assert bounds_check(skeleton_stages(frame, grid=tall, with_graph=False).voxels, tall, UP) == {"cut": []}
    results = [FrameResult(i, "ok", Pose(np.zeros((15, 3)), extras={"health": {"bounds": got if i % 2 else {"cut": []}}}))
               for i in range(5)]
    assert health_warnings(results) == {"bounds": ([1, 3], got["warning"])}
    store = FrameStore(tmp_path)  # the run's notes say so
    store.start("seq", 5, resume=False)
    for r in results:
        store.write(r)
    _, notes = store.assemble(range(5), SequenceInfo(frames=5))
    assert f"2 frames: {got['warning']} (\"health\" in poses.json): 1, 3" in notes
