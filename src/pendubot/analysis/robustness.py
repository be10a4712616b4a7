"""Robustness benchmark for tracking controllers.

The categories of the robustness benchmark of the ``double_pendulum`` project (DFKI
underactuated lab), adapted to tracking: every run is the base scenario with one imperfection
of one category (``CATEGORIES``; levels in the constants below), the controller designed on
the nominal model.  A category's score is its fraction of successful runs
(:class:`~pendubot.analysis.scenario.SuccessCriteria`), the overall score the mean of the
seven (theirs and ``friction``, viscous and Coulomb at each joint, which theirs varies only
inside the model).
What is run and how to read it: ``docs/robustness.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import PendubotError, choice
from ..model import Pendubot, PendubotParams
from ..simulation import Disturbance, Imperfections, TorquePulse
from .scenario import Scenario, SuccessCriteria

__all__ = ["CATEGORIES", "FRICTION", "PROTOCOLS", "REALISTIC_CATEGORIES", "REALISTIC_RATE",
           "REALISTIC_MAX_ERROR", "RobustnessRun", "RobustnessResult", "model_variants",
           "robustness_runs", "realistic_runs", "run_robustness"]

CATEGORIES = ("model", "velocity_noise", "torque_noise", "actuator_lag", "delay", "perturbation",
              "friction")
MODEL_PARAMETERS = ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2")
MODEL_FACTORS = tuple(round(f, 2) for f in np.linspace(0.75, 1.25, 11) if abs(f - 1) > 1e-9)
VELOCITY_NOISE = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 2.0)
TORQUE_NOISE = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 2.0)
LAG = (0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.075, 0.1)
DELAY = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1)
N_PERTURBATION = 10
#: Friction levels, each at one joint alone: viscous ``b_i`` [N m s/rad] and Coulomb ``F_c,i``
#: [N m] (:class:`~pendubot.simulation.Imperfections` ``viscous_friction``,
#: ``coulomb_friction``; the run's parameters ``viscous1`` .. ``coulomb2``).
FRICTION = (0.005, 0.01, 0.02, 0.05, 0.1)
_FRICTION_KINDS = (("viscous", "viscous_friction"), ("coulomb", "coulomb_friction"))
#: The benchmarks :func:`run_robustness` runs: ``"adapted"`` (the categories and levels
#: above, every step a controller sample) and ``"realistic"`` (:func:`realistic_runs`).
PROTOCOLS = ("adapted", "realistic")
#: The realistic protocol's categories: the double_pendulum project's six
#: (:mod:`pendubot.analysis.robustness_swingup`) and ``friction``.
REALISTIC_CATEGORIES = ("model", "velocity_noise", "torque_noise", "responsiveness", "delay",
                        "perturbation", "friction")
#: Its controller rate [Hz] when the scenario sets none (zero-order hold), and its bound on
#: the second-half mean ``|q2 - y_ref|`` [rad] when the criteria are not given.
REALISTIC_RATE = 1000.0
REALISTIC_MAX_ERROR = 0.05


@dataclass(frozen=True)
class RobustnessRun:
    """One run of the benchmark.

    Attributes
    ----------
    category : str
    parameter : str
        What was changed (a parameter name, ``sigma``, ``T``, ``delay``, ``pulses``, or a
        friction term at one joint: ``viscous1``, ``viscous2``, ``coulomb1``, ``coulomb2``).
    level : float
        Its value (factor, [rad/s], [N m], [s], the perturbation index, [N m s/rad] or
        [N m]).
    plant : PendubotParams
    imperfections : dict
    disturbance : Disturbance
    """

    category: str
    parameter: str
    level: float
    plant: PendubotParams
    imperfections: dict
    disturbance: Disturbance

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", float(self.level))


@dataclass(frozen=True, eq=False)
class RobustnessResult:
    """Outcome of :func:`run_robustness` for one controller.

    Attributes
    ----------
    controller : str
    runs : tuple of RobustnessRun
    metrics : tuple of dict
        ``Result.metrics()`` of each run.
    success : ndarray of bool, shape (nruns,)
    scores : dict
        Category -> fraction of successful runs, plus ``"overall"`` (their mean).
    """

    controller: str
    runs: tuple[RobustnessRun, ...]
    metrics: tuple[dict, ...]
    success: np.ndarray
    scores: dict[str, float] = field(default_factory=dict)
    failures: tuple = ()

    def table(self) -> list[dict[str, Any]]:
        """One row per run: category, parameter, level, success and the main metrics."""
        rows = []
        for r, m, ok in zip(self.runs, self.metrics, self.success):
            rows.append({"category": r.category, "parameter": r.parameter, "level": r.level,
                         "success": bool(ok), "status": m["status"],
                         "mean_abs_error_second_half": m["mean_abs_error_second_half"],
                         "max_abs_tau": m["max_abs_tau"], "q1_min": m["q1_min"],
                         "q1_max": m["q1_max"], "diverged_at": m["diverged_at"],
                         "failure": "" if ok else (self.failures[len(rows)] if self.failures
                                                   else "")})
        return rows

    def failure_counts(self) -> dict[str, int]:
        """How many runs failed for each reason (:meth:`SuccessCriteria.failure`)."""
        out: dict[str, int] = {}
        for f in self.failures:
            if f:
                out[f] = out.get(f, 0) + 1
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def model_variants(nominal: PendubotParams, parameters: tuple[str, ...],
                   factors: tuple[float, ...]) -> list[tuple[str, float, PendubotParams]]:
    """``(name, factor, nominal.scaled({name: factor}))`` for each parameter and factor, in
    that order, leaving out the combinations that are not a physical arm (``scaled`` refuses
    them, e.g. ``l1 x 0.75 < lc1``)."""
    out = []
    for name in parameters:
        for f in factors:
            try:
                out.append((name, f, nominal.scaled({name: f})))
            except PendubotError:
                continue
    return out


def _adapted_pulses(rng: np.random.Generator, duration: float) -> tuple[TorquePulse, ...]:
    """Four shoulder pulses of 0.1 s: onsets uniform in 10-90 % of the run, amplitudes
    uniform in +-[0.5, 2] N m (the adapted protocol's ``perturbation``)."""
    starts = np.sort(rng.uniform(0.1 * duration, 0.9 * duration, size=4))
    amps = rng.uniform(0.5, 2.0, size=4) * rng.choice([-1.0, 1.0], size=4)
    return tuple(TorquePulse(float(s), 0.1, float(a)) for s, a in zip(starts, amps))


@dataclass(frozen=True)
class _Protocol:
    """What a protocol varies: its categories, the model factors, per imperfection category
    ``(the run's parameter label, the Imperfections field, levels, runs per level)``, its
    pulses (``pulses(rng, duration)``) and how many perturbation runs."""

    categories: tuple[str, ...]
    model_factors: tuple[float, ...]
    levels: dict
    pulses: Any
    pulse_runs: int


def _protocol_runs(protocol: _Protocol, scenario: Scenario, nominal: PendubotParams, seed: int,
                   categories: tuple[str, ...], base: dict) -> list[RobustnessRun]:
    """The runs of ``categories`` of ``protocol`` (one imperfection of one category each, over
    ``base``), deterministic in ``seed``; a delay is rounded to whole steps."""
    bad = [c for c in categories if c not in protocol.categories]
    if bad:
        raise PendubotError(f"unknown robustness categories {', '.join(bad)}; "
                            f"known: {', '.join(protocol.categories)}")
    dist = scenario.disturbance_object()
    runs: list[RobustnessRun] = []
    for cat in categories:
        if cat == "model":
            runs += [RobustnessRun(cat, name, f, plant, base, dist)
                     for name, f, plant in model_variants(nominal, MODEL_PARAMETERS,
                                                          protocol.model_factors)]
        elif cat in protocol.levels:
            label, field_name, levels, repeats = protocol.levels[cat]
            for v in levels:
                if field_name == "input_delay":
                    v = round(v / scenario.dt) * scenario.dt
                elif field_name == "measurement_delay":
                    v = whole_periods(v, _controller_period(base, scenario.dt))
                runs += [RobustnessRun(cat, label, v, nominal, {**base, field_name: v}, dist)
                         for _ in range(repeats)]
        elif cat == "perturbation":
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))
            for j in range(protocol.pulse_runs):
                pulses = tuple(dist.pulses) + tuple(protocol.pulses(rng, scenario.duration))
                runs.append(RobustnessRun(cat, "pulses", float(j), nominal, base,
                                          Disturbance(pulses)))
        elif cat == "friction":
            for kind, field_name in _FRICTION_KINDS:
                for joint in (1, 2):
                    for f in FRICTION:
                        value = (f, 0.0) if joint == 1 else (0.0, f)
                        runs.append(RobustnessRun(cat, f"{kind}{joint}", f, nominal,
                                                  {**base, field_name: value}, dist))
    return runs


def whole_periods(delay: float, period: float) -> float:
    """``delay`` [s] rounded to a whole number of ``period`` [s], without float dust (to 12
    decimals), as a measurement delay must be (:class:`~pendubot.simulation.Imperfections`)."""
    return round(round(delay / period) * period, 12)


def _controller_period(imperfections: dict, dt: float) -> float:
    """The controller period [s] of the imperfections ``imperfections`` at step ``dt``."""
    return Imperfections(controller_rate=imperfections.get("controller_rate")
                         ).controller_steps(dt) * dt


_ADAPTED = _Protocol(CATEGORIES, MODEL_FACTORS,
                     {"velocity_noise": ("sigma", "velocity_noise", VELOCITY_NOISE, 1),
                      "torque_noise": ("sigma", "torque_noise", TORQUE_NOISE, 1),
                      "actuator_lag": ("T", "actuator_lag", LAG, 1),
                      "delay": ("delay", "input_delay", DELAY, 1)},
                     _adapted_pulses, N_PERTURBATION)


def _realistic() -> _Protocol:
    from . import robustness_swingup as dp  # it imports this module

    return _Protocol(REALISTIC_CATEGORIES, dp.MODEL_FACTORS,
                     {"velocity_noise": ("sigma", "velocity_noise", dp.VELOCITY_NOISE,
                                         dp.SEEDS_PER_LEVEL),
                      "torque_noise": ("sigma", "torque_noise", dp.TORQUE_NOISE,
                                       dp.SEEDS_PER_LEVEL),
                      "responsiveness": ("k", "torque_responsiveness", dp.RESPONSIVENESS, 1),
                      "delay": ("delay", "measurement_delay", dp.DELAY, 1)},
                     dp.perturbation_pulses, dp.PERTURBATION_RUNS)


def robustness_runs(scenario: Scenario, nominal: PendubotParams, seed: int = 0,
                    categories: tuple[str, ...] = CATEGORIES) -> list[RobustnessRun]:
    """The list of runs of the benchmark (``docs/robustness.md``), deterministic in ``seed``."""
    return _protocol_runs(_ADAPTED, scenario, nominal, seed, categories,
                          dict(scenario.imperfections))


def realistic_runs(scenario: Scenario, nominal: PendubotParams, seed: int = 0,
                   categories: tuple[str, ...] = REALISTIC_CATEGORIES) -> list[RobustnessRun]:
    """The runs of the realistic protocol, deterministic in ``seed``.

    The categories and levels of the double_pendulum project's robustness benchmark (the
    shared README; the constants of :mod:`pendubot.analysis.robustness_swingup`): each model
    parameter scaled by 0.75 .. 1.25 in 21 steps, velocity noise sigma 0 .. 0.5 rad/s and
    torque noise sigma 0 .. 1.1 N m in 21 levels of ``SEEDS_PER_LEVEL`` runs, the torque
    responsiveness 0.1 .. 2.0 and the delay of the measurement 0 .. 40 ms in 21 levels
    (``measurement_delay``, rounded to whole controller periods), 50 runs of their random
    pulses (:func:`~pendubot.analysis.robustness_swingup.perturbation_pulses`), plus
    ``friction`` as in the adapted protocol.  The controller is sampled at the scenario's
    ``controller_rate``, :data:`REALISTIC_RATE` when it sets none.
    """
    return _protocol_runs(_realistic(), scenario, nominal, seed, categories,
                          {"controller_rate": REALISTIC_RATE, **scenario.imperfections})


def run_robustness(controller: str, *, scenario: Scenario | None = None,
                   criteria: SuccessCriteria | None = None,
                   nominal: PendubotParams | None = None, seed: int = 0,
                   categories: tuple[str, ...] | None = None,
                   options: dict | None = None, protocol: str = "adapted") -> RobustnessResult:
    """Run the benchmark for the controller registered as ``controller``.

    Parameters
    ----------
    controller : str
        Name in :mod:`pendubot.control.registry`.
    scenario : Scenario
        Base scenario (default: the paper's).
    criteria : SuccessCriteria
        Success test (defaults documented there).
    nominal : PendubotParams
        Design model (Table 1 by default).
    seed : int
        Seed of the noise and of the perturbations.
    options : dict
        Controller options (``make_controller``); with ``soft_start`` the result is named
        ``NAME-soft``.
    protocol : {"adapted", "realistic"}
        Which benchmark (:data:`PROTOCOLS`): its runs (:func:`robustness_runs` or
        :func:`realistic_runs`), its categories when ``categories`` is None, and for
        ``"realistic"`` the default criteria's ``max_error`` :data:`REALISTIC_MAX_ERROR`.
    """
    from ..control.registry import make_controller

    choice("protocol", protocol, PROTOCOLS)
    realistic = protocol == "realistic"
    scenario = Scenario() if scenario is None else scenario
    if criteria is None:
        criteria = SuccessCriteria(max_error=REALISTIC_MAX_ERROR) if realistic else SuccessCriteria()
    nominal = PendubotParams() if nominal is None else nominal
    if categories is None:
        categories = REALISTIC_CATEGORIES if realistic else CATEGORIES
    design = make_controller(controller, Pendubot(nominal), scenario.reference(), **(options or {}))
    runs = (realistic_runs if realistic else robustness_runs)(scenario, nominal, seed, categories)
    seeds = np.random.SeedSequence(seed, spawn_key=(2,)).generate_state(len(runs), np.uint32)
    # the realistic protocol's 678 runs in lockstep packs (grouped by their imperfections):
    # faster, which repays compiling the law's pack loop (measured: docs/design/analysis.md);
    # the adapted protocol's 139 go run by run, through the single run's loop that the
    # paper's runs compile anyway
    metrics = scenario.run_many(design, [r.plant for r in runs], [int(s) for s in seeds],
                                disturbances=[r.disturbance for r in runs],
                                imperfections=[r.imperfections for r in runs],
                                lockstep=True if realistic else None)
    failures = tuple(criteria.failure(m) or "" for m in metrics)
    success = np.array([not f for f in failures], dtype=bool)
    cats = [r.category for r in runs]
    scores = {c: float(np.mean([ok for ok, rc in zip(success, cats) if rc == c]))
              for c in categories}
    scores["overall"] = float(np.mean([scores[c] for c in categories]))
    name = f"{controller}-soft" if (options or {}).get("soft_start") else controller
    return RobustnessResult(name, tuple(runs), tuple(metrics), success, scores, failures)
