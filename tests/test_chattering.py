"""Chattering reduction for the paper's sliding-mode law: sat, tanh and super-twisting.

The laws are checked against an independent NumPy implementation (the sympy model of
``reference_impl``), the super-twisting sign convention against the plant's dynamics, and the
chattering target (a tenth of the sign law's at comparable q2 error) on the paper scenario.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.control.sliding_mode import SWITCHING
from reference_impl import paper_params, sample_states as _samples, smc_law_reference

K_REF, A_REF = 1.0, 2 * math.pi / 5  # the paper reference y_ref = sin(2 pi t / 5)
DT = 5e-5  # the paper's step: the sign law needs it (it diverges early at 1e-4)
T_RUN = 6.0  # before the paper SM law's q1 runs away (~8.1 s)


def _s(c, x, w):
    """Paper surface ``s = c e + de``, ``e = q2 - k w2``, ``de = dq2 - k a w3``."""
    return c * (x[1] - K_REF * w[1]) + x[3] - K_REF * A_REF * w[2]


def _sdot(sym, p, c, x, w, u):
    """ds/dt under the sympy model: ``c de + ddq2 - Q S^2 w`` with ``Q S^2 w = -k a^2 w2``."""
    ddq2 = sym.f(p, x, u)[3]
    return c * (x[3] - K_REF * A_REF * w[2]) + ddq2 + K_REF * A_REF ** 2 * w[1]


def _g4(sym, p, x):
    D = np.array(sym.D(p, x[0], x[1]), dtype=float)
    return -D[0, 1] / (D[0, 0] * D[1, 1] - D[0, 1] ** 2)


@pytest.fixture(scope="module")
def st_paper(plant):
    return pb.SlidingModeController.paper(plant, switching="super-twisting")


def test_every_switching_function_is_selectable_by_name(plant):
    for name in ("sign", "sat", "tanh", "super-twisting"):
        assert name in SWITCHING
        assert pb.SlidingModeController.paper(plant, switching=name).switching == name
    with pytest.raises(pb.PendubotError, match="unknown switching"):
        pb.SlidingModeController.paper(plant, switching="twisting")
    with pytest.raises(pb.PendubotError, match="st_L"):
        pb.SlidingModeController.paper(plant, switching="super-twisting", st_L=-1.0)


@pytest.mark.parametrize("switching", ["sat", "tanh"])
def test_boundary_layer_laws_match_the_reference_formula(plant, sym, switching):
    p = paper_params()
    design = pb.SlidingModeController.paper(plant, switching=switching, phi=0.3)
    x, w = _samples(np.random.default_rng(11), 50)
    for xi, wi in zip(x, w):
        ref = smc_law_reference(sym, p, 10.0, -2.0, K_REF, A_REF, xi, wi, switching, phi=0.3)
        assert design.control(0.0, xi, wi) == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_default_super_twisting_bound_follows_the_documented_rule(plant, sym, st_paper):
    """``L = |rho| max_q2 |g4(q2)| / 0.1 s`` with g4 from the independent sympy model."""
    p = paper_params()
    g4 = [abs(_g4(sym, p, [0.0, q2])) for q2 in np.linspace(-math.pi, math.pi, 3601)]
    assert st_paper.st_L == pytest.approx(2.0 * max(g4) / 0.1, rel=1e-4)
    given = pb.SlidingModeController.paper(plant, switching="super-twisting", st_L=40.0)
    assert given.st_L == 40.0


def test_super_twisting_law_and_integrator_match_the_formula(sym, st_paper):
    """``u = u_eq + v / g4``, ``v = -k1 sqrt|s| sign s + zeta``, ``zeta <- zeta - h k2 sign s``."""
    p = paper_params()
    L = st_paper.st_L
    k1, k2 = 1.5 * math.sqrt(L), 1.1 * L
    rng = np.random.default_rng(12)
    x, w = _samples(rng, 40)
    h = 1e-3
    for xi, wi in zip(x, w):
        zeta = rng.uniform(-50, 50)
        z = np.array([zeta, 0.0, 0.0, 0.0])
        u = st_paper.control(0.0, xi, wi, z, h)
        s = _s(10.0, xi, wi)
        u_eq = smc_law_reference(sym, p, 10.0, 0.0, K_REF, A_REF, xi, wi)  # rho = 0: u_eq
        v = -k1 * math.sqrt(abs(s)) * np.sign(s) + zeta
        assert u == pytest.approx(u_eq + v / _g4(sym, p, xi), rel=1e-9, abs=1e-9)
        assert z[0] == pytest.approx(zeta - h * k2 * np.sign(s), rel=1e-12, abs=1e-12)
        assert np.all(z[1:] == 0.0)


def test_super_twisting_sign_convention_gives_ds_dt_equal_v(sym, st_paper):
    """Correction 4's convention ``ds/dt = g4 u_sw``: on the true dynamics ``ds/dt = v``."""
    p = paper_params()
    L = st_paper.st_L
    k1 = 1.5 * math.sqrt(L)
    x, w = _samples(np.random.default_rng(13), 40)
    for xi, wi in zip(x, w):
        z = np.array([3.0, 0.0, 0.0, 0.0])
        u = st_paper.control(0.0, xi, wi, z, 0.0)
        s = _s(10.0, xi, wi)
        v = -k1 * math.sqrt(abs(s)) * np.sign(s) + 3.0
        assert _sdot(sym, p, 10.0, xi, wi, u) == pytest.approx(v, rel=1e-7, abs=1e-7)


def test_initial_law_state_is_zero_and_the_simulator_carries_it(plant, st_paper):
    assert np.array_equal(st_paper.initial_law_state(), np.zeros(4))
    # Without the integrator (k2 -> 0) the torque differs: the run used z.
    res = pb.simulate(plant, st_paper, duration=0.5, dt=DT)
    res0 = pb.simulate(plant, pb.SlidingModeController.paper(
        plant, switching="super-twisting", st_L=1e-9), duration=0.5, dt=DT)
    assert res.ok and not np.allclose(res.u, res0.u)


@pytest.fixture(scope="module")
def paper_runs(plant):
    """6 s paper runs (before the sign law's q1 runs away) for every switching function."""
    out = {}
    for name in ("sign", "sat", "tanh", "super-twisting"):
        design = pb.SlidingModeController.paper(plant, switching=name)
        out[name] = pb.simulate(plant, design, duration=T_RUN, dt=DT, record_every=50).metrics()
    return out


def test_sign_law_chatters(paper_runs):
    """The baseline: sign(s) switches the torque by 2 |rho| at the step rate."""
    m = paper_runs["sign"]
    assert m["status"] == "ok"
    assert m["chattering"] > 0.1 * 2 * 2.0 / DT


@pytest.mark.parametrize("name", ["sat", "tanh", "super-twisting"])
def test_chattering_a_tenth_of_the_sign_law_at_comparable_tracking(paper_runs, name):
    sign, m = paper_runs["sign"], paper_runs[name]
    assert m["status"] == "ok"
    assert m["chattering"] <= 0.1 * sign["chattering"]
    # comparable tracking: q2 error of the same order as the sign law's
    assert m["mean_abs_error"] <= 3.0 * sign["mean_abs_error"]


def test_super_twisting_works_at_coarser_steps(plant, st_paper):
    """Unlike sign(s), the continuous super-twisting torque keeps its metrics at dt = 2e-4."""
    fine = pb.simulate(plant, st_paper, duration=T_RUN, dt=DT).metrics()
    coarse = pb.simulate(plant, st_paper, duration=T_RUN, dt=2e-4).metrics()
    assert coarse["status"] == "ok"
    assert coarse["mean_abs_error"] == pytest.approx(fine["mean_abs_error"], rel=0.1)
    assert coarse["chattering"] == pytest.approx(fine["chattering"], rel=0.1)


def test_super_twisting_rejects_the_paper_disturbance(plant, st_paper):
    res = pb.simulate(plant, st_paper, duration=T_RUN, dt=DT, disturbance=pb.Disturbance.paper())
    m = res.metrics()
    assert m["status"] == "ok"
    late = (res.t > 4.7) & (res.t < T_RUN)  # 0.5 s after the 4.0-4.2 s pulse
    assert np.max(np.abs(res.error[late])) < 1e-3


def test_describe_names_the_super_twisting_gains(st_paper):
    text = st_paper.describe()
    assert "super-twisting" in text and "k1 = 1.5 sqrt(L)" in text and "k2 = 1.1 L" in text
