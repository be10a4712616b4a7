r"""Energy-based swing-up of the Pendubot (Fantoni, Lozano and Spong, IEEE TAC 45(4), 2000).

With ``E`` the total energy (:func:`pendubot.model.kernels.mechanical_energy`), ``E_top`` its
value at rest upright (``q1 = pi/2, q2 = 0`` here) and the Lyapunov function

    V = kE/2 (E - E_top)^2 + kD/2 dq1^2 + kP/2 (q1 - pi/2)^2,

passivity (``dE/dt = dq1 tau``) and the first row of ``ddq = D^-1 ([tau, 0] - C dq - G)`` give
``dV/dt = dq1 (kE (E - E_top) tau + kD ddq1 + kP (q1 - pi/2))``; the law makes this
``-kV dq1^2``:

    tau = -(kV dq1 Delta + kP (q1 - pi/2) Delta + kD (D12 H2 - D22 H1))
          / (kE (E - E_top) Delta + kD D22),

``H = C(q, dq) dq + G(q)``, ``Delta = D11 D22 - D12^2``.  A controller of the compiled
simulator like the others (:func:`energy_swingup_law`); it swings up but does not balance: the
catch and the balance are the swing-up supervisor's (:mod:`pendubot.control.supervisor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from ..errors import PendubotError, require_positive
from ..model import N_PARAMS, Pendubot, PendubotParams, as_state
from ..model.kernels import (angle_trig, coriolis_terms_trig, gravity_terms_trig,
                             mass_matrix_terms_trig, mechanical_energy, potential_energy)
from ..reference import Exosystem
from .base import NZ, ControllerDesign

__all__ = ["EnergySwingUp", "energy_swingup_law", "energy_swingup_terms", "THETA_LAYOUT"]

#: Layout of :meth:`EnergySwingUp.law_params`: the plant array ``p`` (8), then the gains.
THETA_LAYOUT = ("p[0..7]", "kE", "kD", "kP", "kV")
_IKE, _IKD, _IKP, _IKV = N_PARAMS, N_PARAMS + 1, N_PARAMS + 2, N_PARAMS + 3

_HALF_PI = math.pi / 2


def _kd_min(p: np.ndarray, k_e: float) -> float:
    """``2 kE E_top max_q2 Delta(q2) / D22`` (see :class:`EnergySwingUp`, ``kD_min``)."""
    d11, d12, d22 = mass_matrix_terms_trig(p, 0.0)  # cos q2 = 0: the largest Delta
    return float(2.0 * k_e * potential_energy(p, _HALF_PI, 0.0) * (d11 * d22 - d12 * d12) / d22)


@kernel
def energy_swingup_terms(theta, x, trig):
    """Numerator and denominator of the law: ``tau = -num / den`` (module docstring).

    Parameters
    ----------
    theta : (12,) float64
        :meth:`EnergySwingUp.law_params`.
    x : (4,) float64
        State ``[q1, q2, dq1, dq2]`` (upright ``q1 = pi/2``).
    trig : tuple of 4 floats
        ``(sin q1, cos q1, sin q2, cos q2)`` (:func:`pendubot.model.kernels.angle_trig`).

    Returns
    -------
    (float, float)
        ``num`` [J N m], ``den`` [J kg m^2]; ``den >= kD D22 - 2 kE E_top max Delta > 0``
        (checked by the design).
    """
    p = theta[:N_PARAMS]
    k_e, k_d, k_p, k_v = theta[_IKE], theta[_IKD], theta[_IKP], theta[_IKV]
    s1, c1, s2, c2 = trig
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    d11, d12, d22 = mass_matrix_terms_trig(p, c2)
    cv1, cv2 = coriolis_terms_trig(p, s2, dq1, dq2)
    g1, g2 = gravity_terms_trig(p, s1, c1, s2, c2)
    delta = d11 * d22 - d12 * d12
    e_err = mechanical_energy(p, q1, q2, dq1, dq2) - potential_energy(p, _HALF_PI, 0.0)
    num = (k_v * dq1 + k_p * (q1 - _HALF_PI)) * delta + k_d * (d12 * (cv2 + g2)
                                                             - d22 * (cv1 + g1))
    den = k_e * e_err * delta + k_d * d22
    return num, den


@kernel
def energy_swingup_law(theta, t, x, trig, w, z, h):
    """The swing-up law ``law(theta, t, x, trig, w, z, h) -> u`` [N m] (module docstring;
    Fantoni, Lozano and Spong 2000); ``t, w, z, h`` unused (no reference, no law state)."""
    num, den = energy_swingup_terms(theta, x, trig)
    return -num / den


@dataclass(frozen=True, eq=False)
class EnergySwingUp(ControllerDesign):
    """Energy-based swing-up design (Fantoni, Lozano and Spong, 2000), our angles.

    Attributes
    ----------
    params : PendubotParams
        Design model.
    kE : float
        Energy gain, > 0 (the law is homogeneous of degree 0 in ``kE, kD, kP, kV``: only
        their ratios matter).
    kD : float
        Shoulder-velocity gain, > ``kD_min`` (the gain condition).
    kP : float
        Shoulder-angle gain, > 0.
    kV : float
        Damping gain of ``dV/dt = -kV dq1^2``, > 0.
    E_top : float
        Energy at rest upright [J] (derived).
    kD_min : float
        ``2 kE E_top max_q2 Delta(q2) / D22`` (derived): since ``E >= -E_top`` everywhere
        (kinetic energy >= 0, potential >= -E_top), ``kD > kD_min`` keeps the denominator
        ``kE (E - E_top) Delta + kD D22 >= kD D22 - 2 kE E_top max Delta > 0`` at every state.
        ``Delta = D11 D22 - D12^2`` is largest at ``cos q2 = 0`` (eq. (1): ``Delta =
        const - (m2 l1 lc2 cos q2)^2``).

    Raises
    ------
    PendubotError
        A gain that is not finite and > 0, or ``kD <= kD_min``.
    """

    NAME: ClassVar[str] = "energy"
    LAW: ClassVar[Any] = energy_swingup_law

    params: PendubotParams
    kE: float
    kD: float
    kP: float
    kV: float
    E_top: float = field(init=False)
    kD_min: float = field(init=False)
    #: Recorded as ``y_ref`` only (the law tracks no reference).
    reference: Exosystem = field(default_factory=Exosystem.sine)

    #: Default gains of :meth:`design` (chosen by simulating the Table 1 and leaderboard plants
    #: from hanging: q1 -> pi/2 and E -> E_top within 20 s, see the report).
    DEFAULT_KE: ClassVar[float] = 1.0
    DEFAULT_KP: ClassVar[float] = 20.0
    DEFAULT_KV: ClassVar[float] = 2.0
    DEFAULT_KD_MARGIN: ClassVar[float] = 1.5

    def __post_init__(self) -> None:
        if not isinstance(self.params, PendubotParams):
            raise PendubotError(f"params must be a PendubotParams, got "
                                f"{type(self.params).__name__}")
        for name in ("kE", "kD", "kP", "kV"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        p = self.params.as_array()
        kd_min = _kd_min(p, self.kE)
        object.__setattr__(self, "E_top", float(potential_energy(p, _HALF_PI, 0.0)))
        object.__setattr__(self, "kD_min", kd_min)
        if not self.kD > kd_min:
            raise PendubotError(f"gain condition violated: kD = {self.kD:g} must exceed "
                                f"2 kE E_top max Delta / D22 = {kd_min:.6g} (kE = {self.kE:g}), "
                                "else the law's denominator can vanish")

    @classmethod
    def design(cls, plant: Pendubot | None = None, *, kE: float = DEFAULT_KE,
               kD: float | None = None, kP: float = DEFAULT_KP,
               kV: float = DEFAULT_KV, kD_margin: float = DEFAULT_KD_MARGIN) -> "EnergySwingUp":
        """Build the design for ``plant`` (Table 1 when None).

        Parameters
        ----------
        plant : Pendubot, optional
        kE, kP, kV : float
            Gains, > 0.
        kD : float, optional
            Default ``kD_margin kD_min``.
        kD_margin : float
            ``kD / kD_min`` when ``kD`` is not given, > 1 (default 1.5).
        """
        if plant is None:
            plant = Pendubot()
        if not isinstance(plant, Pendubot):
            raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
        if kD is None:
            if not (isinstance(kD_margin, (int, float)) and kD_margin > 1.0):
                raise PendubotError(f"kD_margin must be a number > 1 (kD above the gain "
                                    f"condition's bound), got {kD_margin!r}")
            kD = kD_margin * _kd_min(plant.p, require_positive("kE", kE))
        return cls(params=plant.params, kE=kE, kD=kD, kP=kP, kV=kV)

    def law_params(self) -> np.ndarray:
        """``theta`` of :func:`energy_swingup_law`, shape (12,): ``p`` then ``kE kD kP kV``."""
        return np.concatenate([self.params.as_array(), [self.kE, self.kD, self.kP, self.kV]])

    def torque(self, x) -> float | np.ndarray:
        """The law at state(s) ``x``: shape (4,) -> float, (N, 4) -> (N,) [N m].

        Evaluates :func:`energy_swingup_law` (the one implementation).
        """
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim == 2 and arr.shape[1] == 4:
            return np.array([self.torque(row) for row in arr])
        xs = as_state(arr)
        theta = self.law_params()
        return float(energy_swingup_law(theta, 0.0, xs, angle_trig(xs[0], xs[1]), np.zeros(1),
                                        np.zeros(NZ), 0.0))

    def denominator(self, x) -> float:
        """The law's denominator ``kE (E - E_top) Delta + kD D22`` at ``x`` (> 0 by design)."""
        xs = as_state(x)
        return float(energy_swingup_terms(self.law_params(), xs, angle_trig(xs[0], xs[1]))[1])

    def lyapunov(self, x) -> float:
        """``V(x) = kE/2 (E - E_top)^2 + kD/2 dq1^2 + kP/2 (q1 - pi/2)^2``."""
        xs = as_state(x)
        e = float(mechanical_energy(self.params.as_array(), xs[0], xs[1], xs[2], xs[3]))
        return 0.5 * (self.kE * (e - self.E_top) ** 2 + self.kD * xs[2] ** 2
                      + self.kP * (xs[0] - _HALF_PI) ** 2)

    def describe(self) -> str:
        """Gains, the derived quantities and the gain condition, as text."""
        return "\n".join([
            "energy-based swing-up (Fantoni, Lozano and Spong 2000)",
            f"  kE = {self.kE:g}, kD = {self.kD:.6g}, kP = {self.kP:g}, kV = {self.kV:g}",
            f"  E_top = {self.E_top:.6g} J",
            f"  gain condition kD > kD_min = {self.kD_min:.6g}: margin "
            f"{self.kD / self.kD_min:.3g}x",
        ])
