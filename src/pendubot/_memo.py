"""A disk cache of deterministic designs, beside the compiled code's (:data:`pendubot._jit.CACHE_DIR`).

A design such as the TS rules' LQR gains depends only on its inputs, the package's design code
and the numerical libraries; :func:`memoized` stores its result under a hash of all three, so
that a later process loads it instead of importing python-control and solving again.  Why and
what it saves: ``docs/design/infrastructure.md``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, TypeVar

from ._jit import CACHE_DIR

__all__ = ["memoized", "design_dir"]

F = TypeVar("F", bound=Callable[..., Any])

#: Sub-packages whose sources a design can depend on; any edit there is a new cache.
_DESIGN_PACKAGES = ("model", "reference", "control")

#: Distributions whose version is part of the key (a new LAPACK or python-control may change
#: the last bits of a gain).
_LIBRARIES = ("numpy", "scipy", "control")


def _digest() -> str:
    pkg = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted([pkg / "_memo.py"] + [p for d in _DESIGN_PACKAGES
                                             for p in (pkg / d).rglob("*.py")]):
        h.update(path.relative_to(pkg).as_posix().encode())
        h.update(path.read_bytes())
    for lib in _LIBRARIES:
        try:
            h.update(f"{lib}={metadata.version(lib)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{lib}=-".encode())
    return h.hexdigest()[:16]


@functools.cache
def design_dir() -> Path:
    """Where the designs are kept: ``<numba cache base>/designs/<digest>/``, so that an empty
    ``$NUMBA_CACHE_DIR`` is an empty design cache too."""
    return Path(os.path.dirname(CACHE_DIR)) / "designs" / _digest()


def memoized(key: Callable[..., Any]) -> Callable[[F], F]:
    """Cache ``fn``'s result on disk under ``key(*args, **kwargs)``.

    Parameters
    ----------
    key : callable
        The same arguments as the decorated function; returns the picklable values (arrays,
        numbers, strings) the result depends on, besides the package's design code.  A key
        that raises (bad input) bypasses the cache, so the function reports the error.

    Notes
    -----
    Only results are stored, never exceptions.  A missing, unreadable or corrupt entry is
    computed again and rewritten (atomically: a temporary file renamed into place); a cache
    that cannot be written is skipped.
    """
    def decorate(fn: F) -> F:
        name = f"{fn.__module__}.{fn.__qualname__}"

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                blob = pickle.dumps((name, key(*args, **kwargs)), protocol=5)
            except Exception:
                return fn(*args, **kwargs)
            where = design_dir()
            path = where / f"{hashlib.sha256(blob).hexdigest()[:32]}.pkl"
            try:
                with open(path, "rb") as f:
                    stored_blob, value = pickle.load(f)
                if stored_blob == blob:
                    return value
            except Exception:  # missing, unreadable or from another layout: compute again
                pass
            value = fn(*args, **kwargs)
            try:
                where.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=where, suffix=".tmp")
                try:
                    with os.fdopen(fd, "wb") as f:
                        pickle.dump((blob, value), f, protocol=5)
                    os.replace(tmp, path)
                except BaseException:
                    os.unlink(tmp)
                    raise
            except OSError:
                pass
            return value

        return wrapper  # type: ignore[return-value]

    return decorate
