"""reebpose figure: the paper's Fig. 10 for one frame of an output directory."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..core import WORLD_AXES
from ..errors import InputError

NAME = "figure"
HELP = """Draw the paper's Fig. 10 for one frame: voxels | skeleton (Reeb) graph | fitted cylinders.

Reads OUT/scene/NNNNNN.json, which `reebpose estimate` writes for every frame (unless
--no-scene), and writes a PNG (default OUT/fig10_NNNNNN.png). With --truth the true
joints are drawn too. The coverage per frame over a sequence (the paper's Fig. 11) is in
OUT/report.html and in `reebpose demo`'s report, ours against the baseline."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("output_dir", metavar="OUT", help="an output directory of reebpose estimate")
    parser.add_argument("--frame", type=int, default=0, help="frame index (default: 0)")
    parser.add_argument("-o", "--png", default=None, help="the PNG to write (default: OUT/fig10_NNNNNN.png)")
    parser.add_argument("--truth", default=None, metavar="GROUND_TRUTH_JSON", help="also draw these true joints")
    parser.add_argument("--up", choices=WORLD_AXES, default=None,
                        help="the world's up axis, drawn upwards (default: the run's, from run.json or its sequence.json; else z)")


def run(args: argparse.Namespace) -> int:
    from ..io.ground_truth import read_ground_truth
    from ..sequence.store import FrameStore
    from ..viz.fig10 import plot_fig10
    from ..viz.scene import read_scene_frame, scene_path

    path = scene_path(args.output_dir, args.frame)
    if not path.exists():
        raise InputError(f"{path}: no scene file for frame {args.frame}; run `reebpose estimate` without --no-scene")
    scene = read_scene_frame(path)
    voxels = scene.voxels()
    if scene.pose is None or voxels is None:
        raise InputError(f"{path}: frame {args.frame} has no fitted pose or no voxels to draw (a failed frame?)")
    truth = None
    if args.truth:
        gt = read_ground_truth(args.truth)
        truth = gt.joints[args.frame] if args.frame < gt.frames else None
    png = Path(args.png) if args.png else Path(args.output_dir) / f"fig10_{args.frame:06d}.png"
    up = args.up or FrameStore(args.output_dir).run_up() or "z"  # the run's world up (run.json, its sequence.json)
    plot_fig10(voxels, scene.graph, scene.pose, png, up=up, truth=truth, title=f"frame {args.frame}")
    print(f"wrote {png}", file=sys.stderr)
    return 0
