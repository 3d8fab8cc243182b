import numpy as np
import pytest

from reebpose import studio
from reebpose.core import Camera, Cameras
from reebpose.errors import FormatError
from reebpose.io.calib_colmap import read_colmap, write_colmap
from reebpose.io.calib_opencv import read_opencv, write_opencv
from reebpose.io.calib_projection import decompose_projection, read_projections, write_projections

LENS = np.array([-0.21, 0.06, 0.0011, -0.0007, 0.012])


def _studio(distorted: bool, skew: float = 0.0) -> Cameras:
    cams = []
    for i, c in enumerate(studio.ring_cameras(4, width=640, height=480, jitter=0.05, seed=3)):
        K = c.K.copy()
        K[0, 1], K[1, 1] = skew, K[1, 1] * 1.01  # non-square pixels
        dist = LENS * (1 + 0.1 * i) if distorted and i != 2 else None  # camera 2 stays a pinhole
        cams.append(Camera(c.name, c.width, c.height, K, c.R, c.t, dist))
    return Cameras(tuple(cams))


def _test_points(n: int = 200) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.9], (n, 3))


def _assert_same_projection(a: Cameras, b: Cameras, tol_px: float = 0.1) -> None:
    assert a.names == b.names
    pts = _test_points()
    for ca, cb in zip(a, b):
        assert (ca.width, ca.height) == (cb.width, cb.height)
        (ua, fa), (ub, fb) = ca.project(pts), cb.project(pts)
        assert fa.all() and fb.all()
        assert np.abs(ua - ub).max() < tol_px, ca.name


def test_opencv_yaml_round_trip(tmp_path):
    cams = _studio(distorted=True, skew=0.3)
    write_opencv(cams, tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert (tmp_path / "intri.yml").read_text().startswith("%YAML:1.0\n---\nnames:\n")
    back = read_opencv(tmp_path / "intri.yml", tmp_path / "extri.yml")
    _assert_same_projection(cams, back)
    assert back[2].dist is not None and not np.any(back[2].dist)  # a pinhole is written with zero distortion


def test_opencv_yaml_as_written_by_filestorage_with_rvec_only(tmp_path):
    # Layout and number format of cv2.FileStorage (OpenCV 4), a Rodrigues R and no image size.
    (tmp_path / "intri.yml").write_text(
        '%YAML:1.0\n---\nnames:\n   - "01"\nK_01: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n'
        "   data: [ 1.0000000000000000e+03, 0., 6.3950000000000000e+02, 0.,\n"
        "       1.0000000000000000e+03, 3.5950000000000000e+02, 0., 0., 1. ]\n"
        "dist_01: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -2.0e-01, 5.0e-02, 0., 0., 0. ]\n"
    )
    (tmp_path / "extri.yml").write_text(
        '%YAML:1.0\n---\nnames:\n   - "01"\nR_01: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n'
        "   data: [ 1.5707963267948966, 0., 0. ]\nT_01: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n"
        "   data: [ 0., -0.9, 3.5 ]\n"
    )
    with pytest.raises(FormatError, match="no image size for camera '01'"):
        read_opencv(tmp_path / "intri.yml", tmp_path / "extri.yml")
    cam = read_opencv(tmp_path / "intri.yml", tmp_path / "extri.yml", size=(1280, 720))["01"]
    np.testing.assert_allclose(cam.R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)  # 90 degrees about x
    uv, front = cam.project(np.array([[0.0, 1.5, -0.9]]))  # on the optical axis, 5 m away
    assert front.all()
    np.testing.assert_allclose(uv, [[639.5, 359.5]], atol=1e-9)
    assert (cam.width, cam.height) == (1280, 720) and cam.dist[0] == -0.2


def test_projection_matrices_round_trip(tmp_path):
    cams = _studio(distorted=False, skew=0.4)
    write_projections(cams, tmp_path)
    back = read_projections(tmp_path, size=(640, 480))
    _assert_same_projection(cams, back)
    for a, b in zip(cams, back):
        np.testing.assert_allclose(b.K, a.K, atol=1e-6)
        np.testing.assert_allclose(b.R, a.R, atol=1e-9)


def test_projection_matrix_of_any_scale_and_sign_decomposes():
    cam = _studio(distorted=False)[1]
    P = cam.K @ np.column_stack([cam.R, cam.t])
    for scale in (1.0, -3.7, 1e-3):
        K, R, t = decompose_projection(scale * P)
        np.testing.assert_allclose(K, cam.K, atol=1e-8)
        np.testing.assert_allclose(R, cam.R, atol=1e-10)
        np.testing.assert_allclose(t, cam.t, atol=1e-10)


def test_projection_matrices_cannot_hold_distortion(tmp_path):
    with pytest.raises(FormatError, match="has lens distortion"):
        write_projections(_studio(distorted=True), tmp_path)


def test_colmap_round_trip(tmp_path):
    cams = _studio(distorted=True)
    write_colmap(cams, tmp_path)
    _assert_same_projection(cams, read_colmap(tmp_path / "cameras.txt", tmp_path / "images.txt"))


def test_colmap_pixel_centres_are_half_a_pixel_off(tmp_path):
    (tmp_path / "cameras.txt").write_text("# comment\n1 SIMPLE_RADIAL 640 480 500.0 320.0 240.0 -0.1\n")
    (tmp_path / "images.txt").write_text("# comment\n7 1 0 0 0 0 0 2 1 cams/left/000000.jpg\n100.0 20.0 -1\n")
    cam = read_colmap(tmp_path, tmp_path)["left"]
    np.testing.assert_allclose(cam.K, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    np.testing.assert_allclose(cam.dist, [-0.1, 0, 0, 0, 0])


@pytest.mark.parametrize("line, match", [
    ("1 OPENCV_FISHEYE 640 480 1 2 3 4 5 6 7 8", "MODEL one of"),
    ("1 PINHOLE 640 480 500 500 320", "a PINHOLE camera has 4 parameters, got 3"),
    ("1 FULL_OPENCV 640 480 5 5 3 2 0 0 0 0 0 0.1 0 0", "rational terms"),
])
def test_colmap_rejects_models_it_cannot_represent(tmp_path, line, match):
    (tmp_path / "cameras.txt").write_text(line + "\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 2 1 a.png\n\n")
    with pytest.raises(FormatError, match=match):
        read_colmap(tmp_path, tmp_path)


def test_colmap_bad_intrinsics_name_both_files(tmp_path):
    # fx = 0 is read from cameras.txt but only fails when the camera is made from an images.txt line
    (tmp_path / "cameras.txt").write_text("1 PINHOLE 640 480 0 500 320 240\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 2 1 a.png\n\n")
    with pytest.raises(FormatError, match="fx, fy > 0") as info:
        read_colmap(tmp_path, tmp_path)
    assert str(tmp_path / "cameras.txt") in str(info.value) and "images.txt: line 1" in str(info.value)


# --- the calibration check -------------------------------------------------------------

@pytest.fixture(scope="module")
def rig_and_frames():
    from reebpose.core import Grid

    rig = studio.ring_cameras(8, width=320, height=240, focal=280.0)
    frames = [[studio.render_capsules(c, studio.capsule_person(arm_raise=a, stride=s)) for c in rig]
              for a, s in ((0.4, 0.15), (1.0, 0.3))]
    return rig, frames, Grid.from_bounds(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]), 0.01)


def _turned(cams: Cameras, index: int, axis, degrees: float = 2.0) -> Cameras:
    """The rig with camera ``index`` turned about its own centre (a calibration that is off by ``degrees``)."""
    from scipy.spatial.transform import Rotation

    out = list(cams)
    c = out[index]
    dR = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float) / np.linalg.norm(axis)).as_matrix()
    out[index] = Camera(c.name, c.width, c.height, c.K, dR @ c.R, dR @ c.t, c.dist)
    return Cameras(tuple(out))


def test_calibration_check_finds_a_true_rig_consistent(rig_and_frames):
    from reebpose.calibcheck import check_calibration

    rig, frames, grid = rig_and_frames
    report = check_calibration(rig, frames, grid)
    assert report.suspect is None and report.explained.min() > 0.98  # measured 0.994


@pytest.mark.parametrize("index, axis", [(3, [0, 1, 0]), (5, [1, 0, 0]), (0, [0.3, 0.5, 0.8]), (6, [0, 0, 1])])
def test_calibration_check_names_a_camera_turned_by_two_degrees(rig_and_frames, index, axis):
    from reebpose.calibcheck import check_calibration

    rig, frames, grid = rig_and_frames
    report = check_calibration(_turned(rig, index, axis), frames, grid)
    assert report.suspect == f"cam{index}", report.table()


def test_cli_imports_a_calibration_and_checks_a_sequence(tmp_path, rig_and_frames, capsys):
    from reebpose import cli
    from reebpose.core import SequenceInfo
    from reebpose.io.cameras import read_cameras, write_cameras
    from reebpose.io.sequence import write_frame_silhouettes, write_sequence_info

    rig, frames, _ = rig_and_frames
    write_opencv(_turned(rig, 2, [0, 1, 0]), tmp_path / "intri.yml", tmp_path / "extri.yml")
    seq = tmp_path / "seq"
    out = seq / "cameras.json"
    assert cli.main(["calibration", "import", "opencv", str(tmp_path / "intri.yml"), str(tmp_path / "extri.yml"),
                     "-o", str(out)]) == 0
    _assert_same_projection(read_cameras(out), _turned(rig, 2, [0, 1, 0]))
    write_sequence_info(SequenceInfo(frames=2, voxel_size=0.01, bounds=np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]])), seq)
    for i, masks in enumerate(frames):
        write_frame_silhouettes(seq, i, rig, masks)
    assert cli.main(["calibration", "check", str(seq)]) == 3
    assert "camera 'cam2' looks miscalibrated" in capsys.readouterr().out
    write_cameras(rig, out)
    assert cli.main(["calibration", "check", str(seq)]) == 0
    assert cli.main(["calibration", "import", "projection", str(tmp_path), "-o", str(out)]) == 1
    assert "give --size" in capsys.readouterr().err


# --- the camera layout: lines of sight ---------------------------------------------------

def _pick(cams: Cameras, indices) -> Cameras:
    return Cameras(tuple(cams[i] for i in indices))


def test_opposite_cameras_share_a_line_of_sight_and_a_gap_is_warned_of():
    from reebpose.calibcheck import layout_message, sight_lines, widest_gap

    ring = studio.ring_cameras(8, radius=4.7, elevation=2.0, target=(0.0, 0.0, 1.0))  # cameras 45 deg apart, 2 m up
    middle = np.array([0.0, 0.0, 1.0])
    lines = sight_lines(ring, middle)
    assert [line.cameras for line in lines] == [("cam0", "cam4"), ("cam1", "cam5"), ("cam2", "cam6"), ("cam3", "cam7")]
    assert widest_gap(lines) == pytest.approx(45.0, abs=0.01)
    assert "Warning" not in layout_message(lines)
    spread = sight_lines(_pick(ring, [0, 2, 4, 6]), middle, up=np.array([0.0, 0.0, 1.0]))  # 4 round the ring: 2 lines
    assert [line.cameras for line in spread] == [("cam0", "cam4"), ("cam2", "cam6")]
    assert widest_gap(spread) == pytest.approx(90.0, abs=0.01)
    message = layout_message(spread)
    assert message.startswith("4 cameras on 2 distinct lines of sight") and "cam0 + cam4, cam2 + cam6" in message
    assert "widest gap between lines 90 deg. Warning" in message
    arc = sight_lines(_pick(ring, [0, 1, 2, 3]), middle)  # 4 adjacent over 135 deg: 4 lines 45 deg apart
    assert len(arc) == 4 and widest_gap(arc) == pytest.approx(45.0, abs=0.01) and "Warning" not in layout_message(arc)
    assert widest_gap(sight_lines(_pick(ring, [0, 1, 3, 5]), middle)) == pytest.approx(90.0, abs=0.01)  # no 90 deg view


def test_a_camera_looking_down_on_the_person_is_a_line_of_its_own():
    from reebpose.calibcheck import sight_lines, widest_gap

    ring = list(studio.ring_cameras(2, radius=4.0, elevation=1.5, target=(0.0, 0.0, 1.0)))  # two facing each other
    above = studio.look_at("top", (0.3, 0.0, 5.0), (0.0, 0.0, 1.0), 640, 480, 560.0, up=(1.0, 0.0, 0.0))
    lines = sight_lines(Cameras(tuple(ring + [above])), np.array([0.0, 0.0, 1.0]), up=np.array([0.0, 0.0, 1.0]))
    assert [line.cameras for line in lines] == [("cam0", "cam1"), ("top",)]
    assert lines[1].azimuth_deg is None and widest_gap(lines) == 180.0  # one line round the person: nothing across it


def test_cli_check_and_calibration_check_say_the_camera_layout(tmp_path, rig_and_frames, capsys):
    from reebpose import cli
    from reebpose.core import SequenceInfo
    from reebpose.io.cameras import write_cameras
    from reebpose.io.sequence import write_frame_silhouettes, write_sequence_info

    rig, frames, _ = rig_and_frames
    keep = [0, 2, 4, 6]
    seq = tmp_path / "seq"
    write_sequence_info(SequenceInfo(frames=1, voxel_size=0.02, bounds=np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]), up="z"), seq)
    write_cameras(_pick(rig, keep), seq / "cameras.json")
    write_frame_silhouettes(seq, 0, _pick(rig, keep), [frames[0][i] for i in keep])
    assert cli.main(["check", str(seq)]) == 0
    out = capsys.readouterr().out
    assert "4 cameras on 2 distinct lines of sight" in out and "cam0 + cam4, cam2 + cam6" in out and "Warning" in out
    cli.main(["calibration", "check", str(seq)])
    assert "4 cameras on 2 distinct lines of sight" in capsys.readouterr().out
    from reebpose.jobs import layout_note  # `reebpose estimate` notes the gap too, and only a gap

    assert layout_note(str(seq)).startswith("4 cameras on 2 distinct lines") and "Warning" in layout_note(str(seq))
    ring = tmp_path / "ring"
    write_sequence_info(SequenceInfo(frames=1, voxel_size=0.02, bounds=np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]), up="z"), ring)
    write_cameras(rig, ring / "cameras.json")
    write_frame_silhouettes(ring, 0, rig, frames[0])
    assert layout_note(str(ring)) == ""  # the whole ring: 4 lines 45 deg apart
