"""Suspect frames fitted again from their neighbours' fits (reseed.py, fit_pose's seeds, the fit bench)."""

import json

import numpy as np
import pytest

from figure import figure_graph, figure_voxels, posed_state
from reebpose.body import default_body
from reebpose.config import FitParams, SequenceParams
from reebpose.core import Pose
from reebpose.fit import fit_pose
from reebpose.kinematics import rotation_between
from reebpose.reseed import reseed_targets, reseed_won


def test_reseed_targets_are_the_suspect_frames_with_their_nearest_fitted_neighbours():
    overlaps = [0.6, 0.61, 0.4, 0.6, np.nan, 0.45, 0.62, 0.59, 0.3]
    # median of the known 0.595: frames 2, 5 and 8 lie over 0.05 below it; frame 4 has no fit
    assert reseed_targets(overlaps, 0.05) == {2: [1, 3], 5: [3, 6], 8: [7]}
    assert reseed_targets(overlaps, 0.0) == {}  # drop 0: nothing is suspect
    assert reseed_targets([0.6, 0.6, 0.6, 0.6, 0.6], 0.05) == {}
    assert reseed_targets([0.3, np.nan, np.nan, np.nan, np.nan, np.nan], 0.05) == {}  # fewer than 5 known


def _handstand(body, turn_deg=0.0, shift=(0.0, 0.0, 0.0)):
    """The T pose turned upside down about a horizontal axis through its root, then turned ``turn_deg`` about
    the vertical and moved by ``shift``: a neighbouring frame of the same handstand."""
    state = posed_state(body, "t_pose")
    flip = np.diag([1.0, -1.0, -1.0])
    a = np.radians(turn_deg)
    turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]]) @ flip
    s = state.copy()
    s.set_root_rotation(turn @ state.R)
    s.dirs = state.dirs @ turn.T
    s.root = s.root + np.asarray(shift)
    return s


def test_a_seeded_fit_wins_only_when_it_overlaps_the_voxels_more():
    pose = Pose(np.zeros((15, 3)), (), 0.9, extras={"overlap": 0.8})
    assert reseed_won(pose, 0.7) and not reseed_won(pose, 0.8) and not reseed_won(pose, np.nan)
    assert not reseed_won(Pose(np.zeros((15, 3)), (), 0.9), 0.1)  # a fit without an overlap never wins


def test_a_neighbours_fit_as_a_seed_finds_the_handstand_the_fit_alone_misses():
    body = default_body(1.75)
    state = _handstand(body)
    vox, graph, truth = figure_voxels(state, spacing=0.02), figure_graph(state), state.joints()
    up = np.array([0, 0, 1.0])
    blind = FitParams(upside_down=False, torso_core=False, head_cue="off")  # no hypothesis of its own turns the chest down
    alone = fit_pose(graph, vox, body, blind, up=up)
    assert np.linalg.norm(alone.joints - truth, axis=1).mean() > 0.3
    # the frame before: the same handstand 15 degrees turned and 5 cm away
    neighbour = _handstand(body, 15.0, (0.05, 0.0, 0.0)).to_pose(0.8)
    seeded = fit_pose(graph, vox, body, blind, up=up, seeds=[neighbour])
    err = np.linalg.norm(seeded.joints - truth, axis=1)
    assert err.mean() < 0.05, err.round(3)  # the facing is the neighbour's, 15 degrees off (found: 4.2 cm; 0.3 m unseeded)
    assert "from a neighbour's fit" in seeded.extras["hypotheses"]
    same = fit_pose(graph, vox, body, blind, up=up, seeds=[_handstand(body).to_pose(0.8)])
    assert np.linalg.norm(same.joints - truth, axis=1).mean() < 0.04  # seeded from the same pose: within two voxels (3.2 cm)
    assert seeded.extras["overlap"] > alone.extras["overlap"] + 0.1
    # a bad neighbour (the wrong way up, far off) cannot spoil a good fit: it is only kept when it overlaps more
    good = fit_pose(graph, vox, body, FitParams(), up=up)
    wrong = posed_state(body, "t_pose")
    wrong.root = wrong.root + np.array([0.3, 0.0, 0.0])
    spoiled = fit_pose(graph, vox, body, FitParams(), up=up, seeds=[wrong.to_pose(0.8)])
    assert spoiled.extras["overlap"] >= good.extras["overlap"]
    assert np.linalg.norm(spoiled.joints - truth, axis=1).mean() < 0.03


def test_the_fit_bench_fits_the_suspect_frames_again_from_their_neighbours(monkeypatch):
    from reebpose import bench_fit, fit

    body = default_body(1.75)
    good = [posed_state(body, "t_pose") for _ in range(7)]
    for k, s in enumerate(good):
        s.root = s.root + np.array([0.01 * k, 0.0, 0.0])
    first = [s.to_pose(0.8, {"overlap": 0.6}) for s in good]
    tilt = rotation_between(np.array([0, 0, 1.0]), np.array([0, 1.0, 1.0]))
    first[3] = Pose(good[3].joints() @ tilt.T, (), 0.5, {"overlap": 0.4})  # suspect: 0.2 below the median
    asked = []

    def fake(graph, voxels, b, params, up=None, seeds=()):
        asked.append((voxels, [p.joints[0].round(3).tolist() for p in seeds]))
        if seeds:  # seeded from frames 2 and 4, the fit finds the true pose
            return good[voxels].to_pose(0.8, {"overlap": 0.58})
        return first[voxels]

    monkeypatch.setattr(fit, "fit_pose", fake)
    out = bench_fit.fit_sequence(list(range(7)), [None] * 7, body, "improved", None)
    assert out["reseeded"] == [3]
    assert asked[7:] == [(3, [first[2].joints[0].round(3).tolist(), first[4].joints[0].round(3).tolist()])]
    np.testing.assert_allclose(out["joints"], np.stack([s.joints() for s in good]))
    assert out["overlap"][3] == 0.58
    np.testing.assert_allclose(out["poses"][3].joints, good[3].joints())  # the fit kept, for --sources
    off = bench_fit.fit_sequence(list(range(7)), [None] * 7, body, "improved", None,
                                 sequence=SequenceParams(reseed_suspects=False))
    assert off["reseeded"] == [] and np.allclose(off["joints"][3], first[3].joints)
    first[4] = Pose(good[4].joints() @ tilt.T, (), 0.5, {"overlap": 0.4})  # two suspects side by side
    asked.clear()
    out = bench_fit.fit_sequence(list(range(7)), [None] * 7, body, "improved", None)
    assert out["reseeded"] == [3, 4]
    # frame 4 is seeded from frame 3's first fit, not from its new one: the frames can be fitted again in any order
    assert asked[7:] == [(3, [first[2].joints[0].round(3).tolist(), first[4].joints[0].round(3).tolist()]),
                         (4, [first[3].joints[0].round(3).tolist(), first[5].joints[0].round(3).tolist()])]


# --- real data: the cartwheel of cmu_05_06 on the anny body ------------------------------------------------
CARTWHEEL = ("cmu_05_06", slice(0, 60, 3))  # 20 frames at 10 fps: standing, then the cartwheel (frames 11-16)


@pytest.mark.slow
def test_on_a_real_cartwheel_the_neighbours_seeds_and_the_sequences_names_take_the_joints_nearer(synth_sequence):
    from reebpose.bench_fit import _graphs, fit_sequence
    from reebpose.body import estimate_body
    from reebpose.io.sequence import SequenceDir
    from reebpose.metrics import joint_errors

    seq = SequenceDir(synth_sequence(*CARTWHEEL))
    voxels, graphs, _ = _graphs(seq, len(seq))
    up = seq.info.up_vector
    body = estimate_body(voxels, graphs, up=up)
    truth = seq.ground_truth.joints

    def mpjpe(**sequence):
        out = fit_sequence(voxels, graphs, body, "improved", up, sequence=SequenceParams(**sequence))
        return out, joint_errors(out["joints"], truth).mean(1)

    alone, before = mpjpe(reseed_suspects=False)
    seeded, after = mpjpe()
    # measured: frames 12 and 15 fitted again and kept; the sequence's MPJPE 72.6 -> 67.6 mm with the sides named
    # over the sequence (without the naming the raw fits' names decide: 110.4 -> 117.0 mm)
    assert seeded["reseeded"] and set(seeded["reseeded"]) <= set(range(11, 17))
    assert all(seeded["overlap"][k] > alone["overlap"][k] for k in seeded["reseeded"])
    assert after.mean() < before.mean() - 0.002, (before.mean(), after.mean())
    assert np.allclose(after[:11], before[:11])  # the standing frames are not touched
    # the names over the sequence: frames not marked suspect may be renamed too (at 10 cm); only the suspect
    # ones renamed, the cartwheel's split legs kept their exchanged names: 165.0 mm against 72.6
    _, suspects_only = mpjpe(reseed_suspects=False, relabel_others=np.inf)
    assert before.mean() < 0.6 * suspects_only.mean(), (before.mean(), suspects_only.mean())


@pytest.mark.slow
def test_a_sequence_run_fits_its_suspect_frames_again_once(synth_sequence, tmp_path, capsys):
    from reebpose import cli

    src = synth_sequence(*CARTWHEEL)
    out = tmp_path / "out"
    assert cli.main(["estimate", str(src), "-o", str(out), "--workers", "2", "--no-scene"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if line.startswith("  note: ")]
    assert any("fitted again from the fits of the frames around" in n for n in notes)
    assert len(notes) == len(set(notes)), notes  # none said twice: the refits assemble the sequence again, and only
    # what that changed is printed (here the suspect and renamed frames, whose counts changed)
    frames = json.loads((out / "poses.json").read_text())["frames"]
    tried = {f["index"]: f["reseed"] for f in frames if "reseed" in f}
    assert tried and set(tried) <= set(range(11, 17))
    for k, how in tried.items():
        assert how["from"] == [k - 1, k + 1]
    assert any(how["kept"] for how in tried.values())
    stamps = {k: (out / "frames" / f"{k:06d}.json").stat().st_mtime_ns for k in range(len(frames))}
    # a resume has nothing left to do: every frame is done and the suspect ones were tried already
    assert cli.main(["estimate", str(src), "-o", str(out), "--workers", "2", "--no-progress", "--no-scene", "--resume"]) == 0
    assert stamps == {k: (out / "frames" / f"{k:06d}.json").stat().st_mtime_ns for k in range(len(frames))}
    off = tmp_path / "off"
    assert cli.main(["estimate", str(src), "-o", str(off), "--workers", "2", "--no-progress", "--no-scene",
                     "--no-reseed-suspects"]) == 0
    plain = {f["index"]: f for f in json.loads((off / "poses.json").read_text())["frames"]}
    assert not any("reseed" in f for f in plain.values())
    for k, how in tried.items():  # the new fit is the first one plus the seeds' starts: it overlaps at least as much
        new = next(f for f in frames if f["index"] == k)
        assert new["overlap"] >= plain[k]["overlap"] - 1e-12
        assert (new["overlap"] > plain[k]["overlap"]) == how["kept"]
