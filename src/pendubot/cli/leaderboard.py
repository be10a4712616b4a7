"""``pendubot leaderboard``: score a trajectory file, or run the leaderboard task (parsing only).

``pendubot leaderboard --score FILE.csv --version v1|v2 [--json]``
    :func:`pendubot.analysis.leaderboard.score_file`; prints the criteria and the score (one
    JSON object with ``--json``).
``pendubot leaderboard --version v1|v2 --controller NAME --out DIR [--json]``
    designs ``NAME`` on the leaderboard plant (reference ``y_ref = 0``: upright, ``q2 = 0``),
    :func:`pendubot.analysis.leaderboard.run_task`, and writes ``DIR/trajectory.csv`` (their
    layout) and ``DIR/score.json`` together through :func:`pendubot.io.result_dir`.
"""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path
from typing import Any, Sequence


__all__ = ["add_commands", "TRAJECTORY_FILE", "SCORE_FILE"]

TRAJECTORY_FILE = "trajectory.csv"
SCORE_FILE = "score.json"

_LABELS = (("success", "success", ""), ("swingup_time", "swing-up time", "s"),
           ("energy", "energy", "J"), ("max_tau", "max torque", "N m"),
           ("integ_tau", "integrated torque", "N m s"), ("tau_cost", "torque cost", "N^2 m^2 s"),
           ("tau_smoothness", "torque smoothness", "N m"),
           ("velocity_cost", "velocity cost", "rad^2/s"), ("score", "score", ""))


def add_commands(sub) -> None:
    """Add ``leaderboard`` to the sub-parsers ``sub`` (its arguments when used)."""
    from .main import add_command

    add_command(sub, "leaderboard", "the double_pendulum pendubot leaderboards (v1, v2): score "
                "a trajectory file, or run their task with a controller", _add_leaderboard)


def _add_leaderboard(lb: argparse.ArgumentParser) -> None:
    from ..analysis.leaderboard import VERSIONS
    from ..control import CONTROLLERS, SwingUpSupervisor

    lb.add_argument("--version", required=True, choices=list(VERSIONS),
                    help="leaderboard: its plant (params_v1/v2) and its score formula")
    what = lb.add_mutually_exclusive_group(required=True)
    what.add_argument("--score", type=Path, default=None, metavar="FILE.csv",
                      help="score this trajectory file (their layout: time,pos_meas1,pos_meas2,"
                           "vel_meas1,vel_meas2,tau_con1,tau_con2, their angles)")
    what.add_argument("--controller", default=None, metavar="NAME",
                      help="run the task (RK4, dt 0.002 s, 10 s, |tau| <= 6 N m, from hanging) "
                           f"with this controller ({', '.join(CONTROLLERS)}, "
                           "path/to/file.py:NAME, package.module:NAME), designed on the "
                           "leaderboard plant")
    lb.add_argument("--swingup", choices=list(SwingUpSupervisor.SWINGUPS), default=None,
                    help="with --controller swingup: its swing-up law (trajopt: the trajectory "
                         "is optimised for this leaderboard's score, its torque limit and "
                         "durations of 1.0-2.2 s, or the design shipped for it)")
    lb.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help=f"with --controller: write {TRAJECTORY_FILE} and {SCORE_FILE} here")
    lb.add_argument("--json", action="store_true",
                    help="print the criteria and the score as one JSON object")
    lb.set_defaults(run=_cmd_leaderboard)


def _table(title: str, values: dict) -> str:
    lines = [title]
    for key, label, unit in _LABELS:
        v = values[key]
        text = ("yes" if v else "no") if key == "success" else (
            "inf" if v is None else f"{v:.10g}")
        lines.append(f"  {label:<18} {text}{' ' + unit if unit and v is not None else ''}")
    return "\n".join(lines)


def _cmd_leaderboard(args: argparse.Namespace, argv: Sequence[str], progress: Any) -> int:
    from ..analysis import leaderboard as lb
    from ..errors import PendubotError
    from ..io import prepare_out_dir, result_dir, write_json

    if args.score is not None:
        if args.out is not None:
            raise PendubotError("--out goes with --controller (--score only reads FILE.csv)")
        values = lb.score_file(args.score, args.version).to_dict()
        print(json.dumps(values) if args.json else
              _table(f"{args.version} leaderboard: {args.score}", values))
        return 0
    if args.out is None:
        raise PendubotError("--controller needs --out DIR for the trajectory and the score")
    if args.controller == "all":
        return _rank_all(args, argv, progress)
    if args.swingup is not None and args.controller != "swingup":
        raise PendubotError(f"--swingup chooses the swing-up law of --controller swingup, "
                            f"not of {args.controller}")
    prepare_out_dir(args.out)
    design, run = lb.swingup_run(args.version, args.controller, args.swingup,
                                 progress=progress)
    values = run.score.to_dict()
    record = _record(args, argv, design, run, args.controller, args.swingup)
    try:
        with result_dir(args.out, "leaderboard") as stage:
            lb.write_trajectory(stage / TRAJECTORY_FILE, run.T, run.X, run.U)
            write_json(stage / SCORE_FILE, record)
    except OSError as exc:
        raise PendubotError(f"cannot write results into {args.out}: "
                            f"{exc.strerror or exc}") from None
    out = Path(args.out)
    print(json.dumps(values) if args.json else
          _table(f"{args.version} leaderboard: {args.controller} ({run.result.status})", values)
          + f"\nwrote {out / TRAJECTORY_FILE} ({run.T.size} rows) and {out / SCORE_FILE}")
    return 0


def _rank_all(args: argparse.Namespace, argv: Sequence[str], progress: Any) -> int:
    """``--controller all``: every swing-up law of the supervisor
    (:func:`pendubot.analysis.leaderboard.swingup_variants`), each in ``DIR/swingup-LAW/``,
    ranked by score in ``DIR/ranking.json`` and on stdout."""
    from ..analysis import leaderboard as lb
    from ..errors import PendubotError
    from ..io import prepare_out_dir, result_dir, write_json

    if args.swingup is not None:
        raise PendubotError("--controller all runs every swing-up law; drop --swingup")
    prepare_out_dir(args.out)
    runs = []
    for law, options in lb.swingup_variants():
        design, run = lb.swingup_run(args.version, "swingup", options.get("swingup"),
                                     progress=progress)
        runs.append((f"swingup-{law}", law, design, run))
    runs.sort(key=lambda r: -r[3].score.score)
    ranking = [{"rank": i + 1, "entry": name, **run.score.to_dict()}
               for i, (name, _, _, run) in enumerate(runs)]
    try:
        with result_dir(args.out, "leaderboard") as stage:
            for name, law, design, run in runs:
                (stage / name).mkdir()
                lb.write_trajectory(stage / name / TRAJECTORY_FILE, run.T, run.X, run.U)
                write_json(stage / name / SCORE_FILE,
                           _record(args, argv, design, run, "swingup", law))
            write_json(stage / "ranking.json", {"version": args.version, "ranking": ranking})
    except OSError as exc:
        raise PendubotError(f"cannot write results into {args.out}: "
                            f"{exc.strerror or exc}") from None
    if args.json:
        print(json.dumps({"version": args.version, "ranking": ranking}))
    else:
        print(f"{args.version} leaderboard, every swing-up law of ours:")
        for row in ranking:
            print(f"  {row['rank']}. {row['entry']:<18} score {row['score']:.10g}  swing-up "
                  f"{row['swingup_time']:.4g} s")
        print(f"wrote {Path(args.out)}/ranking.json and one folder per entry")
    return 0


def _record(args, argv, design, run, controller: str, swingup: str | None) -> dict:
    """``score.json`` of one run: the criteria, the task, the plant, the design."""
    from .. import __version__
    from ..analysis import leaderboard as lb

    return {
        **run.score.to_dict(),
        "version": args.version,
        "controller": controller,
        "swingup": swingup,
        "design": design.describe(),
        "status": run.result.status,
        "diverged_at": run.result.diverged_at,
        "task": {"method": lb.TASK_METHOD, "dt": lb.TASK_DT, "duration": lb.TASK_DURATION,
                 "torque_limit": lb.TASK_TORQUE_LIMIT, "x0_ours": list(lb.HANGING),
                 "reference": "y_ref = 0"},
        "plant_params": lb.leaderboard_params(args.version).to_dict(),
        "trajectory": {"file": TRAJECTORY_FILE, "columns": list(lb.CSV_COLUMNS),
                       "rows": int(run.T.size)},
        "command": shlex.join(["pendubot", *argv]),
        "pendubot_version": __version__,
    }
