"""The sequence runner's flags, for any subcommand that runs a whole sequence (``reebpose estimate``)."""

from __future__ import annotations

import argparse
from typing import Any

from ..config import SequenceParams
from . import add_params, params_from


def add_sequence_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--retries``, ... (from ``SequenceParams``), ``--scheduler ADDRESS`` and ``--resume``."""
    add_params(parser, SequenceParams)
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="run the frames on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://10.0.0.5:8786) "
                             "instead of local processes; needs pip install 'reebpose[dask]'")
    parser.add_argument("--resume", action="store_true",
                        help="keep the frames the output directory already holds and estimate only the rest")
    parser.add_argument("--no-progress", dest="progress", action="store_false",
                        help="no progress bar and no summary on stderr")


def sequence_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of ``run_sequence`` the flags gave: params, scheduler, resume, progress."""
    return {"params": params_from(args, SequenceParams), "scheduler": args.scheduler, "resume": args.resume,
            "progress": args.progress}
