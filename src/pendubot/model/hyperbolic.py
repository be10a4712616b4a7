r"""The hyperbolic tangent in plain arithmetic the compiler can inline and vectorize.

:func:`tanh` is fdlibm's ``s_tanh.c`` on its ``s_expm1.c`` (Sun Microsystems, 1993), every
path computed and one chosen instead of branches: at most 2.04 ulp from the exact value, as
the C library's (glibc's ``tanh``) is (``tests/test_trig.py``).  The
smooth Coulomb friction uses it (:func:`pendubot.model.kernels.smooth_sign`), so that a
lockstep pack computes it across its lanes, where the library's would be a call per lane.
"""

from __future__ import annotations

import math

from .._jit import bits_float, float_bits, kernel

__all__ = ["tanh", "expm1_bounded", "TANH_ONE_FROM"]

# s_expm1.c
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e+00
_Q1 = -3.33333333333331316428e-02
_Q2 = 1.58730158725481460165e-03
_Q3 = -7.93650757867487942473e-05
_Q4 = 4.00821782732936239552e-06
_Q5 = -2.01099218183624371326e-07
_ONE_BITS = 0x3ff0000000000000  # the bits of 1.0
#: ``|x|`` from which ``tanh x`` is ``+-1`` exactly in double precision (s_tanh.c): ``1 - tanh
#: 22 = 2 / (e^44 + 1) < 2^-63``, far below half an ulp of 1 (``2^-54``).
TANH_ONE_FROM = 22.0
# s_tanh.c: below 2^-55 tanh rounds to x
_TANH_TINY = 2.0 ** -55


@kernel
def expm1_bounded(x):
    """``exp(x) - 1`` for ``|x| <= 45`` (fdlibm's ``s_expm1.c``: ``x = k ln 2 + r``, the
    rational approximation in ``r``, then the reconstruction that fits ``k``), branch-free:
    every reconstruction computed, the one of ``k`` chosen."""
    k = int(x * _INVLN2 + (0.5 if x >= 0.0 else -0.5))
    t = float(k)
    hi = x - t * _LN2_HI  # t * LN2_HI is exact
    lo = t * _LN2_LO
    r = hi - lo
    c = (hi - r) - lo
    hfx = 0.5 * r
    hxs = r * hfx
    r1 = 1.0 + hxs * (_Q1 + hxs * (_Q2 + hxs * (_Q3 + hxs * (_Q4 + hxs * _Q5))))
    tt = 3.0 - r1 * hfx
    e = hxs * ((r1 - tt) / (6.0 - r * tt))
    y_0 = r - (r * e - hxs)  # k = 0 (c = 0)
    e = r * (e - c) - c
    e -= hxs
    y_m1 = 0.5 * (r - e) - 0.5  # k = -1
    y_1 = -2.0 * (e - (r + 0.5)) if r < -0.25 else 1.0 + 2.0 * (r - e)  # k = 1
    scale = k << 52  # adds k to the exponent
    y_far = bits_float(float_bits(1.0 - (e - r)) + scale) - 1.0  # k <= -2 or k > 56
    kb = min(max(k, 2), 19)
    t_b = bits_float(_ONE_BITS - (0x20000000000000 >> kb))  # 1 - 2^-k
    y_b = bits_float(float_bits(t_b - (e - r)) + scale)  # 2 <= k < 20
    kc = min(max(k, 20), 56)
    t_c = bits_float((0x3ff - kc) << 52)  # 2^-k
    y_c = bits_float(float_bits((r - (e + t_c)) + 1.0) + scale)  # 20 <= k <= 56
    y = y_c if k >= 20 else y_b
    y = y_far if (k <= -2 or k > 56) else y
    y = y_1 if k == 1 else y
    y = y_m1 if k == -1 else y
    return y_0 if k == 0 else y


@kernel
def tanh(x):
    """``tanh x`` for every float64 ``x`` (fdlibm's ``s_tanh.c``): ``1 - 2 / (expm1(2|x|) + 2)``
    for ``|x| >= 1``, ``-expm1(-2|x|) / (expm1(-2|x|) + 2)`` below, ``+-1`` beyond 22, ``x``
    below ``2^-55``, with the sign of ``x``; NaN for NaN.  Branch-free (:func:`expm1_bounded`
    on ``|x|`` clipped to 22), so a loop over independent values vectorizes."""
    ax = abs(x)
    a = ax if ax < TANH_ONE_FROM else 0.0  # (a NaN or beyond 22: any finite stand-in)
    big = a >= 1.0
    t = expm1_bounded(2.0 * a if big else -2.0 * a)
    z = (1.0 - 2.0 / (t + 2.0)) if big else -t / (t + 2.0)
    z = z if ax < TANH_ONE_FROM else 1.0
    z = math.copysign(z, x)
    z = x * (1.0 + x) if ax < _TANH_TINY else z
    return z if ax == ax else x + x
