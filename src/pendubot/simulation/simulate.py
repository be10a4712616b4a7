"""``simulate()``: validate a scenario, run the compiled loop once, wrap a :class:`Result`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.protocol import LawBinding, bind
from ..errors import (MAX_STEPS, PendubotError, choice, integer, require_memory,
                      require_positive)
from ..model import Pendubot, PendubotParams, as_state
from . import kernel as _k
from .disturbance import Disturbance
from .imperfections import (IMP_CTRL_STEPS, IMP_DELAY_STEPS, IMP_MDELAY_SAMPLES, IMP_OBS_GAIN,
                            IMP_OBS_SUBSTEPS, Imperfections)
from .result import Result, metrics_from_accumulators

__all__ = ["simulate", "DEFAULTS", "step_count", "prepare_run", "RunSetup", "result_from_arrays",
           "check_trajectory_memory", "observer_model"]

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
    """A validated scenario, ready for the compiled loop (:mod:`pendubot.simulation.loops`).

    Attributes
    ----------
    binding : LawBinding
        The controller as the loop runs it (:func:`pendubot.control.protocol.bind`).
    n_steps : int or None
        Steps of ``dt`` (None: an open-ended :class:`~pendubot.Simulator` run).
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
    imperfections : Imperfections or None
        What ``imp`` was made from.
    rng : ndarray, (2, 4) uint64
        Initial generator state from the imperfections' seed.
    max_speed : float
        Divergence threshold [rad/s].
    record_every : int or None
        Trajectory decimation (None: no trajectory).
    config : dict
        JSON-friendly description (``Result.config``).
    """

    binding: LawBinding
    n_steps: int | None
    dt: float
    method: int
    x0: np.ndarray
    pulses: np.ndarray
    imp: np.ndarray
    imperfections: Imperfections | None
    rng: np.ndarray
    max_speed: float
    record_every: int | None
    config: dict


def prepare_run(plant: Pendubot, controller, n_steps: int | None, dt: float, method: str, x0,
                disturbance: Disturbance | None, imperfections: Imperfections | None,
                max_speed: float, record_every: int | None) -> RunSetup:
    """Validate one scenario (the arguments of :func:`simulate`, with its step count
    ``n_steps`` or None for an open-ended run); raises PendubotError."""
    from ..model import named_state
    from .simulator import _check_angles

    if not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    binding = controller if isinstance(controller, LawBinding) else bind(controller)
    dt = require_positive("dt", dt)
    choice("method", method, tuple(_k.METHODS))
    x0 = as_state(named_state(x0), "initial state x0")
    _check_angles(x0)
    max_speed = require_positive("max_speed", max_speed)
    if max(abs(x0[2]), abs(x0[3])) > max_speed:
        raise PendubotError(f"initial speeds {x0[2]:g}, {x0[3]:g} rad/s exceed the divergence "
                            f"threshold max_speed = {max_speed:g} rad/s: the run would be "
                            "diverged at t = 0")
    r = None if record_every is None else _record_every(record_every)
    disturbance = Disturbance.none() if disturbance is None else disturbance
    if not isinstance(disturbance, Disturbance):
        raise PendubotError(f"disturbance must be a Disturbance, got "
                            f"{type(disturbance).__name__}")
    imp_obj = Imperfections() if imperfections is None else imperfections
    if not isinstance(imp_obj, Imperfections):
        raise PendubotError(f"imperfections must be an Imperfections, got "
                            f"{type(imperfections).__name__}")
    obs_model, obs_source = observer_model(imp_obj, binding, plant)
    imp = imp_obj.as_array(dt, n_steps, obs_model)
    require_memory(f"the input delay line ({int(imp[IMP_DELAY_STEPS])} steps)",
                   8.0 * imp[IMP_DELAY_STEPS], "shorten input_delay or use a larger dt")
    require_memory(f"the measurement delay line ({int(imp[IMP_MDELAY_SAMPLES])} samples)",
                   32.0 * imp[IMP_MDELAY_SAMPLES],
                   "shorten measurement_delay or use a lower controller_rate")
    ref = binding.reference
    config = {
        "controller": binding.name,
        "duration": None if n_steps is None else n_steps * dt,
        "dt": dt,
        "method": method,
        "x0": x0.tolist(),
        "record_every": r,
        "max_speed": max_speed,
        "disturbance": disturbance.to_dict(),
        "imperfections": imp_obj.to_dict(),
        "controller_period": imp[IMP_CTRL_STEPS] * dt,
        "reference": ref.to_dict(),
        "plant_params": plant.params.to_dict(),
        "design_params": binding.design_params,
    }
    if imp_obj.kalman:
        config["observer"] = {
            "kind": "kalman",
            "model": obs_source,
            "params": obs_model.to_dict(),
            "gain": imp[IMP_OBS_GAIN:IMP_OBS_GAIN + 8].reshape(4, 2).tolist(),
            "substeps": int(imp[IMP_OBS_SUBSTEPS]),
            "process_covariance": list(imp_obj.process_covariance()),
            "measurement_covariance": list(imp_obj.measurement_covariance()),
        }
    return RunSetup(binding, n_steps, dt, _k.METHODS[method], x0, disturbance.as_array(), imp,
                    imperfections, imp_obj.rng_state(), max_speed, r, config)


def observer_model(imperfections: Imperfections, binding: LawBinding, plant: Pendubot):
    """The "kalman" observer's model of a run and where it comes from: ``(params, source)``
    with ``source`` ``"observer_params"`` (given), ``"design"`` (the controller's design
    model) or ``"plant"`` (the plant simulated: the controller has no design model);
    ``(None, None)`` without that observer."""
    if not imperfections.kalman:
        return None, None
    if imperfections.observer_params is not None:
        return imperfections.observer_params, "observer_params"
    if binding.design_params is not None:
        return PendubotParams.from_mapping(binding.design_params,
                                           source=f"controller {binding.name}"), "design"
    return plant.params, "plant"


def simulate(plant: Pendubot, controller, duration: float = DEFAULTS["duration"],
             dt: float = DEFAULTS["dt"], method: str = DEFAULTS["method"], x0=DEFAULTS["x0"],
             disturbance: Disturbance | None = None, record_every: int = DEFAULTS["record_every"],
             max_speed: float = DEFAULTS["max_speed"],
             imperfections: Imperfections | None = None) -> Result:
    """Simulate the closed loop of ``plant`` and ``controller`` with fixed steps (section IV).

    Parameters
    ----------
    plant : Pendubot
        The plant integrated (may differ from the controller's design model: model mismatch).
    controller
        A design such as :class:`~pendubot.TSFuzzyRegulator`, :class:`~pendubot.OpenLoop`
        or :class:`~pendubot.StateFeedback`; a :class:`~pendubot.Controller` or a function
        ``(t, x) -> u`` in Python (called at every controller sample); or a numba law
        (:class:`~pendubot.NumbaLaw`).  Its reference drives ``y_ref``.
    duration : float
        Length of the run [s]; a whole number of steps.
    dt : float
        Fixed step [s]; the paper uses 5e-5 s with Euler.
    method : {"euler", "rk4"}
        Explicit Euler (the paper's) or classical RK4; the torque is held over each step.
    x0 : array_like, shape (4,), or {"upright", "hanging"}
        Initial state ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    disturbance : Disturbance, optional
        Additive shoulder-torque pulses.
    record_every : int
        Keep every ``record_every``-th step in the trajectory (metrics use every step).
    max_speed : float
        A joint speed above this [rad/s], or a non-finite state, ends the run as diverged.
    imperfections : Imperfections, optional
        Torque limit, actuator lag and delay, digital controller rate, encoders, velocity
        estimation (a filtered differentiator or a steady-state Kalman observer, whose model
        is the controller's design model unless ``observer_params`` is given), noise
        (seeded), friction (:mod:`pendubot.simulation.imperfections`); none by default (the
        paper's ideal loop).

    Returns
    -------
    Result
        ``u`` is the controller output, ``tau`` the torque applied to the plant.

    Raises
    ------
    PendubotError
        Bad input, or a user's controller that fails (raises, returns a non-number, NaN or
        inf): the message names the controller and the time; the exception's ``partial``
        attribute holds the run up to then.
    """
    from .simulator import Simulator

    n = step_count(duration, dt)
    r = _record_every(record_every)
    check_trajectory_memory(n // r + 1)
    r = min(r, n + 1)  # the same rows (k = 0 only) with a count the compiled loop can hold
    setup = prepare_run(plant, controller, n, dt, method, x0, disturbance, imperfections,
                        max_speed, r)
    sim = Simulator._from_setup(plant, setup)
    sim._rec = np.empty((n // r + 1, _k.N_REC))
    sim._advance(n)
    return sim._result(final=True, in_place=True)


def result_from_arrays(rec: np.ndarray, acc: np.ndarray, status: int, k_div: int, dt: float,
                       config: dict) -> Result:
    """Wrap one run's recorded rows ``rec`` (nrec, N_REC) and accumulators in a :class:`Result`."""
    return Result(t=rec[:, 0], x=rec[:, 1:5], u=rec[:, 5], tau=rec[:, 6], y_ref=rec[:, 7],
                  status="ok" if status == _k.STATUS_OK else "diverged",
                  diverged_at=None if k_div < 0 else k_div * dt, dt=dt, config=config,
                  _metrics=metrics_from_accumulators(acc, dt, status, k_div),
                  x_meas=rec[:, 8:12])
