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
