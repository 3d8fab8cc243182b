"""Hard frames: the fit's accuracy on degraded copies of a clean CMU sequence (issue 8).

Each condition is a ``synth.degraded.degrade_sequence`` copy of the clean 8-camera sequence
(``synth.cached_sequence``), estimated from its silhouettes (so the hull's parameters are in
play) with ONE body for every condition, estimated on the clean sequence: the comparison then
measures what the degradation does to the pose, not to the size estimate. MPJPE is against
the first person's ground truth; the ratios are to the clean run's MPJPE.

    python -m reebpose.bench_hard [--frames 10] [--clip cmu_05_06]
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from .config import STRICT_HULL, DegradeParams, HullParams
from .pipeline import PipelineParams

#: condition -> (degradation, hull params used to carve it)
CONDITIONS: dict[str, tuple[DegradeParams, HullParams]] = {
    "clean": (DegradeParams(), HullParams()),
    "clean, always repaired": (DegradeParams(), HullParams(noise_evidence=0)),
    "4 cameras": (DegradeParams(cameras=4), HullParams()),
    "noise 5%": (DegradeParams(noise=0.05), HullParams()),
    "noise 5%, strict hull": (DegradeParams(noise=0.05), STRICT_HULL),
    "4 cameras + noise 5%": (DegradeParams(cameras=4, noise=0.05), HullParams()),
    "calibration 1 deg / 1 cm": (DegradeParams(perturb_deg=1.0, perturb_cm=1.0, perturb_camera=2), HullParams()),
    "clutter ball": (DegradeParams(clutter=True), HullParams()),
    "second person": (DegradeParams(second_person=True), HullParams()),
}

#: more conditions for ``--hull`` only (no fit): the repair at other noise levels and hole sizes
HULL_CONDITIONS = {**CONDITIONS,
                   "noise 1%": (DegradeParams(noise=0.01), HullParams()),
                   "noise 1%, strict hull": (DegradeParams(noise=0.01), STRICT_HULL),
                   "noise 10%": (DegradeParams(noise=0.10), HullParams()),
                   "noise 10%, strict hull": (DegradeParams(noise=0.10), STRICT_HULL),
                   "noise 5% 9 px holes": (DegradeParams(noise=0.05, hole_radius=4), HullParams()),
                   "noise 5% 9 px holes, close 5": (DegradeParams(noise=0.05, hole_radius=4), HullParams(close_radius=5))}

#: targets of issue 8: condition -> highest MPJPE ratio to clean
TARGETS = {"4 cameras": 1.5, "noise 5%": 1.2}  # (4 cameras + noise: no target; the repair's fattening shows most there)


def run(clip: str = "cmu_05_06", frames: int = 10, conditions: tuple[str, ...] | None = None,
        method: str = "improved", log: Callable[[str], None] = print, hull_only: bool = False) -> dict:
    """Measure every condition; returns ``{"clip", "frames", "body_height_m", "rows": [...]}``.

    Each row: condition, mpjpe_mm, ratio (to clean), coverage (median E_f), failed frames,
    seconds per frame, and a summary of the frames' health records; with ``hull_only`` no fit,
    only ``hull_agreement``'s figures per condition (``{"clip", "frames", "hull": [...]}``).
    """
    from .jobs import sequence_body
    from .synth.sequence import cached_sequence

    clean = cached_sequence(clip, slice(0, frames))
    if hull_only:
        return {"clip": clip, "frames": frames, "hull": [
            dict(condition=name, **hull_agreement(_degraded(clean, name), clean, HULL_CONDITIONS[name][1]))
            for name in conditions or tuple(HULL_CONDITIONS)]}
    params = PipelineParams()
    params = replace(params, fit=replace(params.fit, method=method))
    body = sequence_body(str(clean), None, params, "silhouettes")
    rows, base = [], None
    for name in conditions or tuple(CONDITIONS):
        row = measure(_degraded(clean, name), body, replace(params, hull=CONDITIONS[name][1]), name)
        base = row["mpjpe_mm"] if name == "clean" else base
        row["ratio"] = round(row["mpjpe_mm"] / base, 3) if base else float("nan")
        row["target"] = TARGETS.get(name)
        rows.append(row)
        log(format_row(row))
    return {"clip": clip, "frames": frames, "method": method, "body_height_m": round(body.height, 3), "rows": rows}


def _degraded(clean: Path, name: str) -> Path:
    """The condition's copy of ``clean`` (made once, cached beside the clean sequences)."""
    from .synth.body import cache_dir
    from .synth.degraded import degrade_sequence

    degradation = HULL_CONDITIONS[name][0]
    if degradation == DegradeParams():
        return clean
    seq = cache_dir() / "hard" / f"{clean.name}_{_slug(name.split(',')[0])}"
    if not (seq / "degrade.json").is_file():
        degrade_sequence(clean, seq, degradation)
    return seq


def measure(seq_dir: Path, body, params: PipelineParams, name: str) -> dict:
    """One condition: every frame from silhouettes, evaluated against the ground truth."""
    from .io.sequence import SequenceDir
    from .metrics import evaluate_results
    from .pipeline import estimate_frame

    seq = SequenceDir(seq_dir, source="silhouettes")
    t0, results = time.perf_counter(), []
    for i in range(len(seq)):
        results.append(estimate_frame(seq.frame(i), body, params, seq.info.grid, seq.info.up_vector))
    ev = evaluate_results(results, seq.ground_truth)
    frame_mm = [e for e in ev.frame_error_mm if e is not None]
    return {"condition": name, "sequence": str(seq_dir), "mpjpe_mm": round(ev.mpjpe_mm, 1),
            "median_frame_mm": round(float(np.median(frame_mm)), 1) if frame_mm else None,
            "frame_error_mm": [None if e is None else round(e, 1) for e in ev.frame_error_mm], "swapped": ev.swapped,
            "coverage": round(ev.coverage_median, 3), "failed": sum(not r.ok for r in results),
            "seconds_per_frame": round((time.perf_counter() - t0) / len(seq), 2), "health": health_summary(results)}


def hull_agreement(seq_dir: Path, clean_dir: Path, params) -> dict:
    """How the condition's hull compares with the clean sequence's strict hull, means over the frames.

    ``kept``: share of the clean hull's voxels the condition's hull (carved with ``params``)
    keeps; ``volume``: its voxel count over the clean hull's. Both on the clean grid.
    """
    from .hull import carve
    from .io.sequence import SequenceDir

    seq, ref = SequenceDir(seq_dir, source="silhouettes"), SequenceDir(clean_dir, source="silhouettes")
    grid, kept, volume = ref.info.grid, [], []
    for i in range(len(seq)):
        a, b = seq.frame(i), ref.frame(i)
        got = carve(a.cameras, a.silhouettes, grid, replace(params, crop=False)).occupancy
        truth = carve(b.cameras, b.silhouettes, grid, replace(STRICT_HULL, crop=False)).occupancy
        kept.append(np.count_nonzero(got & truth) / max(np.count_nonzero(truth), 1))
        volume.append(np.count_nonzero(got) / max(np.count_nonzero(truth), 1))
    return {"kept": round(float(np.mean(kept)), 4), "volume": round(float(np.mean(volume)), 4)}


def health_summary(results) -> dict:
    """Medians of the volume ratio and part counts, and the cameras named worst / suspect."""
    recs = [r.extras.get("health", {}) for r in results]
    ratios = [h["volume"]["volume_ratio"] for h in recs if "volume" in h]
    plausible = [sum(p["plausible"] for p in h["person"]["measured"]) for h in recs if "person" in h]
    cams = [h["cameras"] for h in recs if "cameras" in h]
    out = {"volume_ratio": float(np.median(ratios)) if ratios else None,
           "person_sized_parts": int(np.median(plausible)) if plausible else None,
           "suspects": sorted({c["suspect"] for c in cams if c.get("suspect")}),
           "worst_cameras": dict(Counter(c["worst"] for c in cams).most_common())}
    whys = {h["person"]["why"].split(":")[0] for h in recs if "person" in h}
    out["choice"] = sorted(whys)
    return out


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")


def format_row(row: dict) -> str:
    h = row["health"]
    target = "" if row.get("target") is None else f" (target <= {row['target']})"
    return (f"{row['condition']:<26} {row['mpjpe_mm']:7.1f} mm  x{row['ratio']:<6}{target:<16} E_f {row['coverage']:.3f}"
            f"  failed {row['failed']}  vol x{_round(h['volume_ratio'])}  people {h['person_sized_parts']}"
            f"  worst camera {_top(h['worst_cameras'])}  suspect {','.join(h['suspects']) or '-'}")


def _round(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def _top(counts: dict) -> str:
    if not counts or isinstance(counts, list):  # a list: a result written before the counts were kept
        return ",".join(counts or ["-"])
    name, n = next(iter(counts.items()))
    return f"{name} ({n}/{sum(counts.values())} frames)"


def combine(results: list[dict]) -> dict:
    """One result from runs of the same clip over different conditions (ratios to the clean row)."""
    out = dict(results[0], rows=[r for res in results for r in res["rows"]])
    base = next((r["mpjpe_mm"] for r in out["rows"] if r["condition"] == "clean"), None)
    for r in out["rows"]:
        r["ratio"] = round(r["mpjpe_mm"] / base, 3) if base else float("nan")
    return out


def format_report(result: dict) -> str:
    """The table of ``run``'s result, as text."""
    head = (f"hard frames: {result['clip']}, {result['frames']} frames, method {result['method']}, "
            f"one body ({result['body_height_m']} m) estimated on the clean sequence")
    cols = f"{'condition':<26} {'MPJPE':>10}  ratio{'':<17} coverage, health"
    return "\n".join([head, cols] + [format_row(r) for r in result["rows"]])


def format_hull(result: dict) -> str:
    """``run(..., hull_only=True)``'s table, as text."""
    head = f"hull against the clean strict hull: {result['clip']}, {result['frames']} frames"
    rows = [f"{r['condition']:<30} kept {r['kept']:.3f}  volume x{r['volume']:.3f}" for r in result["hull"]]
    return "\n".join([head] + rows)


def main(argv=None) -> int:
    import argparse
    import json

    parser = argparse.ArgumentParser(prog="python -m reebpose.bench_hard", description=__doc__.splitlines()[0])
    parser.add_argument("--clip", default="cmu_05_06")
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--method", default="improved")
    parser.add_argument("--condition", action="append", choices=list(HULL_CONDITIONS),
                        help="only these (repeatable; the last six are for --hull)")
    parser.add_argument("--json", default=None, help="also write the result here")
    parser.add_argument("--hull", action="store_true", help="no fit: each condition's hull against the clean hull "
                        "(share of its voxels kept, volume ratio)")
    parser.add_argument("--combine", nargs="+", default=None, metavar="JSON", help="only print the table of earlier --json runs")
    args = parser.parse_args(argv)
    if args.combine:
        print(format_report(combine([json.loads(Path(p).read_text()) for p in args.combine])))
        return 0
    result = run(args.clip, args.frames, tuple(args.condition) if args.condition else None, args.method,
                 hull_only=args.hull)
    print(format_hull(result) if args.hull else format_report(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
