"""Layer 3: controllers, one module each (a frozen design plus a compiled law).

The names below are imported on first use (PEP 562), as in :mod:`pendubot`: a submodule
(``pendubot.control.protocol`` for the simulator, say) loads only what it imports itself, not
the orbit search (SciPy's optimize and integrate) of :mod:`pendubot.control.exact`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

#: Public name -> the submodule that defines it (imported on first access).
_LAZY = {
    "ControllerDesign": ".base",
    "NZ": ".base",
    "Controller": ".user",
    "RefSample": ".user",
    "NumbaLaw": ".user",
    "OpenLoop": ".open_loop",
    "StateFeedback": ".state_feedback",
    "bind": ".protocol",
    "TSFuzzyRegulator": ".ts_fuzzy",
    "TSRule": ".ts_fuzzy",
    "PAPER_BREAKPOINTS_DEG": ".ts_fuzzy",
    "SlidingModeController": ".sliding_mode",
    "SWITCHING": ".sliding_mode",
    "SlidingModeRegulator": ".sliding_mode_regulator",
    "ExactRegulator": ".exact",
    "EnergySwingUp": ".energy_swingup",
    "SwingUpSupervisor": ".supervisor",
    "ZeroDynamicsOrbit": ".orbit",
    "find_periodic_orbit": ".orbit",
    "solve_francis": ".linear",
    "is_stabilizable": ".linear",
    "transmission_zeros": ".linear",
    "state_feedback_gain": ".linear",
    "CONTROLLERS": ".registry",
    "TASKS": ".registry",
    "ControllerSpec": ".registry",
    "register_controller": ".registry",
    "load_controller": ".registry",
    "make_controller": ".registry",
}

__all__ = list(_LAZY)

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .base import NZ, ControllerDesign
    from .energy_swingup import EnergySwingUp
    from .exact import ExactRegulator
    from .linear import is_stabilizable, solve_francis, state_feedback_gain, transmission_zeros
    from .open_loop import OpenLoop
    from .orbit import ZeroDynamicsOrbit, find_periodic_orbit
    from .protocol import bind
    from .registry import (CONTROLLERS, TASKS, ControllerSpec, load_controller,
                           make_controller, register_controller)
    from .sliding_mode import SWITCHING, SlidingModeController
    from .sliding_mode_regulator import SlidingModeRegulator
    from .state_feedback import StateFeedback
    from .supervisor import SwingUpSupervisor
    from .ts_fuzzy import PAPER_BREAKPOINTS_DEG, TSFuzzyRegulator, TSRule
    from .user import Controller, NumbaLaw, RefSample


__getattr__, __dir__ = lazy_names(globals(), _LAZY)
