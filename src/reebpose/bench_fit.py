"""Measure the fit methods side by side on sequence directories with ground truth.

``run(sequence_dirs, methods) -> dict``: for every frame the Reeb graph is
built once (voxels -> surface -> mu -> reeb), then each method fits it
(``baseline`` tracks frame to frame, the first from the standard pose). Per
method: MPJPE, PCK@100 mm, left/right swaps, coverage E_f (median, min), the
fit's CPU time per frame, and per-frame arrays for the pictures (Fig. 11).

Command line: ``python -m reebpose.bench_fit SEQ_DIR... [--methods paper,improved,baseline]
[--frames N] [--body FILE] [--out results.json] [--any-fit-setting VALUE]``, or on the shared CMU clips rendered with both
bodies, frames spread over each clip: ``reebpose bench --suite fit -- --clips cmu_05_06,cmu_131_03,cmu_55_01
--bodies default,tall_heavy --spread 5:215:15 [--update-readme README.md]`` (pooled accuracy per
method, per clip and body, and per kind of hard frame).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .body import BodyModel, estimate_body, read_body
from .config import FitParams, SequenceParams
from .core import JOINT_NAMES, Voxels
from .errors import InputError
from .quality import suspect_mask
from .relabel import NAMINGS, linked_step, side_namings
from .reseed import reseed_targets, reseed_won
from .smooth import sequence_smoothing

#: What the bench fits: each frame's carved visual hull (or given voxels), or the body's own exact voxels.
SHAPES: tuple[str, ...] = ("hull", "body")


def _graphs(seq, count: int, shape: str = "hull") -> tuple[list[Voxels], list, list[float]]:
    """Each frame's voxels, Reeb graph and graph CPU seconds; ``shape`` "body": the voxels of synth's ``body_voxels/``
    (the posed body on the carving grid: what a scanner's closed mesh gives) instead of the hull."""
    from .geodesic import integral_geodesic
    from .io.sequence import frame_name
    from .io.voxels import read_npz
    from .pipeline import PipelineParams, Stages, frame_voxels
    from .reeb import reeb_graph
    from .surface import extract_surface

    if shape not in SHAPES:
        raise InputError(f"shape must be one of {list(SHAPES)}, got {shape!r}")
    if shape == "body" and not (seq.path / "body_voxels").is_dir():
        raise InputError(f"{seq.path}: no body_voxels/ (the body's own voxels, written by reebpose synth); "
                         "--shape body needs a rendered sequence")
    voxels, graphs, seconds = [], [], []
    for i in range(count):
        if shape == "body":
            v = read_npz(seq.path / "body_voxels" / frame_name(i, ".npz"))
        else:  # as the pipeline reads a frame: its voxels, else carved from its silhouettes
            v = frame_voxels(seq.frame(i), seq.info.grid, PipelineParams(), Stages())
        t0 = time.process_time()
        mesh = extract_surface(v)
        graphs.append(reeb_graph(mesh, integral_geodesic(mesh)))
        seconds.append(time.process_time() - t0)
        voxels.append(v)
    return voxels, graphs, seconds


def fit_sequence(voxels: Sequence[Voxels], graphs: Sequence, body: BodyModel, method: str,
                 up: np.ndarray | None, params: FitParams = FitParams(), sequence: SequenceParams = SequenceParams(),
                 fps: float | None = None) -> dict:
    """Fit every frame with ``method``: joints (F, 15, 3) (nan = failed), coverage, status, CPU seconds, the fit's
    overlap with the voxels, its Pose (None = failed; the reseeded fit where it won), and each frame's left/right naming (``relabel``): with ``sequence.relabel_sides`` the
    joints are named as poses.json names them (the suspect frames' sides made to agree with the frames around them),
    "" where the fit's names are kept. With ``sequence.reseed_suspects`` (the improved fit) the suspect frames are
    fitted again from their neighbours' first fits (``reseed``), as the sequence runner does: ``reseeded`` lists
    the frames whose new fit was kept, and a frame's CPU seconds are both its fits'. With ``fps`` (the frames' rate)
    and ``sequence.smooth_hz`` the joints are then low-pass filtered over the frames (``smooth.sequence_smoothing``), as
    poses.json has them."""
    from .baseline import fit_from_previous
    from .fit import fit_pose

    p = FitParams(**{**params.__dict__, "method": method})
    joints = np.full((len(voxels), len(JOINT_NAMES), 3), np.nan)
    cov, cpu, status, previous = np.full(len(voxels), np.nan), np.full(len(voxels), np.nan), [], None
    overlap, poses = np.full(len(voxels), np.nan), [None] * len(voxels)
    for i, (v, g) in enumerate(zip(voxels, graphs)):
        t0 = time.process_time()
        try:
            pose = fit_from_previous(v, body, previous, p, up) if method == "baseline" else fit_pose(g, v, body, p, up)
        except Exception as exc:  # noqa: BLE001 - a failed frame is recorded, the others go on
            status.append(f"failed: {type(exc).__name__}: {exc}")
            continue
        cpu[i] = time.process_time() - t0
        previous = poses[i] = pose
        joints[i], cov[i], overlap[i] = pose.joints, pose.coverage, pose.extras.get("overlap", np.nan)
        status.append(pose.extras.get("status", "ok"))
    reseeded, kept = [], list(poses)
    if method == "improved" and sequence.reseed_suspects:  # as the sequence runner does (jobs.reseed_sequence)
        for i, around in reseed_targets(overlap, sequence.suspect_drop).items():
            t0 = time.process_time()
            pose = fit_pose(graphs[i], voxels[i], body, p, up, seeds=[poses[j] for j in around])
            cpu[i] += time.process_time() - t0  # the frame's fit time is both fits'
            if reseed_won(pose, overlap[i]):
                kept[i] = pose  # the seeds stay the first fits (poses), as the sequence runner's
                joints[i], cov[i], overlap[i] = pose.joints, pose.coverage, pose.extras["overlap"]
                status[i] = pose.extras.get("status", "ok")
                reseeded.append(i)
    namings = [""] * len(voxels)
    if sequence.relabel_sides:
        namings = side_namings(joints, suspect_mask(overlap, sequence.suspect_drop), sequence.relabel_margin,
                               sequence.relabel_others, max_step=linked_step(fps, sequence.relabel_max_gap))
        joints = np.stack([j[NAMINGS[n]] for j, n in zip(joints, namings)]) if len(joints) else joints
    if fps is not None and sequence.smooth_hz > 0 and len(joints):
        joints, _ = sequence_smoothing(joints, fps, sequence)
    return {"joints": joints, "coverage": cov, "cpu": cpu, "status": status, "overlap": overlap, "relabelled": namings,
            "reseeded": reseeded, "poses": kept}


HARD: tuple[str, ...] = ("hands_on_hips", "arms_crossed", "feet_together", "crouch", "upside_down")


def hard_frames(truth: np.ndarray, up: np.ndarray | None) -> dict[str, np.ndarray]:
    """(F,) bool per kind of hard frame, told from the true joints (``HARD`` names)."""
    J = np.asarray(truth, float)
    up = np.array([0, 0, 1.0]) if up is None else np.asarray(up, float) / np.linalg.norm(up)
    d = lambda a, b: np.linalg.norm(J[:, a] - J[:, b], axis=1)  # noqa: E731
    right = J[:, 12] - J[:, 9]
    side = lambda k: np.einsum("fk,fk->f", J[:, k] - J[:, 0], right)  # noqa: E731  > 0: on the right
    spine = J[:, 1] - J[:, 0]
    legs = d(9, 10) + d(10, 11)
    def bent(s: int, e: int, w: int) -> np.ndarray:  # elbow bent by more than 45 degrees
        a, b = J[:, e] - J[:, s], J[:, w] - J[:, e]
        cos = np.einsum("fk,fk->f", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-9)
        return cos < np.cos(np.radians(45))

    return {"hands_on_hips": ((d(5, 9) < 0.22) & bent(3, 4, 5)) | ((d(8, 12) < 0.22) & bent(6, 7, 8)),
            "arms_crossed": (side(5) > 0) & (side(8) < 0),
            "feet_together": d(11, 14) < 0.15,
            "crouch": ((J[:, 0] - np.minimum(J[:, 11], J[:, 14])) @ up) < 0.7 * legs,
            "upside_down": spine @ up < 0.5 * np.linalg.norm(spine, axis=1)}


def score(result: dict, truth: np.ndarray | None, up: np.ndarray | None = None) -> dict:
    """Summary numbers of one method on one sequence (millimetres, shares)."""
    from .metrics import detect_swaps, frame_errors, joint_errors, mpjpe, pck

    cov = result["coverage"]
    out = {"frames": len(cov), "failed": int(sum(s.startswith("failed") for s in result["status"])),
           "coverage_median": float(np.nanmedian(cov)), "coverage_min": float(np.nanmin(cov)),
           "fit_ms_median": float(np.nanmedian(result["cpu"]) * 1000), "coverage_per_frame": cov.tolist()}
    if truth is not None:
        err = joint_errors(result["joints"], truth[: len(cov)])
        swaps = detect_swaps(result["joints"], truth[: len(cov)])
        out.update({"mpjpe_mm": mpjpe(err) * 1000, "pck100": pck(err, 0.1),
                    "swapped_frames": int(swaps.any(axis=1).sum()),
                    "error_per_frame_mm": (frame_errors(err) * 1000).tolist(),
                    "per_joint_mm": dict(zip(JOINT_NAMES, (np.nanmean(err, axis=0) * 1000).round(1).tolist()))})
        fe = frame_errors(err) * 1000
        out["hard_frames"] = {k: {"frames": int(m.sum()), "mpjpe_mm": float(np.nanmean(fe[m])) if m.any() else None}
                              for k, m in hard_frames(truth[: len(cov)], up).items()}
    return out


def run(sequence_dirs: Sequence[str | Path], methods: Sequence[str] = ("paper", "improved", "baseline"),
        frames: int | None = None, body: BodyModel | str | Path | None = None, params: FitParams = FitParams(),
        sequence: SequenceParams = SequenceParams(), shape: str = "hull") -> dict:
    """Fit and score each method on each sequence; ``body`` None = estimated from the sequence's voxels; ``sequence``:
    the steps over the sequence (the suspect frames fitted again, the sides renamed: ``fit_sequence``); ``shape``:
    the voxels fitted (``_graphs``)."""
    from .io.sequence import SequenceDir

    report: dict = {"methods": list(methods), "sequences": {}}
    for path in sequence_dirs:
        seq = SequenceDir(path)
        count = len(seq) if frames is None else min(frames, len(seq))
        voxels, graphs, graph_s = _graphs(seq, count, shape)
        up = seq.info.up_vector
        b = read_body(body) if isinstance(body, (str, Path)) else body
        b = estimate_body(voxels, graphs, up=up) if b is None else b
        gt = seq.ground_truth
        truth = None if gt is None else gt.joints
        entry = {"graph_ms_median": float(np.median(graph_s) * 1000), "body_height": b.height, "label": Path(path).name,
                 "_raw": {"truth": truth, "up": up, "body": b}}
        for m in methods:
            fitted = fit_sequence(voxels, graphs, b, m, up, params, sequence, seq.info.fps)
            entry["_raw"][m] = fitted
            entry[m] = score(fitted, truth, up)
        report["sequences"][str(path)] = entry
    return report


def summary_table(report: dict) -> str:
    """One line per sequence and method."""
    lines = [f"{'sequence':40s} {'method':9s} {'MPJPE':>7s} {'PCK100':>7s} {'swaps':>5s} {'Ef med':>6s} {'Ef min':>6s} {'ms':>6s}"]
    for seq, entry in report["sequences"].items():
        for m in report["methods"]:
            r = entry[m]
            lines.append(f"{Path(seq).name[:40]:40s} {m:9s} {r.get('mpjpe_mm', float('nan')):7.1f} {r.get('pck100', float('nan')):7.3f} "
                         f"{r.get('swapped_frames', 0):5d} {r['coverage_median']:6.3f} {r['coverage_min']:6.3f} {r['fit_ms_median']:6.1f}")
    return "\n".join(lines)


README_START, README_END = "<!-- bench-fit:start -->", "<!-- bench-fit:end -->"
#: SequenceParams fields of the runner alone (processes, retries, assembly), which the bench has no use for.
RUNNER_ONLY = ("workers", "retries", "start_method", "assemble_every")


def _pooled_arrays(report: dict, keys: Sequence[str] | None, *path: str) -> np.ndarray:
    """``e["_raw"][path...]`` of the sequences ``keys`` (None: all), concatenated over their frames."""
    out = []
    for k, e in report["sequences"].items():
        if keys is None or k in keys:
            value = e["_raw"]
            for name in path:
                value = value[name]
            out.append(value)
    return np.concatenate(out)


def pooled(report: dict, method: str, keys: Sequence[str] | None = None) -> dict:
    """One method's accuracy over the frames of several sequences together (``metrics.evaluate``; mm, shares)."""
    from .metrics import evaluate

    cov = _pooled_arrays(report, keys, method, "coverage")
    ev = evaluate(_pooled_arrays(report, keys, method, "joints"), _pooled_arrays(report, keys, "truth"), cov)
    return {"frames": ev.frames, "mpjpe_mm": ev.mpjpe_mm, "pck50": ev.pck["50mm"], "pck100": ev.pck["100mm"],
            "pcp": ev.pcp, "swaps_arms": ev.swapped["arms"], "swaps_legs": ev.swapped["legs"],
            "coverage_median": ev.coverage_median, "coverage_min": ev.coverage_min,
            "frames_cov_below_0_8": int(np.sum(cov < 0.8)),
            "fit_ms_median": float(np.nanmedian(_pooled_arrays(report, keys, method, "cpu")) * 1000),
            "frame_error_mm": np.asarray(ev.frame_error_mm, dtype=float)}


def hard_table(report: dict, methods: Sequence[str]) -> list[str]:
    """Markdown rows: MPJPE per kind of hard frame (frames told from the true joints), per method."""
    rows = ["| kind of frame | frames | " + " | ".join(f"{m} MPJPE mm" for m in methods) + " |",
            "|---|---|" + "---|" * len(methods)]
    truth = _pooled_arrays(report, None, "truth")
    kinds = hard_frames(truth, next(iter(report["sequences"].values()))["_raw"]["up"])
    kinds["none of these"] = ~np.any(np.stack(list(kinds.values())), axis=0)
    errors = {m: pooled(report, m)["frame_error_mm"] for m in methods}
    for kind, mask in kinds.items():
        cells = [f"{np.nanmean(errors[m][mask]):.0f}" if mask.any() else "-" for m in methods]
        rows.append(f"| {kind.replace('_', ' ')} | {int(mask.sum())} | " + " | ".join(cells) + " |")
    return rows


def markdown(report: dict, command: str) -> str:
    """The README section: pooled per method, per clip and body, hard frames."""
    import datetime
    import subprocess

    methods = report["methods"]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        commit = ""
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"Generated by `{command}` on {when} (commit {commit or 'unknown'}); do not edit by hand. "
             "Each sequence's body is estimated from its own voxels (`body.estimate_body`), never taken from the truth; "
             "hard frames are told from the true joints (`bench_fit.hard_frames`).", "",
             "| method | frames | MPJPE mm | PCK@50 | PCK@100 | PCP | L/R swaps (arms, legs) | E_f median | E_f min | frames E_f < 0.8 "
             "| fit ms (CPU, median) | fit time / paper's (same run) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    paper_ms = pooled(report, "paper")["fit_ms_median"] if "paper" in methods else float("nan")
    for m in methods:
        r = pooled(report, m)
        ratio = r["fit_ms_median"] / paper_ms if paper_ms > 0 else float("nan")  # the machine's noise moves both alike
        lines.append(f"| {m} | {r['frames']} | {r['mpjpe_mm']:.1f} | {r['pck50']:.0%} | {r['pck100']:.2%} | {r['pcp']:.0%} | "
                     f"{r['swaps_arms']}, {r['swaps_legs']} | {r['coverage_median']:.3f} | {r['coverage_min']:.3f} | "
                     f"{r['frames_cov_below_0_8']} | {r['fit_ms_median']:.1f} | {'-' if ratio != ratio else f'{ratio:.2f}'} |")
    lines += ["", "| clip, body | " + " | ".join(f"{m} MPJPE / PCK@100" for m in methods) + " |", "|---|" + "---|" * len(methods)]
    for key, e in report["sequences"].items():
        cells = [f"{r['mpjpe_mm']:.0f} mm / {r['pck100']:.0%}" for r in (pooled(report, m, [key]) for m in methods)]
        lines.append(f"| {e['label']} | " + " | ".join(cells) + " |")
    lines += ["", *hard_table(report, methods), "", *suspect_table(report, methods), ""]
    return "\n".join(lines) + "\n"


def suspect_table(report: dict, methods: Sequence[str]) -> list[str]:
    """Markdown rows: how many frames ``quality.suspect_mask`` marks (per sequence, as poses.json does) and how
    many of the frames fitted over 100 mm off are among them, per method."""
    rows = ["| method | frames marked suspect | frames over 100 mm | both |", "|---|---|---|---|"]
    for m in methods:
        marked = np.concatenate([suspect_mask(e["_raw"][m]["overlap"]) for e in report["sequences"].values()])
        bad = pooled(report, m)["frame_error_mm"] > 100  # nan (failed) counts as neither
        rows.append(f"| {m} | {int(marked.sum())} | {int(bad.sum())} | {int((marked & bad).sum())} |")
    return rows


def sources_table(report: dict, method: str = "improved", below: float = 0.1) -> list[str]:
    """Markdown rows: where ``method``'s joint error comes from over the report's frames (``metrics.sources_table``)."""
    from .metrics import mean_sources
    from .metrics import sources_table as table

    frames = [(e["_raw"]["body"], pose, truth) for e in report["sequences"].values() if e["_raw"]["truth"] is not None
              for pose, truth in zip(e["_raw"][method]["poses"], e["_raw"]["truth"])]
    return table(*mean_sources(frames, below), method, below)


def clip_sequences(clips: str, bodies: str, spread: str) -> list[tuple[str, Path]]:
    """(label, sequence dir) of each clip x body, rendered once (``synth.cached_sequence``), frames ``A:B:S``."""
    from .synth import cached_sequence

    a, b, step = (int(x) for x in spread.split(":"))
    return [(f"{clip}, {body}", cached_sequence(clip, slice(a, b, step), body=body))
            for body in bodies.split(",") for clip in clips.split(",")]


#: Flags that say where results go, not what is measured: left out of the command a README records.
_OUTPUT_FLAGS = ("--update-readme", "--out")


def recorded_command(argv: Sequence[str]) -> str:
    """The bench command that gives a README's figures again: ``argv`` without the output flags (``_OUTPUT_FLAGS``,
    as ``--flag VALUE`` or ``--flag=VALUE``)."""
    words, skip = [], False
    for word in argv:
        if skip:
            skip = False
        elif word in _OUTPUT_FLAGS:
            skip = True
        elif not word.startswith(tuple(f"{f}=" for f in _OUTPUT_FLAGS)):
            words.append(word)
    return " ".join(["reebpose bench --suite fit --", *words])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reebpose.bench_fit", description=__doc__.splitlines()[0])
    ap.add_argument("sequences", nargs="*", help="sequence directories with ground truth (or use --clips)")
    ap.add_argument("--clips", default=None, help="shared CMU clips to render, e.g. cmu_05_06,cmu_131_03,cmu_55_01")
    ap.add_argument("--bodies", default="default,tall_heavy", help="with --clips: the anny bodies (names or phenotype specs, synth.body.body_phenotype)")
    ap.add_argument("--spread", default="5:215:15", help="with --clips: frames A:B:STEP of each clip (30 fps)")
    ap.add_argument("--update-readme", default=None, help="write the pooled tables into this README")
    ap.add_argument("--methods", default="paper,improved,baseline")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--body", default=None, help="a body JSON file (default: estimated from the voxels)")
    ap.add_argument("--out", default=None, help="write the full results as JSON here")
    ap.add_argument("--sources", action="store_true",
                    help="also print where the improved fit's error comes from: the model posed to the true joints "
                         "(the floor), and the error each of the fit's values adds alone (metrics.error_sources)")
    ap.add_argument("--shape", default="hull", choices=SHAPES,
                    help="fit the carved hull (default) or the body's own voxels (body_voxels/: a scanner's exact shape)")
    from .commands import add_params, params_from

    add_params(ap, FitParams, skip=("method",))  # every fit setting, to measure one against the defaults
    add_params(ap, SequenceParams, skip=RUNNER_ONLY)  # and the steps over a sequence (--no-reseed-suspects, ...)
    args = ap.parse_args(argv)
    params = params_from(args, FitParams)
    labelled = clip_sequences(args.clips, args.bodies, args.spread) if args.clips else []
    if not labelled and not args.sequences:
        ap.error("give sequence directories or --clips")
    report = run([*args.sequences, *(d for _, d in labelled)], args.methods.split(","), args.frames, args.body, params,
                 params_from(args, SequenceParams), args.shape)
    for label, d in labelled:
        report["sequences"][str(d)]["label"] = label
    print(summary_table(report))
    if args.sources and "improved" in report["methods"]:
        print("\n".join(["", *sources_table(report, "improved")]))
    if args.update_readme:
        from .commands.bench import update_readme

        text = markdown(report, recorded_command(sys.argv[1:] if argv is None else argv))
        print(text)
        update_readme(Path(args.update_readme), text, README_START, README_END, heading="## Accuracy over whole clips")
    for e in report["sequences"].values():
        e.pop("_raw", None)
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
