"""Physical parameters of the Pendubot (paper, Table 1).

Layout of the flat array handed to the compiled kernels (``PendubotParams.as_array``)::

    index  0    1    2    3     4     5    6    7
    field  m1   m2   l1   lc1   lc2   I1   I2   g

``l2`` (the length of link 2, elbow to end effector) is optional and not in the array: the
dynamics of eq. (1) do not depend on it; it serves the end effector's position (e.g. the height
of the double_pendulum leaderboards, :mod:`pendubot.analysis.leaderboard`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import PendubotError, array, number, show
from ..io import read_toml

__all__ = ["PendubotParams", "PARAM_FIELDS", "OPTIONAL_FIELDS", "N_PARAMS"]

#: Field order of :meth:`PendubotParams.as_array` (the compiled kernels' layout).
PARAM_FIELDS: tuple[str, ...] = ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g")
N_PARAMS = len(PARAM_FIELDS)
#: Fields that may be None (unset) and are not part of the dynamics array.
OPTIONAL_FIELDS: tuple[str, ...] = ("l2",)
_KNOWN_FIELDS = PARAM_FIELDS + OPTIONAL_FIELDS


@dataclass(frozen=True)
class PendubotParams:
    """Physical parameters, SI units; defaults are the paper's Table 1.

    Attributes
    ----------
    m1 : float
        Mass of link 1 [kg].
    m2 : float
        Mass of link 2 [kg].
    l1 : float
        Length of link 1, shoulder to elbow [m].
    lc1 : float
        Distance from the shoulder to the centre of mass of link 1 [m], in ``(0, l1]``.
    lc2 : float
        Distance from the elbow to the centre of mass of link 2 [m].
    I1 : float
        Moment of inertia of link 1 about its centre of mass [kg m^2].
    I2 : float
        Moment of inertia of link 2 about its centre of mass [kg m^2].
    g : float
        Gravitational acceleration [m/s^2].
    l2 : float or None
        Length of link 2, elbow to end effector [m]; None (the default: Table 1 does not give
        it) when unknown.  Not part of the dynamics (:meth:`as_array`); used for the end
        effector's position only.
    """

    m1: float = 0.8293
    m2: float = 0.3402
    l1: float = 0.2032
    lc1: float = 0.1551
    lc2: float = 0.1635
    I1: float = 0.0059
    I2: float = 0.0043
    g: float = 9.81
    l2: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            raw = getattr(self, f.name)
            if raw is None and f.name in OPTIONAL_FIELDS:
                continue
            object.__setattr__(self, f.name, number(f"parameter {f.name}", raw, positive=True))
        if self.lc1 > self.l1:
            raise PendubotError(
                f"parameter lc1 must lie in (0, l1] = (0, {self.l1}], got {self.lc1}"
            )
        # The inertia terms of eq. (1) and their products (the determinant of D) must be
        # finite floats, else every design and the simulator compute with inf and NaN.
        m1, m2, l1, lc1, lc2, I1, I2, g = (np.float64(getattr(self, n)) for n in
                                           ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g"))
        with np.errstate(over="ignore", invalid="ignore"):  # overflow gives inf, refused below
            d11 = m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2) + I1 + I2
            d22 = m2 * lc2 ** 2 + I2
            grav = (m1 * lc1 + m2 * (l1 + lc2)) * g
            prod = d11 * d22
        if not all(math.isfinite(v) and v < 1e150 for v in (d11, d22, grav, prod)):
            raise PendubotError(
                "parameters too large: the inertia and gravity terms of eq. (1) overflow "
                f"(D11 = {d11:.3g}, D22 = {d22:.3g}, gravity {grav:.3g}); use SI units")

    def as_array(self) -> np.ndarray:
        """Return the parameters as a float64 array of shape (8,) in ``PARAM_FIELDS`` order."""
        return np.array([getattr(self, name) for name in PARAM_FIELDS], dtype=np.float64)

    @classmethod
    def from_array(cls, p: np.ndarray) -> "PendubotParams":
        """Inverse of :meth:`as_array`."""
        p = array("parameter array", p, shape=(N_PARAMS,))
        return cls(**dict(zip(PARAM_FIELDS, p.tolist())))

    def replace(self, **changes: float) -> "PendubotParams":
        """Return a copy with some fields changed (validated again)."""
        unknown = sorted(show(k) for k in changes if k not in _KNOWN_FIELDS)
        if unknown:
            raise PendubotError(f"unknown parameter(s): {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)

    def scaled(self, factors: Mapping[str, float]) -> "PendubotParams":
        """Return a copy with each named field multiplied by its factor (a number > 0)."""
        if not isinstance(factors, Mapping):
            raise PendubotError(f"scale factors must be a mapping of parameter names to "
                                f"numbers, got {show(factors)}")
        unknown = sorted(show(k) for k in factors if k not in _KNOWN_FIELDS)
        if unknown:
            raise PendubotError(f"unknown parameter(s) to scale: {', '.join(unknown)}; "
                                f"expected some of {', '.join(PARAM_FIELDS)}")
        unset = sorted(k for k in factors if k in OPTIONAL_FIELDS and getattr(self, k) is None)
        if unset:
            raise PendubotError(f"cannot scale parameter(s) {', '.join(unset)}: not set")
        return self.replace(**{k: getattr(self, k) * number(f"scale factor of {k}", v,
                                                            positive=True)
                               for k, v in factors.items()})

    def to_dict(self) -> dict[str, float]:
        """Plain ``{field: value}`` mapping (JSON/TOML friendly); unset optional fields
        (``l2 = None``) are left out."""
        return {name: getattr(self, name) for name in _KNOWN_FIELDS
                if getattr(self, name) is not None}

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str = "mapping") -> "PendubotParams":
        """Build from a mapping of field names; unknown keys are an error naming ``source``."""
        if not isinstance(data, Mapping):
            raise PendubotError(f"{source}: parameters must be a mapping, got {show(data)}")
        unknown = sorted(show(k) for k in data if k not in _KNOWN_FIELDS)
        if unknown:
            raise PendubotError(
                f"{source}: unknown parameter(s) {', '.join(unknown)}; "
                f"expected some of {', '.join(_KNOWN_FIELDS)}"
            )
        return cls(**dict(data))

    @classmethod
    def from_toml(cls, path: str | Path) -> "PendubotParams":
        """Read a TOML file whose top-level keys are fields (missing ones keep Table 1 values;
        ``l2`` stays unset when missing)."""
        data = read_toml(path, "parameter")
        return cls.from_mapping(data, source=str(path))
