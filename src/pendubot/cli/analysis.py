"""``pendubot analyze`` and ``pendubot compare``: argument parsing only."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

from ..progress import Progress

__all__ = ["add_commands"]


def add_commands(sub) -> None:
    """Add ``analyze`` and ``compare`` to the sub-parsers ``sub`` (their arguments when used:
    :func:`pendubot.cli.main.add_command`)."""
    from .main import add_command

    add_command(sub, "analyze", "linear analysis at the operating points: controllability, "
                "transmission zeros tau -> q2, zero dynamics, and what they mean for a "
                "controller", _add_analyze)
    add_command(sub, "compare", "every controller on the same scenarios (nominal, disturbed, "
                "10 %% model mismatch, torque limit): table and figures", _add_compare)


def _add_analyze(an: argparse.ArgumentParser) -> None:
    from ..control import CONTROLLERS
    from .options import add_out_options

    an.add_argument("--controller", choices=list(CONTROLLERS), default="smc",
                    help="controller whose closed loop is simulated to show q1 and q1 + q2 "
                         "(default %(default)s)")
    an.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                    help="model parameters (Table 1 by default)")
    an.add_argument("--duration", type=float, default=20.0, metavar="S",
                    help="length of the illustrating run [s] (default %(default)g)")
    an.add_argument("--dt", type=float, default=5e-5, metavar="S",
                    help="step of the illustrating run [s] (default %(default)g)")
    add_out_options(an, "also write analysis.md, analysis.json and internal_dynamics.png",
                    required=False)
    an.set_defaults(run=_cmd_analyze)


def _add_compare(cp: argparse.ArgumentParser) -> None:
    from ..control import CONTROLLERS
    from .options import add_out_options, add_scenario_options

    cp.add_argument("--controllers", default=",".join(CONTROLLERS.names("tracking")),
                    metavar="NAMES",
                    help="comma-separated controller names (default %(default)s)")
    cp.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                    help="nominal parameters (Table 1 by default)")
    add_scenario_options(cp)
    add_out_options(cp, "output directory for compare.md, compare.json and figures")
    g = cp.add_argument_group("animation")
    g.add_argument("--animate", nargs="?", const="compare.gif", default=None,
                   metavar="FILE.gif|FILE.mp4",
                   help="also write one animation of every controller side by side on the "
                        "nominal scenario into DIR (file name; %(const)s when given alone)")
    from .animate import add_animation_rate_options

    add_animation_rate_options(g, fps=15.0)
    cp.set_defaults(run=_cmd_compare)


def _cmd_analyze(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    from ..io import check_out_dir
    from ..report.analysis import analyze
    from .options import params_from_file

    if args.out is not None:
        check_out_dir(args.out, "analyze", force=args.force)
    text = analyze(args.controller, params=params_from_file(args.params),
                   duration=args.duration, dt=args.dt, out=args.out, force=args.force)
    args.published = args.out is not None
    print(text)
    return 0


def _cmd_compare(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    from ..control import CONTROLLERS
    from ..errors import PendubotError
    from ..io import check_out_dir
    from ..report.compare import check_animation, compare, comparison_markdown
    from .options import params_from_file, scenario_from_args

    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    bad = [c for c in names if c not in CONTROLLERS and ":" not in c]
    if bad or not names:
        raise PendubotError(f"unknown controller(s) {', '.join(bad) or '(none given)'}; known: "
                            f"{', '.join(CONTROLLERS)}")
    if len(set(names)) != len(names):
        raise PendubotError(f"--controllers names a controller twice: {args.controllers!r}")
    base = scenario_from_args(args)
    check_animation(args.animate, args.fps, args.speed)
    check_out_dir(args.out, "compare", force=args.force)
    cmp = compare(args.out, controllers=names, base=base, nominal=params_from_file(args.params),
                  animate=args.animate, fps=args.fps, speed=args.speed, progress=progress,
                  force=args.force)
    args.published = True
    print(comparison_markdown(cmp))
    print(f"wrote {Path(args.out) / 'compare.md'}, compare.json and figures"
          + (f" and {Path(args.out) / args.animate}" if args.animate else ""))
    return 0
