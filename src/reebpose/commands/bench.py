"""reebpose bench: timings per stage, accuracy per method and the peers, on rendered CMU clips."""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

from ..bench import PEERS, STAGES
from ..config import BenchParams
from ..io.atomic import atomic_write_text
from ..metrics import json_ready
from . import add_params, params_from

NAME = "bench"
HELP = """Benchmark the pipeline on the CMU clips (rendered once by the synth step, then cached).

Per stage (hull, surface, mu, Reeb graph, fit, total): median and 90th percentile ms per frame
at each voxel size, frames per second, peak memory; accuracy of the fit methods side by side;
and, on the same volumes, the peer skeletonisers (kimimaro's TEASAR, scikit-image's skeletonize).
Ratios are given beside the times, as the machine is shared and noisy.

Writes OUT/results.json and OUT/results.md; --update-readme rewrites the README section between
<!-- bench:start --> and <!-- bench:end --> with the same tables, naming the command and machine."""

START, END = "<!-- bench:start -->", "<!-- bench:end -->"

#: The focused benchmarks, each a module with ``main(argv) -> int`` (its own --help lists its options).
SUITES: dict[str, str] = {
    "hull": "reebpose.bench_hull",  # the visual hull alone: 8 cameras 640x480 into a 1 cm grid
    "reeb": "reebpose.bench_reeb",  # surface, mu, Reeb graph vs kimimaro / skimage; mu accuracy vs exact geodesics
    "fit": "reebpose.bench_fit",  # paper / improved / baseline on sequence directories, hard frames tagged
    "sequence": "reebpose.bench_sequence",  # frames per second with 1 and 2 workers and on Dask, memory per worker
    "hard": "reebpose.bench_hard",  # 4 cameras, noisy silhouettes, bad calibration, clutter, a second person
    "color": "reebpose.bench_color",  # colour images + clean plates -> silhouettes -> poses, IoU and MPJPE ratio
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", default="bench-results", help="output directory (default: bench-results)")
    parser.add_argument("--quick", action="store_true", help="a small run: the first clip, 3 frames")
    parser.add_argument("--update-readme", nargs="?", const="README.md", metavar="README",
                        help="rewrite the bench section of README (default: README.md)")
    parser.add_argument("--from-json", metavar="RESULTS", help="do not measure: render the tables of a saved results.json")
    add_params(parser, BenchParams)
    parser.add_argument("--suite", choices=sorted(SUITES), default=None,
                        help="run one focused benchmark instead; its own options follow `--`, e.g. "
                             "`reebpose bench --suite hard -- --frames 10` (`-- --help` lists them)")
    parser.add_argument("suite_args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def _params(args: argparse.Namespace) -> BenchParams:
    params = params_from(args, BenchParams)
    if not args.quick:
        return params
    from ..bench import quick_params

    quick = quick_params(BenchParams())
    given = {f.name for f in dataclasses.fields(BenchParams) if getattr(args, f"_param_BenchParams_{f.name}", None) is not None}
    return dataclasses.replace(quick, **{k: getattr(params, k) for k in given})


def machine_info() -> dict:
    """What the figures were measured on: CPU, cores, memory, OS, Python and numpy, the commit."""
    import numpy

    cpu, mem = platform.processor() or platform.machine(), ""
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
        kb = next(int(line.split()[1]) for line in open("/proc/meminfo") if line.startswith("MemTotal"))
        mem = f"{kb / 2**20:.0f} GiB"
    except (OSError, StopIteration, ValueError):
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {"cpu": cpu, "cores": os.cpu_count(), "memory": mem, "os": platform.platform(),
            "python": platform.python_version(), "numpy": numpy.__version__, "commit": commit or "unknown"}


def _cell(stats: dict | None) -> str:
    return "missing" if not stats else f"{stats['median_ms']:.0f} / {stats['p90_ms']:.0f}"


def _num(value, fmt: str = "{:.1f}") -> str:
    return "n/a" if value is None or value != value else fmt.format(value)


def _pct(share) -> str:
    return _num(None if share is None else 100 * share, "{:.0f}%")


def _timing_table(summary: dict, sizes: list[str]) -> list[str]:
    heads = [f"{float(s) * 100:g} cm" for s in sizes]
    rows = ["| stage (CPU ms per frame on one core, median / p90) | " + " | ".join(heads) + " |",
            "|---" * (len(sizes) + 1) + "|"]
    by = summary["by_voxel_size"]
    labels = {"hull": "hull (carve)", "surface": "surface", "mu": "mu (integral geodesic)", "reeb": "Reeb graph",
              "fit": "fit (improved)", "total": "total", "fit_paper": "fit (paper)", "fit_baseline": "fit (baseline)",
              "kimimaro_teasar": "peer: kimimaro TEASAR", "skimage_skeletonize": "peer: scikit-image skeletonize"}
    for key, label in labels.items():
        rows.append(f"| {label} | " + " | ".join(_cell(by[s]["timing"].get(key)) for s in sizes) + " |")
    rows.append("| frames per second on one core (1 / median total) | " + " | ".join(_num(by[s].get("fps"), "{:.2f}") for s in sizes) + " |")
    rows.append("| peak memory of the process so far, rendering included (RSS, MB) | "
                + " | ".join(_num(by[s]["peak_rss_mb"], "{:.0f}") for s in sizes) + " |")
    for stage in ("hull", "surface", "mu", "reeb"):
        rows.append(f"| peak memory of {labels[stage]} on frame 0 (tracemalloc, MB) | "
                    + " | ".join(_num(by[s]["stage_peak_mb"].get(stage), "{:.1f}") for s in sizes) + " |")
    rows.append("| frames timed | " + " | ".join(str(by[s]["frames"]) for s in sizes) + " |")
    rows.append("| machine load (1-minute average, highest) | " + " | ".join(_num(by[s].get("load"), "{:.1f}") for s in sizes) + " |")
    return rows


def _ratio_label(key: str) -> str:
    """A reader's name for a ratio key of ``bench.summarise``."""
    if key.endswith("_share"):
        return f"{key[:-6]} time / total time"
    if key.startswith("reeb_skeleton_over_"):
        return f"our skeleton (surface + mu + Reeb graph) time / {key[19:].replace('_', ' ')} time"
    return {"fit_paper_over_improved": "fit time, paper / improved"}.get(key, key)


def _ratio_table(summary: dict, sizes: list[str]) -> list[str]:
    by = summary["by_voxel_size"]
    present = {k for s in sizes for k in by[s]["ratios"]}
    order = [f"{st}_share" for st in STAGES[:-1]] + [f"reeb_skeleton_over_{p}" for p in PEERS] + ["fit_paper_over_improved"]
    keys = [k for k in order if k in present] + sorted(present - set(order))
    if not keys:
        return []
    rows = ["| ratio (machine-independent) | " + " | ".join(f"{float(s) * 100:g} cm" for s in sizes) + " |",
            "|---" * (len(sizes) + 1) + "|"]
    rows += [f"| {_ratio_label(k)} | " + " | ".join(_num(by[s]["ratios"].get(k), "{:.3f}") for s in sizes) + " |"
             for k in keys]
    fine = summary.get("fine_over_coarse", {})
    if fine:
        rows += ["", f"| time at {float(sizes[1]) * 100:g} cm over time at {float(sizes[0]) * 100:g} cm | ratio |", "|---|---|"]
        rows += [f"| {k} | {fine[k]:.2f} |" for k in (*STAGES, "fit_paper", "fit_baseline", *PEERS) if k in fine]
    return rows


def _accuracy_table(summary: dict, sizes: list[str]) -> list[str]:
    rows = ["| method | voxel | MPJPE mm | PCK@50 | PCK@100 | PCK@150 | PCP | failed | L/R swaps (arms, legs) | E_f median |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for s in sizes:
        for m, a in summary["by_voxel_size"][s]["accuracy"].items():
            if a is None:
                rows.append(f"| {m} | {float(s) * 100:g} cm | missing | | | | | | | |")
                continue
            pck = " | ".join(_pct(a["pck"][k]) for k in ("50mm", "100mm", "150mm"))
            rows.append(f"| {m} | {float(s) * 100:g} cm | {_num(a['mpjpe_mm'])} | {pck} | {_pct(a['pcp'])} | "
                        f"{a['failed']}/{a['frames']} | {a['swapped']['arms']}, {a['swapped']['legs']} | "
                        f"{_num(a['coverage_median'], '{:.3f}')} |")
    return rows


def _clip_table(summary: dict, sizes: list[str]) -> list[str]:
    """MPJPE (mm) and PCP of each method on each clip: the clips have three skeleton conventions."""
    methods = list(next(iter(summary["by_voxel_size"].values()))["accuracy"])
    rows = ["| clip | voxel | " + " | ".join(f"{m} MPJPE / PCP" for m in methods) + " |", "|---" * (len(methods) + 2) + "|"]
    for s in sizes:
        for clip, acc in summary["by_voxel_size"][s].get("accuracy_by_clip", {}).items():
            cells = ["missing" if acc.get(m) is None else f"{_num(acc[m]['mpjpe_mm'], '{:.0f}')} mm / {_pct(acc[m]['pcp'])}"
                     for m in methods]
            rows.append(f"| {clip} | {float(s) * 100:g} cm | " + " | ".join(cells) + " |")
    return rows if len(rows) > 2 else []


def markdown(doc: dict) -> str:
    """The results section: command, machine, then timing, ratio, accuracy and peer tables."""
    m, summary = doc["machine"], doc["summary"]
    sizes = list(summary["by_voxel_size"])
    lines = [f"Generated by `{doc['command']}` on {doc['date']} (commit {m['commit']}); do not edit by hand.",
             "", f"Machine: {m['cpu']}, {m['cores']} cores, {m['memory']}, {m['os']}, Python {m['python']}, numpy {m['numpy']}.",
             f"Clips: {doc['params']['clips']}, {doc['params']['frames']} frames each from frame {doc['params']['start']}, "
             "rendered by `reebpose.synth.cached_sequence`; every method fits the body `reebpose estimate` would "
             "use (`jobs.sequence_body`: measured from the sequence's voxels; the true body is not given). Each sequence's first frame is run once untimed "
             "(kernels compile), then every frame is timed on one pinned core; the fits are timed and scored by "
             "`bench_fit.fit_sequence` on the same volumes and graphs.", ""]
    if sizes:
        lines += _timing_table(summary, sizes) + [""] + _ratio_table(summary, sizes) + [""] + _accuracy_table(summary, sizes)
        lines += [""] + _clip_table(summary, sizes)
        tips = [(s, t) for s in sizes for t in [summary["by_voxel_size"][s]["tips_found"]] if t]
        if tips:
            lines += ["", f"Body tips found by each skeleton (mean of 5 per frame, an end within {doc['params']['tip_radius'] * 100:g} cm): "
                      + "; ".join(f"{float(s) * 100:g} cm: " + ", ".join(f"{k} {v:.1f}" for k, v in t.items()) for s, t in tips)]
        failures = [f for s in sizes for f in summary["by_voxel_size"][s]["failures"]]
        if failures:
            lines += ["", f"{len(failures)} failed frame steps; first: " + "; ".join(
                f"{f['clip']} frame {f['frame']} {f['stage']}: {f['error'][:120]}" for f in failures[:3])]
    else:
        lines += ["Nothing was measured."]
    if summary["missing"]:
        lines += ["", "Missing pieces (not measured, not estimated):"] + [f"- {k}: {v}" for k, v in summary["missing"].items()]
    return "\n".join(lines) + "\n"


def update_readme(readme: Path, text: str, start: str = START, end: str = END, heading: str = "## Results") -> None:
    """Replace the README section between the ``start``/``end`` markers (appended under ``heading`` when absent)."""
    old = readme.read_text(encoding="utf-8") if readme.exists() else ""
    block = f"{start}\n{text}{end}"
    if start in old and end in old:
        new = re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: block, old, count=1, flags=re.S)
    else:
        new = old.rstrip("\n") + f"\n\n{heading}\n\n{block}\n"
    atomic_write_text(readme, new)


def _command_line(args: argparse.Namespace) -> str:
    """The command as a user would type it again (the flags given, not the defaults)."""
    words = ["reebpose bench"] + (["--quick"] if args.quick else [])
    for f in dataclasses.fields(BenchParams):
        value = getattr(args, f"_param_BenchParams_{f.name}", None)
        if value is not None:
            flag = "--" + f.name.replace("_", "-")
            words.append(flag if value is True else f"--no-{flag[2:]}" if value is False else f"{flag} {value}")
    return " ".join(words + ([f"--update-readme {args.update_readme}"] if args.update_readme else []))


def run(args: argparse.Namespace) -> int:
    from ..bench import run_bench, summarise

    if args.suite:
        import importlib

        rest = list(args.suite_args)
        return int(importlib.import_module(SUITES[args.suite]).main(rest[1:] if rest[:1] == ["--"] else rest) or 0)
    if args.from_json:
        doc = json.loads(Path(args.from_json).read_text())
    else:
        params = _params(args)
        raw = run_bench(params, log=lambda msg: print(msg, file=sys.stderr, flush=True))
        doc = {"command": _command_line(args),
               "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
               "machine": machine_info(), "params": dataclasses.asdict(params), "summary": json_ready(summarise(raw))}
        out = Path(args.output)
        atomic_write_text(out / "results.json", json.dumps(doc, indent=1, default=float) + "\n")
    text = markdown(doc)
    if not args.from_json:
        atomic_write_text(Path(args.output) / "results.md", text)
    print(text)
    if args.update_readme:
        update_readme(Path(args.update_readme), text)
        print(f"updated {args.update_readme}", file=sys.stderr)
    return 0 if doc["summary"]["by_voxel_size"] else 1
