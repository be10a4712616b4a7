"""The one mapping from controller names to designs (used by the CLI and the report).

:data:`CONTROLLERS` maps a short name (the design class's ``NAME``) to a
:class:`ControllerSpec`: how to build the design from a plant and a reference, which keyword
options that builder accepts, and a one-line summary.  :func:`make_controller` is the only
place a name selects a design; a caller never hard-codes the list of names.

To add a controller: give its design class a ``NAME`` and a builder
``build(plant, reference, **options) -> design`` (a ``paper`` classmethod, say), and add one
entry to :data:`CONTROLLERS` below.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping

from ..errors import PendubotError
from ..model import Pendubot
from ..reference import Exosystem
from .base import ControllerDesign
from .exact import ExactRegulator
from .sliding_mode import SlidingModeController
from .sliding_mode_regulator import SlidingModeRegulator
from .ts_fuzzy import TSFuzzyRegulator

__all__ = ["ControllerSpec", "CONTROLLERS", "make_controller", "controller_names"]


@dataclass(frozen=True)
class ControllerSpec:
    """How to build one controller design by name.

    Attributes
    ----------
    name : str
        Short name (``ts``, ``smc``, ...), equal to the design class's ``NAME``.
    build : callable
        ``build(plant, reference, **options) -> ControllerDesign``.
    options : tuple of str, optional
        Keyword options ``build`` accepts (any other is refused by :func:`make_controller`);
        by default the named parameters of ``build``'s signature other than ``plant`` and
        ``reference``, so that a new option of a builder needs no edit here.
    summary : str
        One-line description (the CLI's help).
    """

    name: str
    build: Callable[..., ControllerDesign]
    summary: str
    options: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.options is None:
            sig = inspect.signature(self.build)
            names = tuple(n for n, p in sig.parameters.items()
                          if n not in ("plant", "reference")
                          and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
            object.__setattr__(self, "options", names)


#: Controller name -> :class:`ControllerSpec` (read-only).
CONTROLLERS: Mapping[str, ControllerSpec] = MappingProxyType({
    spec.name: spec for spec in (
        ControllerSpec(
            name=TSFuzzyRegulator.NAME,
            build=TSFuzzyRegulator.paper,
            # paper(**options) forwards to design(); its options other than breakpoints:
            options=("method", "Q", "R", "poles"),
            summary="Takagi-Sugeno fuzzy output regulator, 5 rules (section III-A)",
        ),
        ControllerSpec(
            name=SlidingModeController.NAME,
            build=SlidingModeController.paper,
            summary="sliding-mode tracking controller on q2, law (6) (section III-B, correction 4)",
        ),
        ControllerSpec(
            name=SlidingModeRegulator.NAME,
            build=SlidingModeRegulator.paper,
            summary="sliding-mode regulator: surface on the whole state error, q1 bounded "
                    "(beyond the paper)",
        ),
        ControllerSpec(
            name=ExactRegulator.NAME,
            build=ExactRegulator.paper,
            summary="exact nonlinear output regulator: periodic orbit of the zero dynamics + "
                    "periodic LQR (beyond the paper)",
        ),
    )
})


def controller_names() -> tuple[str, ...]:
    """The known controller names, in registry order."""
    return tuple(CONTROLLERS)


def make_controller(name: str, plant: Pendubot | None = None,
                    reference: Exosystem | None = None, **options: Any) -> ControllerDesign:
    """Build the design registered as ``name`` for ``plant`` and ``reference``.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    plant : Pendubot, optional
        Design model (the builder's default, Table 1, when omitted).
    reference : Exosystem, optional
        Reference to track (the builder's default, ``Exosystem.sine()``, when omitted).
    **options
        Keyword options of the builder; see ``CONTROLLERS[name].options``.

    Returns
    -------
    ControllerDesign

    Raises
    ------
    PendubotError
        For an unknown name (the message lists the known ones), an option the controller does
        not take, or a design that cannot be built.
    """
    spec = CONTROLLERS.get(name) if isinstance(name, str) else None
    if spec is None:
        raise PendubotError(f"unknown controller {name!r}; known controllers: "
                            f"{', '.join(CONTROLLERS)}")
    unknown = sorted(set(options) - set(spec.options))
    if unknown:
        raise PendubotError(f"controller {name!r} has no option(s) {', '.join(unknown)}; "
                            f"its options are: {', '.join(spec.options) or 'none'}")
    if plant is not None and not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    if reference is not None and not isinstance(reference, Exosystem):
        raise PendubotError(f"reference must be an Exosystem, got {type(reference).__name__}")
    return spec.build(plant, reference, **options)
