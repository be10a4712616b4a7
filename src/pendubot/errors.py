"""The one exception type users of the package see.

Every check on user input (parameters, scenario options, designs that cannot be
built) raises :class:`PendubotError` with a message a user can act on. It is a
``ValueError`` so that generic code catching bad values keeps working; the CLI
turns it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["PendubotError", "require_number", "require_positive", "require_finite"]


class PendubotError(ValueError):
    """Invalid input or an impossible design, with a one-line explanation."""


def require_number(name: str, value: Any, *, minimum: float | None = None,
                   strict: bool = False, allow_inf: bool = False) -> float:
    """Return ``float(value)`` after checking it, else raise a :class:`PendubotError` naming ``name``.

    Parameters
    ----------
    minimum : float, optional
        Lower bound: ``value >= minimum`` (``> minimum`` with ``strict``).
    allow_inf : bool
        Accept ``+inf`` (e.g. "no limit"); NaN is never accepted.
    """
    if isinstance(value, bool):
        raise PendubotError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PendubotError(f"{name} must be a number, got {value!r}") from None
    bound = "" if minimum is None else f" and {'>' if strict else '>='} {minimum:g}"
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise PendubotError(f"{name} must be finite{bound}, got {value!r}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise PendubotError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
    return v


def require_positive(name: str, value: float) -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise naming ``name``."""
    return require_number(name, value, minimum=0.0, strict=True)


def require_finite(name: str, value: float) -> float:
    """Return ``float(value)`` if it is finite, else raise naming ``name``."""
    return require_number(name, value)
