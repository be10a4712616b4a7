"""The series side by side (:mod:`pendubot.control.fourier`): bit for bit their NumPy twin,
equal to the direct sums, the derivative coefficients, the layout's padding."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from pendubot.control.fourier import (BLOCK, fourier_rows4, fourier_rows8, fourier_rows_numpy,
                                      psi_derivatives, rows_layout)
from pendubot.errors import PendubotError

TOL = 1e-12  # relative to the size of the terms summed


@njit(cache=False)
def rows4(rows, base, n, s1, c1):
    return fourier_rows4(rows, base, n, s1, c1)


@njit(cache=False)
def rows8(rows, base, n, s1, c1):
    return fourier_rows8(rows, base, n, s1, c1)


COMPILED = {4: rows4, 8: rows8}


def random_series(rng, n):
    """``[c0, a_1..a_n, b_1..b_n]`` decaying like an orbit's (none to ``e^-k``)."""
    decay = np.exp(-rng.uniform(0.0, 1.0) * np.arange(n + 1))
    return rng.standard_normal(2 * n + 1) * np.concatenate([decay, decay[1:]])


def direct(coeffs, psi):
    """The series summed directly with NumPy's cosines and sines, and the sum of the
    absolute terms (the scale of the rounding error)."""
    n = (coeffs.size - 1) // 2
    k = np.arange(1, n + 1)
    a, b = coeffs[1:n + 1], coeffs[n + 1:]
    f = coeffs[0] + np.sum(a * np.cos(k * psi) + b * np.sin(k * psi))
    return f, abs(coeffs[0]) + np.sum(np.abs(a) + np.abs(b))


def phases(rng, count):
    """Random phases, and multiples of pi / 4 (where the harmonics hit 0 and +-1)."""
    return np.concatenate([rng.uniform(-7.0, 7.0, count), np.arange(-8, 9) * math.pi / 4])


@pytest.mark.parametrize("width", [4, 8])
@pytest.mark.parametrize("n", [0, 4, 8, 16, 64])
def test_compiled_rows_are_their_numpy_twin_bit_for_bit(width, n):
    rng = np.random.default_rng(10 * n + width)
    rows = np.concatenate([[7.0, 8.0, 9.0], rng.standard_normal((2 * n + 1) * width), [5.0]])
    for psi in phases(rng, 100):
        s1, c1 = math.sin(psi), math.cos(psi)
        got = np.array(COMPILED[width](rows, 3, n, s1, c1))
        want = fourier_rows_numpy(rows, 3, n, s1, c1, width)
        assert np.array_equal(got, want), psi


@pytest.mark.parametrize("width", [4, 8])
@pytest.mark.parametrize("n", [1, 3, 4, 5, 15, 16, 17, 64])
def test_compiled_rows_equal_the_direct_sums(width, n):
    rng = np.random.default_rng(n + width)
    series = [random_series(rng, int(rng.integers(0, n + 1))) for _ in range(width - 1)]
    series.append(random_series(rng, n))
    rows, m = rows_layout(series, width)
    for psi in phases(rng, 100):
        got = COMPILED[width](rows, 0, m, math.sin(psi), math.cos(psi))
        for j, c in enumerate(series):
            want, scale = direct(c, psi)
            assert abs(got[j] - want) <= TOL * scale, (j, psi)


def test_psi_derivatives_are_the_series_derivatives():
    rng = np.random.default_rng(4)
    c = random_series(rng, 9)
    d1, d2 = psi_derivatives(c)
    h = 1e-4
    for psi in rng.uniform(-4.0, 4.0, 20):
        f = [direct(c, psi + j * h)[0] for j in (-1, 0, 1)]
        assert direct(d1, psi)[0] == pytest.approx((f[2] - f[0]) / (2 * h), rel=1e-7, abs=1e-8)
        assert direct(d2, psi)[0] == pytest.approx((f[2] - 2 * f[1] + f[0]) / h ** 2,
                                                   rel=1e-5, abs=1e-5)


def test_rows_layout_pads_to_whole_blocks_and_fills_with_zeros():
    c = np.arange(1.0, 12.0)  # c0 = 1, a_1..a_5 = 2..6, b_1..b_5 = 7..11: 5 harmonics
    rows, n = rows_layout([c], 4)
    assert n == 2 * BLOCK and rows.shape == ((2 * n + 1) * 4,)
    assert np.array_equal(rows[:4], [1.0, 0.0, 0.0, 0.0])
    # per block: series 0..3's four cosine coefficients, then their four sine coefficients
    blocks = rows[4:].reshape(2, 2, 4, BLOCK)  # (block, cos or sin, series, place)
    assert np.array_equal(blocks[0, 0, 0], [2.0, 3.0, 4.0, 5.0])
    assert np.array_equal(blocks[0, 1, 0], [7.0, 8.0, 9.0, 10.0])
    assert np.array_equal(blocks[1, 0, 0], [6.0, 0.0, 0.0, 0.0])
    assert np.array_equal(blocks[1, 1, 0], [11.0, 0.0, 0.0, 0.0])
    assert not blocks[:, :, 1:].any()
    assert rows_layout([], 8)[1] == 0


def test_rows_layout_refuses_too_many_series_or_a_width():
    with pytest.raises(PendubotError, match="5 series in a width of 4"):
        rows_layout([np.zeros(3)] * 5, 4)
    with pytest.raises(PendubotError, match="width of 6"):
        rows_layout([np.zeros(3)], 6)


def test_a_strided_view_is_refused_at_compile_time():
    rows = np.zeros(2 * ((2 * 4 + 1) * 4))[::2]  # (rows are loaded as contiguous vectors)
    with pytest.raises(TypingError):
        rows4(rows, 0, 4, 0.0, 1.0)


def test_the_compile_cache_key_covers_a_module_of_intrinsics_only():
    """An edit here changes machine code, so it must change the cache directory's hash."""
    import pendubot._jit as jit
    import pendubot.control.fourier as fourier

    assert jit._compiles(Path(fourier.__file__))
