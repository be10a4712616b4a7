r"""Periodic LQR along the orbit of the zero dynamics: the linearisation along the orbit, the
periodic Riccati equation ``-dP/dt = A'P + PA - P B R^-1 B' P + Qw``, the gain
``K(psi) = R^-1 B' P`` as a Fourier series, and the Floquet test of ``A - B K`` (design notes:
``docs/design/control.md``, exact output regulator); optionally on the linearisation augmented
with an internal model of the tracking error (:class:`InternalModel`).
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
    "InternalModel",
    "periodic_lqr",
    "gain_at",
    "floquet_multipliers",
    "TIME_LIMIT",
    "MAX_RHS_EVALS",
    "MAX_CTRB_COND",
    "PERIODIC_TOL",
    "PERIODIC_FLOOR",
]

_K_SAMPLES = 128  # first number of samples of K(psi) per period for its FFT
#: Most backward sweeps (two periods each) of the Riccati equation until its solution repeats
#: over a period: the sweeps converge as the square of the closed loop's slowest Floquet
#: multiplier per period, which a slow internal model brings near 1.
_SWEEPS = 30
#: Periodicity of the Riccati solution, ``max |P(0) - P(T)| / max |P(0)|``, that ends the
#: sweeps.
PERIODIC_TOL = 1e-6
#: The larger periodicity accepted once a sweep no longer halves it: the integrator's own
#: error (``rtol = 1e-8`` over tens of thousands of steps) when ``P`` is large, as near a loss
#: of controllability, where the mismatch wanders between sweeps instead of contracting (an
#: elbow friction of 0.05 N m s/rad with ``R = 1``: 4e-6 to 2e-5 for 30 sweeps).  The closed
#: loop's Floquet test checks the gains either way.
PERIODIC_FLOOR = 1e-4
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


class InternalModel:
    r"""An internal model of the tracking error ``e = q2 - y_ref``: ``dz/dt = S_z z + E_z e``.

    The integral of ``e`` and an undamped oscillator at the reference's frequency ``omega``,
    ``z = (int e, eta_1, eta_2)``::

        dz_0/dt = e,    deta_1/dt = eta_2,    deta_2/dt = -omega^2 eta_1 + e

    By the internal model principle (B. A. Francis and W. M. Wonham, "The internal model
    principle of control theory", *Automatica* 12 (1976) 457-465; E. J. Davison, "The robust
    control of a servomechanism problem for linear time-invariant multivariable systems",
    *IEEE Trans. Autom. Control* 21 (1976) 25-34), a stabilising feedback of ``(x, z)`` drives
    the error's constant part and its component at ``omega`` to zero for any plant perturbation
    that keeps the loop stable, where the feed-forward alone leaves them.  The periodic LQR
    then works on the augmented linearisation ``(dx, z)``::

        A_a = [[A(psi), 0], [E_z C, S_z]],   B_a = [[B(psi)], [0]],   C = [0 1 0 0]

    Parameters
    ----------
    omega : float
        Reference frequency [rad/s].
    """

    #: Number of internal-model states.
    NZ = 3

    def __init__(self, omega: float) -> None:
        self.omega = float(omega)
        self.S = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -self.omega ** 2, 0.0]])
        self.E = np.array([[1.0], [0.0], [1.0]])

    def augment(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A_a, B_a)`` of the augmented linearisation, shapes (7, 7) and (7, 1)."""
        n = 4 + self.NZ
        Aa = np.zeros((n, n))
        Aa[:4, :4] = A
        Aa[4:, 1] = self.E[:, 0]  # E_z C: C picks dq2 (= e on the orbit)
        Aa[4:, 4:] = self.S
        Ba = np.zeros((n, 1))
        Ba[:4] = B
        return Aa, Ba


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


def _linearisation_along(plant: Pendubot, orbit: ZeroDynamicsOrbit, psi: float,
                         friction=None):
    """``(A(psi), B(psi))``: the Jacobians of the plant (with the orbit's viscous friction, or
    ``friction`` when given) at the orbit's state and torque."""
    x = orbit.state(np.array(psi))
    u = float(orbit.feedforward(np.array(psi)))
    return plant.jacobians(x, u, orbit.friction if friction is None else friction)


def _linearisation_series(plant: Pendubot, orbit: ZeroDynamicsOrbit, friction=None):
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
            A, B = _linearisation_along(plant, orbit, ps, friction)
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
                 R: float, internal_model: InternalModel | None = None,
                 friction=None) -> tuple[np.ndarray, np.ndarray]:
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
    Qw : ndarray, shape (n, n)
        State-error weight (symmetric, positive semi-definite); ``n = 4``, or ``4 + NZ`` with
        an internal model (its states last).
    R : float
        Torque weight, > 0.
    internal_model : InternalModel, optional
        Design on the augmented linearisation (:meth:`InternalModel.augment`).
    friction : (float, float), optional
        Viscous joint friction [N m s/rad] of the linearisation (default the orbit's): a gain
        for unknown friction about this value, the orbit kept.

    Returns
    -------
    K_coeffs : ndarray, shape (n, 2 NK + 1)
        ``[K0, Ka_1..Ka_NK, Kb_1..Kb_NK]`` of each entry of ``K(psi)`` (the internal model's
        gains last).
    P0 : ndarray, shape (n, n)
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
    plain = _linearisation_series(plant, orbit, friction)
    lin = plain if internal_model is None else (lambda ps: internal_model.augment(*plain(ps)))
    n = 4 if internal_model is None else 4 + internal_model.NZ

    def rhs(s, pv):
        A, B = lin(a * s)
        P = pv.reshape(n, n)
        P = 0.5 * (P + P.T)  # the flow of an antisymmetric error is unstable backwards
        PB = P @ B
        return -(A.T @ P + P @ A - Rinv * (PB @ PB.T) + Qw).ravel()

    worst = max(_controllability_condition(*_linearisation_along(plant, orbit, ps, friction))
                for ps in np.linspace(0.0, 2 * math.pi, 16, endpoint=False))
    if not worst <= MAX_CTRB_COND:
        raise PendubotError(
            f"periodic LQR: the linearisation along the orbit is nearly uncontrollable "
            f"(controllability condition number {worst:.3g} > {MAX_CTRB_COND:g}; a link "
            "far lighter or heavier than the other?): the design is refused rather than "
            "left to run for minutes")
    A0, B0 = lin(0.0)
    try:
        _, P_end, _ = ct.lqr(A0, B0, Qw, np.array([[R]]))
    except Exception:  # frozen point not stabilisable: start the Riccati sweep from zero
        P_end = np.zeros((n, n))
    P_end = np.asarray(P_end, dtype=float)
    last = math.inf
    for _ in range(_SWEEPS):
        try:
            sol = scipy.integrate.solve_ivp(_bounded(rhs, "periodic LQR"), (2 * T, 0.0),
                                            P_end.ravel(), method="LSODA", rtol=1e-8,
                                            atol=1e-10, dense_output=True)
        except _GiveUp as exc:
            raise PendubotError(str(exc)) from None
        if not sol.success or not np.all(np.isfinite(sol.y)):
            raise PendubotError("periodic LQR: the Riccati equation along the orbit could not "
                                "be integrated")
        P0 = sol.y[:, -1].reshape(n, n)
        PT = sol.sol(T).reshape(n, n)
        mismatch = np.max(np.abs(P0 - PT)) / np.max(np.abs(P0))
        if mismatch <= PERIODIC_TOL or PERIODIC_FLOOR >= mismatch > 0.5 * last:
            break
        last = mismatch
        P_end = P0
    else:
        raise PendubotError("periodic LQR: the Riccati solution did not become periodic "
                            "(the orbit's linearisation may not be stabilisable)")
    m = _K_SAMPLES
    while True:  # sample K(psi) until its Fourier series is resolved (nk < m / 4)
        s_grid = np.arange(m) * T / m
        Ks = np.empty((m, n))
        for i, s in enumerate(s_grid):
            _, B = _linearisation_along(plant, orbit, a * s, friction)
            # B_a' P = B' P[:4]: the internal model's rows of B_a are zero
            Ks[i] = Rinv * (B.T @ sol.sol(s).reshape(n, n)[:4]).ravel()
        fits = [_fourier_fit(Ks[:, j]) for j in range(n)]
        nk = max((f.size - 1) // 2 for f in fits)
        if nk < m // 4 or m >= 8 * _K_SAMPLES:
            break
        m *= 2
    return np.array([_pad(f, nk) for f in fits]), P0


def gain_at(K_coeffs: np.ndarray, psi) -> np.ndarray:
    """``K(psi)`` from its Fourier coefficients.

    Parameters
    ----------
    K_coeffs : ndarray, shape (n, 2 NK + 1)
        As returned by :func:`periodic_lqr`.
    psi : float or ndarray
        Phases [rad].

    Returns
    -------
    ndarray, shape ``psi.shape + (n,)``
    """
    psi = np.asarray(psi, dtype=float)
    return np.stack([_series(K_coeffs[j], 1.0, psi, 0) for j in range(K_coeffs.shape[0])],
                    axis=-1)


def floquet_multipliers(plant: Pendubot, orbit: ZeroDynamicsOrbit,
                        K_coeffs: np.ndarray, internal_model: InternalModel | None = None,
                        friction=None) -> np.ndarray:
    """Floquet multipliers of ``d(dx)/dt = (A - B K)(psi) dx`` over one period.

    The eigenvalues of the monodromy matrix, integrated (LSODA) with the Jacobians of the
    plant along the orbit themselves (not their Fourier fit).

    Parameters
    ----------
    plant : Pendubot
        Design model.
    orbit : ZeroDynamicsOrbit
        The steady state.
    K_coeffs : ndarray, shape (n, 2 NK + 1)
        Gain series (:func:`periodic_lqr`).
    internal_model : InternalModel, optional
        The loop's internal model (``n = 4 + NZ``): the augmented closed loop.
    friction : (float, float), optional
        Viscous joint friction [N m s/rad] of the plant (default the orbit's).

    Returns
    -------
    ndarray, shape (n,), complex
        All of modulus < 1 when the closed loop is exponentially stable.

    Raises
    ------
    PendubotError
        The monodromy could not be integrated within the bounds.
    """
    a = orbit.omega
    n = K_coeffs.shape[0]

    def rhs(s, X):
        psi = a * s
        A, B = _linearisation_along(plant, orbit, psi, friction)
        if internal_model is not None:
            A, B = internal_model.augment(A, B)
        K = gain_at(K_coeffs, np.array(psi))[None, :]
        return ((A - B @ K) @ X.reshape(n, n)).ravel()

    try:
        sol = scipy.integrate.solve_ivp(_bounded(rhs, "periodic LQR, closed-loop monodromy"),
                                        (0.0, 2 * math.pi / a), np.eye(n).ravel(),
                                        method="LSODA", rtol=1e-9, atol=1e-14)
    except _GiveUp as exc:
        raise PendubotError(str(exc)) from None
    if not sol.success:
        raise PendubotError("periodic LQR: the closed-loop monodromy could not be integrated")
    return np.linalg.eigvals(sol.y[:, -1].reshape(n, n))
