"""Instructions per Euler step of a controller's single-run loop, counted, not timed.

Run with ``.venv/bin/python benchmarks/count_instructions.py --controller smr,exact`` (``--help``
for the options).  Needs Valgrind (Debian's ``valgrind``).

Timings on a shared VM wander by 1.5-2x from hour to hour; an instruction count does not.
Each controller's paper run is executed under Valgrind's ``cachegrind`` (``--cache-sim=no``:
it counts the instructions executed, ``Ir``) twice, for ``--base`` and ``--base + --seconds``
seconds, and the instructions executed in compiled code that has no symbols (numba's JIT
code: the loop, its called kernels and the laws inlined into it) are differenced and divided
by the steps in between.  What is proportional to the run's length is then the loop alone:
compiling, importing and Python's own work are the same in both runs.

Valgrind does not decode AVX-512, so the child processes compile for ``haswell``
(``NUMBA_CPU_NAME``, AVX2) in a numba cache of their own: the count is for that machine code,
close to but not the native code's.  The first run of each controller compiles under
Valgrind (a few minutes); the counted runs load the cache.  How a count turns into time:
the loops run at about 4 instructions per cycle on this machine (``docs/design/simulation.md``,
"Instructions per step").
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

DT = 5e-5


def child(controller: str, seconds: float) -> None:
    """Inside Valgrind: the paper run of ``controller`` for ``seconds``, no trajectory."""
    import pendubot as pb
    from pendubot.control.registry import make_controller

    plant = pb.Pendubot()
    design = make_controller(controller, plant)
    n = int(round(seconds / DT))
    result = pb.simulate(plant, design, duration=seconds, record_every=n)
    if result.status != "ok":
        sys.exit(f"count_instructions: the {controller} run stopped ({result.status})")


def jit_instructions(path: str) -> int:
    """Sum of ``Ir`` over the cachegrind file's entries in a file named ``???`` (code without
    debug information or symbols: numba's JIT code)."""
    total, unknown = 0, False
    with open(path) as f:
        for line in f:
            if line.startswith("fl="):
                unknown = line.strip() == "fl=???"
            elif unknown and line[:1].isdigit():
                parts = line.split()
                if len(parts) >= 2:
                    total += int(parts[1])
    return total


def counted(controller: str, seconds: float, cache: str, tmp: str) -> int:
    """JIT instructions of one child run of ``seconds`` under cachegrind."""
    out = os.path.join(tmp, f"cg.{controller}.{seconds:g}")
    env = dict(os.environ, NUMBA_CPU_NAME="haswell", NUMBA_CACHE_DIR=cache,
               OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--smc-check=all-non-file",
           f"--cachegrind-out-file={out}", sys.executable, os.path.abspath(__file__),
           "--child", controller, f"{seconds!r}"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"count_instructions: the run under valgrind failed: "
                 f"{done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ''}")
    return jit_instructions(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="ts,smc,smr,exact",
                    help="registered controllers, comma-separated (default ts,smc,smr,exact)")
    ap.add_argument("--base", type=float, default=0.5, help="the shorter run [s] (default 0.5)")
    ap.add_argument("--seconds", type=float, default=1.0,
                    help="what the longer run adds [s] (default 1)")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(),
                                                    "pendubot-count-instructions"),
                    help="numba cache of the haswell builds (default in the temp directory)")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    opts = ap.parse_args()
    if opts.child:
        child(opts.child[0], float(opts.child[1]))
        return
    if shutil.which("valgrind") is None:
        sys.exit("count_instructions: valgrind not found (Debian: apt-get install valgrind)")
    steps = int(round(opts.seconds / DT))
    print(f"{'controller':<12} {'instructions per step':>22}   (haswell code, {steps} steps "
          f"between runs of {opts.base:g} and {opts.base + opts.seconds:g} s)", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in opts.controller.split(","):
            counted(name, 0.01, opts.cache, tmp)  # compiles into the cache (or loads it)
            short = counted(name, opts.base, opts.cache, tmp)
            long = counted(name, opts.base + opts.seconds, opts.cache, tmp)
            print(f"{name:<12} {(long - short) / steps:>22.1f}", flush=True)


if __name__ == "__main__":
    main()
