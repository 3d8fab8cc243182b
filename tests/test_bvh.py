"""BVH reader, forward kinematics and resampling: the shared CMU clips and hand-made files with known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reebpose.errors import FormatError
from reebpose.io import bvh

MOCAP = Path(__file__).resolve().parents[1]
for _p in Path(__file__).resolve().parents:
    if (_p / "shared" / "data" / "mocap").is_dir():
        MOCAP = _p / "shared" / "data" / "mocap"
        break
CLIPS = {"cmu_05_06": (885, "y"), "cmu_131_03": (1102, "y"), "cmu_55_01": (1807, "z")}
needs_clips = pytest.mark.skipif(not (MOCAP / "cmu_05_06.bvh").is_file(), reason="shared CMU clips not found")

# A 3-joint chain: root at (1, 2, 3) by position channels, a child 2 units up the y axis, an End Site
# 1 unit along x. Frame 0: no rotation. Frame 1: root turned 90 deg about z (x -> y, y -> -x).
# Frame 2: the child's own position channels replace its OFFSET with (0, 0, 5).
TINY = """HIERARCHY
ROOT root
{
  OFFSET 9 9 9
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT child
  {
    OFFSET 0 2 0
    CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.5
1 2 3 0 0 0   0 2 0 0 0 0
1 2 3 90 0 0  0 2 0 0 0 0
1 2 3 0 0 0   0 0 5 0 0 0
"""


def test_tiny_file_forward_kinematics_known_positions():
    m = bvh.parse_bvh(TINY, "tiny.bvh")
    assert m.names == ("root", "child", "child_end_site")
    assert list(m.parents) == [-1, 0, 1] and list(m.end_site) == [False, False, True]
    assert m.fps == 2.0 and m.frames == 3
    pos, _ = bvh.forward_kinematics(m)
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [1, 4, 3], [2, 4, 3]], atol=1e-12)  # positions replace the root OFFSET
    np.testing.assert_allclose(pos[1], [[1, 2, 3], [-1, 2, 3], [-1, 3, 3]], atol=1e-12)  # 90 deg about z
    np.testing.assert_allclose(pos[2], [[1, 2, 3], [1, 2, 8], [2, 2, 8]], atol=1e-12)  # child OFFSET replaced


def test_rotation_channels_compose_in_the_order_listed():
    from scipy.spatial.transform import Rotation

    angles = np.array([[30.0, -50.0, 70.0]])
    for order in ("ZXY", "XYZ", "ZYX", "YXZ"):
        expected = Rotation.from_euler(order, angles[0], degrees=True).as_matrix()  # intrinsic: R = R1 R2 R3
        np.testing.assert_allclose(bvh.euler_matrices(angles, order)[0], expected, atol=1e-12)


def test_channels_on_the_joint_line_and_errors_name_the_file():
    one_line = TINY.replace("JOINT child\n  {\n    OFFSET 0 2 0\n", "JOINT child { OFFSET 0 2 0 ")
    assert bvh.parse_bvh(one_line).names == ("root", "child", "child_end_site")
    with pytest.raises(FormatError, match=r"bad\.bvh: expected 3 frames x 12 channels = 36 numbers, got 35"):
        bvh.parse_bvh(TINY.rstrip()[:-2], "bad.bvh")
    with pytest.raises(FormatError, match="unknown channels"):
        bvh.parse_bvh(TINY.replace("Zrotation Xrotation", "Zrotation Wrotation"), "bad.bvh")
    with pytest.raises(FormatError, match="no 'MOTION'"):
        bvh.parse_bvh("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\n", "bad.bvh")


def test_resample_interpolates_rotations_by_slerp():
    m = bvh.parse_bvh(TINY)
    half = bvh.resample(m, 4.0)  # 2 -> 4 fps: a frame between every pair
    assert half.frames == 5
    np.testing.assert_allclose(half.motion[[0, 2, 4]], m.motion, atol=1e-9)  # frames on the old grid: exact copies
    pos, rot = bvh.forward_kinematics(half)
    np.testing.assert_allclose(pos[1, 1], [1 - 2 * np.sin(np.pi / 4), 2 + 2 * np.cos(np.pi / 4), 3], atol=1e-9)  # 45 deg
    assert half.fps == 4.0


def test_rotation_between_takes_a_to_b_even_when_opposite():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    a[0], b[0] = [0, 0, 1], [0, 0, -2]
    R = bvh.rotation_between(a, b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, a / np.linalg.norm(a, axis=1, keepdims=True)),
                               b / np.linalg.norm(b, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@needs_clips
@pytest.mark.parametrize("clip", sorted(CLIPS))
def test_the_three_cmu_clips_parse_with_their_units_and_up_axis(clip):
    frames, up = CLIPS[clip]
    m = bvh.read_bvh(MOCAP / f"{clip}.bvh")
    assert m.frames == frames and m.fps == 120.0
    assert bvh.guess_up(m) == up
    assert bvh.guess_scale(m) == bvh.CMU_UNIT
    pos, _ = bvh.forward_kinematics(m)
    world = bvh.to_world(pos, up, bvh.CMU_UNIT)
    head = [j for j, n in enumerate(m.names) if n == "Head"][0]
    assert 1.3 < np.percentile(world[:, head, 2] - world[:, :, 2].min(axis=1), 95) < 1.9  # head above feet: z up, metres
    assert m.end_site.sum() >= 5  # head, two hands, two feet at least


@needs_clips
def test_cmu_131_03_keeps_per_joint_rotation_orders():
    m = bvh.read_bvh(MOCAP / "cmu_131_03.bvh")
    assert m.channels[m.index("LeftShoulder")] == ("Zrotation", "Xrotation", "Yrotation")
    assert m.channels[m.index("LeftCollar")] == ("Zrotation", "Yrotation", "Xrotation")


@needs_clips
def test_cmu_55_01_position_channels_replace_offsets():
    m = bvh.read_bvh(MOCAP / "cmu_55_01.bvh")
    j = m.index("Hips")
    assert len(m.channels[j]) == 6
    pos, _ = bvh.forward_kinematics(m, slice(0, 1))
    np.testing.assert_allclose(pos[0, j], m.motion[0, :3])  # not OFFSET + positions (which would double it)
    rest = bvh.rest_positions(m)
    np.testing.assert_allclose(rest[j], m.offsets[j])


@needs_clips
def test_resampling_a_clip_to_30_fps_takes_every_fourth_frame():
    m = bvh.read_bvh(MOCAP / "cmu_05_06.bvh")
    r = bvh.resample(m, 30.0)
    assert r.frames == (m.frames - 1) // 4 + 1
    np.testing.assert_array_equal(r.motion, m.motion[::4])
