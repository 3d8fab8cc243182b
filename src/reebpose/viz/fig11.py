"""The paper's Fig. 11: coverage E_f per frame, our method against the baseline (+ joint error)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import require
from .fig10 import save_figure

MARKERS = {"improved": ("+", "#1f77b4"), "paper": ("o", "#2ca02c"), "baseline": ("x", "#d62728")}


def plot_fig11(coverage: Mapping[str, Sequence[float]], path: str | Path,
               error_mm: Mapping[str, Sequence[float]] | None = None, title: str = "") -> Path:
    """Write a PNG: E_f per frame for each method (top) and, when given, the mean joint error per frame (bottom).

    Parameters
    ----------
    coverage : {method: (F,) E_f per frame} (nan = failed frame).
    error_mm : {method: (F,) mean joint error per frame in mm}, optional (needs ground truth).
    """
    matplotlib = require("matplotlib", "viz")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 2 if error_mm else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 3.2 * rows), dpi=100, sharex=True, squeeze=False)
    for name, values in coverage.items():
        marker, colour = MARKERS.get(name, (".", None))
        v = np.asarray(values, float)
        axes[0, 0].plot(np.arange(len(v)), v, marker=marker, ls="-", lw=0.6, color=colour, label=name)
    axes[0, 0].set_ylabel("E_f = V_f / V")
    axes[0, 0].set_ylim(0, 1)
    axes[0, 0].axhspan(0.8, 0.9, color="#eeeeee", zorder=0, label="paper's range")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    if error_mm:
        for name, values in error_mm.items():
            marker, colour = MARKERS.get(name, (".", None))
            v = np.asarray(values, float)
            axes[1, 0].plot(np.arange(len(v)), v, marker=marker, ls="-", lw=0.6, color=colour, label=name)
        axes[1, 0].set_ylabel("mean joint error (mm)")
        axes[1, 0].legend(loc="upper left", fontsize=8)
    axes[-1, 0].set_xlabel("frame")
    return save_figure(fig, path, title)
