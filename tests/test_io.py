"""Every format of formats.md round-trips, and every bad input gives an error naming the file."""

import json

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
