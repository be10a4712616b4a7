r"""Batches: many independent closed-loop runs in one compiled, parallel loop (issue 3).

:func:`simulate_batch` validates every run as :func:`pendubot.simulate` does (the same
:func:`~pendubot.simulation.simulate.prepare_run`), packs the runs into arrays and calls
:func:`_run_batch`, a ``numba.prange`` loop over runs (threads without the GIL) whose body is
:func:`pendubot.simulation.kernel.run_closed_loop`, the very function a single run calls, or,
for batches that need none of the loop's imperfections (Euler, no trajectories, at most a
torque limit), :func:`_run_packs`, the same over lockstep packs of ``LANES`` runs whose plant
and TS law are vectorized across the runs (:mod:`pendubot.simulation.pack`).  Either way a
run of a batch equals the single run of the same scenario bit for bit, whatever the batch
size, order, packing or number of threads: a run depends only on its own inputs, its noise
only on its own seed (:mod:`pendubot.simulation.imperfections`).

Memory: the per-run metrics live in an accumulator array of shape ``(N, N_ACC)``; trajectories
(``(N, n // record_every + 1, N_REC)`` floats) are kept only when ``record_every`` is given.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numba import prange

from .._jit import parallel_kernel
from ..control.base import ControllerDesign
from ..errors import PendubotError, integer, require_memory
from ..model import Pendubot
from . import kernel as _k
from .disturbance import Disturbance
from .imperfections import Imperfections
from .pack import LANES, pack_eligible, run_pack
from .result import METRIC_NAMES, Result, metrics_from_accumulators
from .simulate import DEFAULTS, ROW_BYTES, _record_every, prepare_run, result_from_arrays, step_count

#: Memory one run of a batch takes besides its trajectory: its validated setup with its
#: configuration record (4.3 kB, measured with tracemalloc), its rows of the packed arrays and
#: its metrics dict (under 2 kB); about twice that for margin.
BATCH_RUN_BYTES = 12_000

__all__ = ["simulate_batch", "BatchResult"]


@parallel_kernel
def _run_batch(P, law_id, Theta, Z0, w0, Phi, Q, X0, dt, n_steps, method, Pulses, max_speed,
               Imp, Rng, record_every, Rec, Acc, Out):
    """Run ``N = P.shape[0]`` independent closed loops in parallel (``numba.prange``).

    Parameters
    ----------
    P : (N, 8) float64
        Plant parameters per run.
    law_id : int
        The law every run uses.
    Theta : (1 or N, ntheta) float64
        Law parameters, shared (one row) or per run.
    Z0 : (1 or N, NZ) float64
        Initial law states, shared or per run.
    w0 : (nw,), Phi : (nw, nw), Q : (nw,)
        The shared exosystem.
    X0 : (N, 4) float64
        Initial states.
    dt : float
        Step [s].
    n_steps : int
        Steps per run.
    method : int
        Integrator id.
    Pulses : (N, npulse, 3) float64
        Disturbance pulses per run (padded with never-active rows).
    max_speed : float
        Divergence threshold [rad/s].
    Imp : (N, N_IMP) float64
        Imperfections per run.
    Rng : (N, 2, 4) uint64
        Generator states per run (advanced in place).
    record_every : int
        Decimation of the trajectories.
    Rec : (N, nrec, N_REC) float64
        Trajectories (``nrec = 0`` to record none).
    Acc : (N, N_ACC) float64
        Output accumulators per run.
    Out : (N, 3) int64
        Output ``n_rec, status, k_div`` per run.
    """
    n = P.shape[0]
    shared_theta = Theta.shape[0] == 1
    shared_z = Z0.shape[0] == 1
    for i in prange(n):
        it = i - i if shared_theta else i  # (i - i keeps the index's integer type)
        iz = i - i if shared_z else i
        n_rec, status, k_div = _k.run_closed_loop(
            P[i], law_id, Theta[it], Z0[iz], w0, Phi, Q, X0[i], dt, n_steps, method, Pulses[i],
            max_speed, Imp[i], Rng[i], record_every, Rec[i], Acc[i])
        Out[i, 0] = n_rec
        Out[i, 1] = status
        Out[i, 2] = k_div


@parallel_kernel
def _run_packs(P, law_id, Theta, Z0, w0, Phi, Q, X0, dt, n_steps, Pulses, max_speed, Imp, Acc,
               Out):
    """The runs of :func:`_run_batch` (same arguments, no trajectories) in packs of
    ``LANES`` lockstep lanes (:func:`pendubot.simulation.pack.run_pack`), the packs in parallel;
    the last pack's spare lanes repeat its first run."""
    n = P.shape[0]
    for j in prange((n + LANES - 1) // LANES):
        first = j * LANES
        count = min(LANES, n - first)
        runs = np.empty(LANES, dtype=np.int64)
        for lane in range(LANES):
            runs[lane] = first + lane if lane < count else first
        run_pack(runs, count, P, law_id, Theta, Z0, w0, Phi, Q, X0, dt, n_steps, Pulses,
                 max_speed, Imp, Acc, Out)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Outcome of :func:`simulate_batch`: per-run metrics, and trajectories if asked for.

    Attributes
    ----------
    metrics : dict of str to ndarray
        Every metric of :data:`pendubot.simulation.METRIC_NAMES`, shape ``(N,)``: floats
        (``nan`` where undefined; ``diverged_at`` is ``nan`` for a run that did not diverge),
        ``status`` as strings ``"ok"``/``"diverged"``.
    dt : float
        Integration step [s].
    record_every : int or None
        Decimation of the trajectories; None if none were kept.
    trajectories : ndarray, (N, nrec, N_REC), or None
        Recorded rows per run (columns ``REC_COLUMNS`` of :mod:`pendubot.simulation.kernel`);
        run ``i`` holds ``n_rec[i]`` valid rows.
    n_rec : ndarray of int, (N,)
        Valid rows per run.
    configs : tuple of dict
        Each run's configuration (as ``Result.config``).
    lockstep : bool
        True if the runs went in lockstep packs (:mod:`pendubot.simulation.pack`).
    """

    metrics: dict
    dt: float
    record_every: int | None
    trajectories: np.ndarray | None
    n_rec: np.ndarray
    configs: tuple
    lockstep: bool = False
    _metric_dicts: tuple = field(default=(), repr=False)

    def __len__(self) -> int:
        return len(self.configs)

    @property
    def status(self) -> np.ndarray:
        """``"ok"`` or ``"diverged"`` per run, shape (N,)."""
        return self.metrics["status"]

    @property
    def ok(self) -> np.ndarray:
        """True where a run reached its end, shape (N,) bool."""
        return self.metrics["status"] == "ok"

    def run_metrics(self, i: int) -> dict[str, Any]:
        """Metrics of run ``i`` as :meth:`Result.metrics` gives them."""
        return dict(self._metric_dicts[i])

    def result(self, i: int) -> Result:
        """Run ``i`` as a :class:`Result` (empty trajectory arrays without ``record_every``)."""
        if not -len(self) <= i < len(self):
            raise PendubotError(f"run index {i} out of range for a batch of {len(self)}")
        i = i % len(self)
        if self.trajectories is None:
            rec = np.empty((0, _k.N_REC))
        else:
            rec = self.trajectories[i, : self.n_rec[i]]
        m = self._metric_dicts[i]
        res = result_from_arrays(rec, np.zeros(_k.N_ACC), _k.STATUS_OK, -1, self.dt,
                                 self.configs[i])
        return dataclasses.replace(res, status=m["status"], diverged_at=m["diverged_at"],
                                   _metrics=dict(m))


def _per_run(name: str, value: Any, kinds: tuple[type, ...]) -> list | None:
    """``value`` as a list if it is a sequence of ``kinds`` (per-run values), else None."""
    if isinstance(value, kinds) or value is None:
        return None
    if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, (str, bytes)):
        return list(value)
    names = " or ".join(k.__name__ for k in kinds)
    raise PendubotError(f"{name} must be a {names} or a sequence of them, got "
                        f"{type(value).__name__}")


def simulate_batch(plants: Pendubot | Sequence[Pendubot],
                   controller: ControllerDesign | Sequence[ControllerDesign],
                   duration: float = DEFAULTS["duration"], dt: float = DEFAULTS["dt"],
                   method: str = DEFAULTS["method"], x0=DEFAULTS["x0"],
                   disturbance: Disturbance | Sequence[Disturbance] | None = None,
                   imperfections: Imperfections | Sequence[Imperfections] | None = None,
                   seeds: Sequence[int] | None = None, runs: int | None = None,
                   record_every: int | None = None, max_speed: float = DEFAULTS["max_speed"],
                   threads: int | None = None, lockstep: bool | None = None) -> BatchResult:
    """Run ``N`` independent closed loops in one compiled parallel loop.

    Every per-run argument takes one value (shared by all runs) or a sequence of ``N``; ``N``
    is their common length (or ``runs``).  Run ``i`` equals
    ``simulate(plants[i], controller[i], ..., imperfections=imperfections[i])`` bit for bit.

    Parameters
    ----------
    plants : Pendubot or sequence of Pendubot
        Plant per run (model mismatch: it may differ from the design model).
    controller : ControllerDesign or sequence of ControllerDesign
        One shared design, or one per run (then all of the same kind, with equal law
        parameter lengths and one shared reference).
    duration, dt, method, max_speed
        As in :func:`pendubot.simulate`, shared by all runs.
    x0 : array_like, (4,) or (N, 4)
        Initial state(s) [rad, rad, rad/s, rad/s].
    disturbance : Disturbance or sequence, optional
        Shoulder-torque pulses per run.
    imperfections : Imperfections or sequence, optional
        Imperfections per run (each with its own seed).
    seeds : sequence of int, optional
        Seeds per run, replacing the ``seed`` of the imperfections.
    runs : int, optional
        ``N`` when no argument is a sequence.
    record_every : int, optional
        Keep every ``record_every``-th step of each run's trajectory; None keeps none (memory
        independent of ``duration``).
    threads : int, optional
        Threads to use (``numba.set_num_threads``; default all).
    lockstep : bool, optional
        Run the batch in packs of ``LANES`` = 32 runs stepped together, the plant vectorized
        across them (:mod:`pendubot.simulation.pack`): about twice the throughput, the same
        bits.  Possible for Euler runs without trajectories whose only imperfection is the
        torque limit.  None (default) packs such batches of at least ``LANES`` runs; True
        packs a smaller one too (and refuses a batch that cannot be packed); False never packs.

    Returns
    -------
    BatchResult
    """
    plant_list = _per_run("plants", plants, (Pendubot,))
    ctrl_list = _per_run("controller", controller, (ControllerDesign,))
    dist_list = _per_run("disturbance", disturbance, (Disturbance,))
    imp_list = _per_run("imperfections", imperfections, (Imperfections,))
    seed_list = None if seeds is None else list(np.asarray(seeds, dtype=object).ravel())
    x0_arr = np.asarray(x0, dtype=object)
    x0_list = list(x0) if x0_arr.ndim == 2 else None
    lengths = {name: len(v) for name, v in (("plants", plant_list), ("controller", ctrl_list),
                                             ("disturbance", dist_list),
                                             ("imperfections", imp_list), ("seeds", seed_list),
                                             ("x0", x0_list)) if v is not None}
    if runs is not None:
        lengths["runs"] = integer("runs", runs)
    if len(set(lengths.values())) > 1:
        raise PendubotError("per-run arguments have different lengths: "
                            + ", ".join(f"{k} {v}" for k, v in lengths.items()))
    n_runs = next(iter(lengths.values())) if lengths else 1
    if n_runs < 1:
        raise PendubotError("a batch needs at least one run")
    r = None if record_every is None else _record_every(record_every)
    # Refuse a batch that cannot fit before building any of it (each run's validated setup
    # and arrays take about BATCH_RUN_BYTES; trajectories come on top).
    n_steps = step_count(duration, dt)
    rows = 0 if r is None else n_steps // r + 1
    require_memory(f"a batch of {n_runs} runs", n_runs * (BATCH_RUN_BYTES + rows * ROW_BYTES),
                   "split it into smaller batches" + ("" if r is None else
                                                      " or record fewer rows (record_every)"))
    if threads is not None:
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not (
                1 <= threads <= numba.config.NUMBA_NUM_THREADS):
            raise PendubotError(f"threads must be a whole number from 1 to "
                                f"{numba.config.NUMBA_NUM_THREADS}, got {threads!r}")

    pick = lambda lst, one, i: one if lst is None else lst[i]  # noqa: E731
    designs = [pick(ctrl_list, controller, i) for i in range(n_runs)]
    setups = []
    for i in range(n_runs):
        imp = pick(imp_list, imperfections, i)
        if seed_list is not None:
            imp = Imperfections() if imp is None else imp
            if not isinstance(imp, Imperfections):
                raise PendubotError("imperfections must be an Imperfections")
            imp = dataclasses.replace(imp, seed=seed_list[i])
        try:
            setups.append(prepare_run(pick(plant_list, plants, i), designs[i], duration, dt,
                                      method, pick(x0_list, x0, i), pick(dist_list, disturbance, i),
                                      imp, max_speed, r))
        except PendubotError as exc:
            raise PendubotError(f"run {i}: {exc}" if n_runs > 1 else str(exc)) from None

    first = designs[0]
    ref = first.reference
    if ctrl_list is None:
        theta = first.law_params()[None, :]
        z0 = first.initial_law_state()[None, :]
    else:
        for i, d in enumerate(designs):
            if d.LAW_ID != first.LAW_ID:
                raise PendubotError(f"run {i}: every controller of a batch must be of one kind "
                                    f"({first.NAME}), got {d.NAME}")
            if d.law_params().shape != first.law_params().shape:
                raise PendubotError(f"run {i}: law parameter arrays of a batch must have one "
                                    "length (same number of rules)")
            dr = d.reference
            if not (np.array_equal(dr.S, ref.S) and np.array_equal(dr.Q, ref.Q)
                    and np.array_equal(dr.w0, ref.w0)):
                raise PendubotError(f"run {i}: the controllers of a batch must share one reference")
        theta = np.stack([d.law_params() for d in designs])
        z0 = np.stack([d.initial_law_state() for d in designs])

    s0 = setups[0]
    n, dt_f = s0.n_steps, s0.dt
    P = np.stack([pick(plant_list, plants, i).p for i in range(n_runs)])
    X0 = np.stack([s.x0 for s in setups])
    npulse = max(s.pulses.shape[0] for s in setups)
    Pulses = np.zeros((n_runs, npulse, 3))  # padding rows [0, 0, 0] are never active
    for i, s in enumerate(setups):
        Pulses[i, : s.pulses.shape[0]] = s.pulses
    Imp = np.stack([s.imp for s in setups])
    Rng = np.stack([s.rng for s in setups])
    nrec = 0 if r is None else n // r + 1
    r_loop = 1 if r is None else min(r, n + 1)  # the same rows; a count the loop can hold
    Rec = np.empty((n_runs, nrec, _k.N_REC))
    Acc = np.zeros((n_runs, _k.N_ACC))
    Out = np.zeros((n_runs, 3), dtype=np.int64)
    packable = pack_eligible(Imp, s0.method, r is not None)
    if lockstep is None:
        packed = packable and n_runs >= LANES
    elif lockstep is True or lockstep is False:
        if lockstep and not packable:
            raise PendubotError("lockstep packs need the Euler method, no record_every and no "
                                "imperfection but torque_limit")
        packed = lockstep
    else:
        raise PendubotError(f"lockstep must be True, False or None, got {lockstep!r}")

    old_threads = numba.get_num_threads()
    try:
        if threads is not None:
            numba.set_num_threads(int(threads))
        # Compile the per-run function by a call from Python that does nothing first: compiled
        # on its first call from inside the parallel kernel it takes 3-4 times longer
        # (measured: 132 s against 38 s).
        theta_c, z0_c = np.ascontiguousarray(theta), np.ascontiguousarray(z0)
        Phi, w0 = ref.transition(dt_f), ref.w0.copy()
        if packed:
            run_pack(np.zeros(LANES, dtype=np.int64), 0, P, first.LAW_ID, theta_c, z0_c, w0, Phi,
                     ref.Q.copy(), X0, dt_f, 0, Pulses, s0.max_speed, Imp, Acc, Out)
        else:
            _k.run_closed_loop(P[0], first.LAW_ID, theta_c[0], z0_c[0], w0, Phi, ref.Q.copy(),
                               X0[0], dt_f, 0, s0.method, Pulses[0], s0.max_speed, Imp[0],
                               Rng[0].copy(), r_loop, Rec[0].copy(),
                               Acc[0].copy())
        with numba.parallel_chunksize(1):
            if packed:
                _run_packs(P, first.LAW_ID, theta_c, z0_c, w0, Phi, ref.Q.copy(), X0, dt_f, n,
                           Pulses, s0.max_speed, Imp, Acc, Out)
            else:
                _run_batch(P, first.LAW_ID, theta_c, z0_c, w0, Phi, ref.Q.copy(), X0, dt_f, n,
                           s0.method, Pulses, s0.max_speed, Imp, Rng, r_loop,
                           Rec, Acc, Out)
    finally:
        numba.set_num_threads(old_threads)

    dicts = tuple(metrics_from_accumulators(Acc[i], dt_f, int(Out[i, 1]), int(Out[i, 2]))
                  for i in range(n_runs))
    metrics = {}
    for name in METRIC_NAMES:
        vals = [d[name] for d in dicts]
        if name == "status":
            metrics[name] = np.array(vals, dtype=object).astype(str)
        else:
            metrics[name] = np.array([np.nan if v is None else v for v in vals], dtype=float)
    return BatchResult(metrics=metrics, dt=dt_f, record_every=r,
                       trajectories=None if r is None else Rec, n_rec=Out[:, 0].copy(),
                       configs=tuple(s.config for s in setups), lockstep=packed,
                       _metric_dicts=dicts)
