"""Linear state feedback about an equilibrium, ``u = u_eq - K (x - x_eq)`` (python-control's
sign convention)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from ..errors import PendubotError
from ..reference import Exosystem
from .base import ControllerDesign

__all__ = ["StateFeedback", "wrap_angle"]


@kernel
def wrap_angle(e):
    """``e`` wrapped to ``(-pi, pi]``: ``e + 2 pi floor((pi - e) / (2 pi))``."""
    return e + 2.0 * math.pi * math.floor((math.pi - e) / (2.0 * math.pi))


@kernel
def state_feedback_law(theta, t, x, trig, w, z, h):
    """``u = u_eq - K (x - x_eq)`` with the angle errors wrapped to ``(-pi, pi]``;
    ``theta = [K (4), x_eq (4), u_eq]``."""
    e0 = wrap_angle(x[0] - theta[4])
    e1 = wrap_angle(x[1] - theta[5])
    return theta[8] - (theta[0] * e0 + theta[1] * e1 + theta[2] * (x[2] - theta[6])
                       + theta[3] * (x[3] - theta[7]))


def _gain(K) -> np.ndarray:
    if isinstance(K, tuple) and len(K) == 3:  # python-control's lqr(...) -> (K, S, E)
        K = K[0]
    if isinstance(K, (str, bytes, bool)):
        raise PendubotError(f"K must be a (1, 4) or (4,) gain array, got {K!r}")
    try:
        k = np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError):
        raise PendubotError(f"K must be a (1, 4) or (4,) gain array, got {type(K).__name__}") \
            from None
    if k.shape not in ((4,), (1, 4)):
        raise PendubotError(f"K must have shape (1, 4) or (4,), got {k.shape}")
    if not np.all(np.isfinite(k)):
        raise PendubotError("K must be finite")
    return k.ravel()


@dataclass(frozen=True, eq=False)
class StateFeedback(ControllerDesign):
    """Linear state feedback ``u = u_eq - K (x - x_eq)`` [N m].

    Parameters
    ----------
    K : array_like, shape (1, 4) or (4,)
        Gain, as python-control's ``lqr`` / ``place`` return it (``lqr``'s whole result
        ``(K, S, E)`` is accepted too); ``u = -K x`` in the error coordinates.
    x_eq : array_like, shape (4,)
        Equilibrium ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s]; the angle errors
        ``q - q_eq`` are wrapped to ``(-pi, pi]``.
    u_eq : float
        Torque at the equilibrium [N m].
    reference : Exosystem, optional
        The reference recorded as ``y_ref``.

    Examples
    --------
    >>> import control, numpy as np, pendubot as pb
    >>> plant = pb.Pendubot()
    >>> A, B = plant.linearize([np.pi / 2, 0, 0, 0])
    >>> K, S, E = control.lqr(A, B, np.diag([10, 10, 1, 1]), 1.0)
    >>> balance = pb.StateFeedback(K, [np.pi / 2, 0, 0, 0])
    """

    LAW: ClassVar[Any] = state_feedback_law
    NAME: ClassVar[str] = "state-feedback"

    K: Any
    x_eq: Any = (math.pi / 2, 0.0, 0.0, 0.0)
    u_eq: float = 0.0
    reference: Exosystem = field(default_factory=Exosystem.sine)

    def __post_init__(self) -> None:
        from ..errors import require_finite
        from ..model import as_state

        k = _gain(self.K)
        x_eq = as_state(self.x_eq, "x_eq")
        u_eq = require_finite("u_eq", self.u_eq)
        object.__setattr__(self, "K", k.reshape(1, 4))
        object.__setattr__(self, "x_eq", x_eq)
        object.__setattr__(self, "u_eq", u_eq)
        theta = np.concatenate([k, x_eq, [u_eq]])
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    def law_params(self) -> np.ndarray:
        """``theta = [K, x_eq, u_eq]`` of :func:`state_feedback_law`."""
        return self._theta

    def describe(self) -> str:
        return (f"state feedback u = {self.u_eq:g} - K (x - x_eq), K = "
                f"{np.array2string(self.K.ravel(), precision=5)}, x_eq = "
                f"{np.array2string(self.x_eq, precision=5)}")
