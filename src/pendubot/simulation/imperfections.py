r"""Imperfections of a real Pendubot, simulated inside the one compiled loop.

Every imperfection is off by default; :class:`Imperfections` with no arguments leaves the
paper's ideal loop bit for bit as it is.  Per integration step ``k`` (``t_k = k dt``) the loop
of :func:`pendubot.simulation.kernel.loop_body` does:

**Sensing and the controller** (only at controller samples, every ``m`` steps, ``h = m dt``):

1. measurement noise, drawn at each sample: ``q_n = q + sigma_q n``, ``n ~ N(0, 1)``;
2. encoder quantization to the nearest count, ``Delta = 2 pi / counts`` (per joint)::

       q_m = Delta * floor(q_n / Delta + 1/2)

3. velocity: the true ``dq`` (default), or, with ``velocity_cutoff`` ``f_c`` set, filtered
   differencing of the measured angles: a first-order low-pass of cut-off ``f_c`` [Hz],
   discretised exactly for the difference quotient held over the sample::

       v_raw = (q_m[j] - q_m[j-1]) / h,   a = exp(-2 pi f_c h),
       v_hat[j] = v_raw + a (v_hat[j-1] - v_raw)          (v_hat = 0 at the first sample)

   (``f_c = inf`` is plain differencing, ``a = 0``); then ``dq_m = v + sigma_v n``;
4. ``u = law(theta, t_k, x_m, w_k, z, h)``, held (zero-order hold) until the next sample.

**Actuator and plant** (every step): the torque applied over ``[t_k, t_{k+1})`` is::

    u_d   = u(t_k - T_d)             pure delay T_d = n_d dt (a ring buffer; 0 before T_d)
    u_s   = clip(u_d, -tau_max, tau_max)          saturation; or, with a torque
            responsiveness k != 1, u_s = clip(r + k (u_d - r), -tau_max, tau_max), r <- u_s
            (r the previous step's u_s, 0 at the start: the motor's torque moves the
            fraction k of the way to the command per step, overshooting for k > 1)
    s'    = (u_s - s) / T                          first-order lag, s(0) = 0, exactly:
    s_{k+1} = u_s + a (s_k - u_s),  a = exp(-dt / T);  over the step its mean is
    tau_m = u_s + (s_k - u_s) (T / dt) (1 - a)     (-> u_s as T -> 0)
    tau   = tau_m + sigma_tau n_k + d(t_k)         torque noise, disturbance pulses

and the plant (eq. (2)) integrates with joint friction (smooth viscous plus Coulomb,
evaluated at every RK4 stage, in the plant only)::

    tau_f,i = -b_i dq_i - F_c,i tanh(dq_i / eps)      (i = 1, 2)
    ddq = accelerations(p, q, dq, tau + tau_f,1, tau_f,2)

**Random numbers.**  The noise comes from xoshiro256** (Blackman and Vigna, 2018), run in the
compiled loop, with Gaussian deviates by the Box-Muller transform
``n = sqrt(-2 ln(1 - U1)) cos(2 pi U2)`` on 53-bit uniforms ``U = (x >> 11) 2^-53``.  Each
run has two independent streams, seeded from ``numpy.random.SeedSequence(seed)``
(``generate_state(8, uint64)``: words 0-3 seed the measurement stream, 4-7 the torque stream).
A run's noise depends only on its own seed and settings, never on batch size, order or
threads.  At every sample the measurement stream gives four deviates (``q1, q2, dq1, dq2``)
whenever any measurement noise is on; the torque stream gives one per step when
``torque_noise > 0``.

**Parameter array** (:meth:`Imperfections.as_array`, shape ``(N_IMP,)``, float64)::

    index  name                 unit        "off"
    0      IMP_TORQUE_LIMIT     N m         inf
    1      IMP_LAG              s           0
    2      IMP_DELAY_STEPS      steps       0      (T_d / dt, a whole number)
    3      IMP_CTRL_STEPS       steps       1      (controller period / dt, a whole number)
    4, 5   IMP_COUNTS1, 2       counts/rev  0
    6      IMP_VEL_CUTOFF       Hz          0      (0: true velocity; inf: plain differencing)
    7, 8   IMP_SIGMA_Q1, 2      rad         0
    9, 10  IMP_SIGMA_V1, 2      rad/s       0
    11     IMP_SIGMA_TAU        N m         0
    12, 13 IMP_VISCOUS1, 2      N m s/rad   0
    14, 15 IMP_COULOMB1, 2      N m         0
    16     IMP_FRICTION_EPS     rad/s       (smoothing velocity of tanh)
    17     IMP_RESPONSIVENESS   1           1      (the torque responsiveness k)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .._jit import kernel
from ..errors import MAX_STEPS, PendubotError, integer, require_number, show

__all__ = [
    "Imperfections",
    "N_IMP",
    "IMP_TORQUE_LIMIT",
    "IMP_LAG",
    "IMP_DELAY_STEPS",
    "IMP_CTRL_STEPS",
    "IMP_COUNTS1",
    "IMP_COUNTS2",
    "IMP_VEL_CUTOFF",
    "IMP_SIGMA_Q1",
    "IMP_SIGMA_Q2",
    "IMP_SIGMA_V1",
    "IMP_SIGMA_V2",
    "IMP_SIGMA_TAU",
    "IMP_VISCOUS1",
    "IMP_VISCOUS2",
    "IMP_COULOMB1",
    "IMP_COULOMB2",
    "IMP_FRICTION_EPS",
    "IMP_RESPONSIVENESS",
    "STREAM_MEASUREMENT",
    "STREAM_TORQUE",
    "rng_state",
    "standard_normal",
    "next_uniform",
    "whole_steps",
]

IMP_TORQUE_LIMIT = 0
IMP_LAG = 1
IMP_DELAY_STEPS = 2
IMP_CTRL_STEPS = 3
IMP_COUNTS1 = 4
IMP_COUNTS2 = 5
IMP_VEL_CUTOFF = 6
IMP_SIGMA_Q1 = 7
IMP_SIGMA_Q2 = 8
IMP_SIGMA_V1 = 9
IMP_SIGMA_V2 = 10
IMP_SIGMA_TAU = 11
IMP_VISCOUS1 = 12
IMP_VISCOUS2 = 13
IMP_COULOMB1 = 14
IMP_COULOMB2 = 15
IMP_FRICTION_EPS = 16
IMP_RESPONSIVENESS = 17
N_IMP = 18

#: Rows of the per-run generator state array of shape (2, 4), uint64.
STREAM_MEASUREMENT = 0
STREAM_TORQUE = 1

#: Largest actuator lag in steps: beyond it ``1 - exp(-dt / T)`` keeps fewer than 4 digits.
MAX_LAG_STEPS = 1e12


# -- random numbers: xoshiro256** + Box-Muller -----------------------------------------------
@kernel
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@kernel
def next_uniform(state, stream):
    """Next uniform deviate in ``[0, 1)`` of xoshiro256** stream ``stream`` of ``state``.

    ``state`` has shape (nstreams, 4), uint64, and is advanced in place.
    """
    s0 = state[stream, 0]
    s1 = state[stream, 1]
    s2 = state[stream, 2]
    s3 = state[stream, 3]
    result = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    state[stream, 0] = s0
    state[stream, 1] = s1
    state[stream, 2] = s2
    state[stream, 3] = s3
    return float(result >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@kernel
def standard_normal(state, stream):
    """A standard normal deviate, Box-Muller ``sqrt(-2 ln(1 - U1)) cos(2 pi U2)``."""
    u1 = next_uniform(state, stream)
    u2 = next_uniform(state, stream)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


def rng_state(seed: int) -> np.ndarray:
    """Generator state of shape (2, 4), uint64, from ``numpy.random.SeedSequence(seed)``."""
    words = np.random.SeedSequence(int(seed)).generate_state(8, np.uint64)
    state = words.reshape(2, 4).copy()
    for row in state:  # xoshiro must not start from all zeros (probability 2^-256)
        if not row.any():
            row[0] = 1
    return state


# -- validation helpers ------------------------------------------------------------------------
def _number(name: str, value: Any, *, allow_inf: bool = False, positive: bool = False) -> float:
    return require_number(name, value, minimum=0.0, strict=positive, allow_inf=allow_inf)


def _pair(name: str, value: Any) -> tuple[float, float]:
    if isinstance(value, (str, bytes, dict)) or np.ndim(value) == 0:
        v = _number(name, value)
        return (v, v)
    vals = list(np.asarray(value, dtype=object).ravel())
    if len(vals) != 2 or np.ndim(value) != 1:
        raise PendubotError(f"{name} needs one value or two (joint 1, joint 2), got {value!r}")
    return (_number(f"{name} of joint 1", vals[0]), _number(f"{name} of joint 2", vals[1]))


def _counts(value: Any) -> tuple[int, int]:
    scalar = isinstance(value, (str, bytes, dict)) or np.ndim(value) == 0
    vals = [value, value] if scalar else list(np.asarray(value, dtype=object).ravel())
    if len(vals) != 2 or (not scalar and np.ndim(value) != 1):
        raise PendubotError(f"encoder_counts needs one value or two (joint 1, joint 2), got {value!r}")
    out = []
    for v in vals:
        if v is None:
            v = 0
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= 2 ** 52:
            raise PendubotError(f"encoder counts per revolution must be whole numbers from 0 "
                                f"(no quantization) to 2**52, got {show(value)}")
        out.append(int(v))
    return (out[0], out[1])


def whole_steps(name: str, seconds: float, dt: float) -> int:
    """``seconds / dt`` as a whole number of steps; refuses a non-multiple with ``name`` and a
    count beyond :data:`pendubot.errors.MAX_STEPS` (it would overflow the loop's counters)."""
    ratio = seconds / dt
    if not ratio <= MAX_STEPS:
        raise PendubotError(f"{name} {seconds:g} s is {ratio:.3g} steps of dt = {dt:g} s, more "
                            f"than the {MAX_STEPS:.3g} (2**53) a run can count")
    n = int(round(ratio))
    if abs(n * dt - seconds) > 1e-9 * max(seconds, dt):
        raise PendubotError(f"{name} {seconds:g} s is not a whole number of steps dt = {dt:g} s")
    return n


@dataclass(frozen=True)
class Imperfections:
    """Imperfections of a real plant and controller (module docstring), all off by default.

    Pair fields accept one number (both joints) or two (joint 1, joint 2).

    Attributes
    ----------
    torque_limit : float
        Shoulder torque saturation ``tau_max`` [N m], > 0; ``inf`` for none.
    actuator_lag : float
        Time constant ``T`` of the first-order actuator lag [s], >= 0; 0 for none.
    input_delay : float
        Pure input delay ``T_d`` [s], >= 0, a whole number of steps ``dt``.
    controller_rate : float or None
        Sampling rate of the digital controller [Hz] (zero-order hold); its period must be a
        whole number of steps ``dt`` and not longer than the run.  None: every step.
    encoder_counts : (int, int)
        Encoder counts per revolution per joint; 0 for exact angles.
    velocity_cutoff : float or None
        Cut-off of the velocity estimator's low-pass [Hz] (filtered differencing of the
        measured angles at the controller rate); ``inf`` for plain differencing; None to
        measure the true velocity.
    angle_noise : (float, float)
        Standard deviation of Gaussian angle noise per joint [rad].
    velocity_noise : (float, float)
        Standard deviation of Gaussian velocity noise per joint [rad/s].
    torque_noise : float
        Standard deviation of Gaussian shoulder-torque noise, drawn every step [N m].
    viscous_friction : (float, float)
        Viscous friction coefficients ``b_i`` [N m s/rad].
    coulomb_friction : (float, float)
        Coulomb friction levels ``F_c,i`` [N m].
    friction_smoothing : float
        ``eps`` of ``tanh(dq / eps)`` [rad/s], > 0.
    torque_responsiveness : float
        ``k`` of the motor's response per step, ``u_s = clip(r + k (u_d - r))`` with ``r``
        the previous step's torque (module docstring), ``0 < k <= 2``: 1 for none (the
        command at once), below 1 sluggish, above 1 overshooting (2: an undamped
        alternation about the command).  The torque responsiveness of the double_pendulum
        project's robustness benchmark (:mod:`pendubot.analysis.robustness_swingup`).
    seed : int
        Seed (>= 0) of the noise generators.
    """

    torque_limit: float = math.inf
    actuator_lag: float = 0.0
    input_delay: float = 0.0
    controller_rate: float | None = None
    encoder_counts: tuple[int, int] = (0, 0)
    velocity_cutoff: float | None = None
    angle_noise: tuple[float, float] = (0.0, 0.0)
    velocity_noise: tuple[float, float] = (0.0, 0.0)
    torque_noise: float = 0.0
    viscous_friction: tuple[float, float] = (0.0, 0.0)
    coulomb_friction: tuple[float, float] = (0.0, 0.0)
    friction_smoothing: float = 0.01
    torque_responsiveness: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731
        set_("torque_limit", _number("torque_limit", self.torque_limit, allow_inf=True,
                                     positive=True))
        set_("actuator_lag", _number("actuator_lag", self.actuator_lag))
        set_("input_delay", _number("input_delay", self.input_delay))
        if self.controller_rate is not None:
            set_("controller_rate", _number("controller_rate", self.controller_rate, positive=True))
        set_("encoder_counts", _counts(self.encoder_counts))
        if self.velocity_cutoff is not None:
            set_("velocity_cutoff", _number("velocity_cutoff", self.velocity_cutoff,
                                            allow_inf=True, positive=True))
        for name in ("angle_noise", "velocity_noise", "viscous_friction", "coulomb_friction"):
            set_(name, _pair(name, getattr(self, name)))
        set_("torque_noise", _number("torque_noise", self.torque_noise))
        set_("friction_smoothing", _number("friction_smoothing", self.friction_smoothing,
                                           positive=True))
        k = require_number("torque_responsiveness", self.torque_responsiveness, minimum=0.0,
                           strict=True)
        if k > 2.0:
            raise PendubotError(f"torque_responsiveness must be in (0, 2] (above 2 the motor's "
                                f"torque diverges from the command), got {show(k)}")
        set_("torque_responsiveness", k)
        set_("seed", integer("seed", self.seed, minimum=0))

    @classmethod
    def none(cls) -> "Imperfections":
        """The ideal plant and controller of the paper."""
        return cls()

    @classmethod
    def from_dict(cls, data: dict) -> "Imperfections":
        """Build from a mapping of field names (as written by :meth:`to_dict`: ``"inf"`` is
        read back as infinity for ``torque_limit`` and ``velocity_cutoff``).

        The one reader of user-given imperfections (scenario files, campaign settings):
        unknown keys, a value that is a table, and every bad value are a
        :class:`PendubotError` naming the key.
        """
        if not isinstance(data, dict):
            raise PendubotError(f"imperfections must be a table of fields, got {show(data)}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(show(k) for k in data if k not in known)
        if unknown:
            raise PendubotError(f"unknown imperfection(s) {', '.join(unknown)}; "
                                f"known: {', '.join(sorted(known))}")
        kw = {}
        for k, v in data.items():
            if isinstance(v, dict):
                raise PendubotError(f"imperfection {k} must be a value, got a table {show(v)}")
            if isinstance(v, str) and v == "inf" and k in ("torque_limit", "velocity_cutoff"):
                v = math.inf
            kw[k] = v
        return cls(**kw)

    @property
    def ideal(self) -> bool:
        """True if every imperfection is off (``seed`` and ``friction_smoothing`` then do not
        matter)."""
        keep = {"seed": self.seed, "friction_smoothing": self.friction_smoothing}
        return self == Imperfections(**keep)

    def controller_steps(self, dt: float) -> int:
        """Controller period in steps of ``dt`` (1 without ``controller_rate``)."""
        if self.controller_rate is None:
            return 1
        period = 1.0 / self.controller_rate
        if period < dt * (1 - 1e-9):
            raise PendubotError(f"controller_rate {self.controller_rate:g} Hz is faster than the "
                                f"integration rate 1 / dt = {1.0 / dt:g} Hz")
        return whole_steps(f"controller period 1 / ({self.controller_rate:g} Hz) =", period, dt)

    def as_array(self, dt: float, n_steps: int | None = None) -> np.ndarray:
        """The flat parameter array of the module docstring, shape ``(N_IMP,)``.

        Parameters
        ----------
        dt : float
            Integration step [s]: delay and controller period are counted in steps.
        n_steps : int, optional
            Steps of the run; a controller period longer than the run is refused.

        Raises
        ------
        PendubotError
            A delay or a controller period that is not a whole number of steps, a
            controller faster than ``1 / dt`` or slower than the run.
        """
        a = np.zeros(N_IMP)
        a[IMP_TORQUE_LIMIT] = self.torque_limit
        a[IMP_LAG] = self.actuator_lag
        if self.actuator_lag > MAX_LAG_STEPS * dt:
            raise PendubotError(f"actuator_lag {self.actuator_lag:g} s is more than "
                                f"{MAX_LAG_STEPS:g} steps dt = {dt:g} s: the exact lag update "
                                "(module docstring) loses all precision there; use a lag "
                                "below that (a lag this long passes no torque at all)")
        nd = whole_steps("input_delay", self.input_delay, dt)
        if n_steps is not None and nd > n_steps:
            raise PendubotError(f"input_delay {self.input_delay:g} s is longer than the run "
                                f"({n_steps * dt:g} s): no command would reach the plant")
        a[IMP_DELAY_STEPS] = nd
        m = self.controller_steps(dt)
        if n_steps is not None and m > n_steps:
            raise PendubotError(f"controller period 1 / ({self.controller_rate:g} Hz) = "
                                f"{1.0 / self.controller_rate:g} s is longer than the run "
                                f"({n_steps * dt:g} s)")
        a[IMP_CTRL_STEPS] = m
        a[IMP_COUNTS1], a[IMP_COUNTS2] = self.encoder_counts
        a[IMP_VEL_CUTOFF] = 0.0 if self.velocity_cutoff is None else self.velocity_cutoff
        a[IMP_SIGMA_Q1], a[IMP_SIGMA_Q2] = self.angle_noise
        a[IMP_SIGMA_V1], a[IMP_SIGMA_V2] = self.velocity_noise
        a[IMP_SIGMA_TAU] = self.torque_noise
        a[IMP_VISCOUS1], a[IMP_VISCOUS2] = self.viscous_friction
        a[IMP_COULOMB1], a[IMP_COULOMB2] = self.coulomb_friction
        a[IMP_FRICTION_EPS] = self.friction_smoothing
        a[IMP_RESPONSIVENESS] = self.torque_responsiveness
        return a

    def rng_state(self) -> np.ndarray:
        """Generator state of shape (2, 4), uint64, for this ``seed`` (module docstring)."""
        return rng_state(self.seed)

    def to_dict(self) -> dict:
        """JSON-friendly description (``inf`` as the string ``"inf"``)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = list(v)
            elif isinstance(v, float) and math.isinf(v):
                v = "inf"
            out[f.name] = v
        return out
