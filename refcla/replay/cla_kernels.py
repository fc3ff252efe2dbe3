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

The lists are stored flat (CSR): :math:`List_s` is ``lists[starts[s] : starts[s] + L_s]``.
The CLA state has one vocabulary, the golden files' (``lower_bounds``, ``lengths``,
``lists``, ``s_ptr``, ``segment_of``), in these kernels, ``ClassifiedReplay`` and the docs.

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

All kernels (this module) are plain Python under ``@njit(cache=True)``; each also runs
uncompiled as ``kernel.py_func``. They assume valid input; ``ClassifiedReplay``
(``refcla.replay.cla``) validates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from refcla.replay.sort_kernels import stable_argsort

__all__ = [
    "OUTCOME_SWAPPED",
    "OUTCOME_NO_PARTNER",
    "OUTCOME_SAMPLE_FROZEN",
    "OUTCOME_SELF",
    "OUTCOME_NAMES",
    "CAUSE_NONE",
    "CAUSE_SAMPLED",
    "CAUSE_POINTER",
    "ROW_SWAP_A",
    "ROW_SWAP_B",
    "ROW_ACTED_AT",
    "ROW_OUTCOME",
    "ROW_SEGMENT",
    "ROW_SKIPS",
    "ROW_REP",
    "ROW_POS",
    "N_ROWS",
    "TALLY_FROZEN_SKIPS",
    "TALLY_NO_PARTNER",
    "TALLY_SAMPLE_FROZEN",
    "TALLY_SELF",
    "N_TALLIES",
    "tanh_cdf",
    "segment_ranks",
    "segment_sizes",
    "classify",
    "classify_many",
    "segmentation",
    "classification_swap",
]

#: Outcome codes of ``classification_swap``, one per sample.
OUTCOME_SWAPPED = 1  # D[addr_i] and D[addr_cla] were exchanged
OUTCOME_NO_PARTNER = 2  # every member of List_s is frozen: addr_cla = -1 (Alg. 3 l. 9)
OUTCOME_SAMPLE_FROZEN = 3  # addr_i lies in the frozen region (Alg. 3 l. 14)
OUTCOME_SELF = 4  # addr_cla == addr_i: the swap is the identity
#: The outcomes' names in the golden files (``classification_swap.json``).
OUTCOME_NAMES = {
    OUTCOME_SWAPPED: "swapped",
    OUTCOME_NO_PARTNER: "no_partner",
    OUTCOME_SAMPLE_FROZEN: "sample_frozen",
    OUTCOME_SELF: "self",
}

#: Fig. 4 causes for the experience next to the frozen region.
CAUSE_NONE = 0  # not swapped in this mini-batch
CAUSE_SAMPLED = 1  # swapped as the PER-sampled side, addr_i
CAUSE_POINTER = 2  # swapped as the S_Ptr side, addr_cla

#: Rows of ``classification_swap``'s result block ``out`` (shape ``(N_ROWS, >= K)``).
ROW_SWAP_A = 0  # swap k: the sample's side addr_i
ROW_SWAP_B = 1  # swap k: the S_Ptr side addr_cla
ROW_ACTED_AT = 2  # sample i: the address it acted at
ROW_OUTCOME = 3  # sample i: its OUTCOME_* code
ROW_SEGMENT = 4  # sample i: its class s
ROW_SKIPS = 5  # sample i: frozen addresses S_Ptr_s stepped over
ROW_REP = 6  # scratch: the representative sample of each sample's experience
ROW_POS = 7  # scratch: where each representative's experience is now
N_ROWS = 8

#: Entries of ``classification_swap``'s running totals ``tally`` (length ``N_TALLIES``).
TALLY_FROZEN_SKIPS = 0
TALLY_NO_PARTNER = 1
TALLY_SAMPLE_FROZEN = 2
TALLY_SELF = 3
N_TALLIES = 4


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


# --------------------------------------------------------------------------- classification


@njit(cache=True)
def classify(value, lower_bounds):
    """Alg. 3 l. 2: the largest ``s`` with ``LB_s <= value``; 0 when ``value < LB_0``.

    ``lower_bounds`` (``LB_s``) is non-decreasing (``LB_S = +inf`` is implied), so a
    value at or above ``LB_{S-1}`` goes to ``S - 1``. An empty segment shares its ``LB``
    with the next one and is never chosen.
    """
    lb = lower_bounds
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
def classify_many(values, lower_bounds):
    """``classify`` applied to each entry of ``values``; returns int64 segments."""
    out = np.empty(values.shape[0], dtype=np.int64)
    for k in range(values.shape[0]):
        out[k] = classify(values[k], lower_bounds)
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
    (segment_of, lower_bounds, lengths, starts, lists)
        ``segment_of[a]``: segment of address ``a``; ``lower_bounds``: ``LB_s`` (Alg. 2 l. 7);
        ``lengths``: ``L_s`` (Alg. 2 l. 6); ``List_s`` is
        ``lists[starts[s] : starts[s] + lengths[s]]``, oldest first (Alg. 2 l. 8).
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
    order = stable_argsort(fresh_val)
    segment_of = np.empty(N, dtype=np.int64)
    counts = np.zeros(S, dtype=np.int64)
    lower_bounds = np.full(S, np.inf)
    # Alg. 2 l. 5–7: rank r goes to segment rank_segment[r]; LB_s is its first value.
    for r in range(n):
        j = order[r]
        s = rank_segment[r]
        if counts[s] == 0:
            lower_bounds[s] = fresh_val[j]
        counts[s] += 1
        segment_of[fresh_addr[j]] = s
    # An empty segment takes the LB of the next non-empty one (+inf at the top).
    for s in range(S - 2, -1, -1):
        if counts[s] == 0:
            lower_bounds[s] = lower_bounds[s + 1]
    # phi < 1: classify the N - n older addresses kappa .. kappa-n-1 with those bounds.
    for j in range(N - n):
        a = kappa + j
        if a >= N:
            a -= N
        segment_of[a] = classify(values[a], lower_bounds)
    # Alg. 2 l. 6 and l. 8: L_s, and List_s in circular order from kappa (oldest first).
    lengths = np.zeros(S, dtype=np.int64)
    for a in range(N):
        lengths[segment_of[a]] += 1
    starts = np.zeros(S, dtype=np.int64)
    for s in range(1, S):
        starts[s] = starts[s - 1] + lengths[s - 1]
    fill = starts.copy()
    lists = np.empty(N, dtype=np.int64)
    for j in range(N):
        a = kappa + j
        if a >= N:
            a -= N
        s = segment_of[a]
        lists[fill[s]] = a
        fill[s] += 1
    return segment_of, lower_bounds, lengths, starts, lists


# --------------------------------------------------------------------------- Alg. 3


@njit(cache=True)
def _representatives(addresses, occupant, rep, pos):
    """Samples of the same experience share a representative ``rep[i]``, the first of
    them; ``pos[r]`` is where representative ``r``'s experience is, ``occupant[a]`` the
    representative whose experience is at ``a`` (``-1``: none)."""
    for i in range(addresses.shape[0]):
        a = addresses[i]
        r = occupant[a]
        if r < 0:
            r = i
            occupant[a] = i
            pos[i] = a
        rep[i] = r


@njit(cache=True)
def _follow_swap(occupant, pos, addr_i, addr_cla):
    """Follow the experiences through ``D[addr_i] <-> D[addr_cla]``: later samples act
    where their experience now is."""
    r_i = occupant[addr_i]
    r_c = occupant[addr_cla]
    occupant[addr_i] = r_c
    occupant[addr_cla] = r_i
    pos[r_i] = addr_cla
    if r_c >= 0:
        pos[r_c] = addr_i


@njit(cache=True)
def classification_swap(
    addresses,
    td,
    lower_bounds,
    starts,
    lengths,
    lists,
    s_ptr,
    kappa,
    frozen,
    watch,
    out,
    occupant,
    tally,
):
    """Alg. 3 l. 1–17 over one mini-batch, in order; ``s_ptr`` (``S_Ptr``) is updated in place.

    Parameters
    ----------
    addresses, td:
        The sampled addresses (as sampled, before any swap) and their updated TD
        errors (signed or absolute: the kernel classifies ``|td|``), int64 and float64
        of length ``K``.
    lower_bounds, starts, lengths, lists:
        The segmentation (``segmentation``).
    s_ptr:
        int64, length ``S``: ``S_Ptr_s``, an index into ``List_s``.
    kappa, frozen:
        The next address to write and the frozen length ``F``: the frozen addresses are
        ``kappa .. kappa + F - 1 (mod N)``.
    watch:
        An address whose experience is followed for the Fig. 4 record (``-1``: none).
    out:
        int64, shape ``(N_ROWS, >= K)``, overwritten with the per-sample results, one
        named row each (the ``ROW_*`` constants):

        * ``out[ROW_SWAP_A, :n], out[ROW_SWAP_B, :n]``: the ``n`` swaps in order,
          ``D[swap_a[k]] <-> D[swap_b[k]]``; ``swap_a`` is the sample's side ``addr_i``,
          ``swap_b`` the ``S_Ptr`` side ``addr_cla``;
        * ``out[ROW_ACTED_AT, i]``: the address sample ``i`` acted at (its experience
          followed through the earlier swaps of the batch);
        * ``out[ROW_OUTCOME, i]``: an ``OUTCOME_*`` code; ``out[ROW_SEGMENT, i]``: the
          class ``s``; ``out[ROW_SKIPS, i]``: frozen addresses ``S_Ptr_s`` stepped over
          (Alg. 3 l. 6);
        * ``out[ROW_REP]``, ``out[ROW_POS]``: scratch.
    occupant:
        int64 scratch of length ``N``, all ``-1`` on entry; all ``-1`` again on return.
        It maps an address to the sample whose experience is there, so that following
        the experiences costs O(K) rather than O(K^2).
    tally:
        int64, length ``N_TALLIES``, incremented in place by the batch's totals (the
        ``TALLY_*`` entries): frozen addresses stepped over, ``OUTCOME_NO_PARTNER``,
        ``OUTCOME_SAMPLE_FROZEN`` and ``OUTCOME_SELF`` outcomes.

    Returns
    -------
    (n, watch_cause, watch_address)
        The number of swaps; the ``CAUSE_*`` of the first swap that moved the watched
        experience; and the address where the watched experience is after the batch.
    """
    K = addresses.shape[0]
    N = lists.shape[0]
    rep = out[ROW_REP]
    pos = out[ROW_POS]
    _representatives(addresses, occupant, rep, pos)
    watch_cause = CAUSE_NONE
    watch_at = watch
    n_swaps = 0
    for i in range(K):
        addr_i = pos[rep[i]]  # where sample i's experience is now
        out[ROW_ACTED_AT, i] = addr_i
        s = classify(abs(td[i]), lower_bounds)  # Alg. 3 l. 2
        out[ROW_SEGMENT, i] = s
        length = lengths[s]
        start = starts[s]
        skips = 0
        addr_cla = -1
        if length > 0:
            p = s_ptr[s]
            addr_cla = lists[start + p]  # Alg. 3 l. 3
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
                    addr_cla = lists[start + p]  # Alg. 3 l. 7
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
        out[ROW_SKIPS, i] = skips
        tally[TALLY_FROZEN_SKIPS] += skips
        d_i = addr_i - kappa
        d_i += N * (d_i < 0)
        if addr_cla == -1:
            out[ROW_OUTCOME, i] = OUTCOME_NO_PARTNER
            tally[TALLY_NO_PARTNER] += 1
        elif d_i < frozen:  # Alg. 3 l. 14: the sample itself is frozen
            out[ROW_OUTCOME, i] = OUTCOME_SAMPLE_FROZEN
            tally[TALLY_SAMPLE_FROZEN] += 1
        elif addr_cla == addr_i:
            out[ROW_OUTCOME, i] = OUTCOME_SELF
            tally[TALLY_SELF] += 1
        else:  # Alg. 3 l. 15: Swap(D[addr_cla], D[addr_i])
            out[ROW_OUTCOME, i] = OUTCOME_SWAPPED
            out[ROW_SWAP_A, n_swaps] = addr_i
            out[ROW_SWAP_B, n_swaps] = addr_cla
            n_swaps += 1
            _follow_swap(occupant, pos, addr_i, addr_cla)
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
        occupant[out[ROW_SWAP_A, k]] = -1
        occupant[out[ROW_SWAP_B, k]] = -1
    return n_swaps, watch_cause, watch_at
