"""Monte Carlo campaigns: many runs with drawn plant parameters, written in resumable chunks.

A campaign is a :class:`MonteCarloSpec`; run ``i`` depends on ``(spec.seed, i)`` only
(:func:`draw_run`), so chunks run in any order, on any machine, and a resumed or distributed
campaign gives exactly the rows of an uninterrupted one.  Design notes and the files of a
campaign directory: ``docs/design/analysis.md``; how to run one: ``docs/cluster.md``.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import PendubotError, integer, number, require_memory, show
from ..io import StagedDir, atomic_write_text, check_out_dir, results_kind, write_csv, write_json
from ..model import PARAM_FIELDS, PendubotParams
from ..progress import Progress, as_progress
from ..simulation.pack import LANES
from .scenario import Scenario, SuccessCriteria, SwingUpCriteria

#: Default runs per chunk: two lockstep packs.
DEFAULT_CHUNK_SIZE = 2 * LANES

__all__ = [
    "MonteCarloSpec",
    "DEFAULT_CHUNK_SIZE",
    "DISTRIBUTIONS",
    "VARIED_DEFAULT",
    "draw_params",
    "draw_run",
    "run_chunk",
    "campaign_design",
    "run_montecarlo",
    "RUN_COLUMNS",
    "summarize",
]

DISTRIBUTIONS = ("uniform", "normal")
#: Physical parameters varied by default (``g`` is not uncertain).
VARIED_DEFAULT = ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2")
#: Numeric metric columns of ``runs.csv`` (from ``Result.metrics()``).
METRIC_COLUMNS = ("mean_abs_error", "rms_error", "max_abs_error", "max_abs_tau",
                  "control_energy", "chattering", "q1_min", "q1_max",
                  "mean_abs_error_second_half", "balanced_at")
#: The kinds of success criteria a campaign takes, by their ``KIND``.
CRITERIA_KINDS = {c.KIND: c for c in (SuccessCriteria, SwingUpCriteria)}
RUN_COLUMNS = (("run", "seed") + PARAM_FIELDS + METRIC_COLUMNS
               + ("diverged", "diverged_at", "success"))
_MAX_REDRAWS = 1000


@dataclass(frozen=True)
class MonteCarloSpec:
    """Everything that defines a campaign (and so must match on ``--resume``).

    Attributes
    ----------
    controller : str
        Controller name (``pendubot.control.registry``).
    runs : int
        Number of runs, >= 1.
    spread : float
        Relative spread of each varied parameter, ``0 <= spread < 1`` (0.1 = 10 %).
    distribution : {"uniform", "normal"}
        ``uniform``: factor ``1 + spread U(-1, 1)``; ``normal``: ``1 + spread N(0, 1)``
        truncated at 2 standard deviations.
    seed : int
        Campaign seed, >= 0.
    varied : tuple of str
        Parameters drawn (the others stay nominal).
    scenario : Scenario
        Duration, step, solver, reference, disturbance and imperfections of every run.
    criteria : SuccessCriteria or SwingUpCriteria
        When a run counts as a success (a tracking run, or a swing-up from hanging: its
        ``balanced_at`` column is then filled, NaN otherwise).
    chunk_size : int
        Runs per chunk file (the unit of atomic writing and of distribution); by default
        ``DEFAULT_CHUNK_SIZE``, two lockstep packs (:mod:`pendubot.simulation.pack`), one per
        core of a 2-core machine: a chunk that is not a multiple of the pack size leaves lanes
        of its last pack idle.
    nominal : PendubotParams
        Nominal parameters (the controller's design model).
    options : dict
        Controller options (``make_controller``), e.g. ``{"swingup": "trajopt"}``.
    """

    controller: str = "ts"
    runs: int = 100
    spread: float = 0.10
    distribution: str = "uniform"
    seed: int = 0
    varied: tuple[str, ...] = VARIED_DEFAULT
    scenario: Scenario = field(default_factory=Scenario)
    criteria: SuccessCriteria = field(default_factory=SuccessCriteria)
    chunk_size: int = DEFAULT_CHUNK_SIZE
    nominal: PendubotParams = field(default_factory=PendubotParams)
    options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        integer("number of runs", self.runs, minimum=1)
        spread = number("spread", self.spread)
        if not 0.0 <= spread < 1.0:
            raise PendubotError(f"spread must be at least 0 % and below 100 %, got "
                                f"{spread * 100:g} %")
        if self.distribution not in DISTRIBUTIONS:
            raise PendubotError(f"unknown distribution {self.distribution!r}; use "
                                f"{' or '.join(DISTRIBUTIONS)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise PendubotError(f"seed must be a whole number >= 0, got {self.seed!r}")
        if isinstance(self.varied, (str, bytes)) or not hasattr(self.varied, "__iter__"):
            raise PendubotError(f"varied must be a sequence of parameter names, got "
                                f"{show(self.varied)}")
        bad = [show(v) for v in self.varied if v not in PARAM_FIELDS]
        if bad:
            raise PendubotError(f"unknown parameter(s) to vary: {', '.join(bad)}; known: "
                                f"{', '.join(PARAM_FIELDS)}")
        twice = sorted({v for v in self.varied if list(self.varied).count(v) > 1})
        if twice:
            raise PendubotError(f"parameter(s) named twice to vary: {', '.join(twice)}")
        if (isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, (int, np.integer))
                or self.chunk_size < 1):
            raise PendubotError(f"chunk size must be a whole number >= 1, got {self.chunk_size!r}")
        object.__setattr__(self, "spread", spread)
        object.__setattr__(self, "runs", int(self.runs))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "chunk_size", int(self.chunk_size))
        object.__setattr__(self, "varied", tuple(self.varied))

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.runs // self.chunk_size)

    def chunk_range(self, k: int) -> tuple[int, int]:
        """Runs ``[start, stop)`` of chunk ``k``."""
        return k * self.chunk_size, min((k + 1) * self.chunk_size, self.runs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (``campaign.json``)."""
        return {
            "controller": self.controller, "runs": self.runs, "spread": self.spread,
            "distribution": self.distribution, "seed": self.seed, "varied": list(self.varied),
            "scenario": self.scenario.to_dict(), "criteria": asdict(self.criteria),
            "chunk_size": self.chunk_size, "nominal": self.nominal.to_dict(),
            "criteria_kind": self.criteria.KIND, "options": dict(self.options),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MonteCarloSpec":
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["varied"] = tuple(d["varied"])
        d["scenario"] = Scenario.from_dict(d["scenario"])
        crit = dict(d["criteria"])
        d["criteria"] = CRITERIA_KINDS[d.pop("criteria_kind", "tracking")](**crit)
        d["options"] = dict(d.get("options", {}))
        d["nominal"] = PendubotParams.from_mapping(d["nominal"])
        return cls(**d)


def draw_run(spec: MonteCarloSpec, i: int) -> tuple[PendubotParams, int]:
    """Plant parameters and noise seed of run ``i`` (a function of ``(spec.seed, i)`` only)."""
    ss_params, ss_noise = np.random.SeedSequence(spec.seed, spawn_key=(int(i),)).spawn(2)
    rng = np.random.default_rng(ss_params)
    noise_seed = int(ss_noise.generate_state(1, dtype=np.uint32)[0])
    try:
        params = draw_params(rng, spec.nominal, spec.spread, spec.varied, spec.distribution)
    except PendubotError as exc:
        raise PendubotError(f"run {i}: {exc}") from None
    return params, noise_seed


def draw_params(rng: np.random.Generator, nominal: PendubotParams, spread: float,
                varied: tuple[str, ...] = VARIED_DEFAULT,
                distribution: str = "uniform") -> PendubotParams:
    """Draw one parameter set around ``nominal`` (the module docstring's rule) from ``rng``.

    Each field of ``varied`` is multiplied by ``1 + spread * z``; a draw that is not a valid
    :class:`PendubotParams` (``lc1 > l1``) is drawn again, up to ``_MAX_REDRAWS`` times.
    Used by the campaigns and by the Gymnasium environments' domain randomisation.
    """
    values0 = nominal.to_dict()
    for _ in range(_MAX_REDRAWS):
        if distribution == "uniform":
            z = rng.uniform(-1.0, 1.0, size=len(varied))
        else:
            z = rng.standard_normal(size=len(varied))
            while np.any(np.abs(z) > 2.0):
                bad = np.abs(z) > 2.0
                z[bad] = rng.standard_normal(size=int(bad.sum()))
        values = dict(values0)
        for name, zi in zip(varied, z):
            values[name] = values0[name] * (1.0 + spread * zi)
        try:
            return PendubotParams(**values)
        except PendubotError:
            continue
    raise PendubotError(f"no valid parameter set in {_MAX_REDRAWS} draws "
                        "(the spread makes lc1 > l1 too likely)")


def campaign_design(spec: MonteCarloSpec):
    """The campaign's controller, designed on the nominal parameters (model mismatch is the
    point); raises PendubotError if it cannot be built."""
    from ..control.registry import make_controller
    from ..model import Pendubot

    return make_controller(spec.controller, Pendubot(spec.nominal), spec.scenario.reference(),
                           **spec.options)


def run_chunk(spec_dict: dict[str, Any], start: int, stop: int, design=None) -> np.ndarray:
    """Rows of ``runs.csv`` for runs ``start .. stop-1``, shape (stop - start, len(RUN_COLUMNS)).

    Takes the spec as a plain dict so that it ships to Dask workers unchanged; ``design``, if
    given, is :func:`campaign_design` of that spec, computed once for the chunks of one process.
    """
    spec = MonteCarloSpec.from_dict(spec_dict)
    sc = spec.scenario
    design = campaign_design(spec) if design is None else design
    draws = [draw_run(spec, i) for i in range(start, stop)]
    metrics = sc.run_many(design, [p for p, _ in draws], [s for _, s in draws],
                          balance_sample=spec.criteria.balance_sample)
    rows = np.empty((stop - start, len(RUN_COLUMNS)))
    for r, (i, (params, seed), m) in enumerate(zip(range(start, stop), draws, metrics)):
        ok = spec.criteria.success(m)
        rows[r] = ([i, seed] + [getattr(params, f) for f in PARAM_FIELDS]
                   + [np.nan if m.get(c) is None else m[c] for c in METRIC_COLUMNS]
                   + [m["status"] != "ok", np.nan if m["diverged_at"] is None else m["diverged_at"],
                      ok])
    return rows


def _chunk_path(out: Path, k: int) -> Path:
    return out / "chunks" / f"chunk-{k:06d}.csv"


def _read_chunk(path: Path, expected_rows: int) -> np.ndarray | None:
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError):
        return None
    if data.shape != (expected_rows, len(RUN_COLUMNS)):
        return None
    return data


def summarize(rows: np.ndarray, spec: MonteCarloSpec) -> dict[str, Any]:
    """Success rate and percentiles (5, 25, 50, 75, 95) of every metric over all finite values."""
    col = {c: j for j, c in enumerate(RUN_COLUMNS)}
    out: dict[str, Any] = {
        "runs": int(rows.shape[0]),
        "success_rate": float(np.mean(rows[:, col["success"]])) if rows.size else float("nan"),
        "diverged": int(np.sum(rows[:, col["diverged"]])),
        "percentiles": {},
        "spec": spec.to_dict(),
    }
    for c in METRIC_COLUMNS:
        v = rows[:, col[c]]
        v = v[np.isfinite(v)]
        out["percentiles"][c] = (
            {f"p{q}": float(np.percentile(v, q)) for q in (5, 25, 50, 75, 95)} if v.size else None)
    return out


def _connect(scheduler: str, timeout: float):
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise PendubotError("--scheduler needs dask.distributed (pip install distributed)") from None
    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise PendubotError(f"cannot reach the Dask scheduler at {scheduler} within "
                            f"{timeout:g} s ({type(exc).__name__})") from None


#: Bytes per value of a chunk or runs.csv file (``%.17g`` and a separator).
_CSV_BYTES_PER_VALUE = 25


def check_campaign_size(spec: MonteCarloSpec, out: str | os.PathLike) -> None:
    """Refuse a campaign whose table cannot fit in memory (all rows are gathered for
    ``runs.csv`` and the summary) or whose files cannot fit on the disk, before it starts."""
    cols = len(RUN_COLUMNS)
    require_memory(f"the campaign's table ({spec.runs} runs of {cols} columns)",
                   2.0 * 8 * spec.runs * cols, "use fewer --runs")
    need = 2.0 * spec.runs * cols * _CSV_BYTES_PER_VALUE  # the chunks and runs.csv
    base = Path(out).absolute()
    while not base.exists():
        base = base.parent
    free = shutil.disk_usage(base).free
    if need > free:
        raise PendubotError(f"the campaign's files would take about {need / 1e9:.3g} GB "
                            f"({spec.runs} runs), more than the {free / 1e9:.3g} GB free on "
                            f"{base}; use fewer --runs")


def run_montecarlo(spec: MonteCarloSpec, out: str | os.PathLike, *, resume: bool = False,
                   scheduler: str | None = None, progress: Progress | bool | None = None,
                   connect_timeout: float = 5.0,
                   on_chunk: Callable[[int], None] | None = None,
                   force: bool = False) -> dict[str, Any]:
    """Run (or resume) a campaign into ``out``; returns the summary.

    Parameters
    ----------
    spec : MonteCarloSpec
    out : path
        Campaign directory.
    resume : bool
        Continue a campaign whose ``campaign.json`` in ``out`` equals ``spec``; chunks already
        written are kept, the rest run.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); chunks run there.
        Without it, chunks run in this process on all local cores.
    progress : Progress or bool, optional
        Where to report the runs (a bar with the time left); None or False (default) reports
        nothing, True reports on stderr.
    connect_timeout : float
        Seconds to wait for the scheduler before giving up with a clear error.
    on_chunk : callable, optional
        Called with the chunk index after each chunk is written (used by tests to interrupt).
    force : bool
        Start afresh in an ``out`` that holds another campaign or another command's results:
        the old set is replaced whole (when the first chunk is written).

    Notes
    -----
    Everything is checked and the controller designed before anything is written.  A new
    campaign is staged beside ``out`` and published (one rename) with its first chunk; so an
    error or an interruption before that leaves the file system as it was, and after it
    leaves a campaign that ``resume`` continues.
    """
    spec_dict = spec.to_dict()
    if resume:
        dest = check_out_dir(out, "montecarlo")
        meta = dest / "campaign.json"
        if not meta.is_file():
            raise PendubotError(f"nothing to resume: {out} holds no campaign.json")
        try:
            old = json.loads(meta.read_text())
        except (OSError, ValueError):
            raise PendubotError(f"{meta} is unreadable; use another output directory") from None
        new = json.loads(json.dumps(spec_dict))
        if old != new:
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise PendubotError(f"cannot resume: {out} was written with other settings "
                                f"({', '.join(diff)} "
                                f"{'differs' if len(diff) == 1 else 'differ'})")
    else:
        if out is not None and results_kind(out) == "montecarlo" and not force:
            raise PendubotError(f"{out} already holds a campaign; pass --resume to continue it, "
                                "--force to replace it, or choose another directory")
        dest = check_out_dir(out, "montecarlo", force=force)
    check_campaign_size(spec, dest)
    design = campaign_design(spec)  # a design that fails must leave nothing behind
    # Connect first: an unreachable scheduler must leave the directory untouched.
    client = _connect(scheduler, connect_timeout) if scheduler is not None else None
    try:
        if resume:
            return _run(spec, spec_dict, dest, None, client, as_progress(progress), on_chunk, design)
        with StagedDir(out, "montecarlo", force=force) as staged:
            atomic_write_text(staged.path / "campaign.json",
                              json.dumps(spec_dict, indent=2) + "\n")
            return _run(spec, spec_dict, dest, staged, client, as_progress(progress), on_chunk, design)
    finally:
        if client is not None:
            client.close()


def _run(spec, spec_dict, out, staged, client, progress, on_chunk, design) -> dict[str, Any]:
    """Run the pending chunks into ``out`` (into ``staged`` until its first chunk, then
    published as ``out``)."""
    where = out if staged is None else staged.path
    (where / "chunks").mkdir(exist_ok=True)

    chunks: dict[int, np.ndarray] = {}
    for k in range(spec.n_chunks):
        a, b = spec.chunk_range(k)
        path = _chunk_path(where, k)
        if path.exists():
            data = _read_chunk(path, b - a)
            if data is not None:
                chunks[k] = data
    pending = [k for k in range(spec.n_chunks) if k not in chunks]
    done = sum(len(v) for v in chunks.values())
    progress.note(f"montecarlo: {spec.runs} runs of {spec.controller} ({spec.scenario.duration:g} s "
                  f"at dt = {spec.scenario.dt:g} s) in {spec.n_chunks} chunks of up to "
                  f"{spec.chunk_size}" + (f", {done} done before" if done else "")
                  + ("" if client is None else ", on the Dask cluster"))
    bar = progress.bar(spec.runs, "montecarlo", initial=done)

    def store(k: int, rows: np.ndarray) -> None:
        nonlocal where
        write_csv(_chunk_path(where, k), RUN_COLUMNS, rows)
        if staged is not None and not staged.published:
            where = staged.publish()
        chunks[k] = rows
        bar.update(rows.shape[0])
        if on_chunk is not None:
            on_chunk(k)

    try:
        if client is None:
            for k in pending:
                store(k, run_chunk(spec_dict, *spec.chunk_range(k), design=design))
        else:
            from dask.distributed import as_completed

            futures = {client.submit(run_chunk, spec_dict, *spec.chunk_range(k), pure=False): k
                       for k in pending}
            for fut in as_completed(futures):
                store(futures[fut], fut.result())
    finally:
        bar.close()

    rows = np.vstack([chunks[k] for k in range(spec.n_chunks)])
    summary = summarize(rows, spec)
    write_json(where / "summary.json", summary)
    write_csv(where / "runs.csv", RUN_COLUMNS, rows)  # last: a complete campaign has runs.csv
    return summary
