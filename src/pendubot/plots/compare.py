"""Overlay figures of the controller comparison (:mod:`pendubot.analysis.compare`)."""

from __future__ import annotations

import matplotlib
from matplotlib.figure import Figure

from .figures import _STYLE, COLORS, envelope

__all__ = ["comparison_figure", "internal_dynamics_figure", "controller_color", "CONTROLLER_COLORS"]

#: One colour per controller name (colour-blind safe, Okabe-Ito).
CONTROLLER_COLORS = {"ts": COLORS["ts"], "smc": COLORS["smc"], "smr": "#009E73",
                     "exact": "#CC79A7"}
_FALLBACK = ("#E69F00", "#56B4E9", "#F0E442", "#000000")


def controller_color(name: str, k: int = 0) -> str:
    """The colour of controller ``name`` (``k``: its position, for names without one)."""
    return CONTROLLER_COLORS.get(name, _FALLBACK[k % len(_FALLBACK)])


def comparison_figure(comparison, scenario: str) -> Figure:
    """q2 with y_ref, the error q2 - y_ref, q1 and the applied torque of every controller on
    one scenario, overlaid; a diverged run ends where it diverged (marked with x)."""
    with matplotlib.rc_context(_STYLE):
        fig = Figure(figsize=(7.0, 8.0), layout="constrained")
        axes = fig.subplots(4, 1, sharex=True)
        ref_drawn = False
        for k, c in enumerate(comparison.controllers):
            res = comparison.results.get((scenario, c))
            if res is None:
                continue
            col = controller_color(c, k)
            lab = c + ("" if res.ok else f" (diverged at {res.diverged_at:.3g} s)")
            if not ref_drawn and res.t.size:
                axes[0].plot(res.t, res.y_ref, color="k", lw=0.8, ls="--", label="y_ref")
                ref_drawn = True
            axes[0].plot(res.t, res.q2, color=col, label=lab)
            axes[1].plot(res.t, res.error, color=col)
            axes[2].plot(res.t, res.q1, color=col)
            axes[3].plot(*envelope(res.t, res.tau), color=col, lw=0.7)
            if not res.ok and res.t.size:
                for ax, y in zip(axes, (res.q2, res.error, res.q1, res.tau)):
                    ax.plot(res.t[-1], y[-1], "x", color=col, ms=7)
        axes[0].set_ylabel("q2 [rad]")
        axes[1].set_ylabel("q2 - y_ref [rad]")
        axes[2].set_ylabel("q1 [rad]")
        axes[3].set_ylabel("tau [N m]")
        axes[3].set_xlabel("t [s]")
        axes[1].set_ylim(-1.0, 1.0)
        axes[3].set_ylim(-12, 12)
        axes[3].text(0.99, 0.02, "axes clipped: error at +-1 rad, torque at +-12 N m", transform=axes[3].transAxes,
                     ha="right", fontsize=7)
        axes[0].legend(loc="upper right", fontsize=7, ncols=2)
        fig.suptitle(f"controller comparison: {scenario}")
    return fig


def internal_dynamics_figure(result, title: str = "") -> Figure:
    """q1 and the absolute angle q1 + q2 of link 2 over one run (upright: pi/2), with q2's
    tracking error below: what a surface on q2 alone leaves to itself."""
    import math

    with matplotlib.rc_context(_STYLE):
        fig = Figure(figsize=(7.0, 4.5), layout="constrained")
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        ax1.plot(result.t, result.q1, color="#D55E00", label="q1")
        ax1.plot(result.t, result.absolute_angle2, color="#009E73", label="q1 + q2 (link 2)")
        ax1.axhline(math.pi / 2, color="k", lw=0.7, ls=":", label="upright, pi/2")
        ax1.set_ylabel("angle [rad]")
        ax1.legend(loc="best", fontsize=7)
        ax2.plot(result.t, result.error, color="#0072B2")
        ax2.set_ylabel("q2 - y_ref [rad]")
        ax2.set_xlabel("t [s]")
        if not result.ok:
            for ax in (ax1, ax2):
                ax.axvline(result.diverged_at, color="#555555", ls="--", lw=0.8)
            ax1.text(result.diverged_at, ax1.get_ylim()[1], f" diverged at {result.diverged_at:.3g} s",
                     va="top", fontsize=7)
        fig.suptitle(title or f"internal dynamics under '{result.config.get('controller', '?')}'")
    return fig
