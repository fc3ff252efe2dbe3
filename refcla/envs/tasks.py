"""The table of task facts: one place for every number a task brings, no MuJoCo import.

Training, memory accounting, the sweep runner, the command line and the validation
scripts read a task's shape, action bound, default buffer size and targets from
:data:`TASKS` here, so each fact is written once (``refcla.envs.registry`` builds the
environments from the same table). Importing this module loads neither MuJoCo nor
dm_control nor NumPy.

=============================  =======  =======  =====  =====  =====  ==========  ======
name                           obs_dim  act_dim  bound  N      solved eval target  steps
=============================  =======  =======  =====  =====  =====  ==========  ======
``inverted_pendulum``          4        1        3      1000   950    1000        1000
``inverted_double_pendulum``   11       1        1      669    9100   9100        1000
``cartpole:balance``           5        1        1      10000  --     --          1000
``cartpole:balance_sparse``    5        1        1      10000  --     --          1000
``cartpole:two_poles``         8        1        1      10000  --     --          1000
=============================  =======  =======  =====  =====  =====  ==========  ======

Sources: Gym's MuJoCo ``InvertedPendulum`` and ``InvertedDoublePendulum`` (v2–v4: sizes,
bounds, frame skip, time step, the 1000-step limit; the paper's Sec. III-A: the solved
thresholds 950 and 9100) and dm_control's suite ``cartpole`` (unchanged). The default
N = 669 for IDP is the paper's (Fig. 5, the 134 KB figure); N = 1000 for IP is the size of
its Figs. 1–2 (decision T10).
"""

from __future__ import annotations

import dataclasses
import types

__all__ = ["TaskInfo", "TASKS", "TASK_NAMES", "PAPER_TASKS", "task_info"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class TaskInfo:
    """Static facts of one task."""

    name: str
    """The name :func:`refcla.envs.load` accepts."""
    obs_dim: int
    """Length of the flat observation."""
    act_dim: int
    """Length of the action vector."""
    action_bound: float
    """Actions lie in ``[-action_bound, action_bound]`` (MuJoCo clamps beyond)."""
    solved_threshold: float | None
    """100-episode average training return that counts as solved (None: no published value)."""
    max_steps: int
    """Steps per episode (time limit)."""
    frame_skip: int
    """Physics steps per control step."""
    timestep: float
    """Physics time step in seconds."""
    source: str
    """Where the task comes from."""
    default_capacity: int = 10_000
    """Buffer size N a run uses when none is given."""
    eval_target: float | None = None
    """Deterministic evaluation return that counts as reaching the task (IP: the maximum
    1000; IDP: the solved threshold 9100)."""
    short: str = ""
    """Short name in run folder names (``ip``, ``idp``); empty: the full name."""
    title: str = ""
    """Title on plots."""
    options: tuple[str, ...] = ("flat_observation", "max_steps")
    """The keyword options :func:`refcla.envs.load` accepts for this task."""

    @property
    def control_timestep(self) -> float:
        """Seconds per control step, ``frame_skip * timestep``."""
        return self.frame_skip * self.timestep


_GYM = "Gym/Gymnasium MuJoCo {} (v2-v5), rewritten for dm_control"
#: Options of the rewritten Gym pendulums (``terminal_reward``: Gym v2–v4 pay the alive
#: bonus on the terminating step; ``observation``: the observation layout).
_GYM_OPTIONS = ("terminal_reward", "observation", "flat_observation", "max_steps")
_SUITE = "dm_control suite cartpole.{} (unchanged)"


def _suite(variant: str, obs_dim: int) -> TaskInfo:
    return TaskInfo(
        name=f"cartpole:{variant}",
        obs_dim=obs_dim,
        act_dim=1,
        action_bound=1.0,
        solved_threshold=None,
        max_steps=1000,
        frame_skip=1,
        timestep=0.01,
        source=_SUITE.format(variant),
        title=f"Cartpole {variant.replace('_', ' ')}",
    )


TASKS: types.MappingProxyType[str, TaskInfo] = types.MappingProxyType(
    {
        "inverted_pendulum": TaskInfo(
            name="inverted_pendulum",
            obs_dim=4,
            act_dim=1,
            action_bound=3.0,
            solved_threshold=950.0,
            max_steps=1000,
            frame_skip=2,
            timestep=0.02,
            source=_GYM.format("InvertedPendulum"),
            default_capacity=1_000,
            eval_target=1000.0,
            short="ip",
            title="Inverted Pendulum",
            options=_GYM_OPTIONS,
        ),
        "inverted_double_pendulum": TaskInfo(
            name="inverted_double_pendulum",
            obs_dim=11,
            act_dim=1,
            action_bound=1.0,
            solved_threshold=9100.0,
            max_steps=1000,
            frame_skip=5,
            timestep=0.01,
            source=_GYM.format("InvertedDoublePendulum"),
            default_capacity=669,
            eval_target=9100.0,
            short="idp",
            title="Inverted Double Pendulum",
            options=_GYM_OPTIONS,
        ),
        "cartpole:balance": _suite("balance", 5),
        "cartpole:balance_sparse": _suite("balance_sparse", 5),
        "cartpole:two_poles": _suite("two_poles", 8),
    }
)

#: All task names, in the order of the table above.
TASK_NAMES: tuple[str, ...] = tuple(TASKS)

#: The paper's two tasks (Sec. III-A), the ones with a solved threshold.
PAPER_TASKS: tuple[str, ...] = tuple(n for n, t in TASKS.items() if t.solved_threshold)


def task_info(name: object) -> TaskInfo:
    """``TASKS[name]``, or a ``ValueError`` listing the valid names."""
    if not isinstance(name, str) or name not in TASKS:
        raise ValueError(f"task must be one of {list(TASK_NAMES)}, got {name!r}")
    return TASKS[name]
