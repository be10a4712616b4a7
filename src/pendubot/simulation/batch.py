r"""Batches: many independent closed-loop runs in one compiled, parallel loop.

:func:`simulate_batch` validates every run as :func:`pendubot.simulate` does (the same
:func:`~pendubot.simulation.simulate.prepare_run`) and runs them with the law's loops
(:mod:`pendubot.simulation.loops`): the loop of a single run, ``advance``, on Python threads
(it releases the GIL), or, for Euler runs without trajectories, ``run_packs``, a
``numba.prange`` loop over lockstep packs of ``LANES`` runs (:mod:`pendubot.simulation.pack`).
Either way a run of a batch equals the single run of the same scenario bit for bit, whatever
the batch size, order, packing or number of threads.  Python controllers run one run after
another.

Memory: the per-run metrics live in an accumulator array of shape ``(N, N_ACC)``; trajectories
(``(N, n // record_every + 1, N_REC)`` floats) are kept only when ``record_every`` is given.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from ..control.protocol import LawBinding, bind
from ..errors import PendubotError, integer, require_memory
from ..model import Pendubot
from . import kernel as _k
from .disturbance import Disturbance
from .imperfections import Imperfections
from .chunks import FIRST_CHUNK, Chunks
from .loops import loops_for
from .pack import (LANES, N_ROWS, PackInputs, PackState, finish_pack, init_pack, pack_eligible,
                   pack_signature)
from .result import METRIC_NAMES, Result, metrics_from_accumulators
from .simulate import DEFAULTS, ROW_BYTES, _record_every, prepare_run, result_from_arrays, step_count

#: Memory one run of a batch takes besides its trajectory: its validated setup with its
#: configuration record, its rows of the packed arrays and its metrics dict, with a margin of
#: about two (measured: ``docs/design/simulation.md``, "Batches").
BATCH_RUN_BYTES = 12_000

__all__ = ["simulate_batch", "BatchResult"]


def _own_lines(a: np.ndarray) -> np.ndarray:
    """A copy of the stacked array ``a`` (a leading axis of runs) whose rows each begin on a
    64-byte cache line and share none: two threads writing the states of neighbouring runs
    at every step (the exosystem's 24 bytes, the measured state's 32) otherwise write to one
    line, which costs CPU time (measured: ``docs/design/infrastructure.md``).
    Each row stays C-ordered, as a single run's array is."""
    a = np.ascontiguousarray(a)
    n, row = a.shape[0], a[0].nbytes if a.shape[0] else 0
    stride = -(-max(row, 1) // 64) * 64
    raw = np.zeros(n * stride + 64, dtype=np.uint8)
    start = (-raw.ctypes.data) % 64
    rows = np.lib.stride_tricks.as_strided(raw[start:], shape=(n, row), strides=(stride, 1))
    out = rows.view(a.dtype).reshape(a.shape)
    out[...] = a
    return out


def _batch_state(setups, first: LawBinding, theta, z0, w0) -> list[np.ndarray]:
    """The loop states ``S, I, xm, w, z, ring, rng`` of every run of a batch, stacked (those
    written during the steps on cache lines of their own, ``_own_lines``)."""
    n = len(setups)
    S = np.zeros((n, _k.N_S))
    I = np.zeros((n, _k.N_I), dtype=np.int64)
    I[:, _k.I_KDIV] = -1
    X0 = np.stack([s.x0 for s in setups])
    S[:, :4] = X0
    W = np.tile(w0, (n, 1))
    # a writable copy per run, C-ordered as a single run's arrays are (so the batch calls the
    # compiled single-run loop with its own argument types)
    Z = np.broadcast_to(z0, (n, z0.shape[1])).copy()
    RING = np.empty((n, max(_k.ring_length(s.imp) for s in setups)))
    for i, s in enumerate(setups):
        _k.fill_ring(RING[i], s.imp, s.x0)
    RNG = np.stack([s.rng for s in setups])
    return [S, I, _own_lines(X0), _own_lines(W), _own_lines(Z), _own_lines(RING),
            _own_lines(RNG)]


def _check_observer_models(setups, plant_list) -> None:
    """Refuse "kalman" observers that would take each run's own plant as their model (a
    controller without a design model, no ``observer_params``) in a batch whose plants
    differ: the perturbed plants of a robustness or Monte Carlo batch are the truth the
    observer must not know."""
    if plant_list is None:
        return
    own = [i for i, s in enumerate(setups)
           if s.config.get("observer", {}).get("model") == "plant"]
    if len({plant_list[i].params for i in own}) > 1:
        raise PendubotError(
            f"velocity_observer 'kalman': controller {setups[own[0]].binding.name} has no "
            "design model, so each run's observer would use that run's own plant, and the "
            "plants of this batch differ; give observer_params (the observer's model)")


def _python_batch(plant_list, plants, setups, r) -> "BatchResult":
    """A batch of Python controllers: its runs one after another (:class:`Simulator`)."""
    from .simulator import Simulator

    results = []
    for i, s in enumerate(setups):
        plant = plants if plant_list is None else plant_list[i]
        sim = Simulator._from_setup(plant, s)
        if r is None:
            sim._rec = np.empty((0, _k.N_REC))
        sim._advance(s.n_steps)
        results.append(sim._result(final=r is not None, in_place=True))
    return _from_results(results, setups, r)


def _from_results(results, setups, r) -> "BatchResult":
    dicts = tuple(res.metrics() for res in results)
    nrec = max((len(res.t) for res in results), default=0) if r is not None else 0
    Rec = np.zeros((len(results), nrec, _k.N_REC)) if r is not None else None
    n_rec = np.zeros(len(results), dtype=np.int64)
    if r is not None:
        for i, res in enumerate(results):
            tab = np.column_stack([res.t, res.x, res.u, res.tau, res.y_ref, res.x_meas])
            Rec[i, : len(tab)] = tab
            n_rec[i] = len(tab)
    return BatchResult(metrics=_stack_metrics(dicts), dt=setups[0].dt, record_every=r,
                       trajectories=Rec, n_rec=n_rec, configs=tuple(s.config for s in setups),
                       lockstep=False, _metric_dicts=dicts)


def _stack_metrics(dicts) -> dict:
    metrics = {}
    for name in METRIC_NAMES:
        vals = [d[name] for d in dicts]
        if name == "status":
            metrics[name] = np.array(vals, dtype=object).astype(str)
        else:
            metrics[name] = np.array([np.nan if v is None else v for v in vals], dtype=float)
    return metrics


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


def _pack_plan(setups, dt: float, recording: bool, lockstep: bool | None,
               warm: bool = False) -> list[list[int]]:
    """The runs of each lockstep pack of a batch, or none (at most ``LANES`` each; runs of one
    :func:`~pendubot.simulation.pack.pack_signature` together, in their order).  ``lockstep``
    None packs a batch of at least ``LANES`` runs of one signature (the Monte Carlo
    campaigns; a batch of several signatures, such as a robustness benchmark's, runs one by
    one: its packs would compile each law's pack loop, which takes longer than such a batch),
    or of at least ``LANES // 2`` when the process has the law's pack loop already (``warm``:
    a campaign's last, short chunk, where one half-empty pack is still faster than its runs
    one by one); True packs every run (refused where the batch cannot be packed); False none
    (measured: ``docs/design/simulation.md``, "Packs")."""
    if lockstep is not None and lockstep is not True and lockstep is not False:
        raise PendubotError(f"lockstep must be True, False or None, got {lockstep!r}")
    if not pack_eligible(setups[0].method, recording):
        if lockstep:
            raise PendubotError("lockstep packs need the Euler method and no record_every")
        return []
    least = LANES // 2 if warm else LANES
    if lockstep is False or (lockstep is None and len(setups) < least):
        return []
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(setups):
        groups.setdefault(pack_signature(_k.imperfection_constants(s.imp, dt)), []).append(i)
    if lockstep is None and len(groups) > 1:
        return []
    return [runs[j:j + LANES] for runs in groups.values() for j in range(0, len(runs), LANES)]


def _run_in_packs(loops, packs, setups, batch, Acc, Out) -> None:
    """Run the packs ``packs`` (run indices, from ``_pack_plan``) of a batch with the
    law's ``run_packs``; their results go to their rows of ``Acc`` and ``Out``."""
    P, X0, Pulses, Imp, theta_c, z0_c, Phi, w0, Q, n, dt, max_speed = batch
    n_packs = len(packs)
    Runs = np.empty((n_packs, LANES), dtype=np.int64)
    counts = np.array([len(runs) for runs in packs], dtype=np.int64)
    for j, runs in enumerate(packs):
        Runs[j] = runs[0]  # lanes beyond the pack's own runs repeat its first run
        Runs[j, : len(runs)] = runs
    n_ring = max(_k.ring_length(s.imp) for s in setups)
    RNG0 = np.stack([s.rng for s in setups])
    state = PackState(np.empty((n_packs, N_ROWS * LANES)), np.empty((n_packs, 8, LANES)),
                      np.empty((n_packs, LANES, z0_c.shape[1])), np.empty((n_packs, w0.shape[0])),
                      np.empty((n_packs, 4)), np.empty((n_packs, w0.shape[0])),
                      np.empty((n_packs, LANES, _k.N_C)),
                      np.empty((n_packs, Imp.shape[1], LANES)),
                      np.empty((n_packs, LANES, n_ring)),
                      np.empty((n_packs, 4, LANES), dtype=np.uint64),
                      np.empty((n_packs, 4, LANES), dtype=np.uint64),
                      np.empty((n_packs, Pulses.shape[1], 3, LANES)))
    for j in range(n_packs):
        init_pack(Runs[j], P, z0_c, w0, X0, Pulses, Imp, RNG0, dt, state.W[j], state.PT[j],
                  state.Z[j], state.w[j], state.C[j], state.IT[j], state.ring[j], state.RM[j],
                  state.RT[j], state.PL[j])
    Alive = np.full(n_packs, LANES, dtype=np.int64)
    inputs = PackInputs(theta_c, Phi, Q, dt, n, max_speed, Imp)
    # Compile the pack loop by a call from Python that does nothing first (no steps, on
    # copies of pack 0): compiled on its first call from inside the parallel kernel it takes
    # several times longer (measured: docs/design/simulation.md, "Packs").
    loops.pack_loop(Runs[0], PackState(*(a[0].copy() for a in state)), inputs, 0, 0)
    # the steps in pieces of about Chunks.period seconds (the same bits), so that Ctrl-C is
    # seen in between
    chunks = Chunks(max(100, 2_000_000 // (n_packs * LANES)), least=100)
    for k, k_end in chunks.pieces(n):
        with numba.parallel_chunksize(1):
            loops.run_packs(Runs, state, Alive, inputs, k, k_end)
        if not np.any(Alive > 0):
            break
    for j in range(n_packs):
        finish_pack(Runs[j], counts[j], state.W[j], Acc, Out)


def run_views(inputs: _k.LoopInputs, state: _k.LoopState, i: int, shared: bool
              ) -> tuple[_k.LoopInputs, _k.LoopState]:
    """Run ``i``'s loop inputs and state: views of its rows of a batch's stacked arrays (its
    law parameters in row 0 when the batch shares one design), of the types of a single
    run's, so that the batch calls the single run's compiled loop."""
    return (inputs._replace(p=inputs.p[i], theta=inputs.theta[0 if shared else i],
                            pulses=inputs.pulses[i], imp=inputs.imp[i]),
            _k.LoopState(*(a[i] for a in state)))


def _run_one_by_one(loops, setups, first, batch, method, r, Rec, Acc, Out) -> None:
    """Run the runs of a batch one by one with the law's ``advance``, on ``numba``'s number of
    threads (Python threads: ``advance`` releases the GIL); the results go to ``Rec``, ``Acc``
    and ``Out``.

    Each run goes in pieces of about :data:`~pendubot.simulation.chunks.PERIOD` seconds, so
    that an interrupt stops the batch within a piece: the runs not started are cancelled.
    """
    P, X0, Pulses, Imp, theta_c, z0_c, Phi, w0, Q, n, dt, max_speed = batch
    S, I, XM, W, Z, RING, RNG = _batch_state(setups, first, theta_c, z0_c, w0)
    Acc[:] = np.stack([_k.initial_accumulators(x) for x in X0])
    r_loop = 1 if r is None else min(r, n + 1)  # the same rows; a count the loop can hold
    inputs = _k.LoopInputs(P, theta_c, Phi, Q, dt, method, Pulses, max_speed, Imp, r_loop,
                           n // 2)
    state = _k.LoopState(Rec, S, I, XM, W, _own_lines(W), Z, RING, RNG, Acc)
    shared = theta_c.shape[0] == 1
    views = [run_views(inputs, state, i, shared) for i in range(len(setups))]
    # Compile (or load) the loop by a call from Python that does nothing first (run 0's
    # arrays copied, no steps), not in several threads at once
    loops.advance(views[0][0], _k.LoopState(*(a.copy() for a in views[0][1])), 0, False, False)
    stop = threading.Event()

    def run(i: int) -> None:
        inp, st = views[i]
        chunks = Chunks(FIRST_CHUNK)
        for _, k_end in chunks.pieces(n):
            if stop.is_set() or st.I[_k.I_STATUS] != _k.STATUS_OK:
                return
            loops.advance(inp, st, k_end, r is not None and k_end == n, False)

    with ThreadPoolExecutor(max_workers=max(1, numba.get_num_threads())) as pool:
        futures = [pool.submit(run, i) for i in range(len(setups))]
        try:
            for f in futures:
                f.result()
        except BaseException:
            stop.set()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    Out[:] = np.stack([I[:, _k.I_NREC], I[:, _k.I_STATUS], I[:, _k.I_KDIV]], axis=1)


def simulate_batch(plants: Pendubot | Sequence[Pendubot],
                   controller: Any,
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
        across them (:mod:`pendubot.simulation.pack`): a higher throughput (measured:
        ``docs/design/simulation.md``, "Packs"), the same bits.  Possible for Euler runs
        without trajectories (any imperfections); runs are packed with runs of the same
        :func:`~pendubot.simulation.pack.pack_signature`.  None
        (default) packs a batch of at least ``LANES`` runs that share one signature, or of
        ``LANES // 2`` once the process has compiled (or loaded) the law's pack loop; True
        packs every run, grouped by signature (and refuses a batch that cannot be packed);
        False never packs.

    Returns
    -------
    BatchResult
    """
    plant_list = _per_run("plants", plants, (Pendubot,))
    ctrl_list = list(controller) if isinstance(controller, (list, tuple)) else None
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
    n_steps = step_count(duration, dt)
    bound: dict[int, LawBinding] = {}
    setups = []
    for i in range(n_runs):
        imp = pick(imp_list, imperfections, i)
        if seed_list is not None:
            imp = Imperfections() if imp is None else imp
            if not isinstance(imp, Imperfections):
                raise PendubotError("imperfections must be an Imperfections")
            imp = dataclasses.replace(imp, seed=seed_list[i])
        try:
            if id(designs[i]) not in bound:
                bound[id(designs[i])] = bind(designs[i])
            setups.append(prepare_run(pick(plant_list, plants, i), bound[id(designs[i])],
                                      n_steps, dt, method, pick(x0_list, x0, i), pick(dist_list, disturbance, i),
                                      imp, max_speed, r))
        except PendubotError as exc:
            raise PendubotError(f"run {i}: {exc}" if n_runs > 1 else str(exc)) from None

    _check_observer_models(setups, plant_list)
    bindings = [bound[id(d)] for d in designs]
    first = bindings[0]
    ref = first.reference
    for i, bi in enumerate(bindings):
        if bi is first:
            continue
        if bi.law is not first.law or bi.arity != first.arity or (bi.law is None) != (
                first.law is None):
            raise PendubotError(f"run {i}: every controller of a batch must be of one kind "
                                f"({first.name}), got {bi.name}")
        if bi.theta.shape != first.theta.shape:
            raise PendubotError(f"run {i}: law parameter arrays of a batch must have one "
                                "length (same number of rules)")
        dr = bi.reference
        if not (np.array_equal(dr.S, ref.S) and np.array_equal(dr.Q, ref.Q)
                and np.array_equal(dr.w0, ref.w0)):
            raise PendubotError(f"run {i}: the controllers of a batch must share one reference")
    if len(bound) == 1:
        theta, z0 = first.theta[None, :], first.z0[None, :]
    else:
        theta = np.stack([bi.theta for bi in bindings])
        z0 = np.stack([bi.z0 for bi in bindings])

    s0 = setups[0]
    n, dt_f = s0.n_steps, s0.dt
    if first.law is None:  # Python controllers: one run after another
        return _python_batch(plant_list, plants, setups, r)
    P = np.stack([pick(plant_list, plants, i).p for i in range(n_runs)])
    X0 = np.stack([s.x0 for s in setups])
    npulse = max(s.pulses.shape[0] for s in setups)
    Pulses = np.zeros((n_runs, npulse, 3))  # padding rows [0, 0, 0] are never active
    for i, s in enumerate(setups):
        Pulses[i, : s.pulses.shape[0]] = s.pulses
    Imp = np.stack([s.imp for s in setups])
    nrec = 0 if r is None else n // r + 1
    Rec = np.empty((n_runs, nrec, _k.N_REC))
    Acc = np.zeros((n_runs, _k.N_ACC))
    Out = np.zeros((n_runs, 3), dtype=np.int64)
    loops = loops_for(first.law, first.lane_law, first.arity)
    packs = _pack_plan(setups, dt_f, r is not None, lockstep,
                       warm=bool(loops.pack_loop.signatures))
    old_threads = numba.get_num_threads()
    theta_c, z0_c = np.ascontiguousarray(theta), np.ascontiguousarray(z0)
    theta_c.setflags(write=False)  # read-only, as a single run's theta (the same loop types)
    Phi, w0, Q = ref.transition(dt_f), ref.w0.copy(), ref.Q.copy()
    batch = (P, X0, Pulses, Imp, theta_c, z0_c, Phi, w0, Q, n, dt_f, s0.max_speed)
    try:
        if threads is not None:
            numba.set_num_threads(int(threads))
        if packs:
            _run_in_packs(loops, packs, setups, batch, Acc, Out)
        else:
            _run_one_by_one(loops, setups, first, batch, s0.method, r, Rec, Acc, Out)
    finally:
        numba.set_num_threads(old_threads)

    dicts = tuple(metrics_from_accumulators(Acc[i], dt_f, int(Out[i, 1]), int(Out[i, 2]))
                  for i in range(n_runs))
    return BatchResult(metrics=_stack_metrics(dicts), dt=dt_f, record_every=r,
                       trajectories=None if r is None else Rec, n_rec=Out[:, 0].copy(),
                       configs=tuple(s.config for s in setups), lockstep=bool(packs),
                       _metric_dicts=dicts)
