"""The branch-free sine and cosine of the compiled loops (pendubot.model.trig) against the C
library, and the angle bound of the loop that keeps them exact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import pendubot as pb
from pendubot.model.trig import SINCOS_EXACT_BELOW, sincos, sincos_reduced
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
        assert all(math.isnan(v) for v in sincos_reduced(bad))
        assert all(math.isnan(v) for v in sincos(bad))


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
