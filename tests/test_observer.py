"""The velocity observers of ``Imperfections.velocity_observer``: the steady-state extended
Kalman observer against the true velocity and the filtered differentiator, its gain against
an independent Riccati solution, its state carried across pieces, its model, and its bad
settings; the "lowpass" filter of the measured velocity against its recursion and its noise
factor."""

from __future__ import annotations

import dataclasses
import json
import math

import numba
import numpy as np
import pytest
import scipy.linalg

import pendubot as pb
from batch_checks import assert_packs_equal_one_by_one
from pendubot.cli.main import main
from pendubot.simulation.imperfections import (DEFAULT_PROCESS_COVARIANCE, IMP_OBS_GAIN,
                                               IMP_OBS_P, IMP_OBSERVER, kalman_gain)

RATE = 1000.0  # Hz: the controller of a real Pendubot
M = 20  # controller period in steps of the default dt = 5e-5 s
UPRIGHT = (math.pi / 2, 0.0, 0.0, 0.0)


def kalman(**kw) -> pb.Imperfections:
    return pb.Imperfections(controller_rate=RATE, velocity_observer="kalman", **kw)


def velocity_error(res: pb.Result, skip: float = 0.5) -> np.ndarray:
    """RMS of the measured minus the true velocity at the controller samples after ``skip``
    seconds, per joint (``x_meas`` of row k is the measurement of the last sample, taken on
    ``x`` of the sample's own row)."""
    rows = slice(int(round(skip / res.dt)), None, M)
    e = res.x_meas[rows, 2:] - res.x[rows, 2:]
    return np.sqrt(np.mean(e ** 2, axis=0))


# -- estimation ----------------------------------------------------------------------------------
def test_kalman_velocity_converges_to_the_true_velocity_with_exact_angles(plant, ts):
    # exact angles, no noise: the measurement covariance must be given (nothing sets it)
    x0 = (math.pi / 2 + 0.05, -0.05, 0.5, -0.8)
    res = pb.simulate(plant, ts, duration=2.0, x0=x0,
                      imperfections=kalman(observer_measurement_covariance=1e-12))
    assert res.ok
    assert np.array_equal(res.x_meas[::M, :2], res.x[::M, :2])  # the controller's angles: y
    err = np.abs(res.x_meas[::M, 2:] - res.x[::M, 2:])
    np.testing.assert_array_equal(err[0], [0.5, 0.8])  # the estimate starts from 0
    # measured: max error 0.014, 0.022 rad/s after 0.1 s; 1.3e-3 rad/s after 1 s (the
    # prediction's 1 ms Euler step against the plant's 50 us ones)
    assert np.all(err[100:].max(axis=0) < 0.05)
    assert np.all(err[1000:].max(axis=0) < 3e-3)
    assert np.all(err[1000:].max(axis=0) < 5e-3 * err[0])


def test_kalman_beats_the_filtered_differentiator_on_quantized_noisy_angles(plant, ts):
    base = dict(controller_rate=RATE, encoder_counts=4096, angle_noise=2e-4, seed=3)
    obs = pb.simulate(plant, ts, duration=5.0,
                      imperfections=pb.Imperfections(velocity_observer="kalman", **base))
    rms_k = velocity_error(obs)
    assert obs.ok
    # measured (RMS after 0.5 s, joints 1, 2, rad/s): kalman 0.0159, 0.0156; differentiator
    # 10 Hz 0.0982, 0.1434; 50 Hz 0.2156, 0.2413; 200 Hz 0.5785, 0.5141
    for fc in (10.0, 50.0, 200.0):
        diff = pb.simulate(plant, ts, duration=5.0, imperfections=pb.Imperfections(
            velocity_cutoff=fc, **base))
        rms_d = velocity_error(diff)
        assert np.all(rms_k < 0.5 * rms_d), (fc, rms_k, rms_d)
    assert np.all(rms_k < 0.03)


def test_ts_paper_run_at_1khz_with_4096_count_encoders_and_the_observer_tracks(plant):
    ts = pb.TSFuzzyRegulator.paper()
    ideal = pb.simulate(plant, ts)
    obs = pb.simulate(plant, ts, imperfections=kalman(encoder_counts=4096))
    e_ideal = ideal.metrics()["mean_abs_error"]
    e_obs = obs.metrics()["mean_abs_error"]
    # measured: mean |q2 - y_ref| 0.074535 rad ideal, 0.074575 rad with the observer (20 s)
    assert obs.ok and e_obs <= 2.0 * e_ideal, (e_obs, e_ideal)
    assert obs.config["observer"]["model"] == "design"


# -- the state carried -----------------------------------------------------------------------------
EVERYTHING = dict(encoder_counts=(4096, 2048), angle_noise=(2e-4, 1e-4), velocity_noise=0.01,
                  torque_noise=0.02, torque_limit=4.0, input_delay=2e-3, actuator_lag=3e-3,
                  torque_responsiveness=0.8, viscous_friction=0.005, seed=9)


def test_a_run_in_pieces_equals_one_run_bit_for_bit_with_the_observer(plant, ts):
    imp = kalman(**EVERYTHING)
    one = pb.simulate(plant, ts, duration=0.5, imperfections=imp)
    sim = pb.Simulator(plant, ts, imperfections=imp, horizon=0.5)
    sim.step(1)
    sim.step(7)
    for _ in range(25):
        sim.step(1)
    sim.step(3001)
    sim.run(0.2)
    sim.step(10000 - sim.steps)
    got = sim.result()
    assert np.array_equal(got.table(), one.table())
    assert np.array_equal(got.x_meas, one.x_meas)
    assert got.metrics() == one.metrics()
    assert not np.array_equal(one.x_meas[:, 2:], one.x[:, 2:])


def test_compiled_pieces_and_a_batch_give_the_bits_of_one_run(plant, ts, seven_step_pieces):
    import pendubot.simulation.simulator as simulator_mod

    imp = kalman(**EVERYTHING)
    one = pb.simulate(plant, ts, duration=0.05, imperfections=imp)
    pieces = seven_step_pieces(simulator_mod)
    sev = pb.simulate(plant, ts, duration=0.05, imperfections=imp)
    assert len(pieces) > 100  # the loop really went in pieces of 7 steps
    assert np.array_equal(sev.table(), one.table()) and np.array_equal(sev.x_meas, one.x_meas)
    real = pb.Pendubot(plant.params.scaled({"m2": 1.1}))
    imps = [dataclasses.replace(imp, seed=s) for s in (9, 10)]
    b = pb.simulate_batch([plant, real], ts, duration=0.05, imperfections=imps,
                          record_every=1)
    assert not b.lockstep
    for i, p in enumerate((plant, real)):
        single = pb.simulate(p, ts, duration=0.05, imperfections=imps[i])
        assert np.array_equal(b.result(i).table(), single.table())
        assert np.array_equal(b.result(i).x_meas, single.x_meas)


@numba.njit
def _damping_law(t, x):
    return -0.3 * x[2] - 0.1 * x[3]


def test_a_python_controller_gets_the_observer_as_a_numba_law_does(plant):
    # the Python controller runs through the loop's external path (it returns at each
    # sample for the command): the observer's state and torque sum carry over it
    imp = kalman(encoder_counts=4096, torque_limit=0.5, input_delay=1e-3)
    seen = []

    def python_law(t, x):
        seen.append(x.copy())
        return -0.3 * x[2] - 0.1 * x[3]

    x0 = (math.pi / 2 + 0.02, 0.0, 0.3, 0.0)
    py = pb.simulate(plant, python_law, duration=0.05, imperfections=imp, x0=x0)
    nb = pb.simulate(plant, _damping_law, duration=0.05, imperfections=imp, x0=x0)
    assert py.config["observer"]["model"] == "plant"  # no design model: the plant simulated
    assert np.array_equal(py.table(), nb.table()) and np.array_equal(py.x_meas, nb.x_meas)
    assert seen[0][2] == 0.0 and seen[-1][2] != 0.0  # the observer's velocity, from 0


def test_kalman_runs_in_lockstep_packs_equal_their_single_runs(plant, ts):
    imps = [kalman(encoder_counts=4096, angle_noise=1e-3, seed=i) for i in range(3)]
    assert_packs_equal_one_by_one(plant, ts, duration=0.05, dt=5e-5, imperfections=imps)
    assert imps[0].as_array(5e-5, 1000, plant.params)[IMP_OBSERVER] == 1


# -- the "lowpass" filter of the measured velocity -------------------------------------------------
def lowpass(cutoff: float, **kw) -> pb.Imperfections:
    return pb.Imperfections(controller_rate=RATE, velocity_observer="lowpass",
                            velocity_cutoff=cutoff, **kw)


def test_lowpass_filters_the_noisy_measured_velocity_by_its_recursion(plant):
    # open loop: the motion does not depend on the measurement, so the unfiltered run gives
    # the very measurement (same seed, same deviates) that the filter receives
    free = pb.OpenLoop(0.0)
    kw = dict(duration=0.5, x0=(math.pi / 2 + 0.3, -0.2, 0.0, 0.0))
    noise = dict(velocity_noise=(0.05, 0.2), angle_noise=1e-3, seed=4)
    raw = pb.simulate(plant, free, imperfections=pb.Imperfections(controller_rate=RATE,
                                                                  **noise), **kw)
    fc = 30.0
    filt = pb.simulate(plant, free, imperfections=lowpass(fc, **noise), **kw)
    np.testing.assert_array_equal(filt.x, raw.x)
    v = raw.x_meas[::M, 2:]
    assert not np.array_equal(v, raw.x[::M, 2:])  # the noise is on
    a = math.exp(-2.0 * math.pi * fc / RATE)
    expected = np.empty_like(v)
    expected[0] = v[0]  # the filter starts at the first measurement
    for j in range(1, len(v)):
        expected[j] = v[j] + a * (expected[j - 1] - v[j])
    np.testing.assert_allclose(filt.x_meas[::M, 2:], expected, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(filt.x_meas[:, :2], raw.x_meas[:, :2])  # angles unfiltered


def test_lowpass_divides_white_velocity_noise_by_its_theoretical_factor(plant):
    # at rest hanging, the true velocity stays 0: what the controller gets is filtered noise
    sigma, fc = 0.4, 20.0
    res = pb.simulate(plant, pb.OpenLoop(0.0), duration=20.0, x0="hanging",
                      imperfections=lowpass(fc, velocity_noise=sigma, seed=7))
    assert np.max(np.abs(res.x[:, 2:])) < 1e-12
    a = math.exp(-2.0 * math.pi * fc / RATE)
    expected = sigma * math.sqrt((1.0 - a) / (1.0 + a))  # stationary AR(1) of white input
    got = np.std(res.x_meas[int(0.5 / res.dt)::M, 2:], axis=0)
    # 19,500 correlated samples (time constant about 8 samples): a few per cent
    np.testing.assert_allclose(got, expected, rtol=0.06)
    assert expected < 0.3 * sigma


def test_lowpass_runs_in_lockstep_packs_equal_their_single_runs(plant, ts):
    imps = [lowpass(40.0, velocity_noise=0.1, encoder_counts=4096, seed=i) for i in range(3)]
    assert_packs_equal_one_by_one(plant, ts, duration=0.05, imperfections=imps)
    assert imps[0].as_array(5e-5, 1000, plant.params)[IMP_OBSERVER] == 2


# -- the gain and the model ------------------------------------------------------------------------
def independent_gain(params: pb.PendubotParams, h: float, W, V) -> np.ndarray:
    """The filter gain P C^T (C P C^T + V)^-1 of the ZOH discretisation at ``h`` of the
    upright linearisation, P from scipy's DARE (not python-control)."""
    A, B = pb.Pendubot(params).linearize(UPRIGHT)
    G = np.vstack([np.zeros((2, 2)), np.eye(2)])
    # [B_d G_d] = int_0^h expm(A s) ds [B G], by quadrature of expm (independent of the
    # block-exponential form the package uses)
    s = np.linspace(0.0, h, 401)
    vals = np.array([scipy.linalg.expm(A * si) for si in s])
    integral = scipy.integrate.simpson(vals, x=s, axis=0)
    Ad, Gd = scipy.linalg.expm(A * h), integral @ G
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    Q = Gd @ np.diag(W) @ Gd.T
    P = scipy.linalg.solve_discrete_are(Ad.T, C.T, Q, np.diag(V))
    # P is the steady-state prior covariance: the Riccati recursion keeps it
    K = P @ C.T @ np.linalg.inv(C @ P @ C.T + np.diag(V))
    P_next = Ad @ (P - K @ C @ P) @ Ad.T + Q
    np.testing.assert_allclose(P_next, P, rtol=1e-9, atol=1e-12 * np.abs(P).max())
    return K


@pytest.mark.parametrize("rate, kw", [
    (1000.0, dict(encoder_counts=4096)),
    (250.0, dict(encoder_counts=(2000, 8192), angle_noise=1e-3,
                 observer_process_covariance=(30.0, 400.0))),
    (None, dict(angle_noise=2e-4, observer_measurement_covariance=(1e-7, 3e-7))),
])
def test_the_gain_is_the_steady_state_kalman_gain_of_the_discretised_linearisation(
        plant, ts, rate, kw):
    imp = pb.Imperfections(controller_rate=rate, velocity_observer="kalman", **kw)
    dt = 5e-5
    h = dt if rate is None else 1.0 / rate
    res = pb.simulate(plant, ts, duration=0.02, dt=dt, imperfections=imp)
    got = np.array(res.config["observer"]["gain"])
    W = imp.process_covariance()
    V = imp.measurement_covariance()
    if "observer_measurement_covariance" not in kw:  # Delta^2 / 12 + sigma^2
        d = [2 * math.pi / c for c in imp.encoder_counts]
        np.testing.assert_allclose(V, [d[j] ** 2 / 12 + imp.angle_noise[j] ** 2
                                       for j in range(2)], rtol=1e-15)
    if "observer_process_covariance" not in kw:
        assert W == (DEFAULT_PROCESS_COVARIANCE,) * 2
    expected = independent_gain(ts.params, h, W, V)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(got, kalman_gain(ts.params, h, W, V))
    arr = imp.as_array(dt, 400, ts.params)
    np.testing.assert_array_equal(arr[IMP_OBS_GAIN:IMP_OBS_GAIN + 8], got.ravel())
    # the filter is stable: the error dynamics (I - L C) A_d of the prior have |eig| < 1
    A, B = pb.Pendubot(ts.params).linearize(UPRIGHT)
    Ad = scipy.linalg.expm(A * h)
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    assert np.max(np.abs(np.linalg.eigvals((np.eye(4) - got @ C) @ Ad))) < 1.0


def test_the_observer_model_is_the_design_model_not_the_perturbed_plant(plant, ts):
    real = pb.Pendubot(plant.params.scaled({"m2": 1.3, "I1": 0.8}))
    imp = kalman(encoder_counts=4096)
    res = pb.simulate(real, ts, duration=0.01, imperfections=imp)
    obs = res.config["observer"]
    assert obs["model"] == "design" and obs["params"] == ts.params.to_dict()
    assert obs["params"] != real.params.to_dict()
    # given observer_params take precedence
    other = plant.params.scaled({"m1": 1.05})
    res = pb.simulate(real, ts, duration=0.01,
                      imperfections=dataclasses.replace(imp, observer_params=other))
    assert res.config["observer"]["model"] == "observer_params"
    assert res.config["observer"]["params"] == other.to_dict()
    arr = dataclasses.replace(imp, observer_params=other).as_array(5e-5, 200, plant.params)
    np.testing.assert_array_equal(arr[IMP_OBS_P:IMP_OBS_P + 8], other.as_array())


def test_a_batch_refuses_each_runs_own_perturbed_plant_as_the_observer_model(plant):
    law = pb.OpenLoop(0.0)
    imp = kalman(encoder_counts=4096)
    plants = [plant, pb.Pendubot(plant.params.scaled({"m2": 1.2}))]
    with pytest.raises(pb.PendubotError, match="observer_params") as info:
        pb.simulate_batch(plants, law, duration=0.01, imperfections=imp)
    assert "\n" not in str(info.value)
    ok = pb.simulate_batch(plants, law, duration=0.01,
                           imperfections=dataclasses.replace(imp, observer_params=plant.params))
    assert ok.configs[1]["observer"]["model"] == "observer_params"
    same = pb.simulate_batch([plant, plant], law, duration=0.01, imperfections=imp)
    assert same.configs[0]["observer"]["model"] == "plant"


def test_observer_settings_round_trip_through_a_dict(plant):
    imp = kalman(encoder_counts=4096, observer_process_covariance=(50.0, 80.0),
                 observer_measurement_covariance=3e-7,
                 observer_params=plant.params.scaled({"m2": 1.1}))
    d = imp.to_dict()
    assert d["observer_params"]["m2"] == pytest.approx(1.1 * plant.params.m2)
    assert pb.Imperfections.from_dict(json.loads(json.dumps(d))) == imp
    assert pb.Imperfections.from_dict(pb.Imperfections(velocity_cutoff=50.0).to_dict()) == \
        pb.Imperfections(velocity_cutoff=50.0)


def test_the_differentiator_by_name_is_velocity_cutoff_as_before(plant, ts):
    imp = dict(controller_rate=RATE, encoder_counts=4096, angle_noise=1e-4, seed=2)
    old = pb.simulate(plant, ts, duration=0.1,
                      imperfections=pb.Imperfections(velocity_cutoff=50.0, **imp))
    new = pb.simulate(plant, ts, duration=0.1, imperfections=pb.Imperfections(
        velocity_observer="differentiator", velocity_cutoff=50.0, **imp))
    assert np.array_equal(old.table(), new.table()) and np.array_equal(old.x_meas, new.x_meas)


# -- bad settings ----------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, match", [
    (dict(controller_rate=1000.0, velocity_cutoff=600.0), r"velocity_cutoff 600 Hz.*Nyquist"),
    (dict(velocity_observer="kalmann", encoder_counts=4096), "unknown velocity_observer"),
    (dict(velocity_observer=3), "unknown velocity_observer"),
    (dict(velocity_observer="kalman", encoder_counts=4096, observer_process_covariance=-1.0),
     "observer_process_covariance must be > 0"),
    (dict(velocity_observer="kalman", encoder_counts=4096,
          observer_measurement_covariance=(1e-7, -1e-7)),
     "observer_measurement_covariance of joint 2 must be > 0"),
    (dict(velocity_observer="kalman"), "joint 1 has neither.*encoder_counts"),
    (dict(velocity_observer="kalman", encoder_counts=(4096, 0)), "joint 2 has neither"),
    (dict(velocity_observer="kalman", encoder_counts=4096, velocity_cutoff=50.0),
     "velocity_cutoff is the differentiator's"),
    (dict(velocity_observer="differentiator"), "needs velocity_cutoff"),
    (dict(velocity_observer="lowpass", velocity_noise=0.1), "'lowpass' needs velocity_cutoff"),
    (dict(velocity_observer="lowpass", velocity_cutoff=501.0, controller_rate=1000.0),
     r"velocity_cutoff 501 Hz.*Nyquist"),
    (dict(velocity_observer="lowpass", velocity_cutoff=20.0, observer_params={"m1": 1.0}),
     "observer_params is a setting of velocity_observer 'kalman'"),
    (dict(velocity_cutoff=50.0, observer_process_covariance=10.0),
     "observer_process_covariance is a setting of velocity_observer 'kalman'"),
    (dict(velocity_observer="kalman", encoder_counts=4096, observer_params={"m9": 1.0}),
     "observer_params: unknown parameter"),
    (dict(velocity_observer="kalman", encoder_counts=4096, observer_params={"m1": -1.0}),
     "observer_params: parameter m1"),
])
def test_bad_observer_settings_are_one_pendubot_error_naming_the_setting(kwargs, match):
    with pytest.raises(pb.PendubotError, match=match) as info:
        pb.Imperfections(**kwargs)
    assert "\n" not in str(info.value)


def test_a_cutoff_above_the_nyquist_rate_of_every_step_is_refused_at_the_run(plant, ts):
    imp = pb.Imperfections(velocity_cutoff=6000.0)  # no controller_rate: 1 / dt
    with pytest.raises(pb.PendubotError, match=r"velocity_cutoff 6000 Hz.*Nyquist rate 5000 Hz"
                       ) as info:
        pb.simulate(plant, ts, duration=0.01, dt=1e-4, imperfections=imp)
    assert "\n" not in str(info.value)
    # at the Nyquist rate, and plain differencing (inf), still run
    pb.simulate(plant, ts, duration=0.01, dt=1e-4,
                imperfections=pb.Imperfections(velocity_cutoff=5000.0))
    pb.simulate(plant, ts, duration=0.01, dt=1e-4,
                imperfections=pb.Imperfections(velocity_cutoff=math.inf))


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


SIM = ["simulate", "--controller", "ts", "--duration", "0.02", "--dt", "1e-4"]


@pytest.mark.parametrize("flags, match", [
    (["--controller-rate", "1000", "--velocity-cutoff", "501"], "velocity_cutoff 501 Hz"),
    (["--velocity-cutoff", "5001"], "velocity_cutoff 5001 Hz.*1 / dt"),
    (["--velocity-observer", "luenberger"], "--velocity-observer"),
    (["--velocity-observer", "kalman"], "velocity_observer 'kalman'.*joint 1 has neither"),
    (["--velocity-observer", "kalman", "--encoder-counts", "4096",
      "--observer-process-covariance", "-5"], "observer_process_covariance must be > 0"),
    (["--velocity-observer", "kalman", "--encoder-counts", "4096",
      "--observer-measurement-covariance", "1e-7,-1"],
     "observer_measurement_covariance of joint 2"),
    (["--velocity-observer", "kalman", "--encoder-counts", "4096",
      "--observer-process-covariance", "a"], "--observer-process-covariance"),
    (["--observer-process-covariance", "10"], "observer_process_covariance is a setting"),
    (["--velocity-observer", "lowpass"], "velocity_observer 'lowpass' needs velocity_cutoff"),
])
def test_bad_observer_flags_are_one_line_and_exit_2(tmp_path, capsys, flags, match):
    import re

    code, out, err = run_cli(capsys, *SIM, *flags, "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1 and err.startswith("pendubot: error: "), err
    assert re.search(match, err), err
    assert not (tmp_path / "o").exists()


def test_the_cli_runs_the_observer_and_records_it(tmp_path, capsys):
    params = tmp_path / "obs.toml"
    params.write_text("m2 = 0.35\n")
    code, out, err = run_cli(capsys, *SIM, "--controller-rate", "1000", "--encoder-counts",
                             "4096", "--velocity-observer", "kalman",
                             "--observer-process-covariance", "50,60",
                             "--observer-params", params, "--out", tmp_path / "o")
    assert code == 0, err
    record = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert record["scenario"]["imperfections"]["velocity_observer"] == "kalman"
    obs = record["config"]["observer"]
    assert obs["model"] == "observer_params" and obs["params"]["m2"] == 0.35
    assert obs["process_covariance"] == [50.0, 60.0]
    assert np.array(obs["gain"]).shape == (4, 2)


@pytest.mark.parametrize("command", [
    ["simulate", "--controller", "ts"],
    ["montecarlo", "--controller", "ts", "--runs", "4"],
    ["robustness", "--controller", "ts"],
    ["compare"],
])
def test_every_command_with_imperfections_takes_the_observer_flags(command):
    from pendubot.cli.main import build_parser
    from pendubot.cli.options import scenario_from_args

    parser = build_parser()
    argv = [*command, "--out", "x", "--controller-rate", "500", "--encoder-counts", "4096",
            "--velocity-observer", "kalman", "--observer-measurement-covariance", "1e-7",
            "--observer-process-covariance", "20"]
    args = parser.parse_args(argv)
    seed = command[0] not in ("montecarlo", "robustness")
    scen = scenario_from_args(args, seed=seed)
    imp = scen.imperfections_object()
    assert imp.velocity_observer == "kalman"
    assert imp.observer_measurement_covariance == (1e-7, 1e-7)
    assert imp.observer_process_covariance == (20.0, 20.0)
