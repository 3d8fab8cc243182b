"""Silhouette repair before carving: known holes and notches closed exactly, the limb kept."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from reebpose import degrade, studio
from reebpose.config import STRICT_HULL, HullParams
from reebpose.core import Grid
from reebpose.hull import carve, carve_naive
from reebpose.repair import close_mask, disc_rectangles, noise_evidence, repair_silhouette


def _holed(mask: np.ndarray, centres, radius: int = 2) -> np.ndarray:
    """``mask`` with discs of ``radius`` (the shape ``degrade.noisy_mask`` punches) cleared at ``centres``."""
    out = mask.copy()
    disc = degrade._disc(radius)
    for r, c in centres:
        out[r - radius : r + radius + 1, c - radius : c + radius + 1] &= ~disc
    return out


def _figure() -> np.ndarray:
    mask = np.zeros((80, 100), bool)
    mask[10:70, 20:45] = True  # the body, 60 x 25
    mask[30:35, 55:90] = True  # a forearm held apart, 5 px thick
    return mask


def test_closing_bridges_a_cut_limb_a_notch_and_an_enclosed_hole_exactly():
    clean = _figure()
    noisy = _holed(clean, [(32, 70), (10, 30), (40, 32)])  # limb cut through, notch on the top edge, enclosed hole
    assert np.count_nonzero(clean & ~noisy) == 21 * 2 + 13  # two whole 21-pixel discs and the notch's lower rows (5 + 5 + 3)
    out = repair_silhouette(noisy, close_radius=3)
    assert not np.any(out & ~clean)  # nothing added beyond the silhouette
    # what a disc of radius 3 can still reach from the background is left: 3 rim pixels on each side
    # of the cut (the limb stays joined through its 3 middle rows) and the notch's top 8 pixels
    left = {tuple(p) for p in np.argwhere(clean & ~out)}
    assert left == {(30, 69), (30, 70), (30, 71), (34, 69), (34, 70), (34, 71)} | {(10, c) for c in range(28, 33)} | {
        (11, 29), (11, 30), (11, 31)}
    assert np.array_equal(repair_silhouette(clean, close_radius=3), clean)  # rectangles are closed sets
    assert np.array_equal(repair_silhouette(noisy, close_radius=4)[11:], clean[11:])  # a wider disc: only the notch's top row
    assert not repair_silhouette(noisy, close_radius=2)[40, 32]  # a disc fits its own hole: r = 2 closes none
    assert np.array_equal(repair_silhouette(noisy), noisy)


def test_hole_filling_is_relative_to_the_silhouette_and_keeps_real_gaps():
    clean = _figure()
    clean[30:40, 28:38] = False  # a real 100-pixel gap (hand on hip), 100 / 1500 of the area
    noisy = clean.copy()
    noisy[50:55, 25:31] = False  # an enclosed 30-pixel hole, 0.02 of the area: wider than any small closing
    out = repair_silhouette(noisy, hole_share=0.03)
    assert np.array_equal(out, clean)
    assert np.array_equal(repair_silhouette(noisy, hole_share=0.01), noisy)  # 30 px > 0.01 x 1425 px
    edge = clean.copy()
    edge[0:5, 0:5] = True
    edge[0:2, 0:2] = False  # a background pocket on the image border is not enclosed: left alone
    assert np.array_equal(repair_silhouette(edge, hole_share=0.5), edge | _gap_filled(clean))


def test_the_default_repair_fills_enclosed_holes_and_keeps_the_bodys_corners():
    clean = np.zeros((80, 100), bool)
    clean[10:70, 20:60] = True  # the body
    clean[10:18, 60:95] = True  # an arm held out along its top: a concave corner at (18, 60)
    noisy = _holed(clean, [(40, 32), (14, 75), (55, 48)])  # two holes in the body, one in the 8 px arm: all enclosed
    assert np.count_nonzero(clean & ~noisy) == 3 * 21  # each hole 21 px, under 0.01 of the 2617 px left
    p = HullParams()
    out = repair_silhouette(noisy, p.close_radius, p.hole_share)
    assert np.array_equal(out, clean)  # the holes filled, nothing added (a 3 x 3 square keeps a right angle)
    wide = repair_silhouette(noisy, close_radius=3)
    assert set(map(tuple, np.argwhere(wide & ~clean))) == {(18, 60), (18, 61), (19, 60)}  # a disc of 3 fills the corner
    cracked = clean.copy()
    cracked[40, 45:60] = False  # a 1 px crack cut 15 px into the body from its edge
    assert np.array_equal(repair_silhouette(cracked, p.close_radius, p.hole_share), clean)


def _gap_filled(mask: np.ndarray) -> np.ndarray:
    out = mask.copy()
    out[30:40, 28:38] = True
    return out


@pytest.fixture(scope="module")
def scene():
    rig = studio.ring_cameras(8, width=160, height=120, focal=140.0)
    person = studio.capsule_person(arm_raise=1.2)
    clean = [studio.render_capsules(c, person) for c in rig]
    grid = Grid.from_bounds(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.9]]), 0.02)
    return rig, clean, grid


def test_one_cameras_hole_on_a_limb_carves_it_and_the_closing_keeps_it(scene):
    rig, clean, grid = scene
    forearm = studio.capsule_person(arm_raise=1.2)[4]  # left forearm, 3 px thick in these 160 x 120 views
    uv, _ = rig[0].project(((forearm[0] + forearm[1]) / 2)[None])
    masks = list(clean)
    masks[0] = _holed(clean[0], [(int(round(uv[0, 1])), int(round(uv[0, 0])))])  # a 5 px hole cuts it through
    strict, fixed = replace(STRICT_HULL, crop=False), HullParams(close_radius=3, noise_evidence=0, crop=False)
    truth, holed = carve(rig, clean, grid, strict).occupancy, carve(rig, masks, grid, strict).occupancy
    repaired = carve(rig, masks, grid, fixed).occupancy
    limb = truth & _inside_capsule(grid, forearm)
    # measured: the hole took 65 of the forearm's 152 voxels; repaired, 10 are lost (the rims the
    # closing leaves on a 3 px limb at this resolution) and the rest of the hull lost 5 instead of 29
    assert np.count_nonzero(limb & ~holed) > 0.4 * limb.sum()
    assert np.count_nonzero(limb & ~repaired) < 0.1 * limb.sum()
    assert np.count_nonzero(truth & ~repaired) < 0.2 * np.count_nonzero(truth & ~holed)
    assert np.array_equal(repaired, carve_naive(rig, masks, grid, fixed).occupancy)


def _inside_capsule(grid: Grid, capsule) -> np.ndarray:
    a, b, r = np.asarray(capsule[0]), np.asarray(capsule[1]), capsule[2]
    p = grid.centres().reshape(-1, 3)
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return (np.linalg.norm(p - a - t[:, None] * (b - a), axis=1) <= r).reshape(grid.shape)


@pytest.mark.parametrize("radius", [1, 2, 3, 4, 6])
def test_the_fast_closing_is_scipys_closing_of_the_edge_padded_mask(radius):
    from scipy import ndimage

    rng = np.random.default_rng(radius)
    mask = ndimage.binary_dilation(rng.random((70, 90)) < 0.02, iterations=2) ^ (rng.random((70, 90)) < 0.05)
    mask[:, :3] = True  # touching the border
    disc = degrade._disc(radius)
    slow = ndimage.binary_closing(np.pad(mask, radius, mode="edge"), disc)[radius:-radius, radius:-radius]
    assert np.array_equal(close_mask(mask, radius), slow)
    rows = np.zeros_like(disc)
    for dy, dx in disc_rectangles(radius):
        rows[radius - dy : radius + dy + 1, radius - dx : radius + dx + 1] = True
    assert np.array_equal(rows, disc)


def test_noise_evidence_counts_isolated_specks_and_small_enclosed_holes():
    mask = _figure()  # 1675 px: holes of 3 px to 8.4 px count
    assert noise_evidence(mask) == 0
    noisy = mask.copy()
    for r, c in ((2, 2), (75, 95), (5, 60), (78, 10), (50, 70)):
        noisy[r, c] = True  # five isolated specks
    noisy[[2, 3], [80, 80]] = True  # a 2-pixel speck: not isolated, not counted
    noisy[50, 30] = False  # a 1-pixel hole: too small (renders have them)
    noisy[20:22, 30:33] = False  # a 6-pixel hole
    noisy[60:62, 25:29] = False  # an 8-pixel hole
    noisy[40:44, 30:34] = False  # a 16-pixel hole: larger than 0.5 % of the area, a real gap
    assert noise_evidence(noisy) == 5 + 2
    assert noise_evidence(noisy, enough=5) == 5  # the specks suffice: holes not counted


def test_default_carving_repairs_only_noisy_silhouettes(scene):
    rig, clean, grid = scene
    default, strict = HullParams(crop=False), replace(STRICT_HULL, crop=False)
    assert max(noise_evidence(m) for m in clean) < default.noise_evidence
    assert np.array_equal(carve(rig, clean, grid, default).occupancy, carve(rig, clean, grid, strict).occupancy)
    rng = np.random.default_rng(3)
    noisy = [degrade.noisy_mask(m, 0.05, rng) for m in clean]
    assert min(noise_evidence(m) for m in noisy) >= default.noise_evidence
    forced = HullParams(noise_evidence=0, crop=False)
    assert np.array_equal(carve(rig, noisy, grid, default).occupancy, carve(rig, noisy, grid, forced).occupancy)


def test_hull_agreement_of_a_sequence_with_itself_and_with_its_noisy_copy(tmp_path):
    from reebpose.bench_hard import hull_agreement
    from reebpose.config import DegradeParams
    from reebpose.synth.degraded import degrade_sequence
    from reebpose.synth.sequence import sample_dir
    from test_degrade import _two_frames

    clean = _two_frames(sample_dir(), tmp_path / "clean")
    assert hull_agreement(clean, clean, HullParams()) == {"kept": 1.0, "volume": 1.0}
    noisy = degrade_sequence(clean, tmp_path / "noisy", DegradeParams(noise=0.05))
    strict, repaired = hull_agreement(noisy, clean, STRICT_HULL), hull_agreement(noisy, clean, HullParams())
    assert strict["kept"] < 0.8 and strict["volume"] - strict["kept"] < 0.001  # holes carve; specks add next to nothing
    # measured: the default repair keeps 0.933 (edge notches stay), the closing of 3 px 0.988 with 7 % more volume
    assert repaired["kept"] > 0.9 and 0.9 < repaired["volume"] < 1.0
    closed = hull_agreement(noisy, clean, HullParams(close_radius=3, hole_share=0.0))
    assert closed["kept"] > 0.97 and 1.0 < closed["volume"] < 1.1
