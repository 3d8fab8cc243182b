"""reebpose estimate: the main job."""

from __future__ import annotations

import argparse

from ..errors import ReebposeError

NAME = "estimate"
HELP = """Estimate the pose of every frame of INPUT and write OUT/poses.json, poses.csv, poses.bvh.

INPUT is a sequence directory (sequence.json with silhouettes/, voxels/ or meshes/),
or one frame: a voxel .npz, a .npy bool grid (with --voxel-size), a .binvox,
or a mesh .ply/.obj/.off/.stl (voxelised at --voxel-size)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="a sequence directory or a single-frame file")
    parser.add_argument("-o", "--output", required=True, help="output directory")


def run(args: argparse.Namespace) -> int:
    raise ReebposeError("estimate: the pose fit is not built yet")
