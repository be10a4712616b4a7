"""Layer 5: analysis of results (metrics over windows; campaigns and robustness in submodules)."""

from .internal import (
    InternalDynamicsAnalysis,
    OperatingPoint,
    analyze_internal_dynamics,
    simulate_paper_smc,
    zero_dynamics_jacobian,
)
from .metrics import (
    TRAJECTORY_METRICS,
    chattering,
    control_energy,
    max_abs_error,
    max_abs_tau,
    mean_abs_error,
    result_metrics,
    rms_error,
    trajectory_metrics,
)

__all__ = [
    "TRAJECTORY_METRICS",
    "mean_abs_error",
    "rms_error",
    "max_abs_error",
    "max_abs_tau",
    "control_energy",
    "chattering",
    "trajectory_metrics",
    "result_metrics",
    "InternalDynamicsAnalysis",
    "OperatingPoint",
    "analyze_internal_dynamics",
    "simulate_paper_smc",
    "zero_dynamics_jacobian",
]
