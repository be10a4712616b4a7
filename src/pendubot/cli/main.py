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

Progress (what is compiled or run, bars with the time left) goes to stderr unless ``--quiet``
(:class:`pendubot.progress.Progress`); results and summaries go to stdout.  Building the parser
imports nothing heavy: each command's arguments are added, and its modules imported, when it
is used, so ``pendubot --help`` and ``--version`` start as fast as Python does.

Exit status: 0 success (a run that diverged is a result, not an error: see ``status``),
2 bad input (one line ``pendubot: error: ...`` on stderr, no result files written),
1 a command that is not available in this installation, 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import inspect
import os
import re
import shlex
import shutil
import signal
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence

from .. import __version__
from .._lazy import lazy_names
from ..errors import PendubotError, require_memory, require_positive
from ..progress import Progress

if TYPE_CHECKING:  # pragma: no cover
    from ..control import ControllerDesign
    from ..model import Pendubot
    from ..reference import Exosystem
    from ..simulation import Result

__all__ = ["main", "build_parser", "add_command", "EXIT_OK", "EXIT_USAGE", "EXIT_UNAVAILABLE",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED", "Terminated"]

EXIT_OK = 0
EXIT_UNAVAILABLE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM


PROG = "pendubot"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like SIGINT's ``KeyboardInterrupt`` (so that every
    ``finally`` and context manager cleans up)."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


from ..formats import METRICS_FILE, TRAJECTORY_COLUMNS, TRAJECTORY_FILE  # noqa: E402


class _UsageError(Exception):
    """An argparse usage error, reported as one line (exit status 2)."""


class _Unavailable(Exception):
    """A command whose implementation is missing from this installation (exit status 1)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are exceptions, so that :func:`main` prints one line.

    A sub-command's parser is built with ``populate``, the function that adds its arguments;
    it runs when that parser is first used (parsing, help, usage), so that ``pendubot --help``,
    ``--version`` and every other command import only what they need.
    """

    def __init__(self, *args: Any, populate: Callable[[argparse.ArgumentParser], None] | None
                 = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._populate = populate
        # No option of this tool starts with a digit, so "-1e-4" or "-0.5,0,0,0" is a value
        # (argparse alone accepts only "-1" and "-1.5" as negative numbers).
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def populated(self) -> "_Parser":
        """This parser with its arguments added (idempotent)."""
        populate, self._populate = self._populate, None
        if populate is not None:
            populate(self)
        return self

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        return super(_Parser, self.populated()).parse_known_args(args, namespace)

    def format_usage(self) -> str:
        return super(_Parser, self.populated()).format_usage()

    def format_help(self) -> str:
        return super(_Parser, self.populated()).format_help()

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def add_command(sub: Any, name: str, summary: str,
                populate: Callable[[argparse.ArgumentParser], None]) -> None:
    """Register the sub-command ``name`` on the sub-parsers ``sub``; ``populate(parser)`` adds
    its arguments (and ``set_defaults(run=...)``) when the command is used, and every command
    gets ``--quiet``."""

    def full(p: argparse.ArgumentParser) -> None:
        populate(p)
        p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                       help="print no progress on stderr (errors still are)")

    sub.add_parser(name, help=summary, populate=full)


def _progress(args: argparse.Namespace) -> Progress:
    """Progress on stderr, unless ``--quiet``."""
    return Progress.silent() if getattr(args, "quiet", False) else Progress(sys.stderr)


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
    from ..control import CONTROLLERS

    return ("; ".join(f"{name}: {summary}" for name, summary in CONTROLLERS.summaries().items())
            + "; or your own: path/to/file.py:NAME or package.module:NAME (NAME a controller "
              "or a function (plant, reference) -> controller)")


def _add_model_options(p: argparse.ArgumentParser) -> None:
    from ..control import SWITCHING, SwingUpSupervisor

    g = p.add_argument_group("controller, plant and reference")
    g.add_argument("--controller", required=True, metavar="NAME", help=_controller_help())
    g.add_argument("--switching", choices=list(SWITCHING), default=None,
                   help="switching function of the sliding-mode law (controller default when "
                        "omitted)")
    g.add_argument("--phi", type=float, default=None, metavar="W",
                   help="boundary-layer width of sat/tanh switching [1/s]")
    g.add_argument("--swingup", choices=list(SwingUpSupervisor.SWINGUPS), default=None,
                   help="swing-up law of --controller swingup (energy: Fantoni, Lozano and "
                        "Spong 2000, the default; trajopt: an optimised trajectory with a "
                        "time-varying LQR, designed once and kept in the cache)")
    g.add_argument("--trajectory", type=Path, default=None, metavar="FILE.npz",
                   help="with --swingup trajopt: follow this saved trajectory (refused if "
                        "designed for another plant or torque limit)")
    g.add_argument("--then", default=None, metavar="NAME",
                   help="what --controller swingup does once balanced: balance (default), "
                        "ts (hand over to the TS regulator, its reference's amplitude ramped "
                        "in), smr or exact (the same, then over to that regulator 2 s after "
                        "the ramp)")
    g.add_argument("--soft-start", action="store_true", default=None,
                   help="start a tracking controller (ts, smr, exact) without a kick: the "
                        "reference's amplitude ramped in over 3 s (smr and exact after a TS "
                        "bridge, 2 s after the ramp)")
    from .options import add_controller_option

    add_controller_option(g)
    g.add_argument("--amplitude", type=float, default=None, metavar="RAD",
                   help="reference amplitude k of y_ref = k sin(omega t) [rad] (default: "
                        "Exosystem.sine's)")
    g.add_argument("--omega", type=float, default=None, metavar="RAD/S",
                   help="reference frequency omega [rad/s] (default: Exosystem.sine's)")
    g.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                   help="TOML file whose top-level keys are PendubotParams fields (m1, m2, l1, "
                        "lc1, lc2, I1, I2, g); used for the plant and the design; missing keys "
                        "keep Table 1 values")


def _add_simulate(sim: argparse.ArgumentParser) -> None:
    from ..simulation import DEFAULTS
    from .options import add_out_options, add_scenario_options

    _add_model_options(sim)
    add_scenario_options(sim)
    g = sim.add_argument_group("output")
    g.add_argument("--record-every", type=_positive_int, default=DEFAULTS["record_every"],
                   metavar="N", help="write every N-th step to trajectory.csv (metrics use "
                                     "every step; default: %(default)s)")
    add_out_options(g, f"output directory for {TRAJECTORY_FILE} and {METRICS_FILE}")
    sim.set_defaults(run=_cmd_simulate)


def _add_design(des: argparse.ArgumentParser) -> None:
    _add_model_options(des)
    des.set_defaults(run=_cmd_design)


def _port(text: str) -> int:
    """argparse type: a TCP port 0..65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port 0..65535, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port 0..65535, got {text!r}")
    return value


def _add_serve(srv: argparse.ArgumentParser) -> None:
    srv.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                     help="address to listen on (default: %(default)s, this machine only)")
    srv.add_argument("--port", type=_port, default=8050, metavar="N",
                     help="TCP port, 0 for any free one (default: %(default)s)")
    srv.set_defaults(run=_cmd_serve)


def _cmd_serve(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    try:
        from ..serve.app import serve
    except ImportError as exc:
        if not (exc.name or "").startswith(("aiohttp", "threadpoolctl")):
            raise
        raise _Unavailable("the playground needs the serve extra: "
                           "pip install 'pendubot[serve]'") from None

    def ready(url: str) -> None:
        print(f"pendubot playground at {url} (Ctrl-C to stop)", flush=True)

    serve(args.host, args.port, ready)
    return EXIT_OK


def _add_reproduce(rep: argparse.ArgumentParser) -> None:
    from .options import add_out_options

    add_out_options(rep, "output directory")
    rep.add_argument("--duration", type=float, default=None, metavar="S",
                     help="length of each run [s] (default: reproduce's)")
    rep.add_argument("--dt", type=float, default=None, metavar="S",
                     help="integration step [s] (default: reproduce's)")
    rep.set_defaults(run=_cmd_reproduce)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pendubot`` command.

    Each sub-command's arguments are added when that sub-command is parsed or its help is
    shown (:class:`_Parser`), so building the parser imports nothing heavy.
    """
    from .analysis import add_commands as add_analysis_commands
    from .animate import add_commands as add_animate_commands
    from .campaign import add_commands as add_campaign_commands
    from .leaderboard import add_commands as add_leaderboard_commands

    parser = _Parser(prog=PROG, description="The Pendubot and its tracking controllers "
                     "(LACCEI 2021 paper, with the corrections of docs/corrections.md).")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print no progress on stderr (errors still are)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_command(sub, "simulate", "simulate one closed loop and write its trajectory and "
                "metrics", _add_simulate)
    add_command(sub, "design", "print a controller design (rules, gains, A1/A2 checks)",
                _add_design)
    add_command(sub, "reproduce", "reproduce the paper's section IV (figures, metrics, report) "
                "into DIR", _add_reproduce)
    add_campaign_commands(sub, _positive_int)
    add_analysis_commands(sub)
    add_leaderboard_commands(sub)
    add_animate_commands(sub)
    add_command(sub, "serve", "start the live playground, a local web page (needs the serve "
                "extra)", _add_serve)
    return parser


# -- building blocks (each a thin call into the package) --------------------------------------

#: Names the commands take from the heavy layers, imported on first use (PEP 562) and looked
#: up through this module (:func:`_lazy`), so that a test can replace one.
_LAZY = {"simulate": "..simulation"}


__getattr__, _ = lazy_names(globals(), _LAZY)


def _lazy(name: str) -> Any:
    """``name`` of :data:`_LAZY` as this module holds it now."""
    return getattr(sys.modules[__name__], name)


def _plant(args: argparse.Namespace) -> Pendubot:
    """The design model (``--params``, Table 1 by default)."""
    from ..model import Pendubot
    from .options import params_from_file

    return Pendubot(params_from_file(args.params))


def _reference(args: argparse.Namespace) -> tuple[Exosystem, dict[str, Any]]:
    """The sine reference and its effective settings (defaults read from ``Exosystem.sine``)."""
    from ..reference import Exosystem

    given = {k: v for k, v in (("amplitude", args.amplitude), ("omega", args.omega))
             if v is not None}
    ref = Exosystem.sine(**given)
    bound = inspect.signature(Exosystem.sine).bind(**given)
    bound.apply_defaults()
    return ref, {"kind": "sine", **bound.arguments, **ref.to_dict()}


def _controller_options(args: argparse.Namespace) -> dict[str, Any]:
    from ..control import CONTROLLERS
    from .options import controller_options

    options = controller_options(args.controller_option, {
        "switching": ("--switching", args.switching), "phi": ("--phi", args.phi),
        "then": ("--then", args.then), "swingup": ("--swingup", args.swingup),
        "soft_start": ("--soft-start", getattr(args, "soft_start", None)),
        "trajectory": ("--trajectory", None if args.trajectory is None else str(args.trajectory))})
    spec = CONTROLLERS.get(args.controller)
    if args.swingup is not None and (spec is None or spec.task != "swingup"):
        raise PendubotError(f"--swingup chooses the swing-up law of a swing-up controller "
                            f"({', '.join(CONTROLLERS.names('swingup'))}), not of "
                            f"{args.controller}")
    if args.trajectory is not None and args.swingup != "trajopt":
        raise PendubotError("--trajectory is followed by --swingup trajopt; add it")
    if args.phi is not None:
        param = None if spec is None else inspect.signature(spec.build).parameters.get(
            "switching")
        switching = args.switching if args.switching is not None else (
            None if param is None else param.default)
        if switching is not None and switching not in ("sat", "tanh"):
            raise PendubotError(f"--phi sets the boundary layer of sat or tanh switching; "
                                f"{args.controller} switches with {switching!r} "
                                f"({'given' if args.switching else 'its default'}): add "
                                "--switching sat or tanh, or drop --phi")
    return options


def _design(args: argparse.Namespace, plant: Pendubot, reference: Exosystem) -> ControllerDesign:
    from ..control import make_controller

    return make_controller(args.controller, plant, reference, **_controller_options(args))


# -- commands ---------------------------------------------------------------------------------

#: Bytes of trajectory.csv per value written (``%.17g`` and a separator).
_CSV_BYTES_PER_VALUE = 25


def _check_output_size(args: argparse.Namespace, scenario) -> None:
    """Refuse a trajectory whose arrays or file cannot fit, before the run starts."""
    from ..simulation import step_count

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


def _cmd_simulate(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    from ..io import atomic_write_text, check_out_dir, result_dir
    from ..model import Pendubot
    from ..runfiles import design_settings, metrics_json, run_record, trajectory_csv
    from .options import params_from_file, scenario_from_args

    # Validate everything before running and before touching the output directory; the
    # output directory before the design, which may compile (and report it) on a cold cache.
    design_plant = _plant(args)
    plant = design_plant if args.plant_params is None else Pendubot(
        params_from_file(args.plant_params))
    scenario = scenario_from_args(args)
    reference, ref_settings = _reference(args)
    check_out_dir(args.out, "simulate", force=args.force)
    design = _design(args, design_plant, reference)
    _check_output_size(args, scenario)

    res = _lazy("simulate")(plant, design, record_every=args.record_every,
                            **scenario.simulate_kwargs())
    record = run_record(
        command=shlex.join([PROG, *argv]), argv=[PROG, *argv], metrics=res.metrics(),
        config=res.config,
        controller={"name": res.config["controller"], "options": _controller_options(args),
                    "settings": design_settings(design)},
        scenario=scenario.to_dict(), params=design_plant.params.to_dict(),
        params_file=None if args.params is None else str(args.params),
        plant_params=plant.params.to_dict(),
        plant_params_file=None if args.plant_params is None else str(args.plant_params),
        reference=ref_settings, rows=res.t.size)
    with result_dir(args.out, "simulate", force=args.force) as stage:
        atomic_write_text(stage / TRAJECTORY_FILE, trajectory_csv(res.table()))
        atomic_write_text(stage / METRICS_FILE, metrics_json(record))
    args.published = True
    print(_summary(args, res, design))
    return EXIT_OK


def _summary(args: argparse.Namespace, res: Result, design=None) -> str:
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
    if design is not None:
        from ..analysis.modes import swingup_summary

        lines += swingup_summary(design, res)
    out = Path(args.out)
    lines.append(f"wrote {out / TRAJECTORY_FILE} ({res.t.size} rows) and {out / METRICS_FILE}")
    return "\n".join(lines)


def _cmd_design(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    plant = _plant(args)
    reference, _ = _reference(args)
    print(_design(args, plant, reference).describe())
    return EXIT_OK


def _cmd_reproduce(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    from ..io import check_out_dir
    from ..simulation import step_count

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
    # A report layer without progress reporting (a substitute one) still runs.
    extra = {"progress": progress} if "progress" in inspect.signature(reproduce).parameters else {}
    path = reproduce(args.out, **options, **extra)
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
    from ..io import RESULT_KINDS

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
    """SIGTERM raises :class:`Terminated` in the main thread while the block runs.

    A signal's exception raised while Python code runs inside a C callback (llvmlite calls
    one for every function numba compiles) is printed and dropped by ctypes, and the command
    would go on as if not stopped.  ``sys.unraisablehook`` sees it dropped: the block's hook
    prints nothing and has the signal sent again 10 ms later from a thread (sent from the
    hook itself, it would be raised inside the hook and dropped again), so that it is raised
    once the callback has returned; dropped again, it is sent again.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _on_sigterm)
    old_hook = sys.unraisablehook

    def redeliver(unraisable) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, KeyboardInterrupt):  # SIGINT's, or Terminated (SIGTERM's)
            signum = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
            threading.Timer(0.01, os.kill, (os.getpid(), signum)).start()
            return
        old_hook(unraisable)

    sys.unraisablehook = redeliver
    try:
        yield
    finally:
        sys.unraisablehook = old_hook
        signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pendubot`` command with ``argv`` (``sys.argv[1:]`` when None).

    With ``argv`` None (the command itself, in a process of its own) the objects alive once
    the arguments are parsed, and again at the end, are frozen (:func:`gc.freeze`), so that
    the collector does not go over the modules of numba, SciPy, python-control and
    matplotlib again at each full collection and at exit (what it saves:
    ``docs/design/infrastructure.md``).  Called with a list (tests, other programs), nothing
    is frozen.

    Returns
    -------
    int
        The exit status: 0 success, 2 bad input (one line on stderr), 1 unavailable
        command, 130 interrupted (SIGINT), 143 terminated (SIGTERM).
    """
    freeze = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    # Warnings (NumPy overflow on the way to a refused design, ...) are held back: after a
    # success they are shown, after an error only its one line is.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        code = _run(argv, freeze)
    if freeze:
        gc.freeze()
    if code == EXIT_OK:
        for w in caught:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return code


def _run(argv: list[str], freeze: bool = False) -> int:
    """:func:`main` without the handling of warnings; ``freeze``: :func:`gc.freeze` once the
    arguments are parsed."""
    args = None
    try:
        with _sigterm_raises():
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help, --version
                return _exit_code(exc)
            if freeze:
                gc.freeze()
            args.started = time.time() - 1.0  # file times may be rounded down
            progress = _progress(args)
            with progress.compiles():
                return args.run(args, argv, progress)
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
