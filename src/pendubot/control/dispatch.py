"""The one place where a law id selects a compiled law (see :mod:`pendubot.control.base`).

To add a controller: give it a module with a design class and an ``@njit`` law of signature
``law(theta, t, x, trig, w, z, h) -> u``, a new ``LAW_*`` id in :mod:`pendubot.control.base`, and a
branch here.
"""

from __future__ import annotations

from .._jit import kernel

from .base import LAW_EXACT, LAW_SMC, LAW_SMR, LAW_TS
from .exact import exact_law
from .sliding_mode import smc_law
from .sliding_mode_regulator import smr_law
from .ts_fuzzy import ts_law

__all__ = ["evaluate_law"]


@kernel
def evaluate_law(law_id, theta, t, x, trig, w, z, h):
    """Run the law ``law_id`` once; returns the shoulder torque command ``u`` [N m]."""
    if law_id == LAW_TS:
        return ts_law(theta, t, x, trig, w, z, h)
    if law_id == LAW_SMC:
        return smc_law(theta, t, x, trig, w, z, h)
    if law_id == LAW_SMR:
        return smr_law(theta, t, x, trig, w, z, h)
    if law_id == LAW_EXACT:
        return exact_law(theta, t, x, trig, w, z, h)
    return float("nan")
