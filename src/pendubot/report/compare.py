"""The controller comparison as files and as a section of the ``reproduce`` report."""

from __future__ import annotations

import os
from typing import Any

from ..analysis.compare import (MISMATCH_FACTOR, TORQUE_LIMIT, Comparison,
                                compare_controllers)
from ..analysis.scenario import SuccessCriteria
from ..io import atomic_write_text, check_out_dir, result_dir, write_json
from ..plots.compare import comparison_figure
from ..plots.figures import save_figure
from ..progress import as_progress
from .sections import ReportSection, format_metric

__all__ = ["comparison_markdown", "comparison_section", "write_comparison", "compare",
           "check_animation"]

_COLUMNS = (("status", "status"), ("mean_abs_error", "mean abs e [rad]"),
            ("mean_abs_error_second_half", "2nd half [rad]"), ("max_abs_error", "max abs e [rad]"),
            ("q1_min", "q1 min [rad]"), ("q1_max", "q1 max [rad]"),
            ("max_abs_tau", "max abs tau [N m]"), ("chattering", "chattering [N m/s]"),
            ("diverged_at", "diverged at [s]"))


def comparison_markdown(cmp: Comparison) -> str:
    """One Markdown table: a row per (scenario, controller)."""
    lines = ["| scenario | controller | " + " | ".join(h for _, h in _COLUMNS) + " |",
             "|---|---|" + "---:|" * len(_COLUMNS)]
    for row in cmp.table():
        lines.append(f"| {row['scenario']} | {row['controller']} | "
                     + " | ".join(format_metric(row[k], 3) for k, _ in _COLUMNS) + " |")
    for c, msg in cmp.errors.items():
        lines.append(f"\nController {c} could not be designed: {msg}")
    return "\n".join(lines)


def _advice(cmp: Comparison) -> str:
    """Which controller to pick, from the numbers: most scenarios completed with q1 inside the
    band of :class:`~pendubot.analysis.scenario.SuccessCriteria`, then the worst mean error."""
    band = SuccessCriteria()

    def key(c: str):
        rows = [r for r in cmp.table() if r["controller"] == c]
        good = [r for r in rows if band.bounded(r)]
        err = max((r["mean_abs_error"] for r in good), default=float("inf"))
        return (-len(good), err)

    parts = []
    for c in sorted(cmp.controllers, key=key):
        n_good, err = key(c)
        parts.append(f"`{c}` ({-n_good} of {len(cmp.scenarios)} scenarios completed with q1 "
                     f"in [{band.q1_min:.3g}, {band.q1_max:.3g}] rad"
                     + (f", worst mean |e| among them {err:.3g} rad)" if n_good else ")"))
    return ("Ranked by the scenarios completed with q1 bounded, then by the worst mean tracking "
            "error among them: " + "; ".join(parts) + ".")


def _duration(cmp: Comparison) -> float:
    return next(iter(cmp.results.values())).config["duration"] if cmp.results else float("nan")


def comparison_section(cmp: Comparison) -> ReportSection:
    """A report section: the scenarios, the table, the overlay figures, a recommendation."""
    body = "\n".join([
        f"Every controller of the package on the same scenarios, {_duration(cmp):g} s of the "
        "paper's reference, designed on Table 1: `nominal`; `disturbed` "
        "(the torque pulses of Fig. 8); `mismatch` (every physical parameter but g multiplied "
        f"by {MISMATCH_FACTOR:g} in the plant only); `torque_limit` (the shoulder torque "
        f"saturated at {TORQUE_LIMIT:g} N m).",
        "",
        comparison_markdown(cmp),
        "",
        _advice(cmp),
        "",
        *[f"![{s}](compare_{s}.png)" for s in cmp.scenarios],
    ])
    figs = tuple((f"compare_{s}.png", comparison_figure(cmp, s)) for s in cmp.scenarios)
    return ReportSection("Controller comparison", body, figs)


def check_animation(animate: str | None, fps: float, speed: float) -> None:
    """Refuse a bad ``animate`` file name (a plain ``NAME.gif`` / ``NAME.mp4``), fps or speed."""
    if animate is None:
        return
    from ..animation import check_path, check_rate
    from ..errors import PendubotError

    path, _ = check_path(animate)
    if path.name != str(animate) or path.name.startswith("."):
        raise PendubotError(f"the comparison's animation is a plain file name inside the "
                            f"output directory, got {animate!r}")
    check_rate(fps, speed)


def write_comparison(cmp: Comparison, out: str | os.PathLike, *, animate: str | None = None,
                     animate_scenario: str = "nominal", fps: float = 15.0,
                     speed: float = 1.0, force: bool = False) -> None:
    """``compare.md``, ``compare.json`` and one ``compare_<scenario>.png`` each, as one result
    set (:func:`pendubot.io.result_dir`; ``force`` replaces another command's results).

    With ``animate`` (a file name ending in ``.gif`` or ``.mp4``), also one animation of every
    controller side by side on ``animate_scenario`` (:func:`pendubot.animation.animate`, at
    ``fps`` and ``speed``), written with the other files.
    """
    check_animation(animate, fps, speed)
    sec = comparison_section(cmp)
    with result_dir(out, "compare", force=force) as stage:
        atomic_write_text(stage / "compare.md", f"# {sec.title}\n\n{sec.body}\n")
        write_json(stage / "compare.json", {"rows": cmp.table(), "errors": dict(cmp.errors)})
        for name, fig in sec.figures:
            save_figure(fig, stage / name)
        if animate is not None:
            from ..animation import animate as _animate

            runs = {c: cmp.results[animate_scenario, c] for c in cmp.controllers
                    if (animate_scenario, c) in cmp.results}
            _animate(runs, stage / animate, fps=fps, speed=speed, dpi=80.0)


def compare(out: str | os.PathLike, *, animate: str | None = None, fps: float = 15.0,
            speed: float = 1.0, force: bool = False, **options: Any) -> Comparison:
    """:func:`pendubot.analysis.compare.compare_controllers` (``progress`` too) then
    :func:`write_comparison` (``animate``, ``fps``, ``speed``: the side-by-side animation of
    the nominal scenario); ``out`` is checked first, before the runs."""
    check_animation(animate, fps, speed)  # before the runs
    check_out_dir(out, "compare", force=force)
    cmp = compare_controllers(**options)
    as_progress(options.get("progress")).note("compare: drawing the figures")
    write_comparison(cmp, out, animate=animate, fps=fps, speed=speed, force=force)
    return cmp
