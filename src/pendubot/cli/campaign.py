"""``pendubot montecarlo`` and ``pendubot robustness``: argument parsing only.

``montecarlo`` is :func:`pendubot.report.campaigns.montecarlo` on a
:class:`pendubot.analysis.campaign.MonteCarloSpec`; ``robustness`` is
:func:`pendubot.report.campaigns.robustness` (``--task tracking``) or
:func:`pendubot.report.campaigns.swingup_robustness` (``--task swingup``).
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from ..errors import PendubotError, require_positive
from ..progress import Progress

if TYPE_CHECKING:  # pragma: no cover
    from ..analysis.scenario import SuccessCriteria

__all__ = ["add_commands", "parse_spread", "parse_vary"]


def parse_spread(text: str) -> float:
    """``"10%"`` or ``"0.1"`` -> 0.1 (a fraction)."""
    t = str(text).strip()
    try:
        v = float(t[:-1]) / 100.0 if t.endswith("%") else float(t)
    except ValueError:
        raise PendubotError(f"--spread must be a percentage like 10% or a fraction like 0.1, "
                            f"got {text!r}") from None
    return v


def parse_vary(text: str) -> tuple[str, ...]:
    """``"m1,m2"`` -> ``("m1", "m2")``; an empty name or a name given twice is refused."""
    names = tuple(v.strip() for v in str(text).split(","))
    if not names or any(not v for v in names):
        raise PendubotError(f"--vary must be comma-separated parameter names with none "
                            f"empty, got {text!r}")
    twice = sorted({v for v in names if names.count(v) > 1})
    if twice:
        raise PendubotError(f"--vary names {', '.join(twice)} twice, got {text!r}")
    return names


def _criteria_defaults() -> dict[str, Any]:
    """The defaults of the success criteria flags, by flag."""
    from ..analysis.scenario import SuccessCriteria

    d = SuccessCriteria()
    return {"--max-error": d.max_error, "--max-torque": d.max_torque,
            "--q1-band": f"{d.q1_min:.6g},{d.q1_max:.6g}"}


def _add_criteria(p: argparse.ArgumentParser) -> None:
    d = _criteria_defaults()
    g = p.add_argument_group("success criteria")
    g.add_argument("--max-error", type=float, default=d["--max-error"], metavar="RAD",
                   help="threshold on the second-half mean |q2 - y_ref| [rad] (default %(default)g)")
    g.add_argument("--max-torque", type=float, default=d["--max-torque"], metavar="NM",
                   help="torque limit of a successful run [N m] (default %(default)g)")
    g.add_argument("--q1-band", default=d["--q1-band"], metavar="LO,HI",
                   help="band for q1 [rad] (default %(default)s: the TS membership support)")


def _criteria(args: argparse.Namespace) -> SuccessCriteria:
    from ..analysis.scenario import SuccessCriteria

    parts = str(args.q1_band).split(",")
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError:
        raise PendubotError(f"--q1-band must be two numbers LO,HI in rad, got {args.q1_band!r}") \
            from None
    return SuccessCriteria(q1_min=lo, q1_max=hi, max_torque=args.max_torque,
                           max_error=args.max_error)


def _campaign_criteria(args: argparse.Namespace):
    """Swing-up criteria for a registered swing-up controller, else the tracking ones."""
    from ..analysis.scenario import SwingUpCriteria
    from ..control import CONTROLLERS

    spec = CONTROLLERS.get(args.controller)
    if spec is None or spec.task != "swingup":
        for flag, value in (("--swingup", args.swingup),
                            ("--balanced-within", args.balanced_within)):
            if value is not None:
                raise PendubotError(f"{flag} goes with a swing-up controller "
                                    f"({', '.join(CONTROLLERS.names('swingup'))}), not with "
                                    f"{args.controller}")
        return _criteria(args)
    within = {} if args.balanced_within is None else {"balanced_within": args.balanced_within}
    return SwingUpCriteria(**within)


def add_commands(sub, positive_int) -> None:
    """Add ``montecarlo`` and ``robustness`` to the sub-parsers ``sub`` (their arguments when
    used: :func:`pendubot.cli.main.add_command`)."""
    from .main import add_command

    add_command(sub, "montecarlo", "Monte Carlo campaign over drawn plant parameters (chunked, "
                "resumable, local cores or a Dask cluster)",
                functools.partial(_add_montecarlo, positive_int=positive_int))
    add_command(sub, "robustness", "robustness benchmark: parameters +-25 %%, noise, lag, delay, "
                "perturbations; score per category (--task swingup: the double_pendulum "
                "project's swing-up protocol)", _add_robustness)


def _add_montecarlo(mc: argparse.ArgumentParser, positive_int) -> None:
    from ..analysis.campaign import DEFAULT_CHUNK_SIZE, DISTRIBUTIONS, VARIED_DEFAULT
    from ..control import CONTROLLERS
    from .options import add_controller_option, add_out_options, add_scenario_options

    mc.add_argument("--controller", required=True, metavar="NAME",
                    help=f"{', '.join(CONTROLLERS)}, path/to/file.py:NAME or "
                         "package.module:NAME")
    mc.add_argument("--runs", type=positive_int, required=True, metavar="N")
    mc.add_argument("--spread", default="10%", metavar="P",
                    help="relative spread of each varied parameter, 0 <= P < 100 %% "
                         "(e.g. 10%% or 0.1; default %(default)s)")
    mc.add_argument("--distribution", choices=DISTRIBUTIONS, default="uniform",
                    help="uniform: factor 1 + P U(-1, 1); normal: 1 + P N(0, 1) truncated at "
                         "2 sigma (default %(default)s)")
    mc.add_argument("--vary", default=",".join(VARIED_DEFAULT), metavar="NAMES",
                    help="comma-separated parameters to draw (default %(default)s)")
    mc.add_argument("--seed", type=int, default=0, metavar="S",
                    help="campaign seed: parameters and noise of run i follow from (S, i)")
    mc.add_argument("--chunk-size", type=positive_int, default=DEFAULT_CHUNK_SIZE, metavar="N",
                    help="runs per chunk file (default %(default)s)")
    mc.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                    help="nominal parameters (the design model; Table 1 by default)")
    mc.add_argument("--resume", action="store_true",
                    help="continue the campaign in --out (its settings must match)")
    mc.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: this "
                         "machine's cores)")
    mc.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                    help="seconds to wait for the scheduler (default %(default)g)")
    mc.add_argument("--no-progress", dest="quiet", action="store_true",
                    default=argparse.SUPPRESS, help="the same as --quiet")
    mc.add_argument("--swingup", default=None, metavar="LAW",
                    help="with a swing-up controller: its swing-up law (energy, trajopt)")
    mc.add_argument("--balanced-within", type=float, default=None, metavar="S",
                    help="with a swing-up controller: a run succeeds when balanced within S "
                         "seconds (default 4)")
    add_controller_option(mc)
    add_scenario_options(mc, seed=False)
    _add_criteria(mc)
    add_out_options(mc, "campaign directory (campaign.json, chunks/, runs.csv, summary.json, "
                        "histograms.png)")
    mc.set_defaults(run=_cmd_montecarlo)


def _add_robustness(rb: argparse.ArgumentParser) -> None:
    from ..analysis.robustness_swingup import TASKS as SWINGUP_TASKS
    from ..control import CONTROLLERS
    from .options import add_controller_option, add_out_options, add_scenario_options

    rb.add_argument("--controller", required=True, metavar="NAME",
                    help=f"controller to score ({', '.join(CONTROLLERS)}, "
                         "path/to/file.py:NAME, package.module:NAME), or 'all' (every "
                         "controller of the --task)")
    rb.add_argument("--task", choices=("tracking", "swingup"), default="tracking",
                    help="tracking: this package's benchmark on the paper's scenario "
                         "(default); swingup: the double_pendulum project's protocol from "
                         "hanging (docs/robustness.md), no scenario or criteria flags")
    rb.add_argument("--plant", default=None, metavar="TASK",
                    help=f"with --task swingup: {', '.join(SWINGUP_TASKS)} or all (default "
                         f"{SWINGUP_TASKS[0]})")
    rb.add_argument("--swingup", default=None, metavar="LAW",
                    help="with --task swingup: the swing-up law option of the controller "
                         "(e.g. energy, trajopt)")
    rb.add_argument("--protocol", choices=("adapted", "realistic"), default="adapted",
                    help="with --task tracking: adapted (default: this package's levels, the "
                         "controller at every step) or realistic (the double_pendulum "
                         "protocol's categories and levels plus friction, the controller at "
                         "1 kHz unless --controller-rate, --max-error 0.05 unless given; "
                         "docs/robustness.md)")
    rb.add_argument("--soft-start", action="store_true",
                    help="score the tracking controllers with their soft start (ts, smr, "
                         "exact: the reference's amplitude ramped in, no start-up kick); "
                         "with --controller all, those three")
    rb.add_argument("--seed", type=int, default=0, metavar="S")
    add_controller_option(rb)
    add_scenario_options(rb, seed=False)
    _add_criteria(rb)
    add_out_options(rb, "output directory for robustness.csv, .json, .md and figures")
    rb.set_defaults(run=_cmd_robustness)


def _cmd_montecarlo(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    from ..analysis.campaign import MonteCarloSpec
    from ..report.campaigns import montecarlo
    from .options import controller_options, params_from_file, scenario_from_args

    if args.plant_params is not None:
        raise PendubotError("montecarlo draws the plant parameters itself; use --params for the "
                            "nominal parameters")
    require_positive("--connect-timeout", args.connect_timeout)
    if args.resume and args.force:
        raise PendubotError("--resume continues the campaign in --out and --force replaces it; "
                            "give one of them")
    spec = MonteCarloSpec(
        controller=args.controller, runs=args.runs, spread=parse_spread(args.spread),
        distribution=args.distribution, seed=args.seed, varied=parse_vary(args.vary),
        scenario=scenario_from_args(args, seed=False), criteria=_campaign_criteria(args),
        chunk_size=args.chunk_size, nominal=params_from_file(args.params),
        options=controller_options(args.controller_option,
                                   {"swingup": ("--swingup", args.swingup)}))
    s = montecarlo(spec, args.out, resume=args.resume, scheduler=args.scheduler,
                   progress=progress, connect_timeout=args.connect_timeout, force=args.force)
    args.published = True
    print(f"{spec.controller}: {s['runs']} runs, success rate {s['success_rate'] * 100:.1f} %, "
          f"{s['diverged']} diverged")
    p = s["percentiles"]["mean_abs_error"]
    b = s["percentiles"]["balanced_at"]
    if spec.criteria.KIND == "swingup":
        print(f"  success: balanced within {spec.criteria.balanced_within:g} s"
              + ("" if not b else f"; balance time median {b['p50']:.4g} s (5-95 % of the "
                 f"balanced runs: {b['p5']:.4g} .. {b['p95']:.4g})"))
    elif p:
        print(f"  mean |e| median {p['p50']:.4g} rad (5-95 %: {p['p5']:.4g} .. {p['p95']:.4g})")
    print(f"wrote {Path(args.out) / 'runs.csv'}, summary.json, histograms.png")
    return 0


def _task_controllers(args: argparse.Namespace) -> list[str]:
    """The controllers ``--controller`` names for ``--task``; a registered controller of the
    other task is refused."""
    from ..control import CONTROLLERS

    if args.controller == "all":
        return list(CONTROLLERS.names(args.task))
    spec = CONTROLLERS.get(args.controller)
    if spec is not None and spec.task != args.task:
        raise PendubotError(f"--controller {args.controller} is a {spec.task} controller; "
                            f"--task {args.task} scores "
                            f"{', '.join(CONTROLLERS.names(args.task))} (or give "
                            f"--task {spec.task})")
    return [args.controller]


def _swingup_flags_unused(args: argparse.Namespace) -> None:
    """Refuse the scenario and criteria flags under ``--task swingup`` (its task is fixed)."""
    from .options import IMPERFECTION_FLAGS

    d = _criteria_defaults()
    flags = ["--scenario", "--duration", "--dt", "--method", "--disturbance", "--x0",
             "--plant-params", *IMPERFECTION_FLAGS]
    given = [f for f in flags if getattr(args, f.lstrip("-").replace("-", "_"), None)
             is not None]
    given += [f for f, v in (("--max-error", args.max_error), ("--max-torque", args.max_torque),
                             ("--q1-band", args.q1_band)) if v != d[f]]
    if given:
        raise PendubotError(f"--task swingup runs the fixed task of its protocol (from hanging, "
                            f"--plant); {', '.join(given)} does not apply")


def _cmd_robustness_swingup(args: argparse.Namespace, progress: Progress) -> int:
    from ..analysis.robustness_swingup import TASKS
    from ..io import check_out_dir
    from ..report.campaigns import robustness_markdown, swingup_robustness

    _swingup_flags_unused(args)
    plant = TASKS[0] if args.plant is None else args.plant
    if plant != "all" and plant not in TASKS:
        raise PendubotError(f"--plant must be one of {', '.join(TASKS)} or all, got {plant!r}")
    tasks = list(TASKS) if plant == "all" else [plant]
    names = _task_controllers(args)
    options = {} if args.swingup is None else {"swingup": args.swingup}
    check_out_dir(args.out, "robustness", force=args.force)
    results = swingup_robustness(names, tasks, args.out, options=options, seed=args.seed,
                                 progress=progress, force=args.force)
    args.published = True
    print(robustness_markdown(results))
    print(f"wrote {Path(args.out) / 'robustness.csv'}, robustness_levels.csv, robustness.json "
          "and robustness.md")
    return 0


def _cmd_robustness(args: argparse.Namespace, argv: Sequence[str], progress: Progress) -> int:
    from ..io import check_out_dir
    from ..report.campaigns import robustness, robustness_markdown
    from .options import controller_options, scenario_from_args

    if args.task == "swingup":
        if args.soft_start or args.protocol != "adapted" or args.controller_option:
            raise PendubotError("--soft-start, --protocol and --controller-option go with "
                                "--task tracking")
        return _cmd_robustness_swingup(args, progress)
    for flag in ("plant", "swingup"):
        if getattr(args, flag) is not None:
            raise PendubotError(f"--{flag} goes with --task swingup")
    if args.plant_params is not None:
        raise PendubotError("robustness varies the plant itself; --plant-params does not apply")
    names = _task_controllers(args)
    if args.controller_option and args.controller == "all":
        raise PendubotError("--controller-option sets an option of one controller's design; "
                            "give one --controller, not all")
    design = controller_options(args.controller_option,
                                {"soft_start": ("--soft-start", True if args.soft_start else None)})
    if args.soft_start:
        from ..control import SwingUpSupervisor

        soft = SwingUpSupervisor.trackers()
        names = [n for n in names if n in soft] if args.controller == "all" else names
    options = {"options": design} if design else {}
    scenario = scenario_from_args(args, seed=False)
    if args.protocol == "realistic" and args.max_error == _criteria_defaults()["--max-error"]:
        from ..analysis.robustness import REALISTIC_MAX_ERROR

        args.max_error = REALISTIC_MAX_ERROR
    criteria = _criteria(args)
    options["protocol"] = args.protocol
    check_out_dir(args.out, "robustness", force=args.force)
    results = robustness(names, args.out, scenario=scenario, criteria=criteria, seed=args.seed,
                         progress=progress, force=args.force, **options)
    args.published = True
    print(robustness_markdown(results))
    print(f"wrote {Path(args.out) / 'robustness.csv'}, robustness.json, robustness.md and figures")
    return 0
