"""Trajectory metrics (pendubot.analysis.metrics) against the compiled in-loop accumulators
and against hand computations of the definitions in simulation/result.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis import (TRAJECTORY_METRICS, chattering, control_energy, max_abs_error,
                               max_abs_tau, mean_abs_error, result_metrics, rms_error,
                               trajectory_metrics)


def _hand_metrics(t, x, u, tau, y_ref, dt, n):
    """The definitions written out as plain loops: steps k = 0..n-1, q1 over all rows given."""
    e = [x[k][1] - y_ref[k] for k in range(n)]
    tv = 0.0
    for k in range(1, n):
        tv += abs(u[k] - u[k - 1])
    return {
        "mean_abs_error": sum(abs(v) for v in e) / n,
        "rms_error": math.sqrt(sum(v * v for v in e) / n),
        "max_abs_error": max(abs(v) for v in e),
        "max_abs_tau": max(abs(tau[k]) for k in range(n)),
        "control_energy": sum(tau[k] ** 2 * dt for k in range(n)),
        "chattering": tv / (n * dt),
        "q1_min": min(row[0] for row in x),
        "q1_max": max(row[0] for row in x),
    }


def _assert_same(a: dict, b: dict, rel=1e-12):
    for key in TRAJECTORY_METRICS:
        assert a[key] == pytest.approx(b[key], rel=rel, abs=1e-15), key


# --- a tiny hand-made example ----------------------------------------------------------------
T = [0.0, 0.5, 1.0, 1.5]
X = [[0.2, 0.1, 0, 0], [-1.0, -0.2, 0, 0], [3.0, 0.3, 0, 0], [5.0, 9.0, 0, 0]]
U = [1.0, -2.0, 0.5, 100.0]
TAU = [1.0, -2.0, 0.5, 100.0]
Y = [0.0, 0.0, 0.0, 0.0]


def test_hand_made_example():
    """Three steps (rows 0..2) and the final state (row 3), worked out by hand."""
    m = trajectory_metrics(T, X, U, TAU, Y, dt=0.5)
    assert m["mean_abs_error"] == pytest.approx((0.1 + 0.2 + 0.3) / 3)
    assert m["rms_error"] == pytest.approx(math.sqrt((0.01 + 0.04 + 0.09) / 3))
    assert m["max_abs_error"] == pytest.approx(0.3)  # the final row's error 9 is not a step
    assert m["max_abs_tau"] == pytest.approx(2.0)  # nor is its torque 100
    assert m["control_energy"] == pytest.approx((1 + 4 + 0.25) * 0.5)
    assert m["chattering"] == pytest.approx((3.0 + 2.5) / (3 * 0.5))
    assert m["q1_min"] == -1.0 and m["q1_max"] == 5.0  # extrema over every state reached
    _assert_same(m, _hand_metrics(T, X, U, TAU, Y, 0.5, 3))


def test_hand_made_example_all_rows_steps_and_windows():
    m = trajectory_metrics(T, X, U, TAU, Y, dt=0.5, n_steps=4)  # e.g. a run that diverged
    assert m["max_abs_error"] == pytest.approx(9.0) and m["max_abs_tau"] == pytest.approx(100.0)
    w = trajectory_metrics(T, X, U, TAU, Y, dt=0.5, window=(0.5, 1.5))
    assert w["mean_abs_error"] == pytest.approx(0.25)  # steps at 0.5 and 1.0
    assert w["chattering"] == pytest.approx(2.5 / (2 * 0.5))
    assert w["control_energy"] == pytest.approx((4 + 0.25) * 0.5)
    assert (w["q1_min"], w["q1_max"]) == (-1.0, 5.0)


def test_single_functions():
    e = np.array([0.3, -0.4])
    assert mean_abs_error(e) == pytest.approx(0.35)
    assert rms_error(e) == pytest.approx(math.sqrt(0.125))
    assert max_abs_error(e) == pytest.approx(0.4)
    assert max_abs_tau([-3.0, 2.0]) == 3.0
    assert control_energy([1.0, 2.0], 0.1) == pytest.approx(0.5)
    assert chattering([0.0, 1.0, -1.0], 0.5) == pytest.approx(3.0 / 1.5)


# --- against the compiled loop -------------------------------------------------------------
def test_compiled_metrics_equal_trajectory_metrics_ts(plant, ts_paper):
    res = pb.simulate(plant, ts_paper, duration=1.0, dt=1e-4, record_every=1)
    assert res.ok
    _assert_same(result_metrics(res), res.metrics(), rel=1e-9)
    n = res.t.size - 1
    _assert_same(res.metrics(), _hand_metrics(res.t, res.x, res.u, res.tau, res.y_ref, 1e-4, n),
                 rel=1e-9)


def test_compiled_metrics_equal_trajectory_metrics_smc(plant, smc_paper):
    res = pb.simulate(plant, smc_paper, duration=1.0, dt=1e-4, record_every=1)
    _assert_same(result_metrics(res), res.metrics(), rel=1e-9)
    assert res.metrics()["chattering"] > 100  # sign switching chatters: the metric is exercised


def test_compiled_metrics_on_a_tiny_run_equal_hand_computation(plant, ts_paper):
    res = pb.simulate(plant, ts_paper, duration=0.03, dt=0.01, x0=(1.4, 0.3, 0.5, -0.2))
    assert res.t.size == 4
    hand = _hand_metrics(res.t.tolist(), res.x.tolist(), res.u.tolist(), res.tau.tolist(),
                         res.y_ref.tolist(), 0.01, 3)
    _assert_same(res.metrics(), hand, rel=1e-12)
    _assert_same(result_metrics(res), hand, rel=1e-12)


def test_compiled_metrics_of_a_diverged_run(plant, ts_paper):
    res = pb.simulate(plant, ts_paper, duration=5.0, dt=1e-3, max_speed=0.5)
    assert res.status == "diverged"
    # every recorded row was a step: the diverged state is not recorded
    n = res.t.size
    _assert_same(res.metrics(), _hand_metrics(res.t, res.x, res.u, res.tau, res.y_ref, 1e-3, n),
                 rel=1e-9)
    _assert_same(result_metrics(res), res.metrics(), rel=1e-9)


# --- windows ---------------------------------------------------------------------------------
def test_window_over_whole_run_is_no_window(plant, ts_paper):
    res = pb.simulate(plant, ts_paper, duration=1.0, dt=1e-3)
    assert result_metrics(res, window=(0.0, 1.0)) == result_metrics(res)


def test_window_equals_metrics_of_the_slice(plant, ts_paper):
    dt = 1e-3
    res = pb.simulate(plant, ts_paper, duration=2.0, dt=dt)
    w = result_metrics(res, window=(1.0, 2.0))
    k0 = 1000  # t = 1.0 s
    hand = _hand_metrics(res.t[k0:], res.x[k0:], res.u[k0:], res.tau[k0:], res.y_ref[k0:], dt,
                         res.t.size - 1 - k0)
    _assert_same(w, hand, rel=1e-12)
    assert w["mean_abs_error"] != pytest.approx(res.metrics()["mean_abs_error"], rel=1e-3)


def test_record_every_metrics_approximate_full_ones(plant, ts_paper):
    full = pb.simulate(plant, ts_paper, duration=2.0, dt=1e-4)
    sub = pb.simulate(plant, ts_paper, duration=2.0, dt=1e-4, record_every=10)
    approx, exact = result_metrics(sub), full.metrics()
    for key in ("mean_abs_error", "rms_error", "control_energy"):
        assert approx[key] == pytest.approx(exact[key], rel=2e-2), key


@pytest.mark.parametrize("window,match", [((1.0, 0.5), "t_from < t_to"), ((0.0, math.inf), "finite"),
                                          ("ab", "window"), ((5.0, 6.0), "no step")])
def test_bad_window_refused(window, match):
    with pytest.raises(pb.PendubotError, match=match):
        trajectory_metrics(T, X, U, TAU, Y, dt=0.5, window=window)


def test_inconsistent_arrays_refused():
    with pytest.raises(pb.PendubotError, match="same number of rows"):
        trajectory_metrics(T, X, U[:3], TAU, Y, dt=0.5)
    with pytest.raises(pb.PendubotError, match="shape"):
        trajectory_metrics(T, [row[:3] for row in X], U, TAU, Y, dt=0.5)
    with pytest.raises(pb.PendubotError, match="dt"):
        trajectory_metrics(T, X, U, TAU, Y, dt=0.0)
