r"""The one compiled closed loop: plant, controller, exosystem, disturbance (section IV),
and the imperfections of :mod:`pendubot.simulation.imperfections`.

Each step ``k`` (``t_k = k dt``):

1. at a controller sample (every step by default, every ``m`` steps for a digital
   controller of period ``h = m dt``), the sensors give the measured state ``x_m`` (noise,
   encoder quantization, velocity estimation: the differentiator or the "kalman" observer,
   ``_observe``; :func:`sense`) and the law gives
   ``u = law(theta, t_k, x_m, trig_m, w_k, z, h)`` (``trig_m`` the sines and cosines of the
   measured angles: those of the plant's step when the measurement is exact), held until
   the next sample (zero-order hold);
   without imperfections ``x_m = x_k`` and ``h = dt``;
2. the applied torque ``tau_k`` (after delay, torque responsiveness and saturation, actuator
   lag, torque noise, :func:`actuate`, plus the disturbance pulses ``d(t_k)``; simply
   ``u + d(t_k)`` on the paper's ideal loop) is held over ``[t_k, t_{k+1})`` (the torque of
   row ``k`` of a trajectory);
3. the plant (eq. (2), with joint friction if any, ``_friction``) advances by one fixed
   step, explicit Euler (the paper's solver) ``x_{k+1} = x_k + dt f(x_k, tau_k)`` or
   classical RK4 with ``tau_k`` held;
4. the exosystem advances exactly, ``w_{k+1} = Phi w_k`` with ``Phi = expm(S dt)``;
5. a non-finite state, a joint speed above ``max_speed`` or a joint angle beyond
   ``MAX_ANGLE`` stops the run ("diverged").

Metrics are accumulated on the fly (so a batch needs no trajectory memory) in the array
``acc`` whose slots are the ``ACC_*`` constants below; :mod:`pendubot.simulation.result` turns
them into the user-facing metrics.  Recording writes every ``record_every``-th step into
``rec`` with columns ``t, q1, q2, dq1, dq2, u, tau, y_ref`` followed by the measured state
the controller last used, ``q1_m, q2_m, dq1_m, dq2_m`` (``REC_COLUMNS``).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from .._jit import body_kernel, borrowed, called_kernel, inlined_kernel, kernel

from ..model.kernels import (accelerations, accelerations_trig, angle_trig,
                             friction_torques, smooth_sign)
from ..model.trig import SINCOS_EXACT_BELOW, sincos_pair
from . import imperfections as _imp
from .imperfections import standard_normal

__all__ = [
    "loop_body",
    "LoopInputs",
    "LoopState",
    "REC_COLUMNS",
    "N_ACC",
    "N_REC",
    "METHOD_EULER",
    "METHOD_RK4",
    "METHODS",
    "STATUS_OK",
    "STATUS_DIVERGED",
    "MAX_ANGLE",
    "shared_kernels",
    "compile_shared_kernels",
]

REC_COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "u", "tau", "y_ref", "q1_m", "q2_m", "dq1_m",
               "dq2_m")
N_REC = len(REC_COLUMNS)
METHOD_EULER = 0
METHOD_RK4 = 1
METHODS = {"euler": METHOD_EULER, "rk4": METHOD_RK4}
STATUS_OK = 0
STATUS_DIVERGED = 1
#: A joint angle beyond this [rad] (some 160,000 turns) counts as diverged: up to it the loop's
#: sines and cosines are the branch-free ones of :func:`pendubot.model.trig.sincos_reduced`.
MAX_ANGLE = SINCOS_EXACT_BELOW

# Accumulator slots (sums run over the steps k = 0 .. n-1 that were taken; extrema over the
# states k = 0 .. n that were reached).
ACC_STEPS = 0  # number of steps taken
ACC_SUM_ABS_E = 1  # sum |q2 - y_ref|
ACC_SUM_E2 = 2  # sum (q2 - y_ref)^2
ACC_MAX_ABS_E = 3  # max |q2 - y_ref|
ACC_MAX_ABS_TAU = 4  # max |tau|
ACC_SUM_TAU2 = 5  # sum tau^2 (times dt: control energy)
ACC_TV_U = 6  # sum |u_k - u_{k-1}|
ACC_Q1_MIN = 7
ACC_Q1_MAX = 8
ACC_SUM_ABS_E_2ND = 9  # sum |e| over the second half, k >= n // 2
ACC_STEPS_2ND = 10
N_ACC = 11
#: The step sums of :func:`accumulate_step` before the first step.
ACC_STEP_ZERO = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class LoopInputs(NamedTuple):
    """What a run's loop reads and never writes, one record for every call of the loop
    (:func:`loop_body`; a batch gives each run views of its rows, see
    :func:`pendubot.simulation.batch.run_views`)."""

    #: (8,) plant parameters (may differ from the design's inside ``theta``).
    p: np.ndarray
    #: (ntheta,) law parameters (read-only).
    theta: np.ndarray
    #: (nw, nw) exact exosystem transition ``expm(S dt)``.
    Phi: np.ndarray
    #: (nw,) exosystem output row.
    Q: np.ndarray
    #: Step [s].
    dt: float
    #: ``METHOD_EULER`` or ``METHOD_RK4``.
    method: int
    #: (npulse, 3) disturbance pulses ``[t_on, t_off, amplitude N m]``.
    pulses: np.ndarray
    #: Divergence threshold on ``|dq1|`` and ``|dq2|`` [rad/s].
    max_speed: float
    #: (N_IMP,) imperfections (layout in
    #: :meth:`~pendubot.simulation.imperfections.Imperfections.as_array`).
    imp: np.ndarray
    #: Record rows at ``k = 0, r, 2r, ...`` (``rec`` must have room for them, or 0 rows).
    record_every: int
    #: First step of the "second half" accumulators.
    half: int


class LoopState(NamedTuple):
    """A run's loop state, read and written back by every call (the slots below); with
    :class:`LoopInputs` it is everything a run carries from one call to the next."""

    #: (nrec, N_REC) trajectory rows (columns ``REC_COLUMNS``).
    rec: np.ndarray
    #: (N_S,) float64: the run's floats (slots ``S_*``).
    S: np.ndarray
    #: (N_I,) int64: the run's integers (slots ``I_*``).
    I: np.ndarray
    #: (4,) the measured state of the last controller sample.
    xm: np.ndarray
    #: (nw,) exosystem state.
    w: np.ndarray
    #: (nw,) scratch of the exosystem update.
    wn: np.ndarray
    #: (NZ,) law state.
    z: np.ndarray
    #: (max(nd, 1),) delay line of the commands.
    ring: np.ndarray
    #: (2, 4) uint64: the noise generators.
    rng: np.ndarray
    #: (N_ACC,) accumulators.
    acc: np.ndarray


@kernel
def accumulate_step(a, k, half, e, tau, u, u_prev, dt):
    """Add step ``k`` (error ``e = q2 - y_ref``, applied torque ``tau``, command ``u`` after
    ``u_prev``) to the step sums ``a``; returns the new tuple.

    ``a = (steps, sum |e|, sum e^2, max |e|, max |tau|, sum tau^2 dt, sum |u_k - u_{k-1}|,
    sum |e| and steps over k >= half)``, the ``ACC_*`` slots without the state extrema.
    """
    e = abs(e)
    max_e = e if e > a[3] else a[3]
    max_tau = abs(tau) if abs(tau) > a[4] else a[4]
    tv = a[6] + abs(u - u_prev) if k > 0 else a[6]
    e2 = a[7] + e if k >= half else a[7]
    n2 = a[8] + 1.0 if k >= half else a[8]
    return (a[0] + 1.0, a[1] + e, a[2] + e * e, max_e, max_tau, a[5] + tau * tau * dt, tv, e2,
            n2)


@inlined_kernel
def _accumulate_in_loop(a, k, half, e, tau, u, u_prev, dt):
    """:func:`accumulate_step` in the single-run loop: compiled once for every law's loop
    (:data:`pendubot._jit.inlined_kernel`).  The packs inline :func:`accumulate_step` itself
    into their loop over the lanes."""
    return accumulate_step(a, k, half, e, tau, u, u_prev, dt)


@kernel
def accumulate_state(b, q1):
    """Add a reached state's ``q1`` to the extrema ``b = (min q1, max q1)``."""
    return (q1 if q1 < b[0] else b[0], q1 if q1 > b[1] else b[1])


#: The ``ACC_*`` slots of the step sums and of the state extrema, in tuple order.
STEP_SLOTS = (ACC_STEPS, ACC_SUM_ABS_E, ACC_SUM_E2, ACC_MAX_ABS_E, ACC_MAX_ABS_TAU, ACC_SUM_TAU2,
              ACC_TV_U, ACC_SUM_ABS_E_2ND, ACC_STEPS_2ND)
STATE_SLOTS = (ACC_Q1_MIN, ACC_Q1_MAX)


@kernel
def store_accumulators(acc, a, b):
    """Write the step sums ``a`` and state extrema ``b`` into ``acc`` (slots ``ACC_*``)."""
    for j in range(len(STEP_SLOTS)):
        acc[STEP_SLOTS[j]] = a[j]
    for j in range(len(STATE_SLOTS)):
        acc[STATE_SLOTS[j]] = b[j]


@kernel
def saturate(u, lim):
    """``u`` clipped to ``[-lim, lim]`` (a nan stays nan)."""
    if u > lim:
        return lim
    if u < -lim:
        return -lim
    return u


@kernel
def _state_ok(q1, q2, v1, v2, max_speed):
    """False if the state has diverged (step 5 of the module docstring)."""
    return (math.isfinite(v1) and math.isfinite(v2) and abs(v1) <= max_speed
            and abs(v2) <= max_speed and abs(q1) <= MAX_ANGLE and abs(q2) <= MAX_ANGLE)


@kernel
def pulse_torque(t_on, t_off, amplitude, t):
    """The shoulder torque of one additive pulse ``[t_on, t_off, amplitude]`` at ``t``
    (:class:`pendubot.simulation.disturbance.Disturbance`): ``amplitude`` [N m] on
    ``t_on <= t < t_off`` [s], else 0."""
    return amplitude if t_on <= t < t_off else 0.0


@inlined_kernel
def _disturbance(pulses, t):
    """Sum of the additive shoulder-torque pulses ``[t_on, t_off, amplitude]`` active at ``t``
    (:func:`pulse_torque` of each, in order)."""
    d = 0.0
    for i in range(pulses.shape[0]):
        d += pulse_torque(pulses[i, 0], pulses[i, 1], pulses[i, 2], t)
    return d


@kernel
def _friction(imp, fric, v1, v2):
    """Joint friction torques ``(tau_f,1, tau_f,2)`` of ``imp`` at velocities ``v1, v2``
    (zeros if not ``fric``): smooth viscous plus Coulomb friction, whose equation is that of
    :func:`pendubot.model.kernels.friction_torques`.

    The plant (eq. (2)) integrates with joint friction evaluated at every RK4 stage (from the
    stage's velocities), in the plant only (``_accelerations``, ``_accelerations_trig``,
    :func:`euler_step`)::

        ddq = accelerations(p, q, dq, tau + tau_f,1, tau_f,2)
    """
    if fric:
        return friction_torques(imp[_imp.IMP_VISCOUS1], imp[_imp.IMP_VISCOUS2],
                                imp[_imp.IMP_COULOMB1], imp[_imp.IMP_COULOMB2],
                                imp[_imp.IMP_FRICTION_EPS], v1, v2)
    return 0.0, 0.0


@called_kernel
def _eq2(p, q1, q2, v1, v2, tau1, tau2):
    """:func:`~pendubot.model.kernels.accelerations` (eq. (2)) as a call, compiled once for the
    RK4 step's three stages and the observer's prediction: inlined, their copies of eq. (2)
    with its sines and cosines took most of their compile (measured:
    ``docs/design/simulation.md``, "Called kernels")."""
    return accelerations(p, q1, q2, v1, v2, tau1, tau2)


@kernel
def _accelerations(p, q1, q2, v1, v2, tau, imp, fric):
    """Eq. (2) with the shoulder torque ``tau`` and, if ``fric``, the joint friction of ``imp``."""
    f1, f2 = _friction(imp, fric, v1, v2)
    return _eq2(p, q1, q2, v1, v2, tau + f1, f2)


@kernel
def _accelerations_trig(p, s1, c1, s2, c2, v1, v2, tau, imp, fric):
    """As ``_accelerations``, from the sines and cosines of ``q1, q2``."""
    f1, f2 = _friction(imp, fric, v1, v2)
    return accelerations_trig(p, s1, c1, s2, c2, v1, v2, tau + f1, f2)


@inlined_kernel
def _advance_exosystem(Phi, w, wn, nw):
    """``w <- Phi w`` in place (``wn`` is scratch); unrolled for the paper's ``nw = 3``, with
    the same order of summation as the general loop."""
    if nw == 3:
        w0, w1, w2 = w[0], w[1], w[2]
        w[0] = 0.0 + Phi[0, 0] * w0 + Phi[0, 1] * w1 + Phi[0, 2] * w2
        w[1] = 0.0 + Phi[1, 0] * w0 + Phi[1, 1] * w1 + Phi[1, 2] * w2
        w[2] = 0.0 + Phi[2, 0] * w0 + Phi[2, 1] * w1 + Phi[2, 2] * w2
        return
    for i in range(nw):
        s = 0.0
        for j in range(nw):
            s += Phi[i, j] * w[j]
        wn[i] = s
    for i in range(nw):
        w[i] = wn[i]


@called_kernel
def _observe(po, n_o, ho, L, xh1, xh2, xh3, xh4, ubar, y1, y2):
    """One sample of the "kalman" observer (velocity estimation of :func:`sense`): predict
    ``x^`` by ``n_o`` explicit Euler steps ``ho = h / n_o`` of eq. (2) of the model ``po``
    with the torque ``ubar`` (no friction), then correct it with the measured angles
    ``(y1, y2)`` through the gain ``L`` (8 values, (4, 2) row-major); returns the new ``x^``.

    ``"kalman"``: an extended observer with a constant gain, the steady-state Kalman filter
    of the linearisation at the upright (D. Simon, *Optimal State Estimation: Kalman,
    H-infinity, and Nonlinear Approaches*, Wiley 2006: chapter 7, steady-state filtering, and
    chapter 13, the extended Kalman filter, here with its gain frozen at the steady state of
    the upright), on the measured angles ``y = q_m`` and the torque ``u_s`` that the command
    path applies (after the input delay, the torque responsiveness and the saturation of
    :func:`actuate`; not the actuator lag, the torque noise, the disturbance pulses or the
    friction, which the observer does not know), averaged over the last period
    ``ubar[j] = mean of u_s over the steps of [t_{j-1}, t_j)``::

        predict  x^- = x^[j-1] advanced by n_o explicit Euler sub-steps of h / n_o
                       of eq. (2) of the observer's model (no friction) with ubar[j],
                       n_o = ceil(h / 1 ms)
        correct  x^[j] = x^- + L (y[j] - C x^-),   C = [I 0]
        (x^ = (y, 0, 0) at the first sample: the velocity starts from 0)

    ``L`` (4 x 2) is the gain of the filter's measurement update, with its covariances ``W``
    and ``V``: :func:`pendubot.simulation.imperfections.kalman_gain`.  The model (of the
    prediction and of ``A, B``): ``observer_params`` when given, else the controller's design
    model (``controller.params``), else the plant simulated; never silently the perturbed
    plant of a batch (:func:`pendubot.simulate_batch` refuses that case).  The controller
    gets ``x_m = (y, v^)``, the measured angles and the observer's velocities (the estimated
    angles stay inside the observer).  ``x^`` and the torque sum are loop state like the
    differentiator's (slots ``S_XH1 .. S_XH4``, ``S_USUM``): a run in pieces gives the bits
    of one run.  Such runs go to lockstep packs like any other (lane by lane there).
    ``Result.config["observer"]`` records the model, ``L``, ``n_o`` and the covariances.
    """
    for _ in range(n_o):
        a1, a2 = _eq2(po, xh1, xh2, xh3, xh4, ubar, 0.0)
        xh1, xh2, xh3, xh4 = xh1 + ho * xh3, xh2 + ho * xh4, xh3 + ho * a1, xh4 + ho * a2
    e1 = y1 - xh1
    e2 = y2 - xh2
    return (xh1 + (L[0] * e1 + L[1] * e2), xh2 + (L[2] * e1 + L[3] * e2),
            xh3 + (L[4] * e1 + L[5] * e2), xh4 + (L[6] * e1 + L[7] * e2))


@inlined_kernel
def _step(p, method, dt, q1, q2, v1, v2, trig, tau, imp, fric):
    """One fixed step of eq. (2) with the shoulder torque ``tau`` held from ``x = (q1, q2, v1,
    v2)``; returns the next state.  ``trig = (sin q1, cos q1, sin q2, cos q2)`` at ``x``.
    Friction (``fric``) is evaluated at every stage, from the stage's velocities.
    """
    s1, c1, s2, c2 = trig
    if method == METHOD_EULER:
        f1, f2 = _friction(imp, fric, v1, v2)
        return euler_step(p, dt, q1, q2, v1, v2, s1, c1, s2, c2, tau, f1, f2)
    return _rk4_step(p, dt, q1, q2, v1, v2, s1, c1, s2, c2, tau, imp, fric)


@kernel
def euler_step(p, dt, q1, q2, v1, v2, s1, c1, s2, c2, tau, f1, f2):
    """The explicit Euler step of ``_step`` with the joint friction torques ``f1, f2``
    (:func:`pendubot.model.kernels.friction_torques`; zeros without friction) at ``x``."""
    a1, a2 = accelerations_trig(p, s1, c1, s2, c2, v1, v2, tau + f1, f2)
    return q1 + dt * v1, q2 + dt * v2, v1 + dt * a1, v2 + dt * a2


@called_kernel
def _rk4_step(p, dt, q1, q2, v1, v2, s1, c1, s2, c2, tau, imp, fric):
    """The classical RK4 step of ``_step`` (``tau`` held; ``s1 .. c2`` the sines and
    cosines at the start); a call, not inlined (:data:`pendubot._jit.called_kernel`)."""
    h2 = 0.5 * dt
    k1a, k1b = _accelerations_trig(p, s1, c1, s2, c2, v1, v2, tau, imp, fric)
    v1b, v2b = v1 + h2 * k1a, v2 + h2 * k1b
    k2a, k2b = _accelerations(p, q1 + h2 * v1, q2 + h2 * v2, v1b, v2b, tau, imp, fric)
    v1c, v2c = v1 + h2 * k2a, v2 + h2 * k2b
    k3a, k3b = _accelerations(p, q1 + h2 * v1b, q2 + h2 * v2b, v1c, v2c, tau, imp, fric)
    v1d, v2d = v1 + dt * k3a, v2 + dt * k3b
    k4a, k4b = _accelerations(p, q1 + dt * v1c, q2 + dt * v2c, v1d, v2d, tau, imp, fric)
    s = dt / 6.0
    return (q1 + s * (v1 + 2.0 * v1b + 2.0 * v1c + v1d),
            q2 + s * (v2 + 2.0 * v2b + 2.0 * v2c + v2d),
            v1 + s * (k1a + 2.0 * k2a + 2.0 * k3a + k4a),
            v2 + s * (k1b + 2.0 * k2b + 2.0 * k3b + k4b))


# Resumable loop state (one run): the floats in ``S``, the integers in ``I``; with the arrays
# ``xm`` (measured state), ``w`` (exosystem), ``z`` (law state), ``ring`` (delay line),
# ``rng`` (generators) and ``acc`` (accumulators) it is everything a run carries from one
# step to the next, so that a run advanced in pieces gives the bits of one uninterrupted run.
# (``S_XH*``: the "kalman" observer's estimate x^; ``S_USUM``: the sum of the applied torques
# u_s since the last controller sample, its input; ``S_NTAU``: the sample's torque-noise
# deviate, held until the next sample.)
(S_Q1, S_Q2, S_V1, S_V2, S_U, S_UPREV, S_LAG, S_QP1, S_QP2, S_VH1, S_VH2, S_RESP,
 S_XH1, S_XH2, S_XH3, S_XH4, S_USUM, S_NTAU) = range(18)
N_S = 18
I_K, I_TO_SAMPLE, I_TO_REC, I_NREC, I_RING, I_STATUS, I_KDIV, I_PENDING = range(8)
N_I = 8
#: What :func:`loop_body` returns: the end step was reached, the run stopped diverged, or (a
#: law evaluated outside the loop) the measured state of a controller sample waits in ``xm``
#: for the command, to be written into ``S[S_U]`` before the next call.
CODE_REACHED = 0
CODE_DIVERGED = 1
CODE_NEED_U = 2


@kernel
def _load_step_sums(acc):
    """The step sums of :func:`accumulate_step` stored in ``acc``."""
    return (acc[STEP_SLOTS[0]], acc[STEP_SLOTS[1]], acc[STEP_SLOTS[2]], acc[STEP_SLOTS[3]],
            acc[STEP_SLOTS[4]], acc[STEP_SLOTS[5]], acc[STEP_SLOTS[6]], acc[STEP_SLOTS[7]],
            acc[STEP_SLOTS[8]])


# The constants of a run's imperfections (slots ``C_*`` of the tuple ``c`` of
# :func:`imperfection_constants`), derived from its imperfection row once per call of a loop,
# for the sensing and actuation kernels below (flags are 1.0 or 0.0).
(C_LIM, C_KRESP, C_RESP_ON, C_LAG_ON, C_ALAG, C_CLAG, C_ND, C_M, C_H, C_DL1, C_DL2, C_VEL,
 C_AV, C_KAL, C_NO, C_HO, C_SQ1, C_SQ2, C_SV1, C_SV2, C_NOISY, C_SENSING, C_STAU, C_FRIC,
 C_ACTUATING, C_NMD) = range(26)
N_C = 26
#: ``C_VEL`` of the differentiator and of the "lowpass" filter (0.0: neither).
VEL_DIFFERENTIATOR = 1.0
VEL_LOWPASS = 2.0


@called_kernel
def imperfection_constants(imp, dt):
    """The constants of the imperfection row ``imp`` at step ``dt``, a tuple of ``N_C``
    floats in the order of the slots ``C_*``: the lag's ``a = exp(-dt / T)`` and mean factor
    ``(T / dt)(1 - a)``, the controller period ``h = m dt``, the encoder steps
    ``2 pi / counts``, the differentiator's ``exp(-2 pi f_c h)``, the observer's sub-step
    ``h / n_o`` (equations in :func:`actuate`, :func:`sense` and ``_observe``), and which
    stages are on (1.0 or 0.0): ``C_SENSING`` (the measured state is not the state),
    ``C_ACTUATING`` (the applied torque is not the saturated command), ``C_FRIC`` (joint
    friction).  A call, not inlined (once per call of a loop)."""
    lag = imp[_imp.IMP_LAG]
    a_lag = 0.0
    c_lag = 0.0
    if lag > 0.0:
        a_lag = math.exp(-dt / lag)
        c_lag = -(lag / dt) * math.expm1(-dt / lag)
    m = int(imp[_imp.IMP_CTRL_STEPS])
    h = m * dt
    counts1 = imp[_imp.IMP_COUNTS1]
    counts2 = imp[_imp.IMP_COUNTS2]
    dl1 = 2.0 * math.pi / counts1 if counts1 > 0.0 else 0.0
    dl2 = 2.0 * math.pi / counts2 if counts2 > 0.0 else 0.0
    fc = imp[_imp.IMP_VEL_CUTOFF]
    vel_est = fc > 0.0
    a_v = 0.0
    if vel_est and not math.isinf(fc):
        a_v = math.exp(-2.0 * math.pi * fc * h)
    kal = imp[_imp.IMP_OBSERVER] == _imp.OBS_KALMAN
    lowpass = imp[_imp.IMP_OBSERVER] == _imp.OBS_LOWPASS
    n_o = int(imp[_imp.IMP_OBS_SUBSTEPS])
    sq1 = imp[_imp.IMP_SIGMA_Q1]
    sq2 = imp[_imp.IMP_SIGMA_Q2]
    sv1 = imp[_imp.IMP_SIGMA_V1]
    sv2 = imp[_imp.IMP_SIGMA_V2]
    noisy = sq1 > 0.0 or sq2 > 0.0 or sv1 > 0.0 or sv2 > 0.0
    k_resp = imp[_imp.IMP_RESPONSIVENESS]
    nd = int(imp[_imp.IMP_DELAY_STEPS])
    stau = imp[_imp.IMP_SIGMA_TAU]
    nmd = int(imp[_imp.IMP_MDELAY_SAMPLES])
    sensing = noisy or dl1 > 0.0 or dl2 > 0.0 or vel_est or kal or nmd > 0
    fric = (imp[_imp.IMP_VISCOUS1] > 0.0 or imp[_imp.IMP_VISCOUS2] > 0.0
            or imp[_imp.IMP_COULOMB1] > 0.0 or imp[_imp.IMP_COULOMB2] > 0.0)
    actuating = nd > 0 or k_resp != 1.0 or lag > 0.0 or stau > 0.0 or kal
    return (imp[_imp.IMP_TORQUE_LIMIT], k_resp, 1.0 if k_resp != 1.0 else 0.0,
            1.0 if lag > 0.0 else 0.0, a_lag, c_lag, float(nd), float(m), h, dl1, dl2,
            (VEL_LOWPASS if lowpass else VEL_DIFFERENTIATOR) if vel_est else 0.0, a_v,
            1.0 if kal else 0.0, float(n_o),
            h / n_o if kal else 0.0, sq1, sq2, sv1, sv2, 1.0 if noisy else 0.0,
            1.0 if sensing else 0.0, stau, 1.0 if fric else 0.0, 1.0 if actuating else 0.0,
            float(nmd))


@kernel
def constants_of_row(r):
    """The tuple of :func:`imperfection_constants` stored in the row ``r`` (N_C,)."""
    return (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12],
            r[13], r[14], r[15], r[16], r[17], r[18], r[19], r[20], r[21], r[22], r[23], r[24],
            r[25])


@called_kernel
def sense(c, po, Lo, k, q1, q2, v1, v2, f, usum, n):
    """The measured state at the controller sample of step ``k`` from the state
    ``(q1, q2, v1, v2)``: noise, encoder quantization, the differentiator or the "kalman"
    observer, velocity noise, the "lowpass" filter.

    At the controller samples (every ``m`` steps, ``h = m dt``):

    1. measurement noise, drawn at each sample: ``q_n = q + sigma_q n``, ``n ~ N(0, 1)``;
    2. encoder quantization to the nearest count, ``Delta = 2 pi / counts`` (per joint)::

           q_m = Delta * floor(q_n / Delta + 1/2)

    3. velocity (``velocity_observer``): the true ``dq`` (default, None), or

       * ``"differentiator"`` (selected too by ``velocity_cutoff`` alone, as before): filtered
         differencing of the measured angles, a first-order low-pass of cut-off ``f_c``
         (``velocity_cutoff`` [Hz], at most the Nyquist rate ``1 / (2 h)`` of the controller),
         discretised exactly for the difference quotient held over the sample::

             v_raw = (q_m[j] - q_m[j-1]) / h,   a = exp(-2 pi f_c h),
             v_hat[j] = v_raw + a (v_hat[j-1] - v_raw)          (v_hat = 0 at the first sample)

         (``f_c = inf`` is plain differencing, ``a = 0``);

       * ``"kalman"``: an extended observer with a constant gain on the measured angles and
         the applied torque (``_observe``: its equations and references);

       then ``dq_m = v + sigma_v n``, the noise of the velocity the sensors deliver (the true
       velocity's or the estimate's);

       * ``"lowpass"``: the controller's first-order low-pass filter of that noisy measured
         velocity, the double_pendulum project's ``"lowpass"`` measurement filter (their
         ``lowpass_filter_rt``, ``x_f <- alpha x_meas + (1 - alpha) x_f``, here with
         ``1 - alpha = a = exp(-2 pi f_c h)`` from its cut-off ``velocity_cutoff`` [Hz], at
         most the Nyquist rate ``1 / (2 h)``; their simulator adds the noise to the
         measurement that the controller's filter receives, ``get_measurement`` then
         ``get_control_output``)::

             v_f[j] = dq_m[j] + a (v_f[j-1] - dq_m[j])          (v_f = dq_m at the first sample)

         and the controller gets ``v_f``.  For a white ``dq_m`` the filter divides the
         noise's standard deviation by ``sqrt((1 + a) / (1 - a))``;

    then the measurement delay, if any (:func:`delay_measurement`, called by the loop).

    ``c`` the run's constants (the tuple of :func:`imperfection_constants`), ``po`` and ``Lo``
    the observer's model and gain (slices of the imperfection row), ``f = (qp1, qp2, vh1, vh2,
    xh1, xh2, xh3, xh4)`` the sensors' state (the differentiator's last angles and estimate
    or the "lowpass" filter's output, the observer's ``x^``), ``usum`` the applied torques
    summed since the last sample, ``n`` the sample's four deviates of the measurement stream
    (:func:`measurement_deviates`: the caller draws them).  Returns
    ``((q1m, q2m, v1m, v2m), f, usum)``, the sensors' new state and the sum (0 after an
    observer's sample).  A call, not inlined (:data:`pendubot._jit.called_kernel`: compiled
    once for every law's loops).
    """
    qp1, qp2, vh1, vh2, xh1, xh2, xh3, xh4 = f
    noisy = c[C_NOISY] != 0.0
    q1m = q1
    q2m = q2
    v1m = v1
    v2m = v2
    n1, n2, n3, n4 = n
    if noisy:
        q1m += c[C_SQ1] * n1
        q2m += c[C_SQ2] * n2
    dl1 = c[C_DL1]
    dl2 = c[C_DL2]
    if dl1 > 0.0:
        q1m = dl1 * math.floor(q1m / dl1 + 0.5)
    if dl2 > 0.0:
        q2m = dl2 * math.floor(q2m / dl2 + 0.5)
    if c[C_VEL] == VEL_DIFFERENTIATOR:
        if k == 0:
            qp1 = q1m
            qp2 = q2m
        h = c[C_H]
        a_v = c[C_AV]
        r1 = (q1m - qp1) / h
        r2 = (q2m - qp2) / h
        vh1 = r1 + a_v * (vh1 - r1)
        vh2 = r2 + a_v * (vh2 - r2)
        qp1 = q1m
        qp2 = q2m
        v1m = vh1
        v2m = vh2
    elif c[C_KAL] != 0.0:
        if k == 0:
            xh1, xh2, xh3, xh4 = q1m, q2m, 0.0, 0.0
        else:
            xh1, xh2, xh3, xh4 = _observe(po, int(c[C_NO]), c[C_HO], Lo, xh1, xh2, xh3, xh4,
                                          usum / c[C_M], q1m, q2m)
        usum = 0.0
        v1m = xh3
        v2m = xh4
    if noisy:
        v1m += c[C_SV1] * n3
        v2m += c[C_SV2] * n4
    if c[C_VEL] == VEL_LOWPASS:
        if k == 0:
            vh1 = v1m
            vh2 = v2m
        a_v = c[C_AV]
        vh1 = v1m + a_v * (vh1 - v1m)
        vh2 = v2m + a_v * (vh2 - v2m)
        v1m = vh1
        v2m = vh2
    return (q1m, q2m, v1m, v2m), (qp1, qp2, vh1, vh2, xh1, xh2, xh3, xh4), usum


@kernel
def delay_measurement(ring, nd, nmd, k, m, q1, q2, v1, v2):
    """The measurement delay (after the sensors, :func:`sense`) at the controller sample of
    step ``k`` (``m`` steps per sample, ``nmd`` samples of delay): the four values at
    ``ring[j:j + 4]`` (the sensors' output ``nmd`` samples ago, or the start state), replaced
    by this sample's output ``(q1, q2, v1, v2)``; ``j = nd + 4 (s mod nmd)`` at the sample
    ``s = k // m``: the measurement ring follows the command ring's ``nd`` values.

    With a ``measurement_delay`` ``T_m = n_m h``, the controller receives the output of the
    sensors (``x_m`` of :func:`sense`) of the sample ``j - n_m`` instead of ``j``: a ring of
    their last ``n_m`` outputs, which holds the start state ``x_0`` (the arm at rest before
    the run) for the first ``n_m`` samples.  This is the double_pendulum project's "delay of
    the measurement", which the realistic robustness protocol varies.  The input delay
    ``T_d`` of :func:`actuate` delays the command instead.  For a law without time or state
    the two give the same torques when ``T_d = T_m`` (``tests/test_imperfections.py``); a
    tracking law reads its reference at ``t_j`` against a state of ``t_j - T_m``.
    """
    j = nd + 4 * ((k // m) % nmd)
    d0, d1, d2, d3 = ring[j], ring[j + 1], ring[j + 2], ring[j + 3]
    ring[j] = q1
    ring[j + 1] = q2
    ring[j + 2] = v1
    ring[j + 3] = v2
    return d0, d1, d2, d3


def ring_length(imp: np.ndarray) -> int:
    """Length of a run's delay ring for its imperfection row ``imp`` (N_IMP,): the command
    ring's ``n_d`` values, then four per delayed measurement sample (at least 1)."""
    return max(int(imp[_imp.IMP_DELAY_STEPS]) + 4 * int(imp[_imp.IMP_MDELAY_SAMPLES]), 1)


@kernel
def start_ring(ring, nd, nmd, x0):
    """Set a run's delay ring (:func:`ring_length`) to its start: no command yet in the first
    ``nd`` values (zeros), the start state ``x0`` (4,) in each of the ``nmd`` delayed
    measurements after them; zeros beyond."""
    ring[:] = 0.0
    for j in range(4 * nmd):
        ring[nd + j] = x0[j % 4]


def fill_ring(ring: np.ndarray, imp: np.ndarray, x0: np.ndarray) -> None:
    """:func:`start_ring` from Python (its Python function: nothing to compile) for the
    imperfection row ``imp`` (N_IMP,)."""
    start_ring.py_func(ring, int(imp[_imp.IMP_DELAY_STEPS]), int(imp[_imp.IMP_MDELAY_SAMPLES]),
                       np.asarray(x0, dtype=float))


@called_kernel
def actuate(c, u, ring, i_ring, s_resp, s_lag, usum, n_tau):
    """The torque the actuator applies over a step for the command ``u`` (delay line, torque
    responsiveness and saturation, first-order lag, torque noise; not the disturbance
    pulses), for a run whose constants ``c`` say ``C_ACTUATING`` (otherwise it is
    ``saturate(u, c[C_LIM])``).

    At every step the torque applied over ``[t_k, t_{k+1})`` is::

        u_d   = u(t_k - T_d)             pure delay T_d = n_d dt (a ring buffer; 0 before T_d)
        u_s   = clip(u_d, -tau_max, tau_max)          saturation; or, with a torque
                responsiveness k != 1, u_s = clip(r + k (u_d - r), -tau_max, tau_max), r <- u_s
                (r the previous step's u_s, 0 at the start: the motor's torque moves the
                fraction k of the way to the command per step, overshooting for k > 1)
        s'    = (u_s - s) / T                          first-order lag, s(0) = 0, exactly:
        s_{k+1} = u_s + a (s_k - u_s),  a = exp(-dt / T);  over the step its mean is
        tau_m = u_s + (s_k - u_s) (T / dt) (1 - a)     (-> u_s as T -> 0)
        tau   = tau_m + sigma_tau n_j + d(t_k)         torque noise, disturbance pulses
                (n_j the deviate of the controller sample j at or before t_k, held as u is)

    (this kernel returns ``tau_m`` plus the torque noise; the loop adds the pulses ``d(t_k)``,
    ``_disturbance``).

    ``ring`` the delay line (advanced in place) and ``i_ring`` its position, ``s_resp`` and
    ``s_lag`` the responsiveness' and the lag's state, ``usum`` the observer's torque sum,
    ``n_tau`` the deviate of the torque stream held since the last controller sample (read if
    ``c[C_STAU] > 0``: the caller draws it at each sample, :func:`torque_deviate`).  Returns
    ``(tau_m, i_ring, s_resp, s_lag, usum)``.
    A call, not inlined (:data:`pendubot._jit.called_kernel`: compiled once for every law's
    loops).
    """
    ud = u
    nd = int(c[C_ND])
    if nd > 0:
        ud = ring[i_ring]
        ring[i_ring] = u
        i_ring += 1
        if i_ring == nd:
            i_ring = 0
    lim = c[C_LIM]
    if c[C_RESP_ON] != 0.0:
        ud = saturate(s_resp + c[C_KRESP] * (ud - s_resp), lim)
        s_resp = ud
    else:
        ud = saturate(ud, lim)
    if c[C_KAL] != 0.0:
        usum += ud
    if c[C_LAG_ON] != 0.0:
        tm = ud + (s_lag - ud) * c[C_CLAG]
        s_lag = ud + (s_lag - ud) * c[C_ALAG]
    else:
        tm = ud
    stau = c[C_STAU]
    if stau > 0.0:
        tm += stau * n_tau
    return tm, i_ring, s_resp, s_lag, usum


@called_kernel
def _normal(rng, stream):
    """:func:`~pendubot.simulation.imperfections.standard_normal` of ``rng``'s ``stream``, as a
    call: one compiled copy of the Box-Muller transform for the deviates below, not four
    inlined copies, each compiled anew (measured: ``docs/design/simulation.md``, "Called
    kernels")."""
    return standard_normal(rng, stream)


@called_kernel
def _trig_bounded(q1, q2):
    """:func:`~pendubot.model.kernels.angle_trig_bounded`'s values as a call: numba compiles
    it once (inlined in numba's IR, its copies took much of each law's loop to type: measured
    in ``docs/design/infrastructure.md``).  Both angles at once
    (:func:`~pendubot.model.trig.sincos_pair`): the single loop has one run, no lanes to
    vectorize across.  The loops' machine code calls it at each step (numba links its
    separately compiled code, which LLVM does not inline: ``benchmarks/profile_loop.py``
    shows the call)."""
    return sincos_pair(q1, q2)


@called_kernel
def measurement_deviates(c, rng):
    """The sample's four deviates of the measurement stream of ``rng`` for :func:`sense`
    (the noise of ``q1``, ``q2``, ``dq1``, ``dq2``, drawn in that order): drawn (the stream
    advanced) only if the run has measurement noise, else zeros.  A call, not inlined, as
    :func:`sense`."""
    if c[C_NOISY] != 0.0:
        n1 = _normal(rng, _imp.STREAM_MEASUREMENT)
        n2 = _normal(rng, _imp.STREAM_MEASUREMENT)
        n3 = _normal(rng, _imp.STREAM_MEASUREMENT)
        n4 = _normal(rng, _imp.STREAM_MEASUREMENT)
        return n1, n2, n3, n4
    return 0.0, 0.0, 0.0, 0.0


@called_kernel
def torque_deviate(c, rng):
    """The controller sample's deviate of the torque stream of ``rng`` for :func:`actuate`
    (held over the sample's steps, as the command is): drawn (the stream advanced) only if
    the run has torque noise, else 0.  A call, not inlined, as :func:`actuate`."""
    if c[C_STAU] > 0.0:
        return _normal(rng, _imp.STREAM_TORQUE)
    return 0.0


def shared_kernels() -> list[tuple[Any, tuple]]:
    """The called and inlined kernels (:data:`pendubot._jit.called_kernel`,
    :data:`~pendubot._jit.inlined_kernel`) that every law's loop calls, each with the argument
    types the loop calls it with, in the order the loop's typing reaches them
    (:func:`loop_body`).  They are compiled once per process and cached, each
    shared by every law (``tests/test_ahead.py`` checks that a loop compiled from an empty
    cache gives each of them exactly the signature listed here)."""
    from numba import types as nt

    f8, i8, a, rng = nt.float64, nt.int64, nt.float64[::1], nt.uint64[:, ::1]
    a2 = nt.float64[:, ::1]
    c = nt.UniTuple(f8, N_C)
    return [
        (imperfection_constants, (a, f8)),
        (_trig_bounded, (f8, f8)),
        (_normal, (rng, i8)),
        (torque_deviate, (c, rng)),
        (measurement_deviates, (c, rng)),
        (_eq2, (a, f8, f8, f8, f8, f8, f8)),
        (_observe, (a, i8, f8, a, f8, f8, f8, f8, f8, f8, f8)),
        (sense, (c, a, a, i8, f8, f8, f8, f8, nt.UniTuple(f8, 8), f8, nt.UniTuple(f8, 4))),
        (actuate, (c, f8, a, i8, f8, f8, f8, f8)),
        (_disturbance, (a2, f8)),
        (_accumulate_in_loop, (nt.UniTuple(f8, len(STEP_SLOTS)), i8, i8, f8, f8, f8, f8, f8)),
        (_step, (a, i8, f8, f8, f8, f8, f8, nt.UniTuple(f8, 4), f8, a, nt.boolean)),
        (smooth_sign, (f8,)),
        (_rk4_step, (a, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, a, nt.boolean)),
        (_advance_exosystem, (a2, a, a, i8)),
    ]


def compile_shared_kernels() -> None:
    """Compile (or load from the cache) :func:`shared_kernels`, last first: a task of
    :class:`~pendubot.simulation.ahead.CompileAhead`.  The command's own first loop meanwhile
    compiles them first to last, so each process finds about half of them in the cache,
    written by the other, instead of both compiling all of them
    (``docs/design/infrastructure.md``)."""
    for fn, sig in reversed(shared_kernels()):
        fn.compile(sig)


@body_kernel
def loop_body(law, inputs, state, k_end, final, external):
    """Advance one closed loop from its state to step ``k_end`` (the steps of the module
    docstring).  The source of one body for every law: each law's generated module compiles it
    with ``law`` bound to that law (:mod:`pendubot.simulation.loops`).

    Parameters
    ----------
    law : numba dispatcher
        ``law(theta, t, x, trig, w, z, h) -> u`` (:mod:`pendubot.control.base`).
    inputs : LoopInputs
        What the run reads.
    state : LoopState
        The run's state, read and written back.
    k_end : int
        Step to stop at: the steps ``k < k_end`` are taken.  With ``final`` the row of state
        ``k_end`` is then recorded (its controller sample and actuator included) and the
        state is left unsaved (call it on copies).
    final : bool
        See ``k_end``.
    external : bool
        The law is evaluated outside: at a controller sample, return ``CODE_NEED_U`` with the
        measured state in ``xm``; the next call takes the command from ``S[S_U]``.

    Returns
    -------
    int
        ``CODE_REACHED``, ``CODE_DIVERGED`` or ``CODE_NEED_U``.
    """
    p, theta, Phi, Q, dt, method, pulses, max_speed, imp, record_every, half = inputs
    rec, S, I, xm, w, wn, z, ring, rng, acc = state
    nw = w.shape[0]
    if I[I_STATUS] != STATUS_OK:
        return CODE_DIVERGED
    # The loop works on borrowed views of the arrays (no reference counting at each inlined
    # call, see pendubot._jit.borrowed), valid during this call as the caller holds them.
    p = borrowed(p)
    theta = borrowed(theta)
    Phi = borrowed(Phi)
    Q = borrowed(Q)
    pulses = borrowed(pulses)
    imp = borrowed(imp)
    rng = borrowed(rng)
    rec = borrowed(rec)
    xm = borrowed(xm)
    w = borrowed(w)
    wn = borrowed(wn)
    z = borrowed(z)
    ring = borrowed(ring)
    # -- imperfections (module imperfections): the run's constants ------------------------
    c = imperfection_constants(imp, dt)
    lim = c[C_LIM]
    m = int(c[C_M])
    h = c[C_H]
    po = imp[_imp.IMP_OBS_P:_imp.IMP_OBS_P + 8]
    Lo = imp[_imp.IMP_OBS_GAIN:_imp.IMP_OBS_GAIN + 8]
    sensing = c[C_SENSING] != 0.0
    actuating = c[C_ACTUATING] != 0.0
    fric = c[C_FRIC] != 0.0
    nd = int(c[C_ND])
    nmd = int(c[C_NMD])
    do_rec = rec.shape[0] > 0
    # -- the run's state: in scalars (registers) during the loop ---------------------------
    q1 = S[S_Q1]
    q2 = S[S_Q2]
    v1 = S[S_V1]
    v2 = S[S_V2]
    u = S[S_U]
    u_prev = S[S_UPREV]
    s_lag = S[S_LAG]
    s_resp = S[S_RESP]
    qp1 = S[S_QP1]
    qp2 = S[S_QP2]
    vh1 = S[S_VH1]
    vh2 = S[S_VH2]
    xh1 = S[S_XH1]
    xh2 = S[S_XH2]
    xh3 = S[S_XH3]
    xh4 = S[S_XH4]
    usum = S[S_USUM]
    n_tau = S[S_NTAU]
    k0 = I[I_K]
    to_sample = I[I_TO_SAMPLE]  # steps until the next controller sample
    to_rec = I[I_TO_REC]  # steps until the next recorded row
    n_rec = I[I_NREC]
    i_ring = I[I_RING]
    pending = I[I_PENDING] != 0
    status = STATUS_OK
    k_div = -1
    a = _load_step_sums(acc)
    b = (acc[ACC_Q1_MIN], acc[ACC_Q1_MAX])
    code = CODE_REACHED
    k = k0
    while True:
        if k == k_end and not final:
            break
        t = k * dt
        # sin and cos of the angles, once, for the plant's (first) stage and an exact measurement
        trig = _trig_bounded(q1, q2)  # |q| <= MAX_ANGLE: checked at x0 and every step
        if to_sample == 0:
            if pending:
                # the command of an external law for the sample measured in the last call
                pending = False
                u = S[S_U]
                to_sample = m
                n_tau = torque_deviate(c, rng)
            else:
                if sensing:
                    xs, fs, usum = sense(c, po, Lo, k, q1, q2, v1, v2,
                                         (qp1, qp2, vh1, vh2, xh1, xh2, xh3, xh4), usum,
                                         measurement_deviates(c, rng))
                    q1m, q2m, v1m, v2m = xs
                    if nmd > 0:  # the output of the sample nmd earlier (delay_measurement)
                        q1m, q2m, v1m, v2m = delay_measurement(ring, nd, nmd, k, m, q1m, q2m,
                                                               v1m, v2m)
                    qp1, qp2, vh1, vh2, xh1, xh2, xh3, xh4 = fs
                    xm[0] = q1m
                    xm[1] = q2m
                    xm[2] = v1m
                    xm[3] = v2m
                    trig_m = angle_trig(q1m, q2m)
                else:
                    xm[0] = q1
                    xm[1] = q2
                    xm[2] = v1
                    xm[3] = v2
                    trig_m = trig
                if external:
                    pending = True
                    code = CODE_NEED_U
                    break
                to_sample = m
                u = law(theta, t, xm, trig_m, w, z, h)
                n_tau = torque_deviate(c, rng)
        to_sample -= 1
        # actuator: delay, responsiveness and saturation, lag, the sample's torque noise; then
        # the disturbance pulses
        if actuating:
            tm, i_ring, s_resp, s_lag, usum = actuate(c, u, ring, i_ring, s_resp, s_lag, usum,
                                                      n_tau)
        else:
            tm = saturate(u, lim)
        tau = tm + _disturbance(pulses, t)
        yref = 0.0
        for j in range(nw):
            yref += Q[j] * w[j]
        if do_rec:
            if to_rec == 0:
                to_rec = record_every
                rec[n_rec, 0] = t
                rec[n_rec, 1] = q1
                rec[n_rec, 2] = q2
                rec[n_rec, 3] = v1
                rec[n_rec, 4] = v2
                rec[n_rec, 5] = u
                rec[n_rec, 6] = tau
                rec[n_rec, 7] = yref
                rec[n_rec, 8] = xm[0]
                rec[n_rec, 9] = xm[1]
                rec[n_rec, 10] = xm[2]
                rec[n_rec, 11] = xm[3]
                n_rec += 1
            to_rec -= 1
        if k == k_end:
            break
        if not math.isfinite(tau):
            status = STATUS_DIVERGED
            k_div = k
            code = CODE_DIVERGED
            break
        a = _accumulate_in_loop(a, k, half, q2 - yref, tau, u, u_prev, dt)
        u_prev = u
        q1, q2, v1, v2 = _step(p, method, dt, q1, q2, v1, v2, trig, tau, imp, fric)
        _advance_exosystem(Phi, w, wn, nw)
        k += 1
        if not _state_ok(q1, q2, v1, v2, max_speed):
            status = STATUS_DIVERGED
            k_div = k
            code = CODE_DIVERGED
            break
        b = accumulate_state(b, q1)
    store_accumulators(acc, a, b)
    S[S_Q1] = q1
    S[S_Q2] = q2
    S[S_V1] = v1
    S[S_V2] = v2
    S[S_U] = u
    S[S_UPREV] = u_prev
    S[S_LAG] = s_lag
    S[S_RESP] = s_resp
    S[S_QP1] = qp1
    S[S_QP2] = qp2
    S[S_VH1] = vh1
    S[S_VH2] = vh2
    S[S_XH1] = xh1
    S[S_XH2] = xh2
    S[S_XH3] = xh3
    S[S_XH4] = xh4
    S[S_USUM] = usum
    S[S_NTAU] = n_tau
    I[I_K] = k
    I[I_TO_SAMPLE] = to_sample
    I[I_TO_REC] = to_rec
    I[I_NREC] = n_rec
    I[I_RING] = i_ring
    I[I_STATUS] = status
    I[I_KDIV] = k_div
    I[I_PENDING] = 1 if pending else 0
    return code


@kernel
def external_law(theta, t, x, trig, w, z, h):
    """The law of a loop whose commands come from outside (``external``): never called."""
    return 0.0


def initial_accumulators(x0: np.ndarray) -> np.ndarray:
    """Accumulators (slots ``ACC_*``) of a run that starts at state ``x0`` (4,)."""
    acc = np.zeros(N_ACC)
    acc[list(STEP_SLOTS)] = ACC_STEP_ZERO
    acc[list(STATE_SLOTS)] = (x0[0], x0[0])
    return acc


def second_half_from_rows(acc: np.ndarray, rows: np.ndarray, n_steps: int, dt: float) -> None:
    """Set the "second half" accumulators of an open-ended run from its recorded ``rows``
    (columns ``REC_COLUMNS``): the rows of the steps ``n_steps // 2 <= k < n_steps``."""
    k = np.rint(rows[:, 0] / dt)
    sel = (k >= n_steps // 2) & (k < n_steps)
    acc[ACC_SUM_ABS_E_2ND] = float(np.sum(np.abs(rows[sel, 2] - rows[sel, 7])))
    acc[ACC_STEPS_2ND] = float(np.count_nonzero(sel))
