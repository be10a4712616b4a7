"""The model of section II against an independent Lagrangian derivation (sympy), and its
linearisation, regular form, energy and parameter validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.model import PARAM_FIELDS
from reference_impl import paper_params, random_params, rk4_step

RTOL = 1e-9


def _states(rng, n):
    """Random states: angles over a full turn, moderate speeds."""
    return np.column_stack([rng.uniform(-math.pi, math.pi, (n, 2)), rng.uniform(-8, 8, (n, 2))])


def _param_sets(n=6, seed=0):
    rng = np.random.default_rng(seed)
    return [paper_params()] + [random_params(rng) for _ in range(n)]


def _close(actual, expected, rtol=RTOL):
    """Relative closeness, scaled by the largest entry of ``expected`` (entries may be 0)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


# --- eq. (1) and (2) against the Lagrangian ---------------------------------------------------
@pytest.mark.parametrize("p", _param_sets(), ids=lambda p: f"m1={p[0]:.3f}")
def test_mass_coriolis_gravity_match_lagrangian(sym, p):
    plant = pb.Pendubot(pb.PendubotParams.from_array(p))
    rng = np.random.default_rng(1)
    for x in _states(rng, 40):
        q, dq = x[:2], x[2:]
        _close(plant.mass_matrix(q), np.array(sym.D(p, *q), float))
        # the Coriolis vector C(q, dq) dq is unique (the matrix is not)
        _close(plant.coriolis(q, dq) @ dq, np.array(sym.Cdq(p, *x), float))
        _close(plant.gravity(q), np.array(sym.G(p, *q), float))


@pytest.mark.parametrize("p", _param_sets(), ids=lambda p: f"m1={p[0]:.3f}")
def test_forward_dynamics_match_lagrangian(sym, p):
    plant = pb.Pendubot(pb.PendubotParams.from_array(p))
    rng = np.random.default_rng(2)
    for x, tau in zip(_states(rng, 40), rng.uniform(-5, 5, 40)):
        _close(plant.dynamics(x, tau), sym.f(p, x, tau))


@pytest.mark.parametrize("p", _param_sets(3, seed=5), ids=lambda p: f"m1={p[0]:.3f}")
def test_energy_matches_lagrangian(sym, p):
    plant = pb.Pendubot(pb.PendubotParams.from_array(p))
    rng = np.random.default_rng(3)
    for x in _states(rng, 20):
        assert plant.energy(x) == pytest.approx(float(sym.energy(p, *x)), rel=1e-12, abs=1e-12)


def test_coriolis_matrix_makes_ddot_D_minus_2C_skew(plant):
    """Property of a Christoffel-symbol C: ``dD/dt - 2 C`` is skew-symmetric."""
    rng = np.random.default_rng(4)
    eps = 1e-6
    for x in _states(rng, 30):
        q, dq = x[:2], x[2:]
        dD = (plant.mass_matrix(q + eps * dq) - plant.mass_matrix(q - eps * dq)) / (2 * eps)
        N = dD - 2 * plant.coriolis(q, dq)
        scale = np.max(np.abs(dD)) + np.max(np.abs(plant.coriolis(q, dq)))
        assert np.max(np.abs(N + N.T)) < 1e-8 * scale
        # non-trivial: N itself is not zero whenever the elbow moves (h != 0)
        if abs(math.sin(q[1])) > 0.1 and np.max(np.abs(dq)) > 0.5:
            assert np.max(np.abs(N)) > 1e-3 * scale


# --- energy conservation with zero torque -----------------------------------------------------
def test_energy_conserved_by_rk4_of_dynamics(plant):
    """RK4 of ``Pendubot.dynamics`` with tau = 0: relative energy drift < 1e-8 over 2 s."""
    x = np.array([-math.pi / 2 + 0.8, 0.6, 1.0, -2.0])
    dt, n = 1e-3, 2000
    e0 = plant.energy(x)
    f = plant.dynamics
    drift = 0.0
    for _ in range(n):
        x = rk4_step(f, x, 0.0, dt)
        drift = max(drift, abs(plant.energy(x) - e0))
    scale = abs(e0) + 0.5 * 2.0  # energy scale: |E| plus a typical kinetic energy
    assert drift / scale < 1e-8
    # the motion is not trivial (the test would pass trivially at rest)
    assert np.max(np.abs(x[2:])) > 0.1


# The compiled RK4 step with zero torque (through simulate()) is checked in test_simulate.py:
# test_simulated_free_motion_conserves_energy_with_rk4.


# --- Jacobians, linearisation, regular form --------------------------------------------------
def test_jacobians_match_finite_differences(plant):
    rng = np.random.default_rng(6)
    for x, tau in zip(_states(rng, 25), rng.uniform(-3, 3, 25)):
        A, B = plant.jacobians(x, tau)
        h = 1e-6
        A_fd = np.column_stack([(plant.dynamics(x + h * e, tau) - plant.dynamics(x - h * e, tau))
                                / (2 * h) for e in np.eye(4)])
        B_fd = (plant.dynamics(x, tau + h) - plant.dynamics(x, tau - h)) / (2 * h)
        _close(A, A_fd, rtol=1e-6)
        _close(B[:, 0], B_fd, rtol=1e-6)


def test_viscous_friction_enters_the_dynamics_and_their_jacobians(plant):
    """``dynamics(x, tau, (b1, b2))`` is eq. (2) with the joint torques ``(tau - b1 dq1,
    -b2 dq2)`` (the plant of Imperfections), and its Jacobians match finite differences."""
    from pendubot.model.kernels import accelerations

    rng = np.random.default_rng(16)
    b = (0.03, 0.05)
    for x, tau in zip(_states(rng, 10), rng.uniform(-3, 3, 10)):
        dd = accelerations(plant.params.as_array(), *x, tau - b[0] * x[2], -b[1] * x[3])
        _close(plant.dynamics(x, tau, b)[2:], np.array(dd), rtol=1e-14)
        A, B = plant.jacobians(x, tau, b)
        h = 1e-6
        A_fd = np.column_stack([(plant.dynamics(x + h * e, tau, b)
                                 - plant.dynamics(x - h * e, tau, b)) / (2 * h)
                                for e in np.eye(4)])
        _close(A, A_fd, rtol=1e-6)
        assert np.array_equal(B, plant.jacobians(x, tau)[1])  # friction does not touch B


def test_elbow_friction_near_0_053_makes_the_upright_uncontrollable(plant):
    """A property of Table 1 (why no controller holds elbow friction near 0.05 N m s/rad):
    with viscous elbow friction b2, a pole of the upright linearisation meets the zero
    dynamics' unstable pole +sqrt(m2 lc2 g / D12) = 4.70 1/s (independent of b2), which is
    then uncontrollable (the PBH test) at b2 = 0.0532; the model's and a hand-written
    linearisation (M ddq + diag(0, b2) dq + dG/dq q = [tau, 0]) agree."""
    P = plant.params
    D12 = P.m2 * (P.lc2 ** 2 + P.l1 * P.lc2) + P.I2
    zero = math.sqrt(P.m2 * P.lc2 * P.g / D12)
    up = np.array([math.pi / 2, 0.0, 0.0, 0.0])

    def pbh(b2):  # smallest singular value of [A - zero I, B]
        A, B = plant.jacobians(up, 0.0, (0.0, b2))
        return np.linalg.svd(np.hstack([A - zero * np.eye(4), B]), compute_uv=False)[-1]

    grid = np.linspace(0.0, 0.1, 1001)
    worst = grid[int(np.argmin([pbh(b2) for b2 in grid]))]
    assert worst == pytest.approx(0.0532, abs=2e-4)
    assert pbh(worst) < 1e-3 * pbh(0.0) and pbh(0.01) > 0.3 * pbh(0.0)
    # the hand-written linearisation at the upright, at that friction
    D11 = P.m1 * P.lc1 ** 2 + P.m2 * (P.l1 ** 2 + P.lc2 ** 2 + 2 * P.l1 * P.lc2) + P.I1 + P.I2
    M = np.array([[D11, D12], [D12, P.m2 * P.lc2 ** 2 + P.I2]])
    Gq = -P.g * np.array([[P.m1 * P.lc1 + P.m2 * (P.l1 + P.lc2), P.m2 * P.lc2],
                          [P.m2 * P.lc2, P.m2 * P.lc2]])
    Mi = np.linalg.inv(M)
    A_hand = np.block([[np.zeros((2, 2)), np.eye(2)],
                       [-Mi @ Gq, -Mi @ np.diag([0.0, worst])]])
    _close(plant.jacobians(up, 0.0, (0.0, worst))[0], A_hand, rtol=1e-12)


@pytest.mark.parametrize("p", _param_sets(3, seed=7), ids=lambda p: f"m1={p[0]:.3f}")
def test_jacobians_match_sympy(sym, p):
    plant = pb.Pendubot(pb.PendubotParams.from_array(p))
    rng = np.random.default_rng(8)
    for x, tau in zip(_states(rng, 20), rng.uniform(-3, 3, 20)):
        A, B = plant.linearize(x, tau)
        assert A.shape == (4, 4) and B.shape == (4, 1)
        _close(A, np.array(sym.jac_x(p, *x, tau), float))
        _close(B, np.array(sym.jac_tau(p, *x, tau), float))


def test_linearize_with_gravity_feedforward_matches_sympy(sym, plant):
    """The plant each TS rule sees, ``dx = f(x, G1(q) + v)``, linearised in x (eq. (5))."""
    p = paper_params()
    for q1_deg in (20, 55, 90, 125, 160, -40, 210):
        x0 = np.array([math.radians(q1_deg), math.pi / 2 - math.radians(q1_deg), 0.0, 0.0])
        A, B = plant.linearize_with_gravity_feedforward(x0)
        _close(A, np.array(sym.jac_ff(p, *x0), float))
        _close(B, np.array(sym.jac_tau(p, *x0, 0.0), float))


def test_regular_form_reproduces_dynamics(plant, sym):
    """``ddq1 = g3 (tau + p3)`` and ``ddq2 = g4 (tau + p4)`` (section III-B) at any tau."""
    rng = np.random.default_rng(9)
    p = paper_params()
    for x in _states(rng, 30):
        if abs(plant.mass_matrix(x[:2])[0, 1]) < 1e-3:
            continue  # p4 divides by D12
        g3, g4, p3, p4 = plant.regular_form(x)
        for tau in (-3.0, 0.0, 2.5):
            ref = sym.f(p, x, tau)
            _close(g3 * (tau + p3), ref[2])
            _close(g4 * (tau + p4), ref[3])
        D = np.array(sym.D(p, *x[:2]), float)
        assert g3 == pytest.approx(D[1, 1] / np.linalg.det(D), rel=1e-10)
        assert g4 == pytest.approx(-D[0, 1] / np.linalg.det(D), rel=1e-10)


# --- parameters ------------------------------------------------------------------------------
def test_params_default_is_table_1():
    assert np.array_equal(pb.PendubotParams().as_array(), paper_params())
    assert PARAM_FIELDS == ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g")


@pytest.mark.parametrize("field", PARAM_FIELDS)
@pytest.mark.parametrize("bad", [0, 0.0, -1.0, float("nan"), float("inf"), -float("inf"),
                                 "abc", None, True, [1.0]])
def test_params_refuse_bad_value_naming_field(field, bad):
    with pytest.raises(pb.PendubotError, match=rf"\b{field}\b"):
        pb.PendubotParams(**{field: bad})


def test_params_refuse_lc1_beyond_l1():
    with pytest.raises(pb.PendubotError, match="lc1"):
        pb.PendubotParams(l1=0.2, lc1=0.25)
    assert pb.PendubotParams(l1=0.2, lc1=0.2).lc1 == 0.2  # lc1 = l1 is allowed


def test_params_are_frozen_and_replace_validates():
    p = pb.PendubotParams()
    with pytest.raises(AttributeError):
        p.m1 = 1.0  # type: ignore[misc]
    assert p.replace(m1=1.5).m1 == 1.5
    with pytest.raises(pb.PendubotError, match="m2"):
        p.replace(m2=-1.0)
    with pytest.raises(pb.PendubotError, match="mass"):
        p.replace(mass=1.0)


def test_params_from_toml(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("m1 = 1.25\nlc2 = 0.2\n")
    p = pb.PendubotParams.from_toml(f)
    assert p.m1 == 1.25 and p.lc2 == 0.2
    assert p.m2 == pb.PendubotParams().m2  # missing keys keep Table 1


def test_params_from_toml_refuses_unknown_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("m1 = 1.0\nlength = 2.0\n")
    with pytest.raises(pb.PendubotError, match="length"):
        pb.PendubotParams.from_toml(f)


@pytest.mark.parametrize("text,match", [("m1 = = 2\n", "TOML"), ('m1 = "heavy"\n', "m1"),
                                        ("m2 = -0.3\n", "m2")])
def test_params_from_toml_refuses_bad_file(tmp_path, text, match):
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(pb.PendubotError, match=match):
        pb.PendubotParams.from_toml(f)


def test_params_from_toml_refuses_missing_file(tmp_path):
    with pytest.raises(pb.PendubotError, match="not found"):
        pb.PendubotParams.from_toml(tmp_path / "absent.toml")


def test_smooth_sign_is_tanh_with_its_saturation():
    # the Coulomb friction's tanh: +-1 where tanh is +-1 exactly, fdlibm's tanh elsewhere
    # (tests/test_trig.py: as accurate as the C library's)
    import numba

    from pendubot.model.hyperbolic import TANH_ONE_FROM, tanh
    from pendubot.model.kernels import smooth_sign

    @numba.njit
    def both(xs, a, b):
        for i in range(xs.size):
            a[i] = smooth_sign(xs[i])
            b[i] = tanh(xs[i])

    rng = np.random.default_rng(4)
    edge = np.nextafter(TANH_ONE_FROM, 0.0)
    xs = np.concatenate([np.linspace(-40.0, 40.0, 200_001), rng.normal(0.0, 15.0, 100_000),
                         [edge, -edge, TANH_ONE_FROM, -TANH_ONE_FROM, 1e300, -1e300,
                          np.inf, -np.inf, 0.0, -0.0, 5e-324, np.nan]])
    a, b = np.empty_like(xs), np.empty_like(xs)
    both(xs, a, b)
    assert a.tobytes() == b.tobytes()  # the saturation changes nothing: tanh is +-1 there
    assert math.tanh(edge) == 1.0 and np.all(np.abs(a[np.abs(xs) >= TANH_ONE_FROM]) == 1.0)
