"""Task names and the loader ``load(name, seed, **options)``.

The static facts of every task (``TASKS``, :class:`TaskInfo`: sizes, bound, step limit,
the paper's "solved" threshold, default buffer size) live in :mod:`refcla.envs.tasks`,
which needs no MuJoCo; this module builds the environments from them.

The three ``cartpole:*`` names are dm_control's own suite tasks, unchanged (their
physics, reward and reset noise are dm_control's), behind the same loader and the same
action checks. ``two_poles`` is, as in dm_control, a swing-up task.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from refcla.envs.environment import Environment, PendulumEnvironment, _check_int
from refcla.envs.inverted_double_pendulum import InvertedDoublePendulum
from refcla.envs.inverted_pendulum import InvertedPendulum
from refcla.envs.models import make_physics
from refcla.envs.tasks import TASK_NAMES, TASKS, TaskInfo

__all__ = ["TaskInfo", "TASKS", "TASK_NAMES", "load"]


_PENDULUM_TASKS = {
    "inverted_pendulum": InvertedPendulum,
    "inverted_double_pendulum": InvertedDoublePendulum,
}
# Suite constructor per name; dm_control.suite is imported only when one is loaded
# (importing it loads every suite domain, about 0.4 s).
_SUITE_TASKS = {
    "cartpole:balance": "balance",
    "cartpole:balance_sparse": "balance_sparse",
    "cartpole:two_poles": "two_poles",
}


def _check_seed(seed: Any) -> None:
    if seed is None or isinstance(seed, np.random.Generator):
        return
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(
            f"seed must be None, a non-negative int or a numpy.random.Generator, "
            f"got {type(seed).__name__}"
        )
    if seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed}")


def _check_options(name: str, options: dict[str, Any], allowed: tuple[str, ...]) -> None:
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise TypeError(
            f"unknown option(s) {unknown} for task {name!r}; valid options: {list(allowed)}"
        )
    flat = options.get("flat_observation", False)
    if not isinstance(flat, bool):
        raise TypeError(f"flat_observation must be a bool, got {type(flat).__name__}")


def load(name: str, seed: int | np.random.Generator | None = None, **options: Any) -> Environment:
    """Build the task ``name`` as a ``dm_control.rl.control.Environment``.

    Args:
      name: one of :data:`TASK_NAMES`.
      seed: ``None`` (fresh OS entropy), a non-negative int (``np.random.default_rng(seed)``,
        the same stream Gymnasium's ``reset(seed=seed)`` uses) or a ``Generator`` (used,
        and advanced, as is). The same seed gives the same episodes bit for bit. For the
        ``cartpole:*`` tasks an int seeds dm_control's ``RandomState``; a ``Generator``
        gives it one integer seed.
      **options: for the pendulum tasks, ``terminal_reward`` (bool, default True: pay the
        alive bonus on the terminating step, Gym v2-v4; False: Gymnasium v5),
        ``observation`` (``"v4"`` default or ``"v5"``; differs only for the double
        pendulum: 11 or 9 values), ``flat_observation`` (bool, default False: one
        ``'observations'`` entry) and ``max_steps`` (int, default 1000). For the
        ``cartpole:*`` tasks, ``flat_observation`` and ``max_steps``.

    Returns:
      A :class:`~refcla.envs.environment.PendulumEnvironment` (pendulum tasks) or an
      :class:`~refcla.envs.environment.Environment` around the stock suite task.

    Raises:
      ValueError: unknown ``name`` (the message lists the valid names), a negative seed,
        or an option value out of range.
      TypeError: a seed or option of the wrong type, or an unknown option.
    """
    if not isinstance(name, str) or name not in TASKS:
        raise ValueError(f"unknown task name {name!r}; valid names: {', '.join(TASK_NAMES)}")
    _check_seed(seed)
    info = TASKS[name]
    if name in _PENDULUM_TASKS:
        _check_options(name, options, TASKS[name].options)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        task = _PENDULUM_TASKS[name](
            rng,
            terminal_reward=options.get("terminal_reward", True),
            observation=options.get("observation", "v4"),
        )
        max_steps = _check_int(options.get("max_steps", info.max_steps), "max_steps", 1)
        env_info = dataclasses.replace(info, obs_dim=task.obs_dim, max_steps=max_steps)
        return PendulumEnvironment(
            make_physics(name),
            task,
            task_info=env_info,
            max_steps=max_steps,
            flat_observation=options.get("flat_observation", False),
        )
    _check_options(name, options, TASKS[name].options)
    max_steps = _check_int(options.get("max_steps", info.max_steps), "max_steps", 1)
    if isinstance(seed, np.random.Generator):
        random = int(seed.integers(2**32))
    else:
        random = None if seed is None else int(seed)
    from dm_control.suite import cartpole

    stock = getattr(cartpole, _SUITE_TASKS[name])(random=random)
    return Environment(
        stock.physics,
        stock.task,
        task_info=dataclasses.replace(info, max_steps=max_steps),
        max_steps=max_steps,
        n_sub_steps=1,
        flat_observation=options.get("flat_observation", False),
        legacy_step=True,
    )
