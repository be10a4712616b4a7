"""Users' controllers: a Python class or function, or a numba law, run by the simulator."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..errors import PendubotError
from ..reference import Exosystem
from .base import NZ, ControllerDesign

__all__ = ["Controller", "RefSample", "NumbaLaw", "law_arity"]


@dataclass(frozen=True)
class RefSample:
    """The reference at a controller sample (``y = Q w``, ``dy = Q S w``, ``ddy = Q S^2 w``).

    Attributes
    ----------
    y : float
        ``y_ref`` [rad].
    dy : float
        Its first derivative [rad/s].
    ddy : float
        Its second derivative [rad/s^2].
    w : ndarray, shape (nw,)
        The exosystem state (a copy).
    """

    y: float
    dy: float
    ddy: float
    w: np.ndarray

    @classmethod
    def of(cls, reference: Exosystem, w: np.ndarray) -> "RefSample":
        """The sample of ``reference`` at exosystem state ``w``."""
        Sw = reference.S @ w
        return cls(float(reference.Q @ w), float(reference.Q @ Sw),
                   float(reference.Q @ (reference.S @ Sw)), w.copy())


class Controller:
    """Base class of a controller written in Python; subclass it and define :meth:`control`.

    The simulator calls ``control(t, x, ref)`` at every controller sample (every step, or at
    ``Imperfections.controller_rate``), while the plant, the sensors, the actuator and the
    disturbance stay in the compiled loop.  ``reset()`` is called when a run starts.

    Attributes
    ----------
    reference : Exosystem
        Drives ``y_ref`` (and ``ref``); the paper's sinusoid unless a subclass sets another.
    name : str
        Used in results and messages (the class name by default).

    Examples
    --------
    >>> import pendubot as pb
    >>> class Damped(pb.Controller):
    ...     def control(self, t, x, ref):
    ...         return -0.5 * x[2]
    >>> res = pb.simulate(pb.Pendubot(), Damped(), duration=0.1)
    """

    reference: Exosystem | None = None

    @property
    def name(self) -> str:
        return type(self).__name__

    def control(self, t: float, x: np.ndarray, ref: RefSample) -> float:
        """The shoulder torque command [N m] at time ``t`` [s] for the measured state ``x``
        (4,) ``[q1, q2, dq1, dq2]`` and the reference sample ``ref``."""
        raise NotImplementedError(f"{type(self).__name__} must define control(t, x, ref)")

    def reset(self) -> None:
        """Called at the start of every run (clear integrators, observers, ...)."""


def law_arity(law: Any) -> int:
    """Number of parameters of a numba law's Python function; refuses any other than 7 or 2."""
    try:
        n = len(inspect.signature(law.py_func).parameters)
    except (TypeError, ValueError):
        n = -1
    if n not in (7, 2):
        raise PendubotError(
            f"numba law {getattr(law, '__name__', law)!r} must take (theta, t, x, trig, w, z, "
            f"h) or (t, x), got {n} parameters")
    return n


@dataclass(frozen=True, eq=False)
class NumbaLaw(ControllerDesign):
    """A user's numba-compiled law, run inside the compiled loop like the built-in laws.

    Parameters
    ----------
    law : numba dispatcher
        ``law(theta, t, x, trig, w, z, h) -> u`` (the protocol of :mod:`pendubot.control.base`)
        or simply ``law(t, x) -> u``, compiled with ``numba.njit``.
    theta : array_like, shape (ntheta,)
        Its parameters (float64).
    z0 : array_like, shape (4,), optional
        Its initial internal state (zeros).
    reference : Exosystem, optional
        Drives ``y_ref`` and ``w`` (the paper's sinusoid by default).
    name : str, optional
        Used in results (the function's name by default).
    """

    NAME: ClassVar[str] = "numba"

    law: Any
    theta: Any = ()
    z0: Any = None
    reference: Exosystem = field(default_factory=Exosystem.sine)
    name: str | None = None

    def __post_init__(self) -> None:
        if not (hasattr(self.law, "py_func") and hasattr(self.law, "signatures")):
            raise PendubotError(f"NumbaLaw needs a numba.njit function, got "
                                f"{type(self.law).__name__}")
        law_arity(self.law)
        try:
            theta = np.array(self.theta, dtype=np.float64).ravel()
            z0 = np.zeros(NZ) if self.z0 is None else np.array(self.z0, dtype=np.float64)
        except (TypeError, ValueError):
            raise PendubotError("NumbaLaw theta and z0 must be numeric arrays") from None
        if z0.shape != (NZ,):
            raise PendubotError(f"NumbaLaw z0 must have shape ({NZ},), got {z0.shape}")
        if theta.size == 0:
            theta = np.zeros(1)  # numba needs a typed (non-empty) array
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "z0", z0)
        if self.name is None:
            object.__setattr__(self, "name", self.law.py_func.__name__)

    def law_params(self) -> np.ndarray:
        return self.theta

    def initial_law_state(self) -> np.ndarray:
        return self.z0.copy()

    def control(self, t: float, x, w=None, z=None, h: float = 0.0) -> float:
        """Evaluate the law once from Python (``w`` defaults to the reference's at ``t``)."""
        if law_arity(self.law) == 2:
            return float(self.law(float(t), np.ascontiguousarray(x, dtype=np.float64)))
        from ..model.kernels import angle_trig

        x = np.ascontiguousarray(x, dtype=np.float64)
        w = self.reference.w(t) if w is None else np.ascontiguousarray(w, dtype=np.float64)
        z = self.initial_law_state() if z is None else z
        return float(self.law(self.theta, float(t), x, angle_trig(x[0], x[1]), w, z, float(h)))

    def describe(self) -> str:
        return f"numba law {self.name} ({self.theta.size} parameters)"
