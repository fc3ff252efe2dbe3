r"""Classification and swap (CLA): Eq. (9) segmentation, Alg. 2 and Alg. 3.

CLA sits on top of prioritized replay. Every :math:`N` writes it *segments* the
distribution of absolute TD errors :math:`|\delta|` into :math:`S` segments (Alg. 2);
after every training sample it *classifies* the sample's updated :math:`|\delta|` into a
segment and *swaps* the sample with an older experience of the same segment (Alg. 3).
The swap changes which experience the FIFO write pointer overwrites next, so that
experiences stay in the buffer for different lengths of time.

Eq. (9): the imbalanced segmentation
------------------------------------
Sort the :math:`n` TD errors ascending and give rank :math:`i \in \{0, \dots, n-1\}` the
value

.. math::  \mathcal{F}(i) = \tanh\!\left(C \tan\!\left(\frac{0.5\pi}{n}\, i\right)\right),

which rises from :math:`\mathcal{F}(0) = 0` towards 1. Rank :math:`i` goes to segment

.. math::  s(i) = \min\left(S - 1,\ \lfloor S\, \mathcal{F}(i) \rfloor\right),

so segment :math:`s` holds the ranks with :math:`\mathcal{F}(i) \in [s/S, (s+1)/S)`. For
:math:`C \ge 1` the curve is concave: it climbs fast over the small ranks, so the
segments of small TD errors hold few ranks and those of large TD errors hold many
(``segment_sizes``). ``tanh_cdf`` and ``segment_ranks`` are this equation.

Alg. 2: segmentation
--------------------
With :math:`\kappa` the *next* address to write (``write_pointer``) and
:math:`n = \max(1, \lfloor \phi N + 0.5 \rfloor)`:

1. Evaluate :math:`|\delta|` of the :math:`n` most recent experiences, the addresses
   :math:`\kappa - n, \dots, \kappa - 1 \pmod N` (oldest first); the caller does this
   with the current networks (Alg. 2 l. 3).
2. Sort them ascending; equal values keep age order, oldest first (a stable sort of the
   oldest-first array; Alg. 2 l. 4).
3. Rank :math:`i` goes to segment :math:`s(i)` of Eq. (9) (Alg. 2 l. 5); :math:`L_s`
   counts the members (Alg. 2 l. 6).
4. :math:`LB_s` is the smallest :math:`|\delta|` in segment :math:`s`; an empty segment
   takes the :math:`LB` of the next non-empty one (:math:`+\infty` if none), so its
   interval :math:`[LB_s, LB_{s+1})` is empty (Alg. 2 l. 7).
5. The other :math:`N - n` addresses are classified with those boundaries (their value
   is the stored priority minus :math:`\epsilon`). With :math:`\phi < 1` the lists are
   thus about :math:`1/\phi` times the share of the :math:`n` ranked experiences: "the
   size of each list is scaled up by :math:`1/\phi`" (Sec. III-B). For :math:`\phi = 1`
   there are none and this is Alg. 2 as printed.
6. :math:`List_s` holds the addresses of segment :math:`s` in circular order from
   :math:`\kappa`, oldest first (Alg. 2 l. 8), and :math:`S\_Ptr_s = 0` points at the
   oldest (Alg. 2 l. 9).

The lists are stored flat (CSR): ``list_addr[list_start[s] : list_start[s] + L_s]``.

Alg. 3: classification and swap
-------------------------------
The frozen region is the :math:`F = \lfloor N f + 0.5 \rfloor` addresses that will be
overwritten next, :math:`\{\kappa, \dots, \kappa + F - 1\} \pmod N`. For one sample at
address :math:`addr_i` with updated :math:`|\delta_i|`:

1. :math:`s` = the largest segment with :math:`LB_s \le |\delta_i|`, or 0 below
   :math:`LB_0` (Alg. 3 l. 2; ``classify``).
2. :math:`addr_{cla} = List_s[S\_Ptr_s]`; remember it as :math:`addr_t` (Alg. 3 l. 3–4).
3. While :math:`addr_{cla}` is frozen, advance :math:`S\_Ptr_s` circularly and read
   :math:`addr_{cla}` again; back at :math:`addr_t` means every member is frozen:
   :math:`addr_{cla} = -1` (Alg. 3 l. 5–12).
4. Advance :math:`S\_Ptr_s` once more (Alg. 3 l. 13).
5. Swap :math:`D[addr_{cla}] \leftrightarrow D[addr_i]` if :math:`addr_{cla} \ne -1` and
   :math:`addr_i` is not frozen (Alg. 3 l. 14–15). :math:`addr_{cla} = addr_i` is the
   identity: no swap is recorded, but the pointer has advanced as in step 4.

``classification_swap`` runs this over a mini-batch in order. An earlier swap of the
batch may move the experience a later sample refers to; the kernel follows the
experience, so the later sample acts at the address where its experience now is. This
is what Alg. 1 l. 13–18 does one sample at a time.

Cost (Table I)
--------------
Per :math:`N` writes, CLA adds :math:`n = \phi N` TD inferences and a sort of :math:`n`
values at segmentation, and lists all :math:`N` addresses; with the :math:`N` acting
inferences of the environment loop,

.. math::  \text{inferences} = N + n, \qquad \text{sorted} = n, \qquad \text{listed} = N,

counted in ``ClassifiedReplay.counters``.

The experience next to the frozen region (Fig. 4)
-------------------------------------------------
After each classified mini-batch, the experience at :math:`b = (\kappa + F) \bmod N`,
the next to enter the frozen region, is recorded with the cause of any swap it took
part in (the PER-sampled side, the :math:`S\_Ptr` side, or none) and its segment. Each
mini-batch swaps at most :math:`2K` addresses, so the swapped fraction there is about
:math:`2K/N` (``ClassifiedReplay.boundary_records``).

All kernels are plain Python under ``@njit(cache=True)``; each also runs uncompiled as
``kernel.py_func``. They assume valid input; ``ClassifiedReplay`` validates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from refcla.replay.lifetime import LifetimeTracker
from refcla.replay.per import (
    Batch,
    PrioritizedReplay,
    _check_config,
    _state_array,
    _state_int,
    _state_value,
)

__all__ = [
    "ClassifiedReplay",
    "DEFAULT_C",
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

#: Default C of Eq. (9): concave F, segment sizes growing with s (see docs/decisions.md).
DEFAULT_C = 1.0

#: Outcome codes of ``classification_swap``, one per sample.
OUTCOME_SWAPPED = 1  # D[addr_i] and D[addr_cla] were exchanged
OUTCOME_NO_PARTNER = 2  # every member of List_s is frozen: addr_cla = -1 (Alg. 3 l. 9)
OUTCOME_SAMPLE_FROZEN = 3  # addr_i lies in the frozen region (Alg. 3 l. 14)
OUTCOME_SELF = 4  # addr_cla == addr_i: the swap is the identity

#: Fig. 4 causes for the experience next to the frozen region.
CAUSE_NONE = 0  # not swapped in this mini-batch
CAUSE_SAMPLED = 1  # swapped as the PER-sampled side, addr_i
CAUSE_POINTER = 2  # swapped as the S_Ptr side, addr_cla


# --------------------------------------------------------------------------- Eq. (9)


@njit(cache=True)
def tanh_cdf(i, n, C):
    """Eq. (9): ``F(i) = tanh(C * tan(0.5 * pi * i / n))`` for rank ``0 <= i < n``.

    ``F(0) = 0`` and ``F`` increases towards 1; ``C > 0`` sets how fast.
    """
    return math.tanh(C * math.tan(0.5 * math.pi * i / n))


@njit(cache=True)
def segment_ranks(n, n_segments, C):
    """Segment of each rank ``i = 0 .. n-1``: ``min(S - 1, floor(S * F(i)))`` (Eq. (9)).

    Returns an int64 array of length ``n``, non-decreasing, starting at 0.
    """
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        s = int(math.floor(n_segments * tanh_cdf(i, n, C)))
        if s > n_segments - 1:
            s = n_segments - 1
        out[i] = s
    return out


@njit(cache=True)
def segment_sizes(n, n_segments, C):
    """Number of the ``n`` ranks that Eq. (9) puts into each of the ``S`` segments.

    Returns an int64 array of length ``S`` summing to ``n``; entry 0 is at least 1.
    """
    ranks = segment_ranks(n, n_segments, C)
    sizes = np.zeros(n_segments, dtype=np.int64)
    for i in range(n):
        sizes[ranks[i]] += 1
    return sizes


def n_fresh(capacity: int, phi: float) -> int:
    """Number of recent experiences evaluated at segmentation: ``max(1, floor(phi*N + 0.5))``."""
    return max(1, int(math.floor(phi * capacity + 0.5)))


def n_frozen(capacity: int, frozen_fraction: float) -> int:
    """Length of the frozen region: ``F = floor(N * f + 0.5)`` addresses."""
    return int(math.floor(capacity * frozen_fraction + 0.5))


def frozen_mask(capacity: int, kappa: int, frozen: int) -> np.ndarray:
    """Boolean mask of the frozen addresses ``{kappa, ..., kappa + F - 1} mod N``."""
    mask = np.zeros(capacity, dtype=np.bool_)
    mask[(kappa + np.arange(frozen, dtype=np.int64)) % capacity] = True
    return mask


# --------------------------------------------------------------------------- classification


@njit(cache=True)
def classify(value, lb):
    """Alg. 3 l. 2: the largest ``s`` with ``lb[s] <= value``; 0 when ``value < lb[0]``.

    ``lb`` is non-decreasing (``LB_S = +inf`` is implied), so a value at or above
    ``lb[S-1]`` goes to ``S - 1``. An empty segment shares its ``LB`` with the next one
    and is never chosen.
    """
    S = lb.shape[0]
    if S <= 64:
        # Count the boundaries <= value (lb is sorted, so that is the index + 1): a
        # branch-free loop the compiler vectorises, faster than a search for small S.
        c = 0
        for k in range(S):
            c += lb[k] <= value
        return c - 1 if c > 0 else 0
    # Many segments: branch-free bisection, keeping lb[base] <= value (or base = 0).
    base = 0
    n = S
    while n > 1:
        half = n // 2
        base += half * (lb[base + half] <= value)
        n -= half
    return base


@njit(cache=True)
def classify_many(values, lb):
    """``classify`` applied to each entry of ``values``; returns int64 segments."""
    out = np.empty(values.shape[0], dtype=np.int64)
    for k in range(values.shape[0]):
        out[k] = classify(values[k], lb)
    return out


# --------------------------------------------------------------------------- Alg. 2


@njit(cache=True)
def segmentation(values, n_fresh, kappa, rank_segment, n_segments):
    """Alg. 2: segment the ``n`` most recent experiences and build the lists.

    Parameters
    ----------
    values:
        float64, length ``N``: ``|delta|`` per address; fresh values at the ``n`` most
        recent addresses ``kappa - n .. kappa - 1 (mod N)``, stored ones elsewhere.
    n_fresh:
        ``n``, the number of freshly evaluated experiences (``1 <= n <= N``).
    kappa:
        The next address to write.
    rank_segment:
        int64, length ``n``: the segment of each rank (``segment_ranks(n, S, C)``).
    n_segments:
        ``S``.

    Returns
    -------
    (segment_of, lb, lengths, starts, list_addr)
        ``segment_of[a]``: segment of address ``a``; ``lb``: ``LB_s`` (Alg. 2 l. 7);
        ``lengths``: ``L_s`` (Alg. 2 l. 6); ``List_s`` is
        ``list_addr[starts[s] : starts[s] + lengths[s]]``, oldest first (Alg. 2 l. 8).
    """
    N = values.shape[0]
    n = n_fresh
    S = n_segments
    # Alg. 2 l. 3: the fresh values, oldest first: addresses kappa-n .. kappa-1 (mod N).
    fresh_addr = np.empty(n, dtype=np.int64)
    fresh_val = np.empty(n, dtype=np.float64)
    for j in range(n):
        a = kappa - n + j
        if a < 0:
            a += N
        fresh_addr[j] = a
        fresh_val[j] = values[a]
    # Alg. 2 l. 4: stable ascending sort; ties keep age order (oldest first).
    order = np.argsort(fresh_val, kind="mergesort")
    segment_of = np.empty(N, dtype=np.int64)
    counts = np.zeros(S, dtype=np.int64)
    lb = np.full(S, np.inf)
    # Alg. 2 l. 5–7: rank r goes to segment rank_segment[r]; LB_s is its first value.
    for r in range(n):
        j = order[r]
        s = rank_segment[r]
        if counts[s] == 0:
            lb[s] = fresh_val[j]
        counts[s] += 1
        segment_of[fresh_addr[j]] = s
    # An empty segment takes the LB of the next non-empty one (+inf at the top).
    for s in range(S - 2, -1, -1):
        if counts[s] == 0:
            lb[s] = lb[s + 1]
    # phi < 1: classify the N - n older addresses kappa .. kappa-n-1 with those bounds.
    for j in range(N - n):
        a = kappa + j
        if a >= N:
            a -= N
        segment_of[a] = classify(values[a], lb)
    # Alg. 2 l. 6 and l. 8: L_s, and List_s in circular order from kappa (oldest first).
    lengths = np.zeros(S, dtype=np.int64)
    for a in range(N):
        lengths[segment_of[a]] += 1
    starts = np.zeros(S, dtype=np.int64)
    for s in range(1, S):
        starts[s] = starts[s - 1] + lengths[s - 1]
    fill = starts.copy()
    list_addr = np.empty(N, dtype=np.int64)
    for j in range(N):
        a = kappa + j
        if a >= N:
            a -= N
        s = segment_of[a]
        list_addr[fill[s]] = a
        fill[s] += 1
    return segment_of, lb, lengths, starts, list_addr


# --------------------------------------------------------------------------- Alg. 3


@njit(cache=True)
def classification_swap(
    addresses, td, lb, starts, lengths, list_addr, s_ptr, kappa, frozen, watch, out, occupant, tally
):
    """Alg. 3 l. 1–17 over one mini-batch, in order; ``s_ptr`` (``S_Ptr``) is updated in place.

    Parameters
    ----------
    addresses, td:
        The sampled addresses (as sampled, before any swap) and their updated TD
        errors (signed or absolute: the kernel classifies ``|td|``), int64 and float64
        of length ``K``.
    lb, starts, lengths, list_addr:
        The segmentation (``segmentation``).
    s_ptr:
        int64, length ``S``: ``S_Ptr_s``, an index into ``List_s``.
    kappa, frozen:
        The next address to write and the frozen length ``F``: the frozen addresses are
        ``kappa .. kappa + F - 1 (mod N)``.
    watch:
        An address whose experience is followed for the Fig. 4 record (``-1``: none).
    out:
        int64, shape ``(8, >= K)``, overwritten with the per-sample results:

        * ``out[0, :n], out[1, :n]``: the ``n`` swaps in order, ``D[out[0, k]] <->
          D[out[1, k]]``; row 0 is the sample's side ``addr_i``, row 1 ``addr_cla``;
        * ``out[2, i]``: the address sample ``i`` acted at (its experience followed
          through the earlier swaps of the batch);
        * ``out[3, i]``: an ``OUTCOME_*`` code; ``out[4, i]``: the class ``s``;
        * ``out[5, i]``: frozen addresses ``S_Ptr_s`` stepped over (Alg. 3 l. 6);
        * ``out[6], out[7]``: scratch.
    occupant:
        int64 scratch of length ``N``, all ``-1`` on entry; all ``-1`` again on return.
        It maps an address to the sample whose experience is there, so that following
        the experiences costs O(K) rather than O(K^2).
    tally:
        int64, length 4, incremented in place by the batch's totals: frozen addresses
        stepped over, ``OUTCOME_NO_PARTNER``, ``OUTCOME_SAMPLE_FROZEN``, ``OUTCOME_SELF``.

    Returns
    -------
    (n, watch_cause, watch_address)
        The number of swaps; the ``CAUSE_*`` of the first swap that moved the watched
        experience; and the address where the watched experience is after the batch.
    """
    K = addresses.shape[0]
    N = list_addr.shape[0]
    # Samples of the same experience share a representative; pos[r]: where it is now.
    rep = out[6]
    pos = out[7]
    for i in range(K):
        a = addresses[i]
        r = occupant[a]
        if r < 0:
            r = i
            occupant[a] = i
            pos[i] = a
        rep[i] = r
    watch_cause = CAUSE_NONE
    watch_at = watch
    n_swaps = 0
    for i in range(K):
        addr_i = pos[rep[i]]  # where sample i's experience is now
        out[2, i] = addr_i
        s = classify(abs(td[i]), lb)  # Alg. 3 l. 2
        out[4, i] = s
        length = lengths[s]
        start = starts[s]
        skips = 0
        addr_cla = -1
        if length > 0:
            p = s_ptr[s]
            addr_cla = list_addr[start + p]  # Alg. 3 l. 3
            if frozen >= N:  # every address frozen: the walk below goes full circle
                skips = length
                addr_cla = -1
            else:
                addr_t = addr_cla  # Alg. 3 l. 4
                d = addr_cla - kappa
                d += N * (d < 0)
                while d < frozen:  # Alg. 3 l. 5: addr_cla in the frozen region
                    p += 1  # Alg. 3 l. 6
                    if p == length:
                        p = 0
                    skips += 1
                    addr_cla = list_addr[start + p]  # Alg. 3 l. 7
                    if addr_cla == addr_t:  # Alg. 3 l. 8–11: full circle
                        addr_cla = -1
                        break
                    d = addr_cla - kappa
                    d += N * (d < 0)
            # Alg. 3 l. 12: end of the S_Ptr walk.
            p += 1  # Alg. 3 l. 13
            if p == length:
                p = 0
            s_ptr[s] = p
        out[5, i] = skips
        tally[0] += skips
        d_i = addr_i - kappa
        d_i += N * (d_i < 0)
        if addr_cla == -1:
            out[3, i] = OUTCOME_NO_PARTNER
            tally[1] += 1
        elif d_i < frozen:  # Alg. 3 l. 14: the sample itself is frozen
            out[3, i] = OUTCOME_SAMPLE_FROZEN
            tally[2] += 1
        elif addr_cla == addr_i:
            out[3, i] = OUTCOME_SELF
            tally[3] += 1
        else:  # Alg. 3 l. 15: Swap(D[addr_cla], D[addr_i])
            out[3, i] = OUTCOME_SWAPPED
            out[0, n_swaps] = addr_i
            out[1, n_swaps] = addr_cla
            n_swaps += 1
            # Follow the experiences: later samples act where their experience now is.
            r_i = occupant[addr_i]
            r_c = occupant[addr_cla]
            occupant[addr_i] = r_c
            occupant[addr_cla] = r_i
            pos[r_i] = addr_cla
            if r_c >= 0:
                pos[r_c] = addr_i
            if watch_at == addr_i:  # the watched experience moves too
                watch_at = addr_cla
                if watch_cause == CAUSE_NONE:
                    watch_cause = CAUSE_SAMPLED
            elif watch_at == addr_cla:
                watch_at = addr_i
                if watch_cause == CAUSE_NONE:
                    watch_cause = CAUSE_POINTER
    # Leave the scratch as we found it: only these entries were ever set.
    for i in range(K):
        occupant[addresses[i]] = -1
    for k in range(n_swaps):
        occupant[out[0, k]] = -1
        occupant[out[1, k]] = -1
    return n_swaps, watch_cause, watch_at


# --------------------------------------------------------------------------- the buffer


def _is_int(x: object) -> bool:
    return isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_)


def _is_real(x: object) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


_INT64 = np.dtype(np.int64)
_FLOAT64 = np.dtype(np.float64)

#: Format tag of ``ClassifiedReplay.state_dict``.
STATE_FORMAT = "refcla.replay.cla/1"


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


_COUNTERS = (
    "segmentations",
    "segmentation_inferences",
    "sorted_elements",
    "listed_elements",
    "classifications",
    "swaps",
    "frozen_skips",
    "no_partner",
    "sample_frozen",
    "self_swaps",
)


class ClassifiedReplay:
    """Prioritized replay with classification and swap (PER + CLA; Alg. 1 l. 12, 16–17).

    It composes a FIFO ``PrioritizedReplay`` (``per``) and has its interface; in
    addition ``segment(td_fn)`` runs Alg. 2 when ``segmentation_due``, and
    ``update_priorities`` runs Alg. 3 after setting the priorities.

    Parameters
    ----------
    capacity, obs_dim, act_dim, alpha, epsilon, dtype, weight_norm, track_lifetimes:
        As for ``PrioritizedReplay`` (replacement is always FIFO).
    n_segments:
        S, the number of segments, ``>= 1`` (the paper uses 16).
    C:
        C of Eq. (9), finite and ``> 0`` (default ``DEFAULT_C`` = 1).
    phi:
        φ in (0, 1]: the fraction of the buffer evaluated at each segmentation.
    frozen_fraction:
        f in [0, 1]: the frozen region holds ``floor(N f + 0.5)`` addresses (paper: 1/5).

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
        alpha: float = 0.6,
        epsilon: float = 1e-6,
        n_segments: int = 16,
        C: float = DEFAULT_C,
        phi: float = 1.0,
        frozen_fraction: float = 0.2,
        dtype: type | np.dtype = np.float64,
        weight_norm: str = "batch",
        track_lifetimes: bool = True,
    ) -> None:
        if not _is_int(n_segments):
            raise TypeError(f"n_segments must be an int >= 1, got {type(n_segments).__name__}")
        if n_segments < 1:
            raise ValueError(f"n_segments must be >= 1, got {n_segments}")
        for name, v in (("C", C), ("phi", phi), ("frozen_fraction", frozen_fraction)):
            if not _is_real(v):
                raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
        if not (math.isfinite(C) and C > 0.0):
            raise ValueError(f"C must be finite and > 0, got {C}")
        if not (0.0 < phi <= 1.0):
            raise ValueError(f"phi must lie in (0, 1], got {phi}")
        if not (0.0 <= frozen_fraction <= 1.0):
            raise ValueError(f"frozen_fraction must lie in [0, 1], got {frozen_fraction}")
        self._per = PrioritizedReplay(
            capacity,
            obs_dim,
            act_dim,
            alpha=alpha,
            epsilon=epsilon,
            dtype=dtype,
            weight_norm=weight_norm,
            replacement="fifo",
            track_lifetimes=track_lifetimes,
        )
        N = self._per.capacity
        S = int(n_segments)
        self._S = S
        self._C = float(C)
        self._phi = float(phi)
        self._f = float(frozen_fraction)
        self._n = n_fresh(N, self._phi)
        self._frozen = n_frozen(N, self._f)
        self._rank_segment = segment_ranks(self._n, S, self._C)
        # Segmentation state (Alg. 2): LB_s, L_s, the lists (CSR) and S_Ptr_s.
        self._segmented = False
        self._due = False
        self._lb = np.full(S, np.inf)
        self._lengths = np.zeros(S, dtype=np.int64)
        self._starts = np.zeros(S, dtype=np.int64)
        self._list_addr = np.arange(N, dtype=np.int64)
        self._segment_of = np.zeros(N, dtype=np.int64)
        self._s_ptr = np.zeros(S, dtype=np.int64)
        # Kernel work space: results of the last mini-batch, and the O(K) follow scratch.
        self._out = np.zeros((8, 64), dtype=np.int64)
        self._last_k = 0
        self._last_swaps = 0
        self._occupant = np.full(N, -1, dtype=np.int64)
        self._counters = dict.fromkeys(_COUNTERS[:4], 0)
        self._n_classified = 0
        self._n_swaps = 0
        self._tally = np.zeros(4, dtype=np.int64)  # frozen skips, no partner, frozen, self
        # Fig. 4: one record per mini-batch for the address next to the frozen region,
        # rows step, address, cause, segment.
        self._rec = np.zeros((4, 1024), dtype=np.int64)
        self._n_rec = 0

    # ------------------------------------------------------------------ PER interface
    @property
    def per(self) -> PrioritizedReplay:
        """The composed ``PrioritizedReplay`` (its ``update_priorities`` never swaps)."""
        return self._per

    @property
    def capacity(self) -> int:
        """Number of slots N."""
        return self._per.capacity

    @property
    def size(self) -> int:
        """Number of filled slots."""
        return self._per.size

    @property
    def steps(self) -> int:
        """Total number of writes so far."""
        return self._per.steps

    @property
    def write_pointer(self) -> int:
        """κ: the address the next ``add`` writes."""
        return self._per.write_pointer

    @property
    def obs_dim(self) -> int:
        """Observation size."""
        return self._per.obs_dim

    @property
    def act_dim(self) -> int:
        """Action size."""
        return self._per.act_dim

    @property
    def alpha(self) -> float:
        """Prioritisation exponent α."""
        return self._per.alpha

    @property
    def epsilon(self) -> float:
        """ε in p = |δ| + ε."""
        return self._per.epsilon

    @property
    def dtype(self) -> np.dtype:
        """Storage dtype of obs, act, rew, next_obs."""
        return self._per.dtype

    @property
    def weight_norm(self) -> str:
        """``"batch"`` or ``"global"`` IS weight normalisation."""
        return self._per.weight_norm

    @property
    def replacement(self) -> str:
        """Always ``"fifo"``: CLA changes lifetimes by swapping, not by the write order."""
        return self._per.replacement

    @property
    def max_priority(self) -> float:
        """Largest priority ever assigned (given to new transitions)."""
        return self._per.max_priority

    @property
    def lifetime(self) -> LifetimeTracker | None:
        """The composed buffer's ``LifetimeTracker`` (swaps move its metadata too)."""
        return self._per.lifetime

    @property
    def nbytes(self) -> int:
        """Bytes allocated: the PER buffer plus the CLA state and work arrays."""
        cla = (
            self._lb,
            self._lengths,
            self._starts,
            self._list_addr,
            self._segment_of,
            self._s_ptr,
            self._rank_segment,
            self._out,
            self._occupant,
            self._tally,
        )
        return int(self._per.nbytes + sum(a.nbytes for a in cla))

    def add(self, obs: object, act: object, rew: object, next_obs: object, done: object) -> int:
        """Store one transition at κ (Alg. 1 l. 11); return its address.

        After the write to address N − 1 (κ wraps to 0) ``segmentation_due`` is True.
        """
        addr = self._per.add(obs, act, rew, next_obs, done)
        if addr == self._per.capacity - 1:  # Alg. 2 l. 2: every N writes
            self._due = True
        return addr

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float) -> Batch:
        """Stratified PER mini-batch (``PrioritizedReplay.sample``)."""
        return self._per.sample(batch_size, rng, beta)

    def sample_from_uniforms(self, uniforms: object, beta: float) -> Batch:
        """Stratified PER mini-batch from given uniforms (``PrioritizedReplay``)."""
        return self._per.sample_from_uniforms(uniforms, beta)

    def probabilities(self) -> np.ndarray:
        """P(j) of Eq. (7) over the filled slots."""
        return self._per.probabilities()

    def priorities(self) -> np.ndarray:
        """p (not p**α) over the filled slots."""
        return self._per.priorities()

    def get(self, indices: object) -> Batch:
        """The stored transitions at ``indices``, without sampling."""
        return self._per.get(indices)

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
        boundaries come from those n; every address is then listed (see the module
        docstring). Priorities are not changed. Requires a full buffer; on any error
        the state is unchanged.
        """
        if not callable(td_fn):
            raise TypeError(f"td_fn must be callable, got {type(td_fn).__name__}")
        per = self._per
        N = per.capacity
        if per.size < N:
            raise ValueError(f"segment needs a full buffer: size {per.size} < capacity {N}")
        n = self._n
        kappa = per.write_pointer
        fresh = (kappa - n + np.arange(n, dtype=np.int64)) % N  # oldest first
        b = per.get(fresh)
        td = np.asarray(td_fn(b.obs, b.act, b.rew, b.next_obs, b.done))
        if td.dtype.kind not in "iuf":
            raise TypeError(f"td_fn must return real TD errors, got dtype {td.dtype}")
        if td.shape != (n,):
            raise ValueError(f"td_fn must return shape ({n},), got {td.shape}")
        td = np.abs(td.astype(np.float64))
        if not np.isfinite(td).all():
            raise ValueError("td_fn returned non-finite TD errors (NaN or inf)")
        # |delta| per address: fresh for the n evaluated, stored p - eps for the others.
        values = np.maximum(per.priorities() - per.epsilon, 0.0)
        values[fresh] = td
        seg, lb, lengths, starts, list_addr = segmentation(
            values, n, kappa, self._rank_segment, self._S
        )
        self._segment_of = seg
        self._lb = lb
        self._lengths = lengths
        self._starts = starts
        self._list_addr = list_addr
        self._s_ptr[:] = 0  # Alg. 2 l. 9
        self._segmented = True
        self._due = False
        c = self._counters
        c["segmentations"] += 1
        c["segmentation_inferences"] += n
        c["sorted_elements"] += n
        c["listed_elements"] += N

    # ------------------------------------------------------------------ Alg. 3
    def update_priorities(self, indices: object, td_errors: object, swap: bool = True) -> None:
        """Alg. 1 l. 16–17: set the priorities, then classify and swap each sample.

        The priorities of the whole mini-batch are set first, at the sampled addresses
        (``PrioritizedReplay.update_priorities``). Then, once a segmentation exists and
        ``swap`` is True, Alg. 3 runs over the samples in order, following each
        experience through the earlier swaps of the batch, and the swaps are applied to
        everything that belongs to an experience. This equals Alg. 1 l. 13–18 one
        sample at a time. On any error nothing changes.
        """
        if not isinstance(swap, bool | np.bool_):
            raise TypeError(f"swap must be a bool, got {type(swap).__name__}")
        self._per.update_priorities(indices, td_errors)  # validates; raises unchanged
        if not (self._segmented and swap):
            return
        idx = indices
        if type(idx) is not np.ndarray or idx.dtype != _INT64 or not idx.flags.c_contiguous:
            idx = np.ascontiguousarray(idx, dtype=np.int64)
        td = td_errors
        if type(td) is not np.ndarray or td.dtype != _FLOAT64 or not td.flags.c_contiguous:
            td = np.ascontiguousarray(td, dtype=np.float64)
        K = idx.shape[0]
        if self._out.shape[1] < K:
            self._out = np.zeros((8, max(K, 2 * self._out.shape[1])), dtype=np.int64)
        per = self._per
        N = per.capacity
        kappa = per.write_pointer
        watch = (kappa + self._frozen) % N if self._frozen < N else -1
        out = self._out
        n_sw, cause, where = classification_swap(
            idx,
            td,
            self._lb,
            self._starts,
            self._lengths,
            self._list_addr,
            self._s_ptr,
            kappa,
            self._frozen,
            watch,
            out,
            self._occupant,
            self._tally,
        )
        if n_sw:
            per._apply_swaps(out[0, :n_sw], out[1, :n_sw])
        self._last_k = K
        self._last_swaps = n_sw
        self._n_classified += K
        self._n_swaps += n_sw
        if watch >= 0:  # Fig. 4: the experience next to the frozen region, now at `where`
            value = per._p[where] - per.epsilon  # its |delta| after the batch
            seg = classify(value if value > 0.0 else 0.0, self._lb)
            n = self._n_rec
            if n == self._rec.shape[1]:
                self._rec = np.concatenate([self._rec, np.zeros_like(self._rec)], axis=1)
            rec = self._rec
            rec[0, n] = per.steps
            rec[1, n] = watch
            rec[2, n] = cause
            rec[3, n] = seg
            self._n_rec = n + 1

    # ------------------------------------------------------------------ checkpoints
    def _cla_config(self) -> dict[str, object]:
        return {
            "n_segments": self._S,
            "C": self._C,
            "phi": self._phi,
            "frozen_fraction": self._f,
        }

    def state_dict(self) -> dict[str, object]:
        """Everything needed to continue bit for bit, as plain JSON values and NumPy arrays.

        ``format``, ``class``, ``config`` (S, C, φ, f), ``per`` (the composed buffer's
        ``PrioritizedReplay.state_dict``), the segmentation of Alg. 2 (``segmented``,
        ``due``, ``lb``, ``lengths``, ``starts``, ``list_addr``, ``segment_of``,
        ``s_ptr``), the last mini-batch's results (``out``, ``last_k``, ``last_swaps``),
        the Table I and Alg. 3 counters and the Fig. 4 records (``rec``, ``n_rec``).
        """
        return {
            "format": STATE_FORMAT,
            "class": "ClassifiedReplay",
            "config": self._cla_config(),
            "per": self._per.state_dict(),
            "segmented": self._segmented,
            "due": self._due,
            "lb": self._lb.copy(),
            "lengths": self._lengths.copy(),
            "starts": self._starts.copy(),
            "list_addr": self._list_addr.copy(),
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

        Everything is validated first (the composed buffer's state, and lists, lower
        bounds and pointers that Alg. 3 can follow without leaving the arrays), so a
        foreign or crafted state changes nothing and never reaches a kernel. Raises
        ``ValueError`` naming the first bad entry.
        """
        where = "cla"
        if _state_value(state, "format", where) != STATE_FORMAT:
            raise ValueError(f"cla state: format must be {STATE_FORMAT!r}")
        if _state_value(state, "class", where) != "ClassifiedReplay":
            raise ValueError(f"cla state: class must be 'ClassifiedReplay', got {state['class']!r}")
        _check_config(state, where, self._cla_config())
        N, S = self._per.capacity, self._S
        flags = {}
        for name in ("segmented", "due"):
            v = _state_value(state, name, where)
            if not isinstance(v, bool):
                raise ValueError(f"cla state {name!r} must be a bool, got {v!r}")
            flags[name] = v
        lb = _state_array(state, "lb", where, np.float64, (S,))
        lengths = _state_array(state, "lengths", where, np.int64, (S,))
        starts = _state_array(state, "starts", where, np.int64, (S,))
        list_addr = _state_array(state, "list_addr", where, np.int64, (N,))
        segment_of = _state_array(state, "segment_of", where, np.int64, (N,))
        s_ptr = _state_array(state, "s_ptr", where, np.int64, (S,))
        out = _state_array(state, "out", where, np.int64, (8, None))
        tally = _state_array(state, "tally", where, np.int64, (4,))
        rec = _state_array(state, "rec", where, np.int64, (4, None))
        if np.any(np.isnan(lb)) or np.any(np.diff(lb) < 0) or np.any(lb == -np.inf):
            raise ValueError("cla state 'lb' must be non-decreasing, without NaN or -inf")
        if np.any(lengths < 0) or int(lengths.sum()) != N:
            raise ValueError(f"cla state 'lengths' must be >= 0 and sum to N = {N}")
        if not np.array_equal(starts, np.concatenate([[0], np.cumsum(lengths)[:-1]])):
            raise ValueError("cla state 'starts' must be the offsets of the lists")
        if not np.array_equal(np.sort(list_addr), np.arange(N)):
            raise ValueError(f"cla state 'list_addr' must be a permutation of 0 .. {N - 1}")
        if segment_of.size and (segment_of.min() < 0 or segment_of.max() >= S):
            raise ValueError(f"cla state 'segment_of' must lie in [0, {S})")
        if np.any(s_ptr < 0) or np.any(s_ptr >= np.maximum(lengths, 1)):
            raise ValueError("cla state 's_ptr' must index into its list")
        if out.shape[1] < 1 or np.any(tally < 0) or rec.shape[1] < 1:
            raise ValueError("cla state 'out'/'rec' need a column and 'tally' must be >= 0")
        last_k = _state_int(state, "last_k", where, 0, out.shape[1])
        last_swaps = _state_int(state, "last_swaps", where, 0, last_k)
        n_rec = _state_int(state, "n_rec", where, 0, rec.shape[1])
        n_classified = _state_int(state, "n_classified", where, 0)
        n_swaps = _state_int(state, "n_swaps", where, 0)
        counters = _state_value(state, "counters", where)
        if not isinstance(counters, dict) or set(counters) != set(self._counters):
            raise ValueError(f"cla state 'counters' must hold {sorted(self._counters)}")
        counts = {k: _state_int(counters, k, "cla counters", 0) for k in self._counters}
        per_state = _state_value(state, "per", where)
        # The composed buffer validates its own state and raises before changing anything.
        self._per.load_state_dict(per_state)
        self._segmented, self._due = flags["segmented"], flags["due"]
        self._lb, self._lengths, self._starts = lb.copy(), lengths.copy(), starts.copy()
        self._list_addr, self._segment_of = list_addr.copy(), segment_of.copy()
        self._s_ptr = s_ptr.copy()
        self._out = out.copy()
        self._last_k, self._last_swaps = last_k, last_swaps
        self._counters = counts
        self._n_classified, self._n_swaps = n_classified, n_swaps
        self._tally = tally.copy()
        self._rec = rec.copy()
        self._n_rec = n_rec
        self._occupant[...] = -1

    # ------------------------------------------------------------------ inspection
    @property
    def n_segments(self) -> int:
        """S."""
        return self._S

    @property
    def C(self) -> float:
        """C of Eq. (9)."""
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
        """F = floor(N f + 0.5), the length of the frozen region."""
        return self._frozen

    @property
    def n_fresh(self) -> int:
        """n = max(1, floor(φN + 0.5)), experiences evaluated per segmentation."""
        return self._n

    def frozen_addresses(self) -> np.ndarray:
        """The frozen region now: κ, κ + 1, ..., κ + F − 1 (mod N), in that order."""
        N = self._per.capacity
        return (self._per.write_pointer + np.arange(self._frozen, dtype=np.int64)) % N

    @property
    def segmented(self) -> bool:
        """True once a segmentation exists (before it, no classification or swap)."""
        return self._segmented

    @property
    def lower_bounds(self) -> np.ndarray:
        """LB_s, non-decreasing, length S (read-only; +inf before the first segmentation)."""
        return _read_only(self._lb)

    @property
    def segment_lengths(self) -> np.ndarray:
        """L_s, length S (read-only)."""
        return _read_only(self._lengths)

    @property
    def segment_pointers(self) -> np.ndarray:
        """S_Ptr_s, an index into List_s, length S (read-only)."""
        return _read_only(self._s_ptr)

    @property
    def list_starts(self) -> np.ndarray:
        """Offset of List_s in ``list_addresses`` (read-only)."""
        return _read_only(self._starts)

    @property
    def list_addresses(self) -> np.ndarray:
        """All lists back to back: List_s = ``list_addresses[start_s : start_s + L_s]``."""
        return _read_only(self._list_addr)

    @property
    def segment_of_address(self) -> np.ndarray:
        """The segment each address was listed in at the last segmentation (read-only)."""
        return _read_only(self._segment_of)

    def lists(self) -> list[np.ndarray]:
        """List_s for s = 0 .. S − 1 (copies), each oldest first."""
        return [
            self._list_addr[a : a + n].copy()
            for a, n in zip(self._starts.tolist(), self._lengths.tolist(), strict=True)
        ]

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
            "address": o[2, :K].copy(),
            "outcome": o[3, :K].copy(),
            "segment": o[4, :K].copy(),
            "frozen_skips": o[5, :K].copy(),
            "swap_a": o[0, :n].copy(),
            "swap_b": o[1, :n].copy(),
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
        rec = self._rec
        return {
            "step": rec[0, :n].copy(),
            "address": rec[1, :n].copy(),
            "cause": rec[2, :n].copy(),
            "segment": rec[3, :n].copy(),
        }
