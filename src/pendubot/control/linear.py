"""Linear design tools shared by the controllers: Francis equations, A1/A2 checks, gains.

Conventions are python-control's: ``u = -K x``; ``lqr`` and ``place`` come from
:mod:`control` (python-control).
"""

from __future__ import annotations

import numpy as np

from ..errors import PendubotError, array, show

__all__ = [
    "solve_francis",
    "is_stabilizable",
    "transmission_zeros",
    "state_feedback_gain",
]


def solve_francis(A, B, C, S, P, Q) -> tuple[np.ndarray, np.ndarray, float]:
    """Solve the Francis (regulator) equations (4) by one Kronecker-product linear solve.

    ``Pi S = A Pi + B Gamma + P`` and ``0 = C Pi + Q``.  With column-major ``vec`` and
    ``vec(A X B) = (B^T kron A) vec(X)`` this is the square system::

        [ S^T kron I_n - I_nw kron A    -I_nw kron B ] [vec Pi   ]   [ vec P  ]
        [ I_nw kron C                    0           ] [vec Gamma] = [ -vec Q ]

    (``scipy.linalg.solve_sylvester`` does not fit: the unknown ``Gamma`` couples the two
    equations.)

    Parameters
    ----------
    A : (n, n), B : (n, m), C : (p, n), S : (nw, nw), P : (n, nw), Q : (p, nw)
        with ``p == m`` (as many outputs as inputs).

    Returns
    -------
    Pi : (n, nw)
    Gamma : (m, nw)
    residual : float
        Largest absolute residual of the two equations.

    Raises
    ------
    PendubotError
        If the system is singular (an eigenvalue of ``S`` is a transmission zero).
    """
    A, B, C, S = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, S))
    n, m = B.shape
    p = C.shape[0]
    nw = S.shape[0]
    P = np.asarray(P, dtype=float).reshape(n, nw)
    Q = np.asarray(Q, dtype=float).reshape(p, nw)
    if p != m:
        raise PendubotError(f"Francis equations need as many outputs as inputs, got p={p}, m={m}")
    In, Iw = np.eye(n), np.eye(nw)
    top = np.hstack([np.kron(S.T, In) - np.kron(Iw, A), -np.kron(Iw, B)])
    bottom = np.hstack([np.kron(Iw, C), np.zeros((p * nw, m * nw))])
    M = np.vstack([top, bottom])
    rhs = np.concatenate([P.ravel(order="F"), -Q.ravel(order="F")])
    if np.linalg.cond(M) > 1e12:
        raise PendubotError("the Francis equations are singular (condition A2 fails)")
    sol = np.linalg.solve(M, rhs)
    Pi = sol[: n * nw].reshape((n, nw), order="F")
    Gamma = sol[n * nw:].reshape((m, nw), order="F")
    residual = max(
        float(np.max(np.abs(Pi @ S - A @ Pi - B @ Gamma - P))),
        float(np.max(np.abs(C @ Pi + Q))),
    )
    return Pi, Gamma, residual


def is_stabilizable(A, B, tol: float = 1e-9) -> bool:
    """Condition A1 by the PBH test: ``rank [A - lambda I, B] = n`` for every ``Re lambda >= 0``."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A)), float(np.linalg.norm(B)))
    for lam in np.linalg.eigvals(A):
        if lam.real >= -tol * scale:
            M = np.hstack([A - lam * np.eye(n), B])
            if np.linalg.matrix_rank(M, tol=tol * scale) < n:
                return False
    return True


def transmission_zeros(A, B, C, D=None) -> np.ndarray:
    """Transmission zeros of ``(A, B, C, D)`` (python-control's ``StateSpace.zeros``)."""
    import control as ct  # python-control on first use: `import pendubot.control` stays light

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.asarray(D, dtype=float)
    return np.asarray(ct.ss(A, B, C, D).zeros(), dtype=complex)


def state_feedback_gain(A, B, method: str = "lqr", *, Q=None, R=None, poles=None) -> np.ndarray:
    """Stabilising gain ``K`` of shape (m, n) for ``u = -K x``.

    Parameters
    ----------
    method : {"lqr", "place"}
        ``"lqr"``: ``control.lqr(A, B, Q, R)``; ``"place"``: ``control.place(A, B, poles)``.
    Q, R : array_like
        LQR weights, shapes (n, n) and (m, m) (scalar ``R`` allowed).
    poles : array_like
        Desired closed-loop eigenvalues for ``"place"``, shape (n,).
    """
    import control as ct  # python-control on first use: `import pendubot.control` stays light

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    if method == "lqr":
        if Q is None or R is None:
            raise PendubotError("LQR gains need both weights Q and R")
        Qm = np.atleast_2d(array("LQR weight Q", Q))
        Rm = np.atleast_2d(array("LQR weight R", R))
        if Qm.shape != A.shape or Rm.shape != (B.shape[1], B.shape[1]):
            raise PendubotError(
                f"LQR weights must have shapes {A.shape} and {(B.shape[1],) * 2}, "
                f"got {Qm.shape} and {Rm.shape}")
        if np.any(np.linalg.eigvalsh((Qm + Qm.T) / 2) < -1e-12):
            raise PendubotError("LQR weight Q must be positive semi-definite")
        if np.any(np.linalg.eigvalsh((Rm + Rm.T) / 2) <= 0):
            raise PendubotError("LQR weight R must be positive definite")
        try:
            K, _, _ = ct.lqr(A, B, Qm, Rm)
        except (np.linalg.LinAlgError, ValueError, ct.ControlArgument) as exc:
            raise PendubotError(f"LQR design failed: {' '.join(str(exc).split())}") from None
    elif method == "place":
        if poles is None:
            raise PendubotError("pole placement needs the desired poles")
        try:
            raw = np.asarray(poles)
        except (TypeError, ValueError):
            raw = np.asarray(None)
        if raw.dtype.kind not in "iufc":
            raise PendubotError(f"desired poles must be numbers (real or complex), got "
                                f"{show(poles)}")
        pl = raw.astype(complex).ravel()
        if pl.shape != (A.shape[0],):
            raise PendubotError(f"pole placement needs {A.shape[0]} poles, got {pl.size}")
        if not np.all(np.isfinite(pl)):
            raise PendubotError(f"desired poles must be finite, got {show(poles)}")
        if np.any(pl.real >= 0):
            raise PendubotError("desired poles must all have negative real parts")
        m = B.shape[1]
        for p in pl:
            if np.sum(np.isclose(pl, p, rtol=1e-12, atol=0.0)) > m:
                raise PendubotError(f"desired pole {p:g} is repeated more than rank(B) = {m} "
                                    "times; pole placement cannot assign it")
        if np.any(pl.imag != 0) and not all(np.any(np.isclose(pl, np.conj(p))) for p in pl):
            raise PendubotError("complex desired poles must come in conjugate pairs")
        try:
            K = ct.place(A, B, pl)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise PendubotError(f"pole placement failed: {' '.join(str(exc).split())}") from None
    else:
        raise PendubotError(f"unknown gain method {method!r}; use 'lqr' or 'place'")
    return np.asarray(K, dtype=float).reshape(B.shape[1], A.shape[0])
