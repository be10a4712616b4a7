r"""``reproduce``: section IV of the paper from one call, with figures and an honest report.

Four runs of the paper's scenario (``RUN_KEYS``: the TS regulator and the sliding mode, each
without and with :meth:`pendubot.Disturbance.paper`), then ``fig2.png``, ``fig5.png`` ...
``fig8.png``, ``fig_q1.png``, ``metrics.json`` and ``report.md``, written atomically.  Every
number in the report is read from the runs; only the paper's own values
(``PAPER_MEAN_ABS_ERROR``) are constants.  Extra sections: :func:`render_report`.  What the
report says: ``docs/report.md``; design notes: ``docs/design/output.md``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Sequence, Union

import numpy as np

from ..errors import PendubotError
from ..io import atomic_write_text, check_out_dir, result_dir, write_json
from ..model import Pendubot
from ..progress import Progress, as_progress
from ..simulation import DEFAULTS, Disturbance, Result, simulate
from .sections import FIGURE_FILES, ReportSection, format_metric

if TYPE_CHECKING:  # pragma: no cover - the designs and matplotlib are imported where used
    from matplotlib.figure import Figure

    from ..control import SlidingModeController, TSFuzzyRegulator

__all__ = [
    "ReportSection",
    "Run",
    "RUN_KEYS",
    "PAPER_MEAN_ABS_ERROR",
    "EXTRA_SECTIONS_MARKER",
    "FIGURE_FILES",
    "run_section_iv",
    "build_figures",
    "render_report",
    "reproduce",
]

#: The four runs of section IV, in report order.
RUN_KEYS = ("ts_nominal", "smc_nominal", "ts_disturbed", "smc_disturbed")
#: The paper's "average tracking error" (section V; the paper states no unit nor definition).
PAPER_MEAN_ABS_ERROR = {"ts": 0.13, "smc": 0.02}
#: Where extra sections go in report.md (see :func:`render_report`).
EXTRA_SECTIONS_MARKER = "<!-- pendubot: extra sections (render_report(extra_sections=...)) -->"
_CONTROLLER_NAMES = {"ts": "TS fuzzy", "smc": "sliding mode"}


@dataclass(frozen=True, eq=False)
class Run:
    """One run of section IV: its key (``RUN_KEYS``), controller id, disturbance and result."""

    key: str
    controller: str
    disturbed: bool
    result: Result

    @property
    def label(self) -> str:
        """Human-readable name, e.g. ``"TS fuzzy, with pulses"``."""
        return f"{_CONTROLLER_NAMES[self.controller]}, {'with pulses' if self.disturbed else 'nominal'}"

    @property
    def metrics(self) -> dict:
        """The run's metrics (:meth:`pendubot.Result.metrics`)."""
        return self.result.metrics()


SectionSource = Union[ReportSection, Callable[[Mapping[str, Run]], ReportSection]]


# -- running ---------------------------------------------------------------------------------
def run_section_iv(*, duration: float = 20.0, dt: float = 5e-5, method: str = "euler",
                   record_every: int = 1, max_speed: float = DEFAULTS["max_speed"],
                   plant: Pendubot | None = None, disturbance: Disturbance | None = None,
                   progress: Progress | bool | None = None,
                   ) -> tuple[dict[str, Run], TSFuzzyRegulator, SlidingModeController]:
    """Run the four closed loops of section IV.

    Parameters
    ----------
    duration : float
        Length of each run [s] (paper: 20 s).
    dt : float
        Fixed step [s] (paper: 5e-5 s).
    method : {"euler", "rk4"}
        Solver (paper: Euler).
    record_every : int
        Keep every ``record_every``-th step for the figures (1: every step, which the zoom of
        the sliding mode's switching in Fig. 7 needs); metrics use every step anyway.
    max_speed : float
        Divergence threshold on the joint speeds [rad/s].
    plant : Pendubot, optional
        Plant and design model (Table 1 when omitted).
    disturbance : Disturbance, optional
        Pulses of the disturbed runs (:meth:`Disturbance.paper` when omitted).
    progress : Progress or bool, optional
        A bar over the four runs (:func:`pendubot.progress.as_progress`); silent by default.

    Returns
    -------
    runs : dict of str to Run
        Keyed by ``RUN_KEYS``.
    ts, smc : TSFuzzyRegulator, SlidingModeController
        The two designs.
    """
    from ..control import SlidingModeController, TSFuzzyRegulator

    plant = Pendubot() if plant is None else plant
    disturbance = Disturbance.paper() if disturbance is None else disturbance
    ts = TSFuzzyRegulator.paper(plant)
    smc = SlidingModeController.paper(plant)
    runs: dict[str, Run] = {}
    with as_progress(progress).bar(len(RUN_KEYS), "section IV") as bar:
        for key in RUN_KEYS:
            bar.set_postfix_str(key)
            name, kind = key.split("_")
            design = ts if name == "ts" else smc
            disturbed = kind == "disturbed"
            res = simulate(plant, design, duration=duration, dt=dt, method=method,
                           disturbance=disturbance if disturbed else None,
                           record_every=record_every, max_speed=max_speed)
            runs[key] = Run(key, name, disturbed, res)
            bar.update(1)
    return runs, ts, smc


def build_figures(runs: Mapping[str, Run], ts: TSFuzzyRegulator) -> dict[str, Figure]:
    """The figures of :data:`FIGURE_FILES` from the runs of :func:`run_section_iv`."""
    from ..plots import figures as _fig

    r = {k: runs[k].result for k in RUN_KEYS}
    return {
        "fig2.png": _fig.fig2_memberships(ts),
        "fig5.png": _fig.fig5_tracking(r["ts_nominal"], r["smc_nominal"]),
        "fig6.png": _fig.fig6_error(r["ts_nominal"], r["smc_nominal"]),
        "fig7.png": _fig.fig7_control(r["ts_nominal"], r["smc_nominal"]),
        "fig8.png": _fig.fig8_disturbance(r["ts_disturbed"], r["smc_disturbed"],
                                          ts_nominal=r["ts_nominal"], sm_nominal=r["smc_nominal"]),
        "fig_q1.png": _fig.fig_q1(r["ts_nominal"], r["smc_nominal"]),
    }


# -- the report ------------------------------------------------------------------------------
_fmt = format_metric


#: Table columns: (header, metric name).
TABLE_COLUMNS = (
    ("status", "status"),
    ("diverged at [s]", "diverged_at"),
    ("mean abs e [rad]", "mean_abs_error"),
    ("RMS e [rad]", "rms_error"),
    ("max abs e [rad]", "max_abs_error"),
    ("max abs tau [N m]", "max_abs_tau"),
    ("chattering [N m/s]", "chattering"),
    ("q1 min [rad]", "q1_min"),
    ("q1 max [rad]", "q1_max"),
)


def _metric_table(runs: Mapping[str, Run]) -> str:
    head = ["run"] + [h for h, _ in TABLE_COLUMNS] + ["paper: average error"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in RUN_KEYS:
        run = runs[key]
        m = run.metrics
        paper = "-" if run.disturbed else _fmt(PAPER_MEAN_ABS_ERROR[run.controller])
        cells = [f"`{key}`"] + [_fmt(m[name]) for _, name in TABLE_COLUMNS] + [paper]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _scenario_section(runs: Mapping[str, Run], ts: TSFuzzyRegulator,
                      smc: SlidingModeController) -> str:
    cfg = runs["ts_nominal"].result.config
    p = cfg["plant_params"]
    ref = runs["ts_nominal"].result.config["reference"]
    S = np.array(ref["S"])
    a = float(S[1, 2])
    k = float(np.array(ref["Q"])[1])
    n_steps = int(round(cfg["duration"] / cfg["dt"]))
    q10 = ", ".join(f"{math.degrees(r.x0[0]):.0f}" for r in ts.rules)
    bps = ", ".join(f"{v:.0f}" for v in np.degrees(ts.breakpoints))
    if ts.gain_method == "lqr":
        gains = (f"LQR on each rule's linearisation with Q = diag({', '.join(f'{v:g}' for v in np.diag(ts.lqr_Q))}), "
                 f"R = {ts.lqr_R:g} (**our choice**: the paper gives no gains)")
    else:
        gains = f"gains by {ts.gain_method} (our choice: the paper gives no gains)"
    pulses = runs["ts_disturbed"].result.config["disturbance"]["pulses"]
    pulse_txt = "; ".join(f"{q['amplitude']:+g} N m over [{q['start']:g}, {q['start'] + q['duration']:g}) s"
                          for q in pulses) or "none"
    x0 = ", ".join(f"{v:.4g}" for v in cfg["x0"])
    return "\n".join([
        "## What was run",
        "",
        "- **Plant**: equations (1)-(2) with the parameters of Table 1: "
        + ", ".join(f"{name} = {v:g}" for name, v in p.items())
        + " (SI units); the design model is the same plant.",
        f"- **Solver**: {cfg['method']}{' (the paper' + chr(39) + 's)' if cfg['method'] == 'euler' else ''}, "
        f"fixed step dt = {cfg['dt']:g} s, duration {cfg['duration']:g} s ({n_steps} steps); "
        f"the torque is held over each step; the exosystem advances by its exact transition "
        f"expm(S dt).",
        f"- **Initial state**: x0 = [{x0}] (rad, rad, rad/s, rad/s), fully upright.",
        f"- **Reference**: y_ref = Q w = {k:g} sin({a:.6g} t) rad, i.e. sin(2 pi t / "
        f"{2 * math.pi / a:.4g}), from the exosystem S = [[0,0,0],[0,0,a],[0,-a,0]], "
        f"w(0) = [1, 0, 1] (correction 1: the printed S generates cosh/sinh).",
        f"- **TS fuzzy regulator** (section III-A, eqs. (3)-(5)): {len(ts.rules)} rules at "
        f"q1^0 = [{q10}] deg on q1 + q2 = pi/2, triangular memberships with breakpoints "
        f"a = [{bps}] deg (Fig. 2); {gains}; Francis equations (4) with the offsets "
        f"Q_i = [q2^0(i), -k, 0] (correction 3) and L_i = Gamma_i + K_i Pi_i (correction 2).",
        f"- **Sliding-mode controller** (section III-B, law (6) re-derived from the regular form, "
        f"correction 4): c = {smc.c:g} 1/s, rho = {smc.rho:g} N m, switching function "
        f"{smc.switching}(s). The printed regular-form derivative (correction 5) is not used.",
        f"- **Disturbance** (runs `*_disturbed`, Fig. 8): shoulder-torque pulses added to u, "
        f"{pulse_txt}. The paper gives no size; this one is our documented choice "
        f"(`pendubot.Disturbance.paper`: inside the sliding-mode bound |d| < |rho| and visible "
        f"in Fig. 8).",
        f"- **Divergence**: a run stops as *diverged* when a state is not finite or a joint "
        f"speed exceeds {cfg['max_speed']:g} rad/s; its metrics then cover [0, t_div).",
        "- **Metrics** (over every step, `pendubot.simulation.result`): mean abs e = mean of "
        "|q2 - y_ref| (our reading of the paper's \"average tracking error\", which the paper "
        "does not define), RMS e, max abs e, max abs tau (applied torque), chattering = total "
        "variation of u per second, range of q1.",
    ])


def _window_max(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float | None:
    """``max |y|`` over the samples with ``t0 <= t < t1`` (None if there are none)."""
    sel = (t >= t0) & (t < t1)
    return float(np.max(np.abs(y[sel]))) if np.any(sel) else None


def _window_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float | None:
    """Mean of ``|y|`` over the samples with ``t0 <= t < t1`` (None if there are none)."""
    sel = (t >= t0) & (t < t1)
    return float(np.mean(np.abs(y[sel]))) if np.any(sel) else None


def _ts_paragraph(run: Run, ts: TSFuzzyRegulator) -> str:
    m = run.metrics
    paper = PAPER_MEAN_ABS_ERROR["ts"]
    e = m["mean_abs_error"]
    span = run.result.config["duration"]
    rel = "lower than" if e < paper else ("higher than" if e > paper else "equal to")
    gains = (f"LQR weights Q = diag({', '.join(f'{v:g}' for v in np.diag(ts.lqr_Q))}), "
             f"R = {ts.lqr_R:g}" if ts.gain_method == "lqr" else f"{ts.gain_method} gains")
    text = [f"**TS fuzzy regulator.** Our mean abs e is {_fmt(e)} rad against the paper's "
            f"{paper:g}: {rel} the paper's value (ratio {e / paper:.2g})."]
    if run.result.ok:
        tilt = float(np.max(np.abs(run.result.absolute_angle2 - math.pi / 2)))
        text.append(f"The run completes its {span:g} s; q1 stays within [{_fmt(m['q1_min'])}, "
                    f"{_fmt(m['q1_max'])}] rad while the absolute angle of link 2, q1 + q2, "
                    f"stays within {_fmt(tilt)} rad of upright (figure q1, recorded samples).")
    else:
        text.append(f"The run **diverged** at t = {_fmt(m['diverged_at'])} s, so these metrics "
                    f"cover [0, {_fmt(m['diverged_at'])}) s only.")
    text.append(f"The largest error, {_fmt(m['max_abs_error'])} rad, is in the start-up "
                f"transient (Fig. 6a)" if _start_peak(run.result)
                else f"The largest error is {_fmt(m['max_abs_error'])} rad")
    if not math.isnan(m["mean_abs_error_second_half"]):
        text[-1] += f"; over the second half of the run the mean abs e is " \
                    f"{_fmt(m['mean_abs_error_second_half'])} rad."
    else:
        text[-1] += "."
    text.append(f"What differs from the paper: its feedback gains K_i are not given; ours are "
                f"our choice ({gains}), and the error depends on that choice. The "
                f"printed L_i and the missing offsets of each rule are corrected (corrections 2, "
                f"3), and the paper's error measure and its unit are not stated (we use the "
                f"mean of |q2 - y_ref| over every step, in rad).")
    return " ".join(text)


def _start_peak(res: Result) -> bool:
    """True if the largest |e| occurs in the first 10 % of the recorded run."""
    if res.t.size < 2:
        return False
    k = int(np.argmax(np.abs(res.error)))
    return res.t[k] <= 0.1 * res.t[-1]


def _smc_paragraph(run: Run) -> str:
    m = run.metrics
    paper = PAPER_MEAN_ABS_ERROR["smc"]
    e = m["mean_abs_error"]
    span = run.result.config["duration"]
    q_span = m["q1_max"] - m["q1_min"]
    turns = q_span / (2 * math.pi)
    rel = "lower than" if e < paper else ("higher than" if e > paper else "equal to")
    head = (f"**Sliding-mode controller.** The paper reports an average error of {paper:g} and "
            f"plots q2 only.")
    if run.result.ok:
        return " ".join([head,
                         f"Our run completes its {span:g} s with mean abs e = {_fmt(e)} rad "
                         f"({rel} the paper's), max abs e = {_fmt(m['max_abs_error'])} rad; "
                         f"q1, which the sliding surface does not involve, moves over "
                         f"[{_fmt(m['q1_min'])}, {_fmt(m['q1_max'])}] rad ({turns:.2g} turns "
                         f"of link 1, figure q1).",
                         f"Chattering (total variation of u) is {_fmt(m['chattering'])} N m/s."])
    td = m["diverged_at"]
    return " ".join([
        head,
        f"Our run keeps q2 on the reference while it lasts: from t = 0 until t = {_fmt(td)} s "
        f"its mean abs e is {_fmt(e)} rad ({rel} the paper's {paper:g}) and its max abs e "
        f"{_fmt(m['max_abs_error'])} rad.",
        f"But q1, the zero dynamics that the surface s = c e + de leaves to itself, runs away: "
        f"it moves over [{_fmt(m['q1_min'])}, {_fmt(m['q1_max'])}] rad, a span of "
        f"{q_span:.3g} rad ({turns:.2g} turns of link 1), and at t = {_fmt(td)} s a joint speed "
        f"exceeds {run.result.config['max_speed']:g} rad/s: the run **diverged** (figure q1; "
        f"Figs. 5b-7b stop there and mark it).",
        f"So the paper's {paper:g} over {span:g} s is not reproduced: our error is computed over "
        f"[0, {_fmt(td)}) s only, and with the paper's c and rho the law does not keep link 1 "
        f"anywhere near upright, which q2-only figures cannot show.",
        f"The sign law chatters: total variation of u {_fmt(m['chattering'])} N m/s, and the "
        f"torque reaches {_fmt(m['max_abs_tau'])} N m as the run diverges (Fig. 7b, "
        f"symmetric-log axis).",
    ])


def _disturbance_paragraph(runs: Mapping[str, Run], smc: SlidingModeController) -> str:
    from ..plots import figures as _fig

    pulses = [(q["start"], q["start"] + q["duration"], q["amplitude"])
              for q in runs["ts_disturbed"].result.config["disturbance"]["pulses"]]
    duration = runs["ts_disturbed"].result.config["duration"]
    inside = [pl for pl in pulses if pl[0] < duration]
    if not inside:
        return ("**Disturbance (Fig. 8).** No pulse falls inside these runs "
                f"(duration {duration:g} s; pulses at "
                + ", ".join(f"{pl[0]:g} s" for pl in pulses) + ").")
    parts = ["**Disturbance (Fig. 8).** The paper says tracking succeeds despite the "
             "disturbances. Effect of each pulse on q2, measured against the undisturbed run "
             "(Delta q2 = q2(disturbed) - q2(nominal)); *recovered* means that the mean of "
             "abs Delta q2 over the 0.25 s before onset + 2 s is below the larger of 10 % of "
             "its peak and the undisturbed run's mean abs e:"]
    for ctrl in ("ts", "smc"):
        dist = runs[f"{ctrl}_disturbed"].result
        nom = runs[f"{ctrl}_nominal"].result
        level = runs[f"{ctrl}_nominal"].metrics["mean_abs_error"]
        t, dq = _fig.delta_q2(dist, nom)
        items = []
        for j, (on, off, amp) in enumerate(inside):
            nxt = inside[j + 1][0] if j + 1 < len(inside) else duration
            if t.size == 0 or on > t[-1]:
                items.append(f"the {amp:+g} N m pulse at {on:g} s comes after the run ended")
                continue
            peak = _window_max(t, dq, on, nxt)
            after = min(on + 2.0, nxt)
            resid = _window_mean(t, dq, after - 0.25, after)
            txt = f"{amp:+g} N m at {on:g} s: peak abs Delta q2 = {_fmt(peak)} rad"
            if resid is not None and t[-1] >= after - 1e-12:
                ok = resid < max(0.1 * peak, level)
                txt += (f", mean {_fmt(resid)} rad over [{after - 0.25:g}, {after:g}) s: "
                        + ("recovered" if ok else "**not recovered**"))
            else:
                txt += f" (the runs end by t = {t[-1]:.4g} s, before {after:g} s)"
            items.append(txt)
        status = (f"; the disturbed run **diverged** at t = {_fmt(dist.diverged_at)} s "
                  f"(undisturbed: {_fmt(nom.diverged_at) if nom.diverged_at is not None else 'did not diverge'})"
                  if not dist.ok else "; the disturbed run completes")
        parts.append(f"- {_CONTROLLER_NAMES[ctrl]}: " + "; ".join(items) + status + ".")
    d_max = max(abs(pl[2]) for pl in inside)
    t_s, dq_s = _fig.delta_q2(runs["smc_disturbed"].result, runs["smc_nominal"].result)
    peak_s = _window_max(t_s, dq_s, inside[0][0], duration)
    level_s = runs["smc_nominal"].metrics["mean_abs_error"]
    text = (f"The pulses enter where u does (a matched disturbance), so with law (6) as in "
            f"correction 4, ds/dt = g4 (d - rho sign(s)) and the sliding condition s ds/dt < 0 "
            f"holds while abs d < abs rho: "
            f"here abs d = {d_max:g} N m {'<' if d_max < abs(smc.rho) else '>='} abs rho = "
            f"{abs(smc.rho):g} N m.")
    if peak_s is not None and level_s > 0:
        ratio = peak_s / level_s
        text += (f" The largest sliding-mode abs Delta q2, {_fmt(peak_s)} rad, is {ratio:.2g} "
                 f"times its undisturbed mean abs e"
                 + (": in q2 the sign law rejects the pulses." if ratio < 10 else "."))
    if not runs["smc_nominal"].result.ok and not runs["smc_disturbed"].result.ok:
        text += (" The pulses are not what makes the sliding mode diverge: the undisturbed run "
                 "diverges as well.")
    parts += ["", text]
    return "\n".join(parts)


def _ranking_paragraph(runs: Mapping[str, Run]) -> str:
    ts, sm = runs["ts_nominal"], runs["smc_nominal"]
    e_ts, e_sm = ts.metrics["mean_abs_error"], sm.metrics["mean_abs_error"]
    better = "smaller" if e_sm < e_ts else "larger"
    text = (f"**Ranking.** The paper finds the sliding mode better by tracking error; our SM "
            f"error is {better} than our TS error ({_fmt(e_sm)} vs {_fmt(e_ts)} rad)")
    if not sm.result.ok and ts.result.ok:
        text += (f", but only the TS regulator completes the run: the SM result is over "
                 f"[0, {_fmt(sm.metrics['diverged_at'])}) s, so the comparison is not like for "
                 f"like.")
    elif not sm.result.ok or not ts.result.ok:
        text += ", with at least one run diverged (see the table)."
    else:
        text += "."
    return text


def render_report(runs: Mapping[str, Run], ts: TSFuzzyRegulator, smc: SlidingModeController,
                  extra_sections: Sequence[SectionSource] = ()) -> tuple[str, list[ReportSection]]:
    """The Markdown report of :func:`reproduce`.

    Parameters
    ----------
    runs : mapping of str to Run
        The runs of :func:`run_section_iv`.
    ts, smc : the two designs
    extra_sections : sequence of ReportSection or callables ``runs -> ReportSection``
        Sections appended after the built-in ones, at ``EXTRA_SECTIONS_MARKER`` (later work:
        robustness scores, controller comparisons).

    Returns
    -------
    text : str
        The report.
    sections : list of ReportSection
        The extra sections as rendered (their figures still to be written).
    """
    missing = [k for k in RUN_KEYS if k not in runs]
    if missing:
        raise PendubotError(f"the report needs the runs {', '.join(missing)}")
    sections = []
    for src in extra_sections:
        sec = src(runs) if callable(src) and not isinstance(src, ReportSection) else src
        if not isinstance(sec, ReportSection):
            raise PendubotError("extra report sections must be ReportSection values or "
                                "callables returning one")
        sections.append(sec)
    figs = "\n\n".join(f"![{cap}]({name})\n\n*{cap}.*" for name, cap in FIGURE_FILES.items())
    out = [
        "# pendubot: reproduction of section IV",
        "",
        "Paper: \"Nonlinear Control Strategies for a Pendubot System\" (LACCEI 2021), with the "
        "corrections of `docs/corrections.md`. Generated by `pendubot reproduce`; every number below "
        "is read from the runs.",
        "",
        _scenario_section(runs, ts, smc),
        "",
        "## Results",
        "",
        _metric_table(runs),
        "",
        "Metrics over every step before any divergence; `-` where not applicable. The paper "
        "gives one number per controller (its section V), for the undisturbed runs.",
        "",
        "## Comparison with the paper",
        "",
        _ts_paragraph(runs["ts_nominal"], ts),
        "",
        _smc_paragraph(runs["smc_nominal"]),
        "",
        _ranking_paragraph(runs),
        "",
        _disturbance_paragraph(runs, smc),
        "",
        "## Figures",
        "",
        figs,
        "",
        EXTRA_SECTIONS_MARKER,
    ]
    for sec in sections:
        out += ["", f"## {sec.title}", "", sec.body.rstrip()]
        for name, _f in sec.figures:
            if f"({name})" not in sec.body:
                out += ["", f"![{name}]({name})"]
    return "\n".join(out) + "\n", sections


def _metrics_document(runs: Mapping[str, Run]) -> dict:
    return {
        "paper_mean_abs_error": dict(PAPER_MEAN_ABS_ERROR),
        "runs": {k: {"controller": runs[k].controller, "disturbed": runs[k].disturbed,
                     "label": runs[k].label, "metrics": runs[k].metrics,
                     "config": runs[k].result.config} for k in RUN_KEYS},
    }


def reproduce(out_dir: str | os.PathLike, *, duration: float = 20.0, dt: float = 5e-5,
              method: str = "euler", record_every: int = 1,
              max_speed: float = DEFAULTS["max_speed"], disturbance: Disturbance | None = None,
              extra_sections: Sequence[SectionSource] = (), beyond: bool = True,
              progress: Progress | bool | None = None, force: bool = False) -> Path:
    """Run section IV and write its figures, ``metrics.json`` and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path-like
        Output directory (created if needed); files appear only once all are written.
    duration : float
        Length of each run [s]; the paper's 20 s by default (shorter for quick checks).
    dt : float
        Fixed step [s]; the paper's 5e-5 s by default.
    method : {"euler", "rk4"}
        Solver; the paper's Euler by default.
    record_every : int
        Recording stride of the trajectories drawn in the figures (metrics use every step).
    max_speed : float
        Divergence threshold on the joint speeds [rad/s].
    disturbance : Disturbance, optional
        Pulses of the disturbed runs; :meth:`Disturbance.paper` by default.
    extra_sections : sequence
        :class:`ReportSection` values or callables ``runs -> ReportSection`` appended to the
        report (see :func:`render_report`).
    force : bool
        Replace ``out_dir`` even if it holds another command's results
        (:func:`pendubot.io.check_out_dir`; a previous report there is replaced whole anyway).
    beyond : bool
        Append what the paper does not show (:func:`pendubot.report.beyond.beyond_sections`:
        internal dynamics, every controller compared, robustness scores, which to pick), on
        the same ``duration`` and ``dt``.
    progress : Progress or bool, optional
        Where to report each stage, with bars over the runs and the figures
        (:func:`pendubot.progress.as_progress`); silent by default.

    Returns
    -------
    Path
        ``out_dir / "report.md"``.
    """
    from ..plots import figures as _fig

    check_out_dir(out_dir, "reproduce", force=force)  # fail before the runs
    progress = as_progress(progress)
    progress.note(f"reproduce: section IV of the paper, 4 runs of {duration:g} s at dt = {dt:g} s"
                  + (", then what the paper leaves unshown" if beyond else ""))
    ahead = None
    if beyond:
        from .beyond import beyond_sections, compile_ahead

        ahead = compile_ahead(dt)  # with a cold cache: on the second core, from now
        if ahead is not None:
            progress.note("reproduce: a cold compile cache; a second process compiles the "
                          "loops of the later sections meanwhile")
    try:
        runs, ts, smc = run_section_iv(duration=duration, dt=dt, method=method,
                                       record_every=record_every, max_speed=max_speed,
                                       disturbance=disturbance, progress=progress)
        if beyond:
            extra_sections = tuple(extra_sections) + tuple(beyond_sections(
                duration=duration, dt=dt, progress=progress, ahead=ahead))
    finally:
        if ahead is not None:
            ahead.close()
    text, sections = render_report(runs, ts, smc, extra_sections)
    figures = list(build_figures(runs, ts).items())
    figures += [item for sec in sections for item in sec.figures]
    with result_dir(out_dir, "reproduce", force=force) as stage, progress.bar(len(figures), "figures",
                                                    unit="figure") as bar:
        for name, fig in figures:
            bar.set_postfix_str(name)
            _fig.save_figure(fig, stage / name)
            bar.update(1)
        for sec in sections:
            for name, data in sec.files:
                (stage / name).write_bytes(data)
        write_json(stage / "metrics.json", _metrics_document(runs))
        atomic_write_text(stage / "report.md", text)
    return Path(out_dir) / "report.md"
