"""Additive shoulder-torque disturbances (the paper's Fig. 8 robustness test).

The paper injects disturbances at ``t = 4 s`` and ``t = 8 s`` but gives neither their kind
nor their size.  :meth:`Disturbance.paper` uses rectangular torque pulses added to the
controller's output at the shoulder, ``tau = u + d(t)``: +1 N m over [4.0, 4.2) s and
-1 N m over [8.0, 8.2) s.  1 N m is about a third of the static torque that holds link 1
horizontal against gravity with link 2 upright (``(m1 lc1 + m2 l1) g = 1.94 N m``), large
enough to throw ``q2`` visibly off the reference in Fig. 8 and small enough for both paper
controllers to recover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import PendubotError

__all__ = ["Disturbance", "TorquePulse"]


@dataclass(frozen=True)
class TorquePulse:
    """A rectangular shoulder-torque pulse.

    Attributes
    ----------
    start : float
        Onset time [s], >= 0.
    duration : float
        Length [s], > 0.
    amplitude : float
        Torque added to the controller output [N m].
    """

    start: float
    duration: float
    amplitude: float

    def __post_init__(self) -> None:
        for name in ("start", "duration", "amplitude"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise PendubotError(f"torque pulse {name} must be a finite number, got {v!r}")
        if self.start < 0 or self.duration <= 0:
            raise PendubotError("torque pulse needs start >= 0 s and duration > 0 s")


@dataclass(frozen=True)
class Disturbance:
    """A sum of shoulder-torque pulses ``d(t)``, applied as ``tau = u + d(t)``."""

    pulses: tuple[TorquePulse, ...] = ()

    @classmethod
    def paper(cls, amplitude: float = 1.0, duration: float = 0.2) -> "Disturbance":
        """The Fig. 8 test: ``+amplitude`` at 4 s and ``-amplitude`` at 8 s, ``duration`` long."""
        return cls((TorquePulse(4.0, duration, amplitude), TorquePulse(8.0, duration, -amplitude)))

    @classmethod
    def none(cls) -> "Disturbance":
        """No disturbance."""
        return cls(())

    def as_array(self) -> np.ndarray:
        """Rows ``[t_on, t_off, amplitude]``, shape (npulse, 3), for the compiled loop."""
        if not self.pulses:
            return np.zeros((0, 3))
        return np.array([[p.start, p.start + p.duration, p.amplitude] for p in self.pulses])

    def __call__(self, t) -> np.ndarray:
        """``d(t)`` [N m] for scalar or array ``t``."""
        t = np.asarray(t, dtype=float)
        d = np.zeros_like(t)
        for p in self.pulses:
            d = d + np.where((t >= p.start) & (t < p.start + p.duration), p.amplitude, 0.0)
        return d

    def to_dict(self) -> dict:
        """JSON-friendly description."""
        return {"pulses": [dict(start=p.start, duration=p.duration, amplitude=p.amplitude)
                           for p in self.pulses]}
