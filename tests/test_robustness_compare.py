"""Robustness benchmark, scenario files, controller comparison and their CLI commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pendubot import PendubotError, PendubotParams
from pendubot.analysis.robustness import (CATEGORIES, DELAY, FRICTION, MODEL_FACTORS,
                                          MODEL_PARAMETERS,
                                          run_robustness, robustness_runs)
from pendubot.analysis.scenario import Scenario, SuccessCriteria
from pendubot.cli.main import main

SHORT = Scenario(duration=0.4, dt=1e-3)


def ok_metrics(**kw):
    m = dict(status="ok", q1_min=0.5, q1_max=2.6, max_abs_tau=8.0,
             mean_abs_error_second_half=0.07)
    m.update(kw)
    return m


@pytest.mark.parametrize("change, reason", [
    ({}, None),
    ({"status": "diverged"}, "diverged"),
    ({"q1_min": -1.0}, "q1 out of band"),
    ({"q1_max": 4.0}, "q1 out of band"),
    ({"max_abs_tau": 10.5}, "torque over limit"),
    ({"mean_abs_error_second_half": 0.2}, "error over threshold"),
    ({"mean_abs_error_second_half": float("nan")}, "error over threshold"),
])
def test_success_criteria_apply_each_stated_rule(change, reason):
    c = SuccessCriteria()
    assert c.failure(ok_metrics(**change)) == reason
    assert c.success(ok_metrics(**change)) == (reason is None)


def test_default_criteria_accept_the_paper_ts_run_with_room(plant, ts_paper):
    """The defaults of SuccessCriteria (their docstring): above the nominal TS peak torque and
    error, so that the paper scenario with the paper's TS design is a success."""
    import pendubot as pb

    m = pb.simulate(plant, ts_paper, record_every=1000).metrics()
    c = SuccessCriteria()
    assert c.success(m)
    assert m["max_abs_tau"] < c.max_torque
    assert m["mean_abs_error_second_half"] < c.max_error


def test_benchmark_runs_cover_every_category_and_vary_one_thing():
    nom = PendubotParams()
    runs = robustness_runs(Scenario(), nom, seed=1)
    cats = [r.category for r in runs]
    assert set(cats) == set(CATEGORIES)
    model = [r for r in runs if r.category == "model"]
    # every parameter x factor except those that are not a physical arm (l1 x 0.75 < lc1)
    assert len(model) == len(MODEL_PARAMETERS) * len(MODEL_FACTORS) - 1
    for r in model:
        changed = [f for f in MODEL_PARAMETERS if getattr(r.plant, f) != getattr(nom, f)]
        assert changed == [r.parameter]
        assert getattr(r.plant, r.parameter) == pytest.approx(getattr(nom, r.parameter) * r.level)
        assert r.imperfections == {}
    for r in runs:
        if r.category in ("velocity_noise", "torque_noise", "actuator_lag", "delay"):
            assert r.plant == nom and len(r.imperfections) == 1
    delays = [r.level for r in runs if r.category == "delay"]
    assert np.allclose(delays, DELAY)
    pert = [r for r in runs if r.category == "perturbation"]
    assert all(len(r.disturbance.pulses) == 4 for r in pert)
    fric = [r for r in runs if r.category == "friction"]
    assert len(fric) == 4 * len(FRICTION)  # viscous and Coulomb, each joint alone
    for r in fric:
        kind, joint = r.parameter[:-1], int(r.parameter[-1])
        assert r.plant == nom and list(r.imperfections) == [f"{kind}_friction"]
        expected = (r.level, 0.0) if joint == 1 else (0.0, r.level)
        assert tuple(r.imperfections[f"{kind}_friction"]) == expected
    assert sorted({r.parameter for r in fric}) == ["coulomb1", "coulomb2", "viscous1",
                                                   "viscous2"]
    assert robustness_runs(Scenario(), nom, seed=1)[-1] == runs[-1]  # deterministic in seed


def test_scores_are_fractions_of_successful_runs():
    res = run_robustness("ts", scenario=SHORT, categories=("actuator_lag", "delay"))
    for cat in ("actuator_lag", "delay"):
        ok = [s for s, r in zip(res.success, res.runs) if r.category == cat]
        assert res.scores[cat] == pytest.approx(np.mean(ok))
    assert res.scores["overall"] == pytest.approx((res.scores["actuator_lag"]
                                                   + res.scores["delay"]) / 2)
    # the longest delay (0.1 s, two thirds of the TS rule's dominant time scale) must fail
    last = [s for s, r in zip(res.success, res.runs) if r.category == "delay"][-1]
    assert not last
    assert sum(res.failure_counts().values()) == int((~res.success).sum())


def test_unknown_category_refused():
    with pytest.raises(PendubotError, match="unknown robustness categories"):
        robustness_runs(Scenario(), PendubotParams(), categories=("wind",))


def test_scenario_file_and_flags(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('duration = 0.5\ndt = 1e-3\ndisturbance = "paper"\n'
                 '[imperfections]\ntorque_limit = 3.0\ncontroller_rate = 500.0\n')
    s = Scenario.from_toml(f)
    assert s.duration == 0.5 and s.disturbance == "paper"
    assert s.imperfections == {"torque_limit": 3.0, "controller_rate": 500.0}
    kw = s.simulate_kwargs()
    assert kw["imperfections"].torque_limit == 3.0
    f.write_text('duration = 0.5\nwind = 3\n')
    with pytest.raises(PendubotError, match="unknown scenario key"):
        Scenario.from_toml(f)
    f.write_text('duration = 0.5\ndt = 1e-3\n[imperfections]\ncontroller_rate = 3000.0\n')
    with pytest.raises(PendubotError, match="controller_rate"):
        Scenario.from_toml(f)


def test_cli_simulate_applies_scenario_file_and_imperfection_flags(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('duration = 0.2\ndt = 1e-4\n[imperfections]\ntorque_limit = 3.0\n')
    out = tmp_path / "o"
    assert main(["simulate", "--controller", "ts", "--scenario", str(f), "--torque-limit", "2.5",
                 "--duration", "0.1", "--out", str(out)]) == 0
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["config"]["duration"] == 0.1  # the flag overrides the file
    assert rec["metrics"]["max_abs_tau"] <= 2.5 + 1e-12
    tab = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.max(np.abs(tab[:, 6])) <= 2.5 + 1e-12 < np.max(np.abs(tab[:, 5]))


def test_cli_plant_params_sets_the_plant_alone(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("m2 = 0.5\n")
    out = tmp_path / "o"
    assert main(["simulate", "--controller", "ts", "--plant-params", str(f), "--duration", "0.1",
                 "--dt", "1e-4", "--out", str(out)]) == 0
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["config"]["plant_params"]["m2"] == 0.5
    assert rec["config"]["design_params"]["m2"] == PendubotParams().m2


def test_cli_robustness_writes_table_and_figure(tmp_path, capsys):
    out = tmp_path / "rb"
    assert main(["robustness", "--controller", "ts", "--duration", "0.4", "--dt", "1e-3",
                 "--out", str(out)]) == 0
    for name in ("robustness.csv", "robustness.json", "robustness.md", "robustness_ts.png"):
        assert (out / name).stat().st_size > 0
    scores = json.loads((out / "robustness.json").read_text())["scores"]["ts"]
    assert set(scores) == set(CATEGORIES) | {"overall"}
    lines = (out / "robustness.csv").read_text().splitlines()
    assert len(lines) - 1 == len(robustness_runs(SHORT, PendubotParams()))
    assert "np.float64" not in lines[1]


def test_cli_analyze_reports_the_rhp_zero(tmp_path, capsys):
    assert main(["analyze", "--duration", "1", "--dt", "1e-4", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "right-half-plane" in text and "+4.70" in text
    assert (tmp_path / "internal_dynamics.png").stat().st_size > 0


def test_cli_compare_runs_every_controller(tmp_path, capsys):
    from pendubot.control import CONTROLLERS

    assert main(["compare", "--controllers", "ts,smc", "--duration", "0.3", "--dt", "1e-4",
                 "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "compare.json").read_text())["rows"]
    assert {(r["scenario"], r["controller"]) for r in rows} == {
        (s, c) for s in ("nominal", "disturbed", "mismatch", "torque_limit") for c in ("ts", "smc")}
    lim = [r for r in rows if r["scenario"] == "torque_limit"]
    assert all(r["max_abs_tau"] <= 5.0 + 1e-12 for r in lim)
    assert main(["compare", "--controllers", "ts,nope", "--out", str(tmp_path / "x")]) == 2
    assert "nope" in capsys.readouterr().err
    assert len(CONTROLLERS) >= 2


def test_realistic_protocol_has_their_levels_plus_friction_at_1_khz():
    from pendubot.analysis import robustness_swingup as dp
    from pendubot.analysis.robustness import (REALISTIC_CATEGORIES, REALISTIC_RATE,
                                              realistic_runs)

    nom = PendubotParams()
    runs = realistic_runs(Scenario(), nom, seed=3)
    by = {c: [r for r in runs if r.category == c] for c in REALISTIC_CATEGORIES}
    assert set(r.category for r in runs) == set(REALISTIC_CATEGORIES)
    assert len(by["model"]) == len(MODEL_PARAMETERS) * 21 - sum(  # not a physical arm: left out
        1 for f in dp.MODEL_FACTORS if nom.l1 * f < nom.lc1)
    for cat in ("velocity_noise", "torque_noise"):
        assert len(by[cat]) == 21 * dp.SEEDS_PER_LEVEL
        assert max(r.level for r in by[cat]) == (0.5 if cat == "velocity_noise" else 1.1)
    assert [r.level for r in by["responsiveness"]] == list(dp.RESPONSIVENESS)
    assert max(r.level for r in by["delay"]) == pytest.approx(0.04)
    # theirs: a delay of the measurement, here in whole controller periods
    assert [r.imperfections["measurement_delay"] for r in by["delay"]] == pytest.approx(
        list(dp.DELAY))
    assert not any("input_delay" in r.imperfections for r in by["delay"])
    coarse = realistic_runs(Scenario(imperfections={"controller_rate": 250.0}), nom,
                            categories=("delay",))
    periods = [r.imperfections["measurement_delay"] / 4e-3 for r in coarse]
    assert np.allclose(periods, np.round(periods), atol=1e-9) and max(periods) == 10
    assert len(by["perturbation"]) == dp.PERTURBATION_RUNS
    assert len(by["friction"]) == 4 * len(FRICTION)
    assert all(r.imperfections["controller_rate"] == REALISTIC_RATE for r in runs)
    slow = realistic_runs(Scenario(imperfections={"controller_rate": 500.0}), nom,
                          categories=("delay",))
    assert all(r.imperfections["controller_rate"] == 500.0 for r in slow)
    assert realistic_runs(Scenario(), nom, seed=3)[-30].disturbance == runs[-30].disturbance


def test_realistic_protocol_tightens_the_error_bound():
    """The soft-started TS run without delay (the nominal loop at 1 kHz) tracks to
    about 0.069 rad in the second half: over the realistic bound (0.05 rad), under the
    adapted protocol's 0.15."""
    res = run_robustness("ts", protocol="realistic", categories=("delay",),
                         options={"soft_start": True})
    assert set(res.scores) == {"delay", "overall"} and res.controller == "ts-soft"
    k1 = [i for i, r in enumerate(res.runs) if r.level == 0.0]
    assert len(k1) == 1
    m, why = res.metrics[k1[0]], res.failures[k1[0]]
    assert 0.05 < m["mean_abs_error_second_half"] < 0.15 and why == "error over threshold"
    loose = run_robustness("ts", protocol="realistic", categories=("delay",),
                           options={"soft_start": True}, criteria=SuccessCriteria())
    assert loose.success[k1[0]]
    with pytest.raises(PendubotError, match="protocol"):
        run_robustness("ts", scenario=SHORT, protocol="harsh")


def test_controller_options_reach_the_design_and_are_recorded(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["simulate", "--controller", "exact", "--controller-option", "R=1000",
                 "--controller-option", "Q=[1, 1, 1, 1]", "--duration", "0.1",
                 "--out", str(out)]) == 0
    rec = json.loads((out / "metrics.json").read_text())["controller"]
    assert rec["options"] == {"R": 1000, "Q": [1, 1, 1, 1]}
    assert rec["settings"]["lqr_R"] == 1000.0 and rec["settings"]["lqr_Q"][0][0] == 1.0
    rb = tmp_path / "rb"
    assert main(["robustness", "--controller", "ts", "--controller-option", "R=10",
                 "--duration", "0.4", "--dt", "1e-3", "--out", str(rb)]) == 0
    assert json.loads((rb / "robustness.json").read_text())["options"] == {"R": 10}


@pytest.mark.parametrize("argv, match", [
    (["simulate", "--controller", "exact", "--controller-option", "R"], "KEY=VALUE"),
    (["simulate", "--controller", "exact", "--controller-option", "=3"], "KEY=VALUE"),
    (["simulate", "--controller", "exact", "--controller-option", "Rx=3"], "no option.*Rx"),
    (["simulate", "--controller", "exact", "--controller-option", "R=1",
      "--controller-option", "R=2"], "R is given twice"),
    (["simulate", "--controller", "exact", "--soft-start", "--controller-option",
      "soft_start=true"], "soft_start is also set by --soft-start"),
    (["robustness", "--controller", "ts", "--soft-start", "--controller-option",
      "soft_start=false"], "soft_start is also set by --soft-start"),
    (["robustness", "--controller", "all", "--controller-option", "R=3"], "not all"),
    (["robustness", "--controller", "exact", "--controller-option", "Rx=3"], "no option.*Rx"),
    (["robustness", "--controller", "swingup", "--task", "swingup", "--controller-option",
      "u_max=3"], "go with --task tracking"),
    (["montecarlo", "--controller", "swingup", "--runs", "2", "--swingup", "energy",
      "--controller-option", "swingup=trajopt"], "also set by --swingup"),
])
def test_bad_controller_options_are_one_line_and_exit_2(tmp_path, capsys, argv, match):
    import re

    code = main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert not (tmp_path / "o").exists()
