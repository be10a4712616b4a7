"""The one numba decorator every compiled kernel uses, and where its machine code is cached.

``cache=True`` keeps compiled code between processes.  ``inline="always"`` inlines the small
equation kernels into the loop that calls them (the laws and the plant become one function).
``error_model="numpy"`` lets a float division by zero give inf/nan, as NumPy does, instead of
raising: no per-division branch in the hot loop; a run that blows up is caught by the
simulator's divergence check.

Numba's own cache is keyed on the source file of the cached function only, so a change in an
inlined callee in another file would leave stale code behind.  The cache therefore lives in a
directory named after a hash of every source file of the package
(``$NUMBA_CACHE_DIR`` or ``~/.cache/pendubot/numba``, then ``<hash>/``): any edit to the
package compiles afresh, an unchanged package loads in milliseconds.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from numba import config, njit

__all__ = ["kernel", "CACHE_DIR"]


def _cache_dir() -> str:
    pkg = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(pkg.rglob("*.py")):
        h.update(path.relative_to(pkg).as_posix().encode())
        h.update(path.read_bytes())
    base = config.CACHE_DIR or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "pendubot", "numba")
    path = os.path.join(base, h.hexdigest()[:16])
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        path = os.path.join(tempfile.gettempdir(), "pendubot-numba", h.hexdigest()[:16])
        os.makedirs(path, exist_ok=True)
    return path


CACHE_DIR = _cache_dir()
config.CACHE_DIR = CACHE_DIR

kernel = njit(cache=True, error_model="numpy", inline="always")
