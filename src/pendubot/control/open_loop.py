"""Open loop: a shoulder torque that does not look at the state."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from ..errors import PendubotError
from ..reference import Exosystem
from .base import ControllerDesign

__all__ = ["OpenLoop"]

_CONSTANT = 0.0
_SAMPLED = 1.0


@kernel
def open_loop_law(theta, t, x, trig, w, z, h):
    """``u = theta[1]`` (constant), or ``u = a[k]`` with ``k = round(t / dt)`` clipped to the
    samples ``a = theta[3:]`` at steps ``dt = theta[2]`` (the last one held)."""
    if theta[0] == _CONSTANT:
        return theta[1]
    n = theta.shape[0] - 3
    k = int(math.floor(t / theta[2] + 0.5))
    if k >= n:
        k = n - 1
    if k < 0:
        k = 0
    return theta[3 + k]


@dataclass(frozen=True, eq=False)
class OpenLoop(ControllerDesign):
    """Apply a given shoulder torque: a number, an array sampled at ``dt``, or a function of t.

    Parameters
    ----------
    u : float, array_like of shape (n,), or callable
        The torque [N m]: a constant; samples ``u[k]`` held over ``[k dt, (k + 1) dt)`` (the
        last one held after the end; ``dt`` must then be given); or ``u(t) -> float``, which
        runs as a Python controller (:class:`pendubot.Controller`), called at every sample.
    dt : float, optional
        Spacing of the samples [s] (the simulation step, usually).
    reference : Exosystem, optional
        The reference recorded as ``y_ref`` (the paper's sinusoid by default).

    Examples
    --------
    >>> import pendubot as pb
    >>> res = pb.simulate(pb.Pendubot(), pb.OpenLoop(0.0), duration=1.0, x0="hanging")
    """

    LAW: ClassVar[Any] = open_loop_law
    NAME: ClassVar[str] = "open-loop"

    u: Any = 0.0
    dt: float | None = None
    reference: Exosystem = field(default_factory=Exosystem.sine)

    def __post_init__(self) -> None:
        from ..errors import require_positive

        u = self.u
        if callable(u):
            object.__setattr__(self, "_theta", None)
            return
        if isinstance(u, (bool, str, bytes)) or np.iscomplexobj(u):
            raise PendubotError(f"open-loop torque must be a number, an array or a function "
                                f"of t, got {u!r}")
        try:
            arr = np.asarray(u, dtype=np.float64)
        except (TypeError, ValueError):
            raise PendubotError(f"open-loop torque must be a number, an array or a function "
                                f"of t, got {type(u).__name__}") from None
        if not np.all(np.isfinite(arr)):
            raise PendubotError("open-loop torque must be finite")
        if arr.ndim == 0:
            theta = np.array([_CONSTANT, float(arr), 0.0])
        elif arr.ndim == 1 and arr.size > 0:
            if self.dt is None:
                raise PendubotError("an open-loop torque array needs its sample spacing dt")
            dt = require_positive("open-loop dt", self.dt)
            theta = np.concatenate([[_SAMPLED, 0.0, dt], arr])
        else:
            raise PendubotError(f"open-loop torque array must be one-dimensional and not "
                                f"empty, got shape {arr.shape}")
        theta.setflags(write=False)
        object.__setattr__(self, "_theta", theta)

    @property
    def python(self):
        """The function of t as a Python controller ``(t, x) -> u``, or None if compiled."""
        if self._theta is not None:
            return None
        f = self.u
        return lambda t, x: f(t)

    def law_params(self) -> np.ndarray:
        """``theta`` of :func:`open_loop_law`."""
        return self._theta

    def describe(self) -> str:
        if callable(self.u):
            return f"open loop: u = {getattr(self.u, '__name__', 'function')}(t)"
        if self._theta[0] == _CONSTANT:
            return f"open loop: u = {self._theta[1]:g} N m"
        return f"open loop: {self._theta.size - 3} torque samples at dt = {self._theta[2]:g} s"
