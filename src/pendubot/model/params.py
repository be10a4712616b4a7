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

from ..errors import PendubotError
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
            if isinstance(raw, bool) or not isinstance(raw, (int, float, np.floating, np.integer)):
                raise PendubotError(f"parameter {f.name} must be a number, got {raw!r}")
            v = float(raw)
            if not math.isfinite(v) or v <= 0.0:
                raise PendubotError(f"parameter {f.name} must be finite and > 0, got {raw!r}")
            object.__setattr__(self, f.name, v)
        if self.lc1 > self.l1:
            raise PendubotError(
                f"parameter lc1 must lie in (0, l1] = (0, {self.l1}], got {self.lc1}"
            )

    def as_array(self) -> np.ndarray:
        """Return the parameters as a float64 array of shape (8,) in ``PARAM_FIELDS`` order."""
        return np.array([getattr(self, name) for name in PARAM_FIELDS], dtype=np.float64)

    @classmethod
    def from_array(cls, p: np.ndarray) -> "PendubotParams":
        """Inverse of :meth:`as_array`."""
        p = np.asarray(p, dtype=float)
        if p.shape != (N_PARAMS,):
            raise PendubotError(f"parameter array must have shape ({N_PARAMS},), got {p.shape}")
        return cls(**dict(zip(PARAM_FIELDS, p.tolist())))

    def replace(self, **changes: float) -> "PendubotParams":
        """Return a copy with some fields changed (validated again)."""
        unknown = set(changes) - set(_KNOWN_FIELDS)
        if unknown:
            raise PendubotError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    def scaled(self, factors: Mapping[str, float]) -> "PendubotParams":
        """Return a copy with each named field multiplied by its factor."""
        unset = sorted(k for k in factors if k in OPTIONAL_FIELDS and getattr(self, k) is None)
        if unset:
            raise PendubotError(f"cannot scale parameter(s) {', '.join(unset)}: not set")
        return self.replace(**{k: getattr(self, k) * float(v) for k, v in factors.items()})

    def to_dict(self) -> dict[str, float]:
        """Plain ``{field: value}`` mapping (JSON/TOML friendly); unset optional fields
        (``l2 = None``) are left out."""
        return {name: getattr(self, name) for name in _KNOWN_FIELDS
                if getattr(self, name) is not None}

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str = "mapping") -> "PendubotParams":
        """Build from a mapping of field names; unknown keys are an error naming ``source``."""
        unknown = set(data) - set(_KNOWN_FIELDS)
        if unknown:
            raise PendubotError(
                f"{source}: unknown parameter(s) {', '.join(sorted(unknown))}; "
                f"expected some of {', '.join(_KNOWN_FIELDS)}"
            )
        return cls(**dict(data))

    @classmethod
    def from_toml(cls, path: str | Path) -> "PendubotParams":
        """Read a TOML file whose top-level keys are fields (missing ones keep Table 1 values;
        ``l2`` stays unset when missing)."""
        data = read_toml(path, "parameter")
        return cls.from_mapping(data, source=str(path))
