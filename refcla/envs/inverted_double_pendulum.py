"""Inverted double pendulum: Gym's ``InvertedDoublePendulum`` (v2-v5) as a dm_control task.

State ``q = [x, q1, q2]`` (cart position, lower pole angle from upright, upper pole
angle relative to the lower one), ``qdot = [x', v1, v2]``; one control step is 5 RK4
steps of 0.01 s (0.05 s). The paper's setup (Sec. III-A):

* **observation** (11 values, Gym v2-v4)::

      [x, sin q1, sin q2, cos q1, cos q2, clip(qdot, -10, 10), clip(qfrc_constraint, -10, 10)]

  as ``OrderedDict(position=[x, sin q1, sin q2, cos q1, cos q2], velocity=(3),
  constraint_force=(3))``. Gymnasium v5 keeps only the slider's constraint force
  (9 values; option ``observation="v5"``). The two hinges carry no constraint, so the
  two entries v5 dropped are always 0;
* **action**: a force command ``a`` in [-1, 1]; the cart feels ``500 a`` newtons;
* **reward**, with ``(x_tip, y_tip)`` the tip site's horizontal and vertical position,

  .. math::  r = b - (0.01\\,x_{tip}^2 + (y_{tip} - 2)^2) - (10^{-3} v_1^2 + 5\\cdot10^{-3} v_2^2)

  with alive bonus ``b = 10``; on the terminating step Gym v2-v4 still pay ``b = 10``
  (``terminal_reward=True``, default), Gymnasium v5 pays ``b = 0`` (``terminal_reward=False``).
  ``v1, v2`` are the raw (unclipped) hinge velocities;
* **termination**: ``y_tip <= 1`` (the tip is 1.2 high when both poles stand upright);
* **reset**: ``q_0 ~ U(-0.1, 0.1)^3`` then ``qdot_0 = 0.1 z`` with ``z ~ N(0, 1)^3``;
* 1000 steps per episode; solved at a 100-episode average return of 9100.

Post-step quantities are read exactly where Gym reads them: ``site_xpos`` (the tip) and
``qfrc_constraint`` as ``mj_step`` leaves them, that is from MuJoCo's last internal
evaluation inside the final RK4 step, not recomputed at the final ``qpos`` (the two
differ by about 1e-5 in ``y_tip``). Recomputing them would be tidier, but it would no
longer be Gym's reward and termination, and the dynamics would not change.
"""

from __future__ import annotations

import mujoco
import numpy as np

from refcla.envs.models import INVERTED_DOUBLE_PENDULUM_FRAME_SKIP
from refcla.envs.task import PendulumTask

__all__ = [
    "InvertedDoublePendulum",
    "ALIVE_BONUS",
    "TIP_HEIGHT_LIMIT",
    "distance_penalty",
    "velocity_penalty",
    "terminated",
]

#: Alive bonus ``b`` paid per step.
ALIVE_BONUS = 10.0
#: The episode ends when the tip height ``y_tip`` is at or below this value.
TIP_HEIGHT_LIMIT = 1.0
#: Observation entries are clipped to ``[-CLIP, CLIP]``.
CLIP = 10.0


def distance_penalty(x_tip: float, y_tip: float) -> float:
    """``0.01 x_tip^2 + (y_tip - 2)^2``: distance of the tip from (0, 2), x weighted less."""
    return 0.01 * x_tip**2 + (y_tip - 2) ** 2


def velocity_penalty(v1: float, v2: float) -> float:
    """``1e-3 v1^2 + 5e-3 v2^2`` on the two hinge velocities."""
    return 1e-3 * v1**2 + 5e-3 * v2**2


def terminated(y_tip: float) -> bool:
    """``y_tip <= 1``: the poles have fallen too far."""
    return bool(y_tip <= TIP_HEIGHT_LIMIT)


class InvertedDoublePendulum(PendulumTask):
    """Balance two chained poles on a cart (Gym ``InvertedDoublePendulum``).

    Args:
      rng: generator of the reset noise.
      terminal_reward: pay the alive bonus on the terminating step (Gym v2-v4, default)
        or not (v5).
      observation: ``"v4"`` (11 values, Gym v2-v4, default, the paper's) or ``"v5"``
        (9 values: only the slider's constraint force).
    """

    name = "inverted_double_pendulum"
    frame_skip = INVERTED_DOUBLE_PENDULUM_FRAME_SKIP
    action_bound = 1.0
    qpos_noise = 0.1
    qvel_noise = 0.1
    qvel_draw = "normal"
    nq = 3
    nv = 3

    def __init__(
        self, rng: np.random.Generator, *, terminal_reward: bool = True, observation: str = "v4"
    ) -> None:
        super().__init__(rng, terminal_reward=terminal_reward, observation=observation)
        self._n_constraint = 3 if observation == "v4" else 1

    @property
    def obs_dim(self) -> int:
        """11 (v4) or 9 (v5)."""
        return 8 + self._n_constraint

    @property
    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        """``position`` (5), ``velocity`` (3), ``constraint_force`` (3, or 1 for v5)."""
        return (("position", 5), ("velocity", 3), ("constraint_force", self._n_constraint))

    def _bind_extra(self, data: mujoco.MjData) -> None:
        self._tip = data.site_xpos[0]
        self._constraint = data.qfrc_constraint[: self._n_constraint]

    def flat_observation(self) -> np.ndarray:
        """``[x, sin q1, sin q2, cos q1, cos q2, clip(qvel), clip(qfrc_constraint)]``."""
        qpos = self._qpos
        angles = qpos[1:]
        obs = np.concatenate(
            (qpos[:1], np.sin(angles), np.cos(angles), self._qvel, self._constraint)
        )
        tail = obs[5:]
        # clip(v, -10, 10) as max then min: same values as np.clip, a third of its cost.
        np.maximum(tail, -CLIP, out=tail)
        np.minimum(tail, CLIP, out=tail)
        return obs

    def _alive(self, is_terminal: bool) -> float:
        return 0.0 if (is_terminal and not self._terminal_reward) else ALIVE_BONUS

    def reward_terms(self) -> dict[str, float | bool]:
        """``reward = alive - distance_penalty - velocity_penalty``, the terms, ``terminated``."""
        x_tip, _, y_tip = self._tip.tolist()
        _, v1, v2 = self._qvel.tolist()
        is_terminal = terminated(y_tip)
        alive = self._alive(is_terminal)
        dist = distance_penalty(x_tip, y_tip)
        vel = velocity_penalty(v1, v2)
        return {
            "reward": alive - dist - vel,
            "alive": alive,
            "distance_penalty": dist,
            "velocity_penalty": vel,
            "x_tip": x_tip,
            "y_tip": y_tip,
            "terminated": is_terminal,
        }

    def transition(self) -> tuple[np.ndarray, float, bool]:
        """Observation, reward and termination after a step, from one read of mjData."""
        obs = self.flat_observation()
        x_tip, _, y_tip = self._tip.tolist()
        _, v1, v2 = self._qvel.tolist()
        is_terminal = terminated(y_tip)
        # Same operations, in the same order, as reward_terms (and Gym).
        reward = (
            self._alive(is_terminal)
            - (0.01 * x_tip**2 + (y_tip - 2) ** 2)
            - (1e-3 * v1**2 + 5e-3 * v2**2)
        )
        return obs, reward, is_terminal
