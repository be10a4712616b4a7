"""The double_pendulum project's swing-up robustness protocol (pendubot.analysis.robustness_swingup),
the torque responsiveness it needs, and ``pendubot robustness --task swingup``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import pendubot as pb
from pendubot import PendubotError
from pendubot.analysis import robustness_swingup as rs
from pendubot.analysis.robustness import RobustnessRun
from pendubot.cli.main import main

HALF_PI = math.pi / 2


# -- the run list follows the protocol (shared README, "Their robustness benchmark (v2)") ------
@pytest.mark.parametrize("task, skipped", [
    ("table1", {("l1", 0.75)}),  # l1 x 0.75 = 0.152 < lc1 = 0.155
    # their v2 arm has lc1 = l1 = 0.2: l1 can only grow, lc1 only shrink
    ("leaderboard-v2", {("l1", f) for f in rs.MODEL_FACTORS if f < 1}
     | {("lc1", f) for f in rs.MODEL_FACTORS if f > 1}),
])
def test_run_list_has_the_protocols_levels_and_counts(task, skipped):
    t = rs.swingup_task(task)
    runs = rs.swingup_runs(t, seed=3)
    by = {c: [r for r in runs if r.category == c] for c in rs.CATEGORIES}
    assert [r.category for r in runs] == [c for c in rs.CATEGORIES for _ in by[c]]
    # model: 7 parameters x 21 factors 0.75 .. 1.25, but the arms that are not physical
    assert np.allclose(rs.MODEL_FACTORS, 0.75 + 0.025 * np.arange(21))
    want = {(p, f) for p in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2")
            for f in rs.MODEL_FACTORS} - skipped
    got = [(r.parameter, r.level) for r in by["model"]]
    assert len(got) == len(set(got)) == len(want) and set(got) == want
    for r in by["model"]:
        assert r.plant == t.params.scaled({r.parameter: r.level})
        assert r.imperfections == {} and r.disturbance.pulses == ()
    # noise: 21 levels from 0, 10 seeds each, on both velocities / the shoulder torque
    for cat, top in (("velocity_noise", 0.5), ("torque_noise", 1.1)):
        levels = [r.level for r in by[cat]]
        assert len(levels) == 210
        assert np.allclose(sorted(set(levels)), np.linspace(0.0, top, 21))
        assert all(levels.count(v) == 10 for v in set(levels))
        assert all(r.imperfections == {cat: r.level} and r.plant == t.params for r in by[cat])
    # responsiveness k 0.1 .. 2.0 and delay 0 .. 40 ms: 21 levels of one run
    ks = [r.level for r in by["responsiveness"]]
    assert np.allclose(ks, np.linspace(0.1, 2.0, 21)) and ks[-1] == 2.0
    assert all(r.imperfections == {"torque_responsiveness": r.level}
               for r in by["responsiveness"])
    delays = [r.imperfections["measurement_delay"] for r in by["delay"]]  # theirs: of the state
    assert np.allclose(delays, 0.002 * np.arange(21), atol=1e-15)
    for d in delays:  # whole steps of the task's dt
        assert abs(d / t.dt - round(d / t.dt)) < 1e-9
    # 50 runs of three shoulder pulses each
    assert len(by["perturbation"]) == 50
    for r in by["perturbation"]:
        pulses = r.disturbance.pulses
        assert len(pulses) == 3
        starts = [p.start for p in pulses]
        assert starts == sorted(starts) and starts[0] > 0.9
        for p in pulses:
            assert 0.1 <= abs(p.amplitude) <= 1.0
            assert 0.01 * math.sqrt(2 * math.pi) <= p.duration <= 0.05 * math.sqrt(2 * math.pi)
            assert p.start + p.duration < t.duration
    assert len(runs) == len(want) + 2 * 210 + 21 + 21 + 50


def test_pulses_follow_the_seed_only():
    t = rs.swingup_task("leaderboard-v2")
    pulses = lambda seed: [r.disturbance for r in rs.swingup_runs(t, seed=seed)  # noqa: E731
                           if r.category == "perturbation"]
    assert pulses(1) == pulses(1)
    assert pulses(1) != pulses(2)
    assert len(set(pulses(1))) == 50


def test_their_pulse_centres_are_a_second_apart_and_in_the_run():
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = rs.perturbation_pulses(rng, 10.0)
        mu = [q.start + q.duration / 2 for q in p]
        assert all(b - a >= 1.0 - 1e-12 for a, b in zip(mu, mu[1:]))
        assert 1.0 <= mu[0] and mu[-1] <= 10.0 - 1.0 + 1e-12
    with pytest.raises(PendubotError, match="at least 7 s"):
        rs.perturbation_pulses(rng, 5.0)


def test_protocol_refuses_unknown_or_repeated_categories():
    with pytest.raises(PendubotError, match="categories"):
        rs.SwingUpProtocol(categories=("model", "lag"))
    with pytest.raises(PendubotError, match="categories"):
        rs.SwingUpProtocol(categories=("model", "model"))
    with pytest.raises(PendubotError, match="seeds_per_level"):
        rs.SwingUpProtocol(seeds_per_level=0)
    with pytest.raises(PendubotError, match="task"):
        rs.swingup_task("table2")


# -- the majority rule and the scores ---------------------------------------------------------
@pytest.mark.parametrize("ok, passes", [
    ([True] * 6 + [False] * 4, True),
    ([True] * 5 + [False] * 5, False),  # "most": more than 5 of 10
    ([False] * 4 + [True] * 6, True),
    ([True] * 10, True),
    ([False] * 10, False),
    ([True], True),
    ([False], False),
])
def test_majority_rule(ok, passes):
    assert rs.level_passes(ok) is passes


def test_category_score_is_the_fraction_of_passing_levels():
    nom = pb.PendubotParams()
    none = pb.Disturbance.none()
    runs = ([RobustnessRun("torque_noise", "sigma", s, nom, {}, none) for s in (0.0, 0.5, 1.0)
             for _ in range(10)]
            + [RobustnessRun("delay", "delay", d, nom, {}, none) for d in (0.0, 0.01)])
    ok = ([True] * 10 + [True] * 6 + [False] * 4 + [True] * 5 + [False] * 5
          + [True, False])
    s = rs.category_scores(runs, ok, ("torque_noise", "delay"))
    assert s["torque_noise"] == pytest.approx(2 / 3)  # levels 0 and 0.5 pass, 1.0 does not
    assert s["delay"] == 0.5
    assert s["overall"] == pytest.approx((2 / 3 + 0.5) / 2)
    with pytest.raises(PendubotError, match="no runs in categories model"):
        rs.category_scores(runs, ok, ("torque_noise", "delay", "model"))


# -- the success rule on hand-made final states ----------------------------------------------
@pytest.mark.parametrize("state, status, reason", [
    ((HALF_PI, 0.0, 0.0, 0.0), "ok", None),
    ((HALF_PI + 2 * math.pi, -4 * math.pi, 0.0, 0.0), "ok", None),  # whole turns do not count
    ((HALF_PI - 0.34, 2 * math.pi + 0.34, 0.99, -0.99), "ok", None),
    ((HALF_PI + 0.36, 0.0, 0.0, 0.0), "ok", "not upright at the end"),
    ((HALF_PI, -0.36, 0.0, 0.0), "ok", "not upright at the end"),
    ((HALF_PI, 0.0, 1.0, 0.0), "ok", "not upright at the end"),  # strictly within
    ((HALF_PI, 0.0, 0.0, -1.2), "ok", "not upright at the end"),
    ((-HALF_PI, 0.0, 0.0, 0.0), "ok", "not upright at the end"),  # still hanging
    ((HALF_PI, math.pi, 0.0, 0.0), "ok", "not upright at the end"),  # link 2 folded down
    ((HALF_PI, 0.0, 0.0, 0.0), "diverged", "diverged"),
    (None, "ok", "diverged"),
])
def test_success_rule(state, status, reason):
    assert rs.final_state_failure(state, status) == reason


# -- the torque responsiveness in the compiled loop -----------------------------------------
@pytest.fixture(scope="module")
def v2():
    task = rs.swingup_task("leaderboard-v2")
    design = pb.control.make_controller("swingup", pb.Pendubot(task.params),
                                        task.scenario().reference())
    return task, design


@pytest.mark.parametrize("k", [0.3, 1.0, 1.7, 2.0])
def test_responsiveness_is_their_recursion_with_the_limit_on_its_output(v2, k):
    task, design = v2
    r = pb.simulate(pb.Pendubot(task.params), design, duration=0.2, dt=task.dt,
                    method="rk4", x0="hanging",
                    imperfections=pb.Imperfections(torque_limit=0.62,
                                                   torque_responsiveness=k))
    y, want = 0.0, []
    for u in r.u[:-1]:  # u_applied = clip(u_last + k (u - u_last)), u_last = 0 at the start
        y = min(0.62, max(-0.62, y + k * (u - y)))
        want.append(y)
    assert np.array_equal(r.tau[:-1], want)
    if k != 1.0:
        assert not np.array_equal(r.tau[:-1], np.clip(r.u[:-1], -0.62, 0.62))


@pytest.mark.parametrize("k", [0.0, -0.5, 2.01, float("nan"), "1"])
def test_responsiveness_outside_0_2_is_refused(k):
    with pytest.raises(PendubotError, match="torque_responsiveness"):
        pb.Imperfections(torque_responsiveness=k)


def test_a_recorded_responsive_batch_is_not_packed_and_equals_its_single_runs(v2):
    task, design = v2
    plant = pb.Pendubot(task.params)
    imps = [pb.Imperfections(torque_limit=6.0, torque_responsiveness=k) for k in (0.5, 1.5)]
    b = pb.simulate_batch([plant] * 2, design, duration=0.5, dt=task.dt, method="euler",
                          x0="hanging", imperfections=imps, record_every=1)
    assert not b.lockstep
    for i, imp in enumerate(imps):
        r = pb.simulate(plant, design, duration=0.5, dt=task.dt, method="euler", x0="hanging",
                        imperfections=imp)
        assert np.array_equal(b.result(i).tau, r.tau)
    with pytest.raises(PendubotError, match="lockstep"):  # (trajectories: never packed)
        pb.simulate_batch([plant] * 2, design, duration=0.1, dt=task.dt, imperfections=imps,
                          record_every=1, lockstep=True)


def test_final_state_of_run_many_is_the_single_runs(v2):
    task, design = v2
    scen = task.scenario()
    plants = [task.params, task.params.scaled({"m2": 1.1})]
    ms = scen.run_many(design, plants, [0, 1], imperfections=[{}, {"torque_noise": 0.2}],
                       final_state=True)
    for p, m, imp in zip(plants, ms, [{}, {"torque_noise": 0.2, "seed": 1}]):
        r = pb.simulate(pb.Pendubot(p), design, duration=task.duration, dt=task.dt,
                        method=task.method, x0="hanging", record_every=1,
                        imperfections=pb.Imperfections(torque_limit=6.0, **imp))
        assert m["final_state"] == r.x[-1].tolist()


# -- a small end-to-end run --------------------------------------------------------------------
SMALL = rs.SwingUpProtocol(model_parameters=("m2", "I1"), model_factors=(0.75, 1.0),
                           velocity_noise=(0.0, 0.5), torque_noise=(0.0,),
                           responsiveness=(1.0, 2.0), delay=(0.0, 0.04), seeds_per_level=3,
                           perturbation_runs=2)


def test_small_benchmark_end_to_end(tmp_path):
    from pendubot.report.campaigns import swingup_robustness

    [res] = swingup_robustness(["swingup"], ["leaderboard-v2"], tmp_path / "rob",
                               protocol=SMALL, seed=1)
    assert len(res.runs) == 4 + 6 + 3 + 2 + 2 + 2
    assert set(res.scores) == {*rs.CATEGORIES, "overall"}
    table = res.table()
    nominal = [row for row in table if row["level"] in (0.0, 1.0) and row["category"] in
               ("model", "velocity_noise", "torque_noise", "responsiveness", "delay")]
    # the nominal runs (factor 1, no noise, k = 1, no delay) are the leaderboard task itself:
    # the supervisor swings it up (tests/test_cli_leaderboard.py), so they succeed
    assert len(nominal) == 2 + 3 + 3 + 1 + 1
    assert all(row["success"] and row["failure"] == "" for row in nominal)
    assert all(abs(row["e_q1"]) < 0.35 and abs(row["dq2"]) < 1.0 for row in nominal)
    for row, ok, why in zip(table, res.success, res.failures):
        assert row["success"] == ok == (why == "")
    # the scores are the levels' majority votes
    levels = res.levels()
    for c in rs.CATEGORIES:
        mine = [lv["passed"] for lv in levels if lv["category"] == c]
        assert res.scores[c] == pytest.approx(np.mean(mine))
    assert res.scores["overall"] == pytest.approx(np.mean([res.scores[c]
                                                           for c in rs.CATEGORIES]))
    out = tmp_path / "rob"
    data = json.loads((out / "robustness.json").read_text())
    assert data["task"] == "swingup"
    assert data["results"][0]["scores"] == res.scores
    assert data["results"][0]["protocol"]["seeds_per_level"] == 3
    assert len((out / "robustness.csv").read_text().splitlines()) == len(res.runs) + 1
    assert len((out / "robustness_levels.csv").read_text().splitlines()) == len(levels) + 1
    md = (out / "robustness.md").read_text()
    assert "swingup (leaderboard-v2)" in md and "0.913" in md


# -- the command line --------------------------------------------------------------------------
def assert_one_line_error(code, capsys, *words):
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("pendubot: error: "), err
    for w in words:
        assert w in lines[0]


@pytest.mark.parametrize("argv, words", [
    (["--task", "swingup", "--controller", "ts"], ("ts is a tracking controller",)),
    (["--controller", "swingup"], ("swingup is a swingup controller", "--task swingup")),
    (["--task", "swingup", "--controller", "swingup", "--plant", "table2"], ("--plant",)),
    (["--task", "swingup", "--controller", "swingup", "--dt", "1e-3"], ("--dt",)),
    (["--task", "swingup", "--controller", "swingup", "--torque-noise", "0.1"],
     ("--torque-noise",)),
    (["--task", "swingup", "--controller", "swingup", "--max-error", "0.1"], ("--max-error",)),
    (["--controller", "ts", "--plant", "table1"], ("--plant goes with --task swingup",)),
    (["--controller", "ts", "--swingup", "energy"], ("--swingup goes with --task swingup",)),
    (["--task", "swingup", "--controller", "swingup", "--swingup", "energy", "--plant",
      "table1", "--u-max", "3"], ("--u-max",)),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    code = main(["robustness", *argv, "--out", str(tmp_path / "o")])
    assert_one_line_error(code, capsys, *words)
    assert not (tmp_path / "o").exists()
