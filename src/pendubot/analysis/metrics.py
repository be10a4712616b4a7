r"""Metrics of a recorded trajectory, optionally over a time window.

The same quantities as :meth:`pendubot.Result.metrics` (definitions in
:mod:`pendubot.simulation.result`), computed from the recorded arrays of a
:class:`~pendubot.Result` so that they can be taken over part of a run; how windows and
``record_every`` enter: ``docs/design/analysis.md``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import PendubotError
from ..model import upright_angle_errors

if TYPE_CHECKING:  # pragma: no cover
    from ..simulation import Result

__all__ = [
    "TRAJECTORY_METRICS",
    "mean_abs_error",
    "rms_error",
    "max_abs_error",
    "max_abs_tau",
    "control_energy",
    "chattering",
    "trajectory_metrics",
    "result_metrics",
    "result_step_rows",
    "balanced_at",
    "BALANCE_TOL",
]

#: The balance band of the swing-up experiment [rad]: ``|q1 - pi/2|`` and ``|q2|`` below it.
BALANCE_TOL = 0.05

#: Keys of :func:`trajectory_metrics` (a subset of ``Result.metrics()``, same definitions).
TRAJECTORY_METRICS = ("mean_abs_error", "rms_error", "max_abs_error", "max_abs_tau",
                      "control_energy", "chattering", "q1_min", "q1_max")


def _vector(name: str, values) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise PendubotError(f"{name} must be one-dimensional, got shape {arr.shape}")
    return arr


def mean_abs_error(error) -> float:
    """``(1/n) sum |e_k|`` [rad] over the steps, the paper's "average tracking error".

    Parameters
    ----------
    error : array_like, shape (n,)
        Tracking errors ``q2 - y_ref`` of the steps [rad].
    """
    e = _vector("error", error)
    return float(np.mean(np.abs(e))) if e.size else math.nan


def rms_error(error) -> float:
    """``sqrt((1/n) sum e_k^2)`` [rad]; ``error`` of shape (n,) [rad]."""
    e = _vector("error", error)
    return float(math.sqrt(np.mean(e * e))) if e.size else math.nan


def max_abs_error(error) -> float:
    """``max |e_k|`` [rad]; ``error`` of shape (n,) [rad] (0 for no step, as in the loop)."""
    e = _vector("error", error)
    return float(np.max(np.abs(e))) if e.size else 0.0


def max_abs_tau(tau) -> float:
    """``max |tau_k|`` [N m]; ``tau`` of shape (n,) [N m] (0 for no step, as in the loop)."""
    t = _vector("tau", tau)
    return float(np.max(np.abs(t))) if t.size else 0.0


def control_energy(tau, dt: float) -> float:
    """``sum tau_k^2 dt`` [N^2 m^2 s]: the integral of ``tau^2`` with ``tau`` held per step.

    Parameters
    ----------
    tau : array_like, shape (n,)
        Applied torques of the steps [N m].
    dt : float
        Time each torque is held [s].
    """
    t = _vector("tau", tau)
    return float(np.sum(t * t) * dt)


def chattering(u, dt: float) -> float:
    """Total variation of ``u`` per second, ``sum_{k>=1} |u_k - u_{k-1}| / (n dt)`` [N m/s].

    Parameters
    ----------
    u : array_like, shape (n,)
        Controller outputs of consecutive steps [N m].
    dt : float
        Time between them [s].
    """
    v = _vector("u", u)
    if not v.size:
        return math.nan
    return float(np.sum(np.abs(np.diff(v))) / (v.size * dt))


def _window_mask(t: np.ndarray, window, spacing: float) -> np.ndarray:
    if window is None:
        return np.ones(t.shape, dtype=bool)
    try:
        t_from, t_to = (float(v) for v in window)
    except (TypeError, ValueError):
        raise PendubotError(f"window must be two times (t_from, t_to) in s, got {window!r}") \
            from None
    if not (math.isfinite(t_from) and math.isfinite(t_to)) or t_to <= t_from:
        raise PendubotError(f"window must have finite t_from < t_to, got ({t_from:g}, {t_to:g})")
    slack = 1e-9 * spacing  # t_k = k dt is rounded; keep a row that lies on a boundary
    return (t >= t_from - slack) & (t <= t_to + slack)


def trajectory_metrics(t, x, u, tau, y_ref, *, dt: float, n_steps: int | None = None,
                       window=None) -> dict[str, float]:
    """The metrics of :meth:`pendubot.Result.metrics` from recorded arrays.

    Parameters
    ----------
    t : array_like, shape (nrec,)
        Row times [s], increasing.
    x : array_like, shape (nrec, 4)
        States ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    u, tau, y_ref : array_like, shape (nrec,)
        Controller output [N m], applied torque [N m], reference for ``q2`` [rad].
    dt : float
        Time between consecutive rows [s] (the step, for ``record_every = 1``).
    n_steps : int, optional
        How many leading rows are steps; default ``nrec - 1`` (a run that ended normally,
        whose last row is the final state).
    window : (float, float), optional
        ``(t_from, t_to)`` [s]; default the whole trajectory.

    Returns
    -------
    dict
        ``TRAJECTORY_METRICS`` keys to floats.

    Raises
    ------
    PendubotError
        On inconsistent shapes, a bad window, or a window holding no step.
    """
    t = _vector("t", t)
    nrec = t.size
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (nrec, 4):
        raise PendubotError(f"x must have shape ({nrec}, 4), got {x.shape}")
    u, tau, y_ref = (_vector(n, v) for n, v in (("u", u), ("tau", tau), ("y_ref", y_ref)))
    if not (u.size == tau.size == y_ref.size == nrec):
        raise PendubotError("t, x, u, tau and y_ref must have the same number of rows")
    dt = float(dt)
    if not math.isfinite(dt) or dt <= 0:
        raise PendubotError(f"dt must be finite and > 0, got {dt!r}")
    n_steps = max(nrec - 1, 0) if n_steps is None else int(n_steps)
    if not 0 <= n_steps <= nrec:
        raise PendubotError(f"n_steps must lie in [0, {nrec}], got {n_steps}")
    inside = _window_mask(t, window, dt)
    steps = inside.copy()
    steps[n_steps:] = False
    if not steps.any():
        raise PendubotError(f"window {window!r} holds no step of the trajectory "
                            f"(t from {t[0] if nrec else 0:g} s to {t[-1] if nrec else 0:g} s)")
    e = x[steps, 1] - y_ref[steps]
    q1 = x[inside, 0]
    return {
        "mean_abs_error": mean_abs_error(e),
        "rms_error": rms_error(e),
        "max_abs_error": max_abs_error(e),
        "max_abs_tau": max_abs_tau(tau[steps]),
        "control_energy": control_energy(tau[steps], dt),
        "chattering": chattering(u[steps], dt),
        "q1_min": float(np.min(q1)),
        "q1_max": float(np.max(q1)),
    }


def result_metrics(result: "Result", window=None) -> dict[str, float]:
    """:func:`trajectory_metrics` of a :class:`~pendubot.Result`.

    The steps are the rows before the end of the run (its ``duration``, or ``diverged_at``
    for a run that diverged); rows are ``record_every * dt`` apart.

    Parameters
    ----------
    result : Result
    window : (float, float), optional
        ``(t_from, t_to)`` [s], e.g. ``(10, 20)`` for the last 10 s of the paper run.

    Returns
    -------
    dict
        ``TRAJECTORY_METRICS`` keys to floats; equal to ``result.metrics()`` (to rounding)
        for ``record_every = 1`` and no window.
    """
    dt = float(result.dt)
    every = int(result.config.get("record_every", 1))
    return trajectory_metrics(result.t, result.x, result.u, result.tau, result.y_ref,
                              dt=dt * every, n_steps=result_step_rows(result), window=window)


def result_step_rows(result: "Result") -> int:
    """How many leading rows of ``result`` are steps (their torque was applied).

    The steps are the rows before the end of the run: its ``duration``, or ``diverged_at`` for
    a run that diverged (a row whose torque was not finite is not a step; the last row of a
    run that ended normally is the final state).
    """
    dt = float(result.dt)
    if result.diverged_at is not None:
        t_end = float(result.diverged_at)
    else:
        t_end = float(result.config.get("duration", result.t[-1] if result.t.size else 0.0))
    k_end = int(round(t_end / dt))
    k = np.rint(np.asarray(result.t) / dt).astype(np.int64)
    return int(np.count_nonzero(k < k_end))


def balanced_at(t, q1, q2, tol: float = BALANCE_TOL) -> float:
    """When the arm is balanced from then to the end of the recording [s].

    Balanced: ``|q1 - pi/2| < tol`` and ``|q2| < tol`` [rad], both angles taken modulo
    ``2 pi`` (a link that went round once is upright again).  The first recorded time from
    which every later row is balanced; ``inf`` when the last row is not.

    Parameters
    ----------
    t, q1, q2 : (n,) array_like
        Recorded times [s] and joint angles [rad] (``Result.t``, ``Result.x[:, 0]``, ...).
    tol : float
        Band [rad], > 0.
    """
    t, q1, q2 = (_vector(n, v) for n, v in (("t", t), ("q1", q1), ("q2", q2)))
    if not (t.shape == q1.shape == q2.shape) or t.size == 0:
        raise PendubotError(f"t, q1, q2 must be non-empty and of one length, got "
                            f"{t.size}, {q1.size}, {q2.size}")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise PendubotError(f"tol must be a number > 0, got {tol!r}")
    e1, e2 = upright_angle_errors(q1, q2)
    out = np.nonzero((np.abs(e1) >= tol) | (np.abs(e2) >= tol))[0]
    if out.size == 0:
        return float(t[0])
    if out[-1] == t.size - 1:
        return math.inf
    return float(t[out[-1] + 1])
