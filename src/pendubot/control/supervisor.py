r"""Swing up from hanging, catch, balance: the classic Pendubot experiment (Spong and Block 1995).

A supervisor with two modes, kept in the law state ``z[0]`` (0 swing-up, 1 balance):

* **swing-up**: the energy law of :mod:`pendubot.control.energy_swingup` (Fantoni, Lozano and
  Spong, IEEE TAC 45(4), 2000);
* **balance**: LQR at the upright, ``u = -K e`` with ``e = [wrap(q1 - pi/2), wrap(q2), dq1,
  dq2]`` (python-control's ``lqr`` on the linearisation of eq. (2) at ``(pi/2, 0, 0, 0)``).

The switch uses the LQR cost-to-go ``V(e) = e^T P e`` (``P`` the Riccati solution): catch when
``V < rho_in``, fall back to swing-up when ``V > rho_out`` (hysteresis, ``rho_out > rho_in``).
``rho_in`` estimates the region of attraction of the saturated LQR: the largest level set
whose boundary states all balance in a simulation (:func:`attraction_level`).  Every mode
saturates the command at ``u_max``.

**Then track** (``then="ts"``): once balanced for ``hold`` seconds, a third mode (``z[0] = 2``,
from ``z[2]``) hands over to the tracking law, on the reference whose sinusoidal modes are
scaled by an amplitude ramp from 0 to 1 over ``ramp_time`` seconds (:func:`ramp`), so the
tracker starts at its own upright operating point with no kick.  Only laws affine in the
exosystem state can follow a ramped reference (TS).  The sliding-mode and exact regulators
evaluate the reference's periodic orbit at its phase, which a ramped amplitude leaves; with
``then="smr"`` or ``"exact"`` the TS regulator is the **bridge**: it takes the arm onto the
full reference as above, and ``bridge_time`` seconds after the ramp's end a fourth mode
(``z[0] = 3``) hands over to the requested law, the state by then near its orbit (design
choice: the TS steady state is close to the exact orbit, so the hand-over needs no design
beyond the regulators' own; how close, and the hand-over's command:
``docs/design/control.md``, section "Swing-up supervisor", and ``docs/swingup.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from .._jit import called_kernel, kernel
from ..errors import PendubotError, require_number, require_positive
from ..model import Pendubot, PendubotParams, upright_angle_errors
from ..reference import Exosystem
from ._inputs import checked_options, design_inputs
from .base import ControllerDesign
from .energy_swingup import EnergySwingUp, energy_swingup_terms
from .state_feedback import wrap_angle
from .trajopt import (TRACKER_Q, TRACKER_R, SwingUpTrajectory, optimize_swingup,
                      tvlqr_command, tvlqr_tables)
from .exact import ExactRegulator, exact_law
from .sliding_mode_regulator import SlidingModeRegulator, smr_law
from .ts_fuzzy import TSFuzzyRegulator, ts_law

__all__ = ["SwingUpSupervisor", "supervisor_law", "supervisor_ts_law", "supervisor_smr_law",
           "supervisor_exact_law", "attraction_level", "balance_law",
           "ramp", "MODES", "DEFAULT_TORQUE_LIMIT", "SWINGUP_GAINS", "BALANCE_Q"]

#: Modes of the supervisor, as kept in ``z[0]`` (and recorded nowhere else).
MODES = ("swingup", "balance", "track", "final")
#: Torque limit [N m] of the design when none is given (the Table 1 swing-up experiment).
DEFAULT_TORQUE_LIMIT = 5.0
#: Default swing-up gains of :meth:`SwingUpSupervisor.design` and the LQR weights (design
#: choices: a grid search on Table 1 at 5 N m from hanging, scored by the time to balance
#: and the share of 40 plants with +-10 % parameters that balance within 10 s; see
#: ``docs/swingup.md``).  A soft LQR (small ``Q``) has the larger region of
#: attraction under the torque limit, which the catch needs more than a fast balance.
SWINGUP_GAINS = {"kE": 1.0, "kP": 10.0, "kV": 1.0, "kD_margin": 5.0}
BALANCE_Q = (0.1, 0.1, 0.01, 0.01)

_NE = 12  # energy law parameters: p (8), kE, kD, kP, kV
_IK = _NE  # K (4)
_IP = _IK + 4  # P (4 x 4, row-major)
_IRHO_IN = _IP + 16
_IRHO_OUT = _IRHO_IN + 1
_IUMAX = _IRHO_OUT + 1
_ITRAJ = _IUMAX + 1  # where the tracker table of a trajectory swing-up begins (0: none)
_NTHETA = _ITRAJ + 1
_IHOLD = _NTHETA  # with a tracker: balanced time before the hand-off [s]
_IRAMP = _NTHETA + 1  # the ramp's duration [s]
_IS = _NTHETA + 2  # the reference's sinusoidal modes (indices into w)
_IC = _NTHETA + 3
_IBRIDGE = _NTHETA + 4  # with a bridge: its time on the full reference [s]
_IFINAL = _NTHETA + 5  # where the final tracker's theta begins (0: no bridge)
_ITRACK = _NTHETA + 6  # the (bridge) TS tracker's theta from here
_SWING, _BALANCE, _TRACK, _FINAL = 0.0, 1.0, 2.0, 3.0
_HALF_PI = 0.5 * math.pi


@kernel
def _upright_error(x):
    """``e = [wrap(q1 - pi/2), wrap(q2), dq1, dq2]``: the state about the upright."""
    return wrap_angle(x[0] - _HALF_PI), wrap_angle(x[1]), x[2], x[3]


@kernel
def _cost_to_go(theta, e0, e1, e2, e3):
    """``V = e^T P e`` with ``P`` at ``theta[_IP:_IP + 16]`` (row-major)."""
    e = (e0, e1, e2, e3)
    v = 0.0
    for i in range(4):
        for j in range(4):
            v += e[i] * theta[_IP + 4 * i + j] * e[j]
    return v


@called_kernel
def _supervise(theta, t, x, trig, z):
    """Mode switch of swing-up (``z[0] = 0``) and balance (``z[0] = 1``, entered at ``z[1]``
    [s]) on ``V = e^T P e`` with hysteresis, and that mode's command (unsaturated) [N m]."""
    e0, e1, e2, e3 = _upright_error(x)
    v = _cost_to_go(theta, e0, e1, e2, e3)
    if z[0] == _SWING and v < theta[_IRHO_IN]:
        z[0] = _BALANCE
        z[1] = t
    elif z[0] == _BALANCE and v > theta[_IRHO_OUT]:
        z[0] = _SWING
    if z[0] == _BALANCE:
        return -(theta[_IK] * e0 + theta[_IK + 1] * e1 + theta[_IK + 2] * e2
                 + theta[_IK + 3] * e3)
    off = int(theta[_ITRAJ])
    if off > 0 and t <= theta[off + 1] * (theta[off] - 1.0):  # along the trajectory
        return tvlqr_command(theta, off, t, x)
    num, den = energy_swingup_terms(theta, x, trig)
    return -num / den


@kernel
def _saturate(theta, u):
    u_max = theta[_IUMAX]
    return min(max(u, -u_max), u_max)


@called_kernel
def supervisor_law(theta, t, x, trig, w, z, h):
    """Swing-up, catch and balance (module docstring): ``law(theta, t, x, trig, w, z, h)``
    [N m]; ``z[0]`` the mode, ``z[1]`` when balance began [s]; ``w, h`` unused."""
    return _saturate(theta, _supervise(theta, t, x, trig, z))


@kernel
def ramp(s):
    """The amplitude ramp of the hand-off: 0 for ``s <= 0``, ``3 s^2 - 2 s^3`` on ``[0, 1]``
    (the cubic with zero slope at both ends), 1 for ``s >= 1``."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * (3.0 - 2.0 * s)


@kernel
def _track_mode(theta, t, z):
    """Hand over (``z[0] = 2`` from ``z[2] = t``) once balanced for ``theta[_IHOLD]`` [s]; the
    ramp's value at ``t`` in the tracking mode, -1 before it."""
    if z[0] == _BALANCE and t - z[1] >= theta[_IHOLD]:
        z[0] = _TRACK
        z[2] = t
    if z[0] != _TRACK:
        return -1.0
    return ramp((t - z[2]) / theta[_IRAMP])


@kernel
def _turns_removed(x):
    """``x`` with whole turns taken out of the angles: ``q1`` in ``(-pi/2, 3 pi/2]``, ``q2`` in
    ``(-pi, pi]`` (a swing-up may leave a link some turns from where the tracker's model
    has it; sines and cosines are unchanged)."""
    e0, e1, _, _ = _upright_error(x)
    xr = np.empty(4)
    xr[0] = _HALF_PI + e0
    xr[1] = e1
    xr[2] = x[2]
    xr[3] = x[3]
    return xr


@called_kernel
def supervisor_ts_law(theta, t, x, trig, w, z, h):
    """:func:`supervisor_law`, then the TS regulator (:func:`pendubot.control.ts_fuzzy.ts_law`)
    on the reference whose sinusoidal modes ``w_s, w_c`` are scaled by :func:`ramp` from the
    hand-off (the constant modes are not: the law starts at its upright operating point),
    and on the state with whole turns removed (:func:`_turns_removed`)."""
    r = _track_mode(theta, t, z)
    if r < 0.0:
        return _saturate(theta, _supervise(theta, t, x, trig, z))
    wr = w.copy()
    wr[int(theta[_IS])] *= r
    wr[int(theta[_IC])] *= r
    return _saturate(theta, ts_law(theta[_ITRACK:], t, _turns_removed(x), trig, wr, z[3:], h))



@kernel
def _final_mode(theta, t, z):
    """Hand over from the bridge (``z[0] = 2``) to the final tracker (``z[0] = 3``) at
    ``bridge_time`` [s] after the ramp's end; whether the final tracker is on."""
    if z[0] == _TRACK and t - z[2] >= theta[_IRAMP] + theta[_IBRIDGE]:
        z[0] = _FINAL
    return z[0] == _FINAL


@called_kernel
def supervisor_smr_law(theta, t, x, trig, w, z, h):
    """:func:`supervisor_ts_law` (the bridge), then the sliding-mode regulator
    (:func:`pendubot.control.sliding_mode_regulator.smr_law`) on the full reference and the
    state with whole turns removed; its law state is ``z[3:]``."""
    if _final_mode(theta, t, z):
        th = theta[int(theta[_IFINAL]):]
        return _saturate(theta, smr_law(th, t, _turns_removed(x), trig, w, z[3:], h))
    return supervisor_ts_law(theta, t, x, trig, w, z, h)


@called_kernel
def supervisor_exact_law(theta, t, x, trig, w, z, h):
    """:func:`supervisor_ts_law` (the bridge), then the exact regulator
    (:func:`pendubot.control.exact.exact_law`) on the full reference and the state with
    whole turns removed."""
    if _final_mode(theta, t, z):
        th = theta[int(theta[_IFINAL]):]
        return _saturate(theta, exact_law(th, t, _turns_removed(x), trig, w, z[3:], h))
    return supervisor_ts_law(theta, t, x, trig, w, z, h)


def _trajectory_tracker(plant, u_max, P, trajectory, cost, cost_name, durations, knots,
                        tracker_Q, tracker_R, table_dt, cache, guesses):
    """The trajectory (loaded, checked, or optimised) and its tracker table."""
    if trajectory is None:
        traj = optimize_swingup(plant, u_max, cost=cost, cost_name=cost_name,
                                durations=durations, knots=knots, cache=cache,
                                guesses=guesses)
    elif isinstance(trajectory, SwingUpTrajectory):
        traj = trajectory
        if traj.params != plant.params or traj.u_max != u_max:
            raise PendubotError("the swing-up trajectory was designed for another plant or "
                                f"torque limit ({traj.u_max:g} N m; the design: {u_max:g} N m)")
    else:
        traj = SwingUpTrajectory.load(trajectory, params=plant.params, u_max=u_max)
    R = require_positive("tracker_R", tracker_R)
    return traj, tvlqr_tables(plant, traj, P, Q=tracker_Q, R=R,
                              table_dt=require_positive("table_dt", table_dt))


def _balance_gain(plant: Pendubot, Q, R: float) -> tuple[np.ndarray, np.ndarray]:
    """``K, P`` of python-control's ``lqr`` at the upright (``u = -K e``)."""
    import control as ct

    A, B = plant.linearize((_HALF_PI, 0.0, 0.0, 0.0))
    K, P, _ = ct.lqr(A, B, Q, R)
    return np.asarray(K, dtype=float).ravel(), np.asarray(P, dtype=float)


def balance_law(K, P, u_max: float, law=None):
    """A supervisor law held in its balance mode: ``u = sat(-K e, u_max)`` [N m], ``e`` the
    state about the upright (``rho_in = rho_out = inf``: it never leaves; ``P`` only enters
    the unused cost-to-go), as a :class:`~pendubot.control.user.NumbaLaw`.

    ``law`` is :func:`supervisor_law` (None) or one with a hand-off
    (:attr:`SwingUpSupervisor.THEN`), which then never hands over (``hold = inf``); ``theta``
    holds only the supervisor's own slots.  With zero gains (``u = 0``) its runs compile the
    loop that every design of ``law`` runs, as numba compiles for the argument types, not
    their values (:func:`pendubot.report.hanging.compile_loops`)."""
    from .user import NumbaLaw

    theta = np.zeros(_ITRACK)  # no swing-up, trajectory or tracker
    theta[_IK:_IK + 4] = np.ravel(K)
    theta[_IP:_IP + 16] = np.ravel(P)
    theta[_IRHO_IN] = theta[_IRHO_OUT] = theta[_IHOLD] = math.inf
    theta[_IUMAX] = u_max
    return NumbaLaw(supervisor_law if law is None else law, theta,
                    z0=(_BALANCE, 0.0, 0.0, 0.0), name="balance")


def attraction_level(plant: Pendubot, K, P, u_max: float, *, samples: int = 256,
                     horizon: float = 3.0, dt: float = 1e-3, tol: float = 0.05,
                     seed: int = 0) -> float:
    """An estimate of the saturated LQR's region of attraction as a level of ``e^T P e``.

    Bisection (on a log scale, 12 halvings from ``[1e-4, 1e4]``) for the largest ``c`` such
    that ``samples`` states on the ellipsoid ``e^T P e = c`` (directions drawn from ``seed``)
    all end within ``tol`` [rad, rad/s] of the upright after ``horizon`` [s] under
    ``u = sat(-K e, u_max)`` (Euler, ``dt``), in one compiled batch per level.  The batch
    runs :func:`supervisor_law` itself, held in its balance mode (:func:`balance_law`):
    the catch's own command, and no loop compiled for this estimate alone.

    An estimate, not a bound: other directions at the level found need not all balance (how
    many do on Table 1: ``docs/design/control.md``, section "Swing-up supervisor").

    Returns
    -------
    float
        The level ``c`` (0 when even ``1e-4`` fails).
    """
    from ..simulation import Imperfections, simulate_batch

    rng = np.random.default_rng(seed)
    d = rng.standard_normal((samples, 4))
    d /= np.sqrt(np.einsum("ni,ij,nj->n", d, P, d))[:, None]  # e^T P e = 1
    law = balance_law(K, P, u_max)
    imp = Imperfections(torque_limit=u_max)

    def holds(c: float) -> bool:
        x0 = d * math.sqrt(c) + np.array([_HALF_PI, 0.0, 0.0, 0.0])
        n = round(horizon / dt)
        res = simulate_batch(plant, law, duration=n * dt, dt=dt, x0=x0, imperfections=imp,
                             record_every=n)  # the first row and the last
        xf = res.trajectories[np.arange(samples), res.n_rec - 1, 1:5]
        e = np.column_stack([*upright_angle_errors(xf[:, 0], xf[:, 1]), xf[:, 2:]])
        return bool(np.all(np.isfinite(e)) and np.all(np.abs(e) < tol))

    lo, hi = math.log(1e-4), math.log(1e4)
    if not holds(math.exp(lo)):
        return 0.0
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if holds(math.exp(mid)):
            lo = mid
        else:
            hi = mid
    return math.exp(lo)


@dataclass(frozen=True, eq=False)
class SwingUpSupervisor(ControllerDesign):
    """Energy swing-up, then a catch and LQR balance at the upright (module docstring).

    Attributes
    ----------
    swingup : EnergySwingUp
        The swing-up design (its gains and design model).
    K : ndarray, shape (4,)
        Balance gain, ``u = -K e`` [N m per rad, rad/s].
    P : ndarray, shape (4, 4)
        LQR cost-to-go matrix of ``K``.
    rho_in, rho_out : float
        Catch and release levels of ``e^T P e`` (``0 < rho_in < rho_out``).
    u_max : float
        Torque limit of every mode [N m] (``inf``: none, as for a soft start).
    tracker : TSFuzzyRegulator, SlidingModeRegulator, ExactRegulator or None
        The tracking controller handed over to (None: balance to the end).
    bridge : TSFuzzyRegulator or None
        With a sliding-mode or exact tracker: the TS regulator that takes the arm onto the
        ramped reference first (module docstring); None otherwise.
    bridge_time : float
        With a bridge: its time on the full reference, after the ramp, before the hand-over
        to ``tracker`` [s].
    start : str
        The mode at ``t = 0`` (:data:`MODES`): ``"swingup"`` (from hanging), ``"balance"``
        (at the upright: the hand-off after ``hold``), or ``"track"`` (the **soft start** of
        a tracking controller from rest at the upright: the ramp from ``t = 0``, then the
        bridge for smr and exact).
    hold : float
        Balanced time before the hand-off [s].
    ramp_time : float
        Duration of the reference's amplitude ramp from the hand-off [s].
    reference : Exosystem
        The reference: with a tracker, the tracker's (taken from it); without, recorded as
        ``y_ref`` only.
    trajectory : SwingUpTrajectory or None
        With a trajectory swing-up, the optimised trajectory followed from ``t = 0``
        (:mod:`pendubot.control.trajopt`); the energy law then only takes over if the arm is
        not caught by the trajectory's end.
    table : ndarray, shape (n, 9), or None
        The trajectory's tracker (:func:`~pendubot.control.trajopt.tvlqr_tables`), rows at
        the steps of ``table_dt`` [s].
    table_dt : float
        Its row spacing [s].
    """

    NAME: ClassVar[str] = "swingup"
    LAW: ClassVar[Any] = supervisor_law
    #: ``then`` -> (the law, the design class it hands over to); "balance": none.  The
    #: laws that are not affine in the exosystem state (smr, exact) follow a TS bridge.
    THEN: ClassVar[dict] = {"balance": (supervisor_law, None),
                            "ts": (supervisor_ts_law, TSFuzzyRegulator),
                            "smr": (supervisor_smr_law, SlidingModeRegulator),
                            "exact": (supervisor_exact_law, ExactRegulator)}
    #: The swing-up laws :meth:`design` builds by name.
    SWINGUPS: ClassVar[tuple[str, ...]] = ("energy", "trajopt")

    swingup: EnergySwingUp
    K: np.ndarray
    P: np.ndarray
    rho_in: float
    rho_out: float
    u_max: float = DEFAULT_TORQUE_LIMIT
    tracker: ControllerDesign | None = None
    bridge: TSFuzzyRegulator | None = None
    bridge_time: float = 2.0
    start: str = "swingup"
    hold: float = 1.0
    ramp_time: float = 3.0
    reference: Exosystem = field(default_factory=Exosystem.sine)
    trajectory: SwingUpTrajectory | None = None
    table: np.ndarray | None = None
    table_dt: float = 1e-3

    @classmethod
    def trackers(cls) -> dict[str, type]:
        """The tracking designs the supervisor hands over to (and soft-starts), by name:
        the entries of :attr:`THEN` with a design class."""
        return {name: c for name, (_, c) in cls.THEN.items() if c is not None}

    @property
    def then(self) -> str:
        """What follows the balance: ``"balance"`` or the tracker's name."""
        return "balance" if self.tracker is None else self.tracker.NAME

    def law_functions(self) -> tuple[Any, Any]:
        """:func:`supervisor_law`, or the law with the hand-off to the tracker; no lane law."""
        return self.THEN[self.then][0], None

    def __post_init__(self) -> None:
        if not isinstance(self.swingup, EnergySwingUp):
            raise PendubotError(f"swingup must be an EnergySwingUp, got "
                                f"{type(self.swingup).__name__}")
        K = np.asarray(self.K, dtype=float).ravel()
        P = np.asarray(self.P, dtype=float)
        if K.shape != (4,) or P.shape != (4, 4) or not (np.all(np.isfinite(K))
                                                        and np.all(np.isfinite(P))):
            raise PendubotError("K must be 4 finite numbers and P a finite 4 x 4 matrix")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "P", P)
        rho_in = require_positive("rho_in", self.rho_in)
        rho_out = require_positive("rho_out", self.rho_out)
        if not rho_out > rho_in:
            raise PendubotError(f"rho_out = {rho_out:g} must exceed rho_in = {rho_in:g} "
                                f"(the hysteresis of the catch)")
        object.__setattr__(self, "rho_in", rho_in)
        object.__setattr__(self, "rho_out", rho_out)
        object.__setattr__(self, "u_max", require_number("u_max", self.u_max, minimum=0.0,
                                                         strict=True, allow_inf=True))
        if self.start not in MODES[:3]:
            raise PendubotError(f"start must be one of {', '.join(MODES[:3])}, got "
                                f"{self.start!r}")
        if self.start == "track" and self.tracker is None:
            raise PendubotError("start='track' needs a tracker (then = ts, smr or exact)")
        object.__setattr__(self, "hold", require_positive("hold", self.hold))
        object.__setattr__(self, "ramp_time", require_positive("ramp_time", self.ramp_time))
        if (self.trajectory is None) != (self.table is None):
            raise PendubotError("a trajectory swing-up needs both its trajectory and its "
                                "tracker table")
        if self.table is not None:
            table = np.ascontiguousarray(self.table, dtype=float)
            if table.ndim != 2 or table.shape[1] != 9 or table.shape[0] < 2 or not np.all(
                    np.isfinite(table)):
                raise PendubotError("the tracker table must be a finite (n >= 2, 9) array")
            object.__setattr__(self, "table", table)
            object.__setattr__(self, "table_dt", require_positive("table_dt", self.table_dt))
        if self.tracker is not None:
            kinds = set(self.trackers().values())
            if type(self.tracker) not in kinds:
                raise PendubotError(f"tracker must be one of {', '.join(sorted(k.__name__ for k in kinds))}, "
                                    f"got {type(self.tracker).__name__}")
            object.__setattr__(self, "reference", self.tracker.reference)  # the one it follows
        needs_bridge = self.tracker is not None and not isinstance(self.tracker,
                                                                   TSFuzzyRegulator)
        if needs_bridge != isinstance(self.bridge, TSFuzzyRegulator):
            raise PendubotError("a sliding-mode or exact tracker needs a TSFuzzyRegulator "
                                "bridge, and no other tracker takes one")
        if needs_bridge:
            if self.bridge.reference is not self.tracker.reference and not (
                    np.array_equal(self.bridge.reference.S, self.tracker.reference.S)
                    and np.array_equal(self.bridge.reference.Q, self.tracker.reference.Q)
                    and np.array_equal(self.bridge.reference.w0, self.tracker.reference.w0)):
                raise PendubotError("the bridge and the tracker must follow one reference")
            object.__setattr__(self, "bridge_time",
                               require_positive("bridge_time", self.bridge_time))

    @classmethod
    @checked_options
    def design(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
               u_max: float = DEFAULT_TORQUE_LIMIT, Q=None, R: float = 1.0,
               hysteresis: float = 2.0, swingup: str | EnergySwingUp = "energy",
               margin: float = 1.0, then: str = "balance", hold: float = 1.0,
               ramp_time: float = 3.0, bridge_time: float = 2.0, start: str = "swingup",
               trajectory: SwingUpTrajectory | str | None = None,
               cost=None, cost_name: str | None = None, durations=(1.5,), knots: int = 81,
               tracker_Q=TRACKER_Q, tracker_R: float = TRACKER_R,
               table_dt: float = 1e-3, cache: Any = True,
               guesses=("direct",)) -> "SwingUpSupervisor":
        """Design for ``plant`` (Table 1 when None).

        Parameters
        ----------
        plant : Pendubot, optional
        reference : Exosystem, optional
            Recorded as ``y_ref`` only.
        u_max : float
            Torque limit [N m] of both modes and of the attraction estimate.
        Q, R
            LQR weights (default ``Q = diag(BALANCE_Q)``, ``R = 1``).
        hysteresis : float
            ``rho_out = hysteresis * rho_in`` (> 1).
        swingup : {"energy", "trajopt"} or EnergySwingUp
            ``"energy"``: the energy law of :meth:`EnergySwingUp.design` for ``plant`` with
            :data:`SWINGUP_GAINS` (or the design given); ``"trajopt"``: first an optimised
            trajectory with its time-varying LQR (:mod:`pendubot.control.trajopt`), the
            energy law only if the arm is not caught by the trajectory's end.
        trajectory : SwingUpTrajectory or path, optional
            With ``"trajopt"``: the trajectory to follow (a file of
            :meth:`SwingUpTrajectory.save`, refused if designed for another plant or
            ``u_max``); designed by :func:`~pendubot.control.trajopt.optimize_swingup` when
            None.
        cost, cost_name, durations, knots, cache, guesses
            With ``"trajopt"`` and no ``trajectory``: the options of
            :func:`~pendubot.control.trajopt.optimize_swingup` (``cost`` None: its effort
            cost).
        tracker_Q, tracker_R, table_dt
            The trajectory's tracker (:func:`~pendubot.control.trajopt.tvlqr_tables`).
        margin : float
            ``rho_in = margin * attraction_level(...)`` (in ``(0, 1]``): the catch region
            inside the estimate.
        then : str
            ``"balance"`` (to the end) or a tracking controller of :attr:`THEN` (``"ts"``,
            ``"smr"``, ``"exact"``), designed for ``plant`` and ``reference`` with its
            defaults (smr and exact after a TS bridge, also so designed).
        hold, ramp_time, bridge_time : float
            Balanced time before the hand-off, the amplitude ramp's duration, and the
            bridge's time on the full reference before smr or exact take over [s].
        start : {"swingup", "balance", "track"}
            The mode at ``t = 0`` (:attr:`start`).
        """
        plant, reference = design_inputs(plant, reference)
        u_max = require_positive("u_max", u_max)
        if not (isinstance(hysteresis, (int, float)) and hysteresis > 1.0):
            raise PendubotError(f"hysteresis must be a number > 1, got {hysteresis!r}")
        if not (isinstance(margin, (int, float)) and 0.0 < margin <= 1.0):
            raise PendubotError(f"margin must be in (0, 1], got {margin!r}")
        Q = np.diag(BALANCE_Q) if Q is None else np.asarray(Q, dtype=float)
        K, P = _balance_gain(plant, Q, require_positive("R", R))
        level = attraction_level(plant, K, P, u_max)
        if level <= 0.0:
            raise PendubotError(f"the balancing LQR does not hold the upright with |u| <= "
                                f"{u_max:g} N m from any state tried")
        if then not in cls.THEN:
            from .registry import CONTROLLERS

            why = ("it is not a controller" if then not in CONTROLLERS else
                   "it is not one the supervisor hands over to")
            raise PendubotError(f"--then {then}: cannot follow the swing-up ({why}); use "
                                f"{' or '.join(cls.THEN)}")
        tracker_cls = cls.THEN[then][1]
        tracker = None if tracker_cls is None else tracker_cls.paper(plant, reference)
        bridge = (None if tracker_cls in (None, TSFuzzyRegulator) else
                  TSFuzzyRegulator.paper(plant, reference))
        rho_in = margin * level
        traj = table = None
        if isinstance(swingup, str):
            if swingup not in cls.SWINGUPS:
                raise PendubotError(f"swingup must be one of {', '.join(cls.SWINGUPS)} (or an "
                                    f"EnergySwingUp), got {swingup!r}")
            if swingup == "trajopt":
                traj, table = _trajectory_tracker(plant, u_max, P, trajectory, cost,
                                                  cost_name, durations, knots, tracker_Q,
                                                  tracker_R, table_dt, cache, guesses)
            elif trajectory is not None:
                raise PendubotError("a trajectory is followed only by swingup='trajopt'")
            swingup = EnergySwingUp.design(plant, **SWINGUP_GAINS)
        return cls(swingup=swingup, trajectory=traj, table=table, table_dt=table_dt,
                   K=K, P=P, rho_in=rho_in, rho_out=hysteresis * rho_in, u_max=u_max,
                   tracker=tracker, bridge=bridge, bridge_time=bridge_time, start=start,
                   hold=hold, ramp_time=ramp_time, reference=reference)

    paper = design

    @classmethod
    def soft_start(cls, tracker: ControllerDesign, *, ramp_time: float = 3.0,
                   bridge_time: float = 2.0, u_max: float = math.inf) -> "SwingUpSupervisor":
        """The soft start of ``tracker`` (a ts, smr or exact design, kept as it is) from rest
        at the upright: the supervisor in its track mode from ``t = 0`` (:attr:`start`), so
        the reference's amplitude ramps in over ``ramp_time`` [s] (the TS bridge first for
        smr and exact, ``bridge_time`` [s] after the ramp), with no start-up kick; the
        command saturated at ``u_max`` [N m] (none by default).  The swing-up and balance
        parts are designed for ``tracker``'s model as :meth:`design` does; they are not
        entered from this start."""
        name = getattr(tracker, "NAME", None)
        kinds = cls.trackers()
        if name not in kinds or not isinstance(tracker, kinds[name]):
            raise PendubotError(f"a soft start is built for {', '.join(kinds)} designs (the "
                                f"trackers the supervisor hands over to), got "
                                f"{type(tracker).__name__}")
        d = cls.design(Pendubot(tracker.params), tracker.reference, then=name, start="track",
                       ramp_time=ramp_time, bridge_time=bridge_time)
        return replace(d, tracker=tracker, u_max=u_max)

    @property
    def params(self) -> PendubotParams:
        """The design model (the swing-up's)."""
        return self.swingup.params

    def initial_law_state(self) -> np.ndarray:
        """``z`` at ``t = 0``: the mode :attr:`start` (entered at ``t = 0``), zeros else."""
        z = super().initial_law_state()
        z[0] = MODES.index(self.start)
        return z

    def law_params(self) -> np.ndarray:
        """``theta`` of the law: the swing-up's 12, ``K`` (4), ``P`` (16, row-major),
        ``rho_in``, ``rho_out``, ``u_max``, the table's offset (36 in all); with a tracker
        then ``hold``, ``ramp_time``, the indices of ``w``'s sine and cosine modes,
        ``bridge_time`` and the final tracker's offset (0 without a bridge), the TS
        tracker's (or the bridge's) and the final tracker's; with a trajectory, its table."""
        theta = np.concatenate([self.swingup.law_params(), self.K, self.P.ravel(),
                                [self.rho_in, self.rho_out, self.u_max, 0.0]])
        if self.tracker is not None:
            from .orbit import oscillator_modes

            i_s, i_c, _ = oscillator_modes(self.reference)
            ts = self.tracker if self.bridge is None else self.bridge
            theta = np.concatenate([theta, [self.hold, self.ramp_time, i_s, i_c, 0.0, 0.0],
                                    ts.law_params()])
            if self.bridge is not None:
                theta[_IBRIDGE] = self.bridge_time
                theta[_IFINAL] = theta.size
                theta = np.concatenate([theta, self.tracker.law_params()])
        if self.table is not None:
            theta[_ITRAJ] = theta.size
            theta = np.concatenate([theta, [self.table.shape[0], self.table_dt],
                                    self.table.ravel()])
        return theta

    def followed_reference(self, t, y_ref, t_handoff: float) -> np.ndarray:
        """The reference the tracker follows after a hand-off at ``t_handoff`` [s], from the
        recorded ``y_ref = Q w`` (shape of ``t``) [rad]: its sinusoidal part scaled by
        :func:`ramp` of ``(t - t_handoff) / ramp_time`` (0 before the hand-off), the constant
        modes' part ``y_c`` kept: ``y_c + ramp (y_ref - y_c)``."""
        from .orbit import oscillator_modes

        i_s, i_c, _ = oscillator_modes(self.reference)
        ref = self.reference
        y_c = float(ref.Q @ ref.w0 - ref.Q[i_s] * ref.w0[i_s] - ref.Q[i_c] * ref.w0[i_c])
        s = (np.asarray(t, dtype=float) - t_handoff) / self.ramp_time
        r = np.where(s >= 1.0, 1.0, 0.0)
        inside = (s > 0.0) & (s < 1.0)
        r[inside] = [ramp(float(v)) for v in s[inside]]
        return y_c + r * (np.asarray(y_ref, dtype=float) - y_c)

    def describe(self) -> str:
        if self.start == "track":
            return (f"soft start of {self.then}: the reference's amplitude ramped in from t = 0 "
                    f"over {self.ramp_time:g} s"
                    + ("" if self.bridge is None else
                       f" by the TS regulator, which hands over {self.bridge_time:g} s after "
                       f"the ramp")
                    + ("" if math.isinf(self.u_max) else f", |u| <= {self.u_max:g} N m"))
        k = ", ".join(f"{v:.4g}" for v in self.K)
        traj = "" if self.trajectory is None else (
            f"trajectory swing-up ({self.trajectory.duration:g} s, cost "
            f"{self.trajectory.cost_name}) with time-varying LQR, then ")
        return (f"swing-up supervisor: {traj}energy swing-up (kE {self.swingup.kE:g}, kD "
                f"{self.swingup.kD:.4g}, kP {self.swingup.kP:g}, kV {self.swingup.kV:g}), "
                f"LQR balance K = [{k}], catch at e'Pe < {self.rho_in:.4g}, release above "
                f"{self.rho_out:.4g}, |u| <= {self.u_max:g} N m"
                + ("" if self.tracker is None else
                   f"; then {self.then} after {self.hold:g} s balanced, the reference's "
                   f"amplitude ramped in over {self.ramp_time:g} s"
                   + ("" if self.bridge is None else
                      f" by the TS regulator, which hands over {self.bridge_time:g} s after "
                      f"the ramp")))
