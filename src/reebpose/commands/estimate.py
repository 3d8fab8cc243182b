"""reebpose estimate: the main job."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..config import (
    BodyParams,
    BvhParams,
    FitParams,
    GeodesicParams,
    HealthParams,
    HullParams,
    ReebParams,
    SurfaceParams,
)
from ..core import WORLD_AXES
from . import add_params, params_from
from .sequence_flags import add_sequence_arguments, sequence_options

NAME = "estimate"
HELP = """Estimate the pose of every frame of INPUT and write it to OUT.

INPUT is a sequence directory (sequence.json with voxels/, silhouettes/ + cameras.json,
or meshes/; see formats.md), or one frame: a voxel .npz, a .npy bool grid (with
--voxel-size), a .binvox, or a mesh .ply/.obj/.off/.stl (voxelised at --voxel-size).

OUT gets poses.json (15 joints, cylinders, coverage E_f and status per frame),
poses.csv, poses.bvh (the fitted model as a Biovision hierarchy), body.json (the body
model used), frames/NNNNNN.json (one file per finished frame: --resume continues from
them) and scene/NNNNNN.json (what `reebpose view OUT` draws). A frame that cannot be
fitted is marked "failed" with its reason; the other frames go on."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="a sequence directory or a single-frame file")
    parser.add_argument("-o", "--output", required=True, help="output directory")
    parser.add_argument("--method", choices=("improved", "paper", "baseline"), default=FitParams.method,
                        help="improved (default): our fit; paper: the paper as written; baseline: the paper's "
                             "voxel-only tracker, each frame from the previous pose")
    parser.add_argument("--body", metavar="BODY.json", default=None,
                        help="the body model's sizes (format reebpose-body, as written to OUT/body.json); "
                             "default: scaled to the person's height measured from the data")
    parser.add_argument("--voxel-size", type=float, default=None,
                        help="metres per voxel for a .npy grid or a mesh input")
    parser.add_argument("--source", choices=("voxels", "silhouettes", "meshes"), default=None,
                        help="which input of a sequence directory to use (default: voxels/, else silhouettes/, else meshes/)")
    parser.add_argument("--up", choices=WORLD_AXES, default=None,
                        help="the world's up axis, for a single-frame file or a sequence whose sequence.json gives none "
                             "(default there: found from the person, the waist-to-head direction; a file: none); "
                             "-x, -y, -z for a world whose axis points down, written --up=-y")
    parser.add_argument("--no-scene", dest="scene", action="store_false",
                        help="do not write scene/ for the viewer (saves ~0.15 s a frame)")
    add_sequence_arguments(parser)
    for cls in (HullParams, SurfaceParams, GeodesicParams, ReebParams, HealthParams):
        add_params(parser, cls)
    add_params(parser, FitParams, skip=("method",))
    add_params(parser, BvhParams, prefix="bvh_")
    add_params(parser, BodyParams, prefix="body_")


def pipeline_params(args: argparse.Namespace):
    from ..pipeline import PipelineParams

    return PipelineParams(hull=params_from(args, HullParams), surface=params_from(args, SurfaceParams),
                          geodesic=params_from(args, GeodesicParams), reeb=params_from(args, ReebParams),
                          fit=params_from(args, FitParams, method=args.method), health=params_from(args, HealthParams),
                          body=params_from(args, BodyParams))


def run(args: argparse.Namespace) -> int:
    from .. import jobs

    params = pipeline_params(args)
    bvh = params_from(args, BvhParams)
    source = Path(args.input)
    if source.is_dir():
        options = sequence_options(args)
        summary = jobs.estimate_sequence(source, args.output, params, args.body, sequence=options.pop("params"),
                                         scene=args.scene, bvh=bvh, frame_source=args.source, up_axis=args.up, **options)
        return 0 if summary.done + summary.skipped > 0 or summary.frames == 0 else 1  # a resume with all done succeeds
    result = jobs.estimate_file(source, args.output, params, args.body, args.voxel_size, scene=args.scene, bvh=bvh,
                                up_axis=args.up)
    if result.ok:
        print(f"{source}: ok, coverage {result.pose.coverage:.3f} -> {args.output}/poses.json", file=sys.stderr)
        return 0
    print(f"{source}: failed: {result.error}", file=sys.stderr)
    return 1
