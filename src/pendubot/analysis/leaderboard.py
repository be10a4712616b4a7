r"""The double_pendulum (DFKI) pendubot simulation leaderboards: their task, metrics and scores.

Source of every definition here: ``shared/benchmarks/double-pendulum-leaderboard/README.md``
(the plant, the task, the metrics, the v1 and v2 scores and published values), which restates
the double_pendulum project (BSD-3, github.com/dfki-ric-underactuated-lab/double_pendulum,
``src/python/double_pendulum/analysis/leaderboard.py``: ``leaderboard_scores`` and the
``get_*`` criteria).

The arrays of the metric functions are in *their* convention: ``T`` (N,) [s], ``X`` (N, 4)
``[q1, q2, dq1, dq2]`` with ``q1 = 0`` hanging down (``q1 = ours + pi/2``, ``q2`` and the
velocities as ours), ``U`` (N,) or (N, 2) the torques ``[tau1, tau2]`` [N m] (shoulder, elbow;
a 1-D ``U`` is the shoulder's, ``tau2 = 0``).  Row ``k`` is ``t_k``, ``x_k`` and the torque
``u_k`` applied over ``[t_k, t_{k+1})``; sums with ``dt`` run over rows ``0 .. N-2`` with
``dt_k = T[k+1] - T[k]``.
"""

from __future__ import annotations

import contextlib
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..errors import PendubotError
from ..io import write_csv
from .metrics import result_step_rows

__all__ = [
    "VERSIONS", "CSV_COLUMNS", "ANGLE_OFFSET", "TASK_DT", "TASK_DURATION", "TASK_TORQUE_LIMIT",
    "TASK_METHOD", "HANGING", "UP_HEIGHT_FRACTION", "FINISHED_FRACTION", "V1_WEIGHTS",
    "V2_WEIGHTS", "SCORE_FIELDS",
    "to_their_state", "from_their_state", "end_effector_height", "is_up", "swingup_time",
    "energy", "max_tau", "integrated_torque", "torque_cost", "torque_smoothness",
    "velocity_cost", "score_v1", "score_v2", "LeaderboardScore", "score_trajectory",
    "read_trajectory", "write_trajectory", "score_file", "leaderboard_params",
    "leaderboard_plant", "trajectory_from_result", "LeaderboardRun", "run_task",
    "trajectory_cost", "TRAJECTORY_DURATIONS", "trajectory_options", "best_trajectory_run",
    "swingup_run", "shipped_trajectory", "swingup_variants", "TRAJECTORY_MARGINS",
]

#: The two leaderboards (plant and score formula).
VERSIONS: tuple[str, ...] = ("v1", "v2")
#: Header of their trajectory files.
CSV_COLUMNS: tuple[str, ...] = ("time", "pos_meas1", "pos_meas2", "vel_meas1", "vel_meas2",
                                "tau_con1", "tau_con2")
#: Their shoulder angle minus ours [rad] (their ``q1 = 0`` hangs down, ours is horizontal).
ANGLE_OFFSET = math.pi / 2
#: The task (README, "The task"): RK4 with the torque held, dt, 10 s, torque clipped at 6 N m.
TASK_DT = 0.002  # [s]
TASK_DURATION = 10.0  # [s]
TASK_TORQUE_LIMIT = 6.0  # [N m]
TASK_METHOD = "rk4"
#: Start of the task, at rest hanging down, in our angles [rad, rad, rad/s, rad/s].
HANGING = (-math.pi / 2, 0.0, 0.0, 0.0)
#: "Up": the end effector above this fraction of ``l1 + l2``.
UP_HEIGHT_FRACTION = 0.9
#: A trajectory ending before this fraction of the task's duration never swung up.
FINISHED_FRACTION = 0.99

#: v1 score: criterion -> (weight w_i, normalisation n_i) (README, "The scores").
V1_WEIGHTS: Mapping[str, tuple[float, float]] = MappingProxyType({
    "swingup_time": (0.2, 10.0), "max_tau": (0.1, 6.0), "energy": (0.1, 100.0),
    "integ_tau": (0.1, 60.0), "tau_cost": (0.1, 360.0), "tau_smoothness": (0.2, 12.0),
    "velocity_cost": (0.2, 1000.0),
})
#: v2 score: criterion -> (weight w_i, normalisation n_i); max and integrated torque not counted.
V2_WEIGHTS: Mapping[str, tuple[float, float]] = MappingProxyType({
    "swingup_time": (1.0, 20.0), "energy": (1.0, 60.0), "tau_cost": (1.0, 20.0),
    "tau_smoothness": (1.0, 0.1), "velocity_cost": (1.0, 400.0),
})
#: Fields of :class:`LeaderboardScore`, in order (the CLI's JSON keys).
SCORE_FIELDS: tuple[str, ...] = ("success", "swingup_time", "energy", "max_tau", "integ_tau",
                                 "tau_cost", "tau_smoothness", "velocity_cost", "score")


# -- validation ---------------------------------------------------------------------------------

def _finite(name: str, arr: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise PendubotError(f"{name} must be finite; row {int(bad[0])} holds "
                            f"{arr[tuple(bad)]!r}")
    return arr


def _array(name: str, values) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise PendubotError(f"{name} must be an array of numbers") from None


def _times(T) -> np.ndarray:
    t = _array("T", T)
    if t.ndim != 1 or t.size < 2:
        raise PendubotError(f"T must have shape (N,) with N >= 2 rows, got shape {t.shape}")
    _finite("T", t)
    if np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0))
        raise PendubotError(f"T must increase; row {k + 1} has t = {t[k + 1]!r} after "
                            f"{t[k]!r}")
    return t


def _states(X, n: int | None = None) -> np.ndarray:
    x = _array("X", X)
    if x.ndim != 2 or x.shape[1] != 4 or (n is not None and x.shape[0] != n):
        want = f"({n}, 4)" if n is not None else "(N, 4)"
        raise PendubotError(f"X must have shape {want} (q1, q2, dq1, dq2 per row), got "
                            f"{x.shape}")
    return _finite("X", x)


def _torques(U, n: int | None = None) -> np.ndarray:
    """``U`` as shape (N, 2); a 1-D ``U`` is the shoulder torque with ``tau2 = 0``."""
    u = _array("U", U)
    if u.ndim == 1:
        u = np.column_stack([u, np.zeros_like(u)])
    if u.ndim != 2 or u.shape[1] != 2 or (n is not None and u.shape[0] != n):
        want = f"({n},) or ({n}, 2)" if n is not None else "(N,) or (N, 2)"
        raise PendubotError(f"U must have shape {want} (tau1[, tau2] per row), got "
                            f"{np.shape(U)}")
    return _finite("U", u)


def _version(version: str) -> str:
    if version not in VERSIONS:
        raise PendubotError(f"unknown leaderboard version {version!r}; use one of "
                            f"{', '.join(VERSIONS)}")
    return version


# -- angles and the end effector ----------------------------------------------------------------

def to_their_state(x) -> np.ndarray:
    """Our states ``(..., 4)`` in their convention: ``q1 + pi/2`` (README, "The task").

    Parameters
    ----------
    x : array_like, shape (..., 4)
        ``[q1, q2, dq1, dq2]``, ``q1`` from the horizontal [rad, rad, rad/s, rad/s].

    Returns
    -------
    ndarray, shape (..., 4)
        The same states with ``q1 = 0`` hanging down.
    """
    out = np.array(x, dtype=np.float64)
    out[..., 0] += ANGLE_OFFSET
    return out


def from_their_state(X) -> np.ndarray:
    """Inverse of :func:`to_their_state`: ``q1 - pi/2``, shape (..., 4)."""
    out = np.array(X, dtype=np.float64)
    out[..., 0] -= ANGLE_OFFSET
    return out


def end_effector_height(X, l1: float, l2: float) -> np.ndarray:
    """Height of the end effector above the shoulder, ``-l1 cos q1 - l2 cos(q1 + q2)`` [m].

    README, "The metrics" (their angles; in ours ``l1 sin q1 + l2 sin(q1 + q2)``).

    Parameters
    ----------
    X : array_like, shape (N, 4)
        States in their convention.
    l1, l2 : float
        Link lengths [m].

    Returns
    -------
    ndarray, shape (N,)
    """
    x = _states(X)
    return -l1 * np.cos(x[:, 0]) - l2 * np.cos(x[:, 0] + x[:, 1])


def is_up(X, l1: float, l2: float) -> np.ndarray:
    """Rows whose end effector is higher than ``0.9 (l1 + l2)``, shape (N,) bool (README)."""
    return end_effector_height(X, l1, l2) > UP_HEIGHT_FRACTION * (l1 + l2)


# -- the metrics (README, "The metrics"; double_pendulum's get_* functions) ----------------------

def swingup_time(T, X, l1: float, l2: float, *, t_final: float = TASK_DURATION) -> float:
    """Swing-up time [s]: the start of the final unbroken run of "up" rows.

    README, "The metrics" (double_pendulum ``get_swingup_time``, method "height",
    ``has_to_stay``): walking back from the second-to-last row, the time of the first row of
    the final unbroken run of rows that are up (:func:`is_up`); ``T[-1]`` if the second-to-last
    row is not up (the last row does not count); infinite if ``T[-1] < 0.99 t_final`` (a
    trajectory that stopped early).  double_pendulum's loop stops at row 1, so it gives
    ``T[1]`` where this gives ``T[0]`` if every row before the last is up (never from the
    hanging start of the task).

    Parameters
    ----------
    T : array_like, shape (N,)
        Row times [s], increasing, N >= 2.
    X : array_like, shape (N, 4)
        States in their convention.
    l1, l2 : float
        Link lengths [m].
    t_final : float
        Duration of the task [s] (10 s).

    Returns
    -------
    float
    """
    t = _times(T)
    up = is_up(_states(X, t.size), l1, l2)
    if t[-1] < FINISHED_FRACTION * t_final:
        return math.inf
    i = t.size - 2
    if not up[i]:
        return float(t[-1])
    while i > 0 and up[i - 1]:
        i -= 1
    return float(t[i])


def energy(X, U) -> float:
    """Mechanical work put in, ``sum_k |q_j[k+1] - q_j[k]| |u_j[k]|`` over joints ``j`` [J].

    README, "The metrics" (double_pendulum ``get_energy``); ``k = 0 .. N-2``.

    Parameters
    ----------
    X : array_like, shape (N, 4)
    U : array_like, shape (N,) or (N, 2)
        Torques [N m].
    """
    x = _states(X)
    u = _torques(U, x.shape[0])
    return float(np.sum(np.abs(np.diff(x[:, :2], axis=0)) * np.abs(u[:-1])))


def max_tau(U) -> float:
    """``max |u|`` over rows and joints [N m] (README; double_pendulum ``get_max_tau``)."""
    u = _torques(U)
    return float(np.max(np.abs(u))) if u.size else 0.0


def integrated_torque(T, U) -> float:
    """``sum_k (|u1[k]| + |u2[k]|) dt_k`` [N m s], ``k = 0 .. N-2`` (README; double_pendulum
    ``get_integrated_torque``).

    Parameters
    ----------
    T : array_like, shape (N,)
    U : array_like, shape (N,) or (N, 2)
    """
    t = _times(T)
    u = _torques(U, t.size)
    return float(np.sum(np.abs(u[:-1]).sum(axis=1) * np.diff(t)))


def torque_cost(T, U) -> float:
    """``sum_k (u1[k]^2 + u2[k]^2) dt_k`` [N^2 m^2 s], ``k = 0 .. N-2`` (README; double_pendulum
    ``get_torque_cost`` with ``R = I``).

    Parameters
    ----------
    T : array_like, shape (N,)
    U : array_like, shape (N,) or (N, 2)
    """
    t = _times(T)
    u = _torques(U, t.size)
    return float(np.sum((u[:-1] ** 2).sum(axis=1) * np.diff(t)))


def torque_smoothness(U) -> float:
    """Sum over joints of the standard deviation (``ddof = 0``) of ``u[k+1] - u[k]`` [N m].

    README, "The metrics" (double_pendulum ``get_tau_smoothness``; the elbow's term is zero on
    the pendubot).

    Parameters
    ----------
    U : array_like, shape (N,) or (N, 2), N >= 2
    """
    u = _torques(U)
    if u.shape[0] < 2:
        raise PendubotError(f"U needs at least 2 rows for its differences, got {u.shape[0]}")
    return float(np.sum(np.std(np.diff(u, axis=0), axis=0)))


def velocity_cost(T, X) -> float:
    """``sum_k (dq1[k]^2 + dq2[k]^2) dt_k`` [rad^2/s], ``k = 0 .. N-2`` (README; double_pendulum
    ``get_velocity_cost`` with ``Q = I``).

    Parameters
    ----------
    T : array_like, shape (N,)
    X : array_like, shape (N, 4)
    """
    t = _times(T)
    x = _states(X, t.size)
    return float(np.sum((x[:-1, 2:] ** 2).sum(axis=1) * np.diff(t)))


# -- the scores (README, "The scores"; double_pendulum leaderboard_scores) -----------------------

def score_v1(*, success: bool, swingup_time: float, max_tau: float, energy: float,
             integ_tau: float, tau_cost: float, tau_smoothness: float,
             velocity_cost: float) -> float:
    """v1 score ``success (1 - sum_i w_i c_i / n_i)`` with :data:`V1_WEIGHTS`.

    README, "The scores" (double_pendulum ``leaderboard_scores``, ``score_version="v1"``, with
    the weights and normalisations of the v1 pendubot leaderboard).  Zero without success
    (also for an infinite swing-up time).
    """
    if not success:
        return 0.0
    c = dict(swingup_time=swingup_time, max_tau=max_tau, energy=energy, integ_tau=integ_tau,
             tau_cost=tau_cost, tau_smoothness=tau_smoothness, velocity_cost=velocity_cost)
    return 1.0 - sum(w * c[k] / n for k, (w, n) in V1_WEIGHTS.items())


def score_v2(*, success: bool, swingup_time: float, energy: float, tau_cost: float,
             tau_smoothness: float, velocity_cost: float, **_ignored: float) -> float:
    """v2 score ``success (1 - (1/5) sum_i tanh(pi w_i c_i / n_i))`` with :data:`V2_WEIGHTS`.

    README, "The scores" (double_pendulum ``leaderboard_scores``, ``score_version="v2"``: the
    mean over the criteria of nonzero weight, five here).  ``max_tau`` and ``integ_tau`` may be
    passed and do not count.  Zero without success.
    """
    if not success:
        return 0.0
    c = dict(swingup_time=swingup_time, energy=energy, tau_cost=tau_cost,
             tau_smoothness=tau_smoothness, velocity_cost=velocity_cost)
    return 1.0 - sum(math.tanh(math.pi * w * c[k] / n)
                     for k, (w, n) in V2_WEIGHTS.items()) / len(V2_WEIGHTS)


_SCORES = {"v1": score_v1, "v2": score_v2}


#: Durations [s] a leaderboard trajectory design tries (:func:`trajectory_options`): from
#: below the best published swing-up times (1.15 s and 1.43 s, README "Published entries")
#: to 2.2 s, which leaves room for a swing back first.
TRAJECTORY_DURATIONS: tuple[float, ...] = (1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2)


def trajectory_options(version: str, duration: float) -> dict:
    """The options of a trajectory swing-up design
    (:meth:`pendubot.control.SwingUpSupervisor.design` with ``swingup="trajopt"``) for the
    ``version`` task: its torque limit, its score as the cost (:func:`trajectory_cost`), one
    ``duration`` [s], 61 knots, both first guesses (a direct swing and one with a swing
    back first: a local solver finds different swing-ups from them)."""
    version = _version(version)
    return {"swingup": "trajopt", "u_max": TASK_TORQUE_LIMIT,
            "cost": trajectory_cost(version), "cost_name": f"leaderboard-{version}",
            "durations": (float(duration),), "knots": 61, "guesses": ("direct", "backswing")}


def swingup_variants() -> tuple[tuple[str, dict], ...]:
    """Every swing-up law of the supervisor, with the options that choose it:
    ``SwingUpSupervisor.SWINGUPS`` when the design lists them, else the energy law alone
    (the design's default)."""
    from ..control import SwingUpSupervisor

    names = getattr(SwingUpSupervisor, "SWINGUPS", None)
    if names is None:
        return (("energy", {}),)
    return tuple((str(n), {"swingup": n}) for n in names)


def swingup_run(version: str, controller: str = "swingup", swingup: str | None = None, *,
                progress=None):
    """``controller`` designed on the ``version`` plant (reference ``y_ref = 0``) and run in
    its task: what ``pendubot leaderboard --controller NAME [--swingup LAW]`` runs.  With
    ``swingup="trajopt"`` the trajectory is designed for this task
    (:func:`best_trajectory_run`); otherwise the controller keeps its defaults.

    Returns
    -------
    (design, LeaderboardRun)
    """
    from ..control import make_controller
    from ..reference import Exosystem

    if swingup == "trajopt":
        if controller != "swingup":
            raise PendubotError(f"a trajectory swing-up is a law of the swingup controller, "
                                f"not of {controller}")
        with shipped_trajectory(version) as shipped:
            if shipped is None:
                return best_trajectory_run(version, progress=progress)[:2]
            from ..control import SwingUpSupervisor

            design = SwingUpSupervisor.design(
                leaderboard_plant(version), Exosystem.sine(amplitude=0.0), swingup="trajopt",
                u_max=TASK_TORQUE_LIMIT, **shipped)
        return design, run_task(design, version)
    options = {} if swingup is None else {"swingup": swingup}
    design = make_controller(controller, leaderboard_plant(version),
                             Exosystem.sine(amplitude=0.0), **options)
    return design, run_task(design, version)


@contextlib.contextmanager
def shipped_trajectory(version: str):
    """The design shipped for the ``version`` task: ``{"trajectory": path, "margin": m}``
    (the options of :meth:`pendubot.control.SwingUpSupervisor.design` that
    :func:`best_trajectory_run` chose; ``pendubot/analysis/data/leaderboard_trajectory_
    {version}.npz`` and ``..._{version}.json``, written by ``benchmarks/bench_leaderboard.py
    --write``), or None when the package has none; a context manager (the package may be
    zipped)."""
    base = resources.files(__package__) / "data"
    res = base / f"leaderboard_trajectory_{_version(version)}.npz"
    meta = base / f"leaderboard_trajectory_{_version(version)}.json"
    if not (res.is_file() and meta.is_file()):
        yield None
        return
    margin = float(json.loads(meta.read_text(encoding="utf-8"))["margin"])
    with resources.as_file(res) as path:
        yield {"trajectory": path, "margin": margin}


#: Catch margins a leaderboard design tries (the supervisor's ``margin``: the catch level is
#: ``margin`` times the estimated region of attraction).  A trajectory swing-up does better
#: caught late, near the upright: caught early, the arm is balanced by LQR from far away.
TRAJECTORY_MARGINS: tuple[float, ...] = (1.0, 0.1, 0.01)


def best_trajectory_run(version: str, durations=TRAJECTORY_DURATIONS,
                        margins=TRAJECTORY_MARGINS, *, progress=None):
    """The trajectory swing-up of the best score in the ``version`` task: one design per
    duration (:func:`trajectory_options`; each optimised once, then from the cache) and catch
    margin (:data:`TRAJECTORY_MARGINS`), each run with :func:`run_task`, the best kept.  The
    trajectory's cost only approximates the score (the collocation's dynamics, the tracker's
    corrections, an early catch), so the designs are ranked by the score of their run in the
    task itself, on the nominal plant, as a leaderboard entry is chosen.

    Returns
    -------
    (design, LeaderboardRun, margin)
    """
    from ..control import SwingUpSupervisor
    from ..reference import Exosystem

    plant = leaderboard_plant(version)
    best = None
    for d in durations:
        if progress is not None:
            progress.note(f"{version}: trajectory swing-up of {d:g} s (optimised once, then "
                          f"cached)")
        for m in margins:
            try:
                design = SwingUpSupervisor.design(plant, Exosystem.sine(amplitude=0.0),
                                                  margin=m, **trajectory_options(version, d))
            except PendubotError as exc:  # this duration did not converge: the others may
                if progress is not None:
                    progress.note(f"{version}: {d:g} s skipped ({exc})")
                break
            run = run_task(design, version)
            if best is None or run.score.score > best[1].score.score:
                best = (design, run, m)
    if best is None:
        raise PendubotError(f"no trajectory swing-up found for the {version} task in "
                            f"{', '.join(f'{d:g}' for d in durations)} s")
    return best


def trajectory_cost(version: str):
    """The ``version`` score as a cost of a swing-up trajectory's criteria, for
    :func:`pendubot.control.trajopt.optimize_swingup`: ``1 - score`` with the trajectory's
    swing-up time (its last rise above the height of "up"), the other criteria as their
    integrals, and the smoothness as the standard
    deviation of the differences over the task's rows, ``sqrt(dt int (du/dt)^2 dt / (N - 1))``
    with ``dt`` = :data:`TASK_DT`, ``N`` its 5,000 rows (the balance after the swing-up adds
    differences of nearly zero).

    Returns
    -------
    callable
        ``cost(criteria) -> float`` of a dict with the keys of
        :data:`pendubot.control.trajopt.CRITERIA`.
    """
    score = _SCORES[_version(version)]
    rows = round(TASK_DURATION / TASK_DT)

    def cost(c) -> float:
        smooth = math.sqrt(max(TASK_DT * c["tau_rate"], 0.0) / (rows - 1))
        return 1.0 - score(success=True, swingup_time=c["swingup_time"], max_tau=c["max_tau"],
                           energy=c["energy"], integ_tau=c["integ_tau"],
                           tau_cost=c["tau_cost"], tau_smoothness=smooth,
                           velocity_cost=c["velocity_cost"])

    return cost


@dataclass(frozen=True)
class LeaderboardScore:
    """The criteria and the score of one trajectory (README, "The metrics" and "The scores").

    Attributes
    ----------
    success : bool
        ``swingup_time < T[-1]``.
    swingup_time : float
        [s], ``inf`` for a trajectory that stopped early.
    energy : float
        [J].
    max_tau : float
        [N m].
    integ_tau : float
        [N m s].
    tau_cost : float
        [N^2 m^2 s].
    tau_smoothness : float
        [N m].
    velocity_cost : float
        [rad^2 / s].
    score : float
        The leaderboard's score (v1 or v2 formula), 0 without success.
    """

    success: bool
    swingup_time: float
    energy: float
    max_tau: float
    integ_tau: float
    tau_cost: float
    tau_smoothness: float
    velocity_cost: float
    score: float

    def to_dict(self) -> dict[str, bool | float | None]:
        """``{field: value}`` in :data:`SCORE_FIELDS` order; a non-finite value as None (JSON)."""
        out: dict[str, bool | float | None] = {}
        for name in SCORE_FIELDS:
            v = getattr(self, name)
            out[name] = v if isinstance(v, bool) or math.isfinite(v) else None
        return out


def score_trajectory(T, X, U, version: str) -> LeaderboardScore:
    """Every criterion and the ``version`` score of a trajectory in their convention.

    Parameters
    ----------
    T : array_like, shape (N,)
        Row times [s], increasing, N >= 2.
    X : array_like, shape (N, 4)
        States, their angles (``q1 = 0`` hanging).
    U : array_like, shape (N,) or (N, 2)
        Torques [N m]; the elbow's must be zero (the pendubot: joint 2 is passive).
    version : {"v1", "v2"}
        Leaderboard: its plant's ``l1, l2`` (for "up") and its score formula.

    Returns
    -------
    LeaderboardScore

    Raises
    ------
    PendubotError
        Bad shapes, non-finite values, times not increasing, a nonzero elbow torque, an
        unknown version.
    """
    params = leaderboard_params(version)
    t = _times(T)
    x = _states(X, t.size)
    u = _torques(U, t.size)
    if np.any(u[:, 1] != 0.0):
        k = int(np.argmax(u[:, 1] != 0.0))
        raise PendubotError(f"the elbow torque tau_con2 must be 0 on the pendubot (joint 2 is "
                            f"passive), row {k} has {u[k, 1]!r}: a trajectory of another plant "
                            "(the acrobot?)")
    ts = swingup_time(t, x, params.l1, params.l2)
    criteria = dict(swingup_time=ts, energy=energy(x, u), max_tau=max_tau(u),
                    integ_tau=integrated_torque(t, u), tau_cost=torque_cost(t, u),
                    tau_smoothness=torque_smoothness(u), velocity_cost=velocity_cost(t, x))
    success = bool(ts < t[-1])
    return LeaderboardScore(success=success, score=float(_SCORES[version](success=success,
                                                                          **criteria)),
                            **criteria)


# -- their trajectory files -----------------------------------------------------------------------

def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a trajectory file of theirs (header :data:`CSV_COLUMNS`, their angles).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    T : ndarray, shape (N,)
    X : ndarray, shape (N, 4)
    U : ndarray, shape (N, 2)

    Raises
    ------
    PendubotError
        A missing or unreadable file, another header, rows that are not 7 numbers, fewer than
        2 rows, non-finite values, times that do not increase.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise PendubotError(f"trajectory file not found: {path}") from None
    except IsADirectoryError:
        raise PendubotError(f"trajectory file {path} is a directory") from None
    except UnicodeDecodeError:
        raise PendubotError(f"trajectory file {path} is not a text (UTF-8) file") from None
    except OSError as exc:
        raise PendubotError(f"cannot read trajectory file {path}: {exc.strerror}") from None
    header = lines[0].strip() if lines else ""
    if header.split(",") != list(CSV_COLUMNS):
        raise PendubotError(f"trajectory file {path}: header must be {','.join(CSV_COLUMNS)}, "
                            f"got {header[:120]!r}")
    data = [line for line in lines[1:] if line.strip()]
    if len(data) < 2:
        raise PendubotError(f"trajectory file {path}: needs >= 2 rows of {len(CSV_COLUMNS)} "
                            f"numbers, got {len(data)}")
    try:
        rows = np.loadtxt(data, delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise PendubotError(f"trajectory file {path}: rows must be {len(CSV_COLUMNS)} numbers "
                            f"each: {exc}") from None
    if rows.shape[1] != len(CSV_COLUMNS) or rows.shape[0] < 2:
        raise PendubotError(f"trajectory file {path}: needs >= 2 rows of {len(CSV_COLUMNS)} "
                            f"numbers, got shape {rows.shape}")
    if not np.all(np.isfinite(rows)):
        r, c = np.argwhere(~np.isfinite(rows))[0]
        raise PendubotError(f"trajectory file {path}: {CSV_COLUMNS[c]} of data row {int(r)} is "
                            f"{rows[r, c]!r}, not a finite number")
    try:
        T = _times(rows[:, 0])
    except PendubotError as exc:
        raise PendubotError(f"trajectory file {path}: {exc}") from None
    return T, rows[:, 1:5].copy(), rows[:, 5:7].copy()


def write_trajectory(path: str | Path, T, X, U) -> Path:
    """Write a trajectory in their layout (header :data:`CSV_COLUMNS`), atomically.

    Parameters
    ----------
    path : str or Path
    T : array_like, shape (N,)
        [s]
    X : array_like, shape (N, 4)
        Their angles.
    U : array_like, shape (N,) or (N, 2)
        [N m]
    """
    t = _times(T)
    x = _states(X, t.size)
    u = _torques(U, t.size)
    return write_csv(path, CSV_COLUMNS, np.column_stack([t, x, u]))


def score_file(path: str | Path, version: str) -> LeaderboardScore:
    """:func:`score_trajectory` of the rows a file holds (:func:`read_trajectory`)."""
    _version(version)
    T, X, U = read_trajectory(path)
    try:
        return score_trajectory(T, X, U, version)
    except PendubotError as exc:
        raise PendubotError(f"trajectory file {path}: {exc}") from None


# -- their plant and task ----------------------------------------------------------------------

def leaderboard_params(version: str):
    """The ``version`` leaderboard's plant (README, "The task"), with ``l2``.

    Shipped as ``pendubot/analysis/data/leaderboard_params_{version}.toml``, copies of
    ``shared/benchmarks/double-pendulum-leaderboard/params_{version}.toml``: their design A.0 /
    model 2.0 (v1) and C.1 / model 1.0 (v2), inertias converted to the centres of mass.

    Returns
    -------
    PendubotParams
    """
    from ..model import PendubotParams

    name = f"leaderboard_params_{_version(version)}.toml"
    with resources.as_file(resources.files(__package__) / "data" / name) as path:
        return PendubotParams.from_toml(path)


def leaderboard_plant(version: str):
    """:class:`~pendubot.Pendubot` of :func:`leaderboard_params`."""
    from ..model import Pendubot

    return Pendubot(leaderboard_params(version))


def trajectory_from_result(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A :class:`~pendubot.Result` as their rows ``(T, X, U)``.

    Row ``k`` of ``result`` is ``t_k``, ``x_k`` and the torque ``tau_k`` applied over
    ``[t_k, t_k + dt)``, as theirs; only the steps are kept
    (:func:`pendubot.analysis.metrics.result_step_rows`: the final state of a run, whose torque
    is never applied, is left out, so a 10 s run at 2 ms gives rows ``k = 0 .. 4999``).  ``U``
    is the applied torque ``result.tau`` (after the torque limit), the elbow's zero.  These
    are the README's rows; the archived v1 files are shifted by one row (``t_{k+1}, x_{k+1},
    u_k``, README "The task"), which changes a v1 score in the 7th digit (the iLQR entry:
    0.8467776957 as archived, 0.8467779113 realigned).

    Returns
    -------
    T : ndarray, shape (n,)
    X : ndarray, shape (n, 4)
        Their angles.
    U : ndarray, shape (n, 2)

    Raises
    ------
    PendubotError
        If ``result`` kept only every N-th row (``record_every > 1``).
    """
    every = result.config.get("record_every", 1)
    if every != 1:
        raise PendubotError(f"a leaderboard trajectory needs every step (record_every = 1), "
                            f"got record_every = {every}")
    n = result_step_rows(result)
    tau = np.asarray(result.tau[:n], dtype=np.float64)
    return (np.array(result.t[:n], dtype=np.float64), to_their_state(result.x[:n]),
            np.column_stack([tau, np.zeros_like(tau)]))


@dataclass(frozen=True, eq=False)
class LeaderboardRun:
    """One run of the leaderboard task (:func:`run_task`).

    Attributes
    ----------
    version : str
    result : Result
        The simulation (our angles, every row, the final state included).
    T, X, U : ndarray
        Their rows (:func:`trajectory_from_result`): shapes (n,), (n, 4), (n, 2).
    score : LeaderboardScore
    """

    version: str
    result: object
    T: np.ndarray
    X: np.ndarray
    U: np.ndarray
    score: LeaderboardScore


def run_task(controller, version: str) -> LeaderboardRun:
    """Run the ``version`` leaderboard task with ``controller`` and score it, as they do.

    README, "The task": the plant of :func:`leaderboard_plant`, classical RK4 with the torque
    held over each step, dt = 0.002 s, 10 s (5,000 steps), the shoulder torque clipped to
    6 N m, from rest hanging down (ours ``q1 = -pi/2``); through :func:`pendubot.simulate`
    (``method="rk4"``, ``Imperfections(torque_limit=6.0)``), nothing else imperfect.  The
    controller sees the true state at every step.

    Parameters
    ----------
    controller : ControllerDesign
        Any design (designed on whatever model the caller chose; the plant integrated is
        theirs).
    version : {"v1", "v2"}

    Returns
    -------
    LeaderboardRun
        A run that diverged (our simulator stops at a joint speed of 1000 rad/s) ends before
        ``0.99 * 10 s``: swing-up time infinite, no success, score 0.
    """
    from ..simulation import Imperfections, simulate

    plant = leaderboard_plant(version)
    res = simulate(plant, controller, duration=TASK_DURATION, dt=TASK_DT, method=TASK_METHOD,
                   x0=HANGING, imperfections=Imperfections(torque_limit=TASK_TORQUE_LIMIT))
    T, X, U = trajectory_from_result(res)
    if T.size >= 2:
        score = score_trajectory(T, X, U, version)
    else:  # diverged within the first step: nothing to integrate over
        nan = math.nan
        score = LeaderboardScore(False, math.inf, nan, nan, nan, nan, nan, nan, 0.0)
    return LeaderboardRun(version=version, result=res, T=T, X=X, U=U, score=score)
