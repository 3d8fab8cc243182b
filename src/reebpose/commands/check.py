"""reebpose check: read every frame of an input and report the bad ones."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ReebposeError
from ..io import SequenceDir, load_frame
from ..io.sequence import SOURCES

NAME = "check"
HELP = """Check that INPUT can be read, without estimating anything.

INPUT is a sequence directory (every frame is read, one at a time, plus cameras.json and
ground_truth.json) or one frame file (.npz, .npy with --voxel-size, .binvox, or a mesh
with --voxel-size). Each bad frame is printed with its file and what is wrong; the exit
code is 1 when anything is bad."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="a sequence directory or a single-frame file")
    parser.add_argument("--voxel-size", type=float, default=None, help="voxel edge in metres, for .npy grids and meshes")
    parser.add_argument("--source", choices=SOURCES, default=None, help="what a sequence's frames are read from (default: the first present)")


def run(args: argparse.Namespace) -> int:
    path = Path(args.input)
    if not path.is_dir():
        frame = load_frame(path, voxel_size=args.voxel_size)
        print(f"{path}: ok: {frame.voxels.count} voxels of {frame.voxels.spacing:g} m, grid {frame.voxels.shape}")
        return 0
    seq = SequenceDir(path, source=args.source)
    bad = 0
    for i in range(len(seq)):
        try:
            seq.frame(i)
        except ReebposeError as exc:
            bad += 1
            print(f"frame {i}: {exc}", file=sys.stderr)
    gt = seq.ground_truth
    truth = "with ground_truth.json" if gt is not None else "no ground truth"
    print(f"{path}: {len(seq)} frames from {seq.source}/, {bad} bad, {truth}")
    return 1 if bad else 0
