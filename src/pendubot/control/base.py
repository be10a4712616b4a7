"""What every controller design provides to the simulator.

A design is a frozen dataclass built from a plant and a reference.  The simulator needs only
four things from it, the same for every controller:

``LAW_ID``
    class attribute: which compiled law :func:`pendubot.control.dispatch.evaluate_law` runs;
``law_params()``
    the flat float64 parameter array ``theta`` that law reads;
``initial_law_state()``
    the law's internal state ``z`` at ``t = 0`` (integrators of higher-order sliding modes;
    shape ``(NZ,)`` with ``NZ = 4`` for every law, unused entries zero);
``reference``
    the :class:`~pendubot.reference.Exosystem` whose state ``w`` the law reads.

Every compiled law has the signature ``law(theta, t, x, trig, w, z, h) -> u``: time ``t`` [s],
measured state ``x`` (4,), ``trig = (sin x[0], cos x[0], sin x[1], cos x[1])`` (a tuple of
floats, :func:`pendubot.model.kernels.angle_trig`: the simulator computes the sines and
cosines once per step and shares them with the plant when the measurement is exact),
exosystem state ``w`` (nw,), law state ``z`` (NZ,) updated in place, controller sample
period ``h`` [s]; it returns the shoulder torque command ``u`` [N m].
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..reference import Exosystem

__all__ = ["ControllerDesign", "NZ", "LAW_TS", "LAW_SMC", "LAW_SMR", "LAW_EXACT"]

#: Length of every law's internal state vector ``z``.
NZ = 4

#: Law identifiers (the branches of :func:`pendubot.control.dispatch.evaluate_law`).
LAW_TS = 0
LAW_SMC = 1
LAW_SMR = 2  # sliding-mode regulator (control/sliding_mode_regulator.py)
LAW_EXACT = 3  # exact nonlinear output regulator (control/exact.py)


class ControllerDesign:
    """Mixin with the simulator-facing protocol; subclasses are frozen dataclasses."""

    LAW_ID: ClassVar[int]
    #: Short name used by the CLI (``ts``, ``smc``, ...).
    NAME: ClassVar[str]
    reference: Exosystem

    def law_params(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def initial_law_state(self) -> np.ndarray:
        """Law state ``z`` at ``t = 0``, shape (NZ,)."""
        return np.zeros(NZ)

    def control(self, t: float, x, w=None, z=None, h: float = 0.0) -> float:
        """Evaluate the compiled law once from Python (``w`` defaults to the reference's at ``t``)."""
        from ..model.kernels import angle_trig
        from .dispatch import evaluate_law

        x = np.ascontiguousarray(x, dtype=np.float64)
        w = self.reference.w(t) if w is None else np.ascontiguousarray(w, dtype=np.float64)
        z = self.initial_law_state() if z is None else z
        return float(evaluate_law(self.LAW_ID, self.law_params(), float(t), x,
                                  angle_trig(x[0], x[1]), w, z, float(h)))

    def describe(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError
