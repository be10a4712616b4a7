"""The sections of the ``reproduce`` report that go beyond the paper.

The internal dynamics of ``q2``, every controller compared on the same scenarios, a short
animated GIF of each controller's run, their robustness scores side by side, which
controller to pick, and the experiment from hanging with the double_pendulum leaderboards
(``docs/report.md``).
"""

from __future__ import annotations

from ..analysis.compare import compare_controllers
from ..analysis.robustness import CATEGORIES
from ..analysis.scenario import Scenario, SuccessCriteria
from ..control.registry import CONTROLLERS, make_controller
from ..model import Pendubot
from ..plots.robustness import scores_figure
from ..progress import Progress, as_progress
from ..simulation import simulate
from ..simulation.ahead import CompileAhead
from .analysis import analysis_section
from .animations import animation_section
from .campaigns import robustness_markdown, run_robustness_all
from .compare import comparison_section
from .hanging import compile_loops, hanging_to_tracking
from .sections import ReportSection

__all__ = ["beyond_sections", "compile_ahead", "compile_controller", "robustness_section"]


def robustness_section(results, scenario: Scenario, criteria: SuccessCriteria) -> ReportSection:
    """The scores of every controller, side by side, with the success rule stated."""
    body = "\n".join([
        f"Each controller, designed on Table 1, runs the scenario ({scenario.duration:g} s, "
        f"dt = {scenario.dt:g} s) with one imperfection at a time, in the categories of the "
        "robustness benchmark of the open-source double_pendulum project adapted to tracking: "
        "each physical parameter alone scaled by 0.75 ... 1.25 in the plant only; velocity "
        "measurement noise; torque noise; actuator lag; input delay; random torque pulses; "
        "and, ours, viscous or Coulomb friction at one joint "
        "(levels in `pendubot.analysis.robustness`). A run succeeds when it does not diverge, "
        f"q1 stays in [{criteria.q1_min:.3g}, {criteria.q1_max:.3g}] rad, |tau| stays under "
        f"{criteria.max_torque:g} N m and the mean |q2 - y_ref| over the second half is under "
        f"{criteria.max_error:g} rad. A score is the fraction of successful runs; overall is "
        f"the mean of the {len(CATEGORIES)} categories.",
        "",
        robustness_markdown(results),
        "",
        "Run `pendubot robustness --controller NAME --out DIR` for every run and level.",
        "",
        "![robustness scores](robustness_scores.png)",
    ])
    return ReportSection("Robustness scores", body,
                         (("robustness_scores.png", scores_figure(results)),))


def _pick(cmp, results) -> ReportSection:
    score = {r.controller: r.scores["overall"] for r in results}
    why = {r.controller: r.failure_counts() for r in results}
    band = SuccessCriteria()
    lines = []
    for c in cmp.controllers:
        rows = [r for r in cmp.table() if r["controller"] == c]
        held = [r for r in rows if band.bounded(r)]
        worst = max((r["mean_abs_error_second_half"] for r in held), default=float("nan"))
        lines.append(f"- `{c}`: {CONTROLLERS[c].summary}. Completed {len(held)} of "
                     f"{len(rows)} comparison scenarios with q1 bounded (worst second-half mean "
                     f"|e| {worst:.2g} rad); robustness score {score.get(c, float('nan')):.2f}"
                     + (" (failed runs: " + ", ".join(f"{n} {k}" for k, n in why[c].items())
                        + ")" if why.get(c) else "") + ".")
    best = sorted(cmp.controllers, key=lambda c: (-score.get(c, 0.0), c))
    body = "\n".join([
        "From the numbers above (they are recomputed on every run of `reproduce`):", "",
        *lines, "",
        f"Highest robustness score: `{best[0]}`. The paper's sliding mode tracks q2 most "
        "closely while it lasts, but it leaves q1 to unstable zero dynamics and is no choice for "
        "a real Pendubot; the TS regulator is robust but tracks with a visible error; the "
        "sliding-mode regulator and the exact regulator both hold q1 on the bounded periodic "
        "orbit and track far better. Read the robustness categories against your hardware "
        "(noise, delay, torque limit) before choosing.",
    ])
    return ReportSection("Which controller to pick", body)


def compile_ahead(dt: float = 5e-5) -> CompileAhead | None:
    """With a cold compile cache, a :class:`~pendubot.simulation.ahead.CompileAhead` of what
    these sections run that section IV does not: the sliding-mode regulator (label
    ``"smr"``, which the comparison runs first) and the experiment from hanging
    (``"hanging"``, run last), after the kernels every loop calls (``"shared"``,
    :func:`~pendubot.simulation.kernel.compile_shared_kernels`: in the reverse of the order
    in which the command's first loop compiles them, so that the two processes share that
    work); None if the cache holds the supervisor's loop already."""
    from ..control.supervisor import supervisor_law
    from ..simulation import kernel
    from ..simulation.loops import in_cache

    if in_cache(supervisor_law):
        return None
    return CompileAhead([("shared", f"{kernel.__name__}:compile_shared_kernels", ()),
                         ("smr", f"{__name__}:compile_controller", ("smr", dt)),
                         ("hanging", f"{compile_loops.__module__}:compile_loops", ())])


def compile_controller(name: str, dt: float) -> None:
    """Compile the single-run loop of the controller ``name`` (a run of two steps of ``dt``;
    a task of :func:`compile_ahead`)."""
    simulate(Pendubot(), make_controller(name), duration=2 * dt, dt=dt)


def beyond_sections(*, duration: float = 20.0, dt: float = 5e-5, seed: int = 0,
                    progress: Progress | bool | None = None,
                    ahead: CompileAhead | None = None) -> list[ReportSection]:
    """All six sections: the first five on the scenario ``duration`` / ``dt`` of the paper's
    reference, the experiment from hanging on its own settings
    (:data:`pendubot.report.hanging.EXPERIMENT`); ``progress`` reports each
    (:func:`pendubot.progress.as_progress`; silent by default); ``ahead``, from
    :func:`compile_ahead`, is waited for before the sections that need its loops."""
    progress = as_progress(progress)
    scenario = Scenario(duration=duration, dt=dt)
    criteria = SuccessCriteria()
    if ahead is not None:
        # a cold cache: compile exact's loop, which the comparison compiles next anyway,
        # while the second process may still be on smr's, instead of waiting idle for it
        compile_controller("exact", dt)
        ahead.wait("smr")
    cmp = compare_controllers(base=scenario, progress=progress)
    results = run_robustness_all(cmp.controllers, scenario, criteria, seed, progress,
                                 categories=CATEGORIES)
    progress.note("reproduce: an animation of each controller")
    moving = animation_section({c: cmp.results["nominal", c] for c in cmp.controllers})
    progress.note("reproduce: internal dynamics of the paper's sliding mode")
    sections = [analysis_section(duration=duration, dt=dt), comparison_section(cmp), moving,
                robustness_section(results, scenario, criteria), _pick(cmp, results)]
    if ahead is not None:
        ahead.wait()
    return sections + [hanging_to_tracking(progress)]
