r"""Exact nonlinear output regulator: the periodic orbit of the zero dynamics, tracked by a
periodic LQR (beyond the paper).

**Steady state.**  Exact tracking ``q2(t) = y_ref(t)`` leaves ``q1`` to the second row of
eq. (1), which carries no input (the zero dynamics of the output ``q2``)::

    D12(y) ddq1 + D22 ddy + C2(y, dq1, dy) + G2(q1, y) = 0,      y = y_ref(t)          (Z)

For a sinusoidal reference the wanted steady state is a *periodic* solution ``q1*(t)`` of (Z)
with the period of the reference.  The upright equilibrium of (Z) is a saddle (its
linearisation has the eigenvalues ``+-sqrt(m2 lc2 g / D12)``, the transmission zeros of
:mod:`pendubot.analysis.internal`), so the orbit cannot be found by forward simulation; it is a
periodic boundary-value problem, solved here by **Fourier collocation**: ``q1*`` is written in
the reference phase ``psi`` (``y_ref = y0 + ys sin psi + yc cos psi``, ``dpsi/dt = a``) as::

    q1*(psi) = c0 + sum_{k=1..N} (a_k cos k psi + b_k sin k psi)

and ``scipy.optimize.least_squares`` makes the residual of (Z) vanish on ``3 N`` equispaced
phases (oversampled, so aliasing cannot hide a residual).  Periodicity holds by construction,
no shooting through the unstable zero dynamics is needed, and the coefficients decay
geometrically (the orbit is analytic), so ``N`` is chosen adaptively (16, 32, 64) until (Z)
holds to ``tol`` on an independent grid of phases between the collocation points.  The first
guess is ``q1 = pi/2 - y_ref`` (link 2 upright); if Newton fails from there, the amplitude is
continued from 0 (the upright equilibrium) in adaptive steps.  No converged orbit means no
exact steady state: :class:`~pendubot.errors.PendubotError` with the reason.

**Feed-forward.**  Along the orbit the shoulder torque is the first row of eq. (1),
``u* = D11 ddq1* + D12 ddy + C1 + G1`` (:func:`pendubot.model.kernels.inverse_dynamics`), evaluated in the law
from the orbit, not stored.

**Stabilisation: periodic LQR** (design choice, the literature leaves it open).  The error
``dx = x - x*(psi)`` obeys the periodic linearisation ``d(dx)/dt = A(psi) dx + B(psi) du``
(:meth:`pendubot.model.Pendubot.jacobians` along the orbit).  We use the periodic stabilising
solution ``P(psi)`` of the Riccati equation ``-dP/dt = A'P + PA - P B R^-1 B' P + Qw``,
``K(psi) = R^-1 B' P`` and ``u = u*(psi) - K(psi) (x - x*(psi))``.  Why not the TS-style blended
static gains: the linearisation along the orbit is not that of the static points
``q1 + q2 = pi/2`` (the orbit moves at up to 2 rad/s and its torque is not ``G1``), so frozen
gains carry no stability guarantee; the periodic Riccati solution does, and the guarantee is
*checked*: the design computes the Floquet multipliers of the closed-loop linearisation (the
monodromy of ``A - B K`` over one period) and refuses a design with one outside the unit
circle.  ``P`` is obtained by integrating the Riccati equation backwards (LSODA: it is stiff)
from the frozen ARE solution until it repeats over a period, with ``A(psi)``, ``B(psi)``
taken from a resolved Fourier fit of the Jacobians along the orbit (fast; the Floquet check
uses the Jacobians themselves); ``K`` is stored as a Fourier
series in ``psi`` (``NK`` harmonics, from an FFT of 128 samples, or more until ``NK`` is
below a quarter of the samples, truncated where the coefficients fall below ``1e-6`` of the
largest gain: the Riccati solution is only accurate to about ``1e-8`` relative).

Default weights ``Qw = diag(100, 1000, 1, 10)``, ``R = 1`` (design choice): the output
``q2`` weighted most, ``q1`` enough to hold it on the orbit, the speeds lightly.  On the paper
scenario they give closed-loop Floquet multipliers of about ``1e-11`` per period, gains up to
about 330 N m/rad, and with the plant's masses 10 % off the model a mean ``|q2 - y_ref|`` of
about 3e-3 rad; ten times larger weights (or ``R = 0.1``) cut that to 9e-4 rad but triple the
peak torque, and much larger ones make the Euler loop at ``dt = 1e-4`` s unstable.

**Start.**  The default initial state (upright, at rest) is off the orbit in velocity
(``dq1*(0) = -1.2``, ``dq2*(0) = k a = 1.26`` rad/s for the paper's reference), so a run
starts with a transient (peak torque about 20 N m with the default weights);
``design.steady_state(0.0)[0]`` is the state on the orbit at ``t = 0``.

**Law without t.**  The harmonics ``cos k psi``, ``sin k psi`` follow from the exosystem state
alone: ``sin psi = w_s / r``, ``cos psi = w_c / r`` (``r = |(w_s, w_c)|``), then the Chebyshev
recurrence ``c_{k+1} = 2 c_1 c_k - c_{k-1}``, ``s_{k+1} = 2 c_1 s_k - s_{k-1}``; ``q2*``,
``dq2*``, ``ddq2*`` are ``Q w``, ``Q S w``, ``Q S^2 w``.

**Supported exosystems**: a single-frequency sinusoid, i.e. ``S`` has exactly one rotation
pair ``S[s, c] = a > 0``, ``S[c, s] = -a`` and zeros elsewhere (the other states are constant
modes, e.g. the paper's ``w1``), with ``(w0_s, w0_c) != 0``.  The corrected paper exosystem
(correction 1, ``Exosystem.sine``) is of this kind (``s = 1``, ``c = 2``).  Any other ``S``
is refused.

Law parameter array ``theta`` (flat float64)::

    [0:8]   design-model parameters            [8]  nw     [9] s   [10] c   (mode indices)
    [11]    a [rad/s]    [12] Nq (harmonics of q1*)    [13] NK (harmonics of K), equal:
            both series are zero-padded to the larger count (a branch-free loop, 40 % faster)
    [14 : 14+nw] Q    [14+nw : 14+2nw] Q S    [14+2nw : 14+3nw] Q S^2
    then q1* coefficients (2 Nq + 1): c0, a_1..a_Nq, b_1..b_Nq                 [rad]
    then for j = 0..3 the gain K_j (2 NK + 1): K0, Ka_1..Ka_NK, Kb_1..Kb_NK    [N m / state unit]
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import scipy.integrate
import scipy.optimize
import control as ct

from .._jit import kernel
from ..errors import PendubotError, array, require_positive
from ..model import Pendubot, PendubotParams
from ..model.kernels import inverse_dynamics, mass_matrix_terms
from ..reference import Exosystem
from ._inputs import checked_options, design_inputs, finite_law
from .base import ControllerDesign

__all__ = [
    "ExactRegulator",
    "ZeroDynamicsOrbit",
    "find_periodic_orbit",
    "orbit_series",
    "exact_law",
    "oscillator_modes",
    "DEFAULT_LQR_Q",
    "DEFAULT_LQR_R",
]

#: Default periodic-LQR weights (state ``[q1, q2, dq1, dq2]`` error, torque).
DEFAULT_LQR_Q = (100.0, 1000.0, 1.0, 10.0)
DEFAULT_LQR_R = 1.0

_HARMONICS = (16, 32, 64)  # adaptive Fourier sizes of the orbit
_K_SAMPLES = 128  # first number of samples of K(psi) per period for its FFT
#: Time bound of each ODE sweep of the design (Riccati, monodromy) [s] and of its right-hand
#: side evaluations: beyond them the design gives up with a PendubotError.
TIME_LIMIT = 60.0
MAX_RHS_EVALS = 400_000
#: Largest condition number of the controllability matrix [B, AB, A^2 B, A^3 B] of the
#: linearisation along the orbit (scaled to unit columns): beyond it the periodic Riccati
#: equation is too ill-conditioned to solve (Table 1 gives 46; m2 = 1e-3 kg 1.7e5; m2 = 1e-8 kg
#: with Table 1's I2 gives 1.4e11 and a Riccati sweep that ran for minutes).
MAX_CTRB_COND = 1e7


class _GiveUp(Exception):
    """An ODE sweep of the design ran past its bound or left the finite numbers."""


def _bounded(rhs, what: str):
    """``rhs`` that raises :class:`_GiveUp` after :data:`TIME_LIMIT` seconds or
    :data:`MAX_RHS_EVALS` calls, or on a non-finite value."""
    start = time.monotonic()
    calls = [0]

    def wrapped(s, y):
        calls[0] += 1
        if calls[0] > MAX_RHS_EVALS or time.monotonic() - start > TIME_LIMIT:
            raise _GiveUp(f"{what}: gave up after {time.monotonic() - start:.0f} s and "
                          f"{calls[0] - 1} evaluations (limits {TIME_LIMIT:g} s, "
                          f"{MAX_RHS_EVALS}); the plant's linearisation is too stiff or "
                          "ill-conditioned")
        with np.errstate(all="ignore"):
            out = rhs(s, y)
        if not np.all(np.isfinite(out)):
            raise _GiveUp(f"{what}: the solution left the finite numbers (it diverges)")
        return out

    return wrapped


def _controllability_condition(A: np.ndarray, B: np.ndarray) -> float:
    """Condition number of ``[B, AB, A^2 B, A^3 B]`` with each column scaled to unit norm."""
    cols = [B.ravel()]
    for _ in range(A.shape[0] - 1):
        cols.append(A @ cols[-1])
    M = np.stack(cols, axis=1)
    norms = np.linalg.norm(M, axis=0)
    if not np.all(np.isfinite(M)) or np.any(norms == 0):
        return math.inf
    return float(np.linalg.cond(M / norms))
_HDR = 14  # start of Q in theta


# --- equations --------------------------------------------------------------------------------
@kernel
def _inverse_dynamics_rows(p, q1, q2, dq1, dq2, ddq1, ddq2, out):
    """:func:`inverse_dynamics` over arrays of shape (n,); writes ``out`` of shape (n, 2)."""
    for i in range(q1.shape[0]):
        t1, t2 = inverse_dynamics(p, q1[i], q2[i], dq1[i], dq2[i], ddq1[i], ddq2[i])
        out[i, 0] = t1
        out[i, 1] = t2


@kernel
def orbit_series(theta, base, n, s1, c1, a):
    """A Fourier series in the phase ``psi`` and its first two time derivatives.

    ``f(psi) = c0 + sum_{k=1..n} (a_k cos k psi + b_k sin k psi)`` with the coefficients
    ``[c0, a_1..a_n, b_1..b_n]`` at ``theta[base:]`` (the layout of
    :class:`ZeroDynamicsOrbit` and of the periodic gains), ``s1 = sin psi``, ``c1 = cos psi``
    and ``dpsi/dt = a``; the harmonics follow from ``c1, s1`` by the Chebyshev recurrence
    ``c_{k+1} = 2 c1 c_k - c_{k-1}`` (the same for ``s``), so no trigonometric call is needed.

    Returns
    -------
    f, df/dt, d2f/dt2 : float
    """
    f = theta[base]
    df = 0.0
    ddf = 0.0
    c_prev, s_prev = 1.0, 0.0  # cos 0, sin 0
    ck, sn = c1, s1  # cos psi, sin psi
    for k in range(1, n + 1):
        ak = theta[base + k]
        bk = theta[base + n + k]
        v = ak * ck + bk * sn
        f += v
        df += k * (bk * ck - ak * sn)
        ddf -= k * k * v
        c_next = 2.0 * c1 * ck - c_prev
        s_next = 2.0 * c1 * sn - s_prev
        c_prev, s_prev = ck, sn
        ck, sn = c_next, s_next
    return f, a * df, a * a * ddf


@kernel
def exact_law(theta, t, x, trig, w, z, h):
    """``u = u*(psi) - K(psi) (x - x*(psi))`` on the ``theta`` layout of this module.

    ``x*`` is the periodic orbit of the zero dynamics (Z) (second row of eq. (1)) and ``u*``
    the first row of eq. (1) along it (:func:`pendubot.model.kernels.inverse_dynamics`); ``K`` the periodic LQR gain.

    Parameters
    ----------
    theta : ndarray, shape (ntheta,)
        Law parameters (module docstring).
    t : float
        Time [s]; unused: the phase ``psi`` comes from the exosystem state.
    x : ndarray, shape (4,)
        Measured state ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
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
    nw = int(theta[8])
    i_s = int(theta[9])
    i_c = int(theta[10])
    a = theta[11]
    nq = int(theta[12])
    nk = int(theta[13])
    r = math.hypot(w[i_s], w[i_c])
    s1 = w[i_s] / r
    c1 = w[i_c] / r
    q2s = 0.0
    dq2s = 0.0
    ddq2s = 0.0
    for j in range(nw):
        q2s += theta[_HDR + j] * w[j]
        dq2s += theta[_HDR + nw + j] * w[j]
        ddq2s += theta[_HDR + 2 * nw + j] * w[j]
    bq = _HDR + 3 * nw
    bk = bq + 2 * nq + 1
    sk = 2 * nk + 1
    q1s, dq1s, ddq1s = orbit_series(theta, bq, nq, s1, c1, a)
    k0 = orbit_series(theta, bk, nk, s1, c1, a)[0]
    k1 = orbit_series(theta, bk + sk, nk, s1, c1, a)[0]
    k2 = orbit_series(theta, bk + 2 * sk, nk, s1, c1, a)[0]
    k3 = orbit_series(theta, bk + 3 * sk, nk, s1, c1, a)[0]
    u_ff, _ = inverse_dynamics(theta, q1s, q2s, dq1s, dq2s, ddq1s, ddq2s)
    return u_ff - (k0 * (x[0] - q1s) + k1 * (x[1] - q2s) + k2 * (x[2] - dq1s)
                   + k3 * (x[3] - dq2s))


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
    """

    params: PendubotParams
    omega: float
    psi0: float
    y0: float
    ys: float
    yc: float
    coeffs: np.ndarray
    residual: float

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

        ``tau1`` is the feed-forward ``u*``; ``tau2`` is the residual of (Z) (zero on the orbit).
        """
        psi = np.asarray(psi, dtype=float)
        flat = psi.ravel()
        y, dy, ddy = self.reference(flat)
        out = np.empty((flat.size, 2))
        _inverse_dynamics_rows(self.params.as_array(), self.q1(flat), y, self.q1(flat, 1), dy,
                               self.q1(flat, 2), ddy, out)
        return out.reshape(psi.shape + (2,))

    def feedforward(self, psi) -> np.ndarray:
        """Feed-forward shoulder torque ``u*(psi)`` (first row of eq. (1)) [N m]."""
        return self.torques(psi)[..., 0]


def _basis(psi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(k, cos k psi, sin k psi)``, ``k = 1..n``; matrices of shape ``psi.shape + (n,)``."""
    k = np.arange(1, n + 1)
    kp = np.multiply.outer(psi, k)
    return k, np.cos(kp), np.sin(kp)


def _series_basis(coeffs: np.ndarray, a: float, basis, order: int) -> np.ndarray:
    """``d^order/dt^order`` of ``c0 + sum a_k cos k psi + b_k sin k psi``, ``dpsi/dt = a``."""
    k, cos, sin = basis
    n = k.size
    ak, bk = coeffs[1:n + 1], coeffs[n + 1:]
    if order == 0:
        return coeffs[0] + cos @ ak + sin @ bk
    if order == 1:
        return a * (cos @ (k * bk) - sin @ (k * ak))
    if order == 2:
        return -a * a * (cos @ (k * k * ak) + sin @ (k * k * bk))
    raise ValueError("order must be 0, 1 or 2")


def _series(coeffs: np.ndarray, a: float, psi: np.ndarray, order: int) -> np.ndarray:
    """:func:`_series_basis` at phases ``psi`` (any shape)."""
    return _series_basis(coeffs, a, _basis(psi, (coeffs.size - 1) // 2), order)


def _zero_dynamics_residual(p, a, y0, ys, yc, coeffs, psi) -> np.ndarray:
    """``tau2`` of (Z) along ``q1 = sum coeffs``, ``q2 = y_ref`` at phases ``psi`` (n,) [N m]."""
    basis = _basis(psi, (coeffs.size - 1) // 2)
    y = y0 + ys * np.sin(psi) + yc * np.cos(psi)
    dy = a * (ys * np.cos(psi) - yc * np.sin(psi))
    out = np.empty((psi.size, 2))
    _inverse_dynamics_rows(p, _series_basis(coeffs, a, basis, 0), y,
                           _series_basis(coeffs, a, basis, 1), dy,
                           _series_basis(coeffs, a, basis, 2), -a * a * (y - y0), out)
    return out[:, 1]


def _solve_collocation(p, a, y0, ys, yc, guess, n, tol_abs):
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
        return out[:, 1].copy()  # a fresh array: least_squares keeps earlier residuals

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
    res = float(np.max(np.abs(_zero_dynamics_residual(p, a, y0, ys, yc, sol.x, check))))
    return sol.x, res <= 10.0 * tol_abs


def _solve_adaptive(p, a, y0, ys, yc, guess, sizes, tol_abs):
    """:func:`_solve_collocation` from ``guess`` with the Fourier sizes ``sizes`` in turn until
    one succeeds; returns ``(coeffs, ok)``."""
    coeffs = guess
    for n in sizes:
        coeffs, ok = _solve_collocation(p, a, y0, ys, yc, guess, n, tol_abs)
        if ok:
            return coeffs, True
    return coeffs, False


def _pad(c: np.ndarray, n: int) -> np.ndarray:
    """Fourier coefficients ``[c0, a, b]`` re-sized to ``n`` harmonics (zero-padded/truncated)."""
    m = (c.size - 1) // 2
    out = np.zeros(2 * n + 1)
    out[0] = c[0]
    k = min(m, n)
    out[1:k + 1] = c[1:k + 1]
    out[n + 1:n + 1 + k] = c[m + 1:m + 1 + k]
    return out


def find_periodic_orbit(plant: Pendubot, reference: Exosystem, *, tol: float = 1e-9,
                        max_harmonics: int = _HARMONICS[-1]) -> ZeroDynamicsOrbit:
    """Periodic solution of the zero dynamics (Z) for a sinusoidal reference (module docstring).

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
    coeffs, ok = _solve_adaptive(p, a, y0, ys, yc, guess, sizes, tol_abs)
    reached = 1.0
    if not ok:  # continuation in the amplitude from the upright equilibrium (lambda = 0)
        coeffs = np.array([math.pi / 2 - y0])
        lam, step = 0.0, 0.25
        while lam < 1.0 and step >= 1.0 / 256:
            nxt = min(1.0, lam + step)
            usable = [s for s in sizes if 2 * s + 1 >= coeffs.size] or sizes[-1:]
            c_try, ok_try = _solve_adaptive(p, a, y0, nxt * ys, nxt * yc, coeffs, usable,
                                            tol_abs)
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
    res = float(np.max(np.abs(_zero_dynamics_residual(p, a, y0, ys, yc, coeffs, check))))
    coeffs.setflags(write=False)
    return ZeroDynamicsOrbit(params=pr, omega=a, psi0=psi0, y0=y0, ys=ys, yc=yc, coeffs=coeffs,
                             residual=res)


# --- periodic LQR along the orbit ---------------------------------------------------------------
def _linearisation_along(plant: Pendubot, orbit: ZeroDynamicsOrbit, psi: float):
    x = orbit.state(np.array(psi))
    u = float(orbit.feedforward(np.array(psi)))
    return plant.jacobians(x, u)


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


def _linearisation_series(plant: Pendubot, orbit: ZeroDynamicsOrbit):
    """``psi -> (A(psi), B(psi))`` as Fourier series fitted to samples over one period.

    The Riccati integration calls the linearisation thousands of times; a resolved Fourier
    series (coefficients below ``1e-12`` of the largest entry beyond ``m / 4`` harmonics of
    ``m`` samples, ``m`` doubled up to 2048 until so) evaluates it in a few microseconds.
    """
    m = 256
    while True:
        psi = 2.0 * math.pi * np.arange(m) / m
        AB = np.empty((m, 20))
        for i, ps in enumerate(psi):
            A, B = _linearisation_along(plant, orbit, ps)
            AB[i, :16] = A.ravel()
            AB[i, 16:] = B.ravel()
        f = np.fft.rfft(AB, axis=0) / m
        scale = max(float(np.max(np.abs(AB))), 1e-300)
        tail = np.max(np.abs(f[m // 4:]))
        if tail <= 1e-12 * scale or m >= 2048:
            break
        m *= 2
    n = m // 4
    c0 = f[0].real
    ca = 2.0 * f[1:n + 1].real
    cb = -2.0 * f[1:n + 1].imag
    k = np.arange(1, n + 1)

    def evaluate(ps: float):
        v = c0 + np.cos(k * ps) @ ca + np.sin(k * ps) @ cb
        return v[:16].reshape(4, 4), v[16:].reshape(4, 1)

    return evaluate


def _periodic_lqr(plant, orbit, Qw, R):
    """Periodic Riccati solution along the orbit: ``(K coefficients (4, 2 NK + 1), P(0))``."""
    a = orbit.omega
    T = 2.0 * math.pi / a
    Rinv = 1.0 / R
    lin = _linearisation_series(plant, orbit)

    def rhs(s, pv):
        A, B = lin(a * s)
        P = pv.reshape(4, 4)
        P = 0.5 * (P + P.T)  # the flow of an antisymmetric error is unstable backwards
        PB = P @ B
        return -(A.T @ P + P @ A - Rinv * (PB @ PB.T) + Qw).ravel()

    worst = max(_controllability_condition(*_linearisation_along(plant, orbit, ps))
                for ps in np.linspace(0.0, 2 * math.pi, 16, endpoint=False))
    if not worst <= MAX_CTRB_COND:
        raise PendubotError(
            f"periodic LQR: the linearisation along the orbit is nearly uncontrollable "
            f"(controllability condition number {worst:.3g} > {MAX_CTRB_COND:g}; a link "
            "far lighter or heavier than the other?): the design is refused rather than "
            "left to run for minutes")
    A0, B0 = _linearisation_along(plant, orbit, 0.0)
    try:
        _, P_end, _ = ct.lqr(A0, B0, Qw, np.array([[R]]))
    except Exception:  # frozen point not stabilisable: start the Riccati sweep from zero
        P_end = np.zeros((4, 4))
    P_end = np.asarray(P_end, dtype=float)
    for _ in range(6):
        try:
            sol = scipy.integrate.solve_ivp(_bounded(rhs, "periodic LQR"), (2 * T, 0.0),
                                            P_end.ravel(), method="LSODA", rtol=1e-8,
                                            atol=1e-10, dense_output=True)
        except _GiveUp as exc:
            raise PendubotError(str(exc)) from None
        if not sol.success or not np.all(np.isfinite(sol.y)):
            raise PendubotError("periodic LQR: the Riccati equation along the orbit could not "
                                "be integrated")
        P0 = sol.y[:, -1].reshape(4, 4)
        PT = sol.sol(T).reshape(4, 4)
        if np.max(np.abs(P0 - PT)) <= 1e-6 * np.max(np.abs(P0)):
            break
        P_end = P0
    else:
        raise PendubotError("periodic LQR: the Riccati solution did not become periodic "
                            "(the orbit's linearisation may not be stabilisable)")
    m = _K_SAMPLES
    while True:  # sample K(psi) until its Fourier series is resolved (nk < m / 4)
        s_grid = np.arange(m) * T / m
        Ks = np.empty((m, 4))
        for i, s in enumerate(s_grid):
            _, B = _linearisation_along(plant, orbit, a * s)
            Ks[i] = Rinv * (B.T @ sol.sol(s).reshape(4, 4)).ravel()
        fits = [_fourier_fit(Ks[:, j]) for j in range(4)]
        nk = max((f.size - 1) // 2 for f in fits)
        if nk < m // 4 or m >= 8 * _K_SAMPLES:
            break
        m *= 2
    return np.array([_pad(f, nk) for f in fits]), P0


def _gain_at(K_coeffs: np.ndarray, psi) -> np.ndarray:
    """``K(psi)`` from its Fourier coefficients (4, 2 NK + 1); shape ``psi.shape + (4,)``."""
    psi = np.asarray(psi, dtype=float)
    return np.stack([_series(K_coeffs[j], 1.0, psi, 0) for j in range(4)], axis=-1)


def _floquet(plant, orbit, K_coeffs) -> np.ndarray:
    """Floquet multipliers of ``d(dx)/dt = (A - B K)(psi) dx`` over one period, shape (4,)."""
    a = orbit.omega

    def rhs(s, X):
        psi = a * s
        A, B = _linearisation_along(plant, orbit, psi)
        K = _gain_at(K_coeffs, np.array(psi))[None, :]
        return ((A - B @ K) @ X.reshape(4, 4)).ravel()

    try:
        sol = scipy.integrate.solve_ivp(_bounded(rhs, "periodic LQR, closed-loop monodromy"),
                                        (0.0, 2 * math.pi / a), np.eye(4).ravel(),
                                        method="LSODA", rtol=1e-9, atol=1e-14)
    except _GiveUp as exc:
        raise PendubotError(str(exc)) from None
    if not sol.success:
        raise PendubotError("periodic LQR: the closed-loop monodromy could not be integrated")
    return np.linalg.eigvals(sol.y[:, -1].reshape(4, 4))


# --- the design ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ExactRegulator(ControllerDesign):
    """Exact nonlinear output regulator (see the module docstring).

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
    floquet : ndarray, shape (4,)
        Closed-loop Floquet multipliers (all of modulus < 1).
    """

    LAW: ClassVar[Any] = exact_law
    NAME: ClassVar[str] = "exact"

    params: PendubotParams
    reference: Exosystem
    orbit: ZeroDynamicsOrbit
    K_coeffs: np.ndarray
    lqr_Q: np.ndarray
    lqr_R: float
    floquet: np.ndarray
    _theta: np.ndarray = field(default=None, repr=False)

    @classmethod
    @checked_options
    def paper(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
              Q=DEFAULT_LQR_Q, R: float = DEFAULT_LQR_R, tol: float = 1e-9) -> "ExactRegulator":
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
        orbit = find_periodic_orbit(plant, reference, tol=tol)
        K_coeffs, _ = _periodic_lqr(plant, orbit, Qw, R)
        mult = _floquet(plant, orbit, K_coeffs)
        if not np.all(np.abs(mult) < 1.0):
            raise PendubotError(
                f"periodic LQR does not stabilise the orbit: a closed-loop Floquet multiplier "
                f"has modulus {np.max(np.abs(mult)):.3g} >= 1; try other weights Q, R")
        K_coeffs.setflags(write=False)
        Qw.setflags(write=False)
        return cls(params=plant.params, reference=reference, orbit=orbit, K_coeffs=K_coeffs,
                   lqr_Q=Qw, lqr_R=R, floquet=mult)

    def __post_init__(self) -> None:
        i_s, i_c, a = oscillator_modes(self.reference)
        S, Q = self.reference.S, self.reference.Q
        n = max((self.K_coeffs.shape[1] - 1) // 2, self.orbit.harmonics)
        Kc = np.array([_pad(c, n) for c in self.K_coeffs])
        theta = np.concatenate([
            self.params.as_array(),
            [self.reference.nw, i_s, i_c, a, n, n],
            Q, Q @ S, Q @ S @ S, _pad(self.orbit.coeffs, n), Kc.ravel()])
        finite_law("exact regulator", theta)
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    # -- simulator protocol ---------------------------------------------------------------
    def law_params(self) -> np.ndarray:
        """Flat ``theta`` of the compiled law (layout in the module docstring)."""
        return self._theta

    # -- inspection -------------------------------------------------------------------------
    def steady_state(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``(x*(t), u*(t))``: shapes ``t.shape + (4,)`` and ``t.shape`` [rad, rad/s; N m]."""
        psi = self.orbit.phase(t)
        return self.orbit.state(psi), self.orbit.feedforward(psi)

    def gain(self, t) -> np.ndarray:
        """Periodic LQR gain ``K(t)``, shape ``t.shape + (4,)``."""
        return _gain_at(self.K_coeffs, self.orbit.phase(t))

    def describe(self) -> str:
        """Human-readable listing (used by ``pendubot design``)."""
        o = self.orbit
        psi = np.linspace(0.0, 2 * math.pi, 721)
        q1 = o.q1(psi)
        u = o.feedforward(psi)
        K = _gain_at(self.K_coeffs, psi)
        lines = [
            "Exact nonlinear output regulator: periodic orbit of the zero dynamics + periodic LQR",
            f"  reference: y_ref = {o.y0:.4g} + {o.ys:.4g} sin(psi) + {o.yc:.4g} cos(psi), "
            f"psi = {o.psi0:.4g} + {o.omega:.4g} t (period {o.period:.4g} s)",
            f"  orbit q1*(psi): {o.harmonics} harmonics, q1* in [{q1.min():.4f}, {q1.max():.4f}] "
            f"rad, zero-dynamics residual {o.residual:.2e} N m",
            f"  feed-forward u* (eq. (1), row 1) in [{u.min():.4f}, {u.max():.4f}] N m",
            "  periodic LQR: Q = diag(" + ", ".join(f"{v:g}" for v in np.diag(self.lqr_Q))
            + f"), R = {self.lqr_R:g}; {(self.K_coeffs.shape[1] - 1) // 2} harmonics of K",
        ]
        for j, name in enumerate(("q1", "q2", "dq1", "dq2")):
            lines.append(f"    K_{name}(psi) in [{K[:, j].min():.4g}, {K[:, j].max():.4g}]")
        lines.append("  closed-loop Floquet multipliers |mu| = "
                     + np.array2string(np.sort(np.abs(self.floquet))[::-1], precision=3))
        lines.append("  law: u = u*(psi) - K(psi) (x - x*(psi)), psi from the exosystem state")
        return "\n".join(lines)
