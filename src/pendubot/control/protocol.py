"""The one entry from any controller to the simulator: :func:`bind`."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import PendubotError
from ..reference import Exosystem
from .base import NZ, ControllerDesign
from .user import Controller, NumbaLaw, RefSample, law_arity

__all__ = ["LawBinding", "bind", "check_command"]


@dataclass(frozen=True, eq=False)
class LawBinding:
    """A controller as the simulator runs it.

    Attributes
    ----------
    name : str
        For results and messages.
    reference : Exosystem
        Drives ``y_ref``.
    law, lane_law : numba dispatchers or None
        The compiled law and its lane law (:mod:`pendubot.control.base`); ``law`` is None
        for a Python controller.
    arity : int
        7 for the full law protocol, 2 for a numba ``law(t, x)``.
    theta : ndarray, (ntheta,)
        Law parameters (read-only, so that every run passes the law one array type).
    z0 : ndarray, (NZ,)
        Initial law state.
    python : callable or None
        ``python(t, x, w) -> u`` for a Python controller (``x``, ``w`` copies).
    reset : callable or None
        Called at the start of a run.
    user : bool
        A user's controller (a non-finite command is then an error of that controller).
    design_params : dict or None
        The design model's parameters, when there is one (``Result.config``).
    """

    name: str
    reference: Exosystem
    law: Any
    lane_law: Any
    arity: int
    theta: np.ndarray
    z0: np.ndarray
    python: Callable[[float, np.ndarray, np.ndarray], Any] | None
    reset: Callable[[], None] | None
    user: bool
    design_params: dict | None


def check_command(u: Any, name: str, t: float) -> float:
    """``u`` as a float, or a :class:`PendubotError` naming the controller ``name`` and ``t``."""
    if isinstance(u, float) and math.isfinite(u):  # float, np.float64: the common case, first
        return float(u)
    if isinstance(u, np.ndarray) and u.size == 1 and u.dtype.kind in "fiu":
        u = u.reshape(())[()]
    if isinstance(u, (bool, np.bool_)) or not isinstance(u, numbers.Real):
        what = (f"an array of shape {u.shape}" if isinstance(u, np.ndarray)
                else f"{type(u).__name__} {u!r}"[:80])
        raise PendubotError(f"controller {name} returned {what} at t = {t:.6g} s; it must "
                            f"return one number (the shoulder torque in N m)")
    v = float(u)
    if not math.isfinite(v):
        raise PendubotError(f"controller {name} returned {v} at t = {t:.6g} s")
    return v


def _python(fn: Callable, name: str, reference: Exosystem, with_ref: bool):
    def call(t: float, x: np.ndarray, w: np.ndarray) -> float:
        try:
            u = fn(t, x, RefSample.of(reference, w)) if with_ref else fn(t, x)
        except PendubotError:
            raise
        except Exception as exc:  # a user's code: report it, with where it happened
            raise PendubotError(f"controller {name} raised {type(exc).__name__} at "
                                f"t = {t:.6g} s: {exc}") from exc
        return check_command(u, name, t)
    return call


def _is_numba(obj: Any) -> bool:
    return hasattr(obj, "py_func") and hasattr(obj, "signatures")


def bind(controller: Any) -> LawBinding:
    """How the simulator runs ``controller``.

    Parameters
    ----------
    controller
        A built-in design (:class:`ControllerDesign`: ``TSFuzzyRegulator``,
        ``StateFeedback``, ``OpenLoop``, ...), a :class:`NumbaLaw` or a bare numba function
        (``law(theta, t, x, trig, w, z, h)`` or ``law(t, x)``), a :class:`Controller`
        instance, or any Python callable ``controller(t, x) -> u``.

    Returns
    -------
    LawBinding

    Raises
    ------
    PendubotError
        For anything else.
    """
    if _is_numba(controller):
        controller = NumbaLaw(controller)
    if isinstance(controller, ControllerDesign):
        params = getattr(controller, "params", None)
        dparams = params.to_dict() if hasattr(params, "to_dict") else None
        py = getattr(controller, "python", None)
        name = getattr(controller, "name", None) or controller.NAME
        if py is not None:
            return LawBinding(name, controller.reference, None, None, 0, np.zeros(1),
                              np.zeros(NZ), _python(py, name, controller.reference, False),
                              None, True, dparams)
        if isinstance(controller, NumbaLaw):
            law, lane, user = controller.law, None, True
            arity = law_arity(law)
        else:
            (law, lane), user, arity = controller.law_functions(), False, 7
        theta = np.ascontiguousarray(controller.law_params(), dtype=np.float64)
        if theta.flags.writeable:  # read-only for every law: one type, so one compile
            theta = theta.copy()
            theta.setflags(write=False)
        z0 = np.ascontiguousarray(controller.initial_law_state(), dtype=np.float64)
        return LawBinding(name, controller.reference, law, lane, arity, theta, z0, None, None,
                          user, dparams)
    if isinstance(controller, Controller):
        ref = controller.reference if controller.reference is not None else Exosystem.sine()
        if not isinstance(ref, Exosystem):
            raise PendubotError(f"controller {controller.name}: reference must be an "
                                f"Exosystem, got {type(ref).__name__}")
        return LawBinding(controller.name, ref, None, None, 0, np.zeros(1), np.zeros(NZ),
                          _python(controller.control, controller.name, ref, True),
                          controller.reset, True, None)
    if callable(controller) and not isinstance(controller, type):
        name = getattr(controller, "__name__", type(controller).__name__)
        ref = Exosystem.sine()
        return LawBinding(name, ref, None, None, 0, np.zeros(1), np.zeros(NZ),
                          _python(controller, name, ref, False), None, True, None)
    raise PendubotError(f"controller must be a controller design, a pendubot.Controller, a "
                        f"numba law or a function (t, x) -> u, got {type(controller).__name__}")
