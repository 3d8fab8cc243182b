"""The viewer: scene files round-trip, the page is self-contained, and it draws in a real browser."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from reebpose import cli
from reebpose.config import SceneParams
from reebpose.core import JOINT_INDEX, JOINT_NAMES, Cylinder, FrameResult, GroundTruth, Mesh, Pose, ReebGraph, Voxels
from reebpose.errors import FormatError, InputError
from reebpose.io.ground_truth import write_ground_truth
from reebpose.io.poses import write_poses_json
from reebpose.viz import scene as scene_mod
from reebpose.viz.scene import coarse_shell, decimate_mesh, read_scene_dir, read_scene_frame, write_scene_frame
from reebpose.viz.viewer import export_html, guess_up, make_server, pack, unpack, viewer_data, viewer_html

FAILED_FRAME = 3
N_FRAMES = 6


# --- a stick figure raising its arms, z up --------------------------------------------------
def stick_joints(t: float) -> np.ndarray:
    """(15, 3) joints; t in [0, 1] lifts the arms sideways from hanging (0) to 150 degrees (1)."""
    j = {"pelvis": (0, 0, 1.0), "neck": (0, 0, 1.5), "head": (0, 0, 1.78),
         "left_hip": (0, 0.1, 0.95), "left_knee": (0.02, 0.1, 0.52), "left_ankle": (0, 0.1, 0.08),
         "right_hip": (0, -0.1, 0.95), "right_knee": (0.02, -0.1, 0.52), "right_ankle": (0, -0.1, 0.08),
         "left_shoulder": (0, 0.17, 1.46), "right_shoulder": (0, -0.17, 1.46)}  # arms overlap the torso
    a = np.radians(150 * t)
    for side, s in (("left", 1), ("right", -1)):
        shoulder = np.array(j[f"{side}_shoulder"])
        arm = np.array([0.0, s * np.sin(a), -np.cos(a)])
        j[f"{side}_elbow"] = shoulder + 0.28 * arm
        j[f"{side}_wrist"] = shoulder + 0.53 * arm
    return np.array([j[name] for name in JOINT_NAMES], dtype=float)


PARTS = (("torso", "pelvis", "neck", 0.13), ("head", "neck", "head", 0.09), ("pelvis", "left_hip", "right_hip", 0.09),
         ("left_upper_arm", "left_shoulder", "left_elbow", 0.045), ("left_forearm", "left_elbow", "left_wrist", 0.04),
         ("right_upper_arm", "right_shoulder", "right_elbow", 0.045), ("right_forearm", "right_elbow", "right_wrist", 0.04),
         ("left_thigh", "left_hip", "left_knee", 0.07), ("left_shin", "left_knee", "left_ankle", 0.055),
         ("right_thigh", "right_hip", "right_knee", 0.07), ("right_shin", "right_knee", "right_ankle", 0.055))


def stick_pose(t: float) -> Pose:
    joints = stick_joints(t)
    cyl = tuple(Cylinder(name, joints[JOINT_INDEX[a]], joints[JOINT_INDEX[b]], r) for name, a, b, r in PARTS)
    return Pose(joints=joints, cylinders=cyl, coverage=0.9 - 0.02 * t)


def stick_voxels(pose: Pose, spacing: float = 0.02) -> Voxels:
    """The cylinders rasterised: voxel centres within ``radius`` of a part's axis, each part in its own box."""
    origin = np.array([-0.8, -0.8, 0.0])
    occ = np.zeros((80, 80, 100), dtype=bool)
    for c in pose.cylinders:
        lo = np.clip(np.floor((np.minimum(c.start, c.end) - c.radius - origin) / spacing).astype(int), 0, None)
        hi = np.minimum(np.ceil((np.maximum(c.start, c.end) + c.radius - origin) / spacing).astype(int) + 1, occ.shape)
        idx = np.stack(np.meshgrid(*[np.arange(a, b) for a, b in zip(lo, hi)], indexing="ij"), axis=-1)
        centres = origin + spacing * idx
        axis = c.end - c.start
        s = np.clip((centres - c.start) @ axis / (axis @ axis), 0, 1)
        near = np.linalg.norm(centres - (c.start + s[..., None] * axis), axis=-1) <= c.radius
        occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= near
    return Voxels(occ, origin, spacing)


def stick_mesh(voxels: Voxels) -> Mesh:
    from skimage.measure import marching_cubes

    verts, faces, _, _ = marching_cubes(np.pad(voxels.occupancy, 1).astype(float), 0.5)
    return Mesh(voxels.origin + voxels.spacing * (verts - 1), faces)


def stick_graph(pose: Pose) -> ReebGraph:
    bones = [(0, 1), (1, 2), (1, 3), (3, 4), (4, 5), (1, 6), (6, 7), (7, 8), (0, 9), (9, 10), (10, 11), (0, 12), (12, 13), (13, 14)]
    dist = np.linalg.norm(pose.joints - pose.joints[0], axis=1)
    mu = dist / dist.max()
    return ReebGraph(positions=pose.joints, mu=mu, mu_range=np.stack([mu - 0.01, mu + 0.01], axis=1),
                     area=np.full(15, 0.01), edges=np.array(bones), root=0, leaves=(2, 5, 8, 11, 14))


def write_stick_output(out: Path, frames: int = N_FRAMES, with_scene: bool = True) -> Path:
    """OUT/poses.json (+ OUT/scene/) of the stick figure; frame FAILED_FRAME failed."""
    results = []
    for i in range(frames):
        if i == FAILED_FRAME:
            results.append(FrameResult(i, "failed", error="no person found: the voxel grid is empty"))
            continue
        pose = stick_pose(i / (frames - 1))
        results.append(FrameResult(i, "ok", pose=pose))
        if with_scene:
            voxels = stick_voxels(pose)
            write_scene_frame(out, i, voxels=voxels, mesh=stick_mesh(voxels), graph=stick_graph(pose))
    write_poses_json(results, out / "poses.json", fps=10.0)
    return out


@pytest.fixture(scope="module")
def stick_out(tmp_path_factory) -> Path:
    return write_stick_output(tmp_path_factory.mktemp("viewer") / "OUT")


# --- the scene format -----------------------------------------------------------------------
def test_scene_round_trips_pose_graph_mesh_and_voxels(tmp_path):
    pose = stick_pose(0.4)
    graph = stick_graph(pose)
    mesh = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.23456789]], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    occ = np.zeros((6, 6, 6), dtype=bool)
    occ[1:5, 1:5, 1:5] = True
    voxels = Voxels(occ, origin=(0.1, 0.2, 0.3), spacing=0.05)
    path = write_scene_frame(tmp_path, 7, voxels=voxels, mesh=mesh, graph=graph, pose=pose)
    assert path == tmp_path / "scene" / "000007.json"

    back = read_scene_frame(path)
    assert back.index == 7
    np.testing.assert_allclose(back.pose.joints, pose.joints, atol=5e-5)
    assert [c.name for c in back.pose.cylinders] == [c.name for c in pose.cylinders]
    np.testing.assert_allclose([c.radius for c in back.pose.cylinders], [c.radius for c in pose.cylinders])
    np.testing.assert_allclose(back.pose.coverage, pose.coverage)
    np.testing.assert_allclose(back.graph.positions, graph.positions, atol=5e-5)
    np.testing.assert_allclose(back.graph.mu, graph.mu, atol=5e-7)
    np.testing.assert_array_equal(back.graph.edges, graph.edges)
    assert (back.graph.root, back.graph.leaves, back.graph.loops) == (0, (2, 5, 8, 11, 14), 0)
    np.testing.assert_array_equal(back.mesh.faces, mesh.faces)  # 4 faces: under the limit, kept as they are
    np.testing.assert_allclose(back.mesh.vertices[3], [0, 0, 1.2346])  # rounded to SceneParams.decimals
    # a 4x4x4 solid block: its shell is all 64 voxels but the 2x2x2 core, at the input resolution
    assert len(back.voxel_ijk) == 64 - 8 and back.voxel_size == 0.05
    np.testing.assert_allclose(back.voxel_points.min(axis=0), [0.15, 0.25, 0.35])
    assert list(read_scene_dir(tmp_path)) == [7]


def test_coarse_shell_takes_the_smallest_factor_that_fits():
    occ = np.zeros((10, 10, 10), dtype=bool)
    occ[3:7, 2:6, 5:9] = True
    voxels = Voxels(occ, origin=(0.0, 0.0, 0.0), spacing=0.01)
    ijk, origin, spacing = coarse_shell(voxels, max_voxels=8)
    # factor 1 gives 56 shell voxels; factor 2 turns the block into 2x2x2 coarse voxels, all on the shell
    assert spacing == pytest.approx(0.02)
    assert sorted(map(tuple, ijk)) == [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    # the coarse centres are the centres of the 2x2x2 blocks they stand for: voxels 3-4 -> 0.035, 5-6 -> 0.055
    points = origin + spacing * ijk
    np.testing.assert_allclose(points.min(axis=0), [0.035, 0.025, 0.055])
    np.testing.assert_allclose(points.max(axis=0), [0.055, 0.045, 0.075])


def test_coarse_shell_keeps_a_thin_part_the_majority_rule_would_drop():
    occ = np.zeros((9, 9, 9), dtype=bool)
    occ[4, 4, :] = True  # a one-voxel rod: no 3x3x3 block is half full
    ijk, _, spacing = coarse_shell(Voxels(occ, (0, 0, 0), 0.01), max_voxels=3)
    assert spacing == pytest.approx(0.03) and len(ijk) == 3


def test_decimate_mesh_keeps_the_shape_of_a_sphere():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)  # 5120 faces
    small = decimate_mesh(Mesh(sphere.vertices, sphere.faces), max_faces=1000)
    assert 300 < len(small.faces) <= 1000
    radii = np.linalg.norm(small.vertices, axis=1)
    assert np.all(np.abs(radii - 1.0) < 0.05)
    assert small.area == pytest.approx(4 * np.pi, rel=0.08)


def test_scene_reader_names_the_file_and_what_was_wrong(tmp_path):
    bad = tmp_path / "000000.json"
    bad.write_text(json.dumps({"format": "reebpose-poses", "version": 1}))
    with pytest.raises(FormatError, match=r"000000\.json: expected \"format\": \"reebpose-scene\", found \"reebpose-poses\""):
        read_scene_frame(bad)
    bad.write_text(json.dumps({"format": "reebpose-scene", "version": 1, "index": 0, "voxels": {"ijk": [[0, 0, 0]]}}))
    with pytest.raises(FormatError, match=r"000000\.json: not a valid reebpose scene file: KeyError: 'origin'"):
        read_scene_frame(bad)
    bad.write_text("{not json")
    with pytest.raises(FormatError, match=r"000000\.json: malformed JSON at line 1"):
        read_scene_frame(bad)


def test_scene_params_limit_what_is_written(tmp_path):
    pose = stick_pose(1.0)
    voxels = stick_voxels(pose)
    mesh = stick_mesh(voxels)
    write_scene_frame(tmp_path, 0, voxels=voxels, mesh=mesh, params=SceneParams(max_voxels=500, max_faces=800))
    back = read_scene_frame(scene_mod.scene_path(tmp_path, 0))
    assert len(back.voxel_ijk) <= 500 and len(back.mesh.faces) <= 800
    assert back.voxel_size > voxels.spacing
    # the coarse shell still spans the figure: from the feet to the raised hands
    top = pose.joints[[JOINT_INDEX["left_wrist"], JOINT_INDEX["right_wrist"], JOINT_INDEX["head"]], 2].max()
    assert back.voxel_points[:, 2].max() == pytest.approx(top, abs=2 * back.voxel_size)
    assert back.mesh.vertices[:, 2].min() == pytest.approx(0.08 - 0.055, abs=3 * voxels.spacing)


def test_viewer_data_carries_each_frames_overlap_and_suspect_mark(tmp_path):
    from dataclasses import replace

    from reebpose.quality import mark_suspect

    results = [FrameResult(i, "ok", pose=replace(stick_pose(0.5), extras={"overlap": v}))
               for i, v in enumerate([0.6, 0.61, 0.59, 0.4, 0.6, 0.6])]
    write_poses_json(mark_suspect(results, drop=0.05), tmp_path / "poses.json", fps=10.0)
    frames = viewer_data(tmp_path)["frames"]
    assert [f["suspect"] for f in frames] == [False, False, False, True, False, False]
    assert frames[3]["overlap"] == pytest.approx(0.4) and frames[0]["overlap"] == pytest.approx(0.6)


# --- the page -------------------------------------------------------------------------------
_DATA_BLOCK = re.compile(r'<script id="reebpose-data" type="application/json">(.*?)</script>', re.S)


def test_viewer_data_joins_poses_and_scene_frames(stick_out):
    data = viewer_data(stick_out)
    assert [f["index"] for f in data["frames"]] == list(range(N_FRAMES))
    assert data["up"] == "z" and data["fps"] == 10.0
    failed = data["frames"][FAILED_FRAME]
    assert failed["status"] == "failed" and "voxel grid is empty" in failed["error"]
    assert failed["joints"] is None and failed["voxels"] is None
    ok = data["frames"][5]
    assert len(ok["cylinders"]) == 11 and ok["coverage"] == pytest.approx(0.88)
    np.testing.assert_allclose(ok["joints"], stick_joints(1.0), atol=5e-5)  # 0.1 mm in the page
    assert ok["graph"]["root"] == 0 and ok["graph"]["leaves"] == [2, 5, 8, 11, 14]
    scene = read_scene_frame(scene_mod.scene_path(stick_out, 5))
    np.testing.assert_array_equal(unpack(ok["voxels"]["ijk"]).reshape(-1, 3), scene.voxel_ijk)
    assert ok["voxels"]["count"] == len(scene.voxel_ijk) and ok["voxels"]["ijk"]["type"] == "u1"  # a 2 cm grid < 256 a side
    np.testing.assert_array_equal(unpack(ok["mesh"]["faces"]).reshape(-1, 3), scene.mesh.faces)
    vertices = np.array(ok["mesh"]["lo"]) + np.array(ok["mesh"]["step"]) * unpack(ok["mesh"]["vertices"]).reshape(-1, 3)
    assert np.abs(vertices - scene.mesh.vertices).max() < 2e-5  # 16-bit steps over a 2 m box: 0.03 mm
    # the raised arms: frame 5's highest voxel is above the head, frame 0's is the head
    top = [read_scene_frame(scene_mod.scene_path(stick_out, i)).voxel_points[:, 2].max() for i in (0, 5)]
    assert top[0] == pytest.approx(1.78 + 0.09, abs=0.03) and top[1] > 1.9
    # the bounds cover every frame: the raised hands of frame 5 and the feet
    lo, hi = np.array(data["bounds"])
    assert hi[2] == pytest.approx(top[1], abs=0.03) and lo[2] == pytest.approx(0.08 - 0.055, abs=0.02)


def test_pack_uses_the_smallest_unsigned_type_and_round_trips():
    for values, kind in (([0, 255, 7], "u1"), ([256, 3], "u2"), ([70000, 1], "u4")):
        packed = pack(np.array(values))
        assert packed["type"] == kind
        np.testing.assert_array_equal(unpack(packed), values)


def test_frames_option_picks_a_slice(stick_out, tmp_path):
    data = viewer_data(stick_out, frames=slice(1, None, 2))
    assert [f["index"] for f in data["frames"]] == [1, 3, 5]
    target = tmp_path / "v.html"
    assert cli.main(["view", str(stick_out), "--frames", "2:4", "--export", str(target)]) == 0
    frames = json.loads(_DATA_BLOCK.search(target.read_text(encoding="utf-8")).group(1))["frames"]
    assert [f["index"] for f in frames] == [2, 3]
    with pytest.raises(SystemExit):
        cli.main(["view", str(stick_out), "--frames", "1:2:0", "--export", str(target)])


def test_the_html_is_self_contained_and_carries_the_data(stick_out, tmp_path):
    path = export_html(stick_out, tmp_path / "v.html")
    text = path.read_text(encoding="utf-8")
    urls = set(re.findall(r"https?://[^\s\"'`)<>]+", text))
    # only XML namespace names, which are identifiers and never fetched
    assert all(u.startswith("http://www.w3.org/") for u in urls), urls
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)\s*=", text)
    assert not re.search(r"\bimport\s*\(|\bfetch\s*\(|XMLHttpRequest", text)
    assert "three.js r187" in text and "OrbitControls" in text
    assert json.loads(_DATA_BLOCK.search(text).group(1)) == viewer_data(stick_out)


def test_strings_in_the_data_cannot_close_the_script_block(stick_out):
    data = viewer_data(stick_out, title="</script><script>alert(1)</script>")
    text = viewer_html(data)
    assert "<script>alert(1)" not in text
    assert json.loads(_DATA_BLOCK.search(text).group(1))["title"] == data["title"]


def test_viewer_without_scene_files_still_shows_the_poses(tmp_path):
    out = write_stick_output(tmp_path / "OUT", frames=3, with_scene=False)
    frames = viewer_data(out)["frames"]
    assert [f["voxels"] for f in frames] == [None] * 3 and len(frames[2]["cylinders"]) == 11


def test_up_axis_is_guessed_from_the_skeleton():
    y_up = stick_joints(0.0)[:, [0, 2, 1]]
    assert guess_up([{"joints": y_up.tolist()}]) == "y"
    assert guess_up([{"joints": stick_joints(0.3).tolist()}, {"joints": None}]) == "z"
    assert guess_up([]) == "z"
    j = stick_joints(0.0)
    y_down = np.stack([j[:, 0], -j[:, 2], j[:, 1]], axis=1)  # a world whose y points down (turned, not mirrored)
    assert guess_up([{"joints": y_down.tolist()}]) == "-y"


def test_missing_or_wrong_poses_json_says_so(tmp_path):
    with pytest.raises(InputError, match=r"no poses\.json here; run 'reebpose estimate"):
        viewer_data(tmp_path)
    (tmp_path / "poses.json").write_text(json.dumps({"format": "reebpose-joints", "frames": []}))
    with pytest.raises(FormatError, match=r"poses\.json: expected \"format\": \"reebpose-poses\""):
        viewer_data(tmp_path)


def test_cli_exports_the_page(stick_out, tmp_path, capsys):
    target = tmp_path / "page" / "viewer.html"
    assert cli.main(["view", str(stick_out), "--export", str(target)]) == 0
    assert "wrote" in capsys.readouterr().out and target.stat().st_size > 500_000
    assert cli.main(["view", str(tmp_path / "nothing"), "--export", str(target)]) == 1
    assert "no poses.json here" in capsys.readouterr().err


def test_server_serves_the_page_on_loopback(stick_out):
    server = make_server(stick_out, port=0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        host, port = server.server_address[:2]
        assert host == "127.0.0.1"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as reply:
            body = reply.read().decode("utf-8")
            assert reply.headers["Content-Type"].startswith("text/html")
        assert json.loads(_DATA_BLOCK.search(body).group(1)) == viewer_data(stick_out)
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/etc/passwd", timeout=10)
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


# --- in a real browser: Debian's chromium, headless, driven by selenium ---------------------
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    # WebGL without a GPU: ANGLE on SwiftShader, which chromium now only uses when asked to
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1200,800",
)


def _executable(variable: str, name: str) -> str | None:
    """$variable if set (None when it is not a file), else ``name`` on PATH or in /usr/bin."""
    if os.environ.get(variable):
        return os.environ[variable] if os.path.isfile(os.environ[variable]) else None
    return shutil.which(name) or (f"/usr/bin/{name}" if os.path.isfile(f"/usr/bin/{name}") else None)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    chromium, driver_path = _executable("REEBPOSE_CHROMIUM", "chromium"), _executable("REEBPOSE_CHROMEDRIVER", "chromedriver")
    if not chromium or not driver_path:
        pytest.skip(f"the browser test needs Debian's chromium and chromedriver (found {chromium} and {driver_path}): "
                    "apt-get install chromium chromium-driver, or point REEBPOSE_CHROMIUM / REEBPOSE_CHROMEDRIVER at them")
    webdriver = pytest.importorskip("selenium.webdriver", reason="the browser test needs selenium: pip install 'reebpose[test]'")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in CHROMIUM_FLAGS + (f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}",):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    yield driver
    driver.quit()


def _wait(driver, script: str, timeout: float = 20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for: {script}")


def _canvas_shot(driver, path: Path) -> np.ndarray:
    """(H, W, 3) the WebGL canvas's own pixels (no HTML over it); a screenshot of the page goes to ``path``."""
    import base64

    from PIL import Image

    driver.save_screenshot(str(path))
    url = driver.execute_script("return document.querySelector('#view canvas').toDataURL('image/png')")
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def _open(driver, page: Path) -> None:
    driver.get(page.resolve().as_uri())
    state = _wait(driver, "const v = window.reebposeViewer; return v && (v.ready || v.error) ? v : null")
    assert state["ready"], f"the viewer did not start: {state.get('error')}"


def test_the_viewer_draws_and_the_slider_changes_the_picture(browser, stick_out, tmp_path):
    from selenium.webdriver.common.keys import Keys

    shots = Path(os.environ.get("REEBPOSE_VIEWER_SHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    _open(browser, export_html(stick_out, tmp_path / "viewer.html"))
    first = _canvas_shot(browser, shots / "viewer_frame0.png")
    background = np.array([0x11, 0x13, 0x18], dtype=float)
    drawn = np.abs(first - background).sum(axis=2) > 30
    assert first.std() > 10 and drawn.mean() > 0.03, "the canvas is blank"  # measured: std 21, 5.5 % drawn
    assert not browser.find_element("id", "truth-toggle").is_displayed()  # no ground truth given
    # the figure's colours are there: an orange left arm and a blue right arm
    assert np.any((first[..., 0] > 200) & (first[..., 2] < 120)) and np.any((first[..., 2] > 200) & (first[..., 0] < 120))

    slider = browser.find_element("id", "slider")
    slider.send_keys(Keys.END)  # as a user would: the keyboard on the focused slider
    assert _wait(browser, "return window.reebposeViewer.frame === 5")
    last = _canvas_shot(browser, shots / "viewer_frame5.png")
    changed = np.abs(last - first).sum(axis=2) > 60
    assert changed.mean() > 0.005, "moving the slider did not change the picture"  # measured: 1.35 % of pixels
    assert "index 5" in browser.find_element("id", "status").text

    slider.send_keys(Keys.LEFT, Keys.LEFT)
    assert _wait(browser, "return window.reebposeViewer.frame === 3")
    failed = _canvas_shot(browser, shots / "viewer_frame3_failed.png")
    assert "FAILED: no person found" in browser.find_element("id", "status").text
    assert browser.find_element("id", "failed").is_displayed()
    # only the floor grid is left: no body colour anywhere
    assert not np.any((failed[..., 0] > 200) & (failed[..., 2] < 120)) and not np.any((failed[..., 2] > 200) & (failed[..., 0] < 120))
    assert (np.abs(failed - first).sum(axis=2) > 60).mean() > 0.01  # the figure is gone


def test_a_world_whose_y_points_down_is_drawn_as_the_same_picture(browser, tmp_path):
    """The stick figure's poses turned so that y points down, (x, y, z) -> (x, -z, y): the viewer guesses "-y" and
    looks at it from the same place relative to the figure, so the picture is the z-up one."""
    from dataclasses import replace

    turn = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    plain = write_stick_output(tmp_path / "z", with_scene=False)
    results = []
    for i in range(N_FRAMES):
        pose = None if i == FAILED_FRAME else stick_pose(i / (N_FRAMES - 1))
        results.append(FrameResult(i, "failed", error="no person found") if pose is None else FrameResult(i, "ok", pose=replace(
            pose, joints=pose.joints @ turn.T,
            cylinders=tuple(Cylinder(c.name, turn @ c.start, turn @ c.end, c.radius) for c in pose.cylinders))))
    write_poses_json(results, tmp_path / "y_down" / "poses.json", fps=10.0)
    assert viewer_data(tmp_path / "y_down")["up"] == "-y"
    _open(browser, export_html(plain, tmp_path / "z.html"))
    upright = _canvas_shot(browser, tmp_path / "z.png")
    _open(browser, export_html(tmp_path / "y_down", tmp_path / "y_down.html"))
    turned = _canvas_shot(browser, tmp_path / "y_down.png")
    background = np.array([0x11, 0x13, 0x18], dtype=float)
    assert (np.abs(turned - background).sum(axis=2) > 30).mean() > 0.03, "the canvas is blank"
    differ = (np.abs(turned - upright).sum(axis=2) > 60).mean()
    assert differ < 0.005, differ  # measured: 0.002 % of the pixels; drawn as if y were up, 4.2 %


def test_play_advances_the_frames(browser, stick_out, tmp_path):
    _open(browser, export_html(stick_out, tmp_path / "viewer.html"))
    play = browser.find_element("id", "play")
    play.click()
    assert _wait(browser, "return window.reebposeViewer.frame >= 2", timeout=10)  # 10 fps
    play.click()
    stopped = browser.execute_script("return window.reebposeViewer.frame")
    time.sleep(0.35)
    assert browser.execute_script("return window.reebposeViewer.frame") == stopped
    assert browser.find_element("id", "counter").text == f"frame {stopped + 1} / {N_FRAMES}"


def test_view_serves_until_ctrl_c(stick_out):
    import signal
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "reebpose.cli", "view", str(stick_out), "--port", "0", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/", line)
        assert url, f"no URL in {line!r} (stderr: {proc.stderr.read() if proc.poll() is not None else ''})"
        with urllib.request.urlopen(url.group(0), timeout=10) as reply:
            assert b"reebpose-data" in reply.read()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
        assert "stopped" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_taken_port_is_a_clear_error(stick_out):
    first = make_server(stick_out, port=0)
    try:
        with pytest.raises(InputError, match=r"cannot serve on 127\.0\.0\.1:\d+: .*pick another --port"):
            make_server(stick_out, port=first.server_address[1])
    finally:
        first.server_close()


def test_every_body_part_has_its_own_colour_left_warm_right_cool(browser, stick_out, tmp_path):
    # the body model's part names (reebpose.body.PART_NAMES) and the joints
    parts = ["pelvis", "chest", "head", "left_upper_arm", "left_forearm", "right_upper_arm", "right_forearm",
             "left_thigh", "left_shank", "right_thigh", "right_shank"]
    _open(browser, export_html(stick_out, tmp_path / "viewer.html"))
    colours = browser.execute_script("return arguments[0].map((n) => window.reebposeViewer.partColour(n))", parts + list(JOINT_NAMES))
    part_colours = dict(zip(parts, colours))
    assert len(set(part_colours.values())) == len(parts)
    rgb = {name: np.array([int(c[k:k + 2], 16) for k in (1, 3, 5)]) for name, c in zip(parts + list(JOINT_NAMES), colours)}
    for name, (r, _, b) in rgb.items():
        if name.startswith("left_"):
            assert r > b, f"{name} should be warm, got {rgb[name]}"
        elif name.startswith("right_"):
            assert b > r, f"{name} should be cool, got {rgb[name]}"


def _shifted_truth(frames: int = N_FRAMES, shift: float = 0.03) -> GroundTruth:
    """The stick figure's joints moved ``shift`` metres along x: every joint error is exactly ``shift``."""
    return GroundTruth(np.array([stick_joints(i / (frames - 1)) + [shift, 0, 0] for i in range(frames)]))


def test_ground_truth_is_carried_with_each_frames_error(stick_out, tmp_path):
    data = viewer_data(stick_out, truth=_shifted_truth())
    assert [f["error_mm"] for f in data["frames"]] == [30.0, 30.0, 30.0, None, 30.0, 30.0]
    np.testing.assert_allclose(data["frames"][FAILED_FRAME]["truth"], stick_joints(FAILED_FRAME / 5) + [0.03, 0, 0], atol=5e-5)
    short = viewer_data(stick_out, truth=_shifted_truth(frames=2))  # truth for frames 0 and 1 only
    assert [f["truth"] is not None for f in short["frames"]] == [True, True, False, False, False, False]
    write_ground_truth(_shifted_truth(), tmp_path / "ground_truth.json")
    target = tmp_path / "v.html"
    assert cli.main(["view", str(stick_out), "--truth", str(tmp_path / "ground_truth.json"), "--export", str(target)]) == 0
    assert json.loads(_DATA_BLOCK.search(target.read_text(encoding="utf-8")).group(1))["frames"][0]["error_mm"] == 30.0


def test_the_truth_layer_shows_and_hides(browser, stick_out, tmp_path):
    shots = Path(os.environ.get("REEBPOSE_VIEWER_SHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    data = viewer_data(stick_out, truth=_shifted_truth(shift=0.12))
    page = tmp_path / "truth.html"
    page.write_text(viewer_html(data), encoding="utf-8")
    _open(browser, page)
    assert "joint error 120 mm" in browser.find_element("id", "status").text
    toggle = browser.find_element("id", "layer-truth")
    assert toggle.is_displayed() and toggle.is_selected()
    with_truth = _canvas_shot(browser, shots / "viewer_truth_on.png")
    toggle.click()
    without = _canvas_shot(browser, shots / "viewer_truth_off.png")
    # the white true joints are gone: fewer near-white pixels, and the picture changed
    white = lambda im: int(((im > 225).all(axis=2)).sum())  # noqa: E731
    assert white(with_truth) > white(without) + 50
    assert (np.abs(with_truth - without).sum(axis=2) > 60).mean() > 0.001
