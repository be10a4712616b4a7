"""Figure of the robustness benchmark: score per category and success per level."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from .compare import controller_color

__all__ = ["robustness_figure", "scores_figure"]

_LEVEL_LABELS = {
    "model": "parameter factor (plant only)",
    "velocity_noise": "velocity noise sigma [rad/s]",
    "torque_noise": "torque noise sigma [N m]",
    "actuator_lag": "actuator lag T [s]",
    "delay": "input delay [s]",
    "perturbation": "perturbation run",
}


def robustness_figure(result) -> Figure:
    """Scores of one controller (bar chart) and, per category, which levels succeeded.

    Parameters
    ----------
    result : pendubot.analysis.robustness.RobustnessResult
    """
    cats = [c for c in result.scores if c != "overall"]
    fig = Figure(figsize=(12, 7), dpi=150, layout="constrained")
    grid = fig.add_gridspec(3, 3)
    ax0 = fig.add_subplot(grid[0, :])
    vals = [result.scores[c] for c in cats]
    bars = ax0.bar(cats, vals, color="tab:blue")
    for b, v in zip(bars, vals):
        ax0.text(b.get_x() + b.get_width() / 2, v + 0.02, f"{v:.2f}", ha="center", fontsize=8)
    ax0.axhline(result.scores["overall"], color="k", ls="--", lw=1,
                label=f"overall {result.scores['overall']:.2f}")
    ax0.set_ylim(0, 1.15)
    ax0.set_ylabel("fraction of successful runs")
    ax0.set_title(f"robustness of '{result.controller}'")
    ax0.legend(loc="lower right", fontsize=8, framealpha=0.9)
    table = result.table()
    for k, cat in enumerate(cats[:6]):
        ax = fig.add_subplot(grid[1 + k // 3, k % 3])
        rows = [r for r in table if r["category"] == cat]
        if cat == "model":
            names = sorted({r["parameter"] for r in rows}, key=[r["parameter"] for r in rows].index)
            for j, name in enumerate(names):
                sub = [r for r in rows if r["parameter"] == name]
                x = [r["level"] for r in sub]
                ok = np.array([r["success"] for r in sub])
                ax.scatter(x, [j] * len(x), c=np.where(ok, "tab:green", "tab:red"), s=18)
            ax.set_yticks(range(len(names)), names)
        else:
            x = np.array([r["level"] for r in rows])
            ok = np.array([r["success"] for r in rows])
            err = np.array([r["mean_abs_error_second_half"] for r in rows], dtype=float)
            err = np.where(np.isfinite(err), err, np.nan)
            ax.scatter(x, np.where(np.isfinite(err), err, 0.0),
                       c=np.where(ok, "tab:green", "tab:red"), s=18)
            ax.set_ylabel("2nd-half mean |e| [rad]", fontsize=8)
            if cat not in ("perturbation",) and np.all(x > 0):
                ax.set_xscale("log")
        ax.set_xlabel(_LEVEL_LABELS.get(cat, cat), fontsize=8)
        ax.set_title(f"{cat}: {result.scores[cat]:.2f}", fontsize=9)
        ax.grid(alpha=0.3)
    fig.text(0.995, 0.005, "green: success, red: failure (diverged runs at 0)", ha="right",
             fontsize=7)
    return fig


def scores_figure(results: Sequence) -> Figure:
    """Scores of several controllers side by side (one group of bars per category)."""
    cats = [c for c in results[0].scores]
    fig = Figure(figsize=(10, 4), dpi=150, layout="constrained")
    ax = fig.add_subplot()
    width = 0.8 / max(len(results), 1)
    x = np.arange(len(cats))
    for j, r in enumerate(results):
        ax.bar(x + (j - (len(results) - 1) / 2) * width, [r.scores[c] for c in cats], width,
               label=r.controller, color=controller_color(r.controller, j))
    ax.set_xticks(x, cats)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of successful runs")
    ax.set_title("robustness scores")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return fig
