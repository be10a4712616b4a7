r"""Sine and cosine of one angle together, in plain arithmetic the compiler can inline and
vectorize.

:func:`sincos` is fdlibm's algorithm (Sun Microsystems, 1993: Cody-Waite reduction and the
minimax polynomials of ``k_sin.c`` and ``k_cos.c``) without branches, within 1 ulp of the C
library's (``tests/test_trig.py``) for ``|x| <= SINCOS_EXACT_BELOW``.  Why and how:
``docs/design/model.md``.
"""

from __future__ import annotations

import math

from .._jit import called_kernel, kernel

__all__ = ["sincos", "sincos_reduced", "SINCOS_EXACT_BELOW"]

#: Largest ``|x|`` [rad] for which :func:`sincos_reduced` is accurate (``2^20 pi/2`` rounded
#: down: ``n PIO2_1`` and ``n PIO2_2`` stay exact).
SINCOS_EXACT_BELOW = 1.0e6

# k_sin.c: sin(r) ~ r + S1 r^3 + ... + S6 r^13 on [-pi/4, pi/4]
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
# k_cos.c: cos(r) ~ 1 - r^2/2 + C1 r^4 + ... + C6 r^14
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
# e_rem_pio2.c
_INVPIO2 = 6.36619772367581382433e-01  # 2 / pi
_PIO2_1 = 1.57079632673412561417e+00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - (PIO2_1 + PIO2_2)
_TOINT = 6755399441055744.0  # 1.5 * 2^52: (x + TOINT) - TOINT rounds x to an integer


@kernel
def sincos_reduced(x):
    """``(sin x, cos x)`` for ``|x| <= SINCOS_EXACT_BELOW``, branch-free (fdlibm's reduction
    and polynomials).

    Non-finite ``x`` gives ``(nan, nan)``.
    """
    fn = (x * _INVPIO2 + _TOINT) - _TOINT  # nearest integer to x / (pi/2)
    n = int(fn)
    r = x - fn * _PIO2_1  # exact
    w = fn * _PIO2_2  # exact
    t = r
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    y0 = r - w  # x - n pi/2 = y0 + y1
    y1 = (r - y0) - w
    z = y0 * y0
    v = z * y0
    rs = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    ks = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * _S1)
    rc = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    ww = 1.0 - hz
    kc = ww + (((1.0 - ww) - hz) + (z * rc - y0 * y1))
    # quadrant n mod 4: (sin, cos) = (ks, kc), (kc, -ks), (-ks, -kc), (-kc, ks)
    swap = (n & 1) != 0
    s = kc if swap else ks
    c = ks if swap else kc
    s = -s if (n & 2) != 0 else s
    c = -c if ((n + 1) & 2) != 0 else c
    return s, c


@called_kernel
def sincos(x):
    """``(sin x, cos x)`` [x in rad]: :func:`sincos_reduced`, or the C library's functions for
    ``|x| > SINCOS_EXACT_BELOW``.

    A call, compiled once (:data:`pendubot._jit.called_kernel`; its callers call its
    separately compiled code): its two levels copied into each of its callers in numba's IR
    were a quarter of a cold ``pendubot reproduce``'s compile.  The lanes of a pack use
    :func:`sincos_reduced`, which is inlined, so that their loops vectorize."""
    if abs(x) <= SINCOS_EXACT_BELOW:
        return sincos_reduced(x)
    return math.sin(x), math.cos(x)
