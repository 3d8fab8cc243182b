"""The ``reebpose`` command line: ``main(argv) -> int``.

Each subcommand lives in its own module under ``reebpose.commands`` with
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
A ``ReebposeError`` becomes a one-line message on stderr and exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .errors import ReebposeError

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "estimate",
    "silhouettes",
    "calibration",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reebpose",
        description="Markerless motion capture from 3D shape: voxels, silhouettes or meshes -> 15 joints, BVH, JSON, CSV.",
    )
    parser.add_argument("--version", action="version", version=f"reebpose {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"reebpose.commands.{name}")
        p = sub.add_parser(
            module.NAME,
            help=module.HELP.splitlines()[0],
            description=module.HELP,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _version() -> str:
    from . import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except ReebposeError as exc:
        print(f"reebpose {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"reebpose {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
