"""The Takagi-Sugeno fuzzy regulator of section III-A (corrections 2 and 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import pendubot as pb
from reference_impl import paper_params, ts_law_reference, ts_membership

Q1_DEG = np.array([20.0, 55.0, 90.0, 125.0, 160.0])
A_DEG = np.array([-15.0, 20.0, 55.0, 90.0, 125.0, 160.0, 195.0])


def _zeros_by_pencil(A, B, C):
    """Transmission zeros of a SISO (A, B, C): finite generalized eigenvalues of the
    Rosenbrock pencil ``[[A, B], [C, 0]] - s [[I, 0], [0, 0]]`` (independent of python-control)."""
    n = A.shape[0]
    M = np.block([[A, B], [C, np.zeros((1, 1))]])
    N = np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n)), np.zeros((1, 1))]])
    ev = scipy.linalg.eigvals(M, N)
    return ev[np.isfinite(ev)]


# --- the design --------------------------------------------------------------------------
def test_five_rules_on_the_upright_line(ts_paper):
    assert len(ts_paper.rules) == 5
    np.testing.assert_allclose(np.degrees(ts_paper.breakpoints), A_DEG, atol=1e-12)
    for r, q1_deg in zip(ts_paper.rules, Q1_DEG):
        assert math.degrees(r.x0[0]) == pytest.approx(q1_deg, abs=1e-12)
        assert r.x0[0] + r.x0[1] == pytest.approx(math.pi / 2, abs=1e-14)  # q1 + q2 = pi/2
        np.testing.assert_array_equal(r.x0[2:], [0.0, 0.0])
        np.testing.assert_array_equal(r.C, [[0.0, 1.0, 0.0, 0.0]])


def test_rule_models_are_linearisations_with_gravity_feedforward(ts_paper, sym):
    """A_i, B_i are the Jacobians of f(x, G1(q) + v) at x0_i (sympy, eq. (5), step 3)."""
    p = paper_params()
    for r in ts_paper.rules:
        A_ref = np.array(sym.jac_ff(p, *r.x0), float)
        B_ref = np.array(sym.jac_tau(p, *r.x0, 0.0), float)
        np.testing.assert_allclose(r.A, A_ref, rtol=1e-9, atol=1e-9 * np.abs(A_ref).max())
        np.testing.assert_allclose(r.B, B_ref, rtol=1e-9, atol=1e-12)


def test_offsets_follow_correction_3(ts_paper):
    """Q_i = [q2^0(i), -k, 0]: e = q2 - y_ref = C x_tilde + Q_i w with w1 = 1."""
    k = ts_paper.reference.Q[1]
    for r in ts_paper.rules:
        np.testing.assert_allclose(r.Qi, [[r.x0[1], -k, 0.0]], atol=1e-12)


def test_francis_equations_hold_per_rule(ts_paper):
    S = ts_paper.reference.S
    for r in ts_paper.rules:
        res1 = r.Pi @ S - r.A @ r.Pi - r.B @ r.Gamma  # P_i = 0
        res2 = r.C @ r.Pi + r.Qi
        assert np.max(np.abs(res1)) < 1e-10
        assert np.max(np.abs(res2)) < 1e-10
        assert r.francis_residual < 1e-10


def test_regulator_gain_is_gamma_plus_k_pi(ts_paper):
    """Correction 2: L_i = Gamma_i + K_i Pi_i (for the law u_i = -K_i x + L_i w)."""
    for r in ts_paper.rules:
        np.testing.assert_allclose(r.L, r.Gamma + r.K @ r.Pi, rtol=0, atol=1e-12)


def test_closed_loop_poles_are_stable(ts_paper):
    for r in ts_paper.rules:
        ev = np.linalg.eigvals(r.A - r.B @ r.K)
        assert np.all(ev.real < 0)
        np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(r.poles), atol=1e-9)
        assert r.stabilizable and r.a2_ok


@pytest.mark.parametrize("i", range(5))
def test_steady_state_manifold_is_invariant(ts_paper, i):
    """From x_tilde(0) = Pi w(0) the linear closed loop stays on x_tilde = Pi w, e = 0."""
    r = ts_paper.rules[i]
    S, w0 = ts_paper.reference.S, ts_paper.reference.w0
    Acl = r.A - r.B @ r.K
    BL = r.B @ r.L

    def rhs(t, y):
        xt, w = y[:4], y[4:]
        return np.concatenate([Acl @ xt + BL @ w, S @ w])

    t_eval = np.linspace(0, 5, 51)
    y0 = np.concatenate([r.Pi @ w0, w0])
    sol = solve_ivp(rhs, (0, 5), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    xt, w = sol.y[:4].T, sol.y[4:].T
    # solve_ivp's own error (fast pole near -70 1/s) is ~1e-7 here
    assert np.max(np.abs(xt - w @ r.Pi.T)) < 1e-6
    err = xt @ r.C.T + w @ r.Qi.T
    assert np.max(np.abs(err)) < 1e-6
    # the manifold is not trivial: q2 really moves with the reference
    assert np.ptp(xt[:, 1]) > 1.0
    # exact solution of the linear system, expm of the augmented matrix: ~0 to rounding
    M = np.block([[Acl, BL], [np.zeros((S.shape[0], 4)), S]])
    for t in t_eval[1::5]:
        y = scipy.linalg.expm(M * t) @ y0
        assert np.max(np.abs(y[:4] - r.Pi @ y[4:])) < 1e-10
        assert abs((r.C @ y[:4] + r.Qi @ y[4:]).item()) < 1e-10

    # off the manifold the (stable) loop converges back to it
    sol2 = solve_ivp(rhs, (0, 5), np.concatenate([r.Pi @ w0 + [0.05, -0.05, 0.2, 0.1], w0]),
                     method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    dev = np.abs(sol2.y[:4].T - sol2.y[4:].T @ r.Pi.T).max(axis=1)
    assert dev[0] > 0.04 and dev[-1] < 1e-6


def test_printed_gain_would_track_minus_reference(ts_paper):
    """With the misprinted L = Gamma - K Pi the steady state is not q2 = y_ref (correction 2)."""
    r = ts_paper.rules[2]
    w = ts_paper.reference.w(1.25)  # y_ref = sin(pi/2) = 1
    L_bad = r.Gamma - r.K @ r.Pi
    x_ss = r.Pi @ w
    u_good = float((-(r.K @ x_ss) + r.L @ w)[0])
    u_bad = float((-(r.K @ x_ss) + L_bad @ w)[0])
    assert u_good == pytest.approx(float((r.Gamma @ w)[0]), abs=1e-10)
    assert abs(u_bad - u_good) > 1.0


# --- memberships --------------------------------------------------------------------------
def test_memberships_partition_unity_on_the_design_range(ts_paper):
    q = np.radians(np.linspace(20.0, 160.0, 281))
    M = ts_paper.memberships(q)
    assert M.shape == (281, 5)
    np.testing.assert_allclose(M.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(M >= 0)


def test_memberships_peak_at_operating_points(ts_paper):
    for i, q1_deg in enumerate(Q1_DEG):
        M = ts_paper.memberships(math.radians(q1_deg))
        expected = np.zeros(5)
        expected[i] = 1.0
        np.testing.assert_allclose(M, expected, atol=1e-12)


def test_memberships_vanish_outside_support(ts_paper):
    q = np.radians(np.concatenate([np.linspace(-180, -15, 40), np.linspace(195, 360, 40)]))
    np.testing.assert_array_equal(ts_paper.memberships(q), 0.0)
    inside = ts_paper.memberships(np.radians([-14.0, 194.0]))
    assert inside[0, 0] > 0 and inside[1, 4] > 0


def test_memberships_match_paper_formula(ts_paper):
    rng = np.random.default_rng(10)
    a = np.radians(A_DEG)
    for q1 in rng.uniform(-1.0, 4.0, 200):
        np.testing.assert_allclose(ts_paper.memberships(q1), ts_membership(a, q1), atol=1e-14)


# --- the compiled law -----------------------------------------------------------------------
def _reference_args(design):
    x0s = np.array([r.x0 for r in design.rules])
    Ks = np.array([r.K.ravel() for r in design.rules])
    Ls = np.array([r.L.ravel() for r in design.rules])
    return paper_params(), np.radians(A_DEG), x0s, Ks, Ls


def test_compiled_law_equals_numpy_reference(ts_paper):
    rng = np.random.default_rng(11)
    p, a, x0s, Ks, Ls = _reference_args(ts_paper)
    q1s = np.concatenate([rng.uniform(math.radians(-90), math.radians(270), 300),
                          np.radians(A_DEG), np.radians([-40.0, 230.0, -15.0001, 195.0001])])
    outside = 0
    for q1 in q1s:
        x = np.array([q1, rng.uniform(-1.5, 1.5), rng.uniform(-3, 3), rng.uniform(-3, 3)])
        w = np.array([1.0, *rng.uniform(-1, 1, 2)])
        u = ts_paper.control(rng.uniform(0, 20), x, w)
        u_ref = ts_law_reference(p, a, x0s, Ks, Ls, x, w)
        assert u == pytest.approx(u_ref, rel=1e-10, abs=1e-10)
        outside += ts_membership(a, q1).sum() == 0.0
    assert outside > 50  # many states outside the support (nearest rule acts alone)


def test_law_outside_support_is_nearest_rule(ts_paper):
    p, a, x0s, Ks, Ls = _reference_args(ts_paper)
    w = np.array([1.0, 0.3, -0.2])
    for q1_deg, i in ((-60.0, 0), (-15.0, 0), (195.0, 4), (250.0, 4)):
        x = np.array([math.radians(q1_deg), 0.2, 0.1, -0.1])
        G1 = float(pb.Pendubot().gravity(x[:2])[0])
        expected = float(-(Ks[i] @ (x - x0s[i])) + Ls[i] @ w) + G1
        assert ts_paper.control(0.0, x, w) == pytest.approx(expected, rel=1e-12, abs=1e-12)


# --- design options and refusals -------------------------------------------------------------
def test_lqr_gains_solve_the_riccati_equation(ts_paper):
    Qw, R = np.diag([100.0, 100.0, 1.0, 1.0]), np.array([[1.0]])
    for r in ts_paper.rules:
        P = scipy.linalg.solve_continuous_are(r.A, r.B, Qw, R)
        np.testing.assert_allclose(r.K, np.linalg.solve(R, r.B.T @ P), rtol=1e-7)


def test_lqr_weights_are_configurable(plant):
    Qw, R = np.array([10.0, 50.0, 2.0, 0.5]), 0.3
    d = pb.TSFuzzyRegulator.paper(plant, Q=Qw, R=R)
    for r in d.rules:
        P = scipy.linalg.solve_continuous_are(r.A, r.B, np.diag(Qw), np.array([[R]]))
        np.testing.assert_allclose(r.K, r.B.T @ P / R, rtol=1e-7)
    np.testing.assert_array_equal(d.lqr_Q, np.diag(Qw))
    assert d.lqr_R == R


def test_pole_placement_design(plant):
    poles = np.array([-3.0, -4.0, -5.0, -6.0])
    d = pb.TSFuzzyRegulator.paper(plant, method="place", poles=poles)
    assert d.gain_method == "place"
    for r in d.rules:
        ev = np.sort(np.linalg.eigvals(r.A - r.B @ r.K).real)
        np.testing.assert_allclose(ev, np.sort(poles), rtol=1e-6)
        np.testing.assert_allclose(r.L, r.Gamma + r.K @ r.Pi, atol=1e-10)


def test_design_refused_when_a2_fails_names_the_rule(ts_paper):
    """An exosystem with the eigenvalue of a transmission zero of rule 3 (upright, +4.7/s)."""
    r3 = ts_paper.rules[2]
    zeros = _zeros_by_pencil(r3.A, r3.B, r3.C)
    z = float(np.max(zeros.real))
    assert abs(z - 4.70) < 0.05 and np.all(np.abs(zeros.imag) < 1e-9)
    ref = pb.Exosystem(S=[[0.0, 0.0], [0.0, z]], Q=[0.0, 1e-3], w0=[1.0, 1.0])
    with pytest.raises(pb.PendubotError, match=r"rule 3\b.*A2"):
        pb.TSFuzzyRegulator.paper(pb.Pendubot(), ref)


@pytest.mark.parametrize("kwargs,match", [
    ({"method": "magic"}, "method"),
    ({"method": "place"}, "poles"),
    ({"method": "place", "poles": [1.0, -2.0, -3.0, -4.0]}, "negative"),
    ({"Q": [1.0, 1.0, 1.0, -1.0]}, "semi-definite"),
    ({"R": 0.0}, "positive definite"),
])
def test_bad_design_options_refused(plant, kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.TSFuzzyRegulator.paper(plant, **kwargs)


def test_bad_breakpoints_refused(plant):
    with pytest.raises(pb.PendubotError, match="breakpoints"):
        pb.TSFuzzyRegulator.design(plant, breakpoints=[0.0, 1.0, 0.5])


def test_law_across_lanes_equals_the_scalar_law_bit_for_bit(ts_paper):
    """ts_law_lanes (the lockstep packs' TS law, every rule blended) gives ts_law's bits,
    inside the supports, exactly at the breakpoints, and outside every support."""
    from pendubot.control.ts_fuzzy import ts_law_lanes
    from pendubot.model.kernels import angle_trig

    rng = np.random.default_rng(12)
    q1 = np.concatenate([rng.uniform(math.radians(-60), math.radians(240), 100),
                         np.radians(A_DEG), np.radians(A_DEG) + 1e-12,
                         np.radians([-40.0, 230.0, -15.0001, 195.0001])])
    L = q1.size
    X = np.stack([q1, rng.uniform(-1.5, 1.5, L), rng.uniform(-3, 3, L), rng.uniform(-3, 3, L)])
    trig = np.array([angle_trig(X[0, l], X[1, l]) for l in range(L)]).T
    W = np.concatenate([X.ravel(), trig.ravel(), np.zeros(5 * L)])
    w = np.array([0.3, -0.8, 0.5])
    theta = ts_paper.law_params()
    ts_law_lanes(theta, w, W, L, 0, 4, 8, 9)
    u_lanes = W[8 * L: 9 * L]
    u_scalar = np.array([ts_paper.control(0.0, X[:, l], w) for l in range(L)])
    assert np.array_equal(u_lanes, u_scalar)
    assert np.sum(ts_paper.memberships(q1).sum(axis=1) == 0.0) >= 4  # outside cases covered


@pytest.mark.parametrize("n_rules", [1, 2, 5])
def test_fall_rule_test_per_rule_picks_the_rule_of_the_search(n_rules):
    """is_fall_rule (the lanes' test per rule) is true for exactly the rule fall_rule picks
    from the search interval(): inside, at every breakpoint, outside, and for a NaN angle."""
    from pendubot.control.fuzzy import fall_rule, interval, is_fall_rule

    a = np.cumsum(np.random.default_rng(n_rules).uniform(0.2, 1.0, n_rules + 2)) - 1.0
    x = np.concatenate([np.linspace(a[0] - 1.0, a[-1] + 1.0, 301), a, np.nextafter(a, -np.inf),
                        np.nextafter(a, np.inf), [np.nan, -np.inf, np.inf]])
    for x1 in x:
        expected = fall_rule(interval(a, 0, n_rules + 2, x1), n_rules)
        picked = [i for i in range(n_rules) if is_fall_rule(i, n_rules, a[i + 1], a[i + 2], x1)]
        assert picked == [expected], (x1, picked, expected)
