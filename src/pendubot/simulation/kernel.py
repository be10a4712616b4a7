r"""The one compiled closed loop: plant, controller, exosystem, disturbance (section IV).

Each step ``k`` (``t_k = k dt``):

1. the law gives ``u_k = law(theta, t_k, x_k, w_k, z, dt)``;
2. the applied torque ``tau_k = u_k + d(t_k)`` (disturbance pulses) is held over
   ``[t_k, t_{k+1})`` (zero-order hold: the torque of row ``k`` of a trajectory);
3. the plant (eq. (2)) advances by one fixed step, explicit Euler (the paper's solver)
   ``x_{k+1} = x_k + dt f(x_k, tau_k)`` or classical RK4 with ``tau_k`` held;
4. the exosystem advances exactly, ``w_{k+1} = Phi w_k`` with ``Phi = expm(S dt)``;
5. a non-finite state or a joint speed above ``max_speed`` stops the run ("diverged").

Metrics are accumulated on the fly (so a batch needs no trajectory memory) in the array
``acc`` whose slots are the ``ACC_*`` constants below; :mod:`pendubot.simulation.result` turns
them into the user-facing metrics.  Recording writes every ``record_every``-th step into
``rec`` with columns ``t, q1, q2, dq1, dq2, u, tau, y_ref`` (``REC_COLUMNS``).
"""

from __future__ import annotations

import math

import numpy as np
from .._jit import kernel

from ..control.base import NZ
from ..control.dispatch import evaluate_law
from ..model.kernels import accelerations

__all__ = [
    "run_closed_loop",
    "REC_COLUMNS",
    "N_ACC",
    "METHOD_EULER",
    "METHOD_RK4",
    "METHODS",
    "STATUS_OK",
    "STATUS_DIVERGED",
]

REC_COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "u", "tau", "y_ref")
METHOD_EULER = 0
METHOD_RK4 = 1
METHODS = {"euler": METHOD_EULER, "rk4": METHOD_RK4}
STATUS_OK = 0
STATUS_DIVERGED = 1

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
ACC_MAX_ABS_DQ1 = 11
N_ACC = 12


@kernel
def _disturbance(pulses, t):
    """Sum of the additive shoulder-torque pulses ``[t_on, t_off, amplitude]`` active at ``t``."""
    d = 0.0
    for i in range(pulses.shape[0]):
        if pulses[i, 0] <= t < pulses[i, 1]:
            d += pulses[i, 2]
    return d


@kernel
def _step(p, method, dt, x, tau):
    """One fixed step of eq. (2) with the shoulder torque ``tau`` held; updates ``x`` in place."""
    q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
    if method == METHOD_EULER:
        a1, a2 = accelerations(p, q1, q2, v1, v2, tau, 0.0)
        x[0] = q1 + dt * v1
        x[1] = q2 + dt * v2
        x[2] = v1 + dt * a1
        x[3] = v2 + dt * a2
        return
    h2 = 0.5 * dt
    k1a, k1b = accelerations(p, q1, q2, v1, v2, tau, 0.0)
    k2a, k2b = accelerations(p, q1 + h2 * v1, q2 + h2 * v2, v1 + h2 * k1a, v2 + h2 * k1b, tau, 0.0)
    v1b, v2b = v1 + h2 * k1a, v2 + h2 * k1b
    k3a, k3b = accelerations(p, q1 + h2 * v1b, q2 + h2 * v2b, v1 + h2 * k2a, v2 + h2 * k2b, tau, 0.0)
    v1c, v2c = v1 + h2 * k2a, v2 + h2 * k2b
    k4a, k4b = accelerations(p, q1 + dt * v1c, q2 + dt * v2c, v1 + dt * k3a, v2 + dt * k3b, tau, 0.0)
    v1d, v2d = v1 + dt * k3a, v2 + dt * k3b
    s = dt / 6.0
    x[0] = q1 + s * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
    x[1] = q2 + s * (v2 + 2.0 * v2b + 2.0 * v2c + v2d)
    x[2] = v1 + s * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
    x[3] = v2 + s * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)


@kernel
def run_closed_loop(p, law_id, theta, z0, w0, Phi, Q, x0, dt, n_steps, method, pulses,
                    max_speed, record_every, rec, acc):
    """Run one closed loop for ``n_steps`` steps of ``dt``.

    Parameters
    ----------
    p : (8,) float64
        Plant parameters (may differ from the design's inside ``theta``).
    law_id : int
        Law to run (:func:`pendubot.control.dispatch.evaluate_law`).
    theta : (ntheta,) float64
        Law parameters.
    z0 : (NZ,) float64
        Initial law state.
    w0 : (nw,), Phi : (nw, nw), Q : (nw,)
        Exosystem initial state, exact transition ``expm(S dt)``, output row.
    x0 : (4,)
        Initial plant state.
    dt : float
        Step [s].
    n_steps : int
        Number of steps; states ``x_0 .. x_n`` are visited.
    method : int
        ``METHOD_EULER`` or ``METHOD_RK4``.
    pulses : (npulse, 3)
        Disturbance pulses ``[t_on, t_off, amplitude N m]``.
    max_speed : float
        Divergence threshold on ``|dq1|`` and ``|dq2|`` [rad/s].
    record_every : int
        Record rows at ``k = 0, r, 2r, ...``; ``rec`` must have ``n_steps // r + 1`` rows
        (or 0 rows to record nothing).
    rec : (nrec, 8) float64
        Output trajectory (columns ``REC_COLUMNS``).
    acc : (N_ACC,) float64
        Output accumulators (slots ``ACC_*``).

    Returns
    -------
    n_rec : int
        Rows of ``rec`` written.
    status : int
        ``STATUS_OK`` or ``STATUS_DIVERGED``.
    k_div : int
        Index of the first state found diverged (``-1`` if none); it diverged at ``k_div dt``.
    """
    nw = w0.shape[0]
    x = x0.copy()
    w = w0.copy()
    wn = np.empty(nw)
    z = z0.copy()
    do_rec = rec.shape[0] > 0
    for i in range(N_ACC):
        acc[i] = 0.0
    acc[ACC_Q1_MIN] = x[0]
    acc[ACC_Q1_MAX] = x[0]
    acc[ACC_MAX_ABS_DQ1] = abs(x[2])
    half = n_steps // 2
    n_rec = 0
    u_prev = 0.0
    status = STATUS_OK
    k_div = -1
    for k in range(n_steps + 1):
        t = k * dt
        u = evaluate_law(law_id, theta, t, x, w, z, dt)
        tau = u + _disturbance(pulses, t)
        yref = 0.0
        for j in range(nw):
            yref += Q[j] * w[j]
        if do_rec and k % record_every == 0:
            rec[n_rec, 0] = t
            rec[n_rec, 1] = x[0]
            rec[n_rec, 2] = x[1]
            rec[n_rec, 3] = x[2]
            rec[n_rec, 4] = x[3]
            rec[n_rec, 5] = u
            rec[n_rec, 6] = tau
            rec[n_rec, 7] = yref
            n_rec += 1
        if k == n_steps:
            break
        if not math.isfinite(tau):
            status = STATUS_DIVERGED
            k_div = k
            break
        e = abs(x[1] - yref)
        acc[ACC_STEPS] += 1.0
        acc[ACC_SUM_ABS_E] += e
        acc[ACC_SUM_E2] += e * e
        if e > acc[ACC_MAX_ABS_E]:
            acc[ACC_MAX_ABS_E] = e
        if abs(tau) > acc[ACC_MAX_ABS_TAU]:
            acc[ACC_MAX_ABS_TAU] = abs(tau)
        acc[ACC_SUM_TAU2] += tau * tau * dt
        if k > 0:
            acc[ACC_TV_U] += abs(u - u_prev)
        u_prev = u
        if k >= half:
            acc[ACC_SUM_ABS_E_2ND] += e
            acc[ACC_STEPS_2ND] += 1.0
        _step(p, method, dt, x, tau)
        for i in range(nw):
            s = 0.0
            for j in range(nw):
                s += Phi[i, j] * w[j]
            wn[i] = s
        for i in range(nw):
            w[i] = wn[i]
        if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])
                and math.isfinite(x[3])) or abs(x[2]) > max_speed or abs(x[3]) > max_speed:
            status = STATUS_DIVERGED
            k_div = k + 1
            break
        if x[0] < acc[ACC_Q1_MIN]:
            acc[ACC_Q1_MIN] = x[0]
        if x[0] > acc[ACC_Q1_MAX]:
            acc[ACC_Q1_MAX] = x[0]
        if abs(x[2]) > acc[ACC_MAX_ABS_DQ1]:
            acc[ACC_MAX_ABS_DQ1] = abs(x[2])
    return n_rec, status, k_div
