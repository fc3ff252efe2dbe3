"""The part the two pendulum tasks share: reset noise as an input, specs, and the Task API.

A task turns physics into an MDP. For the pendulums that means the following, written
out in their own modules (``inverted_pendulum.py``, ``inverted_double_pendulum.py``):

* the **initial state**: the model's rest pose ``qpos0`` (all zeros) and zero velocity,
  plus reset noise. For positions, with half-width ``h``,

  .. math::  q_0 = q^{rest} + \\left(-h + 2h\\,u\\right), \\qquad u \\sim U[0, 1)^{n_q},

  and for velocities the same uniform map (single pendulum) or ``\\dot q_0 = \\sigma z``
  with ``z ~ N(0, 1)^{n_v}`` (double pendulum);
* the **observation**, an ``OrderedDict`` of float64 arrays whose concatenation in key
  order is Gym's observation vector;
* the **reward** and the **termination** predicate.

Randomness is an input. :meth:`PendulumTask.draw_reset_noise` is the only place that
consumes the task's ``numpy.random.Generator``; it returns the raw draws ``(u, v)``
(uniforms in [0, 1), then uniforms or standard normals), in the same order and with
the same generator calls as Gymnasium's ``reset_model``. :meth:`PendulumTask.state_from_draws`
maps draws to a state with the same arithmetic as NumPy's ``Generator.uniform``
(``low + (high - low) * u``), so a golden case can store the draws and another
implementation can rebuild the initial state without NumPy's PCG64.

Besides the ``dm_control.rl.control.Task`` methods (``initialize_episode``,
``before_step``, ``get_observation``, ``get_reward``, ``get_termination``), which let a
stock ``control.Environment`` drive the task, each task has a fused
``transition() -> (observation, reward, terminated)`` that computes all three from one
read of the ``mjData`` it was bound to (:meth:`PendulumTask.bind`).
``refcla.envs.environment.PendulumEnvironment`` calls that one, and a test checks that
both routes give the same numbers.
"""

from __future__ import annotations

import abc
import collections
from typing import Any, ClassVar

import mujoco
import numpy as np
from dm_control.rl import control
from dm_env import specs

__all__ = ["PendulumTask", "check_generator", "OBSERVATION_VERSIONS"]

#: Observation layouts: Gym v2-v4 (``"v4"``) and Gymnasium v5 (``"v5"``).
OBSERVATION_VERSIONS = ("v4", "v5")


def check_generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """Return ``rng`` if it is a ``numpy.random.Generator``, else raise ``TypeError``."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"{name} must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def _check_vector(value: Any, name: str, size: int) -> np.ndarray:
    """Convert ``value`` to a finite float64 vector of length ``size`` or raise."""
    array = np.asarray(value)
    if array.dtype.kind not in "fiu" or array.dtype == np.bool_:
        raise TypeError(f"{name} must be a real numeric array, got dtype {array.dtype}")
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    array = array.astype(np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {array}")
    return array


class PendulumTask(control.Task, abc.ABC):
    """Base class of the Gym-compatible pendulum tasks.

    Args:
      rng: the generator that draws the reset noise (any other type is a TypeError).
      terminal_reward: pay the alive bonus on the terminating step too (Gym v2-v4,
        the default) or not (Gymnasium v5).
      observation: ``"v4"`` (Gym v2-v4 layout, default) or ``"v5"`` (Gymnasium v5).
    """

    #: Task name as used by ``refcla.envs.load``.
    name: ClassVar[str]
    #: Physics steps per control step.
    frame_skip: ClassVar[int]
    #: Symmetric action bound (the motor's ``ctrlrange``).
    action_bound: ClassVar[float]
    #: Half-width of the uniform noise added to every ``qpos`` coordinate at reset.
    qpos_noise: ClassVar[float]
    #: Scale of the velocity noise at reset (half-width, or standard deviation).
    qvel_noise: ClassVar[float]
    #: ``"uniform"`` or ``"normal"``: the kind of ``qvel`` draws.
    qvel_draw: ClassVar[str]
    #: Number of generalized coordinates and velocities of the model.
    nq: ClassVar[int]
    nv: ClassVar[int]

    def __init__(
        self, rng: np.random.Generator, *, terminal_reward: bool = True, observation: str = "v4"
    ) -> None:
        check_generator(rng)
        if not isinstance(terminal_reward, bool):
            raise TypeError(f"terminal_reward must be a bool, got {type(terminal_reward).__name__}")
        if not isinstance(observation, str) or observation not in OBSERVATION_VERSIONS:
            raise ValueError(
                f"observation must be one of {OBSERVATION_VERSIONS}, got {observation!r}"
            )
        self._rng = rng
        self._terminal_reward = terminal_reward
        self._observation = observation
        self._bound_data: mujoco.MjData | None = None
        self._slices: tuple[tuple[str, slice], ...] | None = None

    # ------------------------------------------------------------------ options

    @property
    def rng(self) -> np.random.Generator:
        """The generator that draws the reset noise."""
        return self._rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self._rng = check_generator(rng)

    @property
    def observation(self) -> str:
        """``"v4"`` or ``"v5"``: whose observation layout the task emits."""
        return self._observation

    @property
    def terminal_reward(self) -> bool:
        """True: the terminating step pays the alive bonus (Gym v2-v4)."""
        return self._terminal_reward

    @property
    @abc.abstractmethod
    def obs_dim(self) -> int:
        """Length of the flat observation."""

    @property
    @abc.abstractmethod
    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        """``(key, length)`` of each observation entry, in order."""

    # ------------------------------------------------------------- reset noise

    def draw_reset_noise(self) -> tuple[np.ndarray, np.ndarray]:
        """Draw the raw reset noise from the task's generator.

        Returns ``(qpos_uniforms, qvel_draws)``: ``nq`` uniforms in [0, 1), then ``nv``
        uniforms in [0, 1) or ``nv`` standard normals (see ``qvel_draw``). The calls
        (``random`` then ``random`` or ``standard_normal``) consume the stream exactly
        as Gymnasium's ``uniform`` / ``standard_normal`` calls do.
        """
        qpos_uniforms = self._rng.random(self.nq)
        if self.qvel_draw == "uniform":
            qvel_draws = self._rng.random(self.nv)
        else:
            qvel_draws = self._rng.standard_normal(self.nv)
        return qpos_uniforms, qvel_draws

    def check_draws(self, qpos_draws: Any, qvel_draws: Any) -> tuple[np.ndarray, np.ndarray]:
        """Validate raw reset draws; return them as float64 arrays."""
        u = _check_vector(qpos_draws, "qpos_draws", self.nq)
        v = _check_vector(qvel_draws, "qvel_draws", self.nv)
        if not ((u >= 0.0).all() and (u < 1.0).all()):
            raise ValueError(f"qpos_draws must lie in [0, 1), got {u}")
        if self.qvel_draw == "uniform" and not ((v >= 0.0).all() and (v < 1.0).all()):
            raise ValueError(f"qvel_draws must lie in [0, 1), got {v}")
        return u, v

    def state_from_draws(
        self, qpos_draws: np.ndarray, qvel_draws: np.ndarray, qpos0: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Map validated raw draws to the initial ``(qpos, qvel)``.

        ``qpos = qpos0 + (low + (high - low) * u)`` with ``low, high = -/+ qpos_noise``,
        which is bit for bit NumPy's ``Generator.uniform(low, high)`` on the same ``u``;
        ``qvel`` is the same uniform map with ``qvel_noise``, or ``qvel_noise * z`` for
        normal draws (Gymnasium: ``standard_normal(nv) * 0.1``).
        """
        if qpos0 is None:
            qpos0 = np.zeros(self.nq)
        low, high = -self.qpos_noise, self.qpos_noise
        qpos = qpos0 + (low + (high - low) * qpos_draws)
        if self.qvel_draw == "uniform":
            low, high = -self.qvel_noise, self.qvel_noise
            qvel = np.zeros(self.nv) + (low + (high - low) * qvel_draws)
        else:
            qvel = np.zeros(self.nv) + qvel_draws * self.qvel_noise
        return qpos, qvel

    # ----------------------------------------------------- per-step quantities

    def bind(self, data: mujoco.MjData) -> None:
        """Cache views of ``data``'s arrays for :meth:`transition` (called by the env)."""
        self._bound_data = data
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._bind_extra(data)

    def _bind_extra(self, data: mujoco.MjData) -> None:
        """Cache task-specific views (override)."""

    @abc.abstractmethod
    def flat_observation(self) -> np.ndarray:
        """The observation vector (a fresh array) of the bound data."""

    @abc.abstractmethod
    def reward_terms(self) -> dict[str, float | bool]:
        """The reward and its terms, and ``terminated``, for the bound data."""

    @abc.abstractmethod
    def transition(self) -> tuple[np.ndarray, float, bool]:
        """``(flat observation, reward, terminated)`` of the bound data after a step."""

    def split_observation(self, flat: np.ndarray) -> collections.OrderedDict:
        """Split a flat observation into the ``OrderedDict`` of :attr:`observation_layout`.

        The entries are views into ``flat`` (which is fresh per step), so no copy is made.
        """
        slices = self._slices
        if slices is None:
            slices, start = [], 0
            for key, size in self.observation_layout:
                slices.append((key, slice(start, start + size)))
                start += size
            self._slices = slices = tuple(slices)
        return collections.OrderedDict([(key, flat[where]) for key, where in slices])

    # ------------------------------------------------ dm_control Task interface

    def _ensure_bound(self, physics) -> None:
        if self._bound_data is not physics.data.ptr:
            self.bind(physics.data.ptr)

    def initialize_episode(self, physics) -> None:
        """Set ``qpos, qvel`` to the rest pose plus freshly drawn reset noise."""
        qpos, qvel = self.state_from_draws(
            *self.draw_reset_noise(), qpos0=physics.model.qpos0.copy()
        )
        physics.data.qpos[:] = qpos
        physics.data.qvel[:] = qvel

    def before_step(self, action, physics) -> None:
        """Write the action into ``ctrl`` (MuJoCo clamps it to ``ctrlrange``)."""
        physics.set_control(action)

    def get_observation(self, physics) -> collections.OrderedDict:
        """The observation ``OrderedDict`` of the current physics state."""
        self._ensure_bound(physics)
        return self.split_observation(self.flat_observation())

    def get_reward(self, physics) -> float:
        """The reward of the step that led to the current physics state."""
        self._ensure_bound(physics)
        return self.reward_terms()["reward"]

    def get_termination(self, physics) -> float | None:
        """0.0 (final discount) when the state is terminal, else None."""
        self._ensure_bound(physics)
        return 0.0 if self.reward_terms()["terminated"] else None

    def action_spec(self, physics=None) -> specs.BoundedArray:
        """One float64 force command in ``[-action_bound, action_bound]``."""
        return specs.BoundedArray(
            shape=(1,),
            dtype=np.float64,
            minimum=-self.action_bound,
            maximum=self.action_bound,
            name="force",
        )

    def observation_spec(self, physics=None) -> collections.OrderedDict:
        """Shapes and dtypes of the observation entries."""
        return collections.OrderedDict(
            (key, specs.Array(shape=(size,), dtype=np.float64, name=key))
            for key, size in self.observation_layout
        )
