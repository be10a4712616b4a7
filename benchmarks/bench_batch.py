"""Single-run and batch throughput of the compiled closed loop (against its targets).

Run with ``.venv/bin/python benchmarks/bench_batch.py`` (``--quick`` for a short check,
``--runs N``, ``--duration S`` to choose the batch, ``--controller NAME`` for another design
than TS).  Prints one table:

- ns per Euler step of the TS closed loop, single run (the paper's 20 s scenario at
  dt = 5e-5, no trajectory), after compilation, best of several runs;
- the same with every imperfection on (torque limit, lag, delay, 1 kHz controller, encoders,
  velocity estimation, noise, friction);
- a Monte Carlo batch (``--runs`` runs of the paper scenario, plant parameters drawn +-10 %
  uniformly, Fig. 8 disturbance) on 1 thread and on every thread, in lockstep packs
  (:mod:`pendubot.simulation.pack`, the default for such a batch), and once run by run:
  wall time, steps per second in total, ns per step per thread, and the speed-up;
- the same batch with every imperfection on (the ``real`` imperfections of the single run,
  a seed per run), in lockstep packs and run by run, against the batch without (target:
  at most 1.5x);
- memory of a batch per run, without trajectories and with ``record_every`` = 1, 100.

Targets: <= 50 ns per step single run; 1,000 runs of the 20 s scenario (4e8 steps)
in <= 6 s on 2 cores (4e8 / 6 = 6.7e7 steps/s; the target rounds it to 7e7); 2 cores
>= 1.7x one core.  Timings depend on what else the machine is running: run it on an
otherwise idle machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import time

import numba
import numpy as np

import pendubot as pb
from pendubot.simulation import kernel as K
from pendubot.simulation.pack import LANES


def best_of(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def drawn_plants(nominal: pb.PendubotParams, runs: int, spread: float, seed: int):
    rng = np.random.default_rng(seed)
    names = ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2")
    out = []
    for _ in range(runs):
        f = 1.0 + spread * rng.uniform(-1.0, 1.0, len(names))
        out.append(pb.Pendubot(dataclasses.replace(
            nominal, **{n: getattr(nominal, n) * fi for n, fi in zip(names, f)})))
    return out


def steps_taken(batch: pb.BatchResult, n_steps: int) -> int:
    d = batch.metrics["diverged_at"]
    return int(np.sum(np.where(np.isnan(d), n_steps, np.round(d / batch.dt))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--dt", type=float, default=5e-5)
    ap.add_argument("--quick", action="store_true", help="100 runs of 2 s, fewer repeats")
    ap.add_argument("--controller", default="ts",
                    help="the design to time (a name of pendubot.control.registry; ts by default)")
    args = ap.parse_args()
    if args.quick:
        args.runs, args.duration = 100, 2.0
    repeats = 3 if args.quick else 5
    plant = pb.Pendubot()
    from pendubot.control.registry import make_controller

    ts = make_controller(args.controller, plant)  # (the TS design unless --controller)
    n_single = pb.simulation.step_count(20.0, 5e-5)
    cores = numba.config.NUMBA_NUM_THREADS
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"numba {numba.__version__} ({cores} threads), python {platform.python_version()}")
    rows = []

    # -- single run ------------------------------------------------------------------------
    t0 = time.perf_counter()
    pb.simulate(plant, ts, duration=0.01, record_every=10 ** 6)
    first = time.perf_counter() - t0
    single = best_of(lambda: pb.simulate(plant, ts, duration=20.0, record_every=10 ** 6),
                     repeats) / n_single * 1e9
    rows.append((f"single run, {args.controller}, paper scenario", f"{single:.1f} ns/step",
                 "<= 50 ns/step", single <= 50))
    real = pb.Imperfections(torque_limit=5.0, actuator_lag=0.002, input_delay=1e-3,
                            controller_rate=1000.0, encoder_counts=4096, velocity_cutoff=100.0,
                            angle_noise=1e-4, velocity_noise=1e-3, torque_noise=0.01,
                            viscous_friction=0.005, coulomb_friction=0.005, seed=1)
    pb.simulate(plant, ts, duration=0.01, imperfections=real)
    imperfect = best_of(lambda: pb.simulate(plant, ts, duration=20.0, record_every=10 ** 6,
                                            imperfections=real), repeats) / n_single * 1e9
    rows.append((f"single run, {args.controller}, every imperfection", f"{imperfect:.1f} ns/step",
                 "", None))

    # -- batch -----------------------------------------------------------------------------
    plants = drawn_plants(plant.params, args.runs, 0.10, seed=2021)
    n = pb.simulation.step_count(args.duration, args.dt)
    kw = dict(duration=args.duration, dt=args.dt, disturbance=pb.Disturbance.paper())
    pb.simulate_batch(plants[:LANES], ts, duration=0.01, dt=args.dt)  # compile / load (packs)
    timing = {}
    for threads in sorted({1, cores}):
        t0 = time.perf_counter()
        batch = pb.simulate_batch(plants, ts, threads=threads, **kw)
        wall = time.perf_counter() - t0
        steps = steps_taken(batch, n)
        timing[threads] = (wall, steps)
        rows.append((f"batch {args.runs} x {args.duration:g} s, {threads} thread(s)",
                     f"{wall:.2f} s, {steps / wall:.3g} steps/s, "
                     f"{wall * threads / steps * 1e9:.1f} ns/step/thread", "", None))
    t0 = time.perf_counter()
    per_run = pb.simulate_batch(plants, ts, lockstep=False, **kw)
    wall_pr = time.perf_counter() - t0
    steps = steps_taken(per_run, n)
    rows.append((f"the same, run by run (lockstep=False), {cores} thread(s)",
                 f"{wall_pr:.2f} s, {steps / wall_pr:.3g} steps/s", "", None))
    if cores > 1:
        speedup = timing[1][0] / timing[cores][0]
        rows.append((f"speed-up {cores} threads vs 1", f"{speedup:.2f}x", ">= 1.7x",
                     speedup >= 1.7))
    wall, steps = timing[cores]
    rate = steps / wall
    rows.append(("throughput, all threads", f"{rate:.3g} steps/s", ">= 6.7e7 (4e8 in 6 s)",
                 rate >= 4e8 / 6))
    rows.append((f"batch {args.runs} x {args.duration:g} s in lockstep packs",
                 "yes" if batch.lockstep else "no", "", None))
    rows.append(("1000 x 20 s paper runs (4e8 steps), projected", f"{4e8 / rate:.1f} s",
                 "<= 6 s", 4e8 / rate <= 6))
    ok = int(np.sum(batch.ok))
    rows.append(("runs that stayed bounded", f"{ok} / {args.runs}", "", None))

    # -- the same batch with every imperfection on (target: at most 1.5x) ---------------------
    # (the two batches in alternation, three times, the fastest of each: on a shared machine
    # one reading of each can differ by 1.5x either way)
    imps = [dataclasses.replace(real, seed=i) for i in range(args.runs)]
    pb.simulate_batch(plants[:LANES], ts, duration=0.01, dt=args.dt, imperfections=imps[:LANES])
    walls, walls_imp = [timing[cores][0]], []
    for rep in range(3):
        t0 = time.perf_counter()
        worse = pb.simulate_batch(plants, ts, imperfections=imps, **kw)
        walls_imp.append(time.perf_counter() - t0)
        if rep < 2:
            t0 = time.perf_counter()
            pb.simulate_batch(plants, ts, **kw)
            walls.append(time.perf_counter() - t0)
    wall_imp = min(walls_imp)
    t0 = time.perf_counter()
    pb.simulate_batch(plants, ts, imperfections=imps, lockstep=False, **kw)
    wall_imp1 = time.perf_counter() - t0
    ratio = wall_imp / min(walls)
    rows.append((f"the batch with every imperfection, {'packs' if worse.lockstep else 'run by run'}",
                 f"{wall_imp:.2f} s, {ratio:.2f}x the batch without, fastest of 3 each "
                 f"(run by run: {wall_imp1 / min(walls):.2f}x)", "<= 1.5x", ratio <= 1.5))

    # -- how cost grows with duration (single run) and with the number of runs (batch) ------
    for dur in (1.0, 5.0, 20.0):
        nd = pb.simulation.step_count(dur, 5e-5)
        el = best_of(lambda: pb.simulate(plant, ts, duration=dur, record_every=10 ** 6), repeats)
        rows.append((f"single run, {dur:g} s", f"{el * 1e3:.1f} ms, {el / nd * 1e9:.1f} ns/step",
                     "linear in duration", None))
    n2 = pb.simulation.step_count(2.0, args.dt)
    for runs in (1, 10, 100, 1000):
        sub = (plants * (runs // len(plants) + 1))[:runs]
        t0 = time.perf_counter()
        b = pb.simulate_batch(sub, ts, duration=2.0, dt=args.dt)
        el = time.perf_counter() - t0
        steps = steps_taken(b, n2)
        rows.append((f"batch of {runs} x 2 s, all threads", f"{el:.3f} s, {steps / el:.3g} steps/s",
                     "", None))

    # -- memory ----------------------------------------------------------------------------
    for r in (None, 100, 1):
        nrec = 0 if r is None else n // r + 1
        per_run = (nrec * K.N_REC + K.N_ACC + 3) * 8
        rows.append((f"memory per run, record_every={r}", f"{per_run / 1024:.1f} KiB",
                     "independent of duration" if r is None else "", None))

    print(f"first call (compile or load from cache): {first:.2f} s")
    w = max(len(r[0]) for r in rows)
    print(f"{'measurement':<{w}}  {'result':<48} {'target':<24} met")
    for name, value, target, met in rows:
        flag = "" if met is None else ("yes" if met else "NO")
        print(f"{name:<{w}}  {value:<48} {target:<24} {flag}")


if __name__ == "__main__":
    main()
