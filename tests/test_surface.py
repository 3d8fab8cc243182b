"""extract_surface: marching cubes in world coordinates, the person only."""

import numpy as np
import pytest

from reebpose import shapes
from reebpose.config import SurfaceParams
from reebpose.core import Voxels
from reebpose.errors import InputError
from reebpose.surface import coarsening_factor, extract_surface

CAPSULE_VOLUME = np.pi * 0.1**2 * 1.0 + 4 / 3 * np.pi * 0.1**3  # length 1, radius 0.1
CAPSULE_AREA = 2 * np.pi * 0.1 * 1.0 + 4 * np.pi * 0.1**2


def signed_volume(mesh):
    v = mesh.vertices[mesh.faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6)


def edge_uses(mesh):
    e = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


@pytest.mark.parametrize("spacing, mesh_spacing", [(0.02, 0.02), (0.01, 0.0), (0.01, 0.02)])
def test_capsule_surface_is_closed_outward_and_measures_right(spacing, mesh_spacing):
    params = SurfaceParams(mesh_spacing=mesh_spacing, coarse_level=0.5)
    mesh = extract_surface(shapes.capsule(1.0, 0.1, spacing), params)
    assert np.all(edge_uses(mesh) == 2)  # closed, every edge between two faces
    assert signed_volume(mesh) == pytest.approx(CAPSULE_VOLUME, rel=0.04)  # > 0: faces CCW seen from outside
    assert mesh.area == pytest.approx(CAPSULE_AREA, rel=0.12)  # marching cubes' chamfered stairs add a little
    assert np.allclose(mesh.vertices.min(axis=0), [-0.6, -0.1, -0.1], atol=spacing)
    assert np.allclose(mesh.vertices.max(axis=0), [0.6, 0.1, 0.1], atol=spacing)


def test_world_coordinates_follow_origin_and_spacing():
    vox = shapes.capsule(1.0, 0.1, 0.02)
    moved = Voxels(vox.occupancy, vox.origin + [1.0, -2.0, 0.5], vox.spacing)
    a, b = extract_surface(vox), extract_surface(moved)
    assert np.allclose(b.vertices - a.vertices, [1.0, -2.0, 0.5])


def test_coarsening_keeps_the_shape_with_a_quarter_of_the_vertices():
    vox = shapes.capsule(1.0, 0.1, 0.01)
    fine = extract_surface(vox, SurfaceParams(mesh_spacing=0.0))
    coarse = extract_surface(vox, SurfaceParams(mesh_spacing=0.02, coarse_level=0.5))
    assert coarsening_factor(0.01, 0.02) == 2 and coarsening_factor(0.02, 0.02) == 1
    assert 0.15 < len(coarse.vertices) / len(fine.vertices) < 0.35
    assert signed_volume(coarse) == pytest.approx(signed_volume(fine), rel=0.03)
    assert np.allclose(coarse.vertices.mean(axis=0), fine.vertices.mean(axis=0), atol=0.005)


def test_low_coarse_level_fattens_the_shape_only_a_little():
    capsule = shapes.capsule(1.0, 0.1, 0.01)
    fine = extract_surface(capsule, SurfaceParams(mesh_spacing=0.0))
    coarse = extract_surface(capsule)  # 2 cm cells at the default level 0.25
    assert 1.0 < signed_volume(coarse) / signed_volume(fine) < 1.15  # about 4 mm all round on a 10 cm radius
    assert np.abs(coarse.vertices[:, 1:]).max() < 0.1 + 0.01


def test_specks_and_holes_do_not_change_the_person():
    vox = shapes.capsule(1.0, 0.1, 0.02)
    clean = extract_surface(vox)
    occ = np.array(vox.occupancy)
    occ[1, 1, 1] = True  # a speck of carving noise in a corner
    occ[2:4, -4:-2, 2:4] = True  # a small blob
    centre = np.array(occ.shape) // 2
    occ[centre[0] - 1:centre[0] + 2, centre[1], centre[2]] = False  # a cavity inside the body
    noisy = extract_surface(Voxels(occ, vox.origin, vox.spacing))
    assert len(noisy.vertices) == len(clean.vertices)
    assert np.allclose(noisy.vertices, clean.vertices)


def test_min_component_share_keeps_a_second_body():
    two = shapes.capsules([((0, 0, 0), (1, 0, 0)), ((0, 1, 0), (1, 1, 0))], 0.1, 0.02)
    one = extract_surface(two)
    both = extract_surface(two, SurfaceParams(min_component_share=0.5))
    assert np.ptp(one.vertices[:, 1]) < 0.25 and np.ptp(both.vertices[:, 1]) > 1.1
    assert both.area == pytest.approx(2 * one.area, rel=0.01)


def test_empty_grid_is_an_input_error():
    with pytest.raises(InputError, match="no person found"):
        extract_surface(Voxels(np.zeros((4, 4, 4), bool), np.zeros(3), 0.02))


def test_cells_coarser_than_the_voxels_by_a_fraction_are_interpolated():
    vox = shapes.capsule(1.0, 0.1, 0.02)
    fine = extract_surface(vox, SurfaceParams(mesh_spacing=0.0))
    coarse = extract_surface(vox, SurfaceParams(mesh_spacing=0.025, coarse_level=0.5))
    assert 0.5 < len(coarse.vertices) / len(fine.vertices) < 0.75  # (2 / 2.5)^2 = 0.64
    assert signed_volume(coarse) == pytest.approx(signed_volume(fine), rel=0.05)
    assert np.allclose(coarse.vertices.mean(axis=0), fine.vertices.mean(axis=0), atol=0.005)


def test_cavities_are_filled_exactly_as_scipy_fills_holes():
    from scipy import ndimage

    from reebpose.surface import fill_cavities

    shell = np.zeros((12, 12, 12), bool)
    shell[2:10, 2:10, 2:10] = True
    shell[4:8, 4:8, 4:8] = False  # a closed cavity of 64 voxels
    notch = shell.copy()
    notch[5:7, 5:7, 0:4] = False  # a tunnel from the border to the cavity: nothing to fill
    assert fill_cavities(shell).sum() == 8**3 and np.array_equal(fill_cavities(notch), notch)
    edge = np.zeros((6, 6, 6), bool)
    edge[0:3, 0:3, 0:3] = True
    edge[1, 1, 1] = False  # a cavity in a block touching the grid's corner: the border is empty space
    assert fill_cavities(edge).sum() == 27
    rng = np.random.default_rng(3)
    for density in (0.5, 0.7, 0.85):
        occ = ndimage.binary_opening(rng.random((20, 17, 23)) < density)
        assert np.array_equal(fill_cavities(occ), ndimage.binary_fill_holes(occ))


@pytest.mark.parametrize("factor", [2, 3, 7])
def test_block_mean_is_each_blocks_share_of_occupied_voxels(factor):
    from reebpose.surface import _block_mean

    rng = np.random.default_rng(factor)
    occ = rng.random((23, 15, 31)) < 0.6
    occ[:factor, :factor, :factor] = True  # one whole block: field[1, 1, 1]
    field, start = _block_mean(occ, factor)
    shape = [(-(-s // factor) + 2) * factor for s in occ.shape]
    padded = np.zeros(shape, np.float32)
    padded[factor:factor + 23, factor:factor + 15, factor:factor + 31] = occ
    expected = padded.reshape(shape[0] // factor, factor, shape[1] // factor, factor, shape[2] // factor, factor).mean(axis=(1, 3, 5))
    assert start == factor and field.dtype == np.float32 and np.array_equal(field, expected)  # 7^3 = 343 counts: no overflow
    assert field[0].max() == 0 and field[-1].max() == 0 and field[1, 1, 1] == 1.0  # an empty block all round
