"""One comparison of every controller of the package on the same scenarios.

The scenarios (``COMPARISON_SCENARIOS``: ``nominal``, ``disturbed``, ``mismatch``,
``torque_limit``) are described in ``docs/design/analysis.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..model import Pendubot, PendubotParams
from ..progress import Progress, as_progress
from ..simulation import Result
from .scenario import Scenario

__all__ = ["COMPARISON_SCENARIOS", "TORQUE_LIMIT", "MISMATCH_FACTOR", "Comparison",
           "compare_controllers"]

TORQUE_LIMIT = 5.0  # [N m]
MISMATCH_FACTOR = 1.1
COMPARISON_SCENARIOS = ("nominal", "disturbed", "mismatch", "torque_limit")


def _plant_and_scenario(name: str, base: Scenario,
                        nominal: PendubotParams) -> tuple[PendubotParams, Scenario]:
    if name == "nominal":
        return nominal, base
    if name == "disturbed":
        return nominal, base.replace(disturbance="paper")
    if name == "mismatch":
        fields = ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2")
        return nominal.scaled({f: MISMATCH_FACTOR for f in fields}), base
    if name == "torque_limit":
        return nominal, base.replace(imperfections={"torque_limit": TORQUE_LIMIT})
    raise ValueError(name)  # pragma: no cover - names come from COMPARISON_SCENARIOS


@dataclass(frozen=True, eq=False)
class Comparison:
    """Results of every (scenario, controller) pair.

    Attributes
    ----------
    controllers : tuple of str
    scenarios : tuple of str
    results : dict
        ``(scenario, controller) -> Result`` (trajectories decimated by ``record_every``;
        metrics over every step).
    errors : dict
        ``controller -> message`` for a controller whose design was refused.
    """

    controllers: tuple[str, ...]
    scenarios: tuple[str, ...]
    results: Mapping[tuple[str, str], Result]
    errors: Mapping[str, str]

    def table(self) -> list[dict[str, Any]]:
        """One row per pair: scenario, controller and its metrics."""
        return [{"scenario": s, "controller": c, **self.results[s, c].metrics()}
                for s in self.scenarios for c in self.controllers if (s, c) in self.results]


def compare_controllers(controllers: Sequence[str] | None = None, *,
                        scenarios: Sequence[str] = COMPARISON_SCENARIOS,
                        base: Scenario | None = None, nominal: PendubotParams | None = None,
                        record_every: int = 100,
                        progress: Progress | bool | None = None) -> Comparison:
    """Run every controller on every scenario of ``COMPARISON_SCENARIOS``.

    Parameters
    ----------
    controllers : sequence of str, optional
        Names in :mod:`pendubot.control.registry` (default: all of them).
    scenarios : sequence of str
        A subset of ``COMPARISON_SCENARIOS``.
    base : Scenario
        The nominal scenario (default: the paper's).
    nominal : PendubotParams
        Design model (Table 1).
    record_every : int
        Trajectory decimation for the figures.
    progress : Progress or bool, optional
        A bar over the runs (:func:`pendubot.progress.as_progress`); silent by default.
    """
    from ..control.registry import CONTROLLERS, make_controller
    from ..errors import PendubotError

    names = CONTROLLERS.names("tracking") if controllers is None else tuple(controllers)
    bad = [s for s in scenarios if s not in COMPARISON_SCENARIOS]
    if bad:
        raise PendubotError(f"unknown comparison scenario(s) {', '.join(bad)}; "
                            f"known: {', '.join(COMPARISON_SCENARIOS)}")
    base = Scenario() if base is None else base
    nominal = PendubotParams() if nominal is None else nominal
    results: dict[tuple[str, str], Result] = {}
    errors: dict[str, str] = {}
    with as_progress(progress).bar(len(names) * len(scenarios), "compare") as bar:
        for c in names:
            try:
                design = make_controller(c, Pendubot(nominal), base.reference())
            except PendubotError as exc:
                errors[c] = str(exc)
                bar.update(len(scenarios))
                continue
            for s in scenarios:
                bar.set_postfix_str(f"{c}, {s}")
                params, sc = _plant_and_scenario(s, base, nominal)
                results[s, c] = sc.run(Pendubot(params), design, record_every=record_every)
                bar.update(1)
    return Comparison(tuple(c for c in names if c not in errors), tuple(scenarios), results,
                      errors)
