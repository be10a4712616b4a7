r"""The figures of section IV (Figs. 2, 5-8) and one the paper lacks (q1), from results only.

Every function returns a new :class:`matplotlib.figure.Figure` built without ``pyplot``;
:func:`save_figure` writes it atomically at ``DPI``.  The conventions shared by all figures
(colours, panels, diverged runs, thinning by :func:`envelope`): ``docs/design/output.md``.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path
from typing import Callable, Sequence

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..control.ts_fuzzy import TSFuzzyRegulator
from ..errors import PendubotError
from ..io import temporary_file
from ..simulation.result import Result

__all__ = [
    "COLORS",
    "CONTROLLER_LABELS",
    "delta_q2",
    "DPI",
    "envelope",
    "fig2_memberships",
    "fig5_tracking",
    "fig6_error",
    "fig7_control",
    "fig8_disturbance",
    "fig_q1",
    "save_figure",
]

#: Okabe-Ito colours used consistently across figures.
COLORS = {
    "ts": "#0072B2",  # blue
    "smc": "#D55E00",  # vermilion
    "reference": "#000000",
    "pulse": "#E69F00",  # orange
    "absolute": "#009E73",  # green: q1 + q2
    "diverged": "#555555",
    "memberships": ("#0072B2", "#009E73", "#E69F00", "#CC79A7", "#D55E00"),
}
#: Panel titles by controller id (``Result.config["controller"]``).
CONTROLLER_LABELS = {"ts": "TS fuzzy controller", "smc": "sliding-mode controller"}
#: Resolution of saved figures [dots per inch].
DPI = 200
#: Points kept per curve by :func:`envelope` when plotting.
MAX_POINTS = 4000

_STYLE = {
    "font.size": 9,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.1,
    "savefig.dpi": DPI,
}
_WIDTH = 7.0  # figure width [in], a two-column page width


def _styled(fn: Callable[..., Figure]) -> Callable[..., Figure]:
    """Build the figure inside an ``rc_context`` with the package style (no global change)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs) -> Figure:
        with matplotlib.rc_context(_STYLE):
            return fn(*args, **kwargs)

    return wrapper


# -- data helpers ---------------------------------------------------------------------------
def envelope(t, y, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Thin a curve for plotting while keeping its extremes.

    The samples are split into about ``max_points / 2`` equal bins; of each bin the minimum and
    the maximum are kept (in time order), plus the first and last sample, so the thinned curve
    has the same range as the original in every bin (a chattering signal keeps its band).

    Parameters
    ----------
    t, y : array_like, shape (n,)
        Sample times [s] and values.
    max_points : int
        Upper bound (about) on the returned length; curves this short are returned unchanged.

    Returns
    -------
    t_thin, y_thin : ndarray, shape (m,), m <= max_points + 2
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if t.shape != y.shape:
        raise PendubotError(f"envelope needs t and y of one shape, got {t.shape} and {y.shape}")
    if max_points < 4:
        raise PendubotError(f"envelope needs max_points >= 4, got {max_points}")
    if n <= max_points:
        return t, y
    bins = max_points // 2
    size = n // bins
    m = bins * size
    blocks = y[:m].reshape(bins, size)
    base = np.arange(bins) * size
    keep = [base + blocks.argmin(axis=1), base + blocks.argmax(axis=1), [0, n - 1]]
    if m < n:  # the ragged tail
        tail = y[m:]
        keep.append([m + int(tail.argmin()), m + int(tail.argmax())])
    idx = np.unique(np.concatenate([np.asarray(k, dtype=np.int64) for k in keep]))
    return t[idx], y[idx]


def delta_q2(disturbed: Result, nominal: Result) -> tuple[np.ndarray, np.ndarray]:
    """Effect of a disturbance on ``q2``: ``q2(disturbed) - q2(nominal)`` [rad].

    Evaluated at the disturbed run's sample times up to the end of the nominal run, the
    nominal ``q2`` linearly interpolated there (exact when both share ``dt`` and
    ``record_every``).

    Returns
    -------
    t : ndarray, shape (m,)
        Times [s].
    dq2 : ndarray, shape (m,)
        Difference [rad].
    """
    sel = disturbed.t <= nominal.t[-1]
    t = disturbed.t[sel]
    return t, disturbed.q2[sel] - np.interp(t, nominal.t, nominal.q2)


def _duration(result: Result) -> float:
    """Planned length of the run [s] (the time axis spans it even if the run diverged)."""
    d = result.config.get("duration")
    if d is None:
        return float(result.t[-1]) if result.t.size else 1.0
    return float(d)


def _controller(result: Result) -> str:
    return str(result.config.get("controller", "ts"))


def _color(result: Result) -> str:
    return COLORS.get(_controller(result), "#000000")


def _panel_title(letter: str, result: Result, extra: str = "") -> str:
    name = CONTROLLER_LABELS.get(_controller(result), _controller(result))
    return f"({letter}) {name}{extra}"


def _check_results(*results: Result) -> None:
    for r in results:
        if not isinstance(r, Result):
            raise PendubotError(f"figures are drawn from Result objects, got {type(r).__name__}")
        if r.t.size < 2:
            raise PendubotError("a result needs at least two recorded samples to be plotted")


def _pulses(result: Result) -> list[tuple[float, float, float]]:
    """Disturbance pulses ``(t_on, t_off, amplitude)`` from the run's configuration."""
    out = []
    for p in result.config.get("disturbance", {}).get("pulses", []):
        out.append((float(p["start"]), float(p["start"]) + float(p["duration"]),
                    float(p["amplitude"])))
    return out


def _time_axis(ax: Axes, result: Result, xlabel: bool = True) -> None:
    ax.set_xlim(0.0, _duration(result))
    if xlabel:
        ax.set_xlabel("time t [s]")


def _mark_divergence(ax: Axes, result: Result, annotate: bool = True) -> None:
    """Dotted line at the divergence time, shaded rest of the axis, "diverged at t = ..." note.

    The note sits in the shaded (data-free) part right of the line, or along the line when
    that part is narrow.
    """
    if result.diverged_at is None:
        return
    td = float(result.diverged_at)
    end = _duration(result)
    ax.axvline(td, color=COLORS["diverged"], ls=":", lw=1.3, zorder=3)
    if end > td:
        ax.axvspan(td, end, color="0.92", zorder=0, lw=0)
    if not annotate:
        return
    text = f"diverged at t = {td:.3f} s"
    box = dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.85)
    if end - td > 0.3 * end:
        ax.annotate(text, xy=(td, 0.5), xycoords=("data", "axes fraction"), xytext=(6, 0),
                    textcoords="offset points", ha="left", va="center", fontsize=8.5,
                    color="#333333", bbox=box, zorder=6)
    else:
        ax.annotate(text, xy=(td, 0.5), xycoords=("data", "axes fraction"), xytext=(-3, 0),
                    textcoords="offset points", ha="right", va="center", rotation=90,
                    fontsize=8, color="#333333", bbox=box, zorder=6)


def _headroom(ax: Axes, frac: float = 0.3) -> None:
    """Raise the top of a linear y-axis by ``frac`` of its span: room for a top legend."""
    if ax.get_yscale() != "linear":
        return
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + frac * (hi - lo))


def _mark_pulses(ax: Axes, result: Result, label: bool = True, text: bool = True) -> None:
    """Orange bands over the disturbance pulses, with their amplitude written above."""
    for j, (on, off, amp) in enumerate(_pulses(result)):
        if on >= _duration(result):
            continue
        ax.axvspan(on, off, color=COLORS["pulse"], alpha=0.35, lw=0, zorder=1,
                   label="torque pulse" if (label and j == 0) else None)
        if text:
            ax.annotate(f"{amp:+g} N m", xy=(off, 0.97), xycoords=("data", "axes fraction"),
                        xytext=(3, 0), textcoords="offset points", ha="left", va="top",
                        fontsize=7.5, color="#8a5a00")


def _metrics_box(ax: Axes, lines: Sequence[str], loc: str = "lower right") -> None:
    x, ha = (0.99, "right") if "right" in loc else (0.01, "left")
    y, va = (0.03, "bottom") if "lower" in loc else (0.97, "top")
    ax.text(x, y, "\n".join(lines), transform=ax.transAxes, ha=ha, va=va, fontsize=7.5,
            multialignment="left",
            bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.9), zorder=5)


def _plot(ax: Axes, t, y, **kw):
    tt, yy = envelope(t, y)
    return ax.plot(tt, yy, **kw)


# -- the figures ----------------------------------------------------------------------------
@_styled
def fig2_memberships(regulator: TSFuzzyRegulator, n_points: int = 1201) -> Figure:
    """Fig. 2: the triangular memberships ``M_i(q1)`` of section III-A (step 2), q1 in degrees.

    Parameters
    ----------
    regulator : TSFuzzyRegulator
        The design whose :meth:`~pendubot.TSFuzzyRegulator.memberships` are drawn.
    n_points : int
        Samples of ``q1`` over ``[a_0 - 15 deg, a_last + 15 deg]``.

    Returns
    -------
    Figure
        One axes with one line per rule.
    """
    if not isinstance(regulator, TSFuzzyRegulator):
        raise PendubotError("Fig. 2 needs a TSFuzzyRegulator")
    a_deg = np.degrees(regulator.breakpoints)
    q_deg = np.linspace(a_deg[0] - 15.0, a_deg[-1] + 15.0, n_points)
    m = regulator.memberships(np.radians(q_deg))
    fig = Figure(figsize=(_WIDTH, 2.8), layout="constrained")
    ax = fig.add_subplot()
    palette = COLORS["memberships"]
    for i, rule in enumerate(regulator.rules):
        q10 = math.degrees(rule.x0[0])
        ax.plot(q_deg, m[:, i], color=palette[i % len(palette)], lw=1.6,
                label=fr"$M_{{{rule.index}}}$, $q_1^0 = {q10:.0f}^\circ$")
    for v in a_deg:
        ax.axvline(v, color="0.6", lw=0.6, ls=":", zorder=0)
    ax.set_xticks(a_deg)
    ax.set_xlim(q_deg[0], q_deg[-1])
    ax.set_ylim(-0.03, 1.22)
    ax.set_xlabel(r"shoulder angle $q_1$ [deg]   (ticks: breakpoints $a$)")
    ax.set_ylabel(r"membership degree $M_i(q_1)$ [-]")
    ax.legend(loc="upper center", ncols=len(regulator.rules), frameon=False,
              bbox_to_anchor=(0.5, 1.0), handlelength=1.5, columnspacing=1.0)
    return fig


@_styled
def fig5_tracking(ts: Result, sm: Result) -> Figure:
    """Fig. 5: ``q2`` and ``y_ref = Q w`` (exosystem, correction 1) against time, (a) TS, (b) SM.

    Parameters
    ----------
    ts, sm : Result
        Runs of the two controllers (any ``record_every``).

    Returns
    -------
    Figure
        Two stacked axes, each with the lines ``q2`` and ``y_ref``.
    """
    _check_results(ts, sm)
    fig = Figure(figsize=(_WIDTH, 5.0), layout="constrained")
    axes = fig.subplots(2, 1)
    for ax, r, letter in zip(axes, (ts, sm), "ab"):
        _plot(ax, r.t, r.q2, color=_color(r), lw=1.4, label=r"$q_2$")
        _plot(ax, r.t, r.y_ref, color=COLORS["reference"], ls="--", lw=1.0, zorder=4,
              label=r"$y_{ref} = Q w$")
        _mark_divergence(ax, r)
        _time_axis(ax, r)
        ax.set_ylabel(r"elbow angle $q_2$ [rad]")
        ax.set_title(_panel_title(letter, r))
        _headroom(ax)
        ax.legend(loc="upper right", ncols=2, framealpha=0.9)
    return fig


@_styled
def fig6_error(ts: Result, sm: Result) -> Figure:
    """Fig. 6: tracking error ``e = q2 - Q w`` (section III-B) against time, (a) TS, (b) SM.

    Each panel states the run's mean ``|e|`` (the paper's "average tracking error"), RMS and
    maximum ``|e|`` from :meth:`~pendubot.Result.metrics` (every step, before any divergence).

    Returns
    -------
    Figure
        Two stacked axes with one error line each (own vertical scale per panel).
    """
    _check_results(ts, sm)
    fig = Figure(figsize=(_WIDTH, 5.0), layout="constrained")
    axes = fig.subplots(2, 1)
    for ax, r, letter in zip(axes, (ts, sm), "ab"):
        _plot(ax, r.t, r.error, color=_color(r), lw=1.0)
        ax.axhline(0.0, color="0.3", lw=0.6, zorder=0)
        _mark_divergence(ax, r)
        _time_axis(ax, r)
        ax.set_ylabel(r"tracking error $e = q_2 - y_{ref}$ [rad]")
        ax.set_title(_panel_title(letter, r))
        m = r.metrics()
        upto = "" if r.ok else f" (up to t = {r.diverged_at:.3f} s)"
        _metrics_box(ax, [f"mean |e| = {m['mean_abs_error']:.3g} rad{upto}",
                          f"RMS e = {m['rms_error']:.3g} rad",
                          f"max |e| = {m['max_abs_error']:.3g} rad"], loc="lower right")
    return fig


@_styled
def fig7_control(ts: Result, sm: Result, *,
                 zoom_ts: tuple[float, float] | None = (0.0, 0.1),
                 zoom_sm: tuple[float, float] | None | str = "auto",
                 symlog_above: float = 100.0) -> Figure:
    """Fig. 7: controller output ``u(t)`` [N m], (a) TS, (b) SM, each with an inset zoom.

    The full signal is drawn as its min/max :func:`envelope`, so the chattering band of the
    sign law is shown at its true width.  The insets draw a window ``(t0, t1)`` [s] (marked by
    a dashed line in the panel) as a zero-order hold (``u`` is held over each step) from every
    recorded sample: by default (a) the start-up transient, ``(0, 0.1)`` s, where the TS
    torque peaks, and (b) ``"auto"``, 1 ms at a quarter of the run, where the sign law's
    switching shows (record every step, ``record_every=1``, to see it); ``None``: no inset.  If ``max |u|`` exceeds ``symlog_above`` N m (a diverging run) that panel
    uses a symmetric-log axis, linear within +-10 N m, so that both the band and the final
    blow-up are visible; the axis label says so.

    Returns
    -------
    Figure
        Two main axes with one ``u`` line each, plus one inset axes per zoomed panel.
    """
    _check_results(ts, sm)
    fig = Figure(figsize=(_WIDTH, 5.4), layout="constrained")
    axes = fig.subplots(2, 1)
    for ax, r, letter, window in zip(axes, (ts, sm), "ab", (zoom_ts, zoom_sm)):
        _plot(ax, r.t, r.u, color=_color(r), lw=0.8)
        _mark_divergence(ax, r)
        _time_axis(ax, r)
        ax.set_title(_panel_title(letter, r))
        umax = float(np.max(np.abs(r.u)))
        if umax > symlog_above:
            ax.set_yscale("symlog", linthresh=10.0, linscale=2.0)
            ax.set_ylabel("control u [N m]\n(symlog: linear within ±10)")
        else:
            ax.set_ylabel("control u [N m]")
            _headroom(ax, 0.15)
        m = r.metrics()
        _metrics_box(ax, [f"max |tau| = {m['max_abs_tau']:.3g} N m",
                          f"total variation of u = {m['chattering']:.3g} N m/s"],
                     loc="upper right")
        if window is not None:
            if isinstance(window, str):
                if window != "auto":
                    raise PendubotError(f"zoom window must be (t0, t1), 'auto' or None, got {window!r}")
                t0 = max(0.0, round(0.25 * float(r.t[-1]), 1))
                window = (t0, t0 + 1e-3)
            _zoom_inset(ax, r, float(window[0]), float(window[1]))
    return fig


def _zoom_inset(ax: Axes, r: Result, t0: float, t1: float) -> Axes:
    """Inset of ``u`` over ``[t0, t1]`` [s] as a zero-order hold of the recorded samples."""
    t1 = min(t1, float(r.t[-1]))
    if not t1 > t0:
        raise PendubotError(f"zoom window [{t0:g}, {t1:g}] s is empty for this run")
    sel = (r.t >= t0) & (r.t <= t1)
    ins = ax.inset_axes([0.40, 0.66, 0.30, 0.28] if r.diverged_at is None
                        else [0.07, 0.68, 0.30, 0.26])
    ins.step(r.t[sel], r.u[sel], where="post", color=_color(r), lw=0.8)
    ins.set_xlim(t0, t1)
    if np.any(sel):
        lo, hi = float(r.u[sel].min()), float(r.u[sel].max())
        pad = 0.12 * max(hi - lo, 1e-3)
        ins.set_ylim(lo - pad, hi + pad)
    every = int(r.config.get("record_every", 1))
    ins.set_title(f"zoom: {1e3 * (t1 - t0):.3g} ms from t = {t0:g} s "
                  f"({'every step' if every == 1 else f'every {every} steps'})", fontsize=7)
    ins.set_xticks([t0, t1])
    ins.set_xticklabels([f"{t0:g}", f"{t1:g}"])
    ins.tick_params(labelsize=6.5, pad=1)
    ins.set_ylabel("u [N m]", fontsize=6.5, labelpad=1)
    ins.grid(True, alpha=0.3)
    ins.set_facecolor("white")
    if t1 - t0 < 0.01 * _duration(r):  # too narrow to shade: one dashed line
        ax.axvline(0.5 * (t0 + t1), color="0.3", lw=0.6, ls="--", zorder=0)
    else:
        ax.axvspan(t0, t1, color="0.3", alpha=0.2, lw=0, zorder=0)
    return ins


@_styled
def fig8_disturbance(ts: Result, sm: Result, *, ts_nominal: Result | None = None,
                     sm_nominal: Result | None = None) -> Figure:
    """Fig. 8: ``q2`` tracking under the torque pulses ``tau = u + d(t)``, (a) TS, (b) SM.

    The pulses (from the runs' configuration) are shaded and labelled with their amplitude.

    With the undisturbed runs ``ts_nominal`` / ``sm_nominal`` (same step and recording), a
    panel under each controller shows the effect of the pulses alone,
    ``delta q2 = q2(disturbed) - q2(nominal)`` [rad] (the nominal run interpolated on the
    disturbed run's times), which is visible even where it is a small fraction of ``y_ref``.

    Returns
    -------
    Figure
        Two tracking axes (lines ``q2``, ``y_ref``), each followed by a ``delta q2`` axes when
        its nominal run is given.
    """
    _check_results(ts, sm)
    pairs = ((ts, ts_nominal, "a"), (sm, sm_nominal, "b"))
    for _, nom, _l in pairs:
        if nom is not None:
            _check_results(nom)
    heights = []
    for _, nom, _l in pairs:
        heights += [3.0] + ([1.4] if nom is not None else [])
    fig = Figure(figsize=(_WIDTH, 0.5 + 0.75 * sum(heights)), layout="constrained")
    axes = list(fig.subplots(len(heights), 1, gridspec_kw={"height_ratios": heights}))
    for r, nom, letter in pairs:
        ax = axes.pop(0)
        _mark_pulses(ax, r)
        _plot(ax, r.t, r.q2, color=_color(r), lw=1.4, label=r"$q_2$")
        _plot(ax, r.t, r.y_ref, color=COLORS["reference"], ls="--", lw=1.0, zorder=4,
              label=r"$y_{ref}$")
        _mark_divergence(ax, r)
        _time_axis(ax, r, xlabel=nom is None)
        ax.set_ylabel(r"$q_2$ [rad]")
        ax.set_title(_panel_title(letter, r, " with shoulder-torque pulses"))
        _headroom(ax)
        ax.legend(loc="upper right", ncols=3, framealpha=0.9)
        if nom is None:
            continue
        ax.tick_params(labelbottom=False)
        dax = axes.pop(0)
        dax.sharex(ax)
        t_d, dq2 = delta_q2(r, nom)
        _mark_pulses(dax, r, label=False, text=False)
        _plot(dax, t_d, dq2, color=_color(r), lw=1.0)
        dax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
        dax.axhline(0.0, color="0.3", lw=0.6, zorder=0)
        _mark_divergence(dax, r, annotate=False)
        if nom.diverged_at is not None and nom.diverged_at != r.diverged_at:
            dax.axvline(nom.diverged_at, color=COLORS["diverged"], ls="-.", lw=1.0)
        _time_axis(dax, r)
        dax.set_ylabel("$\\Delta q_2$ [rad]\n(vs. undisturbed)")
    return fig


@_styled
def fig_q1(ts: Result, sm: Result) -> Figure:
    """The figure the paper lacks: ``q1`` and the absolute angle of link 2, ``q1 + q2``.

    ``q1`` is the zero dynamics the sliding surface leaves to itself (docs/corrections.md, "What
    the paper does not show"); upright is ``q1 = q1 + q2 = pi/2`` (dotted line).

    Returns
    -------
    Figure
        Two stacked axes, (a) TS and (b) SM, each with the lines ``q1`` and ``q1 + q2``.
    """
    _check_results(ts, sm)
    fig = Figure(figsize=(_WIDTH, 5.0), layout="constrained")
    axes = fig.subplots(2, 1)
    for ax, r, letter in zip(axes, (ts, sm), "ab"):
        _plot(ax, r.t, r.q1, color=_color(r), lw=1.4, label=r"$q_1$ (link 1)")
        _plot(ax, r.t, r.absolute_angle2, color=COLORS["absolute"], lw=1.0,
              label=r"$q_1 + q_2$ (link 2, absolute)")
        ax.axhline(math.pi / 2, color="0.3", ls=":", lw=0.9, label=r"upright, $\pi/2$")
        _mark_divergence(ax, r)
        _time_axis(ax, r)
        ax.set_ylabel("angle from the horizontal [rad]")
        m = r.metrics()
        ax.set_title(_panel_title(letter, r, f": q1 in [{m['q1_min']:.3g}, {m['q1_max']:.3g}] rad"))
        _headroom(ax, 0.35)
        ax.legend(loc="upper left", ncols=3, framealpha=0.9)
    return fig


# -- saving ---------------------------------------------------------------------------------
def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = DPI) -> Path:
    """Save ``fig`` as PNG at ``path`` through a temporary file in the same directory.

    Meant for the staging directory of :func:`pendubot.io.result_dir`; the file appears under
    its name only once it is complete.

    Parameters
    ----------
    fig : Figure
    path : path-like
        Destination ``.png``.
    dpi : int
        Resolution [dots per inch], >= 150.

    Returns
    -------
    Path
    """
    if dpi < 150:
        raise PendubotError(f"figures are saved at dpi >= 150, got {dpi}")
    path = Path(path)
    with temporary_file(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", facecolor="white")
    return path
