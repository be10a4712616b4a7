"""Independent reference implementations used only by the tests.

Nothing here imports the package's equations: the model is derived from first principles with
sympy (Lagrangian of a two-link arm), and the two paper control laws are re-implemented in
plain NumPy from the paper's formulas with the fixes of ``docs/corrections.md``.  The tests compare
the package against these.

Conventions (docs/corrections.md): ``q1`` from the horizontal, ``q2`` relative to link 1, ``I1``,
``I2`` about the centres of mass, ``x = [q1, q2, dq1, dq2]``, shoulder torque ``tau``,
parameter order ``m1 m2 l1 lc1 lc2 I1 I2 g``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy as sp

__all__ = [
    "SymbolicPendubot",
    "derive_symbolic_pendubot",
    "random_params",
    "paper_params",
    "ts_membership",
    "ts_law_reference",
    "smc_law_reference",
    "rk4_step",
    "euler_step",
]

PAPER = (0.8293, 0.3402, 0.2032, 0.1551, 0.1635, 0.0059, 0.0043, 9.81)


def paper_params() -> np.ndarray:
    """Table 1 of the paper as an array of shape (8,)."""
    return np.array(PAPER, dtype=float)


def random_params(rng: np.random.Generator) -> np.ndarray:
    """A random physically valid parameter set, shape (8,) (``0 < lc1 <= l1``)."""
    m1, m2 = rng.uniform(0.1, 2.0, 2)
    l1 = rng.uniform(0.1, 0.5)
    lc1 = rng.uniform(0.05, 1.0) * l1
    lc2 = rng.uniform(0.05, 0.4)
    I1, I2 = rng.uniform(1e-4, 2e-2, 2)
    g = rng.uniform(1.0, 20.0)
    return np.array([m1, m2, l1, lc1, lc2, I1, I2, g])


@dataclass(frozen=True)
class SymbolicPendubot:
    """Lambdified functions of a from-first-principles Lagrangian derivation.

    Every function takes the parameters ``p`` (8,) first, then the state components (floats or
    equally shaped arrays).
    """

    D: Callable  # (p, q1, q2) -> 2x2 nested list
    Cdq: Callable  # (p, q1, q2, dq1, dq2) -> [C1, C2], the unique Coriolis vector
    G: Callable  # (p, q1, q2) -> [G1, G2]
    accel: Callable  # (p, q1, q2, dq1, dq2, tau) -> [ddq1, ddq2]
    energy: Callable  # (p, q1, q2, dq1, dq2) -> E
    jac_x: Callable  # (p, q1, q2, dq1, dq2, tau) -> 4x4 df/dx
    jac_tau: Callable  # (p, q1, q2, dq1, dq2, tau) -> 4x1 df/dtau
    jac_ff: Callable  # (p, q1, q2, dq1, dq2) -> 4x4 d f(x, G1(q)) / dx  (eq. (5) feed-forward)

    def f(self, p, x, tau) -> np.ndarray:
        """State derivative of eq. (2), shape (4,) (or (4, n) for rows of states)."""
        x = np.asarray(x, dtype=float)
        a = self.accel(p, x[..., 0], x[..., 1], x[..., 2], x[..., 3], tau)
        return np.stack([x[..., 2], x[..., 3],
                         np.broadcast_to(a[0], x[..., 0].shape),
                         np.broadcast_to(a[1], x[..., 0].shape)], axis=-1)


def derive_symbolic_pendubot() -> SymbolicPendubot:
    """Derive D, the Coriolis vector, G and the forward dynamics from the Lagrangian.

    Centres of mass: ``r1 = lc1 (cos q1, sin q1)``,
    ``r2 = l1 (cos q1, sin q1) + lc2 (cos(q1+q2), sin(q1+q2))``; link angular velocities
    ``dq1`` and ``dq1 + dq2``; ``T = sum(m |dr|^2 / 2 + I w^2 / 2)``, ``V = g (m1 y1 + m2 y2)``.
    ``D = d^2 T / d dq^2``; the Coriolis vector from the Christoffel symbols of ``D``.
    """
    m1, m2, l1, lc1, lc2, I1, I2, g = sp.symbols("m1 m2 l1 lc1 lc2 I1 I2 g", positive=True)
    q1, q2, dq1, dq2, tau = sp.symbols("q1 q2 dq1 dq2 tau", real=True)
    psym = (m1, m2, l1, lc1, lc2, I1, I2, g)
    q = sp.Matrix([q1, q2])
    dq = sp.Matrix([dq1, dq2])
    r1 = sp.Matrix([lc1 * sp.cos(q1), lc1 * sp.sin(q1)])
    r2 = sp.Matrix([l1 * sp.cos(q1) + lc2 * sp.cos(q1 + q2),
                    l1 * sp.sin(q1) + lc2 * sp.sin(q1 + q2)])
    v1 = r1.jacobian(q) * dq
    v2 = r2.jacobian(q) * dq
    T = (m1 * (v1.T * v1)[0] / 2 + m2 * (v2.T * v2)[0] / 2
         + I1 * dq1 ** 2 / 2 + I2 * (dq1 + dq2) ** 2 / 2)
    V = g * (m1 * r1[1] + m2 * r2[1])
    D = sp.simplify(sp.hessian(T, dq))
    # Christoffel symbols of the first kind: (C dq)_k = sum_ij c_ijk dq_i dq_j
    Cvec = sp.zeros(2, 1)
    for k in range(2):
        s = 0
        for i in range(2):
            for j in range(2):
                c = (sp.diff(D[k, j], q[i]) + sp.diff(D[k, i], q[j]) - sp.diff(D[i, j], q[k])) / 2
                s += c * dq[i] * dq[j]
        Cvec[k] = sp.simplify(s)
    G = sp.Matrix([sp.diff(V, q1), sp.diff(V, q2)])
    rhs = sp.Matrix([tau, 0]) - Cvec - G
    det = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
    Dinv = sp.Matrix([[D[1, 1], -D[0, 1]], [-D[1, 0], D[0, 0]]]) / det
    acc = Dinv * rhs
    xs = sp.Matrix([q1, q2, dq1, dq2])
    f = sp.Matrix([dq1, dq2, acc[0], acc[1]])
    Jx = f.jacobian(xs)
    Jt = f.jacobian(sp.Matrix([tau]))
    f_ff = f.subs(tau, G[0])  # plant with the feed-forward tau = G1(q) + v, v = 0
    Jff = f_ff.jacobian(xs)
    E = T + V

    def lam(args, expr):
        fn = sp.lambdify(args, expr, modules="numpy", cse=True)
        return fn

    st = (q1, q2, dq1, dq2)

    def wrap(fn, nstate):
        def call(p, *args):
            return fn(*np.asarray(p, dtype=float), *args[:nstate])
        return call

    return SymbolicPendubot(
        D=wrap(lam(psym + (q1, q2), D.tolist()), 2),
        Cdq=wrap(lam(psym + st, [Cvec[0], Cvec[1]]), 4),
        G=wrap(lam(psym + (q1, q2), [G[0], G[1]]), 2),
        accel=wrap(lam(psym + st + (tau,), [acc[0], acc[1]]), 5),
        energy=wrap(lam(psym + st, E), 4),
        jac_x=wrap(lam(psym + st + (tau,), Jx.tolist()), 5),
        jac_tau=wrap(lam(psym + st + (tau,), Jt.tolist()), 5),
        jac_ff=wrap(lam(psym + st, Jff.tolist()), 4),
    )


# --- integrators ----------------------------------------------------------------------------
def euler_step(f, x, tau, dt):
    """One explicit Euler step ``x + dt f(x, tau)``."""
    return x + dt * f(x, tau)


def rk4_step(f, x, tau, dt):
    """One classical RK4 step of ``dx/dt = f(x, tau)`` with ``tau`` held."""
    k1 = f(x, tau)
    k2 = f(x + 0.5 * dt * k1, tau)
    k3 = f(x + 0.5 * dt * k2, tau)
    k4 = f(x + dt * k3, tau)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


# --- TS fuzzy law, eqs. (3) and (5) ---------------------------------------------------------
def ts_membership(a, x1) -> np.ndarray:
    """The paper's memberships ``M_i(x1)``, i = 1..len(a)-2, shape (len(a)-2,), from the
    formula of section III-A step 2 (``a`` in the same unit as ``x1``)."""
    a = np.asarray(a, dtype=float)
    out = []
    for i in range(len(a) - 2):
        up = (x1 - a[i]) / (a[i + 1] - a[i])
        down = (a[i + 2] - x1) / (a[i + 2] - a[i + 1])
        out.append(max(min(up, down), 0.0))
    return np.array(out)


def ts_law_reference(p, a, x0s, Ks, Ls, x, w) -> float:
    """Eq. (3) blending eq. (5): ``sum M_i u_i / sum M_i`` with ``u_i = -K_i (x - x0_i) + L_i w
    + G1(q)``; when every membership is zero the rule whose ``q1^0`` is nearest acts alone.

    ``p`` (8,) parameters, ``a`` breakpoints [rad], ``x0s`` (nr, 4), ``Ks`` (nr, 4),
    ``Ls`` (nr, nw), ``x`` (4,), ``w`` (nw,).  ``G1`` is written out from eq. (5).
    """
    m1, m2, l1, lc1, lc2, _, _, g = p
    G1 = m1 * g * lc1 * math.cos(x[0]) + m2 * g * l1 * math.cos(x[0]) \
        + m2 * g * lc2 * math.cos(x[0] + x[1])
    M = ts_membership(a, x[0])
    if M.sum() == 0.0:
        M = np.zeros(len(x0s))
        M[int(np.argmin(np.abs(np.asarray(x0s)[:, 0] - x[0])))] = 1.0
    u = np.array([-(K @ (x - x0)) + L @ w + G1 for x0, K, L in zip(x0s, Ks, Ls)])
    return float(M @ u / M.sum())


# --- sliding-mode law (6), correction 4 -----------------------------------------------------
def smc_law_reference(sym: SymbolicPendubot, p, c, rho, k, a, x, w, switching="sign",
                      phi=1.0) -> float:
    """Law (6) as derived in correction 4 for the paper exosystem (``y_ref = k sin(a t)``).

    ``u = g4^-1 (-c dq2 + c k a w3 - k a^2 w2) - p4 - rho psi(s)``, with ``g4 = -D12/Delta``,
    ``p4 = D11/D12 (C2 + G2) - C1 - G1`` from the symbolic model and ``s = c e + de``,
    ``e = q2 - k w2``, ``de = dq2 - k a w3``.
    """
    q1, q2, dq1, dq2 = x
    D = np.array(sym.D(p, q1, q2), dtype=float)
    C1, C2 = sym.Cdq(p, q1, q2, dq1, dq2)
    G1, G2 = sym.G(p, q1, q2)
    delta = D[0, 0] * D[1, 1] - D[0, 1] ** 2
    g4 = -D[0, 1] / delta
    p4 = D[0, 0] / D[0, 1] * (C2 + G2) - C1 - G1
    qsw = k * a * w[2]
    qs2w = -k * a * a * w[1]
    s = c * (q2 - k * w[1]) + (dq2 - qsw)
    if switching == "sign":
        psi = float(np.sign(s))
    elif switching == "sat":
        psi = float(np.clip(s / phi, -1.0, 1.0))
    else:
        psi = math.tanh(s / phi)
    return float((-c * dq2 + c * qsw + qs2w) / g4 - p4 - rho * psi)


def sample_states(rng, n):
    """States with q2 within +-1 rad, moderate speeds; exosystem states on its orbit."""
    x = np.column_stack([rng.uniform(0.0, math.pi, n), rng.uniform(-1, 1, n),
                         rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)])
    phase = rng.uniform(0, 2 * math.pi, n)
    w = np.column_stack([np.ones(n), np.sin(phase), np.cos(phase)])
    return x, w
