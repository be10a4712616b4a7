r"""Sine and cosine of one angle together, as LLVM IR the compiler can inline and vectorize.

:func:`sincos` is fdlibm's algorithm (Sun Microsystems, 1993: Cody-Waite reduction and the
minimax polynomials of ``k_sin.c`` and ``k_cos.c``) without branches, within 1 ulp of the C
library's (``tests/test_trig.py``) for ``|x| <= SINCOS_EXACT_BELOW``; :func:`sincos_pair` does
it for two angles at once, with the same bits.  Why and how: ``docs/design/model.md``.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .._jit import called_kernel

__all__ = ["sincos", "sincos_reduced", "sincos_pair", "SINCOS_EXACT_BELOW"]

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


def _sincos_ir(builder, x):
    """fdlibm's ``(sin x, cos x)`` in LLVM IR on ``x``, a double or a vector of doubles (each
    lane alone, the same operations in the same order: the same bits at any width).

    Cody-Waite reduction ``x = n pi/2 + (y0 + y1)`` (``e_rem_pio2.c``, its second
    iteration), the polynomials of ``k_sin.c`` and ``k_cos.c`` in ``z = y0^2``, and the
    quadrant ``n mod 4`` by selection: ``(sin, cos) = (ks, kc), (kc, -ks), (-ks, -kc),
    (-kc, ks)``.  Plain multiplies and adds (no fused multiply-add), as numba's own code.
    """
    dbl, i64 = ir.DoubleType(), ir.IntType(64)
    lanes = x.type.count if isinstance(x.type, ir.VectorType) else 0
    itype = ir.VectorType(i64, lanes) if lanes else i64

    def k(value, t=None):  # a constant of x's shape
        t = t or dbl
        return ir.Constant(ir.VectorType(t, lanes), [value] * lanes) if lanes else \
            ir.Constant(t, value)

    mul, add, sub = builder.fmul, builder.fadd, builder.fsub
    fn = sub(add(mul(x, k(_INVPIO2)), k(_TOINT)), k(_TOINT))  # nearest integer to x / (pi/2)
    n = builder.fptosi(fn, itype)
    r = sub(x, mul(fn, k(_PIO2_1)))  # exact
    w = mul(fn, k(_PIO2_2))  # exact
    t = r
    r = sub(t, w)
    w = sub(mul(fn, k(_PIO2_2T)), sub(sub(t, r), w))
    y0 = sub(r, w)
    y1 = sub(sub(r, y0), w)
    z = mul(y0, y0)
    v = mul(z, y0)

    def horner(coeffs):  # c0 + z (c1 + z (c2 + ...))
        acc = k(coeffs[-1])
        for c in reversed(coeffs[:-1]):
            acc = add(k(c), mul(z, acc))
        return acc

    rs = horner((_S2, _S3, _S4, _S5, _S6))
    ks = sub(y0, sub(sub(mul(z, sub(mul(k(0.5), y1), mul(v, rs))), y1), mul(v, k(_S1))))
    rc = mul(z, horner((_C1, _C2, _C3, _C4, _C5, _C6)))
    hz = mul(k(0.5), z)
    ww = sub(k(1.0), hz)
    kc = add(ww, add(sub(sub(k(1.0), ww), hz), sub(mul(z, rc), mul(y0, y1))))

    def bit(m, value):  # (value & m) != 0
        return builder.icmp_signed("!=", builder.and_(value, k(m, i64)), k(0, i64))

    swap = bit(1, n)
    s = builder.select(swap, kc, ks)
    c = builder.select(swap, ks, kc)
    s = builder.select(bit(2, n), builder.fneg(s), s)
    c = builder.select(bit(2, builder.add(n, k(1, i64))), builder.fneg(c), c)
    return s, c


def _as_double(context, builder, value, ty):
    return context.cast(builder, value, ty, types.float64)


@intrinsic
def sincos_reduced(typingctx, x):
    """``(sin x, cos x)`` for ``|x| <= SINCOS_EXACT_BELOW``, branch-free (fdlibm's reduction
    and polynomials, :func:`_sincos_ir`); compiled code only, inlined where it is called, so
    that a loop over the lanes of a pack vectorizes.

    Non-finite ``x`` gives ``(nan, nan)``.
    """
    if not isinstance(x, (types.Float, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        s, c = _sincos_ir(builder, _as_double(context, builder, args[0], signature.args[0]))
        return context.make_tuple(builder, signature.return_type, (s, c))

    return types.UniTuple(types.float64, 2)(x), codegen


@intrinsic
def sincos_pair(typingctx, x1, x2):
    """``(sin x1, cos x1, sin x2, cos x2)``: :func:`sincos_reduced` of both angles at once,
    lane by lane in one two-lane vector (the same bits, about half the instructions).

    A single run's loop needs the sines and cosines of both angles at every step; LLVM does
    not pair two scalar calls of :func:`sincos_reduced` itself.  Compiled code only.
    """
    if not all(isinstance(t, (types.Float, types.Integer)) for t in (x1, x2)):
        return None

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        v = ir.Constant(ir.VectorType(ir.DoubleType(), 2), ir.Undefined)
        for lane, (a, t) in enumerate(zip(args, signature.args)):
            v = builder.insert_element(v, _as_double(context, builder, a, t),
                                       ir.Constant(i64, lane))
        s, c = _sincos_ir(builder, v)
        out = [builder.extract_element(u, ir.Constant(i64, lane))
               for lane in (0, 1) for u in (s, c)]
        return context.make_tuple(builder, signature.return_type, out)

    return types.UniTuple(types.float64, 4)(x1, x2), codegen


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
