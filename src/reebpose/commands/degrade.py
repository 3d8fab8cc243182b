"""reebpose degrade: a degraded copy of a sequence (fewer cameras, noise, wrong calibration, clutter)."""

from __future__ import annotations

import argparse

from ..config import DegradeParams
from . import add_params, params_from

NAME = "degrade"
HELP = """Write SEQ2, a copy of the sequence SEQ as a messier studio would have captured it.

  reebpose degrade SEQ -o SEQ2 [--cameras 4] [--noise 0.05] [--perturb-deg 1 --perturb-cm 1]
                               [--clutter] [--second-person]

SEQ needs silhouettes/ and cameras.json (e.g. from `reebpose synth`; --second-person also
needs its meshes/). Objects are rendered with the true cameras; SEQ2/cameras.json holds the
kept (and perturbed) calibrations and SEQ2/voxels/ is carved with them. ground_truth.json
is copied (the first person); SEQ2/degrade.json records what was done."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", metavar="SEQ", help="the clean sequence directory")
    parser.add_argument("-o", "--output", required=True, metavar="SEQ2", help="the degraded sequence directory to write")
    add_params(parser, DegradeParams)


def run(args: argparse.Namespace) -> int:
    from ..synth.degraded import degrade_sequence

    out = degrade_sequence(args.sequence, args.output, params_from(args, DegradeParams))
    print(f"wrote {out}")
    return 0
