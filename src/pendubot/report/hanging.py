"""The ``reproduce`` report's section "From hanging to tracking".

The whole experiment on Table 1 (from rest hanging down: swing up, catch, balance, hand over to
a tracking controller, track), with the supervisor's modes over time, the phase portrait, the
energy against ``E_top`` and the tracking after the hand-off; then the double_pendulum
pendubot leaderboards v1 and v2, their published entries beside the rows computed here.  What
the section says: ``docs/report.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..analysis import leaderboard as lb
from ..analysis.leaderboard import swingup_variants
from ..analysis.metrics import balanced_at, mean_abs_error, result_step_rows
from ..analysis.modes import (MODE_NAMES, first_time_in, mechanical_energies, mode_intervals,
                              supervisor_modes, wrapped)
from ..control.energy_swingup import EnergySwingUp
from ..control.supervisor import SwingUpSupervisor, balance_law, supervisor_law
from ..errors import PendubotError
from ..model import Pendubot, named_state
from ..plots.swingup import handoff_figure, modes_figure, phase_figure
from ..progress import Progress, as_progress
from ..reference import Exosystem
from ..simulation import Imperfections, Result, Simulator, step_count
from .sections import ReportSection

__all__ = ["TITLE", "FIGURES", "EXPERIMENT", "PUBLISHED", "BENCHMARK_DIR", "HangingRun",
           "LeaderboardEntry", "swingup_variants", "run_from_hanging", "leaderboard_entries",
           "hanging_section", "hanging_to_tracking"]

TITLE = "From hanging to tracking"
#: The section's figures: file name -> caption.
FIGURES = {
    "hanging_modes.png": "From hanging: the supervisor's modes, the angles, the torque and the "
                         "energy over time",
    "hanging_phase.png": "From hanging: phase portrait of both joints, coloured by mode",
    "hanging_tracking.png": "From hanging: q2 and y_ref after the hand-off",
}
#: The experiment: Table 1, Euler at the paper's step, the torque limited in the loop [N m],
#: from rest hanging down, then the exact regulator after the TS bridge; the run lasts
#: ``track_time`` [s] after the hand-off and the error is averaged over its last ``window`` [s].
EXPERIMENT = {"dt": 5e-5, "method": "euler", "torque_limit": 5.0, "x0": "hanging",
              "then": "exact", "track_time": 20.0, "window": 10.0}
#: The run advances in pieces of this length [s] until the hand-off, at most ``_WAIT_MAX``.
_PIECE = 2.0
_WAIT_MAX = 20.0
#: Their published entries (``shared/benchmarks/double-pendulum-leaderboard/README.md``,
#: "Published entries"), as printed there: *their* numbers, not computed here.
PUBLISHED: Mapping[str, tuple[tuple[str, Mapping[str, Any]], ...]] = {
    "v1": (
        ("best published entry: a model-based RL policy",
         {"swingup_time": "1.43", "score": "0.891"}),
        ("iLQR trajectory + Riccati-gain tracker",
         {"success": True, "swingup_time": "4.2", "energy": "9.061144696",
          "max_tau": "1.657522246", "integ_tau": "2.644511164", "tau_cost": "1.971605490",
          "tau_smoothness": "0.008424728554", "velocity_cost": "137.2009493",
          "score": "0.8467776957"}),
    ),
    "v2": (
        ("best published entry: a SAC policy",
         {"swingup_time": "1.15", "energy": "7.67", "score": "0.682"}),
        ("iLQR trajectory + Riccati-gain tracker",
         {"success": True, "swingup_time": "4.13", "energy": "9.529696855",
          "tau_cost": "1.254578951", "tau_smoothness": "0.005226075500",
          "velocity_cost": "211.3409450", "score": "0.5360782662"}),
    ),
}
#: Their archived trajectory of the iLQR entry, per version (in :data:`BENCHMARK_DIR`).
ARCHIVED_FILES = {"v1": "v1_ilqr_riccati_lqr.csv", "v2": "v2_ilqr_riccati_lqr.csv"}
#: Where the shared benchmark folder sits in a checkout (beside the repository); the archived
#: trajectories are scored when it is there.
BENCHMARK_DIR = (Path(__file__).resolve().parents[3].parent / "shared" / "benchmarks"
                 / "double-pendulum-leaderboard")
_COLUMNS = (("success", "success"), ("swingup_time", "swing-up time [s]"),
            ("energy", "energy [J]"), ("max_tau", "max torque [N m]"),
            ("integ_tau", "integrated torque [N m s]"), ("tau_cost", "torque cost [N^2 m^2 s]"),
            ("tau_smoothness", "smoothness [N m]"), ("velocity_cost", "velocity cost [rad^2/s]"),
            ("score", "score"))
PUBLISHED_SOURCE = "published"
COMPUTED_SOURCE = "computed here"


# -- the experiment from hanging -------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class HangingRun:
    """The experiment from hanging (:func:`run_from_hanging`).

    Attributes
    ----------
    design : SwingUpSupervisor
    result : Result
        Every step recorded.
    modes : ndarray of int
        The mode of every row (:func:`pendubot.analysis.modes.supervisor_modes`).
    t_catch, t_handoff : float or None
        First entry into balance and into track [s].
    t_balanced : float
        From when the arm stays within 0.05 rad of the upright up to the hand-off (or to the
        end without one) [s], ``inf`` if it is not there then
        (:func:`pendubot.analysis.metrics.balanced_at`).
    window : (float, float) or None
        The last ``window`` seconds of steps, ``[t_end - window, t_end)`` [s].
    mean_abs_error : float or None
        Mean of ``|q2 - y_ref|`` over the steps of ``window``, whole turns not counted [rad].
    """

    design: SwingUpSupervisor
    result: Result
    modes: np.ndarray
    t_catch: float | None
    t_handoff: float | None
    t_balanced: float
    window: tuple[float, float] | None
    mean_abs_error: float | None


def _handoff_row(design, res: Result) -> tuple[np.ndarray, int | None]:
    modes = supervisor_modes(design, res)
    k = np.flatnonzero(modes == MODE_NAMES.index("track"))
    return modes, (int(k[0]) if k.size else None)


def _experiment(plant: Pendubot, reference: Exosystem | None, dt: float,
                torque_limit: float) -> tuple[SwingUpSupervisor, Simulator]:
    """The experiment's design on ``plant`` and its simulator at the start, hanging."""
    design = SwingUpSupervisor.design(plant, reference, then=EXPERIMENT["then"])
    sim = Simulator(plant, design, dt=dt, method=EXPERIMENT["method"],
                    imperfections=Imperfections(torque_limit=torque_limit), record_every=1,
                    x0=named_state(EXPERIMENT["x0"]))
    return design, sim


def run_from_hanging(plant: Pendubot | None = None, reference: Exosystem | None = None, *,
                     dt: float = EXPERIMENT["dt"], torque_limit: float = EXPERIMENT["torque_limit"],
                     track_time: float = EXPERIMENT["track_time"],
                     window: float = EXPERIMENT["window"]) -> HangingRun:
    """Swing up from hanging, catch, balance, hand over (the TS bridge, then exact), track.

    ``SwingUpSupervisor.design(plant, reference, then=EXPERIMENT["then"])`` on ``plant`` (Table 1 when
    None), Euler at ``dt``, ``Imperfections(torque_limit=torque_limit)``, from
    ``named_state("hanging")``; the run (a :class:`~pendubot.Simulator`, in pieces) lasts until
    ``track_time`` seconds after the hand-off, or ends after ``_WAIT_MAX`` seconds without one.
    """
    plant = Pendubot() if plant is None else plant
    design, sim = _experiment(plant, reference, dt, torque_limit)
    piece = step_count(_PIECE, dt)
    k_handoff = None
    while k_handoff is None and sim.status == "ok" and sim.t < _WAIT_MAX:
        sim.step(piece)
        _, k_handoff = _handoff_row(design, sim.result())
    n_window = step_count(window, dt)
    if k_handoff is not None:
        k_end = k_handoff + step_count(track_time, dt)
        if k_end > sim.steps:
            sim.step(k_end - sim.steps)
    res = sim.result()
    modes = supervisor_modes(design, res)
    t_catch = first_time_in(res.t, modes, "balance")
    t_handoff = first_time_in(res.t, modes, "track")
    upto = res.t.size if k_handoff is None else k_handoff
    t_bal = balanced_at(res.t[:upto], res.q1[:upto], res.q2[:upto]) if upto else math.inf
    n_steps = result_step_rows(res)
    win = err = None
    if k_handoff is not None and res.ok and n_steps >= n_window:
        rows = slice(n_steps - n_window, n_steps)
        win = (float(res.t[n_steps - n_window]), float(n_steps * res.dt))
        err = mean_abs_error(wrapped(res.error[rows]))
    return HangingRun(design, res, modes, t_catch, t_handoff, t_bal, win, err)


# -- the leaderboards --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LeaderboardEntry:
    """One row of a leaderboard table.

    Attributes
    ----------
    version : str
    label : str
    source : str
        ``"published"`` (their number, copied) or ``"computed here"``.
    values : mapping
        Criterion (:data:`pendubot.analysis.leaderboard.SCORE_FIELDS`) -> value: the published
        text, or the computed number; a criterion missing is not given.
    note : str
        Why a row holds no numbers (a design that failed, a file not found), else "".
    design : ControllerDesign or None
        Our design that was run (rows of ours).
    """

    version: str
    label: str
    source: str
    values: Mapping[str, Any]
    note: str = ""
    design: Any = None


def compile_loops() -> None:
    """Compile into the cache the loops this section runs, for
    :class:`~pendubot.simulation.ahead.CompileAhead`: two steps of each supervisor law it
    runs held in balance with zero gains (:func:`~pendubot.control.supervisor.balance_law`;
    designing them takes seconds), the law alone (every design's estimate of its catch
    region, and with RK4 the leaderboard runs) and the law handing over to
    ``EXPERIMENT["then"]``; then the energy of the section's plot and the energy swing-up's
    design (which calls the energy kernels from Python)."""
    plant = Pendubot()
    for law in (supervisor_law, SwingUpSupervisor.THEN[EXPERIMENT["then"]][0]):
        zero = balance_law(np.zeros(4), np.zeros((4, 4)), 0.0, law)
        Simulator(plant, zero, dt=EXPERIMENT["dt"], method=EXPERIMENT["method"],
                  imperfections=Imperfections(torque_limit=EXPERIMENT["torque_limit"])).step(2)
    mechanical_energies(plant.params, np.zeros((2, 4)))
    EnergySwingUp.design(plant)


def _score_values(score: lb.LeaderboardScore) -> dict[str, Any]:
    return {name: getattr(score, name) for name in lb.SCORE_FIELDS}


def leaderboard_entries(benchmark_dir: str | Path | None = BENCHMARK_DIR,
                        progress: Progress | bool | None = None) -> list[LeaderboardEntry]:
    """The rows of both leaderboards: the published entries (:data:`PUBLISHED`), their archived
    iLQR trajectories scored here (:func:`~pendubot.analysis.leaderboard.score_file`, when
    ``benchmark_dir`` holds them), and every swing-up variant of ours
    (:func:`swingup_variants`) run on their task
    (:func:`~pendubot.analysis.leaderboard.run_task`), designed on their plant with the
    reference ``y_ref = 0`` as ``pendubot leaderboard --controller swingup`` does."""
    progress = as_progress(progress)
    variants = swingup_variants()
    rows: list[LeaderboardEntry] = []
    with progress.bar(len(lb.VERSIONS) * len(variants), "leaderboards", unit="run") as bar:
        for v in lb.VERSIONS:
            for label, values in PUBLISHED[v]:
                rows.append(LeaderboardEntry(v, label, PUBLISHED_SOURCE, values))
            label = "iLQR + Riccati-gain tracker: their archived trajectory, scored here"
            path = None if benchmark_dir is None else Path(benchmark_dir) / ARCHIVED_FILES[v]
            if path is not None and path.is_file():
                rows.append(LeaderboardEntry(v, label, COMPUTED_SOURCE,
                                             _score_values(lb.score_file(path, v))))
            else:
                rows.append(LeaderboardEntry(v, label, COMPUTED_SOURCE, {},
                                             note=f"not scored: {ARCHIVED_FILES[v]} is not in "
                                                  f"{benchmark_dir}"))
            for name, options in variants:
                bar.set_postfix_str(f"{v} {name}")
                label = f"ours: `swingup`, {name} swing-up"
                try:
                    design, run = lb.swingup_run(v, "swingup", options.get("swingup"))
                except PendubotError as exc:
                    rows.append(LeaderboardEntry(v, label, COMPUTED_SOURCE, {},
                                                 note=f"could not be designed: {exc}"))
                else:
                    rows.append(LeaderboardEntry(v, f"{label} (u_max = {design.u_max:g} N m)",
                                                 COMPUTED_SOURCE, _score_values(run.score),
                                                 design=design))
                bar.update(1)
    return rows


def _cell(key: str, value: Any) -> str:
    if value is None:
        return "-"
    if key == "success":
        return "yes" if value else "no"
    if isinstance(value, str):  # a published number, as printed there
        return value
    v = float(value)
    return "inf" if math.isinf(v) else f"{v:.10g}"


def leaderboard_table(rows: Sequence[LeaderboardEntry], version: str) -> str:
    """The Markdown table of ``version``: one row per entry, the source in its own column."""
    head = ["entry", "numbers"] + [h for _, h in _COLUMNS]
    out = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * len(_COLUMNS)]
    for r in rows:
        if r.version != version:
            continue
        if r.note:
            cells = [r.note] + [""] * (len(_COLUMNS) - 1)
        else:
            cells = [_cell(k, r.values.get(k)) for k, _ in _COLUMNS]
        out.append("| " + " | ".join(c.replace("|", "\\|") for c in [r.label, r.source, *cells])
                   + " |")
    return "\n".join(out)


def _verdict(rows: Sequence[LeaderboardEntry], version: str) -> str:
    best_pub = max((r for r in rows if r.version == version and r.source == PUBLISHED_SOURCE),
                   key=lambda r: float(r.values["score"]))
    published = float(best_pub.values["score"])
    ours = [r for r in rows if r.version == version and r.label.startswith("ours")
            and "score" in r.values]
    if not ours:
        return f"{version}: no controller of ours could be scored."
    top = max(ours, key=lambda r: r.values["score"])
    s = float(top.values["score"])
    rel = "above" if s > published else ("equal to" if s == published else "below")
    return (f"{version}: our best row ({top.label.removeprefix('ours: ')}) scores {s:.4g}, "
            f"{rel} the best published {published:g} ({best_pub.label.split(': ', 1)[1]}).")


def _reproduced(rows: Sequence[LeaderboardEntry]) -> str:
    """How the archived trajectories' scores computed here compare with the published ones."""
    parts = []
    for v in lb.VERSIONS:
        pub = [r for r in rows if r.version == v and r.source == PUBLISHED_SOURCE
               and "iLQR" in r.label]
        ours = [r for r in rows if r.version == v and r.source == COMPUTED_SOURCE
                and "archived" in r.label and "score" in r.values]
        if not (pub and ours):
            parts.append(f"{v}: not scored")
            continue
        diff = abs(float(ours[0].values["score"]) - float(pub[0].values["score"]))
        parts.append(f"{v} score within {diff:.1g} of the published one" if diff < 1e-6 else
                     f"{v} score **{diff:.3g} off** the published one")
    return "; ".join(parts)


# -- the section -------------------------------------------------------------------------------
def _mode_line(run: HangingRun) -> str:
    ivs = mode_intervals(run.result.t, run.modes)
    parts = [f"{iv.mode} {iv.start:.4g} - {iv.end:.4g} s" for iv in ivs]
    catches = sum(iv.mode == "balance" for iv in ivs)
    releases = sum(1 for a, b in zip(ivs, ivs[1:]) if a.mode == "balance" and b.mode == "swingup")
    return ("; ".join(parts) + f" ({catches} catch{'es' if catches != 1 else ''}, "
            f"{releases} release{'s' if releases != 1 else ''} back to swing-up)")


def hanging_section(run: HangingRun, rows: Sequence[LeaderboardEntry]) -> ReportSection:
    """The section from the experiment and the leaderboard rows (numbers read from them)."""
    res, d = run.result, run.design
    m = res.metrics()
    sup = d.swingup
    e_top = float(sup.E_top)
    t_end = float(res.t[-1])
    shown = d.ramp_time + (0.0 if d.bridge is None else d.bridge_time) + 1.0  # past the last switch
    t_max = t_end if run.t_handoff is None else min(t_end, run.t_handoff + shown)
    stride = max(1, int(np.count_nonzero(res.t <= t_max)) // 4000)
    idx = np.arange(0, res.t.size, stride)
    idx = idx[res.t[idx] <= t_max]
    energy = mechanical_energies(sup.params, res.x[idx])
    e_t = res.t[idx]
    figures = [("hanging_modes.png", modes_figure(res, run.modes, e_t, energy, e_top, d.u_max,
                                                  t_max)),
               ("hanging_phase.png", phase_figure(res, run.modes))]
    cfg = res.config
    x0 = ", ".join(f"{v:.4g}" for v in cfg["x0"])
    text = [
        "The classic Pendubot experiment, which the paper does not make: from rest hanging down "
        f"(x0 = [{x0}]) on Table 1, {cfg['method']} at dt = {cfg['dt']:g} s, the shoulder "
        f"torque limited to {cfg['imperfections']['torque_limit']:g} N m in the loop "
        f"(`Imperfections(torque_limit={cfg['imperfections']['torque_limit']:g})`), with "
        f"`SwingUpSupervisor.design(plant, reference, then=\"{d.then}\")`: {d.describe()}. "
        f"The run lasts until {EXPERIMENT['track_time']:g} s after the hand-off "
        f"({t_end:.4g} s in all, status {m['status']}).",
        "",
        "**Modes** (`hanging_modes.png`). A run records states, not the law state in which the "
        "supervisor keeps its mode; the modes here are re-derived from the recorded states by "
        "the design's own switching rule (`pendubot.analysis.modes.supervisor_modes`, tested "
        "against the compiled law replayed on the same states): " + _mode_line(run) + ".",
    ]
    if run.t_catch is not None:
        k_catch = int(np.searchsorted(res.t, run.t_catch))
        e_catch = float(mechanical_energies(sup.params, res.x[k_catch:k_catch + 1])[0])
        balanced = ("is not within 0.05 rad of the upright at the hand-off"
                    if math.isinf(run.t_balanced) else
                    f"stays within 0.05 rad of the upright (|q1 - pi/2| and |q2|, whole turns "
                    f"not counted) from t = {run.t_balanced:.4g} s "
                    + ("until the hand-off" if run.t_handoff is not None else "to the end"))
        limit = cfg["imperfections"]["torque_limit"]
        within = ("stays within" if m["max_abs_tau"] <= limit * (1.0 + 1e-12)
                  else "**exceeds**")
        text.append(f"The arm is caught at t = {run.t_catch:.4g} s with E - E_top = "
                    f"{e_catch - e_top:+.3g} J (E_top = {e_top:.4g} J, the energy at rest "
                    f"upright of the design model) and {balanced}. The applied torque {within} "
                    f"the limit: max |tau| = {m['max_abs_tau']:.4g} N m over the run.")
    else:
        text.append(f"The arm is **not caught** within {_WAIT_MAX:g} s.")
    if run.t_handoff is not None and run.mean_abs_error is not None:
        q2_h = float(res.q2[int(np.searchsorted(res.t, run.t_handoff))])
        lo, hi = run.window
        figures.append(("hanging_tracking.png",
                        handoff_figure(res, run.t_handoff, d.ramp_time, run.window,
                                       run.mean_abs_error, tracker=d.then,
                                       t_final=first_time_in(res.t, run.modes, "final"),
                                       y_followed=d.followed_reference(res.t, res.y_ref,
                                                                       run.t_handoff))))
        turns = (f"; during the swing-up link 2 went round: q2 = {q2_h:.3g} rad at the hand-off"
                 if abs(q2_h) > math.pi else "")
        t_final = first_time_in(res.t, run.modes, "final")
        bridge = ("" if d.bridge is None or t_final is None else
                  f"; at t = {t_final:.4g} s, {d.bridge_time:g} s after the ramp's end, this "
                  f"bridge hands over to `{d.then}` (which evaluates the reference's periodic "
                  f"orbit at its phase, which a ramped amplitude leaves)")
        first = d.then if d.bridge is None else "ts"
        text += ["", f"**Tracking after the hand-off** (`hanging_tracking.png`). At t = "
                 f"{run.t_handoff:.4g} s the supervisor hands over to `{first}`, the reference's "
                 f"amplitude ramped in over {d.ramp_time:g} s{bridge}. Mean |q2 - y_ref| over "
                 f"the last {EXPERIMENT['window']:g} s (the steps of [{lo:.4g}, {hi:.4g}) s; "
                 f"whole turns of q2 not counted{turns}) = **{run.mean_abs_error:.3g} rad**."]
    elif run.t_handoff is not None:
        text += ["", f"**Tracking after the hand-off** at t = {run.t_handoff:.4g} s: the run "
                 + (f"diverged at t = {res.diverged_at:.4g} s" if not res.ok else
                    "ended before the averaging window")
                 + ", so no mean error is given."]
    else:
        text += ["", "**No hand-off**: the supervisor did not reach the tracking mode."]
    text += ["", "**Phase portrait** (`hanging_phase.png`): both joints from hanging (circle) to "
             "the end (cross), coloured by mode, angles with whole turns removed."]
    for name, _ in figures:
        text += ["", f"![{FIGURES[name]}]({name})", "", f"*{FIGURES[name]}.*"]
    text += [
        "",
        "### The double_pendulum leaderboards",
        "",
        f"Their task on their plants (v1, v2): {lb.TASK_METHOD.upper()}, dt = {lb.TASK_DT:g} s, "
        f"{lb.TASK_DURATION:g} s, the shoulder torque clipped at {lb.TASK_TORQUE_LIMIT:g} N m, "
        "from rest hanging down; their metrics and score formulas "
        "(`pendubot.analysis.leaderboard`). Rows marked **published** are *their* numbers, "
        "copied from the leaderboard's description (the best entry of each version and the "
        "iLQR entry with its full row; `-`: not published). Rows marked **computed here** come "
        "from this run: the archived iLQR trajectories scored by our scorer ("
        + _reproduced(rows) + "), and every swing-up variant of ours run on their task "
        "(`run_task`), designed on their plant with y_ref = 0, as `pendubot leaderboard "
        "--controller swingup` does.",
    ]
    for v in lb.VERSIONS:
        text += ["", f"**{v}**", "", leaderboard_table(rows, v)]
    text += ["", " ".join(_verdict(rows, v) for v in lb.VERSIONS)]
    return ReportSection(TITLE, "\n".join(text), tuple(figures))


def hanging_to_tracking(progress: Progress | bool | None = None,
                        benchmark_dir: str | Path | None = BENCHMARK_DIR) -> ReportSection:
    """Run the experiment from hanging and both leaderboards, and write the section."""
    progress = as_progress(progress)
    progress.note(f"reproduce: from hanging to tracking (Table 1, {EXPERIMENT['method']} "
                  f"dt = {EXPERIMENT['dt']:g} s, |tau| <= {EXPERIMENT['torque_limit']:g} N m, "
                  f"then {EXPERIMENT['then']} for {EXPERIMENT['track_time']:g} s), and the "
                  f"double_pendulum leaderboards {', '.join(lb.VERSIONS)}")
    run = run_from_hanging()
    rows = leaderboard_entries(benchmark_dir, progress)
    return hanging_section(run, rows)
