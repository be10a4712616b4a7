"""Imperfections: each one against a plain-Python reference loop, plus properties.

The reference loop below is written from the specification in the docstring of
:mod:`pendubot.simulation.imperfections`, step by step in Python: the plant through
``Pendubot.dynamics`` (or ``model.kernels.accelerations`` with the friction torques computed
here), the law through ``design.control``, the noise through an independent pure-Python
xoshiro256** implementation.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
import pytest

import pendubot as pb
from pendubot.model.kernels import accelerations
from pendubot.simulation.imperfections import (log_positive, next_uniform, rng_state,
                                               standard_normal)

DT = 1e-4
MASK = (1 << 64) - 1


# -- an independent xoshiro256** (Blackman & Vigna) in plain Python ----------------------------
class PyXoshiro:
    def __init__(self, seed: int):
        words = np.random.SeedSequence(seed).generate_state(8, np.uint64)
        self.s = [[int(v) for v in words[:4]], [int(v) for v in words[4:]]]

    def uniform(self, stream: int) -> float:
        s = self.s[stream]
        rotl = lambda x, k: ((x << k) | (x >> (64 - k))) & MASK  # noqa: E731
        result = (rotl((s[1] * 5) & MASK, 7) * 9) & MASK
        t = (s[1] << 17) & MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = rotl(s[3], 45)
        return (result >> 11) * 2.0 ** -53

    def normal(self, stream: int) -> float:
        u1, u2 = self.uniform(stream), self.uniform(stream)
        return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


def reference_run(plant, design, n, dt, imp: pb.Imperfections, x0=(math.pi / 2, 0, 0, 0),
                  disturbance=None, method="euler", law_period=None):
    """Rows ``t q1 q2 dq1 dq2 u tau y_ref q1_m q2_m dq1_m dq2_m``, one per step, in Python."""
    ref = design.reference
    Phi = ref.transition(dt)
    w = ref.w0.copy()
    x = np.array(x0, dtype=float)
    z = design.initial_law_state().copy()
    dist = pb.Disturbance.none() if disturbance is None else disturbance
    gen = PyXoshiro(imp.seed)
    m = 1 if imp.controller_rate is None else int(round(1 / (imp.controller_rate * dt)))
    h = m * dt
    h_law = h if law_period is None else law_period
    nd = int(round(imp.input_delay / dt))
    buf = deque([0.0] * nd)
    # the sensors' outputs of the last n_m samples, the start state before the first
    mbuf = deque([np.array(x0, dtype=float)] * int(round(imp.measurement_delay / h)))
    lag_state = 0.0
    noisy = any(v > 0 for v in imp.angle_noise + imp.velocity_noise)
    qprev = None
    vhat = [0.0, 0.0]
    b, fc, eps = imp.viscous_friction, imp.coulomb_friction, imp.friction_smoothing
    p = plant.p

    def f(xs, tau):
        if any(v > 0 for v in b + fc):
            tf = [-b[i] * xs[2 + i] - fc[i] * math.tanh(xs[2 + i] / eps) for i in range(2)]
            a1, a2 = accelerations(p, xs[0], xs[1], xs[2], xs[3], tau + tf[0], tf[1])
            return np.array([xs[2], xs[3], a1, a2])
        return plant.dynamics(xs, tau)

    rows = []
    u = 0.0
    n_tau = 0.0
    xm = x.copy()
    for k in range(n + 1):
        t = k * dt
        if k % m == 0:
            noise = [gen.normal(0) for _ in range(4)] if noisy else [0.0] * 4
            qm = [x[i] + imp.angle_noise[i] * noise[i] for i in range(2)]
            for i in range(2):
                c = imp.encoder_counts[i]
                if c:
                    delta = 2 * math.pi / c
                    qm[i] = delta * math.floor(qm[i] / delta + 0.5)
            if imp.velocity_cutoff is None:
                vm = [x[2], x[3]]
            else:
                a = 0.0 if math.isinf(imp.velocity_cutoff) else math.exp(
                    -2 * math.pi * imp.velocity_cutoff * h)
                qprev = list(qm) if qprev is None else qprev
                for i in range(2):
                    raw = (qm[i] - qprev[i]) / h
                    vhat[i] = a * vhat[i] + (1 - a) * raw
                qprev = list(qm)
                vm = list(vhat)
            vm = [vm[i] + imp.velocity_noise[i] * noise[2 + i] for i in range(2)]
            xm = np.array(qm + vm)
            if mbuf:
                mbuf.append(xm)
                xm = mbuf.popleft()
            u = design.control(t, xm, w, z, h_law)
            if imp.torque_noise > 0:  # the sample's deviate, held as u is
                n_tau = gen.normal(1)
        if nd:
            buf.append(u)
            ud = buf.popleft()
        else:
            ud = u
        ud = min(max(ud, -imp.torque_limit), imp.torque_limit)
        if imp.actuator_lag > 0:
            T = imp.actuator_lag
            a = math.exp(-dt / T)
            # mean over the step of s(t) = ud + (s0 - ud) exp(-t / T)
            tm = ud + (lag_state - ud) * T / dt * (1 - a)
            lag_state = ud + (lag_state - ud) * a
        else:
            tm = ud
        if imp.torque_noise > 0:
            tm += imp.torque_noise * n_tau
        tau = tm + float(dist(t))
        rows.append([t, *x, u, tau, float(ref.Q @ w), *xm])
        if k == n:
            break
        if method == "euler":
            x = x + dt * f(x, tau)
        else:
            k1 = f(x, tau)
            k2 = f(x + dt / 2 * k1, tau)
            k3 = f(x + dt / 2 * k2, tau)
            k4 = f(x + dt * k3, tau)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        w = Phi @ w
    return np.array(rows)


def compiled_rows(res: pb.Result) -> np.ndarray:
    return np.column_stack([res.table(), res.x_meas])


CASES = {
    "saturation": dict(torque_limit=3.0),
    "lag": dict(actuator_lag=0.01),
    "delay": dict(input_delay=30 * DT),
    "sampled": dict(controller_rate=1000.0),
    "measurement_delay": dict(controller_rate=1000.0, measurement_delay=3e-3, encoder_counts=4096,
                              velocity_cutoff=200.0, velocity_noise=0.01, seed=5),
    "encoders": dict(encoder_counts=(2000, 4096)),
    "velocity_estimate": dict(encoder_counts=4096, controller_rate=2000.0, velocity_cutoff=100.0),
    "plain_differencing": dict(controller_rate=1000.0, velocity_cutoff=math.inf),
    "noise": dict(angle_noise=(1e-3, 2e-3), velocity_noise=(0.01, 0.02), torque_noise=0.05,
                  seed=7),
    "friction": dict(viscous_friction=(0.01, 0.005), coulomb_friction=(0.02, 0.01),
                     friction_smoothing=0.05),
    "everything": dict(torque_limit=4.0, actuator_lag=0.005, input_delay=20 * DT,
                       measurement_delay=2e-3, controller_rate=1000.0,
                       encoder_counts=(4096, 4096), velocity_cutoff=150.0,
                       angle_noise=1e-3, velocity_noise=0.01, torque_noise=0.02,
                       viscous_friction=0.01, coulomb_friction=0.01, seed=11),
}


@pytest.mark.parametrize("name", list(CASES))
def test_imperfection_matches_python_reference(plant, ts, name):
    imp = pb.Imperfections(**CASES[name])
    n = 1500
    res = pb.simulate(plant, ts, duration=n * DT, dt=DT, imperfections=imp,
                      disturbance=pb.Disturbance((pb.TorquePulse(0.05, 0.02, 0.5),)))
    expected = reference_run(plant, ts, n, DT, imp,
                             disturbance=pb.Disturbance((pb.TorquePulse(0.05, 0.02, 0.5),)))
    got = compiled_rows(res)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10)
    assert res.config["imperfections"] == imp.to_dict()


@pytest.mark.parametrize("rate", [None, 1000.0])
def test_torque_noise_is_drawn_at_each_controller_sample_and_held(plant, ts, rate):
    # tau - u is the noise alone here (no limit, lag, delay or pulses): one deviate per
    # sample of the controller, held over its steps as the command is; every step without
    # a controller rate (the controller then samples at every step)
    imp = pb.Imperfections(torque_noise=0.2, controller_rate=rate, seed=3)
    res = pb.simulate(plant, ts, duration=0.2, dt=DT, imperfections=imp)
    noise = (res.tau - res.u)[:-1]
    m = 1 if rate is None else int(round(1 / (rate * DT)))
    per_sample = noise[: noise.size // m * m].reshape(-1, m)
    assert np.all(per_sample == per_sample[:, :1])  # held within a sample
    firsts = per_sample[:, 0]
    assert np.unique(firsts).size == firsts.size  # a new deviate at each sample
    assert 0.15 < np.std(firsts) < 0.25  # sigma 0.2 [N m]


def test_friction_with_rk4_matches_reference(plant, ts):
    imp = pb.Imperfections(viscous_friction=0.02, coulomb_friction=(0.03, 0.01))
    res = pb.simulate(plant, ts, duration=0.1, dt=1e-3, method="rk4", imperfections=imp)
    expected = reference_run(plant, ts, 100, 1e-3, imp, method="rk4")
    np.testing.assert_allclose(compiled_rows(res), expected, rtol=0, atol=1e-10)


def test_model_mismatch_integrates_the_plant_parameters(plant, ts):
    other = pb.Pendubot(dataclasses.replace(plant.params, m2=1.2 * plant.params.m2))
    res = pb.simulate(other, ts, duration=0.1, dt=DT)
    expected = reference_run(other, ts, 1000, DT, pb.Imperfections())
    np.testing.assert_allclose(compiled_rows(res), expected, rtol=0, atol=1e-10)
    assert not np.allclose(res.x, pb.simulate(plant, ts, duration=0.1, dt=DT).x, atol=1e-8)


def test_default_imperfections_leave_the_ideal_loop_bit_exact(plant, ts):
    a = pb.simulate(plant, ts, duration=0.5, dt=DT, disturbance=pb.Disturbance.paper())
    b = pb.simulate(plant, ts, duration=0.5, dt=DT, disturbance=pb.Disturbance.paper(),
                    imperfections=pb.Imperfections(seed=5))
    assert np.array_equal(a.table(), b.table())
    assert pb.Imperfections(seed=5).ideal and not pb.Imperfections(torque_noise=0.1).ideal
    # the ideal loop measures the true state and applies u + d exactly
    assert np.array_equal(a.x_meas, a.x)
    assert np.array_equal(a.tau, a.u + pb.Disturbance.paper()(a.t))


# -- properties ----------------------------------------------------------------------------------
def test_saturation_is_never_exceeded(plant, ts):
    res = pb.simulate(plant, ts, duration=1.0, dt=1e-3, imperfections=pb.Imperfections(
        torque_limit=1.5, actuator_lag=0.02))
    assert np.max(np.abs(res.u)) > 1.5  # the limit is active
    assert np.max(np.abs(res.tau)) <= 1.5
    assert res.metrics()["max_abs_tau"] <= 1.5


def test_delay_shifts_the_torque_exactly(plant, ts):
    nd = 25
    res = pb.simulate(plant, ts, duration=0.2, dt=DT,
                      imperfections=pb.Imperfections(input_delay=nd * DT))
    assert np.all(res.tau[:nd] == 0.0)
    assert np.array_equal(res.tau[nd:], res.u[:-nd])


@pytest.mark.parametrize("rate, delay", [(1000.0, 4e-3), (None, 30 * DT)])
def test_measurement_delay_of_a_static_law_is_its_input_delay(plant, rate, delay):
    """Defining property: for a law without time or state, ``u = -K (x - x_eq)``, reading the
    state ``T`` late gives the torques of applying the command ``T`` late, bit for bit; from
    rest at its equilibrium (both start at zero torque), kicked by a pulse after the rings
    have filled.  The delay matters: without it the motion differs."""
    import control

    x_eq = [math.pi / 2, 0.0, 0.0, 0.0]
    A, B = plant.linearize(x_eq, 0.0)
    K, _, _ = control.lqr(A, B, np.diag([10.0, 10.0, 1.0, 1.0]), 1.0)
    law = pb.StateFeedback(K, x_eq)
    kw = dict(duration=0.6, dt=DT, x0=x_eq, record_every=1,
              disturbance=pb.Disturbance(pulses=(pb.TorquePulse(0.1, 0.01, 0.5),)))
    late_command = pb.simulate(plant, law, imperfections=pb.Imperfections(
        controller_rate=rate, input_delay=delay), **kw)
    late_state = pb.simulate(plant, law, imperfections=pb.Imperfections(
        controller_rate=rate, measurement_delay=delay), **kw)
    at_once = pb.simulate(plant, law, imperfections=pb.Imperfections(controller_rate=rate),
                          **kw)
    np.testing.assert_array_equal(late_state.tau, late_command.tau)
    np.testing.assert_array_equal(late_state.x, late_command.x)
    assert np.max(np.abs(late_state.x - at_once.x)) > 1e-3


def test_zero_order_hold_between_samples(plant, ts):
    m = 20  # 500 Hz at dt = 1e-4
    res = pb.simulate(plant, ts, duration=0.2, dt=DT,
                      imperfections=pb.Imperfections(controller_rate=500.0))
    k = np.arange(len(res.u))
    held = res.u[k - k % m]
    assert np.array_equal(res.u, held)
    assert np.array_equal(res.x_meas, res.x[k - k % m])
    assert len(np.unique(res.u)) > 0.9 * (len(res.u) // m)  # it does change at samples
    assert res.config["controller_period"] == pytest.approx(m * DT)


def test_quantized_angles_are_multiples_of_the_count(plant, ts):
    counts = (1000, 2048)
    res = pb.simulate(plant, ts, duration=0.3, dt=DT,
                      imperfections=pb.Imperfections(encoder_counts=counts))
    for j, c in enumerate(counts):
        ratio = res.x_meas[:, j] / (2 * math.pi / c)
        np.testing.assert_allclose(ratio, np.round(ratio), rtol=0, atol=1e-9)
        assert np.max(np.abs(res.x_meas[:, j] - res.x[:, j])) <= math.pi / c * (1 + 1e-9)
    assert np.array_equal(res.x_meas[:, 2:], res.x[:, 2:])  # true velocities without estimator


def test_velocity_estimate_follows_the_true_velocity(plant, ts):
    res = pb.simulate(plant, ts, duration=1.0, dt=DT, imperfections=pb.Imperfections(
        encoder_counts=8192, controller_rate=1000.0, velocity_cutoff=50.0))
    assert res.ok
    err = res.x_meas[2000:, 2:] - res.x[2000:, 2:]
    scale = np.max(np.abs(res.x[2000:, 2:]), axis=0)
    assert np.all(np.sqrt(np.mean(err ** 2, axis=0)) < 0.2 * scale)
    assert not np.array_equal(res.x_meas[:, 2:], res.x[:, 2:])


def test_friction_dissipates_energy_without_input(plant, ts):
    # torque limit 1e-300 N m: the motor is off; the plant swings from rest off its bottom
    x0 = (-math.pi / 2 + 0.5, 0.3, 0.0, 0.0)
    off = dict(torque_limit=1e-300)
    free = pb.simulate(plant, ts, duration=2.0, dt=1e-3, method="rk4", x0=x0,
                       imperfections=pb.Imperfections(**off))
    fric = pb.simulate(plant, ts, duration=2.0, dt=1e-3, method="rk4", x0=x0,
                       imperfections=pb.Imperfections(viscous_friction=0.005,
                                                      coulomb_friction=0.005, **off))
    e_free = np.array([plant.energy(x) for x in free.x])
    e_fric = np.array([plant.energy(x) for x in fric.x])
    assert np.max(np.abs(e_free - e_free[0])) < 1e-6 * abs(e_free[0] - plant.energy(
        (-math.pi / 2, 0, 0, 0)))  # RK4 nearly conserves it
    assert np.all(np.diff(e_fric) <= 1e-9)  # friction only removes energy
    assert e_fric[-1] < e_fric[0] - 0.1 * (e_fric[0] - plant.energy((-math.pi / 2, 0, 0, 0)))


def test_same_seed_same_bits_other_seed_other_bits(plant, ts):
    imp = pb.Imperfections(angle_noise=1e-3, velocity_noise=0.02, torque_noise=0.05, seed=42)
    a = pb.simulate(plant, ts, duration=0.3, dt=DT, imperfections=imp)
    b = pb.simulate(plant, ts, duration=0.3, dt=DT, imperfections=imp)
    c = pb.simulate(plant, ts, duration=0.3, dt=DT,
                    imperfections=dataclasses.replace(imp, seed=43))
    assert np.array_equal(a.table(), b.table()) and np.array_equal(a.x_meas, b.x_meas)
    assert not np.array_equal(a.tau, c.tau)
    assert not np.array_equal(a.x_meas, c.x_meas)


def test_generator_matches_xoshiro_and_is_standard_normal():
    state = rng_state(123)
    py = PyXoshiro(123)
    assert [next_uniform(state, 1) for _ in range(50)] == [py.uniform(1) for _ in range(50)]
    draws = np.array([standard_normal(state, 0) for _ in range(20000)])
    assert abs(draws.mean()) < 0.03 and abs(draws.std() - 1) < 0.03


def test_log_positive_is_within_one_ulp_of_the_c_library():
    rng = np.random.default_rng(11)
    x = np.concatenate([1.0 - rng.random(20000), rng.uniform(0.5, 2.0, 5000),
                        np.exp(rng.uniform(-700.0, 700.0, 5000)), 2.0 ** -np.arange(0, 54.0),
                        [np.nextafter(1.0, 0.0), np.nextafter(1.0, 2.0), 2.0 ** -1022]])
    got = np.array([log_positive(v) for v in x])
    want = np.log(x)
    assert got[x == 1.0][0] == 0.0
    ulps = np.abs(got - want) / np.spacing(np.abs(want))
    assert np.max(ulps[want != 0.0]) <= 1.0


def test_normal_deviates_are_box_muller_of_the_uniforms():
    """Each deviate is sqrt(-2 ln(1 - U1)) cos(2 pi U2) of the stream's next two uniforms
    (NumPy's log and cos of the independent generator's uniforms; the package's are
    fdlibm's algorithms, within 1 ulp)."""
    state = rng_state(7)
    py = PyXoshiro(7)
    got = np.array([standard_normal(state, 1) for _ in range(3000)])
    u = np.array([py.uniform(1) for _ in range(6000)])
    want = np.sqrt(-2.0 * np.log(1.0 - u[0::2])) * np.cos(2.0 * np.pi * u[1::2])
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    (dict(angle_noise=-1e-3), "angle_noise"),
    (dict(velocity_noise=(0.0, -1.0)), "velocity_noise"),
    (dict(torque_noise=-0.1), "torque_noise"),
    (dict(torque_limit=-1.0), "torque_limit"),
    (dict(torque_limit=0.0), "torque_limit"),
    (dict(actuator_lag=-0.01), "actuator_lag"),
    (dict(input_delay=-1e-3), "input_delay"),
    (dict(measurement_delay=-1e-3), "measurement_delay"),
    (dict(measurement_delay=float("inf")), "measurement_delay"),
    (dict(controller_rate=0.0), "controller_rate"),
    (dict(encoder_counts=-5), "encoder counts"),
    (dict(encoder_counts=1.5), "encoder counts"),
    (dict(viscous_friction=float("nan")), "viscous_friction"),
    (dict(coulomb_friction=(1, 2, 3)), "coulomb_friction"),
    (dict(friction_smoothing=0.0), "friction_smoothing"),
    (dict(seed=-1), "seed"),
])
def test_bad_imperfections_are_refused(kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.Imperfections(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(controller_rate=3000.0), "not a whole number of steps"),  # 1/3000 s at dt 1e-4
    (dict(controller_rate=5.0), "longer than the run"),  # 0.2 s period, 0.1 s run
    (dict(controller_rate=20000.0), "faster than"),
    (dict(input_delay=0.5 * DT), "not a whole number of steps"),
    (dict(controller_rate=1000.0, measurement_delay=1.5e-3),
     "measurement_delay 0.0015 s is not a whole number of controller periods"),
    (dict(measurement_delay=0.5 * DT), "measurement_delay .* not a whole number"),
    (dict(measurement_delay=0.2), "measurement_delay 0.2 s is longer than the run"),
])
def test_rates_and_delays_must_fit_the_step(plant, ts, kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.simulate(plant, ts, duration=0.1, dt=DT, imperfections=pb.Imperfections(**kwargs))


def test_imperfections_round_trip_through_a_dict():
    imp = pb.Imperfections(**CASES["everything"])
    assert pb.Imperfections.from_dict(imp.to_dict()) == imp
    assert pb.Imperfections.from_dict(pb.Imperfections().to_dict()) == pb.Imperfections()
    with pytest.raises(pb.PendubotError, match="unknown imperfection"):
        pb.Imperfections.from_dict({"tourque_limit": 1.0})


def test_sampled_controller_gets_its_period_and_keeps_its_state(plant):
    """The super-twisting law integrates ``z`` with its ``h``: it must be the controller period."""
    st = pb.SlidingModeController.paper(plant, switching="super-twisting")
    imp = pb.Imperfections(controller_rate=500.0)
    res = pb.simulate(plant, st, duration=0.1, dt=DT, imperfections=imp)
    expected = reference_run(plant, st, 1000, DT, imp)
    np.testing.assert_allclose(compiled_rows(res), expected, rtol=0, atol=1e-10)
    # the same loop with the law told h = dt (wrong for a 500 Hz controller) differs
    wrong = reference_run(plant, st, 1000, DT, imp, law_period=DT)
    assert np.max(np.abs(wrong[:, 5] - expected[:, 5])) > 1e-6
