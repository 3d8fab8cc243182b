from pathlib import Path

import numpy as np
import pytest
import trimesh

from reebpose.core import Grid, Mesh
from reebpose.errors import InputError
from reebpose.voxelize import mesh_grid, voxelize_mesh


def _mesh(tm: trimesh.Trimesh) -> Mesh:
    return Mesh(tm.vertices, tm.faces)


@pytest.fixture
def unit_cube() -> Mesh:
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.apply_translation((0.5, 0.5, 0.5))
    return _mesh(box)


def test_cube_fills_exactly_the_centres_inside(unit_cube):
    # centres at 0.05 + 0.1 k: 10 per axis inside; columns with i == j run through the
    # diagonal edge shared by the two triangles of the top and bottom faces
    grid = Grid(origin=(-0.05, -0.05, -0.05), spacing=0.1, shape=(12, 12, 12))
    vox = voxelize_mesh(unit_cube, 0.1, grid)
    expected = np.zeros((12, 12, 12), bool)
    expected[1:11, 1:11, 1:11] = True
    np.testing.assert_array_equal(vox.occupancy, expected)
    assert vox.volume == pytest.approx(1.0)


def test_rays_through_edges_and_corners_count_once(unit_cube):
    # default grid: centres on multiples of 0.1, so rays run exactly along the cube's
    # vertical edges, through its corners and along face diagonals; the perturbation
    # rule must still give 10 voxels per axis (a half-open cube), never a hole or a streak
    vox = voxelize_mesh(unit_cube, 0.1)
    assert vox.count == 1000
    per_column = vox.occupancy.sum(axis=2)
    assert set(np.unique(per_column)) == {0, 10}


def test_default_grid_has_an_empty_margin_and_lattice_origin(unit_cube):
    grid = mesh_grid(unit_cube, 0.1)
    np.testing.assert_allclose(grid.origin, [-0.1, -0.1, -0.1])
    assert grid.shape == (13, 13, 13)
    occ = voxelize_mesh(unit_cube, 0.1).occupancy
    assert not occ[0].any() and not occ[-1].any() and not occ[:, :, 0].any() and not occ[:, :, -1].any()


def test_sphere_volume_and_inside_test():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.3)
    sphere.apply_translation((0.123, -0.456, 1.0))
    vox = voxelize_mesh(_mesh(sphere), 0.01)
    assert vox.volume == pytest.approx(sphere.volume, rel=0.01)
    r = np.linalg.norm(vox.points - (0.123, -0.456, 1.0), axis=1)
    assert r.max() < 0.3 + 1e-9
    inner = np.linalg.norm(vox.grid.centres() - (0.123, -0.456, 1.0), axis=-1) < 0.29  # inside the inscribed polytope
    assert vox.occupancy[inner].all()


def test_rotated_box_volume_and_winding_does_not_matter():
    box = trimesh.creation.box(extents=(0.8, 0.5, 0.3))
    box.apply_transform(trimesh.transformations.random_rotation_matrix(np.random.default_rng(0).random(3)))
    vox = voxelize_mesh(_mesh(box), 0.01)
    assert vox.volume == pytest.approx(0.8 * 0.5 * 0.3, rel=0.01)
    flipped = voxelize_mesh(Mesh(box.vertices, box.faces[:, ::-1]), 0.01)
    np.testing.assert_array_equal(flipped.occupancy, vox.occupancy)


def test_torus_keeps_its_hole():
    torus = trimesh.creation.torus(major_radius=0.4, minor_radius=0.1, major_sections=64, minor_sections=32)
    vox = voxelize_mesh(_mesh(torus), 0.01)
    assert vox.volume == pytest.approx(torus.volume, rel=0.02)
    centre = np.round(-vox.origin / vox.spacing).astype(int)
    assert not vox.occupancy[tuple(centre)]


def test_mesh_without_triangles_is_an_input_error():
    with pytest.raises(InputError, match="without triangles"):
        voxelize_mesh(Mesh(np.zeros((3, 3)), np.zeros((0, 3), int)), 0.01)


def test_bad_voxel_size_is_an_input_error(unit_cube):
    with pytest.raises(InputError, match="voxel size must be a positive number"):
        voxelize_mesh(unit_cube, 0.0)


def test_small_chunks_give_the_same_grid(monkeypatch, unit_cube):
    import reebpose.voxelize as vz

    sphere = _mesh(trimesh.creation.icosphere(subdivisions=3, radius=0.2))
    whole = voxelize_mesh(sphere, 0.01)
    monkeypatch.setattr(vz, "_PAIRS_PER_CHUNK", 7)
    np.testing.assert_array_equal(voxelize_mesh(sphere, 0.01).occupancy, whole.occupancy)


def test_boundary_edges_count_the_holes(unit_cube):
    assert unit_cube.boundary_edges == 0
    assert Mesh(unit_cube.vertices, unit_cube.faces[1:]).boundary_edges == 3  # one triangle gone: its 3 edges open


@pytest.mark.parametrize("shape", ["sphere", "torus", "rotated box"])
def test_the_three_axis_vote_gives_a_closed_mesh_its_own_voxels(shape):
    tm = {"sphere": lambda: trimesh.creation.icosphere(subdivisions=4, radius=0.3),
          "torus": lambda: trimesh.creation.torus(major_radius=0.4, minor_radius=0.1, major_sections=48,
                                                  minor_sections=24).apply_translation((0.0013, 0.0021, 0.0037)),  # off the centres
          "rotated box": lambda: trimesh.creation.box(extents=(0.8, 0.5, 0.3)).apply_transform(
              trimesh.transformations.random_rotation_matrix(np.random.default_rng(0).random(3)))}[shape]()
    mesh = _mesh(tm)
    z = voxelize_mesh(mesh, 0.01)  # closed: z rays alone
    np.testing.assert_array_equal(voxelize_mesh(mesh, 0.01, z.grid, vote=True).occupancy, z.occupancy)


def test_a_hole_in_the_top_face_leaves_no_streak(unit_cube):
    grid = Grid(origin=(-0.05, -0.05, -0.05), spacing=0.1, shape=(12, 12, 15))
    top = int(np.flatnonzero(unit_cube.vertices[unit_cube.faces].min(axis=1)[:, 2] > 0.99)[0])  # a triangle of the top face
    holed = Mesh(unit_cube.vertices, np.delete(unit_cube.faces, top, axis=0))
    closed = voxelize_mesh(unit_cube, 0.1, grid).occupancy
    z_only = voxelize_mesh(holed, 0.1, grid, vote=False).occupancy
    streak = z_only & ~closed  # the columns through the hole: every centre above the cube taken for inside
    assert streak.sum() >= 3 * 4 and not streak[:, :, :11].any() and not (closed & ~z_only).any()
    np.testing.assert_array_equal(voxelize_mesh(holed, 0.1, grid).occupancy, closed)  # open: voted, exact again


@pytest.mark.parametrize("frame", [0, 60])
def test_a_body_scan_with_holes_keeps_its_voxels(frame):
    """A scanner's open mesh: the bundled routine's body surface (anny) with ten 8 cm holes cut out of it."""
    from reebpose.io.sequence import SequenceDir
    from reebpose.surface import extract_surface

    vox = SequenceDir(Path(__file__).resolve().parents[1] / "src" / "reebpose" / "data" / "sample").frame(frame).voxels
    body = extract_surface(vox)
    centres = body.vertices[body.faces].mean(axis=1)
    keep = np.ones(len(body.faces), bool)
    for f in np.random.default_rng(frame).choice(len(body.faces), 10, replace=False):
        keep &= np.linalg.norm(centres - centres[f], axis=1) > 0.04
    holed = Mesh(body.vertices, body.faces[keep])
    whole = voxelize_mesh(body, 0.01, vox.grid).occupancy

    def iou(occ):
        return np.sum(occ & whole) / np.sum(occ | whole)

    # measured on this grid: z rays alone 0.85 / 0.92 with 5748 / 4576 voxels out in the air (streaks from the
    # holes), the vote 0.996 / 0.995 with 64 / 40
    z_only, voted = (voxelize_mesh(holed, 0.01, vox.grid, vote=v).occupancy for v in (False, None))
    assert iou(z_only) < 0.93 and (z_only & ~whole).sum() > 4000
    assert iou(voted) > 0.99 and (voted & ~whole).sum() < 200


def test_a_mesh_in_millimetres_is_refused_before_any_grid_is_made(tmp_path):
    """A scanner's mesh in mm voxelised at 1 cm would ask for a grid of 1e14 voxels: the error says why."""
    from reebpose.io.meshes import read_mesh_voxels

    body = trimesh.creation.capsule(height=1.5, radius=0.15)
    body.apply_translation([0, 0, 0.9])
    body.apply_scale(1000.0)
    body.export(tmp_path / "scan.ply")
    with pytest.raises(InputError, match=r"scan.ply: a voxel grid of .* spans 300 x 300 x 1800 m.*millimetres"):
        read_mesh_voxels(tmp_path / "scan.ply", 0.01)
    with pytest.raises(InputError, match="world units are metres"):  # a sequence's bounds in mm likewise
        Grid.from_bounds(np.array([[-1500.0, -1500, 0], [1500, 1500, 2200]]), 0.01)
    assert Grid.from_bounds(np.array([[-1.5, -1.5, 0], [1.5, 1.5, 2.2]]), 0.002).shape == (1500, 1500, 1100)  # 2 mm: fine
