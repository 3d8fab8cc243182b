"""Every format of formats.md round-trips, and every bad input gives an error naming the file."""

import json
import re

import numpy as np
import pytest
import trimesh
from PIL import Image

from reebpose import io as rio
from reebpose.core import (
    JOINT_NAMES,
    Camera,
    Cameras,
    Cylinder,
    FrameResult,
    GroundTruth,
    Mesh,
    Pose,
    SequenceInfo,
    Voxels,
)
from reebpose.errors import FormatError, InputError, ReebposeError
from reebpose.io.atomic import atomic_write_bytes, atomic_write_text
from reebpose.io.sequence import SequenceDir, write_frame_mesh, write_frame_silhouettes, write_frame_voxels


def _camera(name="cam0", width=64, height=48, **kw):
    base = dict(K=[[60.0, 0, 32], [0, 60.0, 24], [0, 0, 1]], R=np.eye(3), t=[0.0, 0.0, 3.0])
    base.update(kw)
    return Camera(name, width, height, **base)


@pytest.fixture
def cameras():
    c, s = np.cos(0.3), np.sin(0.3)
    return Cameras((_camera(), _camera("cam1", 40, 30, R=[[c, -s, 0], [s, c, 0], [0, 0, 1]], dist=[0.1, -0.02, 0.001, 0.002, 0.0])))


@pytest.fixture
def voxels():
    occ = np.zeros((5, 6, 7), bool)
    occ[1:3, 2:5, 3:6] = True
    occ[4, 5, 6] = True
    return Voxels(occ, origin=[-0.25, 0.125, 1.0], spacing=0.05)


def _masks(cameras, frame=0):
    masks = []
    for cam in cameras:
        m = np.zeros((cam.height, cam.width), bool)
        m[5 + frame : 20, 3:17] = True
        masks.append(m)
    return masks


def _pose(seed=0, with_extras=True):
    rng = np.random.default_rng(seed)
    cyl = (Cylinder("torso", rng.random(3), rng.random(3), 0.12), Cylinder("head", rng.random(3), rng.random(3), 0.09))
    extras = {"timings": {"fit": np.float64(0.25)}, "reeb": {"nodes": np.int64(31), "loops": 0}} if with_extras else {}
    return Pose(rng.normal(size=(15, 3)), cylinders=cyl, coverage=0.875, extras=extras)


@pytest.fixture
def results():
    return [
        FrameResult(0, "ok", _pose(0)),
        FrameResult(1, "failed", error="voxels/000001.npz: no person found: the voxel grid is empty", extras={"seconds": 0.5}),
        FrameResult(2, "ok", Pose(np.arange(45.0).reshape(15, 3) / 7, coverage=float("nan"))),
    ]


def _make_sequence(root, cameras, voxels, frames=3, gt=True):
    rio.write_sequence_info(SequenceInfo(frames=frames, fps=30.0, up="z", voxel_size=0.05, bounds=[[-1, -1, 0], [1, 1, 2]]), root)
    rio.write_cameras(cameras, root / "cameras.json")
    for i in range(frames):
        write_frame_voxels(root, i, voxels)
        write_frame_silhouettes(root, i, cameras, _masks(cameras, i))
    if gt:
        rio.write_ground_truth(GroundTruth(np.random.default_rng(1).normal(size=(frames, 15, 3))), root / "ground_truth.json")
    return root


def _assert_voxels_equal(a, b):
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    np.testing.assert_allclose(a.origin, b.origin, rtol=0, atol=1e-12)
    assert a.spacing == pytest.approx(b.spacing, rel=1e-12)


def _assert_cameras_equal(a, b):
    assert a.names == b.names
    for ca, cb in zip(a, b):
        assert (ca.width, ca.height) == (cb.width, cb.height)
        for key in ("K", "R", "t"):
            np.testing.assert_array_equal(getattr(ca, key), getattr(cb, key))
        assert (ca.dist is None) == (cb.dist is None)
        if ca.dist is not None:
            np.testing.assert_array_equal(ca.dist, cb.dist)


def _assert_results_equal(a, b, cylinders=True):
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert (ra.index, ra.status, ra.error) == (rb.index, rb.status, rb.error)
        assert (ra.pose is None) == (rb.pose is None)
        if ra.pose is not None:
            np.testing.assert_array_equal(ra.pose.joints, rb.pose.joints)
            np.testing.assert_equal(ra.pose.coverage, rb.pose.coverage)
            if cylinders:
                assert [c.name for c in ra.pose.cylinders] == [c.name for c in rb.pose.cylinders]
                for ca, cb in zip(ra.pose.cylinders, rb.pose.cylinders):
                    np.testing.assert_array_equal(ca.start, cb.start)
                    np.testing.assert_array_equal(ca.end, cb.end)
                    assert ca.radius == cb.radius


# --- round trips ----------------------------------------------------------------------


def test_sequence_info_round_trips_with_unknown_fields(tmp_path):
    info = SequenceInfo(frames=120, fps=29.97, up="y", voxel_size=0.01, bounds=[[-1.5, -1.5, 0], [1.5, 1.5, 2.2]], extras={"clip": "02_01"})
    rio.write_sequence_info(info, tmp_path)
    data = json.loads((tmp_path / "sequence.json").read_text())
    assert data["format"] == "reebpose-sequence" and data["version"] == 1 and data["frames"] == 120
    back = rio.read_sequence_info(tmp_path / "sequence.json")
    assert (back.frames, back.fps, back.up, back.voxel_size, back.extras) == (120, 29.97, "y", 0.01, {"clip": "02_01"})
    np.testing.assert_array_equal(back.bounds, info.bounds)


def test_sequence_info_optional_fields_stay_absent(tmp_path):
    rio.write_sequence_info(SequenceInfo(frames=2), tmp_path / "sequence.json")
    data = json.loads((tmp_path / "sequence.json").read_text())
    assert set(data) == {"format", "version", "frames", "fps"}
    back = rio.load(tmp_path / "sequence.json")
    assert back.up is None and back.bounds is None and back.voxel_size is None


def test_cameras_round_trip_exactly(tmp_path, cameras):
    rio.save(cameras, tmp_path / "cameras.json")
    _assert_cameras_equal(rio.load(tmp_path / "cameras.json"), cameras)
    assert "dist" not in json.loads((tmp_path / "cameras.json").read_text())[0]


def test_mask_round_trips_as_a_one_bit_png(tmp_path):
    mask = np.random.default_rng(0).random((48, 64)) > 0.5
    rio.write_mask(mask, tmp_path / "m.png")
    with Image.open(tmp_path / "m.png") as img:
        assert img.mode == "1" and img.size == (64, 48)
    np.testing.assert_array_equal(rio.read_mask(tmp_path / "m.png", 64, 48), mask)


@pytest.mark.parametrize("mode", ["L", "RGB", "RGBA", "I;16", "P", "LA"])
def test_any_non_zero_channel_is_the_person(tmp_path, mode):
    pixels = np.zeros((4, 6, 4), np.uint8)
    pixels[1, 2, 0] = 200  # red
    pixels[2, 3, 2] = 1  # faint blue
    pixels[3, 4, 3] = 255  # alpha only
    img = Image.fromarray(pixels, "RGBA")
    channels = {"L": [0, 2], "RGB": [0, 2], "RGBA": [0, 2, 3], "LA": [0, 3]}
    if mode in ("L", "I;16"):
        grey = pixels[:, :, :3].max(axis=2)
        img = Image.fromarray(grey).convert(mode) if mode == "L" else Image.fromarray(grey.astype(np.uint16) * 200)
        expected = grey > 0
    elif mode == "P":
        img = img.convert("RGB").quantize(colors=4)
        expected = pixels[:, :, :3].any(axis=2)
    else:
        img = img.convert(mode) if mode != "LA" else Image.fromarray(pixels[:, :, [0, 3]], "LA")
        expected = pixels[:, :, channels[mode]].any(axis=2) if mode != "LA" else pixels[:, :, [0, 3]].any(axis=2)
    img.save(tmp_path / "s.png")
    np.testing.assert_array_equal(rio.read_mask(tmp_path / "s.png"), expected)


def test_npz_round_trips(tmp_path, voxels):
    rio.save(voxels, tmp_path / "v.npz")
    _assert_voxels_equal(rio.load(tmp_path / "v.npz"), voxels)
    with np.load(tmp_path / "v.npz") as z:
        assert sorted(z.files) == ["occupancy", "origin", "spacing"] and z["occupancy"].dtype == bool


def test_plain_savez_from_other_tools_is_read(tmp_path, voxels):
    np.savez(tmp_path / "v.npz", occupancy=voxels.occupancy, origin=voxels.origin.tolist(), spacing=0.05)
    _assert_voxels_equal(rio.read_npz(tmp_path / "v.npz"), voxels)


def test_npy_round_trips_with_its_voxel_size(tmp_path, voxels):
    rio.save(voxels, tmp_path / "v.npy")
    back = rio.load(tmp_path / "v.npy", voxel_size=0.05, origin=voxels.origin)
    _assert_voxels_equal(back, voxels)
    np.testing.assert_array_equal(rio.read_npy(tmp_path / "v.npy", 0.05).origin, [0, 0, 0])


@pytest.mark.parametrize("shape", [(8, 8, 8), (5, 6, 7), (300, 2, 1)])
def test_binvox_round_trips(tmp_path, shape):
    rng = np.random.default_rng(3)
    occ = rng.random(shape) > 0.6
    occ.flat[:520] = True  # a run longer than 255
    vox = Voxels(occ, origin=[0.1, -0.2, 0.3], spacing=0.02)
    rio.save(vox, tmp_path / "v.binvox")
    _assert_voxels_equal(rio.load(tmp_path / "v.binvox"), vox)


def test_binvox_index_order_follows_the_spec(tmp_path):
    # written by hand per the spec: y runs fastest, then z, then x; one set voxel at index
    # x * d*d + z * d + y with (x, y, z) = (1, 0, 2) in a d = 3 grid: 9 + 6 + 0 = 15
    header = b"#binvox 1\ndim 3 3 3\ntranslate 1.0 2.0 3.0\nscale 0.3\ndata\n"
    (tmp_path / "v.binvox").write_bytes(header + bytes([0, 15, 1, 1, 0, 11]))
    vox = rio.read_binvox(tmp_path / "v.binvox")
    assert vox.indices.tolist() == [[1, 0, 2]]
    np.testing.assert_allclose(vox.points, [[1.0 + 0.15, 2.0 + 0.05, 3.0 + 0.25]])  # translate + scale * (ijk + 0.5) / d


@pytest.mark.parametrize("suffix, atol", [(".ply", 0), (".obj", 1e-12), (".off", 1e-12), (".stl", 1e-6)])
def test_meshes_round_trip(tmp_path, suffix, atol):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.37)
    mesh = Mesh(sphere.vertices + (0.1, 0.2, 1.3), sphere.faces)
    rio.save(mesh, tmp_path / f"m{suffix}")
    back = rio.load(tmp_path / f"m{suffix}")
    if suffix == ".stl":  # STL stores triangle corners, not indices: compare the triangles
        np.testing.assert_allclose(back.vertices[back.faces], mesh.vertices[mesh.faces], atol=atol)
        assert len(back.vertices) == len(mesh.vertices)
    else:
        np.testing.assert_allclose(back.vertices, mesh.vertices, rtol=0, atol=atol)
        np.testing.assert_array_equal(back.faces, mesh.faces)


def test_ground_truth_round_trips_with_tips_and_extras(tmp_path):
    rng = np.random.default_rng(2)
    gt = GroundTruth(rng.normal(size=(4, 15, 3)), tips=rng.normal(size=(4, 5, 3)), extras={"source": "02_01.bvh"})
    rio.save(gt, tmp_path / "ground_truth.json")
    back = rio.load(tmp_path / "ground_truth.json")
    np.testing.assert_array_equal(back.joints, gt.joints)
    np.testing.assert_array_equal(back.tips, gt.tips)
    assert back.extras == {"source": "02_01.bvh"}


def test_ground_truth_joint_order_comes_from_joint_names(tmp_path):
    joints = np.random.default_rng(0).normal(size=(2, 15, 3))
    names = list(JOINT_NAMES)[::-1] + ["nose"]
    stored = np.concatenate([joints[:, ::-1], np.zeros((2, 1, 3))], axis=1)
    data = {"format": "reebpose-joints", "version": 1, "joint_names": names, "frames": stored.tolist()}
    (tmp_path / "gt.json").write_text(json.dumps(data))
    np.testing.assert_array_equal(rio.read_ground_truth(tmp_path / "gt.json").joints, joints)


def test_poses_json_round_trips(tmp_path, results):
    rio.save(results, tmp_path / "poses.json", fps=25.0)
    fps, back = rio.load(tmp_path / "poses.json")
    assert fps == 25.0
    _assert_results_equal(back, results)
    assert back[0].pose.extras == {"timings": {"fit": 0.25}, "reeb": {"nodes": 31, "loops": 0}}
    assert back[1].extras == {"seconds": 0.5}
    rio.write_poses_json(back, tmp_path / "again.json", fps)
    assert (tmp_path / "again.json").read_bytes() == (tmp_path / "poses.json").read_bytes()


def test_poses_json_follows_formats_md(tmp_path, results):
    rio.write_poses_json(results, tmp_path / "poses.json", 30)
    data = json.loads((tmp_path / "poses.json").read_text())  # strict JSON: NaN coverage is null
    assert (data["format"], data["version"], data["fps"]) == ("reebpose-poses", 1, 30.0)
    assert data["joint_names"] == list(JOINT_NAMES)
    ok, failed, nan = data["frames"]
    assert ok["index"] == 0 and ok["status"] == "ok" and ok["coverage"] == 0.875 and len(ok["joints"]) == 15
    assert ok["cylinders"][0] == {"name": "torso", "start": results[0].pose.cylinders[0].start.tolist(),
                                  "end": results[0].pose.cylinders[0].end.tolist(), "radius": 0.12}
    assert ok["timings"] == {"fit": 0.25}
    assert failed == {"index": 1, "status": "failed", "error": results[1].error, "seconds": 0.5}
    assert nan["coverage"] is None
    assert "NaN" not in (tmp_path / "poses.json").read_text()


def test_frame_record_round_trips(results):
    for r in results:
        record = rio.poses.frame_record(r)
        assert json.loads(json.dumps(record)) == record
        assert rio.poses.frame_record(rio.poses.result_from_record(record)) == record


def test_per_frame_result_files_round_trip(tmp_path, results):
    for r in results:
        path = rio.poses.write_frame_result(r, tmp_path / f"{r.index:06d}.json")
        _assert_results_equal([rio.poses.read_frame_result(path)], [r])
    path.write_text(path.read_text()[:-5])
    with _raises(FormatError, path, "malformed JSON"):
        rio.poses.read_frame_result(path)


def test_poses_csv_round_trips(tmp_path, results):
    rio.save(results, tmp_path / "poses.csv")
    header, ok, failed, _ = (tmp_path / "poses.csv").read_text().splitlines()
    assert header.split(",")[:6] == ["index", "status", "coverage", "pelvis_x", "pelvis_y", "pelvis_z"]
    assert header.split(",")[-4:] == ["right_ankle_x", "right_ankle_y", "right_ankle_z", "error"]
    assert failed.startswith("1,failed," + "," * 45)
    _assert_results_equal(rio.load(tmp_path / "poses.csv"), results, cylinders=False)


def test_a_sequence_directory_round_trips(tmp_path, cameras, voxels):
    seq = _make_sequence(tmp_path / "seq", cameras, voxels)
    opened = rio.load(seq)
    assert isinstance(opened, SequenceDir) and opened.source == "voxels" and len(opened) == 3
    assert opened.ground_truth.frames == 3
    _assert_cameras_equal(opened.cameras, cameras)  # also read for a voxel sequence, when present
    for frame in opened:
        _assert_voxels_equal(frame.voxels, voxels)
    sil = SequenceDir(seq, source="silhouettes")
    _assert_cameras_equal(sil.cameras, cameras)
    frame = sil.frame(2)
    for got, want in zip(frame.silhouettes, _masks(cameras, 2)):
        np.testing.assert_array_equal(got, want)
    assert [p.name for p in sil.frame_files(2)] == ["000002.png", "000002.png"]
    assert sil.frame_files(2)[1].parent.name == "cam1"


def test_a_mesh_sequence_is_voxelised_at_its_voxel_size(tmp_path):
    box = trimesh.creation.box(extents=(0.42, 0.42, 0.42))  # centres at -0.2 .. 0.2 inside: 9 per axis
    rio.write_sequence_info(SequenceInfo(frames=2, voxel_size=0.05), tmp_path)
    write_frame_mesh(tmp_path, 0, Mesh(box.vertices, box.faces), ".ply")
    write_frame_mesh(tmp_path, 1, Mesh(box.vertices + 1.0, box.faces), ".obj")
    seq = rio.load(tmp_path)
    assert seq.source == "meshes"
    for i in range(2):
        frame = seq.frame(i)
        assert frame.voxels.count == 9**3 and len(frame.mesh.faces) == 12


@pytest.mark.parametrize("suffix", [".npz", ".npy", ".binvox", ".ply", ".stl"])
def test_load_frame_gives_voxels_for_every_single_frame_input(tmp_path, voxels, suffix):
    path = tmp_path / f"f{suffix}"
    if suffix in (".ply", ".stl"):
        box = trimesh.creation.box(extents=(0.32, 0.32, 0.32))  # centres -0.15 .. 0.15 inside: 7 per axis
        rio.save(Mesh(box.vertices, box.faces), path)
        frame = rio.load_frame(path, voxel_size=0.05)
        assert frame.voxels.count == 7**3 and frame.mesh is not None
    else:
        rio.save(voxels, path)
        frame = rio.load_frame(path, voxel_size=0.05)
        assert frame.voxels.count == voxels.count
    assert frame.source == str(path)


def test_atomic_writes_leave_no_temporary_files(tmp_path):
    atomic_write_text(tmp_path / "a" / "b.txt", "one")
    atomic_write_bytes(tmp_path / "a" / "b.txt", b"two")
    assert (tmp_path / "a" / "b.txt").read_text() == "two"
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["b.txt"]


def test_a_failed_atomic_write_keeps_the_old_file(tmp_path, monkeypatch):
    import os

    atomic_write_text(tmp_path / "f.txt", "old")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(tmp_path / "f.txt", "new")
    assert (tmp_path / "f.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


# --- bad input: every case names the file and what is wrong ----------------------------


def _write_json(path, data):
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def _raises(exc, path, match):
    """pytest.raises whose message must start with the file's path and then match ``match``."""
    return pytest.raises(exc, match="^" + re.escape(str(path)) + ": " + match)


SEQUENCE_JSON = {"format": "reebpose-sequence", "version": 1, "frames": 3, "fps": 30.0}


def test_missing_sequence_json(tmp_path):
    with _raises(FormatError, tmp_path / "sequence.json", "file not found"):
        SequenceDir(tmp_path)
    with pytest.raises(FormatError, match="has no sequence.json"):
        rio.load(tmp_path)


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"format": "reebpose-sequence", "version": 1, "frames": 3', "malformed JSON at line 1, column 58"),
        ("", "malformed JSON at line 1, column 1"),
        ("[1, 2]", 'expected a JSON object with "format": "reebpose-sequence", got a list'),
        ("[" * 100000, "malformed JSON"),
        ('{"format": "reebpose-sequence", "version": 1}', 'missing required field "frames"'),
        ('{"format": "reebpose-sequence", "version": 1, "frames": null}', "'frames' must be a non-negative integer, got None"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": -1}', "'frames' must be a non-negative integer, got -1"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": "3"}', "'frames' must be a non-negative integer, got '3'"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": 3, "fps": 0}', "'fps' must be a positive number"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": 3, "up": "-z"}', "'up' must be one of"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": 3, "bounds": [[0, 0], [1, 1]]}', r"'bounds' must have shape \(2, 3\)"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": 3, "bounds": "big"}', "'bounds' must be numbers"),
        ('{"format": "reebpose-sequence", "version": 1, "frames": 3, "voxel_size": -0.01}', "'voxel_size' must be a positive number"),
    ],
)
def test_malformed_sequence_json(tmp_path, text, match):
    path = _write_json(tmp_path / "sequence.json", text)
    with _raises(FormatError, path, match):
        rio.read_sequence_info(path)


def test_sequence_json_that_is_not_utf8(tmp_path):
    path = tmp_path / "sequence.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with _raises(FormatError, path, "not a valid sequence.json: UnicodeDecodeError"):
        rio.read_sequence_info(path)


@pytest.mark.parametrize(
    "reader, name, header",
    [
        (rio.read_sequence_info, "sequence.json", {"format": "reebpose-sequence", "frames": 1}),
        (rio.read_ground_truth, "ground_truth.json", {"format": "reebpose-joints", "joint_names": list(JOINT_NAMES), "frames": []}),
        (rio.read_poses_json, "poses.json", {"format": "reebpose-poses", "joint_names": list(JOINT_NAMES), "fps": 30, "frames": []}),
    ],
)
def test_unknown_format_version_and_wrong_format(tmp_path, reader, name, header):
    path = tmp_path / name
    expected = header["format"]
    _write_json(path, {**header, "version": 1})
    reader(path)  # the good header reads
    _write_json(path, {**header, "version": 2})
    with _raises(FormatError, path, 'unknown format version: expected "version": 1, found 2'):
        reader(path)
    _write_json(path, {**header, "version": "1"})
    with _raises(FormatError, path, 'unknown format version: expected "version": 1, found "1"'):
        reader(path)
    _write_json(path, {k: v for k, v in header.items() if k != "format"} | {"version": 1})
    with _raises(FormatError, path, f'expected "format": "{expected}", found none'):
        reader(path)
    _write_json(path, {**header, "format": "other-tool", "version": 1})
    with _raises(FormatError, path, f'expected "format": "{expected}", found "other-tool"'):
        reader(path)


def test_fewer_voxel_files_than_frames(tmp_path, voxels):
    _write_json(tmp_path / "sequence.json", {**SEQUENCE_JSON, "frames": 5})
    for i in (0, 2, 4):
        write_frame_voxels(tmp_path, i, voxels)
    with _raises(FormatError, tmp_path, r"2 frame file\(s\) missing, first voxels/000001.npz; sequence.json says \"frames\": 5"):
        SequenceDir(tmp_path)


def test_fewer_silhouette_files_than_frames(tmp_path, cameras):
    _write_json(tmp_path / "sequence.json", SEQUENCE_JSON_GRID)
    rio.write_cameras(cameras, tmp_path / "cameras.json")
    for i in range(3):
        write_frame_silhouettes(tmp_path, i, cameras, _masks(cameras))
    (tmp_path / "silhouettes" / "cam1" / "000002.png").unlink()
    with _raises(FormatError, tmp_path, r"1 frame file\(s\) missing, first silhouettes/cam1/000002.png"):
        SequenceDir(tmp_path)


def test_a_frame_some_cameras_dropped_is_read_from_the_others_when_asked(tmp_path):
    """With ``missing_ok`` (``estimate --skip-missing``) a frame without one camera's silhouette comes from the others
    (at least three, over half), named in ``missing_views``; without enough of them it fails, naming the first file."""
    four = Cameras(tuple(_camera(f"cam{k}") for k in range(4)))
    _write_json(tmp_path / "sequence.json", SEQUENCE_JSON_GRID)
    rio.write_cameras(four, tmp_path / "cameras.json")
    for i in range(3):
        write_frame_silhouettes(tmp_path, i, four, _masks(four, i))
    (tmp_path / "silhouettes" / "cam2" / "000001.png").unlink()
    for cam in ("cam0", "cam3"):
        (tmp_path / "silhouettes" / cam / "000002.png").unlink()
    with _raises(FormatError, tmp_path, r"3 frame file\(s\) missing, first silhouettes/cam0/000002.png"):
        SequenceDir(tmp_path)
    seq = SequenceDir(tmp_path, missing_ok=True)
    assert seq.missing.endswith('sequence.json says "frames": 3 (files 000000 .. 000002)') and seq.missing_files == 3
    assert seq.frame(0).missing_views == () and len(seq.frame(0).cameras) == 4
    one = seq.frame(1)
    assert one.cameras.names == ["cam0", "cam1", "cam3"] and one.missing_views == ("cam2",) and len(one.silhouettes) == 3
    assert np.array_equal(one.silhouettes[2], _masks(four, 1)[3])  # cam3's own mask, in camera order
    with pytest.raises(FormatError, match=r"cam0/000002.png: missing \(and 1 more of this frame's files\)"):
        seq.frame(2)  # two of four left: not over half


def test_fewer_mesh_files_than_frames(tmp_path):
    _write_json(tmp_path / "sequence.json", {**SEQUENCE_JSON, "voxel_size": 0.05})
    box = trimesh.creation.box()
    write_frame_mesh(tmp_path, 0, Mesh(box.vertices, box.faces), ".off")
    with _raises(FormatError, tmp_path, r"2 frame file\(s\) missing, first meshes/000001.\(ply\|obj\|off\|stl\)"):
        SequenceDir(tmp_path)


def test_a_sequence_without_frames_directory(tmp_path):
    _write_json(tmp_path / "sequence.json", SEQUENCE_JSON)
    with _raises(FormatError, tmp_path, "no frames: expected a voxels/, silhouettes/"):
        SequenceDir(tmp_path)


def test_a_mesh_sequence_needs_a_voxel_size(tmp_path):
    _write_json(tmp_path / "sequence.json", SEQUENCE_JSON)
    (tmp_path / "meshes").mkdir()
    with _raises(FormatError, tmp_path / "sequence.json", 'a sequence of meshes needs "voxel_size"'):
        SequenceDir(tmp_path)


def test_silhouettes_need_a_grid(tmp_path):
    _write_json(tmp_path / "sequence.json", {**SEQUENCE_JSON, "voxel_size": 0.01})
    (tmp_path / "silhouettes").mkdir()
    with _raises(FormatError, tmp_path / "sequence.json", 'silhouettes need "voxel_size" and "bounds"'):
        SequenceDir(tmp_path)


SEQUENCE_JSON_GRID = {**SEQUENCE_JSON, "voxel_size": 0.05, "bounds": [[-1, -1, 0], [1, 1, 2]]}


def test_silhouettes_need_cameras_json(tmp_path):
    _write_json(tmp_path / "sequence.json", SEQUENCE_JSON_GRID)
    (tmp_path / "silhouettes").mkdir()
    with _raises(FormatError, tmp_path / "cameras.json", "file not found"):
        SequenceDir(tmp_path)


GOOD_CAMERA = {"name": "cam0", "width": 64, "height": 48, "K": [[60, 0, 32], [0, 60, 24], [0, 0, 1]],
               "R": np.eye(3).tolist(), "t": [0, 0, 3]}


@pytest.mark.parametrize(
    "change, match",
    [
        ({"K": [[60, 0], [0, 60]]}, r"camera 'cam0': 'K' must have shape \(3, 3\), got \(2, 2\)"),
        ({"K": [[60, 0, 32], [0, float("nan"), 24], [0, 0, 1]]}, "camera 'cam0': 'K' must be finite"),
        ({"K": "intrinsics"}, "camera 'cam0': 'K' must be numbers of shape"),
        ({"R": [[1, 0, 0], [0, 1, 0]]}, r"camera 'cam0': 'R' must have shape \(3, 3\), got \(2, 3\)"),
        ({"R": [[1, 0, 0], [0, 1, 0], [0, 0, float("inf")]]}, "camera 'cam0': 'R' must be finite"),
        ({"R": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, r"camera 'cam0': 'R' must be a rotation matrix \(orthonormal, det \+1\)"),
        ({"R": [[2, 0, 0], [0, 2, 0], [0, 0, 2]]}, "camera 'cam0': 'R' must be a rotation matrix"),
        ({"t": [0, 0]}, r"camera 'cam0': 't' must have shape \(3\), got \(2,\)"),
        ({"t": [0, 0, float("nan")]}, "camera 'cam0': 't' must be finite"),
        ({"width": 0}, "camera 'cam0': 'width' must be a positive integer, got 0"),
        ({"height": 480.5}, "camera 'cam0': 'height' must be a positive integer"),
        ({"dist": [0.1, 0.2]}, r"camera 'cam0': 'dist' must be \[k1, k2, p1, p2, k3\], got 2 numbers"),
        ({"name": 7}, "camera 0: 'name' must be a non-empty string, got 7"),
        ({"name": "../../etc"}, "camera name '../../etc' cannot be a directory name"),
    ],
)
def test_bad_camera(tmp_path, change, match):
    path = _write_json(tmp_path / "cameras.json", json.dumps([{**GOOD_CAMERA, **change}]).replace("NaN", "NaN"))
    with _raises(FormatError, path, match):
        _write_json(tmp_path / "sequence.json", SEQUENCE_JSON_GRID)
        (tmp_path / "silhouettes").mkdir(exist_ok=True)
        SequenceDir(tmp_path)


@pytest.mark.parametrize(
    "data, match",
    [
        ({"cam": GOOD_CAMERA}, "the top level must be a list, got an object"),
        ([GOOD_CAMERA, 3], r"camera 1 must be an object with \['name'"),
        ([{k: v for k, v in GOOD_CAMERA.items() if k != "R"}], "camera 0 \\('cam0'\\) missing required field \"R\""),
        ([], "cameras: the list is empty"),
        ([GOOD_CAMERA, GOOD_CAMERA], "cameras: names must be unique"),
    ],
)
def test_bad_cameras_json(tmp_path, data, match):
    path = _write_json(tmp_path / "cameras.json", data)
    with _raises(FormatError, path, match):
        rio.read_cameras(path)


def test_silhouette_of_the_wrong_size(tmp_path, cameras):
    seq = _make_sequence(tmp_path, cameras, voxels=Voxels(np.ones((2, 2, 2), bool), [0, 0, 0], 0.1), gt=False)
    bad = seq / "silhouettes" / "cam1" / "000001.png"
    rio.write_mask(np.ones((30, 41), bool), bad)
    sil = SequenceDir(seq, source="silhouettes")
    sil.frame(0)
    with _raises(FormatError, bad, r"silhouette is 41x30 pixels, but the image of camera 'cam1' must be 40x30 \(width x height"):
        sil.frame(1)


@pytest.mark.parametrize(
    "arrays, match",
    [
        (dict(occupancy=np.ones((4, 4), bool), origin=np.zeros(3), spacing=0.1), "'occupancy' must be a 3-D bool array, got bool \\(4, 4\\)"),
        (dict(occupancy=np.ones((2, 2, 2), np.uint8), origin=np.zeros(3), spacing=0.1), "'occupancy' must be a 3-D bool array, got uint8 \\(2, 2, 2\\); save it as bool \\(occupancy != 0\\)"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=np.zeros(3), spacing=0.0), "'spacing' must be a positive number, got 0.0"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=np.zeros(3), spacing=-0.01), "'spacing' must be a positive number"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=np.zeros(3), spacing=np.ones(2)), "'spacing' must be one positive number"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=np.zeros(2), spacing=0.1), r"'origin' must have shape \(3\), got \(2,\)"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=[0, np.nan, 0], spacing=0.1), "'origin' must be finite"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=np.array(["a", "b", "c"]), spacing=0.1), "'origin' must be numbers"),
        (dict(occupancy=np.ones((2, 2, 2), bool), origin=np.zeros(3)), r"missing array\(s\) \['spacing'\]"),
    ],
)
def test_bad_voxel_npz(tmp_path, arrays, match):
    path = tmp_path / "v.npz"
    np.savez(path, **arrays)
    with _raises(FormatError, path, match):
        rio.read_npz(path)


@pytest.mark.parametrize("suffix", [".npz", ".npy", ".binvox"])
def test_an_empty_grid_is_an_input_error(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    rio.save(Voxels(np.zeros((3, 3, 3), bool), [0, 0, 0], 0.1), path)
    with _raises(InputError, path, "no person found: the voxel grid is empty"):
        rio.load_frame(path, voxel_size=0.1)


def test_a_mesh_that_voxelises_to_nothing_is_an_input_error(tmp_path):
    path = tmp_path / "tiny.ply"
    box = trimesh.creation.box(extents=(0.001, 0.001, 0.001))
    rio.save(Mesh(box.vertices + 0.05, box.faces), path)  # between voxel centres
    with _raises(InputError, path, "no person found"):
        rio.load_frame(path, voxel_size=0.1)


def test_bare_npy_needs_a_voxel_size_and_a_3d_bool_grid(tmp_path):
    path = tmp_path / "g.npy"
    np.save(path, np.ones((2, 2, 2), bool))
    with _raises(FormatError, path, r"a bare .npy grid has no voxel size: give one \(--voxel-size\)"):
        rio.load_frame(path)
    with _raises(FormatError, path, "'spacing' must be a positive number"):
        rio.read_npy(path, -1.0)
    np.save(path, np.ones((2, 2, 2), np.float32))
    with _raises(FormatError, path, "'occupancy' must be a 3-D bool array, got float32"):
        rio.read_npy(path, 0.1)
    np.save(path, np.array([{"a": 1}], dtype=object))
    with _raises(FormatError, path, "not a valid bool .npy grid"):
        rio.read_npy(path, 0.1)


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _corrupt(path):
    data = bytearray(path.read_bytes())
    for i in range(len(data) // 3, len(data), 7):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))


def _big_voxels():
    occ = np.random.default_rng(0).random((30, 30, 30)) > 0.5
    return Voxels(occ, [0, 0, 0], 0.01)


@pytest.mark.parametrize("damage", [_truncate, _corrupt, lambda p: p.write_bytes(b"")])
@pytest.mark.parametrize(
    "name, write, read, expected",
    [
        ("v.npz", lambda p: rio.write_npz(_big_voxels(), p), rio.read_npz, "voxel .npz"),
        ("v.npy", lambda p: rio.write_npy(_big_voxels(), p), lambda p: rio.read_npy(p, 0.1), "bool .npy grid"),
        ("v.binvox", lambda p: rio.write_binvox(_big_voxels(), p), rio.read_binvox, "binvox"),
        ("m.png", lambda p: rio.write_mask(np.random.default_rng(0).random((200, 300)) > 0.5, p), rio.read_mask, "PNG silhouette image"),
        ("m.ply", lambda p: rio.write_mesh(Mesh(trimesh.creation.icosphere().vertices, trimesh.creation.icosphere().faces), p), rio.read_mesh, "PLY triangle mesh"),
        ("m.obj", lambda p: rio.write_mesh(Mesh(trimesh.creation.icosphere().vertices, trimesh.creation.icosphere().faces), p), rio.read_mesh, "OBJ triangle mesh"),
        ("m.off", lambda p: rio.write_mesh(Mesh(trimesh.creation.icosphere().vertices, trimesh.creation.icosphere().faces), p), rio.read_mesh, "OFF triangle mesh"),
        ("m.stl", lambda p: rio.write_mesh(Mesh(trimesh.creation.icosphere().vertices, trimesh.creation.icosphere().faces), p), rio.read_mesh, "STL triangle mesh"),
        ("cameras.json", lambda p: rio.write_cameras(Cameras((_camera(),)), p), rio.read_cameras, "cameras.json"),
        ("sequence.json", lambda p: rio.write_sequence_info(SequenceInfo(frames=3), p), rio.read_sequence_info, "sequence.json"),
        ("ground_truth.json", lambda p: rio.write_ground_truth(GroundTruth(np.zeros((3, 15, 3))), p), rio.read_ground_truth, "ground_truth.json"),
    ],
)
def test_truncated_or_corrupt_files(tmp_path, name, write, read, expected, damage):
    path = tmp_path / name
    write(path)
    read(path)  # intact, it reads
    damage(path)
    try:
        read(path)
    except ReebposeError as exc:
        assert str(exc).startswith(f"{path}: "), str(exc)
        assert len(str(exc)) < 1200
    # some corruptions (a flipped byte inside a float, an OBJ with a cut-off last face) still
    # parse as a valid file of the same kind: that is fine, as long as no raw exception escapes


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("v.npz", b"PK\x03\x04 not really a zip", "not a valid voxel .npz"),
        ("v.npz", b"\x93NUMPY\x01\x00v\x00{'descr': '|b1', 'fortran_order': False, 'shape': (2, 2, 2), }" + b" " * 50 + b"\n\x01", "not a valid voxel .npz"),
        ("m.png", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + b"\x00" * 20, "not a valid PNG silhouette image"),
        ("m.png", b"hello", "not a valid PNG silhouette image: UnidentifiedImageError"),
        ("m.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n", "not a valid PLY triangle mesh"),
        ("m.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n", "not a valid OFF triangle mesh"),
        ("m.obj", b"v 0 0 0\nv 1 0 0\n", "expected a triangle mesh, found no triangles"),
        ("m.stl", b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n", "expected a triangle mesh, found no triangles"),
        ("v.binvox", b"#binvox 1\ndim 2 2 2\ndata\n\x00\x05", "binvox data holds 5 voxels, but dim 2 2 2 needs 8"),
        ("v.binvox", b"#binvox 1\ndim 2 2 2\ndata\n\x00\x05\x01", r"binvox data is truncated: an odd number \(3\) of run bytes"),
        ("v.binvox", b"#binvox 3\ndim 2 2 2\ndata\n\x01\x08", "unknown binvox version: expected 1 or 2, found '3'"),
        ("v.binvox", b"#binvox 1\ndim 2 2\ndata\n\x01\x08", "binvox header needs a 'dim d w h' line"),
        ("v.binvox", b"#binvox 1\ndim 99999 99999 99999\ndata\n\x01\x08", "binvox dim must be 3 positive sizes"),
        ("v.binvox", b"#binvox 1\ndim 2 2 2\nscale -1\ndata\n\x01\x08", "binvox 'translate' must be 3 finite numbers and 'scale' a positive number"),
        ("v.binvox", b"#binvox 1\ndim two 2 2\ndata\n\x01\x08", "not a valid binvox file: ValueError"),
        ("v.binvox", b"no header", "not a binvox file"),
    ],
)
def test_corrupt_file_messages(tmp_path, name, content, match):
    path = tmp_path / name
    path.write_bytes(content)
    loader = rio.read_mask if name.endswith(".png") else rio.load
    with _raises(ReebposeError, path, match):
        loader(path)


def test_missing_single_frame_file(tmp_path):
    for name in ("v.npz", "v.binvox", "m.ply", "m.png"):
        with _raises(FormatError, tmp_path / name, "file not found"):
            rio.load(tmp_path / name)


def test_unknown_suffix_and_unknown_json(tmp_path):
    with pytest.raises(FormatError, match="unknown file type '.xyz'"):
        rio.load(tmp_path / "a.xyz")
    path = _write_json(tmp_path / "x.json", {"format": "somebody-else"})
    with _raises(FormatError, path, "unknown JSON file"):
        rio.load(path)
    with pytest.raises(FormatError, match="cannot save a Voxels as '.json'"):
        rio.save(_big_voxels(), tmp_path / "v.json")
    with _raises(FormatError, tmp_path / "nothing", "no such file or directory; expected one of"):
        rio.load_frame(tmp_path / "nothing")  # a sequence directory's name mistyped
    with _raises(FormatError, path, "not a single-frame input; expected one of"):
        rio.load_frame(path)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"frames": [[[0, 0, 0]] * 15] * 2, "tips": [[[0, 0]] * 5] * 2, "tip_names": ["head_tip"]}, r'"tip_names" lacks \[\'left_hand_tip\''),
        ({"joint_names": ["pelvis"]}, r'"joint_names" lacks \[\'neck\''),
        ({"frames": [[[0, 0]] * 15]}, r'"frames" must have shape \(frames, 15, 3\) to match "joint_names", got \(1, 15, 2\)'),
        ({"frames": [[[0, 0, "x"]] * 15]}, '"frames" must be frames of'),
        ({"frames": [[[0, 0, float("nan")]] * 15]}, "ground-truth joints must be finite"),
        ({"frames": {"0": []}}, '"frames" must be a list, got an object'),
    ],
)
def test_bad_ground_truth(tmp_path, change, match):
    data = {"format": "reebpose-joints", "version": 1, "joint_names": list(JOINT_NAMES), "frames": [], **change}
    path = _write_json(tmp_path / "ground_truth.json", data)
    with _raises(FormatError, path, match):
        rio.read_ground_truth(path)


def test_ground_truth_frame_count_must_match_the_sequence(tmp_path, cameras, voxels):
    seq = _make_sequence(tmp_path, cameras, voxels, frames=2, gt=False)
    rio.write_ground_truth(GroundTruth(np.zeros((3, 15, 3))), seq / "ground_truth.json")
    with _raises(FormatError, seq / "ground_truth.json", 'has 3 frames, but sequence.json says "frames": 2'):
        _ = SequenceDir(seq).ground_truth


@pytest.mark.parametrize(
    "frame, match",
    [
        ({"index": 0}, 'a frame record needs an integer "index" and a string "status"'),
        ({"index": 0, "status": "ok", "joints": [[0, 0, 0]] * 14}, r"pose joints must have shape \(15, 3\), got \(14, 3\)"),
        ({"index": 0, "status": "ok", "joints": [[0, 0, 0]] * 15, "coverage": "high"}, 'frame 0: "coverage" must be a number'),
        ({"index": 0, "status": "ok", "joints": [[0, 0, 0]] * 15, "cylinders": [{"name": "torso"}]}, "frame 0: cylinder must be an object with name, start, end, radius"),
        ({"index": 0, "status": "failed", "error": 3}, 'frame 0: "error" must be a string'),
        (7, "a frame record must be an object"),
    ],
)
def test_bad_poses_json(tmp_path, frame, match):
    data = {"format": "reebpose-poses", "version": 1, "joint_names": list(JOINT_NAMES), "fps": 30, "frames": [frame]}
    path = _write_json(tmp_path / "poses.json", data)
    with _raises(FormatError, path, match):
        rio.read_poses_json(path)


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "expected the header index,status,coverage,pelvis_x"),
        ("a,b,c\n", "expected the header index,status,coverage,pelvis_x,...; got a,b,c"),
        (",".join(rio.poses.CSV_COLUMNS) + "\nx,ok,1" + ",0" * 45 + ",\n", "line 2: column 'index' must be a number, got 'x'"),
        (",".join(rio.poses.CSV_COLUMNS) + "\n0,ok,1" + ",0" * 44 + ",,\n", "line 2: the joint columns must all be numbers"),
        (",".join(rio.poses.CSV_COLUMNS) + "\n0,ok,1,abc" + ",0" * 44 + ",\n", "line 2: column 'pelvis_x' must be a number, got 'abc'"),
    ],
)
def test_bad_poses_csv(tmp_path, text, match):
    path = tmp_path / "poses.csv"
    path.write_text(text)
    with _raises(FormatError, path, match):
        rio.read_poses_csv(path)


def test_one_bad_frame_fails_alone_and_is_reported_in_poses_json(tmp_path, cameras, voxels):
    seq_dir = _make_sequence(tmp_path / "seq", cameras, voxels, frames=4)
    (seq_dir / "voxels" / "000001.npz").write_bytes(b"PK\x03\x04truncated")
    write_frame_voxels(seq_dir, 2, Voxels(np.zeros((2, 2, 2), bool), [0, 0, 0], 0.1))
    seq = SequenceDir(seq_dir)
    results = []
    for i in range(len(seq)):  # what the sequence runner does: a ReebposeError fails one frame
        try:
            frame = seq.frame(i)
            results.append(FrameResult(i, "ok", Pose(np.zeros((15, 3)) + frame.voxels.points.mean(axis=0), coverage=1.0)))
        except ReebposeError as exc:
            results.append(FrameResult(i, "failed", error=str(exc)))
    rio.write_poses_json(results, tmp_path / "poses.json", seq.info.fps)
    frames = json.loads((tmp_path / "poses.json").read_text())["frames"]
    assert [f["status"] for f in frames] == ["ok", "failed", "failed", "ok"]
    assert frames[1]["error"].startswith(f"{seq_dir / 'voxels' / '000001.npz'}: not a valid voxel .npz")
    assert frames[2]["error"] == f"{seq_dir / 'voxels' / '000002.npz'}: no person found: the voxel grid is empty"
    assert "joints" not in frames[1] and len(frames[3]["joints"]) == 15


def test_a_huge_frame_count_is_checked_without_counting_to_it(tmp_path, voxels):
    _write_json(tmp_path / "sequence.json", {**SEQUENCE_JSON, "frames": 10**12})
    for i in (0, 1, 3):
        write_frame_voxels(tmp_path, i, voxels)
    (tmp_path / "voxels" / "0000002.npz").write_bytes(b"")  # 7 digits: not frame 2's name
    with _raises(FormatError, tmp_path, r"999999999997 frame file\(s\) missing, first voxels/000002.npz"):
        SequenceDir(tmp_path)


def test_cli_check_lists_dropped_frames_but_stops_on_a_wrong_frame_count(tmp_path, voxels, capsys):
    from reebpose import cli
    from reebpose.io.sequence import MISSING_FILES_LEAST

    _write_json(tmp_path / "sequence.json", {**SEQUENCE_JSON, "frames": 4})
    for i in (0, 1, 3):
        write_frame_voxels(tmp_path, i, voxels)
    assert cli.main(["check", str(tmp_path)]) == 1  # one file of four missing: a dropped frame, listed as bad
    out, err = capsys.readouterr()
    assert f"frame 2: {tmp_path / 'voxels' / '000002.npz'}" in err and "4 frames from voxels/, 1 bad" in out
    assert SequenceDir(tmp_path, missing_ok=True).frames_count_wrong() is False
    _write_json(tmp_path / "sequence.json", {**SEQUENCE_JSON, "frames": MISSING_FILES_LEAST + 4})
    assert SequenceDir(tmp_path, missing_ok=True).frames_count_wrong() is True
    assert cli.main(["check", str(tmp_path)]) == 1  # over 1000 missing and over half: "frames" is wrong, one line
    err = capsys.readouterr().err
    assert err.startswith("reebpose check: error: ") and f"{MISSING_FILES_LEAST + 1} frame file(s) missing" in err
    assert err.count("\n") == 1


def test_cli_check_reports_bad_frames_with_exit_code_1_and_no_traceback(tmp_path, cameras, voxels, capsys):
    from reebpose import cli

    seq = _make_sequence(tmp_path / "seq", cameras, voxels, frames=3)
    assert cli.main(["check", str(seq)]) == 0
    assert "3 frames from voxels/, 0 bad, 0 with warnings, with ground_truth.json" in capsys.readouterr().out
    (seq / "silhouettes" / "cam0" / "000001.png").write_bytes(b"\x89PNG\r\n")
    assert cli.main(["check", str(seq), "--source", "silhouettes"]) == 1
    out, err = capsys.readouterr()
    assert f"frame 1: {seq / 'silhouettes' / 'cam0' / '000001.png'}: not a valid PNG silhouette image" in err
    assert "1 bad" in out and "Traceback" not in err


@pytest.mark.parametrize(
    "setup, match",
    [
        (lambda p: _write_json(p / "sequence.json", "{"), "sequence.json: malformed JSON"),
        (lambda p: _write_json(p / "sequence.json", {**SEQUENCE_JSON, "version": 9}), "unknown format version"),
        (lambda p: _write_json(p / "sequence.json", SEQUENCE_JSON), "no frames"),
    ],
)
def test_cli_turns_bad_input_into_one_line_and_exit_code_1(tmp_path, capsys, setup, match):
    from reebpose import cli

    setup(tmp_path)
    assert cli.main(["check", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("reebpose check: error: ") and match in err and "Traceback" not in err
    assert err.count("\n") == 1


def test_cli_check_names_voxels_in_millimetres_and_warns_of_a_cropped_view(tmp_path, cameras, voxels, capsys):
    from reebpose import cli

    mm = Voxels(voxels.occupancy, np.asarray(voxels.origin) * 1000, voxels.spacing * 1000)
    rio.save(mm, tmp_path / "mm.npz")
    assert cli.main(["check", str(tmp_path / "mm.npz")]) == 1
    err = capsys.readouterr().err
    assert f"{tmp_path / 'mm.npz'}: the largest part of the voxels is 100 m tall" in err and "no person in metres" in err
    seq = _make_sequence(tmp_path / "seq", cameras, voxels, frames=3)
    mask = np.array(Image.open(seq / "silhouettes" / "cam0" / "000001.png")) > 0
    mask[:, 0] = True  # the person reaches the image's left edge in cam0, frame 1
    Image.fromarray(mask.astype(np.uint8) * 255).save(seq / "silhouettes" / "cam0" / "000001.png")
    assert cli.main(["check", str(seq), "--source", "silhouettes"]) == 0
    out, err = capsys.readouterr()
    assert "frame 1: warning: the silhouette of cam0 touches the image's edge" in err and "1 with warnings" in out


def test_cli_check_a_single_frame(tmp_path, voxels, capsys):
    from reebpose import cli

    rio.save(voxels, tmp_path / "v.npy")
    assert cli.main(["check", str(tmp_path / "v.npy")]) == 1
    assert "give one (--voxel-size)" in capsys.readouterr().err
    assert cli.main(["check", str(tmp_path / "v.npy"), "--voxel-size", "0.05"]) == 0
    assert f"ok: {voxels.count} voxels of 0.05 m" in capsys.readouterr().out


_READERS_FOR_BYTES = {
    "v.npz": rio.read_npz, "v.npy": lambda p: rio.read_npy(p, 0.1), "v.binvox": rio.read_binvox,
    "m.ply": rio.read_mesh, "m.obj": rio.read_mesh, "m.off": rio.read_mesh, "m.stl": rio.read_mesh,
    "s.png": lambda p: rio.read_mask(p, 4, 3), "cameras.json": rio.read_cameras, "sequence.json": rio.read_sequence_info,
    "ground_truth.json": rio.read_ground_truth, "poses.json": rio.read_poses_json, "poses.csv": rio.read_poses_csv,
    "000001.json": rio.poses.read_frame_result,
}


@pytest.mark.parametrize("name", sorted(_READERS_FOR_BYTES))
def test_any_bytes_give_a_result_or_a_reebpose_error(tmp_path, name):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    path = tmp_path / name
    header = {"v.npz": b"PK\x03\x04", "v.npy": b"\x93NUMPY\x01\x00", "v.binvox": b"#binvox 1\ndim 2 2 2\ndata\n",
              "m.ply": b"ply\nformat binary_little_endian 1.0\n", "s.png": b"\x89PNG\r\n\x1a\n",
              "poses.csv": ",".join(rio.poses.CSV_COLUMNS).encode() + b"\n"}.get(name, b"")

    @settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.binary(max_size=200))
    def check(data):
        path.write_bytes(header + data)
        try:
            _READERS_FOR_BYTES[name](path)
        except ReebposeError as exc:
            assert str(exc).startswith(str(path))

    check()
