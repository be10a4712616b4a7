"""Users' controllers: cost of a Python controller and of a numba law against the built-ins.

Run with ``.venv/bin/python benchmarks/bench_open.py`` (``make bench`` runs it too).  Targets:
a 20 s paper run (dt = 5e-5, 400,000 steps) with a trivial Python law sampled at 1 kHz within
8x the compiled TS run; the same law at every step (400,000 calls) under 2 s; a user's numba law
within 1.3x the per-step time of the built-in law of the same arithmetic (``StateFeedback``
against a numba ``law(theta, t, x, trig, w, z, h)`` computing ``u = u_eq - K (x - x_eq)`` with
the same wrapped angles).
"""

from __future__ import annotations

import math

import numba
import numpy as np

import pendubot as pb
from bench_steps import best_of
from pendubot.control.state_feedback import wrap_angle

N = 400_000
DUR = 20.0


@numba.njit
def user_feedback(theta, t, x, trig, w, z, h):
    e0 = wrap_angle(x[0] - theta[4])
    e1 = wrap_angle(x[1] - theta[5])
    return theta[8] - (theta[0] * e0 + theta[1] * e1 + theta[2] * (x[2] - theta[6])
                       + theta[3] * (x[3] - theta[7]))


def trivial(t, x):
    return -0.01 * x[2]


def main() -> None:
    plant = pb.Pendubot()
    ts = pb.TSFuzzyRegulator.paper(plant)
    up = (math.pi / 2, 0.0, 0.0, 0.0)
    A, B = plant.linearize(up)
    import control

    K, _, _ = control.lqr(A, B, np.diag([10.0, 10.0, 1.0, 1.0]), 1.0)
    fb = pb.StateFeedback(K, up)
    user = pb.NumbaLaw(user_feedback, theta=fb.law_params())
    khz = pb.Imperfections(controller_rate=1000.0)
    for c in (ts, fb, user):
        pb.simulate(plant, c, duration=0.01, record_every=200)  # compile / load
    t_ts = best_of(lambda: pb.simulate(plant, ts, duration=DUR, record_every=N))
    t_py_khz = best_of(lambda: pb.simulate(plant, trivial, duration=DUR, record_every=N,
                                           imperfections=khz), 3)
    t_py_all = best_of(lambda: pb.simulate(plant, trivial, duration=DUR, record_every=N), 2)
    t_fb = best_of(lambda: pb.simulate(plant, fb, duration=DUR, record_every=N))
    t_user = best_of(lambda: pb.simulate(plant, user, duration=DUR, record_every=N))
    print(f"{'measurement':<58} {'result':>12} {'target':>10}")
    print(f"{'compiled TS, 20 s paper run':<58} {t_ts * 1e3:>9.1f} ms")
    print(f"{'Python law at 1 kHz (20,000 calls), 20 s run':<58} {t_py_khz * 1e3:>9.1f} ms "
          f"{'<= 8x TS':>10}: {t_py_khz / t_ts:.2f}x")
    print(f"{'Python law at every step (400,000 calls), 20 s run':<58} {t_py_all:>10.2f} s "
          f"{'< 2 s':>10}")
    print(f"{'built-in StateFeedback, ns/step':<58} {t_fb / N * 1e9:>12.1f}")
    print(f"{'numba law, same arithmetic, ns/step':<58} {t_user / N * 1e9:>12.1f} "
          f"{'<= 1.3x':>10}: {t_user / t_fb:.2f}x")


if __name__ == "__main__":
    main()
