"""Campaign outputs with their figures: Monte Carlo and the robustness benchmarks.

Thin layer over :mod:`pendubot.analysis.campaign`, :mod:`pendubot.analysis.robustness` and
:mod:`pendubot.analysis.robustness_swingup` that adds the figures (``histograms.png``,
``robustness_<name>.png``) and the tables.
"""

from __future__ import annotations

import csv
from dataclasses import asdict
import io as _io
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..analysis.campaign import RUN_COLUMNS, MonteCarloSpec, run_montecarlo
from ..analysis.scenario import Scenario, SuccessCriteria
from ..io import atomic_write_text, check_out_dir, result_dir, write_json
from ..progress import Progress, as_progress

if TYPE_CHECKING:  # pragma: no cover - each command imports its benchmark and figures
    from ..analysis.robustness import RobustnessResult
    from ..analysis.robustness_swingup import SwingUpProtocol, SwingUpRobustnessResult

__all__ = ["montecarlo", "robustness", "robustness_markdown", "run_robustness_all",
           "swingup_robustness"]


def montecarlo(spec: MonteCarloSpec, out: str | os.PathLike, *,
               progress: Progress | bool | None = None, **options: Any) -> dict[str, Any]:
    """:func:`pendubot.analysis.campaign.run_montecarlo`, then ``histograms.png``; ``progress``
    as there."""
    progress = as_progress(progress)
    summary = run_montecarlo(spec, out, progress=progress, **options)
    progress.note("montecarlo: drawing histograms.png")
    # matplotlib is imported here, once there is a figure to draw
    from ..plots.campaign import save_histograms

    rows = np.loadtxt(Path(out) / "runs.csv", delimiter=",", skiprows=1, ndmin=2)
    save_histograms(rows, RUN_COLUMNS, Path(out) / "histograms.png",
                    title=f"{spec.controller}: {spec.runs} runs, spread {spec.spread * 100:g} % "
                          f"({spec.distribution})")
    return summary


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else
                        ("" if v is None else v)) for k, v in r.items()})
    return buf.getvalue()


def robustness_markdown(results: Sequence[RobustnessResult | SwingUpRobustnessResult]) -> str:
    """A Markdown table of the scores, one column per controller (its ``label`` if it has
    one: a swing-up result names its task)."""
    cats = list(results[0].scores)
    head = "| category | " + " | ".join(getattr(r, "label", r.controller)
                                         for r in results) + " |"
    sep = "|---|" + "---:|" * len(results)
    lines = [head, sep]
    for c in cats:
        lines.append(f"| {c} | " + " | ".join(f"{r.scores[c]:.2f}" for r in results) + " |")
    return "\n".join(lines)


def robustness(controllers: Sequence[str], out: str | os.PathLike, *,
               scenario: Scenario | None = None, criteria: SuccessCriteria | None = None,
               seed: int = 0, progress: Progress | bool | None = None, force: bool = False,
               **options: Any) -> list[RobustnessResult]:
    """Run the benchmark for each controller and write, atomically, into ``out``:
    ``robustness.csv`` (every run), ``robustness.json`` (scores and settings),
    ``robustness.md`` (the score table), ``robustness_<name>.png`` per controller and, for more
    than one, ``robustness_scores.png``; the whole set replaces an earlier one (``force``:
    even another command's results).  ``progress``: a bar over the controllers
    (:func:`pendubot.progress.as_progress`; silent by default)."""
    from ..plots.figures import save_figure
    from ..plots.robustness import robustness_figure, scores_figure

    check_out_dir(out, "robustness", force=force)  # before the runs
    scenario = Scenario() if scenario is None else scenario
    criteria = SuccessCriteria() if criteria is None else criteria
    results = run_robustness_all(controllers, scenario, criteria, seed, as_progress(progress),
                                 **options)
    rows = [{"controller": r.controller, **row} for r in results for row in r.table()]
    with result_dir(out, "robustness", force=force) as stage:
        atomic_write_text(stage / "robustness.csv", _csv(rows))
        write_json(stage / "robustness.json", {
            "scores": {r.controller: r.scores for r in results},
            "scenario": scenario.to_dict(), "criteria": asdict(criteria), "seed": seed,
            "protocol": options.get("protocol", "adapted"),
            "options": options.get("options") or {}})
        atomic_write_text(stage / "robustness.md", robustness_markdown(results) + "\n")
        for r in results:
            save_figure(robustness_figure(r), stage / f"robustness_{r.controller}.png")
        if len(results) > 1:
            save_figure(scores_figure(results), stage / "robustness_scores.png")
    return results


def run_robustness_all(controllers: Sequence[str], scenario: Scenario,
                       criteria: SuccessCriteria, seed: int, progress: Progress,
                       **options: Any) -> list[RobustnessResult]:
    """:func:`pendubot.analysis.robustness.run_robustness` for each controller, with a bar."""
    from ..analysis.robustness import run_robustness

    results = []
    with progress.bar(len(controllers), "robustness", unit="controller") as bar:
        for c in controllers:
            bar.set_postfix_str(c)
            results.append(run_robustness(c, scenario=scenario, criteria=criteria, seed=seed,
                                          **options))
            bar.update(1)
    return results


#: The best published score of their swing-up robustness benchmark (the shared README).
PUBLISHED_BEST = "best published robustness score: 0.913 (v2, their simulator)"


def swingup_robustness(controllers: Sequence[str], tasks: Sequence[str],
                       out: str | os.PathLike, *, options: dict | None = None,
                       protocol: SwingUpProtocol | None = None, seed: int = 0,
                       progress: Progress | bool | None = None,
                       force: bool = False) -> list[SwingUpRobustnessResult]:
    """:func:`pendubot.analysis.robustness_swingup.run_swingup_robustness` for each controller
    on each task, written atomically into ``out`` as the tracking benchmark's set:
    ``robustness.csv`` (every run), ``robustness_levels.csv`` (every level: runs, successes,
    passed), ``robustness.json`` (scores and settings), ``robustness.md`` (the score table);
    no figures.  ``options`` go to every controller; ``force`` and ``progress`` as in
    :func:`robustness`."""
    from ..analysis.robustness_swingup import run_swingup_robustness

    check_out_dir(out, "robustness", force=force)  # before the runs
    progress = as_progress(progress)
    pairs = [(c, t) for c in controllers for t in tasks]
    results = []
    with progress.bar(len(pairs), "robustness --task swingup", unit="run set") as bar:
        for c, t in pairs:
            bar.set_postfix_str(f"{c} on {t}")
            results.append(run_swingup_robustness(c, t, options=options, protocol=protocol,
                                                  seed=seed))
            bar.update(1)
    rows = [{"controller": r.controller, "task": r.task.name, **row}
            for r in results for row in r.table()]
    levels = [{"controller": r.controller, "task": r.task.name, **row}
              for r in results for row in r.levels()]
    with result_dir(out, "robustness", force=force) as stage:
        atomic_write_text(stage / "robustness.csv", _csv(rows))
        atomic_write_text(stage / "robustness_levels.csv", _csv(levels))
        write_json(stage / "robustness.json", {"task": "swingup",
                                               "results": [r.to_dict() for r in results]})
        atomic_write_text(stage / "robustness.md",
                          robustness_markdown(results) + f"\n\n{PUBLISHED_BEST}\n")
    return results
