"""The branch-free sine and cosine of the compiled loops (pendubot.model.trig) against the C
library, and the angle bound of the loop that keeps them exact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import pendubot as pb
from pendubot._jit import float_bits
from pendubot.model.trig import SINCOS_EXACT_BELOW, sincos, sincos_pair, sincos_reduced
from pendubot.simulation.kernel import MAX_ANGLE


@njit(cache=False)
def _max_ulp_errors(xs, reduced):
    """Largest error of (sin, cos) over ``xs`` in units of the last place of libm's value."""
    es = 0.0
    ec = 0.0
    for x in xs:
        s, c = sincos_reduced(x) if reduced else sincos(x)
        s0 = math.sin(x)
        c0 = math.cos(x)
        es = max(es, abs(s - s0) / np.spacing(max(abs(s0), 1e-300)))
        ec = max(ec, abs(c - c0) / np.spacing(max(abs(c0), 1e-300)))
    return es, ec


@njit(cache=False)
def _reduced(x):
    return sincos_reduced(x)


@njit(cache=False)
def _pair_mismatches(x1, x2):
    """Entries of ``sincos_pair`` that differ in their bits from two ``sincos_reduced``."""
    bad = 0
    for i in range(x1.size):
        s1, c1 = sincos_reduced(x1[i])
        s2, c2 = sincos_reduced(x2[i])
        p = sincos_pair(x1[i], x2[i])
        for a, b in ((p[0], s1), (p[1], c1), (p[2], s2), (p[3], c2)):
            if float_bits(a) != float_bits(b):
                bad += 1
    return bad


@pytest.mark.parametrize("scale", [1e-8, 1.0, 10.0, 1e3, SINCOS_EXACT_BELOW])
def test_sincos_within_one_ulp_of_libm(scale):
    xs = np.random.default_rng(3).uniform(-scale, scale, 200_000)
    es, ec = _max_ulp_errors(xs, True)
    assert es <= 1.0 and ec <= 1.0


def test_sincos_near_multiples_of_half_pi():
    # the hard cases of the reduction: x close to k pi/2, where cancellation is largest
    k = np.concatenate([np.arange(-2000, 2001), np.array([2 ** 19, 600_000, 636_000])])
    xs = (k[:, None] * (math.pi / 2) + np.array([-1e-9, -1e-15, 0.0, 1e-15, 1e-9])).ravel()
    xs = xs[np.abs(xs) <= SINCOS_EXACT_BELOW]
    es, ec = _max_ulp_errors(xs, True)
    assert es <= 1.0 and ec <= 1.0


def test_sincos_special_values():
    assert sincos(0.0) == (0.0, 1.0)
    s, c = sincos(-0.0)
    assert s == 0.0 and c == 1.0
    for bad in (math.inf, -math.inf, math.nan):
        assert all(math.isnan(v) for v in _reduced(bad))
        assert all(math.isnan(v) for v in sincos(bad))


def test_sincos_pair_has_the_bits_of_two_scalar_calls():
    rng = np.random.default_rng(5)
    k = np.arange(-2000, 2001) * (math.pi / 2)
    x1 = np.concatenate([rng.uniform(-s, s, 100_000) for s in (1e-8, 1.0, 1e3, SINCOS_EXACT_BELOW)]
                        + [k - 1e-15, k, k + 1e-9, [0.0, -0.0, math.inf, -math.inf, math.nan]])
    x2 = np.concatenate([rng.permutation(x1[:-5]), [-0.0, math.nan, 0.0, 1.0, -math.inf]])
    assert _pair_mismatches(x1, x2) == 0


def test_sincos_falls_back_to_libm_beyond_the_bound():
    xs = np.random.default_rng(4).uniform(SINCOS_EXACT_BELOW, 1e12, 10_000)
    assert _max_ulp_errors(xs, False) == (0.0, 0.0)


def test_initial_angle_beyond_bound_is_refused(plant, ts_paper):
    with pytest.raises(pb.PendubotError, match="initial angles"):
        pb.simulate(plant, ts_paper, duration=0.01, x0=[MAX_ANGLE * 1.5, 0.0, 0.0, 0.0])


def test_run_beyond_the_angle_bound_diverges(plant, ts_paper):
    # link 1 starts just inside the bound, turning at 100 rad/s: it leaves the bound after
    # about 0.01 s, and the run stops there instead of using inexact sines.
    x0 = [MAX_ANGLE - 0.5, 0.0, 100.0, 0.0]
    res = pb.simulate(plant, ts_paper, duration=0.1, x0=x0, max_speed=1e6)
    assert res.status == "diverged"
    assert 0.0 < res.diverged_at < 0.02
    assert np.all(np.abs(res.q1) <= MAX_ANGLE)


def test_fdlibm_tanh_is_as_accurate_as_the_c_librarys():
    # pendubot.model.hyperbolic.tanh (branch-free fdlibm, the Coulomb friction's): no farther
    # than the C library's from the exact value (80-bit here; both about 2 ulp at most), so
    # within a few ulp of it
    from pendubot.model.hyperbolic import tanh

    @njit
    def ours(xs, out):
        for i in range(xs.size):
            out[i] = tanh(xs[i])

    rng = np.random.default_rng(0)
    xs = np.concatenate([rng.uniform(-30, 30, 100_000), rng.uniform(-2, 2, 100_000),
                         10 ** rng.uniform(-20, 1.5, 100_000) * rng.choice([-1, 1], 100_000),
                         [0.0, 1.0, -1.0, 22.0, -22.0, np.nextafter(22.0, 0), np.nextafter(1.0, 0),
                          2.0 ** -55, -2.0 ** -55, 2.0 ** -56, 5e-324, 1e308]])
    got = np.empty_like(xs)
    ours(xs, got)
    ref = np.array([math.tanh(x) for x in xs])
    ulp = np.spacing(np.abs(ref))
    assert np.max(np.abs(got - ref) / ulp) <= 4.0
    exact = np.tanh(xs.astype(np.longdouble))
    if np.finfo(np.longdouble).eps < np.finfo(np.float64).eps:  # an extended type here
        err_ours = np.max(np.abs(got.astype(np.longdouble) - exact) / ulp)
        err_libm = np.max(np.abs(ref.astype(np.longdouble) - exact) / ulp)
        assert err_ours <= max(err_libm, 2.05)
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan])
    out = np.empty_like(special)
    ours(special, out)
    assert out[0] == 0.0 and math.copysign(1, out[0]) == 1 and math.copysign(1, out[1]) == -1
    assert out[2] == 1.0 and out[3] == -1.0 and np.isnan(out[4])
