"""Sum/min tree: layout, batched set, search against a cumsum/searchsorted oracle, guards.

Every kernel is also run uncompiled (``py_func``) on the same Hypothesis-drawn inputs,
and the two results must be bit-identical.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.replay.sumtree import (
    SumTree,
    tree_argmin,
    tree_depth,
    tree_descend,
    tree_find,
    tree_fix_paths,
    tree_rebuild,
    tree_set,
    tree_set_one,
    tree_size,
    tree_swap,
)

pytestmark = pytest.mark.kernel


def py(kernel):
    """The uncompiled kernel (the kernel itself when NUMBA_DISABLE_JIT=1)."""
    return getattr(kernel, "py_func", kernel)


def build(leaves, with_min=True):
    """Fresh (sums, mins, size) with the given leaves, internal nodes rebuilt."""
    n = len(leaves)
    size = tree_size(n)
    sums = np.zeros(2 * size)
    mins = np.full(2 * size, np.inf) if with_min else np.empty(0)
    sums[size : size + n] = leaves
    if with_min:
        mins[size : size + n] = leaves
    tree_rebuild(sums, mins, size)
    return sums, mins, size


def assert_consistent(sums, mins, size):
    """Every internal node is exactly left + right (and min(left, right))."""
    left = np.arange(2, 2 * size, 2)
    assert np.array_equal(sums[1:size], sums[left] + sums[left + 1])
    if mins.shape[0]:
        assert np.array_equal(mins[1:size], np.minimum(mins[left], mins[left + 1]))


def oracle_find(leaves, queries):
    """First leaf whose prefix sum exceeds q (np.cumsum / np.searchsorted); queries at or
    past the total go to the last leaf of positive mass. Exact for integer leaves."""
    c = np.cumsum(leaves)
    last = int(np.flatnonzero(np.asarray(leaves) > 0)[-1])
    j = np.searchsorted(c, queries, side="right")
    return np.minimum(j, last)


capacities = st.integers(1, 48)


@st.composite
def int_leaves(draw):
    """Integer leaves 0..20 (exact prefix sums), at least one positive. Drawn from a
    seeded generator: Hypothesis explores sizes, seeds and zero fractions quickly."""
    n = draw(capacities)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    leaves = rng.integers(1, 21, n).astype(np.float64)
    leaves[rng.random(n) < draw(st.sampled_from([0.0, 0.3, 0.9]))] = 0.0
    if not np.any(leaves > 0):
        leaves[draw(st.integers(0, n - 1))] = float(draw(st.integers(1, 20)))
    return leaves


@st.composite
def float_leaves(draw):
    """Non-negative leaves spanning 18 decades, some zero, at least one positive."""
    n = draw(capacities)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    leaves = rng.random(n) * 10.0 ** rng.uniform(-12, 6, n)
    leaves[rng.random(n) < draw(st.sampled_from([0.0, 0.2, 0.8]))] = 0.0
    if draw(st.booleans()):  # repeated values (ties)
        leaves = np.round(leaves, 0)
    if not np.any(leaves > 0):
        leaves[draw(st.integers(0, n - 1))] = 1.0
    return leaves


def test_tree_size_is_next_power_of_two():
    assert [tree_size(n) for n in (1, 2, 3, 4, 5, 8, 9, 1000)] == [1, 2, 4, 4, 8, 8, 16, 1024]
    assert [py(tree_depth)(s) for s in (1, 2, 4, 1024)] == [0, 1, 2, 10]
    assert tree_depth(1024) == 10


@given(
    n=capacities,
    data=st.data(),
)
def test_batched_set_keeps_order_last_write_wins_and_tree_exact(n, data):
    tree = SumTree(n)
    model = {}
    for _ in range(data.draw(st.integers(1, 4))):
        k = data.draw(st.integers(0, n + 8))
        idx = data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k))
        val = data.draw(st.lists(st.floats(0, 1e6), min_size=k, max_size=k))
        tree.set(np.array(idx, dtype=np.int64), np.array(val))
        for i, v in zip(idx, val, strict=True):
            model[i] = v
    expect = np.zeros(n)
    for i, v in model.items():
        expect[i] = v
    assert np.array_equal(tree.leaves, expect)  # order preserved, last write wins
    assert_consistent(tree.sums, tree.mins, tree.size)
    # Padding and unset leaves: 0 in the sum tree, +inf in the min tree.
    unset = [i for i in range(tree.size) if i not in model]
    assert np.all(tree.sums[tree.size + np.array(unset, dtype=np.int64)] == 0.0)
    assert np.all(np.isinf(tree.mins[tree.size + np.array(unset, dtype=np.int64)]))
    assert tree.total() == pytest.approx(math.fsum(expect), rel=1e-12, abs=0.0)
    if model:
        assert tree.min() == min(model.values())


@given(leaves=float_leaves(), data=st.data())
def test_set_compiled_equals_uncompiled(leaves, data):
    n = leaves.shape[0]
    k = data.draw(st.integers(0, n + 16))
    idx = np.array(data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k)), np.int64)
    val = np.array(data.draw(st.lists(st.floats(0, 1e6), min_size=k, max_size=k)))
    with_min = data.draw(st.booleans())
    results = []
    for f in (tree_set, py(tree_set)):
        sums, mins, size = build(leaves, with_min)
        f(sums, mins, size, idx, val)
        results.append((sums, mins))
    assert np.array_equal(results[0][0], results[1][0])
    assert np.array_equal(results[0][1], results[1][1])
    sums, mins = results[0]
    assert_consistent(sums, mins, tree_size(n))


@given(leaves=float_leaves(), data=st.data())
def test_set_one_and_fix_paths_compiled_equal_uncompiled(leaves, data):
    n = leaves.shape[0]
    i = data.draw(st.integers(0, n - 1))
    v = data.draw(st.floats(0, 1e6))
    out = []
    for f in (tree_set_one, py(tree_set_one)):
        sums, mins, size = build(leaves)
        f(sums, mins, size, i, v)
        out.append((sums, mins))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    assert_consistent(out[0][0], out[0][1], tree_size(n))
    # fix_paths after raw leaf writes, both speeds.
    k = data.draw(st.integers(0, n + 8))
    idx = np.array(data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k)), np.int64)
    out = []
    for f in (tree_fix_paths, py(tree_fix_paths)):
        sums, mins, size = build(leaves)
        sums[size + idx] = 1.5
        mins[size + idx] = 1.5
        f(sums, mins, size, size + idx)
        out.append((sums, mins))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    assert_consistent(out[0][0], out[0][1], tree_size(n))


@given(leaves=int_leaves(), data=st.data())
def test_find_matches_cumsum_searchsorted_oracle(leaves, data):
    """Integer leaves make every prefix sum exact, so the oracle must agree exactly,
    including queries that sit on an interval boundary or at the total."""
    total = float(leaves.sum())
    k = data.draw(st.integers(1, 40))
    q = data.draw(
        st.lists(
            st.one_of(
                st.integers(0, int(total)).map(float),  # boundaries and the total itself
                st.integers(0, 2 * int(total) - 1).map(lambda x: x / 2.0),
                st.floats(0.0, total, exclude_max=True),
            ),
            min_size=k,
            max_size=k,
        )
    )
    q = np.array(q)
    sums, mins, size = build(leaves)
    out_c = np.empty(k, np.int64)
    out_p = np.empty(k, np.int64)
    tree_find(sums, size, q, out_c)
    py(tree_find)(sums, size, q.copy(), out_p)
    assert np.array_equal(out_c, out_p)
    assert np.array_equal(out_c, oracle_find(leaves, q))
    assert np.all(leaves[out_c] > 0)
    # tree_descend (the in-place variant used by sampling) agrees too.
    qq = q.copy()
    out_d = np.empty(k, np.int64)
    py(tree_descend)(sums, size, qq, out_d)
    assert np.array_equal(out_d, out_c)


@given(leaves=float_leaves(), data=st.data())
def test_find_float_leaves_lands_on_positive_leaf_in_its_interval(leaves, data):
    n = leaves.shape[0]
    tree = SumTree(n)
    tree.set(np.arange(n), leaves)
    total = tree.total()
    q = np.array(
        data.draw(
            st.lists(
                st.one_of(
                    st.floats(0.0, total, exclude_max=True),
                    st.sampled_from([0.0, total, np.nextafter(total, 0.0), 2.0 * total]),
                ),
                min_size=1,
                max_size=30,
            )
        )
    )
    out = tree.find(q)
    out_p = np.empty(q.shape[0], np.int64)
    py(tree_find)(tree.sums, tree.size, q, out_p)
    assert np.array_equal(out, out_p)
    assert np.all((out >= 0) & (out < n))  # never padding
    assert np.all(leaves[out] > 0)  # never a zero leaf
    last = int(np.flatnonzero(leaves > 0)[-1])
    tol = 1e-9 * total
    for qi, j in zip(q, out, strict=True):
        lo = math.fsum(leaves[:j])
        hi = math.fsum(leaves[: j + 1])
        if qi < total:
            assert lo - tol <= qi <= hi + tol
        else:
            assert j == last


def test_find_top_of_range_goes_to_last_positive_leaf_not_past_it():
    # Non-power-of-two capacity, trailing zeros and padding after the last positive leaf.
    leaves = np.array([0.1, 0.2, 0.0, 0.3, 0.7, 0.0, 0.0])
    tree = SumTree(7)
    tree.set(np.arange(7), leaves)
    total = tree.total()
    q = np.array([np.nextafter(total, 0.0), total, total * (1 + 1e-15), 1e300])
    assert np.array_equal(tree.find(q), [4, 4, 4, 4])
    assert tree.find(np.array([0.0]))[0] == 0
    # A leading zero leaf is skipped at q = 0.
    tree.set([0], [0.0])
    assert tree.find(np.array([0.0]))[0] == 1


def test_query_at_total_reaches_a_last_leaf_lighter_than_one_ulp_of_the_total():
    # Regression (found by Hypothesis): the last positive leaf's mass (5.5e-12) is below one
    # ulp of the total (3.7e5), so the remainder carried down the tree at q = total was
    # rounded below the mass of the leaf before it and the descent stopped one leaf early.
    leaves = np.array(
        [1.38757499e-07, 2.72844644e-05, 1.76583789e-04, 2.82480459e-07, 1.05447248e00,
         2.36247675e00, 3.18449480e05, 1.91475971e-03, 4.52339213e01, 1.38963740e-12,
         5.66687038e-03, 3.68156703e04, 4.63580925e00, 1.10041979e04, 3.08046774e-05,
         3.74306266e03, 2.25945106e-06, 5.54102936e-12]
    )  # fmt: skip
    tree = SumTree(leaves.shape[0])
    tree.set(np.arange(leaves.shape[0]), leaves)
    q = np.array([tree.total(), 2.0 * tree.total(), 1e300])
    assert np.array_equal(tree.find(q), [17, 17, 17])
    out = np.empty(3, np.int64)
    py(tree_find)(tree.sums, tree.size, q, out)
    assert np.array_equal(out, [17, 17, 17])


def test_capacity_one_and_two():
    t = SumTree(1)
    t.set([0], [2.5])
    assert t.total() == 2.5 and t.min() == 2.5 and t.argmin() == 0
    assert np.array_equal(t.find([0.0, 2.4999, 2.5]), [0, 0, 0])
    t2 = SumTree(2)
    t2.set([1], [1.0])
    assert np.array_equal(t2.find([0.0, 0.5, 1.0]), [1, 1, 1])


@given(leaves=float_leaves(), data=st.data())
def test_argmin_lowest_address_among_set_leaves(leaves, data):
    n = leaves.shape[0]
    m = data.draw(st.integers(1, n))  # only the first m leaves are set
    leaves = leaves.copy()
    if data.draw(st.booleans()):  # force ties
        leaves[:m] = np.round(leaves[:m] % 3)
    tree = SumTree(n)
    tree.set(np.arange(m), leaves[:m])
    expect = int(np.argmin(leaves[:m]))  # np.argmin returns the first minimum
    assert tree.argmin() == expect
    assert py(tree_argmin)(tree.mins, tree.size) == expect
    assert tree.min() == leaves[:m].min()


@given(leaves=float_leaves(), data=st.data())
def test_swap_moves_leaves_in_order_and_keeps_tree_consistent(leaves, data):
    n = leaves.shape[0]
    k = data.draw(st.integers(0, n + 8))
    a = np.array(data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k)), np.int64)
    b = np.array(data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k)), np.int64)
    expect = leaves.copy()
    for i, j in zip(a, b, strict=True):
        expect[i], expect[j] = expect[j], expect[i]
    out = []
    for f in (tree_swap, py(tree_swap)):
        sums, mins, size = build(leaves)
        f(sums, mins, size, a, b)
        out.append((sums, mins))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    size = tree_size(n)
    assert np.array_equal(out[0][0][size : size + n], expect)
    assert_consistent(out[0][0], out[0][1], size)
    tree = SumTree(n)
    tree.set(np.arange(n), leaves)
    tree.swap(a, b)
    assert np.array_equal(tree.leaves, expect)


@given(leaves=float_leaves())
def test_rebuild_compiled_equals_uncompiled_and_is_idempotent(leaves):
    sums, mins, size = build(leaves)
    s2, m2 = sums.copy(), mins.copy()
    py(tree_rebuild)(s2, m2, size)
    assert np.array_equal(sums, s2) and np.array_equal(mins, m2)
    tree = SumTree(leaves.shape[0])
    tree.set(np.arange(leaves.shape[0]), leaves)
    before = tree.sums.copy()
    tree.rebuild()
    assert np.array_equal(before, tree.sums)  # path recompute == full rebuild, bit for bit


@given(leaves=float_leaves(), data=st.data())
def test_sum_only_mode_matches_sum_of_full_tree(leaves, data):
    """With an empty ``mins`` only the sum tree is kept, with identical sums."""
    n = leaves.shape[0]
    k = data.draw(st.integers(0, n + 8))
    idx = np.array(data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k)), np.int64)
    val = np.array(data.draw(st.lists(st.floats(0, 1e3), min_size=k, max_size=k)))
    full = build(leaves, True)
    lean = build(leaves, False)
    for sums, mins, size in (full, lean):
        tree_set(sums, mins, size, idx, val)
        tree_swap(sums, mins, size, idx[::-1].copy(), idx)
        if k:
            tree_set_one(sums, mins, size, int(idx[0]), 0.5)
    assert np.array_equal(full[0], lean[0])
    assert lean[1].shape == (0,)


def test_sumtree_rejects_bad_input_and_stays_unchanged():
    with pytest.raises(ValueError, match="capacity"):
        SumTree(0)
    with pytest.raises(TypeError, match="capacity"):
        SumTree(2.0)
    with pytest.raises(TypeError, match="capacity"):
        SumTree(True)
    t = SumTree(5)
    with pytest.raises(ValueError, match="find"):
        t.find([0.0])
    with pytest.raises(ValueError, match="argmin"):
        t.argmin()
    t.set([0, 1], [1.0, 2.0])
    before = t.sums.copy(), t.mins.copy()
    bad_calls = [
        (ValueError, lambda: t.set([5], [1.0])),
        (ValueError, lambda: t.set([-1], [1.0])),
        (TypeError, lambda: t.set([0.5], [1.0])),
        (ValueError, lambda: t.set([0, 1], [1.0])),
        (ValueError, lambda: t.set([0], [np.nan])),
        (ValueError, lambda: t.set([0], [np.inf])),
        (ValueError, lambda: t.set([0], [-1.0])),
        (ValueError, lambda: t.find([np.nan])),
        (ValueError, lambda: t.find([-1.0])),
        (ValueError, lambda: t.swap([0], [0, 1])),
        (ValueError, lambda: t.swap([0], [7])),
        (ValueError, lambda: t.get([9])),
    ]
    for exc, call in bad_calls:
        with pytest.raises(exc):
            call()
        assert np.array_equal(t.sums, before[0]) and np.array_equal(t.mins, before[1])
    with pytest.raises(ValueError):
        t.leaves[0] = 3.0  # read-only view
    assert np.array_equal(t.get([1, 0]), [2.0, 1.0])
    assert t.nbytes == 2 * 2 * 8 * 8
