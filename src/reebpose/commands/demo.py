"""reebpose demo: the main job on the bundled sample, our method against the paper's baseline."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "demo"
HELP = """Run reebpose on the bundled sample and write a report.

The sample (shipped with the package) is 121 frames of an authored dance-like routine
(raised arms, hands on hips, a turn, arms crossed, a kick, feet together, a crouch) on the
anny body, seen by 8 cameras. The demo carves the voxels from the silhouettes, estimates
every frame with our method (--method improved) and with the paper's baseline tracker,
compares both with the ground truth, and writes OUT/report.html (self-contained),
OUT/improved/ and OUT/baseline/ (poses.json, poses.csv, poses.bvh) and
OUT/improved/viewer.html (the 3D viewer, opens offline)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", default="reebpose-demo", help="output directory (default: reebpose-demo)")
    parser.add_argument("--workers", type=int, default=0, help="processes for our method (default: all cores)")
    parser.add_argument("--source", choices=("silhouettes", "voxels"), default="silhouettes",
                        help="carve the sample's silhouettes (default) or take its stored voxels")


def run(args: argparse.Namespace) -> int:
    from ..config import FitParams, SequenceParams
    from ..io.ground_truth import read_ground_truth
    from ..io.poses import read_poses_json
    from ..jobs import estimate_sequence
    from ..metrics import evaluate_results
    from ..pipeline import PipelineParams
    from ..synth.sequence import sample_dir
    from ..viz.report import write_report
    from ..viz.viewer import export_html

    seq, out = sample_dir(), Path(args.output)
    truth = read_ground_truth(seq / "ground_truth.json")
    runs = {}
    for method in ("improved", "baseline"):
        print(f"reebpose demo: {method} ...", file=sys.stderr)
        params = PipelineParams(fit=FitParams(method=method))
        estimate_sequence(seq, out / method, params, sequence=SequenceParams(workers=args.workers),
                          frame_source=args.source)
        fps, runs[method] = read_poses_json(out / method / "poses.json")
    report = write_report(out, runs["improved"], fps, truth, label="reebpose (improved)",
                          compare={"baseline (previous-frame tracker)": runs["baseline"]},
                          title="reebpose demo: the bundled sample")
    viewer = export_html(out / "improved", truth=truth)
    for method, results in runs.items():
        ev = evaluate_results(results, truth)
        print(f"{method:>9}: MPJPE {ev.mpjpe_mm:6.1f} mm, PCK@100mm {100 * ev.pck['100mm']:5.1f} %, "
              f"coverage median {ev.coverage_median:.3f}, failed {ev.failed}")
    print(f"report: {report}\nviewer: {viewer}")
    return 0
