"""The exact nonlinear output regulator: its periodic orbit (checked against the sympy model),
its compiled law (against a NumPy evaluation), and its closed loop (its tracking targets)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

import pendubot as pb
from pendubot.control.exact import ExactRegulator
from pendubot.control.orbit import find_periodic_orbit
from batch_checks import assert_packs_equal_one_by_one
from reference_impl import paper_params

OTHER = pb.PendubotParams(m1=1.2, m2=0.5, l1=0.3, lc1=0.15, lc2=0.2, I1=0.01, I2=0.006)


@pytest.fixture(scope="module")
def exact_paper(plant) -> ExactRegulator:
    return ExactRegulator.paper(plant)


def _mass(sym, p, q1, q2):
    """``D(q)`` of the sympy model broadcast to the shape of ``q2``: shape (2, 2) + q2.shape."""
    shape = np.shape(q2)
    return np.array([[np.broadcast_to(np.asarray(v, dtype=float), shape) for v in row]
                     for row in sym.D(p, q1, q2)])


def _zero_dynamics_rhs(sym, p, y, dy, ddy):
    """``d(q1, dq1)/dt`` from the second row of eq. (1) with ``q2 = y(t)`` (sympy model)."""
    def rhs(t, z):
        q1, dq1 = z
        D = np.array(sym.D(p, q1, y(t)), dtype=float)
        _, C2 = sym.Cdq(p, q1, y(t), dq1, dy(t))
        _, G2 = sym.G(p, q1, y(t))
        return [dq1, -(D[1, 1] * ddy(t) + C2 + G2) / D[0, 1]]
    return rhs


# --- the periodic orbit ----------------------------------------------------------------------
def test_orbit_satisfies_the_zero_dynamics_spectrally(exact_paper, sym):
    """Residual of row 2 of eq. (1), with ddq1 from an FFT derivative of sampled q1*(psi)."""
    o = exact_paper.orbit
    m = 256
    psi = 2 * math.pi * np.arange(m) / m
    q1 = o.q1(psi)
    k = np.fft.rfftfreq(m, 1.0 / m)  # harmonic numbers
    F = np.fft.rfft(q1)
    dq1 = np.fft.irfft(1j * k * o.omega * F, m)
    ddq1 = np.fft.irfft(-(k * o.omega) ** 2 * F, m)
    a = 2 * math.pi / 5
    y, dy, ddy = np.sin(psi), a * np.cos(psi), -a * a * np.sin(psi)  # paper reference
    p = paper_params()
    D = _mass(sym, p, q1, y)
    _, C2 = sym.Cdq(p, q1, y, dq1, dy)
    _, G2 = sym.G(p, q1, y)
    res = D[1, 0] * ddq1 + D[1, 1] * ddy + C2 + G2
    assert np.max(np.abs(res)) < 1e-8
    # the description of the orbit: q1 swings roughly between 0.6 and 2.55 rad
    assert 0.55 < q1.min() < 0.65 and 2.5 < q1.max() < 2.6


def test_orbit_is_a_solution_of_the_initial_value_problem(exact_paper, sym):
    """Integrate the (unstable) zero dynamics from the orbit's state at t = 0 for 1 s."""
    o = exact_paper.orbit
    a = o.omega
    rhs = _zero_dynamics_rhs(sym, paper_params(), lambda t: math.sin(a * t),
                             lambda t: a * math.cos(a * t), lambda t: -a * a * math.sin(a * t))
    z0 = [float(o.q1(o.phase(0.0))), float(o.q1(o.phase(0.0), 1))]
    t = np.linspace(0.0, 1.0, 11)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, 1.0), z0, t_eval=t, rtol=1e-12, atol=1e-12,
                                    method="DOP853")
    np.testing.assert_allclose(sol.y[0], o.q1(o.phase(t)), atol=1e-6)
    np.testing.assert_allclose(sol.y[1], o.q1(o.phase(t), 1), atol=1e-5)


def test_feedforward_is_the_first_row_of_eq_1(exact_paper, sym):
    o = exact_paper.orbit
    psi = np.linspace(0.0, 2 * math.pi, 37)
    x = o.state(psi)
    ddq1 = o.q1(psi, 2)
    a = o.omega
    p = paper_params()
    D = _mass(sym, p, x[:, 0], x[:, 1])
    C1, _ = sym.Cdq(p, x[:, 0], x[:, 1], x[:, 2], x[:, 3])
    G1, _ = sym.G(p, x[:, 0], x[:, 1])
    u = D[0, 0] * ddq1 + D[0, 1] * (-a * a * np.sin(psi)) + C1 + G1
    np.testing.assert_allclose(o.feedforward(psi), u, rtol=1e-10, atol=1e-10)


# --- the compiled law --------------------------------------------------------------------------
def _law_numpy(sym, design, x, w):
    """``u*(psi) - K(psi) (x - x*(psi))`` from the design's coefficients, in NumPy."""
    o = design.orbit
    a = o.omega
    psi = math.atan2(w[1], w[2])  # w2 = r sin psi, w3 = r cos psi (paper exosystem)
    k_amp = design.reference.Q[1]
    nq = (o.coeffs.size - 1) // 2
    kq = np.arange(1, nq + 1)
    ca, cb = o.coeffs[1:nq + 1], o.coeffs[nq + 1:]
    q1 = o.coeffs[0] + np.sum(ca * np.cos(kq * psi) + cb * np.sin(kq * psi))
    dq1 = a * np.sum(kq * (cb * np.cos(kq * psi) - ca * np.sin(kq * psi)))
    ddq1 = -a * a * np.sum(kq ** 2 * (ca * np.cos(kq * psi) + cb * np.sin(kq * psi)))
    q2, dq2, ddq2 = k_amp * w[1], k_amp * a * w[2], -k_amp * a * a * w[1]
    nk = (design.K_coeffs.shape[1] - 1) // 2
    kk = np.arange(1, nk + 1)
    K = np.array([c[0] + np.sum(c[1:nk + 1] * np.cos(kk * psi) + c[nk + 1:] * np.sin(kk * psi))
                  for c in design.K_coeffs])
    p = paper_params()
    D = np.array(sym.D(p, q1, q2), dtype=float)
    C1, _ = sym.Cdq(p, q1, q2, dq1, dq2)
    G1, _ = sym.G(p, q1, q2)
    u_ff = D[0, 0] * ddq1 + D[0, 1] * ddq2 + C1 + G1
    return u_ff - K @ (np.asarray(x) - np.array([q1, q2, dq1, dq2]))


def test_compiled_law_equals_numpy_evaluation(exact_paper, sym):
    rng = np.random.default_rng(7)
    for _ in range(25):
        ang = rng.uniform(-math.pi, math.pi)
        w = np.array([1.0, math.sin(ang), math.cos(ang)])  # on the exosystem's circle
        x = np.array([rng.uniform(0.3, 2.8), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3),
                      rng.uniform(-3, 3)])
        u = exact_paper.control(0.0, x, w)
        ref = _law_numpy(sym, exact_paper, x, w)
        assert u == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_the_laws_feedforward_series_is_the_inverse_dynamics_along_the_orbit(exact_paper):
    # the law evaluates u*(psi) as a Fourier series fitted at design time; the inspection
    # method evaluates eq. (1) along the orbit's series: equal on a fine grid of phases
    t = np.linspace(0.0, exact_paper.orbit.period, 2001)
    _, u_inverse = exact_paper.steady_state(t)
    x_ss, _ = exact_paper.steady_state(t)
    ref = exact_paper.reference
    u_law = np.array([exact_paper.control(ti, xi, ref.w(ti)) for ti, xi in zip(t, x_ss)])
    assert np.max(np.abs(u_law - u_inverse)) < 1e-10 * max(1.0, np.max(np.abs(u_inverse)))
    c = exact_paper.feedforward_coeffs()
    n = (c.size - 1) // 2
    assert n <= exact_paper.law_params()[12]  # every harmonic kept is in the law


def test_law_on_the_orbit_is_the_feedforward(exact_paper):
    t = 1.234
    x_ss, u_ss = exact_paper.steady_state(t)
    assert exact_paper.control(t, x_ss) == pytest.approx(float(u_ss), abs=1e-9)


# --- closed loop (tracking targets) --------------------------------------------------------------
def test_paper_scenario_tracks_to_a_milliradian_with_q1_bounded(plant, exact_paper):
    r = pb.simulate(plant, exact_paper, duration=20.0, dt=1e-4, record_every=10)
    m = r.metrics()
    assert m["status"] == "ok"
    assert m["mean_abs_error_second_half"] <= 1e-3  # last 10 s of a 20 s run
    late = r.t >= 10.0
    assert np.mean(np.abs(r.error[late])) <= 1e-3
    q1 = exact_paper.orbit.q1(np.linspace(0, 2 * math.pi, 721))
    margin = 0.1
    assert q1.min() - margin <= m["q1_min"] and m["q1_max"] <= q1.max() + margin


def test_starting_on_the_orbit_stays_on_it(plant, exact_paper):
    """The feed-forward alone carries the run: from x*(0) the error never grows."""
    x0, _ = exact_paper.steady_state(0.0)
    r = pb.simulate(plant, exact_paper, duration=2.0, dt=1e-4, x0=x0)
    assert r.metrics()["max_abs_error"] < 1e-4


def test_plant_ten_percent_off_the_model_still_runs(plant, exact_paper):
    off = pb.Pendubot(plant.params.scaled({"m1": 1.1, "m2": 1.1}))
    r = pb.simulate(off, exact_paper, duration=20.0, dt=2e-4)
    m = r.metrics()
    assert m["status"] == "ok"
    q1 = exact_paper.orbit.q1(np.linspace(0, 2 * math.pi, 721))
    assert q1.min() - 0.2 <= m["q1_min"] and m["q1_max"] <= q1.max() + 0.2
    assert m["mean_abs_error_second_half"] < 0.02


@pytest.mark.parametrize("amplitude,period,params", [
    (1.0, 3.0, pb.PendubotParams()),
    (0.5, 3.0, pb.PendubotParams()),
    (1.0, 10.0, pb.PendubotParams()),
    (1.0, 5.0, OTHER),
], ids=["1rad-3s", "0.5rad-3s", "1rad-10s", "other-params"])
def test_other_references_and_parameters(amplitude, period, params):
    plant = pb.Pendubot(params)
    ref = pb.Exosystem.sine(amplitude, 2 * math.pi / period)
    design = ExactRegulator.paper(plant, ref)
    assert np.all(np.abs(design.floquet) < 1.0)
    r = pb.simulate(plant, design, duration=2 * period, dt=2e-4)
    m = r.metrics()
    assert m["status"] == "ok"
    assert m["mean_abs_error_second_half"] <= 1e-3


def test_references_without_an_orbit_are_refused():
    plant = pb.Pendubot()
    # D12 = m2 (lc2^2 + l1 lc2 cos q2) + I2 vanishes at cos q2 = -(m2 lc2^2 + I2) / (m2 l1 lc2)
    long_arm = pb.Pendubot(pb.PendubotParams(l1=0.4, I2=0.001))
    with pytest.raises(pb.PendubotError, match="D12 vanishes"):
        ExactRegulator.paper(long_arm, pb.Exosystem.sine(2.2, 2 * math.pi / 5))
    with pytest.raises(pb.PendubotError, match="no periodic solution"):
        find_periodic_orbit(plant, pb.Exosystem.sine(1.0), max_harmonics=2)
    with pytest.raises(pb.PendubotError, match="no periodic solution.*amplitude 4 rad"):
        ExactRegulator.paper(plant, pb.Exosystem.sine(4.0))  # elbow swung past pi
    with pytest.raises(pb.PendubotError, match="single-frequency"):  # the misprinted S (cosh)
        ExactRegulator.paper(plant, pb.Exosystem(S=[[0, 0, 0], [0, 0, 1], [0, 1, 0]],
                                                 Q=[0, 1, 0], w0=[1, 0, 1]))
    with pytest.raises(pb.PendubotError, match="constant"):
        ExactRegulator.paper(plant, pb.Exosystem(S=pb.Exosystem.sine().S, Q=[0, 1, 0],
                                                 w0=[1, 0, 0]))


def test_bad_weights_are_refused(plant):
    with pytest.raises(pb.PendubotError, match="semi-definite"):
        ExactRegulator.paper(plant, Q=(-1.0, 1.0, 1.0, 1.0))
    with pytest.raises(pb.PendubotError, match="R"):
        ExactRegulator.paper(plant, R=0.0)
    with pytest.raises(pb.PendubotError, match="shape"):
        ExactRegulator.paper(plant, Q=(1.0, 1.0))


def test_phase_shifted_reference_with_offset(plant):
    """A supported exosystem other than the paper's: y = 0.2 + 0.5 cos(a t)."""
    a = 2 * math.pi / 5
    ref = pb.Exosystem(S=[[0, 0, 0], [0, 0, a], [0, -a, 0]], Q=[0.2, 0.5, 0.0], w0=[1, 1, 0])
    design = ExactRegulator.paper(plant, ref)
    t = np.linspace(0.0, 5.0, 11)
    x_ss, _ = design.steady_state(t)
    np.testing.assert_allclose(x_ss[:, 1], 0.2 + 0.5 * np.cos(a * t), atol=1e-12)
    r = pb.simulate(plant, design, duration=10.0, dt=2e-4)
    assert r.ok and r.metrics()["mean_abs_error_second_half"] <= 1e-3


def test_describe_lists_orbit_gains_and_floquet(exact_paper):
    text = exact_paper.describe()
    assert "periodic orbit" in text and "Floquet" in text
    assert f"{exact_paper.orbit.harmonics} harmonics" in text


def test_friction_compensation_keeps_the_accuracy_with_elbow_friction():
    """With the plant's elbow friction (0.02 N m s/rad) known to the design, the orbit solves
    (Z) with friction and the regulator tracks as without friction (second half 1.1e-5 rad
    measured); designed without it, the same plant diverges."""
    plant = pb.Pendubot()
    imp = pb.Imperfections(viscous_friction=(0.0, 0.02))
    comp = ExactRegulator.paper(plant, friction=(0.0, 0.02))
    o = comp.orbit
    assert o.friction == (0.0, 0.02) and o.residual < 1e-9
    psi = np.linspace(0.0, 2 * math.pi, 97)
    assert np.max(np.abs(o.torques(psi)[:, 1])) < 1e-9  # (Z) with + b2 dy holds on the orbit
    x0 = comp.steady_state(0.0)[0]
    r = pb.simulate(plant, comp, duration=20.0, x0=x0, imperfections=imp)
    assert r.status == "ok" and r.metrics()["mean_abs_error_second_half"] < 1e-4
    plain = ExactRegulator.paper(plant)
    assert pb.simulate(plant, plain, duration=20.0, x0=x0, imperfections=imp).status == "diverged"


@pytest.mark.parametrize("R", [1.0, 100.0])
def test_friction_compensation_holds_elbow_friction_of_0_05(R):
    """Elbow friction 0.05 N m s/rad, 6 % below where the upright loses controllability
    (0.0532), known to the design: the periodic LQR has a periodic solution (with ``R = 1``
    only to the integrator's accuracy, :data:`~pendubot.control.periodic_lqr.PERIODIC_FLOOR`;
    peak gains of some 1.7e4), and the loop started on the orbit tracks as it does without
    friction (about 3e-5 rad measured, also sampled at 1 kHz), inside the torque bound."""
    plant = pb.Pendubot()
    comp = ExactRegulator.paper(plant, friction=(0.0, 0.05), R=R)
    assert comp.orbit.friction == (0.0, 0.05)
    x0 = comp.steady_state(0.0)[0]
    for rate, bound in ((None, 1e-4), (1000.0, 1e-3)):
        imp = pb.Imperfections(viscous_friction=(0.0, 0.05), controller_rate=rate)
        r = pb.simulate(plant, comp, duration=20.0, x0=x0, imperfections=imp)
        assert r.status == "ok" and r.metrics()["mean_abs_error_second_half"] < bound
        assert np.max(np.abs(r.tau)) < 10.0  # the robustness rule's torque bound


def test_friction_must_be_non_negative_numbers():
    with pytest.raises(pb.PendubotError, match="friction b2"):
        ExactRegulator.paper(friction=(0.0, -0.1))
    with pytest.raises(pb.PendubotError, match="one value or two"):
        ExactRegulator.paper(friction=(0.0, 0.1, 0.2))


# -- the internal model (robust output regulation) ------------------------------------------------
@pytest.fixture(scope="module")
def exact_im(plant) -> ExactRegulator:
    return ExactRegulator.paper(plant, R=1000.0, internal_model=100.0)


def test_internal_model_design_is_the_augmented_loop_and_stable(exact_im):
    from pendubot.control.exact import exact_im_law

    assert exact_im.Kz_coeffs.shape[0] == 3 and exact_im.internal_model == 100.0
    assert exact_im.floquet.shape == (7,) and np.all(np.abs(exact_im.floquet) < 1.0)
    assert exact_im.law_functions() == (exact_im_law, None)  # per-run state: no lane law
    assert "internal model" in exact_im.describe()


def test_internal_model_law_equals_numpy_evaluation_and_steps_its_state(exact_im, sym):
    rng = np.random.default_rng(11)
    o = exact_im.orbit
    nk = (exact_im.Kz_coeffs.shape[1] - 1) // 2
    kk = np.arange(1, nk + 1)
    h = 1e-3
    for _ in range(10):
        ang = rng.uniform(-math.pi, math.pi)
        w = np.array([1.0, math.sin(ang), math.cos(ang)])
        x = np.array([rng.uniform(0.3, 2.8), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3),
                      rng.uniform(-3, 3)])
        z = rng.normal(size=4)
        z0 = z.copy()
        u = exact_im.control(0.0, x, w, z, h)
        psi = math.atan2(w[1], w[2])
        Kz = np.array([c[0] + np.sum(c[1:nk + 1] * np.cos(kk * psi) + c[nk + 1:] * np.sin(kk * psi))
                       for c in exact_im.Kz_coeffs])
        ref = _law_numpy(sym, exact_im, x, w) - Kz @ z0[:3]
        assert u == pytest.approx(ref, rel=1e-9, abs=1e-9)
        e = x[1] - exact_im.reference.Q @ w  # q2 - y_ref
        expected = z0[:3] + h * np.array([e, z0[2], e - o.omega ** 2 * z0[1]])  # Euler step
        np.testing.assert_allclose(z[:3], expected, rtol=1e-12, atol=1e-12)
        assert z[3] == z0[3]


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_internal_model_removes_the_error_a_model_error_leaves(plant, exact_im, factor):
    """The internal model principle: with the plant's lc1 20 % off the design, the plain
    regulator (same weights) keeps a periodic error at the reference's frequency; with the
    internal model it decays (measured, last 5 s of 30: first harmonic 0.135 / 0.117 rad
    plain, 0.0044 / 0.0093 with it)."""
    import dataclasses

    pert = pb.Pendubot(dataclasses.replace(plant.params, lc1=plant.params.lc1 * factor))
    plain = ExactRegulator.paper(plant, R=1000.0)

    def first_harmonic(design):
        r = pb.simulate(pert, design, duration=30.0)
        assert r.ok
        last = r.t >= 25.0
        t, e = r.t[last], r.error[last]
        a = exact_im.orbit.omega
        return math.hypot(2 * np.mean(e * np.cos(a * t)), 2 * np.mean(e * np.sin(a * t))), \
            np.mean(np.abs(e))

    h_plain, e_plain = first_harmonic(plain)
    h_im, e_im = first_harmonic(exact_im)
    assert h_plain > 0.05  # the model error shows
    assert h_im < 0.1 * h_plain and e_im < 0.2 * e_plain


def test_internal_model_runs_lane_by_lane_in_packs_as_its_single_runs(plant, exact_im):
    import dataclasses

    plants = [pb.Pendubot(dataclasses.replace(plant.params, m2=plant.params.m2 * f))
              for f in (0.9, 1.0, 1.1)]
    imps = [pb.Imperfections(controller_rate=1000.0, velocity_noise=0.05, seed=i)
            for i in range(3)]
    assert_packs_equal_one_by_one(plants, exact_im, duration=0.2, imperfections=imps)


def test_gains_for_an_assumed_friction_keep_the_orbit(plant):
    d = ExactRegulator.paper(plant, R=1000.0, gain_friction=(0.0, 0.003))
    plain = ExactRegulator.paper(plant, R=1000.0)
    assert d.gain_friction == (0.0, 0.003) and d.orbit.friction == (0.0, 0.0)
    np.testing.assert_array_equal(d.orbit.coeffs, plain.orbit.coeffs)
    assert not np.allclose(d.K_coeffs, plain.K_coeffs)  # designed on another linearisation
    assert np.all(np.abs(d.floquet) < 1.0)  # and checked on the design model


@pytest.mark.parametrize("kwargs, match", [
    (dict(internal_model=-1.0), "internal_model"),
    (dict(internal_model="a"), "internal_model"),
    (dict(gain_friction=(0.0, -0.01)), "friction b2"),
])
def test_bad_internal_model_settings_are_one_pendubot_error(kwargs, match):
    with pytest.raises(pb.PendubotError, match=match) as info:
        ExactRegulator.paper(**kwargs)
    assert "\n" not in str(info.value)
