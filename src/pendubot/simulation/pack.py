r"""Packs: ``LANES`` runs of a batch stepped in lockstep, so that the compiler vectorizes the
plant across them (independent runs interleaved in the inner loop).

:func:`pack_loop_body` advances the lanes of a pack (state set by :func:`init_pack`, results
read by :func:`finish_pack`) one step of all of them at a time, in loops over the lanes, for
a range of steps:

1. sines and cosines of the angles (:func:`pendubot.model.kernels.angle_trig_bounded`);
2. at a controller sample, the sensors (:func:`pendubot.simulation.kernel.sense` lane by
   lane, their deviates ``_measurement_deviates`` across the lanes) and the law (the design's
   lane law across the lanes, or lane by lane), then the torque deviates
   (``_torque_deviates``);
3. the disturbance pulses (``_disturbance_lanes``), then the actuator (``_actuate_lanes``, or
   :func:`pendubot.simulation.kernel.actuate` lane by lane), or the torque limit alone;
4. the accumulators, the Euler step of eq. (2) with the joint friction and the divergence
   check (``_euler_lanes``).

A run of a pack equals its single run of :func:`pendubot.simulation.kernel.loop_body` bit for
bit (``tests/test_batch.py``).  Which runs a pack takes: :func:`pack_eligible` and
:func:`pack_signature`; the layout of the lanes' data: :class:`PackState`.  Why the loops are
written as they are, and what they cost: ``docs/design/simulation.md``, "Packs".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import body_kernel, borrowed, called_kernel, kernel, loop_kernel
from ..model.hyperbolic import TANH_ONE_FROM, tanh
from ..model.kernels import angle_trig, angle_trig_bounded, friction_torques_of
from ..model.trig import SINCOS_EXACT_BELOW
from . import imperfections as _imp
from .imperfections import box_muller, xoshiro_next
from .kernel import (ACC_STEP_ZERO, C_ACTUATING, C_ALAG, C_CLAG, C_FRIC, C_H, C_KAL, C_KRESP,
                     C_LAG_ON, C_M, C_ND, C_NMD, C_NOISY, C_RESP_ON, C_SENSING, C_STAU,
                     METHOD_EULER, N_C, STATUS_DIVERGED, STATUS_OK, _advance_exosystem,
                     _state_ok, accumulate_state, accumulate_step, actuate, constants_of_row,
                     delay_measurement, euler_step, imperfection_constants, pulse_torque,
                     saturate, sense, start_ring, store_accumulators)

__all__ = ["LANES", "N_ROWS", "PackInputs", "PackState", "init_pack", "finish_pack",
           "pack_loop_body", "pack_eligible", "pack_signature", "no_lane_law"]

#: Runs per pack.  32 lanes: eight 256-bit vectors of four doubles per row, enough
#: independent work per step to hide the latency of the scalar law loop.
LANES = 32

# rows of W
_Q1, _Q2, _V1, _V2, _S1, _C1, _S2, _C2, _U, _UPREV, _TAU, _ALIVE, _KDIV, _LIM = range(14)
_X0 = 14  # 4 rows: the initial state (a stopped lane restarts from it)
_A = 18  # 9 rows: step sums (accumulate_step)
_B = 27  # 2 rows: state extrema (accumulate_state)
_F = 29  # 8 rows: the sensors' state (qp1, qp2, vh1, vh2, xh1 .. xh4 of kernel.sense)
_USUM, _SLAG, _SRESP, _IRING, _TOS = 37, 38, 39, 40, 41  # actuator state, sample countdown
_M = 42  # 4 rows: the measured state of the last sample
_MT = 46  # 4 rows: its sines and cosines
_T = 50  # LANE_SCRATCH rows: scratch of the lane laws
#: Scratch rows a lane law may use from its ``row_scratch`` on (:mod:`pendubot.control.base`).
LANE_SCRATCH = 11
_NTAU, _STAU = 61, 62  # the sample's deviate of the torque stream (held), its sigma
_D = 63  # the step's disturbance torque
_NOISY = 64  # 1 if the lane's run has measurement noise
_NM = 65  # 4 rows: the sample's deviates of the measurement stream (kernel.measurement_deviates)
_SG = 69  # 2 rows: the step's smooth signs tanh(dq_i / eps) of the Coulomb friction
_UD = 71  # the step's command out of the delay line
_KRESP, _CLAG, _ALAG = 72, 73, 74  # the actuator's constants (kernel.imperfection_constants)
_FX = 75  # 2 rows: the arguments dq_i / eps of those signs
N_ROWS = 77


@kernel
def _step_sums(W, l):
    """Lane ``l``'s step sums (rows ``_A ..``), the tuple of ``accumulate_step``."""
    L = LANES
    return (W[_A * L + l], W[(_A + 1) * L + l], W[(_A + 2) * L + l], W[(_A + 3) * L + l],
            W[(_A + 4) * L + l], W[(_A + 5) * L + l], W[(_A + 6) * L + l],
            W[(_A + 7) * L + l], W[(_A + 8) * L + l])


@kernel
def _state_extrema(W, l):
    """Lane ``l``'s state extrema (rows ``_B ..``), the tuple of ``accumulate_state``."""
    L = LANES
    return W[_B * L + l], W[(_B + 1) * L + l]


def pack_eligible(method: int, recording: bool) -> bool:
    """True if runs with integrator ``method`` and no trajectory (``recording`` False) can run
    in packs: the explicit Euler method, whatever the imperfections (a pack takes any
    imperfections, plant parameters and pulses per lane).  Other runs (RK4, trajectories) go
    run by run through :func:`pendubot.simulation.kernel.loop_body`."""
    return method == METHOD_EULER and not recording


def pack_signature(c: tuple) -> tuple:
    """What the lanes of one pack share, from a run's constants ``c``
    (:func:`pendubot.simulation.kernel.imperfection_constants`): the controller's steps per
    sample and whether it senses, actuates and has friction: what decides the pack loop's
    branches.  :func:`pendubot.simulate_batch` packs runs of one signature together: a batch
    of one signature by default, and any batch, grouped by signature, with
    ``lockstep=True``."""
    return (c[C_M], c[C_SENSING], c[C_ACTUATING], c[C_FRIC])


@kernel
def no_lane_law(theta, w, W, L, row_q1, row_s1, row_u, row_scratch):
    """The lane law of a design that has none (never called: the lanes run the law one by one)."""
    return


@loop_kernel
def init_pack(runs, P, Z0, w0, X0, Pulses, Imp, RNG0, dt, W, PT, Z, w, C, IT, ring, RM, RT,
              PL):
    """Set the state of a pack whose lanes carry the runs ``runs`` of a batch.

    Parameters
    ----------
    runs : (LANES,) int64
        Run index of each lane; lanes beyond the pack's own runs repeat a real run (their
        results are discarded).
    P, Z0, w0, X0, Pulses, Imp, RNG0
        The batch's plant parameters (N, 8), law states (N or 1, nz), exosystem start (nw,),
        initial states (N, 4), disturbance pulses (N, npulse, 3), imperfection rows (N,
        N_IMP) and noise generators (N, 2, 4).
    dt : float
        Step [s].
    W : (N_ROWS * LANES,) float64
        Written: the pack's working rows (states, accumulators, flags).
    PT : (8, LANES) float64
        Written: the plant parameters, one column per lane.
    Z : (LANES, nz) float64
        Written: the lanes' law states.
    w : (nw,) float64
        Written: the exosystem state (one for the pack).
    C : (LANES, N_C) float64
        Written: the lanes' imperfection constants (``kernel.imperfection_constants``).
    IT : (N_IMP, LANES) float64
        Written: the imperfection rows, one column per lane.
    ring : (LANES, n) float64
        Written: the lanes' delay rings (:func:`pendubot.simulation.kernel.ring_length`):
        zeros, then ``x0`` in the delayed measurements.
    RM, RT : (4, LANES) uint64
        Written: the lanes' measurement and torque streams, one row per state word.
    PL : (npulse, 3, LANES) float64
        Written: the lanes' disturbance pulses, one column per lane.
    """
    shared_z = Z0.shape[0] == 1
    W[:] = 0.0
    w[:] = w0
    for l in range(LANES):
        i = runs[l]
        Z[l] = Z0[0] if shared_z else Z0[i]
        for j in range(4):
            W[(_X0 + j) * LANES + l] = X0[i, j]
            W[(_Q1 + j) * LANES + l] = X0[i, j]
            W[(_M + j) * LANES + l] = X0[i, j]
        for j in range(8):
            PT[j, l] = P[i, j]
        for j in range(Imp.shape[1]):
            IT[j, l] = Imp[i, j]
        for j in range(Pulses.shape[1]):
            for c in range(3):
                PL[j, c, l] = Pulses[i, j, c]
        c = imperfection_constants(Imp[i], dt)
        for j in range(N_C):
            C[l, j] = c[j]
        start_ring(ring[l], int(c[C_ND]), int(c[C_NMD]), X0[i])
        for j in range(4):
            RM[j, l] = RNG0[i, _imp.STREAM_MEASUREMENT, j]
            RT[j, l] = RNG0[i, _imp.STREAM_TORQUE, j]
        W[_STAU * LANES + l] = c[C_STAU]
        W[_NOISY * LANES + l] = c[C_NOISY]
        W[_KRESP * LANES + l] = c[C_KRESP]
        W[_CLAG * LANES + l] = c[C_CLAG]
        W[_ALAG * LANES + l] = c[C_ALAG]
        for j in range(9):
            W[(_A + j) * LANES + l] = ACC_STEP_ZERO[j]
        W[_B * LANES + l] = X0[i, 0]
        W[(_B + 1) * LANES + l] = X0[i, 0]
        W[_ALIVE * LANES + l] = 1.0
        W[_KDIV * LANES + l] = -1.0
        W[_LIM * LANES + l] = Imp[i, _imp.IMP_TORQUE_LIMIT]


@loop_kernel
def finish_pack(runs, count, W, Acc, Out):
    """Write the results of the pack's first ``count`` lanes into the batch's ``Acc`` (N,
    N_ACC) and ``Out`` (N, 3: rows kept, status, divergence step) rows."""
    for l in range(count):
        i = runs[l]
        store_accumulators(Acc[i], _step_sums(W, l), _state_extrema(W, l))
        k_div = int(W[_KDIV * LANES + l])
        Out[i, 0] = 0
        Out[i, 1] = STATUS_OK if k_div < 0 else STATUS_DIVERGED
        Out[i, 2] = k_div


class PackInputs(NamedTuple):
    """What the packs of a batch read and never write, one record for every call."""

    #: (N or 1, ntheta) law parameters (read-only): one row per run, or one for all.
    Theta: np.ndarray
    #: (nw, nw) exact exosystem transition ``expm(S dt)``.
    Phi: np.ndarray
    #: (nw,) exosystem output row.
    Q: np.ndarray
    #: Step [s].
    dt: float
    #: Steps of the whole run (the second half starts at ``n_steps // 2``).
    n_steps: int
    #: Divergence threshold on ``|dq1|`` and ``|dq2|`` [rad/s].
    max_speed: float
    #: (N, N_IMP) imperfection rows (the observer's model and gain are read from them).
    Imp: np.ndarray


class PackState(NamedTuple):
    """One pack's state (:func:`init_pack`), read and written back by every call; in
    :func:`run_packs <pendubot.simulation.loops>` each array with a leading axis of packs.

    Lane data live in one flat scratch array ``W`` of ``N_ROWS`` rows of ``LANES`` values (row
    ``r`` of lane ``l`` at ``W[r * LANES + l]``): constant offsets from one base, which is what
    lets the compiler prove the lanes independent and vectorize; the plant parameters in
    ``PT`` of shape (8, LANES), one column per lane, read into a tuple of values for the
    kernels' ``p`` (a view ``PT[:, l]`` would be read with gathers).
    """

    #: (N_ROWS * LANES,) the lanes' working rows.
    W: np.ndarray
    #: (8, LANES) the lanes' plant parameters.
    PT: np.ndarray
    #: (LANES, nz) the lanes' law states.
    Z: np.ndarray
    #: (nw,) the exosystem state (one for the pack).
    w: np.ndarray
    #: (4,) scratch: one lane's state for a law evaluated lane by lane.
    xm: np.ndarray
    #: (nw,) scratch of the exosystem update.
    wn: np.ndarray
    #: (LANES, N_C) the lanes' imperfection constants (read-only after init_pack).
    C: np.ndarray
    #: (N_IMP, LANES) the lanes' imperfection rows (friction, read by the plant's step).
    IT: np.ndarray
    #: (LANES, max(nd, 1)) the lanes' delay lines.
    ring: np.ndarray
    #: (4, LANES) uint64: the state words of the lanes' measurement streams, one row per word.
    RM: np.ndarray
    #: (4, LANES) uint64: the state words of the lanes' torque streams, one row per word.
    RT: np.ndarray
    #: (npulse, 3, LANES) the lanes' disturbance pulses ``[t_on, t_off, amplitude]``.
    PL: np.ndarray


@kernel
def _lane_deviates(R, W, on_row, out_row, count):
    """``count`` successive standard normal deviates of the lanes' streams ``R`` (4, LANES:
    one row per state word) into rows ``out_row .. out_row + count - 1``, each lane's stream
    advanced only if its row ``on_row`` is > 0 (zeros otherwise), as
    :func:`pendubot.simulation.kernel.torque_deviate` and
    :func:`~pendubot.simulation.kernel.measurement_deviates` draw them for one run: the same
    :func:`~pendubot.simulation.imperfections.xoshiro_next` and
    :func:`~pendubot.simulation.imperfections.box_muller`, across the lanes (vectorized)."""
    L = LANES
    for d in range(count):
        for l in range(L):
            s0, s1, s2, s3 = R[0, l], R[1, l], R[2, l], R[3, l]
            u1, s0, s1, s2, s3 = xoshiro_next(s0, s1, s2, s3)
            u2, s0, s1, s2, s3 = xoshiro_next(s0, s1, s2, s3)
            on = W[on_row * L + l] > 0.0
            R[0, l] = s0 if on else R[0, l]
            R[1, l] = s1 if on else R[1, l]
            R[2, l] = s2 if on else R[2, l]
            R[3, l] = s3 if on else R[3, l]
            n = box_muller(u1, u2)
            W[(out_row + d) * L + l] = n if on else 0.0


@called_kernel
def _torque_deviates(RT, W):
    """The controller sample's deviates of the lanes' torque streams into row ``_NTAU``
    (those with torque noise, row ``_STAU`` > 0; held until the next sample):
    ``_lane_deviates``; a call, compiled once for every law's packs."""
    _lane_deviates(RT, W, _STAU, _NTAU, 1)


@called_kernel
def _measurement_deviates(RM, W):
    """The sample's four deviates of the lanes' measurement streams into rows ``_NM ..`` (those
    with measurement noise, row ``_NOISY``): ``_lane_deviates``; a call, as
    ``_torque_deviates``."""
    _lane_deviates(RM, W, _NOISY, _NM, 4)


@kernel
def _euler_lanes(W, PT, IT, k, half, yref, dt, max_speed, fric):
    """Step 4 of the module docstring for step ``k`` of every lane: the accumulators, the
    Euler step of eq. (2) (with the joint friction of ``IT`` if ``fric``) and the divergence
    check; returns the number of lanes still running.

    Vectorized, with friction or without: ``fric`` is a literal, chosen once per step by the
    caller, so that runs without friction do not evaluate the smooth Coulomb term's ``tanh``;
    with friction, its smooth signs come first, across the lanes (``_friction_signs``)."""
    L = LANES
    alive = 0
    for l in range(L):
        tau = W[_TAU * L + l]
        u = W[_U * L + l]
        live = W[_ALIVE * L + l] > 0.0
        ok = live and math.isfinite(tau)
        q1 = W[_Q1 * L + l]
        q2 = W[_Q2 * L + l]
        v1 = W[_V1 * L + l]
        v2 = W[_V2 * L + l]
        a = _step_sums(W, l)
        an = accumulate_step(a, k, half, q2 - yref, tau, u, W[_UPREV * L + l], dt)
        for j in range(9):
            W[(_A + j) * L + l] = an[j] if ok else a[j]
        W[_UPREV * L + l] = u
        # the plant parameters as values (a view PT[:, l] is read with gathers)
        p = (PT[0, l], PT[1, l], PT[2, l], PT[3, l], PT[4, l], PT[5, l], PT[6, l], PT[7, l])
        f1 = 0.0
        f2 = 0.0
        if fric:  # (a literal: this branch is decided at compile time)
            f1, f2 = friction_torques_of(IT[_imp.IMP_VISCOUS1, l], IT[_imp.IMP_VISCOUS2, l],
                                         IT[_imp.IMP_COULOMB1, l], IT[_imp.IMP_COULOMB2, l],
                                         v1, v2, W[_SG * L + l], W[(_SG + 1) * L + l])
        n1, n2, n3, n4 = euler_step(p, dt, q1, q2, v1, v2, W[_S1 * L + l], W[_C1 * L + l],
                                    W[_S2 * L + l], W[_C2 * L + l], tau, f1, f2)
        good = ok and _state_ok(n1, n2, n3, n4, max_speed)
        b = _state_extrema(W, l)
        bn = accumulate_state(b, n1)
        for j in range(2):
            W[(_B + j) * L + l] = bn[j] if good else b[j]
        # a lane that stops here: diverged at k (torque) or k + 1 (state)
        kd = W[_KDIV * L + l]
        W[_KDIV * L + l] = kd if (good or not live) else (k + 1.0 if ok else k * 1.0)
        W[_ALIVE * L + l] = 1.0 if good else 0.0
        W[_Q1 * L + l] = n1 if good else W[_X0 * L + l]
        W[_Q2 * L + l] = n2 if good else W[(_X0 + 1) * L + l]
        W[_V1 * L + l] = n3 if good else W[(_X0 + 2) * L + l]
        W[_V2 * L + l] = n4 if good else W[(_X0 + 3) * L + l]
        alive += 1 if good else 0  # an integer sum: a float one would not vectorize
    return alive


@kernel
def _put4(W, row, l, v):
    """The four values ``v`` into rows ``row .. row + 3`` of lane ``l``."""
    L = LANES
    W[row * L + l] = v[0]
    W[(row + 1) * L + l] = v[1]
    W[(row + 2) * L + l] = v[2]
    W[(row + 3) * L + l] = v[3]


@kernel
def _measured_trig(W):
    """The sines and cosines of the lanes' measured angles (rows ``_M``, ``_M + 1``) into rows
    ``_MT ..``: :func:`pendubot.model.kernels.angle_trig`, as the single run computes them;
    across the lanes (vectorized, :func:`~pendubot.model.kernels.angle_trig_bounded`: the
    same values) when every angle is within its bound, as the measured angles of a bounded
    state are, else lane by lane."""
    L = LANES
    inside = 0
    for l in range(L):
        a = abs(W[_M * L + l])
        b = abs(W[(_M + 1) * L + l])
        inside += 1 if (a <= SINCOS_EXACT_BELOW and b <= SINCOS_EXACT_BELOW) else 0
    if inside == L:
        for l in range(L):
            _put4(W, _MT, l, angle_trig_bounded(W[_M * L + l], W[(_M + 1) * L + l]))
    else:
        for l in range(L):
            _put4(W, _MT, l, angle_trig(W[_M * L + l], W[(_M + 1) * L + l]))


@kernel
def _actuate_lanes(W, ring, i_ring, nd, resp, lag, kal):
    """:func:`pendubot.simulation.kernel.actuate` for every lane of a pack whose lanes share
    the delay ``nd`` [steps] and the flags ``resp``, ``lag``, ``kal`` (so one delay-line
    position ``i_ring`` for all): its operations in its order, across the lanes (vectorized),
    the constants from rows; the applied torque plus the disturbance into row ``_TAU``.
    Returns the delay line's next position."""
    L = LANES
    if nd > 0:
        for l in range(L):
            W[_UD * L + l] = ring[l, i_ring]
            ring[l, i_ring] = W[_U * L + l]
        i_ring += 1
        if i_ring == nd:
            i_ring = 0
    else:
        for l in range(L):
            W[_UD * L + l] = W[_U * L + l]
    for l in range(L):
        ud = W[_UD * L + l]
        lim = W[_LIM * L + l]
        s_resp = W[_SRESP * L + l]
        ud_r = saturate(s_resp + W[_KRESP * L + l] * (ud - s_resp), lim)
        ud = ud_r if resp else saturate(ud, lim)
        W[_SRESP * L + l] = ud if resp else s_resp
        usum = W[_USUM * L + l]
        W[_USUM * L + l] = usum + ud if kal else usum
        s_lag = W[_SLAG * L + l]
        tm_l = ud + (s_lag - ud) * W[_CLAG * L + l]
        s_lag_n = ud + (s_lag - ud) * W[_ALAG * L + l]
        tm = tm_l if lag else ud
        W[_SLAG * L + l] = s_lag_n if lag else s_lag
        stau = W[_STAU * L + l]
        tm = tm + stau * W[_NTAU * L + l] if stau > 0.0 else tm
        W[_TAU * L + l] = tm + W[_D * L + l]
    return i_ring


#: The argument a joint without Coulomb friction stores: never near rest, never recomputed.
_NEVER_NEAR = 1e300


@called_kernel
def _friction_signs(W, IT):
    """The step's smooth signs ``tanh(dq_i / eps)`` of the lanes' Coulomb friction into rows
    ``_SG``, ``_SG + 1``: :func:`pendubot.model.kernels.smooth_sign`, as
    :func:`~pendubot.model.kernels.friction_torques` computes them for one run, before the
    vectorized Euler step, in its two cases: across the lanes ``+-1``, the value of a joint
    that moves (``|dq| >= 22 eps``: most steps of a tracking run), the arguments kept in rows
    ``_FX``; then, only if some joint is nearly at rest, fdlibm's ``tanh`` for those joints
    (:func:`pendubot.model.hyperbolic.tanh`, computed across the lanes, the others kept).
    Both loops vectorize; the C library's ``tanh``, called lane by lane, took a large share
    of an imperfect pack's time (measured: ``docs/design/simulation.md``, "Packs").  A call,
    compiled once for every law's packs (the branch-free ``tanh`` inlined is a large piece of
    IR).  Without Coulomb friction at a joint its sign is 0: the bits of any sign there
    (``F_c sg`` is ``+-0`` either way, and ``x - (+0) = x - (-0)`` for the ``x`` it meets)."""
    L = LANES
    near = 0
    for l in range(L):
        eps = IT[_imp.IMP_FRICTION_EPS, l]
        x1 = W[_V1 * L + l] / eps
        x2 = W[_V2 * L + l] / eps
        on1 = IT[_imp.IMP_COULOMB1, l] != 0.0
        on2 = IT[_imp.IMP_COULOMB2, l] != 0.0
        W[_SG * L + l] = math.copysign(1.0, x1) if on1 else 0.0
        W[(_SG + 1) * L + l] = math.copysign(1.0, x2) if on2 else 0.0
        W[_FX * L + l] = x1 if on1 else _NEVER_NEAR
        W[(_FX + 1) * L + l] = x2 if on2 else _NEVER_NEAR
        # (not >=: a nan is near, and goes to tanh as smooth_sign sends it)
        near += 1 if ((on1 and not abs(x1) >= TANH_ONE_FROM)
                      or (on2 and not abs(x2) >= TANH_ONE_FROM)) else 0
    if near > 0:
        for l in range(L):
            x1 = W[_FX * L + l]
            x2 = W[(_FX + 1) * L + l]
            t1 = tanh(x1)
            t2 = tanh(x2)
            W[_SG * L + l] = W[_SG * L + l] if abs(x1) >= TANH_ONE_FROM else t1
            W[(_SG + 1) * L + l] = W[(_SG + 1) * L + l] if abs(x2) >= TANH_ONE_FROM else t2


@kernel
def _disturbance_lanes(PL, t, W):
    """The lanes' disturbance torques at ``t`` into row ``_D``: for each lane the sum of
    :func:`~pendubot.simulation.kernel.pulse_torque` over its pulses ``PL[:, :, l]`` in order,
    as ``kernel._disturbance`` sums them for one run (the lanes
    inside, vectorized)."""
    L = LANES
    for l in range(L):
        W[_D * L + l] = 0.0
    for i in range(PL.shape[0]):
        for l in range(L):
            W[_D * L + l] += pulse_torque(PL[i, 0, l], PL[i, 1, l], PL[i, 2, l], t)


@kernel
def pack_state(packs, j):
    """Pack ``j``'s :class:`PackState` from the stacked states of a batch's packs."""
    return PackState(packs.W[j], packs.PT[j], packs.Z[j], packs.w[j], packs.xm[j], packs.wn[j],
                     packs.C[j], packs.IT[j], packs.ring[j], packs.RM[j], packs.RT[j],
                     packs.PL[j])


@body_kernel
def pack_loop_body(law, lane_law, has_lanes, runs, pack, inputs, k0, k1):
    """Steps ``k0 .. k1 - 1`` of the lockstep loop of a pack (state from :func:`init_pack`,
    results by :func:`finish_pack`), on borrowed views (valid: it runs as a function of its
    own in the law's generated module, where ``law``, ``lane_law`` and ``has_lanes`` are bound,
    see :mod:`pendubot.simulation.loops` and :func:`pendubot._jit.borrowed`).  A run of
    ``n_steps`` steps in pieces gives the bits of one piece (a long run goes in pieces, so that
    Ctrl-C is seen in between).  ``runs`` (LANES,) are the lanes' runs, of one
    :func:`pack_signature`; ``pack`` its :class:`PackState`, ``inputs`` the batch's
    :class:`PackInputs`.  ``law`` is the law's scalar kernel; ``lane_law`` its kernel across
    the lanes if ``has_lanes`` (protocol in :mod:`pendubot.control.base`).  Returns the
    number of lanes still running (0: the pack is done).

    The steps of the module docstring.  At a controller sample the sensors run lane by lane
    (:func:`pendubot.simulation.kernel.sense`, if the runs have any, their noise deviates
    drawn across the lanes first, vectorized; otherwise the state is copied to the rows of
    the measured state, so that the law reads rows at constant offsets).  The law runs across
    the lanes, vectorized, when the design has a lane law (the TS regulator's
    :func:`pendubot.control.ts_fuzzy.ts_law_lanes`) and every lane has the same design;
    otherwise lane by lane (scalar code, but the lanes' chains are independent, so the
    processor overlaps them); then, with torque noise, the sample's torque deviates across
    the lanes (vectorized), held until the next sample.  The actuator, if the runs have a
    delay, lag, responsiveness, torque noise or observer, runs across the lanes when they
    share the delay and the stages (``_actuate_lanes``), otherwise lane by lane.

    Every lane runs exactly the operations of :func:`pendubot.simulation.kernel.loop_body`
    for its run, in the same order (the same kernels: ``accumulate_step``, ``euler_step``,
    ``_state_ok``, ...; the SIMD instructions round as the scalar ones do, and no operation
    is contracted or reordered), so a run of a pack equals its single run bit for bit:
    tested in ``tests/test_batch.py``.  A lane that diverges keeps its status and
    accumulators from then on; it goes on stepping from its initial state, its results
    ignored, until every lane of the pack has stopped or the run ends.
    """
    W, PT, Z, w, xm, wn, C, IT, ring, RM, RT, PL = pack
    Theta, Phi, Q, dt, n_steps, max_speed, Imp = inputs
    shared_theta = Theta.shape[0] == 1
    nw = w.shape[0]
    W = borrowed(W)
    PT = borrowed(PT)
    Z = borrowed(Z)
    xm = borrowed(xm)
    w = borrowed(w)
    wn = borrowed(wn)
    C = borrowed(C)
    IT = borrowed(IT)
    ring = borrowed(ring)
    RM = borrowed(RM)
    RT = borrowed(RT)
    Theta = borrowed(Theta)
    Phi = borrowed(Phi)
    Q = borrowed(Q)
    PL = borrowed(PL)
    Imp = borrowed(Imp)
    runs = borrowed(runs)
    half = n_steps // 2
    L = LANES
    theta0 = Theta[0]
    # what the lanes share (one signature): lane 0's constants say it
    c0 = constants_of_row(C[0])
    m = int(c0[C_M])
    h = c0[C_H]
    sensing = c0[C_SENSING] != 0.0
    actuating = c0[C_ACTUATING] != 0.0
    fric = c0[C_FRIC] != 0.0
    observer = False
    torque_noise = False
    # the actuator across the lanes when they share its delay and its stages
    nd = int(c0[C_ND])
    resp = c0[C_RESP_ON] != 0.0
    lag = c0[C_LAG_ON] != 0.0
    kal = c0[C_KAL] != 0.0
    shared_actuator = True
    for l in range(L):
        observer = observer or C[l, C_KAL] != 0.0
        torque_noise = torque_noise or C[l, C_STAU] > 0.0
        shared_actuator = (shared_actuator and int(C[l, C_ND]) == nd
                           and (C[l, C_RESP_ON] != 0.0) == resp
                           and (C[l, C_LAG_ON] != 0.0) == lag and (C[l, C_KAL] != 0.0) == kal)
    # a law across the lanes needs one design for all of them and (the TS law) finite
    # inactive-rule outputs (its zero memberships times them must be zeros: bounded speeds,
    # and no observer, whose estimate may grow without bound before a run diverges)
    lanes = has_lanes and shared_theta and max_speed <= 1e100 and not observer
    to_sample = int(W[_TOS * L])  # steps until the next controller sample (one for all)
    alive = 0
    for l in range(L):
        alive += 1 if W[_ALIVE * L + l] > 0.0 else 0
    if alive == 0:
        return 0
    for k in range(k0, k1):
        t = k * dt
        # 1. sines and cosines (vectorized)
        for l in range(L):
            _put4(W, _S1, l, angle_trig_bounded(W[_Q1 * L + l], W[_Q2 * L + l]))
        # 2. at a controller sample, the sensors (lane by lane) and the law (across the
        # lanes, vectorized, or lane by lane)
        if to_sample == 0:
            if sensing:
                _measurement_deviates(RM, W)
                for l in range(L):
                    i = runs[l]
                    f = (W[_F * L + l], W[(_F + 1) * L + l], W[(_F + 2) * L + l],
                         W[(_F + 3) * L + l], W[(_F + 4) * L + l], W[(_F + 5) * L + l],
                         W[(_F + 6) * L + l], W[(_F + 7) * L + l])
                    xs, fs, usum = sense(constants_of_row(C[l]),
                                         Imp[i, _imp.IMP_OBS_P:_imp.IMP_OBS_P + 8],
                                         Imp[i, _imp.IMP_OBS_GAIN:_imp.IMP_OBS_GAIN + 8], k,
                                         W[_Q1 * L + l], W[_Q2 * L + l], W[_V1 * L + l],
                                         W[_V2 * L + l], f, W[_USUM * L + l],
                                         (W[_NM * L + l], W[(_NM + 1) * L + l],
                                          W[(_NM + 2) * L + l], W[(_NM + 3) * L + l]))
                    _put4(W, _M, l, xs)
                    f1, f2, f3, f4, f5, f6, f7, f8 = fs
                    W[_F * L + l] = f1
                    W[(_F + 1) * L + l] = f2
                    W[(_F + 2) * L + l] = f3
                    W[(_F + 3) * L + l] = f4
                    W[(_F + 4) * L + l] = f5
                    W[(_F + 5) * L + l] = f6
                    W[(_F + 6) * L + l] = f7
                    W[(_F + 7) * L + l] = f8
                    W[_USUM * L + l] = usum
                    nmd = int(C[l, C_NMD])
                    if nmd > 0:  # the output of the sample nmd earlier, as the single loop
                        _put4(W, _M, l, delay_measurement(
                            ring[l], int(C[l, C_ND]), nmd, k, m, W[_M * L + l],
                            W[(_M + 1) * L + l], W[(_M + 2) * L + l], W[(_M + 3) * L + l]))
                _measured_trig(W)
            else:  # the law reads the state and its sines and cosines (copied: its rows are
                # constants, rows _Q1 .. _C2 to _M .. _MT + 3)
                for j in range(8 * L):
                    W[_M * L + j] = W[_Q1 * L + j]
            if lanes:
                lane_law(theta0, w, W, L, _M, _MT, _U, _T)
            else:
                for l in range(L):
                    xm[0] = W[_M * L + l]
                    xm[1] = W[(_M + 1) * L + l]
                    xm[2] = W[(_M + 2) * L + l]
                    xm[3] = W[(_M + 3) * L + l]
                    trig = (W[_MT * L + l], W[(_MT + 1) * L + l], W[(_MT + 2) * L + l],
                            W[(_MT + 3) * L + l])
                    theta = theta0 if shared_theta else Theta[runs[l]]
                    W[_U * L + l] = law(theta, t, xm, trig, w, Z[l], h)
            if actuating and torque_noise:
                _torque_deviates(RT, W)
            to_sample = m
        to_sample -= 1
        # 3. the disturbance pulses (vectorized), then the actuator (lane by lane, or the
        # torque limit alone, vectorized)
        _disturbance_lanes(PL, t, W)
        if actuating and shared_actuator:
            i_ring = _actuate_lanes(W, ring, int(W[_IRING * L]), nd, resp, lag, kal)
            for l in range(L):
                W[_IRING * L + l] = i_ring
        elif actuating:
            for l in range(L):
                tm, i_ring, s_resp, s_lag, usum = actuate(
                    constants_of_row(C[l]), W[_U * L + l], ring[l], int(W[_IRING * L + l]),
                    W[_SRESP * L + l], W[_SLAG * L + l], W[_USUM * L + l], W[_NTAU * L + l])
                W[_IRING * L + l] = i_ring
                W[_SRESP * L + l] = s_resp
                W[_SLAG * L + l] = s_lag
                W[_USUM * L + l] = usum
                W[_TAU * L + l] = tm + W[_D * L + l]
        else:
            for l in range(L):
                W[_TAU * L + l] = saturate(W[_U * L + l], W[_LIM * L + l]) + W[_D * L + l]
        yref = 0.0
        for j in range(nw):
            yref += Q[j] * w[j]
        # 4. accumulators, Euler step, divergence (vectorized; friction or not decided here,
        # outside the loop over the lanes)
        if fric:
            _friction_signs(W, IT)
            alive = _euler_lanes(W, PT, IT, k, half, yref, dt, max_speed, True)
        else:
            alive = _euler_lanes(W, PT, IT, k, half, yref, dt, max_speed, False)
        _advance_exosystem(Phi, w, wn, nw)
        if alive == 0:
            break
    for l in range(L):
        W[_TOS * L + l] = to_sample
    return alive
