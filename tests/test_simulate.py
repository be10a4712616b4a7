"""The compiled closed loop (section IV): integrators, recording, divergence, disturbances,
and the paper scenario."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendubot as pb
from pendubot.control import TSRule
from reference_impl import paper_params, rk4_step

A_REF = 2 * math.pi / 5


def zero_torque_controller() -> pb.TSFuzzyRegulator:
    """A design whose law returns (numerically) zero torque: one TS rule with K = 0, L = 0,
    and a design model with g = 1e-300, so the feed-forward G1 of eq. (5) is ~1e-301 N m."""
    z4, z3 = np.zeros(4), np.zeros((1, 3))
    rule = TSRule(index=1, x0=z4, A=np.zeros((4, 4)), B=np.zeros((4, 1)),
                  C=np.array([[0.0, 1.0, 0.0, 0.0]]), Qi=z3, K=np.zeros((1, 4)),
                  Pi=np.zeros((4, 3)), Gamma=z3, L=z3, poles=z4, zeros=np.zeros(0),
                  stabilizable=True, a2_ok=True, francis_residual=0.0)
    return pb.TSFuzzyRegulator(params=pb.PendubotParams(g=1e-300), reference=pb.Exosystem.sine(),
                               breakpoints=np.array([-10.0, 0.0, 10.0]), rules=(rule,))


X_FREE = (-math.pi / 2 + 1.0, -0.7, 2.0, 1.0)  # a swinging, non-trivial free motion


@pytest.fixture(scope="module")
def free():
    return zero_torque_controller()


def _f(sym):
    p = paper_params()
    return lambda x, tau: sym.f(p, x, tau)


# --- the integrators ------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["ts", "smc"])
def test_euler_rows_satisfy_the_euler_update(plant, ts_paper, smc_paper, sym, which):
    """x_{k+1} = x_k + dt f(x_k, tau_k) with f from the sympy model and tau_k from the row."""
    design = ts_paper if which == "ts" else smc_paper
    dt = 1e-4
    res = pb.simulate(plant, design, duration=0.5, dt=dt, method="euler", record_every=1)
    assert res.ok and res.x.shape == (5001, 4)
    X, tau = res.x, res.tau
    pred = X[:-1] + dt * _f(sym)(X[:-1], tau[:-1])
    np.testing.assert_allclose(X[1:], pred, rtol=0, atol=1e-12 * (1 + np.abs(X[1:]).max()))
    assert np.ptp(tau) > 0.1  # the torque really varies


def test_rk4_rows_satisfy_the_rk4_update(plant, ts_paper, sym):
    """Classical RK4 with the torque of row k held over the step."""
    dt = 1e-3
    res = pb.simulate(plant, ts_paper, duration=0.5, dt=dt, method="rk4")
    f = _f(sym)
    pred = np.array([rk4_step(f, x, tau, dt) for x, tau in zip(res.x[:-1], res.tau[:-1])])
    np.testing.assert_allclose(res.x[1:], pred, rtol=0, atol=1e-12)


def test_rows_hold_the_law_output_and_the_reference(plant, ts_paper):
    res = pb.simulate(plant, ts_paper, duration=0.5, dt=1e-3)
    k = np.arange(res.t.size)
    np.testing.assert_allclose(res.t, k * 1e-3, rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.y_ref, np.sin(A_REF * res.t), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(res.tau, res.u)  # no disturbance
    for i in (0, 17, 250, 500):
        u = ts_paper.control(res.t[i], res.x[i], pb.Exosystem.sine().w(res.t[i]))
        assert res.u[i] == pytest.approx(u, rel=1e-10, abs=1e-10)


def test_rk4_converges_at_fourth_order_and_differs_from_euler(plant, free, sym):
    """Zero torque (so the zero-order hold plays no part); errors against a DOP853 reference
    of the sympy model, maximal over a common time grid, at steps dt, dt/2, dt/4."""
    f = _f(sym)
    x0 = (-math.pi / 2 + 1.0, -0.7, 0.5, 0.5)
    sol = solve_ivp(lambda t, x: f(x, 0.0), (0, 1.0), np.array(x0), method="DOP853",
                    rtol=1e-13, atol=1e-13, dense_output=True)
    grid = np.linspace(0.0, 1.0, 26)
    ref = sol.sol(grid).T
    steps = (0.01, 0.005, 0.0025)
    err = {}
    for method in ("rk4", "euler"):
        for dt in steps:
            res = pb.simulate(plant, free, duration=1.0, dt=dt, method=method, x0=x0)
            assert res.ok and np.max(np.abs(res.tau)) < 1e-290
            err[method, dt] = np.max(np.abs(res.x[::round(0.04 / dt)] - ref))
    for a, b in zip(steps, steps[1:]):
        assert 13 < err["rk4", a] / err["rk4", b] < 19, err  # 2^4 = 16
        assert 1.6 < err["euler", a] / err["euler", b] < 2.5, err  # 2^1
    assert err["euler", 0.0025] > 1e3 * err["rk4", 0.0025]


def test_simulated_free_motion_conserves_energy_with_rk4(plant, free):
    """Zero torque through simulate(): RK4 at dt = 1e-4 over 2 s, relative drift < 1e-8."""
    res = pb.simulate(plant, free, duration=2.0, dt=1e-4, method="rk4", x0=X_FREE)
    E = np.array([plant.energy(x) for x in res.x[::50]])
    scale = abs(E[0]) + 1.0
    assert np.max(np.abs(E - E[0])) / scale < 1e-8
    assert np.ptp(res.x[:, 1]) > 0.5  # it really swings
    # Euler, same step, drifts by orders of magnitude more
    eu = pb.simulate(plant, free, duration=2.0, dt=1e-4, method="euler", x0=X_FREE)
    assert abs(plant.energy(eu.x[-1]) - E[0]) / scale > 1e-5


# --- recording ------------------------------------------------------------------------------
@pytest.mark.parametrize("every", [3, 7, 1000])
def test_record_every_keeps_every_nth_row(plant, ts_paper, every):
    full = pb.simulate(plant, ts_paper, duration=1.0, dt=1e-4, record_every=1)
    sub = pb.simulate(plant, ts_paper, duration=1.0, dt=1e-4, record_every=every)
    np.testing.assert_array_equal(sub.table(), full.table()[::every])
    assert sub.metrics() == full.metrics()  # metrics use every step whatever the recording


# --- divergence -----------------------------------------------------------------------------
def test_tiny_max_speed_reports_divergence_where_it_happens(plant, ts_paper, sym):
    dt, vmax = 1e-3, 0.5
    res = pb.simulate(plant, ts_paper, duration=5.0, dt=dt, max_speed=vmax)
    assert res.status == "diverged" and not res.ok
    assert res.metrics()["status"] == "diverged"
    assert res.diverged_at is not None and res.diverged_at > 0
    k_div = round(res.diverged_at / dt)
    assert res.t.size == k_div  # rows 0 .. k_div - 1: the diverged state is not recorded
    assert res.t[-1] == pytest.approx(res.diverged_at - dt, abs=1e-12)
    assert np.all(np.abs(res.x[:, 2:]) <= vmax)
    nxt = res.x[-1] + dt * _f(sym)(res.x[-1], res.tau[-1])  # the state that tripped the check
    assert np.max(np.abs(nxt[2:])) > vmax
    assert res.metrics()["diverged_at"] == pytest.approx(res.diverged_at)


def test_controller_that_cannot_hold_it_diverges(plant, ts_paper):
    """The TS regulator started far outside its rules (q2 = 3 rad) throws the arm away."""
    res = pb.simulate(plant, ts_paper, duration=1.0, dt=5e-5, x0=(0.0, 3.0, 0.0, 0.0))
    assert res.status == "diverged"
    assert 0 < res.diverged_at < 1.0
    assert res.t[-1] < res.diverged_at
    assert np.all(np.isfinite(res.x)) and np.all(np.abs(res.x[:, 2:]) <= 1e3)
    m = res.metrics()
    assert m["status"] == "diverged" and m["diverged_at"] == res.diverged_at


# --- disturbances ---------------------------------------------------------------------------
def test_disturbance_pulses_appear_exactly_at_their_times(plant, ts_paper):
    dt = 2.0 ** -10  # binary-exact times, so the pulse edges fall on steps exactly
    dist = pb.Disturbance((pb.TorquePulse(0.25, 0.125, 0.7), pb.TorquePulse(0.5, 2.0 ** -6, -0.4)))
    res = pb.simulate(plant, ts_paper, duration=1.0, dt=dt, disturbance=dist)
    d = res.tau - res.u
    k = np.arange(res.t.size)
    expected = np.where((k >= 256) & (k < 384), 0.7, 0.0) + np.where((k >= 512) & (k < 528), -0.4, 0.0)
    np.testing.assert_allclose(d, expected, rtol=0, atol=1e-12)
    assert np.count_nonzero(d) == 128 + 16
    # and the pulses change the motion after they start, not before
    clean = pb.simulate(plant, ts_paper, duration=1.0, dt=dt)
    np.testing.assert_array_equal(clean.x[:257], res.x[:257])
    assert np.max(np.abs(clean.x[258:] - res.x[258:])) > 1e-4


def test_paper_disturbance():
    dist = pb.Disturbance.paper(amplitude=1.0, duration=0.2)
    t = np.array([3.99, 4.0, 4.1, 4.2, 7.9, 8.0, 8.19, 8.2])
    np.testing.assert_array_equal(dist(t), [0, 1, 1, 0, 0, -1, -1, 0])


# --- the paper scenario (20 s, dt = 5e-5, Euler, upright start) -----------------------------
def test_paper_scenario_ts(plant, ts_paper):
    res = pb.simulate(plant, ts_paper, record_every=100)
    m = res.metrics()
    assert m["status"] == "ok"
    assert m["mean_abs_error"] <= 0.13  # the paper's reported average tracking error
    # q1 stays where the memberships are defined, (-15, 195) deg
    assert math.radians(-15) < m["q1_min"] and m["q1_max"] < math.radians(195)
    assert res.t[-1] == pytest.approx(20.0)


def test_paper_scenario_smc(plant, smc_paper):
    """q2 tracks within 0.02 rad while the run lasts; q1 (the uncontrolled zero dynamics)
    drifts away: the run diverges at about 8 s, which must be reported, not hidden.

    What q1 does (measured when this test was written): it climbs from pi/2 to about 4.6 rad
    in the first 2 s, then swings round backwards to about -11 rad (almost two turns) while
    q2 keeps tracking within 0.007 rad, until a joint speed passes max_speed at about 8.1 s.
    """
    res = pb.simulate(plant, smc_paper, record_every=20)
    m = res.metrics()
    assert m["max_abs_error"] <= 0.02  # every step that was taken
    assert np.max(np.abs(res.error[res.t > 0.5])) <= 0.02
    assert m["mean_abs_error"] <= 0.02
    if m["status"] == "diverged":
        assert m["diverged_at"] is not None and 0 < m["diverged_at"] < 20.0
        assert res.t[-1] < m["diverged_at"]
    else:
        assert m["diverged_at"] is None
    # what q1 does: it leaves the upright line by more than a full turn (recorded, not assumed
    # bounded); the paper's figures show q2 only
    assert m["q1_max"] - m["q1_min"] > 2 * math.pi
