"""report.html is one self-contained file that carries the figures and the numbers of the sequence."""

import base64
import io
import re

import numpy as np
from PIL import Image

from _poses import moving_poses
from reebpose.core import JOINT_INDEX, Cylinder, FrameResult, GroundTruth, Pose, Voxels
from reebpose.viz import plots
from reebpose.viz.plots import BONES
from reebpose.viz.report import write_report


def _results(joints, failed=(), offset=(0.0, 0.0, 0.0)):
    out = []
    for i, j in enumerate(joints):
        if i in failed:
            out.append(FrameResult(i, "failed", error="no person found: the voxel grid is empty"))
            continue
        fitted = j + offset
        cyl = tuple(Cylinder(f"{a}-{b}", fitted[JOINT_INDEX[a]], fitted[JOINT_INDEX[b]], 0.05) for a, b in BONES)
        out.append(FrameResult(i, "ok", Pose(fitted, cyl, coverage=0.80 + 0.01 * i)))
    return out


def _images(page: str) -> list[Image.Image]:
    uris = re.findall(r'<img src="([^"]+)"', page)
    assert all(u.startswith("data:image/png;base64,") for u in uris)
    return [Image.open(io.BytesIO(base64.b64decode(u.split(",", 1)[1]))) for u in uris]


def test_report_with_ground_truth_is_self_contained_and_has_the_numbers(tmp_path):
    joints = moving_poses(6)
    results = _results(joints, failed={4}, offset=(0.0, 0.006, 0.008))  # every joint 10 mm off
    occupancy = np.zeros((4, 4, 10), bool)
    occupancy[1:3, 1:3, :] = True

    def voxels_of(i):
        return Voxels(occupancy, joints[i][JOINT_INDEX["pelvis"]] - [0.02, 0.02, 0.9], 0.2)

    path = write_report(tmp_path, results, 30.0, GroundTruth(joints), voxels_of=voxels_of, title="walk")
    page = path.read_text()
    assert path == tmp_path / "report.html"
    assert not re.search(r'(src|href)="(?!data:)', page) and "http" not in page  # nothing to fetch
    imgs = _images(page)
    assert len(imgs) == 3  # coverage, error per frame, the drawn frames
    assert imgs[0].size == (800, 320) and imgs[2].size[0] >= 3 * 300  # 4 frames side by side
    assert "<td>MPJPE (frames with a pose)</td><td>10.0 mm</td>" in page
    assert "<td>failed frames</td><td>1</td>" in page and "<td>coverage E_f min</td><td>0.800</td>" in page
    assert "<td>PCK @ 50mm</td><td>83.3 %</td>" in page  # 5 of 6 frames, all joints within 50 mm
    assert "frame 4: no person found: the voxel grid is empty" in page
    assert "<tr><td>4</td><td>failed</td></tr>" in page  # the failed frame heads the worst frames


def test_report_without_ground_truth_shows_coverage_only(tmp_path):
    page = write_report(tmp_path, _results(moving_poses(3)), 25.0).read_text()
    assert len(_images(page)) == 2 and "Error per frame" not in page and "MPJPE" not in page
    assert "<td>frame rate</td><td>25 fps</td>" in page and "<td>coverage E_f median</td><td>0.810</td>" in page


def test_error_plot_is_written_to_a_path(tmp_path):
    path = plots.plot_error_per_frame([12.0, None, 30.0], tmp_path / "sub" / "err.png", indices=[5, 6, 7])
    assert Image.open(path).size == (800, 320)


def test_report_counts_lists_and_shades_the_suspect_frames(tmp_path):
    from dataclasses import replace

    from reebpose.quality import mark_suspect

    results = _results(moving_poses(6))
    results = [replace(r, pose=replace(r.pose, extras={"overlap": v})) for r, v in zip(results, [0.6, 0.6, 0.6, 0.42, 0.6, 0.6])]
    page = write_report(tmp_path, mark_suspect(results, drop=0.05), 30.0).read_text()
    assert "<td>suspect frames (fit overlaps the voxels least)</td><td>1</td>" in page
    assert "<h2>Suspect frames</h2>" in page and "<li>frame 3: overlap 0.420</li>" in page
    plain = write_report(tmp_path / "plain", results, 30.0).read_text()
    assert "<td>suspect frames (fit overlaps the voxels least)</td><td>0</td>" in plain and "Suspect frames</h2>" not in plain
    shaded, unshaded = (np.asarray(_images(p)[0].convert("RGB"), float) for p in (page, plain))
    assert np.abs(shaded - unshaded).sum() > 0  # the band over frame 3 is drawn
    marked = mark_suspect(results, drop=0.05)
    marked[3] = replace(marked[3], pose=replace(marked[3].pose, extras={"overlap": 0.42, "relabelled": "legs"}))
    renamed = write_report(tmp_path / "renamed", marked, 30.0).read_text()
    assert ("<li>frame 3: overlap 0.420; renamed left &lt;-&gt; right (the legs) to agree with the frames around it</li>"
            in renamed)


def test_report_says_which_frames_were_fitted_again_from_their_neighbours(tmp_path):
    from dataclasses import replace

    from reebpose.quality import mark_suspect

    results = _results(moving_poses(6))
    overlaps = [0.6, 0.6, 0.6, 0.42, 0.6, 0.59]
    results = [replace(r, pose=replace(r.pose, extras={"overlap": v})) for r, v in zip(results, overlaps)]
    results[3] = replace(results[3], pose=replace(results[3].pose, extras={"overlap": 0.42, "reseed": {"from": [2, 4], "kept": False}}))
    results[5] = replace(results[5], pose=replace(results[5].pose, extras={"overlap": 0.59, "reseed": {"from": [4], "kept": True}}))
    page = write_report(tmp_path, mark_suspect(results, drop=0.05), 30.0).read_text()
    assert "<td>fitted again from their neighbours (new fit kept)</td><td>2 (1)</td>" in page
    assert "<li>frame 3: overlap 0.420; fitted again from frames 2 and 4: the first fit kept</li>" in page
    assert "<h2>Frames fitted again from their neighbours</h2>" in page  # frame 5: suspect no longer
    assert "<li>frame 5: overlap 0.590; fitted again from frame 4: the new fit kept</li>" in page
    plain = write_report(tmp_path / "plain", _results(moving_poses(3)), 30.0).read_text()
    assert "<td>fitted again from their neighbours (new fit kept)</td><td>0 (0)</td>" in plain
    assert "Frames fitted again" not in plain


def test_a_world_whose_y_points_down_is_drawn_as_the_z_up_one(tmp_path):
    """The fitted frames and the paper's Fig. 10 drawn with the world's up on the plot's z: the same poses turned so
    that y points down, (x, y, z) -> (x, -z, y), give the z-up pictures pixel for pixel."""
    from reebpose.core import ReebGraph
    from reebpose.viz.fig10 import plot_fig10

    turn = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    joints = moving_poses(2)
    cylinders = [Cylinder("chest", joints[0, 0], joints[0, 1], 0.12), Cylinder("head", joints[0, 1], joints[0, 2], 0.1)]
    points = (joints[0][None] + np.random.default_rng(0).normal(0, 0.02, (40, 15, 3))).reshape(-1, 3)  # voxels about the joints

    def frames(t):
        return [{"index": 0, "joints": joints[0] @ t.T, "truth": joints[1] @ t.T, "points": points @ t.T,
                 "cylinders": [Cylinder(c.name, t @ c.start, t @ c.end, c.radius) for c in cylinders]}]

    pixels = {}
    for name, t, up in (("z", np.eye(3), "z"), ("y_down", turn, "-y")):
        pixels[name] = np.asarray(Image.open(plots.plot_frames(frames(t), tmp_path / f"{name}.png", up=up)))
    assert np.array_equal(pixels["z"], pixels["y_down"])
    as_y = np.asarray(Image.open(plots.plot_frames(frames(turn), tmp_path / "as_y.png", up="y")))
    assert not np.array_equal(pixels["z"], as_y)  # upside down

    occ = np.zeros((6, 6, 20), bool)
    occ[2:4, 2:4, 2:18] = True
    column = Voxels(occ, origin=[-0.025, -0.025, 0.0], spacing=0.1)
    turned = Voxels(occ.transpose(0, 2, 1)[:, ::-1, :], [-0.025, -(0.0 + 0.1 * 19), -0.025], 0.1)
    assert np.allclose(np.sort(turned.points @ np.linalg.inv(turn).T, axis=0), np.sort(column.points, axis=0))
    nodes = np.array([[0.1, 0.1, 0.3], [0.1, 0.1, 1.6]])
    figs = {}
    for name, t, v, up in (("z", np.eye(3), column, "z"), ("y_down", turn, turned, "-y")):
        g = ReebGraph(nodes @ t.T, np.array([0.0, 1.0]), np.array([[0.0, 0.5], [0.5, 1.0]]), np.ones(2), np.array([[0, 1]]), 0, (1,))
        p = Pose(joints[0] @ t.T, tuple(Cylinder(c.name, t @ c.start, t @ c.end, c.radius) for c in cylinders), 0.8)
        figs[name] = np.asarray(Image.open(plot_fig10(v, g, p, tmp_path / f"fig10_{name}.png", up=up)))
    assert np.array_equal(figs["z"], figs["y_down"])
