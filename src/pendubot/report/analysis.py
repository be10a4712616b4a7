"""The internal-dynamics analysis as text, files and a section of the ``reproduce`` report."""

from __future__ import annotations

import os

from ..analysis.internal import analyze_internal_dynamics
from ..control.registry import make_controller
from ..io import atomic_write_text, check_out_dir, result_dir, write_json
from ..model import Pendubot, PendubotParams
from ..plots.compare import internal_dynamics_figure
from ..plots.figures import save_figure
from ..simulation import simulate, step_count
from .sections import ReportSection

__all__ = ["analyze", "analysis_section"]


def _run(controller: str, params: PendubotParams, duration: float, dt: float):
    plant = Pendubot(params)
    n = step_count(duration, dt)
    design = make_controller(controller, plant)
    return design, simulate(plant, design, duration=duration, dt=dt,
                            record_every=max(1, n // 20000))


def analysis_section(params: PendubotParams | None = None, *, controller: str = "smc",
                     duration: float = 20.0, dt: float = 5e-5) -> ReportSection:
    """Report section: the linear analysis and a run of ``controller`` showing q1 and q1 + q2."""
    params = PendubotParams() if params is None else params
    an = analyze_internal_dynamics(Pendubot(params))
    _, res = _run(controller, params, duration, dt)
    body = an.summary(res) + "\n\n![internal dynamics](internal_dynamics.png)"
    fig = internal_dynamics_figure(res, f"q1 and link 2 under '{controller}' (paper scenario)")
    return ReportSection("Why the paper's sliding mode loses q1: the zero dynamics of q2",
                         body, (("internal_dynamics.png", fig),))


def analyze(controller: str = "smc", *, params: PendubotParams | None = None,
            duration: float = 20.0, dt: float = 5e-5, out: str | os.PathLike | None = None,
            force: bool = False) -> str:
    """The analysis text (and, with ``out``, ``analysis.md``, ``analysis.json`` and
    ``internal_dynamics.png`` written atomically); also the chosen design's own description."""
    params = PendubotParams() if params is None else params
    if out is not None:
        check_out_dir(out, "analyze", force=force)  # before the run
    an = analyze_internal_dynamics(Pendubot(params))
    design, res = _run(controller, params, duration, dt)
    text = an.summary(res) + "\n\n" + design.describe()
    if out is not None:
        with result_dir(out, "analyze", force=force) as stage:
            atomic_write_text(stage / "analysis.md", "# Internal dynamics\n\n" + text + "\n")
            write_json(stage / "analysis.json", {
                "points": [{k: (v if not isinstance(v, list) else
                                [[z.real, z.imag] if isinstance(z, complex) else z for z in v])
                            for k, v in row.items()} for row in an.table()],
                "run": res.metrics(), "controller": controller})
            save_figure(internal_dynamics_figure(res), stage / "internal_dynamics.png")
    return text
