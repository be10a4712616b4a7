r"""The periodic orbit of the zero dynamics (Z) of the output ``q2`` for a sinusoidal reference,
and the Fourier series in the reference phase ``psi`` it is written in.

Exact tracking ``q2 = y_ref(t)`` leaves ``q1`` to the second row of eq. (1), which carries no
input::

    D12(y) ddq1 + D22 ddy + C2(y, dq1, dy) + G2(q1, y) = 0,      y = y_ref(t)          (Z)

Its periodic solution ``q1*(psi)`` is found by Fourier collocation (``docs/design/control.md``,
exact output regulator); it is the steady state of :mod:`pendubot.control.exact` and of
:mod:`pendubot.control.sliding_mode_regulator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from .._jit import kernel
from ..errors import PendubotError, number, require_positive
from ..model import Pendubot, PendubotParams
from ..model.kernels import inverse_dynamics, mass_matrix_terms
from ..reference import Exosystem
from .fourier import psi_derivatives

__all__ = [
    "viscous_friction",
    "ZeroDynamicsOrbit",
    "find_periodic_orbit",
    "phase_sincos",
    "inverse_amplitude",
    "PHASE_NEWTON_BAND",
    "oscillator_modes",
]

_HARMONICS = (16, 32, 64)  # adaptive Fourier sizes of the orbit


# --- Fourier series in the phase psi ----------------------------------------------------------
# The compiled laws evaluate ``f(psi) = c0 + sum_{k=1..n} (a_k cos k psi + b_k sin k psi)`` from
# the exosystem state alone, with no trigonometric call: ``(sin psi, cos psi)`` from ``w``
# (:func:`phase_sincos`), the series by :mod:`pendubot.control.fourier`.

#: How close ``(r / r0)^2`` must be to 1 for :func:`phase_sincos`'s Newton step (the step's
#: relative error is then below ``(3/8) 1e-16``, under the rounding of its own operations).
PHASE_NEWTON_BAND = 1e-8


@kernel
def phase_sincos(w, i_s, i_c, inv_r0):
    """``(sin psi, cos psi)`` of the exosystem state ``w`` (nw,).

    The rotation pair of ``S`` (:func:`oscillator_modes`) is ``w_s = r sin psi``,
    ``w_c = r cos psi``, ``r = sqrt(w_s^2 + w_c^2)``.  ``1 / r`` is one Newton step for
    ``x^(-1/2)`` from the design reference's ``inv_r0 = 1 / r0``
    (:func:`inverse_amplitude`), ``inv_r0 (3 - e) / 2`` with ``e = r^2 inv_r0^2`` (computed as
    ``1.5 inv_r0 - (0.5 inv_r0^3) r^2``), while ``|e - 1| <= PHASE_NEWTON_BAND``.  With
    ``inv_r0 = (1 + d) / r`` the step's relative error is ``-(3/2) d^2 - d^3 / 2``, at most
    ``4e-17``, so the result is within the rounding of its few operations of the square
    root's (a few ulp; the exosystem's rotation keeps ``r`` to about ``1e-16`` per step).
    Otherwise, or with ``inv_r0 = 0``, a square root and a division (the C library's
    ``hypot`` is a call the compiler cannot inline).  Why: the orbit laws wait for this at
    every sample (``docs/design/control.md``, "Law without t").
    """
    ws = w[i_s]
    wc = w[i_c]
    r2 = ws * ws + wc * wc
    q = inv_r0 * inv_r0
    if abs(r2 * q - 1.0) <= PHASE_NEWTON_BAND:
        inv = 1.5 * inv_r0 - (0.5 * inv_r0 * q) * r2  # (its coefficients do not wait for w)
    else:
        inv = 1.0 / math.sqrt(r2)
    return ws * inv, wc * inv


def inverse_amplitude(reference: Exosystem) -> float:
    """``1 / r0``: the inverse amplitude of the reference's rotation pair at ``w0``
    (:func:`oscillator_modes`), the hint of :func:`phase_sincos`."""
    i, j, _ = oscillator_modes(reference)
    return 1.0 / math.hypot(reference.w0[i], reference.w0[j])


@kernel
def output_derivatives(theta, off, nw, w):
    """``(Q w, Q S w, Q S^2 w)``: the reference ``y = q2*`` and its first two time derivatives
    from the exosystem state ``w`` (nw,) (``dw/dt = S w``, section II), with the rows ``Q``,
    ``Q S``, ``Q S^2`` stored one after the other in ``theta[off : off + 3 nw]``."""
    y = 0.0
    dy = 0.0
    ddy = 0.0
    for j in range(nw):
        y += theta[off + j] * w[j]
        dy += theta[off + nw + j] * w[j]
        ddy += theta[off + 2 * nw + j] * w[j]
    return y, dy, ddy


def _basis(psi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(k, cos k psi, sin k psi)``, ``k = 1..n``; matrices of shape ``psi.shape + (n,)``."""
    k = np.arange(1, n + 1)
    kp = np.multiply.outer(psi, k)
    return k, np.cos(kp), np.sin(kp)


def _series_basis(coeffs: np.ndarray, a: float, basis, order: int) -> np.ndarray:
    """``d^order/dt^order`` of ``c0 + sum a_k cos k psi + b_k sin k psi``, ``dpsi/dt = a``:
    ``a^order`` times the series of ``d^order f / dpsi^order``
    (:func:`pendubot.control.fourier.psi_derivatives`)."""
    if order not in (0, 1, 2):
        raise ValueError("order must be 0, 1 or 2")
    k, cos, sin = basis
    n = k.size
    c = coeffs if order == 0 else psi_derivatives(coeffs)[order - 1]
    value = c[0] + cos @ c[1:n + 1] + sin @ c[n + 1:]
    return value if order == 0 else (a if order == 1 else a * a) * value


def _series(coeffs: np.ndarray, a: float, psi: np.ndarray, order: int) -> np.ndarray:
    """:func:`_series_basis` at phases ``psi`` (any shape)."""
    return _series_basis(coeffs, a, _basis(psi, (coeffs.size - 1) // 2), order)


def _pad(c: np.ndarray, n: int) -> np.ndarray:
    """Fourier coefficients ``[c0, a, b]`` re-sized to ``n`` harmonics (zero-padded/truncated)."""
    m = (c.size - 1) // 2
    out = np.zeros(2 * n + 1)
    out[0] = c[0]
    k = min(m, n)
    out[1:k + 1] = c[1:k + 1]
    out[n + 1:n + 1 + k] = c[m + 1:m + 1 + k]
    return out


def _fourier_fit(samples: np.ndarray, rel_tol: float = 1e-6) -> np.ndarray:
    """Coefficients ``[c0, a_1..a_N, b_1..b_N]`` of equispaced samples over one period, with
    ``N`` the last harmonic above ``rel_tol`` of the largest coefficient."""
    m = samples.size
    f = np.fft.rfft(samples) / m
    a = 2.0 * f.real[1:m // 2]
    b = -2.0 * f.imag[1:m // 2]
    scale = max(float(np.max(np.abs(samples))), 1e-300)
    mag = np.maximum(np.abs(a), np.abs(b))
    n = int(np.max(np.nonzero(mag > rel_tol * scale)[0], initial=-1)) + 1
    return np.concatenate([[f.real[0]], a[:n], b[:n]])


# --- the reference in phase form ----------------------------------------------------------------
def oscillator_modes(reference: Exosystem) -> tuple[int, int, float]:
    """Indices ``(s, c)`` of the rotation pair of ``S`` and its frequency ``a`` [rad/s].

    With ``S[s, c] = a > 0`` and ``S[c, s] = -a`` the modes are ``w_s = r sin psi``,
    ``w_c = r cos psi``, ``psi = psi0 + a t``.

    Raises
    ------
    PendubotError
        If ``S`` is not a single rotation pair plus constant modes, or ``(w0_s, w0_c) = 0``.
    """
    if not isinstance(reference, Exosystem):
        raise PendubotError(f"reference must be an Exosystem, got {type(reference).__name__}")
    S = reference.S
    nz = [tuple(ij) for ij in np.argwhere(S != 0.0)]
    ok = len(nz) == 2 and nz[0] == nz[1][::-1] and S[nz[0]] == -S[nz[1]]
    if not ok:
        raise PendubotError(
            "the exact regulator supports a single-frequency sinusoidal exosystem only (S with "
            "one rotation pair [[0, a], [-a, 0]] and constant modes, e.g. Exosystem.sine()); "
            f"got S = {S.tolist()}")
    i, j = nz[0]
    if S[i, j] < 0:
        i, j = j, i
    if math.hypot(reference.w0[i], reference.w0[j]) == 0.0:
        raise PendubotError("the exact regulator needs an oscillating reference: the sinusoidal "
                            "modes of the exosystem start at zero, so y_ref is constant")
    return int(i), int(j), float(S[i, j])


def _phase_form(reference: Exosystem) -> tuple[int, int, float, float, float, float, float]:
    """``(s, c, a, psi0, y0, ys, yc)`` with ``y_ref = y0 + ys sin psi + yc cos psi``."""
    i, j, a = oscillator_modes(reference)
    w0, Q = reference.w0, reference.Q
    r = math.hypot(w0[i], w0[j])
    const = [m for m in range(reference.nw) if m not in (i, j)]
    y0 = float(sum(Q[m] * w0[m] for m in const))
    return i, j, a, math.atan2(w0[i], w0[j]), y0, float(Q[i] * r), float(Q[j] * r)


# --- the periodic orbit -------------------------------------------------------------------------
@kernel
def _inverse_dynamics_rows(p, q1, q2, dq1, dq2, ddq1, ddq2, out):
    """:func:`inverse_dynamics` over arrays of shape (n,); writes ``out`` of shape (n, 2)."""
    for i in range(q1.shape[0]):
        t1, t2 = inverse_dynamics(p, q1[i], q2[i], dq1[i], dq2[i], ddq1[i], ddq2[i])
        out[i, 0] = t1
        out[i, 1] = t2


@dataclass(frozen=True, eq=False)
class ZeroDynamicsOrbit:
    """The periodic solution ``q1*(psi)`` of the zero dynamics (Z) for a sinusoidal reference.

    Attributes
    ----------
    params : PendubotParams
        Model the orbit solves.
    omega : float
        Reference frequency ``a`` [rad/s]; period ``2 pi / a``.
    psi0 : float
        Phase at ``t = 0`` [rad]: ``psi(t) = psi0 + a t``.
    y0, ys, yc : float
        Reference ``y_ref = y0 + ys sin psi + yc cos psi`` [rad].
    coeffs : ndarray, shape (2 N + 1,)
        ``[c0, a_1..a_N, b_1..b_N]`` of ``q1*(psi)`` [rad].
    residual : float
        Largest ``|tau2|`` of (Z) on a check grid between the collocation points [N m].
    friction : (float, float)
        Viscous joint friction ``(b1, b2)`` [N m s/rad] of the model (an estimate of the
        plant's): (Z) gains ``+ b2 dy`` and ``u*`` gains ``+ b1 dq1*``.
    """

    params: PendubotParams
    omega: float
    psi0: float
    y0: float
    ys: float
    yc: float
    coeffs: np.ndarray
    residual: float
    friction: tuple[float, float] = (0.0, 0.0)

    @property
    def harmonics(self) -> int:
        """Number ``N`` of harmonics of ``q1*``."""
        return (self.coeffs.size - 1) // 2

    @property
    def period(self) -> float:
        """``2 pi / a`` [s]."""
        return 2.0 * math.pi / self.omega

    def phase(self, t) -> np.ndarray:
        """``psi(t) = psi0 + a t`` [rad] for ``t`` [s] (scalar or array)."""
        return self.psi0 + self.omega * np.asarray(t, dtype=float)

    def reference(self, psi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y, dy/dt, d2y/dt2)`` of the reference at phases ``psi``, each of ``psi``'s shape."""
        psi = np.asarray(psi, dtype=float)
        s, c, a = np.sin(psi), np.cos(psi), self.omega
        osc = self.ys * s + self.yc * c
        return self.y0 + osc, a * (self.ys * c - self.yc * s), -a * a * osc

    def q1(self, psi, order: int = 0) -> np.ndarray:
        """``d^order q1*/dt^order`` at phases ``psi`` (``order`` 0, 1, 2) [rad, rad/s, rad/s^2]."""
        return _series(self.coeffs, self.omega, np.asarray(psi, dtype=float), order)

    def state(self, psi) -> np.ndarray:
        """Steady state ``x*(psi) = [q1*, y, dq1*, dy]``, shape ``psi.shape + (4,)``."""
        y, dy, _ = self.reference(psi)
        return np.stack([self.q1(psi), y, self.q1(psi, 1), dy], axis=-1)

    def torques(self, psi) -> np.ndarray:
        """``(tau1, tau2)`` of eq. (1) along the orbit, shape ``psi.shape + (2,)`` [N m].

        ``tau1`` is the feed-forward ``u*``; ``tau2`` is the residual of (Z) (zero on the orbit);
        both with the model's viscous friction (``tau_i + b_i dq_i``).
        """
        psi = np.asarray(psi, dtype=float)
        flat = psi.ravel()
        y, dy, ddy = self.reference(flat)
        dq1 = self.q1(flat, 1)
        out = np.empty((flat.size, 2))
        _inverse_dynamics_rows(self.params.as_array(), self.q1(flat), y, dq1, dy,
                               self.q1(flat, 2), ddy, out)
        if self.friction[0]:
            out[:, 0] += self.friction[0] * dq1
        if self.friction[1]:
            out[:, 1] += self.friction[1] * dy
        return out.reshape(psi.shape + (2,))

    def feedforward(self, psi) -> np.ndarray:
        """Feed-forward shoulder torque ``u*(psi)`` (first row of eq. (1)) [N m]."""
        return self.torques(psi)[..., 0]


def viscous_friction(value) -> tuple[float, float]:
    """``(b1, b2)`` [N m s/rad] from one number (both joints) or two, each finite and >= 0."""
    vals = np.atleast_1d(np.asarray(value, dtype=object)).ravel()
    if vals.size == 1:
        vals = np.array([vals[0], vals[0]], dtype=object)
    if vals.size != 2:
        raise PendubotError(f"friction needs one value or two (b1, b2) [N m s/rad], got "
                            f"{value!r}")
    return tuple(number(f"friction b{i + 1}", v, minimum=0.0) for i, v in enumerate(vals))


def _zero_dynamics_residual(p, a, y0, ys, yc, coeffs, psi, b2=0.0) -> np.ndarray:
    """``tau2`` of (Z) along ``q1 = sum coeffs``, ``q2 = y_ref`` at phases ``psi`` (n,) [N m],
    with the elbow's viscous friction ``b2`` [N m s/rad] (``+ b2 dy``)."""
    basis = _basis(psi, (coeffs.size - 1) // 2)
    y = y0 + ys * np.sin(psi) + yc * np.cos(psi)
    dy = a * (ys * np.cos(psi) - yc * np.sin(psi))
    out = np.empty((psi.size, 2))
    _inverse_dynamics_rows(p, _series_basis(coeffs, a, basis, 0), y,
                           _series_basis(coeffs, a, basis, 1), dy,
                           _series_basis(coeffs, a, basis, 2), -a * a * (y - y0), out)
    return out[:, 1] + b2 * dy if b2 else out[:, 1]


def _solve_collocation(p, a, y0, ys, yc, guess, n, tol_abs, b2=0.0):
    """Least-squares Fourier collocation of (Z) with ``n`` harmonics on ``3 n`` phases.

    Returns ``(coeffs, ok)``: ``ok`` when (Z) holds to ``tol_abs`` at the collocation phases
    and to ``10 tol_abs`` halfway between them.
    """
    m = 3 * n
    psi = 2.0 * math.pi * np.arange(m) / m
    basis = _basis(psi, n)
    y = y0 + ys * np.sin(psi) + yc * np.cos(psi)
    dy = a * (ys * np.cos(psi) - yc * np.sin(psi))
    ddy = -a * a * (y - y0)
    out = np.empty((m, 2))

    def resid(c):
        _inverse_dynamics_rows(p, _series_basis(c, a, basis, 0), y,
                               _series_basis(c, a, basis, 1), dy,
                               _series_basis(c, a, basis, 2), ddy, out)
        # a fresh array: least_squares keeps earlier residuals
        return out[:, 1] + b2 * dy if b2 else out[:, 1].copy()

    guess = _pad(guess, n)
    try:
        sol = scipy.optimize.least_squares(resid, guess, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                           max_nfev=50)
    except (ValueError, np.linalg.LinAlgError):
        return guess, False
    if not np.all(np.isfinite(sol.x)) or not np.all(np.isfinite(sol.fun)):
        return guess, False
    if float(np.max(np.abs(sol.fun))) > tol_abs:
        return sol.x, False
    check = 2.0 * math.pi * (np.arange(m) + 0.5) / m
    res = float(np.max(np.abs(_zero_dynamics_residual(p, a, y0, ys, yc, sol.x, check, b2))))
    return sol.x, res <= 10.0 * tol_abs


def _solve_adaptive(p, a, y0, ys, yc, guess, sizes, tol_abs, b2=0.0):
    """:func:`_solve_collocation` from ``guess`` with the Fourier sizes ``sizes`` in turn until
    one succeeds; returns ``(coeffs, ok)``."""
    coeffs = guess
    for n in sizes:
        coeffs, ok = _solve_collocation(p, a, y0, ys, yc, guess, n, tol_abs, b2)
        if ok:
            return coeffs, True
    return coeffs, False


def find_periodic_orbit(plant: Pendubot, reference: Exosystem, *, tol: float = 1e-9,
                        max_harmonics: int = _HARMONICS[-1],
                        friction=(0.0, 0.0)) -> ZeroDynamicsOrbit:
    """Periodic solution of the zero dynamics (Z) for a sinusoidal reference.

    Fourier collocation: ``q1*(psi) = c0 + sum_{k=1..N} (a_k cos k psi + b_k sin k psi)`` with
    the residual of (Z) made to vanish on ``3 N`` equispaced phases, ``N`` = 16, 32, 64 until
    (Z) holds to ``tol`` between them; from ``q1 = pi/2 - y_ref`` (link 2 upright), else by
    continuation in the amplitude from the upright equilibrium (``docs/design/control.md``).

    Parameters
    ----------
    plant : Pendubot
        Design model.
    reference : Exosystem
        A supported sinusoidal exosystem (:func:`oscillator_modes`).
    tol : float
        Residual of (Z) to reach, relative to the gravity torque ``m2 lc2 g`` of link 2.
    max_harmonics : int
        Largest Fourier size tried (16, 32, 64 up to this).
    friction : (float, float)
        Viscous joint friction ``(b1, b2)`` [N m s/rad] of the model, >= 0: (Z) with the
        elbow's ``-b2 dq2`` (:attr:`ZeroDynamicsOrbit.friction`).

    Returns
    -------
    ZeroDynamicsOrbit

    Raises
    ------
    PendubotError
        Unsupported exosystem; ``D12`` vanishing where the reference goes (then (Z) is
        singular); or no periodic solution found (the message says how far it got).
    """
    if not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    tol = require_positive("orbit tolerance", tol)
    friction = viscous_friction(friction)
    b2 = friction[1]
    i_s, i_c, a, psi0, y0, ys, yc = _phase_form(reference)
    pr = plant.params
    p = pr.as_array()
    tol_abs = tol * pr.m2 * pr.lc2 * pr.g
    # (Z) divides by D12(y): it must keep one sign over the reference's range.
    psi = np.linspace(0.0, 2.0 * math.pi, 721)
    y = y0 + ys * np.sin(psi) + yc * np.cos(psi)
    d12 = np.array([mass_matrix_terms(p, v)[1] for v in y])
    d22 = mass_matrix_terms(p, 0.0)[2]
    if d12.min() * d12.max() <= 0 or np.min(np.abs(d12)) < 1e-3 * d22:
        bad = float(y[int(np.argmin(np.abs(d12)))])
        raise PendubotError(
            f"no exact steady state: the coupling inertia D12 vanishes near q2 = {bad:.3f} rad, "
            "which the reference reaches, so the zero dynamics (eq. (1), row 2) are singular "
            "there; use a smaller amplitude")
    sizes = [n for n in _HARMONICS if n <= max_harmonics] or [int(max_harmonics)]
    guess = np.zeros(3)
    guess[:] = [math.pi / 2 - y0, -yc, -ys]  # q1 = pi/2 - y_ref: link 2 upright
    coeffs, ok = _solve_adaptive(p, a, y0, ys, yc, guess, sizes, tol_abs, b2)
    reached = 1.0
    if not ok:  # continuation in the amplitude from the upright equilibrium (lambda = 0)
        coeffs = np.array([math.pi / 2 - y0])
        lam, step = 0.0, 0.25
        while lam < 1.0 and step >= 1.0 / 256:
            nxt = min(1.0, lam + step)
            usable = [s for s in sizes if 2 * s + 1 >= coeffs.size] or sizes[-1:]
            c_try, ok_try = _solve_adaptive(p, a, y0, nxt * ys, nxt * yc, coeffs, usable,
                                            tol_abs, b2)
            if ok_try:
                lam, coeffs = nxt, c_try
                step *= 1.5
            else:
                step *= 0.5
        ok, reached = lam >= 1.0, lam
    if not ok:
        amp = math.hypot(ys, yc)
        where = ("" if reached >= 1.0 else
                 f" (continuation from the upright equilibrium stalled at {reached:.0%} of the "
                 "amplitude)")
        raise PendubotError(
            f"no periodic solution of the zero dynamics found for the reference of amplitude "
            f"{amp:.3g} rad and period {2 * math.pi / a:.3g} s{where}: no exact steady state "
            "with q2 = y_ref exists nearby; use a smaller amplitude or a longer period")
    # drop negligible trailing harmonics
    n = (coeffs.size - 1) // 2
    mag = np.maximum(np.abs(coeffs[1:n + 1]), np.abs(coeffs[n + 1:]))
    keep = max(int(np.max(np.nonzero(mag > 1e-3 * tol)[0], initial=-1)) + 1, 1)
    coeffs = _pad(coeffs, keep)
    check = 2.0 * math.pi * (np.arange(8 * keep + 16) + 0.25) / (8 * keep + 16)
    res = float(np.max(np.abs(_zero_dynamics_residual(p, a, y0, ys, yc, coeffs, check, b2))))
    coeffs.setflags(write=False)
    return ZeroDynamicsOrbit(params=pr, omega=a, psi0=psi0, y0=y0, ys=ys, yc=yc, coeffs=coeffs,
                             residual=res, friction=friction)
