"""The double_pendulum leaderboards (v1, v2): our swing-up controllers' scores and design times.

Run with ``.venv/bin/python benchmarks/bench_leaderboard.py [--write]``.  For each version:
the trajectory swing-up designed for the task (``pendubot.analysis.leaderboard
.best_trajectory_run``: one collocation per duration, ranked by the score of its run), with
the wall time of the design (without the trajectory cache, so every duration is optimised),
and the energy swing-up with its defaults; each row beside the best published score
(README of ``shared/benchmarks/double-pendulum-leaderboard``: v1 0.891, v2 0.682).

``--write`` stores the chosen trajectories as the package's shipped designs
(``src/pendubot/analysis/data/leaderboard_trajectory_{v}.npz``), which ``pendubot
leaderboard --swingup trajopt`` and the report then load instead of designing again.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

from pendubot.analysis import leaderboard as lb

BEST_PUBLISHED = {"v1": 0.891, "v2": 0.682}
DATA = Path(__file__).resolve().parent.parent / "src" / "pendubot" / "analysis" / "data"


def main(write: bool) -> None:
    print(f"{'version':<8} {'controller':<28} {'score':>8} {'swing-up [s]':>13} "
          f"{'design [s]':>11} {'best published':>15}")
    with tempfile.TemporaryDirectory() as cache:
        # An empty trajectory cache (read at each design), to time the optimisation itself.
        orig = os.environ.get("XDG_CACHE_HOME")
        os.environ["XDG_CACHE_HOME"] = cache
        try:
            for v in lb.VERSIONS:
                t0 = time.perf_counter()
                design, run, margin = lb.best_trajectory_run(v)
                took = time.perf_counter() - t0
                print(f"{v:<8} {f'swingup, trajopt {design.trajectory.duration:g} s, m {margin:g}':<28} "
                      f"{run.score.score:>8.4f} {run.score.swingup_time:>13.3f} {took:>11.1f} "
                      f"{BEST_PUBLISHED[v]:>15}", flush=True)
                if write:
                    path = design.trajectory.save(DATA / f"leaderboard_trajectory_{v}.npz")
                    meta = path.with_suffix(".json")
                    meta.write_text(json.dumps({"margin": margin,
                                                "score": run.score.score}) + "\n")
                    print(f"         wrote {path} and {meta.name}")
                _, run = lb.swingup_run(v, "swingup", "energy")
                print(f"{v:<8} {'swingup, energy':<28} {run.score.score:>8.4f} "
                      f"{run.score.swingup_time:>13.3f} {'':>11} {BEST_PUBLISHED[v]:>15}",
                      flush=True)
        finally:
            if orig is None:
                del os.environ["XDG_CACHE_HOME"]
            else:
                os.environ["XDG_CACHE_HOME"] = orig


if __name__ == "__main__":
    main("--write" in sys.argv[1:])
