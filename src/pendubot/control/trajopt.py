r"""A trajectory-optimised swing-up with a time-varying LQR tracker along it.

**The trajectory** (direct collocation, Betts, *Practical Methods for Optimal Control*, 2nd
ed., SIAM 2010, sec. 4.6; Kelly, SIAM Review 59(4), 2017, sec. 3): ``N`` knots
``t_k = k h`` on ``[0, T]``, the states ``x_k`` and torques ``u_k`` the unknowns, eq. (2)
``dx/dt = f(x, u)`` imposed by the trapezoidal defects

    x_{k+1} - x_k - h/2 (f(x_k, u_k) + f(x_{k+1}, u_{k+1})) = 0,

``x_0`` the start (hanging at rest), ``x_{N-1}`` the upright at rest, ``|u_k| <= u_max``.
The cost is any smooth function of the run's integral criteria (:data:`CRITERIA`, by the
trapezoidal rule on the knots), e.g. a leaderboard's score formula
(:func:`pendubot.analysis.leaderboard.trajectory_cost`) or the default effort
(:func:`effort_cost`); solved by scipy's SLSQP with the analytic Jacobians of
eq. (2) (:meth:`pendubot.model.Pendubot.jacobians`).  A few durations ``T`` are tried and the
best cost kept.

**The tracker** (time-varying LQR; Tedrake, *Underactuated Robotics*, ch. "Trajectory
optimization", sec. on TVLQR): along the nominal ``x_0(t), u_0(t)`` (the knots joined by
cubic Hermite pieces with slopes ``f(x_k, u_k)``, the torque linear), ``-dP/dt = A'P + PA -
P B R^-1 B' P + Q`` backwards from ``P(T)`` (the balancing LQR's cost-to-go at the upright),
``K(t) = R^-1 B' P(t)``, and the law ``u = u_0(t) - K(t) (x - x_0(t))`` (angle errors wrapped),
saturated.  The tables hold ``t, x_0, u_0, K`` at the steps of ``table_dt``; the compiled law
interpolates them linearly (:func:`tvlqr_command`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .._jit import kernel
from ..errors import PendubotError, require_positive
from ..model import Pendubot, PendubotParams
from .state_feedback import wrap_angle

__all__ = ["CRITERIA", "GUESSES", "SwingUpTrajectory", "optimize_swingup", "tvlqr_tables",
           "tvlqr_table", "hermite_nominal", "DEFECT_TOL",
           "default_cache_dir",
           "tvlqr_command", "effort_cost", "TRACKER_Q", "TRACKER_R", "FORMAT"]

#: The integral criteria a cost reads, by the trapezoidal rule on the knots: the duration
#: ``T`` [s], the time "up" begins for good [s] (:func:`_up_time`), ``int |dq1 u| dt`` [J],
#: ``max |u|`` [N m], ``int |u| dt`` [N m s], ``int u^2 dt`` [N^2 m^2 s],
#: ``int (du/dt)^2 dt`` [N^2 m^2 / s], ``int |dq|^2 dt`` [rad^2/s].
CRITERIA = ("duration", "swingup_time", "energy", "max_tau", "integ_tau", "tau_cost", "tau_rate",
            "velocity_cost")
#: Weights of the tracker (TVLQR) along the trajectory: ``Q`` on ``[q1, q2, dq1, dq2]`` and
#: ``R`` on the torque (a design choice: see ``docs/swingup.md``).
TRACKER_Q = (10.0, 10.0, 1.0, 1.0)
TRACKER_R = 1.0
#: File format tag of :meth:`SwingUpTrajectory.save`.
FORMAT = "pendubot-swingup-trajectory-1"
_HALF_PI = 0.5 * math.pi
#: Largest collocation defect of an accepted trajectory (a state residual: rad, rad/s).
DEFECT_TOL = 1e-5
_SMOOTH = 1e-3  # epsilon of the smooth |.| = sqrt(. ^2 + eps^2) in the criteria
_UP = np.array([_HALF_PI, 0.0, 0.0, 0.0])
_HANGING = np.array([-_HALF_PI, 0.0, 0.0, 0.0])


def effort_cost(c: Mapping[str, float]) -> float:
    """The default cost: ``int u^2 dt + 0.01 int |dq|^2 dt + 1e-4 int (du/dt)^2 dt``."""
    return c["tau_cost"] + 0.01 * c["velocity_cost"] + 1e-4 * c["tau_rate"]


def hermite_nominal(plant: Pendubot, t: np.ndarray, X: np.ndarray, U: np.ndarray,
                    friction=(0.0, 0.0)) -> Callable[[Any], tuple[np.ndarray, np.ndarray]]:
    """Knots ``t`` (N,) [s], ``X`` (N, 4), ``U`` (N,) as a function of time: ``t`` (n,) ->
    the state (n, 4) and the torque (n,), cubic Hermite pieces through the knots with slopes
    ``f(x_k, u_k)`` (eq. (2) with viscous joint ``friction``), the torque linear; the end's
    after the last knot."""
    from scipy.interpolate import CubicHermiteSpline

    spline = CubicHermiteSpline(t, X, _knot_dynamics(plant, X, U, friction), axis=0)
    T = float(t[-1])

    def at(tq):
        tq = np.clip(np.asarray(tq, dtype=float), 0.0, T)
        return spline(tq), np.interp(tq, t, U)

    return at


# -- the collocation problem -------------------------------------------------------------------

def _knot_dynamics(plant: Pendubot, X: np.ndarray, U: np.ndarray,
                   friction=(0.0, 0.0)) -> np.ndarray:
    """``f(x_k, u_k)`` of eq. (2) with viscous joint ``friction``, shape (N, 4)."""
    return np.array([plant.dynamics(x, u, friction) for x, u in zip(X, U)])


def _knot_jacobians(plant: Pendubot, X: np.ndarray, U: np.ndarray, friction=(0.0, 0.0)):
    """The Jacobians ``A_k`` (N, 4, 4) and ``B_k`` (N, 4) of eq. (2) at the knots."""
    AB = [plant.jacobians(x, u, friction) for x, u in zip(X, U)]
    return np.array([a for a, _ in AB]), np.array([b[:, 0] for _, b in AB])


def _up_time(X: np.ndarray, h: float, params: PendubotParams):
    """When the end effector rises above ``0.9 (l1 + l2)`` for good [s] and its gradient
    w.r.t. ``X`` (N, 4): the last upward crossing of that height, ``l1 sin q1 + l2 sin(q1 +
    q2)`` (ours), interpolated linearly between the knots (the double_pendulum
    leaderboards' "up", ``shared/benchmarks/double-pendulum-leaderboard/README.md``); the
    duration when the plant has no ``l2`` or never dips below."""
    n = X.shape[0]
    grad = np.zeros_like(X)
    if params.l2 is None:
        return (n - 1) * h, grad
    l1, l2 = params.l1, params.l2
    q1, q12 = X[:, 0], X[:, 0] + X[:, 1]
    H = l1 * np.sin(q1) + l2 * np.sin(q12) - 0.9 * (l1 + l2)
    below = np.flatnonzero(H <= 0.0)
    if below.size == 0 or below[-1] == n - 1:
        return (n - 1) * h, grad
    j = int(below[-1])
    a = -H[j] / (H[j + 1] - H[j])  # the crossing at t_j + a h
    da_dHj = -H[j + 1] / (H[j + 1] - H[j]) ** 2
    da_dHk = H[j] / (H[j + 1] - H[j]) ** 2
    for k, da in ((j, da_dHj), (j + 1, da_dHk)):
        grad[k, 0] = h * da * (l1 * np.cos(q1[k]) + l2 * np.cos(q12[k]))
        grad[k, 1] = h * da * l2 * np.cos(q12[k])
    return (j + a) * h, grad


def _criteria(X: np.ndarray, U: np.ndarray, s: float, h: float, params: PendubotParams):
    """The criteria (dict) and their gradients w.r.t. ``X`` (N, 4), ``U`` (N,), ``s``."""
    n = U.size
    t_up, g_up = _up_time(X, h, params)
    w = np.full(n, h)
    w[0] = w[-1] = 0.5 * h
    dq1, dq = X[:, 2], X[:, 2:]
    a = np.sqrt((dq1 * U) ** 2 + _SMOOTH ** 2)
    b = np.sqrt(U ** 2 + _SMOOTH ** 2)
    du = np.diff(U)
    c = {"duration": (n - 1) * h, "swingup_time": t_up, "energy": float(w @ a), "max_tau": s,
         "integ_tau": float(w @ b), "tau_cost": float(w @ U ** 2), "tau_rate": float(du @ du / h),
         "velocity_cost": float(w @ np.sum(dq ** 2, axis=1))}
    zx, zu = np.zeros_like(X), np.zeros_like(U)
    g = {"duration": (zx, zu, 0.0), "swingup_time": (g_up, zu, 0.0)}
    gx = zx.copy()
    gx[:, 2] = w * dq1 * U ** 2 / a
    g["energy"] = (gx, w * U * dq1 ** 2 / a, 0.0)
    g["max_tau"] = (zx, zu, 1.0)
    g["integ_tau"] = (zx, w * U / b, 0.0)
    g["tau_cost"] = (zx, 2.0 * w * U, 0.0)
    gu = np.zeros(n)
    gu[1:] += 2.0 * du / h
    gu[:-1] -= 2.0 * du / h
    g["tau_rate"] = (zx, gu, 0.0)
    gx = zx.copy()
    gx[:, 2:] = 2.0 * w[:, None] * dq
    g["velocity_cost"] = (gx, zu, 0.0)
    return c, g


@dataclass(frozen=True, eq=False)
class _Collocation:
    """The collocation problem (module docstring) on ``z = [x_0 .. x_{N-1}, u_0 .. u_{N-1},
    s]`` (``s`` bounds ``|u_k|``: the max-torque criterion), with its analytic gradients; from
    ``x_start`` to ``x_end`` (the upright at rest for a swing-up), with viscous joint
    ``friction`` (b1, b2) [N m s/rad] in eq. (2)."""

    plant: Pendubot
    cost: Callable
    knots: int
    h: float
    x_start: np.ndarray
    x_end: np.ndarray = field(default_factory=lambda: _UP)
    friction: tuple[float, float] = (0.0, 0.0)

    @property
    def nz(self) -> int:
        return 5 * self.knots + 1

    def split(self, z):
        n = self.knots
        return z[:4 * n].reshape(n, 4), z[4 * n:5 * n], z[-1]

    def objective(self, z):
        """The cost and its gradient (the criteria's analytic gradients, ``d cost / d c_i``
        by central differences of the cost formula)."""
        n, nx = self.knots, 4 * self.knots
        X, U, s = self.split(z)
        c, g = _criteria(X, U, s, self.h, self.plant.params)
        f0 = self.cost(c)
        grad = np.zeros(self.nz)
        for name in CRITERIA:
            step = 1e-6 * max(1.0, abs(c[name]))
            hi, lo = dict(c), dict(c)
            hi[name] += step
            lo[name] -= step
            d = (self.cost(hi) - self.cost(lo)) / (2 * step)
            if d != 0.0:
                gx, gu, gs = g[name]
                grad[:nx] += d * gx.ravel()
                grad[nx:nx + n] += d * gu
                grad[-1] += d * gs
        return f0, grad

    def defects(self, z):
        """The trapezoidal defects (N-1, 4) flattened, then ``x_0 - x_start`` and
        ``x_{N-1} - x_end``."""
        X, U, _ = self.split(z)
        F = _knot_dynamics(self.plant, X, U, self.friction)
        d = X[1:] - X[:-1] - 0.5 * self.h * (F[1:] + F[:-1])
        return np.concatenate([d.ravel(), X[0] - self.x_start, X[-1] - self.x_end])

    def defects_jac(self, z):
        """Jacobian of :meth:`defects`, shape (4 (N-1) + 8, nz)."""
        n, nx, h = self.knots, 4 * self.knots, self.h
        X, U, _ = self.split(z)
        A, B = _knot_jacobians(self.plant, X, U, self.friction)
        J = np.zeros((4 * (n - 1) + 8, self.nz))
        eye = np.eye(4)
        for k in range(n - 1):
            r = slice(4 * k, 4 * k + 4)
            J[r, 4 * k:4 * k + 4] = -eye - 0.5 * h * A[k]
            J[r, 4 * k + 4:4 * k + 8] = eye - 0.5 * h * A[k + 1]
            J[r, nx + k] = -0.5 * h * B[k]
            J[r, nx + k + 1] = -0.5 * h * B[k + 1]
        m = 4 * (n - 1)
        J[m:m + 4, 0:4] = eye
        J[m + 4:m + 8, nx - 4:nx] = eye
        return J


def _solve(plant: Pendubot, cost: Callable, u_max: float, duration: float, knots: int,
           X0: np.ndarray, U0: np.ndarray, x_start: np.ndarray, max_iter: int,
           x_end: np.ndarray = _UP, friction=(0.0, 0.0)):
    """One SLSQP solve of the collocation problem (module docstring), from ``x_start`` to
    ``x_end``: the knots ``X`` (N, 4), torques ``U`` (N,), the cost, the largest defect and
    scipy's result."""
    from scipy.optimize import minimize
    from threadpoolctl import threadpool_limits

    n = knots
    nx = 4 * n
    prob = _Collocation(plant, cost, knots, duration / (knots - 1), x_start, x_end, friction)
    G = np.zeros((2 * n, prob.nz))  # s - u_k >= 0 and s + u_k >= 0
    G[:n, nx:nx + n] = -np.eye(n)
    G[n:, nx:nx + n] = np.eye(n)
    G[:, -1] = 1.0
    z0 = np.concatenate([X0.ravel(), U0, [max(float(np.max(np.abs(U0))), 1e-3)]])
    bounds = [(None, None)] * nx + [(-u_max, u_max)] * n + [(0.0, u_max)]
    with threadpool_limits(1):  # small dense algebra: BLAS threads only contend
        res = minimize(prob.objective, z0, jac=True, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "eq", "fun": prob.defects,
                                     "jac": prob.defects_jac},
                                    {"type": "ineq", "fun": lambda z: G @ z,
                                     "jac": lambda z: G}],
                       options={"maxiter": max_iter, "ftol": 1e-8})
    X, U, _ = prob.split(res.x)
    feasible = float(np.max(np.abs(prob.defects(res.x))))
    return X, U, float(res.fun), feasible, res


#: The first guesses :func:`optimize_swingup` can start from (:func:`_guess`).
GUESSES = ("direct", "backswing")
_BACKSWING = 1.0  # [rad] how far the backswing guess first swings the shoulder back


def _guess(kind: str, duration: float, knots: int, x_start: np.ndarray):
    """A first guess of the knots, the torques zero.  ``"direct"``: the angles along a cubic
    from the start to the upright (zero slope at both ends); ``"backswing"``: that cubic with
    a swing back first, ``q1`` less ``2 b sin^2(pi s) (1 - s)`` and ``q2`` along
    ``0.6 b sin(2 pi s) (1 - s)`` (``s = t / T``, ``b`` = 1 rad), the velocities their
    derivatives (so ``dq2`` is not zero at the start: the start's constraint fixes it).  A
    local solver finds the optimum near its guess: the two lead to different swing-ups."""
    t = np.linspace(0.0, duration, knots)
    s = t / duration
    r = s * s * (3 - 2 * s)
    dr = 6 * s * (1 - s) / duration
    X = np.empty((knots, 4))
    X[:, 0] = x_start[0] + (_HALF_PI - x_start[0]) * r
    X[:, 1] = x_start[1] * (1 - r)
    X[:, 2] = (_HALF_PI - x_start[0]) * dr
    X[:, 3] = -x_start[1] * dr
    if kind == "backswing":
        b, ps = _BACKSWING, math.pi * s
        X[:, 0] -= 2 * b * np.sin(ps) ** 2 * (1 - s)
        X[:, 1] += 0.6 * b * np.sin(2 * ps) * (1 - s)
        X[:, 2] -= 2 * b * (2 * math.pi * np.sin(ps) * np.cos(ps) * (1 - s)
                            - np.sin(ps) ** 2) / duration
        X[:, 3] += 0.6 * b * (2 * math.pi * np.cos(2 * ps) * (1 - s)
                              - np.sin(2 * ps)) / duration
    return X, np.zeros(knots)


@dataclass(frozen=True, eq=False)
class SwingUpTrajectory:
    """An optimised swing-up: the knots and what it was designed for.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Knot times [s] from 0 to the duration.
    X : ndarray, shape (N, 4)
        States at the knots ``[q1, q2, dq1, dq2]`` [rad, rad/s] (ours: upright ``q1 = pi/2``).
    U : ndarray, shape (N,)
        Shoulder torques at the knots [N m].
    params : PendubotParams
        The plant it was designed on.
    u_max : float
        Its torque bound [N m].
    cost_name : str
        Which cost it minimises (``effort``, ``leaderboard-v1``, ...).
    cost : float
        The cost's value.
    defect : float
        Largest collocation defect (the dynamics' residual at the solution).
    """

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    params: PendubotParams
    u_max: float
    cost_name: str
    cost: float
    defect: float

    @property
    def duration(self) -> float:
        """Its duration [s]."""
        return float(self.t[-1])

    def nominal(self) -> Callable[[Any], tuple[np.ndarray, np.ndarray]]:
        """The nominal trajectory as a function of time (:func:`hermite_nominal`)."""
        return hermite_nominal(Pendubot(self.params), self.t, self.X, self.U)

    def save(self, path: str | Path) -> Path:
        """Write it as ``.npz`` (the knots, the plant, ``u_max``, the cost) and return the path."""
        path = Path(path)
        meta = {"format": FORMAT, "params": self.params.to_dict(), "u_max": self.u_max,
                "cost_name": self.cost_name, "cost": self.cost, "defect": self.defect}
        tmp = path.with_name(path.name + ".part")
        with open(tmp, "wb") as fh:
            np.savez(fh, t=self.t, X=self.X, U=self.U, meta=json.dumps(meta))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path, *, params: PendubotParams | None = None,
             u_max: float | None = None) -> "SwingUpTrajectory":
        """Read a file of :meth:`save`; refuse one designed for another plant or torque limit
        than ``params`` / ``u_max`` (when given), naming the mismatch."""
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                t, X, U = (np.array(data[k], dtype=float) for k in ("t", "X", "U"))
        except (OSError, KeyError, ValueError) as exc:
            raise PendubotError(f"cannot read the swing-up trajectory {path}: {exc}") from None
        if meta.get("format") != FORMAT:
            raise PendubotError(f"{path} is not a pendubot swing-up trajectory ({FORMAT})")
        stored = PendubotParams.from_mapping(meta["params"], source=str(path))
        if params is not None:
            diff = [k for k, v in params.to_dict().items()
                    if k in meta["params"] and not math.isclose(v, meta["params"][k],
                                                                rel_tol=1e-12)]
            if diff:
                raise PendubotError(
                    f"the swing-up trajectory {path} was designed for another plant ("
                    + ", ".join(f"{k} = {meta['params'][k]:g} there, {getattr(params, k):g} "
                                f"here" for k in diff) + ")")
        if u_max is not None and not math.isclose(u_max, meta["u_max"], rel_tol=1e-12):
            raise PendubotError(f"the swing-up trajectory {path} was designed for a torque "
                                f"limit of {meta['u_max']:g} N m, not {u_max:g} N m")
        if not (t.ndim == 1 and X.shape == (t.size, 4) and U.shape == t.shape and t.size >= 3
                and np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
            raise PendubotError(f"the swing-up trajectory {path} is damaged (its arrays)")
        return cls(t, X, U, stored, float(meta["u_max"]), str(meta["cost_name"]),
                   float(meta["cost"]), float(meta["defect"]))


def _key(params: PendubotParams, u_max: float, cost_name: str, durations, knots: int,
         x_start, guesses) -> str:
    what = [FORMAT, params.to_dict(), u_max, cost_name, list(durations), knots,
            list(map(float, x_start))]
    if tuple(guesses) != ("direct",):  # the keys of the first designs stay valid
        what.append(list(guesses))
    text = json.dumps(what, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def default_cache_dir() -> Path:
    """Where designed trajectories are kept: ``$XDG_CACHE_HOME/pendubot/trajectories``
    (``~/.cache`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "pendubot" / "trajectories"


def optimize_swingup(plant: Pendubot, u_max: float, *, cost: Callable | None = None,
                     cost_name: str | None = None, durations=(2.0, 2.5, 3.0), knots: int = 81,
                     x_start=_HANGING, max_iter: int = 1500, guesses=("direct",),
                     cache: str | Path | None | bool = True) -> SwingUpTrajectory:
    """The best swing-up over ``durations`` (module docstring).

    Parameters
    ----------
    plant : Pendubot
    u_max : float
        Torque bound [N m].
    cost : callable, optional
        ``cost(criteria) -> float`` of a dict with the keys :data:`CRITERIA`; default
        :func:`effort_cost` (named ``effort``).  ``cost_name`` names it, in files and in the
        cache's key: a cost without a name is not cached (two would share a key).
    durations : sequence of float
        Durations tried [s].
    knots : int
        Knots per trajectory (>= 11).
    x_start : array_like, shape (4,)
        Start (hanging at rest by default).
    max_iter : int
        SLSQP iterations per duration and guess.
    guesses : sequence of str
        First guesses tried for each duration (:data:`GUESSES`).
    cache : True, a folder, or False (or None)
        Reuse and keep designs in :func:`default_cache_dir` (True) or this folder, keyed by
        the plant, ``u_max``, the cost's name, the durations, the knots and the start.

    Raises
    ------
    PendubotError
        When no duration gives a trajectory that satisfies eq. (2) and the torque bound.
    """
    u_max = require_positive("u_max", u_max)
    if cost is None:
        cost, cost_name = effort_cost, cost_name or "effort"
    elif cost_name is None:
        cache, cost_name = False, "unnamed"
    if not (isinstance(knots, int) and knots >= 11):
        raise PendubotError(f"knots must be an integer >= 11, got {knots!r}")
    durations = tuple(require_positive("duration", d) for d in durations)
    guesses = tuple(guesses)
    bad = [g for g in guesses if g not in GUESSES]
    if bad or not guesses:
        raise PendubotError(f"guesses must be some of {', '.join(GUESSES)}, got {guesses!r}")
    x_start = np.asarray(x_start, dtype=float)
    folder = (None if cache is False or cache is None else
              default_cache_dir() if cache is True else Path(cache))
    path = None
    if folder is not None:
        path = folder / f"{_key(plant.params, u_max, cost_name, durations, knots, x_start, guesses)}.npz"
        if path.exists():
            try:
                return SwingUpTrajectory.load(path, params=plant.params, u_max=u_max)
            except PendubotError:
                pass  # a damaged cache entry: design again
    best = None
    for duration, kind in ((d, g) for d in durations for g in guesses):
        X0, U0 = _guess(kind, duration, knots, x_start)
        X, U, f, defect, _ = _solve(plant, cost, u_max, duration, knots, X0, U0, x_start,
                                    max_iter)
        if defect < DEFECT_TOL and np.max(np.abs(U)) <= u_max * (1 + 1e-9):
            if best is None or f < best.cost:
                best = SwingUpTrajectory(np.linspace(0.0, duration, knots), X, U,
                                         plant.params, u_max, cost_name, f, defect)
    if best is None:
        need = plant.energy(_UP) - plant.energy(x_start)
        raise PendubotError(
            f"no swing-up trajectory found with |u| <= {u_max:g} N m in "
            f"{', '.join(f'{d:g}' for d in durations)} s: the swing-up must add {need:.3g} J, "
            f"and one swing (a half turn of the shoulder) adds at most pi u_max = "
            f"{math.pi * u_max:.3g} J, so it needs {max(1, math.ceil(need / (math.pi * u_max)))}"
            f" swing(s) or more ({need / max(1, math.ceil(need / (math.pi * u_max))):.3g} J "
            f"each); allow a longer duration or a larger torque limit")
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            best.save(path)
        except OSError:
            pass  # a cache that cannot be written is no error
    return best


# -- the tracker -----------------------------------------------------------------------------

def tvlqr_tables(plant: Pendubot, traj: SwingUpTrajectory, P_end: np.ndarray, *,
                 Q=TRACKER_Q, R: float = TRACKER_R, table_dt: float = 1e-3) -> np.ndarray:
    """The tracker's table along the swing-up ``traj`` (:func:`tvlqr_table`)."""
    return tvlqr_table(plant, traj.nominal(), traj.duration, P_end, Q=Q, R=R,
                       table_dt=table_dt)


def tvlqr_table(plant: Pendubot, nominal: Callable, duration: float, P_end: np.ndarray, *,
                Q=TRACKER_Q, R: float = TRACKER_R, table_dt: float = 1e-3,
                friction=(0.0, 0.0)) -> np.ndarray:
    """The tracker's table (module docstring) along ``nominal`` (:func:`hermite_nominal`) on
    ``[0, duration]`` [s], with viscous joint ``friction`` in the linearisation and the
    state weight ``Q`` a diagonal (4,) or a matrix (4, 4), shape
    (n, 9): rows ``[x_0 (4), u_0, K (4)]`` at ``t = j table_dt``, ``j = 0 .. n-1``, the last
    at the end.  ``P`` is symmetrised in the right-hand side, as in
    :func:`~pendubot.control.periodic_lqr.periodic_lqr`: the flow of an antisymmetric error
    is unstable backwards, and near a loss of controllability it swamps the sweep
    (``docs/robustness.md``)."""
    from scipy.integrate import solve_ivp

    Qm = np.asarray(Q, dtype=float)
    Qm = np.diag(Qm) if Qm.ndim == 1 else Qm
    T = float(duration)
    n = int(math.ceil(T / table_dt - 1e-9)) + 1
    tj = np.minimum(np.arange(n) * table_dt, T)

    def rhs(t, p):
        x, u = nominal([t])
        A, B = plant.jacobians(x[0], u[0], friction)
        P = p.reshape(4, 4)
        P = 0.5 * (P + P.T)
        PB = P @ B
        dP = -(A.T @ P + P @ A - PB @ PB.T / R + Qm)
        return dP.ravel()

    sol = solve_ivp(rhs, (T, 0.0), np.asarray(P_end, dtype=float).ravel(), t_eval=tj[::-1],
                    rtol=1e-8, atol=1e-10, method="LSODA")
    if not sol.success:
        raise PendubotError(f"the tracker's Riccati equation failed: {sol.message}")
    P = sol.y.T[::-1].reshape(n, 4, 4)
    x0, u0 = nominal(tj)
    table = np.empty((n, 9))
    table[:, :4] = x0
    table[:, 4] = u0
    for j in range(n):
        _, B = plant.jacobians(x0[j], u0[j], friction)
        table[j, 5:] = (B.T @ P[j])[0] / R
    return table


@kernel
def tvlqr_command(theta, off, t, x):
    """The tracker's command ``u_0(t) - K(t) (x - x_0(t))`` [N m] from the table at
    ``theta[off:]`` (``[n, table_dt]`` then ``n`` rows of :func:`tvlqr_tables`), the rows
    interpolated linearly in ``t``; angle errors wrapped to ``(-pi, pi]``."""
    n = int(theta[off])
    dt = theta[off + 1]
    s = t / dt
    j = int(s)
    if j >= n - 1:
        j = n - 2
    a = s - j
    if a > 1.0:
        a = 1.0
    r0 = off + 2 + 9 * j
    r1 = r0 + 9
    b = 1.0 - a
    e0 = wrap_angle(x[0] - (b * theta[r0] + a * theta[r1]))
    e1 = wrap_angle(x[1] - (b * theta[r0 + 1] + a * theta[r1 + 1]))
    e2 = x[2] - (b * theta[r0 + 2] + a * theta[r1 + 2])
    e3 = x[3] - (b * theta[r0 + 3] + a * theta[r1 + 3])
    u = b * theta[r0 + 4] + a * theta[r1 + 4]
    u -= (b * theta[r0 + 5] + a * theta[r1 + 5]) * e0
    u -= (b * theta[r0 + 6] + a * theta[r1 + 6]) * e1
    u -= (b * theta[r0 + 7] + a * theta[r1 + 7]) * e2
    u -= (b * theta[r0 + 8] + a * theta[r1 + 8]) * e3
    return u
