"""Scenario options shared by ``simulate``, ``montecarlo``, ``robustness`` and ``compare``.

A scenario comes from ``--scenario FILE.toml`` (:meth:`pendubot.analysis.Scenario.from_toml`)
when given, else from the defaults of :data:`pendubot.simulation.DEFAULTS`; every flag given
on the command line overrides the file.  Each imperfection flag is one field of
:class:`pendubot.simulation.Imperfections` (its docstring has the model and the units).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..analysis.scenario import DISTURBANCES, Scenario
from ..errors import PendubotError
from ..model import PendubotParams
from ..simulation import DEFAULTS
from ..simulation.imperfections import DEFAULT_PROCESS_COVARIANCE, OBSERVERS
from ..simulation.kernel import METHODS

__all__ = ["add_scenario_options", "scenario_from_args", "params_from_file", "IMPERFECTION_FLAGS",
           "parse_x0", "add_out_options", "out_path", "add_controller_option",
           "controller_options"]


def out_path(text: str) -> Path:
    """argparse type of ``--out``: a non-empty path (``Path("")`` would be the current
    directory)."""
    if not str(text).strip():
        raise argparse.ArgumentTypeError("the output directory must not be empty ('')")
    return Path(text)


def add_out_options(p: argparse.ArgumentParser, help_: str, *, required: bool = True) -> None:
    """``--out DIR`` and ``--force`` (the result set is written whole: :func:`pendubot.io.result_dir`)."""
    p.add_argument("--out", required=required, type=out_path, default=None, metavar="DIR",
                   help=f"{help_}; written all or nothing (a previous result set of the same "
                        "command in DIR is replaced whole)")
    p.add_argument("--force", action="store_true",
                   help="replace DIR even if it holds another command's results")


def add_controller_option(p) -> None:
    """``--controller-option KEY=VALUE`` (repeatable): a keyword option of the controller's
    builder (:func:`pendubot.control.make_controller`), the value read as TOML."""
    p.add_argument("--controller-option", action="append", default=None, metavar="KEY=VALUE",
                   help="an option of the controller's design, repeatable (its names: the "
                        "builder's keywords, e.g. exact's Q, R, friction); VALUE is read as "
                        "TOML (1000, [1, 1, 1, 1], true, 'text'), a bare word as a string")


def controller_options(items, flags: dict[str, tuple[str, Any]] | None = None
                       ) -> dict[str, Any]:
    """The design options: those of a command's own flags, ``flags`` (option -> (its flag,
    its value or None when not given)), then the ``--controller-option KEY=VALUE`` flags
    ``items`` (None: none), in their order.

    Raises
    ------
    PendubotError
        A flag without ``KEY=``, a key given twice, a key also set by its own flag.
    """
    import tomllib

    own = {k: flag for k, (flag, v) in (flags or {}).items() if v is not None}
    out: dict[str, Any] = {k: v for k, (_, v) in (flags or {}).items() if v is not None}
    for item in items or ():
        key, eq, text = str(item).partition("=")
        key = key.strip()
        if not eq or not key.isidentifier():
            raise PendubotError(f"--controller-option takes KEY=VALUE (e.g. R=1000), got "
                                f"{item!r}")
        if key in own:
            raise PendubotError(f"--controller-option {key} is also set by {own[key]}; give "
                                "it once")
        if key in out:
            raise PendubotError(f"--controller-option {key} is given twice")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()  # a bare word: a string
        out[key] = value
    return out


def _floats(text: str, n_max: int, what: str) -> float | tuple[float, ...]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        vals = tuple(float(p) for p in parts)
        if any(math.isnan(v) for v in vals):
            raise ValueError
    except ValueError:
        raise PendubotError(f"{what} must be a number or {n_max} comma-separated numbers, "
                            f"got {text!r}") from None
    if not 1 <= len(vals) <= n_max:
        raise PendubotError(f"{what} takes one value or {n_max}, got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def _ints(text: str, what: str) -> int | tuple[int, ...]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        vals = tuple(int(p) for p in parts)
    except ValueError:
        raise PendubotError(f"{what} must be whole numbers, got {text!r}") from None
    if len(vals) not in (1, 2):
        raise PendubotError(f"{what} takes one value or 2, got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def _observer(text: str) -> str | None:
    """``--velocity-observer``: a name of :data:`OBSERVERS` (``none``: the true velocity)."""
    name = str(text).strip().lower()
    if name == "none":
        return None
    if name not in OBSERVERS:
        raise PendubotError(f"--velocity-observer must be one of {', '.join(OBSERVERS)} or "
                            f"none, got {text!r}")
    return name


def _observer_params(text: str) -> dict:
    """``--observer-params FILE.toml``: the observer model's parameters as a table."""
    if not str(text).strip():
        raise PendubotError("--observer-params needs a parameter file (FILE.toml), got ''")
    return params_from_file(Path(text)).to_dict()


#: flag -> (Imperfections field, parser, metavar, help)
IMPERFECTION_FLAGS: dict[str, tuple[str, Any, str, str]] = {
    "--torque-limit": ("torque_limit", lambda s: _floats(s, 1, "--torque-limit"), "NM",
                       "shoulder torque saturation [N m]"),
    "--actuator-lag": ("actuator_lag", lambda s: _floats(s, 1, "--actuator-lag"), "S",
                       "first-order actuator lag time constant [s]"),
    "--input-delay": ("input_delay", lambda s: _floats(s, 1, "--input-delay"), "S",
                      "pure input delay [s], a whole number of steps"),
    "--measurement-delay": ("measurement_delay",
                            lambda s: _floats(s, 1, "--measurement-delay"), "S",
                            "pure delay of the measurement [s], a whole number of controller "
                            "periods"),
    "--controller-rate": ("controller_rate", lambda s: _floats(s, 1, "--controller-rate"), "HZ",
                          "sampled-data controller rate with zero-order hold [Hz]; its period "
                          "must be a whole number of steps"),
    "--encoder-counts": ("encoder_counts", lambda s: _ints(s, "--encoder-counts"), "N[,N]",
                         "encoder counts per revolution (joint 1[,joint 2])"),
    "--velocity-cutoff": ("velocity_cutoff", lambda s: _floats(s, 1, "--velocity-cutoff"), "HZ",
                          "estimate velocities by filtered differencing of the measured angles "
                          "with this low-pass cut-off [Hz] ('inf': plain differencing); with "
                          "--velocity-observer lowpass, the filter's cut-off"),
    "--velocity-observer": ("velocity_observer", lambda s: _observer(s), "|".join(OBSERVERS),
                            "velocity estimate of the controller: 'differentiator' (filtered "
                            "differencing, --velocity-cutoff), 'kalman' (a steady-state "
                            "extended Kalman observer on the measured angles and the applied "
                            "torque) or 'lowpass' (a low-pass filter of the measured, noisy "
                            "velocity, --velocity-cutoff); default the true velocity"),
    "--observer-process-covariance": ("observer_process_covariance",
                                      lambda s: _floats(s, 2, "--observer-process-covariance"),
                                      "W[,W]", "kalman observer: process-noise covariance, an "
                                      "acceleration disturbance [(rad/s^2)^2] per joint "
                                      f"(default {DEFAULT_PROCESS_COVARIANCE:g})"),
    "--observer-measurement-covariance": ("observer_measurement_covariance",
                                          lambda s: _floats(s, 2,
                                                            "--observer-measurement-covariance"),
                                          "V[,V]", "kalman observer: measurement-noise "
                                          "covariance [rad^2] per joint (default: encoder "
                                          "resolution^2/12 + angle noise^2)"),
    "--observer-params": ("observer_params", lambda s: _observer_params(s), "FILE.toml",
                          "kalman observer: its model's parameters (default the controller's "
                          "design model)"),
    "--angle-noise": ("angle_noise", lambda s: _floats(s, 2, "--angle-noise"), "RAD[,RAD]",
                      "std of Gaussian angle measurement noise [rad]"),
    "--velocity-noise": ("velocity_noise", lambda s: _floats(s, 2, "--velocity-noise"),
                         "RAD/S[,RAD/S]", "std of Gaussian velocity measurement noise [rad/s]"),
    "--torque-responsiveness": ("torque_responsiveness",
                                lambda s: _floats(s, 1, "--torque-responsiveness"), "K",
                                "motor response per step: the torque moves the fraction K "
                                "(0 < K <= 2) of the way to the command (1: at once)"),
    "--torque-noise": ("torque_noise", lambda s: _floats(s, 1, "--torque-noise"), "NM",
                       "std of Gaussian shoulder-torque noise [N m]"),
    "--viscous-friction": ("viscous_friction", lambda s: _floats(s, 2, "--viscous-friction"),
                           "B[,B]", "viscous joint friction [N m s/rad]"),
    "--coulomb-friction": ("coulomb_friction", lambda s: _floats(s, 2, "--coulomb-friction"),
                           "F[,F]", "Coulomb joint friction, smoothed by tanh [N m]"),
    "--friction-smoothing": ("friction_smoothing",
                             lambda s: _floats(s, 1, "--friction-smoothing"), "EPS",
                             "velocity scale eps of tanh(dq/eps) in the Coulomb friction [rad/s]"),
}


def parse_x0(text: str) -> tuple[float, float, float, float]:
    """``"q1,q2,dq1,dq2"`` or a name of :data:`pendubot.model.NAMED_STATES` (``upright``,
    ``hanging``) -> 4 finite floats [rad, rad, rad/s, rad/s]."""
    from ..model import NAMED_STATES, named_state

    if str(text).strip().lower() in NAMED_STATES:
        return tuple(float(v) for v in named_state(str(text)))  # type: ignore[return-value]
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 4:
        raise PendubotError(f"--x0 must be {' or '.join(NAMED_STATES)} or 4 comma-separated "
                            f"numbers q1,q2,dq1,dq2, got {text!r}")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise PendubotError(f"--x0 must be 4 comma-separated real numbers q1,q2,dq1,dq2, "
                            f"got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise PendubotError(f"--x0 must be finite, got {text!r}")
    return values  # type: ignore[return-value]


def add_scenario_options(p: argparse.ArgumentParser, *, seed: bool = True) -> None:
    """Add the scenario group (run settings and imperfections) to ``p``."""
    g = p.add_argument_group("scenario (flags override --scenario FILE)")
    g.add_argument("--scenario", type=Path, default=None, metavar="FILE.toml",
                   help="scenario file: top-level keys duration, dt, method, x0, amplitude, "
                        "omega, disturbance, and an [imperfections] table")
    g.add_argument("--duration", type=float, default=None, metavar="S",
                   help=f"length of the run [s] (default {DEFAULTS['duration']:g})")
    g.add_argument("--dt", type=float, default=None, metavar="S",
                   help=f"fixed integration step [s] (default {DEFAULTS['dt']:g})")
    g.add_argument("--method", choices=list(METHODS), default=None,
                   help=f"integrator (default {DEFAULTS['method']})")
    g.add_argument("--disturbance", choices=list(DISTURBANCES), default=None,
                   help="additive shoulder-torque pulses; 'paper' = the Fig. 8 test (default none)")
    g.add_argument("--x0", default=None, metavar="q1,q2,dq1,dq2|hanging|upright",
                   help="initial state [rad, rad, rad/s, rad/s], or 'hanging' (-pi/2,0,0,0) "
                        "or 'upright' (default upright "
                        + ",".join(f"{v:.6g}" for v in DEFAULTS["x0"]) + ")")
    g.add_argument("--plant-params", type=Path, default=None, metavar="FILE.toml",
                   help="parameters of the plant alone (model mismatch: the controller keeps "
                        "--params or Table 1)")
    gi = p.add_argument_group("imperfections (all off by default; see pendubot.simulation."
                              "Imperfections)")
    for flag, (_, _, metavar, help_) in IMPERFECTION_FLAGS.items():
        gi.add_argument(flag, default=None, metavar=metavar, help=help_)
    if seed:
        gi.add_argument("--seed", type=int, default=None, metavar="N",
                        help="seed of the measurement and torque noise (default 0)")


def scenario_from_args(args: argparse.Namespace, *, seed: bool = True) -> Scenario:
    """The :class:`Scenario` of the file (if any) with the command-line flags applied.

    ``seed=False`` for commands whose ``--seed`` is their own (a campaign's), not the noise
    seed of the scenario.
    """
    base = Scenario() if args.scenario is None else Scenario.from_toml(args.scenario)
    changes: dict[str, Any] = {}
    for name in ("duration", "dt", "method", "disturbance", "amplitude", "omega"):
        v = getattr(args, name, None)
        if v is not None:
            changes[name] = v
    if getattr(args, "x0", None) is not None:
        changes["x0"] = parse_x0(args.x0)
    imp: dict[str, Any] = {}
    for flag, (field_, parse, _, _) in IMPERFECTION_FLAGS.items():
        v = getattr(args, flag.lstrip("-").replace("-", "_"), None)
        if v is not None:
            imp[field_] = parse(v)
    if seed and getattr(args, "seed", None) is not None:
        imp["seed"] = args.seed
    if imp:
        changes["imperfections"] = imp
    return base.replace(**changes) if changes else base


def params_from_file(path: Path | None) -> PendubotParams:
    """Parameters from a TOML file, or Table 1 when ``path`` is None."""
    if path is None:
        return PendubotParams()
    try:
        return PendubotParams.from_toml(path)
    except UnicodeDecodeError:
        raise PendubotError(f"parameter file {path} is not valid TOML (not UTF-8 text)") from None
