"""What the training loop may ask of a replay buffer: ``ReplayBuffer`` and ``SegmentedReplay``.

Every scheme's buffer (``make_replay``) is a ``ReplayBuffer``; the ``per+cla`` one is
also a ``SegmentedReplay`` (it segments every N writes and records the Fig. 4 boundary).
A caller decides once, when it builds the buffer, with
``isinstance(buffer, SegmentedReplay)``, instead of probing attributes on every step.
The two are ``typing.Protocol``\\ s: restated signatures, no code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from refcla.replay.lifetime import LifetimeTracker
from refcla.replay.per import Batch

__all__ = ["ReplayBuffer", "SegmentedReplay"]


@runtime_checkable
class ReplayBuffer(Protocol):
    """The buffer D of Alg. 1: write, sample with IS weights, update priorities, checkpoint."""

    @property
    def capacity(self) -> int: ...

    @property
    def size(self) -> int: ...

    @property
    def steps(self) -> int: ...

    @property
    def write_pointer(self) -> int: ...

    lifetime: LifetimeTracker | None

    def add(self, obs: Any, act: Any, rew: Any, next_obs: Any, done: Any) -> int: ...

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float) -> Batch: ...

    def update_priorities(self, indices: Any, td_errors: Any) -> None: ...

    def update_priorities_no_swap(self, indices: Any, td_errors: Any) -> None: ...

    def state_dict(self) -> dict[str, object]: ...

    def load_state_dict(self, state: dict[str, object]) -> None: ...


@runtime_checkable
class SegmentedReplay(ReplayBuffer, Protocol):
    """A ``ReplayBuffer`` with CLA: Alg. 2 when due, Alg. 3 in ``update_priorities``."""

    @property
    def segmentation_due(self) -> bool: ...

    @property
    def segmented(self) -> bool: ...

    def segment(self, td_fn: Callable[..., Any]) -> None: ...

    def boundary_records(self) -> dict[str, np.ndarray]: ...
