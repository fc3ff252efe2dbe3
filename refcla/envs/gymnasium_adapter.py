"""A Gymnasium-style face for refcla's dm_control environments.

dm_env and Gymnasium say the same things differently:

=================================  ==========================================
dm_env ``TimeStep``                Gymnasium ``step`` return
=================================  ==========================================
``observation`` (OrderedDict)      ``obs`` (flat float64 vector)
``reward``                         ``reward`` (float)
``LAST`` with discount 0           ``terminated=True``
``LAST`` at the step limit         ``truncated=True`` (as Gymnasium's ``TimeLimit``:
                                   also set when termination falls on that step)
``reset() -> FIRST``               ``reset(seed=None, options=None) -> (obs, info)``
=================================  ==========================================

Stepping after the episode ended raises ``RuntimeError`` (Gymnasium asks for an explicit
``reset``; dm_control would reset silently). ``reset(seed=s)`` reseeds the task's
generator with ``np.random.default_rng(s)``, the same stream as Gymnasium's
``reset(seed=s)``, so refcla and Gymnasium start from the same state for the same seed.
``reset(options={"qpos": ..., "qvel": ...})`` starts from a given state and
``reset(options={"qpos_draws": ..., "qvel_draws": ...})`` from given noise draws (pendulum
tasks only).

Gymnasium itself is optional (the ``[compare]`` extra): it is imported only when
``observation_space`` or ``action_space`` is read. Actions are float64 here (Gymnasium's
MuJoCo envs declare float32 spaces; both are accepted by ``step``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from dm_control.rl import control

from refcla.envs.environment import Environment, PendulumEnvironment, flat_obs

__all__ = ["GymnasiumAdapter"]

_STATE_KEYS = frozenset({"qpos", "qvel"})
_DRAW_KEYS = frozenset({"qpos_draws", "qvel_draws"})


class GymnasiumAdapter:
    """Gymnasium's ``reset``/``step`` API over a ``dm_control.rl.control.Environment``.

    Args:
      env: the environment, typically from ``refcla.envs.load``.
    """

    metadata: dict[str, Any] = {"render_modes": []}
    render_mode = None

    def __init__(self, env: control.Environment) -> None:
        if not isinstance(env, control.Environment):
            raise TypeError(
                f"env must be a dm_control.rl.control.Environment, got {type(env).__name__}"
            )
        self._env = env
        self._needs_reset = True
        spec = env.action_spec()
        self._act_shape = tuple(spec.shape)
        self._low = np.broadcast_to(np.asarray(spec.minimum, np.float64), spec.shape).copy()
        self._high = np.broadcast_to(np.asarray(spec.maximum, np.float64), spec.shape).copy()
        obs_spec = env.observation_spec()
        self._obs_dim = int(sum(int(np.prod(s.shape)) for s in obs_spec.values()))

    @classmethod
    def make(
        cls, name: str, seed: int | np.random.Generator | None = None, **options: Any
    ) -> GymnasiumAdapter:
        """``GymnasiumAdapter(refcla.envs.load(name, seed, **options))``."""
        from refcla.envs.registry import load

        return cls(load(name, seed, **options))

    # ---------------------------------------------------------------- spaces

    @property
    def env(self) -> control.Environment:
        """The wrapped dm_control environment."""
        return self._env

    @property
    def unwrapped(self) -> GymnasiumAdapter:
        """``self`` (Gymnasium's name for the innermost env)."""
        return self

    @property
    def obs_dim(self) -> int:
        """Length of the flat observation."""
        return self._obs_dim

    @property
    def observation_space(self):
        """``gymnasium.spaces.Box(-inf, inf, (obs_dim,), float64)`` (needs gymnasium)."""
        from gymnasium import spaces

        return spaces.Box(-np.inf, np.inf, shape=(self._obs_dim,), dtype=np.float64)

    @property
    def action_space(self):
        """``gymnasium.spaces.Box(low, high, act_shape, float64)`` (needs gymnasium)."""
        from gymnasium import spaces

        return spaces.Box(self._low, self._high, shape=self._act_shape, dtype=np.float64)

    # ------------------------------------------------------------------- API

    def _reseed(self, seed: Any) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed must be None or a non-negative int, got {type(seed).__name__}")
        if seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {seed}")
        task = self._env.task
        if hasattr(task, "rng"):
            task.rng = np.random.default_rng(int(seed))
        else:
            # dm_control suite tasks keep their RandomState in ``_random``.
            task._random = np.random.RandomState(int(seed))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; return ``(obs, info)``.

        ``seed`` reseeds the task's generator first. ``options`` may hold ``qpos`` and
        ``qvel`` (start from that state) or ``qpos_draws`` and ``qvel_draws`` (start from
        those reset draws); the pendulum tasks only.
        """
        keys = frozenset(options or {})
        if keys and keys not in (_STATE_KEYS, _DRAW_KEYS):
            raise ValueError(
                f"options must be empty, {{'qpos', 'qvel'}} or {{'qpos_draws', 'qvel_draws'}}, "
                f"got keys {sorted(keys)}"
            )
        if keys and not isinstance(self._env, PendulumEnvironment):
            raise ValueError("options 'qpos'/'qvel' and draws need a pendulum task")
        if seed is not None:
            self._reseed(seed)
        if keys == _STATE_KEYS:
            timestep = self._env.reset_to_state(options["qpos"], options["qvel"])
        elif keys == _DRAW_KEYS:
            timestep = self._env.reset_from_draws(options["qpos_draws"], options["qvel_draws"])
        else:
            timestep = self._env.reset()
        self._needs_reset = False
        return flat_obs(timestep), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action``; return ``(obs, reward, terminated, truncated, info)``."""
        if self._needs_reset:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        timestep = self._env.step(action)
        terminated = truncated = False
        if timestep.last():
            self._needs_reset = True
            terminated = timestep.discount == 0.0
            if isinstance(self._env, Environment):
                truncated = self._env.step_count >= self._env.max_steps
            else:
                truncated = not terminated
        return flat_obs(timestep), float(timestep.reward), terminated, truncated, {}

    def close(self) -> None:
        """Nothing to release (no renderer is opened)."""
