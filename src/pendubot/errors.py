"""The one exception type users of the package see, and the one reader per kind of input.

Every check on user input (parameters, scenario options, designs that cannot be
built) raises :class:`PendubotError` with a message a user can act on. It is a
``ValueError`` so that generic code catching bad values keeps working; the CLI
turns it into one line on stderr and exit status 2.

The readers below are the only places a user's value becomes a number or an array, so that
every class accepts and refuses the same things: :func:`number` (a real scalar: never a
string, a bool, a complex or None), :func:`integer` (a whole number, never a float) and
:func:`array` (real numbers of a given shape).  Files go through :func:`pendubot.io.read_toml`.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Sequence

import numpy as np

__all__ = ["PendubotError", "number", "integer", "array", "choice", "show",
           "require_number", "require_positive", "require_finite", "require_memory",
           "available_memory", "MEMORY_FRACTION", "MAX_STEPS"]

#: Most steps a run may have: step indices and ``k dt`` stay exact in float64 (2**53).
MAX_STEPS = 2 ** 53


class PendubotError(ValueError):
    """Invalid input or an impossible design, with a one-line explanation."""


def show(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a user's 400-digit integer stays one line)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a repr that fails must not hide the real error
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_real_scalar(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def number(name: str, value: Any, *, minimum: float | None = None,
           maximum: float | None = None, strict: bool = False, positive: bool = False,
           allow_inf: bool = False) -> float:
    """Read a real number: return ``float(value)`` or raise a :class:`PendubotError` naming ``name``.

    Accepted: Python and NumPy integers and floats (and 0-d real arrays).  Refused: strings,
    bools, complex numbers, None, NaN, infinities (unless ``allow_inf``: ``+inf`` only) and an
    integer too large for a float.

    Parameters
    ----------
    minimum, maximum : float, optional
        Bounds, inclusive (``minimum`` exclusive with ``strict``).
    positive : bool
        Shorthand for ``minimum=0, strict=True``.
    allow_inf : bool
        Accept ``+inf`` (e.g. "no limit").
    """
    if positive:
        minimum, strict = 0.0, True
    if not _is_real_scalar(value):
        raise PendubotError(f"{name} must be a number, got {show(value)}")
    try:
        v = float(value)
    except (OverflowError, TypeError, ValueError):
        raise PendubotError(f"{name} must be a finite number, got {show(value)}") from None
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise PendubotError(f"{name} must be a finite number, got {show(value)}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise PendubotError(f"{name} must be {'>' if strict else '>='} {minimum:g}, "
                            f"got {show(value)}")
    if maximum is not None and v > maximum:
        raise PendubotError(f"{name} must be <= {maximum:g}, got {show(value)}")
    return v


def integer(name: str, value: Any, *, minimum: int | None = None,
            maximum: int | None = None) -> int:
    """Read a whole number: Python or NumPy integers only (no floats, bools or strings)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral,
                                                                     np.integer)):
        raise PendubotError(f"{name} must be a whole number, got {show(value)}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise PendubotError(f"{name} must be a whole number >= {minimum}, got {show(value)}")
    if maximum is not None and v > maximum:
        raise PendubotError(f"{name} must be a whole number <= {maximum}, got {show(value)}")
    return v


def array(name: str, value: Any, *, shape: Sequence[int | None] | None = None,
          finite: bool = True) -> np.ndarray:
    """Read an array of real numbers: a new float64 array, or a :class:`PendubotError`.

    Parameters
    ----------
    shape : sequence of int or None, optional
        Required shape; ``None`` entries match any length.  A 1-d ``shape`` also accepts a
        scalar only if ``shape == ()``.
    finite : bool
        Refuse NaN and infinities.

    Refused: strings, bools, complex numbers, None entries, ragged nesting.
    """
    if isinstance(value, np.ndarray):
        raw = value
    else:  # element by element: np.asarray([0.0, False]) would turn the bool into 0.0
        try:
            raw = np.asarray(value, dtype=object)
        except (TypeError, ValueError):
            raise PendubotError(f"{name} must be an array of numbers, got {show(value)}") from None
    kind = raw.dtype.kind
    if kind == "O":
        flat = raw.ravel()
        bad = next((v for v in flat if not _is_real_scalar(v)), None)
        if bad is not None or (flat.size == 0 and raw.ndim == 0):
            what = {bool: "a bool", complex: "a complex number", str: "text"}.get(
                type(bad), f"a {type(bad).__name__}")
            raise PendubotError(f"{name} must hold real numbers only, got {what} "
                                f"({show(bad)}) in {show(value)}")
        try:
            arr = np.array([float(v) for v in flat], dtype=np.float64).reshape(raw.shape)
        except (OverflowError, TypeError, ValueError):
            raise PendubotError(f"{name} must hold finite numbers, got {show(value)}") from None
    elif kind in "iuf":
        arr = raw.astype(np.float64)
    else:
        what = {"b": "bools", "c": "complex numbers", "U": "text", "S": "text"}.get(kind, kind)
        raise PendubotError(f"{name} must be real numbers, got {what}: {show(value)}")
    if shape is not None:
        want = tuple(shape)
        if arr.ndim != len(want) or any(w is not None and w != s
                                        for w, s in zip(want, arr.shape)):
            pretty = "(" + ", ".join("n" if w is None else str(w) for w in want) + \
                     ("," if len(want) == 1 else "") + ")"
            raise PendubotError(f"{name} must have shape {pretty}, got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise PendubotError(f"{name} must be finite, got {show(value)}")
    return arr


def choice(name: str, value: Any, options: Sequence[str]) -> str:
    """Read one of ``options`` (a string; a list or any other type is refused by name)."""
    if not isinstance(value, str) or value not in options:
        raise PendubotError(f"unknown {name} {show(value)}; use one of {', '.join(options)}")
    return value


def require_number(name: str, value: Any, *, minimum: float | None = None,
                   strict: bool = False, allow_inf: bool = False) -> float:
    """:func:`number` (kept for existing callers)."""
    return number(name, value, minimum=minimum, strict=strict, allow_inf=allow_inf)


def require_positive(name: str, value: float) -> float:
    """Return ``float(value)`` if it is a finite number > 0, else raise naming ``name``."""
    return number(name, value, positive=True)


def require_finite(name: str, value: float) -> float:
    """Return ``float(value)`` if it is a finite number, else raise naming ``name``."""
    return number(name, value)


#: Share of the available memory one allocation may take (the rest is for copies, the OS and
#: other processes).
MEMORY_FRACTION = 0.4
#: An allocation this small [bytes] is not checked (a campaign checks each run's results).
_SMALL = 1 << 20


def available_memory() -> int:
    """Bytes of memory available to a new allocation: ``MemAvailable`` of ``/proc/meminfo``,
    else free pages times the page size (:func:`os.sysconf`)."""
    import os

    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        return 1 << 62


def _size(nbytes: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes:.0f} B"


def require_memory(what: str, nbytes: float, advice: str) -> None:
    """Refuse, before allocating, ``what`` of ``nbytes`` beyond :data:`MEMORY_FRACTION` of the
    available memory; the message gives the size needed and ``advice``."""
    if 0 <= nbytes <= _SMALL:  # (no system call for what any machine has)
        return
    avail = available_memory()
    if not nbytes <= MEMORY_FRACTION * avail:
        raise PendubotError(f"{what} would need {_size(nbytes)} of memory, more than "
                            f"{MEMORY_FRACTION:.0%} of the {_size(avail)} available; {advice}")
