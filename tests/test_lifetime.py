"""Lifetime tracker: births, lifetimes at overwrite, metadata that moves with swaps."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.replay.lifetime import LifetimeTracker, lifetime_swap, lifetime_write
from refcla.replay.per import PrioritizedReplay

pytestmark = pytest.mark.kernel


def py(kernel):
    return getattr(kernel, "py_func", kernel)


def test_fifo_lifetimes_equal_capacity():
    t = LifetimeTracker(3)
    for step in range(10):
        t.on_write(step % 3, step)
    assert np.array_equal(t.lifetimes(), [3] * 7)
    assert np.array_equal(t.births(), np.arange(7))
    assert np.array_equal(t.overwrite_steps(), np.arange(3, 10))
    assert np.array_equal(t.swap_counts(), [0] * 7)
    assert t.n_records == 7
    assert np.array_equal(t.birth, [9, 7, 8])


def test_swap_moves_birth_and_counts_with_the_experience():
    t = LifetimeTracker(4)
    for step in range(4):
        t.on_write(step, step)
    t.on_swap(np.array([0, 2]), np.array([3, 2]))  # (2, 2) is not a swap
    assert np.array_equal(t.birth, [3, 1, 2, 0])
    assert np.array_equal(t.swaps, [1, 0, 0, 1])
    t.on_write(0, 4)  # overwrites the experience born at step 3, swapped once
    assert np.array_equal(t.lifetimes(), [1])
    assert np.array_equal(t.births(), [3])
    assert np.array_equal(t.swap_counts(), [1])
    assert t.swaps[0] == 0 and t.birth[0] == 4


def test_records_grow_past_initial_allocation():
    t = LifetimeTracker(1)
    for step in range(300):
        t.on_write(0, step)
    assert t.n_records == 299
    assert np.all(t.lifetimes() == 1)
    assert t.nbytes >= 4 * 299 * 8


@given(
    n=st.integers(1, 30),
    pairs=st.lists(st.tuples(st.integers(0, 29), st.integers(0, 29)), max_size=40),
)
def test_lifetime_swap_compiled_equals_uncompiled_and_model(n, pairs):
    a = np.array([i % n for i, _ in pairs], dtype=np.int64)
    b = np.array([j % n for _, j in pairs], dtype=np.int64)
    birth = np.arange(n, dtype=np.int64) * 7
    swaps = np.zeros(n, dtype=np.int64)
    mb, ms = list(birth), list(swaps)
    for i, j in zip(a, b, strict=True):
        if i != j:
            mb[i], mb[j] = mb[j], mb[i]
            ms[i], ms[j] = ms[j] + 1, ms[i] + 1
    b1, s1 = birth.copy(), swaps.copy()
    lifetime_swap(b1, s1, a, b)
    b2, s2 = birth.copy(), swaps.copy()
    py(lifetime_swap)(b2, s2, a, b)
    assert np.array_equal(b1, b2) and np.array_equal(s1, s2)
    assert list(b1) == mb and list(s1) == ms


def test_replay_feeds_the_tracker_and_swaps_move_metadata():
    r = PrioritizedReplay(3, 1, 1)
    for i in range(3):
        r.add([i], [0.0], 0.0, [i], False)
    r.swap_experiences(np.array([0]), np.array([2]))
    assert np.array_equal(r.lifetime.birth, [2, 1, 0])
    r.add([9], [0.0], 0.0, [9], False)  # step 3 overwrites address 0 (born at step 2)
    assert np.array_equal(r.lifetime.lifetimes(), [1])
    assert np.array_equal(r.lifetime.swap_counts(), [1])
    assert PrioritizedReplay(3, 1, 1, track_lifetimes=False).lifetime is None


def test_tracker_validates_capacity():
    with pytest.raises(ValueError, match="capacity"):
        LifetimeTracker(0)
    with pytest.raises(TypeError, match="capacity"):
        LifetimeTracker(1.5)


@given(
    n=st.integers(1, 10),
    writes=st.lists(st.integers(0, 9), max_size=40),
)
def test_lifetime_write_compiled_equals_uncompiled(n, writes):
    states = []
    for f in (lifetime_write, py(lifetime_write)):
        birth = np.full(n, -1, np.int64)
        swaps = np.arange(n, dtype=np.int64)
        rec = np.zeros((4, 64), np.int64)
        count = np.zeros(1, np.int64)
        for step, addr in enumerate(writes):
            f(birth, swaps, rec, count, addr % n, step)
        states.append((birth, swaps, rec, count))
    for x, y in zip(*states, strict=True):
        assert np.array_equal(x, y)
    t = LifetimeTracker(n)
    for step, addr in enumerate(writes):
        t.on_write(addr % n, step)
    assert np.array_equal(t.birth, states[0][0])
    assert t.n_records == states[0][3][0] == len(writes) - len({a % n for a in writes})
