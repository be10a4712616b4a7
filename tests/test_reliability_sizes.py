"""Sizes that cannot be met are refused before anything starts; counters cannot overflow."""

from __future__ import annotations

import time

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis.campaign import MonteCarloSpec, run_montecarlo
from pendubot.analysis.scenario import Scenario
from pendubot.cli.main import main
from pendubot.errors import MAX_STEPS, PendubotError, available_memory
from pendubot.simulation import Imperfections, step_count


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def smc():
    return pb.SlidingModeController.paper()


@pytest.mark.parametrize("duration, dt", [(1e308, 1e-3), (1.0, 1e-300), (1e308, 1e-300),
                                          (9223372036854775807, 1.0), (2.0 ** 54, 1.0)])
def test_step_counts_beyond_2_53_are_refused_with_the_count(duration, dt):
    with pytest.raises(PendubotError, match=r"would need .* steps, more than"):
        step_count(duration, dt)


def test_the_largest_step_count_is_accepted_exactly():
    assert step_count(float(MAX_STEPS), 1.0) == MAX_STEPS


@pytest.mark.parametrize("delay", [1e15, 1e20, 1e300, 1e308])
def test_an_overflowing_input_delay_is_refused_not_run_without_delay(smc, delay):
    with pytest.raises(PendubotError, match="input_delay"):
        pb.simulate(pb.Pendubot(), smc, duration=0.01, dt=1e-4,
                    imperfections=Imperfections(input_delay=delay))


def test_a_delay_longer_than_the_run_names_the_delay_not_the_recording(smc, capsys, tmp_path):
    code, _, err = run_cli(capsys, "simulate", "--controller", "smc", "--duration", "0.01",
                           "--dt", "1e-4", "--input-delay", "1e6", "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1
    assert "input_delay" in err and "longer than the run" in err and "record" not in err


@pytest.mark.parametrize("flags, match", [
    (["--controller-rate", "1000", "--measurement-delay", "0.0015"],
     "not a whole number of controller periods"),
    (["--measurement-delay", "1e6"], "longer than the run"),
    (["--measurement-delay", "-0.01"], "measurement_delay"),
])
def test_a_bad_measurement_delay_is_one_line_and_exit_2(capsys, tmp_path, flags, match):
    code, _, err = run_cli(capsys, "simulate", "--controller", "smc", "--duration", "0.01",
                           "--dt", "1e-4", *flags, "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1
    assert "measurement_delay" in err and match in err
    assert not (tmp_path / "o").exists()


def test_a_delay_within_the_run_is_exact(smc):
    plant = pb.Pendubot()
    res = pb.simulate(plant, smc, duration=0.02, dt=1e-3,
                      imperfections=Imperfections(input_delay=0.005))
    assert np.all(res.tau[:5] == 0.0) and res.tau[5] == res.u[0]


def test_record_every_beyond_any_counter_gives_the_first_row_only(smc):
    plant = pb.Pendubot()
    big = pb.simulate(plant, smc, duration=0.01, dt=1e-3, record_every=10 ** 30)
    ref = pb.simulate(plant, smc, duration=0.01, dt=1e-3, record_every=11)
    assert big.t.tolist() == ref.t.tolist() == [0.0]
    assert big.metrics() == ref.metrics()


def test_a_trajectory_beyond_the_memory_is_refused_before_it_starts(capsys, tmp_path):
    rows = int(0.5 * available_memory() / (8 * 12)) + 1  # more than the 40 % allowed
    t0 = time.monotonic()
    code, _, err = run_cli(capsys, "simulate", "--controller", "smc", "--dt", "1e-4",
                           "--duration", f"{rows * 1e-4:.4f}", "--out", tmp_path / "o")
    assert time.monotonic() - t0 < 5
    assert code == 2 and err.count("\n") == 1 and "would need" in err and "GB" in err
    assert "--record-every" in err
    assert list(tmp_path.iterdir()) == []


def test_the_issue_s_19_gb_run_is_refused(capsys, tmp_path):
    code, _, err = run_cli(capsys, "simulate", "--controller", "ts", "--duration", "20000",
                           "--dt", "1e-4", "--record-every", "1", "--out", tmp_path / "o")
    if 8 * 2e8 * 20 <= 0.4 * available_memory():  # pragma: no cover - a machine > 80 GB
        pytest.skip("this machine has the memory for it")
    assert code == 2 and "would need" in err and list(tmp_path.iterdir()) == []


def test_a_batch_of_10_12_runs_is_refused_at_once(smc):
    t0 = time.monotonic()
    with pytest.raises(PendubotError, match=r"batch of 1000000000000 runs would need"):
        pb.simulate_batch(pb.Pendubot(), smc, duration=0.01, dt=1e-3, runs=10 ** 12)
    assert time.monotonic() - t0 < 2


def test_a_campaign_of_10_9_runs_is_refused_at_once_and_writes_nothing(capsys, tmp_path):
    t0 = time.monotonic()
    code, _, err = run_cli(capsys, "montecarlo", "--controller", "smc", "--runs", "1000000000",
                           "--duration", "0.01", "--dt", "1e-3", "--no-progress",
                           "--out", tmp_path / "mc")
    assert time.monotonic() - t0 < 5
    assert code == 2 and err.count("\n") == 1 and "runs" in err
    assert list(tmp_path.iterdir()) == []


def test_a_campaign_whose_design_fails_writes_nothing_and_can_be_rerun(tmp_path):
    # D12 = m2 lc2^2 + I2 + m2 l1 lc2 cos q2 changes sign: law (6) cannot be designed
    singular = pb.PendubotParams(l1=1.0, lc1=0.5, lc2=0.1, I2=1e-4)
    bad = MonteCarloSpec(controller="smc", runs=3, chunk_size=2, nominal=singular,
                         scenario=Scenario(duration=0.01, dt=1e-3))
    with pytest.raises(PendubotError, match="D12"):
        run_montecarlo(bad, tmp_path / "mc", progress=False)
    assert list(tmp_path.iterdir()) == []
    good = MonteCarloSpec(controller="smc", runs=3, chunk_size=2,
                          scenario=Scenario(duration=0.01, dt=1e-3))
    run_montecarlo(good, tmp_path / "mc", progress=False)
    assert (tmp_path / "mc" / "runs.csv").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["mc"]


def test_an_ill_conditioned_exact_design_gives_up_quickly_saying_why():
    plant = pb.Pendubot(pb.PendubotParams(m2=1e-8))
    t0 = time.monotonic()
    with pytest.raises(PendubotError, match="nearly uncontrollable"):
        pb.ExactRegulator.paper(plant)
    assert time.monotonic() - t0 < 30


def test_the_design_time_bound_is_reported(monkeypatch, tmp_path):
    from pendubot import _memo
    from pendubot.control import periodic_lqr

    monkeypatch.setattr(_memo, "design_dir", lambda: tmp_path)  # solved, not loaded
    monkeypatch.setattr(periodic_lqr, "MAX_RHS_EVALS", 10)
    with pytest.raises(PendubotError, match=r"gave up after .* 10 evaluations"):
        pb.ExactRegulator.paper()


@pytest.mark.parametrize("lag", ["1e308", "1e10"])
def test_an_actuator_lag_beyond_precision_is_refused(capsys, tmp_path, lag):
    code, _, err = run_cli(capsys, "simulate", "--controller", "smc", "--duration", "0.01",
                           "--dt", "1e-4", "--actuator-lag", lag, "--out", tmp_path / "o")
    assert code == 2 and "actuator_lag" in err and err.count("\n") == 1
