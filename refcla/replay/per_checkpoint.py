"""Checkpoints of ``PrioritizedReplay``: ``state_dict`` and ``load_state_dict``.

A mixin of ``PrioritizedReplay`` (the attributes it reads are the buffer's own): the
state is plain JSON values and NumPy arrays, and loading validates everything before
anything changes (``refcla.replay.state``).
"""

from __future__ import annotations

import math

import numpy as np

from refcla.replay.state import check_config, non_default, state_array, state_int, state_value
from refcla.replay.sumtree import SumTree

__all__ = ["STATE_FORMAT", "PerCheckpoint"]

#: Format tag of ``PrioritizedReplay.state_dict``.
STATE_FORMAT = "refcla.replay.per/1"


class PerCheckpoint:
    """``state_dict`` / ``load_state_dict`` of a ``PrioritizedReplay``."""

    def _config(self) -> dict[str, object]:
        return {
            "capacity": self._capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "alpha": self.alpha,
            "epsilon": self.epsilon,
            "dtype": self.dtype.name,
            "weight_norm": self.weight_norm,
            "replacement": self.replacement,
            "track_lifetimes": self.lifetime is not None,
            **non_default(self.config, ("max_priority", "p1")),
        }

    def state_dict(self) -> dict[str, object]:
        """Everything needed to continue bit for bit, as plain JSON values and NumPy arrays.

        ``format``, ``class``, ``config`` (the constructor's arguments), the counters
        ``write_pointer``, ``size`` and ``steps``, copies of the storage arrays (``obs``,
        ``act``, ``rew``, ``next_obs``, ``done``), the priorities ``p``, both trees
        (``sums``, ``mins``), ``max_p``, and ``lifetime`` (``LifetimeTracker.state_dict``
        or ``None``). No pickle is needed to store it (``numpy.savez`` and JSON).
        """
        return self._per_state_dict()

    def _per_state_dict(self) -> dict[str, object]:
        return {
            "format": STATE_FORMAT,
            "class": "PrioritizedReplay",
            "config": self._config(),
            "write_pointer": self._wp,
            "size": self._size,
            "steps": self._steps,
            "obs": self._obs.copy(),
            "act": self._act.copy(),
            "rew": self._rew.copy(),
            "next_obs": self._next_obs.copy(),
            "done": self._done.copy(),
            "p": self._p.copy(),
            "sums": self.tree.sums.copy(),
            "mins": self.tree.mins.copy(),
            "max_p": self._max_p.copy(),
            "lifetime": None if self.lifetime is None else self.lifetime.state_dict(),
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore a :meth:`state_dict` of a buffer built with the same arguments.

        Everything is validated before anything changes (shapes, dtypes, the counters'
        invariants, finite priorities, trees that are the function of their leaves), so
        a foreign or crafted state can never drive a kernel out of bounds. Raises
        ``ValueError`` naming the first bad entry.
        """
        self._load_per_state(state)

    def _load_per_state(self, state: dict[str, object]) -> None:
        where = "replay"
        if state_value(state, "format", where) != STATE_FORMAT:
            raise ValueError(f"replay state: format must be {STATE_FORMAT!r}")
        if state_value(state, "class", where) != "PrioritizedReplay":
            raise ValueError(
                f"replay state: class must be 'PrioritizedReplay', not {state['class']!r}"
            )
        check_config(state, where, self._config())
        N = self._capacity
        steps = state_int(state, "steps", where, 0)
        size = state_int(state, "size", where, 0, N)
        wp = state_int(state, "write_pointer", where, 0, N - 1)
        if size != min(steps, N):
            raise ValueError(f"replay state: size {size} must equal min(steps, capacity)")
        expected_wp = size % N if self._smallest else steps % N
        if wp != expected_wp:
            raise ValueError(f"replay state: write_pointer {wp} must be {expected_wp}")
        arrays = self._state_arrays(state, size)
        life = state_value(state, "lifetime", where)
        if (life is None) != (self.lifetime is None):
            raise ValueError("replay state: lifetime must be present exactly when tracked")
        if self.lifetime is not None:
            self.lifetime.check_state(life, steps=steps)
        # Everything checked: write in place (the kernels hold these array objects).
        targets = dict(zip(("obs", "act", "rew", "next_obs", "done"), self._store, strict=True))
        targets.update(p=self._p, sums=self.tree.sums, mins=self.tree.mins, max_p=self._max_p)
        for name, arr in arrays.items():
            targets[name][...] = arr
        self._size, self._wp, self._steps = size, wp, steps
        if self.lifetime is not None:
            self.lifetime.load_state_dict(life, steps=steps)

    def _state_arrays(self, state: dict[str, object], size: int) -> dict[str, np.ndarray]:
        """The arrays of a PER state, each checked against this buffer's invariants."""
        where, N, dt, tree = "replay", self._capacity, self.dtype, self.tree
        arrays = {
            "obs": state_array(state, "obs", where, dt, (N, self.obs_dim)),
            "act": state_array(state, "act", where, dt, (N, self.act_dim)),
            "rew": state_array(state, "rew", where, dt, (N,)),
            "next_obs": state_array(state, "next_obs", where, dt, (N, self.obs_dim)),
            "done": state_array(state, "done", where, np.bool_, (N,)),
            "p": state_array(state, "p", where, np.float64, (N,)),
            "sums": state_array(state, "sums", where, np.float64, tree.sums.shape),
            "mins": state_array(state, "mins", where, np.float64, tree.mins.shape),
            "max_p": state_array(state, "max_p", where, np.float64, (1,)),
        }
        p, sums, mins = arrays["p"], arrays["sums"], arrays["mins"]
        if not (np.all(np.isfinite(p[:size])) and np.all(p[:size] > 0.0)):
            raise ValueError("replay state: p must be finite and > 0 on the filled slots")
        leaves = sums[tree.size :]
        if not (np.all(np.isfinite(leaves)) and np.all(leaves >= 0.0)):
            raise ValueError("replay state: sums leaves must be finite and >= 0")
        if np.any(leaves[size:] != 0.0) or (size and not np.all(leaves[:size] > 0.0)):
            raise ValueError("replay state: sums leaves must be > 0 exactly on the filled slots")
        probe = SumTree(N, min_tree=tree.has_min_tree)
        probe.sums[...] = sums
        probe.mins[...] = mins
        probe.rebuild()
        if not (np.array_equal(probe.sums, sums) and np.array_equal(probe.mins, mins)):
            raise ValueError("replay state: sums/mins are not the trees of their leaves")
        if mins.size:
            filled = np.arange(tree.size) < size
            if not np.array_equal(mins[tree.size :], np.where(filled, leaves, np.inf)):
                raise ValueError("replay state: mins leaves must equal the filled sums leaves")
        max_p = float(arrays["max_p"][0])
        # The historical maximum starts at p_1 and never decreases; the current one (set
        # before each write) only bounds what is stored.
        low = 0.0 if self._current_max else self._p1
        if not (math.isfinite(max_p) and max_p >= low and (size == 0 or max_p >= p[:size].max())):
            raise ValueError(f"replay state: max_p must be finite, >= {low:g} and >= every p")
        for name in ("obs", "act", "rew", "next_obs"):
            if not np.all(np.isfinite(arrays[name])):
                raise ValueError(f"replay state: {name} must be finite")
        return arrays
