"""Environments: Gym's MuJoCo inverted pendulums as dm_control tasks, plus suite cartpoles.

The paper (Sec. III-A) trains on Gym's MuJoCo ``InvertedPendulum`` (observation 4,
action in [-3, 3], solved at 950) and ``InvertedDoublePendulum`` (observation 11, action
in [-1, 1], solved at 9100), 1000 steps per episode. This package rebuilds both as
``dm_control.rl.control.Environment`` s with the same physics, observations, rewards,
terminations and reset noise::

    import refcla.envs as envs

    env = envs.load("inverted_double_pendulum", seed=0)
    timestep = env.reset()
    while not timestep.last():
        timestep = env.step(np.zeros(1))
    envs.TASKS["inverted_double_pendulum"].solved_threshold   # 9100.0

* :func:`load` builds a task by name (:data:`TASK_NAMES`), :data:`TASKS` holds each
  task's static :class:`TaskInfo` (``obs_dim``, ``act_dim``, ``action_bound``,
  ``solved_threshold``, ``max_steps``, ...).
* :func:`flat_obs` (alias ``flat_observation``) gives a time step's observation as one
  vector; pass ``flat_observation=True`` to :func:`load` to get it without a copy.
* :class:`GymnasiumAdapter` offers Gymnasium's ``reset``/``step`` API.

Module map: ``models`` (MJCF text), ``task`` (shared task machinery, reset noise as an
input), ``inverted_pendulum`` and ``inverted_double_pendulum`` (the two MDPs),
``environment`` (episodes, step limit, the lean step), ``tasks`` (the table of task facts,
no MuJoCo), ``registry`` (the loader),
``gymnasium_adapter``.
"""

from __future__ import annotations

import importlib

from refcla.envs.tasks import TASK_NAMES, TASKS, TaskInfo

#: public name -> module; loaded on first use, so that the task table (``TASKS``) is
#: readable without MuJoCo.
_LAZY = {
    "load": "registry",
    "flat_obs": "environment",
    "flat_observation": "environment",
    "FLAT_KEY": "environment",
    "Environment": "environment",
    "PendulumEnvironment": "environment",
    "GymnasiumAdapter": "gymnasium_adapter",
    "InvertedDoublePendulum": "inverted_double_pendulum",
    "InvertedPendulum": "inverted_pendulum",
    "PendulumTask": "task",
}

__all__ = ["TASKS", "TASK_NAMES", "TaskInfo", *_LAZY]


def __getattr__(name: str) -> object:
    if name in _LAZY:
        module = importlib.import_module(f"refcla.envs.{_LAZY[name]}")
        return getattr(module, "flat_obs" if name == "flat_observation" else name)
    raise AttributeError(f"module 'refcla.envs' has no attribute {name!r}")
