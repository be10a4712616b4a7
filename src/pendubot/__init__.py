"""pendubot: the Pendubot, its paper controllers and beyond.

Model and controllers of "Nonlinear Control Strategies for a Pendubot System" (LACCEI 2021),
with the corrections of ``docs/corrections.md``, a compiled closed-loop simulator,
metrics, figures and a command-line tool.

The names below are imported on first use (PEP 562), so that ``import pendubot`` and the
command line's ``--help`` and ``--version`` do not load numba, SciPy and python-control.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_names

__version__ = "0.1.0"

#: Public name -> the submodule that defines it (imported on first access).
_LAZY = {
    "PendubotParams": ".model",
    "Pendubot": ".model",
    "Exosystem": ".reference",
    "TSFuzzyRegulator": ".control",
    "SlidingModeController": ".control",
    "SlidingModeRegulator": ".control",
    "ExactRegulator": ".control",
    "EnergySwingUp": ".control",
    "SwingUpSupervisor": ".control",
    "simulate": ".simulation",
    "simulate_batch": ".simulation",
    "BatchResult": ".simulation",
    "Imperfections": ".simulation",
    "Result": ".simulation",
    "Disturbance": ".simulation",
    "TorquePulse": ".simulation",
    "Controller": ".control",
    "RefSample": ".control",
    "NumbaLaw": ".control",
    "OpenLoop": ".control",
    "StateFeedback": ".control",
    "register_controller": ".control",
    "Simulator": ".simulation",
    "PendubotError": ".errors",
    "animate": ".animation",
}

__all__ = [*_LAZY, "__version__"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .animation import animate
    from .control import (Controller, EnergySwingUp, ExactRegulator, NumbaLaw, OpenLoop,
                          RefSample, SwingUpSupervisor,
                          SlidingModeController, SlidingModeRegulator, StateFeedback,
                          TSFuzzyRegulator, register_controller)
    from .errors import PendubotError
    from .model import Pendubot, PendubotParams
    from .reference import Exosystem
    from .simulation import (BatchResult, Disturbance, Imperfections, Result, Simulator,
                             TorquePulse, simulate, simulate_batch)


__getattr__, __dir__ = lazy_names(globals(), _LAZY)
