"""The sliding-mode controller of section III-B, law (6) as derived in correction 4."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from reference_impl import paper_params, sample_states as _samples, smc_law_reference

K_REF, A_REF = 1.0, 2 * math.pi / 5  # the paper reference y_ref = sin(2 pi t / 5)


def _sdot(sym, p, c, x, w, u):
    """ds/dt under the plant's true dynamics (sympy model) for the paper exosystem.

    ``e = q2 - k w2``, ``de = dq2 - k a w3``, ``dde = ddq2 - Q S^2 w = ddq2 + k a^2 w2``.
    """
    ddq2 = sym.f(p, x, u)[3]
    de = x[3] - K_REF * A_REF * w[2]
    dde = ddq2 + K_REF * A_REF ** 2 * w[1]
    return c * de + dde


def _s(c, x, w):
    return c * (x[1] - K_REF * w[1]) + x[3] - K_REF * A_REF * w[2]


def _g4(sym, p, x):
    D = np.array(sym.D(p, x[0], x[1]), float)
    return -D[0, 1] / (D[0, 0] * D[1, 1] - D[0, 1] ** 2)


def test_paper_design_parameters(smc_paper):
    assert smc_paper.c == 10.0 and smc_paper.rho == -2.0 and smc_paper.switching == "sign"
    np.testing.assert_allclose(smc_paper.reference.Q @ smc_paper.reference.S,
                               [0.0, 0.0, K_REF * A_REF], atol=1e-15)  # Q S w = k a w3
    np.testing.assert_allclose(smc_paper.reference.Q @ smc_paper.reference.S @ smc_paper.reference.S,
                               [0.0, -K_REF * A_REF ** 2, 0.0], atol=1e-15)  # Q S^2 w = -k a^2 w2


def test_sliding_variable_definition(smc_paper):
    rng = np.random.default_rng(20)
    x, w = _samples(rng, 50)
    for xi, wi in zip(x, w):
        assert smc_paper.sliding_variable(xi, wi) == pytest.approx(_s(10.0, xi, wi), abs=1e-12)


def test_sliding_condition_with_sign(smc_paper, sym):
    """Off the surface s ds/dt < 0, and exactly ds/dt = -g4 rho sign(s)."""
    p = paper_params()
    rng = np.random.default_rng(21)
    x, w = _samples(rng, 300)
    for xi, wi in zip(x, w):
        s = _s(10.0, xi, wi)
        if abs(s) < 1e-9:
            continue
        u = smc_paper.control(0.0, xi, wi)
        sdot = _sdot(sym, p, 10.0, xi, wi, u)
        assert s * sdot < 0
        expected = -_g4(sym, p, xi) * (-2.0) * math.copysign(1.0, s)
        assert sdot == pytest.approx(expected, rel=1e-7, abs=1e-7)
        assert s * sdot == pytest.approx(-_g4(sym, p, xi) * (-2.0) * abs(s), rel=1e-6, abs=1e-9)


def test_sliding_condition_inside_boundary_layer(plant, sym):
    """With sat, inside |s| < phi: ds/dt = -g4 rho s / phi (and still s ds/dt < 0)."""
    phi, c, rho = 0.5, 10.0, -2.0
    d = pb.SlidingModeController.paper(plant, switching="sat", phi=phi)
    p = paper_params()
    rng = np.random.default_rng(22)
    x, w = _samples(rng, 200)
    for xi, wi, s_target in zip(x, w, rng.uniform(-0.95 * phi, 0.95 * phi, 200)):
        xi = xi.copy()
        xi[3] += s_target - _s(c, xi, wi)  # move dq2 so that s = s_target
        s = _s(c, xi, wi)
        assert s == pytest.approx(s_target, abs=1e-12)
        sdot = _sdot(sym, p, c, xi, wi, d.control(0.0, xi, wi))
        assert sdot == pytest.approx(-_g4(sym, p, xi) * rho * s / phi, rel=1e-6, abs=1e-7)
        if abs(s) > 1e-6:
            assert s * sdot < 0


def test_tanh_switching_law(plant, sym):
    d = pb.SlidingModeController.paper(plant, switching="tanh", phi=0.2)
    p = paper_params()
    rng = np.random.default_rng(23)
    x, w = _samples(rng, 50)
    for xi, wi in zip(x, w):
        sdot = _sdot(sym, p, 10.0, xi, wi, d.control(0.0, xi, wi))
        expected = -_g4(sym, p, xi) * (-2.0) * math.tanh(_s(10.0, xi, wi) / 0.2)
        assert sdot == pytest.approx(expected, rel=1e-6, abs=1e-7)


@pytest.mark.parametrize("switching,phi", [("sign", 0.05), ("sat", 0.3), ("tanh", 0.1)])
@pytest.mark.parametrize("c,rho", [(10.0, -2.0), (3.0, -0.5)])
def test_compiled_law_equals_numpy_reference(plant, sym, switching, phi, c, rho):
    d = pb.SlidingModeController.paper(plant, c=c, rho=rho, switching=switching, phi=phi)
    p = paper_params()
    rng = np.random.default_rng(24)
    x, w = _samples(rng, 100)
    for xi, wi in zip(x, w):
        u = d.control(rng.uniform(0, 20), xi, wi)
        u_ref = smc_law_reference(sym, p, c, rho, K_REF, A_REF, xi, wi, switching, phi)
        assert u == pytest.approx(u_ref, rel=1e-9, abs=1e-9)


def test_law_with_another_exosystem_uses_its_matrices(plant, sym):
    """Q S w and Q S^2 w come from S and Q: a 60-degree, 1 rad/s reference."""
    k, a = math.radians(60.0), 1.0
    d = pb.SlidingModeController.paper(plant, pb.Exosystem.sine(k, a))
    p = paper_params()
    rng = np.random.default_rng(25)
    x, w = _samples(rng, 50)
    for xi, wi in zip(x, w):
        u_ref = smc_law_reference(sym, p, 10.0, -2.0, k, a, xi, wi)
        assert d.control(0.0, xi, wi) == pytest.approx(u_ref, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("rho", [2.0, 0.0, float("nan"), float("inf")])
def test_rho_with_wrong_sign_refused(plant, rho):
    with pytest.raises(pb.PendubotError, match="rho"):
        pb.SlidingModeController.paper(plant, rho=rho)


def test_unknown_switching_refused(plant):
    with pytest.raises(pb.PendubotError, match="switching"):
        pb.SlidingModeController.paper(plant, switching="relay")


@pytest.mark.parametrize("kwargs,match", [({"c": 0.0}, "slope c"), ({"c": -1.0}, "slope c"),
                                          ({"phi": 0.0}, "phi"), ({"phi": float("nan")}, "phi")])
def test_bad_surface_and_layer_refused(plant, kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.SlidingModeController.paper(plant, **kwargs)
