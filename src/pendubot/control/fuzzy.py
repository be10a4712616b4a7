r"""The fuzzy blend over ``q1``: the triangular memberships of the rules and their blend, eq. (3).

Memberships (paper, section III-A, step 2): rule ``i`` (counted from 0) on the breakpoints
``a = [a_0, ..., a_{nr+1}]`` [rad] (the paper gives them in degrees, the package works in radians:
docs/corrections.md, Conventions)::

    M_i(x1) = max(min((x1 - a_i) / (a_{i+1} - a_i), (a_{i+2} - x1) / (a_{i+2} - a_{i+1})), 0)

The laws blend their rules with the centre-average defuzzifier, eq. (3)::

    y = sum_i M_i(q1) y_i / sum_i M_i(q1) = sum_i mu_i(q1) y_i

and outside the support of every membership the nearest rule acts alone.  With
``a_j <= q1 < a_{j+1}`` only rules ``j - 1`` (falling side) and ``j`` (rising side) can be
non-zero, so the compiled laws search ``j`` (:func:`interval`) and evaluate those two
(:func:`active_rules`); outside every support ``q1`` lies below ``a_1`` or above ``a_nr`` and the
falling-side index, clamped, is the first or the last rule, the nearest one.

This module holds that once, for :func:`pendubot.control.ts_fuzzy.ts_law` (weights
:func:`blend_weights`), its lane law :func:`pendubot.control.ts_fuzzy.ts_law_lanes` (the per-lane
:func:`triangle` and :func:`fall_rule` inside its own vectorisable loops) and
:func:`pendubot.control.sliding_mode_regulator.smr_law` (:func:`normalised_weights`, with the
``q1``-derivatives), as small compiled kernels, and the NumPy twins :func:`memberships` and
:func:`normalised_memberships` used by the design classes (the same floating-point operations in
the same order, so the same bits).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel

__all__ = ["triangle", "slopes", "membership", "membership_slope", "triangle_slope", "interval",
           "fall_rule", "rise_rule", "active_rules", "blend_weights", "normalised_weights",
           "normalised_pair", "normalised_from", "memberships", "normalised_memberships"]


# --- compiled kernels ------------------------------------------------------------------------
_U1 = np.uint64(1)
_U2 = np.uint64(2)


@kernel
def triangle(lo, hi, x1, r_rise, r_fall):
    """The triangle of section III-A (step 2) rising from ``lo`` and falling to ``hi`` [rad],
    at ``x1``; ``r_rise = 1 / (mid - lo)`` and ``r_fall = 1 / (hi - mid)`` [1/rad] are the
    slopes (:func:`slopes`), so that the lanes' loop of
    :func:`pendubot.control.ts_fuzzy.ts_law_lanes` divides once per rule, not once per lane."""
    m = min((x1 - lo) * r_rise, (hi - x1) * r_fall)
    return m if m > 0.0 else 0.0


@kernel
def slopes(lo, mid, hi):
    """``(1 / (mid - lo), 1 / (hi - mid))``: the slopes of :func:`triangle`."""
    return 1.0 / (mid - lo), 1.0 / (hi - mid)


@kernel
def membership(a, i, x1):
    """Triangular membership ``M_i(x1)`` of section III-A (step 2), ``i`` counted from 0.

    ``a[i:i+3]`` are the rule's breakpoints [rad] (``a`` may be a longer array holding them at
    an offset): rule ``i`` rises on ``[a_i, a_{i+1}]`` and falls on ``[a_{i+1}, a_{i+2}]``.
    """
    s = a[i:]  # (constant indices into a view: no per-element negative-index check)
    r_rise, r_fall = slopes(s[0], s[1], s[2])
    return triangle(s[0], s[2], x1, r_rise, r_fall)


@kernel
def membership_slope(a, i, x1):
    """``dM_i/dx1`` of :func:`membership` [1/rad] (0 outside its support)."""
    s = a[i:]
    r_rise, r_fall = slopes(s[0], s[1], s[2])
    return triangle_slope(s[0], s[2], x1, r_rise, r_fall)


@kernel
def triangle_slope(lo, hi, x1, r_rise, r_fall):
    """``dM/dx1`` [1/rad] of :func:`triangle` (same arguments) at ``x1``: ``r_rise`` on its
    rising side, ``-r_fall`` on its falling side (the smaller of the two sides' values, as
    :func:`triangle` takes it), 0 outside its support; no division."""
    rise = (x1 - lo) * r_rise
    fall = (hi - x1) * r_fall
    if min(rise, fall) <= 0.0:
        return 0.0
    return r_rise if rise < fall else -r_fall


@kernel
def interval(a, off, n, x1):
    """``j`` with ``b[j] <= x1 < b[j+1]`` among the ``n`` increasing breakpoints
    ``b = a[off : off + n]`` (``a`` is a law's ``theta``, say, holding them at the offset
    ``off``): ``-1`` below ``b[0]`` (or for a NaN ``x1``), ``n - 1`` at or above ``b[n-1]``; the
    number of breakpoints ``<= x1``, less one (the form
    :func:`pendubot.control.ts_fuzzy.ts_law_lanes` counts in)."""
    j = 0
    while j < n and a[off + j] <= x1:
        j += 1
    return j - 1


@kernel
def fall_rule(j, nr):
    """The rule falling on interval ``j`` (:func:`interval`) of ``nr`` rules, clamped to
    ``[0, nr - 1]``: outside every support, the rule that acts alone.  Generic in the type of
    ``j`` (an integer, or a float count in the lanes' loop)."""
    return max(min(j - 1, nr - 1), 0)


@kernel
def is_fall_rule(i, nr, a_next, a_after, x1):
    """Whether rule ``i`` of ``nr`` is :func:`fall_rule` of :func:`interval` at ``x1``, from
    the rule's breakpoints ``a_next = a_{i+1}`` and ``a_after = a_{i+2}`` (increasing
    breakpoints): the number of breakpoints ``<= x1`` is then ``i + 2`` (at most 2 for the
    first rule, at least ``nr + 1`` for the last; a NaN ``x1`` counts none, so rule 0).  A
    test per rule without the search, for the lanes' loop of
    :func:`pendubot.control.ts_fuzzy.ts_law_lanes`."""
    return (i == 0 or a_next <= x1) and (i == nr - 1 or not a_after <= x1)


@kernel
def rise_rule(j, nr):
    """The rule rising on interval ``j`` (:func:`interval`) of ``nr`` rules, clamped to
    ``[0, nr - 1]`` (it equals :func:`fall_rule` below ``a_1`` and above ``a_nr``)."""
    return min(max(j, 0), nr - 1)


@kernel
def active_rules(a, off, nr, x1):
    """``(i_fall, i_rise)``: the two rules of ``nr`` (breakpoints ``a[off : off + nr + 2]``)
    that can be non-zero at ``x1`` (module docstring); equal outside ``[a_1, a_nr)``."""
    j = interval(a, off, nr + 2, x1)
    return fall_rule(j, nr), rise_rule(j, nr)


@kernel
def blend_weights(a, off, nr, x1):
    """``(i_fall, i_rise, m_fall, m_rise)``: the active rules of ``nr`` (breakpoints
    ``a[off : off + nr + 2]``) and their memberships, the blend of eq. (3) being
    ``(m_fall y_fall + m_rise y_rise) / (m_fall + m_rise)``.

    ``m_rise = 0`` when both indices are the same rule; outside every support (both
    memberships zero) ``m_fall = 1``, so that the nearest rule ``i_fall`` acts alone.
    """
    i_fall, i_rise = active_rules(a, off, nr, x1)
    m_fall = membership(a, off + i_fall, x1)
    m_rise = membership(a, off + i_rise, x1) if i_rise != i_fall else 0.0
    if m_fall + m_rise <= 0.0:  # outside every support: i_fall is the nearest rule
        m_fall = 1.0
    return i_fall, i_rise, m_fall, m_rise


@kernel
def normalised_weights(a, off, nr, x1):
    """``(i_fall, i_rise, mu_fall, mu_rise, dmu_fall, dmu_rise)``: the active rules of ``nr``
    (breakpoints ``a[off : off + nr + 2]``), their normalised memberships
    ``mu_i = M_i / sum M`` of eq. (3) and the ``x1``-derivatives ``dmu_i/dx1`` [1/rad];
    outside every support ``mu_fall = 1`` (the nearest rule alone) and the rest is zero."""
    i_fall, i_rise = active_rules(a, off, nr, x1)
    mu_f, mu_r, dmu_f, dmu_r = normalised_pair(a, off, x1, i_fall, i_rise)
    return i_fall, i_rise, mu_f, mu_r, dmu_f, dmu_r


@kernel
def normalised_pair(a, off, x1, i_fall, i_rise):
    """``(mu_fall, mu_rise, dmu_fall, dmu_rise)`` of :func:`normalised_weights` for its active
    rules ``i_fall``, ``i_rise`` (:func:`active_rules`, or :func:`fall_rule` and
    :func:`rise_rule` of the interval counted across the lanes of
    :func:`pendubot.control.sliding_mode_regulator.smr_law_lanes`)."""
    # (the breakpoints by unsigned indices: no view, no check for a negative index)
    j = np.uint64(off + i_fall)
    lo, mid, hi = a[j], a[j + _U1], a[j + _U2]
    r_rise, r_fall = slopes(lo, mid, hi)
    m_f = triangle(lo, hi, x1, r_rise, r_fall)
    dm_f = triangle_slope(lo, hi, x1, r_rise, r_fall)
    m_r = 0.0
    dm_r = 0.0
    if i_rise != i_fall:
        j = np.uint64(off + i_rise)
        lo, mid, hi = a[j], a[j + _U1], a[j + _U2]
        r_rise, r_fall = slopes(lo, mid, hi)
        m_r = triangle(lo, hi, x1, r_rise, r_fall)
        dm_r = triangle_slope(lo, hi, x1, r_rise, r_fall)
    return normalised_from(m_f, dm_f, m_r, dm_r)


@kernel
def normalised_from(m_f, dm_f, m_r, dm_r):
    """``(mu_fall, mu_rise, dmu_fall, dmu_rise)`` from the two active rules' memberships
    ``m`` and slopes ``dm`` (``m_r = dm_r = 0`` when one rule acts): ``mu_i = m_i / (m_f +
    m_r)`` and its derivative; outside every support (``m_f + m_r <= 0``) the nearest rule
    alone, ``(1, 0, 0, 0)``.  Both cases are computed and one chosen, so that a loop over
    lanes (:func:`pendubot.control.sliding_mode_regulator.smr_law_lanes`) vectorizes."""
    tot = m_f + m_r
    dtot = dm_f + dm_r
    inv = 1.0 / tot  # (one division for the four quotients)
    inv2 = inv * inv
    inside = not tot <= 0.0  # (a NaN membership stays NaN, as the plain branch had it)
    mu_f = m_f * inv if inside else 1.0
    mu_r = m_r * inv if inside else 0.0
    dmu_f = (dm_f * tot - m_f * dtot) * inv2 if inside else 0.0
    dmu_r = (dm_r * tot - m_r * dtot) * inv2 if inside else 0.0
    return mu_f, mu_r, dmu_f, dmu_r


# --- NumPy twins -----------------------------------------------------------------------------
def memberships(a, q1) -> np.ndarray:
    """Memberships ``M_i(q1)`` of every rule on the breakpoints ``a`` (nr + 2,) [rad], shape
    (n, nr) for ``q1`` of any shape with n values: :func:`membership` for each (the same
    operations, so the same bits)."""
    a = np.asarray(a, dtype=float)
    q = np.atleast_1d(np.asarray(q1, dtype=float)).reshape(-1, 1)
    lo, mid, hi = a[:-2], a[1:-1], a[2:]
    r_rise = 1.0 / (mid - lo)
    r_fall = 1.0 / (hi - mid)
    m = np.minimum((q - lo) * r_rise, (hi - q) * r_fall)
    return np.where(m > 0.0, m, 0.0)


def normalised_memberships(a, q1) -> np.ndarray:
    """Normalised memberships ``mu_i(q1) = M_i / sum M`` of eq. (3), shape (n, nr) as
    :func:`memberships`; outside every support the rule whose ``q1^0 = a_{i+1}`` is nearest
    has 1, the others 0."""
    a = np.asarray(a, dtype=float)
    q = np.atleast_1d(np.asarray(q1, dtype=float)).ravel()
    M = memberships(a, q)
    tot = M.sum(axis=1)
    out = np.where(tot[:, None] > 0, M / np.where(tot > 0, tot, 1.0)[:, None], 0.0)
    centres = a[1:-1]
    for n in np.flatnonzero(tot <= 0):
        out[n, np.argmin(np.abs(q[n] - centres))] = 1.0
    return out
