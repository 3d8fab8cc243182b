"""synth.shade: the colour renderer (z-buffer, shading, room, noise) and silhouettes from its images."""

import shutil

import numpy as np
import pytest

from reebpose import studio
from reebpose.config import ShadeParams
from reebpose.core import Cameras, Mesh
from reebpose.synth.render import render_silhouette, render_silhouettes
from reebpose.synth.shade import ColourStudio, light_direction, scaled, shaded_vertices, zbuffer


def _iou(a, b) -> float:
    return float((a & b).sum() / (a | b).sum())


def _sphere(centre, radius):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    return np.asarray(s.vertices) + centre, np.asarray(s.faces)


def test_zbuffer_shows_the_nearer_sphere():
    cam = studio.look_at("c", [0.0, -3.0, 1.0], [0.0, 0.0, 1.0], 160, 120, 150.0)
    near_v, near_f = _sphere([0.15, -1.0, 1.0], 0.3)  # 2 m from the camera
    far_v, far_f = _sphere([-0.15, 0.5, 1.0], 0.6)  # 3.5 m, partly behind it
    mesh = Mesh(np.concatenate([far_v, near_v]), np.concatenate([far_f, near_f + len(far_v)]))  # far first: order must not matter
    face, weights = zbuffer(mesh, cam)
    near = render_silhouette(Mesh(near_v, near_f), cam, conservative=False)
    far = render_silhouette(Mesh(far_v, far_f), cam, conservative=False)
    assert (near & far).sum() > 300  # they overlap in the image
    assert np.all(face[near] >= len(far_f))
    assert np.all(face[far & ~near] < len(far_f))
    assert np.array_equal(face >= 0, near | far)
    np.testing.assert_allclose(weights[face >= 0].sum(axis=1), 1.0)


def test_lambert_shading_of_a_sphere():
    v, f = _sphere([0.0, 0.0, 1.0], 0.5)
    params = ShadeParams()
    light = light_direction(params)
    colour = shaded_vertices(Mesh(v, f), np.full((len(v), 3), 100.0), params)
    normal = (v - [0.0, 0.0, 1.0]) / 0.5
    lit, dark = np.argmax(normal @ light), np.argmin(normal @ light)
    assert colour[lit, 0] == pytest.approx(100 * (params.ambient + params.key), rel=0.01)
    assert colour[dark, 0] == pytest.approx(100 * params.ambient)
    lambert = 100 * (params.ambient + params.key * np.clip(normal @ light, 0, None))
    np.testing.assert_allclose(colour[:, 0], lambert, atol=100 * params.key * 0.06)  # vertex vs true normals: 6%


def test_scaled_camera_keeps_pixel_centres():
    cam = studio.look_at("c", [0.0, -3.0, 1.0], [0.0, 0.0, 1.0], 160, 120, 150.0)
    point = np.array([[0.3, 0.2, 1.4]])
    uv = cam.project(point)[0][0]
    np.testing.assert_allclose(scaled(cam, 2).project(point)[0][0], 2 * uv + 0.5)
    np.testing.assert_allclose(scaled(cam, 0.5).project(point)[0][0], 0.5 * uv - 0.25)


@pytest.fixture(scope="module")
def anny_frame(synth_sequence):
    """Two cameras of a real CMU frame: (cameras, mesh, albedo, volume centre)."""
    from reebpose.io.cameras import read_cameras
    from reebpose.io.meshes import read_mesh
    from reebpose.io.sequence import read_sequence_info
    from reebpose.synth.body import load_body
    from reebpose.synth.shade import body_albedo

    seq = synth_sequence("cmu_05_06", slice(0, 3))
    cams = read_cameras(seq / "cameras.json")
    return (Cameras((cams[0], cams[3])), read_mesh(seq / "meshes" / "000001.ply"), body_albedo(load_body("default")),
            read_sequence_info(seq).bounds.mean(axis=0))


def test_clothes_and_skin_by_bone(anny_frame):
    from reebpose.core import TIP_NAMES
    from reebpose.synth.body import load_body
    from reebpose.synth.shade import HAIR, REGIONS

    body = load_body("default")
    albedo, tips = anny_frame[2], dict(zip(TIP_NAMES, body.tip_vertices))
    assert tuple(albedo[tips["head_tip"]]) == HAIR
    assert tuple(albedo[tips["left_hand_tip"]]) == tuple(albedo[tips["right_hand_tip"]]) == REGIONS["skin"][0]
    assert tuple(albedo[tips["left_foot_tip"]]) == REGIONS["shoes"][0]
    for bone, region in (("Spine1", "shirt"), ("LeftArm", "shirt"), ("RightUpLeg", "trousers"), ("LeftLeg", "trousers"),
                         ("RightForeArm", "skin")):
        middle = 0.5 * (body.rest_heads[body.bone(bone)] + body.rest_tails[body.bone(bone)])
        nearest = np.argmin(np.linalg.norm(body.rest_vertices - middle, axis=1))
        assert tuple(albedo[nearest]) == REGIONS[region][0], bone


def test_colour_foreground_matches_the_silhouette_renderer(anny_frame):
    cams, mesh, albedo, centre = anny_frame
    quiet = ShadeParams(noise_sigma=0.0, shadow_opacity=0.0)  # then only the body changes pixels
    rig = ColourStudio(cams, albedo, centre, quiet)
    conservative, centred = render_silhouettes(mesh, cams), render_silhouettes(mesh, cams, conservative=False)
    for image, plate, loose, tight in zip(rig.frame(mesh, 1), rig.plates(), conservative, centred):
        fg = np.any(image != plate, axis=2)
        assert not np.any(fg & ~loose)  # a sub-sample inside the body lies in a pixel the body overlaps
        assert _iou(fg, loose) >= 0.93  # measured 0.939, 0.942: the body covers some edge pixels between sub-samples
        assert _iou(fg, tight) >= 0.95  # measured 0.964, 0.962


def test_background_subtraction_on_a_rendered_frame(anny_frame):
    from reebpose.silhouettes import subtract_background

    cams, mesh, albedo, centre = anny_frame
    rig = ColourStudio(cams, albedo, centre)
    centred = render_silhouettes(mesh, cams, conservative=False)
    for image, plate, truth in zip(rig.frame(mesh, 1), rig.plates(), centred):
        assert _iou(subtract_background(image, plate), truth) >= 0.97  # measured 0.977, 0.973
        wall = ~np.any(truth, axis=1)[:, None] & np.ones_like(truth)
        wall[truth.shape[0] // 3:] = False  # the wall, above the person: no body, no shadow
        diff = image[wall].astype(float) - plate[wall]
        assert diff.std() == pytest.approx(np.sqrt(2) * rig.params.noise_sigma, rel=0.1)  # independent noise


def test_synth_color_then_silhouettes_cli(tmp_path):
    pytest.importorskip("anny")
    from reebpose import cli
    from reebpose.io.cameras import read_cameras
    from reebpose.io.images import read_mask
    from reebpose.io.meshes import read_mesh

    seq = tmp_path / "seq"
    assert cli.main(["synth", "routine", "-o", str(seq), "--frames", "0:1", "--color", "--cameras", "2", "--width", "240",
                     "--height", "180", "--no-progress"]) == 0
    assert (seq / "backgrounds" / "cam1.png").is_file() and (seq / "images" / "cam1" / "000000.png").is_file()
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("sequence.json", "cameras.json"):
        shutil.copy(seq / name, copy / name)
    assert cli.main(["silhouettes", str(copy), "--images", str(seq / "images"), "--backgrounds", str(seq / "backgrounds")]) == 0
    cameras = read_cameras(seq / "cameras.json")
    centred = render_silhouettes(read_mesh(seq / "meshes" / "000000.ply"), cameras, conservative=False)
    for cam, truth in zip(cameras, centred):
        got, loose = (read_mask(d / "silhouettes" / cam.name / "000000.png") for d in (copy, seq))
        assert (got & ~loose).sum() <= 0.01 * got.sum()  # measured 0 and 0 pixels outside the conservative mask
        assert _iou(got, truth) >= 0.9  # a person 90 px tall: measured 0.961, 0.914 (0.97-0.98 at 640x480)
