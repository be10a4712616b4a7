"""Internal (zero) dynamics of the output q2: zeros, zero dynamics, controllability, and what
they mean for the paper's SM controller.  Expectations come from the independent sympy model
(``reference_impl``), the Rosenbrock system matrix and hand formulas, not from the package."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

import pendubot as pb
from pendubot.analysis.internal import (
    PAPER_Q1_DEG,
    analyze_internal_dynamics,
    simulate_paper_smc,
    zero_dynamics_jacobian,
)
from reference_impl import paper_params

#: A second physical parameter set (heavier, longer link 2; D12 > 0 for every q2).
OTHER = pb.PendubotParams(m1=1.2, m2=0.5, l1=0.3, lc1=0.15, lc2=0.2, I1=0.01, I2=0.006)


def _sym_linearisation(sym, p, q1_0):
    """``(A, B)`` of the plant with the feed-forward ``G1`` from the symbolic model."""
    x0 = (q1_0, math.pi / 2 - q1_0, 0.0, 0.0)
    A = np.array(sym.jac_ff(p, *x0), dtype=float)
    tau0 = float(sym.G(p, x0[0], x0[1])[0])
    B = np.array(sym.jac_tau(p, *x0, tau0), dtype=float).reshape(4, 1)
    return A, B


def _rosenbrock_zeros(A, B, C):
    """Finite generalized eigenvalues of the Rosenbrock pencil
    ``[[A, B], [C, 0]] - s [[I, 0], [0, 0]]``."""
    n = A.shape[0]
    M = np.block([[A, B], [C, np.zeros((1, 1))]])
    N = np.zeros((n + 1, n + 1))
    N[:n, :n] = np.eye(n)
    ev = scipy.linalg.eig(M, N, right=False)
    ev = ev[np.isfinite(ev)]
    return np.sort_complex(ev[np.abs(ev) < 1e6])


def _hand_zero(p, q2_0):
    """``sqrt(m2 lc2 g / D12(q2^0))`` with D12 written out from eq. (1)."""
    m1, m2, l1, lc1, lc2, I1, I2, g = p
    d12 = m2 * (lc2 ** 2 + l1 * lc2 * math.cos(q2_0)) + I2
    return math.sqrt(m2 * lc2 * g / d12)


@pytest.mark.parametrize("params", [pb.PendubotParams(), OTHER], ids=["paper", "other"])
def test_transmission_zeros_equal_zero_dynamics_eigenvalues(sym, params):
    p = params.as_array()
    res = analyze_internal_dynamics(pb.Pendubot(params))
    assert len(res.points) == len(PAPER_Q1_DEG)
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    for pt, q1_deg in zip(res.points, PAPER_Q1_DEG):
        A, B = _sym_linearisation(sym, p, math.radians(q1_deg))
        ros = _rosenbrock_zeros(A, B, C)
        z = _hand_zero(p, pt.q2_0)
        expected = np.array([-z, z])
        assert ros.size == 2
        np.testing.assert_allclose(np.sort(ros.real), expected, rtol=1e-7)
        np.testing.assert_allclose(np.abs(ros.imag), 0.0, atol=1e-7 * z)
        # the package's transmission zeros and its zero-dynamics eigenvalues, both
        np.testing.assert_allclose(np.sort(pt.zeros.real), expected, rtol=1e-7)
        np.testing.assert_allclose(np.sort(pt.zero_dynamics_eigenvalues.real), expected,
                                   rtol=1e-9)
        assert pt.zero_mismatch < 1e-6 * z


def test_zero_dynamics_jacobian_matches_finite_differences_of_row_two(sym):
    """Linearise ``ddq1 = -(C2 + G2) / D12`` (q2 held) by central differences of the sympy model."""
    p = paper_params()
    plant = pb.Pendubot()
    h = 1e-6
    for q1_deg in PAPER_Q1_DEG:
        q1_0 = math.radians(q1_deg)
        q2_0 = math.pi / 2 - q1_0

        def ddq1(q1, dq1):
            D = np.array(sym.D(p, q1, q2_0), dtype=float)
            _, C2 = sym.Cdq(p, q1, q2_0, dq1, 0.0)
            _, G2 = sym.G(p, q1, q2_0)
            return -(C2 + G2) / D[0, 1]

        fd = np.array([[0.0, 1.0],
                       [(ddq1(q1_0 + h, 0.0) - ddq1(q1_0 - h, 0.0)) / (2 * h),
                        (ddq1(q1_0, h) - ddq1(q1_0, -h)) / (2 * h)]])
        J = zero_dynamics_jacobian(plant, q1_0, q2_0)
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("params", [pb.PendubotParams(), OTHER], ids=["paper", "other"])
def test_one_right_half_plane_zero_at_every_operating_point(params):
    res = analyze_internal_dynamics(pb.Pendubot(params))
    for pt in res.points:
        assert pt.rhp_zeros.size == 1
        assert not pt.minimum_phase
    assert res.non_minimum_phase_everywhere


@pytest.mark.parametrize("params", [pb.PendubotParams(), OTHER], ids=["paper", "other"])
def test_controllable_at_every_operating_point(sym, params):
    p = params.as_array()
    res = analyze_internal_dynamics(pb.Pendubot(params))
    for pt, q1_deg in zip(res.points, PAPER_Q1_DEG):
        A, B = _sym_linearisation(sym, p, math.radians(q1_deg))
        Wc = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(4)])
        sv = np.linalg.svd(Wc, compute_uv=False)
        assert sv[-1] > 1e-8 * sv[0]  # independently: full rank
        assert pt.controllability_rank == 4 and pt.controllable
        np.testing.assert_allclose(pt.A, A, rtol=1e-8, atol=1e-8)
    assert res.all_controllable


def test_summary_states_the_finding_in_plain_words():
    res = analyze_internal_dynamics()
    text = res.summary()
    assert "non-minimum-phase" in text
    assert "controllable (rank 4) at every operating point" in text
    for q1_deg in PAPER_Q1_DEG:
        assert f"| {q1_deg:.0f} |" in text
    rows = res.table()
    assert [r["rhp_zeros"] for r in rows] == [1] * len(PAPER_Q1_DEG)
    assert json.loads(json.dumps(rows))[0]["ctrb_rank"] == 4  # JSON-friendly


def test_paper_smc_tracks_q2_while_q1_runs_away():
    """The implication, shown by simulation: small q2 error, q1 leaves the operating region."""
    r = simulate_paper_smc(duration=4.0, dt=1e-4, record_every=10)
    lo, hi = math.radians(PAPER_Q1_DEG[0]), math.radians(PAPER_Q1_DEG[-1])
    assert r.metrics()["mean_abs_error"] < 0.01  # q2 tracks ...
    assert r.q1.max() > hi or r.q1.min() < lo  # ... while q1 leaves [20, 160] deg
    assert np.max(np.abs(r.absolute_angle2 - math.pi / 2)) > math.pi / 2  # link 2 falls
    text = analyze_internal_dynamics().summary(r)
    assert "Simulation of the paper's SM controller" in text


def test_bad_operating_points_are_refused():
    with pytest.raises(pb.PendubotError, match="operating points"):
        analyze_internal_dynamics(q1_deg=[])
    with pytest.raises(pb.PendubotError, match="operating points"):
        analyze_internal_dynamics(q1_deg=["a"])
    with pytest.raises(pb.PendubotError, match="not an equilibrium"):
        zero_dynamics_jacobian(pb.Pendubot(), 0.3, 0.3)
