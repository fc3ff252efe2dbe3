"""``ClassifiedReplay``: prioritized replay with classification and swap (PER + CLA).

The algorithms (Eq. (9), Alg. 2, Alg. 3, the frozen region, φ, Fig. 4) and their
kernels are in ``refcla.replay.cla_kernels``; this module is the buffer that runs them
on a ``PrioritizedReplay``, validates at the edge and keeps the Table I counters. The
kernels and constants are importable from here too, as in 0.1.
"""

from __future__ import annotations

import warnings

import numpy as np

from refcla.replay.cla_checkpoint import REC_FIELDS, STATE_FORMAT, ClaCheckpoint  # noqa: F401
from refcla.replay.cla_kernels import (
    CAUSE_NONE,
    CAUSE_POINTER,
    CAUSE_SAMPLED,
    N_ROWS,
    N_TALLIES,
    OUTCOME_NAMES,
    OUTCOME_NO_PARTNER,
    OUTCOME_SAMPLE_FROZEN,
    OUTCOME_SELF,
    OUTCOME_SWAPPED,
    ROW_ACTED_AT,
    ROW_OUTCOME,
    ROW_SEGMENT,
    ROW_SKIPS,
    ROW_SWAP_A,
    ROW_SWAP_B,
    classification_swap,
    classify,
    classify_many,
    segment_ranks,
    segment_sizes,
    segmentation,
    tanh_cdf,
)
from refcla.replay.config import DEFAULT_C, ReplayConfig, n_fresh, n_frozen
from refcla.replay.per import PrioritizedReplay

__all__ = [
    "ClassifiedReplay",
    "DEFAULT_C",
    "OUTCOME_NAMES",
    "OUTCOME_NO_PARTNER",
    "OUTCOME_SAMPLE_FROZEN",
    "OUTCOME_SELF",
    "OUTCOME_SWAPPED",
    "CAUSE_NONE",
    "CAUSE_SAMPLED",
    "CAUSE_POINTER",
    "tanh_cdf",
    "segment_ranks",
    "segment_sizes",
    "n_fresh",
    "n_frozen",
    "frozen_mask",
    "classify",
    "classify_many",
    "segmentation",
    "classification_swap",
]

_DEFAULTS = ReplayConfig()

#: Rows of the Fig. 4 record table (``boundary_records``; ``REC_FIELDS`` names them).
REC_STEP, REC_ADDRESS, REC_CAUSE, REC_SEGMENT = 0, 1, 2, 3

_COUNTERS = (
    "segmentations",
    "segmentation_inferences",
    "sorted_elements",
    "listed_elements",
    "classifications",
    "swaps",
    # the kernel's tally, in TALLY_* order:
    "frozen_skips",
    "no_partner",
    "sample_frozen",
    "self_swaps",
)


def frozen_mask(capacity: int, kappa: int, frozen: int) -> np.ndarray:
    """Boolean mask of the frozen addresses ``{kappa, ..., kappa + F - 1} mod N``."""
    mask = np.zeros(capacity, dtype=np.bool_)
    mask[(kappa + np.arange(frozen, dtype=np.int64)) % capacity] = True
    return mask


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


def _deprecated(old: str, new: str) -> None:
    warnings.warn(
        f"ClassifiedReplay.{old} is deprecated, use {new}; the old name will be removed "
        "in the next release",
        DeprecationWarning,
        stacklevel=3,
    )


class _NoSwapView:
    """What the deprecated ``ClassifiedReplay.per`` returns: updates that never swap."""

    def __init__(self, replay: ClassifiedReplay) -> None:
        self._replay = replay
        self.update_priorities = replay.update_priorities_no_swap

    def __getattr__(self, name: str) -> object:
        return getattr(self._replay, name)


class ClassifiedReplay(ClaCheckpoint, PrioritizedReplay):
    """Prioritized replay with classification and swap (PER + CLA; Alg. 1 l. 12, 16–17).

    A FIFO ``PrioritizedReplay`` that overrides three hooks: ``add`` marks a
    segmentation due after every N-th write, ``segment(td_fn)`` runs Alg. 2, and
    ``update_priorities`` runs Alg. 3 after setting the priorities
    (``update_priorities_no_swap`` only sets them).

    Parameters
    ----------
    capacity, obs_dim, act_dim, alpha, epsilon, dtype, weight_norm, track_lifetimes:
        As for ``PrioritizedReplay`` (replacement is always FIFO).
    n_segments, tanh_c, phi, frozen_fraction:
        ``ReplayConfig``'s options (and defaults): S ``>= 1`` (the paper uses 16), C of
        Eq. (9) ``> 0``, φ in (0, 1] (the fraction of the buffer evaluated at each
        segmentation) and f in [0, 1] (the frozen region holds ``floor(N f + 0.5)``
        addresses; paper: 1/5). ``C=`` is the 0.1 name of ``tanh_c`` (deprecated).
    frozen_rounding:
        ``"half_up"`` (default, decision C2) or ``"floor"``: F = ``floor(N f)``, the
        alternative reading of N/5 (133 instead of 134 at N = 669; decision CV4).
    max_priority, p1:
        The new-transition priority conventions of ``PrioritizedReplay`` (decision R4;
        ``ReplayConfig``).

    Counters (``counters``) follow Table I: ``segmentation_inferences`` and
    ``sorted_elements`` (φN per segmentation), ``listed_elements`` (N per
    segmentation), and per training sample ``classifications``, ``swaps``,
    ``frozen_skips``, ``no_partner``, ``sample_frozen`` and ``self_swaps``.
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        alpha: float = _DEFAULTS.alpha,
        epsilon: float = _DEFAULTS.epsilon,
        n_segments: int = _DEFAULTS.n_segments,
        tanh_c: float = _DEFAULTS.tanh_c,
        phi: float = _DEFAULTS.phi,
        frozen_fraction: float = _DEFAULTS.frozen_fraction,
        dtype: type | np.dtype = np.float64,
        weight_norm: str = _DEFAULTS.weight_norm,
        track_lifetimes: bool = True,
        *,
        frozen_rounding: str = _DEFAULTS.frozen_rounding,
        max_priority: str = _DEFAULTS.max_priority,
        p1: str = _DEFAULTS.p1,
        C: float | None = None,  # noqa: N803 (the 0.1 keyword)
    ) -> None:
        if C is not None:
            _deprecated("__init__(C=)", "tanh_c=")
            tanh_c = C
        config = ReplayConfig(
            alpha=alpha,
            epsilon=epsilon,
            weight_norm=weight_norm,
            n_segments=n_segments,
            tanh_c=tanh_c,
            phi=phi,
            frozen_fraction=frozen_fraction,
            frozen_rounding=frozen_rounding,
            max_priority=max_priority,
            p1=p1,
        )
        self._init_storage(capacity, obs_dim, act_dim, config, dtype, "fifo", track_lifetimes)
        self._init_cla()

    @classmethod
    def from_config(
        cls,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        config: ReplayConfig,
        dtype: type | np.dtype = np.float64,
        replacement: str = "fifo",
        track_lifetimes: bool = True,
    ) -> ClassifiedReplay:
        """The buffer of ``config`` (α, ε, weight normalisation, S, C, φ, f); FIFO only."""
        if replacement != "fifo":
            raise ValueError(f"replacement must be 'fifo' for CLA, got {replacement!r}")
        self = cls.__new__(cls)
        self._init_storage(capacity, obs_dim, act_dim, config, dtype, "fifo", track_lifetimes)
        self._init_cla()
        return self

    def _init_cla(self) -> None:
        """The CLA state of ``self.config`` on the allocated PER storage."""
        cfg = self.config
        N = self._capacity
        S = int(cfg.n_segments)
        self._S = S
        self._C = float(cfg.tanh_c)
        self._phi = float(cfg.phi)
        self._f = float(cfg.frozen_fraction)
        self._n = n_fresh(N, self._phi)
        self._frozen = n_frozen(N, self._f, cfg.frozen_rounding)
        self._rank_segment = segment_ranks(self._n, S, self._C)
        # Segmentation state (Alg. 2): LB_s, L_s, the lists (CSR) and S_Ptr_s.
        self._segmented = False
        self._due = False
        self._lower_bounds = np.full(S, np.inf)
        self._lengths = np.zeros(S, dtype=np.int64)
        self._starts = np.zeros(S, dtype=np.int64)
        self._lists = np.arange(N, dtype=np.int64)
        self._segment_of = np.zeros(N, dtype=np.int64)
        self._s_ptr = np.zeros(S, dtype=np.int64)
        # Kernel work space: results of the last mini-batch, and the O(K) follow scratch.
        self._out = np.zeros((N_ROWS, 64), dtype=np.int64)
        self._last_k = 0
        self._last_swaps = 0
        self._occupant = np.full(N, -1, dtype=np.int64)
        self._counters = dict.fromkeys(_COUNTERS[:4], 0)
        self._n_classified = 0
        self._n_swaps = 0
        self._tally = np.zeros(N_TALLIES, dtype=np.int64)
        # Fig. 4: one record per mini-batch for the address next to the frozen region
        # (rows REC_STEP, REC_ADDRESS, REC_CAUSE, REC_SEGMENT).
        self._rec = np.zeros((len(REC_FIELDS), 1024), dtype=np.int64)
        self._n_rec = 0

    @property
    def per(self) -> _NoSwapView:
        """Deprecated: a ``ClassifiedReplay`` is a ``PrioritizedReplay``.

        Returns a view whose ``update_priorities`` never swaps, as 0.1's composed buffer
        did; call ``update_priorities_no_swap`` instead.
        """
        _deprecated("per", "the buffer itself (update_priorities_no_swap for no swaps)")
        return _NoSwapView(self)

    @property
    def nbytes(self) -> int:
        """Bytes allocated: the PER buffer plus the CLA state and work arrays."""
        cla = (
            self._lower_bounds,
            self._lengths,
            self._starts,
            self._lists,
            self._segment_of,
            self._s_ptr,
            self._rank_segment,
            self._out,
            self._occupant,
            self._tally,
        )
        return int(super().nbytes + sum(a.nbytes for a in cla))

    def add(self, obs: object, act: object, rew: object, next_obs: object, done: object) -> int:
        """Store one transition at κ (Alg. 1 l. 11); return its address.

        After the write to address N − 1 (κ wraps to 0) ``segmentation_due`` is True.
        """
        addr = super().add(obs, act, rew, next_obs, done)
        if addr == self._capacity - 1:  # Alg. 2 l. 2: every N writes
            self._due = True
        return addr

    # ------------------------------------------------------------------ Alg. 2
    @property
    def segmentation_due(self) -> bool:
        """True after every N-th write until ``segment`` runs (Alg. 1 l. 12)."""
        return self._due

    def segment(self, td_fn: object) -> None:
        """GenerateSegmentation (Alg. 2 l. 1–11) with TD errors from ``td_fn``.

        ``td_fn(obs, act, rew, next_obs, done)`` gets the n = max(1, floor(φN + 0.5))
        most recent transitions, addresses κ − n .. κ − 1 (mod N) oldest first, and
        returns their n TD errors (signed or absolute, finite; Alg. 2 l. 3). The
        boundaries come from those n; every address is then listed (see
        ``refcla.replay.cla_kernels``). Priorities are not changed. Requires a full
        buffer; on any error the state is unchanged.
        """
        if not callable(td_fn):
            raise TypeError(f"td_fn must be callable, got {type(td_fn).__name__}")
        N = self._capacity
        if self._size < N:
            raise ValueError(f"segment needs a full buffer: size {self._size} < capacity {N}")
        n = self._n
        kappa = self.write_pointer
        fresh = (kappa - n + np.arange(n, dtype=np.int64)) % N  # oldest first
        b = self.get(fresh)
        td = np.asarray(td_fn(b.obs, b.act, b.rew, b.next_obs, b.done))
        if td.dtype.kind not in "iuf":
            raise TypeError(f"td_fn must return real TD errors, got dtype {td.dtype}")
        if td.shape != (n,):
            raise ValueError(f"td_fn must return shape ({n},), got {td.shape}")
        td = np.abs(td.astype(np.float64))
        if not np.isfinite(td).all():
            raise ValueError("td_fn returned non-finite TD errors (NaN or inf)")
        # |delta| per address: fresh for the n evaluated, stored p - eps for the others.
        values = np.maximum(self.priorities() - self.epsilon, 0.0)
        values[fresh] = td
        (
            self._segment_of,
            self._lower_bounds,
            self._lengths,
            self._starts,
            self._lists,
        ) = segmentation(values, n, kappa, self._rank_segment, self._S)
        self._s_ptr[:] = 0  # Alg. 2 l. 9
        self._segmented = True
        self._due = False
        c = self._counters
        c["segmentations"] += 1
        c["segmentation_inferences"] += n
        c["sorted_elements"] += n
        c["listed_elements"] += N

    # ------------------------------------------------------------------ Alg. 3
    def update_priorities(self, indices: object, td_errors: object) -> None:
        """Alg. 1 l. 16–17: set the priorities, then classify and swap each sample.

        The priorities of the whole mini-batch are set first, at the sampled addresses
        (``PrioritizedReplay.update_priorities``). Then, once a segmentation exists,
        Alg. 3 runs over the samples in order, following each experience through the
        earlier swaps of the batch, and the swaps are applied to everything that
        belongs to an experience. This equals Alg. 1 l. 13–18 one sample at a time. On
        any error nothing changes. ``update_priorities_no_swap`` stops after the
        priorities.
        """
        idx, td = self._update_arrays(indices, td_errors)  # coerced once, for both steps
        self._set_priorities(idx, td)  # validates the values; raises unchanged
        if self._segmented:
            self._classify_and_swap(idx, td)

    def _classify_and_swap(self, idx: np.ndarray, td: np.ndarray) -> None:
        """Alg. 3 over a mini-batch whose priorities are set (arrays already checked)."""
        K = idx.shape[0]
        if self._out.shape[1] < K:
            self._out = np.zeros((N_ROWS, max(K, 2 * self._out.shape[1])), dtype=np.int64)
        N = self._capacity
        kappa = self._wp  # FIFO: the write pointer
        watch = (kappa + self._frozen) % N if self._frozen < N else -1
        out = self._out
        n_sw, cause, where = classification_swap(
            idx,
            td,
            self._lower_bounds,
            self._starts,
            self._lengths,
            self._lists,
            self._s_ptr,
            kappa,
            self._frozen,
            watch,
            out,
            self._occupant,
            self._tally,
        )
        if n_sw:  # the kernel's addresses are valid: no re-check
            self._swap_rows(out[ROW_SWAP_A, :n_sw], out[ROW_SWAP_B, :n_sw])
        self._last_k = K
        self._last_swaps = n_sw
        self._n_classified += K
        self._n_swaps += n_sw
        if watch >= 0:
            self._record_boundary(watch, cause, where)

    def _record_boundary(self, watch: int, cause: int, where: int) -> None:
        """Fig. 4: the experience next to the frozen region, now at ``where``."""
        value = self._p[where] - self.epsilon  # its |delta| after the batch
        seg = classify(value if value > 0.0 else 0.0, self._lower_bounds)
        n = self._n_rec
        if n == self._rec.shape[1]:
            self._rec = np.concatenate([self._rec, np.zeros_like(self._rec)], axis=1)
        rec = self._rec
        rec[REC_STEP, n] = self._steps
        rec[REC_ADDRESS, n] = watch
        rec[REC_CAUSE, n] = cause
        rec[REC_SEGMENT, n] = seg
        self._n_rec = n + 1

    # ------------------------------------------------------------------ inspection
    @property
    def n_segments(self) -> int:
        """S."""
        return self._S

    @property
    def tanh_c(self) -> float:
        """C of Eq. (9)."""
        return self._C

    @property
    def C(self) -> float:  # noqa: N802 (the 0.1 name)
        """Deprecated name of ``tanh_c``."""
        _deprecated("C", "tanh_c")
        return self._C

    @property
    def phi(self) -> float:
        """φ: the fraction of the buffer evaluated at each segmentation."""
        return self._phi

    @property
    def frozen_fraction(self) -> float:
        """f: the frozen region's share of N."""
        return self._f

    @property
    def n_frozen(self) -> int:
        """F = floor(N f + 0.5) (``floor(N f)`` with ``frozen_rounding="floor"``), the
        length of the frozen region."""
        return self._frozen

    @property
    def n_fresh(self) -> int:
        """n = max(1, floor(φN + 0.5)), experiences evaluated per segmentation."""
        return self._n

    def frozen_addresses(self) -> np.ndarray:
        """The frozen region now: κ, κ + 1, ..., κ + F − 1 (mod N), in that order."""
        return (self._wp + np.arange(self._frozen, dtype=np.int64)) % self._capacity

    @property
    def segmented(self) -> bool:
        """True once a segmentation exists (before it, no classification or swap)."""
        return self._segmented

    @property
    def lower_bounds(self) -> np.ndarray:
        """LB_s, non-decreasing, length S (read-only; +inf before the first segmentation)."""
        return _read_only(self._lower_bounds)

    @property
    def lengths(self) -> np.ndarray:
        """L_s, length S (read-only)."""
        return _read_only(self._lengths)

    @property
    def s_ptr(self) -> np.ndarray:
        """S_Ptr_s, an index into List_s, length S (read-only)."""
        return _read_only(self._s_ptr)

    @property
    def starts(self) -> np.ndarray:
        """Offset of List_s in ``flat_lists`` (read-only)."""
        return _read_only(self._starts)

    @property
    def flat_lists(self) -> np.ndarray:
        """All lists back to back, the golden files' ``lists``: List_s is
        ``flat_lists[starts[s] : starts[s] + lengths[s]]`` (read-only)."""
        return _read_only(self._lists)

    @property
    def segment_of(self) -> np.ndarray:
        """The segment each address was listed in at the last segmentation (read-only)."""
        return _read_only(self._segment_of)

    def lists(self) -> list[np.ndarray]:
        """List_s for s = 0 .. S − 1 (copies), each oldest first."""
        return [
            self._lists[a : a + n].copy()
            for a, n in zip(self._starts.tolist(), self._lengths.tolist(), strict=True)
        ]

    @property
    def segment_lengths(self) -> np.ndarray:
        """Deprecated name of ``lengths``."""
        _deprecated("segment_lengths", "lengths")
        return self.lengths

    @property
    def segment_pointers(self) -> np.ndarray:
        """Deprecated name of ``s_ptr``."""
        _deprecated("segment_pointers", "s_ptr")
        return self.s_ptr

    @property
    def list_starts(self) -> np.ndarray:
        """Deprecated name of ``starts``."""
        _deprecated("list_starts", "starts")
        return self.starts

    @property
    def list_addresses(self) -> np.ndarray:
        """Deprecated name of ``flat_lists``."""
        _deprecated("list_addresses", "flat_lists")
        return self.flat_lists

    @property
    def segment_of_address(self) -> np.ndarray:
        """Deprecated name of ``segment_of``."""
        _deprecated("segment_of_address", "segment_of")
        return self.segment_of

    @property
    def counters(self) -> dict[str, int]:
        """Table I and Alg. 3 counters since construction (a copy)."""
        c = dict(self._counters)
        c["classifications"] = self._n_classified
        c["swaps"] = self._n_swaps
        for name, v in zip(_COUNTERS[6:], self._tally.tolist(), strict=True):
            c[name] = v
        return c

    def last_batch(self) -> dict[str, np.ndarray]:
        """Per-sample results of the last classified mini-batch (copies).

        ``address`` (where each sample acted), ``outcome`` (``OUTCOME_*``), ``segment``,
        ``frozen_skips``, and the ordered swap pairs ``swap_a`` (sample side) and
        ``swap_b`` (S_Ptr side).
        """
        K = self._last_k
        n = self._last_swaps
        o = self._out
        return {
            "address": o[ROW_ACTED_AT, :K].copy(),
            "outcome": o[ROW_OUTCOME, :K].copy(),
            "segment": o[ROW_SEGMENT, :K].copy(),
            "frozen_skips": o[ROW_SKIPS, :K].copy(),
            "swap_a": o[ROW_SWAP_A, :n].copy(),
            "swap_b": o[ROW_SWAP_B, :n].copy(),
        }

    def boundary_records(self) -> dict[str, np.ndarray]:
        """Fig. 4: one row per classified mini-batch for the experience next to the
        frozen region, address b = (κ + F) mod N (none when F = N).

        ``step`` (writes so far), ``address`` (b), ``cause`` (``CAUSE_NONE`` = 0: not
        swapped in this mini-batch; ``CAUSE_SAMPLED`` = 1: swapped as the PER-sampled
        side; ``CAUSE_POINTER`` = 2: swapped as the S_Ptr side), and ``segment`` (the
        class of its |δ| after the batch, i.e. higher or lower TD error).
        """
        n = self._n_rec
        return {name: self._rec[row, :n].copy() for row, name in enumerate(REC_FIELDS)}
