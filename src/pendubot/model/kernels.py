r"""The equations of section II (eq. (1)-(2), and the regular form of section III-B), written
once as numba-compiled scalar kernels.

Every kernel takes the flat parameter array ``p`` of shape (8,) (:mod:`pendubot.model.params`)
and plain floats, and returns floats or tuples of floats; :class:`pendubot.model.Pendubot`
calls the same functions.  The ``*_trig`` variants take the sines and cosines of the angles
(:func:`angle_trig`) instead of the angles.  The form of eq. (1): ``docs/corrections.md``,
Conventions; design notes: ``docs/design/model.md``.
"""

from __future__ import annotations

import math

from .._jit import called_kernel, kernel
from .hyperbolic import TANH_ONE_FROM, tanh
from .trig import SINCOS_EXACT_BELOW, sincos, sincos_pair, sincos_reduced

__all__ = [
    "angle_trig",
    "angle_trig_bounded",
    "angle_trig_inlined",
    "mass_matrix_terms",
    "mass_matrix_terms_trig",
    "coriolis_matrix_terms_trig",
    "coriolis_terms_trig",
    "gravity_terms_trig",
    "accelerations_trig",
    "coriolis_matrix_terms",
    "coriolis_terms",
    "gravity_terms",
    "accelerations",
    "inverse_dynamics",
    "regular_form_terms",
    "regular_form_terms_trig",
    "potential_energy",
    "mechanical_energy",
    "friction_torques",
    "friction_torques_of",
    "smooth_sign",
]


@called_kernel
def angle_trig(q1, q2):
    """``(sin q1, cos q1, sin q2, cos q2)``: the trigonometric values every ``*_trig`` kernel
    takes, computed in this one place (:func:`pendubot.model.trig.sincos`; both angles at
    once, :func:`~pendubot.model.trig.sincos_pair`, within its bound).  A call, as
    ``sincos`` is; :func:`angle_trig_bounded` is inlined, for the lanes of a pack."""
    if abs(q1) <= SINCOS_EXACT_BELOW and abs(q2) <= SINCOS_EXACT_BELOW:
        return sincos_pair(q1, q2)
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    return s1, c1, s2, c2


@kernel
def angle_trig_bounded(q1, q2):
    """:func:`angle_trig` for ``|q1|, |q2| <= SINCOS_EXACT_BELOW`` (the same values, without
    the branch to the C library), for a loop over the lanes of a pack: two scalar
    :func:`pendubot.model.trig.sincos_reduced`, which LLVM vectorizes across the lanes (the
    two-lane :func:`~pendubot.model.trig.sincos_pair` would keep it from doing so)."""
    s1, c1 = sincos_reduced(q1)
    s2, c2 = sincos_reduced(q2)
    return s1, c1, s2, c2


@kernel
def angle_trig_inlined(q1, q2):
    """:func:`angle_trig` (the same values) inlined for the loops that need it in their own
    code, as the vector environments' loop over its environments does: both angles at once
    within the bound (:func:`~pendubot.model.trig.sincos_pair`), else the call."""
    if abs(q1) <= SINCOS_EXACT_BELOW and abs(q2) <= SINCOS_EXACT_BELOW:
        return sincos_pair(q1, q2)
    return angle_trig(q1, q2)


@kernel
def mass_matrix_terms_trig(p, c2):
    """Inertia matrix entries ``(D11, D12, D22)`` of eq. (1) from ``c2 = cos q2``."""
    m1, m2, l1, lc1, lc2, I1, I2 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    a = m2 * l1 * lc2 * c2
    d22 = m2 * lc2 * lc2 + I2
    d12 = d22 + a
    d11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2) + I1 + I2 + 2.0 * a
    return d11, d12, d22


@kernel
def mass_matrix_terms(p, q2):
    """Inertia matrix entries ``(D11, D12, D22)`` of eq. (1) at elbow angle ``q2`` [rad]."""
    return mass_matrix_terms_trig(p, sincos(q2)[1])


@kernel
def coriolis_matrix_terms_trig(p, s2, dq1, dq2):
    """Coriolis matrix entries ``(C11, C12, C21, C22)`` of eq. (1) from ``s2 = sin q2``,
    ``h = -m2 l1 lc2 sin q2``."""
    h = -p[1] * p[2] * p[4] * s2
    return h * dq2, h * (dq1 + dq2), -h * dq1, 0.0


@kernel
def coriolis_matrix_terms(p, q2, dq1, dq2):
    """Coriolis matrix entries ``(C11, C12, C21, C22)`` of eq. (1), ``h = -m2 l1 lc2 sin q2``."""
    return coriolis_matrix_terms_trig(p, sincos(q2)[0], dq1, dq2)


@kernel
def coriolis_terms_trig(p, s2, dq1, dq2):
    """The vector ``C(q, dq) dq = (C1, C2)`` of eq. (1) [N m] from ``s2 = sin q2``."""
    c11, c12, c21, c22 = coriolis_matrix_terms_trig(p, s2, dq1, dq2)
    return c11 * dq1 + c12 * dq2, c21 * dq1 + c22 * dq2


@kernel
def coriolis_terms(p, q2, dq1, dq2):
    """The vector ``C(q, dq) dq = (C1, C2)`` of eq. (1) [N m]."""
    return coriolis_terms_trig(p, sincos(q2)[0], dq1, dq2)


@kernel
def gravity_terms_trig(p, s1, c1, s2, c2):
    """Gravity vector ``(G1, G2)`` of eq. (1) [N m] from the sines and cosines of ``q1, q2``.

    ``cos(q1 + q2) = c1 c2 - s1 s2`` (angle sum), so that a step of the compiled loop needs
    ``sin`` and ``cos`` of ``q1`` and ``q2`` only.
    """
    m1, m2, l1, lc1, lc2, g = p[0], p[1], p[2], p[3], p[4], p[7]
    g2 = m2 * lc2 * g * (c1 * c2 - s1 * s2)
    return (m1 * lc1 + m2 * l1) * g * c1 + g2, g2


@kernel
def gravity_terms(p, q1, q2):
    """Gravity vector ``(G1, G2)`` of eq. (1) [N m]; ``G1`` is also the feed-forward of eq. (5)."""
    s1, c1, s2, c2 = angle_trig(q1, q2)
    return gravity_terms_trig(p, s1, c1, s2, c2)


@kernel
def potential_energy(p, q1, q2):
    """Potential energy ``V`` with ``dV/dq = G`` (zero at horizontal links) [J]."""
    m1, m2, l1, lc1, lc2, g = p[0], p[1], p[2], p[3], p[4], p[7]
    return (m1 * lc1 + m2 * l1) * g * sincos(q1)[0] + m2 * lc2 * g * sincos(q1 + q2)[0]


@kernel
def mechanical_energy(p, q1, q2, dq1, dq2):
    """Total mechanical energy ``dq^T D(q) dq / 2 + V(q)`` [J] (eq. (1)'s ``D``;
    :func:`potential_energy`); ``dE/dt = dq1 tau`` along eq. (2) without friction."""
    d11, d12, d22 = mass_matrix_terms(p, q2)
    kinetic = 0.5 * (d11 * dq1 * dq1 + 2.0 * d12 * dq1 * dq2 + d22 * dq2 * dq2)
    return kinetic + potential_energy(p, q1, q2)


@kernel
def accelerations_trig(p, s1, c1, s2, c2, dq1, dq2, tau1, tau2):
    """Joint accelerations ``(ddq1, ddq2)`` of eq. (2) [rad/s^2] from ``s_i = sin q_i``,
    ``c_i = cos q_i`` (see :func:`accelerations`)."""
    d11, d12, d22 = mass_matrix_terms_trig(p, c2)
    c1v, c2v = coriolis_terms_trig(p, s2, dq1, dq2)
    g1, g2 = gravity_terms_trig(p, s1, c1, s2, c2)
    f1 = tau1 - c1v - g1
    f2 = tau2 - c2v - g2
    det = d11 * d22 - d12 * d12
    return (d22 * f1 - d12 * f2) / det, (d11 * f2 - d12 * f1) / det


@kernel
def accelerations(p, q1, q2, dq1, dq2, tau1, tau2):
    """Joint accelerations ``(ddq1, ddq2)`` of eq. (2) [rad/s^2].

    ``tau1`` is the total shoulder torque (motor plus any other), ``tau2`` the elbow torque
    (zero on the paper's plant, friction on a realistic one) [N m].  The sines and cosines
    are inlined (:func:`angle_trig_inlined`): as a call of their own they slow the RK4 step,
    which calls this at three of its stages (measured: ``docs/design/model.md``).
    """
    s1, c1, s2, c2 = angle_trig_inlined(q1, q2)
    return accelerations_trig(p, s1, c1, s2, c2, dq1, dq2, tau1, tau2)


@called_kernel
def smooth_sign(x):
    """``tanh x``, the smooth sign of the Coulomb friction (:func:`friction_torques`): ``+-1``
    for ``|x| >=`` :data:`~pendubot.model.hyperbolic.TANH_ONE_FROM` (a joint that moves),
    without the work; else fdlibm's :func:`pendubot.model.hyperbolic.tanh`, which a lockstep
    pack computes across its lanes (``pendubot.simulation.pack``) and which is as accurate as
    the C library's.  A call, not inlined (:data:`pendubot._jit.called_kernel`): the
    branch-free ``tanh`` is a large piece of IR, and inlined into every law's loops it made
    their compile several times longer (measured: ``docs/design/simulation.md``); the
    friction is off the ideal loop's path."""
    if abs(x) >= TANH_ONE_FROM:
        return math.copysign(1.0, x)
    return tanh(x)


@kernel
def friction_torques_of(b1, b2, fc1, fc2, dq1, dq2, sg1, sg2):
    """:func:`friction_torques` from the smooth signs ``sg_i = tanh(dq_i / eps)``
    (:func:`smooth_sign`) [N m]."""
    return (-b1 * dq1 - fc1 * sg1, -b2 * dq2 - fc2 * sg2)


@kernel
def friction_torques(b1, b2, fc1, fc2, eps, dq1, dq2):
    """Smooth joint friction ``tau_f,i = -b_i dq_i - F_c,i tanh(dq_i / eps)`` [N m].

    Viscous coefficients ``b1, b2`` [N m s/rad], Coulomb levels ``fc1, fc2`` [N m], smoothing
    velocity ``eps`` [rad/s] > 0.  Not in the paper (one of the imperfections, see
    :mod:`pendubot.simulation.imperfections`); it enters eq. (2) as ``tau_j``, in the plant only.
    """
    return friction_torques_of(b1, b2, fc1, fc2, dq1, dq2, smooth_sign(dq1 / eps),
                               smooth_sign(dq2 / eps))


@kernel
def regular_form_terms_trig(p, s1, c1, s2, c2, dq1, dq2):
    """Regular-form quantities ``(g3, g4, p3, p4)`` of section III-B from the sines and
    cosines of ``q1, q2`` (see :func:`regular_form_terms`)."""
    d11, d12, d22 = mass_matrix_terms_trig(p, c2)
    c1v, c2v = coriolis_terms_trig(p, s2, dq1, dq2)
    g1, g2 = gravity_terms_trig(p, s1, c1, s2, c2)
    delta = d11 * d22 - d12 * d12
    g3 = d22 / delta
    g4 = -d12 / delta
    p3 = d12 / d22 * (c2v + g2) - c1v - g1
    p4 = d11 / d12 * (c2v + g2) - c1v - g1
    return g3, g4, p3, p4


@kernel
def regular_form_terms(p, q1, q2, dq1, dq2):
    """Regular-form quantities ``(g3, g4, p3, p4)`` of section III-B.

    ``ddq1 = g3 (tau + p3)`` and ``ddq2 = g4 (tau + p4)`` hold exactly for the shoulder torque
    ``tau``.  ``p4`` divides by ``D12``; the caller checks that ``D12`` stays away from zero.
    """
    s1, c1, s2, c2 = angle_trig(q1, q2)
    return regular_form_terms_trig(p, s1, c1, s2, c2, dq1, dq2)


@kernel
def inverse_dynamics(p, q1, q2, dq1, dq2, ddq1, ddq2):
    """Eq. (1) solved for the joint torques, ``tau = D(q) ddq + C(q, dq) dq + G(q)``.

    Returns ``(tau1, tau2)`` [N m]: ``tau1`` is the shoulder torque that produces the
    accelerations ``(ddq1, ddq2)`` [rad/s^2]; ``tau2 = 0`` is the zero-dynamics equation (Z)
    (the second row of eq. (1): the elbow is not actuated).
    """
    d11, d12, d22 = mass_matrix_terms(p, q2)
    c1, c2 = coriolis_terms(p, q2, dq1, dq2)
    g1, g2 = gravity_terms(p, q1, q2)
    return d11 * ddq1 + d12 * ddq2 + c1 + g1, d12 * ddq1 + d22 * ddq2 + c2 + g2
