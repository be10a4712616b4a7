"""Start-up and compile time of the command line, against its three targets.

Run with ``.venv/bin/python benchmarks/bench_startup.py`` (``--help`` for the options).  Every
command runs in a fresh process, as a user runs it; wall times are medians over ``--repeat``
runs, and the CPU time (user + system of the child) is printed too, since on a shared machine
the wall time also counts the time other processes take.

1. ``pendubot --help`` and ``pendubot --version`` against ``python -c "import numpy"``;
   target: at most 3x.
2. ``pendubot montecarlo --controller ts --runs 400 --quiet`` (the paper's TS scenario: 20 s,
   Euler, dt = 5e-5; drawn parameters, every core) against 400 serial runs of the *minimal
   compiled Euler loop* of the same scenario defined below; target: at most 0.5x.
3. ``pendubot reproduce`` with an empty numba cache (a temporary ``NUMBA_CACHE_DIR``) against
   the same command with a filled one, in ``--pairs`` rounds: a warm run, a cold run on a new
   empty cache, a warm run on that cache; each cold run is divided by the mean of the warm
   runs just before and after it (a change of the machine's speed during a round then hits
   the cold run and its reference alike; the ratio to the warm run after it alone, as
   earlier versions of this benchmark took it, is printed too).  Target: the median of the
   rounds' ratios at most 2x.  The progress lines of the cold run (``compiled NAME in T s``)
   say what compiles and how long each takes.

The minimal compiled Euler loop: for each of the 400,000 steps, the sines and cosines of the
angles, the TS law of eqs. (3)-(5) (:func:`pendubot.control.ts_fuzzy.ts_law`), eq. (2)
(:func:`pendubot.model.kernels.accelerations_trig`), one explicit Euler step, the exosystem
``w <- Phi w`` and the sum of ``|q2 - y_ref|``; nothing else (no imperfections, recording,
divergence test or other metrics).  One numba function with the package's kernels inlined,
on borrowed views of its arrays as the package's loop has them (without, the reference counts
of the inlined calls make it about 1.8x slower than the package's own loop, which would flatter
the ratio), compiled before timing, called once per run from Python, on one thread, the
nominal plant in every run.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUNS = 400
DURATION, DT = 20.0, 5e-5


def pendubot_command() -> list[str]:
    """The installed ``pendubot`` script next to this Python, else ``python -m pendubot``."""
    script = Path(sys.executable).with_name("pendubot")
    return [str(script)] if script.exists() else [sys.executable, "-m", "pendubot"]


def timed(cmd: list[str], env: dict | None = None) -> tuple[float, float, subprocess.CompletedProcess]:
    """Run ``cmd``; (wall [s], CPU of the child [s], the completed process)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    return wall, cpu, proc


def median_of(cmd: list[str], repeat: int, env: dict | None = None) -> tuple[float, float]:
    runs = [timed(cmd, env)[:2] for _ in range(repeat)]
    return statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)


def verdict(ratio: float, target: float) -> str:
    return "met" if ratio <= target else "NOT met"


# -- 1. start-up ---------------------------------------------------------------------------------

def bench_startup(repeat: int) -> None:
    cmd = pendubot_command()
    numpy_w, numpy_c = median_of([sys.executable, "-c", "import numpy"], repeat)
    print(f"1. start-up, median of {repeat} [s] (target: <= 3x python -c 'import numpy')")
    print(f"   {'command':<32} {'wall':>7} {'cpu':>7} {'ratio':>7} {'cpu ratio':>9}")
    label = 'python -c "import numpy"'
    print(f"   {label:<32} {numpy_w:>7.3f} {numpy_c:>7.3f} {1.0:>7.2f} {1.0:>9.2f}")
    for flag in ("--help", "--version"):
        w, c = median_of(cmd + [flag], repeat)
        print(f"   {'pendubot ' + flag:<32} {w:>7.3f} {c:>7.3f} {w / numpy_w:>7.2f} "
              f"{c / numpy_c:>9.2f}  {verdict(w / numpy_w, 3.0)}")


# -- 2. montecarlo against a minimal loop -----------------------------------------------------------

def minimal_loop():
    """The minimal compiled Euler loop of the module docstring, compiled, and its inputs."""
    import numba
    import numpy as np

    import pendubot as pb
    from pendubot._jit import borrowed
    from pendubot.control.ts_fuzzy import ts_law
    from pendubot.model.kernels import accelerations_trig, angle_trig_bounded

    @numba.njit(error_model="numpy")
    def loop(p, theta, z, w0, Phi, Q, x0, dt, n):
        q1, q2, v1, v2 = x0[0], x0[1], x0[2], x0[3]
        w0_, w1_, w2_ = w0[0], w0[1], w0[2]
        xs = np.empty(4)
        ws = np.empty(3)
        # borrowed views, as the package's loop takes them: no atomic reference counting at
        # each inlined call (pendubot._jit.borrowed); without them this loop runs ~1.8x slower
        p, theta, z, Phi, Q = borrowed(p), borrowed(theta), borrowed(z), borrowed(Phi), borrowed(Q)
        x, w = borrowed(xs), borrowed(ws)
        sum_abs_e = 0.0
        for k in range(n):
            trig = angle_trig_bounded(q1, q2)
            x[0], x[1], x[2], x[3] = q1, q2, v1, v2
            w[0], w[1], w[2] = w0_, w1_, w2_
            u = ts_law(theta, k * dt, x, trig, w, z, dt)
            a1, a2 = accelerations_trig(p, trig[0], trig[1], trig[2], trig[3], v1, v2, u, 0.0)
            sum_abs_e += abs(q2 - (Q[0] * w0_ + Q[1] * w1_ + Q[2] * w2_))
            q1, q2, v1, v2 = q1 + dt * v1, q2 + dt * v2, v1 + dt * a1, v2 + dt * a2
            w0_, w1_, w2_ = (Phi[0, 0] * w0_ + Phi[0, 1] * w1_ + Phi[0, 2] * w2_,
                             Phi[1, 0] * w0_ + Phi[1, 1] * w1_ + Phi[1, 2] * w2_,
                             Phi[2, 0] * w0_ + Phi[2, 1] * w1_ + Phi[2, 2] * w2_)
        return sum_abs_e / n

    plant = pb.Pendubot()
    ts = pb.TSFuzzyRegulator.paper(plant)
    ref = ts.reference
    args = (plant.p, ts.law_params(), ts.initial_law_state(), ref.w0.copy(), ref.transition(DT),
            ref.Q.copy(), np.array([np.pi / 2, 0.0, 0.0, 0.0]), DT)
    n = int(round(DURATION / DT))
    t0 = time.perf_counter()
    loop(*args, 10)
    compile_s = time.perf_counter() - t0
    # the loop is the paper's TS loop: its mean |e| is the package's for the same run
    e_min = loop(*args, n)
    pb.simulate(plant, ts, duration=DT * 10, dt=DT)  # compiled or loaded before timing
    t0 = time.perf_counter()
    e_pkg = pb.simulate(plant, ts, duration=DURATION, dt=DT, record_every=n).metrics()["mean_abs_error"]
    t_pkg = time.perf_counter() - t0
    assert abs(e_min - e_pkg) < 1e-9 * max(1.0, e_pkg), (e_min, e_pkg)
    print(f"   (the package's single TS run now: {t_pkg / n * 1e9:.1f} ns/step; README: 47-49 on "
          "a quiet machine)")
    return loop, args, n, compile_s


def bench_montecarlo(repeat: int, runs: int) -> None:
    import numba

    loop, args, n, compile_s = minimal_loop()
    numba.set_num_threads(1)
    serial, serial_cpu, mc = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        base = pendubot_command() + ["montecarlo", "--controller", "ts", "--runs", str(runs),
                                     "--seed", "1", "--quiet"]
        timed(base + ["--out", os.path.join(tmp, "warmup")])  # fills the compile cache
        for i in range(repeat):  # interleaved, so that a change of the machine's load hits both
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(runs):
                loop(*args, n)
            serial.append(time.perf_counter() - t0)
            serial_cpu.append(time.process_time() - c0)
            mc.append(timed(base + ["--out", os.path.join(tmp, f"mc{i}")])[:2])
    t_serial, serial_cpu = statistics.median(serial), statistics.median(serial_cpu)
    t_mc, c_mc = statistics.median(w for w, _ in mc), statistics.median(c for _, c in mc)
    ratio = t_mc / t_serial
    print(f"2. {runs}-run montecarlo vs {runs} serial runs of the minimal loop, {DURATION:g} s at "
          f"dt = {DT:g} (target: <= 0.5x), median of {repeat} [s]")
    print(f"   minimal loop: compiled in {compile_s:.1f} s; {runs} runs {t_serial:.2f} s wall, "
          f"{serial_cpu:.2f} s cpu ({t_serial / runs / n * 1e9:.1f} ns/step)")
    print(f"   pendubot montecarlo --runs {runs}: {t_mc:.2f} s wall, {c_mc:.2f} s cpu "
          f"({numba.config.NUMBA_NUM_THREADS} threads)")
    print(f"   ratio {ratio:.2f}  {verdict(ratio, 0.5)}")


# -- 3. cold and warm reproduce ------------------------------------------------------------------

_COMPILED = re.compile(r"^compiled (\S+) in ([0-9.]+) s", re.M)


def bench_reproduce(duration: float | None, pairs: int) -> None:
    """``pairs`` rounds of warm, cold (on an empty cache of its own) and warm runs; each cold
    wall time over the mean of the warm runs around it, their median against the target (the
    module docstring).  A first cold run, not counted, fills the cache of the first warm runs."""
    cmd = pendubot_command() + ["reproduce", "--out"]
    extra = [] if duration is None else ["--duration", str(duration)]
    readings, proc = [], None
    with tempfile.TemporaryDirectory(prefix="pendubot-caches-") as root:
        def run(cache: str, quiet: bool):
            env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(root, cache)}
            with tempfile.TemporaryDirectory(dir=root) as out:
                return timed(cmd + [os.path.join(out, "r")] + (["--quiet"] if quiet else [])
                             + extra, env)
        fill_w, _, _ = run("filled", True)
        for i in range(pairs):
            before_w, _, _ = run("filled", True)
            cold_w, cold_c, proc = run(f"cold{i}", False)
            after_w, after_c, _ = run(f"cold{i}", True)
            shutil.rmtree(os.path.join(root, f"cold{i}"), ignore_errors=True)
            readings.append((cold_w, cold_c, before_w, after_w, after_c))
    print("3. pendubot reproduce" + (f" --duration {duration:g}" if duration else "")
          + f", empty cache against filled, {pairs} round(s) of warm, cold, warm (target: cold "
          f"<= 2x warm) [s]; the cache filled first in {fill_w:.1f} s")
    ratios = []
    for cold_w, cold_c, before_w, after_w, after_c in readings:
        ratio = cold_w / (0.5 * (before_w + after_w))
        ratios.append(ratio)
        print(f"   warm {before_w:.1f}, cold {cold_w:.1f} ({cold_c:.1f} cpu), warm {after_w:.1f} "
              f"({after_c:.1f} cpu) wall; ratio {ratio:.2f} (to the warm run after it alone "
              f"{cold_w / after_w:.2f}; cpu {cold_c / after_c:.2f})")
    print(f"   median ratio {statistics.median(ratios):.2f} wall (range {min(ratios):.2f}-"
          f"{max(ratios):.2f})  {verdict(statistics.median(ratios), 2.0)}; "
          f"{sum(r <= 2.0 for r in ratios)} of {len(ratios)} rounds within the target")
    compiled = _COMPILED.findall(proc.stderr)
    total = sum(float(t) for _, t in compiled)
    print(f"   compiled in the last cold run ({len(compiled)} functions, {total:.1f} s):")
    for name, t in compiled:
        print(f"     {float(t):6.1f}  {name}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per median (default 5)")
    ap.add_argument("--runs", type=int, default=RUNS, help="Monte Carlo runs (default 400)")
    ap.add_argument("--skip", default="", metavar="PARTS",
                    help="comma-separated parts to skip: startup, montecarlo, reproduce")
    ap.add_argument("--reproduce-duration", type=float, default=None, metavar="S",
                    help="--duration of the reproduce runs (default: the paper's 20 s)")
    ap.add_argument("--pairs", type=int, default=3,
                    help="rounds of warm, cold (each on an empty cache) and warm reproduce runs "
                         "(default 3)")
    opts = ap.parse_args()
    skip = {s.strip() for s in opts.skip.split(",") if s.strip()}
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cpus, load average "
          f"{os.getloadavg()[0]:.1f}; pendubot: {' '.join(pendubot_command())}")
    if "startup" not in skip:
        bench_startup(opts.repeat)
    if "montecarlo" not in skip:
        bench_montecarlo(max(1, min(opts.repeat, 3)), opts.runs)
    if "reproduce" not in skip:
        bench_reproduce(opts.reproduce_duration, max(1, opts.pairs))


if __name__ == "__main__":
    main()
