"""Synthetic data: rasteriser, winding numbers, studio, authored motion (fast, known answers),
then the anny body, the retarget of the three CMU clips and a rendered sequence (slow: need anny)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from reebpose.core import JOINT_INDEX, Camera, Grid, Mesh
from reebpose.io import bvh
from reebpose.synth.motion import routine
from reebpose.synth.render import render_silhouette
from reebpose.synth.retarget import canonical_names
from reebpose.synth.studio import camera_ring
from reebpose.synth.winding import winding_numbers

MOCAP = next((p / "shared" / "data" / "mocap" for p in Path(__file__).resolve().parents
              if (p / "shared" / "data" / "mocap").is_dir()), Path("/nonexistent"))
CLIPS = ("cmu_05_06", "cmu_131_03", "cmu_55_01")
needs_clips = pytest.mark.skipif(not MOCAP.is_dir(), reason="shared CMU clips not found")
SAMPLE = Path(__file__).resolve().parents[1] / "src" / "reebpose" / "data" / "sample"  # = reebpose.synth.sample_dir()


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box, faces counter-clockwise seen from outside."""
    import trimesh

    box = trimesh.creation.box(bounds=[lo, hi])
    return np.asarray(box.vertices), np.asarray(box.faces)


# --- rasteriser, winding numbers, studio: known answers ------------------------------------------
def test_a_square_fills_the_pixels_whose_centres_or_squares_it_covers():
    cam = Camera("c", 40, 40, [[100, 0, 0], [0, 100, 0], [0, 0, 1]], np.eye(3), [0, 0, 0])
    lo, hi = 10.25 / 100 * 5, 30.25 / 100 * 5  # the square spans pixels u, v in [10.25, 30.25] at depth 5
    v = np.array([[lo, lo, 5], [hi, lo, 5], [hi, hi, 5], [lo, hi, 5]])
    mesh = Mesh(v, [[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]])  # both sides, as a flat closed sheet
    centres = render_silhouette(mesh, cam, conservative=False)
    assert centres.sum() == 20 * 20 and centres[11:31, 11:31].all()
    touched = render_silhouette(mesh, cam, conservative=True)
    assert touched[10:31, 10:31].all()  # every pixel whose square meets the square's [10.25, 30.25]^2
    outside = touched.copy()
    outside[9:32, 9:32] = False
    assert not outside.any() and touched.sum() <= 21 * 21 + 8  # the edge tests may add a pixel at the corners


def test_winding_numbers_count_overlap_of_two_boxes_exactly():
    va, fa = _box([0, 0, 0], [0.2, 0.2, 0.2])
    vb, fb = _box([0.1, 0, 0], [0.3, 0.2, 0.2])
    mesh = Mesh(np.vstack([va, vb]), np.vstack([fa, fb + len(va)]))
    grid = Grid(origin=[-0.045, -0.045, -0.045], spacing=0.01, shape=(40, 30, 30))  # centres between the faces
    w = winding_numbers(mesh, grid)
    assert np.count_nonzero(w >= 1) == 20 * 20 * 30  # the union: 0.3 x 0.2 x 0.2 m
    assert np.count_nonzero(w >= 2) == 10 * 20 * 20  # the overlap: 0.1 x 0.2 x 0.2 m
    assert w.min() == 0


def test_camera_ring_sees_the_whole_volume_from_equal_distances():
    bounds = np.array([[-1.0, -0.5, 0.0], [1.0, 0.7, 2.0]])
    cams = camera_ring(bounds, n=6, width=320, height=240, clearance=2.0, margin_px=10)
    corners = np.array(np.meshgrid(*bounds.T, indexing="ij")).reshape(3, -1).T
    centre = bounds.mean(axis=0)
    dists = [np.linalg.norm(c.centre[:2] - centre[:2]) for c in cams]
    np.testing.assert_allclose(dists, 0.5 * np.linalg.norm(bounds[1, :2] - bounds[0, :2]) + 2.0)
    for cam in cams:
        uv, front = cam.project(corners)
        assert front.all() and uv.min() >= 10 - 1e-6 and uv[:, 0].max() <= 320 - 10 and uv[:, 1].max() <= 240 - 10
        np.testing.assert_allclose(cam.project(centre[None])[0][0], [159.5, 119.5], atol=1e-9)


# --- authored motion ---------------------------------------------------------------------------
def test_routine_is_four_seconds_grounded_with_the_hard_poses():
    m = routine()
    assert m.frames == 121 and m.fps == 30.0 and bvh.guess_up(m) == "z" and bvh.guess_scale(m) == 1.0
    pos, _ = bvh.forward_kinematics(m)
    feet = [j for j, n in enumerate(m.names) if "Foot" in n or "ToeBase" in n]
    np.testing.assert_allclose(pos[:, feet, 2].min(axis=1), 0.0, atol=1e-9)  # a foot on the floor every frame
    j = {n: m.index(n) for n in ("LeftHand", "RightHand", "LeftUpLeg", "RightUpLeg", "LeftFoot", "RightFoot", "Spine1")}
    hips = pos[30]  # t = 1.0 s: hands on hips
    assert np.linalg.norm(hips[j["LeftHand"]] - hips[j["LeftUpLeg"]]) < 0.2
    assert np.linalg.norm(hips[j["RightHand"]] - hips[j["RightUpLeg"]]) < 0.2
    crossed = pos[60]  # t = 2.0 s: arms crossed; facing +y now, so the person's left is -x
    assert crossed[j["LeftHand"], 0] > crossed[j["Spine1"], 0] > crossed[j["RightHand"], 0]
    together = pos[90]  # t = 3.0 s: feet together
    assert np.linalg.norm(together[j["LeftFoot"]] - together[j["RightFoot"]]) < 0.13
    assert pos[105, m.index("Hips"), 2] < pos[0, m.index("Hips"), 2] - 0.3  # the crouch


@needs_clips
def test_3ds_max_names_map_to_the_rig_names():
    m = bvh.read_bvh(MOCAP / "cmu_131_03.bvh")
    names = canonical_names(m)
    for rig, own in (("LeftArm", "LeftShoulder"), ("LeftShoulder", "LeftCollar"), ("LeftForeArm", "LeftElbow"),
                     ("LeftUpLeg", "LeftHip"), ("RightFoot", "RightAnkle"), ("Neck1", "Neck"), ("Neck", "lowerneck")):
        assert m.names[names[rig]] == own



#: The routine's MotionBuilder names as other conventions write them ({S}: the side's mark; {s}: lower case).
CONVENTIONS = {
    "CMU ASF": {"Hips": "root", "LowerBack": "lowerback", "Spine": "upperback", "Spine1": "thorax", "Neck": "lowerneck",
                "Neck1": "upperneck", "Head": "head", "{S}HipJoint": "{s}hipjoint", "{L}UpLeg": "{s}femur", "{L}Leg": "{s}tibia",
                "{L}Foot": "{s}foot", "{L}ToeBase": "{s}toes", "{L}Shoulder": "{s}clavicle", "{L}Arm": "{s}humerus",
                "{L}ForeArm": "{s}radius", "{L}Hand": "{s}wrist", "{L}FingerBase": "{s}hand", "{L}HandIndex1": "{s}fingers"},
    "SMPL": {"Hips": "Pelvis", "LowerBack": "Spine1", "Spine": "Spine2", "Spine1": "Spine3", "Neck": "Neck", "Neck1": "Neck_2",
             "{L}UpLeg": "{S}_Hip", "{L}Leg": "{S}_Knee", "{L}Foot": "{S}_Ankle", "{L}ToeBase": "{S}_Foot",
             "{L}Shoulder": "{S}_Collar", "{L}Arm": "{S}_Shoulder", "{L}ForeArm": "{S}_Elbow", "{L}Hand": "{S}_Wrist",
             "{L}FingerBase": "{S}_Hand"},
    "rigify": {"Hips": "pelvis", "LowerBack": "spine", "Spine": "spine.001", "Spine1": "chest", "Neck": "neck",
               "Neck1": "neck.001", "Head": "head", "{L}UpLeg": "thigh.{S}", "{L}Leg": "shin.{S}", "{L}Foot": "foot.{S}",
               "{L}ToeBase": "toe.{S}", "{L}Shoulder": "shoulder.{S}", "{L}Arm": "upper_arm.{S}", "{L}ForeArm": "forearm.{S}",
               "{L}Hand": "hand.{S}"},
    "Unity, a namespace": {"{L}UpLeg": "rig:{L}UpperLeg", "{L}Leg": "rig:{L}LowerLeg", "{L}Foot": "rig:{L}Foot",
                           "{L}ToeBase": "rig:{L}Toes", "{L}Arm": "rig:{L}UpperArm", "{L}ForeArm": "rig:{L}LowerArm",
                           "{L}Hand": "rig:{L}Hand", "{L}Shoulder": "rig:{L}Shoulder", "Spine": "rig:Chest", "Spine1": "rig:UpperChest"},
}
#: The joints the retarget lays bones along (``retarget.BONE_MAP``) and the hip offsets.
RIG_JOINTS = ("Hips", "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head", *(f"{S}{p}" for S in ("Left", "Right") for p in (
    "UpLeg", "Leg", "Foot", "ToeBase", "Shoulder", "Arm", "ForeArm", "Hand")))


def _renamed(motion, convention: dict[str, str]):
    from dataclasses import replace

    table = {}
    for mb, own in convention.items():
        for side, mark in (("Left", "L"), ("Right", "R")):
            table[mb.format(L=side, S=mark)] = own.format(L=side, S=mark, s=mark.lower())
    return replace(motion, names=tuple(table.get(n, n) for n in motion.names))


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_other_naming_conventions_map_to_the_same_joints(convention):
    m = routine()
    want = canonical_names(m)
    got = canonical_names(_renamed(m, CONVENTIONS[convention]))
    for rig in RIG_JOINTS:  # (Unity's spine Hips > LowerBack > Chest > UpperChest is laid first, middle, last)
        assert got[rig] == want[rig], (convention, rig, m.names[got[rig]], m.names[want[rig]])
    if convention == "CMU ASF":
        assert got["LHipJoint"] == want["LHipJoint"]


def test_one_neck_and_one_chest_still_reach_the_head():
    from reebpose.synth.retarget import _spine_names

    m = routine()
    # Biovision-style: Hips > Chest > Neck > Head (the routine's LowerBack, Spine and Neck1 dropped from the path)
    keep = [m.index(n) for n in ("Hips", "Spine1", "Neck", "Head")]
    parents = m.parents.copy()
    parents[keep[1]], parents[keep[2]], parents[keep[3]] = keep[0], keep[1], keep[2]
    from dataclasses import replace

    names = list(m.names)
    names[keep[1]] = "Chest"
    spine = _spine_names(replace(m, parents=parents, names=tuple(names)), keep[0], keep[3])
    assert spine == {"LowerBack": keep[1], "Spine": keep[1], "Spine1": keep[1], "Neck": keep[2], "Neck1": keep[2]}


def test_a_file_without_legs_is_refused_by_name():
    from dataclasses import replace

    from reebpose.errors import InputError
    from reebpose.synth.retarget import retarget

    m = routine()
    bad = replace(m, names=tuple(f"bone{j}" for j in range(len(m.names))))
    with pytest.raises(InputError, match="cannot retarget: no joints for"):
        retarget(bad, None)

def test_a_body_spec_names_a_body_or_gives_anny_phenotype_values():
    from reebpose.errors import InputError
    from reebpose.synth.body import BODIES, body_phenotype

    assert body_phenotype("tall_heavy") == BODIES["tall_heavy"] and body_phenotype("default") == {}
    assert body_phenotype("proportions=0.1+weight=0.7") == {"proportions": 0.1, "weight": 0.7}
    for bad, said in (("lanky", "unknown body 'lanky'"), ("size=0.3", "'size=0.3' must be key=value"),
                      ("age=1.5", "value from 0 to 1"), ("age=x", "'age=x'"), ("age=0.2+age=0.3", "once per key")):
        with pytest.raises(InputError, match=said):
            body_phenotype(bad)

# --- the anny body and the retarget (slow: need anny) ------------------------------------------
anny = pytest.mark.slow


@pytest.fixture(scope="module")
def bodies():
    pytest.importorskip("torch")
    pytest.importorskip("anny")
    from reebpose.synth.body import load_body

    return {name: load_body(name) for name in ("default", "tall_heavy", "short_slim", "heavy")}


@anny
def test_clearly_different_bodies(bodies):
    import trimesh

    heights = {n: np.ptp(b.rest_vertices[:, 2]) for n, b in bodies.items()}
    volumes = {n: trimesh.Trimesh(b.rest_vertices, b.faces, process=False).volume for n, b in bodies.items()}
    assert 1.55 < heights["default"] < 1.7 and heights["tall_heavy"] > heights["default"] + 0.15
    assert volumes["tall_heavy"] > 1.3 * volumes["default"]
    assert all(trimesh.Trimesh(b.rest_vertices, b.faces, process=False).is_watertight for b in bodies.values())
    # the two held out of the fit's tuning: a short slim one and a heavy one (kg at 1000 kg/m3; BMI = kg / m^2)
    assert 1.35 < heights["short_slim"] < 1.45 and 1000 * volumes["short_slim"] < 45
    assert 1.68 < heights["heavy"] < 1.8 and 1000 * volumes["heavy"] / heights["heavy"] ** 2 > 26


@anny
def test_the_rig_is_named_for_the_persons_own_sides(bodies):
    b = bodies["default"]
    head = np.flatnonzero(np.linalg.norm(b.rest_vertices - b.rest_tails[b.bone("Head")], axis=1) < 0.25)
    nose = b.rest_vertices[head[np.argmin(b.rest_vertices[head, 1])]]  # the face is the head's front
    forward = nose - 0.5 * (b.rest_heads[b.bone("Head")] + b.rest_tails[b.bone("Head")])
    forward[2] = 0
    forward /= np.linalg.norm(forward)
    left = np.cross([0, 0, 1], forward)  # standing upright facing f, one's left is up x f
    assert np.dot(b.rest_heads[b.bone("LeftUpLeg")] - b.rest_heads[b.bone("RightUpLeg")], left) > 0.15
    assert np.dot(b.rest_heads[b.bone("LeftArm")] - b.rest_heads[b.bone("RightArm")], left) > 0.25


@anny
@needs_clips
@pytest.mark.parametrize("clip", CLIPS)
def test_every_mapped_bone_follows_its_bvh_segment_within_1_degree(bodies, clip):
    """Every frame at the file's 120 fps by the rig's forward kinematics; every 10th frame at 30 fps by anny's own skinning."""
    from reebpose.synth.retarget import retarget, rig_points

    b = bodies["default"]
    motion = bvh.read_bvh(MOCAP / f"{clip}.bvh")
    rt = retarget(motion, b)
    assert len(rt.mapped) >= 18 and "LeftUpLeg" in rt.mapped and "RightForeArm" in rt.mapped
    heads, tails = rig_points(b, rt.rotations, rt.root)
    idx = [b.bone(n) for n in rt.mapped]
    assert _angles(tails[:, idx] - heads[:, idx], rt.directions).max() < 1.0
    rt30 = retarget(bvh.resample(motion, 30.0), b, frames=slice(0, None, 10))
    posed = b.pose(rt30.rotations, rt30.root)
    assert _angles(posed.tails[:, idx] - posed.heads[:, idx], rt30.directions).max() < 1.0
    np.testing.assert_allclose(posed.heads, rig_points(b, rt30.rotations, rt30.root)[0], atol=1e-4)


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, axis=-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@anny
@needs_clips
@pytest.mark.parametrize("clip", CLIPS)
def test_left_and_right_are_the_bvh_own(bodies, clip):
    """The body's left wrist, knee, ankle is nearer the BVH joint the file names Left... than the Right one."""
    from reebpose.synth.retarget import retarget, rig_points

    b = bodies["default"]
    motion = bvh.resample(bvh.read_bvh(MOCAP / f"{clip}.bvh"), 30.0)
    rt = retarget(motion, b)
    joints = b.joints(*rig_points(b, rt.rotations, rt.root))
    bvh_index = {n: j for j, n in enumerate(rt.bvh_names)}
    own = {"wrist": ("LeftHand", "LeftWrist"), "knee": ("LeftLeg", "LeftKnee"), "ankle": ("LeftFoot", "LeftAnkle")}
    for part, candidates in own.items():
        left_name = next(n for n in candidates if n in bvh_index)
        right_name = left_name.replace("Left", "Right")
        L, R = rt.bvh_joints[:, bvh_index[left_name]], rt.bvh_joints[:, bvh_index[right_name]]
        apart = np.linalg.norm(L - R, axis=1) > 0.25
        mine = joints[apart, JOINT_INDEX[f"left_{part}"]]
        assert apart.sum() > 10
        assert np.all(np.linalg.norm(mine - L[apart], axis=1) < np.linalg.norm(mine - R[apart], axis=1)), part


@anny
@needs_clips
def test_hip_offset_bones_stay_rigid_with_the_pelvis(bodies):
    from reebpose.synth.retarget import retarget, rig_points

    b = bodies["tall_heavy"]
    rt = retarget(bvh.resample(bvh.read_bvh(MOCAP / "cmu_05_06.bvh"), 30.0), b)
    heads, _ = rig_points(b, rt.rotations, rt.root)
    width = np.linalg.norm(heads[:, b.bone("LeftUpLeg")] - heads[:, b.bone("RightUpLeg")], axis=1)
    np.testing.assert_allclose(width, np.linalg.norm(b.rest_heads[b.bone("LeftUpLeg")] - b.rest_heads[b.bone("RightUpLeg")]), atol=1e-9)
    np.testing.assert_allclose(rt.rotations[:, b.bone("LHipJoint")], rt.rotations[:, 0], atol=1e-12)


@anny
@needs_clips
def test_aligning_the_hip_offset_bones_pushes_the_legs_into_each_other(bodies):
    """The known pitfall, measured: laid along the actor's offsets, anny's thighs swing inward and collide."""
    from reebpose.synth.retarget import retarget, rig_points

    b = bodies["default"]
    motion = bvh.resample(bvh.read_bvh(MOCAP / "cmu_55_01.bvh"), 30.0)
    overlap, knees = {}, {}
    for align in (False, True):
        rt = retarget(motion, b, align_hip_offsets=align, frames=slice(0, None, 40))
        posed = b.pose(rt.rotations, rt.root)
        overlap[align] = [_overlap_cm3(Mesh(v, b.faces)) for v in posed.vertices]
        heads, _ = rig_points(b, rt.rotations, rt.root)
        knees[align] = np.median(np.linalg.norm(heads[:, b.bone("LeftLeg")] - heads[:, b.bone("RightLeg")], axis=1))
    assert knees[True] < knees[False] - 0.03
    assert sum(overlap[True]) > 10 * max(sum(overlap[False]), 1.0)


def _overlap_cm3(mesh: Mesh) -> float:
    lo = mesh.vertices.min(axis=0) - 0.02
    grid = Grid(lo, 0.01, tuple(np.ceil((mesh.vertices.max(axis=0) - lo) / 0.01).astype(int) + 2))
    return float(np.count_nonzero(winding_numbers(mesh, grid) >= 2))  # 1 cm3 voxels


# --- a rendered CMU sequence (the shared session fixture) --------------------------------------
@anny
@needs_clips
def test_sequence_directory_reads_back_with_tips(cmu_sequence):
    from reebpose.io.sequence import SequenceDir

    seq = SequenceDir(cmu_sequence)
    assert len(seq) == 30 and seq.info.fps == 30.0 and seq.info.up == "z" and seq.info.voxel_size == 0.01
    assert len(seq.cameras) == 8 and {(c.width, c.height) for c in seq.cameras} == {(640, 480)}
    gt = seq.ground_truth
    assert gt.joints.shape == (30, 15, 3) and gt.tips.shape == (30, 5, 3)
    report = json.loads((cmu_sequence / "synth.json").read_text())
    assert len(report["self_overlap_cm3"]) == 30 and min(report["self_overlap_cm3"]) >= 0
    import trimesh

    from reebpose.io.meshes import read_mesh

    mesh = read_mesh(cmu_sequence / "meshes" / "000029.ply")
    assert trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_watertight


@anny
@needs_clips
def test_gt_joints_lie_inside_or_within_3cm_of_the_body(cmu_sequence):
    from scipy.spatial import cKDTree

    from reebpose.io.meshes import read_mesh
    from reebpose.io.voxels import read_npz

    gt = json.loads((cmu_sequence / "ground_truth.json").read_text())
    for i in range(0, 30, 3):
        mesh = read_mesh(cmu_sequence / "meshes" / f"{i:06d}.ply")
        body = read_npz(cmu_sequence / "body_voxels" / f"{i:06d}.npz")
        joints = np.array(gt["frames"][i])
        idx = np.round((joints - body.origin) / body.spacing).astype(int)
        ok = np.all((idx >= 0) & (idx < body.shape), axis=1)
        inside = np.zeros(len(joints), dtype=bool)
        inside[ok] = body.occupancy[tuple(idx[ok].T)]
        near = cKDTree(mesh.vertices).query(joints)[0] <= 0.03  # nearest vertex: an upper bound of the distance
        assert np.all(inside | near), [n for n, good in zip(gt["joint_names"], inside | near) if not good]
        tips = np.array(gt["tips"][i])
        assert cKDTree(mesh.vertices).query(tips)[0].max() < 1e-4  # the tips are points of the surface


@anny
@needs_clips
def test_carved_hull_contains_the_body(cmu_sequence):
    """>= 98% of the body's own voxels (the mesh voxelised directly, on the carving grid) are in the hull."""
    from reebpose.io.meshes import read_mesh
    from reebpose.io.sequence import SequenceDir
    from reebpose.io.voxels import read_npz
    from reebpose.voxelize import voxelize_mesh

    seq = SequenceDir(cmu_sequence)
    grid = seq.info.grid
    for i in range(0, 30, 5):
        mesh = read_mesh(cmu_sequence / "meshes" / f"{i:06d}.ply")
        hull = read_npz(cmu_sequence / "voxels" / f"{i:06d}.npz")
        body = read_npz(cmu_sequence / "body_voxels" / f"{i:06d}.npz")  # winding >= 1: the union, overlaps included
        w = winding_numbers(mesh, body.grid)
        parity = voxelize_mesh(mesh, grid.spacing, body.grid)  # the io voxeliser: inside = odd crossings
        np.testing.assert_array_equal(parity.occupancy, w % 2 == 1)  # two implementations, one answer
        np.testing.assert_array_equal(body.occupancy, w >= 1)
        h = {tuple(k) for k in np.round((hull.points - grid.origin) / grid.spacing).astype(int)}
        b = np.round((body.points - grid.origin) / grid.spacing).astype(int)
        np.testing.assert_allclose(body.origin, grid.origin + grid.spacing * np.round((body.origin - grid.origin) / grid.spacing), atol=1e-9)  # on the lattice
        contained = np.mean([tuple(k) in h for k in b])
        assert contained >= 0.98, f"frame {i}: hull holds {contained:.1%} of the body's voxels"
        assert hull.count < 4 * body.count  # 8 cameras carve most of the free space away


@anny
@needs_clips
def test_silhouettes_are_the_projection_of_the_mesh(cmu_sequence):
    """Pixel centres tested by ray casting against the mesh agree with the centre-sampled rendering,
    and the written (conservative) masks hold every centre-covered pixel and every vertex."""
    from scipy.ndimage import binary_dilation

    from reebpose.io.images import read_mask
    from reebpose.io.meshes import read_mesh
    from reebpose.io.sequence import SequenceDir

    seq = SequenceDir(cmu_sequence)
    mesh = read_mesh(cmu_sequence / "meshes" / "000010.ply")
    tri = mesh.vertices[mesh.faces]
    rng = np.random.default_rng(1)
    for cam in list(seq.cameras)[::3]:
        written = read_mask(cmu_sequence / "silhouettes" / cam.name / "000010.png")
        centres = render_silhouette(mesh, cam, conservative=False)
        assert not np.any(centres & ~written)
        uv, _ = cam.project(mesh.vertices)
        px = np.round(uv).astype(int)
        assert written[px[:, 1], px[:, 0]].all()  # every vertex lands inside
        ys, xs = np.nonzero(binary_dilation(centres, iterations=6))
        pick = rng.choice(len(xs), size=min(150, len(xs)), replace=False)
        rays = np.linalg.solve(cam.K, np.stack([xs[pick], ys[pick], np.ones(len(pick))])).T @ cam.R
        hit = np.array([_ray_hits(cam.centre, r, tri) for r in rays])
        assert np.mean(hit == centres[ys[pick], xs[pick]]) >= 149 / 150  # a ray through a shared edge may slip


def _ray_hits(origin: np.ndarray, direction: np.ndarray, tri: np.ndarray) -> bool:
    """Moeller-Trumbore: does the ray meet any of the triangles (T, 3, 3) in front of its origin?"""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tri[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    return bool(np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)))


@anny
@needs_clips
def test_contact_sheet_shows_left_red_and_right_blue(cmu_sequence):
    from PIL import Image

    img = np.asarray(Image.open(cmu_sequence / "contact_sheet.png").convert("RGB")).astype(int)
    assert img.shape[0] > 200 and img.shape[1] > 600
    red = (img[..., 0] > 200) & (img[..., 2] < 80)
    blue = (img[..., 2] > 200) & (img[..., 0] < 80)
    assert red.sum() > 100 and blue.sum() > 100


@anny
@needs_clips
def test_cached_sequence_renders_once(cmu_sequence, synth_sequence):
    t = time.perf_counter()
    assert synth_sequence("cmu_05_06", slice(0, 30)) == cmu_sequence
    assert time.perf_counter() - t < 2.0


@anny
@needs_clips
def test_cli_synth_writes_a_small_sequence(tmp_path, capsys):
    from reebpose import cli

    out = tmp_path / "seq"
    args = ["synth", "cmu_131_03", "-o", str(out), "--frames", "0:4:2", "--cameras", "2", "--width", "160",
            "--height", "120", "--body", "tall_heavy", "--no-progress", "--no-write-meshes"]
    assert cli.main(args) == 0
    assert "self-intersection:" in capsys.readouterr().out
    info = json.loads((out / "sequence.json").read_text())
    assert info["frames"] == 2 and (out / "silhouettes" / "cam1" / "000001.png").is_file()
    assert info["fps"] == 15.0  # every second frame of the 30 fps motion: its times stay the motion's
    assert json.loads((out / "synth.json").read_text())["body"] == "tall_heavy"
    assert cli.main(["synth", "cmu_131_03", "-o", str(out), "--frames", "a:b"]) == 1
    assert "--frames must look like A:B" in capsys.readouterr().err
    assert cli.main(["synth", "cmu_131_03", "-o", str(out), "--frames", "300:360:6"]) == 1  # past the clip's end
    err = capsys.readouterr().err
    assert "cmu_131_03.bvh: frames 300:360:6 select nothing of its 276 frames at 30 fps (0:276 is all of them)" in err


# --- the bundled sample ------------------------------------------------------------------------
@pytest.mark.skipif(not (SAMPLE / "sequence.json").is_file(), reason="the sample is not built")
def test_bundled_sample_is_small_complete_and_ours():
    from reebpose.io.sequence import SequenceDir
    from reebpose.synth import sample_dir

    assert sample_dir() == SAMPLE
    size = sum(p.stat().st_size for p in SAMPLE.rglob("*") if p.is_file())
    assert size <= 5_000_000
    seq = SequenceDir(SAMPLE, source="silhouettes")
    assert len(seq) == 121 and len(seq.cameras) == 8 and seq.info.fps == 30.0
    assert seq.ground_truth.tips is not None
    assert json.loads((SAMPLE / "synth.json").read_text())["source"] == "reebpose routine"
    assert seq.frame(60).silhouettes[0].any()


@anny
def test_a_file_in_smpl_names_poses_the_body_as_its_motionbuilder_twin(bodies):
    from reebpose.synth.retarget import retarget

    m = routine()
    want, got = retarget(m, bodies["default"], frames=slice(0, 60, 10)), retarget(_renamed(m, CONVENTIONS["SMPL"]), bodies["default"], frames=slice(0, 60, 10))
    assert got.mapped == want.mapped
    np.testing.assert_allclose(got.rotations, want.rotations, atol=1e-12)
    np.testing.assert_allclose(got.root, want.root, atol=1e-12)
