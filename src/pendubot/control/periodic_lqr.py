r"""Periodic LQR along the orbit of the zero dynamics: the linearisation along the orbit, the
periodic Riccati equation ``-dP/dt = A'P + PA - P B R^-1 B' P + Qw``, the gain
``K(psi) = R^-1 B' P`` as a Fourier series, and the Floquet test of ``A - B K`` (design notes:
``docs/design/control.md``, exact output regulator).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.integrate

from ..errors import PendubotError
from ..model import Pendubot
from .orbit import ZeroDynamicsOrbit, _fourier_fit, _pad, _series

__all__ = [
    "periodic_lqr",
    "gain_at",
    "floquet_multipliers",
    "TIME_LIMIT",
    "MAX_RHS_EVALS",
    "MAX_CTRB_COND",
]

_K_SAMPLES = 128  # first number of samples of K(psi) per period for its FFT
#: Time bound of each ODE sweep of the design (Riccati, monodromy) [s] and of its right-hand
#: side evaluations: beyond them the design gives up with a PendubotError.
TIME_LIMIT = 60.0
#: Most right-hand-side evaluations of each ODE sweep of the design (:data:`TIME_LIMIT`).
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


def _linearisation_along(plant: Pendubot, orbit: ZeroDynamicsOrbit, psi: float):
    """``(A(psi), B(psi))``: the Jacobians of the plant (with the orbit's viscous friction) at
    the orbit's state and torque."""
    x = orbit.state(np.array(psi))
    u = float(orbit.feedforward(np.array(psi)))
    return plant.jacobians(x, u, orbit.friction)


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


def periodic_lqr(plant: Pendubot, orbit: ZeroDynamicsOrbit, Qw: np.ndarray,
                 R: float) -> tuple[np.ndarray, np.ndarray]:
    """Periodic stabilising solution of the Riccati equation along the orbit, and its gain.

    ``P`` is integrated backwards (LSODA) from the frozen ARE solution at ``psi = 0`` until it
    repeats over a period; ``K(psi) = R^-1 B' P`` is sampled over a period and stored as a
    Fourier series.

    Parameters
    ----------
    plant : Pendubot
        Design model.
    orbit : ZeroDynamicsOrbit
        The steady state to linearise along.
    Qw : ndarray, shape (4, 4)
        State-error weight (symmetric, positive semi-definite).
    R : float
        Torque weight, > 0.

    Returns
    -------
    K_coeffs : ndarray, shape (4, 2 NK + 1)
        ``[K0, Ka_1..Ka_NK, Kb_1..Kb_NK]`` of each entry of ``K(psi)``.
    P0 : ndarray, shape (4, 4)
        ``P`` at ``psi = 0``.

    Raises
    ------
    PendubotError
        A nearly uncontrollable linearisation (:data:`MAX_CTRB_COND`), a sweep past
        :data:`TIME_LIMIT` or :data:`MAX_RHS_EVALS`, or no periodic Riccati solution.
    """
    import control as ct  # python-control on first use: `import pendubot.control` stays light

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


def gain_at(K_coeffs: np.ndarray, psi) -> np.ndarray:
    """``K(psi)`` from its Fourier coefficients.

    Parameters
    ----------
    K_coeffs : ndarray, shape (4, 2 NK + 1)
        As returned by :func:`periodic_lqr`.
    psi : float or ndarray
        Phases [rad].

    Returns
    -------
    ndarray, shape ``psi.shape + (4,)``
    """
    psi = np.asarray(psi, dtype=float)
    return np.stack([_series(K_coeffs[j], 1.0, psi, 0) for j in range(4)], axis=-1)


def floquet_multipliers(plant: Pendubot, orbit: ZeroDynamicsOrbit,
                        K_coeffs: np.ndarray) -> np.ndarray:
    """Floquet multipliers of ``d(dx)/dt = (A - B K)(psi) dx`` over one period.

    The eigenvalues of the monodromy matrix, integrated (LSODA) with the Jacobians of the
    plant along the orbit themselves (not their Fourier fit).

    Parameters
    ----------
    plant : Pendubot
        Design model.
    orbit : ZeroDynamicsOrbit
        The steady state.
    K_coeffs : ndarray, shape (4, 2 NK + 1)
        Gain series (:func:`periodic_lqr`).

    Returns
    -------
    ndarray, shape (4,), complex
        All of modulus < 1 when the closed loop is exponentially stable.

    Raises
    ------
    PendubotError
        The monodromy could not be integrated within the bounds.
    """
    a = orbit.omega

    def rhs(s, X):
        psi = a * s
        A, B = _linearisation_along(plant, orbit, psi)
        K = gain_at(K_coeffs, np.array(psi))[None, :]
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
