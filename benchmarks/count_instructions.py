"""Instructions per Euler step of a controller's single-run loop, counted, not timed.

Run with ``.venv/bin/python benchmarks/count_instructions.py --controller smr,exact`` (``--help``
for the options).  Needs Valgrind (Debian's ``valgrind``).

Timings on a shared VM wander by 1.5-2x from hour to hour; an instruction count does not.
Each controller's paper run is executed under Valgrind's ``callgrind`` (it counts the
instructions executed) twice, for ``--base`` and ``--base + --seconds``
seconds, and the instructions executed in compiled code that has no symbols (numba's JIT
code: the loop, its called kernels and the laws inlined into it) are differenced and divided
by the steps in between.  What is proportional to the run's length is then the loop alone:
compiling, importing and Python's own work are the same in both runs.

Valgrind does not decode AVX-512, so the child processes compile for ``haswell``
(``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES``: AVX2 and FMA) in a numba cache of their own: the
count is for that machine code, close to but not the native code's.  A first run outside
Valgrind compiles (or loads) each loop, so the counted runs load it.  How a count turns into time:
the loops run at about 13 instructions per ns on this machine (``docs/design/simulation.md``,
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
    from pendubot.simulation import simulator

    # One call of the compiled loop per run: the pieces of a run are sized from the wall
    # clock (pendubot.simulation.chunks), and each call's own work would make the count vary.
    simulator.FIRST_CHUNK = 1 << 40
    plant = pb.Pendubot()
    design = make_controller(controller, plant)
    n = int(round(seconds / DT))
    result = pb.simulate(plant, design, duration=seconds, record_every=n)
    if result.status != "ok":
        sys.exit(f"count_instructions: the {controller} run stopped ({result.status})")


def jit_functions(path: str) -> dict[str, int]:
    """Instructions executed in each function of the callgrind file that has no symbol (in
    an object without a name: numba's JIT code), by the function's address."""
    names: dict[tuple[str, str], str] = {}  # callgrind names a string once, then by id
    costs: dict[str, int] = {}
    unknown_object, fn, in_call = False, None, False
    with open(path) as f:
        for line in f:
            key, eq, value = line.strip().partition("=")
            if eq and key.isalpha():
                ident, _, name = value.partition(" ")
                kind = key[-2:]  # ob, cob -> "ob"; fn, cfn -> "fn"; fl, fi, fe, cfi -> ...
                if name:
                    names[(kind, ident)] = name
                if key == "ob":
                    unknown_object = names.get(("ob", ident), ident) == "???"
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
                continue
            if unknown_object and fn is not None:
                costs[fn] = costs.get(fn, 0) + int(parts[1])
    return costs


#: The ``haswell`` features that Valgrind decodes (fixed, so that a process inside Valgrind,
#: whose CPUID hides the host's AVX-512, and one outside share numba's cache).
FEATURES = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+cx8,+f16c,+fma,+fxsr,+lzcnt,+mmx,"
            "+movbe,+pclmul,+popcnt,+sahf,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")


def counted(controller: str, seconds: float, cache: str, tmp: str,
            valgrind: bool = True) -> dict[str, int]:
    """JIT instructions by function of one child run of ``seconds`` under callgrind
    (``valgrind=False``: the run alone, to compile; returns ``{}``)."""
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
    return jit_functions(out) if valgrind else {}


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
            counted(name, 0.01, opts.cache, tmp, valgrind=False)  # compiles (or loads)
            short = counted(name, opts.base, opts.cache, tmp)
            long = counted(name, opts.base + opts.seconds, opts.cache, tmp)
            # (a function's address differs between processes: the totals are compared)
            extra = sum(long.values()) - sum(short.values())
            print(f"{name:<12} {extra / steps:>22.1f}", flush=True)


if __name__ == "__main__":
    main()
