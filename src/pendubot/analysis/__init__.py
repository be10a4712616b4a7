"""Layer 5: analysis of results (metrics over windows; campaigns and robustness in submodules).

The names below are imported on first use (PEP 562), as in :mod:`pendubot`: importing a
submodule (``pendubot.analysis.campaign``, say) does not load python-control and SciPy's
signal package for :mod:`pendubot.analysis.internal`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

#: Public name -> the submodule that defines it (imported on first access).
_LAZY = {
    "TRAJECTORY_METRICS": ".metrics",
    "mean_abs_error": ".metrics",
    "rms_error": ".metrics",
    "max_abs_error": ".metrics",
    "max_abs_tau": ".metrics",
    "control_energy": ".metrics",
    "chattering": ".metrics",
    "trajectory_metrics": ".metrics",
    "result_metrics": ".metrics",
    "InternalDynamicsAnalysis": ".internal",
    "OperatingPoint": ".internal",
    "analyze_internal_dynamics": ".internal",
    "simulate_paper_smc": ".internal",
    "zero_dynamics_jacobian": ".internal",
}

__all__ = list(_LAZY)

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .internal import (InternalDynamicsAnalysis, OperatingPoint, analyze_internal_dynamics,
                           simulate_paper_smc, zero_dynamics_jacobian)
    from .metrics import (TRAJECTORY_METRICS, chattering, control_energy, max_abs_error,
                          max_abs_tau, mean_abs_error, result_metrics, rms_error,
                          trajectory_metrics)


__getattr__, __dir__ = lazy_names(globals(), _LAZY)
