"""``simulate()``: validate a scenario, run the compiled loop once, wrap a :class:`Result`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.base import ControllerDesign
from ..errors import (MAX_STEPS, PendubotError, array, choice, integer, number, require_memory,
                      require_positive)
from ..model import Pendubot, as_state
from . import kernel as _k
from .disturbance import Disturbance
from .imperfections import IMP_CTRL_STEPS, IMP_DELAY_STEPS, Imperfections
from .result import Result, metrics_from_accumulators

__all__ = ["simulate", "DEFAULTS", "step_count", "prepare_run", "RunSetup", "result_from_arrays",
           "check_trajectory_memory"]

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
    """Number of steps ``duration / dt``; refuses a non-positive value, a non-multiple and a
    count beyond :data:`pendubot.errors.MAX_STEPS` (2**53: step indices and times ``k dt`` stay
    exact in float64, and no loop counter can overflow)."""
    duration = require_positive("duration", duration)
    dt = require_positive("dt", dt)
    if dt > duration:
        raise PendubotError(f"dt = {dt:g} s is longer than the duration {duration:g} s")
    ratio = duration / dt
    if not ratio <= MAX_STEPS:
        raise PendubotError(f"duration {duration:g} s at dt = {dt:g} s would need {ratio:.3g} "
                            f"steps, more than the {MAX_STEPS:.3g} (2**53) a run can count")
    n = int(round(ratio))
    if abs(n * dt - duration) > 1e-9 * max(duration, 1.0) + 1e-12 * n:
        raise PendubotError(f"duration {duration:g} s is not a whole number of steps dt = {dt:g} s")
    return n


def _record_every(value) -> int:
    return integer("record_every", value, minimum=1)


#: Bytes per recorded row (``N_REC`` float64 columns).
ROW_BYTES = 8 * _k.N_REC


def check_trajectory_memory(rows: int, runs: int = 1) -> None:
    """Refuse, before allocating, ``rows`` recorded rows per run that do not fit in memory."""
    require_memory(f"the trajectory ({rows * runs:.4g} rows of {_k.N_REC} columns)",
                   float(rows) * runs * ROW_BYTES,
                   "record fewer rows (a larger record_every, --record-every) or shorten the run")


@dataclass(frozen=True, eq=False)
class RunSetup:
    """A validated scenario, ready for :func:`pendubot.simulation.kernel.run_closed_loop`.

    Attributes
    ----------
    n_steps : int
        Steps of ``dt``.
    dt : float
        Step [s].
    method : int
        ``METHOD_EULER`` or ``METHOD_RK4``.
    x0 : ndarray, (4,)
        Initial state.
    pulses : ndarray, (npulse, 3)
        Disturbance pulses.
    imp : ndarray, (N_IMP,)
        Imperfections array.
    rng : ndarray, (2, 4) uint64
        Initial generator state from the imperfections' seed.
    max_speed : float
        Divergence threshold [rad/s].
    config : dict
        JSON-friendly description (``Result.config``).
    """

    n_steps: int
    dt: float
    method: int
    x0: np.ndarray
    pulses: np.ndarray
    imp: np.ndarray
    rng: np.ndarray
    max_speed: float
    config: dict


def prepare_run(plant: Pendubot, controller: ControllerDesign, duration: float, dt: float,
                method: str, x0, disturbance: Disturbance | None,
                imperfections: Imperfections | None, max_speed: float,
                record_every: int | None) -> RunSetup:
    """Validate one scenario (the arguments of :func:`simulate`); raises PendubotError."""
    if not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    if not isinstance(controller, ControllerDesign):
        raise PendubotError(f"controller must be a controller design, got {type(controller).__name__}")
    n = step_count(duration, dt)
    dt = float(dt)
    choice("method", method, tuple(_k.METHODS))
    x0 = as_state(x0, "initial state x0")
    if max(abs(x0[0]), abs(x0[1])) > _k.MAX_ANGLE:
        raise PendubotError(f"initial angles must lie within +-{_k.MAX_ANGLE:g} rad, got "
                            f"{x0[0]:g}, {x0[1]:g}")
    max_speed = require_positive("max_speed", max_speed)
    if max(abs(x0[2]), abs(x0[3])) > max_speed:
        raise PendubotError(f"initial speeds {x0[2]:g}, {x0[3]:g} rad/s exceed the divergence "
                            f"threshold max_speed = {max_speed:g} rad/s: the run would be "
                            "diverged at t = 0")
    disturbance = Disturbance.none() if disturbance is None else disturbance
    if not isinstance(disturbance, Disturbance):
        raise PendubotError(f"disturbance must be a Disturbance, got "
                            f"{type(disturbance).__name__}")
    imperfections = Imperfections() if imperfections is None else imperfections
    if not isinstance(imperfections, Imperfections):
        raise PendubotError(f"imperfections must be an Imperfections, got "
                            f"{type(imperfections).__name__}")
    imp = imperfections.as_array(dt, n)
    require_memory(f"the input delay line ({int(imp[IMP_DELAY_STEPS])} steps)",
                   8.0 * imp[IMP_DELAY_STEPS], "shorten input_delay or use a larger dt")
    ref = controller.reference
    config = {
        "controller": controller.NAME,
        "duration": float(duration),
        "dt": dt,
        "method": method,
        "x0": x0.tolist(),
        "record_every": record_every,
        "max_speed": max_speed,
        "disturbance": disturbance.to_dict(),
        "imperfections": imperfections.to_dict(),
        "controller_period": imp[IMP_CTRL_STEPS] * dt,
        "reference": ref.to_dict(),
        "plant_params": plant.params.to_dict(),
        "design_params": controller.params.to_dict(),
    }
    return RunSetup(n, dt, _k.METHODS[method], x0, disturbance.as_array(), imp,
                    imperfections.rng_state(), max_speed, config)


def simulate(plant: Pendubot, controller: ControllerDesign, duration: float = DEFAULTS["duration"],
             dt: float = DEFAULTS["dt"], method: str = DEFAULTS["method"], x0=DEFAULTS["x0"],
             disturbance: Disturbance | None = None, record_every: int = DEFAULTS["record_every"],
             max_speed: float = DEFAULTS["max_speed"],
             imperfections: Imperfections | None = None) -> Result:
    """Simulate the closed loop of ``plant`` and ``controller`` with fixed steps (section IV).

    Parameters
    ----------
    plant : Pendubot
        The plant integrated (may differ from the controller's design model: model mismatch).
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
    imperfections : Imperfections, optional
        Torque limit, actuator lag and delay, digital controller rate, encoders, velocity
        estimation, noise (seeded), friction (:mod:`pendubot.simulation.imperfections`);
        none by default (the paper's ideal loop).

    Returns
    -------
    Result
        ``u`` is the controller output, ``tau`` the torque applied to the plant.
    """
    r = _record_every(record_every)
    setup = prepare_run(plant, controller, duration, dt, method, x0, disturbance, imperfections,
                        max_speed, r)
    ref = controller.reference
    n = setup.n_steps
    check_trajectory_memory(n // r + 1)
    r = min(r, n + 1)  # the same rows (k = 0 only) with a count the compiled loop can hold
    rec = np.empty((n // r + 1, _k.N_REC))
    acc = np.zeros(_k.N_ACC)
    n_rec, status, k_div = _k.run_closed_loop(
        plant.p, controller.LAW_ID, controller.law_params(), controller.initial_law_state(),
        ref.w0.copy(), ref.transition(setup.dt), ref.Q.copy(), setup.x0, setup.dt, n,
        setup.method, setup.pulses, setup.max_speed,
        setup.imp, setup.rng, r, rec, acc)
    return result_from_arrays(rec[:n_rec], acc, status, k_div, setup.dt, setup.config)


def result_from_arrays(rec: np.ndarray, acc: np.ndarray, status: int, k_div: int, dt: float,
                       config: dict) -> Result:
    """Wrap one run's recorded rows ``rec`` (nrec, N_REC) and accumulators in a :class:`Result`."""
    return Result(t=rec[:, 0], x=rec[:, 1:5], u=rec[:, 5], tau=rec[:, 6], y_ref=rec[:, 7],
                  status="ok" if status == _k.STATUS_OK else "diverged",
                  diverged_at=None if k_div < 0 else k_div * dt, dt=dt, config=config,
                  _metrics=metrics_from_accumulators(acc, dt, status, k_div),
                  x_meas=rec[:, 8:12])
