"""The exosystem of section III-A: ``dw/dt = S w``, ``y_ref = Q w``.

The paper's sinusoid with ``S`` as corrected in ``docs/corrections.md``, correction 1
(:meth:`Exosystem.sine`); the simulator advances ``w`` by the exact transition
``expm(S dt)`` (:meth:`Exosystem.transition`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..errors import PendubotError, array, number
from ..model.trig import SINCOS_EXACT_BELOW

__all__ = ["Exosystem"]


def _matrix(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = array(f"exosystem {name}", value, shape=shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Exosystem:
    """A linear exosystem ``dw/dt = S w``, ``y_ref = Q w``, ``w(0) = w0``.

    Parameters
    ----------
    S : array_like, shape (nw, nw)
        Exosystem matrix [1/s].
    Q : array_like, shape (nw,)
        Output row, ``y_ref = Q w`` [rad].
    w0 : array_like, shape (nw,)
        Initial exosystem state.
    """

    S: np.ndarray
    Q: np.ndarray
    w0: np.ndarray
    #: ``expm(S dt)`` by step ``dt`` (:meth:`transition`), computed once (SciPy's ``expm`` is
    #: slow in a process whose numba threads are busy, and a campaign asked for it once per
    #: batch; measured: ``docs/design/model.md``); :meth:`w`, at arbitrary times, does not fill
    #: it.
    _transitions: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        S = array("exosystem S", self.S, finite=False)
        nw = S.shape[0] if S.ndim == 2 else -1
        if S.ndim != 2 or S.shape[0] != S.shape[1] or nw < 1:
            raise PendubotError(f"exosystem S must be square, got shape {S.shape}")
        object.__setattr__(self, "S", _matrix("S", self.S, (nw, nw)))
        object.__setattr__(self, "Q", _matrix("Q", np.ravel(array("exosystem Q", self.Q)),
                                              (nw,)))
        object.__setattr__(self, "w0", _matrix("w0", np.ravel(array("exosystem w0", self.w0)),
                                               (nw,)))

    @classmethod
    def sine(cls, amplitude: float = 1.0, omega: float = 2 * math.pi / 5) -> "Exosystem":
        """The corrected paper reference ``y_ref = amplitude sin(omega t)`` (correction 1).

        Parameters
        ----------
        amplitude : float
            ``k`` [rad]; the simulations of section IV use 1 rad.
        omega : float
            ``a`` [rad/s], > 0; the paper uses ``2 pi / 5``.
        """
        amplitude = number("reference amplitude", amplitude)
        if abs(amplitude) > SINCOS_EXACT_BELOW:
            raise PendubotError(f"reference amplitude {amplitude:g} rad is beyond the "
                                f"+-{SINCOS_EXACT_BELOW:g} rad the plant's angles may reach "
                                "(pendubot.model.trig): no run could track it")
        a = number("reference omega", omega, positive=True)
        S = [[0.0, 0.0, 0.0], [0.0, 0.0, a], [0.0, -a, 0.0]]
        return cls(S=S, Q=[0.0, amplitude, 0.0], w0=[1.0, 0.0, 1.0])

    @property
    def nw(self) -> int:
        """Dimension of the exosystem state."""
        return self.S.shape[0]

    @property
    def amplitude(self) -> float:
        """Peak of ``|y_ref|`` over one period, estimated on a fine grid (exact for sines)."""
        ev = np.linalg.eigvals(self.S)
        w_max = max(float(np.max(np.abs(ev.imag))), 1e-9)
        t = np.linspace(0.0, 2 * math.pi / w_max, 721)
        return float(np.max(np.abs(self.y(t))))

    def transition(self, dt: float) -> np.ndarray:
        """Exact one-step transition ``expm(S dt)``, shape (nw, nw) (a new array each call)."""
        dt = float(dt)
        phi = self._transitions.get(dt)
        if phi is None:
            phi = self._transitions[dt] = scipy.linalg.expm(self.S * dt)
        return phi.copy()

    def w(self, t) -> np.ndarray:
        """Closed-form ``w(t) = expm(S t) w0``; shape (nw,) for scalar ``t``, (n, nw) for (n,)."""
        t_arr = np.asarray(t, dtype=np.float64)
        # (expm directly: the times are arbitrary, only the steps' transitions are kept)
        out = np.array([scipy.linalg.expm(self.S * float(ti)) @ self.w0
                        for ti in np.atleast_1d(t_arr)])
        return out[0] if t_arr.ndim == 0 else out

    def y(self, t) -> np.ndarray:
        """Reference ``y_ref(t) = Q w(t)`` [rad]; scalar or shape (n,)."""
        return self.w(t) @ self.Q

    def to_dict(self) -> dict:
        """JSON-friendly description."""
        return {"S": self.S.tolist(), "Q": self.Q.tolist(), "w0": self.w0.tolist()}
