"""The whole chain on the bundled sample (real anny body, authored motion): runs, and is not absurd."""

import json

import numpy as np

from reebpose import cli
from reebpose.io.ground_truth import read_ground_truth
from reebpose.synth.sequence import sample_dir


def test_single_frame_file_gives_a_one_frame_output(tmp_path):
    seq = sample_dir()
    out = tmp_path / "out"
    assert cli.main(["estimate", str(seq / "voxels" / "000000.npz"), "-o", str(out)]) == 0
    poses = json.loads((out / "poses.json").read_text())
    assert poses["format"] == "reebpose-poses" and len(poses["frames"]) == 1
    frame = poses["frames"][0]
    assert frame["status"] == "ok" and len(frame["joints"]) == 15
    truth = read_ground_truth(seq / "ground_truth.json").joints[0]
    # the standing first frame: the pelvis within 15 cm, and the fit covers most voxels
    assert np.linalg.norm(np.array(frame["joints"][0]) - truth[0]) < 0.15
    assert frame["coverage"] > 0.5
    assert (out / "poses.bvh").read_text().startswith("HIERARCHY")
    assert (out / "scene" / "000000.json").exists()


def test_an_empty_grid_is_a_clear_error(tmp_path, capsys):
    from reebpose import Voxels
    from reebpose.io.voxels import write_npz

    empty = tmp_path / "empty.npz"
    occ = np.zeros((4, 4, 4), bool)
    occ[1, 1, 1] = True
    write_npz(Voxels(occ, [0, 0, 0], 0.01), empty)
    with np.load(empty) as data:
        arrays = dict(data)
    arrays["occupancy"] = np.zeros((4, 4, 4), bool)
    np.savez(empty, **arrays)
    assert cli.main(["estimate", str(empty), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "empty.npz" in err and "empty" in err and "Traceback" not in err


def test_a_sequence_run_writes_poses_report_and_figure(tmp_path):
    """Six frames of the sample through `reebpose estimate` (hull from silhouettes), then Fig. 10 of one."""
    import shutil

    from reebpose.io.sequence import read_sequence_info, write_sequence_info

    src, seq = sample_dir(), tmp_path / "seq"
    shutil.copytree(src, seq, ignore=shutil.ignore_patterns("voxels", "contact_sheet.png"))
    for cam in (seq / "silhouettes").iterdir():  # keep frames 0..5 (the first standing frames)
        for png in cam.glob("*.png"):
            if int(png.stem) > 5:
                png.unlink()
    info = read_sequence_info(seq)
    from dataclasses import replace

    write_sequence_info(replace(info, frames=6), seq)
    gt = json.loads((seq / "ground_truth.json").read_text())
    gt["frames"], gt["tips"] = gt["frames"][:6], gt["tips"][:6]
    (seq / "ground_truth.json").write_text(json.dumps(gt))
    out = tmp_path / "out"
    assert cli.main(["estimate", str(seq), "-o", str(out), "--workers", "2", "--no-progress"]) == 0
    poses = json.loads((out / "poses.json").read_text())
    assert [f["status"] for f in poses["frames"]] == ["ok"] * 6
    truth = read_ground_truth(seq / "ground_truth.json").joints
    pelvis = np.array([f["joints"][0] for f in poses["frames"]])
    assert np.median(np.linalg.norm(pelvis - truth[:, 0], axis=1)) < 0.15
    assert "Coverage per frame" in (out / "report.html").read_text()
    assert cli.main(["figure", str(out), "--frame", "2", "--truth", str(seq / "ground_truth.json")]) == 0
    from PIL import Image

    img = np.asarray(Image.open(out / "fig10_000002.png").convert("L"))
    assert img.shape[1] > 2 * img.shape[0] and img.std() > 10


def test_a_sequence_without_up_finds_it_and_says_so(tmp_path):
    """The sample's voxels with "up" left out of sequence.json: the run takes the up from the head's direction
    (the routine's true up is z) and notes it; the fit is as near the truth as with the up given."""
    import shutil
    from dataclasses import replace

    from reebpose.body import read_body
    from reebpose.config import SequenceParams
    from reebpose.io.sequence import SequenceDir, read_sequence_info, write_sequence_info
    from reebpose.jobs import EstimateTask, estimate_sequence

    src, seq = sample_dir(), tmp_path / "seq"
    (seq / "voxels").mkdir(parents=True)
    for i in range(0, 121, 20):  # 7 frames over the routine, 1.5 a second
        shutil.copy(src / "voxels" / f"{i:06d}.npz", seq / "voxels" / f"{i // 20:06d}.npz")
    truth = read_ground_truth(src / "ground_truth.json").joints[::20]
    errors = {}
    for up in ("z", None):
        write_sequence_info(replace(read_sequence_info(src), frames=7, fps=1.5, up=up, voxel_size=None, bounds=None), seq)
        out = tmp_path / f"out_{up}"
        summary = estimate_sequence(seq, out, sequence=SequenceParams(workers=1), progress=False, scene=False)
        joints = np.array([f["joints"] for f in json.loads((out / "poses.json").read_text())["frames"]])
        errors[up] = np.linalg.norm(joints - truth, axis=2).mean(axis=1)
    note = summary.notes[0]
    assert note.startswith('sequence.json gives no "up": the fit takes (') and "the direction from the waist to the head" in note
    up = np.array([float(x) for x in note.split("takes (")[1].split(")")[0].split(",")])
    assert up[2] > np.cos(np.radians(10)), note
    # measured: the same joints on every frame (32-57 mm off the truth) as with "up": "z"; with no up at all the
    # fit is worse (the 420 CMU frames 41.8 mm against 39.8)
    assert np.abs(errors[None] - errors["z"]).max() < 0.01, (errors["z"], errors[None])
    task = EstimateTask(read_body(tmp_path / "out_None" / "body.json"), up=tuple(up))
    np.testing.assert_allclose(task.world_up(SequenceDir(seq)), up)  # what the workers fit with
    assert replace(task, up=None).world_up(SequenceDir(seq)) is None
    # within 20 deg of z: poses.bvh is written with z up, as with the up given (run.json keeps the run's axis)
    assert json.loads((tmp_path / "out_None" / "run.json").read_text())["up"] == "z" and "with z up" in note
    assert (tmp_path / "out_None" / "poses.bvh").read_text() == (tmp_path / "out_z" / "poses.bvh").read_text()
    write_sequence_info(replace(read_sequence_info(src), frames=7, fps=1.5, voxel_size=None, bounds=None), seq)
    assert cli.main(["estimate", str(seq), "-o", str(tmp_path / "out_y"), "--up", "y", "--no-progress"]) == 1


def _y_down(v):
    """The voxels ``v`` (z up) turned so that y points down, (x, y, z) -> (x, -z, y), as in a world calibrated the
    OpenCV way (a proper rotation: nothing mirrored)."""
    from reebpose.core import Voxels

    far_z = v.origin[2] + v.spacing * (v.occupancy.shape[2] - 1)
    return Voxels(v.occupancy.transpose(0, 2, 1)[:, ::-1, :], [v.origin[0], -far_z, v.origin[1]], v.spacing)


def test_a_world_whose_y_points_down_is_found_and_its_bvh_stands_upright(tmp_path):
    """Seven frames of the sample turned so that y points down, sequence.json without "up": the run finds -y (a
    negative axis, which sequence.json cannot say), keeps it in run.json, and poses.bvh stands on it; the viewer's
    guess and the single-file flag (`--up=-y`) take it too."""
    from dataclasses import replace

    from reebpose.config import SequenceParams
    from reebpose.io.bvh import parse_bvh
    from reebpose.io.bvh_export import joints_from_motion, world_to_bvh
    from reebpose.io.sequence import read_sequence_info, write_sequence_info
    from reebpose.io.voxels import read_npz, write_npz
    from reebpose.jobs import estimate_sequence
    from reebpose.viz.viewer import viewer_data

    src, seq = sample_dir(), tmp_path / "seq"
    (seq / "voxels").mkdir(parents=True)
    for i in range(0, 121, 20):
        write_npz(_y_down(read_npz(src / "voxels" / f"{i:06d}.npz")), seq / "voxels" / f"{i // 20:06d}.npz")
    write_sequence_info(replace(read_sequence_info(src), frames=7, fps=1.5, up=None, voxel_size=None, bounds=None), seq)
    j = read_ground_truth(src / "ground_truth.json").joints[::20]
    truth = np.stack([j[..., 0], -j[..., 2], j[..., 1]], axis=-1)
    out = tmp_path / "out"
    summary = estimate_sequence(seq, out, sequence=SequenceParams(workers=1), progress=False, scene=False)
    assert summary.notes[0].endswith("poses.bvh is written with -y up"), summary.notes[0]
    assert json.loads((out / "run.json").read_text())["up"] == "-y"
    joints = np.array([f["joints"] for f in json.loads((out / "poses.json").read_text())["frames"]])
    errors = np.linalg.norm(joints - truth, axis=2).mean(axis=1)
    assert errors.max() < 0.08, errors  # measured: 32-61 mm (z up, not turned: 32-57)
    motion = parse_bvh((out / "poses.bvh").read_text())
    back = joints_from_motion(motion, "-y")
    assert np.median(np.linalg.norm(back - joints, axis=2)) < 0.02  # read back on -y: the fitted joints
    in_file = joints @ world_to_bvh("-y", "y").T  # the file is Y up (BvhParams): the head above the pelvis there
    assert (in_file[:, 2, 1] - in_file[:, 0, 1] > 0.5).all()
    assert viewer_data(out)["up"] == "-y"  # guessed from the joints: the head is above the pelvis along -y
    write_npz(_y_down(read_npz(src / "voxels" / "000000.npz")), tmp_path / "scan.npz")
    assert cli.main(["estimate", str(tmp_path / "scan.npz"), "-o", str(tmp_path / "one"), "--up=-y"]) == 0
    assert json.loads((tmp_path / "one" / "run.json").read_text())["up"] == "-y"
    one = np.array(json.loads((tmp_path / "one" / "poses.json").read_text())["frames"][0]["joints"])
    assert np.linalg.norm(one - truth[0], axis=1).mean() < 0.08  # measured: 42 mm
    back = joints_from_motion(parse_bvh((tmp_path / "one" / "poses.bvh").read_text()), "-y")[0]
    assert np.linalg.norm(back - one, axis=1).max() < 0.03


def test_a_single_file_in_a_y_up_world_is_fitted_with_up(tmp_path, capsys):
    """One frame of the sample (standing) turned so that y is up, (x, y, z) -> (x, z, -y), as a scanner's y-up file:
    `--up y`."""
    from reebpose.core import Voxels
    from reebpose.io.voxels import read_npz, write_npz

    v = read_npz(sample_dir() / "voxels" / "000000.npz")
    far_y = v.origin[1] + v.spacing * (v.occupancy.shape[1] - 1)
    turned = Voxels(v.occupancy.transpose(0, 2, 1)[:, :, ::-1], [v.origin[0], v.origin[2], -far_y], v.spacing)
    write_npz(turned, tmp_path / "scan.npz")
    j = read_ground_truth(sample_dir() / "ground_truth.json").joints[0]
    truth = np.stack([j[:, 0], j[:, 2], -j[:, 1]], axis=1)
    errors = {}
    for up in ("y", None):
        out = tmp_path / f"out_{up}"
        assert cli.main(["estimate", str(tmp_path / "scan.npz"), "-o", str(out), *(["--up", up] if up else [])]) == 0
        joints = np.array(json.loads((out / "poses.json").read_text())["frames"][0]["joints"])
        errors[up] = float(np.linalg.norm(joints - truth, axis=1).mean())
    assert errors["y"] < 0.08, errors  # measured: 44.9 mm (47.6 without --up: the fit's up is only a prior)
    from reebpose.io.bvh import parse_bvh
    from reebpose.io.bvh_export import joints_from_motion

    fitted = np.array(json.loads((tmp_path / "out_y" / "poses.json").read_text())["frames"][0]["joints"])
    for up, near in (("y", True), ("z", False)):  # poses.bvh was written with y up: read as if z, it lies down
        back = joints_from_motion(parse_bvh((tmp_path / "out_y" / "poses.bvh").read_text()), up)[0]
        assert (np.linalg.norm(back - fitted, axis=1).max() < 0.03) == near

