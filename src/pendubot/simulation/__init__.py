"""Layer 4: the compiled closed loop, :func:`simulate`, :func:`simulate_batch`, :class:`Result`."""

from .batch import BatchResult, simulate_batch
from .disturbance import Disturbance, TorquePulse
from .imperfections import Imperfections
from .result import METRIC_NAMES, Result
from .simulate import DEFAULTS, simulate, step_count
from .simulator import Simulator

__all__ = ["simulate", "simulate_batch", "Result", "BatchResult", "Disturbance", "TorquePulse",
           "Imperfections", "DEFAULTS", "METRIC_NAMES", "step_count", "Simulator"]
