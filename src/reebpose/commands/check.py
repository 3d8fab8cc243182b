"""reebpose check: read every frame of an input and report the bad ones."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import FormatError, ReebposeError
from ..io import SequenceDir, load_frame
from ..io.sequence import SOURCES

NAME = "check"
HELP = """Check that INPUT can be read, without estimating anything.

INPUT is a sequence directory (every frame is read, one at a time, plus cameras.json and
ground_truth.json) or one frame file (.npz, .npy with --voxel-size, .binvox, or a mesh
with --voxel-size). Each bad frame is printed with its file and what is wrong (voxels in other
units than metres too); the exit code is 1 when anything is bad. Frames whose silhouettes touch
their image's edge (the person may be cropped in that view) are printed as warnings. With
cameras.json and the capture volume's bounds, it also says how many distinct lines of sight
the cameras give (two cameras facing each other see mirror-image silhouettes)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="a sequence directory or a single-frame file")
    parser.add_argument("--voxel-size", type=float, default=None, help="voxel edge in metres, for .npy grids and meshes")
    parser.add_argument("--source", choices=SOURCES, default=None, help="what a sequence's frames are read from (default: the first present)")


def run(args: argparse.Namespace) -> int:
    path = Path(args.input)
    if not path.is_dir():
        frame = load_frame(path, voxel_size=args.voxel_size)
        try:
            frame_warning(frame)
        except ReebposeError as exc:
            raise type(exc)(f"{path}: {exc}") from exc
        print(f"{path}: ok: {frame.voxels.count} voxels of {frame.voxels.spacing:g} m, grid {frame.voxels.shape}")
        return 0
    seq = SequenceDir(path, source=args.source, missing_ok=True)  # a missing frame is a bad frame, named below
    if seq.frames_count_wrong():  # not dropped frames: "frames" is wrong
        raise FormatError(seq.missing)
    bad = warned = 0
    for i in range(len(seq)):
        try:
            warning = frame_warning(seq.frame(i), seq.info.up_vector)
        except ReebposeError as exc:
            bad += 1
            print(f"frame {i}: {exc}", file=sys.stderr)
            continue
        if warning:
            warned += 1
            print(f"frame {i}: warning: {warning}", file=sys.stderr)
    gt = seq.ground_truth
    truth = "with ground_truth.json" if gt is not None else "no ground truth"
    print(f"{path}: {len(seq)} frames from {seq.source}/, {bad} bad, {warned} with warnings, {truth}")
    if seq.cameras is not None and seq.info.grid is not None:
        from ..calibcheck import camera_layout  # here, as in `calibration check`: not every command's start-up

        print(camera_layout(seq.cameras, seq.info.grid, seq.info.up_vector))
    if seq.missing:
        print(f"{seq.missing}: reebpose estimate stops on missing files unless given --skip-missing", file=sys.stderr)
    return 1 if bad else 0


def frame_warning(frame, up=None) -> str:
    """What reading alone can tell is wrong with a frame: voxels in other units than metres raise
    (``health.check_units``); silhouettes that touch their image's edge give a warning (``health.view_check``)."""
    from ..health import check_units, measure_parts, view_check

    if frame.voxels is not None:
        check_units(measure_parts(frame.voxels, up=up)[1])  # the readers refuse empty voxels already
    if frame.silhouettes is not None and frame.cameras is not None:
        return view_check(frame.cameras, frame.silhouettes).get("warning", "")
    return ""
