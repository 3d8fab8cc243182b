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
