"""Instructions per Euler step of a controller's single-run loop, counted, not timed.

Run with ``.venv/bin/python benchmarks/count_instructions.py --controller smr,exact`` (``--help``
for the options).  Needs Valgrind (Debian's ``valgrind``).

Timings on a shared VM wander by 1.5-2x from hour to hour; an instruction count does not.
Each controller's paper run is executed under Valgrind's ``callgrind`` (it counts the
instructions executed) for ``--base`` and for ``--base + --seconds`` seconds, and the
instructions executed in compiled code without symbols (numba's JIT code) are differenced and
divided by the steps in between: in the loop's own function (the largest, whose count repeats
exactly), and in all of it (the least of ``--repeat`` runs each; Python's anonymous code adds a
few hundred thousand instructions now and then).  Where the columns differ, the steps call
functions of their own.  Compiling, importing and Python's own work are the same in both
runs.

Valgrind does not decode AVX-512, so the child processes compile for ``haswell``
(``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES``: AVX2 and FMA) in a numba cache of their own: the
count is for that machine code, close to but not the native code's.  A first run outside
Valgrind compiles (or loads) each loop, so the counted runs load it.  How a count relates to
time (roughly: the loops run at about 13 instructions per ns on this machine, and integer work
beside the floating-point work costs less): ``docs/design/simulation.md``, "Instructions per
step".
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

from pendubot.errors import PendubotError
from pendubot.simulation import DEFAULTS, step_count


def child(controller: str, seconds: float) -> None:
    """Inside Valgrind: the paper run of ``controller`` for ``seconds`` at the default step,
    no trajectory."""
    import pendubot as pb
    from pendubot.control.registry import make_controller
    from pendubot.simulation import simulator

    # One call of the compiled loop per run: the pieces of a run are sized from the wall
    # clock (pendubot.simulation.chunks), and each call's own work would make the count vary.
    simulator.FIRST_CHUNK = 1 << 40
    plant = pb.Pendubot()
    design = make_controller(controller, plant)
    n = step_count(seconds, DEFAULTS["dt"])
    result = pb.simulate(plant, design, duration=seconds, dt=DEFAULTS["dt"], record_every=n)
    if result.status != "ok":
        sys.exit(f"count_instructions: the {controller} run stopped ({result.status})")


def jit_instructions(path: str) -> tuple[int, int]:
    """Instructions executed in the callgrind file's object without a name (numba's JIT
    code, and some of Python's own anonymous code): ``(in its largest function, the loop;
    in all of it)``."""
    names: dict[tuple[str, str], str] = {}  # callgrind names a string once, then by its id
    costs: dict[str, int] = {}
    unknown, fn, in_call = False, "", False
    with open(path) as f:
        for line in f:
            key, eq, value = line.strip().partition("=")
            if eq and key.isalpha():
                ident, _, name = value.partition(" ")
                kind = "ob" if key in ("ob", "cob") else "fn" if key in ("fn", "cfn") else key
                if name:
                    names[(kind, ident)] = name
                if key == "ob":
                    unknown = names.get(("ob", ident)) == "???"
                elif key == "fn":
                    fn = names.get(("fn", ident), ident)
                elif key == "calls":
                    in_call = True
                continue
            parts = line.split()
            if len(parts) < 2 or not parts[0].lstrip("+-").isdigit():
                continue
            if in_call:  # the line after "calls=" is the call's inclusive cost
                in_call = False
            elif unknown:
                costs[fn] = costs.get(fn, 0) + int(parts[1])
    return max(costs.values(), default=0), sum(costs.values())


#: The ``haswell`` features that Valgrind decodes (fixed, so that a process inside Valgrind,
#: whose CPUID hides the host's AVX-512, and one outside share numba's cache).
FEATURES = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+cx8,+f16c,+fma,+fxsr,+lzcnt,+mmx,"
            "+movbe,+pclmul,+popcnt,+sahf,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")


def counted(controller: str, seconds: float, cache: str, tmp: str,
            valgrind: bool = True) -> tuple[int, int]:
    """:func:`jit_instructions` of one child run of ``seconds`` under callgrind
    (``valgrind=False``: the run alone, to compile; returns zeros)."""
    out = os.path.join(tmp, f"cg.{controller}.{seconds:g}")
    env = dict(os.environ, NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES=FEATURES,
               NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = ["valgrind", "--tool=callgrind", "--smc-check=all-non-file",
           f"--callgrind-out-file={out}"] if valgrind else []
    cmd += [sys.executable, os.path.abspath(__file__), "--child", controller, f"{seconds!r}"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"count_instructions: the {controller} run failed: "
                 f"{done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ''}")
    return jit_instructions(out) if valgrind else (0, 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="ts,smc,smr,exact",
                    help="registered controllers, comma-separated (default ts,smc,smr,exact)")
    ap.add_argument("--base", type=float, default=0.5, help="the shorter run [s] (default 0.5)")
    ap.add_argument("--seconds", type=float, default=1.0,
                    help="what the longer run adds [s] (default 1)")
    ap.add_argument("--repeat", type=int, default=2,
                    help="counts of each run (default 2)")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(),
                                                    "pendubot-count-instructions"),
                    help="numba cache of the haswell builds (default in the temp directory)")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    opts = ap.parse_args()
    if opts.child:
        child(opts.child[0], float(opts.child[1]))
        return
    if opts.repeat < 1 or opts.base <= 0 or opts.seconds <= 0:
        sys.exit("count_instructions: --repeat must be >= 1, --base and --seconds > 0")
    if shutil.which("valgrind") is None:
        sys.exit("count_instructions: valgrind not found (Debian: apt-get install valgrind)")
    dt = DEFAULTS["dt"]
    try:
        steps = step_count(opts.base + opts.seconds, dt) - step_count(opts.base, dt)
    except PendubotError as err:
        sys.exit(f"count_instructions: {err}")
    print(f"instructions per step (haswell code, {steps} steps between runs of {opts.base:g} "
          f"and {opts.base + opts.seconds:g} s)")
    print(f"{'controller':<12} {'the loop':>14} {'all JIT code':>14}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in opts.controller.split(","):
            counted(name, 0.01, opts.cache, tmp, valgrind=False)  # compiles (or loads)
            short = [counted(name, opts.base, opts.cache, tmp) for _ in range(opts.repeat)]
            long = [counted(name, opts.base + opts.seconds, opts.cache, tmp)
                    for _ in range(opts.repeat)]
            # the loop's function counts the same in every run; all the JIT code, the least
            # of the --repeat runs (now and then Python's anonymous code adds some)
            loop = (long[0][0] - short[0][0]) / steps
            jit = (min(c[1] for c in long) - min(c[1] for c in short)) / steps
            print(f"{name:<12} {loop:>14.1f} {jit:>14.1f}", flush=True)


if __name__ == "__main__":
    main()
