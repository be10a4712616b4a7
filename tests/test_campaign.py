"""Monte Carlo campaigns: determinism, chunks, resume, Dask, bad input."""

from __future__ import annotations

import json
import socket
import time

import numpy as np
import pytest

from pendubot import PendubotError, PendubotParams
from pendubot.analysis.campaign import (RUN_COLUMNS, MonteCarloSpec, draw_run, run_chunk,
                                        run_montecarlo, summarize)
from pendubot.analysis.scenario import Scenario, SuccessCriteria
from pendubot.cli.main import main

SHORT = Scenario(duration=0.5, dt=1e-3)
COL = {c: j for j, c in enumerate(RUN_COLUMNS)}


def spec(**kw) -> MonteCarloSpec:
    base = dict(runs=7, chunk_size=3, seed=11, scenario=SHORT)
    base.update(kw)
    return MonteCarloSpec(**base)


def test_draws_depend_on_seed_and_index_only():
    a, b = spec(chunk_size=3), spec(chunk_size=5, runs=100)
    for i in range(7):
        assert draw_run(a, i) == draw_run(b, i)
    assert draw_run(a, 0) != draw_run(a, 1)
    assert draw_run(a, 0) != draw_run(spec(seed=12), 0)


@pytest.mark.parametrize("dist, bound", [("uniform", 1.0), ("normal", 2.0)])
def test_draws_stay_within_the_stated_spread(dist, bound):
    s = spec(spread=0.2, distribution=dist, runs=200)
    nom = PendubotParams()
    factors = np.array([[getattr(draw_run(s, i)[0], f) / getattr(nom, f) for f in s.varied]
                        for i in range(200)])
    assert np.all(np.abs(factors - 1) <= 0.2 * bound + 1e-12)
    assert np.abs(factors - 1).max() > 0.2 * bound * 0.7  # the spread is used, not ignored
    g = np.array([draw_run(s, i)[0].g for i in range(5)])
    assert np.all(g == nom.g)  # not varied by default


@pytest.mark.parametrize("bad", [-0.01, 1.0, 1.5, float("nan")])
def test_spread_out_of_range_is_refused(bad):
    with pytest.raises(PendubotError, match="spread"):
        spec(spread=bad)


def test_zero_runs_refused():
    with pytest.raises(PendubotError, match="runs"):
        spec(runs=0)


def test_chunk_rows_equal_single_runs_and_criteria():
    s = spec()
    rows = run_chunk(s.to_dict(), 2, 5)
    assert rows.shape == (3, len(RUN_COLUMNS))
    assert list(rows[:, COL["run"]]) == [2, 3, 4]
    from pendubot import Pendubot, simulate
    from pendubot.control.registry import make_controller

    design = make_controller("ts", Pendubot(s.nominal), SHORT.reference())
    for r in range(3):
        params, seed = draw_run(s, 2 + r)
        m = simulate(Pendubot(params), design, **SHORT.simulate_kwargs()).metrics()
        assert rows[r, COL["mean_abs_error"]] == m["mean_abs_error"]
        assert rows[r, COL["seed"]] == seed
        assert rows[r, COL["success"]] == SuccessCriteria().success(m)


def test_summary_matches_rows():
    s = spec()
    rows = run_chunk(s.to_dict(), 0, 7)
    summ = summarize(rows, s)
    assert summ["success_rate"] == pytest.approx(rows[:, COL["success"]].mean())
    v = rows[:, COL["max_abs_error"]]
    assert summ["percentiles"]["max_abs_error"]["p50"] == pytest.approx(np.percentile(v, 50))


def test_interrupted_campaign_resumes_to_the_same_rows(tmp_path):
    s = spec()
    run_montecarlo(s, tmp_path / "full", progress=False)
    full = (tmp_path / "full" / "runs.csv").read_bytes()

    def stop_after_first(k):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(s, tmp_path / "cut", progress=False, on_chunk=stop_after_first)
    chunks = sorted((tmp_path / "cut" / "chunks").glob("chunk-*.csv"))
    assert len(chunks) == 1  # at most the chunk in flight is lost
    assert not (tmp_path / "cut" / "runs.csv").exists()
    run_montecarlo(s, tmp_path / "cut", progress=False, resume=True)
    assert (tmp_path / "cut" / "runs.csv").read_bytes() == full
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["runs"] == 7


def test_resume_with_other_settings_is_refused_and_damages_nothing(tmp_path):
    s = spec()
    run_montecarlo(s, tmp_path, progress=False)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    with pytest.raises(PendubotError, match="other settings"):
        run_montecarlo(spec(seed=99), tmp_path, progress=False, resume=True)
    with pytest.raises(PendubotError, match="already holds a campaign"):
        run_montecarlo(s, tmp_path, progress=False)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert before == after


def test_resume_of_nothing_is_refused(tmp_path):
    with pytest.raises(PendubotError, match="nothing to resume"):
        run_montecarlo(spec(), tmp_path, progress=False, resume=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_fails_fast_and_writes_nothing(tmp_path):
    t0 = time.monotonic()
    with pytest.raises(PendubotError, match="cannot reach the Dask scheduler"):
        run_montecarlo(spec(), tmp_path, progress=False,
                       scheduler=f"tcp://127.0.0.1:{_free_port()}", connect_timeout=1.0)
    assert time.monotonic() - t0 < 10
    assert list(tmp_path.iterdir()) == []


def test_two_worker_local_cluster_gives_identical_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    s = spec()
    run_montecarlo(s, tmp_path / "local", progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        run_montecarlo(s, tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address)
    assert ((tmp_path / "dask" / "runs.csv").read_bytes()
            == (tmp_path / "local" / "runs.csv").read_bytes())


def test_cli_montecarlo_end_to_end(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["montecarlo", "--controller", "ts", "--runs", "5", "--spread", "10%", "--seed", "3",
            "--duration", "0.5", "--dt", "1e-3", "--chunk-size", "2", "--no-progress",
            "--out", str(out)]
    assert main(args) == 0
    rows = np.loadtxt(out / "runs.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape == (5, len(RUN_COLUMNS))
    assert (out / "histograms.png").stat().st_size > 0
    assert main(args + ["--resume"]) == 0  # nothing left to run: same rows again
    again = np.loadtxt(out / "runs.csv", delimiter=",", skiprows=1, ndmin=2)
    assert np.array_equal(again, rows, equal_nan=True)


@pytest.mark.parametrize("extra, message", [
    (["--spread", "100%"], "spread"),
    (["--spread", "-5%"], "spread"),
    (["--runs", "0"], "runs"),
    (["--velocity-noise", "-0.1"], "velocity_noise"),
    (["--controller-rate", "3000"], "controller_rate"),
    (["--controller-rate", "300"], "whole number of steps"),
    (["--controller-rate", "0.5"], "longer than the run"),
    (["--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"], "scheduler"),
])
def test_cli_montecarlo_bad_input(tmp_path, capsys, extra, message):
    base = ["montecarlo", "--controller", "ts", "--runs", "3", "--duration", "0.5", "--dt",
            "1e-3", "--no-progress", "--out", str(tmp_path / "x")]
    if "--runs" in extra:
        base = base[:3] + base[5:]
    assert main(base + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "x" / "runs.csv").exists()


# -- swing-up campaigns ---------------------------------------------------------------------

UP = Scenario(duration=3.0, dt=1e-4, x0="hanging", imperfections={"torque_limit": 5.0})


def test_swingup_criteria_name_why_a_run_fails():
    from pendubot.analysis.scenario import SwingUpCriteria

    c = SwingUpCriteria(balanced_within=2.0)
    assert c.failure({"status": "diverged", "balanced_at": 1.0}) == "diverged"
    assert c.failure({"status": "ok", "balanced_at": None}) == "never balanced"
    assert c.failure({"status": "ok", "balanced_at": 2.5}) == "balanced too late"
    assert c.success({"status": "ok", "balanced_at": 1.5})
    with pytest.raises(PendubotError, match="balanced_within"):
        SwingUpCriteria(balanced_within=0.0)


def test_swingup_campaign_balance_time_is_the_single_runs():
    from pendubot import Imperfections, Pendubot, simulate
    from pendubot.analysis.metrics import balanced_at
    from pendubot.analysis.scenario import SwingUpCriteria
    from pendubot.control import make_controller

    s = MonteCarloSpec(controller="swingup", runs=2, chunk_size=2, seed=3, scenario=UP,
                       spread=0.02, criteria=SwingUpCriteria(balanced_within=2.5),
                       options={"swingup": "energy"})
    rows = run_chunk(s.to_dict(), 0, 2)
    design = make_controller("swingup", Pendubot(), UP.reference(), swingup="energy")
    for r in range(2):
        params, seed = draw_run(s, r)
        res = simulate(Pendubot(params), design, duration=UP.duration, dt=UP.dt,
                       x0=UP.x0, imperfections=Imperfections(torque_limit=5.0, seed=seed),
                       record_every=100)  # every 0.01 s, as the criteria sample
        want = balanced_at(res.t, res.x[:, 0], res.x[:, 1])
        got = rows[r, COL["balanced_at"]]
        assert (np.isnan(got) and want is None) or got == pytest.approx(want, abs=1e-12)
        assert rows[r, COL["success"]] == (want is not None and want <= 2.5)
    back = MonteCarloSpec.from_dict(json.loads(json.dumps(s.to_dict())))
    assert back.criteria == s.criteria and back.options == {"swingup": "energy"}


def test_cli_montecarlo_refuses_swingup_flags_for_a_tracking_controller(tmp_path, capsys):
    code = main(["montecarlo", "--controller", "ts", "--runs", "2", "--balanced-within", "3",
                 "--out", str(tmp_path / "mc")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--balanced-within goes with a swing-up" in err[0]
