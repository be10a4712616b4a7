"""The Fourier series of the smr and exact laws without trigonometric calls, and their lane laws.

The compiled laws evaluate the Fourier series of the orbit and of the periodic gain from the
exosystem state by the Chebyshev recurrence in blocks of four harmonics
(:func:`pendubot.control.orbit.orbit_series`), the input direction of the sliding-mode
regulator from the loop's sines and cosines, and leave out its division by the input gain
(identically 1).  Checked here against plain NumPy: the series summed with ``np.cos(k psi)``,
the laws written out from their docstrings with eq. (1) in NumPy, over many states and
phases; the paper scenario's tracking error against that of the former laws; and the lane
laws against the single laws, bit for bit, directly and in the packs of ``simulate_batch``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from batch_checks import same_metrics
from pendubot.control.exact import (_HDR, ExactRegulator, exact_law, exact_law_lanes,
                                    orbit_and_gain)
from pendubot.control.orbit import PHASE_NEWTON_BAND, phase_sincos
from pendubot.control.periodic_lqr import gain_at
from pendubot.control.sliding_mode_regulator import (SlidingModeRegulator, input_direction,
                                                     input_direction_trig, smr_law,
                                                     smr_law_lanes)
from pendubot.model.kernels import angle_trig
from pendubot.model.trig import sincos
from pendubot.simulation.kernel import MAX_ANGLE

TOL = 1e-12  # relative to the size of the terms summed


# --- NumPy references -------------------------------------------------------------------------
def series_numpy(coeffs, psi, a=1.0):
    """``(f, df/dt, d2f/dt2)`` of ``c0 + sum a_k cos k psi + b_k sin k psi``, ``dpsi/dt = a``,
    summed directly, and the sums of the absolute terms (the scales of the rounding errors)."""
    n = (coeffs.size - 1) // 2
    k = np.arange(1, n + 1)
    ak, bk = coeffs[1:n + 1], coeffs[n + 1:]
    c, s = np.cos(k * psi), np.sin(k * psi)
    f = coeffs[0] + np.sum(ak * c + bk * s)
    df = a * np.sum(k * (bk * c - ak * s))
    ddf = -a * a * np.sum(k * k * (ak * c + bk * s))
    mag = np.abs(ak) + np.abs(bk)
    return (f, df, ddf), (abs(coeffs[0]) + mag.sum(), a * np.sum(k * mag),
                          a * a * np.sum(k * k * mag))


def eq1(params, q1, q2, dq1, dq2):
    """``D`` (2, 2), ``C dq`` (2,) and ``G`` (2,) of eq. (1), written out in NumPy."""
    p = params
    c2 = math.cos(q2)
    d22 = p.m2 * p.lc2 ** 2 + p.I2
    d12 = d22 + p.m2 * p.l1 * p.lc2 * c2
    d11 = (p.m1 * p.lc1 ** 2 + p.m2 * (p.l1 ** 2 + p.lc2 ** 2 + 2 * p.l1 * p.lc2 * c2) + p.I1
           + p.I2)
    h = -p.m2 * p.l1 * p.lc2 * math.sin(q2)
    cdq = np.array([h * dq2 * dq1 + h * (dq1 + dq2) * dq2, -h * dq1 * dq1])
    g12 = p.m2 * p.lc2 * p.g * math.cos(q1 + q2)
    G = np.array([(p.m1 * p.lc1 + p.m2 * p.l1) * p.g * math.cos(q1) + g12, g12])
    return np.array([[d11, d12], [d12, d22]]), cdq, G


def dD_dq2(params, q2):
    """``dD/dq2`` of eq. (1): ``-sin(q2) m2 l1 lc2 [[2, 1], [1, 0]]``."""
    return -math.sin(q2) * params.m2 * params.l1 * params.lc2 * np.array([[2.0, 1.0],
                                                                          [1.0, 0.0]])


def weights_numpy(a, q1):
    """Normalised memberships ``mu_i`` of eq. (3) and ``dmu_i/dq1`` (nr,) each."""
    lo, mid, hi = a[:-2], a[1:-1], a[2:]
    rise, fall = (q1 - lo) / (mid - lo), (hi - q1) / (hi - mid)
    M = np.maximum(np.minimum(rise, fall), 0.0)
    dM = np.where(np.minimum(rise, fall) > 0, np.where(rise < fall, 1 / (mid - lo),
                                                        -1 / (hi - mid)), 0.0)
    tot, dtot = M.sum(), dM.sum()
    if tot <= 0:
        mu = np.zeros(M.size)
        mu[0 if q1 < a[1] else -1] = 1.0
        return mu, np.zeros(M.size)
    return M / tot, (dM * tot - M * dtot) / tot ** 2


def smr_numpy(d: SlidingModeRegulator, x, w):
    """The sliding-mode regulator's law (``smr_law``, ``surface_terms``) in NumPy:
    ``(u, scale)``."""
    q1, q2, dq1, dq2 = x
    mu, dmu = weights_numpy(d.breakpoints, q1)
    K = np.array([r.k for r in d.rules])
    k, dk = mu @ K, dmu @ K
    D, cdq, G = eq1(d.params, q1, q2, dq1, dq2)
    b = np.linalg.solve(D, [1.0, 0.0])
    db = -np.linalg.solve(D, dD_dq2(d.params, q2) @ b)
    nb, dnb = b @ b, 2 * b @ db
    perp, dperp = np.array([b[1], -b[0]]), np.array([db[1], -db[0]])
    lam = np.concatenate([k[:2], k[2] * perp + b / nb])
    dlam_q1 = np.concatenate([dk[:2], dk[2] * perp])
    dlam_q2 = np.concatenate([[0.0, 0.0], k[2] * dperp + db / nb - b * dnb / nb ** 2])
    S = d.reference.S
    if d.orbit is not None:
        o = d.orbit
        psi = math.atan2(w[1], w[2])
        (q1s, dq1s, ddq1s), _ = series_numpy(o.coeffs, psi, o.omega)
        Q = d.reference.Q
        xs = np.array([q1s, Q @ w, dq1s, Q @ S @ w])
        dxs_q1 = np.zeros(4)
        dxs_t = np.array([dq1s, Q @ S @ w, ddq1s, Q @ S @ S @ w])
    else:
        xr = np.array([r.x0 + r.Pi @ w for r in d.rules])
        xs, dxs_q1 = mu @ xr, dmu @ xr
        dxs_t = mu @ np.array([r.Pi @ S @ w for r in d.rules])
    e = np.asarray(x) - xs
    f0 = np.concatenate([[dq1, dq2], np.linalg.solve(D, -cdq - G)])
    s = lam @ e
    F = lam @ (f0 - dxs_t) + dq1 * (dlam_q1 @ e - lam @ dxs_q1) + dq2 * (dlam_q2 @ e)
    gain = lam[2:] @ b
    psi_s = {"sat": np.clip(s / d.phi, -1, 1), "sign": np.sign(s),
             "tanh": math.tanh(s / d.phi)}[d.switching]
    u = (-F - d.kappa * s - d.eta * psi_s) / gain
    scale = (np.abs(lam) @ (np.abs(f0) + np.abs(dxs_t)) + abs(dq1) * np.abs(dlam_q1) @ np.abs(e)
             + abs(dq2) * np.abs(dlam_q2) @ np.abs(e) + d.kappa * np.abs(lam) @ np.abs(e) + d.eta)
    return u, scale


def exact_numpy(d: ExactRegulator, x, w):
    """``u*(psi) - K(psi) (x - x*(psi))`` in NumPy (the series summed directly, eq. (1) with the
    orbit's accelerations): ``(u, scale)``."""
    o = d.orbit
    S, Q = d.reference.S, d.reference.Q
    psi = math.atan2(w[1], w[2])
    (q1s, dq1s, ddq1s), _ = series_numpy(o.coeffs, psi, o.omega)
    q2s, dq2s, ddq2s = Q @ w, Q @ S @ w, Q @ S @ S @ w
    D, cdq, G = eq1(d.params, q1s, q2s, dq1s, dq2s)
    terms = np.array([D[0, 0] * ddq1s, D[0, 1] * ddq2s, cdq[0], G[0], o.friction[0] * dq1s])
    K = np.array([series_numpy(c, psi)[0][0] for c in d.K_coeffs])
    e = np.asarray(x) - np.array([q1s, q2s, dq1s, dq2s])
    return terms.sum() - K @ e, np.abs(terms).sum() + np.abs(K) @ np.abs(e)


# --- fixtures -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def smr(plant):
    return SlidingModeRegulator.paper(plant)


@pytest.fixture(scope="module")
def exact(plant):
    return ExactRegulator.paper(plant)


def _samples(rng, n, q1=(-0.6, 3.8)):
    """``n`` states over and beyond the memberships' span and phases on the exosystem's circle,
    a tenth of them at ``psi`` within ``1e-9`` of a multiple of ``pi / 4``."""
    for i in range(n):
        psi = rng.uniform(-math.pi, math.pi)
        if i % 10 == 0:
            psi = rng.integers(-4, 5) * math.pi / 4 + rng.uniform(-1e-9, 1e-9)
        x = np.array([rng.uniform(*q1), rng.uniform(-2.0, 2.0), rng.uniform(-4.0, 4.0),
                      rng.uniform(-4.0, 4.0)])
        yield x, np.array([1.0, math.sin(psi), math.cos(psi)])


# --- the series ---------------------------------------------------------------------------
def test_phase_from_the_exosystem_state():
    """Without a hint (``inv_r0 = 0``) or with one outside the Newton band: the square root."""
    rng = np.random.default_rng(3)
    for _ in range(500):
        psi = rng.uniform(-math.pi, math.pi)
        r = 10.0 ** rng.uniform(-3, 3)
        w = np.array([0.3, r * math.sin(psi), r * math.cos(psi)])
        for hint in (0.0, 1.0 / (r * (1.0 + 3 * PHASE_NEWTON_BAND))):
            s, c = phase_sincos(w, 1, 2, hint)
            assert abs(s - math.sin(psi)) <= 4e-16 and abs(c - math.cos(psi)) <= 4e-16


def test_phase_by_a_newton_step_from_the_design_amplitude():
    """Within the band, one Newton step from ``1 / r0`` is within a few ulp of the square
    root's quotient."""
    rng = np.random.default_rng(4)
    for _ in range(2000):
        psi = rng.uniform(-math.pi, math.pi)
        r0 = 10.0 ** rng.uniform(-3, 3)
        r = r0 * (1.0 + rng.uniform(-0.49, 0.49) * PHASE_NEWTON_BAND)
        w = np.array([0.3, r * math.sin(psi), r * math.cos(psi)])
        s, c = phase_sincos(w, 1, 2, 1.0 / r0)
        s_ref, c_ref = phase_sincos(w, 1, 2, 0.0)
        assert abs(s - s_ref) <= 8e-16 and abs(c - c_ref) <= 8e-16
        assert abs(s - math.sin(psi)) <= 8e-16 and abs(c - math.cos(psi)) <= 8e-16


def test_the_laws_carry_their_reference_amplitude(smr, exact):
    for d, slot in ((smr, 21), (exact, 13)):
        w0 = d.reference.w0
        assert d.law_params()[slot] == 1.0 / math.hypot(w0[1], w0[2])


def test_zero_padding_to_blocks_of_four_changes_no_series(smr, exact):
    o = smr.orbit
    assert o.harmonics % 4 != 0  # (15 for the paper: the layouts pad)
    th = smr.law_params()
    n = int(th[20])
    assert n % 4 == 0 and n >= o.harmonics
    th = exact.law_params()
    assert int(th[12]) % 4 == 0


def test_exact_series_in_one_pass_equal_the_direct_sums(plant, exact):
    for d in (exact, ExactRegulator.paper(plant, friction=(0.01, 0.02))):
        th = d.law_params()
        nw, n = int(th[8]), int(th[12])
        o = d.orbit
        rng = np.random.default_rng(11)
        for psi in np.concatenate([rng.uniform(-math.pi, math.pi, 300),
                                   np.arange(-8, 9) * math.pi / 4]):
            got = orbit_and_gain(th, _HDR + 3 * nw, n, math.sin(psi), math.cos(psi), o.omega)
            want, scale = series_numpy(o.coeffs, psi, o.omega)
            for g, v, sc in zip(got[:3], want, scale):
                assert abs(g - v) <= TOL * sc
            K = gain_at(d.K_coeffs, psi)
            for j in range(4):
                v, sc = series_numpy(d.K_coeffs[j], psi)
                assert abs(got[3 + j] - K[j]) <= TOL * sc[0]
            v, sc = series_numpy(d.feedforward_coeffs(), psi)  # the sixth series, u*
            assert abs(got[7] - v[0]) <= TOL * sc[0]


def test_input_direction_from_the_loop_trig(smr):
    p = smr.params.as_array()
    for q2 in np.linspace(-7.0, 7.0, 301):
        D = eq1(smr.params, 0.0, q2, 0.0, 0.0)[0]
        b = np.linalg.solve(D, [1.0, 0.0])
        db = -np.linalg.solve(D, dD_dq2(smr.params, q2) @ b)
        got = input_direction_trig(p, math.sin(q2), math.cos(q2))
        assert np.allclose(got[:4], [*b, *db], rtol=TOL, atol=0.0)
        assert input_direction(p, q2) == input_direction_trig(p, *sincos(q2))[:4]


# --- the laws -----------------------------------------------------------------------------
@pytest.mark.parametrize("kw", [{}, {"steady_state": "francis"}, {"switching": "sign"},
                                {"switching": "tanh"}])
def test_smr_law_equals_its_numpy_evaluation(plant, smr, kw):
    d = smr if not kw else SlidingModeRegulator.paper(plant, **kw)
    rng = np.random.default_rng(len(str(kw)))
    for x, w in _samples(rng, 400):
        want, scale = smr_numpy(d, x, w)
        got = d.control(0.0, x, w)
        assert abs(got - want) <= TOL * scale, (x, w)


def test_exact_law_equals_its_numpy_evaluation(plant, exact):
    rng = np.random.default_rng(4)
    with_friction = ExactRegulator.paper(plant, friction=(0.01, 0.02))
    for d in (exact, with_friction):
        for x, w in _samples(rng, 400, q1=(0.3, 2.8)):
            want, scale = exact_numpy(d, x, w)
            assert abs(d.control(0.0, x, w) - want) <= TOL * scale


# Metrics of the paper scenario (20 s, dt = 5e-5, no disturbance) with the laws as they were
# before this evaluation (math.hypot, one Chebyshev chain per series, the input direction from
# its own sines and cosines, the division by the input gain), measured with the same simulator.
FORMER_METRICS = {
    ("smr", ()): {"mean_abs_error": 0.005038827714452485,
                  "mean_abs_error_second_half": 8.739161845264394e-06,
                  "max_abs_error": 0.4540252952106465, "rms_error": 0.039525793406045624},
    ("smr", (("steady_state", "francis"),)): {
        "mean_abs_error": 0.03608422518643561, "mean_abs_error_second_half": 0.03159106352720738,
        "max_abs_error": 0.4688129255416286, "rms_error": 0.05467139119703281},
    ("exact", ()): {"mean_abs_error": 0.007278526247373507,
                    "mean_abs_error_second_half": 1.1124838806657314e-05,
                    "max_abs_error": 0.36734197017710457, "rms_error": 0.0425653344633973},
}


@pytest.mark.parametrize("name, kw", [("smr", {}), ("smr", {"steady_state": "francis"}),
                                      ("exact", {})])
def test_paper_scenario_tracks_as_the_former_laws(plant, name, kw):
    from pendubot.control.registry import make_controller

    m = pb.simulate(plant, make_controller(name, plant, **kw), duration=20.0).metrics()
    want = FORMER_METRICS[(name, tuple(kw.items()))]
    assert m["status"] == "ok"
    for key, v in want.items():
        assert m[key] == pytest.approx(v, rel=1e-6, abs=1e-12), key


# --- the lane laws ------------------------------------------------------------------------
L = 32
_X, _TRIG, _U, _TMP = 0, 4, 8, 9


def _lanes(rng, q1=(-0.6, 3.8)):
    """``W`` of ``_TMP + LANE_SCRATCH`` rows of ``L`` lanes (the scratch NaN, as stale
    values would be): states (breakpoints, outside every support, random), their sines and
    cosines."""
    from pendubot.simulation.pack import LANE_SCRATCH

    W = np.full((_TMP + LANE_SCRATCH) * L, np.nan)
    X = np.column_stack([rng.uniform(*q1, L), rng.uniform(-2, 2, L), rng.uniform(-4, 4, L),
                         rng.uniform(-4, 4, L)])
    X[:7, 0] = np.radians([-15.0, 20.0, 55.0, 90.0, 195.0, -40.0, 230.0])
    for j in range(4):
        W[(_X + j) * L:(_X + j + 1) * L] = X[:, j]
    for l in range(L):
        for j, v in enumerate(angle_trig(X[l, 0], X[l, 1])):
            W[(_TRIG + j) * L + l] = v
    return W, X


@pytest.mark.parametrize("name, kw", [("smr", {}), ("smr", {"steady_state": "francis"}),
                                      ("smr", {"switching": "sign"}), ("exact", {})])
def test_lane_laws_give_the_single_laws_bits(plant, name, kw):
    from pendubot.control.registry import make_controller

    d = make_controller(name, plant, **kw)
    law, lane_law = d.law_functions()
    assert lane_law is {"smr": smr_law_lanes, "exact": exact_law_lanes}[name]
    assert law is {"smr": smr_law, "exact": exact_law}[name]
    th = d.law_params()
    rng = np.random.default_rng(2)
    for psi in rng.uniform(-math.pi, math.pi, 20):
        w = np.array([1.0, math.sin(psi), math.cos(psi)])
        W, X = _lanes(rng)
        lane_law(th, w, W, L, _X, _TRIG, _U, _TMP)
        for l in range(L):
            trig = tuple(W[(_TRIG + j) * L + l] for j in range(4))
            u = law(th, 0.0, X[l].copy(), trig, w, np.zeros(4), 1e-4)
            assert W[_U * L + l] == u or (math.isnan(u) and math.isnan(W[_U * L + l])), l


def test_no_lane_law_with_a_law_state_or_a_library_function(plant):
    for sw in ("super-twisting", "tanh"):
        assert SlidingModeRegulator.paper(plant, switching=sw).law_functions() == (smr_law, None)


def _pack_scenario(plant, n):
    """``n`` runs of one design: plants, initial states (some outside every membership's
    support, one leaving the angle bound), pulses and torque limits of their own."""
    rng = np.random.default_rng(8)
    plants = [pb.Pendubot(plant.params.scaled({"m2": float(s), "l1": float(t)}))
              for s, t in rng.uniform(0.9, 1.1, (n, 2))]
    x0 = [(math.pi / 2 + 0.05 * rng.standard_normal(), 0.05 * rng.standard_normal(),
           rng.uniform(-0.5, 0.5), 0.0) for _ in range(n)]
    x0[5] = (MAX_ANGLE - 1e-3, 0.0, 1.0, 0.0)
    x0[6] = (-0.5, 0.0, 0.0, 0.0)  # below every membership's support
    x0[7] = (math.radians(55.0), 0.0, 0.0, 0.0)  # on a breakpoint
    dist = [pb.Disturbance.none() if i % 3 else
            pb.Disturbance((pb.TorquePulse(0.02 * (i % 5), 0.03, 1.0 - 0.1 * i),))
            for i in range(n)]
    imps = [pb.Imperfections(torque_limit=[np.inf, 1.0, 4.0][i % 3]) for i in range(n)]
    return plants, x0, dist, imps


@pytest.mark.parametrize("name, kw", [("smr", {}), ("smr", {"steady_state": "francis"}),
                                      ("exact", {})])
def test_lockstep_shared_design_equals_single_runs(plant, name, kw):
    """One design for every lane: the packs run the lane law, which must give every run's own
    bits (as ``tests/test_batch.py`` checks for the TS law)."""
    from pendubot.control.registry import make_controller

    d = make_controller(name, plant, **kw)
    assert d.law_functions()[1] is not None
    n = 37  # a full pack of 32 and one of 5 with spare lanes
    plants, x0, dist, imps = _pack_scenario(plant, n)
    kwargs = dict(duration=0.2, dt=1e-4, max_speed=8.0)
    batch = pb.simulate_batch(plants, d, x0=x0, disturbance=dist, imperfections=imps, **kwargs)
    assert batch.lockstep
    for i in range(n):
        res = pb.simulate(plants[i], d, x0=x0[i], disturbance=dist[i], imperfections=imps[i],
                          **kwargs)
        assert same_metrics(batch.run_metrics(i), res.metrics()), i
    assert batch.status[5] == "diverged" and batch.status[0] == "ok"
