"""``OUT/report.html``: one self-contained page (figures inlined as base64 PNG, no network).

It shows the summary figures, coverage per frame (the paper's Fig. 11), error per frame when
ground truth exists, and a few frames drawn as in the paper's Fig. 10.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..core import FrameResult, GroundTruth, Voxels
from ..metrics import Evaluation, evaluate_results, stack_results
from ..quality import frame_overlap, is_suspect
from ..relabel import naming_of
from ..reseed import reseed_of
from . import plots

_STYLE = """body{font-family:system-ui,sans-serif;max-width:960px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 10px;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}img{max-width:100%}
.failed{color:#b00}"""


def _png(draw: Callable[[io.BytesIO], object]) -> str:
    """A data URI of the PNG that ``draw(file)`` writes."""
    buf = io.BytesIO()
    draw(buf)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _img(uri: str, alt: str) -> str:
    return f'<img src="{uri}" alt="{html.escape(alt)}">'


def _fmt(value: float | None, digits: int = 1, unit: str = "", missing: str = "n/a") -> str:
    return missing if value is None or not np.isfinite(value) else f"{value:.{digits}f}{unit}"


def summary_rows(results: Sequence[FrameResult], fps: float, ev: Evaluation | None) -> list[tuple[str, str]]:
    """(label, value) pairs of the report's summary table."""
    _, cov = stack_results(results)
    finite = cov[np.isfinite(cov)]
    failed = sum(not r.ok for r in results)
    suspect = sum(is_suspect(r) for r in results)
    rows = [("frames", str(len(results))), ("frame rate", f"{fps:g} fps"), ("failed frames", str(failed)),
            ("suspect frames (fit overlaps the voxels least)", str(suspect)),
            ("fitted again from their neighbours (new fit kept)",
             f"{sum(bool(reseed_of(r)) for r in results)} ({sum(bool(reseed_of(r).get('kept')) for r in results)})"),
            ("coverage E_f min", _fmt(finite.min() if finite.size else np.nan, 3)),
            ("coverage E_f median", _fmt(np.median(finite) if finite.size else np.nan, 3))]
    if ev is not None:
        rows += [("MPJPE (frames with a pose)", _fmt(ev.mpjpe_mm, 1, " mm"))]
        rows += [(f"PCK @ {k}", _fmt(100 * v, 1, " %")) for k, v in ev.pck.items()]
        rows += [("PCP (10 limbs)", _fmt(100 * ev.pcp, 1, " %")),
                 ("left/right swapped (arms, legs)", f"{ev.swapped['arms']}, {ev.swapped['legs']}")]
    return rows


def _summary_table(runs: dict[str, Sequence[FrameResult]], fps: float, evs: dict) -> str:
    """One column per run, one row per figure."""
    columns = {k: summary_rows(v, fps, evs[k]) for k, v in runs.items()}
    first = next(iter(columns.values()))
    head = "<tr><th></th>" + "".join(f"<th>{html.escape(k)}</th>" for k in columns) + "</tr>"
    body = "".join(
        "<tr><td>" + html.escape(name) + "</td>" + "".join(f"<td>{html.escape(rows[i][1])}</td>" for rows in columns.values())
        + "</tr>" for i, (name, _) in enumerate(first))
    return f"<table>{head}{body}</table>"


def _frames_to_draw(results: Sequence[FrameResult], count: int) -> list[int]:
    if not results:
        return []
    return sorted(set(np.linspace(0, len(results) - 1, min(count, len(results))).round().astype(int).tolist()))


def _frame_items(results, picks, truth, voxels_of) -> list[dict]:
    items = []
    for k in picks:
        r = results[k]
        vox = voxels_of(r.index) if voxels_of is not None else None
        items.append({
            "index": r.index, "failed": not r.ok,
            "joints": r.pose.joints if r.ok and r.pose is not None else None,
            "cylinders": r.pose.cylinders if r.ok and r.pose is not None else (),
            "points": vox.points if vox is not None else None,
            "truth": truth.joints[r.index] if truth is not None and r.index < truth.frames else None,
        })
    return items


def report_html(results: Sequence[FrameResult], fps: float, truth: GroundTruth | None = None,
                voxels_of: Callable[[int], Voxels | None] | None = None, title: str = "reebpose report",
                up: str = "z", draw: int = 4, label: str = "reebpose",
                compare: dict[str, Sequence[FrameResult]] | None = None) -> str:
    """The report page as one HTML string.

    Parameters
    ----------
    results : every frame's result, in order.
    truth : the sequence's ground truth, or None (then no error figures).
    voxels_of : frame index -> that frame's voxels (drawn behind the fit), or None.
    draw : how many frames to draw (evenly spread over the sequence).
    label : the name of ``results`` in the tables and plots.
    compare : other runs over the same frames (e.g. ``{"baseline": ...}``), summarised and plotted beside it.
    """
    runs = {label: results, **(compare or {})}
    evs = {k: evaluate_results(v, truth) if truth is not None else None for k, v in runs.items()}
    ev = evs[label]
    indices = [r.index for r in results]
    covs = {k: stack_results(v)[1] for k, v in runs.items()}
    suspect = [r for r in results if is_suspect(r)]
    marked = [r.index for r in suspect]
    parts = [f"<h1>{html.escape(title)}</h1>", "<h2>Summary</h2>", _summary_table(runs, fps, evs),
             "<h2>Coverage per frame (paper Fig. 11)</h2>",
             _img(_png(lambda f: plots.plot_coverage_per_frame(covs, f, indices=indices, suspect=marked)), "coverage per frame")]
    if ev is not None:
        errors = {k: e.frame_error_mm for k, e in evs.items()}
        parts += ["<h2>Error per frame</h2>",
                  _img(_png(lambda f: plots.plot_error_per_frame(errors, f, indices=indices, suspect=marked)), "error per frame"),
                  "<h3>Worst frames</h3>",
                  "<table><tr><th>frame</th><th>mean joint error</th></tr>" + "".join(
                      f"<tr><td>{w['index']}</td><td>{_fmt(w['error_mm'], 1, ' mm', missing='failed')}</td></tr>"
                      for w in ev.worst) + "</table>"]
    items = _frame_items(results, _frames_to_draw(results, draw), truth, voxels_of)
    if items:
        parts += ["<h2>Fitted frames (paper Fig. 10)</h2>",
                  "<p>Grey: voxels; orange: fitted cylinders; red: joints" + ("; blue: ground truth" if truth else "") + ".</p>",
                  _img(_png(lambda f: plots.plot_frames(items, f, up=up)), "fitted frames")]
    if suspect:
        parts += ["<h2>Suspect frames</h2><p>Their fit overlaps the voxels clearly less than the sequence's other frames "
                  "do (<code>quality.mark_suspect</code>): check them before use.</p><ul>"] + [
            _frame_line(r) for r in suspect] + ["</ul>"]
    rescued = [r for r in results if not is_suspect(r) and reseed_of(r).get("kept")]
    if rescued:
        parts += ["<h2>Frames fitted again from their neighbours</h2><p>Suspect after the first fit, fitted again with the "
                  "fits of the frames around as extra starts (<code>reseed.py</code>), and no longer suspect.</p><ul>"] + [
            _frame_line(r) for r in rescued] + ["</ul>"]
    failed = [r for r in results if not r.ok]
    if failed:
        parts += ["<h2>Failed frames</h2><ul>"] + [
            f'<li class="failed">frame {r.index}: {html.escape(r.error or "no reason given")}</li>' for r in failed] + ["</ul>"]
    body = "\n".join(parts)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{_STYLE}</style></head><body>\n{body}\n</body></html>\n")


def _frame_line(result: FrameResult) -> str:
    """A suspect (or rescued) frame's list item: its overlap, how it was fitted again, how it was renamed."""
    return f"<li>frame {result.index}: overlap {_fmt(frame_overlap(result), 3)}{_reseeded(result)}{_renamed(result)}</li>"


def _reseeded(result: FrameResult) -> str:
    """"; fitted again from frames ..." when the sequence fitted the frame again from its neighbours (``reseed``)."""
    how = reseed_of(result)
    if not how:
        return ""
    around = " and ".join(str(k) for k in how.get("from", []))
    return f"; fitted again from frame{'s' if len(how.get('from', [])) != 1 else ''} {around}: " + (
        "the new fit kept" if how.get("kept") else "the first fit kept")


def _renamed(result: FrameResult) -> str:
    """", renamed left <-> right (...)" when the sequence renamed the frame's sides (``relabel.relabel_sides``)."""
    naming = naming_of(result)
    if not naming:
        return ""
    which = {"all": "every side", "arms": "the arms", "legs": "the legs"}.get(naming, html.escape(str(naming)))
    return f"; renamed left &lt;-&gt; right ({which}) to agree with the frames around it"


def write_report(out_dir: str | Path, results: Sequence[FrameResult], fps: float, truth: GroundTruth | None = None,
                 voxels_of: Callable[[int], Voxels | None] | None = None, **options) -> Path:
    """Write ``out_dir/report.html`` (see ``report_html`` for the options) and return its path."""
    from ..io.atomic import atomic_write_text

    return atomic_write_text(Path(out_dir) / "report.html", report_html(results, fps, truth, voxels_of, **options))
