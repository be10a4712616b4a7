r"""Sliding-mode controller of section III-B, law (6) as derived in correction 4.

The surface ``s = c e + de`` on the output error ``e = q2 - Q w`` (:func:`sliding_variable`),
and the law (:func:`smc_law`): the equivalent control of the regular form plus a switching
term, the paper's ``sign(s)``, a boundary layer ``sat(s / phi)`` or ``tanh(s / phi)``
(:func:`switching_function`), or super-twisting, a second-order sliding mode
(:func:`super_twisting`, Levant 1993).  ``Q S w`` and ``Q S^2 w`` are computed from ``S`` and
``Q``, so any exosystem works.

The surface involves ``q2`` alone: the motion of ``q1`` (the zero dynamics) is left to itself
(docs/corrections.md, "What the paper does not show"; the sliding-mode regulator of
:mod:`pendubot.control.sliding_mode_regulator` slides on the whole state error instead).
The default super-twisting bound ``L``: :class:`SlidingModeController`, attribute ``st_L``;
how it trades chattering against tracking: ``docs/design/control.md``, section "Sliding-mode
controller".  The law's parameter array ``theta``: :meth:`SlidingModeController.law_params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from .._jit import kernel

from ..errors import PendubotError, choice, number, require_positive
from ..model import Pendubot, PendubotParams
from ..model.kernels import mass_matrix_terms, regular_form_terms, regular_form_terms_trig
from ..reference import Exosystem
from ._inputs import checked_options, design_inputs, finite_law
from .base import ControllerDesign

__all__ = ["SlidingModeController", "SWITCHING", "SUPER_TWISTING", "ST_RISE_TIME", "smc_law",
           "switching_function", "sign_or_sat", "super_twisting", "super_twisting_gains"]

#: Switching functions by name -> id used in the compiled law.
SWITCHING = {"sign": 0, "sat": 1, "tanh": 2, "super-twisting": 3}
#: Id of the super-twisting algorithm in :data:`SWITCHING`.
SUPER_TWISTING = SWITCHING["super-twisting"]
#: Build-up time [s] of the disturbance the default super-twisting gains are sized for.
ST_RISE_TIME = 0.1


@kernel
def switching_function(kind, s, phi):
    """``psi(s)``: 0 ``sign(s)``, 1 ``sat(s / phi)``, 2 ``tanh(s / phi)``."""
    if kind <= 1:
        return sign_or_sat(kind, s, phi)
    return math.tanh(s / phi)


@kernel
def sign_or_sat(kind, s, phi):
    """:func:`switching_function` for ``kind`` 0 (``sign(s)``) or 1 (``sat(s / phi)``) alone:
    without the branch to the C library's ``tanh``, a loop over the lanes of a pack that
    calls it is vectorized (what it saves: ``benchmarks/bench_batch.py --controller smr``)."""
    if kind == 0:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    r = s / phi
    return 1.0 if r > 1.0 else (-1.0 if r < -1.0 else r)


@kernel
def super_twisting(s, z, k1, k2, h):
    """Super-twisting term ``v = -k1 |s|^(1/2) sign(s) + zeta`` (Levant 1993); advances ``zeta``.

    With the integrator ``dzeta/dt = -k2 sign(s)``, advanced by explicit Euler with the
    controller period ``h`` after ``v`` is computed from the current ``zeta``.

    Parameters
    ----------
    s : float
        Sliding variable.
    z : (NZ,) float64
        Law state; ``z[0]`` is the integrator ``zeta`` (units of ``ds/dt``), updated in place by
        one explicit Euler step ``zeta <- zeta - h k2 sign(s)``.
    k1 : float
        Gain of the square-root term [units of ``ds/dt`` per ``sqrt(s)``].
    k2 : float
        Gain of the integral term [units of ``ds/dt`` per second].
    h : float
        Controller period [s].

    Returns
    -------
    float
        ``v``, the value ``ds/dt`` is to take (before the perturbation).
    """
    sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    v = -k1 * math.sqrt(abs(s)) * sg + z[0]
    z[0] -= h * k2 * sg
    return v


def super_twisting_gains(L: float) -> tuple[float, float]:
    """Standard super-twisting gains ``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L`` (those of Levant's
    robust differentiator, Levant 1998, 2003).

    ``L`` [units of ``ds/dt`` per second] bounds ``|d delta / dt|``, the rate of the matched
    perturbation of ``ds/dt``.
    """
    L = require_positive("super-twisting perturbation-rate bound L", L)
    return 1.5 * math.sqrt(L), 1.1 * L


@kernel
def sliding_variable(theta, x, w):
    """``s = c e + de`` with ``e = q2 - Q w``, ``de = dq2 - Q S w`` (section III-B)."""
    nw = int(theta[8])
    e = x[1]
    de = x[3]
    for j in range(nw):
        e -= theta[13 + 2 * nw + j] * w[j]  # Q w
        de -= theta[13 + j] * w[j]  # Q S w
    return theta[9] * e + de


@kernel
def smc_law(theta, t, x, trig, w, z, h):
    """Law (6) as corrected (correction 4), on the ``theta`` layout of
    :meth:`SlidingModeController.law_params`.

    In regular form ``ddq2 = g4 (tau + p4)`` (:func:`pendubot.model.kernels.regular_form_terms`).
    With ``e = q2 - Q w``, ``de = dq2 - Q S w`` and the surface ``s = c e + de`` (``c > 0``,
    :func:`sliding_variable`)::

        u_eq = g4^-1 (-c dq2 + c Q S w + Q S^2 w) - p4,      u = u_eq - rho psi(s)

    so that on the plant ``ds/dt = -g4 rho psi(s)``: with ``g4 < 0`` (``D12 > 0``) the paper's
    ``rho = -2`` gives ``s ds/dt < 0`` off the surface (for the paper's exosystem,
    ``Q S w = k a w3`` and ``Q S^2 w = -k a^2 w2``).  ``psi`` is :func:`switching_function`.

    Super-twisting (``switching="super-twisting"``, a second-order sliding mode, Levant 1993;
    Lyapunov proof: Moreno & Osorio 2012) replaces the discontinuous term by a continuous one
    with a discontinuous *derivative*.  In the sign convention of correction 4 the switching
    part ``u_sw = u - u_eq`` enters as ``ds/dt = g4 u_sw + delta`` (``g4 < 0``; ``delta`` is
    the matched perturbation, e.g. ``g4`` times a torque disturbance), and::

        u_sw = v / g4

    with ``v`` the super-twisting term of :func:`super_twisting`, so that
    ``ds/dt = v + delta``: ``s`` and ``ds/dt`` reach zero in finite time whenever
    ``|d delta / dt| <= L`` (gains of :func:`super_twisting_gains`).  The integrator ``zeta``
    is the law state ``z[0]``.
    """
    nw = int(theta[8])
    c = theta[9]
    rho = theta[10]
    g3, g4, p3, p4 = regular_form_terms_trig(theta, trig[0], trig[1], trig[2], trig[3], x[2], x[3])
    qsw = 0.0
    qs2w = 0.0
    for j in range(nw):
        qsw += theta[13 + j] * w[j]
        qs2w += theta[13 + nw + j] * w[j]
    u_eq = (-c * x[3] + c * qsw + qs2w) / g4 - p4
    s = sliding_variable(theta, x, w)
    kind = int(theta[11])
    if kind == SUPER_TWISTING:  # ds/dt = g4 u_sw: u_sw = v / g4 (docstring above)
        return u_eq + super_twisting(s, z, theta[13 + 3 * nw], theta[14 + 3 * nw], h) / g4
    return u_eq - rho * switching_function(kind, s, theta[12])


@dataclass(frozen=True, eq=False)
class SlidingModeController(ControllerDesign):
    """Sliding-mode tracking controller on ``q2`` (section III-B; law :func:`smc_law`).

    Attributes
    ----------
    params : PendubotParams
        Design model.
    reference : Exosystem
    c : float
        Surface slope [1/s], > 0.
    rho : float
        Switching gain [N m]; must have the sign of ``g4`` (negative for a Pendubot with
        ``D12 > 0``) so that ``s ds/dt < 0``.
    switching : str
        ``"sign"`` (paper), ``"sat"``, ``"tanh"`` or ``"super-twisting"``.
    phi : float
        Boundary-layer width for ``sat``/``tanh`` [1/s].
    st_L : float or None
        Super-twisting bound ``L`` on the rate of the matched perturbation of ``ds/dt``
        [rad/s^3].  ``None`` (design choice; the literature leaves ``L`` to the designer): the
        rate bound of a matched torque disturbance as large as the one the sign law is built
        to reject, ``|rho|``, that builds up within ``ST_RISE_TIME = 0.1 s``, seen through the
        largest ``|g4|`` over every elbow angle::

            L = |rho| max_q2 |g4(q2)| / ST_RISE_TIME   (paper design: 2 * 60.73 / 0.1 = 1215)

        The nominal loop has no perturbation but the integration error, so any ``L`` works
        there; a smaller ``L`` gives a smoother torque but a slower reaching phase (how much:
        ``docs/design/control.md``, section "Sliding-mode controller"); with the default the
        ``q2`` error of the paper run is that of the sign law (``tests/test_chattering.py``).
        After construction it holds the value used.
    """

    LAW: ClassVar[Any] = smc_law
    NAME: ClassVar[str] = "smc"

    params: PendubotParams
    reference: Exosystem
    c: float = 10.0
    rho: float = -2.0
    switching: str = "sign"
    phi: float = 0.05
    st_L: float | None = None
    _theta: np.ndarray = field(default=None, repr=False)

    @classmethod
    @checked_options
    def paper(cls, plant: Pendubot | None = None, reference: Exosystem | None = None, *,
              c: float = 10.0, rho: float = -2.0, switching: str = "sign",
              phi: float = 0.05, st_L: float | None = None) -> "SlidingModeController":
        """The paper's design: ``c = 10``, ``rho = -2``, ``sign(s)`` (section IV).

        ``switching`` selects a chattering reduction (``sat``, ``tanh``, ``super-twisting``);
        ``st_L`` is the super-twisting perturbation-rate bound (class attributes).
        """
        plant, reference = design_inputs(plant, reference)
        return cls(params=plant.params, reference=reference, c=c, rho=rho,
                   switching=switching, phi=phi, st_L=st_L)

    def __post_init__(self) -> None:
        c = require_positive("sliding-surface slope c", self.c)
        phi = require_positive("boundary-layer width phi", self.phi)
        choice("switching function", self.switching, tuple(SWITCHING))
        if not isinstance(self.params, PendubotParams):
            raise PendubotError(f"params must be a PendubotParams, got "
                                f"{type(self.params).__name__}")
        if not isinstance(self.reference, Exosystem):
            raise PendubotError(f"reference must be an Exosystem, got "
                                f"{type(self.reference).__name__}")
        p = self.params.as_array()
        # D12 over a full turn of q2: its sign is the sign of -g4 (Delta > 0 always).
        d12 = np.array([mass_matrix_terms(p, q2)[1] for q2 in np.linspace(-math.pi, math.pi, 361)])
        if d12.min() * d12.max() <= 0 or np.min(np.abs(d12)) < 1e-9:
            raise PendubotError("sliding-mode law (6) needs D12 != 0 for every q2, but D12 "
                                "changes sign for these parameters (g4 and p4 are singular)")
        g4_sign = -math.copysign(1.0, d12[0])
        rho = number("switching gain rho", self.rho)
        if rho * g4_sign <= 0:
            raise PendubotError(f"switching gain rho must be finite with the sign of g4 "
                                f"({'negative' if g4_sign < 0 else 'positive'}) for "
                                f"s ds/dt < 0, got {self.rho!r}")
        S, Q = self.reference.S, self.reference.Q
        if self.st_L is None:  # |rho| max|g4| / ST_RISE_TIME, class docstring (st_L)
            # g4 depends on q2 only (D does).
            g4_max = max(abs(regular_form_terms(p, 0.0, q2, 0.0, 0.0)[1])
                         for q2 in np.linspace(-math.pi, math.pi, 361))
            st_L = abs(rho) * g4_max / ST_RISE_TIME
        else:
            st_L = require_positive("super-twisting perturbation-rate bound st_L", self.st_L)
        k1, k2 = super_twisting_gains(st_L)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "rho", rho)
        object.__setattr__(self, "st_L", float(st_L))
        theta = np.concatenate([p, [self.reference.nw, c, rho, SWITCHING[self.switching], phi],
                                Q @ S, Q @ S @ S, Q, [k1, k2]])
        finite_law("sliding-mode", theta)
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    def law_params(self) -> np.ndarray:
        """Flat ``theta`` of the compiled law (float64), read by :func:`smc_law`.

        Layout::

            [0:8] design-model parameters   [8] nw   [9] c   [10] rho   [11] switching id
            [12] phi   then Q S (nw), Q S^2 (nw), Q (nw), then k1, k2 (super-twisting gains;
            unused otherwise)
        """
        return self._theta

    def sliding_variable(self, x, w) -> float:
        """``s = c e + de`` at state ``x`` (4,) and exosystem state ``w`` (nw,)."""
        return float(sliding_variable(self._theta, np.asarray(x, float), np.asarray(w, float)))

    def describe(self) -> str:
        """Human-readable listing (used by ``pendubot design``)."""
        p = self.params.as_array()
        g = [regular_form_terms(p, math.pi / 2 - q2, q2, 0.0, 0.0)[1]
             for q2 in np.linspace(-math.pi, math.pi, 73)]
        if self.switching == "super-twisting":
            k1, k2 = super_twisting_gains(self.st_L)
            switch = [
                "  switching: super-twisting, u = u_eq + v / g4, "
                "v = -k1 |s|^(1/2) sign(s) + zeta, dzeta/dt = -k2 sign(s)",
                f"  L = {self.st_L:.4g} rad/s^3, k1 = 1.5 sqrt(L) = {k1:.4g}, "
                f"k2 = 1.1 L = {k2:.4g}",
                f"  g4 over q2 in [-pi, pi]: [{min(g):.4g}, {max(g):.4g}] (never zero)",
                "  sliding condition: ds/dt = v (+ perturbation): s = ds/dt = 0 in finite time",
            ]
        else:
            switch = [
                f"  switching: u = u_eq - rho * {self.switching}(s"
                + ("" if self.switching == "sign" else f" / {self.phi:g}")
                + f"), rho = {self.rho:g} N m",
                f"  g4 over q2 in [-pi, pi]: [{min(g):.4g}, {max(g):.4g}] (never zero)",
                "  sliding condition: ds/dt = -g4 rho psi(s), g4 rho > 0, so s ds/dt < 0",
            ]
        return "\n".join([
            "Sliding-mode controller (section III-B, law (6) as in correction 4)",
            f"  surface s = c e + de, c = {self.c:g} 1/s",
            *switch,
            "  Q S = " + np.array2string(self.reference.Q @ self.reference.S, precision=5),
            "  Q S^2 = " + np.array2string(self.reference.Q @ self.reference.S @ self.reference.S,
                                           precision=5),
            "  note: the surface involves q2 only; q1 (the zero dynamics) is not controlled",
        ])
