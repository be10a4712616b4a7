r"""Sliding-mode regulator (beyond the paper): a sliding surface on the whole state error, so
that ``q1`` stays bounded.

The paper's surface (section III-B) involves ``q2`` alone and leaves ``q1``, the unstable zero
dynamics, to itself (docs/corrections.md, "What the paper does not show").  This regulator
slides on a surface of the *whole* state error ``e = x - x_ss`` instead, chosen so that the
motion on it is a stable third-order motion of ``(q1, q2, dq1, dq2)`` about the steady state:

* **steady state** (``steady_state=``): ``"orbit"`` (default), the periodic orbit
  ``x*(psi) = [q1*(psi), y_ref, dq1*(psi), dy_ref]`` of the zero dynamics
  (:func:`pendubot.control.orbit.find_periodic_orbit`; :func:`orbit_steady_state`), or
  ``"francis"``, the TS rules' Francis solutions (4) blended by the memberships of eq. (3)
  (:func:`francis_steady_state`);
* **surface** ``s = lambda(q1, q2)^T e``: per TS operating point a regular-form design of the
  sliding poles (Utkin's method, :func:`sliding_surface_vector`), written in the regular-form
  coordinates of the nonlinear model at the current elbow angle (:func:`input_direction_trig`)
  so that its input gain is 1 for every state, the gains blended by the memberships of ``q1``
  (:func:`surface_terms`);
* **law**: the equivalent control from the nonlinear model plus the reaching law
  ``ds/dt = -kappa s - eta psi(s)``, ``psi`` a switching function of
  :data:`pendubot.control.sliding_mode.SWITCHING` (:func:`smr_law`).

Design choices (values: :class:`SlidingModeRegulator`): the orbit as the default steady state,
sliding poles faster than the zero dynamics' unstable pole, a reaching law that rejects the
paper's disturbance pulse; why: ``docs/design/control.md``, section "Sliding-mode regulator".
The law's parameter array ``theta``: :meth:`SlidingModeRegulator.law_params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._jit import called_kernel, kernel
from ..errors import PendubotError, array, choice, require_positive
from ..model import Pendubot, PendubotParams
from ..model.kernels import accelerations_trig, mass_matrix_terms_trig, regular_form_terms
from ..model.trig import sincos
from ..reference import Exosystem
from ._inputs import checked_options, design_inputs, finite_law
from .base import ControllerDesign
from .fourier import fourier_rows4, psi_derivatives, rows_layout
from .orbit import (ZeroDynamicsOrbit, find_periodic_orbit, inverse_amplitude,
                    oscillator_modes, output_derivatives, phase_sincos)
from .sliding_mode import SUPER_TWISTING, SWITCHING, ST_RISE_TIME, sign_or_sat, super_twisting, \
    super_twisting_gains, switching_function
from .fuzzy import (fall_rule, interval, normalised_from, normalised_memberships,
                    normalised_pair, normalised_weights, rise_rule, slopes, triangle,
                    triangle_slope)
from .ts_fuzzy import PAPER_BREAKPOINTS_DEG, TSFuzzyRegulator

__all__ = ["SlidingModeRegulator", "SMRRule", "smr_law", "smr_law_lanes",
           "sliding_surface_vector", "input_direction", "input_direction_trig",
           "DEFAULT_SLIDING_POLES", "MIN_INPUT_GAIN", "STEADY_STATES"]

#: Default poles of the sliding motion [1/s] (design choice): faster than the zero dynamics'
#: unstable pole at upright, so that the sliding motion dominates it (why these and not slower
#: or faster ones: ``docs/design/control.md``, section "Sliding-mode regulator").
DEFAULT_SLIDING_POLES = (-8.0, -10.0, -12.0)
#: Smallest admissible input gain ``lambda^T B(x)`` of the surface over the operating region
#: (design value 1; :meth:`SlidingModeRegulator._input_gain_check`).
MIN_INPUT_GAIN = 0.2

_OFF = 22  # start of the breakpoints in theta
#: Steady-state kinds -> id in the compiled law.
STEADY_STATES = {"orbit": 0, "francis": 1}
_SS_ORBIT = 0
_K = 4  # where a rule's gains k (3) begin, after its x0 (4)
_U4, _U5, _U6 = np.uint64(_K), np.uint64(_K + 1), np.uint64(_K + 2)  # (unsigned indexing)


@kernel
def input_direction_trig(p, s2, c2):
    """Input direction ``b = D^-1 [1, 0]^T = (g3, g4)`` of section III-B and ``db/dq2``, from
    ``s2 = sin q2``, ``c2 = cos q2``.

    The input column of the model is ``B(x) = [0, 0, g3, g4]^T`` with ``(g3, g4) = D(q2)^-1
    [1, 0]^T``: a direction that turns with ``q2``, which is why the surface of
    :func:`surface_terms` is built on ``b(q2)`` rather than on a fixed ``B_i``.
    ``g3 = D22 / det D``, ``g4 = -D12 / det D`` (the ``g3, g4`` of
    :func:`pendubot.model.kernels.regular_form_terms`).  ``D`` of eq. (1) is affine in
    ``cos q2``, ``D(q2) = D(pi/2) + cos(q2) m2 l1 lc2 [[2, 1], [1, 0]]``
    (:func:`pendubot.model.kernels.mass_matrix_terms_trig`), so
    ``dD/dq2 = -sin(q2) m2 l1 lc2 [[2, 1], [1, 0]]`` and ``db/dq2 = -D^-1 (dD/dq2) b``.

    Returns
    -------
    g3, g4, dg3, dg4 : float
        [rad/s^2 per N m] and their ``q2``-derivatives [per rad].
    d12, d22, det : float
        ``D12``, ``D22`` and ``det D`` (for ``|b|^2 = (D12^2 + D22^2) / det^2``).
    """
    d11, d12, d22 = mass_matrix_terms_trig(p, c2)
    det = d11 * d22 - d12 * d12
    inv = 1.0 / det
    g3 = d22 * inv
    g4 = -d12 * inv
    e = -p[1] * p[2] * p[4] * s2  # dD12/dq2; dD11/dq2 = 2 e, dD22/dq2 = 0
    r1 = 2.0 * e * g3 + e * g4  # (dD/dq2) b
    r2 = e * g3
    return (g3, g4, -(d22 * r1 - d12 * r2) * inv, -(d11 * r2 - d12 * r1) * inv, d12, d22,
            det)


@kernel
def input_direction(p, q2):
    """:func:`input_direction_trig` at the elbow angle ``q2`` [rad]: ``(g3, g4, dg3, dg4)``."""
    s2, c2 = sincos(q2)
    return input_direction_trig(p, s2, c2)[:4]


@kernel
def orbit_steady_state(theta, w):
    """The orbit steady state of the law (``steady_state="orbit"``) at the exosystem state
    ``w`` (nw,), with its rates: ``x* = [q1*, y, dq1*, dy]`` (``y = Q w``, ``dy = Q S w``,
    ``ddy = Q S^2 w``; ``q1*`` and its derivatives ``dq1* = a dq1*/dpsi``,
    ``ddq1* = a^2 d2q1*/dpsi2`` by :func:`pendubot.control.fourier.fourier_rows4` at the phase
    of :func:`pendubot.control.orbit.phase_sincos`).

    Returns
    -------
    tuple of 12 floats
        ``x_ss`` (4), ``dx_ss/dq1`` (4, zero: the orbit does not depend on ``q1``) and
        ``dx_ss/dt|_q1 = [dq1*, dy, ddq1*, ddy]`` (4).
    """
    nr = int(theta[8])
    nw = int(theta[9])
    ob = _OFF + nr + 2 + (7 + 8 * nw) * nr  # Q, Q S, Q S^2, then the q1* coefficients
    o1, o3, v3 = output_derivatives(theta, ob, nw, w)
    s1, c1 = phase_sincos(w, int(theta[17]), int(theta[18]), theta[21])
    f = fourier_rows4(theta, ob + 3 * nw, int(theta[20]), s1, c1)
    a = theta[19]
    o0, o2, v2 = f[0], a * f[1], (a * a) * f[2]
    return o0, o1, o2, o3, 0.0, 0.0, 0.0, 0.0, o2, o3, v2, v3


@called_kernel
def francis_steady_state(theta, bf, br, mu_f, mu_r, dmu_f, dmu_r, w):
    """The blended Francis steady state (``steady_state="francis"``), ``x_ss = sum mu_i(q1)
    (x0_i + Pi_i w)``, over the active rules at ``theta[bf:]``, ``theta[br:]`` with their
    normalised memberships and ``q1``-derivatives
    (:func:`pendubot.control.fuzzy.normalised_weights`).  These are the TS rules' Francis
    solutions (4) (corrections 1-3) blended by the normalised memberships ``mu_i(q1)`` of eq.
    (3) exactly as the TS law blends its rules.  A call of its own, not inlined: the default
    steady state is the orbit's, and inlined this branch lengthened the smr loop's compile time
    (by how much: ``docs/design/control.md``, section "Sliding-mode regulator").

    Returns
    -------
    tuple of 12 floats
        ``x_ss`` (4), ``dx_ss/dq1 = sum dmu_i (x0_i + Pi_i w)`` (4) and
        ``dx_ss/dt|_q1 = sum mu_i Pi_i S w`` (4).
    """
    nw = int(theta[9])
    xs0 = xs1 = xs2 = xs3 = 0.0
    dq0 = dq1 = dq2 = dq3 = 0.0
    dt0 = dt1 = dt2 = dt3 = 0.0
    for k in range(4):
        xs_f = theta[bf + k]
        xs_r = theta[br + k]
        pw_f = 0.0  # Pi S w
        pw_r = 0.0
        for m in range(nw):
            xs_f += theta[bf + 7 + k * nw + m] * w[m]
            xs_r += theta[br + 7 + k * nw + m] * w[m]
            pw_f += theta[bf + 7 + 4 * nw + k * nw + m] * w[m]
            pw_r += theta[br + 7 + 4 * nw + k * nw + m] * w[m]
        xs = mu_f * xs_f + mu_r * xs_r
        dq = dmu_f * xs_f + dmu_r * xs_r
        dt = mu_f * pw_f + mu_r * pw_r
        if k == 0:
            xs0, dq0, dt0 = xs, dq, dt
        elif k == 1:
            xs1, dq1, dt1 = xs, dq, dt
        elif k == 2:
            xs2, dq2, dt2 = xs, dq, dt
        else:
            xs3, dq3, dt3 = xs, dq, dt
    return xs0, xs1, xs2, xs3, dq0, dq1, dq2, dq3, dt0, dt1, dt2, dt3


@kernel
def surface_terms(theta, bf, br, mu_f, mu_r, dmu_f, dmu_r, ss, q1, q2, dq1, dq2, s1, c1, s2,
                  c2):
    """The sliding variable ``s`` and the drift ``F`` of ``ds/dt = F + lambda^T B u``
    (:func:`smr_law`) at the state ``(q1, q2, dq1, dq2)`` with ``(s1, c1, s2, c2)`` the sines
    and cosines of ``q1, q2``.

    The surface uses the regular-form coordinates of :func:`sliding_surface_vector` for the
    *nonlinear* model at the current elbow angle, ``b = b(q2) = (g3(q2), g4(q2))``
    (:func:`input_direction_trig`, ``1 / |b|^2 = det^2 / (D12^2 + D22^2)``), with the gains
    ``k(q1) = mu_f k_f + mu_r k_r`` and ``dk/dq1`` of the active rules at ``theta[bf:]``,
    ``theta[br:]``, blended by the normalised memberships of eq. (3) and their
    ``q1``-derivatives; ``ss`` the 12 values of :func:`orbit_steady_state` or
    :func:`francis_steady_state`; ``f0 = [dq1, dq2, ddq(tau = 0)]``
    (:func:`pendubot.model.kernels.accelerations_trig`)::

        s = lambda(q1, q2)^T e,   e = x - x_ss,
        lambda = [k_1, k_2, k_3 g4 + g3 / |b|^2, -k_3 g3 + g4 / |b|^2]   (k = k(q1), b = b(q2))
        F = lambda^T (f0 - dx_ss/dt|_q1) + dq1 (dlambda/dq1^T e - lambda^T dx_ss/dq1)
            + dq2 dlambda/dq2^T e

    At each operating point at rest this is rule ``i``'s linear design, and its input gain is
    ``lambda^T B(x) = 1`` for every state (``b_perp . b = 0``, ``b_perp = (g4, -g3)``).  A
    surface linear in ``x`` would have an input gain that turns with ``q2`` and changes sign in
    the operating region (``docs/design/control.md``, section "Sliding-mode regulator").

    Returns
    -------
    s : float
        [N m s].
    F : float
        [N m].
    """
    f = np.uint64(bf)  # (unsigned: no check for a negative index)
    r = np.uint64(br)
    return surface_terms_gains(theta, theta[f + _U4], theta[f + _U5], theta[f + _U6],
                               theta[r + _U4], theta[r + _U5], theta[r + _U6], mu_f, mu_r,
                               dmu_f, dmu_r, ss, q1, q2, dq1, dq2, s1, c1, s2, c2)


@kernel
def surface_terms_gains(theta, kf0, kf1, kf2, kr0, kr1, kr2, mu_f, mu_r, dmu_f, dmu_r, ss, q1,
                        q2, dq1, dq2, s1, c1, s2, c2):
    """:func:`surface_terms` from the active rules' gains ``k_f``, ``k_r`` (3 each) as values
    (the lanes' loop of :func:`smr_law_lanes` selects them per lane)."""
    k0 = mu_f * kf0 + mu_r * kr0
    k1 = mu_f * kf1 + mu_r * kr1
    k2 = mu_f * kf2 + mu_r * kr2
    dk0 = dmu_f * kf0 + dmu_r * kr0
    dk1 = dmu_f * kf1 + dmu_r * kr1
    dk2 = dmu_f * kf2 + dmu_r * kr2
    g3, g4, dg3, dg4, d12, d22, det = input_direction_trig(theta, s2, c2)
    inb = (det * det) / (d12 * d12 + d22 * d22)  # 1 / |b|^2
    dnb = 2.0 * (g3 * dg3 + g4 * dg4)  # d|b|^2/dq2
    lam2 = k2 * g4 + g3 * inb
    lam3 = -k2 * g3 + g4 * inb
    dl2_dq2 = k2 * dg4 + dg3 * inb - g3 * dnb * (inb * inb)
    dl3_dq2 = -k2 * dg3 + dg4 * inb - g4 * dnb * (inb * inb)
    a1, a2 = accelerations_trig(theta, s1, c1, s2, c2, dq1, dq2, 0.0, 0.0)
    e0 = q1 - ss[0]
    e1 = q2 - ss[1]
    e2 = dq1 - ss[2]
    e3 = dq2 - ss[3]
    s = (k0 * e0 + k1 * e1) + (lam2 * e2 + lam3 * e3)
    f_lam = ((k0 * (dq1 - ss[8]) + k1 * (dq2 - ss[9]))
             + (lam2 * (a1 - ss[10]) + lam3 * (a2 - ss[11])))
    dlq1_e = (dk0 * e0 + dk1 * e1) + (dk2 * g4 * e2 - dk2 * g3 * e3)
    lam_dxss = (k0 * ss[4] + k1 * ss[5]) + (lam2 * ss[6] + lam3 * ss[7])
    dlq2_e = dl2_dq2 * e2 + dl3_dq2 * e3
    return s, f_lam + dq1 * (dlq1_e - lam_dxss) + dq2 * dlq2_e


@kernel
def smr_law(theta, t, x, trig, w, z, h):
    """The sliding-mode regulator's law, on the ``theta`` layout of
    :meth:`SlidingModeRegulator.law_params`: the equivalent control from the nonlinear model
    plus a reaching law::

        ds/dt = F(x, w) + lambda^T B(x) u,
        u = (-F - kappa s - eta psi(s)) / (lambda^T B(x))

    with ``s``, ``F`` from :func:`surface_terms` on the steady state of
    :func:`orbit_steady_state` or :func:`francis_steady_state` (``dx_ss/dt|_q1`` the
    exosystem-driven rate, orbit: ``[dq1*, dy, ddq1*, ddy]``; blend: ``sum mu_i Pi_i S w``), so
    that on the design model ``ds/dt = -kappa s - eta psi(s)`` and ``s ds/dt < 0`` off the
    surface (outside the boundary layer ``|s| < phi`` for ``sat``).  A matched torque
    disturbance ``d`` adds ``d`` to ``ds/dt``; ``|d| < eta`` keeps the sliding condition.
    ``psi`` is any of :data:`pendubot.control.sliding_mode.SWITCHING`: ``sign``,
    ``sat(s / phi)`` (default), ``tanh(s / phi)``, or super-twisting, which replaces
    ``-eta psi(s)`` by ``v`` of :func:`pendubot.control.sliding_mode.super_twisting`
    (``zeta = z[0]``, gains :func:`~pendubot.control.sliding_mode.super_twisting_gains` of
    ``L = eta / ST_RISE_TIME`` unless given: a matched disturbance of size ``eta`` building up
    in 0.1 s).  The input gain is ``lambda^T B(x) = (g3^2 + g4^2) / |b|^2 = 1`` for every
    state, so the compiled law leaves out the division::

        u = -F - kappa s - eta psi(s)          (or -F - kappa s + v, super-twisting)

    Parameters
    ----------
    theta : (ntheta,) float64
        Law parameters.
    t : float
        Time [s] (unused: the law is time-invariant given ``w``).
    x : (4,) float64
        State ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    trig : tuple of 4 floats
        ``(sin q1, cos q1, sin q2, cos q2)`` of ``x``.
    w : (nw,) float64
        Exosystem state.
    z : (NZ,) float64
        Law state; ``z[0]`` is the super-twisting integrator (unused otherwise).
    h : float
        Controller period [s].

    Returns
    -------
    float
        Shoulder torque command ``u`` [N m].
    """
    nr = int(theta[8])
    nw = int(theta[9])
    kind = int(theta[13])
    r0 = _OFF + nr + 2
    stride = 7 + 8 * nw
    # the two rules that can be active (as in ts_law), their normalised memberships of eq. (3)
    # and the q1-derivatives; the nearest rule alone outside every support
    i_f, i_r, mu_f, mu_r, dmu_f, dmu_r = normalised_weights(theta, _OFF, nr, x[0])
    bf = r0 + stride * i_f
    br = r0 + stride * i_r
    if int(theta[16]) == _SS_ORBIT:
        ss = orbit_steady_state(theta, w)
    else:
        ss = francis_steady_state(theta, bf, br, mu_f, mu_r, dmu_f, dmu_r, w)
    s, F = surface_terms(theta, bf, br, mu_f, mu_r, dmu_f, dmu_r, ss, x[0], x[1], x[2], x[3],
                         trig[0], trig[1], trig[2], trig[3])
    if kind == SUPER_TWISTING:
        return -F - theta[10] * s + super_twisting(s, z, theta[14], theta[15], h)
    return -F - theta[10] * s - theta[11] * switching_function(kind, s, theta[12])


@kernel
def smr_law_lanes(theta, w, W, L, o_x, o_trig, o_u, o_tmp):
    """:func:`smr_law` for the ``L`` lanes of a lockstep pack (:mod:`pendubot.simulation.pack`),
    for the switching functions ``sat`` and ``sign`` (:meth:`SlidingModeRegulator.law_functions`).

    ``W`` holds rows of ``L`` values: the states at rows ``o_x .. o_x + 3``, their
    ``(sin q1, cos q1, sin q2, cos q2)`` at rows ``o_trig .. o_trig + 3``; the torques go to row
    ``o_u``; rows ``o_tmp .. o_tmp + 10`` are scratch.  The lanes share ``theta`` and ``w``:
    the steady state is evaluated once with the orbit (:func:`orbit_steady_state`).  Then in
    loops over the lanes that the compiler vectorizes, as
    :func:`pendubot.control.ts_fuzzy.ts_law_lanes`: the interval of
    :func:`pendubot.control.fuzzy.interval` counted, each rule's membership, slope and gains
    kept where it is a lane's falling or rising rule (a choice of values, not of addresses),
    then :func:`pendubot.control.fuzzy.normalised_from` and :func:`surface_terms_gains`: the
    operations of :func:`smr_law` in its order, so the same bits
    (``tests/test_fast_laws.py``).  With the Francis steady state, lane by lane (scalar:
    each lane reads its own rules' steady state).
    """
    nr = int(theta[8])
    nw = int(theta[9])
    kind = int(theta[13])
    kappa, eta, phi = theta[10], theta[11], theta[12]
    r0 = _OFF + nr + 2
    stride = 7 + 8 * nw
    q1r, q2r, v1r, v2r = o_x * L, (o_x + 1) * L, (o_x + 2) * L, (o_x + 3) * L
    s1r, c1r, s2r, c2r = o_trig * L, (o_trig + 1) * L, (o_trig + 2) * L, (o_trig + 3) * L
    if int(theta[16]) == _SS_ORBIT:
        ss = orbit_steady_state(theta, w)
        # across the lanes (vectorizable loops, as ts_law_lanes): the interval counted, then
        # per rule its membership, slope and gains kept where it is a lane's falling or
        # rising rule, then the blend and the surface; the operations of smr_law, so its bits
        cnt, mf, dmf, mr, dmr = o_tmp * L, (o_tmp + 1) * L, (o_tmp + 2) * L, (o_tmp + 3) * L, \
            (o_tmp + 4) * L
        kf, kr = (o_tmp + 5) * L, (o_tmp + 8) * L  # 3 rows each
        for l in range(L):
            W[cnt + l] = -1.0
        for k in range(nr + 2):
            b = theta[_OFF + k]
            for l in range(L):
                W[cnt + l] += 1.0 if b <= W[q1r + l] else 0.0
        for i in range(nr):
            lo, mid, hi = theta[_OFF + i], theta[_OFF + i + 1], theta[_OFF + i + 2]
            r_rise, r_fall = slopes(lo, mid, hi)
            g = r0 + stride * i
            g0, g1, g2 = theta[g + _K], theta[g + _K + 1], theta[g + _K + 2]
            fi = float(i)
            for l in range(L):
                q1 = W[q1r + l]
                j = W[cnt + l]
                m = triangle(lo, hi, q1, r_rise, r_fall)
                dm = triangle_slope(lo, hi, q1, r_rise, r_fall)
                is_f = fall_rule(j, nr) == fi
                is_r = rise_rule(j, nr) == fi
                W[mf + l] = m if is_f else W[mf + l]
                W[dmf + l] = dm if is_f else W[dmf + l]
                W[kf + l] = g0 if is_f else W[kf + l]
                W[kf + L + l] = g1 if is_f else W[kf + L + l]
                W[kf + 2 * L + l] = g2 if is_f else W[kf + 2 * L + l]
                W[mr + l] = m if is_r else W[mr + l]
                W[dmr + l] = dm if is_r else W[dmr + l]
                W[kr + l] = g0 if is_r else W[kr + l]
                W[kr + L + l] = g1 if is_r else W[kr + L + l]
                W[kr + 2 * L + l] = g2 if is_r else W[kr + 2 * L + l]
        for l in range(L):
            j = W[cnt + l]
            one = fall_rule(j, nr) == rise_rule(j, nr)  # one rule acts: normalised_pair's
            mu_f, mu_r, dmu_f, dmu_r = normalised_from(W[mf + l], W[dmf + l],
                                                       0.0 if one else W[mr + l],
                                                       0.0 if one else W[dmr + l])
            s, F = surface_terms_gains(theta, W[kf + l], W[kf + L + l], W[kf + 2 * L + l],
                                       W[kr + l], W[kr + L + l], W[kr + 2 * L + l], mu_f,
                                       mu_r, dmu_f, dmu_r, ss, W[q1r + l], W[q2r + l],
                                       W[v1r + l], W[v2r + l], W[s1r + l], W[c1r + l],
                                       W[s2r + l], W[c2r + l])
            W[o_u * L + l] = -F - kappa * s - eta * sign_or_sat(kind, s, phi)
    else:
        for l in range(L):
            q1 = W[q1r + l]
            j = interval(theta, _OFF, nr + 2, q1)
            i_f = fall_rule(j, nr)
            i_r = rise_rule(j, nr)
            mu_f, mu_r, dmu_f, dmu_r = normalised_pair(theta, _OFF, q1, i_f, i_r)
            bf = r0 + stride * i_f
            br = r0 + stride * i_r
            ss = francis_steady_state(theta, bf, br, mu_f, mu_r, dmu_f, dmu_r, w)
            s, F = surface_terms(theta, bf, br, mu_f, mu_r, dmu_f, dmu_r, ss, q1, W[q2r + l],
                                 W[v1r + l], W[v2r + l], W[s1r + l], W[c1r + l], W[s2r + l],
                                 W[c2r + l])
            W[o_u * L + l] = -F - kappa * s - eta * sign_or_sat(kind, s, phi)


def sliding_surface_vector(A, B, poles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface vector ``lambda`` placing the sliding-motion poles of ``(A, B)``: a regular-form
    design (Utkin's method).

    Per TS operating point ``i`` the pair is the linearisation ``(A_i, B_i)`` of the TS rule
    (with the ``G1`` feed-forward of eq. (5): the sliding motion does not depend on a state
    feedback, so its poles are the bare plant's too).  With ``B_i = [0, 0, b3, b4]^T`` the
    coordinates::

        z = T x = [q1, q2, nu, sigma],   nu = b4 dq1 - b3 dq2,   sigma = (b3 dq1 + b4 dq2) / |b|^2

    give ``T B_i = [0, 0, 0, 1]^T`` (``nu`` is, up to the factor ``b4``, the paper's regular-form
    coordinate ``x3' = x3 - g3 g4^-1 x4``); with ``z_r = (q1, q2, nu)``, ``dz_r/dt = A11 z_r +
    A12 sigma`` and ``k_i = control.place(A11, A12, poles)``, the surface ``sigma + k_i z_r = 0``
    carries the motion ``dz_r/dt = (A11 - A12 k_i) z_r`` with the chosen poles (also the
    non-zero eigenvalues of ``(I - B_i (lambda_i^T B_i)^-1 lambda_i^T) A_i`` for
    ``lambda_i^T = [k_i, 1] T``).  :func:`surface_terms` writes the same surface in the
    coordinates of the nonlinear model at the current elbow angle.

    Parameters
    ----------
    A : (4, 4) array_like
        Linearised state matrix [1/s units per state].
    B : (4, 1) array_like
        Input column ``[0, 0, b3, b4]^T`` [rad/s^2 per N m in rows 3, 4].
    poles : (3,) array_like
        Poles of the sliding motion [1/s], negative real parts.

    Returns
    -------
    k : (3,) ndarray
        Gains of the reduced system, ``sigma = -k z_r`` on the surface.
    lam : (4,) ndarray
        ``lambda^T = [k, 1] T``, with ``lambda^T B = 1`` [N m s/rad, N m s/rad, N m s^2/rad,
        N m s^2/rad].
    sliding_poles : (3,) ndarray
        Eigenvalues of the reduced motion ``A11 - A12 k`` (the placed poles).

    Raises
    ------
    PendubotError
        If ``B`` acts on the positions, is zero, or the reduced pair is not controllable.
    """
    import control as ct  # python-control on first use: `import pendubot.control` stays light

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(4)
    pl = np.asarray(poles, dtype=complex).ravel()
    if pl.shape != (3,) or np.any(pl.real >= 0):
        raise PendubotError("the sliding motion needs 3 poles, all with negative real parts")
    b3, b4 = B[2], B[3]
    nb2 = b3 * b3 + b4 * b4
    if abs(B[0]) + abs(B[1]) > 1e-12 * math.sqrt(nb2) or nb2 == 0.0:
        raise PendubotError("the input must act on the accelerations only, B = [0, 0, b3, b4]")
    T = np.array([[1.0, 0.0, 0.0, 0.0],
                  [0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, b4, -b3],
                  [0.0, 0.0, b3 / nb2, b4 / nb2]])
    At = T @ A @ np.linalg.inv(T)
    A11, A12 = At[:3, :3], At[:3, 3:]
    if np.linalg.matrix_rank(ct.ctrb(A11, A12)) < 3:
        raise PendubotError("the reduced (regular-form) system is not controllable, so the "
                            "sliding motion cannot be placed")
    try:
        k = np.asarray(ct.place(A11, A12, pl), dtype=float).reshape(1, 3)
    except Exception as exc:  # python-control raises ValueError / ControlArgument
        raise PendubotError(f"placing the sliding poles failed: {exc}") from None
    lam = (np.hstack([k, [[1.0]]]) @ T).ravel()
    return k.ravel(), lam, np.linalg.eigvals(A11 - A12 @ k)


def _velocity_part(k3, g3, g4):
    """Velocity coefficients ``k3 b_perp + b / |b|^2`` of ``lambda`` (NumPy, broadcasting)."""
    nb = g3 * g3 + g4 * g4
    return k3 * g4 + g3 / nb, -k3 * g3 + g4 / nb


@dataclass(frozen=True, eq=False)
class SMRRule:
    """One operating point of the sliding-mode regulator.

    Attributes
    ----------
    index : int
        Rule number, from 1 (as the TS rules).
    x0 : ndarray, shape (4,)
        Operating point ``[q1^0, q2^0, 0, 0]`` [rad, rad, rad/s, rad/s].
    A : ndarray, (4, 4)
    B : ndarray, (4, 1)
        Linearisation of the TS rule (with the ``G1`` feed-forward of eq. (5)).
    Pi : ndarray, (4, nw)
        Francis solution (4) of the TS rule: steady state ``x0 + Pi w``.
    k : ndarray, (3,)
        Regular-form surface gains ``k_i`` (on ``q1``, ``q2``, ``nu``).
    lam : ndarray, (4,)
        Surface vector ``lambda_i`` of the linearisation at ``x0``, ``lambda_i^T B = 1``.
    sliding_poles : ndarray, (3,)
        Poles of the sliding motion of the linearisation [1/s].
    """

    index: int
    x0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Pi: np.ndarray
    k: np.ndarray
    lam: np.ndarray
    sliding_poles: np.ndarray


@dataclass(frozen=True, eq=False)
class SlidingModeRegulator(ControllerDesign):
    """Sliding-mode regulator on the whole state error (law :func:`smr_law`; module
    :mod:`pendubot.control.sliding_mode_regulator`).

    Attributes
    ----------
    params : PendubotParams
        Design model.
    reference : Exosystem
    breakpoints : ndarray, (nr + 2,)
        Membership breakpoints ``a`` [rad] (those of the TS regulator).
    rules : tuple of SMRRule
    poles : tuple of float
        Sliding-motion poles [1/s]; default :data:`DEFAULT_SLIDING_POLES`.
    kappa : float
        Linear reaching gain [1/s], > 0; default 20 (a reaching time constant of 50 ms).
    eta : float
        Switching gain [N m], > 0: matched torque disturbances ``|G d| < eta`` are rejected;
        default 2 (twice the ``Disturbance.paper()`` pulse).
    phi : float
        Boundary-layer width of ``sat``/``tanh`` [N m s], > 0; default 0.01 (a boundary-layer
        gain ``eta / phi = 200`` 1/s, well inside the Euler stability limit ``2 / dt`` for
        ``dt <= 2e-4`` s).
    switching : str
        A name of :data:`~pendubot.control.sliding_mode.SWITCHING`; ``"sat"`` by default.
    st_L : float
        Super-twisting bound ``L`` [N m/s] (``eta / ST_RISE_TIME`` unless given).
    steady_state : str
        ``"orbit"`` (default): ``x_ss`` is the periodic orbit of the zero dynamics
        (:func:`pendubot.control.orbit.find_periodic_orbit`, :func:`orbit_steady_state`), the
        exact steady state in which ``q2 = y_ref`` holds (a steady state off in ``q1`` forces
        about as large a ``q2`` error; why: ``docs/design/control.md``, section "Sliding-mode
        regulator");
        ``"francis"``: the blended Francis solutions of the TS rules
        (:func:`francis_steady_state`), which need no boundary-value solve and exist whenever
        the Francis equations do (conditions A1, A2), also where no periodic orbit is found.
    orbit : ZeroDynamicsOrbit or None
        The orbit used (``steady_state="orbit"``).
    input_gain_range : tuple of float
        ``(min, max)`` of ``lambda^T B(x)`` over the checked operating region.
    """

    LAW: ClassVar[Any] = smr_law
    LANE_LAW: ClassVar[Any] = smr_law_lanes
    NAME: ClassVar[str] = "smr"

    params: PendubotParams
    reference: Exosystem
    breakpoints: np.ndarray
    rules: tuple[SMRRule, ...]
    poles: tuple[float, ...] = DEFAULT_SLIDING_POLES
    kappa: float = 20.0
    eta: float = 2.0
    phi: float = 0.01
    switching: str = "sat"
    st_L: float | None = None
    steady_state: str = "orbit"
    orbit: ZeroDynamicsOrbit | None = None
    input_gain_range: tuple[float, float] = (1.0, 1.0)
    _theta: np.ndarray = field(default=None, repr=False)

    @classmethod
    @checked_options
    def paper(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
              poles=DEFAULT_SLIDING_POLES, kappa: float = 20.0, eta: float = 2.0,
              phi: float = 0.01, switching: str = "sat", st_L: float | None = None,
              steady_state: str = "orbit") -> "SlidingModeRegulator":
        """Design on the paper's TS operating points and memberships (section III-A).

        Parameters
        ----------
        plant : Pendubot, optional
            Design model (Table 1 when omitted).
        reference : Exosystem, optional
            Reference for ``q2`` (``Exosystem.sine()`` when omitted).
        poles : (3,) array_like
            Sliding-motion poles [1/s].
        kappa, eta, phi, switching, st_L
            Reaching law (class attributes).
        steady_state : {"orbit", "francis"}
            Which steady state the surface is built on (class attributes).

        Raises
        ------
        PendubotError
            If a TS rule cannot be designed (A1/A2), the sliding poles cannot be placed, the
            periodic orbit does not exist (``steady_state="orbit"``), or the input gain of the
            surface comes near zero in the operating region; the message says which and where.
        """
        return cls.design(plant, reference, breakpoints=np.radians(PAPER_BREAKPOINTS_DEG),
                          poles=poles, kappa=kappa, eta=eta, phi=phi, switching=switching,
                          st_L=st_L, steady_state=steady_state)

    @classmethod
    @checked_options
    def design(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
               breakpoints, poles=DEFAULT_SLIDING_POLES, kappa: float = 20.0,
               eta: float = 2.0, phi: float = 0.01, switching: str = "sat",
               st_L: float | None = None, steady_state: str = "orbit") -> "SlidingModeRegulator":
        """Design on the operating points ``q1^0 = breakpoints[1:-1]`` (as the TS design).

        Parameters are those of :meth:`paper`, plus ``breakpoints`` (nr + 2,) [rad].
        """
        plant, reference = design_inputs(plant, reference)
        choice("steady state", steady_state, tuple(STEADY_STATES))
        choice("switching function", switching, tuple(SWITCHING))
        pl = array("sliding poles", poles, shape=(3,))
        orbit = None
        if steady_state == "orbit":
            try:
                orbit = find_periodic_orbit(plant, reference)
            except PendubotError as exc:
                raise PendubotError(f"sliding-mode regulator: no periodic steady state: {exc} "
                                    "(steady_state='francis' uses the blended Francis "
                                    "solutions instead)") from None
        ts = TSFuzzyRegulator.design(plant, reference, breakpoints=breakpoints)
        rules = []
        for r in ts.rules:
            try:
                k, lam, sp = sliding_surface_vector(r.A, r.B, pl)
            except PendubotError as exc:
                raise PendubotError(f"sliding-mode regulator, rule {r.index}: {exc}") from None
            rules.append(SMRRule(r.index, r.x0, r.A, r.B, r.Pi, k, lam, sp))
        return cls(params=plant.params, reference=reference, breakpoints=ts.breakpoints,
                   rules=tuple(rules), poles=tuple(pl.tolist()), kappa=kappa, eta=eta,
                   phi=phi, switching=switching, st_L=st_L, steady_state=steady_state,
                   orbit=orbit)

    def __post_init__(self) -> None:
        kappa = require_positive("reaching gain kappa", self.kappa)
        eta = require_positive("switching gain eta", self.eta)
        phi = require_positive("boundary-layer width phi", self.phi)
        choice("switching function", self.switching, tuple(SWITCHING))
        st_L = eta / ST_RISE_TIME if self.st_L is None else require_positive(
            "super-twisting perturbation-rate bound st_L", self.st_L)
        k1, k2 = super_twisting_gains(st_L)
        choice("steady state", self.steady_state, tuple(STEADY_STATES))
        if (self.steady_state == "orbit") != isinstance(self.orbit, ZeroDynamicsOrbit):
            raise PendubotError("steady_state='orbit' needs the orbit (and only it does); "
                                "build the design with SlidingModeRegulator.paper or .design")
        gmin, gmax, where = self._input_gain_check()
        if not gmin >= MIN_INPUT_GAIN:
            raise PendubotError(
                f"sliding-mode regulator: the input gain lambda^T B(x) of the surface falls to "
                f"{gmin:.3g} at q1 = {math.degrees(where[0]):.1f} deg, q2 = "
                f"{math.degrees(where[1]):.1f} deg (it must stay >= {MIN_INPUT_GAIN} of its "
                "design value 1 over the operating region); choose other sliding poles or "
                "operating points")
        for name, v in (("kappa", kappa), ("eta", eta), ("phi", phi), ("st_L", float(st_L)),
                        ("input_gain_range", (gmin, gmax))):
            object.__setattr__(self, name, v)
        nw = self.reference.nw
        S = self.reference.S
        Q = self.reference.Q
        if self.orbit is not None:
            i_s, i_c, a = oscillator_modes(self.reference)
            q1 = self.orbit.coeffs
            rows, nq = rows_layout([q1, *psi_derivatives(q1)], 4)
            inv_r0 = inverse_amplitude(self.reference)
        else:
            i_s = i_c = 0
            a = inv_r0 = 0.0
            rows, nq = rows_layout([], 4)
        parts = [self.params.as_array(),
                 [len(self.rules), nw, kappa, eta, phi, SWITCHING[self.switching], k1, k2,
                  STEADY_STATES[self.steady_state], i_s, i_c, a, nq, inv_r0],
                 self.breakpoints]
        for r in self.rules:
            parts += [r.x0, r.k, r.Pi.ravel(), (r.Pi @ S).ravel()]
        parts += [Q, Q @ S, Q @ S @ S, rows]
        theta = np.concatenate([np.asarray(p, dtype=float) for p in parts])
        finite_law("sliding-mode regulator", theta)
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    # -- design checks and inspection -----------------------------------------------------
    def _weights(self, q1) -> np.ndarray:
        """Normalised memberships ``mu_i(q1)``, shape (n, nr); nearest rule outside the span
        (:func:`pendubot.control.fuzzy.normalised_memberships`)."""
        return normalised_memberships(self.breakpoints, q1)

    def _input_gain_check(self, n_q1: int = 181, n_q2: int = 361):
        """``(min, max, (q1, q2) of the min)`` of ``lambda(q1, q2)^T B(q2)`` over the region.

        The gain is 1 by construction (:func:`surface_terms`); the design still evaluates it
        over a grid of the operating region (``q1`` over the membership span ``[a_0,
        a_last]``, every elbow angle ``q2`` in ``[-pi, pi]``) and refuses a design whose gain
        falls below :data:`MIN_INPUT_GAIN`.
        """
        q1 = np.linspace(self.breakpoints[0], self.breakpoints[-1], n_q1)
        q2 = np.linspace(-math.pi, math.pi, n_q2)
        k = self._weights(q1) @ np.array([r.k for r in self.rules])  # (n_q1, 3)
        g = np.array([self._input_column(v)[2:] for v in q2])  # (n_q2, 2)
        lam = _velocity_part(k[:, None, 2], g[None, :, 0], g[None, :, 1])
        G = lam[0] * g[None, :, 0] + lam[1] * g[None, :, 1]  # (n_q1, n_q2)
        i, j = np.unravel_index(np.argmin(G), G.shape)
        return float(G.min()), float(G.max()), (float(q1[i]), float(q2[j]))

    def _input_column(self, q2: float) -> np.ndarray:
        """``B(x) = [0, 0, g3, g4]`` of the design model at elbow angle ``q2``, shape (4,)."""
        g3, g4, _, _ = regular_form_terms(self.params.as_array(), 0.0, float(q2), 0.0, 0.0)
        return np.array([0.0, 0.0, g3, g4])

    def law_params(self) -> np.ndarray:
        """Flat ``theta`` of the compiled law (float64), read by :func:`smr_law`.

        Layout::

            [0:8] design-model parameters   [8] nr   [9] nw   [10] kappa   [11] eta   [12] phi
            [13] switching id   [14] k1   [15] k2   [16] steady-state id (STEADY_STATES)
            [17] i_s   [18] i_c   (sine/cosine modes of w)   [19] a [rad/s]
            [20] nq (harmonics of q1*, zero-padded to a multiple of 4)
            [21] 1 / r0, the reference's inverse amplitude (orbit.phase_sincos)
            [22 : 24+nr] breakpoints a [rad]
            then per rule (stride 7 + 8 nw): x0 (4), k (3), Pi (4 x nw, row-major),
            Pi S (4 x nw, row-major)
            then Q (nw), Q S (nw), Q S^2 (nw), and q1* [rad] with dq1*/dpsi and d2q1*/dpsi2
            in the row layout of fourier.rows_layout of width 4 ((2 nq + 1) x 4)

        ``1 / r0``: :func:`pendubot.control.orbit.phase_sincos`; the row layout:
        :func:`pendubot.control.fourier.rows_layout`.
        """
        return self._theta

    def law_functions(self) -> tuple[Any, Any]:
        """``(smr_law, smr_law_lanes)`` for ``sat`` and ``sign``; no lane law with
        super-twisting (its integrator ``zeta`` is law state, which the lanes' law does not
        see) nor with ``tanh`` (a vector library's ``tanh`` across the lanes, where numba
        finds one, need not round as the C library's of the single law)."""
        cls = type(self)
        return cls.LAW, (cls.LANE_LAW if self.switching in ("sat", "sign") else None)

    def steady_state_at(self, q1, w) -> np.ndarray:
        """Steady state ``x_ss(q1, w)``, shape (4,) [rad, rad, rad/s, rad/s].

        The orbit ``x*(psi)`` with ``(sin psi, cos psi)`` from ``w`` (``q1`` unused), or the
        blended Francis solutions ``sum mu_i(q1) (x0_i + Pi_i w)``.
        """
        w = np.asarray(w, dtype=float)
        if self.orbit is not None:
            i_s, i_c, _ = oscillator_modes(self.reference)
            return self.orbit.state(math.atan2(w[i_s], w[i_c]))
        mu = self._weights(float(q1))[0]
        return sum(m * (r.x0 + r.Pi @ w) for m, r in zip(mu, self.rules))

    def surface_vector(self, x) -> np.ndarray:
        """``lambda(q1, q2)`` of :func:`surface_terms` at state ``x`` (4,), shape (4,)."""
        x = np.asarray(x, dtype=float)
        mu = self._weights(float(x[0]))[0]
        k = sum(m * r.k for m, r in zip(mu, self.rules))
        _, _, g3, g4 = self._input_column(x[1])
        return np.array([k[0], k[1], *_velocity_part(k[2], g3, g4)])

    def sliding_variable(self, x, w) -> float:
        """``s = lambda(q1, q2)^T (x - x_ss(q1, w))`` [N m s] at state ``x`` (4,) and ``w``."""
        x = np.asarray(x, dtype=float)
        return float(self.surface_vector(x) @ (x - self.steady_state_at(x[0], w)))

    def describe(self) -> str:
        """Human-readable listing (used by ``pendubot design``)."""
        opts = dict(precision=5, suppress_small=True, max_line_width=110)
        if self.switching == "super-twisting":
            k1, k2 = super_twisting_gains(self.st_L)
            sw = (f"+ v, super-twisting v = -k1 |s|^(1/2) sign(s) + zeta, dzeta/dt = -k2 "
                  f"sign(s), L = {self.st_L:.4g} N m/s, k1 = {k1:.4g}, k2 = {k2:.4g}")
        else:
            sw = f"- eta {self.switching}(s" + ("" if self.switching == "sign" else
                                                f" / {self.phi:g}") + f"), eta = {self.eta:g} N m"
        if self.orbit is not None:
            o = self.orbit
            ss = (f"  steady state x_ss = periodic orbit of the zero dynamics ({o.harmonics} "
                  f"harmonics, residual {o.residual:.1e} N m), q1* in "
                  f"[{o.q1(np.linspace(0, 2 * math.pi, 721)).min():.4f}, "
                  f"{o.q1(np.linspace(0, 2 * math.pi, 721)).max():.4f}] rad")
        else:
            ss = ("  steady state x_ss = sum mu_i(q1) (x0_i + Pi_i w) (TS Francis solutions, "
                  "blended)")
        lines = [
            "Sliding-mode regulator (surface on the whole state error; q1 is controlled)",
            ss,
            "  surface s = lambda(q1, q2)^T (x - x_ss), regular form of the nonlinear model at q2,",
            "    lambda = [k1, k2, k3 g4 + g3/|b|^2, -k3 g3 + g4/|b|^2], k = sum mu_i(q1) k_i, "
            "b = (g3, g4)(q2)",
            "  sliding poles [1/s] = " + np.array2string(np.asarray(self.poles), **opts),
            f"  reaching law ds/dt = -kappa s {sw}, kappa = {self.kappa:g} 1/s",
            f"  input gain lambda^T B(x) over q1 in [{math.degrees(self.breakpoints[0]):.0f}, "
            f"{math.degrees(self.breakpoints[-1]):.0f}] deg, q2 in [-180, 180] deg: "
            f"[{self.input_gain_range[0]:.4g}, {self.input_gain_range[1]:.4g}] "
            f"(required >= {MIN_INPUT_GAIN})",
        ]
        for r in self.rules:
            lines += [f"  rule {r.index}: q1^0 = {math.degrees(r.x0[0]):.2f} deg, q2^0 = "
                      f"{math.degrees(r.x0[1]):.2f} deg, k = " + np.array2string(r.k, **opts)
                      + ", lambda at rest = " + np.array2string(r.lam, **opts)
                      + ", sliding poles = " + np.array2string(r.sliding_poles.real, **opts)]
        return "\n".join(lines)
