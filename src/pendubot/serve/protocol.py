"""The playground's messages: the one place a browser's input is checked.

Every message from a page is one JSON object with a ``type``; :func:`parse_message` turns the
raw text into a :class:`Command` or raises a :class:`~pendubot.errors.PendubotError` whose
message goes back to that session as ``{"type": "error", "message": ...}``.  Nothing from a
message is ever used as a path: names are looked up in fixed tables (controller names in
:data:`pendubot.control.registry.CONTROLLERS`, parameter names in ``PARAM_FIELDS``).

Messages (page -> server)::

    {"type": "start"} | {"type": "pause"} | {"type": "reset"} | {"type": "ping"}
    {"type": "set", "settings": {FIELD: VALUE, ...}}      any subset of SETTINGS_SCHEMA
    {"type": "push", "amplitude": N_m, "duration": s}     a shoulder torque pulse, now

Messages (server -> page): ``hello`` (session id, controllers, settings, limits), ``frames``
(arrays ``t, q1, q2, tau, y_ref``), ``state`` (running, settings, status), ``error``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..control.registry import CONTROLLERS
from ..errors import PendubotError
from ..model import NAMED_STATES
from ..model.params import PARAM_FIELDS

__all__ = ["Command", "parse_message", "validate_settings", "SETTINGS_SCHEMA", "PUSH_LIMITS",
           "MAX_MESSAGE_BYTES", "INITIAL_STATES"]

#: Largest message accepted from a page [bytes] (a full ``set`` is about 500).
MAX_MESSAGE_BYTES = 16_384

#: Initial states offered besides ``custom``: the package's named states
#: (:data:`pendubot.model.NAMED_STATES`, upright is the paper's start and simulate's default).
INITIAL_STATES: Mapping[str, tuple[float, float, float, float]] = NAMED_STATES

#: Push pulse bounds: |amplitude| [N m], duration [s].
PUSH_LIMITS = {"amplitude": 20.0, "duration": 1.0}


def _number(name: str, v: Any, lo: float, hi: float, *, allow_none: bool = False) -> float | None:
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise PendubotError(f"{name} must be a number, got {type(v).__name__}")
    f = float(v)
    if not math.isfinite(f) or not lo <= f <= hi:
        raise PendubotError(f"{name} must be a finite number in [{lo:g}, {hi:g}], got {v!r}")
    return f


def _num(lo: float, hi: float, allow_none: bool = False) -> Callable[[str, Any], Any]:
    return lambda name, v: _number(name, v, lo, hi, allow_none=allow_none)


def _pair(lo: float, hi: float) -> Callable[[str, Any], Any]:
    def check(name: str, v: Any) -> tuple[float, float]:
        if not isinstance(v, list) or len(v) != 2:
            raise PendubotError(f"{name} must be a list of 2 numbers (joint 1, joint 2)")
        return tuple(_number(f"{name}[{i}]", x, lo, hi) for i, x in enumerate(v))  # type: ignore
    return check


def _state(name: str, v: Any) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != 4:
        raise PendubotError(f"{name} must be a list of 4 numbers q1, q2, dq1, dq2")
    return tuple(_number(f"{name}[{i}]", x, -50.0, 50.0) for i, x in enumerate(v))


def _choice(options: Callable[[], Any]) -> Callable[[str, Any], str]:
    def check(name: str, v: Any) -> str:
        known = list(options())
        if not isinstance(v, str) or v not in known:
            shown = repr(v[:40]) if isinstance(v, str) else type(v).__name__
            raise PendubotError(f"unknown {name} {shown}; known: {', '.join(known)}")
        return v
    return check


#: Settings a page may change: name -> checker(name, value) -> clean value.  Units: amplitude
#: [rad], period [s], torque_limit [N m] (None: none), torque_noise [N m], angle_noise [rad],
#: input_delay and measurement_delay [s], controller_rate [Hz] (None: every step), friction
#: [N m s/rad] and [N m], mismatch_percent [%] applied to the plant parameter mismatch_param
#: (the design keeps Table 1).
SETTINGS_SCHEMA: Mapping[str, Callable[[str, Any], Any]] = {
    "controller": _choice(lambda: CONTROLLERS),
    "amplitude": _num(0.0, 2.0),
    "period": _num(0.5, 120.0),
    "initial": _choice(lambda: (*INITIAL_STATES, "custom")),
    "x0": _state,
    "torque_limit": _num(0.01, 1000.0, allow_none=True),
    "torque_noise": _num(0.0, 10.0),
    "angle_noise": _num(0.0, 0.5),
    "input_delay": _num(0.0, 0.5),
    "measurement_delay": _num(0.0, 0.5),
    "controller_rate": _num(1.0, 20000.0, allow_none=True),
    "viscous_friction": _pair(0.0, 10.0),
    "coulomb_friction": _pair(0.0, 10.0),
    "mismatch_param": _choice(lambda: PARAM_FIELDS),
    "mismatch_percent": _num(-90.0, 500.0),
}


@dataclass(frozen=True)
class Command:
    """A checked message: ``type`` and its clean arguments."""

    type: str
    args: Mapping[str, Any] = field(default_factory=dict)


def validate_settings(raw: Any) -> dict[str, Any]:
    """Check a ``settings`` object against :data:`SETTINGS_SCHEMA`; returns the clean subset."""
    if not isinstance(raw, dict):
        raise PendubotError("settings must be an object")
    unknown = sorted(set(raw) - set(SETTINGS_SCHEMA))
    if unknown:
        raise PendubotError(f"unknown setting(s) {', '.join(repr(k[:40]) for k in unknown)}; "
                            f"known: {', '.join(SETTINGS_SCHEMA)}")
    return {k: SETTINGS_SCHEMA[k](k, v) for k, v in raw.items()}


def _reject_constant(name: str) -> float:
    raise PendubotError(f"{name} is not a number a message may carry")


def parse_message(text: str | bytes) -> Command:
    """Parse and check one message from a page (module docstring); PendubotError if bad."""
    if isinstance(text, bytes):
        raise PendubotError("messages are JSON text, not binary")
    if len(text) > MAX_MESSAGE_BYTES:
        raise PendubotError(f"message longer than {MAX_MESSAGE_BYTES} bytes")
    try:
        msg = json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, RecursionError):
        raise PendubotError("message is not valid JSON") from None
    if not isinstance(msg, dict) or not isinstance(msg.get("type"), str):
        raise PendubotError('a message is a JSON object with a "type"')
    kind = msg["type"]
    fields_ = {k: v for k, v in msg.items() if k != "type"}
    allowed = {"start": (), "pause": (), "reset": (), "ping": (), "set": ("settings",),
               "push": ("amplitude", "duration")}
    if kind not in allowed:
        raise PendubotError(f"unknown message type {kind[:40]!r}; known: {', '.join(allowed)}")
    extra = sorted(set(fields_) - set(allowed[kind]))
    if extra:
        raise PendubotError(f"message {kind!r} has no field(s) "
                            f"{', '.join(repr(k[:40]) for k in extra)}")
    if kind == "set":
        return Command("set", {"settings": validate_settings(fields_.get("settings"))})
    if kind == "push":
        a = _number("push amplitude", fields_.get("amplitude"), -PUSH_LIMITS["amplitude"],
                    PUSH_LIMITS["amplitude"])
        d = _number("push duration", fields_.get("duration"), 1e-3, PUSH_LIMITS["duration"])
        return Command("push", {"amplitude": a, "duration": d})
    return Command(kind)
