"""One playground session: the closed loop a page watches, advanced by chunks.

A :class:`Session` holds the page's :class:`Settings`, the run so far (rows every
:data:`RECORD_EVERY` steps) and the loop that produces it.  ``advance(n_steps)`` runs the
compiled loop for one chunk and returns the new frames; a change of settings applies at once
and continues from the current state and time (a new *segment* of the run); ``files()``
builds ``trajectory.csv`` and ``metrics.json`` as ``pendubot simulate --out`` writes them
(:mod:`pendubot.runfiles`), in memory.

The step is the paper's, Euler with dt = 5e-5 s: a compiled closed-loop step costs well under
a microsecond (``make bench``), so a session in real time takes a small part of a core and no
coarser step is needed for the live view (``benchmarks/bench_serve.py`` keeps 20 sessions at
the frame rate).  Each segment runs on a :class:`pendubot.Simulator`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..control.base import ControllerDesign
from ..control.registry import CONTROLLERS, make_controller
from ..errors import PendubotError
from ..model import Pendubot, PendubotParams
from ..reference import Exosystem
from ..runfiles import design_settings, metrics_json, run_record, trajectory_csv
from ..simulation import Imperfections, Simulator
from .protocol import INITIAL_STATES

__all__ = ["Settings", "Session", "DesignCache", "DT", "RECORD_EVERY", "FRAME_EVERY",
           "MAX_RUN_TIME"]

#: Integration step [s] and method: the paper's (module docstring).
DT = 5e-5
METHOD = "euler"
#: Steps per recorded row: rows every 20 ms (the download's trajectory.csv).
RECORD_EVERY = 400
#: Recorded rows per frame sent to the page: every row, 50 frames per second.
FRAME_EVERY = 1
#: Longest run kept [s of simulated time]; the session stops there (reset to go on).
MAX_RUN_TIME = 300.0


@dataclass(frozen=True)
class Settings:
    """What a page can set (units and bounds in :data:`pendubot.serve.protocol.SETTINGS_SCHEMA`).

    The design always uses the Table 1 model; ``mismatch_param`` off by ``mismatch_percent``
    is the plant integrated (model mismatch).
    """

    controller: str = "ts"
    amplitude: float = 1.0
    period: float = 5.0
    initial: str = "upright"
    x0: tuple[float, float, float, float] = INITIAL_STATES["upright"]
    torque_limit: float | None = None
    torque_noise: float = 0.0
    angle_noise: float = 0.0
    input_delay: float = 0.0
    measurement_delay: float = 0.0
    controller_rate: float | None = None
    viscous_friction: tuple[float, float] = (0.0, 0.0)
    coulomb_friction: tuple[float, float] = (0.0, 0.0)
    mismatch_param: str = "m2"
    mismatch_percent: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (the ``settings`` of messages)."""
        d = dataclasses.asdict(self)
        for k in ("x0", "viscous_friction", "coulomb_friction"):
            d[k] = list(d[k])
        return d

    @property
    def omega(self) -> float:
        """Reference frequency ``2 pi / period`` [rad/s]."""
        return 2 * math.pi / self.period

    def start_state(self) -> tuple[float, float, float, float]:
        """Initial state of a reset [rad, rad, rad/s, rad/s]."""
        return self.x0 if self.initial == "custom" else INITIAL_STATES[self.initial]

    def plant(self) -> Pendubot:
        """The plant integrated: Table 1 with one parameter off by ``mismatch_percent``."""
        base = PendubotParams()
        if self.mismatch_percent == 0.0:
            return Pendubot(base)
        return Pendubot(base.scaled({self.mismatch_param: 1.0 + self.mismatch_percent / 100.0}))

    def imperfections(self) -> dict[str, Any]:
        """Keyword arguments of :class:`pendubot.Imperfections` that differ from ideal."""
        kw: dict[str, Any] = {}
        if self.torque_limit is not None:
            kw["torque_limit"] = self.torque_limit
        if self.torque_noise:
            kw["torque_noise"] = self.torque_noise
        if self.angle_noise:
            kw["angle_noise"] = (self.angle_noise, self.angle_noise)
        if self.input_delay:
            kw["input_delay"] = self.input_delay
        if self.measurement_delay:
            kw["measurement_delay"] = self.measurement_delay
        if self.controller_rate is not None:
            kw["controller_rate"] = self.controller_rate
        if any(self.viscous_friction):
            kw["viscous_friction"] = self.viscous_friction
        if any(self.coulomb_friction):
            kw["coulomb_friction"] = self.coulomb_friction
        return kw


class DesignCache:
    """Designs by (controller, amplitude, omega), built once and shared by every session.

    Designs are immutable values, so sharing them is safe; a build (seconds for ``exact``)
    happens in the caller's thread, one at a time.
    """

    def __init__(self, max_entries: int = 32) -> None:
        self._lock = threading.Lock()
        self._designs: dict[tuple[str, float, float], ControllerDesign] = {}
        self._max = max_entries

    def get(self, name: str, amplitude: float, omega: float) -> ControllerDesign:
        """The design ``name`` for Table 1 and ``amplitude sin(omega t)``; PendubotError if none."""
        key = (name, float(amplitude), float(omega))
        with self._lock:
            design = self._designs.get(key)
            if design is None:
                if name not in CONTROLLERS:
                    raise PendubotError(f"unknown controller {name!r}; known controllers: "
                                        f"{', '.join(CONTROLLERS)}")
                design = make_controller(name, Pendubot(), Exosystem.sine(amplitude, omega))
                if len(self._designs) >= self._max:
                    self._designs.pop(next(iter(self._designs)))
                self._designs[key] = design
            return design


def _reference_at(design: ControllerDesign, t: float) -> ControllerDesign:
    """``design`` with its exosystem started at ``w(t)``, so ``y_ref`` goes on from time ``t``.

    The gains depend on ``S`` and ``Q`` only, not on ``w0`` (section III-A: the regulator
    equations are solved for every ``w``), so only the reference is replaced.
    """
    ref = getattr(design, "reference", None)
    if not (dataclasses.is_dataclass(design) and isinstance(ref, Exosystem)):
        return design  # a design without an exosystem of its own: nothing to shift
    return dataclasses.replace(design, reference=Exosystem(ref.S, ref.Q, ref.w(t)))


class _MetricSums:
    """The metrics of :mod:`pendubot.simulation.result` over several pieces of one run.

    Sums, extrema and ``diverged_at`` combine exactly (each piece's metrics cover all of its
    steps); ``chattering`` misses the jump of ``u`` across a piece boundary, and
    ``mean_abs_error_second_half`` is taken from the recorded rows (every RECORD_EVERY steps).
    """

    def __init__(self) -> None:
        self.n = 0
        self.abs_e = self.e2 = self.energy = self.tv = 0.0
        self.max_e = self.max_tau = 0.0
        self.q1_min, self.q1_max = math.inf, -math.inf
        self.diverged_at: float | None = None

    def add(self, m: Mapping[str, Any], n: int, dt: float, t0: float) -> None:
        if n <= 0:
            return
        self.abs_e += m["mean_abs_error"] * n
        self.e2 += m["rms_error"] ** 2 * n
        self.max_e = max(self.max_e, m["max_abs_error"])
        self.max_tau = max(self.max_tau, m["max_abs_tau"])
        self.energy += m["control_energy"]
        self.tv += m["chattering"] * n * dt
        self.q1_min = min(self.q1_min, m["q1_min"])
        self.q1_max = max(self.q1_max, m["q1_max"])
        self.n += n
        if m["diverged_at"] is not None and self.diverged_at is None:
            self.diverged_at = t0 + m["diverged_at"]

    def metrics(self, rows: np.ndarray, dt: float) -> dict[str, Any]:
        n, nan = self.n, float("nan")
        half = rows[rows.shape[0] // 2:] if rows.shape[0] else rows
        return {
            "mean_abs_error": self.abs_e / n if n else nan,
            "rms_error": math.sqrt(self.e2 / n) if n else nan,
            "max_abs_error": self.max_e if n else nan,
            "max_abs_tau": self.max_tau if n else nan,
            "control_energy": self.energy,
            "chattering": self.tv / (n * dt) if n else nan,
            "q1_min": self.q1_min if n else nan,
            "q1_max": self.q1_max if n else nan,
            "mean_abs_error_second_half": float(np.mean(np.abs(half[:, 2] - half[:, 7])))
            if half.shape[0] else nan,
            "status": "ok" if self.diverged_at is None else "diverged",
            "diverged_at": self.diverged_at,
        }


class _SegmentLoop:
    """One segment of the run (fixed settings) on a :class:`pendubot.Simulator`.

    The simulator carries the law state, exosystem, noise generators, filters, delay line and
    accumulators from one chunk to the next, so a segment's chunks give the bits of one
    uninterrupted :func:`pendubot.simulate` run.  ``k0`` is the absolute step where the segment
    starts; its reference starts at ``w(k0 dt)``, so ``y_ref`` goes on across segments.
    """

    def __init__(self, plant: Pendubot, design: ControllerDesign, imperfections: dict[str, Any],
                 x0: tuple[float, ...], k0: int, seed: int) -> None:
        imp = Imperfections(**imperfections, seed=seed) if imperfections else None
        self.k0 = k0
        # Raises PendubotError for a bad configuration, before it replaces a good one.
        self.sim = Simulator(plant, _reference_at(design, k0 * DT), dt=DT, method=METHOD,
                             imperfections=imp, record_every=RECORD_EVERY,
                             x0=tuple(float(v) for v in x0))
        self._seen = 0      # rows of the segment already returned
        self._metrics: dict[str, Any] | None = None

    @property
    def k(self) -> int:
        return self.k0 + self.sim.steps

    @property
    def t(self) -> float:
        return self.k * DT

    @property
    def x(self) -> np.ndarray:
        return self.sim.x

    @property
    def status(self) -> str:
        return self.sim.status

    def push(self, amplitude: float, duration: float) -> None:
        self.sim.push(amplitude, duration)

    def advance(self, n: int) -> np.ndarray:
        """Run ``n`` steps (a multiple of RECORD_EVERY); the new rows (nrow, 8), absolute t.

        ``Simulator.result()`` copies the segment so far, so a chunk costs more as the segment
        grows (measured: ``docs/design/infrastructure.md``): hence rows every 20 ms and
        MAX_RUN_TIME.
        """
        self.sim.step(int(n))
        res = self.sim.result()
        self._metrics = res.metrics()
        table = res.table()
        table[:, 0] += self.k0 * DT
        # while running, the last row is the current state, recorded again by the next chunk
        new = table[self._seen:-1] if res.status == "ok" else table[self._seen:]
        self._seen += new.shape[0]
        return new

    def add_metrics(self, sums: "_MetricSums") -> None:
        """Add this segment's metrics (over all of its steps) to ``sums``."""
        if self._metrics is not None:
            sums.add(self._metrics, self.sim.steps, DT, self.k0 * DT)


class Session:
    """The run one page watches (module docstring).  Not thread-safe: one caller at a time.

    Parameters
    ----------
    designs : DesignCache
        Shared designs.
    settings : Settings, optional
        Initial settings (the paper's TS tracking by default).
    seed : int
        Seed of the noise streams (>= 0).
    """

    def __init__(self, designs: DesignCache, settings: Settings | None = None,
                 seed: int = 0) -> None:
        self._designs = designs
        self.settings = settings or Settings()
        self._seed = int(seed)
        self.reset()

    # -- state -------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self._loop.t

    @property
    def status(self) -> str:
        """``"ok"``, ``"diverged"`` or ``"limit"`` (MAX_RUN_TIME reached)."""
        if self._loop.status != "ok":
            return self._loop.status
        return "limit" if self.t >= MAX_RUN_TIME - 1e-9 else "ok"

    @property
    def can_run(self) -> bool:
        return self.status == "ok"

    def state(self) -> dict[str, Any]:
        """The ``state`` message (without ``running``, which the server adds)."""
        return {"t": self.t, "status": self.status, "diverged_at": self._all_sums().diverged_at,
                "settings": self.settings.to_dict(), "segments": len(self._segments)}

    # -- commands ----------------------------------------------------------------------------
    def _new_loop(self, settings: Settings, x0, k0: int) -> _SegmentLoop:
        design = self._designs.get(settings.controller, settings.amplitude, settings.omega)
        return _SegmentLoop(settings.plant(), design, settings.imperfections(), x0, k0,
                            self._seed * 1_000_003 + 7919 * len(self._segments))

    def reset(self) -> None:
        """Start again from the settings' initial state at t = 0."""
        self._segments: list[dict[str, Any]] = []
        self._rows: list[np.ndarray] = []
        self._n_rows = 0
        self._pushes: list[dict[str, float]] = []
        self._sums = _MetricSums()
        self._loop = self._new_loop(self.settings, self.settings.start_state(), 0)
        self._segments.append({"t_start": 0.0, "settings": self.settings.to_dict()})

    def update(self, changes: Mapping[str, Any]) -> None:
        """Apply checked setting changes (:func:`~pendubot.serve.protocol.validate_settings`).

        A change of ``initial`` or ``x0`` resets the run to that state; any other change goes
        on from the current state and time.  On a PendubotError nothing changes.
        """
        new = dataclasses.replace(self.settings, **changes)
        if new == self.settings:
            return
        if {"initial", "x0"} & set(changes) and new.start_state() != self.settings.start_state():
            old = self.settings
            self.settings = new
            try:
                self.reset()
            except PendubotError:
                self.settings = old
                self.reset()
                raise
            return
        if self._loop.status != "ok":
            raise PendubotError(f"the run has stopped ({self._loop.status}); reset to change "
                                "it")
        loop = self._new_loop(new, self._loop.x, self._loop.k)  # raises before any change
        # a push still under way goes on in the new segment
        for t_on, t_off, amp in self._active_pushes():
            loop.push(amp, t_off - self.t)
        self._loop.add_metrics(self._sums)
        self.settings, self._loop = new, loop
        self._segments.append({"t_start": self.t, "settings": new.to_dict()})

    def _all_sums(self) -> _MetricSums:
        """The metric sums of the closed segments and the current one."""
        sums = copy.deepcopy(self._sums)
        self._loop.add_metrics(sums)
        return sums

    def _active_pushes(self) -> list[tuple[float, float, float]]:
        return [(p["t"], p["t"] + p["duration"], p["amplitude"]) for p in self._pushes
                if p["t"] + p["duration"] > self.t + DT / 2]

    def push(self, amplitude: float, duration: float) -> None:
        """Add a shoulder torque pulse of ``amplitude`` [N m] for ``duration`` [s] from now."""
        self._loop.push(amplitude, duration)
        self._pushes.append({"t": self.t, "amplitude": amplitude, "duration": duration})

    def advance(self, n_steps: int) -> dict[str, list[float]]:
        """Run about ``n_steps`` steps (rounded to rows, cut at MAX_RUN_TIME); the new frames.

        Returns ``{"t", "q1", "q2", "tau", "y_ref"}``, lists of the frames (every
        FRAME_EVERY-th recorded row) reached in this chunk.
        """
        left = int(round((MAX_RUN_TIME - self.t) / DT))
        n = min(int(n_steps), left) // RECORD_EVERY * RECORD_EVERY
        if n <= 0 or not self.can_run:
            return {k: [] for k in ("t", "q1", "q2", "tau", "y_ref")}
        rows = self._loop.advance(n)
        first = self._n_rows
        self._rows.append(rows)
        self._n_rows += rows.shape[0]
        idx = np.arange(first, self._n_rows)
        f = rows[idx % FRAME_EVERY == 0]
        return {"t": f[:, 0].tolist(), "q1": f[:, 1].tolist(), "q2": f[:, 2].tolist(),
                "tau": f[:, 6].tolist(), "y_ref": f[:, 7].tolist()}

    # -- the run's files ---------------------------------------------------------------------
    def table(self) -> np.ndarray:
        """The run so far, shape (nrec, 8), columns of :data:`pendubot.runfiles.TRAJECTORY_COLUMNS`."""
        return np.concatenate(self._rows) if self._rows else np.empty((0, 8))

    def files(self) -> tuple[str, str]:
        """``(trajectory.csv, metrics.json)`` of the run so far, as ``pendubot simulate`` writes."""
        table = self.table()
        metrics = self._all_sums().metrics(table, DT)
        s = self.settings
        design = self._designs.get(s.controller, s.amplitude, s.omega)
        segments = []
        for i, seg in enumerate(self._segments):
            end = self._segments[i + 1]["t_start"] if i + 1 < len(self._segments) else self.t
            segments.append({**seg, "t_end": end})
        first = self._segments[0]["settings"]
        record = run_record(
            command="pendubot serve", argv=["pendubot", "serve"], metrics=metrics,
            config={"duration": self.t, "dt": DT, "method": METHOD,
                    "record_every": RECORD_EVERY, "x0": list(Settings(**{
                        **first, "x0": tuple(first["x0"])}).start_state()),
                    "disturbance": {"pushes": list(self._pushes)},
                    "imperfections": s.imperfections(), "controller": s.controller},
            controller={"name": design.NAME, "options": {}, "settings": design_settings(design)},
            scenario={"duration": self.t, "dt": DT, "method": METHOD,
                      "imperfections": s.imperfections()},
            params=PendubotParams().to_dict(), params_file=None,
            plant_params=s.plant().params.to_dict(), plant_params_file=None,
            reference={"kind": "sine", "amplitude": s.amplitude, "omega": s.omega,
                       "period": s.period},
            rows=table.shape[0],
            playground={"segments": segments, "pushes": list(self._pushes),
                        "note": "a playground run: the settings may change between segments; "
                                "the top-level controller, reference and imperfections are "
                                "the last segment's"})
        return trajectory_csv(table), metrics_json(record)
