"""Checkpoints of ``ClassifiedReplay``: ``state_dict`` and ``load_state_dict``.

A mixin of ``ClassifiedReplay`` (the attributes it reads are the buffer's own). The
state nests the PER part's state (``PerCheckpoint``) and keeps the checkpoint format's
0.1 keys (``lb`` is ``lower_bounds``, ``list_addr`` is ``lists``); loading validates
everything, the lists and pointers that Alg. 3 follows included, before anything
changes.
"""

from __future__ import annotations

import numpy as np

from refcla.replay.cla_kernels import N_ROWS, N_TALLIES
from refcla.replay.state import check_config, non_default, state_array, state_int, state_value

__all__ = ["STATE_FORMAT", "ClaCheckpoint", "REC_FIELDS"]

#: Format tag of ``ClassifiedReplay.state_dict``.
STATE_FORMAT = "refcla.replay.cla/1"

#: Rows of the Fig. 4 record table (``boundary_records``), one column per mini-batch.
REC_FIELDS = ("step", "address", "cause", "segment")


class ClaCheckpoint:
    """``state_dict`` / ``load_state_dict`` of a ``ClassifiedReplay``."""

    def _cla_config(self) -> dict[str, object]:
        return {
            "n_segments": self._S,
            "C": self._C,
            "phi": self._phi,
            "frozen_fraction": self._f,
            **non_default(self.config, ("frozen_rounding",)),
        }

    def state_dict(self) -> dict[str, object]:
        """Everything needed to continue bit for bit, as plain JSON values and NumPy arrays.

        ``format``, ``class``, ``config`` (S, C, φ, f, and ``frozen_rounding`` when it is
        not ``half_up``), ``per`` (the
        ``PrioritizedReplay.state_dict`` of the PER part), the segmentation of Alg. 2
        (``segmented``, ``due``, ``lb``, ``lengths``, ``starts``, ``list_addr``,
        ``segment_of``, ``s_ptr``), the last mini-batch's results (``out``, ``last_k``,
        ``last_swaps``), the Table I and Alg. 3 counters and the Fig. 4 records
        (``rec``, ``n_rec``). The keys are the checkpoint format's (``lb`` is
        ``lower_bounds``, ``list_addr`` is ``lists``) and keep their 0.1 names.
        """
        return {
            "format": STATE_FORMAT,
            "class": "ClassifiedReplay",
            "config": self._cla_config(),
            "per": self._per_state_dict(),
            "segmented": self._segmented,
            "due": self._due,
            "lb": self._lower_bounds.copy(),
            "lengths": self._lengths.copy(),
            "starts": self._starts.copy(),
            "list_addr": self._lists.copy(),
            "segment_of": self._segment_of.copy(),
            "s_ptr": self._s_ptr.copy(),
            "out": self._out.copy(),
            "last_k": self._last_k,
            "last_swaps": self._last_swaps,
            "counters": dict(self._counters),
            "n_classified": self._n_classified,
            "n_swaps": self._n_swaps,
            "tally": self._tally.copy(),
            "rec": self._rec.copy(),
            "n_rec": self._n_rec,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore a :meth:`state_dict` of a buffer built with the same arguments.

        Everything is validated first (the PER part's state, and lists, lower bounds
        and pointers that Alg. 3 can follow without leaving the arrays), so a foreign
        or crafted state changes nothing and never reaches a kernel. Raises
        ``ValueError`` naming the first bad entry.
        """
        where = "cla"
        if state_value(state, "format", where) != STATE_FORMAT:
            raise ValueError(f"cla state: format must be {STATE_FORMAT!r}")
        if state_value(state, "class", where) != "ClassifiedReplay":
            raise ValueError(f"cla state: class must be 'ClassifiedReplay', got {state['class']!r}")
        check_config(state, where, self._cla_config())
        flags = {}
        for name in ("segmented", "due"):
            v = state_value(state, name, where)
            if not isinstance(v, bool):
                raise ValueError(f"cla state {name!r} must be a bool, got {v!r}")
            flags[name] = v
        arrays = _segmentation_arrays(state, self._capacity, self._S)
        out = state_array(state, "out", where, np.int64, (N_ROWS, None))
        tally = state_array(state, "tally", where, np.int64, (N_TALLIES,))
        rec = state_array(state, "rec", where, np.int64, (len(REC_FIELDS), None))
        if out.shape[1] < 1 or np.any(tally < 0) or rec.shape[1] < 1:
            raise ValueError("cla state 'out'/'rec' need a column and 'tally' must be >= 0")
        last_k = state_int(state, "last_k", where, 0, out.shape[1])
        last_swaps = state_int(state, "last_swaps", where, 0, last_k)
        n_rec = state_int(state, "n_rec", where, 0, rec.shape[1])
        n_classified = state_int(state, "n_classified", where, 0)
        n_swaps = state_int(state, "n_swaps", where, 0)
        counters = state_value(state, "counters", where)
        if not isinstance(counters, dict) or set(counters) != set(self._counters):
            raise ValueError(f"cla state 'counters' must hold {sorted(self._counters)}")
        counts = {k: state_int(counters, k, "cla counters", 0) for k in self._counters}
        # The PER part validates its own state and raises before changing anything.
        self._load_per_state(state_value(state, "per", where))
        self._segmented, self._due = flags["segmented"], flags["due"]
        self._lower_bounds, self._lengths, self._starts = (
            arrays["lb"].copy(),
            arrays["lengths"].copy(),
            arrays["starts"].copy(),
        )
        self._lists, self._segment_of = arrays["list_addr"].copy(), arrays["segment_of"].copy()
        self._s_ptr = arrays["s_ptr"].copy()
        self._out = out.copy()
        self._last_k, self._last_swaps = last_k, last_swaps
        self._counters = counts
        self._n_classified, self._n_swaps = n_classified, n_swaps
        self._tally = tally.copy()
        self._rec = rec.copy()
        self._n_rec = n_rec
        self._occupant[...] = -1


def _segmentation_arrays(state: object, N: int, S: int) -> dict[str, np.ndarray]:
    """The Alg. 2 arrays of a CLA state, checked so that Alg. 3 stays inside them."""
    where = "cla"
    arrays = {
        "lb": state_array(state, "lb", where, np.float64, (S,)),
        "lengths": state_array(state, "lengths", where, np.int64, (S,)),
        "starts": state_array(state, "starts", where, np.int64, (S,)),
        "list_addr": state_array(state, "list_addr", where, np.int64, (N,)),
        "segment_of": state_array(state, "segment_of", where, np.int64, (N,)),
        "s_ptr": state_array(state, "s_ptr", where, np.int64, (S,)),
    }
    lb, lengths, starts = arrays["lb"], arrays["lengths"], arrays["starts"]
    segment_of, s_ptr = arrays["segment_of"], arrays["s_ptr"]
    if np.any(np.isnan(lb)) or np.any(np.diff(lb) < 0) or np.any(lb == -np.inf):
        raise ValueError("cla state 'lb' must be non-decreasing, without NaN or -inf")
    if np.any(lengths < 0) or int(lengths.sum()) != N:
        raise ValueError(f"cla state 'lengths' must be >= 0 and sum to N = {N}")
    if not np.array_equal(starts, np.concatenate([[0], np.cumsum(lengths)[:-1]])):
        raise ValueError("cla state 'starts' must be the offsets of the lists")
    if not np.array_equal(np.sort(arrays["list_addr"]), np.arange(N)):
        raise ValueError(f"cla state 'list_addr' must be a permutation of 0 .. {N - 1}")
    if segment_of.size and (segment_of.min() < 0 or segment_of.max() >= S):
        raise ValueError(f"cla state 'segment_of' must lie in [0, {S})")
    if np.any(s_ptr < 0) or np.any(s_ptr >= np.maximum(lengths, 1)):
        raise ValueError("cla state 's_ptr' must index into its list")
    return arrays
