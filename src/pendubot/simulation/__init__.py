"""Layer 4: the compiled closed loop, :func:`simulate` and :class:`Result`."""

from .disturbance import Disturbance, TorquePulse
from .result import METRIC_NAMES, Result
from .simulate import DEFAULTS, simulate, step_count

__all__ = ["simulate", "Result", "Disturbance", "TorquePulse", "DEFAULTS", "METRIC_NAMES",
           "step_count"]
