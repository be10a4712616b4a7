"""Checks shared by the design builders: the plant, the reference, the keyword options."""

from __future__ import annotations

import functools
import inspect
from typing import Callable, TypeVar

import numpy as np

from ..errors import PendubotError
from ..model import Pendubot, PendubotParams
from ..reference import Exosystem

__all__ = ["design_inputs", "checked_options", "finite_law"]

F = TypeVar("F", bound=Callable)


def design_inputs(plant, reference) -> tuple[Pendubot, Exosystem]:
    """``(plant, reference)`` with the defaults (Table 1, ``Exosystem.sine()``) for None.

    Raises
    ------
    PendubotError
        For anything but a :class:`Pendubot` and an :class:`Exosystem` (a bare
        :class:`PendubotParams` is named, with the fix).
    """
    plant = Pendubot() if plant is None else plant
    if isinstance(plant, PendubotParams):
        raise PendubotError("plant must be a Pendubot, got PendubotParams; pass "
                            "Pendubot(params)")
    if not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    reference = Exosystem.sine() if reference is None else reference
    if not isinstance(reference, Exosystem):
        raise PendubotError(f"reference must be an Exosystem, got {type(reference).__name__}")
    return plant, reference


def checked_options(func: F) -> F:
    """Turn a call with an unknown or missing keyword into a :class:`PendubotError`.

    Wraps a builder (under ``@classmethod``); the signature stays visible to
    :func:`inspect.signature` (the registry reads the options from it).
    """
    sig = inspect.signature(func)
    owner = func.__qualname__.rsplit(".", 1)[0]

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            sig.bind(*args, **kwargs)
        except TypeError as exc:
            names = [n for n, p in sig.parameters.items()
                     if n not in ("cls", "self", "plant", "reference")
                     and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
            raise PendubotError(f"{owner}.{func.__name__}: {exc}; its options are: "
                                f"{', '.join(names) or 'none'}") from None
        return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def finite_law(design: str, theta) -> None:
    """Refuse a design whose law parameters hold NaN or inf (a reference amplitude like 1e308,
    parameters at the edge of float64): such a law would only output NaN."""
    theta = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(theta)):
        raise PendubotError(f"the {design} design is not finite (NaN or inf in its gains or "
                            "reference terms): the reference or the parameters are too large "
                            "for float64")
