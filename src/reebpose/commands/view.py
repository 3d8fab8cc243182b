"""reebpose view: the interactive 3-D viewer of an output directory."""

from __future__ import annotations

import argparse

NAME = "view"
HELP = """Show OUT in a 3-D viewer in the browser: voxels or surface, Reeb graph, cylinders, joints, timeline.

Reads OUT/poses.json and, when the pipeline wrote them, OUT/scene/NNNNNN.json.
With --export FILE it writes one self-contained HTML page (works offline, no server) and exits;
otherwise it serves the page on http://127.0.0.1:PORT/ until Ctrl-C and opens the browser
(unless --no-browser)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("output", metavar="OUT", help="an output directory of 'reebpose estimate'")
    parser.add_argument("--port", type=int, default=8000, help="local port to serve on; 0 = any free port (default: 8000)")
    parser.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    parser.add_argument("--export", metavar="FILE", help="write a self-contained viewer.html here and exit")
    parser.add_argument("--up", choices=("x", "y", "z"), help="the world's up axis (default: guessed from the skeleton)")


def run(args: argparse.Namespace) -> int:
    from ..viz.viewer import export_html, serve

    if args.export:
        path = export_html(args.output, args.export, up=args.up)
        print(f"reebpose view: wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
        return 0
    serve(args.output, port=args.port, open_browser=not args.no_browser, up=args.up)
    return 0
