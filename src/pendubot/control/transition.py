"""A start onto the exact regulator's orbit: from rest at the upright along an optimised
trajectory, tracked by a time-varying LQR, then the regulator.

From rest the exact regulator's first error is the orbit's whole velocity at ``t = 0``
(``dq1* = -1.20``, ``dq2* = 1.26`` rad/s on the paper's reference), and with elbow friction
near the upright's loss of controllability its periodic gains do not bring the arm from there
(from which friction on: ``docs/design/control.md``, section "Exact output regulator", and
``docs/robustness.md``).  The transition:

1. the trajectory, by the trapezoidal collocation of :mod:`pendubot.control.trajopt` (Betts
   2010, sec. 4.6) with the regulator's own friction estimate in eq. (2), from
   ``x(0) = (pi/2, 0, 0, 0)`` to ``x(T) = x*(psi(T))``, ``T`` the end of the ``periods``-th
   period of the orbit's phase, at least half a period (so that ``psi(T) = 0`` and the
   periodic Riccati solution ``P(0)`` is the tracker's terminal cost), ``|u| <=`` ``u_max``,
   the default effort cost;
2. the tracker, the time-varying LQR of :func:`~pendubot.control.trajopt.tvlqr_table` along it
   with the regulator's weights ``Q, R`` (Tedrake, *Underactuated Robotics*, TVLQR), ``P(T)
   = P(0)`` of the periodic LQR (:attr:`~pendubot.control.exact.ExactRegulator.P0`);
3. at ``t >= T`` the regulator's law, unchanged (:func:`~pendubot.control.exact.exact_law`,
   or :func:`~pendubot.control.exact.exact_im_law` with an internal model, whose state starts
   at zero at ``T``: the tracker's terminal cost is then the plant block of ``P(0)``, the
   cost-to-go with the internal model's state at zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from ..errors import PendubotError, integer, require_positive
from ..model import Pendubot
from .base import ControllerDesign
from .exact import ExactRegulator, exact_im_law, exact_law
from .trajopt import (_UP, DEFECT_TOL, _solve, effort_cost, hermite_nominal, tvlqr_command,
                      tvlqr_table)

__all__ = ["OrbitTransition", "orbit_transition_law", "orbit_transition_im_law",
           "TRANSITION_U_MAX"]

#: Torque bound of the transition's trajectory [N m] (the robustness rule's bound).
TRANSITION_U_MAX = 10.0


@kernel
def orbit_transition_law(theta, t, x, trig, w, z, h):
    """The transition's law: ``theta = [T, off, theta_exact..., n, table_dt, rows...]``;
    the tracker's command (:func:`~pendubot.control.trajopt.tvlqr_command`, from the table
    at ``theta[off:]``) for ``t < T`` [s], then :func:`~pendubot.control.exact.exact_law` on
    ``theta[2:off]``."""
    off = int(theta[1])
    if t < theta[0]:
        return tvlqr_command(theta, off, t, x)
    return exact_law(theta[2:off], t, x, trig, w, z, h)


@kernel
def orbit_transition_im_law(theta, t, x, trig, w, z, h):
    """:func:`orbit_transition_law` onto :func:`~pendubot.control.exact.exact_im_law` (its
    internal model's state ``z`` untouched, zero, until ``T``)."""
    off = int(theta[1])
    if t < theta[0]:
        return tvlqr_command(theta, off, t, x)
    return exact_im_law(theta[2:off], t, x, trig, w, z, h)


@dataclass(frozen=True, eq=False)
class OrbitTransition(ControllerDesign):
    """The exact regulator started from rest at the upright by a tracked trajectory onto its
    orbit (module docstring).  Build it with :meth:`design`.

    Attributes
    ----------
    regulator : ExactRegulator
        The regulator handed over to at :attr:`duration`.
    duration : float
        ``T`` [s]: whole periods of the orbit's phase from ``t = 0``.
    t : ndarray, shape (N,)
        The knots' times [s].
    X : ndarray, shape (N, 4)
        The trajectory's states at the knots [rad, rad/s]; ``X[0]`` the rest at the upright,
        ``X[-1]`` the orbit's state at ``T``.
    U : ndarray, shape (N,)
        Its torques [N m].
    table : ndarray, shape (n, 9)
        The tracker's rows ``[x_0 (4), u_0, K (4)]`` every ``table_dt``.
    table_dt : float
        [s].
    defect : float
        The trajectory's largest collocation defect.
    """

    LAW: ClassVar[Any] = orbit_transition_law
    NAME: ClassVar[str] = "exact"

    regulator: ExactRegulator
    duration: float
    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    table: np.ndarray
    table_dt: float
    defect: float
    _theta: np.ndarray = field(default=None, repr=False)

    @classmethod
    def design(cls, regulator: ExactRegulator, *, periods: int = 1, knots_per_second: float = 20.0,
               table_dt: float = 1e-3, u_max: float = TRANSITION_U_MAX) -> "OrbitTransition":
        """The transition onto ``regulator``'s orbit over ``periods`` whole periods of its
        phase, with ``knots_per_second`` collocation knots per second [1/s] (101 knots for
        the paper's 5 s), the tracker's table every ``table_dt`` [s], ``|u| <= u_max`` [N m]
        along the trajectory.

        Raises
        ------
        PendubotError
            A regulator that is not an :class:`~pendubot.control.exact.ExactRegulator`, bad
            settings, or a trajectory that the solver does not make feasible.
        """
        if not isinstance(regulator, ExactRegulator):
            raise PendubotError(f"a transition onto the orbit is built for an exact regulator, "
                                f"got {type(regulator).__name__}")
        periods = integer("periods", periods, minimum=1)
        rate = float(require_positive("knots_per_second", knots_per_second))
        table_dt = float(require_positive("table_dt", table_dt))
        u_max = float(require_positive("u_max", u_max))
        o = regulator.orbit
        T = (2.0 * math.pi * periods - o.psi0 % (2.0 * math.pi)) / o.omega  # psi(T) = 0
        if T < 0.5 * o.period:  # a phase just short of 0 at t = 0: one more period
            T += o.period
        knots = max(3, int(math.ceil(rate * T)) + 1)
        if table_dt >= T:
            raise PendubotError(f"table_dt ({table_dt:g} s) must be shorter than the "
                                f"transition ({T:g} s)")
        plant = Pendubot(regulator.params)
        friction = o.friction
        tk = np.linspace(0.0, T, knots)
        s = tk / T
        r = s * s * (3.0 - 2.0 * s)
        xs, us = regulator.steady_state(tk)
        X0 = (1.0 - r)[:, None] * _UP + r[:, None] * xs  # rest blended into the orbit
        U0 = np.clip(r * us, -u_max, u_max)
        X, U, _, defect, res = _solve(plant, effort_cost, u_max, T, knots, X0, U0, _UP, 300,
                                      x_end=xs[-1], friction=friction)
        if not defect <= DEFECT_TOL:
            raise PendubotError(f"the transition onto the orbit is not feasible: the largest "
                                f"defect is {defect:.3g} after the solver's end "
                                f"({res.message})")
        nominal = hermite_nominal(plant, tk, X, U, friction)
        table = tvlqr_table(plant, nominal, T, regulator.P0[:4, :4], Q=regulator.lqr_Q,
                            R=regulator.lqr_R, table_dt=table_dt, friction=friction)
        for a in (tk, X, U, table):
            a.setflags(write=False)
        return cls(regulator=regulator, duration=T, t=tk, X=X, U=U, table=table,
                   table_dt=table_dt, defect=defect)

    def __post_init__(self) -> None:
        exact = self.regulator.law_params()
        off = 2 + exact.size
        theta = np.concatenate([[self.duration, off], exact,
                                [self.table.shape[0], self.table_dt], self.table.ravel()])
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    @property
    def params(self):
        """The design model (the regulator's)."""
        return self.regulator.params

    @property
    def reference(self):
        """The reference (the regulator's)."""
        return self.regulator.reference

    def law_params(self) -> np.ndarray:
        """Flat ``theta`` of :func:`orbit_transition_law`."""
        return self._theta

    def law_functions(self) -> tuple[Any, Any]:
        """:func:`orbit_transition_im_law` onto a regulator with an internal model, else
        :func:`orbit_transition_law`; no lane law (packs run it lane by lane)."""
        if self.regulator.Kz_coeffs is not None:
            return orbit_transition_im_law, None
        return orbit_transition_law, None

    def describe(self) -> str:
        """Human-readable listing (used by ``pendubot design``)."""
        return "\n".join([
            f"Transition onto the orbit: {self.duration:.4g} s from rest at the upright, "
            f"{self.t.size} knots (largest defect {self.defect:.2e}), max |u| "
            f"{np.max(np.abs(self.U)):.4g} N m, tracked by TVLQR; then:",
            self.regulator.describe()])
