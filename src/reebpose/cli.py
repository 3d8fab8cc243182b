"""The ``reebpose`` command line: ``main(argv) -> int``.

Each subcommand lives in its own module under ``reebpose.commands`` with
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
A ``ReebposeError`` becomes a one-line message on stderr and exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from .errors import ReebposeError

#: Subcommands listed first in ``--help``, in this order; any other module in
#: ``reebpose.commands`` that defines ``NAME`` follows, alphabetically.
FIRST: tuple[str, ...] = ("demo", "estimate", "synth", "evaluate", "view", "bench")


def command_modules() -> list[str]:
    """The subcommand modules: every module of ``reebpose.commands`` with a ``NAME``."""
    from . import commands

    names = [m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_")]
    found = [n for n in names if hasattr(importlib.import_module(f"reebpose.commands.{n}"), "NAME")]
    return sorted(found, key=lambda n: (FIRST.index(n) if n in FIRST else len(FIRST), n))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reebpose",
        description="Markerless motion capture from 3D shape: voxels, silhouettes or meshes -> 15 joints, BVH, JSON, CSV.",
    )
    parser.add_argument("--version", action="version", version=f"reebpose {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in command_modules():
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
