"""``simulate_batch``: runs of a batch equal single ``simulate`` runs bit for bit."""

from __future__ import annotations

import dataclasses
import math
import tracemalloc

import numba
import numpy as np
import pytest

import pendubot as pb
from pendubot.simulation.kernel import MAX_ANGLE, REC_COLUMNS
from batch_checks import same_metrics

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


def test_a_batch_runs_the_single_runs_compiled_loop(plant, scenario):
    # the batch loop calls the single run's loop with its argument types, so a law's loop
    # compiles once (a second signature is a second compile of the whole loop, ~1 min cold)
    from pendubot.control.protocol import bind
    from pendubot.simulation.loops import loops_for

    plants, x0, dist, imps = scenario
    smc = pb.SlidingModeController.paper(plant)  # a law no other test of this module batches
    pb.simulate(plant, smc, duration=DURATION, dt=DT)
    pb.simulate_batch(plants, smc, duration=DURATION, dt=DT, x0=x0, disturbance=dist,
                      imperfections=imps, lockstep=False)
    pb.simulate_batch(plants[:2], [smc, pb.SlidingModeController.paper(plants[1])],
                      duration=DURATION, dt=DT, lockstep=False)  # one theta per run
    b = bind(smc)
    loops = loops_for(b.law, b.lane_law, b.arity)
    assert len(loops.advance.signatures) == 1, loops.advance.signatures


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
    assert rec.trajectories.shape == (5, 2000 // 50 + 1, len(REC_COLUMNS))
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


# --- lockstep packs (pendubot.simulation.pack) ------------------------------------------------
def _nan_gain(design):
    """A design of the same kind whose law sees a nan design model (``theta[:8]``, the layout of
    every law) and a nan last parameter (exact's law reads no design model: its last
    parameter is a coefficient of its feed-forward series): its torque is nan from the first
    step, so its run diverges at t = 0 through the torque check."""

    class NanGain(type(design)):
        def law_params(self):
            th = super().law_params().copy()
            th[:8] = np.nan
            th[-1] = np.nan
            return th

    return NanGain(**{f.name: getattr(design, f.name) for f in dataclasses.fields(design)})


def _pack_scenario(plant, n):
    """``n`` runs: plants, initial states, pulses and torque limits of their own."""
    rng = np.random.default_rng(8)
    plants = [pb.Pendubot(plant.params.scaled({"m2": float(s), "l1": float(t)}))
              for s, t in rng.uniform(0.8, 1.2, (n, 2))]
    x0 = [(math.pi / 2 + 0.05 * rng.standard_normal(), 0.05 * rng.standard_normal(),
           rng.uniform(-0.5, 0.5), 0.0) for _ in range(n)]
    dist = [pb.Disturbance.none() if i % 3 else
            pb.Disturbance((pb.TorquePulse(0.02 * (i % 5), 0.03, 1.0 - 0.1 * i),))
            for i in range(n)]
    imps = [pb.Imperfections(torque_limit=[np.inf, 1.0, 4.0][i % 3]) for i in range(n)]
    return plants, x0, dist, imps


@pytest.mark.parametrize("name, kw", [("ts", {}), ("smc", {}),
                                      ("smc", {"switching": "super-twisting"}),
                                      ("smr", {}), ("exact", {})])
def test_lockstep_packs_equal_single_runs_bit_for_bit(plant, name, kw):
    from pendubot.control.registry import make_controller

    design = make_controller(name, plant, **kw)
    n = 37  # a full pack of 32 and one of 5 with spare lanes
    plants, x0, dist, imps = _pack_scenario(plant, n)
    designs = [design] * (n - 1) + [_nan_gain(design)]
    x0[5] = (MAX_ANGLE - 1e-3, 0.0, 1.0, 0.0)  # leaves the angle bound
    kwargs = dict(duration=0.2, dt=DT, max_speed=8.0)  # some runs leave the speed bound
    batch = pb.simulate_batch(plants, designs, x0=x0, disturbance=dist, imperfections=imps,
                              **kwargs)
    assert batch.lockstep
    statuses = set()
    for i in range(n):
        res = pb.simulate(plants[i], designs[i], x0=x0[i], disturbance=dist[i],
                          imperfections=imps[i], **kwargs)
        assert same_metrics(batch.run_metrics(i), res.metrics()), i
        statuses.add((res.status, res.diverged_at == 0.0))
    # the pack saw runs end, diverge in the state and diverge in the torque (at t = 0)
    assert ("diverged", True) in statuses  # the torque check, at t = 0
    assert ("diverged", False) in statuses  # the state check
    if name != "smc":  # (the paper's law leaves the speed bound on every run)
        assert ("ok", False) in statuses


def test_lockstep_diverging_lanes_leave_the_others_alone(plant, ts):
    # smc leaves max_speed = 5 within 0.2 s from rest, ts does not: one pack, one law; the
    # smc-like runs are ts runs with a large initial speed instead
    x0 = [(math.pi / 2, 0.0, 0.0, 0.0)] * 20 + [(math.pi / 2, 0.0, 4.9, 0.0)] * 12
    batch = pb.simulate_batch(plant, ts, duration=0.2, dt=DT, x0=x0, max_speed=5.0)
    assert batch.lockstep
    alone = pb.simulate(plant, ts, duration=0.2, dt=DT, max_speed=5.0)
    for i in range(20):
        assert same_metrics(batch.run_metrics(i), alone.metrics())
    assert np.all(batch.status[20:] == "diverged")


def test_a_short_batch_is_packed_only_once_the_pack_loop_is_there(plant, ts):
    # without the pack loop in the process, a batch under LANES runs one by one (a pack loop
    # compiled for a short batch would cost far more than it saves); with it, from LANES // 2
    from pendubot.simulation.batch import _pack_plan

    setups = [type("S", (), {"method": 0, "imp": pb.Imperfections().as_array(DT)})()
              for _ in range(31)]
    assert _pack_plan(setups, DT, False, None, warm=False) == []
    assert _pack_plan(setups, DT, False, None, warm=True) == [list(range(31))]
    assert _pack_plan(setups[:15], DT, False, None, warm=True) == []
    assert _pack_plan(setups, DT, False, False, warm=True) == []


def test_lockstep_is_chosen_only_where_it_applies(plant, ts):
    assert pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=32).lockstep
    # with the pack loop in the process (the line above), half a pack is worth packing
    assert pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=16).lockstep
    assert not pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=15).lockstep
    assert pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=3, lockstep=True).lockstep
    assert not pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=40,
                                 lockstep=False).lockstep
    for kw in (dict(imperfections=pb.Imperfections(torque_noise=0.1)),
               dict(imperfections=pb.Imperfections(controller_rate=1000.0))):
        assert pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=40, **kw).lockstep
    for kw in (dict(method="rk4"), dict(record_every=10)):
        assert not pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=40, **kw).lockstep
        with pytest.raises(pb.PendubotError, match="lockstep packs need"):
            pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=40, lockstep=True, **kw)
    # two signatures (the noisy runs sample, actuate): one by one unless asked
    imps = [None] * 32 + [pb.Imperfections(torque_noise=0.1, seed=i) for i in range(32)]
    assert not pb.simulate_batch(plant, ts, duration=0.01, dt=DT, imperfections=imps).lockstep
    with pytest.raises(pb.PendubotError, match="lockstep must be"):
        pb.simulate_batch(plant, ts, duration=0.01, dt=DT, runs=2, lockstep="yes")


def _imperfect_runs(n):
    """``n`` runs with every imperfection in turn (sensing, the two velocity estimators, a
    sampled controller at two rates, input and measurement delays of their own, lag,
    responsiveness, noise on both streams, friction), each with its own seed: several pack
    signatures."""
    kinds = [
        dict(torque_limit=5.0, controller_rate=1000.0, encoder_counts=4096,
             velocity_cutoff=200.0, angle_noise=1e-3, velocity_noise=1e-2, torque_noise=0.05,
             viscous_friction=(0.002, 0.001), coulomb_friction=(0.002, 0.0),
             input_delay=1e-3, actuator_lag=2e-3, torque_responsiveness=0.7),
        dict(controller_rate=1000.0, encoder_counts=4096, velocity_observer="kalman",
             torque_noise=0.05, input_delay=2e-3, measurement_delay=3e-3),
        dict(velocity_noise=0.05, angle_noise=1e-3),
        dict(controller_rate=500.0, encoder_counts=2048, velocity_cutoff=float("inf"),
             measurement_delay=4e-3),
        dict(input_delay=3e-3, torque_responsiveness=1.5, torque_limit=6.0),
        dict(viscous_friction=(0.0, 0.004)),
    ]
    return [pb.Imperfections(**kinds[i % len(kinds)], seed=i)
            for i in range(n)]


@pytest.mark.parametrize("name", ["ts", "smr", "exact"])
def test_lockstep_packs_with_every_imperfection_equal_single_runs_bit_for_bit(plant, name):
    from pendubot.control.registry import make_controller

    design = make_controller(name, plant)
    n = 40
    rng = np.random.default_rng(4)
    plants = [pb.Pendubot(plant.params.scaled({"m2": float(f)}))
              for f in rng.uniform(0.9, 1.1, n)]
    imps = _imperfect_runs(n)
    kwargs = dict(duration=0.15, dt=DT, disturbance=pb.Disturbance.paper())
    batch = pb.simulate_batch(plants, design, imperfections=imps, lockstep=True, **kwargs)
    assert batch.lockstep
    for i in range(n):
        res = pb.simulate(plants[i], design, imperfections=imps[i], **kwargs)
        assert same_metrics(batch.run_metrics(i), res.metrics()), (i, imps[i])


@pytest.mark.parametrize("mixed", [
    dict(input_delay=[1e-3, 2e-3]),                      # a delay line of its own per lane
    dict(actuator_lag=[0.0, 2e-3], torque_noise=[0.05, 0.0]),  # stages on in some lanes
    dict(torque_responsiveness=[1.0, 0.6], input_delay=[5e-4, 5e-4]),
    dict(measurement_delay=[1e-3, 3e-3], velocity_noise=[0.1, 0.1]),  # a measurement ring each
])
def test_packs_whose_lanes_share_or_mix_actuators_equal_single_runs(plant, ts, mixed):
    # lanes that share the delay and the stages go through the actuator across the lanes,
    # the others lane by lane: both the single runs' bits
    n = 32
    for share in (True, False):
        kw = [{k: v[0] if share else v[i % 2] for k, v in mixed.items()} for i in range(n)]
        imps = [pb.Imperfections(controller_rate=1000.0, torque_limit=4.0, **kw[i], seed=i)
                for i in range(n)]
        kwargs = dict(duration=0.1, dt=DT, disturbance=pb.Disturbance.paper())
        batch = pb.simulate_batch([plant] * n, ts, imperfections=imps, lockstep=True, **kwargs)
        assert batch.lockstep
        for i in range(n):
            res = pb.simulate(plant, ts, imperfections=imps[i], **kwargs)
            assert same_metrics(batch.run_metrics(i), res.metrics()), (share, i, kw[i])


def test_lockstep_packs_with_imperfections_in_many_pieces_give_the_bits_of_one(
        plant, ts, seven_step_pieces):
    """The sensors', actuator's, delay lines', generators' and sample countdown's state carry
    over from one piece to the next: pieces of 7 steps (not a multiple of the controller's
    20 steps per sample) give the bits of the default pieces."""
    import pendubot.simulation.batch as batch_module

    imps = _imperfect_runs(36)
    kwargs = dict(duration=0.03, dt=DT, imperfections=imps, lockstep=True)
    whole = pb.simulate_batch(plant, ts, **kwargs)
    pieces = seven_step_pieces(batch_module)
    cut = pb.simulate_batch(plant, ts, **kwargs)
    assert whole.lockstep and cut.lockstep
    assert len(pieces) > 30 and set(pieces[:-1]) == {7}
    for k in whole.metrics:
        np.testing.assert_array_equal(cut.metrics[k], whole.metrics[k])


def test_a_batch_of_several_signatures_goes_in_packs_on_request(plant, ts):
    """By default a batch whose runs differ in their pack signature runs one by one; with
    lockstep=True each signature gets packs of its own, and each run's result lands in its
    own row."""
    n = 70
    imps = [pb.Imperfections(torque_noise=0.05, seed=i) if i % 2 else
            (pb.Imperfections(controller_rate=1000.0, input_delay=1e-3) if i % 5 == 0 else None)
            for i in range(n)]
    x0 = [(math.pi / 2 + 0.01 * (i % 7), 0.0, 0.0, 0.0) for i in range(n)]
    kwargs = dict(duration=0.05, dt=DT, x0=x0, imperfections=imps)
    assert not pb.simulate_batch(plant, ts, **kwargs).lockstep
    batch = pb.simulate_batch(plant, ts, lockstep=True, **kwargs)
    assert batch.lockstep
    for i in range(n):
        res = pb.simulate(plant, ts, x0=x0[i], imperfections=imps[i], duration=0.05, dt=DT)
        assert same_metrics(batch.run_metrics(i), res.metrics()), i


def test_lockstep_packs_in_many_pieces_give_the_bits_of_one(plant, ts, seven_step_pieces):
    """The packs are resumable: pieces of 7 steps give the bits of the default pieces."""
    import pendubot.simulation.batch as batch_module

    plants = [plant, pb.Pendubot(pb.PendubotParams().scaled({"m2": 1.2}))] * 20
    whole = pb.simulate_batch(plants, ts, duration=0.05, dt=DT,
                              disturbance=pb.Disturbance.paper())
    pieces = seven_step_pieces(batch_module)
    cut = pb.simulate_batch(plants, ts, duration=0.05, dt=DT, disturbance=pb.Disturbance.paper())
    assert whole.lockstep and cut.lockstep
    assert len(pieces) > 70 and set(pieces[:-1]) == {7}
    for k in whole.metrics:
        np.testing.assert_array_equal(cut.metrics[k], whole.metrics[k])



def test_lockstep_result_does_not_depend_on_pack_or_threads(plant, ts):
    plants, x0, dist, imps = _pack_scenario(plant, 40)
    kwargs = dict(duration=0.1, dt=DT, lockstep=True)
    full = pb.simulate_batch(plants, ts, x0=x0, disturbance=dist, imperfections=imps, **kwargs)
    order = [39, 3, 17]
    sub = pb.simulate_batch([plants[i] for i in order], ts, x0=[x0[i] for i in order],
                            disturbance=[dist[i] for i in order],
                            imperfections=[imps[i] for i in order], threads=1, **kwargs)
    for j, i in enumerate(order):
        assert same_metrics(sub.run_metrics(j), full.run_metrics(i))


def test_lockstep_shared_ts_design_equals_single_runs(plant, ts):
    # one TS design for every lane: the pack evaluates the TS law across the lanes
    # (ts_law_lanes), which must still give every run's own bits
    n = 37
    plants, x0, dist, imps = _pack_scenario(plant, n)
    x0[5] = (MAX_ANGLE - 1e-3, 0.0, 1.0, 0.0)
    x0[6] = (-0.5, 0.0, 0.0, 0.0)  # below every membership's support
    x0[7] = (math.radians(55.0), 0.0, 0.0, 0.0)  # on a breakpoint
    kwargs = dict(duration=0.2, dt=DT, max_speed=8.0)
    batch = pb.simulate_batch(plants, ts, x0=x0, disturbance=dist, imperfections=imps, **kwargs)
    assert batch.lockstep
    for i in range(n):
        res = pb.simulate(plants[i], ts, x0=x0[i], disturbance=dist[i], imperfections=imps[i],
                          **kwargs)
        assert same_metrics(batch.run_metrics(i), res.metrics()), i
    assert batch.status[5] == "diverged" and batch.status[0] == "ok"


@pytest.mark.parametrize("shape, dtype", [((5, 3), np.float64), ((5, 2, 4), np.uint64),
                                          ((5, 0), np.float64), ((3, 9), np.float64)])
def test_run_state_rows_are_copies_on_cache_lines_of_their_own(shape, dtype):
    from pendubot.simulation.batch import _own_lines

    a = np.arange(int(np.prod(shape)), dtype=dtype).reshape(shape)
    b = _own_lines(a)
    assert b.shape == a.shape and b.dtype == a.dtype
    assert np.array_equal(b, a)
    starts = [b[i].ctypes.data for i in range(shape[0])]
    assert all(s % 64 == 0 for s in starts)
    assert all(b[i].flags["C_CONTIGUOUS"] for i in range(shape[0]))
    if a[0].nbytes:  # no two rows on one line
        assert min(np.diff(starts)) >= a[0].nbytes
    b[1] = 0  # a copy: a is untouched
    assert np.array_equal(a, np.arange(int(np.prod(shape)), dtype=dtype).reshape(shape))
