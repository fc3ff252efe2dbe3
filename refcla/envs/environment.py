"""Episodes: dm_env time steps, the step limit, input checks, and a lean step for the pendulums.

An episode is a sequence of ``dm_env.TimeStep`` s: ``FIRST`` (after ``reset``), then
``MID`` steps with discount 1, then one ``LAST`` step. How the episode ends decides the
final discount ``gamma_T`` that a learner multiplies into its bootstrap term
``r + gamma * gamma_T * Q(s', mu(s'))``:

=====================================  ===============  =========================
how it ends                            final discount   learner bootstraps on s'?
=====================================  ===============  =========================
termination (the pole fell)            0.0              no (``done``)
time limit (``max_steps`` reached)     1.0              yes (a time-out)
both on the same step                  0.0              no: termination wins
=====================================  ===============  =========================

(Stock ``dm_control.rl.control.Environment`` lets the time limit win a tie; refcla does
not, because the state *is* terminal.)

:class:`Environment` is a ``control.Environment`` that checks actions, counts steps with
an integer limit and carries the task's :class:`~refcla.envs.registry.TaskInfo`; it runs
the stock dm_control suite tasks unchanged otherwise.

:class:`PendulumEnvironment` runs the Gym pendulum tasks. Its ``step`` does, with
nothing in between::

    check action -> ctrl[:] = action -> mj_step(model, data, frame_skip)
                 -> task.transition() -> divergence check -> TimeStep

The stock ``control.Environment.step`` spends, per step, a ``check_invalid_state``
context manager around the physics, an extra ``mj_step1`` (``legacy_step``), separate
reward, observation and termination passes over ``mjData`` and spec-driven action
conversion; see ``docs/performance.md`` for where the time goes. The lean step
keeps the ``control.Environment`` interface (``reset``, ``step``, ``action_spec``,
``observation_spec``, ``physics``, ``task``) and gives the same numbers as a stock
``control.Environment(physics, task, n_sub_steps=frame_skip, legacy_step=False)`` driving
the same task (a test pins this).

``reset`` follows Gymnasium's sequence exactly: ``mj_resetData``, set ``qpos, qvel`` to
the noisy initial state, ``mj_forward``. :meth:`PendulumEnvironment.reset_to_state` starts
an episode from a given ``(qpos, qvel)`` and :meth:`PendulumEnvironment.reset_from_draws`
from given raw noise draws, without touching the task's generator.

Divergence: if MuJoCo flags a bad ``qpos``, ``qvel`` or ``qacc`` during a step, it has
already reset ``mjData`` to the rest pose. Gym carries on from there silently; refcla
ends the episode (discount 0, reward 0). Bounded, finite actions from the reset
distribution never trigger this.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping
from typing import Any

import dm_env
import mujoco
import numpy as np
from dm_control.rl import control
from dm_env import specs

from refcla.envs.task import PendulumTask, _check_vector

__all__ = ["Environment", "PendulumEnvironment", "flat_obs", "FLAT_KEY"]

#: The single observation key when ``flat_observation=True`` (dm_control's name).
FLAT_KEY = control.FLAT_OBSERVATION_KEY

_FIRST = dm_env.StepType.FIRST
_MID = dm_env.StepType.MID
_LAST = dm_env.StepType.LAST
# mjtWarning indices of a divergent state: BADQPOS, BADQVEL, BADQACC (contiguous).
_BAD_FIRST = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BAD_LAST = int(mujoco.mjtWarning.mjWARN_BADQACC)


def flat_obs(timestep: dm_env.TimeStep | Mapping[str, np.ndarray]) -> np.ndarray:
    """The observation of ``timestep`` (or an observation mapping) as one flat vector.

    With ``flat_observation=True`` this returns the ``'observations'`` array itself (no
    copy); otherwise it concatenates the entries in key order (``OrderedDict``) or sorted
    key order (plain ``dict``), which is dm_control's flattening rule.
    """
    observation = getattr(timestep, "observation", timestep)
    if not isinstance(observation, Mapping):
        raise TypeError(
            f"timestep must be a dm_env.TimeStep or a mapping, got {type(timestep).__name__}"
        )
    if len(observation) == 1 and FLAT_KEY in observation:
        return observation[FLAT_KEY]
    if isinstance(observation, collections.OrderedDict):
        keys = list(observation)
    else:
        keys = sorted(observation)
    return np.concatenate([np.ravel(observation[key]) for key in keys])


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


class Environment(control.Environment):
    """A ``dm_control.rl.control.Environment`` with action checks and an integer step limit.

    Args:
      physics: the dm_control ``Physics``.
      task: the dm_control ``Task``.
      task_info: the task's :class:`~refcla.envs.registry.TaskInfo`.
      max_steps: steps per episode; the last one ends with discount 1 (time-out).
      n_sub_steps: physics steps per control step.
      flat_observation: one ``'observations'`` entry instead of the task's dict.
      legacy_step: dm_control's ``legacy_step`` (an ``mj_step1`` after each step).
    """

    def __init__(
        self,
        physics,
        task,
        *,
        task_info,
        max_steps: int,
        n_sub_steps: int = 1,
        flat_observation: bool = False,
        legacy_step: bool = True,
    ) -> None:
        max_steps = _check_int(max_steps, "max_steps", 1)
        n_sub_steps = _check_int(n_sub_steps, "n_sub_steps", 1)
        if not isinstance(flat_observation, bool):
            raise TypeError(
                f"flat_observation must be a bool, got {type(flat_observation).__name__}"
            )
        super().__init__(
            physics,
            task,
            n_sub_steps=n_sub_steps,
            flat_observation=flat_observation,
            legacy_step=legacy_step,
        )
        self._step_limit = max_steps
        self._task_info = task_info
        spec = self.action_spec()
        self._action_shape = tuple(spec.shape)

    @property
    def task_info(self):
        """The :class:`~refcla.envs.registry.TaskInfo` of this environment's options."""
        return self._task_info

    @property
    def max_steps(self) -> int:
        """Steps per episode before the time limit ends it (discount 1)."""
        return self._step_limit

    @property
    def step_count(self) -> int:
        """Steps taken in the current episode."""
        return self._step_count

    @property
    def episode_over(self) -> bool:
        """True before the first reset and after a ``LAST`` step."""
        return self._reset_next_step

    def check_action(self, action: Any) -> np.ndarray:
        """Return ``action`` as an array if it is a finite float vector of the right shape.

        Raises ``TypeError`` for a non-floating dtype and ``ValueError`` for a wrong shape
        or a NaN/inf entry. Values outside the bounds are allowed: MuJoCo clamps them to
        ``ctrlrange``, as in Gym.
        """
        if type(action) is not np.ndarray:
            action = np.asarray(action)
        if action.dtype.kind != "f":
            raise TypeError(
                f"action must be a floating-point array (float64 or float32), "
                f"got dtype {action.dtype}"
            )
        if action.shape != self._action_shape:
            raise ValueError(f"action must have shape {self._action_shape}, got {action.shape}")
        for value in action.tolist():
            if not math.isfinite(value):
                raise ValueError(f"action must be finite, got {action!r}")
        return action

    def step(self, action: Any) -> dm_env.TimeStep:
        """Check ``action``, then step as dm_control does (reset after a ``LAST`` step)."""
        return super().step(self.check_action(action))

    def observation_spec(self) -> collections.OrderedDict:
        """Observation specs (a single ``'observations'`` entry when flat)."""
        spec = super().observation_spec()
        if self._flat_observation and FLAT_KEY not in spec:
            size = sum(int(np.prod(s.shape)) for s in spec.values())
            spec = collections.OrderedDict(
                [(FLAT_KEY, specs.Array(shape=(size,), dtype=np.float64, name=FLAT_KEY))]
            )
        return spec


class PendulumEnvironment(Environment):
    """The lean ``control.Environment`` for the Gym pendulum tasks.

    Args:
      physics: the task's dm_control ``Physics`` (from ``refcla.envs.models``).
      task: an :class:`~refcla.envs.task.PendulumTask`.
      task_info: its :class:`~refcla.envs.registry.TaskInfo`.
      max_steps: steps per episode (1000 in Gym).
      flat_observation: one ``'observations'`` entry instead of the task's dict.

    The environment caches views of ``physics.data``; do not reload the physics model.
    """

    def __init__(
        self,
        physics,
        task: PendulumTask,
        *,
        task_info,
        max_steps: int = 1000,
        flat_observation: bool = False,
    ) -> None:
        if not isinstance(task, PendulumTask):
            raise TypeError(f"task must be a PendulumTask, got {type(task).__name__}")
        super().__init__(
            physics,
            task,
            task_info=task_info,
            max_steps=max_steps,
            n_sub_steps=task.frame_skip,
            flat_observation=flat_observation,
            legacy_step=False,
        )
        self._model = physics.model.ptr
        self._data = physics.data.ptr
        if self._model.nq != task.nq or self._model.nv != task.nv:
            raise ValueError(
                f"physics has nq={self._model.nq}, nv={self._model.nv}; "
                f"task {task.name} needs nq={task.nq}, nv={task.nv}"
            )
        self._ctrl = self._data.ctrl
        self._bad_warnings = self._data.warning.number[_BAD_FIRST : _BAD_LAST + 1]
        task.bind(self._data)

    # ------------------------------------------------------------------ resets

    def reset(self) -> dm_env.TimeStep:
        """Start an episode from the rest pose plus reset noise drawn from the task's rng."""
        qpos_draws, qvel_draws = self._task.draw_reset_noise()
        qpos, qvel = self._task.state_from_draws(qpos_draws, qvel_draws, self._model.qpos0)
        return self._reset_to(qpos, qvel)

    def reset_from_draws(self, qpos_draws: Any, qvel_draws: Any) -> dm_env.TimeStep:
        """Start an episode from given raw reset draws (the task's rng is not used).

        ``qpos_draws``: ``nq`` uniforms in [0, 1). ``qvel_draws``: ``nv`` uniforms in
        [0, 1) (single pendulum) or ``nv`` standard normals (double pendulum). The state
        is ``task.state_from_draws(qpos_draws, qvel_draws)``.
        """
        u, v = self._task.check_draws(qpos_draws, qvel_draws)
        return self._reset_to(*self._task.state_from_draws(u, v, self._model.qpos0))

    def reset_to_state(self, qpos: Any, qvel: Any) -> dm_env.TimeStep:
        """Start an episode from the given finite ``qpos`` (nq,) and ``qvel`` (nv,)."""
        qpos = _check_vector(qpos, "qpos", self._model.nq)
        qvel = _check_vector(qvel, "qvel", self._model.nv)
        return self._reset_to(qpos, qvel)

    def _reset_to(self, qpos: np.ndarray, qvel: np.ndarray) -> dm_env.TimeStep:
        # Gymnasium's MujocoEnv.reset + set_state: resetData, write the state, forward.
        mujoco.mj_resetData(self._model, self._data)
        self._data.qpos[:] = qpos
        self._data.qvel[:] = qvel
        mujoco.mj_forward(self._model, self._data)
        self._step_count = 0
        self._reset_next_step = False
        return dm_env.TimeStep(_FIRST, None, None, self._package(self._task.flat_observation()))

    # -------------------------------------------------------------------- step

    def _package(self, flat: np.ndarray) -> collections.OrderedDict:
        if self._flat_observation:
            return collections.OrderedDict(((FLAT_KEY, flat),))
        return self._task.split_observation(flat)

    def step(self, action: Any) -> dm_env.TimeStep:
        """Apply ``action`` for ``frame_skip`` physics steps and return the ``TimeStep``.

        After a ``LAST`` step (or before the first reset) this starts a new episode
        instead, as dm_control does; ``action`` is still checked.
        """
        action = self.check_action(action)
        if self._reset_next_step:
            return self.reset()
        self._ctrl[:] = action
        mujoco.mj_step(self._model, self._data, self._n_sub_steps)
        flat, reward, is_terminal = self._task.transition()
        if any(self._bad_warnings.tolist()):
            # MuJoCo found a NaN/huge state and reset mjData: the episode is over.
            is_terminal, reward = True, 0.0
        self._step_count += 1
        observation = self._package(flat)
        if is_terminal:
            self._reset_next_step = True
            return dm_env.TimeStep(_LAST, reward, 0.0, observation)
        if self._step_count >= self._step_limit:
            self._reset_next_step = True
            return dm_env.TimeStep(_LAST, reward, 1.0, observation)
        return dm_env.TimeStep(_MID, reward, 1.0, observation)

    def observation_spec(self) -> collections.OrderedDict:
        """``OrderedDict`` of float64 ``Array`` specs (one ``'observations'`` when flat)."""
        if self._flat_observation:
            size = self._task.obs_dim
            return collections.OrderedDict(
                [(FLAT_KEY, specs.Array(shape=(size,), dtype=np.float64, name=FLAT_KEY))]
            )
        return self._task.observation_spec()
