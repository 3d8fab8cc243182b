import numpy as np
import pytest
from scipy import ndimage

from reebpose import studio
from reebpose.config import HullParams
from reebpose.core import Camera, Cameras, Grid, Voxels
from reebpose.errors import FormatError
from reebpose.hull import carve, carve_naive

CENTRE, RADIUS = np.array([0.0, 0.0, 0.9]), 0.25
LENS = np.array([-0.28, 0.09, 0.0012, -0.0009, -0.01])  # a wide-angle lens: strong barrel distortion


def _world(voxels: Voxels) -> set:
    """The voxel centres as a set of integer keys (world position in 0.1 mm)."""
    return set(map(tuple, np.round(voxels.points * 1e4).astype(np.int64)))


@pytest.fixture(scope="module")
def sphere_studio():
    cams = studio.ring_cameras(8, width=320, height=240, focal=280.0)
    masks = [studio.render_capsules(cam, [(CENTRE, CENTRE, RADIUS)]) for cam in cams]
    grid = Grid.from_bounds(np.array([[-0.4, -0.4, 0.5], [0.4, 0.4, 1.3]]), 0.01)
    return cams, masks, grid


def test_sphere_hull_holds_the_sphere_and_its_volume_is_close(sphere_studio):
    cams, masks, grid = sphere_studio
    hull = carve(cams, masks, grid)
    pts = grid.centres().reshape(-1, 3)
    depth = RADIUS - np.linalg.norm(pts - CENTRE, axis=1)
    # A centre deeper than the half-diagonal of a pixel's footprint lies on the ray of its own pixel's centre.
    footprint = 0.71 * max(np.linalg.norm(c.centre - CENTRE) + RADIUS for c in cams) / 280.0
    deep = Voxels((depth > footprint).reshape(grid.shape), grid.origin, grid.spacing)
    assert _world(deep) <= _world(hull)
    ratio = hull.volume / (4 / 3 * np.pi * RADIUS**3)
    assert 1.0 < ratio < 1.08  # measured 1.028: 8 views of a sphere leave thin cones around it


def test_hull_equals_the_naive_per_centre_hull_on_random_shapes():
    rng = np.random.default_rng(7)
    for trial in range(4):
        cams = list(studio.ring_cameras(6, width=96 + 8 * trial, height=72, focal=90.0, jitter=0.2, seed=trial))
        if trial % 2:  # a distorted camera, and one standing inside the grid (half of it behind that camera)
            c = cams[0]
            cams[0] = Camera(c.name, c.width, c.height, c.K, c.R, c.t, dist=LENS)
            cams[1] = studio.look_at("inside", [0.5, 0.1, 0.9], [0.0, 0.0, 0.9], 90, 70, 60.0)
        cams = Cameras(tuple(cams))
        shape = [(rng.uniform(-0.3, 0.3, 3) + CENTRE, rng.uniform(-0.3, 0.3, 3) + CENTRE, rng.uniform(0.04, 0.15))
                 for _ in range(5)]
        masks = [studio.render_capsules(cam, shape) for cam in cams]
        if trial == 3:  # a noise mask seen through a lens so strong it folds back at wide angles, from inside the grid
            cams = list(cams)
            cams[1] = studio.look_at("fold", [0.3, 0.1, 0.9], [0.0, 0.0, 0.9], 90, 70, 30.0, dist=4 * LENS)
            cams, masks[1] = Cameras(tuple(cams)), rng.random((70, 90)) < 0.7
        grid = Grid.from_bounds(np.array([[-0.6, -0.55, 0.3], [0.5, 0.6, 1.5]]), 0.025 + 0.002 * trial)
        for params in (HullParams(), HullParams(min_cameras=1), HullParams(crop=False)):
            fast, naive = carve(cams, masks, grid, params), carve_naive(cams, masks, grid, params)
            assert naive.count > 50
            assert fast.shape == naive.shape and np.array_equal(fast.origin, naive.origin)
            assert np.array_equal(fast.occupancy, naive.occupancy), (trial, params)


def test_an_empty_silhouette_carves_nothing(sphere_studio):
    cams, masks, grid = sphere_studio
    masks = list(masks)
    masks[3] = np.zeros_like(masks[3])
    assert carve(cams, masks, grid).count == 0
    assert carve(cams, masks, grid, HullParams(min_cameras=1)).count == carve(cams, masks[:3] + masks[4:] + [masks[3]],
                                                                              grid, HullParams(min_cameras=1)).count


def _near(a: Voxels, b: Voxels) -> float:
    """Share of ``a``'s voxels within one voxel (26-neighbourhood) of ``b``'s, both carved uncropped on one grid."""
    return float((a.occupancy & ndimage.binary_dilation(b.occupancy, np.ones((3, 3, 3)))).sum() / a.count)


def test_distorted_cameras_carve_the_undistorted_ground_truth():
    person = studio.capsule_person(arm_raise=0.5)
    grid = Grid.from_bounds(np.array([[-0.8, -0.8, 0.0], [0.8, 0.8, 1.8]]), 0.02)
    cams = []
    for i in range(8):  # each camera looks 0.6 m beside the person, so it is seen through the lens's strong edge
        a = 2 * np.pi * i / 8 + 0.1
        side = np.array([-np.sin(a), np.cos(a), 0.0])
        cams.append(studio.look_at(f"c{i}", [3 * np.cos(a), 3 * np.sin(a), 1.3], CENTRE + 0.6 * side, 320, 240, 200.0))
    pinhole = Cameras(tuple(cams))
    whole = HullParams(crop=False)
    truth = carve(pinhole, [studio.render_capsules(c, person) for c in pinhole], grid, whole)
    lensed = Cameras(tuple(Camera(c.name, c.width, c.height, c.K, c.R, c.t, dist=LENS) for c in pinhole))
    masks = [studio.render_capsules(c, person) for c in lensed]  # rendered through the lens
    hull = carve(lensed, masks, grid, whole)
    # measured: 100% / 99.8% within a voxel, 0.5% more voxels (the lens squeezes the edge: fewer pixels there)
    assert _near(hull, truth) > 0.995 and _near(truth, hull) > 0.99
    assert abs(hull.count / truth.count - 1) < 0.05
    ignored = carve(pinhole, masks, grid, whole)  # the same silhouettes, lens ignored: limbs carved away
    assert ignored.count < 0.85 * truth.count  # measured 0.75


def test_silhouette_count_must_match_the_cameras(sphere_studio):
    cams, masks, grid = sphere_studio
    with pytest.raises(FormatError, match="8 cameras .* need 8 silhouettes, got 7"):
        carve(cams, masks[:7], grid)


def test_silhouette_size_must_match_its_camera(sphere_studio):
    cams, masks, grid = sphere_studio
    masks = list(masks)
    masks[2] = np.zeros((480, 640), bool)
    with pytest.raises(FormatError, match=r"camera 'cam2' is 320x240 .* silhouette is 640x480"):
        carve(cams, masks, grid)
