"""``simulate_batch``: runs of a batch equal single ``simulate`` runs bit for bit."""

from __future__ import annotations

import dataclasses
import math
import tracemalloc

import numba
import numpy as np
import pytest

import pendubot as pb

DT = 1e-4
DURATION = 0.2


@pytest.fixture(scope="module")
def scenario(plant):
    """Five different runs: plants, initial states, disturbances and imperfections."""
    scale = [1.0, 0.9, 1.1, 1.2, 0.8]
    plants = [pb.Pendubot(dataclasses.replace(plant.params, m2=s * plant.params.m2,
                                              I1=plant.params.I1 / s)) for s in scale]
    x0 = [(math.pi / 2 + 0.02 * i, -0.01 * i, 0.0, 0.1 * i) for i in range(5)]
    dist = [pb.Disturbance.none(), pb.Disturbance.paper(),
            pb.Disturbance((pb.TorquePulse(0.05, 0.03, 0.7),)), pb.Disturbance.none(),
            pb.Disturbance((pb.TorquePulse(0.1, 0.02, -0.5), pb.TorquePulse(0.15, 0.01, 0.2),
                            pb.TorquePulse(0.0, 0.01, 0.1)))]
    imps = [pb.Imperfections(),
            pb.Imperfections(torque_limit=3.0, actuator_lag=0.005, seed=1),
            pb.Imperfections(angle_noise=1e-3, velocity_noise=0.05, torque_noise=0.05, seed=2),
            pb.Imperfections(controller_rate=1000.0, encoder_counts=4096, velocity_cutoff=100.0,
                             input_delay=10 * DT, seed=3),
            pb.Imperfections(viscous_friction=0.01, coulomb_friction=0.02, torque_noise=0.1,
                             seed=4)]
    return plants, x0, dist, imps


def single(plants, ts, x0, dist, imps, i, record_every=1, **kw):
    return pb.simulate(plants[i], ts, duration=DURATION, dt=DT, x0=x0[i], disturbance=dist[i],
                       imperfections=imps[i], record_every=record_every, **kw)


def assert_same_run(batch: pb.BatchResult, i: int, res: pb.Result, trajectories=True):
    got = batch.result(i)
    assert got.metrics() == res.metrics()
    assert batch.run_metrics(i) == res.metrics()
    if trajectories:
        assert np.array_equal(got.table(), res.table())
        assert np.array_equal(got.x_meas, res.x_meas)
    assert got.status == res.status and got.diverged_at == res.diverged_at
    assert got.config == {**res.config, "record_every": got.config["record_every"]}


def test_batch_runs_equal_single_runs_bit_for_bit(plant, ts, scenario):
    plants, x0, dist, imps = scenario
    batch = pb.simulate_batch(plants, ts, duration=DURATION, dt=DT, x0=x0, disturbance=dist,
                              imperfections=imps, record_every=1)
    assert len(batch) == 5
    for i in range(5):
        assert_same_run(batch, i, single(plants, ts, x0, dist, imps, i))
    for name, values in batch.metrics.items():
        assert values.shape == (5,), name
    assert np.array_equal(batch.metrics["mean_abs_error"],
                          [single(plants, ts, x0, dist, imps, i).metrics()["mean_abs_error"]
                           for i in range(5)])


def test_run_depends_only_on_itself(plant, ts, scenario):
    """Batch size, order and thread count do not change a run's bits."""
    plants, x0, dist, imps = scenario
    full = pb.simulate_batch(plants, ts, duration=DURATION, dt=DT, x0=x0, disturbance=dist,
                             imperfections=imps, record_every=7, threads=numba.config.NUMBA_NUM_THREADS)
    order = [4, 2, 0]
    sub = pb.simulate_batch([plants[i] for i in order], ts, duration=DURATION, dt=DT,
                            x0=[x0[i] for i in order], disturbance=[dist[i] for i in order],
                            imperfections=[imps[i] for i in order], record_every=7, threads=1)
    for j, i in enumerate(order):
        assert np.array_equal(sub.result(j).table(), full.result(i).table())
        assert sub.run_metrics(j) == full.run_metrics(i)
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS  # restored


def test_decimated_trajectories_and_metrics_without_trajectories(plant, ts, scenario):
    plants, x0, dist, imps = scenario
    rec = pb.simulate_batch(plants, ts, duration=DURATION, dt=DT, x0=x0, disturbance=dist,
                            imperfections=imps, record_every=50)
    none = pb.simulate_batch(plants, ts, duration=DURATION, dt=DT, x0=x0, disturbance=dist,
                             imperfections=imps)
    assert none.trajectories is None and none.record_every is None
    assert rec.trajectories.shape == (5, 2000 // 50 + 1, len(pb.simulation.kernel.REC_COLUMNS))
    for i in range(5):
        res = single(plants, ts, x0, dist, imps, i, record_every=50)
        assert np.array_equal(rec.result(i).table(), res.table())
        assert none.run_metrics(i) == res.metrics()
        assert none.result(i).t.shape == (0,)


def test_seeds_argument_gives_each_run_its_seed(plant, ts):
    imp = pb.Imperfections(torque_noise=0.1, angle_noise=1e-3)
    batch = pb.simulate_batch(plant, ts, duration=0.1, dt=DT, imperfections=imp,
                              seeds=[5, 6, 5], record_every=1)
    res5 = pb.simulate(plant, ts, duration=0.1, dt=DT,
                       imperfections=dataclasses.replace(imp, seed=5))
    assert np.array_equal(batch.result(0).table(), res5.table())
    assert np.array_equal(batch.result(2).table(), res5.table())
    assert not np.array_equal(batch.result(1).tau, res5.tau)


def test_per_run_law_parameters(plant, ts):
    designs = [pb.TSFuzzyRegulator.paper(plant, Q=(q, q, 1.0, 1.0)) for q in (50.0, 100.0, 200.0)]
    batch = pb.simulate_batch(plant, designs, duration=0.1, dt=DT, record_every=1)
    for i, d in enumerate(designs):
        assert np.array_equal(batch.result(i).table(),
                              pb.simulate(plant, d, duration=0.1, dt=DT).table())
    assert not np.array_equal(batch.result(0).u, batch.result(2).u)


def test_diverged_runs_in_a_batch(plant, ts):
    smc = pb.SlidingModeController.paper(plant)
    x0 = [(math.pi / 2, 0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0, 0.0)]
    batch = pb.simulate_batch(plant, smc, duration=0.2, dt=DT, x0=x0, max_speed=5.0,
                              imperfections=[pb.Imperfections(), pb.Imperfections(torque_noise=0.2)])
    for i in range(2):
        res = pb.simulate(plant, smc, duration=0.2, dt=DT, x0=x0[i], max_speed=5.0,
                          imperfections=[pb.Imperfections(), pb.Imperfections(torque_noise=0.2)][i])
        assert batch.run_metrics(i) == res.metrics()
        assert batch.status[i] == res.status


def test_memory_does_not_grow_with_duration(plant, ts):
    def peak(duration):
        tracemalloc.start()
        pb.simulate_batch(plant, ts, duration=duration, dt=1e-3, runs=20)
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    peak(0.1)  # compile outside the measurement
    short, long = peak(0.1), peak(2.0)
    assert long < short + 64 * 1024  # 20x the steps, no trajectory memory
    tracemalloc.start()
    pb.simulate_batch(plant, ts, duration=2.0, dt=1e-3, runs=20, record_every=1)
    _, with_traj = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert with_traj > 20 * 2001 * 8 * 8  # trajectories do take memory when asked for


@pytest.mark.parametrize("kwargs, match", [
    (dict(runs=0), "at least one run"),
    (dict(seeds=[1, 2], x0=[(1.5, 0, 0, 0)] * 3), "different lengths"),
    (dict(threads=0), "threads"),
    (dict(record_every=0), "record_every"),
    (dict(imperfections=[pb.Imperfections(), "x"]), "run 1"),
    (dict(imperfections=[pb.Imperfections(controller_rate=3000.0)] * 2), "run 0: controller"),
    (dict(disturbance=5), "disturbance"),
])
def test_bad_batches_are_refused(plant, ts, kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.simulate_batch(plant, ts, duration=0.01, dt=DT, **kwargs)


def test_mixed_controllers_are_refused(plant, ts):
    smc = pb.SlidingModeController.paper(plant)
    with pytest.raises(pb.PendubotError, match="one kind"):
        pb.simulate_batch(plant, [ts, smc], duration=0.01, dt=DT)
