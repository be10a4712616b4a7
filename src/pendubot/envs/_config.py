"""What the single and the vector environments share: settings, reset options, episode draws.

A :class:`TaskConfig` holds everything fixed at construction (task, plant, step sizes, costs);
:func:`parse_options` validates ``reset(options=...)``; :func:`draw_episode` fills one
environment's rows of the kernel arrays (:mod:`pendubot.envs._kernel`) from its generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..analysis.campaign import draw_params
from ..control.ts_fuzzy import PAPER_BREAKPOINTS_DEG
from ..errors import PendubotError, require_number, require_positive
from ..model import NAMED_STATES, PendubotParams, as_state
from ..reference import Exosystem
from ..simulation import DEFAULTS
from ..simulation.imperfections import whole_steps
from ..simulation.kernel import METHODS
from . import _kernel as K

__all__ = ["TaskConfig", "EpisodeOptions", "parse_options", "draw_episode", "Q1_BAND",
           "HANGING", "DEFAULT_TORQUE_LIMIT", "OPTION_KEYS", "MAX_SPEED"]

#: The q1 band of Track-v0 [rad]: the support of the TS memberships, from the first to the
#: last breakpoint ``a`` of section III-A (:data:`pendubot.control.ts_fuzzy.PAPER_BREAKPOINTS_DEG`).
Q1_BAND = (math.radians(PAPER_BREAKPOINTS_DEG[0]), math.radians(PAPER_BREAKPOINTS_DEG[-1]))
#: Hanging at rest ``[q1, q2, dq1, dq2] = [-pi/2, 0, 0, 0]`` (q1 from the horizontal).
UPRIGHT = np.array(NAMED_STATES["upright"])
HANGING = np.array(NAMED_STATES["hanging"])
#: Default bound of the action, the shoulder torque [N m] (as the comparison's saturated
#: scenario, :data:`pendubot.analysis.compare.TORQUE_LIMIT`).
DEFAULT_TORQUE_LIMIT = 5.0
#: Keys accepted in ``reset(options=...)``.
OPTION_KEYS = ("initial_state", "reference", "param_spread")
#: Joint speed beyond which a run counts as diverged [rad/s] (the simulator's default).
MAX_SPEED = float(DEFAULTS["max_speed"])

_TASKS = {"track": K.TASK_TRACK, "balance": K.TASK_BALANCE, "swingup": K.TASK_SWINGUP}


def _reference(value: Any, name: str) -> Exosystem:
    """An :class:`Exosystem` from an Exosystem or a mapping ``{amplitude, omega}``."""
    if isinstance(value, Exosystem):
        ref = value
    elif isinstance(value, Mapping):
        unknown = set(value) - {"amplitude", "omega"}
        if unknown:
            raise PendubotError(f"{name}: unknown key(s) {', '.join(sorted(map(str, unknown)))}; "
                                "use amplitude [rad] and omega [rad/s]")
        ref = Exosystem.sine(**value)
    else:
        raise PendubotError(f"{name} must be a pendubot.Exosystem or a mapping "
                            f"{{amplitude, omega}}, got {value!r}")
    if ref.nw != K.NW:
        raise PendubotError(f"{name} must have {K.NW} exosystem states (the sinusoid "
                            f"w = [1, sin, cos]), got {ref.nw}")
    return ref


def _start(value: Any, name: str) -> np.ndarray:
    """A validated start state whose joint speeds are within ``MAX_SPEED``."""
    x = as_state(value, name)
    if np.any(np.abs(x[2:]) > MAX_SPEED):
        raise PendubotError(f"{name}: joint speeds must be within {MAX_SPEED:g} rad/s (the "
                            f"divergence threshold), got {x[2:].tolist()}")
    return x


def _spread(value: Any, name: str) -> float:
    v = require_number(name, value, minimum=0.0)
    if v >= 1.0:
        raise PendubotError(f"{name} must be below 1 (100 %), got {value!r}")
    return v


@dataclass(frozen=True, eq=False)
class TaskConfig:
    """The settings of one environment kind, fixed at construction.

    Attributes
    ----------
    task : {"track", "balance", "swingup"}
    params : PendubotParams
        Nominal plant (Table 1 by default).
    torque_limit : float
        Action bound ``tau_max`` [N m], > 0.
    control_period : float
        Period ``T`` of one ``step`` [s], a whole number of ``dt``.
    dt : float
        Fixed integration step [s].
    method : {"euler", "rk4"}
    initial_state : (4,) ndarray
        Nominal start ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    init_noise : float
        Half-width of the uniform perturbation added to each entry of the start [rad, rad/s].
    reference : Exosystem
        Track's reference (the paper's ``sin(2 pi t / 5)`` by default).
    param_spread : float
        Default relative spread of the plant parameters at each reset, ``[0, 1)``.
    costs : dict
        Reward weights (``c_tau, c_vel, penalty, ...``; units in the environments' docstrings).
    """

    task: str
    params: PendubotParams = field(default_factory=PendubotParams)
    torque_limit: float = DEFAULT_TORQUE_LIMIT
    control_period: float = 0.01
    dt: float = 1e-3
    method: str = "rk4"
    initial_state: Any = None
    init_noise: float = 0.0
    reference: Any = None
    param_spread: float = 0.0
    costs: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.task not in _TASKS:
            raise PendubotError(f"unknown task {self.task!r}")
        if not isinstance(self.params, PendubotParams):
            raise PendubotError(f"params must be a pendubot.PendubotParams, got {self.params!r}")
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("torque_limit", require_positive("torque_limit", self.torque_limit))
        if math.isinf(self.torque_limit):
            raise PendubotError("torque_limit must be finite (it bounds the action space)")
        set_("dt", require_positive("dt", self.dt))
        set_("control_period", require_positive("control_period", self.control_period))
        if self.control_period < self.dt * (1 - 1e-9):
            raise PendubotError(f"control_period {self.control_period:g} s is shorter than "
                                f"dt = {self.dt:g} s")
        whole_steps("control_period", self.control_period, self.dt)
        if self.method not in METHODS:
            raise PendubotError(f"unknown method {self.method!r}; use {' or '.join(METHODS)}")
        default_x0 = {"track": UPRIGHT, "balance": UPRIGHT, "swingup": HANGING}[self.task]
        x0 = default_x0 if self.initial_state is None else _start(self.initial_state,
                                                                  "initial_state")
        x0 = np.array(x0, dtype=np.float64)
        x0.setflags(write=False)
        set_("initial_state", x0)
        set_("init_noise", require_number("init_noise", self.init_noise, minimum=0.0))
        if self.reference is not None and self.task != "track":
            raise PendubotError(f"reference applies to Track only, not to {self.task}")
        set_("reference", Exosystem.sine() if self.reference is None
             else _reference(self.reference, "reference"))
        set_("param_spread", _spread(self.param_spread, "param_spread"))
        set_("_phi", self.reference.transition(self.control_period))

    @property
    def task_id(self) -> int:
        """The kernel's ``TASK_*`` number."""
        return _TASKS[self.task]

    @property
    def n_sub(self) -> int:
        """Integration steps per control period."""
        return whole_steps("control_period", self.control_period, self.dt)

    @property
    def obs_size(self) -> int:
        """Length of the observation vector."""
        return K.OBS_SIZES[self.task_id]

    def cfg_array(self) -> np.ndarray:
        """The kernel's ``cfg`` array, shape ``(N_CFG,)``."""
        c = np.zeros(K.N_CFG)
        c[K.CFG_TASK] = self.task_id
        c[K.CFG_TORQUE_LIMIT] = self.torque_limit
        c[K.CFG_N_SUB] = self.n_sub
        c[K.CFG_DT] = self.dt
        c[K.CFG_METHOD] = METHODS[self.method]
        c[K.CFG_MAX_SPEED] = MAX_SPEED
        costs = self.costs
        c[K.CFG_C_TAU] = costs["c_tau"]
        c[K.CFG_C_VEL] = costs.get("c_vel", 0.0)
        c[K.CFG_PENALTY] = costs.get("penalty", 0.0)
        if self.task == "track":
            c[K.CFG_LO], c[K.CFG_HI] = Q1_BAND
        elif self.task == "balance":
            c[K.CFG_LO] = costs["angle_limit"]
            c[K.CFG_W_Q1], c[K.CFG_W_Q2] = costs["w_q1"], costs["w_q2"]
            c[K.CFG_W_V1], c[K.CFG_W_V2] = costs["w_v1"], costs["w_v2"]
        else:
            c[K.CFG_LO], c[K.CFG_HI] = costs["angle_tol"], costs["speed_tol"]
            c[K.CFG_HOLD_STEPS] = max(1, round(costs["hold_time"] / self.control_period))
        return c


@dataclass(frozen=True, eq=False)
class EpisodeOptions:
    """One reset's validated options (defaults from the :class:`TaskConfig`)."""

    initial_state: np.ndarray
    reference: Exosystem
    param_spread: float
    exact_start: bool  # an initial_state given in the options is used as is (no noise)
    phi: np.ndarray  # the reference's transition over one control period, expm(S T)


def parse_options(config: TaskConfig, options: Mapping[str, Any] | None) -> EpisodeOptions:
    """Validate ``reset(options=...)`` against ``config``; raises :class:`PendubotError`.

    Keys: ``initial_state`` (4 numbers, used exactly), ``reference`` (Track only: an
    :class:`Exosystem` or ``{"amplitude": rad, "omega": rad/s}``), ``param_spread``
    (relative spread of the plant parameters, ``[0, 1)``).
    """
    if options is None:
        options = {}
    if not isinstance(options, Mapping):
        raise PendubotError(f"options must be a dict, got {options!r}")
    unknown = [str(k) for k in options if k not in OPTION_KEYS]
    if unknown:
        raise PendubotError(f"unknown reset option(s) {', '.join(unknown)}; "
                            f"use {', '.join(OPTION_KEYS)}")
    x0 = config.initial_state
    exact = False
    if options.get("initial_state") is not None:
        x0 = _start(options["initial_state"], "options['initial_state']")
        exact = True
    ref = config.reference
    phi = config._phi
    if options.get("reference") is not None:
        if config.task != "track":
            raise PendubotError(f"options['reference'] applies to Track only, not to "
                                f"{config.task}")
        ref = _reference(options["reference"], "options['reference']")
        phi = ref.transition(config.control_period)
    spread = config.param_spread
    if options.get("param_spread") is not None:
        spread = _spread(options["param_spread"], "options['param_spread']")
    return EpisodeOptions(x0, ref, spread, exact, phi)


def draw_episode(config: TaskConfig, opts: EpisodeOptions, rng: np.random.Generator,
                 plant_row: np.ndarray, state_row: np.ndarray) -> PendubotParams:
    """Draw one episode's plant and start from ``rng`` into the kernel rows (in place).

    Order of the draws: the parameters (:func:`pendubot.analysis.campaign.draw_params`,
    uniform, if ``param_spread > 0``), then the start's perturbation (uniform in
    ``+-init_noise``, if any and the start was not given exactly).

    Returns
    -------
    PendubotParams
        The episode's plant.
    """
    params = config.params
    if opts.param_spread > 0.0:
        params = draw_params(rng, params, opts.param_spread)
    x0 = np.array(opts.initial_state, dtype=np.float64)
    if config.init_noise > 0.0 and not opts.exact_start:
        x0 = x0 + rng.uniform(-config.init_noise, config.init_noise, size=4)
    ref = opts.reference
    plant_row[K.PL_P:K.PL_P + 8] = params.as_array()
    plant_row[K.PL_PHI:K.PL_PHI + K.NW * K.NW] = opts.phi.ravel()
    plant_row[K.PL_Q:K.PL_Q + K.NW] = ref.Q
    state_row[:4] = x0
    state_row[K.ST_W:K.ST_W + K.NW] = ref.w0
    state_row[K.ST_K] = 0.0
    state_row[K.ST_HOLD] = 0.0
    return params
