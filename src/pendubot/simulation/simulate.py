"""``simulate()``: validate a scenario, run the compiled loop once, wrap a :class:`Result`."""

from __future__ import annotations

import math

import numpy as np

from ..control.base import ControllerDesign
from ..errors import PendubotError, require_positive
from ..model import Pendubot, as_state
from . import kernel as _k
from .disturbance import Disturbance
from .result import Result, metrics_from_accumulators

__all__ = ["simulate", "DEFAULTS", "step_count"]

#: Defaults of :func:`simulate`, in one place (the CLI reads them too).
DEFAULTS = {
    "duration": 20.0,  # [s]
    "dt": 5e-5,  # [s], the paper's Euler step
    "method": "euler",
    "x0": (math.pi / 2, 0.0, 0.0, 0.0),  # fully upright [rad, rad, rad/s, rad/s]
    "record_every": 1,
    "max_speed": 1e3,  # [rad/s]
}


def step_count(duration: float, dt: float) -> int:
    """Number of steps ``duration / dt``; refuses a non-positive value or a non-multiple."""
    duration = require_positive("duration", duration)
    dt = require_positive("dt", dt)
    if dt > duration:
        raise PendubotError(f"dt = {dt:g} s is longer than the duration {duration:g} s")
    n = int(round(duration / dt))
    if abs(n * dt - duration) > 1e-9 * max(duration, 1.0) + 1e-12 * n:
        raise PendubotError(f"duration {duration:g} s is not a whole number of steps dt = {dt:g} s")
    return n


def _record_every(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise PendubotError(f"record_every must be a whole number >= 1, got {value!r}")
    return int(value)


def simulate(plant: Pendubot, controller: ControllerDesign, duration: float = DEFAULTS["duration"],
             dt: float = DEFAULTS["dt"], method: str = DEFAULTS["method"], x0=DEFAULTS["x0"],
             disturbance: Disturbance | None = None, record_every: int = DEFAULTS["record_every"],
             max_speed: float = DEFAULTS["max_speed"]) -> Result:
    """Simulate the closed loop of ``plant`` and ``controller`` with fixed steps (section IV).

    Parameters
    ----------
    plant : Pendubot
        The plant integrated (may differ from the controller's design model).
    controller : ControllerDesign
        A design such as :class:`~pendubot.TSFuzzyRegulator` or
        :class:`~pendubot.SlidingModeController`; its reference drives ``y_ref``.
    duration : float
        Length of the run [s]; a whole number of steps.
    dt : float
        Fixed step [s]; the paper uses 5e-5 s with Euler.
    method : {"euler", "rk4"}
        Explicit Euler (the paper's) or classical RK4; the torque is held over each step.
    x0 : array_like, shape (4,)
        Initial state ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    disturbance : Disturbance, optional
        Additive shoulder-torque pulses.
    record_every : int
        Keep every ``record_every``-th step in the trajectory (metrics use every step).
    max_speed : float
        A joint speed above this [rad/s], or a non-finite state, ends the run as diverged.

    Returns
    -------
    Result
    """
    if not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    if not isinstance(controller, ControllerDesign):
        raise PendubotError(f"controller must be a controller design, got {type(controller).__name__}")
    n = step_count(duration, dt)
    dt = float(dt)
    if method not in _k.METHODS:
        raise PendubotError(f"unknown method {method!r}; use one of {', '.join(_k.METHODS)}")
    x0 = as_state(x0, "initial state x0")
    r = _record_every(record_every)
    max_speed = require_positive("max_speed", max_speed)
    disturbance = Disturbance.none() if disturbance is None else disturbance
    if not isinstance(disturbance, Disturbance):
        raise PendubotError("disturbance must be a Disturbance")
    ref = controller.reference
    rec = np.empty((n // r + 1, len(_k.REC_COLUMNS)))
    acc = np.zeros(_k.N_ACC)
    n_rec, status, k_div = _k.run_closed_loop(
        plant.p, controller.LAW_ID, controller.law_params(), controller.initial_law_state(),
        ref.w0.copy(), ref.transition(dt), ref.Q.copy(), x0, dt, n, _k.METHODS[method],
        disturbance.as_array(), max_speed, r, rec, acc)
    rec = rec[:n_rec]
    config = {
        "controller": controller.NAME,
        "duration": float(duration),
        "dt": dt,
        "method": method,
        "x0": x0.tolist(),
        "record_every": r,
        "max_speed": max_speed,
        "disturbance": disturbance.to_dict(),
        "reference": ref.to_dict(),
        "plant_params": plant.params.to_dict(),
        "design_params": controller.params.to_dict(),
    }
    return Result(t=rec[:, 0], x=rec[:, 1:5], u=rec[:, 5], tau=rec[:, 6], y_ref=rec[:, 7],
                  status="ok" if status == _k.STATUS_OK else "diverged",
                  diverged_at=None if k_div < 0 else k_div * dt, dt=dt, config=config,
                  _metrics=metrics_from_accumulators(acc, dt, status, k_div))
