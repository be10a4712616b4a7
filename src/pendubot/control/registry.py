"""The one mapping from controller names to designs (used by the CLI, the report, campaigns).

:data:`CONTROLLERS` maps a short name to a :class:`ControllerSpec`: how to build the
controller from a plant and a reference, which keyword options that builder accepts, and a
one-line summary.  :func:`make_controller` is the only place a name selects a controller; a
caller never hard-codes the list of names.  Users add theirs with :func:`register_controller`,
and a name ``path/to/file.py:NAME`` or ``package.module:NAME`` loads one from its source
(:func:`load_controller`), so that the same name works on a Dask worker that has the file.
The built-ins are registered by the path of their builder and imported when first looked up,
so that a command imports only the controller it runs.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

from ..errors import PendubotError, choice
from ..model import Pendubot
from ..reference import Exosystem
from .base import ControllerDesign

__all__ = ["ControllerSpec", "ControllerRegistry", "CONTROLLERS", "TASKS", "make_controller",
           "register_controller", "load_controller"]


#: The tasks a registered controller can have (:attr:`ControllerSpec.task`).
TASKS = ("tracking", "swingup")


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
    task : str
        What the controller does (:data:`TASKS`): ``"tracking"`` (q2 follows the reference
        from the upright: the paper's task, the one ``compare`` and ``robustness --controller
        all`` rank) or ``"swingup"`` (from hanging to the upright).
    """

    name: str
    build: Callable[..., Any]
    summary: str
    options: tuple[str, ...] | None = None
    task: str = "tracking"

    def __post_init__(self) -> None:
        choice("task", self.task, TASKS)
        if self.options is None:
            sig = inspect.signature(self.build)
            names = tuple(n for n, p in sig.parameters.items()
                          if n not in ("plant", "reference")
                          and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
            object.__setattr__(self, "options", names)


@dataclass(frozen=True)
class _Deferred:
    """A registered controller whose module is imported when it is first looked up: the
    builder ``module:Class.method``, and what is known without importing it."""

    name: str
    builder: str
    summary: str
    options: tuple[str, ...] | None = None
    task: str = "tracking"

    def spec(self) -> ControllerSpec:
        module, _, path = self.builder.partition(":")
        obj: Any = importlib.import_module(module)
        for attr in path.split("."):
            obj = getattr(obj, attr)
        owner = getattr(obj, "__self__", None)
        if getattr(owner, "NAME", self.name) != self.name:
            raise PendubotError(f"controller {self.name!r} is registered with {self.builder}, "
                                f"whose NAME is {owner.NAME!r}")
        return ControllerSpec(name=self.name, build=obj, summary=self.summary,
                              options=self.options, task=self.task)


class ControllerRegistry(Mapping):
    """Controller name -> :class:`ControllerSpec`, in registration order; read-only but for
    :meth:`register`.  A built-in's module is imported when its spec is first looked up;
    :meth:`names` and :meth:`summaries` import nothing."""

    def __init__(self, specs: tuple[ControllerSpec | _Deferred, ...]) -> None:
        self._specs: dict[str, ControllerSpec | _Deferred] = {spec.name: spec for spec in specs}

    def __getitem__(self, name: str) -> ControllerSpec:
        spec = self._specs[name]
        if isinstance(spec, _Deferred):
            spec = self._specs[name] = spec.spec()
        return spec

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def names(self, task: str = "tracking") -> tuple[str, ...]:
        """The names registered for ``task`` (:data:`TASKS`), in registration order."""
        choice("task", task, TASKS)
        return tuple(n for n, spec in self._specs.items() if spec.task == task)

    def summaries(self) -> dict[str, str]:
        """Name -> one-line summary, in registration order."""
        return {n: spec.summary for n, spec in self._specs.items()}

    def register(self, spec: ControllerSpec, replace: bool = False) -> None:
        """Add ``spec`` (a name already taken needs ``replace``)."""
        if not isinstance(spec.name, str) or not spec.name or ":" in spec.name:
            raise PendubotError(f"a controller name must be a non-empty string without ':', "
                                f"got {spec.name!r}")
        if spec.name in self._specs and not replace:
            raise PendubotError(f"controller {spec.name!r} is already registered (pass "
                                f"replace=True to replace it)")
        self._specs[spec.name] = spec


#: Controller name -> :class:`ControllerSpec`.
CONTROLLERS = ControllerRegistry(
    (
        _Deferred(
            name="ts",
            builder="pendubot.control.ts_fuzzy:TSFuzzyRegulator.paper",
            # paper(**options) forwards to design(); its options other than breakpoints:
            options=("method", "Q", "R", "poles"),
            summary="Takagi-Sugeno fuzzy output regulator, 5 rules (section III-A)",
        ),
        _Deferred(
            name="smc",
            builder="pendubot.control.sliding_mode:SlidingModeController.paper",
            summary="sliding-mode tracking controller on q2, law (6) (section III-B, correction 4)",
        ),
        _Deferred(
            name="smr",
            builder="pendubot.control.sliding_mode_regulator:SlidingModeRegulator.paper",
            summary="sliding-mode regulator: surface on the whole state error, q1 bounded "
                    "(beyond the paper)",
        ),
        _Deferred(
            name="exact",
            builder="pendubot.control.exact:ExactRegulator.paper",
            summary="exact nonlinear output regulator: periodic orbit of the zero dynamics + "
                    "periodic LQR (beyond the paper)",
        ),
        _Deferred(
            name="swingup",
            builder="pendubot.control.supervisor:SwingUpSupervisor.design",
            summary="swing-up from hanging (energy law), catch and LQR balance at the upright "
                    "(Fantoni, Lozano, Spong 2000)",
            task="swingup",
        ),
    )
)


def _is_factory(obj: Any) -> bool:
    """A function ``(plant, reference) -> controller`` (its first parameter is named ``plant``)."""
    if not callable(obj) or isinstance(obj, type) or hasattr(obj, "py_func"):
        return False
    try:
        params = list(inspect.signature(obj).parameters)
    except (TypeError, ValueError):
        return False
    return bool(params) and params[0] == "plant"


def _fixed(controller: Any) -> Callable[..., Any]:
    def build(plant=None, reference=None):
        return controller
    return build


def register_controller(name: str, factory: Any, summary: str | None = None, *,
                        replace: bool = False) -> None:
    """Name a controller for the tools (CLI, campaigns, comparisons, the playground).

    Parameters
    ----------
    name : str
        The name (no ``:``).
    factory : callable or controller
        ``factory(plant, reference, **options) -> controller`` (its first parameter named
        ``plant``), or a controller itself (anything :func:`pendubot.simulate` takes),
        used as it is whatever the plant.
    summary : str, optional
        One line for ``--help``.
    replace : bool
        Replace a controller registered under ``name``.
    """
    build = factory if _is_factory(factory) else _fixed(factory)
    CONTROLLERS.register(ControllerSpec(name=name, build=build,
                                        summary=summary or f"user controller {name}"),
                         replace=replace)


def load_controller(ref: str) -> ControllerSpec:
    """The controller ``NAME`` of ``path/to/file.py:NAME`` or ``package.module:NAME``.

    ``NAME`` is a controller or a function ``(plant, reference) -> controller``.  A file is
    imported as a module named after its path (so that a numba law in it is cached with a
    key of its source); a module is imported as usual.
    """
    source, sep, attr = ref.rpartition(":")
    if not sep or not source or not attr:
        raise PendubotError(f"controller {ref!r}: use a registered name, path/to/file.py:NAME "
                            f"or package.module:NAME")
    if source.endswith(".py") or "/" in source or "\\" in source:
        path = Path(source).expanduser().resolve()
        if not path.is_file():
            raise PendubotError(f"controller {ref!r}: file {source} not found")
        modname = "pendubot_user_" + hashlib.sha256(str(path).encode()).hexdigest()[:12]
        module = sys.modules.get(modname)
        if module is None:
            spec = importlib.util.spec_from_file_location(modname, path)
            if spec is None or spec.loader is None:
                raise PendubotError(f"controller {ref!r}: cannot import {source}")
            module = importlib.util.module_from_spec(spec)
            sys.modules[modname] = module
            try:
                spec.loader.exec_module(module)
            except Exception as exc:
                del sys.modules[modname]
                raise PendubotError(f"controller {ref!r}: importing {source} raised "
                                    f"{type(exc).__name__}: {exc}") from None
    else:
        try:
            module = importlib.import_module(source)
        except Exception as exc:
            raise PendubotError(f"controller {ref!r}: cannot import module {source}: "
                                f"{type(exc).__name__}: {exc}") from None
    if not hasattr(module, attr):
        raise PendubotError(f"controller {ref!r}: {source} has no {attr!r}")
    obj = getattr(module, attr)
    build = obj if _is_factory(obj) else _fixed(obj)
    return ControllerSpec(name=ref, build=build, summary=f"user controller {ref}", options=())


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
        Keyword options of the builder; see ``CONTROLLERS[name].options``.  Every tracking
        controller the swing-up supervisor hands over to (ts, smr, exact) also takes
        ``soft_start=True``: its design wrapped in
        :meth:`~pendubot.control.supervisor.SwingUpSupervisor.soft_start` (no start-up kick).
        ``exact`` also takes ``transition=True``: its design started from rest along a
        tracked trajectory onto its orbit
        (:meth:`~pendubot.control.transition.OrbitTransition.design`).

    Returns
    -------
    controller
        A design (the built-ins) or whatever a user's factory returns.

    Raises
    ------
    PendubotError
        For an unknown name (the message lists the known ones), an option the controller does
        not take, or a design that cannot be built.
    """
    spec = CONTROLLERS.get(name) if isinstance(name, str) else None
    if spec is None and isinstance(name, str) and ":" in name:
        spec = load_controller(name)
    if spec is None:
        raise PendubotError(f"unknown controller {name!r}; known controllers: "
                            f"{', '.join(CONTROLLERS)}, or path/to/file.py:NAME, "
                            f"package.module:NAME")
    soft = options.pop("soft_start", False)
    if soft not in (True, False):
        raise PendubotError(f"soft_start must be True or False, got {soft!r}")
    transition = options.pop("transition", False)
    if transition not in (True, False):
        raise PendubotError(f"transition must be True or False, got {transition!r}")
    if transition and name != "exact":
        raise PendubotError(f"controller {name!r} has no transition onto an orbit; the "
                            f"controller with one: exact")
    if transition and soft:
        raise PendubotError("soft_start and transition are two starts: choose one")
    if soft:
        from .supervisor import SwingUpSupervisor

        soft_names = list(SwingUpSupervisor.trackers())
        if name not in soft_names:
            raise PendubotError(f"controller {name!r} has no soft start; the controllers with "
                                f"one: {', '.join(soft_names)}")
    unknown = sorted(set(options) - set(spec.options))
    if unknown:
        raise PendubotError(f"controller {name!r} has no option(s) {', '.join(unknown)}; "
                            f"its options are: {', '.join(spec.options) or 'none'}")
    if plant is not None and not isinstance(plant, Pendubot):
        raise PendubotError(f"plant must be a Pendubot, got {type(plant).__name__}")
    if reference is not None and not isinstance(reference, Exosystem):
        raise PendubotError(f"reference must be an Exosystem, got {type(reference).__name__}")
    try:
        controller = spec.build(plant, reference, **options)
    except PendubotError:
        raise
    except Exception as exc:
        if not spec.summary.startswith("user controller"):
            raise
        raise PendubotError(f"controller {name!r}: its factory raised {type(exc).__name__}: "
                            f"{exc}") from None
    if soft:
        controller = SwingUpSupervisor.soft_start(controller)
    if transition:
        from .transition import OrbitTransition

        controller = OrbitTransition.design(controller)
    from .protocol import bind

    bind(controller)  # refuses what the simulator cannot run, here, with the name
    return controller
