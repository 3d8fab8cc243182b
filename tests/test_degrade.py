"""Degradations: known counts, known angles and offsets, a ball's known silhouette."""

from __future__ import annotations

import numpy as np
import pytest

from reebpose import degrade, studio
from reebpose.core import Cameras


@pytest.fixture(scope="module")
def rig():
    return studio.ring_cameras(8, width=160, height=120, focal=140.0)


def test_four_of_eight_cameras_are_every_other_one(rig):
    assert degrade.spread_cameras(rig, 4) == [0, 2, 4, 6]
    assert degrade.spread_cameras(rig, 3) == [0, 2, 5]
    assert degrade.spread_cameras(rig, 8) == list(range(8))
    with pytest.raises(ValueError):
        degrade.spread_cameras(rig, 9)


def test_noise_removes_at_most_and_adds_exactly_the_rate():
    mask = np.zeros((100, 100), bool)
    mask[30:70, 30:70] = True  # 1600 px
    out = degrade.noisy_mask(mask, 0.05, np.random.default_rng(1), hole_radius=2)
    removed, added = np.count_nonzero(mask & ~out), np.count_nonzero(out & ~mask)
    assert added == 80  # 5% of the silhouette's area, as single pixels outside it
    assert 40 <= removed <= 80 + 13  # discs overlap: at most the rate (one disc of rounding)
    assert np.array_equal(out, degrade.noisy_mask(mask, 0.05, np.random.default_rng(1), hole_radius=2))
    assert np.array_equal(degrade.noisy_mask(mask, 0.0, np.random.default_rng(1)), mask)


def test_a_perturbed_camera_is_turned_and_moved_by_exactly_the_amounts(rig):
    cam = rig[2]
    bad = degrade.perturb_camera(cam, 1.0, 0.01, np.random.default_rng(0))
    turn = np.degrees(np.arccos(np.clip((np.trace(bad.R @ cam.R.T) - 1) / 2, -1, 1)))
    assert turn == pytest.approx(1.0, abs=1e-6)
    assert np.linalg.norm(bad.centre - cam.centre) == pytest.approx(0.01, abs=1e-9)
    every = degrade.perturb_cameras(rig, 1.0, 0.01, -1, np.random.default_rng(0))
    assert all(not np.allclose(a.R, b.R) for a, b in zip(rig, every))
    one = degrade.perturb_cameras(rig, 1.0, 0.01, 5, np.random.default_rng(0))
    assert [np.allclose(a.R, b.R) for a, b in zip(rig, one)] == [i != 5 for i in range(8)]


def test_a_ball_adds_its_disc_to_every_silhouette(rig):
    empty = [np.zeros((c.height, c.width), bool) for c in rig]
    centre, r = np.array([0.0, 0.0, 0.9]), 0.2  # the rig's target
    masks = degrade.add_object(empty, rig, degrade.ball_mesh(centre, r, subdivisions=4))
    for cam, mask in zip(rig, masks):
        d = np.linalg.norm(cam.centre - centre)
        rho = cam.K[0, 0] * r / np.sqrt(d**2 - r**2)  # pixels: the radius of a sphere's image near the axis
        # conservative silhouettes set every pixel whose square the disc touches: about the area of the disc
        # swept by a unit square, 1 + 4 rho + pi rho^2 (the sphere seen off-axis is a slightly larger ellipse)
        assert np.pi * rho**2 < np.count_nonzero(mask) < 1.12 * (1 + 4 * rho + np.pi * rho**2)


def test_moving_a_mesh_moves_its_silhouette(rig):
    ball = degrade.ball_mesh([0, 0, 0.9], 0.1)
    cams = Cameras((rig[0],))
    a = degrade.add_object([np.zeros((120, 160), bool)], cams, ball)[0]
    b = degrade.add_object([np.zeros((120, 160), bool)], cams, degrade.moved(ball, [0, 0, 0.3]))[0]
    assert np.argwhere(b)[:, 0].mean() < np.argwhere(a)[:, 0].mean() - 10  # higher in the world = up the image


def _two_frames(src, dst):
    """The first two frames of the sequence ``src`` as a sequence of their own (silhouettes + truth)."""
    import shutil

    from reebpose.core import GroundTruth, SequenceInfo
    from reebpose.io.ground_truth import write_ground_truth
    from reebpose.io.sequence import SequenceDir, write_sequence_info

    seq = SequenceDir(src, source="silhouettes")
    for cam in seq.cameras.names:
        (dst / "silhouettes" / cam).mkdir(parents=True)
        for i in range(2):
            shutil.copyfile(seq.path / "silhouettes" / cam / f"{i:06d}.png", dst / "silhouettes" / cam / f"{i:06d}.png")
    shutil.copyfile(seq.path / "cameras.json", dst / "cameras.json")
    info = seq.info
    write_sequence_info(SequenceInfo(2, info.fps, info.up, info.voxel_size, info.bounds), dst)
    write_ground_truth(GroundTruth(seq.ground_truth.joints[:2]), dst / "ground_truth.json")
    return dst


def test_degrade_sequence_writes_a_readable_sequence(tmp_path):
    from reebpose.config import DegradeParams
    from reebpose.io.sequence import SequenceDir
    from reebpose.synth.degraded import degrade_sequence
    from reebpose.synth.sequence import sample_dir

    clean = SequenceDir(_two_frames(sample_dir(), tmp_path / "clean"), source="silhouettes")
    out = degrade_sequence(clean.path, tmp_path / "d", DegradeParams(cameras=4, noise=0.02, clutter=True))
    seq = SequenceDir(out, source="silhouettes")
    assert seq.cameras.names == ["cam0", "cam2", "cam4", "cam6"] and len(seq) == 2
    assert np.all(seq.info.bounds[0] <= clean.info.bounds[0]) and seq.info.bounds[1][1] > clean.info.bounds[1][1] + 0.4
    ball = [m.sum() - c.sum() for m, c in zip(seq.frame(0).silhouettes, (clean.frame(0).silhouettes[k] for k in (0, 2, 4, 6)))]
    assert min(ball) > 100  # the ball is in every kept camera
    assert SequenceDir(out).frame(0).voxels.count > 0 and seq.ground_truth.frames == 2


def test_the_degrade_command(tmp_path):
    from reebpose import cli
    from reebpose.io.sequence import SequenceDir
    from reebpose.synth.sequence import sample_dir

    clean = _two_frames(sample_dir(), tmp_path / "clean")
    assert cli.main(["degrade", str(clean), "-o", str(tmp_path / "p"), "--perturb-deg", "1", "--perturb-camera", "3"]) == 0
    a, b = SequenceDir(clean).cameras, SequenceDir(tmp_path / "p").cameras
    assert [np.allclose(x.R, y.R) for x, y in zip(a, b)] == [i != 3 for i in range(len(a))]


def test_despeckle_undoes_small_holes_and_specks_exactly():
    from reebpose.hull import despeckle

    mask = np.zeros((60, 80), bool)
    mask[10:50, 20:40] = True  # the body
    mask[20:26, 45:50] = True  # a 30-pixel hand held apart: bigger than the limit, kept
    noisy = mask.copy()
    for r, c in ((15, 25), (30, 30), (44, 35)):
        noisy[r : r + 3, c : c + 3] = False  # enclosed 9-pixel holes
    for r, c in ((2, 2), (55, 70), (5, 60), (58, 10), (30, 75)):
        noisy[r, c] = True  # single-pixel specks
    assert np.array_equal(despeckle(noisy, 20), mask)
    assert np.array_equal(despeckle(mask, 20), mask) and np.array_equal(despeckle(noisy, 0), noisy)


def test_despeckled_carving_is_the_naive_hull_of_despeckled_masks(rig):
    from dataclasses import replace

    from reebpose.config import STRICT_HULL
    from reebpose.core import Grid
    from reebpose.hull import carve, carve_naive

    person = studio.capsule_person()
    clean = [studio.render_capsules(c, person) for c in rig]
    masks = [degrade.noisy_mask(m, 0.03, np.random.default_rng(i), hole_radius=1) for i, m in enumerate(clean)]
    grid = Grid.from_bounds(np.array([[-0.6, -0.6, 0.0], [0.6, 0.6, 1.9]]), 0.02)
    fixed = replace(STRICT_HULL, speck_area=20)
    fast, slow = carve(rig, masks, grid, fixed), carve_naive(rig, masks, grid, fixed)
    assert np.array_equal(fast.occupancy, slow.occupancy)
    raw = STRICT_HULL
    truth, noisy = carve(rig, clean, grid, raw).count, carve(rig, masks, grid, raw).count
    # holes on an edge are notches, not enclosed: measured 0.62 of the lost volume still lost at 160x120
    assert abs(fast.count - truth) < 0.7 * abs(noisy - truth), (truth, noisy, fast.count)
