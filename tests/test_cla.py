"""Kernels of refcla.replay.cla: Eq. (9), the Alg. 2 segmentation and the Alg. 3 swap kernel.

Each kernel is compared with the plain-Python reference in ``_cla_model`` and with its
own uncompiled ``.py_func``; the segmentation properties of issue 3 are checked on
Hypothesis-drawn inputs (with many ties in the TD errors).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _cla_model import batch_sequential, rank_segments
from _cla_model import classify as ref_classify
from _cla_model import segmentation as ref_segmentation
from hypothesis import given
from hypothesis import strategies as st

from refcla.replay import cla

pytestmark = pytest.mark.kernel


def py(kernel):
    """The uncompiled kernel (the kernel itself when NUMBA_DISABLE_JIT=1)."""
    return getattr(kernel, "py_func", kernel)


Cs = st.floats(0.05, 8.0, allow_nan=False)
C_concave = st.floats(1.0, 8.0, allow_nan=False)
ties = st.sampled_from([0.0, 0.25, 0.5, 1.0, 2.0])
td_values = st.one_of(ties, st.floats(0.0, 10.0, allow_nan=False))


# --------------------------------------------------------------------------- Eq. (9)


@given(n=st.integers(1, 400), C=Cs)
def test_tanh_cdf_starts_at_zero_and_is_monotone(n, C):
    values = [cla.tanh_cdf(i, n, C) for i in range(n)]
    assert values[0] == 0.0
    assert all(0.0 <= v <= 1.0 for v in values)
    assert all(b >= a for a, b in zip(values, values[1:], strict=False))
    assert values == [py(cla.tanh_cdf)(i, n, C) for i in range(n)]


@given(n=st.integers(1, 400), S=st.integers(1, 40), C=Cs)
def test_segment_sizes_are_the_counts_eq9_implies(n, S, C):
    sizes = cla.segment_sizes(n, S, C)
    ranks = cla.segment_ranks(n, S, C)
    expected = rank_segments(n, S, C)
    assert ranks.tolist() == expected
    assert sizes.tolist() == [expected.count(s) for s in range(S)]
    assert sizes.sum() == n and sizes[0] >= 1  # F(0) = 0: segment 0 is never empty
    assert np.all(np.diff(ranks) >= 0)
    assert np.array_equal(py(cla.segment_sizes)(n, S, C), sizes)
    assert np.array_equal(py(cla.segment_ranks)(n, S, C), ranks)


@given(n=st.integers(1, 2000), S=st.integers(2, 40), C=C_concave)
def test_segment_sizes_grow_with_s_for_concave_F(n, S, C):
    # For C >= 1, F is concave on [0, 1): the real-valued rank boundaries
    # b_s = n * (2/pi) * atan(atanh(s/S) / C) have non-decreasing gaps. The integer
    # sizes count the ranks in [b_s, b_{s+1}), so they may drop by one rank of rounding.
    sizes = cla.segment_sizes(n, S, C)
    assert np.all(np.diff(sizes) >= -1)
    b = [n * (2 / math.pi) * math.atan(math.atanh(s / S) / C) for s in range(S)] + [n]
    gaps = np.diff(b)
    assert np.all(np.diff(gaps) >= -1e-9 * n)


def test_segment_sizes_of_the_paper_scale():
    # N = 1000, S = 16, C = 1: small-TD segments hold 40 ranks, the top one a third.
    sizes = cla.segment_sizes(1000, 16, 1.0)
    assert sizes.tolist() == [40] * 8 + [41, 42, 43, 46, 49, 55, 69, 335]
    # Larger C moves ranks into the large-TD segments.
    assert cla.segment_sizes(1000, 16, 2.0)[-1] > sizes[-1]


def test_frozen_and_fresh_lengths_round_half_up():
    assert cla.n_frozen(669, 0.2) == 134  # 133.8
    assert cla.n_frozen(1000, 0.2) == 200
    assert cla.n_frozen(5, 0.1) == 1  # 0.5 rounds up
    assert cla.n_frozen(7, 0.0) == 0 and cla.n_frozen(7, 1.0) == 7
    assert cla.n_fresh(669, 1.0) == 669
    assert cla.n_fresh(10, 0.25) == 3  # 2.5 rounds up
    assert cla.n_fresh(10, 0.01) == 1  # at least one
    assert cla.frozen_mask(5, 4, 2).tolist() == [True, False, False, False, True]


# --------------------------------------------------------------------------- classify


@given(
    lb=st.lists(td_values, min_size=1, max_size=100).map(sorted),  # both search paths
    values=st.lists(td_values, min_size=1, max_size=20),
)
def test_classify_is_the_largest_boundary_below(lb, values):
    lb_arr = np.array(lb)
    got = cla.classify_many(np.array(values), lb_arr)
    assert got.tolist() == [ref_classify(v, lb) for v in values]
    assert np.array_equal(py(cla.classify_many)(np.array(values), lb_arr), got)
    assert [cla.classify(v, lb_arr) for v in values] == got.tolist()
    assert [py(cla.classify)(v, lb_arr) for v in values] == got.tolist()


def test_classify_edges():
    lb = np.array([1.0, 2.0, 2.0, 5.0, np.inf])  # segment 1 empty (shares LB_2), 4 empty
    assert cla.classify(0.5, lb) == 0  # below LB_0: clamped to 0
    assert cla.classify(1.0, lb) == 0
    assert cla.classify(2.0, lb) == 2  # the empty segment 1 is never chosen
    assert cla.classify(4.999, lb) == 2
    assert cla.classify(5.0, lb) == 3
    assert cla.classify(1e300, lb) == 3  # the top empty segment (LB = inf) neither
    many = np.repeat(lb, 20)  # S = 100 takes the bisection path: same rule
    assert [cla.classify(v, many) for v in (0.5, 1.0, 2.0, 5.0, 1e300)] == [0, 19, 59, 79, 79]


# --------------------------------------------------------------------------- Alg. 2


@st.composite
def segmentation_inputs(draw):
    N = draw(st.integers(1, 60))
    n = draw(st.integers(1, N))
    kappa = draw(st.integers(0, N - 1))
    S = draw(st.integers(1, 20))
    C = draw(Cs)
    values = draw(st.lists(td_values, min_size=N, max_size=N))
    return N, n, kappa, S, C, values


def run_segmentation(kernel, values, n, kappa, S, C):
    ranks = cla.segment_ranks(n, S, C)
    return kernel(np.array(values, dtype=np.float64), n, kappa, ranks, S)


@given(segmentation_inputs())
def test_segmentation_matches_reference_and_py_func(inputs):
    N, n, kappa, S, C, values = inputs
    seg, lb, lengths, starts, list_addr = run_segmentation(cla.segmentation, values, n, kappa, S, C)
    ref_seg, ref_lb, ref_lists = ref_segmentation(values, n, kappa, S, C)
    assert seg.tolist() == ref_seg
    assert lb.tolist() == ref_lb
    assert lengths.tolist() == [len(x) for x in ref_lists]
    lists = [list_addr[a : a + m].tolist() for a, m in zip(starts, lengths, strict=True)]
    assert lists == ref_lists
    again = run_segmentation(py(cla.segmentation), values, n, kappa, S, C)
    for x, y in zip(again, (seg, lb, lengths, starts, list_addr), strict=True):
        assert np.array_equal(x, y)


@given(segmentation_inputs())
def test_segmentation_properties(inputs):
    N, n, kappa, S, C, values = inputs
    v = np.array(values)
    seg, lb, lengths, starts, list_addr = run_segmentation(cla.segmentation, values, n, kappa, S, C)
    # The lists partition all N addresses; L_s and the offsets agree with them.
    assert sorted(list_addr.tolist()) == list(range(N))
    assert lengths.sum() == N
    assert starts.tolist() == np.concatenate([[0], np.cumsum(lengths)[:-1]]).tolist()
    for s in range(S):
        members = list_addr[starts[s] : starts[s] + lengths[s]]
        assert np.all(seg[members] == s)
        # Oldest first: circular address order from kappa (Alg. 2 l. 8).
        assert np.all(np.diff((members - kappa) % N) > 0)
    # LB is non-decreasing; max |delta| in s <= min |delta| in any later segment.
    assert np.all(lb[1:] >= lb[:-1])
    nonempty = [s for s in range(S) if lengths[s] > 0]
    for s, t in zip(nonempty, nonempty[1:], strict=False):
        assert v[seg == s].max() <= v[seg == t].min()
    # The n fresh values: segment counts are exactly Eq. (9)'s, LB_s their minimum.
    fresh = (kappa - n + np.arange(n)) % N
    fresh_counts = np.bincount(seg[fresh], minlength=S)
    assert np.array_equal(fresh_counts, cla.segment_sizes(n, S, C))
    for s in range(S):
        if fresh_counts[s]:
            assert lb[s] == v[fresh][seg[fresh] == s].min()
        else:  # an empty segment shares the next LB (+inf at the top)
            assert lb[s] == (lb[s + 1] if s + 1 < S else np.inf)
    # phi = 1: the list sizes are Eq. (9)'s counts (Alg. 2 as printed).
    if n == N:
        assert np.array_equal(lengths, cla.segment_sizes(N, S, C))


def test_segmentation_ties_keep_age_order():
    # kappa = 2, N = n = 5: ages oldest first are addresses 2, 3, 4, 0, 1.
    values = np.array([1.0, 1.0, 1.0, 0.0, 1.0])
    ranks = np.array([0, 0, 1, 1, 1], dtype=np.int64)  # ranks 0-1 -> segment 0
    seg, lb, lengths, starts, list_addr = cla.segmentation(values, 5, 2, ranks, 2)
    # Sorted: address 3 (0.0), then the 1.0s by age: 2, 4, 0, 1. Ranks 0, 1 = {3, 2}.
    assert seg.tolist() == [1, 1, 0, 0, 1]
    assert lb.tolist() == [0.0, 1.0]
    # Lists oldest first from kappa = 2.
    assert list_addr.tolist() == [2, 3, 4, 0, 1]


def test_segmentation_with_phi_classifies_the_older_addresses():
    # N = 6, n = 3, kappa = 0: fresh = addresses 3, 4, 5; the others use their values.
    values = np.array([0.05, 0.7, 9.0, 0.1, 0.5, 0.9])
    ranks = np.array([0, 1, 2], dtype=np.int64)
    seg, lb, lengths, starts, list_addr = cla.segmentation(values, 3, 0, ranks, 3)
    assert lb.tolist() == [0.1, 0.5, 0.9]
    assert seg.tolist() == [0, 1, 2, 0, 1, 2]  # 0.05 < LB_0: clamped to 0
    assert lengths.tolist() == [2, 2, 2]  # each list twice its fresh share (1/phi)


# --------------------------------------------------------------------------- Alg. 3


def kernel_batch(kernel, addresses, td, lb, starts, lengths, list_addr, s_ptr, kappa, F, watch):
    N = list_addr.shape[0]
    K = len(addresses)
    out = np.full((8, max(K, 1)), -7, dtype=np.int64)
    occupant = np.full(N, -1, dtype=np.int64)
    tally = np.zeros(4, dtype=np.int64)
    n, cause, where = kernel(
        np.array(addresses, dtype=np.int64),
        np.array(td, dtype=np.float64),
        lb,
        starts,
        lengths,
        list_addr,
        s_ptr,
        kappa,
        F,
        watch,
        out,
        occupant,
        tally,
    )
    assert np.all(occupant == -1)  # the scratch is left as found
    # The tally adds up the per-sample results.
    outcome = out[3, :K]
    assert tally.tolist() == [
        int(out[5, :K].sum()),
        int(np.sum(outcome == cla.OUTCOME_NO_PARTNER)),
        int(np.sum(outcome == cla.OUTCOME_SAMPLE_FROZEN)),
        int(np.sum(outcome == cla.OUTCOME_SELF)),
    ]
    # `where`: the watched experience followed through the swaps.
    at = watch
    for a, b in zip(out[0, :n].tolist(), out[1, :n].tolist(), strict=True):
        at = b if at == a else (a if at == b else at)
    assert where == at
    return n, cause, out


@st.composite
def swap_inputs(draw):
    N, n, kappa_seg, S, C, values = draw(segmentation_inputs())
    seg = run_segmentation(cla.segmentation, values, n, kappa_seg, S, C)
    _, lb, lengths, starts, list_addr = seg
    s_ptr = np.array([draw(st.integers(0, max(m - 1, 0))) for m in lengths], dtype=np.int64)
    kappa = draw(st.integers(0, N - 1))
    F = draw(st.integers(0, N))
    K = draw(st.integers(0, 40))
    addresses = draw(st.lists(st.integers(0, N - 1), min_size=K, max_size=K))
    td = draw(st.lists(td_values, min_size=K, max_size=K))
    td = [x * draw(st.sampled_from([1.0, -1.0])) for x in td]  # the kernel takes |td|
    watch = draw(st.integers(-1, N - 1))
    return N, lb, starts, lengths, list_addr, s_ptr, kappa, F, addresses, td, watch


@given(swap_inputs())
def test_swap_kernel_matches_the_sequential_reference(inputs):
    N, lb, starts, lengths, list_addr, s_ptr, kappa, F, addresses, td, watch = inputs
    lists = [list_addr[a : a + m].tolist() for a, m in zip(starts, lengths, strict=True)]
    ref_ptr = s_ptr.tolist()
    pairs, acted, codes, segs, skips, _ = batch_sequential(
        addresses, [abs(x) for x in td], lb.tolist(), lists, ref_ptr, kappa, F, N
    )
    ptr = s_ptr.copy()
    n, cause, out = kernel_batch(
        cla.classification_swap, addresses, td, lb, starts, lengths, list_addr, ptr, kappa, F, watch
    )
    K = len(addresses)
    assert n == len(pairs)
    assert list(zip(out[0, :n].tolist(), out[1, :n].tolist(), strict=True)) == pairs
    assert out[2, :K].tolist() == acted
    assert out[3, :K].tolist() == codes
    assert out[4, :K].tolist() == segs
    assert out[5, :K].tolist() == skips
    assert ptr.tolist() == ref_ptr
    # Fig. 4 cause of the watched address: its first swap, from either side.
    expected = cla.CAUSE_NONE
    for a, b in pairs:
        if watch in (a, b):
            expected = cla.CAUSE_SAMPLED if watch == a else cla.CAUSE_POINTER
            break
    assert cause == (expected if watch >= 0 else cla.CAUSE_NONE)
    # The frozen region is never touched.
    frozen = cla.frozen_mask(N, kappa, F)
    assert not frozen[out[0, :n]].any() and not frozen[out[1, :n]].any()
    # Compiled and uncompiled give identical results.
    ptr2 = s_ptr.copy()
    n2, cause2, out2 = kernel_batch(
        py(cla.classification_swap),
        addresses,
        td,
        lb,
        starts,
        lengths,
        list_addr,
        ptr2,
        kappa,
        F,
        watch,
    )
    assert (n2, cause2) == (n, cause)
    assert np.array_equal(out2[:6, :K], out[:6, :K]) and np.array_equal(ptr2, ptr)


def small_lists():
    # N = 8, S = 2: List_0 = even addresses, List_1 = odd ones; LB = [0, 1].
    lb = np.array([0.0, 1.0])
    list_addr = np.array([0, 2, 4, 6, 1, 3, 5, 7], dtype=np.int64)
    starts = np.array([0, 4], dtype=np.int64)
    lengths = np.array([4, 4], dtype=np.int64)
    return lb, starts, lengths, list_addr


def test_golden_follow_the_experience():
    # kappa = 0, F = 2: addresses 0 and 1 are frozen. The batch samples the experience at
    # address 3 twice, then the one at 5.
    lb, starts, lengths, list_addr = small_lists()
    ptr = np.zeros(2, dtype=np.int64)
    n, cause, out = kernel_batch(
        cla.classification_swap,
        [3, 3, 5],
        [0.5, 2.0, 0.1],
        lb,
        starts,
        lengths,
        list_addr,
        ptr,
        0,
        2,
        2,
    )
    # Sample 0: s = 0, List_0[0] = 0 frozen, skip to 2: swap 3 <-> 2.
    # Sample 1: same experience, now at 2; s = 1, List_1[0] = 1 frozen, skip to 3:
    #           swap 2 <-> 3 (a sample that skipped moved experiences would act at 3).
    # Sample 2: s = 0, List_0[2] = 4: swap 5 <-> 4.
    assert n == 3
    assert out[0, :3].tolist() == [3, 2, 5] and out[1, :3].tolist() == [2, 3, 4]
    assert out[2, :3].tolist() == [3, 2, 5]
    assert out[3, :3].tolist() == [cla.OUTCOME_SWAPPED] * 3
    assert out[4, :3].tolist() == [0, 1, 0]
    assert out[5, :3].tolist() == [1, 1, 0]
    assert ptr.tolist() == [3, 2]
    assert cause == cla.CAUSE_POINTER  # address 2 = kappa + F took the S_Ptr side first


def test_golden_outcomes_self_frozen_and_no_partner():
    lb, starts, lengths, list_addr = small_lists()
    ptr = np.array([1, 0], dtype=np.int64)
    # kappa = 0, F = 2. Sample 0 at 2, s = 0: List_0[1] = 2 is itself -> self, pointer
    # advances. Sample 1 at 1 (frozen), s = 1: List_1[0] = 1 frozen, skip to 3; the
    # sample is frozen -> no swap, pointer still advanced.
    n, cause, out = kernel_batch(
        cla.classification_swap,
        [2, 1],
        [0.3, 1.5],
        lb,
        starts,
        lengths,
        list_addr,
        ptr,
        0,
        2,
        -1,
    )
    assert n == 0 and cause == cla.CAUSE_NONE
    assert out[3, :2].tolist() == [cla.OUTCOME_SELF, cla.OUTCOME_SAMPLE_FROZEN]
    assert ptr.tolist() == [2, 2]
    # Every address frozen (F = N): a full circle, addr_cla = -1, pointer + 1.
    ptr = np.array([3, 1], dtype=np.int64)
    n, cause, out = kernel_batch(
        cla.classification_swap, [5], [7.0], lb, starts, lengths, list_addr, ptr, 3, 8, 4
    )
    assert n == 0 and out[3, 0] == cla.OUTCOME_NO_PARTNER and out[5, 0] == 4
    assert ptr.tolist() == [3, 2]
    # A list whose members are all frozen, F < N: the walk also gives up after a circle.
    lb1 = np.array([0.0])
    ptr = np.array([1], dtype=np.int64)
    n, cause, out = kernel_batch(
        cla.classification_swap,
        [6],
        [0.1],
        lb1,
        np.array([0]),
        np.array([3]),
        np.array([1, 2, 3, 0, 4, 5, 6, 7]),
        ptr,
        1,
        3,
        -1,
    )
    assert n == 0 and out[3, 0] == cla.OUTCOME_NO_PARTNER and out[5, 0] == 3
    assert ptr.tolist() == [2]
