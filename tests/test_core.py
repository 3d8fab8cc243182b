import numpy as np
import pytest

from reebpose import Camera, Cameras, FormatError, Grid, Mesh, Voxels
from reebpose.core import distort


def test_voxels_points_are_world_centres():
    occ = np.zeros((3, 4, 5), bool)
    occ[1, 2, 3] = True
    vox = Voxels(occ, origin=[1.0, 2.0, 3.0], spacing=0.5)
    np.testing.assert_allclose(vox.points, [[1.5, 3.0, 4.5]])
    assert vox.count == 1 and vox.volume == pytest.approx(0.125)


@pytest.mark.parametrize(
    "occ, origin, spacing, match",
    [
        (np.zeros((3, 3), bool), [0, 0, 0], 1.0, "must be a 3-D bool array"),
        (np.zeros((3, 3, 3), np.uint8), [0, 0, 0], 1.0, "must be a 3-D bool array"),
        (np.zeros((3, 3, 3), bool), [0, 0], 1.0, "'origin' must have shape"),
        (np.zeros((3, 3, 3), bool), [0, np.nan, 0], 1.0, "'origin' must be finite"),
        (np.zeros((3, 3, 3), bool), [0, 0, 0], 0.0, "'spacing' must be a positive"),
        (np.zeros((3, 3, 3), bool), [0, 0, 0], -1.0, "'spacing' must be a positive"),
    ],
)
def test_voxels_reject_bad_input(occ, origin, spacing, match):
    with pytest.raises(FormatError, match=match):
        Voxels(occ, origin, spacing)


def _camera(**kw):
    base = dict(name="c", width=640, height=480, K=[[500, 0, 320], [0, 500, 240], [0, 0, 1]], R=np.eye(3), t=[0, 0, 2])
    base.update(kw)
    return Camera(**base)


def test_camera_projects_the_optical_axis_to_the_principal_point():
    uv, front = _camera().project(np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.0]]))
    np.testing.assert_allclose(uv, [[320, 240], [370, 215]])
    assert front.all()


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(K=np.eye(2)), "'K' must have shape"),
        (dict(R=np.diag([1, 1, -1.0])), "'R' must be a rotation"),
        (dict(R=2 * np.eye(3)), "'R' must be a rotation"),
        (dict(t=[0, 0, np.inf]), "'t' must be finite"),
        (dict(t=[0, 0]), "'t' must have shape"),
        (dict(width=0), "'width' must be a positive integer"),
    ],
)
def test_camera_rejects_bad_calibration(kw, match):
    with pytest.raises(FormatError, match=match):
        _camera(**kw)


def test_distortion_matches_the_opencv_formula_by_hand():
    x, y = np.array([0.1]), np.array([-0.2])
    k1, k2, p1, p2, k3 = 0.1, 0.01, 0.001, 0.002, 0.0001
    r2 = 0.05
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = 0.1 * radial + 2 * p1 * 0.1 * -0.2 + p2 * (r2 + 2 * 0.01)
    yd = -0.2 * radial + p1 * (r2 + 2 * 0.04) + 2 * p2 * 0.1 * -0.2
    got = distort(x, y, np.array([k1, k2, p1, p2, k3]))
    np.testing.assert_allclose([got[0][0], got[1][0]], [xd, yd])


def test_cameras_need_unique_names():
    with pytest.raises(FormatError, match="names must be unique"):
        Cameras((_camera(), _camera()))


def test_grid_from_bounds_covers_the_volume():
    g = Grid.from_bounds(np.array([[0, 0, 0], [1.0, 2.0, 0.5]]), 0.1)
    assert g.shape == (10, 20, 5)
    np.testing.assert_allclose(g.origin, [0.05, 0.05, 0.05])


def test_mesh_vertex_areas_sum_to_the_total():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    m = Mesh(v, f)
    assert m.vertex_areas.sum() == pytest.approx(m.area)
    assert m.area == pytest.approx(1.5 + np.sqrt(3) / 2)
    assert len(m.edges) == 6


def test_world_axes_either_way():
    from reebpose.core import WORLD_AXES, SequenceInfo, axis_name, axis_vector
    from reebpose.jobs import nearest_axis

    for axis in WORLD_AXES:
        v = axis_vector(axis)
        assert np.linalg.norm(v) == 1.0 and axis_name(v) == axis and axis_name(0.9 * v + 0.1) == axis
    assert axis_vector("-y").tolist() == [0.0, -1.0, 0.0]
    with pytest.raises(FormatError, match=r"one of \['x', 'y', 'z', '-x', '-y', '-z'\], got 'up'"):
        axis_vector("up")
    tilted = np.array([0.0, -np.cos(np.radians(15)), np.sin(np.radians(15))])  # 15 deg off -y
    assert nearest_axis(tilted, 20.0) == "-y" and nearest_axis(tilted, 10.0) is None and nearest_axis(None, 20.0) is None
    assert SequenceInfo(frames=1, up="y").up_vector.tolist() == [0.0, 1.0, 0.0]
    with pytest.raises(FormatError, match="'up' must be one of"):  # sequence.json: the positive axes (formats.md)
        SequenceInfo(frames=1, up="-y")
