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

__all__ = ["LifetimeTracker", "lifetime_swap"]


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


class _Column:
    """A growable int64 column (amortised O(1) append)."""

    def __init__(self) -> None:
        self.data = np.empty(64, dtype=np.int64)
        self.n = 0

    def append(self, value: int) -> None:
        if self.n == self.data.shape[0]:
            self.data = np.concatenate([self.data, np.empty_like(self.data)])
        self.data[self.n] = value
        self.n += 1

    def view(self) -> np.ndarray:
        out = self.data[: self.n].copy()
        return out


class LifetimeTracker:
    """Per-slot birth step and swap count, and one record per overwritten experience.

    Parameters
    ----------
    capacity:
        Number of slots ``N >= 1``.
    """

    def __init__(self, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int | np.integer):
            raise TypeError(f"capacity must be an int >= 1, got {type(capacity).__name__}")
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        #: Birth step of the experience in each slot (-1: empty slot).
        self.birth = np.full(self.capacity, -1, dtype=np.int64)
        #: Number of swaps the experience in each slot took part in.
        self.swaps = np.zeros(self.capacity, dtype=np.int64)
        self._lifetimes = _Column()
        self._births = _Column()
        self._overwrites = _Column()
        self._swap_counts = _Column()

    def on_write(self, address: int, step: int) -> None:
        """Record the lifetime ``step - birth`` of the experience at ``address`` (if any),
        then stamp the new experience written there at ``step``."""
        old = int(self.birth[address])
        if old >= 0:
            self._lifetimes.append(step - old)
            self._births.append(old)
            self._overwrites.append(step)
            self._swap_counts.append(int(self.swaps[address]))
        self.birth[address] = step
        self.swaps[address] = 0

    def on_swap(self, a: np.ndarray, b: np.ndarray) -> None:
        """Exchange the metadata of the ordered address pairs ``(a[k], b[k])`` in order, and
        count one swap for each experience of every pair with ``a[k] != b[k]``.

        ``a`` and ``b`` are int64 arrays of equal length with valid addresses.
        """
        lifetime_swap(self.birth, self.swaps, a, b)

    @property
    def n_records(self) -> int:
        """Number of overwritten experiences recorded so far."""
        return self._lifetimes.n

    def lifetimes(self) -> np.ndarray:
        """Lifetimes (steps from write to overwrite) of the overwritten experiences."""
        return self._lifetimes.view()

    def births(self) -> np.ndarray:
        """Birth steps of the overwritten experiences."""
        return self._births.view()

    def overwrite_steps(self) -> np.ndarray:
        """Steps at which the recorded experiences were overwritten."""
        return self._overwrites.view()

    def swap_counts(self) -> np.ndarray:
        """Number of swaps each overwritten experience took part in."""
        return self._swap_counts.view()

    @property
    def nbytes(self) -> int:
        """Bytes allocated by the per-slot arrays and the record columns."""
        cols = (self._lifetimes, self._births, self._overwrites, self._swap_counts)
        return int(self.birth.nbytes + self.swaps.nbytes + sum(c.data.nbytes for c in cols))
