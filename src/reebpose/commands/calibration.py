"""reebpose calibration: import a studio's calibration into cameras.json, or check it against silhouettes."""

from __future__ import annotations

import argparse

import numpy as np

from ..config import CalibCheckParams
from ..errors import FormatError
from . import add_params, params_from

NAME = "calibration"
HELP = """Import a camera calibration into cameras.json, or check a sequence's calibration.

  reebpose calibration import opencv intri.yml extri.yml [--size 1280x720] -o cameras.json
  reebpose calibration import projection DIR_OR_FILES... --size 640x480 -o cameras.json
  reebpose calibration import colmap cameras.txt images.txt -o cameras.json
  reebpose calibration check SEQ

import: OpenCV FileStorage YAML (intri.yml/extri.yml: K, dist, R (Rodrigues) or Rot, T per
camera), plain 3x4 projection matrices (one NAME.txt per camera), or COLMAP's text model.
--size WxH gives the image size where the files have none.

check: carves the hull of a few frames, with every camera and with each camera left out,
and prints how much of each silhouette the hull explains; names a camera whose calibration
is off. Exit code 0 when the cameras agree, 3 when they do not."""

FORMATS = ("opencv", "projection", "colmap")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    imp = sub.add_parser("import", help="read a calibration into cameras.json")
    imp.add_argument("format", choices=FORMATS)
    imp.add_argument("files", nargs="+", help="opencv: INTRI EXTRI; projection: a directory or files; colmap: CAMERAS IMAGES (or the model directory)")
    imp.add_argument("-o", "--output", required=True, help="the cameras.json to write")
    imp.add_argument("--size", help="image size WIDTHxHEIGHT, where the files give none")
    chk = sub.add_parser("check", help="check a sequence's cameras.json against its silhouettes")
    chk.add_argument("sequence", help="a sequence directory with cameras.json, silhouettes/ and the grid in sequence.json")
    add_params(chk, CalibCheckParams)


def run(args: argparse.Namespace) -> int:
    if args.action == "import":
        return _import(args)
    return _check(args)


def _import(args: argparse.Namespace) -> int:
    from ..io.cameras import write_cameras

    size = _size(args.size)
    files = args.files
    if args.format == "opencv":
        from ..io.calib_opencv import read_opencv

        _count(files, 2, "opencv: give INTRI.yml and EXTRI.yml")
        cameras = read_opencv(files[0], files[1], size)
    elif args.format == "projection":
        from ..io.calib_projection import read_projections

        if size is None:
            raise FormatError("projection matrices carry no image size: give --size WIDTHxHEIGHT")
        cameras = read_projections(files[0] if len(files) == 1 else files, size)
    else:
        from ..io.calib_colmap import read_colmap

        if len(files) == 1:
            files = [files[0], files[0]]
        _count(files, 2, "colmap: give cameras.txt and images.txt (or the model directory)")
        cameras = read_colmap(files[0], files[1])
    path = write_cameras(cameras, args.output)
    print(f"wrote {len(cameras)} cameras ({', '.join(cameras.names)}) to {path}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from ..calibcheck import camera_layout, check_calibration
    from ..io.sequence import SequenceDir

    params = params_from(args, CalibCheckParams)
    seq = SequenceDir(args.sequence, source="silhouettes")
    grid = seq.info.grid
    if grid is None:
        raise FormatError(f"{seq.path / 'sequence.json'}: the check needs \"voxel_size\" and \"bounds\" (the capture volume)")
    picks = np.unique(np.linspace(0, len(seq) - 1, max(1, min(params.frames, len(seq)))).round().astype(int))
    frames = [seq.frame(int(i)).silhouettes for i in picks]
    report = check_calibration(seq.cameras, frames, grid, params)
    print(f"frames {picks.tolist()} of {len(seq)}")
    print(report.table())
    print(camera_layout(seq.cameras, grid, seq.info.up_vector, params))
    return 0 if report.suspect is None and report.explained.min() >= params.consistent_share else 3


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise FormatError(f"--size must be WIDTHxHEIGHT in pixels, e.g. 640x480, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise FormatError(f"--size must be positive, got {text!r}")
    return w, h


def _count(files: list[str], n: int, what: str) -> None:
    if len(files) != n:
        raise FormatError(f"{what}; got {len(files)} path(s): {files}")
