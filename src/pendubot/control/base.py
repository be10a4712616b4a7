"""What every controller gives the simulator: a compiled law, its parameters, its reference.

The protocol is that of :class:`ControllerDesign`.  The simulator inlines the law into its loops
(:mod:`pendubot.simulation.loops`): there is no list of laws anywhere (why:
``docs/design/control.md``, section "What the simulator needs from a controller").
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..reference import Exosystem

__all__ = ["ControllerDesign", "NZ"]

#: Length of every law's internal state vector ``z``.
NZ = 4


class ControllerDesign:
    """Mixin with the simulator-facing protocol; subclasses are frozen dataclasses.

    A built-in design is a frozen dataclass built from a plant and a reference.  The simulator
    needs only these from it, the same for every controller (and for a user's numba law,
    :class:`pendubot.control.user.NumbaLaw`):

    ``LAW``
        class attribute: the compiled law, a numba function of signature
        ``law(theta, t, x, trig, w, z, h) -> u`` (below);
    ``LANE_LAW``
        class attribute, optional: the law across the lanes of a lockstep pack,
        ``lane_law(theta, w, W, L, row_x, row_trig, row_u, row_scratch)``, which writes the
        command of every lane ``l`` at ``W[row_u * L + l]`` from the lanes' states at rows
        ``row_x ..`` and their sines and cosines at rows ``row_trig ..`` of ``W`` (rows
        ``row_scratch .. row_scratch + 10`` its own scratch, ``pack.LANE_SCRATCH``), and gives
        the bits of ``LAW`` lane by lane (:mod:`pendubot.simulation.pack`); None: lane by lane;
    ``law_params()``
        the flat float64 parameter array ``theta`` that the law reads;
    ``initial_law_state()``
        the law's internal state ``z`` at ``t = 0`` (integrators of higher-order sliding modes;
        shape ``(NZ,)`` with ``NZ = 4`` for every law, unused entries zero);
    ``reference``
        the :class:`~pendubot.reference.Exosystem` whose state ``w`` the law reads.

    The law's arguments: time ``t`` [s], measured state ``x`` (4,) ``[q1, q2, dq1, dq2]``,
    ``trig = (sin x[0], cos x[0], sin x[1], cos x[1])`` (a tuple of floats,
    :func:`pendubot.model.kernels.angle_trig`: the simulator computes the sines and cosines once
    per step and shares them with the plant when the measurement is exact), exosystem state
    ``w`` (nw,), law state ``z`` (NZ,) updated in place, controller sample period ``h`` [s]; it
    returns the shoulder torque command ``u`` [N m].
    """

    #: The compiled law (a numba function, see the class docstring).
    LAW: ClassVar[Any]
    #: Its lockstep lane law, or None.
    LANE_LAW: ClassVar[Any] = None
    #: Short name used by the CLI (``ts``, ``smc``, ...).
    NAME: ClassVar[str]
    reference: Exosystem

    def law_params(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def law_functions(self) -> tuple[Any, Any]:
        """``(LAW, LANE_LAW)`` of the class: what the simulator runs.  A design whose law
        depends on its settings overrides this (read from the class: a numba function read
        through an instance would be bound to it as a method)."""
        cls = type(self)
        return cls.LAW, cls.LANE_LAW

    def initial_law_state(self) -> np.ndarray:
        """Law state ``z`` at ``t = 0``, shape (NZ,)."""
        return np.zeros(NZ)

    def control(self, t: float, x, w=None, z=None, h: float = 0.0) -> float:
        """Evaluate the compiled law once from Python (``w`` defaults to the reference's at
        ``t``)."""
        from ..model.kernels import angle_trig

        x = np.ascontiguousarray(x, dtype=np.float64)
        w = self.reference.w(t) if w is None else np.ascontiguousarray(w, dtype=np.float64)
        z = self.initial_law_state() if z is None else z
        law = self.law_functions()[0]
        return float(law(self.law_params(), float(t), x, angle_trig(x[0], x[1]), w, z,
                         float(h)))

    def describe(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError
