"""Fuzzing every reader: any input gives a result or a ReebposeError naming the file.

Seeds are VALID files written by the project's own writers; hypothesis then mutates them
structurally (truncations, bit flips, inserted/deleted/overwritten bytes; npz members of a
wrong dtype or shape; JSON values of the wrong type), besides plain random bytes. A reader
may return a result or raise ``ReebposeError`` whose message names the file; anything else
(another exception, a hang past ``HANG_SECONDS``) fails. Budget: ``EXAMPLES`` per reader
and strategy, the file runs in well under a minute.
"""

from __future__ import annotations

import json
import os
import signal
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import reebpose.io as rio
from reebpose.body import default_body, read_body, write_body
from reebpose.core import Camera, Cameras, FrameResult, GroundTruth, Mesh, Pose, SequenceInfo, Voxels
from reebpose.errors import ReebposeError
from reebpose.io.bvh import forward_kinematics, read_bvh
from reebpose.io.calib_colmap import read_colmap, write_colmap
from reebpose.io.calib_opencv import read_opencv, write_opencv
from reebpose.io.calib_projection import read_projections, write_projections
from reebpose.viz.scene import read_scene_frame, write_scene_frame

EXAMPLES = int(os.environ.get("REEBPOSE_FUZZ_EXAMPLES", "12"))  # per reader and strategy; raise it for a longer hunt
HANG_SECONDS = 10
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
0 90 0 0 0 0 10 0 0
1 90 0 5 0 0 20 0 0
"""


def _camera(name: str) -> Camera:
    K = np.array([[50.0, 0, 3.5], [0, 50.0, 2.5], [0, 0, 1]])
    return Camera(name, 8, 6, K, np.eye(3), np.array([0.0, 0.0, 3.0]))


def _seeds(d: Path) -> dict[str, tuple[list[Path], callable]]:
    """name -> (the files, a reader of them) for every reader, written by the project's writers."""
    occ = np.zeros((3, 4, 5), bool)
    occ[1, 1:3, 1:4] = True
    vox = Voxels(occ, np.zeros(3), 0.1)
    mesh = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]), np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    cams = Cameras((_camera("a"), _camera("b")))
    pose = Pose(np.arange(45, dtype=float).reshape(15, 3) / 45)
    results = [FrameResult(0, "ok", pose), FrameResult(1, "failed", error="x")]
    rio.save(vox, d / "v.npz")
    np.save(d / "v.npy", occ)
    rio.voxels.write_binvox(vox, d / "v.binvox")
    for suffix in ("ply", "obj", "off", "stl"):
        rio.meshes.write_mesh(mesh, d / f"m.{suffix}")
    rio.images.write_mask(occ[1], d / "s.png")
    rio.cameras.write_cameras(cams, d / "cameras.json")
    rio.sequence.write_sequence_info(SequenceInfo(frames=2, voxel_size=0.1, bounds=np.array([[0, 0, 0], [1, 1, 1.0]])), d / "sequence.json")
    rio.ground_truth.write_ground_truth(GroundTruth(np.zeros((2, 15, 3))), d / "ground_truth.json")
    rio.poses.write_poses_json(results, d / "poses.json", 30.0)
    rio.poses.write_poses_csv(results, d / "poses.csv")
    (d / "m.bvh").write_text(BVH)
    colmap = write_colmap(cams, d / "colmap")
    opencv = write_opencv(cams, d / "intri.yml", d / "extri.yml")
    proj = write_projections(cams, d / "proj")
    scene = write_scene_frame(d, 0, vox, mesh, None, pose)
    write_body(default_body(1.7), d / "body.json")
    size = {"a": (8, 6), "b": (8, 6)}
    return {
        "npz": ([d / "v.npz"], rio.voxels.read_npz),
        "npy": ([d / "v.npy"], lambda p: rio.voxels.read_npy(p, 0.1)),
        "binvox": ([d / "v.binvox"], rio.voxels.read_binvox),
        **{s: ([d / f"m.{s}"], rio.meshes.read_mesh) for s in ("ply", "obj", "off", "stl")},
        "png": ([d / "s.png"], lambda p: rio.images.read_mask(p, 5, 4)),
        "cameras": ([d / "cameras.json"], rio.cameras.read_cameras),
        "sequence": ([d / "sequence.json"], rio.sequence.read_sequence_info),
        "ground_truth": ([d / "ground_truth.json"], rio.ground_truth.read_ground_truth),
        "poses_json": ([d / "poses.json"], rio.poses.read_poses_json),
        "poses_csv": ([d / "poses.csv"], rio.poses.read_poses_csv),
        "bvh": ([d / "m.bvh"], _read_and_pose_bvh),
        "colmap": (list(colmap), read_colmap),
        "opencv": (list(opencv), lambda a, b: read_opencv(a, b, size)),
        "projection": (list(proj), lambda *ps: read_projections(list(ps), size)),
        "scene": ([scene], read_scene_frame),
        "body": ([d / "body.json"], read_body),
    }


def _read_and_pose_bvh(path):
    motion = read_bvh(path)
    return forward_kinematics(motion, slice(0, 1)) if motion.frames else motion


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    d = tmp_path_factory.mktemp("seeds")
    return {k: (files, reader, [f.read_bytes() for f in files]) for k, (files, reader) in _seeds(d).items()}


def _alarm(signum, frame):
    raise TimeoutError(f"a reader took more than {HANG_SECONDS} s")


def _read_expecting(reader, files, target: Path):
    """Run the reader; only a result or a ReebposeError naming ``target`` may come out."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_SECONDS)
    try:
        reader(*files)
    except ReebposeError as exc:
        assert str(target) in str(exc) or target.name in str(exc), f"the error does not name {target}: {exc}"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


mutation = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0, 1), st.just(0)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 7)),
    st.tuples(st.just("insert"), st.floats(0, 1), st.integers(0, 255)),
    st.tuples(st.just("delete"), st.floats(0, 1), st.integers(1, 16)),
    st.tuples(st.just("overwrite"), st.floats(0, 1), st.integers(0, 255)),
)


def mutate(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for op, where, arg in ops:
        i = min(int(where * len(b)), max(len(b) - 1, 0))
        if op == "truncate":
            del b[i:]
        elif not b:
            b.append(arg % 256)
        elif op == "flip":
            b[i] ^= 1 << arg
        elif op == "insert":
            b.insert(i, arg)
        elif op == "delete":
            del b[i : i + arg]
        else:
            b[i : i + 4] = bytes([arg] * 4)
    return bytes(b)


NAMES = ["npz", "npy", "binvox", "ply", "obj", "off", "stl", "png", "cameras", "sequence", "ground_truth",
         "poses_json", "poses_csv", "bvh", "colmap", "opencv", "projection", "scene", "body"]


def test_the_seeds_are_valid(seeds):
    for name in NAMES:
        files, reader, _ = seeds[name]
        reader(*files)  # a fuzz test of a reader that rejects its own writer's file tests nothing


@pytest.mark.parametrize("name", NAMES)
def test_mutated_valid_files(seeds, name, tmp_path):
    files, reader, originals = seeds[name]

    @FUZZ
    @given(st.integers(0, len(files) - 1), st.lists(mutation, min_size=1, max_size=4))
    def check(k, ops):
        copies = [tmp_path / f.name for f in files]
        for c, data in zip(copies, originals):
            c.write_bytes(data)
        copies[k].write_bytes(mutate(originals[k], ops))
        _read_expecting(reader, copies, copies[k])

    check()


@pytest.mark.parametrize("name", ["npz", "npy", "binvox", "ply", "png", "cameras", "bvh", "colmap", "scene"])
def test_random_bytes(seeds, name, tmp_path):
    files, reader, originals = seeds[name]

    @FUZZ
    @given(st.binary(max_size=300))
    def check(data):
        copies = [tmp_path / f.name for f in files]
        for c, orig in zip(copies, originals):
            c.write_bytes(orig)
        copies[0].write_bytes(originals[0][:16] + data)  # keep the magic, so the parser gets past it
        _read_expecting(reader, copies, copies[0])

    check()


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=8,
)


def _paths(value, prefix=()):
    """Every path (tuple of keys / indices) into a JSON value."""
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value[:6]):
            yield from _paths(v, prefix + (i,))


def _replaced(value, path, new):
    if not path:
        return new
    out = dict(value) if isinstance(value, dict) else list(value)
    out[path[0]] = _replaced(value[path[0]], path[1:], new)
    return out


@pytest.mark.parametrize("name", ["cameras", "sequence", "ground_truth", "poses_json", "scene", "body"])
def test_json_with_wrong_types(seeds, name, tmp_path):
    files, reader, originals = seeds[name]
    doc = json.loads(originals[0])
    paths = list(_paths(doc))

    @FUZZ
    @given(st.sampled_from(paths), json_values)
    def check(path, new):
        target = tmp_path / files[0].name
        target.write_text(json.dumps(_replaced(doc, path, new)))
        _read_expecting(reader, [target], target)

    check()


npz_members = hnp.arrays(
    dtype=st.sampled_from([np.bool_, np.uint8, np.int64, np.float32, np.float64, np.complex64]),
    shape=hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=3),
)


def test_npz_members_of_wrong_dtype_or_shape(seeds, tmp_path):
    files, reader, originals = seeds["npz"]
    with np.load(files[0]) as z:
        members = {k: z[k] for k in z.files}
    keys = sorted(members)

    @FUZZ
    @given(st.sampled_from(keys + ["?drop"]), st.sampled_from(keys), npz_members, st.booleans())
    def check(key, dropped, value, pickled):
        data = dict(members)
        if key == "?drop":
            data.pop(dropped)
        else:
            data[key] = value.astype(object) if pickled else value
        target = tmp_path / "v.npz"
        np.savez(target, **data)
        _read_expecting(reader, [target], target)

    check()


def test_a_zip_that_is_not_an_npz_names_the_file(tmp_path):
    target = tmp_path / "v.npz"
    with zipfile.ZipFile(target, "w") as z:
        z.writestr("occupancy.npy", b"not an array")
    with pytest.raises(ReebposeError, match=str(target)):
        rio.voxels.read_npz(target)
