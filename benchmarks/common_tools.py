"""The TS closed loop written the way common Python pendubot simulators write it (NumPy per call).

Used by ``bench_tools.py`` to time the usual tools against the compiled loop.  It is an
independent transcription of eq. (1)-(2), (3) and (5) from the paper (with docs/corrections.md),
checked against the package at start-up so that every tool integrates the same system.
"""

from __future__ import annotations

import math

import numpy as np


class NumpyClosedLoop:
    """``dx/dt`` of plant + TS law + exosystem, with NumPy matrices per call."""

    def __init__(self, design) -> None:
        p = design.params
        self.m1, self.m2, self.l1, self.lc1 = p.m1, p.m2, p.l1, p.lc1
        self.lc2, self.I1, self.I2, self.g = p.lc2, p.I1, p.I2, p.g
        self.a = np.asarray(design.breakpoints)
        self.x0 = np.array([r.x0 for r in design.rules])
        self.K = np.array([r.K.ravel() for r in design.rules])
        self.L = np.array([r.L.ravel() for r in design.rules])
        self.S = design.reference.S
        self.Q = design.reference.Q

    def plant(self, x: np.ndarray, tau: float) -> np.ndarray:
        m1, m2, l1, lc1, lc2, I1, I2, g = (self.m1, self.m2, self.l1, self.lc1, self.lc2,
                                           self.I1, self.I2, self.g)
        q1, q2, dq1, dq2 = x
        D = np.array([[m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * math.cos(q2)) + I1 + I2,
                       m2 * (lc2**2 + l1 * lc2 * math.cos(q2)) + I2],
                      [m2 * (lc2**2 + l1 * lc2 * math.cos(q2)) + I2, m2 * lc2**2 + I2]])
        h = -m2 * l1 * lc2 * math.sin(q2)
        C = np.array([[h * dq2, h * (dq1 + dq2)], [-h * dq1, 0.0]])
        G = np.array([(m1 * lc1 + m2 * l1) * g * math.cos(q1) + m2 * lc2 * g * math.cos(q1 + q2),
                      m2 * lc2 * g * math.cos(q1 + q2)])
        ddq = np.linalg.solve(D, np.array([tau, 0.0]) - C @ x[2:] - G)
        return np.concatenate([x[2:], ddq])

    def law(self, x: np.ndarray, w: np.ndarray) -> float:
        a = self.a
        M = np.maximum(np.minimum((x[0] - a[:-2]) / (a[1:-1] - a[:-2]),
                                  (a[2:] - x[0]) / (a[2:] - a[1:-1])), 0.0)
        if M.sum() <= 0:
            M = np.zeros_like(M)
            M[np.argmin(np.abs(x[0] - a[1:-1]))] = 1.0
        u_i = -np.sum(self.K * (x - self.x0), axis=1) + self.L @ w
        G1 = ((self.m1 * self.lc1 + self.m2 * self.l1) * self.g * math.cos(x[0])
              + self.m2 * self.lc2 * self.g * math.cos(x[0] + x[1]))
        return float(M @ u_i / M.sum() + G1)

    def rhs(self, t: float, z: np.ndarray) -> np.ndarray:
        """Closed loop plus exosystem, ``z = [x (4), w (3)]``, for ODE solvers."""
        x, w = z[:4], z[4:]
        return np.concatenate([self.plant(x, self.law(x, w)), self.S @ w])

    def euler(self, x0, w0, dt: float, n: int, Phi: np.ndarray) -> np.ndarray:
        """Euler with the torque held per step, as the package does; returns the final state."""
        x = np.array(x0, dtype=float)
        w = np.array(w0, dtype=float)
        for _ in range(n):
            x = x + dt * self.plant(x, self.law(x, w))
            w = Phi @ w
        return x
