"""pendubot: the Pendubot, its paper controllers and beyond.

Model and controllers of "Nonlinear Control Strategies for a Pendubot System" (LACCEI 2021),
with the corrections of ``docs/corrections.md``, a compiled closed-loop simulator,
metrics, figures and a command-line tool.
"""

from .control import SlidingModeController, TSFuzzyRegulator
from .control import SlidingModeRegulator
from .control import ExactRegulator
from .control import (Controller, NumbaLaw, OpenLoop, RefSample, StateFeedback,
                      register_controller)
from .errors import PendubotError
from .model import Pendubot, PendubotParams
from .reference import Exosystem
from .simulation import (BatchResult, Disturbance, Imperfections, Result, TorquePulse, simulate,
                         Simulator, simulate_batch)

__version__ = "0.1.0"

__all__ = [
    "PendubotParams",
    "Pendubot",
    "Exosystem",
    "TSFuzzyRegulator",
    "SlidingModeController",
    "SlidingModeRegulator",
    "ExactRegulator",
    "Controller",
    "RefSample",
    "NumbaLaw",
    "OpenLoop",
    "StateFeedback",
    "Simulator",
    "register_controller",
    "simulate",
    "simulate_batch",
    "BatchResult",
    "Imperfections",
    "Result",
    "Disturbance",
    "TorquePulse",
    "PendubotError",
    "__version__",
]
