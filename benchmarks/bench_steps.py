"""Nanoseconds per Euler step of every controller's closed loop.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_steps.py``).  Prints one table:
for each controller of the package, the first call in this process (compilation, or loading the cached
machine code when an earlier process compiled it), then the best of several 20 s paper runs
(dt = 5e-5, Euler, 400,000 steps) with and without recording the trajectory.

Target: at most 100 ns per step after compilation (a 20 s paper run in 40 ms), with
the compiled code cached between processes.
"""

from __future__ import annotations

import platform
import time

import numpy as np

import pendubot as pb


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    plant = pb.Pendubot()
    from pendubot.control.registry import CONTROLLERS, make_controller

    # Every controller of the package; the paper SM law diverges at ~8 s on the paper scenario
    # (q1 runs away), so it is timed with a boundary layer on 6 s, where every step is real.
    designs = {}
    for name in CONTROLLERS:
        if name == "smc":
            designs["smc (sat, 6 s)"] = make_controller("smc", plant, switching="sat")
        else:
            designs[name] = make_controller(name, plant)
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"{'controller':<16} {'first call [s]':>14} {'steps':>9} {'ns/step (rec)':>14} "
          f"{'ns/step (no rec)':>17} {'run [ms]':>9}")
    for name, design in designs.items():
        duration = 6.0 if "6 s" in name else 20.0
        n = int(round(duration / 5e-5))
        t0 = time.perf_counter()
        pb.simulate(plant, design, duration=0.01)
        first = time.perf_counter() - t0
        rec = best_of(lambda: pb.simulate(plant, design, duration=duration))
        norec = best_of(lambda: pb.simulate(plant, design, duration=duration, record_every=n))
        status = pb.simulate(plant, design, duration=duration, record_every=n).status
        print(f"{name:<16} {first:>14.3f} {n:>9d} {rec / n * 1e9:>14.1f} {norec / n * 1e9:>17.1f} "
              f"{norec * 1e3:>9.1f}  ({status})")


if __name__ == "__main__":
    main()
