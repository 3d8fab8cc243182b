"""reebpose view: the interactive 3-D viewer of an output directory."""

from __future__ import annotations

import argparse

from ..config import ViewerParams
from ..core import WORLD_AXES
from . import add_params, params_from

NAME = "view"
HELP = """Show OUT in a 3-D viewer in the browser: voxels or surface, Reeb graph, cylinders, joints, timeline.

Reads OUT/poses.json and, when the pipeline wrote them, OUT/scene/NNNNNN.json
(--truth SEQ/ground_truth.json adds the true joints and each frame's error).
With --export FILE it writes one self-contained HTML page (works offline, no server) and exits;
otherwise it serves the page on http://127.0.0.1:PORT/ until Ctrl-C and opens the browser
(unless --no-browser)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("output", metavar="OUT", help="an output directory of 'reebpose estimate'")
    parser.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    parser.add_argument("--export", metavar="FILE", help="write a self-contained viewer.html here and exit")
    parser.add_argument("--up", choices=WORLD_AXES, help="the world's up axis (default: guessed from the skeleton; "
                        "-x, -y, -z for a world whose axis points down, written --up=-y)")
    parser.add_argument("--truth", metavar="GROUND_TRUTH_JSON",
                        help="also draw these true joints (a sequence's ground_truth.json) and each frame's error")
    parser.add_argument("--frames", metavar="START:STOP[:STEP]", type=frame_slice,
                        help="show only these frames of poses.json, as a Python slice (e.g. 0:300:2; default: all)")
    add_params(parser, ViewerParams)


def frame_slice(text: str) -> slice:
    """``"START:STOP[:STEP]"`` (any part may be empty) -> slice; a bad one is a usage error."""
    parts = text.split(":")
    if not 2 <= len(parts) <= 3:
        raise argparse.ArgumentTypeError(f"expected START:STOP or START:STOP:STEP, got {text!r}")
    try:
        values = [int(p) if p.strip() else None for p in parts]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected integers in START:STOP[:STEP], got {text!r}") from exc
    if len(values) == 3 and values[2] is not None and values[2] <= 0:
        raise argparse.ArgumentTypeError(f"STEP must be a positive integer, got {values[2]}")
    return slice(*values)


def run(args: argparse.Namespace) -> int:
    from ..io.ground_truth import read_ground_truth
    from ..viz.viewer import export_html, serve

    truth = read_ground_truth(args.truth) if args.truth else None
    if args.export:
        path = export_html(args.output, args.export, up=args.up, frames=args.frames, truth=truth)
        print(f"reebpose view: wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
        return 0
    serve(args.output, port=params_from(args, ViewerParams).port, open_browser=not args.no_browser, up=args.up, frames=args.frames, truth=truth)
    return 0
