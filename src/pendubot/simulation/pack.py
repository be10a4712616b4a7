r"""Packs: ``LANES`` runs of a batch stepped in lockstep, so that the compiler vectorizes the
plant across them (independent runs interleaved in the inner loop).

One run's steps depend on each other: a single run is bound by the latency of one step's
chain of operations.  Independent runs are not.  :func:`pack_loop_body` advances ``LANES`` runs
of a batch together (state set by :func:`init_pack`, results read by :func:`finish_pack`), one
step of all of them at a time, in three loops over the lanes, for a range of steps (a long run
goes in pieces, so that Ctrl-C is seen in between):

1. sines and cosines of the angles (:func:`pendubot.model.kernels.angle_trig_bounded`,
   plain arithmetic: the compiler turns the loop into SIMD instructions);
2. the law: across the lanes too, vectorized, when the design has a lane law (the TS
   regulator's :func:`pendubot.control.ts_fuzzy.ts_law_lanes`) and every lane has the same
   design; otherwise lane by lane (scalar code, but the lanes' chains are independent, so
   the processor overlaps them); then the torque limit and the disturbance pulses;
3. the accumulators, the Euler step of eq. (2) and the divergence check (vectorized).

Every lane runs exactly the operations of :func:`pendubot.simulation.kernel.loop_body`
for its run, in the same order (the same kernels: ``accumulate_step``, ``_step``,
``_state_ok``, ...; the SIMD instructions round as the scalar ones do, and no operation
is contracted or reordered), so a run of a pack equals its single run bit for bit: tested in
``tests/test_batch.py``.  A lane that diverges keeps its status and accumulators from then
on; it goes on stepping from its initial state, its results ignored, until every lane of the
pack has stopped or the run ends.

A pack covers runs that need none of the loop's per-step branches: the explicit Euler
method, no recorded trajectory, and no imperfection but the torque limit (and model
mismatch, the plant parameters being per lane).  :func:`pack_eligible` says which;
:func:`pendubot.simulate_batch` sends every other batch run by run through
``loop_body``.

Lane data live in one flat scratch array ``W`` of ``N_ROWS`` rows of ``LANES`` values (row
``r`` of lane ``l`` at ``W[r * LANES + l]``): constant offsets from one base, which is what
lets the compiler prove the lanes independent and vectorize; the plant parameters in ``PT``
of shape (8, LANES), so that each lane's column ``PT[:, l]`` is the ``p`` of the kernels.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import body_kernel, borrowed, kernel, loop_kernel
from ..model.kernels import angle_trig_bounded
from . import imperfections as _imp
from .kernel import (ACC_STEP_ZERO, METHOD_EULER, STATUS_DIVERGED, STATUS_OK, _advance_exosystem,
                     _disturbance, _state_ok, _step, accumulate_state, accumulate_step,
                     saturate, store_accumulators)

__all__ = ["LANES", "N_ROWS", "PackInputs", "PackState", "init_pack", "finish_pack",
           "pack_loop_body", "pack_eligible",
           "no_lane_law"]

#: Runs per pack.  32 lanes: eight 256-bit vectors of four doubles per row, enough
#: independent work per step to hide the latency of the scalar law loop.
LANES = 32

# rows of W
_Q1, _Q2, _V1, _V2, _S1, _C1, _S2, _C2, _U, _UPREV, _TAU, _ALIVE, _KDIV, _LIM = range(14)
_X0 = 14  # 4 rows: the initial state (a stopped lane restarts from it)
_A = 18  # 9 rows: step sums (accumulate_step)
_B = 27  # 2 rows: state extrema (accumulate_state)
_T = 29  # 4 rows: scratch of ts_law_lanes
N_ROWS = 33

#: Imperfection slots that a pack can take (anything else needs the general loop).
_PACK_IMP_SLOTS = (_imp.IMP_TORQUE_LIMIT, _imp.IMP_FRICTION_EPS)
#: ... and the values every other slot must have ("off").
_IMP_OFF = {_imp.IMP_CTRL_STEPS: 1.0, _imp.IMP_RESPONSIVENESS: 1.0}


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


def pack_eligible(imp: np.ndarray, method: int, recording: bool) -> bool:
    """True if runs with imperfection rows ``imp`` (N, N_IMP), integrator ``method`` and no
    trajectory (``recording`` False) can run in packs (module docstring).  A velocity
    observer (the differentiator's ``IMP_VEL_CUTOFF``, the "kalman" observer's
    ``IMP_OBSERVER`` and its model and gain slots) is not "off": such runs go run by run."""
    if recording or method != METHOD_EULER:
        return False
    for slot in range(imp.shape[1]):
        if slot in _PACK_IMP_SLOTS:
            continue
        if not np.all(imp[:, slot] == _IMP_OFF.get(slot, 0.0)):
            return False
    return True


@kernel
def no_lane_law(theta, w, W, L, row_q1, row_s1, row_u, row_scratch):
    """The lane law of a design that has none (never called: the lanes run the law one by one)."""
    return


@loop_kernel
def init_pack(runs, P, Z0, w0, X0, Imp, W, PT, Z, w):
    """Set the state of a pack whose lanes carry the runs ``runs`` of a batch.

    Parameters
    ----------
    runs : (LANES,) int64
        Run index of each lane; lanes beyond the pack's own runs repeat a real run (their
        results are discarded).
    P, Z0, w0, X0, Imp
        The batch's plant parameters (N, 8), law states (N or 1, nz), exosystem start (nw,),
        initial states (N, 4) and imperfection rows (N, N_IMP; only the torque limit is read).
    W : (N_ROWS * LANES,) float64
        Written: the pack's working rows (states, accumulators, flags).
    PT : (8, LANES) float64
        Written: the plant parameters, one column per lane.
    Z : (LANES, nz) float64
        Written: the lanes' law states.
    w : (nw,) float64
        Written: the exosystem state (one for the pack).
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
        for j in range(8):
            PT[j, l] = P[i, j]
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
    #: (N, npulse, 3) disturbance pulses of each run.
    Pulses: np.ndarray
    #: Divergence threshold on ``|dq1|`` and ``|dq2|`` [rad/s].
    max_speed: float
    #: (N, N_IMP) imperfection rows (a pack reads its first run's friction switch, off).
    Imp: np.ndarray


class PackState(NamedTuple):
    """One pack's state (:func:`init_pack`), read and written back by every call; in
    :func:`run_packs <pendubot.simulation.loops>` each array with a leading axis of packs."""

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


@kernel
def pack_state(packs, j):
    """Pack ``j``'s :class:`PackState` from the stacked states of a batch's packs."""
    return PackState(packs.W[j], packs.PT[j], packs.Z[j], packs.w[j], packs.xm[j], packs.wn[j])


@body_kernel
def pack_loop_body(law, lane_law, has_lanes, runs, pack, inputs, k0, k1):
    """Steps ``k0 .. k1 - 1`` of the lockstep loop of a pack (state from :func:`init_pack`,
    results by :func:`finish_pack`), on borrowed views (valid: it runs as a function of its
    own in the law's generated module, where ``law``, ``lane_law`` and ``has_lanes`` are bound,
    see :mod:`pendubot.simulation.loops` and :func:`pendubot._jit.borrowed`).  A run of
    ``n_steps`` steps in pieces gives the bits of one piece.  ``runs`` (LANES,) are the lanes'
    runs, ``pack`` its :class:`PackState`, ``inputs`` the batch's :class:`PackInputs` (of
    the imperfections, only the first run's friction switch, off, is read).  ``law`` is the
    law's scalar kernel; ``lane_law`` its kernel across the lanes if
    ``has_lanes`` (protocol in :mod:`pendubot.control.base`).  Returns the number of lanes
    still running (0: the pack is done)."""
    W, PT, Z, w, xm, wn = pack
    Theta, Phi, Q, dt, n_steps, Pulses, max_speed, Imp = inputs
    shared_theta = Theta.shape[0] == 1
    imp = Imp[runs[0]]  # (a view of the caller's array: valid borrowed)
    nw = w.shape[0]
    W = borrowed(W)
    PT = borrowed(PT)
    Z = borrowed(Z)
    xm = borrowed(xm)
    w = borrowed(w)
    wn = borrowed(wn)
    Theta = borrowed(Theta)
    Phi = borrowed(Phi)
    Q = borrowed(Q)
    Pulses = borrowed(Pulses)
    imp = borrowed(imp)
    runs = borrowed(runs)
    half = n_steps // 2
    L = LANES
    theta0 = Theta[0]
    # a law across the lanes needs one design for all of them and (the TS law) finite
    # inactive-rule outputs (its zero memberships times them must be zeros: bounded speeds)
    lanes = has_lanes and shared_theta and max_speed <= 1e100
    alive = 0
    for l in range(L):
        alive += 1 if W[_ALIVE * L + l] > 0.0 else 0
    if alive == 0:
        return 0
    for k in range(k0, k1):
        t = k * dt
        # 1. sines and cosines (vectorized)
        for l in range(L):
            s1, c1, s2, c2 = angle_trig_bounded(W[_Q1 * L + l], W[_Q2 * L + l])
            W[_S1 * L + l] = s1
            W[_C1 * L + l] = c1
            W[_S2 * L + l] = s2
            W[_C2 * L + l] = c2
        # 2. the law (across the lanes, vectorized, or lane by lane), the
        # torque limit and the pulses
        if lanes:
            lane_law(theta0, w, W, L, _Q1, _S1, _U, _T)
        else:
            for l in range(L):
                xm[0] = W[_Q1 * L + l]
                xm[1] = W[_Q2 * L + l]
                xm[2] = W[_V1 * L + l]
                xm[3] = W[_V2 * L + l]
                trig = (W[_S1 * L + l], W[_C1 * L + l], W[_S2 * L + l], W[_C2 * L + l])
                theta = theta0 if shared_theta else Theta[runs[l]]
                W[_U * L + l] = law(theta, t, xm, trig, w, Z[l], dt)
        for l in range(L):
            W[_TAU * L + l] = (saturate(W[_U * L + l], W[_LIM * L + l])
                               + _disturbance(Pulses[runs[l]], t))
        yref = 0.0
        for j in range(nw):
            yref += Q[j] * w[j]
        # 3. accumulators, Euler step, divergence (vectorized)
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
            p = PT[:, l]  # (a strided slice of W here would not vectorize)
            n1, n2, n3, n4 = _step(p, METHOD_EULER, dt, q1, q2, v1, v2,
                                   (W[_S1 * L + l], W[_C1 * L + l], W[_S2 * L + l],
                                    W[_C2 * L + l]), tau, imp, False)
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
        _advance_exosystem(Phi, w, wn, nw)
        if alive == 0:
            break
    return alive
