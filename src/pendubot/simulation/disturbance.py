"""Additive shoulder-torque disturbances (the paper's Fig. 8 robustness test).

The paper injects disturbances at ``t = 4 s`` and ``t = 8 s`` but gives neither their kind
nor their size.  :meth:`Disturbance.paper` uses rectangular torque pulses added to the
controller's output at the shoulder, ``tau = u + d(t)``: +1.5 N m over [4.0, 4.2) s and
-1.5 N m over [8.0, 8.2) s.  Why this size (chosen for visibility and fairness, not to match
the paper's pictures):

* scale: 1.5 N m is about three quarters of the static torque that holds link 1 horizontal
  against gravity with link 2 upright, ``(m1 lc1 + m2 l1) g = 1.94 N m`` (Table 1), and
  well below the largest torque the TS regulator uses in the nominal run;
* visible: with the TS regulator the pulses throw ``q2`` visibly off its nominal trajectory
  in Fig. 8, against the 1 rad sine (by more than 3 % of the sine's amplitude, checked by
  ``tests/test_reproduce.py``); a smaller pulse was hard to see at that scale;
* fair to the sliding-mode controller: the pulse enters where ``u`` does (a matched
  disturbance), so on the surface ``ds/dt = g4 (d - rho psi(s))`` and ``s ds/dt < 0`` is
  kept while ``|d| < |rho| = 2 N m``.  1.5 N m stays inside that bound with margin: it tests
  the regime the paper's robustness claim is about, where the sign law rejects the pulse
  (the Delta q2 panel of Fig. 8 shows how little it moves ``q2``), rather than a pulse that
  by construction breaks the sliding mode.  Larger pulses are a matter for robustness
  campaigns (``Disturbance.paper(amplitude=...)``);
* the TS regulator recovers: ``q2`` returns to its undisturbed trajectory within about 2 s
  of each pulse (checked by ``tests/test_reproduce.py`` and stated in the report).

The measured effects of these pulses: ``docs/design/simulation.md``, "Disturbances".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PendubotError, number, show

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
            object.__setattr__(self, name, number(f"torque pulse {name}", getattr(self, name)))
        if self.start < 0 or self.duration <= 0:
            raise PendubotError("torque pulse needs start >= 0 s and duration > 0 s")


@dataclass(frozen=True)
class Disturbance:
    """A sum of shoulder-torque pulses ``d(t)``, applied as ``tau = u + d(t)``."""

    pulses: tuple[TorquePulse, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.pulses, (str, bytes)) or not hasattr(self.pulses, "__iter__"):
            raise PendubotError(f"disturbance pulses must be a sequence of TorquePulse, got "
                                f"{show(self.pulses)}")
        pulses = tuple(self.pulses)
        for i, p in enumerate(pulses):
            if not isinstance(p, TorquePulse):
                raise PendubotError(f"disturbance pulse {i} must be a TorquePulse, got "
                                    f"{show(p)}")
        object.__setattr__(self, "pulses", pulses)

    @classmethod
    def paper(cls, amplitude: float = 1.5, duration: float = 0.2) -> "Disturbance":
        """The Fig. 8 test: ``+amplitude`` at 4 s and ``-amplitude`` at 8 s, ``duration`` long.

        Parameters
        ----------
        amplitude : float
            Pulse height [N m]; 1.5 N m by default (the choice is argued in the module
            docstring: visible in Fig. 8, below the sliding-mode gain ``|rho| = 2 N m``).
        duration : float
            Pulse length [s], > 0.
        """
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
