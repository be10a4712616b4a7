"""A scenario (everything but the plant and the controller) and what counts as a successful run.

Campaigns, the robustness benchmark and the controller comparison run many simulations of
one :class:`Scenario`; it is a frozen value with a JSON form so that it can be stored next to
results, compared on resume and shipped to Dask workers.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar, Sequence

import numpy as np

from ..errors import PendubotError, array, choice, require_finite, require_positive, show
from ..io import read_toml
from ..model import Pendubot, PendubotParams, named_state
from ..reference import Exosystem
from ..simulation import DEFAULTS, Disturbance, simulate, simulate_batch, step_count
from ..simulation.kernel import METHODS

__all__ = ["Scenario", "SuccessCriteria", "SwingUpCriteria", "DISTURBANCES"]

#: Named disturbances a scenario can use.
DISTURBANCES = ("none", "paper")


@dataclass(frozen=True)
class Scenario:
    """Run settings shared by many simulations.

    Attributes
    ----------
    duration : float
        [s].
    dt : float
        Integration step [s].
    method : str
        ``"euler"`` or ``"rk4"``.
    x0 : tuple of 4 floats
        Initial state [rad, rad, rad/s, rad/s].
    amplitude : float
        Reference amplitude ``k`` [rad].
    omega : float
        Reference frequency ``a`` [rad/s].
    disturbance : str
        ``"none"`` or ``"paper"`` (:meth:`pendubot.Disturbance.paper`).
    imperfections : dict
        Keyword arguments of :class:`pendubot.simulation.Imperfections` (empty: ideal plant).
    """

    duration: float = DEFAULTS["duration"]
    dt: float = DEFAULTS["dt"]
    method: str = DEFAULTS["method"]
    x0: tuple[float, float, float, float] = DEFAULTS["x0"]
    amplitude: float = 1.0
    omega: float = 2 * math.pi / 5
    disturbance: str = "none"
    imperfections: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        step_count(self.duration, self.dt)
        object.__setattr__(self, "duration", float(self.duration))
        object.__setattr__(self, "dt", float(self.dt))
        x0 = array("x0 (q1, q2, dq1, dq2)", named_state(self.x0), shape=(4,))
        object.__setattr__(self, "x0", tuple(x0.tolist()))
        object.__setattr__(self, "amplitude", require_finite("amplitude", self.amplitude))
        object.__setattr__(self, "omega", require_positive("omega", self.omega))
        choice("disturbance", self.disturbance, DISTURBANCES)
        choice("method", self.method, tuple(METHODS))
        if not isinstance(self.imperfections, dict):
            raise PendubotError(f"imperfections must be a table of fields, got "
                                f"{show(self.imperfections)}")
        object.__setattr__(self, "imperfections", dict(self.imperfections))
        imp = self.imperfections_object()  # validate now, not in the middle of a campaign
        if imp is not None:
            imp.as_array(self.dt, step_count(self.duration, self.dt))

    def reference(self) -> Exosystem:
        """The scenario's sine reference."""
        return Exosystem.sine(self.amplitude, self.omega)

    def disturbance_object(self) -> Disturbance:
        """The :class:`Disturbance` named by ``disturbance``."""
        return Disturbance.paper() if self.disturbance == "paper" else Disturbance.none()

    def imperfections_object(self, seed: int | None = None):
        """The :class:`pendubot.simulation.Imperfections` of this scenario (None when ideal)."""
        if not self.imperfections and seed is None:
            return None
        from ..simulation import Imperfections

        kw = dict(self.imperfections)
        if seed is not None:
            kw["seed"] = seed
        return Imperfections.from_dict(kw)

    def simulate_kwargs(self, seed: int | None = None) -> dict[str, Any]:
        """Keyword arguments of :func:`pendubot.simulate` for this scenario."""
        kw: dict[str, Any] = dict(duration=self.duration, dt=self.dt, method=self.method,
                                  x0=self.x0, disturbance=self.disturbance_object())
        imp = self.imperfections_object(seed if self.imperfections else None)
        if imp is not None:
            kw["imperfections"] = imp
        return kw

    def run(self, plant: Pendubot, design, *, seed: int | None = None, record_every: int = 1):
        """One simulation of ``design`` on ``plant``; returns the :class:`Result`."""
        return simulate(plant, design, record_every=record_every, **self.simulate_kwargs(seed))

    def run_many(self, design, plants: Sequence[PendubotParams], seeds: Sequence[int], *,
                 disturbances: Sequence[Disturbance] | None = None,
                 imperfections: Sequence[dict] | None = None,
                 final_state: bool = False,
                 balance_sample: float | None = None,
                 lockstep: bool | None = None) -> list[dict[str, Any]]:
        """Metrics of one run per plant parameter set (same design), in order.

        All runs go through one call of :func:`pendubot.simulate_batch` (all cores, no
        trajectories kept).  ``disturbances`` and ``imperfections`` (dicts merged over the
        scenario's) optionally override the scenario per run; ``seeds`` seed each run's noise.
        ``final_state``: each dict gains ``"final_state"``, the state ``[q1, q2, dq1, dq2]``
        at the end of the run (None for a run that diverged), from a trajectory of two rows
        per run (no lockstep packs then).  ``balance_sample`` [s]: each dict gains
        ``"balanced_at"`` (:func:`pendubot.analysis.metrics.balanced_at` on the states
        recorded every ``balance_sample`` seconds; ``inf`` when not balanced at the end, None
        for a run that diverged).  ``lockstep``: as :func:`pendubot.simulate_batch`'s, ignored
        where the runs cannot be packed (trajectories recorded, RK4).
        """
        n = len(plants)
        if n == 0:
            return []
        from ..simulation import Imperfections

        per_imp = [dict(self.imperfections)] * n if imperfections is None else [
            {**self.imperfections, **d} for d in imperfections]
        imps = [Imperfections.from_dict({**d, "seed": sd}) for d, sd in zip(per_imp, seeds)]
        dists = [self.disturbance_object()] * n if disturbances is None else list(disturbances)
        n_steps = step_count(self.duration, self.dt)
        if final_state and balance_sample is not None:
            raise PendubotError("run_many records either the final state or the balance")
        every = (n_steps if final_state else None if balance_sample is None
                 else max(1, round(require_positive("balance_sample", balance_sample)
                                   / self.dt)))
        batch = simulate_batch([Pendubot(p) for p in plants], design, duration=self.duration,
                               dt=self.dt, method=self.method, x0=self.x0, disturbance=dists,
                               imperfections=imps, record_every=every,
                               lockstep=lockstep if every is None and self.method == "euler"
                               else None)
        out = [batch.run_metrics(i) for i in range(n)]
        if balance_sample is not None:
            from .metrics import balanced_at

            for i, m in enumerate(out):
                rows = batch.trajectories[i, :batch.n_rec[i]]
                m["balanced_at"] = (balanced_at(rows[:, 0], rows[:, 1], rows[:, 2])
                                    if m["status"] == "ok" else None)
        if final_state:  # rows k = 0 and k = n_steps; a diverged run has only the first
            for i, m in enumerate(out):
                last = batch.trajectories[i, batch.n_rec[i] - 1]
                m["final_state"] = (last[1:5].tolist() if m["status"] == "ok"
                                    and batch.n_rec[i] == 2 else None)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        d = asdict(self)
        d["x0"] = list(self.x0)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str = "scenario") -> "Scenario":
        """Inverse of :meth:`to_dict`; unknown keys are an error naming ``source``."""
        if not isinstance(d, dict):
            raise PendubotError(f"{source}: a scenario must be a table, got {show(d)}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(show(k) for k in d if k not in known)
        if unknown:
            raise PendubotError(f"{source}: unknown scenario key(s) {', '.join(unknown)}; "
                                f"known: {', '.join(sorted(known))}")
        if not isinstance(d.get("imperfections", {}), dict):
            raise PendubotError(f"{source}: imperfections must be a table")
        try:
            return cls(**d)
        except PendubotError as exc:
            raise PendubotError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "Scenario":
        """Read a scenario file (TOML).

        Top-level keys are fields, ``[imperfections]`` a table of
        :class:`pendubot.simulation.Imperfections` fields.  Example::

            duration = 20.0
            dt = 5e-5
            disturbance = "paper"
            [imperfections]
            torque_limit = 5.0        # N m
            controller_rate = 1000.0  # Hz
        """
        data = read_toml(path, "scenario")
        return cls.from_dict(data, source=str(path))

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed (``imperfections`` entries are merged)."""
        if "imperfections" in changes:
            changes["imperfections"] = {**self.imperfections, **changes["imperfections"]}
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class SwingUpCriteria:
    """When a swing-up run counts as a success (campaigns from hanging).

    A run succeeds when its status is ``"ok"`` and the arm is balanced
    (:func:`pendubot.analysis.metrics.balanced_at`: ``|q1 - pi/2|`` and ``|q2|``, modulo
    2 pi, below 0.05 rad from then to the end) within ``balanced_within`` seconds, judged on
    the states every ``balance_sample`` seconds.

    Attributes
    ----------
    balanced_within : float
        Latest balance time of a success [s] (default 4 s: the swing-up experiment's target).
    balance_sample : float
        Sampling of the recorded states [s].
    """

    #: Which runs these criteria judge (``MonteCarloSpec`` stores it).
    KIND: ClassVar[str] = "swingup"
    balanced_within: float = 4.0
    balance_sample: float = 0.01

    def __post_init__(self) -> None:
        require_positive("balanced_within", self.balanced_within)
        require_positive("balance_sample", self.balance_sample)

    def failure(self, metrics: dict[str, Any]) -> str | None:
        """``"diverged"``, ``"never balanced"``, ``"balanced too late"``, or None."""
        if metrics["status"] != "ok":
            return "diverged"
        t = metrics.get("balanced_at")
        if t is None or not np.isfinite(t):
            return "never balanced"
        if t > self.balanced_within:
            return "balanced too late"
        return None

    def success(self, metrics: dict[str, Any]) -> bool:
        """Apply the criteria to a run's metrics (with ``"balanced_at"``)."""
        return self.failure(metrics) is None


@dataclass(frozen=True)
class SuccessCriteria:
    """When a tracking run counts as a success (campaigns and the robustness benchmark).

    A run succeeds when its status is ``"ok"``, ``q1`` stays within ``[q1_min, q1_max]``,
    ``max |tau| <= max_torque`` and the mean ``|q2 - y_ref|`` over the second half of the run
    is below ``max_error``.

    Attributes
    ----------
    q1_min, q1_max : float
        Band for the shoulder angle [rad]; default the support of the paper's TS memberships,
        (-15 deg, 195 deg), where its design is valid.
    max_torque : float
        Torque limit [N m]; the default leaves room above the peak torque of the paper's TS
        law in the nominal run (the report's table has that peak).
    max_error : float
        Threshold on the second-half mean tracking error [rad]; the default is near the
        paper's own TS figure, 0.13, and above the nominal error of our TS design.
    """

    #: Which runs these criteria judge; tracking runs record no balance.
    KIND: ClassVar[str] = "tracking"
    balance_sample: ClassVar[float | None] = None
    q1_min: float = math.radians(-15.0)
    q1_max: float = math.radians(195.0)
    max_torque: float = 10.0
    max_error: float = 0.15

    def __post_init__(self) -> None:
        for name in ("q1_min", "q1_max"):
            require_finite(name, getattr(self, name))
        require_positive("max_torque", self.max_torque)
        require_positive("max_error", self.max_error)
        if self.q1_min >= self.q1_max:
            raise PendubotError("q1 band must have q1_min < q1_max")

    def q1_in_band(self, metrics: dict[str, Any]) -> bool:
        """``q1`` stayed within ``[q1_min, q1_max]`` over the run."""
        return bool(self.q1_min <= metrics["q1_min"] and metrics["q1_max"] <= self.q1_max)

    def bounded(self, metrics: dict[str, Any]) -> bool:
        """The run completed (status ``"ok"``) with ``q1`` in its band."""
        return metrics["status"] == "ok" and self.q1_in_band(metrics)

    def failure(self, metrics: dict[str, Any]) -> str | None:
        """Why a run fails the criteria (the first rule it breaks), or None if it succeeds:
        ``"diverged"``, ``"q1 out of band"``, ``"torque over limit"``, ``"error over threshold"``."""
        if metrics["status"] != "ok":
            return "diverged"
        if not self.q1_in_band(metrics):
            return "q1 out of band"
        if not metrics["max_abs_tau"] <= self.max_torque:
            return "torque over limit"
        err = metrics["mean_abs_error_second_half"]
        if not (np.isfinite(err) and err < self.max_error):
            return "error over threshold"
        return None

    def success(self, metrics: dict[str, Any]) -> bool:
        """Apply the criteria to a run's ``Result.metrics()``."""
        return self.failure(metrics) is None
