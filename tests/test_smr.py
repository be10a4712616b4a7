"""The sliding-mode regulator: a surface on the whole state error, q1 bounded.

Reference quantities come from the independent sympy model of ``reference_impl`` (``D``, the
dynamics) and from finite differences; the design data (rule gains ``k_i``, Francis
solutions, the orbit's Fourier coefficients) are inputs to those independent formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.control import sliding_mode_regulator as smr_mod
from pendubot.control.sliding_mode_regulator import (SlidingModeRegulator, input_direction,
                                                     orbit_steady_state, sliding_surface_vector)
from reference_impl import paper_params, random_params, ts_membership

EPS = 1e-6  # central-difference step for ds/dt


@pytest.fixture(scope="module")
def smr(plant):
    return SlidingModeRegulator.paper(plant)


@pytest.fixture(scope="module")
def smr_francis(plant):
    return SlidingModeRegulator.paper(plant, steady_state="francis")


# --- independent NumPy evaluation of the surface --------------------------------------------
def _b(sym, p, q2):
    """Input direction ``D^-1 [1, 0]^T`` from the sympy model, shape (2,)."""
    return np.linalg.solve(np.array(sym.D(p, 0.0, q2), dtype=float), [1.0, 0.0])


def _mu(design, q1):
    """Normalised memberships (nearest rule outside every support)."""
    M = ts_membership(design.breakpoints, q1)
    if M.sum() == 0.0:
        M = np.zeros(len(design.rules))
        M[int(np.argmin([abs(q1 - r.x0[0]) for r in design.rules]))] = 1.0
    return M / M.sum()


def _x_ss(design, x, w):
    if design.orbit is not None:
        return design.orbit.state(math.atan2(w[1], w[2]))  # w = [1, sin psi, cos psi]
    mu = _mu(design, x[0])
    return sum(m * (r.x0 + r.Pi @ w) for m, r in zip(mu, design.rules))


def _s(design, sym, p, x, w):
    """``s = lambda(q1, q2)^T (x - x_ss)``, ``lambda = [k1, k2, k3 b_perp + b / |b|^2]``."""
    k = _mu(design, x[0]) @ np.array([r.k for r in design.rules])
    g3, g4 = _b(sym, p, x[1])
    nb = g3 * g3 + g4 * g4
    lam = np.array([k[0], k[1], k[2] * g4 + g3 / nb, -k[2] * g3 + g4 / nb])
    return float(lam @ (x - _x_ss(design, x, w)))


def _sdot(design, sym, p, x, w, u, S):
    """ds/dt along the plant ``f(x, u)`` (sympy) and the exosystem, by central differences."""
    fx = sym.f(p, x, u)
    fw = S @ w
    return (_s(design, sym, p, x + EPS * fx, w + EPS * fw)
            - _s(design, sym, p, x - EPS * fx, w - EPS * fw)) / (2 * EPS)


def _samples(design, rng, n):
    """States around the steady state, away from membership breakpoints (kinks of mu)."""
    out = []
    a = design.breakpoints
    while len(out) < n:
        psi = rng.uniform(0, 2 * math.pi)
        w = np.array([1.0, math.sin(psi), math.cos(psi)])
        x = np.array([rng.uniform(0.3, 2.8), math.sin(psi) + rng.uniform(-0.5, 0.5),
                      rng.uniform(-3, 3), rng.uniform(-3, 3)])
        if np.min(np.abs(x[0] - a)) > 1e-3:
            out.append((x, w))
    return out


# --- design ---------------------------------------------------------------------------------
def test_each_rule_places_the_sliding_poles(smr):
    """Non-zero eigenvalues of ``(I - B (lambda^T B)^-1 lambda^T) A`` are the chosen poles."""
    want = np.sort(np.asarray(smr.poles))
    for r in smr.rules:
        lam = r.lam.reshape(1, 4)
        assert (lam @ r.B).item() == pytest.approx(1.0, rel=1e-12)
        P = np.eye(4) - r.B @ lam / (lam @ r.B).item()
        ev = np.linalg.eigvals(P @ r.A)
        ev = ev[np.argsort(np.abs(ev))]
        assert abs(ev[0]) < 1e-6  # the direction B leaves the surface
        assert np.allclose(np.sort(ev[1:].real), want, rtol=1e-6)
        assert np.allclose(ev[1:].imag, 0.0, atol=1e-6)


def test_surface_vector_at_rest_is_the_linear_design(smr, sym):
    """At an operating point at rest, lambda(q1, q2) equals rule i's linear lambda_i."""
    for r in smr.rules:
        assert np.allclose(smr.surface_vector(r.x0), r.lam, rtol=1e-9, atol=1e-12)


def test_input_gain_is_one_over_the_operating_region(smr, sym):
    p = paper_params()
    lo, hi = smr.input_gain_range
    assert lo == pytest.approx(1.0, abs=1e-9) and hi == pytest.approx(1.0, abs=1e-9)
    rng = np.random.default_rng(3)
    for q1, q2 in zip(rng.uniform(-0.3, 3.4, 30), rng.uniform(-math.pi, math.pi, 30)):
        lam = smr.surface_vector([q1, q2, 0.0, 0.0])
        assert lam[2:] @ _b(sym, p, q2) == pytest.approx(1.0, rel=1e-9)


def test_too_small_input_gain_is_refused_with_the_reason(plant, monkeypatch):
    monkeypatch.setattr(smr_mod, "MIN_INPUT_GAIN", 1.5)
    with pytest.raises(pb.PendubotError, match=r"input gain lambda\^T B\(x\).*falls to"):
        SlidingModeRegulator.paper(plant)


def test_input_direction_derivative_matches_finite_differences(sym):
    p = paper_params()
    for q2 in np.linspace(-3.0, 3.0, 13):
        g3, g4, dg3, dg4 = input_direction(p, q2)
        assert np.allclose([g3, g4], _b(sym, p, q2), rtol=1e-10)
        fd = (_b(sym, p, q2 + 1e-6) - _b(sym, p, q2 - 1e-6)) / 2e-6
        assert np.allclose([dg3, dg4], fd, rtol=1e-6, atol=1e-6)


def test_compiled_orbit_steady_state_matches_the_orbit(smr):
    """``q1*``, ``dq1*``, ``ddq1*`` of the law's layout against the orbit's own series."""
    o = smr.orbit
    theta = smr.law_params()
    i_s, i_c = int(theta[17]), int(theta[18])
    for psi in np.linspace(0.1, 6.2, 9):
        w = np.zeros(smr.reference.nw)
        w[i_s], w[i_c] = 0.7 * math.sin(psi), 0.7 * math.cos(psi)
        ss = orbit_steady_state(theta, w)
        assert (ss[0], ss[2], ss[10]) == pytest.approx(
            (o.q1(psi), o.q1(psi, 1), o.q1(psi, 2)), rel=1e-10, abs=1e-10)


# --- the law ---------------------------------------------------------------------------------
@pytest.mark.parametrize("steady", ["orbit", "francis"])
@pytest.mark.parametrize("switching", ["sat", "sign", "tanh"])
def test_compiled_law_equals_numpy_evaluation(plant, sym, steady, switching):
    """``u = (-F - kappa s - eta psi(s)) / G`` with F, G from finite differences of s."""
    design = SlidingModeRegulator.paper(plant, steady_state=steady, switching=switching)
    p = paper_params()
    S = design.reference.S
    for x, w in _samples(design, np.random.default_rng(5), 15):
        s = _s(design, sym, p, x, w)
        F = _sdot(design, sym, p, x, w, 0.0, S)
        G = _sdot(design, sym, p, x, w, 1.0, S) - F
        psi = {"sat": np.clip(s / design.phi, -1, 1), "sign": np.sign(s),
               "tanh": math.tanh(s / design.phi)}[switching]
        want = (-F - design.kappa * s - design.eta * psi) / G
        assert design.sliding_variable(x, w) == pytest.approx(s, rel=1e-9, abs=1e-12)
        assert design.control(0.0, x, w) == pytest.approx(want, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("steady", ["orbit", "francis"])
def test_sliding_condition_holds_off_the_surface(plant, sym, steady):
    """On the plant's dynamics ``ds/dt = -kappa s - eta sat(s / phi)``: ``s ds/dt < 0``."""
    design = SlidingModeRegulator.paper(plant, steady_state=steady)
    S = design.reference.S
    n_out = 0
    for x, w in _samples(design, np.random.default_rng(7), 40):
        u = design.control(0.0, x, w)
        s = design.sliding_variable(x, w)
        fx, fw = plant.dynamics(x, u), S @ w
        sdot = (design.sliding_variable(x + EPS * fx, w + EPS * fw)
                - design.sliding_variable(x - EPS * fx, w - EPS * fw)) / (2 * EPS)
        want = -design.kappa * s - design.eta * np.clip(s / design.phi, -1, 1)
        assert sdot == pytest.approx(want, rel=1e-5, abs=1e-5)
        if abs(s) > design.phi:
            n_out += 1
            assert s * sdot < 0
    assert n_out >= 20  # most sample states lie outside the boundary layer


def test_super_twisting_variant(plant):
    design = SlidingModeRegulator.paper(plant, switching="super-twisting")
    assert design.st_L == pytest.approx(design.eta / 0.1)
    x = np.array([1.5, 0.2, 0.3, -0.4])
    w = np.array([1.0, 0.3, math.sqrt(1 - 0.09)])
    z = np.array([0.5, 0.0, 0.0, 0.0])
    s = design.sliding_variable(x, w)
    design.control(0.0, x, w, z, 1e-3)
    assert z[0] == pytest.approx(0.5 - 1e-3 * 1.1 * design.st_L * np.sign(s))
    res = pb.simulate(plant, design, duration=20.0, dt=2e-4, disturbance=pb.Disturbance.paper())
    m = res.metrics()
    assert m["status"] == "ok" and m["mean_abs_error"] <= 0.02
    assert 0.4 < m["q1_min"] and m["q1_max"] < 2.8


# --- closed loop -----------------------------------------------------------------------------
def _q1_bounded(m, orbit, margin=0.1):
    """q1 stays within the steady-state orbit's range plus a margin."""
    q = orbit.q1(np.linspace(0, 2 * math.pi, 721))
    return q.min() - margin <= m["q1_min"] and m["q1_max"] <= q.max() + margin


def test_paper_scenario_60_s_ok_with_q1_bounded(plant, smr):
    m = pb.simulate(plant, smr, duration=60.0, dt=2e-4, record_every=100).metrics()
    assert m["status"] == "ok"
    assert _q1_bounded(m, smr.orbit)
    assert m["mean_abs_error_second_half"] < 1e-3


@pytest.mark.parametrize("disturbance", [None, "paper"])
def test_mean_error_over_20_s_within_target(plant, smr, disturbance):
    dist = pb.Disturbance.paper() if disturbance else None
    fine = pb.simulate(plant, smr, duration=20.0, dt=5e-5, disturbance=dist,
                       record_every=100).metrics()
    assert fine["status"] == "ok"
    assert fine["mean_abs_error"] <= 0.02
    assert _q1_bounded(fine, smr.orbit)
    # the coarser step used by the other tests gives the same result
    coarse = pb.simulate(plant, smr, duration=20.0, dt=2e-4, disturbance=dist).metrics()
    assert coarse["mean_abs_error"] == pytest.approx(fine["mean_abs_error"], rel=0.05)


def test_paper_disturbance_is_rejected_quickly(plant, smr):
    res = pb.simulate(plant, smr, duration=10.0, dt=2e-4, disturbance=pb.Disturbance.paper())
    e = np.abs(res.error)
    assert np.max(e[(res.t > 4.0) & (res.t < 4.3)]) > 1e-3  # the pulse is felt ...
    assert np.max(e[(res.t > 5.0) & (res.t < 8.0)]) < 1e-3  # ... and gone within 0.8 s


@pytest.mark.parametrize("amplitude,period", [(1.0, 3.0), (1.0, 10.0), (0.3, 3.0), (0.6, 7.0)])
def test_other_sine_references(plant, amplitude, period):
    ref = pb.Exosystem.sine(amplitude, 2 * math.pi / period)
    design = SlidingModeRegulator.paper(plant, ref)
    m = pb.simulate(plant, design, duration=20.0, dt=2e-4,
                    disturbance=pb.Disturbance.paper()).metrics()
    assert m["status"] == "ok"
    assert m["mean_abs_error"] <= 0.02
    assert _q1_bounded(m, design.orbit)


def test_plant_ten_percent_off_the_model(plant, smr):
    off = pb.Pendubot(plant.params.scaled({"m1": 1.1, "m2": 1.1, "I1": 1.1, "I2": 1.1}))
    m = pb.simulate(off, smr, duration=20.0, dt=2e-4).metrics()
    assert m["status"] == "ok"
    assert m["mean_abs_error"] <= 0.02
    assert _q1_bounded(m, smr.orbit)


def test_other_parameter_sets_work_or_are_refused_with_a_reason():
    rng = np.random.default_rng(1)
    n_ok = n_refused = 0
    for _ in range(6):
        P = pb.Pendubot(pb.PendubotParams.from_array(random_params(rng)))
        try:
            design = SlidingModeRegulator.paper(P)
        except pb.PendubotError as exc:
            assert "periodic" in str(exc) and "francis" in str(exc)
            n_refused += 1
            continue
        m = pb.simulate(P, design, duration=20.0, dt=1e-4).metrics()
        assert m["status"] == "ok"
        assert m["mean_abs_error"] <= 0.02
        assert _q1_bounded(m, design.orbit)
        n_ok += 1
    assert n_ok >= 3  # the check is not vacuous


def test_francis_steady_state_keeps_q1_bounded(plant, smr_francis):
    """The blended Francis steady state: bounded q1, but a larger q2 error (documented)."""
    m = pb.simulate(plant, smr_francis, duration=20.0, dt=2e-4).metrics()
    assert m["status"] == "ok"
    assert 0.4 < m["q1_min"] and m["q1_max"] < 2.8
    assert m["mean_abs_error"] < 0.05


def test_paper_sm_law_runs_away_where_the_regulator_does_not(plant, smr):
    """Contrast: the paper's q2-only surface lets q1 leave any bounded range."""
    smc = pb.SlidingModeController.paper(plant)
    m = pb.simulate(plant, smc, duration=6.0, dt=5e-5, record_every=100).metrics()
    assert not _q1_bounded(m, smr.orbit, margin=1.0)


# --- bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs,match", [
    (dict(poles=(-1.0, -2.0, 3.0)), "negative real parts"),
    (dict(poles=(-1.0, -2.0)), "poles"),
    (dict(kappa=0.0), "kappa"),
    (dict(eta=-1.0), "eta"),
    (dict(phi=0.0), "phi"),
    (dict(switching="bang"), "unknown switching"),
    (dict(steady_state="exact"), "unknown steady state"),
])
def test_bad_options_are_refused(plant, kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        SlidingModeRegulator.paper(plant, **kwargs)


def test_surface_vector_refuses_an_input_on_the_positions():
    with pytest.raises(pb.PendubotError, match="accelerations only"):
        sliding_surface_vector(np.eye(4), np.array([[1.0], [0.0], [1.0], [0.0]]),
                               (-1.0, -2.0, -3.0))


def test_describe_lists_the_design(smr):
    text = smr.describe()
    for part in ("periodic orbit", "sliding poles", "input gain", "rule 5", "kappa = 20"):
        assert part in text
    assert smr.NAME == "smr" and type(smr).LAW is pb.control.sliding_mode_regulator.smr_law
