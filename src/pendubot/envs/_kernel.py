r"""The compiled step of the Gymnasium environments: N plants, their rewards and observations.

One call advances every active environment by one control period: the agent's torque,
clipped to the torque limit, is held over ``n_sub`` fixed steps of ``dt`` of the package's
plant step (:func:`pendubot.simulation.kernel._step`, eq. (2), Euler or RK4), the divergence
rule of the closed loop (:func:`pendubot.simulation.kernel._state_ok`) stops a run that blows
up, the exosystem advances exactly (``w <- Phi w``, ``Phi = expm(S T)``), and the task's
reward and termination are evaluated on the state reached (the equations are in the
docstrings of :mod:`pendubot.envs.pendubot_env`).  The single environment calls the serial
compilation with N = 1, the vector environment the parallel one: the same source.

Layouts (float64 unless said)::

    cfg    (N_CFG,)          CFG_* slots below (shared by the N environments)
    plant  (N, N_PLANT)      p (8, PendubotParams.as_array), Phi (3x3 row-major), Q (3,)
    state  (N, N_STATE)      q1 q2 dq1 dq2 [rad, rad/s], w (3,), k (periods taken), hold
    torque (N,)              the agent's shoulder torque [N m] (clipped here)
    active (N,) bool         False: do not step (a fresh reset), only observe
    imp    (N_IMP,)          zeros: the plant step's imperfections (no friction)
    obs    (N, n_obs) float32
    out    (N, N_OUT)        OUT_* slots: reward, terminated, diverged, success, applied torque
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .._jit import borrowed, kernel, loop_kernel, parallel_kernel
from ..model.kernels import angle_trig_inlined
from ..simulation.imperfections import N_IMP
from ..simulation.kernel import _state_ok, _step, saturate

__all__ = ["step_envs", "step_envs_parallel", "no_imperfections", "wrap_angle", "TASK_TRACK",
           "TASK_BALANCE", "TASK_SWINGUP", "N_CFG", "N_PLANT", "N_STATE", "N_OUT", "NW", "OBS_SIZES"]

TASK_TRACK = 0
TASK_BALANCE = 1
TASK_SWINGUP = 2
#: Observation length of each task.
OBS_SIZES = (9, 6, 6)
#: Exosystem dimension (the paper's sinusoid, ``w = [1, sin(a t), cos(a t)]``).
NW = 3

# cfg slots
CFG_TASK = 0
CFG_TORQUE_LIMIT = 1  # [N m]
CFG_N_SUB = 2  # substeps per control period
CFG_DT = 3  # [s]
CFG_METHOD = 4  # METHOD_EULER or METHOD_RK4
CFG_MAX_SPEED = 5  # [rad/s]
CFG_C_TAU = 6  # torque cost weight [1/(N m)^2]
CFG_C_VEL = 7  # velocity cost weight [(s/rad)^2]
CFG_PENALTY = 8  # reward subtracted at termination [1]
CFG_LO = 9  # Track: q1 band low [rad]; Balance: angle limit [rad]; SwingUp: angle tolerance
CFG_HI = 10  # Track: q1 band high [rad]; SwingUp: speed tolerance [rad/s]
CFG_W_Q1 = 11  # Balance quadratic weights on e1, e2 [1/rad^2], dq1, dq2 [(s/rad)^2]
CFG_W_Q2 = 12
CFG_W_V1 = 13
CFG_W_V2 = 14
CFG_HOLD_STEPS = 15  # SwingUp: periods upright to count as held
N_CFG = 16

# plant slots
PL_P = 0
PL_PHI = 8
PL_Q = 17
N_PLANT = 20

# state slots
ST_Q1 = 0
ST_W = 4
ST_K = 7
ST_HOLD = 8
N_STATE = 9

# out slots
OUT_REWARD = 0
OUT_TERMINATED = 1
OUT_DIVERGED = 2
OUT_SUCCESS = 3
OUT_TAU = 4
N_OUT = 5

_TWO_PI = 2.0 * math.pi


def no_imperfections() -> np.ndarray:
    """The ``imp`` argument: zeros, shape ``(N_IMP,)`` (no friction; nothing else is read)."""
    return np.zeros(N_IMP)


_HALF_PI = 0.5 * math.pi


@kernel
def wrap_angle(a):
    """``a`` wrapped to ``[-pi, pi)`` [rad]: ``a - 2 pi floor((a + pi) / (2 pi))``."""
    return a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)


@kernel
def _advance(cfg, pl, st, tau_cmd, imp, out):
    """Advance one environment by one control period and write its reward row ``out``."""
    task = int(cfg[CFG_TASK])
    n_sub = int(cfg[CFG_N_SUB])
    dt = cfg[CFG_DT]
    method = int(cfg[CFG_METHOD])
    max_speed = cfg[CFG_MAX_SPEED]
    p = pl[PL_P:PL_P + 8]
    u = saturate(tau_cmd, cfg[CFG_TORQUE_LIMIT])
    q1 = st[0]
    q2 = st[1]
    v1 = st[2]
    v2 = st[3]
    ok = True
    for _ in range(n_sub):
        trig = angle_trig_inlined(q1, q2)
        n1, n2, n3, n4 = _step(p, method, dt, q1, q2, v1, v2, trig, u, imp, False)
        if not _state_ok(n1, n2, n3, n4, max_speed):
            ok = False  # keep the last state that passed
            break
        q1, q2, v1, v2 = n1, n2, n3, n4
    st[0] = q1
    st[1] = q2
    st[2] = v1
    st[3] = v2
    w0 = st[ST_W]
    w1 = st[ST_W + 1]
    w2 = st[ST_W + 2]
    for j in range(NW):
        st[ST_W + j] = (pl[PL_PHI + NW * j] * w0 + pl[PL_PHI + NW * j + 1] * w1
                        + pl[PL_PHI + NW * j + 2] * w2)
    st[ST_K] += 1.0
    c_tau = cfg[CFG_C_TAU]
    c_vel = cfg[CFG_C_VEL]
    terminated = not ok
    success = False
    if task == TASK_TRACK:
        y_ref = pl[PL_Q] * st[ST_W] + pl[PL_Q + 1] * st[ST_W + 1] + pl[PL_Q + 2] * st[ST_W + 2]
        reward = -abs(q2 - y_ref) - c_tau * u * u - c_vel * (v1 * v1 + v2 * v2)
        if q1 < cfg[CFG_LO] or q1 > cfg[CFG_HI]:
            terminated = True
    elif task == TASK_BALANCE:
        e1 = wrap_angle(q1 - _HALF_PI)
        e2 = wrap_angle(q2)
        reward = -(cfg[CFG_W_Q1] * e1 * e1 + cfg[CFG_W_Q2] * e2 * e2 + cfg[CFG_W_V1] * v1 * v1
                   + cfg[CFG_W_V2] * v2 * v2 + c_tau * u * u)
        if abs(e1) > cfg[CFG_LO] or abs(e2) > cfg[CFG_LO]:
            terminated = True
    else:
        s1, c1, s2, c2 = angle_trig_inlined(q1, q2)
        l1 = p[2]
        l2 = 2.0 * p[4]
        y_tip = l1 * s1 + l2 * (s1 * c2 + c1 * s2)
        reward = y_tip / (l1 + l2) - c_tau * u * u - c_vel * (v1 * v1 + v2 * v2)
        e1 = wrap_angle(q1 - _HALF_PI)
        e2 = wrap_angle(q2)
        tol = cfg[CFG_LO]
        vtol = cfg[CFG_HI]
        if abs(e1) < tol and abs(e2) < tol and abs(v1) < vtol and abs(v2) < vtol:
            st[ST_HOLD] += 1.0
        else:
            st[ST_HOLD] = 0.0
        success = st[ST_HOLD] >= cfg[CFG_HOLD_STEPS]
    if terminated:
        reward -= cfg[CFG_PENALTY]
    out[OUT_REWARD] = reward
    out[OUT_TERMINATED] = 1.0 if terminated else 0.0
    out[OUT_DIVERGED] = 0.0 if ok else 1.0
    out[OUT_SUCCESS] = 1.0 if success else 0.0
    out[OUT_TAU] = u


@kernel
def _observe(task, pl, st, obs):
    """Write the observation of one environment (layout in :mod:`pendubot.envs.pendubot_env`)."""
    s1, c1, s2, c2 = angle_trig_inlined(st[0], st[1])
    obs[0] = c1
    obs[1] = s1
    obs[2] = c2
    obs[3] = s2
    obs[4] = st[2]
    obs[5] = st[3]
    if task == TASK_TRACK:
        obs[6] = pl[PL_Q] * st[ST_W] + pl[PL_Q + 1] * st[ST_W + 1] + pl[PL_Q + 2] * st[ST_W + 2]
        obs[7] = st[ST_W + 1]
        obs[8] = st[ST_W + 2]


@kernel
def _borrow(cfg, plant, state, torque, active, obs, out, imp):
    """Borrowed views of the arrays (valid during the call that holds them)."""
    return (borrowed(cfg), borrowed(plant), borrowed(state), borrowed(torque),
            borrowed(active), borrowed(obs), borrowed(out), borrowed(imp))


@kernel
def _one(task, cfg, pl, st, torque, active, imp, obs, out):
    """Step one environment if ``active``, then observe it."""
    if active:
        _advance(cfg, pl, st, torque, imp, out)
    _observe(task, pl, st, obs)


@loop_kernel
def step_envs(cfg, plant, state, torque, active, imp, obs, out):
    """Step the active environments (module docstring) and observe all of them, in order
    (the single environment, N = 1)."""
    task = int(cfg[CFG_TASK])
    # borrowed views (pendubot._jit.borrowed): no reference counting at each inlined call
    cfg, plant, state, torque, active, obs, out, imp = _borrow(cfg, plant, state, torque,
                                                               active, obs, out, imp)
    for i in range(state.shape[0]):
        _one(task, cfg, plant[i], state[i], torque[i], active[i], imp, obs[i], out[i])


@parallel_kernel
def step_envs_parallel(cfg, plant, state, torque, active, imp, obs, out):
    """:func:`step_envs` with the environments spread over numba's threads (the vector
    environment); each environment's arithmetic is the same."""
    task = int(cfg[CFG_TASK])
    cfg, plant, state, torque, active, obs, out, imp = _borrow(cfg, plant, state, torque,
                                                               active, obs, out, imp)
    for i in prange(state.shape[0]):
        _one(task, cfg, plant[i], state[i], torque[i], active[i], imp, obs[i], out[i])
