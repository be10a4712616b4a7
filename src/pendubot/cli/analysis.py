"""``pendubot analyze`` and ``pendubot compare``: argument parsing only."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

from ..control import CONTROLLERS
from ..io import check_out_dir
from .options import add_out_options, add_scenario_options, params_from_file, scenario_from_args

__all__ = ["add_commands"]


def add_commands(sub) -> None:
    """Add ``analyze`` and ``compare`` to the sub-parsers ``sub``."""
    an = sub.add_parser("analyze", help="linear analysis at the operating points: "
                        "controllability, transmission zeros tau -> q2, zero dynamics, and what "
                        "they mean for a controller")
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

    cp = sub.add_parser("compare", help="every controller on the same scenarios (nominal, "
                        "disturbed, 10 %% model mismatch, torque limit): table and figures")
    cp.add_argument("--controllers", default=",".join(CONTROLLERS), metavar="NAMES",
                    help="comma-separated controller names (default %(default)s)")
    cp.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                    help="nominal parameters (Table 1 by default)")
    add_scenario_options(cp)
    add_out_options(cp, "output directory for compare.md, compare.json and figures")
    cp.set_defaults(run=_cmd_compare)


def _cmd_analyze(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from ..report.analysis import analyze

    if args.out is not None:
        check_out_dir(args.out, "analyze", force=args.force)
    text = analyze(args.controller, params=params_from_file(args.params),
                   duration=args.duration, dt=args.dt, out=args.out, force=args.force)
    args.published = args.out is not None
    print(text)
    return 0


def _cmd_compare(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from ..errors import PendubotError
    from ..report.compare import compare, comparison_markdown

    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    bad = [c for c in names if c not in CONTROLLERS]
    if bad or not names:
        raise PendubotError(f"unknown controller(s) {', '.join(bad) or '(none given)'}; known: "
                            f"{', '.join(CONTROLLERS)}")
    if len(set(names)) != len(names):
        raise PendubotError(f"--controllers names a controller twice: {args.controllers!r}")
    base = scenario_from_args(args)
    check_out_dir(args.out, "compare", force=args.force)
    cmp = compare(args.out, controllers=names, base=base, nominal=params_from_file(args.params),
                  force=args.force)
    args.published = True
    print(comparison_markdown(cmp))
    print(f"wrote {Path(args.out) / 'compare.md'}, compare.json and figures")
    return 0
