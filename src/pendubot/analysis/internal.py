r"""Internal (zero) dynamics of the Pendubot for the output ``q2``.

At each operating point of section III-A: the linearisation with the ``G1`` feed-forward of
eq. (5), controllability, the transmission zeros from the shoulder torque to ``q2`` and the
linearised zero dynamics, and what they imply for the paper's sliding mode
(``docs/design/analysis.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import control as ct

from ..control.linear import transmission_zeros
from ..control.sliding_mode import SlidingModeController
from ..errors import PendubotError
from ..model import Pendubot, PendubotParams
from ..model.kernels import mass_matrix_terms
from ..reference import Exosystem
from ..simulation import Disturbance, Result, simulate

__all__ = [
    "PAPER_Q1_DEG",
    "OperatingPoint",
    "InternalDynamicsAnalysis",
    "analyze_internal_dynamics",
    "zero_dynamics_jacobian",
    "simulate_paper_smc",
]

#: The paper's operating points ``q1^0`` [deg] (section III-A, step 1); ``q2^0 = 90 - q1^0``.
PAPER_Q1_DEG = (20.0, 55.0, 90.0, 125.0, 160.0)

_C_Q2 = np.array([[0.0, 1.0, 0.0, 0.0]])  # output q2


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """Linear analysis at one operating point ``x0 = [q1^0, q2^0, 0, 0]``.

    Attributes
    ----------
    q1_0, q2_0 : float
        Operating point [rad], ``q1_0 + q2_0 = pi/2``.
    A : ndarray, shape (4, 4)
        Linearisation of eq. (2) with the feed-forward ``G1(q)`` of eq. (5) [1/s, 1/s^2].
    B : ndarray, shape (4, 1)
        Input matrix [rad/(s^2 N m)].
    poles : ndarray, shape (4,), complex
        Eigenvalues of ``A`` [1/s].
    controllability_rank : int
        Rank of ``ctrb(A, B)`` (4 means controllable).
    zeros : ndarray, shape (nz,), complex
        Transmission zeros from the shoulder torque to ``q2`` [1/s], sorted by real part.
    zero_dynamics : ndarray, shape (2, 2)
        Linearised zero dynamics in ``(q1, dq1)`` (:func:`zero_dynamics_jacobian`) [1/s, 1/s^2].
    zero_dynamics_eigenvalues : ndarray, shape (2,), complex
        Its eigenvalues [1/s], sorted by real part.
    """

    q1_0: float
    q2_0: float
    A: np.ndarray
    B: np.ndarray
    poles: np.ndarray
    controllability_rank: int
    zeros: np.ndarray
    zero_dynamics: np.ndarray
    zero_dynamics_eigenvalues: np.ndarray

    @property
    def controllable(self) -> bool:
        """True when ``(A, B)`` is controllable (rank 4)."""
        return self.controllability_rank == 4

    @property
    def rhp_zeros(self) -> np.ndarray:
        """Transmission zeros with a positive real part [1/s]."""
        return self.zeros[self.zeros.real > 0]

    @property
    def minimum_phase(self) -> bool:
        """False when ``q2`` has a right-half-plane zero at this point."""
        return self.rhp_zeros.size == 0

    @property
    def zero_mismatch(self) -> float:
        """Largest distance between the sorted zeros and zero-dynamics eigenvalues [1/s]."""
        if self.zeros.size != self.zero_dynamics_eigenvalues.size:
            return math.inf
        return float(np.max(np.abs(self.zeros - self.zero_dynamics_eigenvalues)))


def zero_dynamics_jacobian(plant: Pendubot, q1_0: float, q2_0: float) -> np.ndarray:
    """Linearisation of the zero dynamics of ``q2`` at ``(q1^0, dq1 = 0)`` with ``q2 = q2^0``.

    From the second row of eq. (1) with ``ddq2 = dq2 = 0``: ``D12 ddq1 = -(C2 + G2)``, so with
    ``dG2/dq1 = -m2 lc2 g sin(q1 + q2)`` and ``dC2/d dq1 = 2 m2 l1 lc2 sin(q2) dq1 = 0`` at rest::

        J = [[0, 1], [m2 lc2 g sin(q1^0 + q2^0) / D12(q2^0), 0]]

    The rest point must be an equilibrium of the zero dynamics, ``G2 = 0``: ``q1^0 + q2^0 =
    +-pi/2``.

    Parameters
    ----------
    plant : Pendubot
    q1_0, q2_0 : float
        Operating point [rad].

    Returns
    -------
    ndarray, shape (2, 2)
        Jacobian in ``(q1, dq1)`` [1/s, 1/s^2].
    """
    pr = plant.params
    if abs(math.cos(q1_0 + q2_0)) > 1e-9:
        raise PendubotError(f"(q1, q2) = ({q1_0:.4g}, {q2_0:.4g}) rad is not an equilibrium of "
                            "the zero dynamics (link 2 must be vertical: q1 + q2 = +-pi/2)")
    _, d12, _ = mass_matrix_terms(plant.p, q2_0)
    if abs(d12) < 1e-12:
        raise PendubotError(f"D12 vanishes at q2 = {q2_0:.4g} rad: the zero dynamics are singular")
    return np.array([[0.0, 1.0],
                     [pr.m2 * pr.lc2 * pr.g * math.sin(q1_0 + q2_0) / d12, 0.0]])


def _sorted(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


def _point(plant: Pendubot, q1_0: float) -> OperatingPoint:
    q2_0 = math.pi / 2 - q1_0
    x0 = np.array([q1_0, q2_0, 0.0, 0.0])
    A, B = plant.linearize_with_gravity_feedforward(x0)
    rank = int(np.linalg.matrix_rank(ct.ctrb(A, B)))
    zeros = _sorted(transmission_zeros(A, B, _C_Q2))
    J = zero_dynamics_jacobian(plant, q1_0, q2_0)
    return OperatingPoint(q1_0=float(q1_0), q2_0=float(q2_0), A=A, B=B,
                          poles=_sorted(np.linalg.eigvals(A)), controllability_rank=rank,
                          zeros=zeros, zero_dynamics=J,
                          zero_dynamics_eigenvalues=_sorted(np.linalg.eigvals(J)))


@dataclass(frozen=True, eq=False)
class InternalDynamicsAnalysis:
    """The analysis at every operating point, with a plain-words summary.

    Attributes
    ----------
    params : PendubotParams
        The model analysed.
    points : tuple of OperatingPoint
        One per operating point, in the order given.
    """

    params: PendubotParams
    points: tuple[OperatingPoint, ...]

    @property
    def all_controllable(self) -> bool:
        """Every linearisation is controllable."""
        return all(pt.controllable for pt in self.points)

    @property
    def non_minimum_phase_everywhere(self) -> bool:
        """``q2`` has a right-half-plane zero at every operating point."""
        return all(not pt.minimum_phase for pt in self.points)

    @property
    def max_zero_mismatch(self) -> float:
        """Largest distance between transmission zeros and zero-dynamics eigenvalues [1/s]."""
        return max(pt.zero_mismatch for pt in self.points)

    def table(self) -> list[dict]:
        """One JSON-friendly row per operating point (angles in degrees, rates in 1/s; each
        complex number as a ``[real, imag]`` pair)."""
        def pairs(z):
            return [[float(v.real), float(v.imag)] for v in z]

        rows = []
        for pt in self.points:
            rows.append({
                "q1_0_deg": math.degrees(pt.q1_0),
                "q2_0_deg": math.degrees(pt.q2_0),
                "ctrb_rank": pt.controllability_rank,
                "zeros": pairs(pt.zeros),
                "zero_dynamics_eigenvalues": pairs(pt.zero_dynamics_eigenvalues),
                "rhp_zeros": int(pt.rhp_zeros.size),
                "poles": pairs(pt.poles),
            })
        return rows

    def summary(self, smc_result: Result | None = None) -> str:
        """Plain-words report of the finding (Markdown-friendly text).

        Parameters
        ----------
        smc_result : Result, optional
            A run of the paper's SM controller (:func:`simulate_paper_smc`); its status, the
            range of ``q1`` and of ``q1 + q2`` are quoted when given.
        """
        lines = ["Internal dynamics of the output q2 (shoulder torque -> q2)", "",
                 "| q1^0 [deg] | q2^0 [deg] | ctrb rank | transmission zeros [1/s] | "
                 "zero-dynamics eigenvalues [1/s] |",
                 "|---:|---:|---:|---|---|"]
        for pt in self.points:
            lines.append(
                f"| {math.degrees(pt.q1_0):.0f} | {math.degrees(pt.q2_0):.0f} | "
                f"{pt.controllability_rank} | {_fmt(pt.zeros)} | "
                f"{_fmt(pt.zero_dynamics_eigenvalues)} |")
        rhp = [float(pt.rhp_zeros.real.max()) for pt in self.points if pt.rhp_zeros.size]
        lines.append("")
        ctrl = ("controllable (rank 4) at every operating point" if self.all_controllable
                else "NOT controllable at some operating point")
        lines.append(f"The linearisation is {ctrl}.")
        if self.non_minimum_phase_everywhere:
            lines.append(
                f"At every operating point q2 has one right-half-plane transmission zero "
                f"(+{min(rhp):.2f} to +{max(rhp):.2f} 1/s): q2 is a non-minimum-phase output. "
                "The zeros are the eigenvalues of the zero dynamics (q1 with q2 held on its "
                f"reference; they agree to {self.max_zero_mismatch:.1e} 1/s), a saddle.")
            lines.append(
                "Consequence for the paper's sliding-mode controller: its surface s = c e + de "
                "involves q2 alone, so on the surface q2 tracks y_ref while q1 is left to these "
                "unstable zero dynamics. q1 runs away exponentially (time constant about "
                f"{1.0 / max(rhp) * 1e3:.0f} to {1.0 / min(rhp) * 1e3:.0f} ms), link 1 swings "
                "round and link 2 leaves the upright, although the q2 error stays small. The "
                "paper plots q2 only and so does not show it. A controller for this output "
                "must also steer q1: a surface on the whole state error (smr), or the exact "
                "regulator that tracks the bounded periodic solution of the zero dynamics "
                "(exact).")
        else:
            lines.append("q2 is minimum phase at some operating point: see the table.")
        if smc_result is not None:
            q1 = smc_result.q1
            th2 = smc_result.absolute_angle2
            when = ("ran to the end" if smc_result.ok
                    else f"diverged at t = {smc_result.diverged_at:.2f} s")
            lines.append(
                f"Simulation of the paper's SM controller ({smc_result.t[-1]:.1f} s recorded): "
                f"the run {when}; q1 went from {q1.min():.2f} to {q1.max():.2f} rad and the "
                f"absolute angle q1 + q2 of link 2 from {th2.min():.2f} to {th2.max():.2f} rad "
                f"(upright is {math.pi / 2:.2f} rad), while the mean |q2 - y_ref| was "
                f"{smc_result.metrics()['mean_abs_error']:.2e} rad.")
        return "\n".join(lines)


def _fmt(z: np.ndarray) -> str:
    parts = []
    for v in z:
        if abs(v.imag) < 1e-9 * max(1.0, abs(v)):
            parts.append(f"{v.real:+.3f}")
        else:
            parts.append(f"{v.real:+.3f}{v.imag:+.3f}j")
    return ", ".join(parts)


def analyze_internal_dynamics(plant: Pendubot | None = None,
                              q1_deg=PAPER_Q1_DEG) -> InternalDynamicsAnalysis:
    """Linear analysis of the output ``q2`` at operating points on ``q1 + q2 = pi/2``.

    Parameters
    ----------
    plant : Pendubot, optional
        The model (Table 1 when omitted).
    q1_deg : sequence of float
        Operating points ``q1^0`` [deg]; ``q2^0 = 90 deg - q1^0``.  The paper's by default.

    Returns
    -------
    InternalDynamicsAnalysis
    """
    plant = Pendubot() if plant is None else plant
    if not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    try:
        q1 = np.radians(np.asarray(q1_deg, dtype=float).ravel())
    except (TypeError, ValueError):
        raise PendubotError("operating points q1^0 must be numbers in degrees") from None
    if q1.size == 0 or not np.all(np.isfinite(q1)):
        raise PendubotError("operating points q1^0 must be one or more finite angles")
    return InternalDynamicsAnalysis(params=plant.params,
                                    points=tuple(_point(plant, float(v)) for v in q1))


def simulate_paper_smc(plant: Pendubot | None = None, reference: Exosystem | None = None, *,
                       duration: float = 20.0, dt: float = 5e-5, record_every: int = 20,
                       disturbance: Disturbance | None = None, **smc_options) -> Result:
    """Run the paper's SM controller (law (6), ``c = 10``, ``rho = -2``) to show its ``q1``.

    Parameters
    ----------
    plant : Pendubot, optional
        Plant and design model (Table 1).
    reference : Exosystem, optional
        ``Exosystem.sine()`` when omitted.
    duration, dt : float
        Run length and Euler step [s] (the paper's step by default).
    record_every : int
        Trajectory decimation (the default keeps 1 ms samples).
    disturbance : Disturbance, optional
    **smc_options
        Passed to :meth:`pendubot.SlidingModeController.paper` (``c``, ``rho``, ...).

    Returns
    -------
    Result
        Plot ``result.q1`` and ``result.absolute_angle2`` against ``result.t``; the run may end
        as ``"diverged"`` (that is the finding).
    """
    plant = Pendubot() if plant is None else plant
    design = SlidingModeController.paper(plant, reference, **smc_options)
    return simulate(plant, design, duration=duration, dt=dt, record_every=record_every,
                    disturbance=disturbance)
