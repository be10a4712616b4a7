r"""Takagi-Sugeno fuzzy output regulator (paper, section III-A).

Design, the paper's five steps:

1. operating points on ``q1 + q2 = pi/2``: ``q1^0 = [20, 55, 90, 125, 160]`` deg,
   ``q2^0 = 90 deg - q1^0``;
2. triangular memberships of ``q1`` with breakpoints ``a = [-15, 20, ..., 195]`` deg
   (:mod:`pendubot.control.fuzzy`, with the blend of eq. (3))::

       M_i(x1) = max(min((x1 - a_i) / (a_{i+1} - a_i), (a_{i+2} - x1) / (a_{i+2} - a_{i+1})), 0)

3. a linearisation ``(A_i, B_i)`` at each point of the plant with the feed-forward ``G1(q)`` of
   eq. (5) in place (:meth:`pendubot.model.Pendubot.linearize_with_gravity_feedforward`);
4. a stabilising gain ``K_i`` (LQR, or pole placement);
5. the Francis equations (4) per rule with ``P_i = 0``, ``C = [0, 1, 0, 0]`` and
   ``Q_i = [q2^0(i), -k, 0]`` (correction 3), and ``L_i = Gamma_i + K_i Pi_i`` (correction 2).

Law, eq. (5) blended by the centre-average defuzzifier eq. (3)::

    u_i = -K_i (x - x0_i) + L_i w,     u = sum_i M_i(q1) u_i / sum_i M_i(q1) + G1(q)

Outside the support of every membership the nearest rule (by ``|q1 - q1^0(i)|``) acts alone.

Law parameter array ``theta`` (flat float64)::

    [0:8]  plant parameters of the design model (for G1)
    [8]    number of rules nr        [9]  exosystem dimension nw
    [10 : 12+nr]  breakpoints a [rad]
    then per rule: x0 (4), K (4), L (nw)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from .._jit import kernel
from .._memo import memoized

from ..errors import PendubotError, array, choice
from ..model import Pendubot, PendubotParams
from ..model.kernels import gravity_terms_trig
from ..reference import Exosystem
from ._inputs import checked_options, design_inputs, finite_law
from .base import ControllerDesign
from .fuzzy import blend_weights, is_fall_rule, memberships, slopes, triangle
from .linear import is_stabilizable, solve_francis, state_feedback_gain, transmission_zeros

__all__ = ["TSRule", "TSFuzzyRegulator", "PAPER_BREAKPOINTS_DEG", "ts_law", "ts_law_lanes"]

#: Membership breakpoints ``a`` of section III-A [deg].
PAPER_BREAKPOINTS_DEG = (-15.0, 20.0, 55.0, 90.0, 125.0, 160.0, 195.0)
#: Default LQR weights (state, input).
DEFAULT_LQR_Q = (100.0, 100.0, 1.0, 1.0)
DEFAULT_LQR_R = 1.0

_OFF = 10  # start of the breakpoints in theta


@kernel
def _rule_feedforward(r, nw, w):
    """``L_i w`` of eq. (5) for the rule block ``r`` (a view of ``theta`` at the block)."""
    if nw == 3:  # the paper's sine exosystem, unrolled (the same order of summation)
        return r[8] * w[0] + r[9] * w[1] + r[10] * w[2]
    lw = 0.0
    for j in range(nw):
        lw += r[8 + j] * w[j]
    return lw


@kernel
def _rule_output(r, lw, q1, q2, dq1, dq2):
    """``u_i = -K_i (x - x0_i) + L_i w`` of eq. (5) (without ``G1``) for the rule block ``r``
    and its ``lw = L_i w``."""
    return lw - (r[4] * (q1 - r[0]) + r[5] * (q2 - r[1]) + r[6] * (dq1 - r[2])
                 + r[7] * (dq2 - r[3]))


@kernel
def ts_law(theta, t, x, trig, w, z, h):
    """Blended TS law, eqs. (3) and (5), on the ``theta`` layout of this module.

    Only the two rules that can be non-zero at ``q1`` are evaluated, with the weights of
    :func:`pendubot.control.fuzzy.blend_weights` (outside every support the nearest rule, the
    first or the last, acts alone).
    """
    nr = int(theta[8])
    nw = int(theta[9])
    r0 = _OFF + nr + 2
    stride = 8 + nw
    # (on a view of the breakpoints, offset 0, as this law always read them: the same machine
    # code as before; theta itself at the offset _OFF compiles to other code)
    i_fall, i_rise, m_fall, m_rise = blend_weights(theta[_OFF:], 0, nr, x[0])
    r_fall = theta[r0 + stride * i_fall:]
    r_rise = theta[r0 + stride * i_rise:]
    u_fall = _rule_output(r_fall, _rule_feedforward(r_fall, nw, w), x[0], x[1], x[2], x[3])
    u_rise = _rule_output(r_rise, _rule_feedforward(r_rise, nw, w), x[0], x[1], x[2], x[3])
    g1, _ = gravity_terms_trig(theta, trig[0], trig[1], trig[2], trig[3])
    return (m_fall * u_fall + m_rise * u_rise) / (m_fall + m_rise) + g1


@kernel
def ts_law_lanes(theta, w, W, L, o_x, o_trig, o_u, o_tmp):
    """:func:`ts_law` for ``L`` states at once, the loops over them vectorizable (for the
    lockstep packs of :mod:`pendubot.simulation.pack`).

    ``W`` is a flat array of rows of ``L`` values (row ``r`` of lane ``l`` at ``W[r * L + l]``):
    the states in rows ``o_x .. o_x + 3``, their ``(sin q1, cos q1, sin q2, cos q2)`` in rows
    ``o_trig .. o_trig + 3``; the torques go to row ``o_u``; rows ``o_tmp .. o_tmp + 2`` are
    scratch.  Every rule is evaluated and blended with its membership, zero outside its
    support: the same value as :func:`ts_law`'s two active rules, the same bits (each nonzero
    term is the same product, summed in the same order; the zeros add nothing), tested in
    ``tests/test_ts_fuzzy.py``.  The rule that acts alone outside every support is found by
    :func:`pendubot.control.fuzzy.is_fall_rule`, a test per rule, not the search of
    :func:`pendubot.control.fuzzy.interval`.  The gains are the same for every lane (one
    ``theta``).  Written for the compiler's vectorizer (each loop over the lanes straight-line
    code on values, no address chosen per lane): the row offsets should be constants where it
    is inlined.
    """
    nr = int(theta[8])
    nw = int(theta[9])
    r0 = _OFF + nr + 2
    stride = 8 + nw
    a = theta[_OFF:]
    num, den, u_near = o_tmp * L, (o_tmp + 1) * L, (o_tmp + 2) * L
    q1r, q2r, v1r, v2r = o_x * L, (o_x + 1) * L, (o_x + 2) * L, (o_x + 3) * L
    for l in range(L):
        W[num + l] = 0.0
        W[den + l] = 0.0
        W[u_near + l] = 0.0
    for i in range(nr):
        r = theta[r0 + stride * i:]
        # the rule's x0 and K as values, not loads from theta inside the lanes' loop (which the
        # compiler cannot prove unchanged by the stores into W)
        rc = (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7])
        lw = _rule_feedforward(r, nw, w)
        lo, mid, hi = a[i], a[i + 1], a[i + 2]
        r_rise, r_fall = slopes(lo, mid, hi)
        for l in range(L):
            q1 = W[q1r + l]
            m = triangle(lo, hi, q1, r_rise, r_fall)
            ui = _rule_output(rc, lw, q1, W[q2r + l], W[v1r + l], W[v2r + l])
            W[num + l] += m * ui
            W[den + l] += m
            # ts_law's i_fall, the rule that acts alone outside every support
            near = is_fall_rule(i, nr, mid, hi, q1)
            W[u_near + l] = ui if near else W[u_near + l]
    pg = (theta[0], theta[1], theta[2], theta[3], theta[4], theta[5], theta[6], theta[7])
    for l in range(L):
        g1, _ = gravity_terms_trig(pg, W[o_trig * L + l], W[(o_trig + 1) * L + l],
                                   W[(o_trig + 2) * L + l], W[(o_trig + 3) * L + l])
        d = W[den + l]
        # outside every support the nearest rule alone (ts_law's blend with m_fall = 1); both
        # values computed, then one chosen (a choice between two loads of W would become a
        # load from a chosen address, which does not vectorize)
        blended = W[num + l] / d + g1
        alone = W[u_near + l] / 1.0 + g1
        W[o_u * L + l] = alone if d <= 0.0 else blended


@dataclass(frozen=True, eq=False)
class TSRule:
    """One rule of the TS regulator; shapes for ``n = 4`` states, ``nw`` exosystem states.

    Attributes
    ----------
    index : int
        Rule number, from 1 as in the paper.
    x0 : ndarray, shape (4,)
        Operating point ``[q1^0, q2^0, 0, 0]`` [rad, rad, rad/s, rad/s].
    A : ndarray, (4, 4)
    B : ndarray, (4, 1)
    C : ndarray, (1, 4)
        ``[0, 1, 0, 0]``: the output ``q2``.
    Qi : ndarray, (1, nw)
        Error row of correction 3: ``e = C x_tilde + Qi w``.
    K : ndarray, (1, 4)
        State feedback gain, ``u = -K x_tilde`` [N m per unit state].
    Pi : ndarray, (4, nw)
    Gamma : ndarray, (1, nw)
        Francis solutions, eq. (4).
    L : ndarray, (1, nw)
        ``Gamma + K Pi`` (correction 2).
    poles : ndarray, (4,)
        Eigenvalues of ``A - B K`` [1/s].
    zeros : ndarray
        Transmission zeros of ``(A, B, C)`` [1/s].
    stabilizable : bool
        Condition A1.
    a2_ok : bool
        Condition A2: no eigenvalue of ``S`` is a transmission zero.
    francis_residual : float
        Largest residual of eq. (4).
    """

    index: int
    x0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Qi: np.ndarray
    K: np.ndarray
    Pi: np.ndarray
    Gamma: np.ndarray
    L: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    stabilizable: bool
    a2_ok: bool
    francis_residual: float


@dataclass(frozen=True, eq=False)
class TSFuzzyRegulator(ControllerDesign):
    """Takagi-Sugeno fuzzy output regulator of section III-A (see the module docstring).

    Build it with :meth:`paper` (the paper's operating points and memberships) or
    :meth:`design` (your own).  ``rules[i].K``, ``.Pi``, ``.Gamma``, ``.L`` hold the gains.
    """

    LAW: ClassVar[Any] = ts_law
    LANE_LAW: ClassVar[Any] = ts_law_lanes
    NAME: ClassVar[str] = "ts"

    params: PendubotParams
    reference: Exosystem
    breakpoints: np.ndarray  # (nr + 2,) [rad]
    rules: tuple[TSRule, ...]
    gain_method: str = "lqr"
    lqr_Q: np.ndarray | None = None
    lqr_R: float | None = None
    _theta: np.ndarray = field(default=None, repr=False)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    @checked_options
    def paper(cls, plant: Pendubot | None = None, reference: Exosystem | None = None,
              **options) -> "TSFuzzyRegulator":
        """The paper's design: five rules on ``q1 + q2 = pi/2``, breakpoints ``a`` of step 2.

        ``options`` go to :meth:`design` (``method``, ``Q``, ``R``, ``poles``).
        """
        a = np.radians(PAPER_BREAKPOINTS_DEG)
        return cls.design(plant, reference, breakpoints=a, **options)

    @classmethod
    @checked_options
    def design(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
               breakpoints, method: str = "lqr", Q=DEFAULT_LQR_Q, R=DEFAULT_LQR_R,
               poles=None) -> "TSFuzzyRegulator":
        """Design on the operating points ``q1^0 = breakpoints[1:-1]``, ``q2^0 = pi/2 - q1^0``.

        Parameters
        ----------
        plant : Pendubot
            Design model (Table 1 when omitted).
        reference : Exosystem
            Reference to track (``Exosystem.sine()`` when omitted).
        breakpoints : array_like, shape (nr + 2,)
            Strictly increasing membership breakpoints ``a`` [rad].
        method : {"lqr", "place"}
            How ``K_i`` is chosen (step 4).
        Q, R : array_like
            LQR weights; ``Q`` a (4, 4) matrix or its diagonal (4,).
        poles : array_like, shape (4,)
            Closed-loop poles for ``method="place"`` (the same for every rule).

        Raises
        ------
        PendubotError
            If a rule fails A1 or A2, or its Francis equations cannot be solved; the message
            names the rule.
        """
        plant, reference = design_inputs(plant, reference)
        a = array("membership breakpoints", breakpoints, shape=(None,))
        if a.size < 3 or np.any(np.diff(a) <= 0):
            raise PendubotError("membership breakpoints must be >= 3 finite, increasing angles")
        choice("gain method", method, ("lqr", "place"))
        Qm = None
        if method == "lqr":
            Qm = array("LQR weight Q", Q)
            Qm = np.diag(Qm) if Qm.ndim == 1 else Qm
        try:
            rules = cls._rules(plant, reference, a, method, Qm, R, poles)
        except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            if isinstance(exc, PendubotError):
                raise
            raise PendubotError(f"TS design failed for these parameters ({type(exc).__name__}: "
                                f"{' '.join(str(exc).split())[:120]})") from None
        return cls(params=plant.params, reference=reference, breakpoints=a, rules=tuple(rules),
                   gain_method=method, lqr_Q=Qm, lqr_R=None if method != "lqr" else float(R))

    @staticmethod
    @memoized(lambda plant, reference, a, method, Qm, R, poles: (
        plant.params.as_array(), reference.S, reference.Q, reference.w0, a, method, Qm,
        None if R is None else float(R), None if poles is None else np.asarray(poles)))
    def _rules(plant: Pendubot, reference: Exosystem, a: np.ndarray, method: str, Qm, R,
               poles) -> list["TSRule"]:
        """The rules of :meth:`design` (steps 1-5 of the module docstring) on breakpoints ``a``;
        cached on disk (:func:`pendubot._memo.memoized`), as they depend on nothing else."""
        S = reference.S
        nw = reference.nw
        C = np.array([[0.0, 1.0, 0.0, 0.0]])
        eig_S = np.linalg.eigvals(S)
        rules = []
        for i, q1_0 in enumerate(a[1:-1]):
            idx = i + 1
            x0 = np.array([q1_0, math.pi / 2 - q1_0, 0.0, 0.0])
            A, B = plant.linearize_with_gravity_feedforward(x0)
            if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
                raise PendubotError(f"TS rule {idx}: the linearisation (A_{idx}, B_{idx}) is not "
                                    "finite for these parameters")
            stab = is_stabilizable(A, B)
            if not stab:
                raise PendubotError(f"TS rule {idx}: (A_{idx}, B_{idx}) is not stabilizable "
                                    "(condition A1 fails)")
            zeros = transmission_zeros(A, B, C)
            scale = 1.0 + np.abs(eig_S)
            a2 = bool(np.all([np.min(np.abs(zeros - lam), initial=np.inf) > 1e-7 * s
                              for lam, s in zip(eig_S, scale)]))
            if not a2:
                raise PendubotError(f"TS rule {idx}: an eigenvalue of S is a transmission zero "
                                    f"of (A_{idx}, B_{idx}, C) (condition A2 fails)")
            try:
                K = state_feedback_gain(A, B, method, Q=Qm, R=R, poles=poles)
            except PendubotError as exc:
                raise PendubotError(f"TS rule {idx}: {exc}") from None
            # correction 3: e = q2 - y_ref = C x_tilde + Qi w, offset on the constant mode.
            Qi = -reference.Q.reshape(1, nw).copy()
            const = _constant_mode(S, reference.w0)
            if const is None and abs(x0[1]) > 0:
                raise PendubotError(
                    f"TS rule {idx}: the exosystem has no constant mode to carry the offset "
                    f"q2^0 = {x0[1]:.3f} rad (correction 3)")
            if const is not None:
                Qi = Qi + x0[1] * const.reshape(1, nw)
            try:
                Pi, Gamma, res = solve_francis(A, B, C, S, np.zeros((4, nw)), Qi)
            except PendubotError as exc:
                raise PendubotError(f"TS rule {idx}: {exc}") from None
            L = Gamma + K @ Pi
            poles_cl = np.linalg.eigvals(A - B @ K)
            if np.any(poles_cl.real >= 0):
                raise PendubotError(f"TS rule {idx}: the gain does not stabilise A - B K")
            rules.append(TSRule(idx, x0, A, B, C, Qi, K, Pi, Gamma, L, poles_cl, zeros,
                                stab, a2, res))
        return rules

    def __post_init__(self) -> None:
        nw = self.reference.nw
        parts = [self.params.as_array(), [len(self.rules), nw], self.breakpoints]
        for r in self.rules:
            parts += [r.x0, r.K.ravel(), r.L.ravel()]
        theta = np.concatenate([np.asarray(p, dtype=float) for p in parts])
        finite_law("TS fuzzy", theta)
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    # -- simulator protocol ---------------------------------------------------------------
    def law_params(self) -> np.ndarray:
        """Flat ``theta`` of the compiled law (layout in the module docstring)."""
        return self._theta

    def memberships(self, q1) -> np.ndarray:
        """Membership degrees ``M_i(q1)``: shape (nr,) for scalar ``q1``, (n, nr) for (n,)."""
        out = memberships(self.breakpoints, q1)  # (pendubot.control.fuzzy.memberships)
        return out[0] if np.ndim(q1) == 0 else out

    def describe(self) -> str:
        """Human-readable listing of every rule (used by ``pendubot design``)."""
        np_opts = dict(precision=5, suppress_small=True, max_line_width=110)
        lines = [f"TS fuzzy regulator: {len(self.rules)} rules, gains by {self.gain_method}",
                 "membership breakpoints a [deg]: "
                 + np.array2string(np.degrees(self.breakpoints), precision=2)]
        for r in self.rules:
            lines += [
                "",
                f"rule {r.index}: q1^0 = {math.degrees(r.x0[0]):.2f} deg, "
                f"q2^0 = {math.degrees(r.x0[1]):.2f} deg",
                "  A =\n" + _indent(np.array2string(r.A, **np_opts)),
                "  B^T = " + np.array2string(r.B.ravel(), **np_opts),
                "  K = " + np.array2string(r.K.ravel(), **np_opts),
                "  Pi =\n" + _indent(np.array2string(r.Pi, **np_opts)),
                "  Gamma = " + np.array2string(r.Gamma.ravel(), **np_opts),
                "  L = " + np.array2string(r.L.ravel(), **np_opts),
                "  closed-loop eigenvalues = " + np.array2string(r.poles, **np_opts),
                "  transmission zeros (tau -> q2) = " + np.array2string(r.zeros, **np_opts),
                f"  A1 stabilizable: {'yes' if r.stabilizable else 'NO'}; "
                f"A2 no eigenvalue of S is a zero: {'yes' if r.a2_ok else 'NO'}; "
                f"Francis residual {r.francis_residual:.2e}",
            ]
        return "\n".join(lines)


def _constant_mode(S: np.ndarray, w0: np.ndarray) -> np.ndarray | None:
    """Row ``c`` with ``c w(t) = 1`` for all ``t`` (a constant mode), or None.

    Such a row satisfies ``c S = 0`` and ``c w0 = 1``; for the paper's exosystem it is
    ``[1, 0, 0]`` (``w1 = 1``).
    """
    u, s, vh = np.linalg.svd(S.T)
    null = vh[np.sum(s > 1e-12 * max(1.0, s.max(initial=0.0))):]  # rows c with S^T c = 0
    for c in null:
        if abs(c @ w0) > 1e-12:
            return c / (c @ w0)
    return None


def _indent(text: str, pad: str = "    ") -> str:
    return "\n".join(pad + line for line in text.splitlines())
