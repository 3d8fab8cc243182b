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
from reebpose.core import JOINT_INDEX, JOINT_NAMES, Cylinder, Mesh, Pose, ReebGraph, Voxels
from reebpose.errors import FormatError, InputError
from reebpose.viz import scene as scene_mod
from reebpose.viz.scene import coarse_shell, decimate_mesh, read_scene_dir, read_scene_frame, write_scene_frame
from reebpose.viz.viewer import export_html, guess_up, make_server, viewer_data, viewer_html

FAILED_FRAME = 3
N_FRAMES = 6


# --- a stick figure raising its arms, z up --------------------------------------------------
def stick_joints(t: float) -> np.ndarray:
    """(15, 3) joints; t in [0, 1] lifts the arms sideways from hanging (0) to 150 degrees (1)."""
    j = {"pelvis": (0, 0, 1.0), "neck": (0, 0, 1.5), "head": (0, 0, 1.78),
         "left_hip": (0, 0.1, 0.95), "left_knee": (0.02, 0.1, 0.52), "left_ankle": (0, 0.1, 0.08),
         "right_hip": (0, -0.1, 0.95), "right_knee": (0.02, -0.1, 0.52), "right_ankle": (0, -0.1, 0.08),
         "left_shoulder": (0, 0.19, 1.46), "right_shoulder": (0, -0.19, 1.46)}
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
    records = []
    for i in range(frames):
        if i == FAILED_FRAME:
            records.append({"index": i, "status": "failed", "error": "no person found: the voxel grid is empty"})
            continue
        pose = stick_pose(i / (frames - 1))
        records.append({"index": i, "status": "ok", "joints": pose.joints.tolist(), "coverage": pose.coverage,
                        "cylinders": [{"name": c.name, "start": c.start.tolist(), "end": c.end.tolist(), "radius": c.radius}
                                      for c in pose.cylinders]})
        if with_scene:
            voxels = stick_voxels(pose)
            write_scene_frame(out, i, voxels=voxels, mesh=stick_mesh(voxels), graph=stick_graph(pose))
    out.mkdir(parents=True, exist_ok=True)
    (out / "poses.json").write_text(json.dumps({"format": "reebpose-poses", "version": 1, "joint_names": list(JOINT_NAMES),
                                                "fps": 10.0, "frames": records}))
    return out


@pytest.fixture(scope="module")
def stick_out(tmp_path_factory) -> Path:
    return write_stick_output(tmp_path_factory.mktemp("viewer") / "OUT")
