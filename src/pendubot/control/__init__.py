"""Layer 3: controllers, one module each (a frozen design plus a compiled law)."""

from .base import NZ, ControllerDesign
from .linear import is_stabilizable, solve_francis, state_feedback_gain, transmission_zeros
from .sliding_mode import SWITCHING, SlidingModeController
from .ts_fuzzy import PAPER_BREAKPOINTS_DEG, TSFuzzyRegulator, TSRule

__all__ = [
    "ControllerDesign",
    "NZ",
    "TSFuzzyRegulator",
    "TSRule",
    "PAPER_BREAKPOINTS_DEG",
    "SlidingModeController",
    "SWITCHING",
    "solve_francis",
    "is_stabilizable",
    "transmission_zeros",
    "state_feedback_gain",
]
