"""``pendubot animate RUN_DIR --out FILE.gif|FILE.mp4``: argument parsing only."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Sequence

__all__ = ["add_commands", "add_animation_rate_options"]


def add_animation_rate_options(p: argparse.ArgumentParser, *, fps: float = 30.0) -> None:
    """``--fps`` and ``--speed`` (checked by :func:`pendubot.animation.frame_times`)."""
    p.add_argument("--fps", type=float, default=fps, metavar="N",
                   help="frames per second, in (0, 100] (default %(default)g)")
    p.add_argument("--speed", type=float, default=1.0, metavar="X",
                   help="simulated seconds per real second; 1.0 is real time (default "
                        "%(default)g)")


def add_commands(sub) -> None:
    """Add ``animate`` to the sub-parsers ``sub`` (its arguments when used)."""
    from .main import add_command

    add_command(sub, "animate", "animate a 'pendubot simulate' output: the arm to scale, the "
                "reference pose as a ghost, the tip's trail, the torque, q2 vs y_ref and tau "
                "(GIF or MP4)", _add_animate)


def _add_animate(an: argparse.ArgumentParser) -> None:
    an.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                    help="output directory of 'pendubot simulate --out' (trajectory.csv, "
                         "metrics.json)")
    an.add_argument("--out", required=True, type=Path, metavar="FILE.gif|FILE.mp4",
                    help="animation file; the suffix picks the format")
    add_animation_rate_options(an)
    an.add_argument("--trail", action=argparse.BooleanOptionalAction, default=True,
                    help="draw the trail of the tip over the last second (default: on)")
    an.add_argument("--start", type=float, default=0.0, metavar="S",
                    help="simulated time of the first frame [s] (default %(default)g)")
    an.add_argument("--stop", type=float, default=None, metavar="S",
                    help="end the animation at this simulated time [s] (default: the end "
                         "of the run, or its divergence)")
    an.add_argument("--dpi", type=float, default=100.0, metavar="N",
                    help="pixels per inch (a panel is 7 x 3.5 in; default %(default)g)")
    an.set_defaults(run=_cmd_animate)


def _cmd_animate(args: argparse.Namespace, argv: Sequence[str], progress: Any) -> int:
    from ..animation import animate
    from ..animation import check_path
    from ..simulation import Result

    check_path(args.out)  # before reading the run: a bad suffix costs nothing
    res = Result.read(args.run_dir)
    info = animate(res, args.out, fps=args.fps, speed=args.speed, trail=args.trail,
                   start=args.start, stop=args.stop, dpi=args.dpi)
    note = (f", stops at the divergence (t = {res.diverged_at:.4g} s)"
            if res.diverged_at is not None and info.end >= res.diverged_at else "")
    print(f"wrote {info.path}: {info.frames} frames at {info.fps:g} fps, simulated "
          f"[{info.start:g}, {info.end:.4g}] s at speed {info.speed:g}{note}; "
          f"{info.size_bytes / 1024:.0f} KiB in {info.render_seconds:.1f} s")
    return 0
