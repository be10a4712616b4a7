"""The one exception type users of the package see.

Every check on user input (parameters, scenario options, designs that cannot be
built) raises :class:`PendubotError` with a message a user can act on. It is a
``ValueError`` so that generic code catching bad values keeps working; the CLI
turns it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import math

__all__ = ["PendubotError", "require_positive", "require_finite"]


class PendubotError(ValueError):
    """Invalid input or an impossible design, with a one-line explanation."""


def require_positive(name: str, value: float) -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise naming ``name``."""
    if isinstance(value, bool):
        raise PendubotError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PendubotError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise PendubotError(f"{name} must be finite and > 0, got {value!r}")
    return v


def require_finite(name: str, value: float) -> float:
    """Return ``float(value)`` if it is finite, else raise naming ``name``."""
    if isinstance(value, bool):
        raise PendubotError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PendubotError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise PendubotError(f"{name} must be finite, got {value!r}")
    return v
