"""Benchmark: silhouettes from rendered colour images, end to end (``reebpose bench`` calls ``run``).

A CMU clip is rendered (once, cached) with ``SynthParams.color``: shaded colour frames
over a furnished room and each camera's clean plate. Then, into a copy of the sequence,
``reebpose silhouettes SEQ --images SEQ/images --backgrounds SEQ/backgrounds`` extracts
the masks, which are scored against the rendered ones (IoU per camera and frame), and
``reebpose estimate --source silhouettes`` runs on the clean masks and on the extracted
ones; both are scored against the ground truth, and the ratio of their MPJPEs is the
price of the background subtraction. Run it alone with ``python -m reebpose.bench_color``.

Two truths for the IoU: the sequence's masks are conservative (a pixel partly covered
by the body is person, half a pixel wider all round than the body), the "centre" masks
mark the pixels whose centre the body covers, the silhouette an ideal matting of the
box-filtered image gives at half coverage. Poses are also estimated from the centre
masks, and from both with the clean run's body: a control that tells the fit's own
instability (a frame turned round flips on a 2 % change of the body) from the price of
the extraction.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from .config import SilhouetteParams

COPIED = ("sequence.json", "cameras.json", "ground_truth.json")
GROSS_MM = 300.0  # a frame this wrong has the body turned round or its limbs exchanged: the fit's failure, not the masks' detail


def run(clip: str = "cmu_05_06", frames: slice = slice(0, 12), method: str = "improved",
        params: SilhouetteParams = SilhouetteParams(), work: str | Path | None = None) -> dict:
    """Extract, score and estimate; returns the figures (see :func:`format_report`).

    Parameters
    ----------
    frames : frames of the clip at 30 fps (each costs about 2 s to render once, and five estimates; fewer than 12
        say little: one frame the fit turns round moves the MPJPE by 20-30 mm).
    work : directory for the copy and the estimates (default: a temporary one, removed).
    """
    from .synth import cached_sequence

    seq = cached_sequence(clip, frames, color=True)
    tmp = None if work is not None else tempfile.mkdtemp(prefix="bench_color_")
    root = Path(work if work is not None else tmp)
    try:
        extracted, centre = root / "extracted", root / "centre"
        _copy(seq, extracted)
        t0 = time.perf_counter()
        _cli(["silhouettes", str(extracted), "--images", str(seq / "images"), "--backgrounds", str(seq / "backgrounds"),
              *_flags(params)])
        seconds = time.perf_counter() - t0
        write_centre_masks(seq, centre)
        report = {"sequence": str(seq), "clip": clip, "frames": _count(seq), "method": method,
                  "silhouette_params": asdict(params), "extract_seconds_per_frame": seconds / _count(seq),
                  "iou": mask_iou(seq, extracted, centre)}
        report.update(_estimates(seq, extracted, centre, root, method))
        return report
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _estimates(seq: Path, extracted: Path, centre: Path, root: Path, method: str) -> dict:
    """Estimates from the clean, extracted and centre masks (the last two also with the clean run's body), and ratios."""
    est = {"clean": _estimate(seq, root / "poses_clean", method),
           "extracted": _estimate(extracted, root / "poses_extracted", method),
           "centre": _estimate(centre, root / "poses_centre", method)}
    body = root / "poses_clean" / "body.json"
    est["extracted_clean_body"] = _estimate(extracted, root / "poses_extracted_clean_body", method, body)
    est["centre_clean_body"] = _estimate(centre, root / "poses_centre_clean_body", method, body)
    clean = est["clean"]
    return {"estimates": est,
            "mpjpe_ratio": _ratio(est["extracted"]["mpjpe_mm"], clean["mpjpe_mm"]),
            "mpjpe_ratio_clean_body": _ratio(est["extracted_clean_body"]["mpjpe_mm"], clean["mpjpe_mm"]),
            "median_frame_ratio": _ratio(est["extracted"]["median_frame_mm"], clean["median_frame_mm"]),
            "mpjpe_ratio_centre": _ratio(est["centre"]["mpjpe_mm"], clean["mpjpe_mm"])}


def write_centre_masks(seq: Path, out: Path) -> None:
    """A copy of ``seq`` whose silhouettes mark the pixels whose centre its meshes cover (the ideal extraction)."""
    from .io.cameras import read_cameras
    from .io.meshes import read_mesh
    from .io.sequence import frame_name, write_frame_silhouettes
    from .synth.render import render_silhouettes

    _copy(seq, out)
    cameras = read_cameras(seq / "cameras.json")
    for i in range(_count(seq)):
        masks = render_silhouettes(read_mesh(seq / "meshes" / frame_name(i, ".ply")), cameras, conservative=False)
        write_frame_silhouettes(out, i, cameras, masks)


def mask_iou(seq: Path, extracted: Path, centre: Path) -> dict:
    """IoU of ``extracted``'s silhouettes with ``seq``'s (conservative) and with ``centre``'s (:func:`write_centre_masks`)."""
    from .io.cameras import read_cameras
    from .io.images import read_mask
    from .io.sequence import frame_name

    cameras = read_cameras(seq / "cameras.json")
    iou = {"conservative": np.zeros((_count(seq), len(cameras))), "centre": np.zeros((_count(seq), len(cameras)))}
    for i in range(_count(seq)):
        for k, cam in enumerate(cameras):
            got = read_mask(extracted / "silhouettes" / cam.name / frame_name(i, ".png"))
            for truth, where in (("conservative", seq), ("centre", centre)):
                iou[truth][i, k] = _iou(got, read_mask(where / "silhouettes" / cam.name / frame_name(i, ".png")))
    return {truth: {"mean": float(a.mean()), "min": float(a.min()),
                    "per_camera": {c.name: float(v) for c, v in zip(cameras, a.mean(axis=0))},
                    "per_frame": [float(v) for v in a.mean(axis=1)]} for truth, a in iou.items()}


def _copy(seq: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        shutil.copy2(seq / name, out / name)


def _estimate(seq: Path, out: Path, method: str, body: Path | None = None) -> dict:
    from .io.ground_truth import read_ground_truth
    from .io.poses import read_poses_json
    from .metrics import evaluate_results

    t0 = time.perf_counter()
    _cli(["estimate", str(seq), "-o", str(out), "--source", "silhouettes", "--method", method, "--no-scene"]
         + (["--body", str(body)] if body is not None else []))
    seconds = time.perf_counter() - t0
    _fps, results = read_poses_json(out / "poses.json")
    ev = evaluate_results(results, read_ground_truth(seq / "ground_truth.json"))
    errors = np.array([np.nan if v is None else v for v in ev.frame_error_mm])
    return {"mpjpe_mm": ev.mpjpe_mm, "pcp": ev.pcp, "pck": ev.pck, "failed": ev.failed, "swapped": ev.swapped,
            "coverage_median": ev.coverage_median, "frame_error_mm": ev.frame_error_mm,
            "median_frame_mm": float(np.nanmedian(errors)), "gross_frames": int(np.sum(errors > GROSS_MM)),
            "seconds_per_frame": seconds / max(ev.frames, 1)}


def format_report(report: dict) -> str:
    """A few lines: IoU against both truths, and clean vs extracted MPJPE."""
    iou = report["iou"]
    lines = [f"colour images -> silhouettes -> poses: {report['clip']}, {report['frames']} frames, method {report['method']}",
             f"  extraction: {report['extract_seconds_per_frame']:.2f} s per frame (all cameras)"]
    for truth in ("centre", "conservative"):
        per_cam = " ".join(f"{v:.3f}" for v in iou[truth]["per_camera"].values())
        lines.append(f"  IoU vs {truth:12s} masks: mean {iou[truth]['mean']:.4f}, min {iou[truth]['min']:.4f} (per camera {per_cam})")
    for name, e in report["estimates"].items():
        per_frame = " ".join("-" if v is None else f"{v:.0f}" for v in e["frame_error_mm"])
        lines.append(f"  MPJPE from {name:20s} masks: {e['mpjpe_mm']:.1f} mm, PCP {e['pcp']:.3f}, failed {e['failed']}, "
                     f"swapped {e['swapped']}, gross (> {GROSS_MM:.0f} mm) {e['gross_frames']}, median frame "
                     f"{e['median_frame_mm']:.0f} mm, E_f median {e['coverage_median']:.3f}; per frame (mm) {per_frame}")
    lines.append(f"  MPJPE ratio extracted / clean: {report['mpjpe_ratio']:.3f} (done when <= 1.1, IoU >= 0.97); "
                 f"with the clean run's body {report['mpjpe_ratio_clean_body']:.3f}; "
                 f"median frame error ratio {report['median_frame_ratio']:.3f}; "
                 f"ideal (centre) masks / clean {report['mpjpe_ratio_centre']:.3f}")
    return "\n".join(lines)


def _flags(params: SilhouetteParams) -> list[str]:
    """The ``reebpose silhouettes`` flags that reproduce ``params``."""
    out = []
    for f in fields(params):
        value, flag = getattr(params, f.name), "--" + f.name.replace("_", "-")
        out += [flag if value else "--no-" + flag[2:]] if isinstance(value, bool) else [flag, str(value)]
    return out


def _cli(argv: list[str]) -> None:
    import contextlib
    import io

    from . import cli
    from .errors import ReebposeError

    text = io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
        code = cli.main(argv)
    if code != 0:
        raise ReebposeError(f"reebpose {' '.join(argv)} exited with {code}:\n{text.getvalue()[-2000:]}")


def _ratio(a: float, b: float) -> float:
    return a / b if b else float("nan")


def _count(seq: Path) -> int:
    return int(json.loads((seq / "sequence.json").read_text())["frames"])


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m reebpose.bench_color", description=__doc__.splitlines()[0])
    ap.add_argument("--clip", default="cmu_05_06")
    ap.add_argument("--frames", type=int, default=12, help="frames from the start of the clip (default 12)")
    ap.add_argument("--method", default="improved", choices=("improved", "paper", "baseline"))
    ap.add_argument("--work", default=None, help="keep the copy and the estimates here")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    report = run(args.clip, slice(0, args.frames), args.method, work=args.work)
    print(format_report(report))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
