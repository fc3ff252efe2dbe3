"""Inverted pendulum: Gym's ``InvertedPendulum`` (v2-v5) as a dm_control task.

State ``q = [x, theta]`` (cart position, pole angle from upright), ``qdot = [x', theta']``;
one control step is 2 RK4 steps of 0.02 s (0.04 s). The paper's setup (Sec. III-A):

* **observation** (4 values): ``[x, theta, x', theta']``, as
  ``OrderedDict(position=[x, theta], velocity=[x', theta'])``;
* **action**: a force command ``a`` in [-3, 3]; the cart feels ``100 a`` newtons;
* **reward**: ``r_t = 1`` for every step. On the terminating step Gym v2-v4 still pay 1
  (``terminal_reward=True``, the default); Gymnasium v5 pays ``int(not terminated) = 0``
  (``terminal_reward=False``);
* **termination**: ``|theta| > 0.2`` rad, or a non-finite observation;
* **reset**: ``q_0 ~ U(-0.01, 0.01)^2`` and ``qdot_0 ~ U(-0.01, 0.01)^2`` (positions drawn
  first);
* 1000 steps per episode; solved at a 100-episode average return of 950.
"""

from __future__ import annotations

import math

import numpy as np

from refcla.envs.models import INVERTED_PENDULUM_FRAME_SKIP
from refcla.envs.task import PendulumTask

__all__ = ["InvertedPendulum", "ANGLE_LIMIT", "terminated"]

#: The pole has fallen when ``|theta|`` exceeds this angle (radians).
ANGLE_LIMIT = 0.2


def terminated(observation: np.ndarray) -> bool:
    """Gym's predicate: ``not all(isfinite(obs)) or |theta| > 0.2`` with ``theta = obs[1]``."""
    return bool(not np.isfinite(observation).all() or abs(observation[1]) > ANGLE_LIMIT)


class InvertedPendulum(PendulumTask):
    """Balance one pole on a cart (Gym ``InvertedPendulum``).

    Args:
      rng: generator of the reset noise.
      terminal_reward: pay 1 on the terminating step (Gym v2-v4, default) or 0 (v5).
      observation: ``"v4"`` or ``"v5"``; both give the same 4 values for this task.
    """

    name = "inverted_pendulum"
    frame_skip = INVERTED_PENDULUM_FRAME_SKIP
    action_bound = 3.0
    qpos_noise = 0.01
    qvel_noise = 0.01
    qvel_draw = "uniform"
    nq = 2
    nv = 2

    @property
    def obs_dim(self) -> int:
        """4: ``[x, theta, x', theta']``."""
        return 4

    @property
    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        """``position`` (x, theta) then ``velocity`` (x', theta')."""
        return (("position", 2), ("velocity", 2))

    def flat_observation(self) -> np.ndarray:
        """``concatenate([qpos, qvel])``."""
        return np.concatenate((self._qpos, self._qvel))

    def _reward(self, is_terminal: bool) -> float:
        return 0.0 if (is_terminal and not self._terminal_reward) else 1.0

    def reward_terms(self) -> dict[str, float | bool]:
        """``reward`` (= ``alive``), ``alive`` and ``terminated`` of the bound state."""
        is_terminal = terminated(self.flat_observation())
        reward = self._reward(is_terminal)
        return {"reward": reward, "alive": reward, "terminated": is_terminal}

    def transition(self) -> tuple[np.ndarray, float, bool]:
        """Observation, reward and termination after a step, from one read of mjData."""
        obs = np.concatenate((self._qpos, self._qvel))
        x, theta, xdot, thetadot = obs.tolist()
        # abs(nan) > 0.2 is False, so finiteness is tested separately, as in Gym.
        finite = (
            math.isfinite(x)
            and math.isfinite(theta)
            and math.isfinite(xdot)
            and math.isfinite(thetadot)
        )
        is_terminal = (not finite) or abs(theta) > ANGLE_LIMIT
        return obs, self._reward(is_terminal), is_terminal
