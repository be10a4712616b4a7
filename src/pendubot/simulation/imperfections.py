r"""Imperfections of a real Pendubot, simulated inside the one compiled loop.

Every imperfection is off by default; :class:`Imperfections` with no arguments leaves the
paper's ideal loop bit for bit as it is.  :meth:`Imperfections.as_array` gives the row of
parameters the loop reads (its slots are tabled there).  Per integration step ``k``
(``t_k = k dt``) the loop of :func:`pendubot.simulation.kernel.loop_body` does the following;
the equations of each stage, with their references, are in the docstring of the function named:

1. at a controller sample (every ``m`` steps, ``h = m dt``), the sensors
   (:func:`pendubot.simulation.kernel.sense`): measurement noise, encoder quantization, the
   velocity (the true one, the ``"differentiator"``, or the ``"kalman"`` observer,
   ``kernel._observe`` with the gain of :func:`kalman_gain`), velocity noise, the
   ``"lowpass"`` filter; then the measurement delay
   (:func:`pendubot.simulation.kernel.delay_measurement`); then the law,
   ``u = law(theta, t_k, x_m, w_k, z, h)``, held (zero-order hold) until the next sample;
2. at every step, the actuator (:func:`pendubot.simulation.kernel.actuate`): input delay,
   torque responsiveness, saturation, first-order lag, torque noise; then the disturbance
   pulses;
3. the plant (eq. (2)) with joint friction (``kernel._friction``).

The noise: xoshiro256** and Box-Muller (:func:`standard_normal`), two streams per run seeded
from its ``seed`` (:func:`rng_state`).  Design notes and measured costs:
``docs/design/simulation.md``, "Imperfections" and "Packs".
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .._jit import bits_float, float_bits, kernel
from ..model.trig import sincos_reduced
from ..errors import MAX_STEPS, PendubotError, integer, require_number, show

__all__ = [
    "Imperfections",
    "N_IMP",
    "IMP_TORQUE_LIMIT",
    "IMP_LAG",
    "IMP_DELAY_STEPS",
    "IMP_MDELAY_SAMPLES",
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
    "IMP_OBSERVER",
    "IMP_OBS_SUBSTEPS",
    "IMP_OBS_P",
    "IMP_OBS_GAIN",
    "OBSERVERS",
    "OBS_KALMAN",
    "OBS_LOWPASS",
    "DEFAULT_PROCESS_COVARIANCE",
    "OBS_MAX_SUBSTEP",
    "kalman_gain",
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
IMP_OBSERVER = 18
IMP_OBS_SUBSTEPS = 19
IMP_OBS_P = 20  # 8 slots
IMP_OBS_GAIN = 28  # 8 slots, L (4, 2) row-major
IMP_MDELAY_SAMPLES = 36
N_IMP = 37

#: The velocity observers of ``Imperfections.velocity_observer`` (None: the true velocity).
OBSERVERS = ("differentiator", "kalman", "lowpass")
#: ``IMP_OBSERVER`` of the "kalman" observer and of the "lowpass" filter.
OBS_KALMAN = 1
OBS_LOWPASS = 2
#: Default process-noise covariance of the "kalman" observer per joint [(rad/s^2)^2]: an
#: acceleration disturbance of standard deviation 10 rad/s^2 held over each sample, enough
#: to absorb a 20 % error of the model's masses and inertias (docs/robustness.md).
DEFAULT_PROCESS_COVARIANCE = 100.0
#: Longest Euler sub-step of the observer's prediction [s]: ``n_o = ceil(h / OBS_MAX_SUBSTEP)``.
OBS_MAX_SUBSTEP = 1e-3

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
def xoshiro_next(s0, s1, s2, s3):
    """One step of xoshiro256** (Blackman and Vigna, 2018) from the state words ``s0 .. s3``
    (uint64): ``(U, s0, s1, s2, s3)``, ``U`` the 53-bit uniform ``(x >> 11) 2^-53`` in
    ``[0, 1)`` of its output ``x``, and the new state."""
    result = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    return float(result >> np.uint64(11)) * (1.0 / 9007199254740992.0), s0, s1, s2, s3


@kernel
def next_uniform(state, stream):
    """Next uniform deviate in ``[0, 1)`` of xoshiro256** stream ``stream`` of ``state``.

    ``state`` has shape (nstreams, 4), uint64, and is advanced in place.
    """
    u, s0, s1, s2, s3 = xoshiro_next(state[stream, 0], state[stream, 1], state[stream, 2],
                                     state[stream, 3])
    state[stream, 0] = s0
    state[stream, 1] = s1
    state[stream, 2] = s2
    state[stream, 3] = s3
    return u


# e_log.c (fdlibm): log(1 + f) = f - f^2 / 2 + s (f^2 / 2 + R(s^2)), s = f / (2 + f)
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01


@kernel
def log_positive(x):
    """``ln x`` for a positive normal float64 ``x`` (``2^-1022 <= x < inf``), branch-free.

    fdlibm's ``e_log.c`` (Sun Microsystems, 1993) as musl's ``log.c`` writes it, without the
    branches for zero, negative, subnormal and non-finite ``x``: ``x = 2^k (1 + f)`` with
    ``1 + f`` in ``[sqrt(2)/2, sqrt(2))`` from the bits, then the minimax polynomial
    ``Lg1 .. Lg7`` in ``s = f / (2 + f)``.  Within 1 ulp of the C library's
    (``tests/test_imperfections.py``); unlike a call of it, a loop over independent values
    vectorizes.
    """
    u = float_bits(x)
    hx = (u >> 32) + (0x3ff00000 - 0x3fe6a09e)  # the high word, 1 + f moved to [sqrt(2)/2, ..)
    k = (hx >> 20) - 0x3ff
    hx = (hx & 0x000fffff) + 0x3fe6a09e
    m = bits_float((hx << 32) | (u & 0xffffffff))
    f = m - 1.0
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    dk = float(k)
    return s * (hfsq + (t2 + t1)) + dk * _LN2_LO - hfsq + f + dk * _LN2_HI


@kernel
def box_muller(u1, u2):
    """The standard normal deviate ``sqrt(-2 ln(1 - U1)) cos(2 pi U2)`` of two uniforms in
    ``[0, 1)`` (Box and Muller, 1958), with fdlibm's branch-free logarithm
    (:func:`log_positive`; ``1 - U1`` is in ``[2^-53, 1]``) and cosine
    (:func:`pendubot.model.trig.sincos_reduced`; ``2 pi U2 < 2 pi``), each within 1 ulp of
    the C library's, so that a loop over the lanes of a pack vectorizes."""
    _, c = sincos_reduced(2.0 * math.pi * u2)
    return math.sqrt(-2.0 * log_positive(1.0 - u1)) * c


@kernel
def standard_normal(state, stream):
    """A standard normal deviate from stream ``stream`` of ``state``: :func:`box_muller` of
    its next two uniforms.

    The noise of the imperfections comes from xoshiro256** (Blackman and Vigna, 2018;
    :func:`xoshiro_next`), run in the compiled loop, with Gaussian deviates by the Box-Muller
    transform (Box and Muller, 1958; :func:`box_muller`, the equation there; the logarithm and
    the cosine by fdlibm's branch-free algorithms, :func:`log_positive` and
    :func:`pendubot.model.trig.sincos_reduced`, so that the packs draw their lanes' deviates in
    SIMD instructions) on 53-bit uniforms (:func:`next_uniform`).  The streams and their
    seeding: :func:`rng_state`.
    """
    u1 = next_uniform(state, stream)
    u2 = next_uniform(state, stream)
    return box_muller(u1, u2)


def rng_state(seed: int) -> np.ndarray:
    """Generator state of shape (2, 4), uint64, from ``numpy.random.SeedSequence(seed)``.

    Each run has two independent streams (rows :data:`STREAM_MEASUREMENT` and
    :data:`STREAM_TORQUE`), seeded from ``numpy.random.SeedSequence(seed)``
    (``generate_state(8, uint64)``: words 0-3 seed the measurement stream, 4-7 the torque
    stream).  A run's noise depends only on its own seed and settings, never on batch size,
    order or threads.  At every sample the measurement stream gives four deviates
    (``q1, q2, dq1, dq2``) whenever any measurement noise is on
    (:func:`pendubot.simulation.kernel.measurement_deviates`); the torque stream gives one per
    sample when ``torque_noise > 0``, held over the sample's steps like the command
    (:func:`pendubot.simulation.kernel.torque_deviate`).  The deviates: :func:`standard_normal`.
    """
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


def _covariance(name: str, value: Any) -> tuple[float, float] | None:
    """A diagonal covariance (one value for both joints, or two): None, or numbers > 0."""
    if value is None:
        return None
    if isinstance(value, (str, bytes, dict)) or np.ndim(value) == 0:
        v = require_number(name, value, minimum=0.0, strict=True)
        return (v, v)
    vals = list(np.asarray(value, dtype=object).ravel())
    if len(vals) != 2 or np.ndim(value) != 1:
        raise PendubotError(f"{name} needs one value or two (joint 1, joint 2), got {value!r}")
    return tuple(require_number(f"{name} of joint {j + 1}", v, minimum=0.0, strict=True)
                 for j, v in enumerate(vals))  # type: ignore[return-value]


def _observer_params(value: Any):
    """``observer_params``: None, or a :class:`~pendubot.PendubotParams` (from a mapping)."""
    from ..model import PendubotParams

    if value is None or isinstance(value, PendubotParams):
        return value
    if isinstance(value, Mapping):
        try:
            return PendubotParams.from_mapping(value, source="observer_params")
        except PendubotError as exc:
            msg = str(exc)
            raise PendubotError(msg if "observer_params" in msg
                                else f"observer_params: {msg}") from None
    raise PendubotError(f"observer_params must be a PendubotParams or a table of its fields, "
                        f"got {show(value)}")


def _check_nyquist(cutoff: float | None, rate: float, what: str) -> None:
    """Refuse a finite ``velocity_cutoff`` above the Nyquist rate ``rate / 2`` of ``what``."""
    if cutoff is not None and math.isfinite(cutoff) and cutoff > 0.5 * rate * (1 + 1e-12):
        raise PendubotError(f"velocity_cutoff {cutoff:g} Hz is above the Nyquist rate "
                            f"{0.5 * rate:g} Hz of {what}: use at most {0.5 * rate:g} Hz, "
                            f"or inf for plain differencing")


def _discretise(A: np.ndarray, B: np.ndarray, G: np.ndarray, h: float):
    """Zero-order hold of ``dx = A x + B u + G w``: ``(A_d, B_d, G_d)`` from one matrix
    exponential (Van Loan's block form)."""
    from scipy.linalg import expm

    n, nb, ng = A.shape[0], B.shape[1], G.shape[1]
    M = np.zeros((n + nb + ng, n + nb + ng))
    M[:n, :n] = A
    M[:n, n:n + nb] = B
    M[:n, n + nb:] = G
    E = expm(M * h)
    return E[:n, :n], E[:n, n:n + nb], E[:n, n + nb:]


@functools.lru_cache(maxsize=256)
def _kalman_gain_cached(p: tuple, h: float, process: tuple, measurement: tuple) -> np.ndarray:
    import control as ct

    from ..model import Pendubot, PendubotParams

    plant = Pendubot(PendubotParams.from_array(np.array(p)))
    A, B = plant.linearize((0.5 * math.pi, 0.0, 0.0, 0.0))
    G = np.zeros((4, 2))
    G[2, 0] = G[3, 1] = 1.0
    Ad, _, Gd = _discretise(A, B, G, h)
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    W = np.diag(process)
    V = np.diag(measurement)
    try:
        _, P, _ = ct.dlqe(Ad, Gd, C, W, V)
    except Exception as exc:  # noqa: BLE001 - python-control's error types vary by version
        raise PendubotError(f"velocity_observer 'kalman': no steady-state Kalman gain for "
                            f"these covariances at h = {h:g} s ({type(exc).__name__}: "
                            f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    P = np.asarray(P, dtype=float)
    L = P @ C.T @ np.linalg.inv(C @ P @ C.T + V)
    if not np.all(np.isfinite(L)):
        raise PendubotError(f"velocity_observer 'kalman': the Kalman gain at h = {h:g} s is "
                            "not finite; use larger covariances")
    L.setflags(write=False)
    return L


def kalman_gain(params, h: float, process, measurement) -> np.ndarray:
    """Gain ``L`` (4, 2) of the "kalman" observer's measurement update (``kernel._observe``).

    ``L`` (4 x 2) is the gain of the measurement update of the steady-state Kalman filter
    (D. Simon, *Optimal State Estimation*, Wiley 2006, chapter 7),
    ``L = P C^T (C P C^T + V)^-1``, with ``P`` the steady-state prior covariance: the
    stabilising solution of the discrete Riccati equation (:func:`control.dlqe`) of::

        x[j+1] = A_d x[j] + B_d u[j] + G_d w[j],    y[j] = C x[j] + v[j],
        A_d = expm(A h),  [B_d G_d] = int_0^h expm(A s) ds [B  (0; I)]

    (``(A, B)`` = :meth:`pendubot.Pendubot.linearize` of ``params`` at ``(pi/2, 0, 0, 0)``,
    zero-order hold, ``_discretise``: ``w`` is an acceleration disturbance held over the
    sample; ``C = [I 0]``).  Its covariances: ``W = diag(process)`` [(rad/s^2)^2], by default
    (``observer_process_covariance`` None) :data:`DEFAULT_PROCESS_COVARIANCE` = 100 per
    joint; ``V = diag(measurement)`` [rad^2], by default (``observer_measurement_covariance``
    None) ``Delta^2 / 12 + sigma_q^2`` per joint (the quantization error's and the noise's
    variance, :meth:`Imperfections.measurement_covariance`; a joint with neither needs it
    given).

    Parameters
    ----------
    params : PendubotParams
        The observer's model.
    h : float
        Controller period [s].
    process, measurement : (float, float)
        Diagonals of ``W`` [(rad/s^2)^2] and ``V`` [rad^2].
    """
    p = tuple(float(v) for v in params.as_array())
    return np.array(_kalman_gain_cached(p, float(h), tuple(map(float, process)),
                                        tuple(map(float, measurement))))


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
    """Imperfections of a real plant and controller, all off by default.

    The loop applies them in the order of the module docstring of
    :mod:`pendubot.simulation.imperfections`, which names the function whose docstring holds
    the equations of each.

    Pair fields accept one number (both joints) or two (joint 1, joint 2).

    Attributes
    ----------
    torque_limit : float
        Shoulder torque saturation ``tau_max`` [N m], > 0; ``inf`` for none.
    actuator_lag : float
        Time constant ``T`` of the first-order actuator lag [s], >= 0; 0 for none.
    input_delay : float
        Pure input delay ``T_d`` [s], >= 0, a whole number of steps ``dt``.
    measurement_delay : float
        Pure delay ``T_m`` of the measurement [s], >= 0, a whole number of controller
        periods (:func:`pendubot.simulation.kernel.delay_measurement`): the law at ``t_j``
        reads the sensors' output of ``t_j - T_m`` (the double_pendulum project's delay).
    controller_rate : float or None
        Sampling rate of the digital controller [Hz] (zero-order hold); its period must be a
        whole number of steps ``dt`` and not longer than the run.  None: every step.
    encoder_counts : (int, int)
        Encoder counts per revolution per joint; 0 for exact angles.
    velocity_cutoff : float or None
        Cut-off of the velocity estimator's low-pass [Hz] (filtered differencing of the
        measured angles at the controller rate, or the ``"lowpass"`` filter of the measured
        velocity), at most the controller's Nyquist rate (half of ``controller_rate``, or of
        ``1 / dt``); ``inf`` for plain differencing (or no filtering); None to measure the
        true velocity.  Alone it selects ``"differentiator"``.
    velocity_observer : {None, "differentiator", "kalman", "lowpass"}
        How the controller's velocities are obtained (:func:`pendubot.simulation.kernel.sense`,
        the equations there): None the
        true velocity (or, with ``velocity_cutoff``, the differentiator, as before);
        ``"differentiator"`` filtered differencing (needs ``velocity_cutoff``);
        ``"kalman"`` the steady-state extended Kalman observer on the measured angles and
        the applied torque; ``"lowpass"`` a first-order low-pass filter of the measured,
        noisy velocity (needs ``velocity_cutoff``).
    observer_process_covariance : (float, float) or None
        ``"kalman"``: diagonal of the process-noise covariance ``W``, an acceleration
        disturbance [(rad/s^2)^2] per joint, > 0; None for
        :data:`DEFAULT_PROCESS_COVARIANCE`.
    observer_measurement_covariance : (float, float) or None
        ``"kalman"``: diagonal of the measurement-noise covariance ``V`` [rad^2] per joint,
        > 0; None for ``Delta^2 / 12 + sigma_q^2`` (a joint with neither encoder counts nor
        angle noise then needs it given).
    observer_params : PendubotParams or None
        ``"kalman"``: the observer's model (a mapping of its fields is read too); None for
        the controller's design model, else the plant simulated.
    angle_noise : (float, float)
        Standard deviation of Gaussian angle noise per joint [rad].
    velocity_noise : (float, float)
        Standard deviation of Gaussian velocity noise per joint [rad/s].
    torque_noise : float
        Standard deviation of Gaussian shoulder-torque noise [N m], added to the applied
        torque: a new deviate at each controller sample, held until the next (as the
        command is; at every step when the controller runs at every step).
    viscous_friction : (float, float)
        Viscous friction coefficients ``b_i`` [N m s/rad].
    coulomb_friction : (float, float)
        Coulomb friction levels ``F_c,i`` [N m].
    friction_smoothing : float
        ``eps`` of ``tanh(dq / eps)`` [rad/s], > 0.
    torque_responsiveness : float
        ``k`` of the motor's response per step, ``u_s = clip(r + k (u_d - r))`` with ``r``
        the previous step's torque (:func:`pendubot.simulation.kernel.actuate`),
        ``0 < k <= 2``: 1 for none (the
        command at once), below 1 sluggish, above 1 overshooting (2: an undamped
        alternation about the command).  The torque responsiveness of the double_pendulum
        project's robustness benchmark (:mod:`pendubot.analysis.robustness_swingup`).
    seed : int
        Seed (>= 0) of the noise generators.
    """

    torque_limit: float = math.inf
    actuator_lag: float = 0.0
    input_delay: float = 0.0
    measurement_delay: float = 0.0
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
    velocity_observer: str | None = None
    observer_process_covariance: tuple[float, float] | None = None
    observer_measurement_covariance: tuple[float, float] | None = None
    observer_params: Any = None

    def __post_init__(self) -> None:
        set_ = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731
        set_("torque_limit", _number("torque_limit", self.torque_limit, allow_inf=True,
                                     positive=True))
        set_("actuator_lag", _number("actuator_lag", self.actuator_lag))
        set_("input_delay", _number("input_delay", self.input_delay))
        set_("measurement_delay", _number("measurement_delay", self.measurement_delay))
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
        self._check_observer(set_)

    def _check_observer(self, set_) -> None:
        """Validate the velocity observer's settings (one :class:`PendubotError` each)."""
        obs = self.velocity_observer
        if obs is not None and (not isinstance(obs, str) or obs not in OBSERVERS):
            raise PendubotError(f"unknown velocity_observer {show(obs)}; use one of "
                                f"{', '.join(OBSERVERS)} (or None: the true velocity)")
        if self.controller_rate is not None:
            rate = self.controller_rate
            _check_nyquist(self.velocity_cutoff, rate,
                           f"the {rate:g} Hz controller (half of controller_rate)")
        if obs == "differentiator" and self.velocity_cutoff is None:
            raise PendubotError("velocity_observer 'differentiator' needs velocity_cutoff "
                                "(its low-pass cut-off in Hz; inf for plain differencing)")
        if obs == "lowpass" and self.velocity_cutoff is None:
            raise PendubotError("velocity_observer 'lowpass' needs velocity_cutoff (the "
                                "filter's cut-off in Hz)")
        if obs == "kalman" and self.velocity_cutoff is not None:
            raise PendubotError("velocity_cutoff is the differentiator's setting; "
                                "velocity_observer 'kalman' does not use it (drop one)")
        set_("observer_process_covariance",
             _covariance("observer_process_covariance", self.observer_process_covariance))
        set_("observer_measurement_covariance",
             _covariance("observer_measurement_covariance",
                         self.observer_measurement_covariance))
        set_("observer_params", _observer_params(self.observer_params))
        if obs != "kalman":
            for name in ("observer_process_covariance", "observer_measurement_covariance",
                         "observer_params"):
                if getattr(self, name) is not None:
                    raise PendubotError(f"{name} is a setting of velocity_observer 'kalman', "
                                        f"which is not selected (velocity_observer = "
                                        f"{show(obs)})")
            return
        if self.observer_measurement_covariance is None:
            for j in range(2):
                if self.encoder_counts[j] == 0 and self.angle_noise[j] == 0.0:
                    raise PendubotError(
                        f"velocity_observer 'kalman' sets its measurement covariance from the "
                        f"encoder resolution and the angle noise, and joint {j + 1} has "
                        f"neither: give encoder_counts, angle_noise or "
                        f"observer_measurement_covariance")

    @property
    def kalman(self) -> bool:
        """True if the velocities come from the "kalman" observer."""
        return self.velocity_observer == "kalman"

    def process_covariance(self) -> tuple[float, float]:
        """Diagonal of the "kalman" observer's ``W`` [(rad/s^2)^2] (:func:`kalman_gain`)."""
        if self.observer_process_covariance is not None:
            return self.observer_process_covariance
        return (DEFAULT_PROCESS_COVARIANCE, DEFAULT_PROCESS_COVARIANCE)

    def measurement_covariance(self) -> tuple[float, float]:
        """Diagonal of the "kalman" observer's ``V`` [rad^2]: given, else
        ``Delta^2 / 12 + sigma_q^2`` per joint (:func:`kalman_gain`)."""
        if self.observer_measurement_covariance is not None:
            return self.observer_measurement_covariance
        out = []
        for c, s in zip(self.encoder_counts, self.angle_noise):
            d = 2.0 * math.pi / c if c > 0 else 0.0
            out.append(d * d / 12.0 + s * s)
        return (out[0], out[1])

    @classmethod
    def none(cls) -> "Imperfections":
        """The ideal plant and controller of the paper."""
        return cls()

    @classmethod
    def from_dict(cls, data: dict) -> "Imperfections":
        """Build from a mapping of field names (as written by :meth:`to_dict`: ``"inf"`` is
        read back as infinity for ``torque_limit`` and ``velocity_cutoff``;
        ``observer_params`` is a table of :class:`~pendubot.PendubotParams` fields).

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
            if isinstance(v, dict) and k != "observer_params":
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

    def observer_model(self, model=None):
        """The "kalman" observer's model: ``observer_params``, else ``model`` (the caller's
        default: the controller's design model, else the plant), else None."""
        return self.observer_params if self.observer_params is not None else model

    def observer_substeps(self, dt: float) -> int:
        """Euler sub-steps ``n_o = ceil(h / OBS_MAX_SUBSTEP)`` of the observer's prediction."""
        h = self.controller_steps(dt) * dt
        return max(1, math.ceil(h / OBS_MAX_SUBSTEP * (1 - 1e-12)))

    def observer_gain(self, dt: float, model=None) -> np.ndarray:
        """Gain ``L`` (4, 2) of the "kalman" observer at the controller period for step ``dt``
        (:func:`kalman_gain`) with the model :meth:`observer_model` ``(model)``."""
        params = self.observer_model(model)
        if params is None:
            raise PendubotError("velocity_observer 'kalman' needs a model: observer_params, "
                                "or a controller with a design model")
        return kalman_gain(params, self.controller_steps(dt) * dt, self.process_covariance(),
                           self.measurement_covariance())

    def as_array(self, dt: float, n_steps: int | None = None, model=None) -> np.ndarray:
        """The flat parameter array the compiled loop reads, shape ``(N_IMP,)``, float64.

        Its slots (the ``IMP_*`` constants of :mod:`pendubot.simulation.imperfections`)::

            index  name                unit        "off"
            0      IMP_TORQUE_LIMIT    N m         inf
            1      IMP_LAG             s           0
            2      IMP_DELAY_STEPS     steps       0    (T_d / dt, a whole number)
            3      IMP_CTRL_STEPS      steps       1    (controller period / dt, a whole number)
            4, 5   IMP_COUNTS1, 2      counts/rev  0
            6      IMP_VEL_CUTOFF      Hz          0    (0: true velocity; inf: plain differencing)
            7, 8   IMP_SIGMA_Q1, 2     rad         0
            9, 10  IMP_SIGMA_V1, 2     rad/s       0
            11     IMP_SIGMA_TAU       N m         0
            12, 13 IMP_VISCOUS1, 2     N m s/rad   0
            14, 15 IMP_COULOMB1, 2     N m         0
            16     IMP_FRICTION_EPS    rad/s       (smoothing velocity of tanh)
            17     IMP_RESPONSIVENESS  1           1    (the torque responsiveness k)
            18     IMP_OBSERVER        1           0    (1: the "kalman" observer; 2: "lowpass";
                                                         0: slot 6 says)
            19     IMP_OBS_SUBSTEPS    1           0    (its Euler sub-steps n_o per sample)
            20-27  IMP_OBS_P           (8,)        0    (its model, PendubotParams.as_array order)
            28-35  IMP_OBS_GAIN        (4, 2)      0    (its gain L, row-major: L[i, j] at 28+2i+j)
            36     IMP_MDELAY_SAMPLES  samples     0    (T_m / h, a whole number)

        (``velocity_observer="differentiator"`` is slot 6 > 0 with slot 18 = 0, as before;
        ``"lowpass"`` slot 6 its cut-off with slot 18 = 2.)

        Parameters
        ----------
        dt : float
            Integration step [s]: delay and controller period are counted in steps.
        n_steps : int, optional
            Steps of the run; a controller period longer than the run is refused.
        model : PendubotParams, optional
            The "kalman" observer's default model (the controller's design model, else the
            plant: :func:`pendubot.simulation.simulate.prepare_run` gives it);
            ``observer_params`` takes precedence.  Without either, the observer's model and
            gain slots are NaN (a check of the settings only: such an array does not run).

        Raises
        ------
        PendubotError
            A delay or a controller period that is not a whole number of steps, a
            controller faster than ``1 / dt`` or slower than the run, a ``velocity_cutoff``
            above the controller's Nyquist rate, a "kalman" observer without a gain.
        """
        a = np.zeros(N_IMP)
        a[IMP_TORQUE_LIMIT] = self.torque_limit
        a[IMP_LAG] = self.actuator_lag
        if self.actuator_lag > MAX_LAG_STEPS * dt:
            raise PendubotError(f"actuator_lag {self.actuator_lag:g} s is more than "
                                f"{MAX_LAG_STEPS:g} steps dt = {dt:g} s: the exact lag update "
                                "(simulation.kernel.actuate) loses all precision there; use a lag "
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
        nmd = 0
        if self.measurement_delay:
            h = m * dt
            nmd = int(round(self.measurement_delay / h))
            if abs(nmd * h - self.measurement_delay) > 1e-9 * max(self.measurement_delay, h):
                raise PendubotError(f"measurement_delay {self.measurement_delay:g} s is not a "
                                    f"whole number of controller periods ({h:g} s)")
        if n_steps is not None and nmd * m > n_steps:
            raise PendubotError(f"measurement_delay {self.measurement_delay:g} s is longer "
                                f"than the run ({n_steps * dt:g} s): the controller would "
                                "measure nothing")
        a[IMP_MDELAY_SAMPLES] = nmd
        if self.controller_rate is None:
            _check_nyquist(self.velocity_cutoff, 1.0 / dt, f"the controller sampled every "
                           f"step without controller_rate (1 / dt = {1.0 / dt:g} Hz)")
        a[IMP_COUNTS1], a[IMP_COUNTS2] = self.encoder_counts
        a[IMP_VEL_CUTOFF] = 0.0 if self.velocity_cutoff is None else self.velocity_cutoff
        a[IMP_SIGMA_Q1], a[IMP_SIGMA_Q2] = self.angle_noise
        a[IMP_SIGMA_V1], a[IMP_SIGMA_V2] = self.velocity_noise
        a[IMP_SIGMA_TAU] = self.torque_noise
        a[IMP_VISCOUS1], a[IMP_VISCOUS2] = self.viscous_friction
        a[IMP_COULOMB1], a[IMP_COULOMB2] = self.coulomb_friction
        a[IMP_FRICTION_EPS] = self.friction_smoothing
        a[IMP_RESPONSIVENESS] = self.torque_responsiveness
        if self.velocity_observer == "lowpass":
            a[IMP_OBSERVER] = OBS_LOWPASS
        if self.kalman:
            a[IMP_OBSERVER] = OBS_KALMAN
            a[IMP_OBS_SUBSTEPS] = self.observer_substeps(dt)
            params = self.observer_model(model)
            if params is None:
                a[IMP_OBS_P:IMP_OBS_P + 8] = np.nan
                a[IMP_OBS_GAIN:IMP_OBS_GAIN + 8] = np.nan
            else:
                a[IMP_OBS_P:IMP_OBS_P + 8] = params.as_array()
                a[IMP_OBS_GAIN:IMP_OBS_GAIN + 8] = self.observer_gain(dt, params).ravel()
        return a

    def rng_state(self) -> np.ndarray:
        """Generator state of shape (2, 4), uint64, for this ``seed``: the streams of
        :func:`pendubot.simulation.imperfections.rng_state`."""
        return rng_state(self.seed)

    def to_dict(self) -> dict:
        """JSON-friendly description (``inf`` as the string ``"inf"``)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = list(v)
            elif f.name == "observer_params" and v is not None:
                v = v.to_dict()
            elif isinstance(v, float) and math.isinf(v):
                v = "inf"
            out[f.name] = v
        return out
