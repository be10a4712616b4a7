"""Vector environments: N Pendubots stepped by one compiled parallel call per ``step``.

Each sub-environment ``i`` behaves exactly as the single environment of its task (the same
kernel, :func:`pendubot.envs._kernel.step_envs_parallel`) seeded with ``seed + i``, with
Gymnasium 1.x's default ``NEXT_STEP`` autoreset: the ``step`` after a sub-environment ended
(terminated or truncated) resets it (its generator, the constructor's settings, no options:
as :class:`gymnasium.vector.SyncVectorEnv` does) and ignores its action, returning its first
observation, reward 0 and ``terminated = truncated = False``.
"""

from __future__ import annotations

from typing import Any, ClassVar, Sequence

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import PendubotError
from . import _kernel as K
from ._config import draw_episode, parse_options
from .pendubot_env import (RENDER_MODES, BalanceEnv, PendubotEnv, SwingUpEnv, TrackEnv,
                           action_space, observation_space)
from .render import PendubotRenderer

__all__ = ["PendubotVectorEnv", "TrackVectorEnv", "BalanceVectorEnv", "SwingUpVectorEnv"]


class PendubotVectorEnv(VectorEnv):
    """N environments of the task of ``SINGLE`` (keywords as the single environment's).

    Parameters
    ----------
    num_envs : int
        Number of sub-environments, >= 1.
    max_episode_steps : int, optional
        Truncation after this many steps of a sub-environment (``gymnasium.make_vec`` passes
        the registered limit); none if ``None``.
    render_mode : {None, "rgb_array"}
        ``render()`` returns a tuple of ``num_envs`` frames.
    **kwargs
        The single environment's keywords (:class:`pendubot.envs.PendubotEnv`).

    ``reset(seed=s)`` seeds sub-environment ``i`` with ``s + i`` (or ``s[i]`` for a sequence);
    ``options`` apply to every sub-environment for the episodes this reset starts.
    Info of :meth:`step`: arrays ``t``, ``tau``, ``diverged`` (and ``is_success`` for
    SwingUp) of shape ``(num_envs,)``, with the masks ``_t``, ... of Gymnasium's convention.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100,
                                          "autoreset_mode": AutoresetMode.NEXT_STEP}
    SINGLE: ClassVar[type[PendubotEnv]] = PendubotEnv

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 render_mode: str | None = None, **kwargs: Any) -> None:
        if (isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer))
                or num_envs < 1):
            raise PendubotError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (
                isinstance(max_episode_steps, bool)
                or not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1):
            raise PendubotError(f"max_episode_steps must be a whole number >= 1 or None, got "
                                f"{max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise PendubotError(f"unknown render_mode {render_mode!r} for a vector "
                                "environment; use 'rgb_array' (or None)")
        assert set(self.metadata["render_modes"]) <= set(RENDER_MODES)
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        self.config = self.SINGLE.make_config(**kwargs)
        self.metadata = dict(self.metadata, render_fps=1.0 / self.config.control_period)
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = action_space(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self._cfg = self.config.cfg_array()
        self._plant = np.zeros((n, K.N_PLANT))
        self._state = np.zeros((n, K.N_STATE))
        self._obs = np.zeros((n, self.config.obs_size), dtype=np.float32)
        self._out = np.zeros((n, K.N_OUT))
        self._imp = K.no_imperfections()
        self._prev_done = np.zeros(n, dtype=np.bool_)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._params = [self.config.params] * n
        self._default_opts = parse_options(self.config, None)
        self._ones = np.ones(n, dtype=np.bool_)
        self._started = False
        self._renderer: PendubotRenderer | None = None

    def _seeds(self, seed: int | Sequence[int] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise PendubotError(f"seed must be one integer or {self.num_envs} of them, got "
                                f"{len(seeds)}")
        return seeds

    def reset(self, *, seed: int | Sequence[int] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment (module docstring); returns ``(obs, info)``."""
        seeds = self._seeds(seed)
        super().reset(seed=seeds[0])
        opts = parse_options(self.config, options)
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
            self._params[i] = draw_episode(self.config, opts, self._rngs[i], self._plant[i],
                                           self._state[i])
        K.step_envs_parallel(self._cfg, self._plant, self._state, np.zeros(self.num_envs),
                             ~self._ones, self._imp, self._obs, self._out)
        self._prev_done[:] = False
        self._started = True
        return self._obs.copy(), {"t": np.zeros(self.num_envs), "_t": self._ones.copy()}

    def _actions(self, actions: Any) -> np.ndarray:
        try:
            u = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise PendubotError(f"actions must be {self.num_envs} torques [N m]") from None
        if u.shape not in ((self.num_envs, 1), (self.num_envs,)):
            raise PendubotError(f"actions must have shape ({self.num_envs}, 1), got {u.shape}")
        u = np.ascontiguousarray(u.reshape(self.num_envs))
        if not np.all(np.isfinite(u)):
            raise PendubotError("actions must be finite torques [N m]")
        return u

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """Step every sub-environment (autoreset of those that ended at the last step)."""
        if not self._started:
            raise PendubotError("call reset() before step()")
        u = self._actions(actions)
        done = self._prev_done
        if done.any():
            for i in np.flatnonzero(done):
                self._params[i] = draw_episode(self.config, self._default_opts, self._rngs[i],
                                               self._plant[i], self._state[i])
        active = ~done
        K.step_envs_parallel(self._cfg, self._plant, self._state, u, active, self._imp, self._obs,
                             self._out)
        out = self._out
        reward = np.where(active, out[:, K.OUT_REWARD], 0.0)
        terminated = active & (out[:, K.OUT_TERMINATED] != 0.0)
        steps = self._state[:, K.ST_K]
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=np.bool_)
        else:
            truncated = active & (steps >= self.max_episode_steps)
        self._prev_done = terminated | truncated
        info = {"t": steps * self.config.control_period, "_t": self._ones.copy(),
                "tau": np.where(active, out[:, K.OUT_TAU], 0.0), "_tau": self._ones.copy(),
                "diverged": active & (out[:, K.OUT_DIVERGED] != 0.0),
                "_diverged": self._ones.copy()}
        if self.config.task == "swingup":
            info["is_success"] = active & (out[:, K.OUT_SUCCESS] != 0.0)
            info["_is_success"] = self._ones.copy()
        return self._obs.copy(), reward, terminated, truncated, info

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``(H, W, 3)`` uint8 frame per sub-environment (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = PendubotRenderer()
        track = self.config.task == "track"
        return tuple(self._renderer.draw(self._params[i], float(st[0]), float(st[1]),
                                         st[K.ST_K] * self.config.control_period,
                                         float(self._obs[i, 6]) if track else None)
                     for i, st in enumerate(self._state))

    def close_extras(self, **kwargs: Any) -> None:
        self._renderer = None

    @property
    def states(self) -> np.ndarray:
        """Plant states, shape ``(num_envs, 4)`` [rad, rad, rad/s, rad/s] (a copy)."""
        return self._state[:, :4].copy()


class TrackVectorEnv(PendubotVectorEnv):
    """``pendubot/Track-v0`` x N (:class:`pendubot.envs.TrackEnv`)."""

    SINGLE = TrackEnv


class BalanceVectorEnv(PendubotVectorEnv):
    """``pendubot/Balance-v0`` x N (:class:`pendubot.envs.BalanceEnv`)."""

    SINGLE = BalanceEnv


class SwingUpVectorEnv(PendubotVectorEnv):
    """``pendubot/SwingUp-v0`` x N (:class:`pendubot.envs.SwingUpEnv`)."""

    SINGLE = SwingUpEnv
