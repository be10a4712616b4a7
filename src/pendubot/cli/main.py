"""The ``pendubot`` command: ``simulate``, ``design``, ``reproduce``, ``--version``.

This module parses arguments and turns errors into messages, nothing else; every command is a
thin call into the package:

``pendubot simulate --controller NAME ... --out DIR``
    :func:`pendubot.control.make_controller` then :func:`pendubot.simulate`; writes
    ``DIR/trajectory.csv`` (columns ``t,q1,q2,dq1,dq2,u,tau,y_ref``: row ``k`` is the state
    at ``t_k`` and the torques held over ``[t_k, t_{k+1})``, full double precision) and
    ``DIR/metrics.json`` (``Result.metrics()`` and the whole configuration), both at once
    through :func:`pendubot.io.result_dir`, and prints a short summary.
``pendubot design --controller NAME ...``
    prints ``design.describe()``.
``pendubot reproduce --out DIR``
    :func:`pendubot.report.reproduce` (section IV of the paper from one command).

Controller names come from :data:`pendubot.control.CONTROLLERS`, switching functions from
:data:`pendubot.control.SWITCHING`, integrators from the simulator and defaults from
:data:`pendubot.simulation.DEFAULTS`: nothing is listed twice.

Exit status: 0 success (a run that diverged is a result, not an error: see ``status``),
2 bad input (one line ``pendubot: error: ...`` on stderr, no result files written),
1 a command that is not available in this installation, 130 interrupted (SIGINT), 143
terminated (SIGTERM); an interruption prints one line saying what was kept, and leaves no
staging folder (SIGTERM is raised as :class:`Terminated`, a ``KeyboardInterrupt``, so that
every clean-up runs).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import inspect
import re
import shlex
import shutil
import signal
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from .. import __version__
from ..control import CONTROLLERS, SWITCHING, ControllerDesign, make_controller
from ..errors import PendubotError, require_memory, require_positive
from ..io import RESULT_KINDS, check_out_dir, result_dir, write_csv, write_json
from ..model import Pendubot
from ..reference import Exosystem
from ..simulation import DEFAULTS, Result, simulate, step_count
from .analysis import add_commands as add_analysis_commands
from .campaign import add_commands as add_campaign_commands
from .options import add_out_options, add_scenario_options, params_from_file, scenario_from_args

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_USAGE", "EXIT_UNAVAILABLE", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED", "Terminated"]

EXIT_OK = 0
EXIT_UNAVAILABLE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM

PROG = "pendubot"

TRAJECTORY_FILE = "trajectory.csv"
#: Columns of trajectory.csv: those of :meth:`pendubot.Result.table`.
TRAJECTORY_COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "u", "tau", "y_ref")
METRICS_FILE = "metrics.json"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like SIGINT's ``KeyboardInterrupt`` (so that every
    ``finally`` and context manager cleans up)."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


class _UsageError(Exception):
    """An argparse usage error, reported as one line (exit status 2)."""


class _Unavailable(Exception):
    """A command whose implementation is missing from this installation (exit status 1)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are exceptions, so that :func:`main` prints one line."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # No option of this tool starts with a digit, so "-1e-4" or "-0.5,0,0,0" is a value
        # (argparse alone accepts only "-1" and "-1.5" as negative numbers).
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


# -- argument types ---------------------------------------------------------------------------

def _positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


# -- parser -----------------------------------------------------------------------------------

def _controller_help() -> str:
    return "; ".join(f"{name}: {spec.summary}" for name, spec in CONTROLLERS.items())


def _add_model_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("controller, plant and reference")
    g.add_argument("--controller", required=True, choices=list(CONTROLLERS),
                   help=_controller_help())
    g.add_argument("--switching", choices=list(SWITCHING), default=None,
                   help="switching function of the sliding-mode law (controller default when "
                        "omitted)")
    g.add_argument("--phi", type=float, default=None, metavar="W",
                   help="boundary-layer width of sat/tanh switching [1/s]")
    g.add_argument("--amplitude", type=float, default=None, metavar="RAD",
                   help="reference amplitude k of y_ref = k sin(omega t) [rad] (default: "
                        "Exosystem.sine's)")
    g.add_argument("--omega", type=float, default=None, metavar="RAD/S",
                   help="reference frequency omega [rad/s] (default: Exosystem.sine's)")
    g.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                   help="TOML file whose top-level keys are PendubotParams fields (m1, m2, l1, "
                        "lc1, lc2, I1, I2, g); used for the plant and the design; missing keys "
                        "keep Table 1 values")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pendubot`` command."""
    parser = _Parser(prog=PROG, description="The Pendubot and its tracking controllers "
                     "(LACCEI 2021 paper, with the corrections of corrections.md).")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser("simulate", help="simulate one closed loop and write its trajectory "
                         "and metrics")
    _add_model_options(sim)
    add_scenario_options(sim)
    g = sim.add_argument_group("output")
    g.add_argument("--record-every", type=_positive_int, default=DEFAULTS["record_every"],
                   metavar="N", help="write every N-th step to trajectory.csv (metrics use "
                                     "every step; default: %(default)s)")
    add_out_options(g, f"output directory for {TRAJECTORY_FILE} and {METRICS_FILE}")
    sim.set_defaults(run=_cmd_simulate)

    des = sub.add_parser("design", help="print a controller design (rules, gains, A1/A2 checks)")
    _add_model_options(des)
    des.set_defaults(run=_cmd_design)

    rep = sub.add_parser("reproduce", help="reproduce the paper's section IV (figures, metrics, "
                         "report) into DIR")
    add_out_options(rep, "output directory")
    rep.add_argument("--duration", type=float, default=None, metavar="S",
                     help="length of each run [s] (default: reproduce's)")
    rep.add_argument("--dt", type=float, default=None, metavar="S",
                     help="integration step [s] (default: reproduce's)")
    rep.set_defaults(run=_cmd_reproduce)

    add_campaign_commands(sub, _positive_int)
    add_analysis_commands(sub)
    return parser


# -- building blocks (each a thin call into the package) --------------------------------------

def _plant(args: argparse.Namespace) -> Pendubot:
    """The design model (``--params``, Table 1 by default)."""
    return Pendubot(params_from_file(args.params))


def _reference(args: argparse.Namespace) -> tuple[Exosystem, dict[str, Any]]:
    """The sine reference and its effective settings (defaults read from ``Exosystem.sine``)."""
    given = {k: v for k, v in (("amplitude", args.amplitude), ("omega", args.omega))
             if v is not None}
    ref = Exosystem.sine(**given)
    bound = inspect.signature(Exosystem.sine).bind(**given)
    bound.apply_defaults()
    return ref, {"kind": "sine", **bound.arguments, **ref.to_dict()}


def _controller_options(args: argparse.Namespace) -> dict[str, Any]:
    options = {k: v for k, v in (("switching", args.switching), ("phi", args.phi))
               if v is not None}
    if args.phi is not None:
        spec = CONTROLLERS[args.controller]
        param = inspect.signature(spec.build).parameters.get("switching")
        switching = args.switching if args.switching is not None else (
            None if param is None else param.default)
        if switching is not None and switching not in ("sat", "tanh"):
            raise PendubotError(f"--phi sets the boundary layer of sat or tanh switching; "
                                f"{args.controller} switches with {switching!r} "
                                f"({'given' if args.switching else 'its default'}): add "
                                "--switching sat or tanh, or drop --phi")
    return options


def _design(args: argparse.Namespace, plant: Pendubot, reference: Exosystem) -> ControllerDesign:
    return make_controller(args.controller, plant, reference, **_controller_options(args))


def _design_settings(design: ControllerDesign) -> dict[str, Any]:
    """The design's scalar and small-array fields (for metrics.json)."""
    out: dict[str, Any] = {}
    if not dataclasses.is_dataclass(design):
        return out
    for f in dataclasses.fields(design):
        if f.name.startswith("_") or f.name in ("params", "reference"):
            continue
        v = getattr(design, f.name)
        if isinstance(v, (bool, int, float, str)) or v is None:
            out[f.name] = v
        elif isinstance(v, np.ndarray) and v.size <= 64 and v.dtype.kind in "biuf":
            out[f.name] = v.tolist()
        elif isinstance(v, np.ndarray) and v.size <= 64 and v.dtype.kind == "c":
            # complex values (the exact design's Floquet multipliers) as [re, im] pairs
            out[f.name] = np.stack([v.real, v.imag], axis=-1).tolist()
    return out


# -- commands ---------------------------------------------------------------------------------

def _cmd_simulate(args: argparse.Namespace, argv: Sequence[str]) -> int:
    # Validate everything before running and before touching the output directory.
    check_out_dir(args.out, "simulate", force=args.force)
    design_plant = _plant(args)
    plant = design_plant if args.plant_params is None else Pendubot(
        params_from_file(args.plant_params))
    scenario = scenario_from_args(args)
    reference, ref_settings = _reference(args)
    design = _design(args, design_plant, reference)
    _check_output_size(args, scenario)

    res = simulate(plant, design, record_every=args.record_every,
                   **scenario.simulate_kwargs())
    table = res.table()
    if table.shape[1] != len(TRAJECTORY_COLUMNS):  # pragma: no cover - a bug, not bad input
        raise RuntimeError(f"Result.table() has {table.shape[1]} columns, expected "
                           f"{', '.join(TRAJECTORY_COLUMNS)}")
    metrics = res.metrics()
    record = {
        "command": shlex.join([PROG, *argv]),
        "argv": [PROG, *argv],
        "pendubot_version": __version__,
        "status": metrics["status"],
        "diverged_at": metrics["diverged_at"],
        "metrics": metrics,
        "config": res.config,
        "controller": {"name": design.NAME, "options": _controller_options(args),
                       "settings": _design_settings(design)},
        "scenario": scenario.to_dict(),
        "params": design_plant.params.to_dict(),
        "params_file": None if args.params is None else str(args.params),
        "plant_params": plant.params.to_dict(),
        "plant_params_file": None if args.plant_params is None else str(args.plant_params),
        "reference": ref_settings,
        "trajectory": {"file": TRAJECTORY_FILE, "columns": list(TRAJECTORY_COLUMNS),
                       "rows": int(res.t.size)},
    }
    with result_dir(args.out, "simulate", force=args.force) as stage:
        write_csv(stage / TRAJECTORY_FILE, TRAJECTORY_COLUMNS, table)
        write_json(stage / METRICS_FILE, record)
    args.published = True
    print(_summary(args, res))
    return EXIT_OK


#: Bytes of trajectory.csv per value written (``%.17g`` and a separator).
_CSV_BYTES_PER_VALUE = 25


def _check_output_size(args: argparse.Namespace, scenario) -> None:
    """Refuse a trajectory whose arrays or file cannot fit, before the run starts."""
    rows = step_count(scenario.duration, scenario.dt) // args.record_every + 1
    cols = len(TRAJECTORY_COLUMNS)
    require_memory(f"the trajectory ({rows:.4g} rows)", 8.0 * rows * (cols + 12),
                   "record fewer rows (--record-every) or shorten --duration")
    need = float(rows) * cols * _CSV_BYTES_PER_VALUE
    base = Path(args.out).absolute()
    while not base.exists():
        base = base.parent
    free = shutil.disk_usage(base).free
    if need > free:
        raise PendubotError(f"{TRAJECTORY_FILE} would take about {need / 1e9:.3g} GB ({rows:.4g} "
                            f"rows), more than the {free / 1e9:.3g} GB free on {base}; record "
                            "fewer rows (--record-every) or shorten --duration")


def _summary(args: argparse.Namespace, res: Result) -> str:
    m = res.metrics()
    c = res.config
    lines = [
        f"{args.controller}: {c['duration']:g} s at dt = {c['dt']:g} s ({c['method']}), "
        f"disturbance {'none' if not c['disturbance']['pulses'] else 'pulses'}",
        f"  status      {m['status']}",
        f"  mean |e|    {m['mean_abs_error']:.6g} rad",
        f"  max |e|     {m['max_abs_error']:.6g} rad",
        f"  q1 range    [{m['q1_min']:.6g}, {m['q1_max']:.6g}] rad",
        f"  max |tau|   {m['max_abs_tau']:.6g} N m",
    ]
    if m["diverged_at"] is not None:
        lines.append(f"  diverged at t = {m['diverged_at']:.6g} s")
    out = Path(args.out)
    lines.append(f"wrote {out / TRAJECTORY_FILE} ({res.t.size} rows) and {out / METRICS_FILE}")
    return "\n".join(lines)


def _cmd_design(args: argparse.Namespace, argv: Sequence[str]) -> int:
    plant = _plant(args)
    reference, _ = _reference(args)
    print(_design(args, plant, reference).describe())
    return EXIT_OK


def _cmd_reproduce(args: argparse.Namespace, argv: Sequence[str]) -> int:
    options = {k: v for k, v in (("duration", args.duration), ("dt", args.dt)) if v is not None}
    for name, value in options.items():
        require_positive(name, value)
    try:
        from ..report import reproduce
    except ImportError as exc:
        if exc.name != "pendubot.report":
            raise
        raise _Unavailable("the reproduce command is not available: pendubot.report.reproduce "
                           "is missing from this installation") from None
    if options:  # validate against reproduce's own defaults for what was not given
        bound = inspect.signature(reproduce).bind_partial(**options)
        bound.apply_defaults()
        step_count(bound.arguments["duration"], bound.arguments["dt"])
    check_out_dir(args.out, "reproduce", force=args.force)
    if args.force:
        options["force"] = True
    path = reproduce(args.out, **options)
    args.published = True
    print(f"wrote {path}")
    return EXIT_OK


# -- entry point ------------------------------------------------------------------------------

def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _exit_code(exc: SystemExit) -> int:
    if exc.code is None:
        return EXIT_OK
    return exc.code if isinstance(exc.code, int) else EXIT_UNAVAILABLE


def _kept(args: argparse.Namespace | None) -> str:
    """What an interrupted command leaves behind, in a few words."""
    out = None if args is None else getattr(args, "out", None)
    if out is None:
        return "nothing was written"
    marker = Path(out) / RESULT_KINDS.get(getattr(args, "command", ""), "-")
    try:  # published by this command (the signal may come just after the last rename)
        fresh = marker.stat().st_mtime >= getattr(args, "started", float("inf"))
    except OSError:
        fresh = False
    if getattr(args, "published", False) or (fresh and args.command != "montecarlo"):
        return f"the results in {out} are complete"
    chunks = Path(out) / "chunks"
    if getattr(args, "command", None) == "montecarlo" and (Path(out) / "campaign.json").is_file():
        done = len(list(chunks.glob("chunk-*.csv"))) if chunks.is_dir() else 0
        return (f"{out} keeps the campaign's {done} finished chunk(s); --resume continues it")
    return f"nothing was written ({out} is as it was)"


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread while the block runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pendubot`` command with ``argv`` (``sys.argv[1:]`` when None).

    Returns
    -------
    int
        The exit status: 0 success, 2 bad input (one line on stderr), 1 unavailable
        command, 130 interrupted (SIGINT), 143 terminated (SIGTERM).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    # Warnings (NumPy overflow on the way to a refused design, ...) are held back: after a
    # success they are shown, after an error only its one line is.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        code = _run(argv)
    if code == EXIT_OK:
        for w in caught:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return code


def _run(argv: list[str]) -> int:
    """:func:`main` without the handling of warnings."""
    args = None
    try:
        with _sigterm_raises():
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help, --version
                return _exit_code(exc)
            args.started = time.time() - 1.0  # file times may be rounded down
            return args.run(args, argv)
    except (_UsageError, PendubotError) as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except _Unavailable as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except MemoryError:
        print(f"{PROG}: error: not enough memory for this run; record fewer rows "
              "(--record-every), shorten --duration or use fewer runs", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        term = isinstance(exc, Terminated)
        print(f"{PROG}: {'terminated (SIGTERM)' if term else 'interrupted (SIGINT)'}; "
              f"{_kept(args)}", file=sys.stderr)
        return EXIT_TERMINATED if term else EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
