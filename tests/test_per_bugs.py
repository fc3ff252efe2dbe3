"""One regression test per PER bug that other implementations shipped (GUIDE §6).

Each test is named after the bug it guards against and fails if the bug comes back.
"""

import math

import numpy as np
import pytest

from refcla.replay.per import BetaSchedule, PrioritizedReplay
from refcla.replay.sumtree import SumTree, tree_set


def buffer(n, capacity=None, **kw):
    r = PrioritizedReplay(capacity or n, 2, 1, **kw)
    for i in range(n):
        r.add([i, 0.0], [0.0], 0.0, [i, 1.0], False)
    return r


def test_last_leaf_never_sampled_because_query_ran_over_len_minus_one():
    # All mass on the last leaf (of a non-power-of-two capacity): every draw must hit it.
    r = buffer(7, alpha=1.0, epsilon=1e-9)
    r.update_priorities(np.arange(6), np.zeros(6))
    r.update_priorities(np.array([6]), np.array([1.0]))
    b = r.sample(64, np.random.default_rng(0), 0.4)
    assert np.mean(b.indices == 6) > 0.99
    # With equal masses the last leaf gets its fair share: exactly one draw per stratum.
    r = buffer(7, alpha=0.0)
    b = r.sample(7, np.random.default_rng(1), 0.4)
    assert np.array_equal(b.indices, np.arange(7))


@pytest.mark.parametrize("capacity", [1, 3, 5, 6, 7, 9, 100, 1000, 1023, 1025])
def test_non_power_of_two_capacity_scrambles_leaf_order_or_samples_padding(capacity):
    r = buffer(capacity, alpha=1.0)
    td = np.arange(capacity, dtype=float)
    r.update_priorities(np.arange(capacity), td)
    assert np.array_equal(r.priorities(), td + r.epsilon)  # address j holds its own p
    b = r.get(np.arange(capacity))
    assert np.array_equal(b.obs[:, 0], np.arange(capacity))  # storage order kept too
    u = np.linspace(0.0, 1.0, 257, endpoint=False)
    u[-1] = np.nextafter(1.0, 0.0)
    for K in (1, 64, 257):
        idx = r.sample_from_uniforms(u[:K] if K < 257 else u, 1.0).indices
        assert np.all((idx >= 0) & (idx < capacity))  # no padding leaf
    # Increasing priorities: stratified indices are non-decreasing and end at the top.
    idx = r.sample_from_uniforms(u, 1.0).indices
    assert np.all(np.diff(idx) >= 0) and idx[-1] == capacity - 1


def test_prefix_sum_equal_to_total_or_round_off_returns_index_past_filled_part():
    # Half-filled buffer: the filled part ends at address 4, the padding at 15.
    r = buffer(5, capacity=10, alpha=0.6)
    r.update_priorities(np.arange(5), np.array([0.3, 0.1, 0.7, 0.2, 0.9]))
    u = np.full(64, np.nextafter(1.0, 0.0))  # every query at the top of its stratum
    idx = r.sample_from_uniforms(u, 0.4).indices
    assert np.all(idx < 5) and idx[-1] == 4
    # Directly on the tree: q == total and q == total - 1 ulp.
    t = SumTree(10)
    t.set(np.arange(5), r.probabilities())
    total = t.total()
    assert np.array_equal(t.find([total, np.nextafter(total, 0.0), 2 * total]), [4, 4, 4])
    # Round-off: many tiny leaves after one huge one; the top query stays inside.
    t = SumTree(1000)
    t.set(np.arange(999), np.r_[1e16, np.full(998, 1e-3)])
    assert t.find([np.nextafter(t.total(), 0.0)])[0] <= 998


def test_float_drift_in_incremental_updates_until_a_zero_priority_is_sampled():
    """Drift policy: every parent is recomputed as left + right, never by adding deltas.
    After 10^7 random updates, in mini-batches of 64 as in training, the root equals
    math.fsum of the leaves to 1e-9 relative (in fact to a few ulps), equals a full
    rebuild bit for bit, and a leaf set to zero is never returned."""
    n, k = 1000, 64
    t = SumTree(n)
    rng = np.random.default_rng(7)
    t.set(np.arange(n), rng.random(n))
    block = 1_000_000 // k * k
    for _ in range(10):  # 10 blocks of ~10^6 updates
        idx = rng.integers(0, n, block)
        vals = rng.random(block) * 10.0 ** rng.integers(-6, 6, block)
        for s in range(0, block, k):
            tree_set(t.sums, t.mins, t.size, idx[s : s + k], vals[s : s + k])
    t.set([17, 500, 999], [0.0, 0.0, 0.0])
    leaves = np.array(t.leaves)
    assert t.total() == pytest.approx(math.fsum(leaves), rel=1e-9)
    assert abs(t.total() - math.fsum(leaves)) <= 16 * np.spacing(t.total())
    before = t.sums.copy()
    t.rebuild()
    assert np.array_equal(before, t.sums)
    q = np.sort(rng.random(20_000)) * t.total()
    assert not np.isin(t.find(q), [17, 500, 999]).any()


def test_updates_land_on_slots_that_were_overwritten_after_sampling():
    """Updates are accepted only for live slots [0, size). The training loop samples and
    updates within one step; a write in between is the caller's error. What the buffer
    guarantees: a write after an update gives the new occupant the historical max p,
    so an update meant for the old occupant never sticks to the new one."""
    r = buffer(3, capacity=5)
    with pytest.raises(ValueError, match="indices"):
        r.update_priorities(np.array([3]), np.array([0.5]))  # slot 3 was never written
    b = r.sample(2, np.random.default_rng(0), 0.4)
    r.update_priorities(b.indices, np.full(2, 0.001))
    for i in range(3, 6):  # wraps: overwrites address 0
        r.add([i, 0.0], [0.0], 0.0, [i, 1.0], False)
    assert r.priorities()[0] == r.max_priority == 1.0


def test_a_zero_priority_is_sampled():
    # ε > 0 keeps p = |δ| + ε away from zero, even for δ = 0 (Eq. (6)).
    r = buffer(4, alpha=0.6, epsilon=1e-6)
    r.update_priorities(np.arange(4), np.zeros(4))
    assert np.all(r.probabilities() > 0)
    # A mass that underflows to zero (tiny p, huge α) is rejected, not stored.
    r2 = buffer(4, alpha=100.0, epsilon=1e-6)
    with pytest.raises(ValueError, match="mass"):
        r2.update_priorities(np.array([0]), np.array([0.0]))
    # Zero leaves in the tree itself are never returned by the search.
    t = SumTree(8)
    t.set(np.arange(8), [0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 3.0, 0.0])
    q = np.linspace(0.0, t.total(), 1001)
    assert set(t.find(q).tolist()) == {1, 4, 6}


def test_new_items_get_priority_one_instead_of_the_running_maximum():
    r = buffer(2, capacity=4)
    r.update_priorities(np.array([0, 1]), np.array([5.0, 0.1]))
    r.add([2, 0], [0], 0, [2, 1], False)
    assert r.priorities()[2] == 5.0 + r.epsilon
    r.update_priorities(np.array([0]), np.array([0.0]))  # the maximum is historical
    r.add([3, 0], [0], 0, [3, 1], False)
    assert r.priorities()[3] == 5.0 + r.epsilon


def test_is_weight_mixes_p_alpha_and_p():
    """Global normalisation: w_max = (N · P_min)^(−β) with P_min from the p**α leaves,
    the quantity sampled from. Taking the minimum of p instead changes the result."""
    alpha, beta = 0.5, 1.0
    r = buffer(4, alpha=alpha, weight_norm="global")
    r.update_priorities(np.arange(4), np.array([0.1, 1.0, 4.0, 9.0]))
    p = r.priorities()
    P = p**alpha / np.sum(p**alpha)
    b = r.sample(64, np.random.default_rng(0), beta)
    w = (4 * P[b.indices]) ** (-beta)
    right = w / (4 * P.min()) ** (-beta)
    mixed = w / (4 * p.min() / p.sum()) ** (-beta)  # min on p, not p**α
    assert np.allclose(b.weights, right, rtol=1e-12)
    assert not np.allclose(b.weights, mixed, rtol=1e-3)
    # The global minimum belongs to address 0, which has weight exactly 1 when drawn.
    assert b.weights[b.indices == 0].tolist() == [1.0] * int(np.sum(b.indices == 0))


def test_beta_annealing_overshoots_one_or_never_starts():
    s = BetaSchedule()
    first = s.step()
    second = s.step()
    assert first == 0.4 and second > first  # starts at β0 and moves
    assert max(s.value(n) for n in (90_009, 90_010, 90_011, 10**7)) == 1.0
    r = buffer(3)
    with pytest.raises(ValueError, match="beta"):
        r.sample(2, np.random.default_rng(0), 1.0 + 1e-12)


def test_duplicate_indices_update_the_same_leaf_twice_in_inconsistent_ways():
    """Rule: sequential semantics, the last occurrence wins; leaf, p and tree agree."""
    r = buffer(4, alpha=0.6, weight_norm="global")
    r.update_priorities(np.array([2, 1, 2, 2]), np.array([3.0, 0.5, -7.0, 0.25]))
    p = r.priorities()
    assert p[2] == 0.25 + r.epsilon and p[1] == 0.5 + r.epsilon
    leaves = r.tree.sums[r.tree.size : r.tree.size + 4]
    assert leaves[2] == p[2] ** 0.6
    assert r.tree.mins[1] == min(float(x) ** 0.6 for x in p)
    assert r.tree.sums[1] == pytest.approx(math.fsum(float(x) ** 0.6 for x in p), rel=1e-15)
    assert r.max_priority == 7.0 + r.epsilon  # every occurrence was assigned in turn
