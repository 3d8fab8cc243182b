"""reebpose synth: render a motion onto the anny body in a virtual camera studio."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..config import ShadeParams, SynthParams
from ..errors import InputError
from . import add_params, params_from

OVERLAP_NOTE_CM3 = 10.0  # a body overlapping itself by less than this is skin folding at a joint, not limbs colliding
NAME = "synth"
HELP = """Render realistic test data: a BVH motion on the anny body, seen by a ring of cameras.

BVH is a .bvh file, the name of a shared CMU clip (cmu_05_06, cmu_131_03, cmu_55_01;
see REEBPOSE_MOCAP), or "routine" (the project's own keyframed dance, as in the bundled sample).
Writes the sequence directory SEQ: sequence.json, cameras.json, silhouettes/, voxels/
(when the visual hull is installed), ground_truth.json (15 joints + 5 body tips),
meshes/, body_voxels/, synth.json and contact_sheet.png. With --color also images/CAM/NNNNNN.png
(the body shaded in a furnished room, sensor noise) and backgrounds/CAM.png (the clean plates):
  reebpose silhouettes SEQ --images SEQ/images --backgrounds SEQ/backgrounds"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bvh", metavar="BVH", help='a .bvh file, a shared clip name, or "routine"')
    parser.add_argument("-o", "--output", required=True, metavar="SEQ", help="the sequence directory to write")
    parser.add_argument("--frames", default=None, metavar="A:B[:S]",
                        help="frames of the motion resampled to --fps (python slice; default all)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_params(parser, SynthParams)
    add_params(parser, ShadeParams)


def parse_frames(text: str | None) -> slice | None:
    """'A:B' or 'A:B:S' (any part may be empty) -> slice; None -> None (all frames)."""
    if text is None:
        return None
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        return slice(*(int(p) if p.strip() else None for p in parts))
    except ValueError:
        raise InputError(f"--frames must look like A:B or A:B:S with whole numbers, got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    from ..synth.sequence import clip_path, render_sequence

    params = params_from(args, SynthParams)
    frames = parse_frames(args.frames)
    if args.bvh == "routine":
        from ..synth.motion import routine

        source = routine()
    elif Path(args.bvh).suffix.lower() == ".bvh" or Path(args.bvh).exists():
        source = Path(args.bvh)
        if not source.is_file():
            raise InputError(f"{source}: no such BVH file")
    else:
        source = clip_path(args.bvh)
    out = render_sequence(source, args.output, params, frames, progress=not args.no_progress,
                          shade=params_from(args, ShadeParams))
    report = json.loads((out / "synth.json").read_text())
    overlap = np.asarray(report["self_overlap_cm3"])
    print(f"wrote {out}: {len(overlap)} frames, {report['seconds_per_frame']} s per frame; look at {out / 'contact_sheet.png'}")
    print(f"self-intersection: {int(np.sum(overlap > OVERLAP_NOTE_CM3))} of {len(overlap)} frames overlap by more than "
          f"{OVERLAP_NOTE_CM3:g} cm3 (max {overlap.max():g} cm3 at frame {int(overlap.argmax())}); per frame in synth.json")
    return 0
