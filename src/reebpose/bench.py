"""The benchmark behind ``reebpose bench``: timings per stage, accuracy per method, and the peers.

For each CMU clip and voxel size it renders (once, cached) a synthetic studio sequence with
``reebpose.synth.cached_sequence``; then, pinned to one core (``bench_reeb.one_core``), it
times on every frame the steps before the fit in pipeline order (hull from the silhouettes,
surface, mu, Reeb graph; CPU and wall time) and the peer skeletonisers on the same voxels
(``bench_reeb.peer_skeletoniser``: kimimaro's TEASAR, scikit-image's skeletonize); the fit
developer's ``bench_fit.fit_sequence`` then fits and times every method (``paper``,
``improved``, the paper's ``baseline`` tracker) on those volumes and graphs, and
``metrics.evaluate`` scores them against the ground truth. A piece that is not built is
reported as missing; a frame whose step raises is reported as failed with the message.
Nothing is estimated or filled in.
"""

from __future__ import annotations

import importlib
import os
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from .config import BenchParams
from .errors import ReebposeError
from .metrics import evaluate

#: Where each piece lives (module:attribute), in the names of API.md.
STEPS: dict[str, str] = {
    "cached_sequence": "reebpose.synth:cached_sequence",
    "SequenceDir": "reebpose.io.sequence:SequenceDir",
    "hull": "reebpose.hull:carve",
    "surface": "reebpose.surface:extract_surface",
    "mu": "reebpose.geodesic:integral_geodesic",
    "reeb": "reebpose.reeb:reeb_graph",
    "fit": "reebpose.fit:fit_pose",
    "baseline": "reebpose.baseline:fit_from_previous",
    "fit_sequence": "reebpose.bench_fit:fit_sequence",
    "sequence_body": "reebpose.jobs:sequence_body",
}
STAGES: tuple[str, ...] = ("hull", "surface", "mu", "reeb", "fit", "total")
#: The peers of ``bench_reeb.peer_skeletoniser`` by its names, and the keys their figures go under.
PEER_KEYS: dict[str, str] = {"kimimaro": "kimimaro_teasar", "skimage": "skimage_skeletonize"}
PEERS: tuple[str, ...] = tuple(PEER_KEYS.values())


def find_steps() -> tuple[dict[str, Callable], dict[str, str]]:
    """The pipeline pieces that can be imported, and ``{name: why}`` for those that cannot."""
    found, missing = {}, {}
    for name, where in STEPS.items():
        module, attr = where.split(":")
        try:
            found[name] = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            missing[name] = f"{where} is not available ({type(exc).__name__}: {exc})"
    return found, missing


def _timed(times: dict, key: str, fn: Callable, *args, **kwargs):
    """Run ``fn``; record its CPU time under ``key`` and its wall time under ``key + "_wall"``."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    times[key] = time.process_time() - c0  # CPU time: on a shared machine wall time counts the neighbours' work
    times[f"{key}_wall"] = time.perf_counter() - w0
    return out


def _skeleton_steps(steps: dict, frame, grid, times: dict):
    """Voxels -> mesh -> mu -> Reeb graph of one frame, timing each step into ``times``."""
    if frame.silhouettes is not None and "hull" in steps:
        voxels = _timed(times, "hull", steps["hull"], frame.cameras, frame.silhouettes, grid)
    elif frame.voxels is not None:
        voxels = frame.voxels  # no hull step: the rendered voxels stand in, and hull is not timed
    else:
        raise RuntimeError(f"frame {frame.index}: no silhouettes to carve (hull missing) and no voxels")
    mesh = _timed(times, "surface", steps["surface"], voxels)
    mu = _timed(times, "mu", steps["mu"], mesh)
    graph = _timed(times, "reeb", steps["reeb"], mesh, mu)
    return voxels, graph


def skeleton_ends(peer: str, skeleton, voxels) -> np.ndarray:
    """(K, 3) world positions of the ends of a peer's skeleton (``bench_reeb.peer_skeletoniser`` output).

    kimimaro gives ``{label: Skeleton}`` with vertices in voxel index x anisotropy (mm); an end is a
    vertex of one edge. scikit-image gives a thinned bool grid; an end is a voxel of one 26-neighbour.
    """
    if peer == "kimimaro":
        ends = []
        for sk in skeleton.values():
            degree = np.bincount(np.asarray(sk.edges).ravel(), minlength=len(sk.vertices))
            ends.append(voxels.origin + np.asarray(sk.vertices)[degree == 1] / 1000.0)
        return np.concatenate(ends) if ends else np.zeros((0, 3))
    from scipy.ndimage import convolve

    skel = np.asarray(skeleton, dtype=bool)
    neighbours = convolve(skel.astype(np.uint8), np.ones((3, 3, 3), np.uint8), mode="constant") - 1
    return voxels.origin + voxels.spacing * np.argwhere(skel & (neighbours == 1))


def tips_found(ends: np.ndarray, tips: np.ndarray, radius: float) -> int:
    """How many of the true body tips (5, 3) have a skeleton end within ``radius`` metres."""
    if len(ends) == 0:
        return 0
    d = np.linalg.norm(np.asarray(tips)[:, None] - np.asarray(ends)[None], axis=-1)
    return int(np.sum(d.min(axis=1) <= radius))


def _peers(voxels, params: BenchParams, tips, times: dict, found: dict, missing: dict) -> None:
    """Time each peer skeletoniser on the frame's voxels; count the true tips its skeleton's ends find."""
    from .bench_reeb import peer_skeletoniser

    for name, key in PEER_KEYS.items():
        try:
            skeletonise = peer_skeletoniser(name)
        except (ReebposeError, ImportError) as exc:
            missing[key] = str(exc)
            continue
        skeleton = _timed(times, key, skeletonise, voxels)
        if tips is not None:
            found.setdefault(key, []).append(tips_found(skeleton_ends(name, skeleton, voxels), tips, params.tip_radius))


def _pipeline_params():
    from .pipeline import PipelineParams

    return PipelineParams()


class _SequenceBench:
    """The running state of one sequence: per-frame times, volumes and graphs, failures, tip hits."""

    def __init__(self, seq, steps: dict, params: BenchParams):
        self.seq, self.steps, self.params = seq, steps, params
        self.truth, self.grid, self.up = seq.ground_truth, seq.info.grid, seq.info.up_vector
        # the body `reebpose estimate` would use: measured from a few frames of the sequence, never the truth
        self.body = steps["sequence_body"](str(seq.path), None, _pipeline_params(), seq.source)
        self.methods = [m for m in params.methods.split(",") if m and _method_step(m) in steps]
        self.frames: list[dict] = []
        self.volumes: list = []  # (voxels, graph) per frame, None where a step before the fit failed
        self.tips: dict = {}
        self.failures: list[dict] = []
        self.missing: dict = {}
        self.accuracy: dict = {}

    def warm_up(self) -> None:
        """Run frame 0 once untimed: kernels compile and caches fill before anything is timed."""
        try:
            voxels, graph = _skeleton_steps(self.steps, self.seq.frame(0), self.grid, {})
            self.steps["fit_sequence"]([voxels], [graph], self.body, "improved", self.up)
        except Exception:  # noqa: BLE001, S110 - frame 0's failure is measured, and reported, by the timed run
            pass

    def frame(self, i: int) -> dict:
        """The steps before the fit, and the peers, on frame ``i``: their times."""
        times: dict = {}
        self.frames.append(times)
        try:
            voxels, graph = _skeleton_steps(self.steps, self.seq.frame(i), self.grid, times)
        except Exception as exc:  # noqa: BLE001 - recorded per frame, never hidden
            self.failures.append({"frame": i, "stage": _failed_stage(times), "error": f"{type(exc).__name__}: {exc}"})
            self.volumes.append(None)
            return times
        self.volumes.append((voxels, graph))
        tips = None if self.truth is None or self.truth.tips is None else self.truth.tips[i]
        if tips is not None:
            self.tips.setdefault("reeb_leaves", []).append(
                tips_found(graph.positions[list(graph.leaves)], tips, self.params.tip_radius))
        if self.params.peers:
            _peers(voxels, self.params, tips, times, self.tips, self.missing)
        return times

    def fit_all(self) -> None:
        """Every method on the frames' volumes (``bench_fit.fit_sequence``): CPU time and accuracy per frame."""
        ok = [i for i, v in enumerate(self.volumes) if v is not None]
        for m in self.methods:
            result = self.steps["fit_sequence"]([self.volumes[i][0] for i in ok], [self.volumes[i][1] for i in ok],
                                                self.body, m, self.up)
            pred, cov = np.full((len(self.frames), 15, 3), np.nan), np.full(len(self.frames), np.nan)
            for k, i in enumerate(ok):
                if result["status"][k].startswith("failed"):
                    self.failures.append({"frame": i, "stage": f"fit_{m}", "error": result["status"][k][8:]})
                    continue
                pred[i], cov[i] = result["joints"][k], result["coverage"][k]
                self.frames[i][f"fit_{m}"] = float(result["cpu"][k])
            if self.truth is not None:
                self.accuracy[m] = {"pred": pred, "truth": self.truth.joints[: len(pred)], "coverage": cov}
        for times in self.frames:
            if "fit_improved" in times:
                times["fit"] = times["fit_improved"]
            if all(s in times for s in STAGES[:-1]):  # no total without every stage, hull included
                times["total"] = sum(times[s] for s in STAGES[:-1])


def _method_step(method: str) -> str:
    return "baseline" if method == "baseline" else "fit"


def bench_sequence(seq_dir, steps: dict, params: BenchParams, log: Callable[[str], None]) -> dict:
    """Time and score every frame of one rendered sequence: raw per-frame data."""
    from .bench_reeb import one_core

    # carve from the silhouettes when the sequence has them, so the hull is timed on the studio's images
    source = "silhouettes" if (Path(seq_dir) / "silhouettes").is_dir() and "hull" in steps else None
    run = _SequenceBench(steps["SequenceDir"](seq_dir, source=source), steps, params)
    with one_core():  # as the step benchmarks do: one core, so two runs on the shared machine compare
        run.warm_up()
        for i in range(len(run.seq)):
            times = run.frame(i)
            log(f"  frame {i}: " + ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in times.items() if not k.endswith("_wall")))
        if "fit_sequence" in steps:
            run.fit_all()
            log("  fit: " + ", ".join(f"{m} {1000 * np.nanmedian([t.get(f'fit_{m}', np.nan) for t in run.frames]):.0f} ms"
                                      for m in run.methods))
    return {"frames": run.frames, "failures": run.failures, "tips": run.tips, "missing": run.missing,
            "accuracy": run.accuracy, "memory_mb": _stage_memory(steps, run.seq, run.grid)}


def _failed_stage(times: dict) -> str:
    for s in ("hull", "surface", "mu", "reeb"):
        if s not in times:
            return s
    return "fit"


def _stage_memory(steps: dict, seq, grid) -> dict:
    """Peak Python-tracked memory (MB, tracemalloc) of each step on the first frame."""
    if len(seq) == 0:
        return {}
    peaks: dict = {}
    try:
        frame = seq.frame(0)
        tracemalloc.start()
        tracked = {}
        for stage, run in _memory_plan(steps, frame, grid, tracked):
            tracemalloc.reset_peak()
            tracked[stage] = run()
            peaks[stage] = tracemalloc.get_traced_memory()[1] / 2**20
    except Exception as exc:  # noqa: BLE001
        peaks["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        tracemalloc.stop()
    return peaks


def _memory_plan(steps, frame, grid, tracked):
    if frame.silhouettes is not None and "hull" in steps:
        yield "hull", lambda: steps["hull"](frame.cameras, frame.silhouettes, grid)
    else:
        tracked["hull"] = frame.voxels
    yield "surface", lambda: steps["surface"](tracked["hull"])
    yield "mu", lambda: steps["mu"](tracked["surface"])
    yield "reeb", lambda: steps["reeb"](tracked["surface"], tracked["mu"])


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MB (Linux reports kilobytes, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (2**20 if sys.platform == "darwin" else 2**10)


def run_bench(params: BenchParams = BenchParams(), log: Callable[[str], None] = print) -> dict:
    """Run the whole benchmark; returns the raw results (``summarise`` turns them into figures)."""
    steps, missing = find_steps()
    raw = {"params": params.__dict__, "missing": missing, "runs": []}
    if "cached_sequence" not in steps or "SequenceDir" not in steps:
        log("bench: cannot render or read the CMU sequences: " + "; ".join(missing.values()))
        return raw
    needed = [s for s in ("surface", "mu", "reeb", "sequence_body") if s not in steps]
    if needed:
        log("bench: pipeline steps are missing: " + ", ".join(needed))
        return raw
    for size in (float(v) for v in params.voxel_sizes.split(",") if v):
        for clip in (c for c in params.clips.split(",") if c):
            log(f"bench: {clip} at {size * 100:g} cm, frames {params.start}..{params.start + params.frames - 1}")
            seq_dir = steps["cached_sequence"](clip, slice(params.start, params.start + params.frames), voxel_size=size)
            run = bench_sequence(seq_dir, steps, params, log)
            run.update(clip=clip, voxel_size=size, peak_rss_mb=peak_rss_mb(),
                       load=os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"))
            raw["runs"].append(run)
    return raw


def quick_params(params: BenchParams) -> BenchParams:
    """A small run: one clip, three frames, both resolutions."""
    return replace(params, clips=params.clips.split(",")[0], frames=3)


def accuracy_summary(runs: list[dict], method: str) -> dict | None:
    """Pooled accuracy of one method over the given runs (frames of all clips together)."""
    parts = [r["accuracy"][method] for r in runs if method in r.get("accuracy", {})]
    if not parts:
        return None
    ev = evaluate(np.concatenate([p["pred"] for p in parts]), np.concatenate([p["truth"] for p in parts]),
                  np.concatenate([p["coverage"] for p in parts]))
    return {"frames": ev.frames, "failed": ev.failed, "mpjpe_mm": ev.mpjpe_mm, "pck": ev.pck, "pcp": ev.pcp,
            "swapped": ev.swapped, "coverage_min": ev.coverage_min, "coverage_median": ev.coverage_median}


def summarise(raw: dict) -> dict:
    """Figures per voxel size: stage timings (median, p90), fps, memory, peers, ratios, accuracy."""
    from .bench_reeb import summary

    out = {"missing": dict(raw.get("missing", {})), "by_voxel_size": {}}
    for r in raw["runs"]:
        out["missing"].update(r.get("missing", {}))
    sizes = sorted({r["voxel_size"] for r in raw["runs"]}, reverse=True)
    methods = [m for m in raw["params"]["methods"].split(",") if m]
    for size in sizes:
        runs = [r for r in raw["runs"] if r["voxel_size"] == size]
        frames = [t for r in runs for t in r["frames"]]
        keys = [*STAGES, "fit_paper", "fit_baseline", *PEERS]
        keys += [f"{k}_wall" for k in keys]
        timing = {k: summary([t[k] for t in frames if k in t]) for k in keys if any(k in t for t in frames)}
        entry = {"clips": [r["clip"] for r in runs], "frames": len(frames), "timing": timing,
                 "failures": [dict(f, clip=r["clip"]) for r in runs for f in r["failures"]],
                 "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
                 "load": max(r.get("load", float("nan")) for r in runs),
                 "stage_peak_mb": _max_dicts([r["memory_mb"] for r in runs]),
                 "accuracy": {m: accuracy_summary(runs, m) for m in methods},
                 "accuracy_by_clip": {r["clip"]: {m: accuracy_summary([r], m) for m in methods} for r in runs},
                 "tips_found": {k: float(np.mean(v)) for k, v in _merge_lists([r["tips"] for r in runs]).items()}}
        if "total" in timing:
            entry["fps"] = 1000.0 / timing["total"]["median_ms"]  # one core, CPU time: the shared machine's load aside
        entry["ratios"] = _ratios(timing)
        out["by_voxel_size"][f"{size:g}"] = entry
    if len(sizes) >= 2:
        a, b = (out["by_voxel_size"][f"{s:g}"]["timing"] for s in sizes[:2])
        out["fine_over_coarse"] = {k: b[k]["median_ms"] / a[k]["median_ms"] for k in a if k in b and a[k]["median_ms"] > 0}
    return out


def _ratios(timing: dict) -> dict:
    """Machine-independent figures: each stage's share of the total, and our skeleton against each peer."""
    med = {k: v["median_ms"] for k, v in timing.items()}
    out = {}
    if med.get("total"):
        out.update({f"{s}_share": med[s] / med["total"] for s in STAGES[:-1] if s in med})
    ours = sum(med.get(s, np.nan) for s in ("surface", "mu", "reeb"))
    for peer in PEERS:
        if peer in med and np.isfinite(ours) and med[peer] > 0:
            out[f"reeb_skeleton_over_{peer}"] = ours / med[peer]
    if "fit_paper" in med and med.get("fit"):
        out["fit_paper_over_improved"] = med["fit_paper"] / med["fit"]
    return out


def _max_dicts(dicts: list[dict]) -> dict:
    out: dict = {}
    for d in dicts:
        for k, v in d.items():
            if isinstance(v, float):
                out[k] = max(out.get(k, 0.0), v)
    return out


def _merge_lists(dicts: list[dict]) -> dict:
    out: dict = {}
    for d in dicts:
        for k, v in d.items():
            if isinstance(v, list):
                out.setdefault(k, []).extend(v)
    return out
