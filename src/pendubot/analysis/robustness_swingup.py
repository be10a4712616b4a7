"""The double_pendulum project's robustness benchmark for swing-up, run here.

Source of every level and rule: ``shared/benchmarks/double-pendulum-leaderboard/README.md``,
section "Their robustness benchmark (v2)" (the shared README below).  A swing-up controller,
designed on the task's nominal plant, runs the task (:class:`SwingUpTask`: from rest hanging
down, 10 s, the torque limit in the loop) once per run of six categories (:data:`CATEGORIES`);
a run succeeds when it did not diverge and its final state is within
:data:`SUCCESS_TOLERANCE` of the upright (:func:`final_state_failure`).  The runs of one level
of a category are its seeds; a level passes when more than half of them succeed
(:func:`level_passes`; a level of one run passes when it succeeds), a category's score is its
fraction of passing levels, and the score is the mean over the categories.  The categories
(``model``, ``velocity_noise``, ``torque_noise``, ``responsiveness``, ``delay``,
``perturbation``), their levels and how each is realised in this simulator, with what differs
from theirs: ``docs/robustness.md`` ("Swing-up: their protocol"); the levels are the constants
below, the pulses :func:`perturbation_pulses`.

Every run is one call of :meth:`pendubot.analysis.scenario.Scenario.run_many` (one
:func:`pendubot.simulate_batch`, all cores); randomness comes only from ``seed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import PendubotError, choice, integer, show
from ..model import Pendubot, PendubotParams, upright_angle_errors
from ..simulation import Disturbance, TorquePulse
from .robustness import MODEL_PARAMETERS, RobustnessRun, model_variants, whole_periods
from .scenario import Scenario

__all__ = ["CATEGORIES", "TASKS", "SUCCESS_TOLERANCE", "SwingUpTask", "SwingUpProtocol",
           "SwingUpRobustnessResult", "swingup_task", "swingup_runs", "perturbation_pulses",
           "final_state_failure", "level_passes", "category_scores", "run_swingup_robustness"]

#: The six categories of the shared README, in its order.
CATEGORIES = ("model", "velocity_noise", "torque_noise", "responsiveness", "delay",
              "perturbation")
#: 21 levels each (shared README): factors, [rad/s], [N m], k, [s].
MODEL_FACTORS = tuple(round(float(f), 6) for f in np.linspace(0.75, 1.25, 21))
VELOCITY_NOISE = tuple(round(float(s), 6) for s in np.linspace(0.0, 0.5, 21))
TORQUE_NOISE = tuple(round(float(s), 6) for s in np.linspace(0.0, 1.1, 21))
RESPONSIVENESS = tuple(round(float(k), 6) for k in np.linspace(0.1, 2.0, 21))
DELAY = tuple(round(float(d), 6) for d in np.linspace(0.0, 0.04, 21))
#: Seeds per noise level, and runs with random pulses (shared README).
SEEDS_PER_LEVEL = 10
PERTURBATION_RUNS = 50
#: Their ``get_random_gauss_perturbation_array`` defaults: pulses per joint, least time
#: between pulse centres [s], sigma range [s], amplitude range [N m].
PULSES_PER_JOINT = 3
PULSE_MIN_GAP = 1.0
PULSE_SIGMA = (0.01, 0.05)
PULSE_AMPLITUDE = (0.1, 1.0)
#: Success: ``|q1 - pi/2|, |q2|`` (modulo 2 pi), ``|dq1|, |dq2|`` at the end below these
#: [rad, rad, rad/s, rad/s] (shared README).
SUCCESS_TOLERANCE = (0.35, 0.35, 1.0, 1.0)
#: Named tasks (:func:`swingup_task`).
TASKS = ("leaderboard-v2", "leaderboard-v1", "table1")


@dataclass(frozen=True)
class SwingUpTask:
    """The run every benchmark run varies: a plant, an integrator and a torque limit, from
    rest hanging down (ours ``q1 = -pi/2``).

    Attributes
    ----------
    name : str
    params : PendubotParams
        The nominal plant (and the design model).
    method : str
        ``"rk4"`` or ``"euler"``.
    dt, duration : float
        Step and length [s].
    torque_limit : float
        Shoulder torque saturation in the loop [N m].
    """

    name: str
    params: PendubotParams
    method: str
    dt: float
    duration: float
    torque_limit: float

    def scenario(self) -> Scenario:
        """The task as a :class:`Scenario` (``y_ref = 0``: amplitude 0)."""
        return Scenario(duration=self.duration, dt=self.dt, method=self.method, x0="hanging",
                        amplitude=0.0, imperfections={"torque_limit": self.torque_limit})

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {"name": self.name, "params": self.params.to_dict(), "method": self.method,
                "dt": self.dt, "duration": self.duration, "torque_limit": self.torque_limit,
                "x0": "hanging"}


def swingup_task(name: str) -> SwingUpTask:
    """The task ``name`` of :data:`TASKS`.

    ``leaderboard-v2`` / ``leaderboard-v1``: their plant and task
    (:func:`pendubot.analysis.leaderboard.run_task`: RK4, dt 0.002 s, 10 s, 6 N m);
    ``table1``: Table 1 (:class:`PendubotParams`), the swing-up experiment from hanging (Euler,
    dt 5e-5 s, 10 s, 5 N m).
    """
    from . import leaderboard as lb

    choice("task", name, TASKS)
    if name == "table1":
        return SwingUpTask(name, PendubotParams(), "euler", 5e-5, 10.0, 5.0)
    version = name.rsplit("-", 1)[1]
    return SwingUpTask(name, lb.leaderboard_params(version), lb.TASK_METHOD, lb.TASK_DT,
                       lb.TASK_DURATION, lb.TASK_TORQUE_LIMIT)


@dataclass(frozen=True)
class SwingUpProtocol:
    """The levels of the benchmark; the defaults are the shared README's (module docstring).
    Smaller protocols (fewer levels, seeds or runs) are for quick checks.

    Attributes
    ----------
    categories : tuple of str
        Categories to run (a subset of :data:`CATEGORIES`); the score is their mean.
    model_parameters : tuple of str
    model_factors, velocity_noise, torque_noise, responsiveness, delay : tuple of float
        Levels: factors, sigma [rad/s], sigma [N m], ``k``, delay [s].
    seeds_per_level : int
        Runs per noise level.
    perturbation_runs : int
    """

    categories: tuple[str, ...] = CATEGORIES
    model_parameters: tuple[str, ...] = MODEL_PARAMETERS
    model_factors: tuple[float, ...] = MODEL_FACTORS
    velocity_noise: tuple[float, ...] = VELOCITY_NOISE
    torque_noise: tuple[float, ...] = TORQUE_NOISE
    responsiveness: tuple[float, ...] = RESPONSIVENESS
    delay: tuple[float, ...] = DELAY
    seeds_per_level: int = SEEDS_PER_LEVEL
    perturbation_runs: int = PERTURBATION_RUNS

    def __post_init__(self) -> None:
        cats = tuple(self.categories)
        bad = [show(c) for c in cats if c not in CATEGORIES]
        if bad or not cats or len(set(cats)) != len(cats):
            raise PendubotError(f"categories must be distinct names of {', '.join(CATEGORIES)}, "
                                f"got {', '.join(bad) or show(self.categories)}")
        object.__setattr__(self, "categories", cats)
        for name in ("model_factors", "velocity_noise", "torque_noise", "responsiveness",
                     "delay"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        object.__setattr__(self, "model_parameters", tuple(self.model_parameters))
        object.__setattr__(self, "seeds_per_level",
                           integer("seeds_per_level", self.seeds_per_level, minimum=1))
        object.__setattr__(self, "perturbation_runs",
                           integer("perturbation_runs", self.perturbation_runs, minimum=1))

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {name: (list(v) if isinstance(v, tuple) else v)
                for name, v in self.__dict__.items()}


def perturbation_pulses(rng: np.random.Generator, duration: float) -> tuple[TorquePulse, ...]:
    """The shoulder pulses of one perturbation run.

    Their rule (``get_random_gauss_perturbation_array`` with its defaults): ``2 x 3`` pulse
    centres ``mu``, the first at ``1 s + U wiggle``, each next ``1 s + U wiggle`` later, with
    ``wiggle = (duration - 7 s) / 6``, shuffled between the joints; widths sigma ~ U(0.01,
    0.05) s; amplitudes of random sign and size U(0.1, 1.0) N m.  Ours are rectangular
    (:class:`TorquePulse`) with the Gaussian's impulse, ``duration = sigma sqrt(2 pi)``
    centred on ``mu``, added after the torque limit (as theirs); only joint 1's three are
    applied (this simulator disturbs the shoulder only; their joint-2 pulses are dropped).

    Parameters
    ----------
    rng : numpy.random.Generator
    duration : float
        Length of the run [s] (> 7 s).

    Returns
    -------
    tuple of TorquePulse
        Three pulses, ordered by onset.
    """
    n = 2 * PULSES_PER_JOINT
    wiggle = (duration - (n + 1) * PULSE_MIN_GAP) / n
    if wiggle < 0:
        raise PendubotError(f"perturbation pulses need a run of at least "
                            f"{(n + 1) * PULSE_MIN_GAP:g} s, got {duration:g} s")
    mu = np.cumsum(PULSE_MIN_GAP + rng.random(n) * wiggle)
    rng.shuffle(mu)
    mu = np.sort(mu[:PULSES_PER_JOINT])
    lo, hi = PULSE_SIGMA
    sigma = lo + rng.random(PULSES_PER_JOINT) * (hi - lo)
    lo, hi = PULSE_AMPLITUDE
    amp = rng.choice([-1.0, 1.0], size=PULSES_PER_JOINT) * rng.uniform(lo, hi, PULSES_PER_JOINT)
    width = sigma * math.sqrt(2.0 * math.pi)
    return tuple(TorquePulse(float(m - w / 2), float(w), float(a))
                 for m, w, a in zip(mu, width, amp))


def swingup_runs(task: SwingUpTask, protocol: SwingUpProtocol | None = None,
                 seed: int = 0) -> list[RobustnessRun]:
    """The runs of the benchmark, category by category in ``protocol.categories`` order,
    each level's seeds one after another; deterministic in ``seed`` (the pulses)."""
    protocol = SwingUpProtocol() if protocol is None else protocol
    nominal, none = task.params, Disturbance.none()
    runs: list[RobustnessRun] = []
    for cat in protocol.categories:
        if cat == "model":
            runs += [RobustnessRun(cat, name, f, plant, {}, none)
                     for name, f, plant in model_variants(nominal, protocol.model_parameters,
                                                          protocol.model_factors)]
        elif cat in ("velocity_noise", "torque_noise"):
            levels = getattr(protocol, cat)
            runs += [RobustnessRun(cat, "sigma", s, nominal, {cat: s}, none)
                     for s in levels for _ in range(protocol.seeds_per_level)]
        elif cat == "responsiveness":
            runs += [RobustnessRun(cat, "k", k, nominal, {"torque_responsiveness": k}, none)
                     for k in protocol.responsiveness]
        elif cat == "delay":
            for d in protocol.delay:
                d = whole_periods(d, task.dt)  # whole steps, the controller's period here
                runs.append(RobustnessRun(cat, "delay", d, nominal, {"measurement_delay": d},
                                          none))
        elif cat == "perturbation":
            for j in range(protocol.perturbation_runs):
                rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, j)))
                runs.append(RobustnessRun(cat, "pulses", j, nominal, {},
                                          Disturbance(perturbation_pulses(rng, task.duration))))
    return runs


def final_state_failure(state: Sequence[float] | None, status: str = "ok") -> str | None:
    """Why a run fails the success rule, or None if it succeeds.

    Parameters
    ----------
    state : array_like, shape (4,), or None
        The final state ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s] (None: none reached).
    status : str
        The run's status (``"ok"`` or ``"diverged"``).

    Returns
    -------
    str or None
        ``"diverged"``, ``"not upright at the end"`` (some ``|error|`` not below
        :data:`SUCCESS_TOLERANCE`, the angles taken modulo 2 pi by
        :func:`pendubot.model.upright_angle_errors`), or None.
    """
    if status != "ok" or state is None:
        return "diverged"
    x = np.asarray(state, dtype=float)
    e1, e2 = upright_angle_errors(x[0], x[1])
    err = np.abs([e1, e2, x[2], x[3]])
    return None if bool(np.all(err < SUCCESS_TOLERANCE)) else "not upright at the end"


def level_passes(successes: Sequence[bool]) -> bool:
    """The majority rule: a level passes when more than half of its runs succeed (more than 5
    of 10 seeds; one run: when it succeeds)."""
    ok = np.asarray(successes, dtype=bool)
    if ok.size == 0:
        raise PendubotError("a level needs at least one run")
    return 2 * int(np.count_nonzero(ok)) > ok.size


def _levels(runs: Sequence[RobustnessRun]) -> dict[tuple[str, str, float], list[int]]:
    """Run indices per level ``(category, parameter, level)``, in order of appearance."""
    out: dict[tuple[str, str, float], list[int]] = {}
    for i, r in enumerate(runs):
        out.setdefault((r.category, r.parameter, r.level), []).append(i)
    return out


def category_scores(runs: Sequence[RobustnessRun], success: Sequence[bool],
                    categories: Sequence[str]) -> dict[str, float]:
    """Per category the fraction of its levels that pass (:func:`level_passes`), and
    ``"overall"``, their mean."""
    ok = np.asarray(success, dtype=bool)
    passed: dict[str, list[bool]] = {c: [] for c in categories}
    for (cat, _, _), idx in _levels(runs).items():
        passed[cat].append(level_passes(ok[idx]))
    empty = [c for c, v in passed.items() if not v]
    if empty:
        raise PendubotError(f"no runs in categories {', '.join(empty)}")
    scores = {c: float(np.mean(v)) for c, v in passed.items()}
    scores["overall"] = float(np.mean([scores[c] for c in categories]))
    return scores


@dataclass(frozen=True, eq=False)
class SwingUpRobustnessResult:
    """Outcome of :func:`run_swingup_robustness` for one controller on one task.

    Attributes
    ----------
    controller : str
    options : dict
        Its options (``make_controller``).
    task : SwingUpTask
    protocol : SwingUpProtocol
    runs : tuple of RobustnessRun, length nruns
    metrics : tuple of dict
        Each run's metrics (``Result.metrics()``) with ``"final_state"``.
    success : ndarray of bool, shape (nruns,)
    failures : tuple of str
        Per run ``""`` or the reason of :func:`final_state_failure`.
    scores : dict
        Category -> fraction of passing levels, and ``"overall"``.
    seed : int
    """

    controller: str
    options: dict
    task: SwingUpTask
    protocol: SwingUpProtocol
    runs: tuple[RobustnessRun, ...]
    metrics: tuple[dict, ...]
    success: np.ndarray
    failures: tuple[str, ...]
    scores: dict[str, float] = field(default_factory=dict)
    seed: int = 0

    @property
    def label(self) -> str:
        """``controller (task)``, with the options if any."""
        opts = ", ".join(f"{k}={v}" for k, v in self.options.items())
        return f"{self.controller}{' ' + opts if opts else ''} ({self.task.name})"

    def table(self) -> list[dict[str, Any]]:
        """One row per run: category, parameter, level, replica (the seed's index within its
        level), success, status, the final errors about the upright and the reason of a
        failure."""
        rows, seen = [], {}
        for r, m, ok, why in zip(self.runs, self.metrics, self.success, self.failures):
            key = (r.category, r.parameter, r.level)
            seen[key] = seen.get(key, -1) + 1
            x = m["final_state"]
            e = ([math.nan] * 4 if x is None else
                 [float(v) for v in (*upright_angle_errors(x[0], x[1]), x[2], x[3])])
            rows.append({"category": r.category, "parameter": r.parameter, "level": r.level,
                         "replica": seen[key], "success": bool(ok), "status": m["status"],
                         "e_q1": e[0], "e_q2": e[1], "dq1": e[2], "dq2": e[3],
                         "max_abs_tau": m["max_abs_tau"], "diverged_at": m["diverged_at"],
                         "failure": why})
        return rows

    def levels(self) -> list[dict[str, Any]]:
        """One row per level: category, parameter, level, runs, successes, passed."""
        return [{"category": c, "parameter": p, "level": lv, "runs": len(idx),
                 "successes": int(np.count_nonzero(self.success[idx])),
                 "passed": level_passes(self.success[idx])}
                for (c, p, lv), idx in _levels(self.runs).items()]

    def to_dict(self) -> dict[str, Any]:
        """Scores and settings (JSON-friendly)."""
        return {"controller": self.controller, "options": dict(self.options),
                "task": self.task.to_dict(), "protocol": self.protocol.to_dict(),
                "seed": self.seed, "runs": len(self.runs), "scores": dict(self.scores),
                "levels_passed": {c: [int(sum(r["passed"] for r in self.levels()
                                             if r["category"] == c)),
                                      sum(1 for r in self.levels() if r["category"] == c)]
                                  for c in self.protocol.categories}}


def _check_swingup(controller: str) -> None:
    from ..control import CONTROLLERS

    spec = CONTROLLERS.get(controller) if isinstance(controller, str) else None
    if spec is not None and spec.task != "swingup":
        raise PendubotError(f"{controller} is a {spec.task} controller; the swing-up benchmark "
                            f"runs swing-up controllers ({', '.join(CONTROLLERS.names('swingup'))})")


def run_swingup_robustness(controller: str = "swingup",
                           task: str | SwingUpTask = "leaderboard-v2", *,
                           options: dict | None = None,
                           protocol: SwingUpProtocol | None = None,
                           seed: int = 0) -> SwingUpRobustnessResult:
    """Run the benchmark for one swing-up controller on one task.

    Parameters
    ----------
    controller : str
        A swing-up controller's name (``CONTROLLERS.names("swingup")``) or
        ``path/to/file.py:NAME``.
    task : str or SwingUpTask
        A name of :data:`TASKS` or a task.
    options : dict, optional
        Keyword options of ``make_controller`` (e.g. ``{"swingup": "trajopt"}``); the design
        uses the task's nominal plant and ``y_ref = 0``, and the controller's own defaults
        otherwise (the supervisor's ``u_max`` is 5 N m, also on the 6 N m leaderboard task).
    protocol : SwingUpProtocol, optional
        Levels (default: the shared README's).
    seed : int
        Seed of the pulses and of every run's noise.

    Returns
    -------
    SwingUpRobustnessResult

    Raises
    ------
    PendubotError
        A tracking controller, an unknown task or controller, a bad option.
    """
    from ..control import make_controller

    _check_swingup(controller)
    task = swingup_task(task) if isinstance(task, str) else task
    protocol = SwingUpProtocol() if protocol is None else protocol
    options = dict(options or {})
    scenario = task.scenario()
    design = make_controller(controller, Pendubot(task.params), scenario.reference(), **options)
    runs = swingup_runs(task, protocol, seed)
    seeds = np.random.SeedSequence(seed, spawn_key=(2,)).generate_state(len(runs), np.uint32)
    metrics = scenario.run_many(design, [r.plant for r in runs], [int(s) for s in seeds],
                                disturbances=[r.disturbance for r in runs],
                                imperfections=[r.imperfections for r in runs],
                                final_state=True)
    failures = tuple(final_state_failure(m["final_state"], m["status"]) or "" for m in metrics)
    success = np.array([not f for f in failures], dtype=bool)
    scores = category_scores(runs, success, protocol.categories)
    return SwingUpRobustnessResult(controller, options, task, protocol, tuple(runs),
                                   tuple(metrics), success, failures, scores, seed)
