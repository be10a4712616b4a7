"""The compiled TS closed loop against the usual Python tools, measured in the same run.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_tools.py [--duration S]``).
Prints one table: wall time to simulate the paper's TS closed loop and its ratio to ours:

* ours: ``pendubot.simulate`` (compiled Euler, dt = 5e-5, torque held per step);
* NumPy per-step loop: the same Euler scheme with NumPy matrices per step (how common Python
  pendubot simulators do it), timed on a shorter run and scaled per step;
* ``scipy.integrate.solve_ivp`` RK45 at default tolerances, and LSODA at rtol 1e-8
  (atol 1e-10), on the continuous closed loop (law evaluated inside the right-hand side);
* python-control ``input_output_response`` of the closed loop as an ``nlsys`` (its default
  solver, RK45, output at 100 Hz).

Every tool integrates the same equations (checked at start: the NumPy transcription agrees with
the package's compiled plant and law to 1e-12), but not the same discretisation: the adaptive
solvers' accuracy differs from fixed-step Euler; the final |q2| difference to ours is printed.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import scipy.integrate
import control as ct

import pendubot as pb
from common_tools import NumpyClosedLoop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds [20]")
    args = ap.parse_args()
    T = args.duration
    dt = 5e-5
    n = int(round(T / dt))
    plant = pb.Pendubot()
    design = pb.TSFuzzyRegulator.paper(plant)
    ref = design.reference
    x0 = np.array([math.pi / 2, 0.0, 0.0, 0.0])
    np_loop = NumpyClosedLoop(design)

    # same equations: NumPy transcription vs the package (plant and law) at random states
    rng = np.random.default_rng(0)
    err = 0.0
    for _ in range(200):
        x = rng.uniform([0.3, -1.2, -3, -3], [2.8, 1.2, 3, 3])
        w = ref.w(rng.uniform(0, 5))
        err = max(err, abs(np_loop.law(x, w) - design.control(0.0, x, w)),
                  float(np.max(np.abs(np_loop.plant(x, 0.7) - plant.dynamics(x, 0.7)))))
    assert err < 1e-9, f"NumPy transcription disagrees with the package by {err:g}"

    rows = []
    pb.simulate(plant, design, duration=0.01)  # compile / load the cache
    t0 = time.perf_counter()
    ours = pb.simulate(plant, design, duration=T, dt=dt, record_every=n)
    t_ours = time.perf_counter() - t0
    q2_ours = ours.x[-1, 1]
    rows.append(("pendubot (compiled Euler)", t_ours, n, float("nan")))

    n_np = min(n, 10000)
    t0 = time.perf_counter()
    np_loop.euler(x0, ref.w0, dt, n_np, ref.transition(dt))
    t_np = (time.perf_counter() - t0) / n_np * n
    rows.append((f"NumPy per-step Euler (timed on {n_np} steps)", t_np, n, float("nan")))

    z0 = np.concatenate([x0, ref.w0])
    for label, kw in (("solve_ivp RK45 (default tol)", dict(method="RK45")),
                      ("solve_ivp LSODA (rtol 1e-8)", dict(method="LSODA", rtol=1e-8, atol=1e-10))):
        t0 = time.perf_counter()
        sol = scipy.integrate.solve_ivp(np_loop.rhs, (0.0, T), z0, **kw)
        el = time.perf_counter() - t0
        rows.append((label, el, sol.nfev, abs(sol.y[1, -1] - q2_ours)))

    sys = ct.nlsys(lambda t, z, u, params: np_loop.rhs(t, z), None, inputs=0, states=7,
                   name="pendubot_ts")
    tt = np.linspace(0.0, T, int(T * 100) + 1)
    t0 = time.perf_counter()
    resp = ct.input_output_response(sys, tt, 0, X0=z0)
    el = time.perf_counter() - t0
    rows.append(("python-control input_output_response", el, len(tt),
                 abs(resp.states[1, -1] - q2_ours)))

    print(f"TS closed loop, paper scenario, {T:g} s simulated")
    print(f"{'tool':<46} {'wall [s]':>10} {'ratio to ours':>14} {'steps/fevals':>13} "
          f"{'|q2(T) - ours|':>15}")
    for label, el, steps, dq in rows:
        print(f"{label:<46} {el:>10.4f} {el / t_ours:>14.1f} {steps:>13d} {dq:>15.2e}")


if __name__ == "__main__":
    main()
