"""Gymnasium environments: one ``env.step`` against Acrobot-v1's, and vector throughput.

Targets: one ``pendubot/*`` step within 0.5x the time of Gymnasium's own
``Acrobot-v1`` step measured in the same run; 1,024 vector environments >= 5e5 env steps/s.

    PYTHONPATH=src python benchmarks/bench_envs.py [--repeats 5] [--threads N]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import pendubot.envs  # noqa: F401  (registers the ids)
from pendubot.envs import ENV_IDS

ACROBOT = "Acrobot-v1"


def per_step_single(env_id: str, n: int, repeats: int) -> float:
    """Best-of-``repeats`` seconds per ``env.step`` of ``gym.make(env_id)`` (its wrappers
    included), a fixed action, resetting whenever an episode ends."""
    env = gym.make(env_id)
    if env_id == ACROBOT:
        action = 1  # Discrete(3): zero torque
    else:
        action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    env.reset(seed=0)
    for _ in range(200):  # warm-up (compilation, caches)
        if any(env.step(action)[2:4]):
            env.reset()
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        resets = 0.0
        for _ in range(n):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                r0 = time.perf_counter()
                env.reset()
                resets += time.perf_counter() - r0
        best = min(best, (time.perf_counter() - t0 - resets) / n)
    env.close()
    return best


def vector_rate(env_id: str, num_envs: int, n: int, repeats: int) -> tuple[float, float]:
    """Best-of-``repeats`` env steps per second of ``make_vec(env_id, num_envs)`` (random
    actions drawn beforehand; autoresets included), and the process CPU time per env step
    [s] of that repeat (all threads; a figure that a loaded machine inflates less)."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    lim = float(envs.single_action_space.high[0])
    actions = rng.uniform(-lim, lim, size=(n, num_envs, 1)).astype(np.float32)
    for k in range(20):
        envs.step(actions[k])
    best, cpu = 0.0, np.inf
    for _ in range(repeats):
        envs.reset(seed=0)
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(n):
            envs.step(actions[k])
        rate = n * num_envs / (time.perf_counter() - t0)
        if rate > best:
            best, cpu = rate, (time.process_time() - c0) / (n * num_envs)
    envs.close()
    return best, cpu


def closed_loop_ns_per_step(repeats: int) -> float:
    """Best-of-``repeats`` ns per Euler step of the paper's TS closed loop (20 s, dt = 5e-5,
    no trajectory kept), the figure of ``bench_steps.py``: 47-49 ns on a quiet machine (the
    README), so its ratio to that tells how loaded this run's machine is."""
    import pendubot as pb

    plant = pb.Pendubot()
    ts = pb.TSFuzzyRegulator.paper(plant)
    n = 400_000
    pb.simulate(plant, ts, duration=0.01)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        pb.simulate(plant, ts, duration=20.0, record_every=n)
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=5000, help="single-env steps per repeat")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--vec-steps", type=int, default=200, help="vector steps per repeat")
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default all)")
    args = ap.parse_args()
    if args.threads is not None:
        import numba

        numba.set_num_threads(args.threads)
    import numba

    print(f"numba threads: {numba.get_num_threads()}")
    cl = closed_loop_ns_per_step(args.repeats)
    print(f"calibration: TS closed loop {cl:.0f} ns/step (47-49 on a quiet machine: this run "
          f"is {cl / 48:.1f}x slower)")
    acro = per_step_single(ACROBOT, args.steps, args.repeats)
    print(f"{ACROBOT:24s} env.step {acro * 1e6:7.2f} us")
    for env_id in ENV_IDS:
        t = per_step_single(env_id, args.steps, args.repeats)
        ratio = t / acro
        print(f"{env_id:24s} env.step {t * 1e6:7.2f} us = {ratio:.2f} x Acrobot "
              f"(target <= 0.5: {'met' if ratio <= 0.5 else 'NOT met'})")
    for env_id in ENV_IDS:
        rate, cpu = vector_rate(env_id, args.num_envs, args.vec_steps, args.repeats)
        print(f"{env_id:24s} {args.num_envs} vector envs: {rate:.3g} env steps/s "
              f"(target >= 5e5: {'met' if rate >= 5e5 else 'NOT met'}); "
              f"CPU {cpu * 1e9:.0f} ns per env step")


if __name__ == "__main__":
    main()
