r"""Several Fourier series in one phase, evaluated side by side in SIMD registers.

The orbit-based laws (:mod:`pendubot.control.exact`,
:mod:`pendubot.control.sliding_mode_regulator`) evaluate ``m`` series
``f_j(psi) = c0_j + sum_{k=1..n} (A_kj cos k psi + B_kj sin k psi)`` at every controller
sample.  Stored in blocks of four harmonics (:func:`rows_layout`), each series' four
coefficients of a block are one vector, multiplied by the block's four harmonics:
:func:`fourier_rows4` and :func:`fourier_rows8` (LLVM-IR intrinsics; why:
``docs/design/control.md``, "Law without t") do the operations of :func:`fourier_rows_numpy`
in its order, so its bits (``tests/test_fourier.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import PendubotError

__all__ = ["fourier_rows4", "fourier_rows8", "fourier_rows_numpy", "rows_layout",
           "psi_derivatives", "whole_blocks", "BLOCK"]

#: Harmonics per block: the recurrence runs as four independent chains, so ``n`` (the
#: harmonics of a layout) is a multiple of 4 (:func:`rows_layout` zero-pads).
BLOCK = 4


def whole_blocks(n: int) -> int:
    """``n`` harmonics rounded up to a multiple of :data:`BLOCK`."""
    return -(-int(n) // BLOCK) * BLOCK


def psi_derivatives(coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The coefficients of the ``psi``-derivatives of a series.

    For ``f`` with ``[c0, a_1..a_n, b_1..b_n]``, term by term::

        df/dpsi   = sum_k  (k b_k) cos k psi + (-k a_k) sin k psi
        d2f/dpsi2 = sum_k (-k^2 a_k) cos k psi + (-k^2 b_k) sin k psi

    Returns
    -------
    d1, d2 : ndarray, shape (2 n + 1,)
    """
    c = np.asarray(coeffs, dtype=float)
    n = (c.size - 1) // 2
    k = np.arange(1, n + 1, dtype=float)
    a, b = c[1:n + 1], c[n + 1:]
    d1 = np.concatenate([[0.0], k * b, -k * a])
    d2 = np.concatenate([[0.0], -(k * k) * a, -(k * k) * b])
    return d1, d2


def rows_layout(series: Sequence[np.ndarray], width: int) -> tuple[np.ndarray, int]:
    """The block layout of :func:`fourier_rows4` / :func:`fourier_rows8` for up to ``width``
    series.

    Parameters
    ----------
    series : sequence of ndarray
        Coefficients ``[c0, a_1..a_m, b_1..b_m]`` of each series (``m`` may differ); missing
        series (up to ``width``) and harmonics (up to ``n``) are zero.
    width : int
        4 or 8.

    Returns
    -------
    rows : ndarray, shape ((2 n + 1) width,)
        ``[c0 (width), block 0, .., block n/4 - 1]``; block ``b`` (``8 width`` values) holds
        the cosine coefficients ``A_{4b+1..4b+4}`` of series 0, then of series 1, .., then
        the sine coefficients ``B`` in the same order: four contiguous values per series, the
        vector that multiplies the block's ``(cos k psi)`` (or ``sin``).
    n : int
        The harmonics, the largest ``m`` rounded up to a multiple of :data:`BLOCK`.
    """
    if width not in (4, 8) or len(series) > width:
        raise PendubotError(f"rows_layout: {len(series)} series in a width of {width} "
                            "(4 or 8 series at most)")
    cs = [np.asarray(c, dtype=float) for c in series]
    n = whole_blocks(max([(c.size - 1) // 2 for c in cs] + [0]))
    c0 = np.zeros(width)
    ab = np.zeros((2, n, width))  # [A, B][k - 1, series]
    for j, c in enumerate(cs):
        m = (c.size - 1) // 2
        c0[j] = c[0]
        ab[0, :m, j] = c[1:m + 1]
        ab[1, :m, j] = c[m + 1:]
    # (A or B, block, place in the block, series) -> (block, A or B, series, place)
    blocks = ab.reshape(2, n // BLOCK, BLOCK, width).transpose(1, 0, 3, 2)
    return np.concatenate([c0, blocks.ravel()]), n


def fourier_rows_numpy(rows: np.ndarray, base: int, n: int, s1: float, c1: float,
                       width: int) -> np.ndarray:
    """:func:`fourier_rows4` / :func:`fourier_rows8` in NumPy, operation for operation.

    The harmonics in blocks of four: ``cos 2 psi = 2 c1 c1 - 1``, ``sin 2 psi = 2 c1 s1``,
    ``c_3 = 2 c1 c_2 - c1``, ``s_3 = 2 c1 s_2 - s1``, ``c_4 = 2 c_2 c_2 - 1``,
    ``s_4 = 2 c_2 s_2`` (angle addition), then the Chebyshev recurrence with step 4,
    ``c_{k+4} = 2 c_4 c_k - c_{k-4}`` (the same for ``s``; ``c_{-j} = c_j``, ``s_{-j} = -s_j``):
    four independent chains, each a quarter as long as ``c_{k+1} = 2 c_1 c_k - c_{k-1}``, a
    rounding error growing at most with a chain's steps.  The terms ``A_k c_k + B_k s_k`` go
    to four partial sums, one per place ``r`` in a block (``k = 4 b + r + 1``), and
    ``f = c0 + ((p_0 + p_1) + (p_2 + p_3))``.

    Parameters
    ----------
    rows : ndarray
        The layout of :func:`rows_layout` from ``rows[base]``.
    n : int
        Harmonics, a multiple of 4.
    s1, c1 : float
        ``sin psi``, ``cos psi``.
    width : int
        The series.

    Returns
    -------
    ndarray, shape (width,)
    """
    R = np.asarray(rows, dtype=float)[base:base + (2 * n + 1) * width]
    c0 = R[:width]
    blocks = R[width:].reshape(n // BLOCK, 2, width, BLOCK)  # (block, A or B, series, place)
    c2 = 2.0 * c1 * c1 - 1.0
    s2 = 2.0 * c1 * s1
    c3 = 2.0 * c1 * c2 - c1
    s3 = 2.0 * c1 * s2 - s1
    c4 = 2.0 * c2 * c2 - 1.0
    s4 = 2.0 * c2 * s2
    c, s = np.array([c1, c2, c3, c4]), np.array([s1, s2, s3, s4])
    cp, sp = np.array([c3, c2, c1, 1.0]), np.array([-s3, -s2, -s1, 0.0])
    t4 = 2.0 * c4
    p = np.zeros((width, BLOCK))  # p[j, r]: series j's partial sum at place r
    for b in range(n // BLOCK):
        p = p + (blocks[b, 0] * c + blocks[b, 1] * s)
        c, cp = t4 * c - cp, c
        s, sp = t4 * s - sp, s
    return c0 + ((p[:, 0] + p[:, 1]) + (p[:, 2] + p[:, 3]))


def _rows_intrinsic(width: int):
    """The intrinsic ``fourier_rows<width>(rows, base, n, s1, c1) -> (width,) tuple``: the
    loop of :func:`fourier_rows_numpy` in LLVM IR, each series' partial sums one
    ``<4 x double>`` (the block's four places), so that a block's coefficients multiply its
    harmonics as they are stored, with no broadcast of a harmonic across the series."""

    @intrinsic
    def fourier_rows(typingctx, rows, base, n, s1, c1):
        if not (isinstance(rows, types.Array) and rows.dtype == types.float64
                and rows.ndim == 1 and rows.layout == "C"):
            return None
        if not all(isinstance(t, types.Integer) for t in (base, n)):
            return None
        if not all(isinstance(t, (types.Float, types.Integer)) for t in (s1, c1)):
            return None
        sig = types.UniTuple(types.float64, width)(rows, base, n, s1, c1)

        def codegen(context, builder, signature, args):
            i64, dbl = ir.IntType(64), ir.DoubleType()
            vw, v4 = ir.VectorType(dbl, width), ir.VectorType(dbl, BLOCK)
            data = context.make_array(signature.args[0])(context, builder, value=args[0]).data
            at, nn, sn, cn = (context.cast(builder, v, t, u) for v, t, u in zip(
                args[1:], signature.args[1:],
                (types.int64, types.int64, types.float64, types.float64)))

            def const(x):
                return ir.Constant(i64, x)

            def load(off, vt):  # rows[off : off + len(vt)] as one vector
                ptr = builder.bitcast(builder.gep(data, [off]), vt.as_pointer())
                return builder.load(ptr, align=8)

            def vec4(values):
                v = ir.Constant(v4, ir.Undefined)
                for r, x in enumerate(values):
                    v = builder.insert_element(v, x, const(r))
                return v

            mul, sub, add = builder.fmul, builder.fsub, builder.fadd
            one, two = ir.Constant(dbl, 1.0), ir.Constant(dbl, 2.0)
            c2 = sub(mul(mul(two, cn), cn), one)
            s2 = mul(mul(two, cn), sn)
            c3 = sub(mul(mul(two, cn), c2), cn)
            s3 = sub(mul(mul(two, cn), s2), sn)
            c4 = sub(mul(mul(two, c2), c2), one)
            s4 = mul(mul(two, c2), s2)
            neg = builder.fneg
            cv = cgutils.alloca_once_value(builder, vec4([cn, c2, c3, c4]))
            sv = cgutils.alloca_once_value(builder, vec4([sn, s2, s3, s4]))
            cpv = cgutils.alloca_once_value(builder, vec4([c3, c2, cn, one]))
            spv = cgutils.alloca_once_value(builder, vec4([neg(s3), neg(s2), neg(sn),
                                                           ir.Constant(dbl, 0.0)]))
            t4 = vec4([mul(two, c4)] * BLOCK)
            parts = [cgutils.alloca_once_value(builder, ir.Constant(v4, [0.0] * BLOCK))
                     for _ in range(width)]
            with cgutils.for_range(builder, builder.sdiv(nn, const(BLOCK))) as loop:
                off = builder.add(builder.add(at, const(width)),
                                  builder.mul(loop.index, const(2 * BLOCK * width)))
                c, s = builder.load(cv), builder.load(sv)
                for j in range(width):
                    a_j = load(builder.add(off, const(BLOCK * j)), v4)
                    b_j = load(builder.add(off, const(BLOCK * (width + j))), v4)
                    term = add(mul(a_j, c), mul(b_j, s))
                    builder.store(add(builder.load(parts[j]), term), parts[j])
                builder.store(sub(mul(t4, c), builder.load(cpv)), cv)
                builder.store(c, cpv)
                builder.store(sub(mul(t4, s), builder.load(spv)), sv)
                builder.store(s, spv)
            c0 = load(at, vw)
            out = []
            for j in range(width):
                p = builder.load(parts[j])
                e = [builder.extract_element(p, const(r)) for r in range(BLOCK)]
                out.append(add(builder.extract_element(c0, const(j)),
                               add(add(e[0], e[1]), add(e[2], e[3]))))
            return context.make_tuple(builder, signature.return_type, out)

        return sig, codegen

    fourier_rows.__doc__ = (
        f"``(f_0(psi), .., f_{width - 1}(psi))`` of the {width} series at ``rows[base:]``\n"
        "    (:func:`rows_layout`, ``n`` harmonics, a multiple of 4) from ``s1 = sin psi``,\n"
        "    ``c1 = cos psi``: :func:`fourier_rows_numpy`'s operations (compiled code only).")
    return fourier_rows


#: Four series side by side (a compiled-code intrinsic: :func:`_rows_intrinsic`).
fourier_rows4 = _rows_intrinsic(4)
#: Eight series side by side (a compiled-code intrinsic: :func:`_rows_intrinsic`).
fourier_rows8 = _rows_intrinsic(8)
