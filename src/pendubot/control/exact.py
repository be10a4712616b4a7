r"""Exact nonlinear output regulator (beyond the paper): the periodic orbit of the zero dynamics
(Z) (:mod:`pendubot.control.orbit`) tracked by a periodic LQR
(:mod:`pendubot.control.periodic_lqr`), ``u = u*(psi) - K(psi) (x - x*(psi))`` with ``u*`` the
first row of eq. (1) along the orbit.  Why this design, its default weights and the supported
exosystems: ``docs/design/control.md``, exact output regulator.

Law parameter array ``theta`` (flat float64)::

    [0:8]   design-model parameters            [8]  nw     [9] s   [10] c   (mode indices)
    [11]    a [rad/s]    [12] N: the harmonics of the series below (those of q1*, K and u*
            zero-padded to the largest count rounded up to a multiple of 4)
    [13]    1 / r0 [1 / state unit], the reference's inverse amplitude
            (:func:`pendubot.control.orbit.phase_sincos`)
    [14 : 14+nw] Q    [14+nw : 14+2nw] Q S    [14+2nw : 14+3nw] Q S^2
    then eight series in the row layout of :func:`pendubot.control.fourier.rows_layout`
    ((2 N + 1) x 8 values): q1* [rad] and its psi-derivatives dq1*/dpsi, d2q1*/dpsi2
    (:func:`~pendubot.control.fourier.psi_derivatives`), the gains K_0..K_3 [N m / state
    unit] and the feed-forward u* [N m] (the first row of eq. (1) along the orbit plus
    b1 dq1*, b1 the shoulder's viscous friction estimate [N m s/rad], sampled and fitted at
    design time, its harmonics under ``FEEDFORWARD_TOL`` of the largest dropped)
    with an internal model (``internal_model > 0``, :func:`exact_im_law`), then
    [omega^2, N_z, the gains K_z0..K_z2 in the row layout of width 4 ((2 N_z + 1) x 4),
    the offset of omega^2]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import scipy.linalg

from .._jit import kernel
from .._memo import memoized
from ..errors import PendubotError, array, require_positive
from ..model import Pendubot, PendubotParams
from ..reference import Exosystem
from ._inputs import checked_options, design_inputs, finite_law
from .base import ControllerDesign
from .fourier import fourier_rows4, fourier_rows8, psi_derivatives, rows_layout, whole_blocks
from .orbit import (ZeroDynamicsOrbit, _fourier_fit, find_periodic_orbit, inverse_amplitude,
                    oscillator_modes, output_derivatives, phase_sincos, viscous_friction)
from .periodic_lqr import InternalModel, floquet_multipliers, gain_at, periodic_lqr

__all__ = [
    "ExactRegulator",
    "exact_law",
    "exact_law_lanes",
    "exact_im_law",
    "DEFAULT_LQR_Q",
    "DEFAULT_LQR_R",
]

#: Default periodic-LQR weights (state ``[q1, q2, dq1, dq2]`` error, torque).
DEFAULT_LQR_Q = (100.0, 1000.0, 1.0, 10.0)
DEFAULT_LQR_R = 1.0
_HDR = 14  # start of Q in theta
#: Relative size below which a harmonic of the feed-forward's series is dropped (just above
#: the residual of the orbit's own series; ``docs/design/control.md``, section "Exact output
#: regulator").
FEEDFORWARD_TOL = 1e-12


# --- the law ----------------------------------------------------------------------------------
@kernel
def orbit_and_gain(theta, base, n, s1, c1, a):
    """The orbit ``q1*`` and its time derivatives, the periodic gain ``K(psi)`` and the
    feed-forward ``u*(psi)``: the eight series at ``theta[base:]`` (module docstring) side by
    side (:func:`pendubot.control.fourier.fourier_rows8`).

    Parameters
    ----------
    theta : ndarray, shape (ntheta,)
        Law parameters (module docstring).
    base, n : int
        Where the rows start; their number of harmonics, a multiple of 4.
    s1, c1 : float
        ``sin psi``, ``cos psi`` (:func:`pendubot.control.orbit.phase_sincos`).
    a : float
        ``dpsi/dt`` [rad/s].

    Returns
    -------
    q1, dq1, ddq1 : float
        ``q1*(psi)`` and its first two time derivatives [rad, rad/s, rad/s^2]
        (``df/dt = a df/dpsi``, ``d2f/dt2 = a^2 d2f/dpsi2``).
    k0, k1, k2, k3 : float
        ``K(psi)`` [N m per state unit].
    u : float
        ``u*(psi)`` [N m].
    """
    f = fourier_rows8(theta, base, n, s1, c1)
    return f[0], a * f[1], (a * a) * f[2], f[3], f[4], f[5], f[6], f[7]


@kernel
def exact_feedforward(theta, w):
    """The part of :func:`exact_law` that depends on the exosystem state ``w`` (nw,) alone:
    the steady state ``x*(psi)``, the feed-forward ``u*(psi)`` and ``K(psi)``.

    ``q2* = Q w``, ``dq2* = Q S w`` (the reference and its derivative); ``q1*``, ``K`` and
    ``u*`` from their Fourier series (:func:`orbit_and_gain`) at ``psi`` of
    :func:`pendubot.control.orbit.phase_sincos`.  ``u*`` is the first row of eq. (1) along
    the orbit plus ``b1 dq1*`` (:meth:`ZeroDynamicsOrbit.feedforward`), fitted at design time
    (:meth:`ExactRegulator.feedforward_coeffs`): the inverse dynamics on the orbit to the
    tolerance of ``tests/test_exact.py``, without their four trigonometric calls a step (what
    that saves: ``docs/design/control.md``, section "Exact output regulator").

    Returns
    -------
    u_ff : float
        ``u*`` [N m].
    q1, q2, dq1, dq2 : float
        ``x*`` [rad, rad, rad/s, rad/s].
    k0, k1, k2, k3 : float
        ``K(psi)``.
    """
    s1, c1 = phase_sincos(w, int(theta[9]), int(theta[10]), theta[13])
    return feedforward_at(theta, w, s1, c1)


@kernel
def feedforward_at(theta, w, s1, c1):
    """:func:`exact_feedforward` at the phase whose ``(sin psi, cos psi)`` are ``(s1, c1)``
    (:func:`pendubot.control.orbit.phase_sincos` of ``w``), for a law that needs them too."""
    nw = int(theta[8])
    q2s, dq2s, _ = output_derivatives(theta, _HDR, nw, w)
    q1s, dq1s, _, k0, k1, k2, k3, u_ff = orbit_and_gain(theta, _HDR + 3 * nw, int(theta[12]),
                                                        s1, c1, theta[11])
    return u_ff, q1s, q2s, dq1s, dq2s, k0, k1, k2, k3


@kernel
def exact_command(ff, q1, q2, dq1, dq2):
    """``u = u* - K (x - x*)`` from ``ff`` of :func:`exact_feedforward` and the state."""
    u_ff, q1s, q2s, dq1s, dq2s, k0, k1, k2, k3 = ff
    return u_ff - (k0 * (q1 - q1s) + k1 * (q2 - q2s) + k2 * (dq1 - dq1s) + k3 * (dq2 - dq2s))


@kernel
def exact_law(theta, t, x, trig, w, z, h):
    """``u = u*(psi) - K(psi) (x - x*(psi))`` on the ``theta`` layout of this module.

    ``x*`` is the periodic orbit of the zero dynamics (Z) (second row of eq. (1)) and ``u*``
    the first row of eq. (1) along it (as a Fourier series, :func:`exact_feedforward`); ``K``
    the periodic LQR gain (:mod:`pendubot.control.periodic_lqr`): :func:`exact_feedforward`,
    then :func:`exact_command`.

    Parameters
    ----------
    theta : ndarray, shape (ntheta,)
        Law parameters (module docstring).
    t : float
        Time [s]; unused: the phase ``psi`` comes from the exosystem state.
    x : ndarray, shape (4,)
        Measured state ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    trig : tuple of 4 floats
        Sines and cosines of ``x[0], x[1]``; unused (the law needs those of ``x*``).
    w : ndarray, shape (nw,)
        Exosystem state.
    z : ndarray, shape (NZ,)
        Law state; unused.
    h : float
        Controller period [s]; unused.

    Returns
    -------
    float
        Shoulder torque command [N m].
    """
    return exact_command(exact_feedforward(theta, w), x[0], x[1], x[2], x[3])


@kernel
def exact_law_lanes(theta, w, W, L, o_x, o_trig, o_u, o_tmp):
    """:func:`exact_law` for the ``L`` lanes of a lockstep pack
    (:mod:`pendubot.simulation.pack`; ``W`` holds rows of ``L`` values, the states at rows
    ``o_x .. o_x + 3``, the torques go to row ``o_u``).

    The lanes share ``theta`` and the exosystem state ``w``, so :func:`exact_feedforward` is
    evaluated once; then :func:`exact_command` lane by lane (a vectorizable loop): the
    operations of :func:`exact_law` in its order, so the same bits (``tests/test_fast_laws.py``).
    """
    ff = exact_feedforward(theta, w)
    for l in range(L):
        W[o_u * L + l] = exact_command(ff, W[o_x * L + l], W[(o_x + 1) * L + l],
                                       W[(o_x + 2) * L + l], W[(o_x + 3) * L + l])


@kernel
def internal_model_gains(theta, base, n, s1, c1):
    """``K_z(psi)``: the internal model's three gain series at ``theta[base:]`` (the row layout
    of width 4, ``n`` harmonics; :func:`pendubot.control.fourier.fourier_rows4`)."""
    g = fourier_rows4(theta, base, n, s1, c1)
    return g[0], g[1], g[2]


@kernel
def exact_im_law(theta, t, x, trig, w, z, h):
    """:func:`exact_law` with the internal model of
    :class:`~pendubot.control.periodic_lqr.InternalModel` (robust output regulation)::

        u = u*(psi) - K(psi) (x - x*(psi)) - K_z(psi) z

    ``z = (z[0], z[1], z[2])`` the internal model's state, advanced at each controller sample
    by one explicit Euler step of ``dz/dt = S_z z + E_z e`` over the sample period ``h``
    with the measured error ``e = x[1] - q2*`` (``omega h = 1.3e-3`` at 1 kHz on the paper's
    reference), after ``u`` is computed from the ``z`` before the step; ``z = 0`` at the start.
    Same parameters as :func:`exact_law`; ``z`` (NZ,) is updated in place.
    """
    s1, c1 = phase_sincos(w, int(theta[9]), int(theta[10]), theta[13])
    ff = feedforward_at(theta, w, s1, c1)
    u = exact_command(ff, x[0], x[1], x[2], x[3])
    ib = int(theta[theta.size - 1])
    g0, g1, g2 = internal_model_gains(theta, ib + 2, int(theta[ib + 1]), s1, c1)
    z0 = z[0]
    z1 = z[1]
    z2 = z[2]
    e = x[1] - ff[2]
    z[0] = z0 + h * e
    z[1] = z1 + h * z2
    z[2] = z2 + h * (e - theta[ib] * z1)
    return u - ((g0 * z0 + g1 * z1) + g2 * z2)


# --- the design ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ExactRegulator(ControllerDesign):
    """Exact nonlinear output regulator: the orbit of the zero dynamics and a periodic LQR.

    Build it with :meth:`paper`.

    Attributes
    ----------
    params : PendubotParams
        Design model.
    reference : Exosystem
        A single-frequency sinusoidal exosystem.
    orbit : ZeroDynamicsOrbit
        Steady state ``x*(psi)``, ``u*(psi)``.
    K_coeffs : ndarray, shape (4, 2 NK + 1)
        Fourier coefficients ``[K0, Ka_1..Ka_NK, Kb_1..Kb_NK]`` of each entry of the periodic
        LQR gain ``K(psi)`` [N m per rad, N m per rad/s].
    lqr_Q : ndarray, shape (4, 4)
        State-error weight.
    lqr_R : float
        Torque weight [1 / (N m)^2 relative to ``lqr_Q``].
    floquet : ndarray, shape (4,) or (7,)
        Closed-loop Floquet multipliers (all of modulus < 1), of the loop with its internal
        model when it has one.
    Kz_coeffs : ndarray, shape (3, 2 NK + 1), or None
        The internal model's gain series ``K_z(psi)`` (None: none, the paper's design).
    internal_model : float
        Its states' weight in the periodic LQR (0: no internal model).
    gain_friction : (float, float) or None
        Viscous friction [N m s/rad] of the linearisation the gains were designed on (None:
        the orbit's).
    P0 : ndarray, shape (4, 4) or (7, 7), or None
        The periodic Riccati solution at ``psi = 0`` (the terminal cost of a transition onto
        the orbit, :mod:`pendubot.control.transition`).
    """

    LAW: ClassVar[Any] = exact_law
    LANE_LAW: ClassVar[Any] = exact_law_lanes
    NAME: ClassVar[str] = "exact"

    params: PendubotParams
    reference: Exosystem
    orbit: ZeroDynamicsOrbit
    K_coeffs: np.ndarray
    lqr_Q: np.ndarray
    lqr_R: float
    floquet: np.ndarray
    _theta: np.ndarray = field(default=None, repr=False)
    Kz_coeffs: np.ndarray | None = None
    internal_model: float = 0.0
    gain_friction: tuple[float, float] | None = None
    P0: np.ndarray | None = None

    @classmethod
    @checked_options
    def paper(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
              Q=DEFAULT_LQR_Q, R: float = DEFAULT_LQR_R, tol: float = 1e-9,
              friction=(0.0, 0.0), internal_model: float = 0.0,
              gain_friction=None) -> "ExactRegulator":
        """Design for ``plant`` (Table 1) and ``reference`` (``Exosystem.sine()``).

        Parameters
        ----------
        plant : Pendubot, optional
            Design model.
        reference : Exosystem, optional
            Sinusoidal reference (the paper's ``sin(2 pi t / 5)`` when omitted).
        Q : array_like
            Periodic-LQR state weight, (4, 4) or its diagonal (4,).
        R : float
            Periodic-LQR torque weight, > 0.
        tol : float
            Residual of the zero dynamics on the orbit, relative to ``m2 lc2 g``.
        friction : float or (float, float)
            An estimate of the plant's viscous joint friction ``(b1, b2)`` [N m s/rad]
            (friction compensation): the orbit of (Z) with the elbow's ``-b2 dq2``, the
            feed-forward with ``+ b1 dq1*`` and the periodic LQR on the linearisation with
            friction (:func:`pendubot.control.orbit.find_periodic_orbit`).  The elbow is not
            actuated, so its friction cannot be cancelled by the torque: it changes the orbit
            the arm must follow, which only a model of it gives (uncompensated, a small elbow
            friction already makes the paper run diverge: ``docs/design/control.md``, section
            "Exact output regulator").  Near ``b2 = 0.0532``, where the upright of Table 1
            loses controllability, the gains grow (a larger ``R`` keeps them lower) and the
            estimate must be close (how close: ``docs/robustness.md``).
        internal_model : float
            Weight (> 0) of an internal model's states in the periodic LQR, the same for its
            three (:class:`~pendubot.control.periodic_lqr.InternalModel`: the integral of the
            error ``q2 - y_ref`` and an oscillator at the reference's frequency, fed by it):
            robust output regulation, which removes the error's constant part and its
            component at ``omega`` that a model error leaves (law :func:`exact_im_law`, run
            lane by lane in packs).  0 (default): none, the plain regulator.
        gain_friction : float or (float, float), optional
            Viscous joint friction [N m s/rad] of the linearisation the gains ``K`` (and
            ``K_z``) are designed on, the orbit and feed-forward kept at ``friction``: a
            gain for unknown friction about this value (``docs/robustness.md``).  None: the
            orbit's.

        Raises
        ------
        PendubotError
            Unsupported reference, no periodic orbit, bad weights, or a periodic LQR whose
            closed loop is not exponentially stable (a Floquet multiplier outside the unit
            circle).
        """
        plant, reference = design_inputs(plant, reference)
        Qw = array("LQR weight Q", Q)
        Qw = np.diag(Qw) if Qw.ndim == 1 else Qw
        if Qw.shape != (4, 4) or not np.all(np.isfinite(Qw)):
            raise PendubotError(f"LQR weight Q must be a finite (4, 4) matrix or 4 diagonal "
                                f"entries, got shape {Qw.shape}")
        Qw = 0.5 * (Qw + Qw.T)
        if np.any(np.linalg.eigvalsh(Qw) < -1e-12):
            raise PendubotError("LQR weight Q must be positive semi-definite")
        R = require_positive("LQR weight R", R)
        weight = float(require_positive("internal_model", internal_model)
                       if internal_model != 0 else 0.0)
        lin_friction = None if gain_friction is None else viscous_friction(gain_friction)
        orbit, K_all, P0, mult = cls._solve(plant, reference, tol, friction, Qw, R, weight,
                                            lin_friction)
        if not np.all(np.abs(mult) < 1.0):
            raise PendubotError(
                f"periodic LQR does not stabilise the orbit: a closed-loop Floquet multiplier "
                f"has modulus {np.max(np.abs(mult)):.3g} >= 1; try other weights Q, R"
                + ("" if weight == 0.0 else ", internal_model"))
        K_coeffs = np.ascontiguousarray(K_all[:4])
        Kz = None if weight == 0.0 else np.ascontiguousarray(K_all[4:])
        P0 = np.ascontiguousarray(0.5 * (P0 + P0.T))
        for a_ in (K_coeffs, Qw, P0) + (() if Kz is None else (Kz,)):
            a_.setflags(write=False)
        return cls(params=plant.params, reference=reference, orbit=orbit, K_coeffs=K_coeffs,
                   lqr_Q=Qw, lqr_R=R, floquet=mult, Kz_coeffs=Kz, internal_model=weight,
                   gain_friction=lin_friction, P0=P0)

    @staticmethod
    @memoized(lambda plant, reference, tol, friction, Qw, R, weight, lin_friction: (
        plant.params.as_array(), reference.S, reference.Q, reference.w0, float(tol),
        np.asarray(friction, dtype=float), Qw, float(R), float(weight), lin_friction))
    def _solve(plant: Pendubot, reference: Exosystem, tol: float, friction, Qw: np.ndarray,
               R: float, weight: float, lin_friction) -> tuple[ZeroDynamicsOrbit, np.ndarray,
                                                               np.ndarray, np.ndarray]:
        """The numerical work of :meth:`paper` on its checked inputs: the orbit
        (:func:`~pendubot.control.orbit.find_periodic_orbit`), the periodic LQR on it (with an
        internal model of weight ``weight`` > 0) and the closed loop's Floquet multipliers.
        Cached on disk (:func:`pendubot._memo.memoized`), as it depends on nothing else: a
        process that designs the same regulator again loads it instead of solving again.

        Returns
        -------
        orbit : ZeroDynamicsOrbit
        K_all : ndarray, shape (4 + NZ, 2 NK + 1)
            The gains' series, ``K`` then the internal model's ``K_z``.
        P0 : ndarray
            The Riccati solution at ``psi = 0``.
        mult : ndarray
            The Floquet multipliers.
        """
        orbit = find_periodic_orbit(plant, reference, tol=tol, friction=friction)
        im = InternalModel(orbit.omega) if weight > 0.0 else None
        Qa = Qw if im is None else scipy.linalg.block_diag(Qw, weight * np.eye(im.NZ))
        K_all, P0 = periodic_lqr(plant, orbit, Qa, R, im, lin_friction)
        return orbit, K_all, P0, floquet_multipliers(plant, orbit, K_all, im)

    def __post_init__(self) -> None:
        i_s, i_c, a = oscillator_modes(self.reference)
        S, Q = self.reference.S, self.reference.Q
        q1 = self.orbit.coeffs
        rows, n = rows_layout([q1, *psi_derivatives(q1), *self.K_coeffs,
                               self.feedforward_coeffs()], 8)
        theta = np.concatenate([
            self.params.as_array(),
            [self.reference.nw, i_s, i_c, a, n, inverse_amplitude(self.reference)],
            Q, Q @ S, Q @ S @ S, rows])
        if self.Kz_coeffs is not None:
            rows_z, nz = rows_layout(list(self.Kz_coeffs), 4)
            ib = theta.size
            theta = np.concatenate([theta, [self.orbit.omega ** 2, nz], rows_z, [ib]])
        finite_law("exact regulator", theta)
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    # -- simulator protocol ---------------------------------------------------------------
    def law_params(self) -> np.ndarray:
        """Flat ``theta`` of the compiled law (layout in the module docstring)."""
        return self._theta

    def law_functions(self) -> tuple[Any, Any]:
        """:func:`exact_im_law` (no lane law: its state is per run) with an internal model,
        else :func:`exact_law` and :func:`exact_law_lanes`."""
        if self.Kz_coeffs is not None:
            return exact_im_law, None
        return super().law_functions()

    def feedforward_coeffs(self) -> np.ndarray:
        """Fourier coefficients ``[c0, a_1..a_N, b_1..b_N]`` of the law's feed-forward
        ``u*(psi)`` [N m] (:meth:`ZeroDynamicsOrbit.feedforward`, with the shoulder friction
        estimate), from 16 samples per harmonic of the orbit's series, ``N`` the last
        harmonic above ``FEEDFORWARD_TOL`` of the largest sample."""
        m = 16 * whole_blocks(max(self.orbit.harmonics, 4))
        psi = 2.0 * math.pi * np.arange(m) / m
        return _fourier_fit(self.orbit.feedforward(psi), rel_tol=FEEDFORWARD_TOL)

    # -- inspection -------------------------------------------------------------------------
    def steady_state(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``(x*(t), u*(t))``: shapes ``t.shape + (4,)`` and ``t.shape`` [rad, rad/s; N m]."""
        psi = self.orbit.phase(t)
        return self.orbit.state(psi), self.orbit.feedforward(psi)

    def gain(self, t) -> np.ndarray:
        """Periodic LQR gain ``K(t)``, shape ``t.shape + (4,)``."""
        return gain_at(self.K_coeffs, self.orbit.phase(t))

    def describe(self) -> str:
        """Human-readable listing (used by ``pendubot design``)."""
        o = self.orbit
        psi = np.linspace(0.0, 2 * math.pi, 721)
        q1 = o.q1(psi)
        u = o.feedforward(psi)
        K = gain_at(self.K_coeffs, psi)
        lines = [
            "Exact nonlinear output regulator: periodic orbit of the zero dynamics + periodic LQR",
            f"  reference: y_ref = {o.y0:.4g} + {o.ys:.4g} sin(psi) + {o.yc:.4g} cos(psi), "
            f"psi = {o.psi0:.4g} + {o.omega:.4g} t (period {o.period:.4g} s)",
            f"  orbit q1*(psi): {o.harmonics} harmonics, q1* in [{q1.min():.4f}, {q1.max():.4f}] "
            f"rad, zero-dynamics residual {o.residual:.2e} N m",
            f"  feed-forward u* (eq. (1), row 1) in [{u.min():.4f}, {u.max():.4f}] N m",
            f"  viscous friction of the model (b1, b2) = ({o.friction[0]:g}, {o.friction[1]:g}) "
            "N m s/rad",
            "  periodic LQR: Q = diag(" + ", ".join(f"{v:g}" for v in np.diag(self.lqr_Q))
            + f"), R = {self.lqr_R:g}; {(self.K_coeffs.shape[1] - 1) // 2} harmonics of K",
        ]
        for j, name in enumerate(("q1", "q2", "dq1", "dq2")):
            lines.append(f"    K_{name}(psi) in [{K[:, j].min():.4g}, {K[:, j].max():.4g}]")
        if self.gain_friction is not None:
            lines.append(f"    gains designed with viscous friction (b1, b2) = "
                         f"({self.gain_friction[0]:g}, {self.gain_friction[1]:g}) N m s/rad")
        if self.Kz_coeffs is not None:
            Kz = gain_at(self.Kz_coeffs, psi)
            lines.append(f"  internal model (integral of e, oscillator at {o.omega:.4g} rad/s), "
                         f"weight {self.internal_model:g}: K_z in "
                         + ", ".join(f"[{Kz[:, j].min():.4g}, {Kz[:, j].max():.4g}]"
                                     for j in range(Kz.shape[1])))
        lines.append("  closed-loop Floquet multipliers |mu| = "
                     + np.array2string(np.sort(np.abs(self.floquet))[::-1], precision=3))
        lines.append("  law: u = u*(psi) - K(psi) (x - x*(psi))"
                     + ("" if self.Kz_coeffs is None else " - K_z(psi) z")
                     + ", psi from the exosystem state")
        return "\n".join(lines)
