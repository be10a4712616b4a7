"""Histogram figure of a Monte Carlo campaign (``histograms.png``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .figures import save_figure

__all__ = ["histogram_figure", "save_histograms"]

#: (column, axis label) of the panels.
PANELS = (
    ("mean_abs_error", "mean |q2 - y_ref| [rad]"),
    ("mean_abs_error_second_half", "mean |q2 - y_ref|, 2nd half [rad]"),
    ("max_abs_tau", "max |tau| [N m]"),
    ("chattering", "chattering [N m/s]"),
    ("q1_min", "min q1 [rad]"),
    ("q1_max", "max q1 [rad]"),
)


def histogram_figure(rows: np.ndarray, columns: Sequence[str], title: str = "") -> Figure:
    """Histograms of the main metrics of a campaign; successful and failed runs stacked.

    Parameters
    ----------
    rows : ndarray, shape (nruns, ncols)
        ``runs.csv`` rows.
    columns : sequence of str
        Column names of ``rows`` (must include the metric names, ``success``).
    """
    col = {c: j for j, c in enumerate(columns)}
    ok = rows[:, col["success"]] > 0.5
    # A fixed layout and one filled outline per stack (not one patch per bar) draw in half the
    # time of a constrained layout of bars (benchmarks/bench_startup.py: the figure is a
    # sizeable part of a short campaign's time).
    fig = Figure(figsize=(11, 6.5), dpi=150)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.085, top=0.92, wspace=0.22, hspace=0.3)
    axes = fig.subplots(2, 3)
    for ax, (name, label) in zip(axes.ravel(), PANELS):
        v = rows[:, col[name]]
        fin = np.isfinite(v)
        data = [v[fin & ok], v[fin & ~ok]]
        if fin.any():
            ax.hist(data, bins=30, stacked=True, histtype="stepfilled",
                    color=["tab:blue", "tab:red"],
                    label=[f"success ({int(ok.sum())})", f"failure ({int((~ok).sum())})"])
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    rate = ok.mean() if ok.size else float("nan")
    fig.suptitle(f"{title}  —  success rate {rate * 100:.1f} %" if title else
                 f"success rate {rate * 100:.1f} %")
    return fig


def save_histograms(rows: np.ndarray, columns: Sequence[str], path: str | os.PathLike,
                    title: str = "") -> Path:
    """Write :func:`histogram_figure` to ``path``."""
    return save_figure(histogram_figure(rows, columns, title), path)
