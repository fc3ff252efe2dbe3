r"""Lifetimes of experiences in the replay buffer (Figs. 4–5 of the paper).

A *step* is one environment step, which is one write into the buffer. The experience
written at step :math:`t_b` (its *birth*) lives until the step :math:`t_o` at which a
new experience overwrites its slot; its lifetime is

.. math::  \ell = t_o - t_b .

With first-in-first-out replacement every lifetime equals the capacity :math:`N`. The
classification-and-swap scheme moves experiences between slots (Alg. 3), which
lengthens or shortens lifetimes; the per-slot metadata (birth step and swap count)
moves with the experience, so that the lifetime recorded at overwrite belongs to the
experience and not to the slot.

``LifetimeTracker`` keeps, per slot, the birth step of the experience it holds and the
number of swaps that experience took part in, and records one row per overwritten
experience: lifetime, birth, overwrite step and swap count.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from refcla.checks import check_int
from refcla.replay.state import state_array, state_int, state_value

__all__ = ["LifetimeTracker", "lifetime_swap", "lifetime_write"]

#: Format tag of ``LifetimeTracker.state_dict``.
STATE_FORMAT = "refcla.replay.lifetime/1"


@njit(cache=True)
def lifetime_swap(birth, swaps, a, b):
    """Exchange the metadata of slots ``a[k]`` and ``b[k]`` in order; count a swap for both.

    A pair with ``a[k] == b[k]`` is not a swap and changes nothing.
    """
    for k in range(a.shape[0]):
        i = a[k]
        j = b[k]
        if i == j:
            continue
        t = birth[i]
        birth[i] = birth[j]
        birth[j] = t
        s = swaps[i] + 1
        swaps[i] = swaps[j] + 1
        swaps[j] = s


@njit(cache=True)
def lifetime_write(birth, swaps, records, count, address, step):
    """Record the experience overwritten at ``address`` (if any) and stamp the new one.

    ``records`` is a (4, capacity) int64 table of (lifetime, birth, overwrite step, swap
    count) columns with ``count[0]`` rows used; the caller guarantees a free column.
    """
    old = birth[address]
    if old >= 0:
        n = count[0]
        records[0, n] = step - old
        records[1, n] = old
        records[2, n] = step
        records[3, n] = swaps[address]
        count[0] = n + 1
    birth[address] = step
    swaps[address] = 0


class LifetimeTracker:
    """Per-slot birth step and swap count, and one record per overwritten experience.

    Parameters
    ----------
    capacity:
        Number of slots ``N >= 1``.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = check_int(capacity, "capacity", 1)
        #: Birth step of the experience in each slot (-1: empty slot).
        self.birth = np.full(self.capacity, -1, dtype=np.int64)
        #: Number of swaps the experience in each slot took part in.
        self.swaps = np.zeros(self.capacity, dtype=np.int64)
        # Records: rows lifetime, birth, overwrite step, swap count; doubled when full.
        self._records = np.zeros((4, 64), dtype=np.int64)
        self._count = np.zeros(1, dtype=np.int64)

    def on_write(self, address: int, step: int) -> None:
        """Record the lifetime ``step - birth`` of the experience at ``address`` (if any),
        then stamp the new experience written there at ``step``."""
        if self._count[0] == self._records.shape[1]:
            grown = np.zeros((4, 2 * self._records.shape[1]), dtype=np.int64)
            grown[:, : self._records.shape[1]] = self._records
            self._records = grown
        lifetime_write(self.birth, self.swaps, self._records, self._count, address, step)

    def on_swap(self, a: np.ndarray, b: np.ndarray) -> None:
        """Exchange the metadata of the ordered address pairs ``(a[k], b[k])`` in order, and
        count one swap for each experience of every pair with ``a[k] != b[k]``.

        ``a`` and ``b`` are int64 arrays of equal length with valid addresses.
        """
        lifetime_swap(self.birth, self.swaps, a, b)

    @property
    def n_records(self) -> int:
        """Number of overwritten experiences recorded so far."""
        return int(self._count[0])

    def lifetimes(self) -> np.ndarray:
        """Lifetimes (steps from write to overwrite) of the overwritten experiences."""
        return self._records[0, : self.n_records].copy()

    def births(self) -> np.ndarray:
        """Birth steps of the overwritten experiences."""
        return self._records[1, : self.n_records].copy()

    def overwrite_steps(self) -> np.ndarray:
        """Steps at which the recorded experiences were overwritten."""
        return self._records[2, : self.n_records].copy()

    def swap_counts(self) -> np.ndarray:
        """Number of swaps each overwritten experience took part in."""
        return self._records[3, : self.n_records].copy()

    @property
    def nbytes(self) -> int:
        """Bytes allocated by the per-slot arrays and the record table."""
        return int(self.birth.nbytes + self.swaps.nbytes + self._records.nbytes + 8)

    def state_dict(self) -> dict[str, object]:
        """Plain JSON values and NumPy arrays (copies) for a checkpoint without pickle.

        ``format``, ``capacity``, the per-slot ``birth`` and ``swaps``, the whole record
        table ``records`` (its width included, so later growth is identical) and
        ``n_records``.
        """
        return {
            "format": STATE_FORMAT,
            "capacity": self.capacity,
            "birth": self.birth.copy(),
            "swaps": self.swaps.copy(),
            "records": self._records.copy(),
            "n_records": self.n_records,
        }

    def load_state_dict(self, state: dict[str, object], steps: int | None = None) -> None:
        """Restore a :meth:`state_dict`; everything is validated before anything changes.

        ``steps`` (the buffer's write count), when given, bounds the birth steps. Raises
        ``ValueError`` naming the first bad entry (see :meth:`check_state`).
        """
        birth, swaps, records, n = self.check_state(state, steps)
        self.birth[...] = birth
        self.swaps[...] = swaps
        self._records = records.copy()
        self._count[0] = n

    def check_state(
        self, state: dict[str, object], steps: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Validate a :meth:`state_dict` for this tracker; return birth, swaps, records, count."""
        if state_value(state, "format", "lifetime") != STATE_FORMAT:
            raise ValueError(f"lifetime state: format must be {STATE_FORMAT!r}")
        N = self.capacity
        if state_int(state, "capacity", "lifetime", 1) != N:
            raise ValueError(f"lifetime state: capacity must be {N}, got {state['capacity']!r}")
        birth = state_array(state, "birth", "lifetime", np.int64, (N,))
        swaps = state_array(state, "swaps", "lifetime", np.int64, (N,))
        records = state_array(state, "records", "lifetime", np.int64, (4, None))
        if records.shape[1] < 1:
            raise ValueError("lifetime state: records must have at least one column")
        n = state_int(state, "n_records", "lifetime", 0, records.shape[1])
        hi = steps if steps is not None else np.iinfo(np.int64).max
        if birth.size and (birth.min() < -1 or birth.max() >= hi):
            raise ValueError(f"lifetime state: birth must lie in [-1, {hi})")
        if swaps.size and swaps.min() < 0:
            raise ValueError("lifetime state: swaps must be >= 0")
        return birth, swaps, records, n
