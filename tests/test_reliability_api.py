"""Every bad API call and command line gives one PendubotError (CLI: one line, exit 2)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pendubot as pb
from pendubot.analysis.campaign import MonteCarloSpec, run_montecarlo
from pendubot.analysis.scenario import Scenario
from pendubot.cli.main import main
from pendubot.control import CONTROLLERS, make_controller
from pendubot.errors import PendubotError
from pendubot.simulation import Disturbance, Imperfections

BUILDERS = {name: spec.build for name, spec in CONTROLLERS.items()}


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("name", list(BUILDERS))
@pytest.mark.parametrize("plant, reference, match", [
    ("abc", None, "plant must be a Pendubot, got str"),
    (pb.PendubotParams(), None, "got PendubotParams; pass Pendubot"),
    (None, "abc", "reference must be an Exosystem, got str"),
    (None, 1.0, "reference must be an Exosystem, got float"),
])
def test_a_design_refuses_a_wrong_plant_or_reference(name, plant, reference, match):
    with pytest.raises(PendubotError, match=match):
        BUILDERS[name](plant, reference)


@pytest.mark.parametrize("name", list(BUILDERS))
def test_an_unknown_design_option_is_a_pendubot_error_listing_the_options(name):
    with pytest.raises(PendubotError, match="zz"):
        BUILDERS[name](None, None, zz=1)
    with pytest.raises(PendubotError, match="no option"):
        make_controller(name, zz=1)


@pytest.mark.parametrize("kw, match", [
    (dict(Q=np.diag([np.nan, 1, 1, 1])), "LQR weight Q must be finite"),
    (dict(Q=(1, 1, "a", 1)), "LQR weight Q"),
    (dict(R=math.nan), "LQR weight R must be finite"),
    (dict(method="place", poles=[-1, -1, -2, -3]), "repeated"),
    (dict(method="place", poles=[-1, -2, math.nan, -4]), "finite"),
    (dict(method="place", poles=["a", -2, -3, -4]), "numbers"),
    (dict(method="place", poles=[-1 + 1j, -1 + 1j, -2, -3]), "repeated|conjugate"),
    (dict(method=["lqr"]), "gain method"),
])
def test_ts_design_options_are_checked(kw, match):
    with pytest.raises(PendubotError, match=match):
        pb.TSFuzzyRegulator.paper(**kw)


def test_string_breakpoints_are_refused():
    with pytest.raises(PendubotError, match="breakpoints"):
        pb.TSFuzzyRegulator.design(breakpoints=["a", "b", "c"])
    with pytest.raises(PendubotError, match="breakpoints"):
        pb.TSFuzzyRegulator.design(breakpoints="abc")


def test_exact_weights_are_read_by_the_same_reader():
    with pytest.raises(PendubotError, match="LQR weight Q must be finite"):
        pb.ExactRegulator.paper(Q=[1, 1, np.inf, 1])
    with pytest.raises(PendubotError, match="LQR weight R must be a number"):
        pb.ExactRegulator.paper(R="1")


#: A sine of amplitude 1e308 built directly (Exosystem.sine refuses it).
HUGE_REFERENCE = pb.Exosystem(S=[[0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]], Q=[0, 1e308, 0],
                              w0=[1, 0, 1])


@pytest.mark.parametrize("call, match", [
    (lambda: pb.PendubotParams(m1=10 ** 400), "parameter m1 must be a finite number"),
    (lambda: pb.PendubotParams(m1=1e300), "parameters too large"),
    (lambda: pb.PendubotParams(I2=1e300), "parameters too large"),
    (lambda: pb.PendubotParams(l1=1e300, lc1=1.0), "parameters too large"),
    (lambda: pb.PendubotParams().scaled({"zz": 2}), "unknown parameter.*zz"),
    (lambda: pb.PendubotParams().scaled({"m1": "2"}), "scale factor of m1"),
    (lambda: pb.PendubotParams().scaled([("m1", 2)]), "mapping"),
    (lambda: pb.PendubotParams.from_array("abc"), "parameter array"),
    (lambda: pb.PendubotParams.from_array([1, 2, 3]), r"shape \(8,\)"),
    (lambda: pb.PendubotParams.from_toml(None), "parameter file must be a path"),
    (lambda: pb.PendubotParams.from_toml(""), "empty path"),
    (lambda: pb.PendubotParams.from_mapping({1: 2}), "unknown parameter"),
    (lambda: Disturbance(pulses=[1, 2]), "pulse 0 must be a TorquePulse"),
    (lambda: Disturbance(pulses=5), "sequence of TorquePulse"),
    (lambda: Imperfections(torque_limit="5"), "torque_limit must be a number"),
    (lambda: Imperfections.from_dict({"torque_limit": {"a": 1}}), "a table"),
    (lambda: Imperfections.from_dict({"zz": 1}), "unknown imperfection"),
    (lambda: pb.SlidingModeController.paper(c="10"), "slope c must be a number"),
    (lambda: pb.SlidingModeController.paper(switching=["sat"]), "switching function"),
    (lambda: pb.SlidingModeRegulator.paper(poles=[-1, "a", -3]), "sliding poles"),
    (lambda: pb.SlidingModeRegulator.paper(steady_state=["orbit"]), "steady state"),
    (lambda: pb.Exosystem.sine(1e308), "amplitude 1e\\+308 rad is beyond"),
    (lambda: pb.Exosystem.sine(-2e6), "beyond"),
    (lambda: pb.TSFuzzyRegulator.paper(reference=HUGE_REFERENCE), "TS fuzzy design is not finite"),
])
def test_bad_api_values_are_one_pendubot_error(call, match):
    with pytest.raises(PendubotError, match=match):
        call()


def test_a_huge_plant_is_refused_before_any_design():
    with pytest.raises(PendubotError, match="parameters too large"):
        pb.TSFuzzyRegulator.paper(pb.Pendubot(pb.PendubotParams(m2=1e300)))


@pytest.mark.parametrize("kw, match", [
    (dict(method=["rk4"]), "unknown method"),
    (dict(method="RK4"), "unknown method"),
    (dict(record_every=1.5), "record_every"),
    (dict(disturbance="paper"), "must be a Disturbance"),
    (dict(imperfections={"torque_limit": 5}), "must be an Imperfections"),
    (dict(x0=[1.5, 0, 2000, 0]), "diverged at t = 0"),
    (dict(duration="1"), "duration must be a number"),
])
def test_simulate_refuses_bad_arguments(kw, match):
    args = dict(duration=0.01, dt=1e-3)
    args.update(kw)
    with pytest.raises(PendubotError, match=match):
        pb.simulate(pb.Pendubot(), pb.SlidingModeController.paper(), **args)


@settings(max_examples=25, deadline=None)
@given(st.dictionaries(st.sampled_from(["torque_limit", "actuator_lag", "input_delay",
                                        "measurement_delay", "controller_rate",
                                        "encoder_counts", "angle_noise", "seed", "zz"]),
                       st.one_of(st.text(max_size=3), st.booleans(),
                                 st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
                                 st.lists(st.text(max_size=2), min_size=1, max_size=2)),
                       min_size=1, max_size=3))
def test_any_non_numeric_imperfection_table_is_one_pendubot_error(table):
    # (None is a valid value of some fields: controller_rate, velocity_cutoff, encoder_counts)
    with pytest.raises(PendubotError):
        Scenario(duration=0.01, dt=1e-3, imperfections=table)


# -- scenario and parameter files --------------------------------------------------------------

@pytest.mark.parametrize("text, match", [
    ("[imperfections]\nzz = 1\n", "unknown imperfection"),
    ("[imperfections]\n[imperfections.torque_limit]\na = 1\n", "a table"),
    ('method = ["rk4"]\n', "unknown method"),
    ('duration = "20"\n', "duration must be a number"),
    ("duration = 9223372036854775807\n", "steps, more than"),
    ("x0 = [1, 2, 3]\n", r"shape \(4,\)"),
    ('x0 = [1, 2, 3, "4"]\n', "x0"),
    ("imperfections = 3\n", "imperfections must be a table"),
])
def test_a_bad_scenario_file_is_one_line(tmp_path, capsys, text, match):
    f = tmp_path / "s.toml"
    f.write_text(text)
    code, _, err = run_cli(capsys, "simulate", "--controller", "smc", "--scenario", f,
                           "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("field", ["m1", "m2", "l1", "lc2", "I1", "I2"])
def test_a_params_file_with_a_huge_value_is_one_line(tmp_path, capsys, field):
    f = tmp_path / "p.toml"
    f.write_text(f"{field} = 1e300\n" + ("lc1 = 0.1\n" if field == "l1" else ""))
    code, _, err = run_cli(capsys, "design", "--controller", "ts", "--params", f)
    assert code == 2 and err.count("\n") == 1 and "parameters too large" in err


# -- the smaller command-line cases ------------------------------------------------------------

SIM = ["simulate", "--duration", "0.01", "--dt", "1e-3"]


@pytest.mark.parametrize("argv, match", [
    (["--controller", "ts", "--amplitude", "1e308"], "amplitude 1e\\+308 rad is beyond"),
    (["--controller", "smc", "--amplitude", "1e308"], "amplitude 1e\\+308 rad is beyond"),
    (["--controller", "smc", "--x0", "1.5,0,0,5000"], "diverged at t = 0"),
    (["--controller", "smc", "--phi", "0.1"], "--phi.*'sign'"),
    (["--controller", "smc", "--switching", "sign", "--phi", "0.1"], "--phi"),
    (["--controller", "smc", "--switching", "super-twisting", "--phi", "0.1"], "--phi"),
    (["--controller", "smc", "--torque-limit", "nan"], "torque-limit"),
    (["--controller", "smc", "--x0", "1+1j,0,0,0"], "--x0"),
])
def test_smaller_cli_cases_are_refused(tmp_path, capsys, argv, match):
    code, _, err = run_cli(capsys, *SIM, *argv, "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert not (tmp_path / "o").exists()


def test_phi_with_sat_switching_still_works(tmp_path, capsys):
    code, _, err = run_cli(capsys, *SIM, "--controller", "smc", "--switching", "sat",
                           "--phi", "0.1", "--out", tmp_path / "o")
    assert code == 0, err


@pytest.mark.parametrize("vary", ["m1,m1", ",", "m1,", "m1,,m2", "zz"])
def test_bad_vary_lists_are_refused(tmp_path, capsys, vary):
    code, _, err = run_cli(capsys, "montecarlo", "--controller", "smc", "--runs", "2",
                           "--vary", vary, "--duration", "0.01", "--dt", "1e-3",
                           "--no-progress", "--out", tmp_path / "mc")
    assert code == 2 and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


def test_spec_refuses_a_name_twice_and_a_string():
    with pytest.raises(PendubotError, match="twice"):
        MonteCarloSpec(varied=("m1", "m1"))
    with pytest.raises(PendubotError, match="sequence"):
        MonteCarloSpec(varied="m1")


def test_a_resume_with_only_the_seed_changed_says_seed_differs(tmp_path, capsys):
    base = ["montecarlo", "--controller", "smc", "--runs", "2", "--chunk-size", "1",
            "--duration", "0.01", "--dt", "1e-3", "--no-progress", "--out", tmp_path / "mc"]
    code, _, err = run_cli(capsys, *base, "--seed", "1")
    assert code == 0, err
    code, _, err = run_cli(capsys, *base, "--seed", "2", "--resume")
    assert code == 2 and "(seed differs)" in err, err


def test_a_rerun_of_a_campaign_needs_resume_or_force(tmp_path):
    spec = MonteCarloSpec(controller="smc", runs=2, chunk_size=1,
                          scenario=Scenario(duration=0.01, dt=1e-3))
    run_montecarlo(spec, tmp_path / "mc", progress=False)
    with pytest.raises(PendubotError, match="already holds a campaign"):
        run_montecarlo(spec, tmp_path / "mc", progress=False)
    other = MonteCarloSpec(controller="smc", runs=1, chunk_size=1, seed=5,
                           scenario=Scenario(duration=0.01, dt=1e-3))
    run_montecarlo(other, tmp_path / "mc", progress=False, force=True)
    rows = np.loadtxt(tmp_path / "mc" / "runs.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape[0] == 1
    assert sorted(p.name for p in (tmp_path / "mc" / "chunks").iterdir()) == ["chunk-000000.csv"]
    assert [p.name for p in tmp_path.iterdir()] == ["mc"]
