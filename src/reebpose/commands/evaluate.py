"""reebpose evaluate: accuracy of estimated poses against ground truth."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ..metrics import LIMB_NAMES, Evaluation, evaluate_results

NAME = "evaluate"
HELP = """Compare estimated poses with ground truth: MPJPE, PCK, PCP, failed frames, coverage E_f.

POSES is an OUT/poses.json of `reebpose estimate` (or the OUT directory); GROUND_TRUTH is a
ground_truth.json (or the sequence directory that holds it). Prints a table; --json writes every
figure; a plot of the error per frame goes next to poses.json (or to --plot).

MPJPE is over the frames that have a pose; for PCK and PCP a failed frame counts as wrong.
PCP: a limb is correct when the mean error of its two ends is at most half its true length.

--sources also says where the error comes from, over the frames within 10 cm: the model with the run's
body (body.json beside poses.json, or --body) posed to the true joints (the floor no fit with these
sizes can beat), and how much each of the fitted cylinders' values (the waist's place, its rotation,
each part's axis) adds put in alone."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("poses", help="poses.json, or the output directory holding it")
    parser.add_argument("ground_truth", help="ground_truth.json, or the sequence directory holding it")
    parser.add_argument("--json", metavar="OUT", help="write every figure as JSON to OUT")
    parser.add_argument("--plot", metavar="PNG", help="error-per-frame plot (default: error_per_frame.png beside poses.json)")
    parser.add_argument("--no-plot", action="store_true", help="do not draw the error-per-frame plot")
    parser.add_argument("--worst", type=int, default=5, metavar="N", help="how many worst frames to list (default: 5)")
    parser.add_argument("--sources", action="store_true",
                        help="also say where the error comes from (the model posed to the true joints, each fitted value alone)")
    parser.add_argument("--body", metavar="BODY.json", help="with --sources: the body the run fitted (default: body.json beside poses.json)")


def _resolve(path: str, name: str) -> Path:
    p = Path(path)
    return p / name if p.is_dir() else p


def _mm_or_failed(error_mm: float) -> str:
    return "failed" if not math.isfinite(error_mm) else f"{error_mm:.0f} mm"


def format_table(ev: Evaluation) -> str:
    """The terminal table of one evaluation."""
    pck = "  ".join(f"@{k} {100 * v:5.1f}%" for k, v in ev.pck.items())
    lines = [
        f"frames {ev.frames}   failed {ev.failed} (counted as wrong in PCK and PCP)",
        f"MPJPE {ev.mpjpe_mm:7.1f} mm   (over the {ev.frames - ev.failed} frames with a pose)",
        f"PCK   {pck}",
        f"PCP   {100 * ev.pcp:5.1f}%   (10 limbs)",
        f"left/right swapped: arms in {ev.swapped['arms']} frames, legs in {ev.swapped['legs']}",
        f"coverage E_f  min {ev.coverage_min:.3f}   median {ev.coverage_median:.3f}",
        "",
        f"{'joint':<16}{'error mm':>10}  {'mean offset x, y, z mm':>24}      {'limb':<17}{'PCP':>7}",
    ]
    joints = list(ev.per_joint_mm.items())
    for k, (name, err) in enumerate(joints):
        limb = f"{LIMB_NAMES[k]:<17}{100 * ev.per_limb_pcp.get(LIMB_NAMES[k], float('nan')):6.1f}%" if k < len(LIMB_NAMES) else ""
        bias = " ".join(f"{b:7.0f}" for b in ev.per_joint_bias_mm[name])
        lines.append(f"{name:<16}{err:>10.1f}  {bias:>24}      {limb}".rstrip())
    lines += ["", "worst frames: " + ", ".join(f"{w['index']} ({_mm_or_failed(w['error_mm'])})" for w in ev.worst)]
    return "\n".join(lines)


def suspect_summary(results, ev: Evaluation) -> dict:
    """The frames poses.json marks suspect (``quality.mark_suspect``) against the others: {"frames": their
    indices, "mean_frame_error_mm": {"marked": ..., "others": ...}} (None where no frame has a pose), and
    "renamed": those the sequence renamed left <-> right (``relabel.relabel_sides``)."""
    from ..quality import is_suspect
    from ..relabel import naming_of

    marked = np.array([is_suspect(r) for r in results], bool)
    errors = np.array([np.nan if e is None else e for e in ev.frame_error_mm], float)
    mean = lambda m: float(np.nanmean(errors[m])) if np.isfinite(errors[m]).any() else None  # noqa: E731
    return {"frames": [r.index for r, m in zip(results, marked) if m],
            "mean_frame_error_mm": {"marked": mean(marked), "others": mean(~marked)},
            "renamed": [r.index for r in results if naming_of(r)]}


def suspect_line(summary: dict, frames: int) -> str:
    """``suspect_summary`` (of ``frames`` frames) as one line."""
    if not summary["frames"]:
        return "suspect frames: none marked"
    fmt = lambda v: "n/a" if v is None else f"{v:.1f} mm"  # noqa: E731
    errors = summary["mean_frame_error_mm"]
    renamed = summary.get("renamed") or []
    return (f"suspect frames: {len(summary['frames'])} marked"
            + (f" ({len(renamed)} renamed left <-> right)" if renamed else "")
            + f", mean frame error {fmt(errors['marked'])}; the other {frames - len(summary['frames'])} frames {fmt(errors['others'])}")


def run_sources(results, truth, poses_path: Path, body_path: str | None) -> dict:
    """``metrics.mean_sources`` over a run's frames that have cylinders, with the run's body (``body_path``, else
    body.json beside poses.json): {"frames": how many were within 100 mm, "of": how many had a pose, "mm": the means}."""
    from ..body import read_body
    from ..errors import InputError
    from ..metrics import mean_sources

    path = Path(body_path) if body_path else poses_path.with_name("body.json")
    if not path.exists():
        raise InputError(f"--sources needs the body the run fitted: {path} does not exist "
                         "(reebpose estimate writes it beside poses.json); give --body BODY.json")
    body = read_body(path)
    frames = [(body, r.pose if r.ok and r.pose is not None and r.pose.cylinders else None, truth.joints[r.index])
              for r in results if 0 <= r.index < len(truth.joints)]
    mean, used, total = mean_sources(frames)
    return {"frames": used, "of": total, "mm": mean}


def run(args: argparse.Namespace) -> int:
    from ..io.ground_truth import read_ground_truth
    from ..io.poses import read_poses_json
    from ..viz.plots import plot_error_per_frame

    poses_path = _resolve(args.poses, "poses.json")
    _fps, results = read_poses_json(poses_path)
    truth = read_ground_truth(_resolve(args.ground_truth, "ground_truth.json"))
    ev = evaluate_results(results, truth, worst=args.worst)
    suspect = suspect_summary(results, ev)
    print(format_table(ev))
    print(suspect_line(suspect, len(results)))
    sources = run_sources(results, truth, poses_path, args.body) if args.sources else None
    if sources is not None:
        from ..metrics import sources_table

        rows = sources_table(sources["mm"], sources["frames"], sources["of"], "fitted cylinders")
        print("\n".join(["", *(rows or ["where the error comes from: no frame with cylinders within 100 mm of the truth"])]))
    if args.json:
        from ..io.atomic import atomic_write_text

        extra = {"sources": sources} if sources is not None else {}
        atomic_write_text(args.json, json.dumps({**ev.to_dict(), "suspect": suspect, **extra}, indent=1) + "\n")
        print(f"wrote {args.json}")
    if not args.no_plot:
        plot = Path(args.plot) if args.plot else poses_path.with_name("error_per_frame.png")
        plot_error_per_frame(ev.frame_error_mm, plot, indices=[r.index for r in results],
                             title=f"Error per frame: {poses_path}", suspect=suspect["frames"])
        print(f"wrote {plot}")
    return 0
