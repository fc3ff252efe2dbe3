"""PrioritizedReplay: paper semantics (Eqs. (6)–(8), Alg. 1 l. 3, 11, 14–16), validation,
swaps, replacement policies, the β schedule, and a χ² test of the sampling frequencies."""

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.replay.config import ReplayConfig
from refcla.replay.per import (
    Batch,
    BetaSchedule,
    PrioritizedReplay,
    replay_sample,
    replay_swap_rows,
    replay_update,
    replay_write,
)
from refcla.replay.sumtree import tree_size


def py(kernel):
    return getattr(kernel, "py_func", kernel)


def filled(n, capacity=None, obs_dim=3, act_dim=2, seed=0, **kw):
    """A buffer with n transitions whose obs[0] is the write number."""
    r = PrioritizedReplay(capacity or n, obs_dim, act_dim, **kw)
    rng = np.random.default_rng(seed)
    for i in range(n):
        o = rng.normal(size=obs_dim)
        o[0] = i
        r.add(o, rng.normal(size=act_dim), float(i), o + 1.0, i % 3 == 0)
    return r


def spow(x, a):
    """Element-wise x**a with the scalar (libm) pow the kernels use; NumPy's vectorised
    power may differ in the last bit."""
    return np.array([float(v) ** a for v in x])


def snapshot(r):
    """Everything a call could change: every attribute, arrays copied."""
    d = {}
    for k, v in vars(r).items():
        if k == "lifetime":
            continue
        if k == "tree":
            d[k] = (v.sums.copy(), v.mins.copy())
            continue
        d[k] = v.copy() if isinstance(v, np.ndarray) else v
    if r.lifetime is not None:
        lt = r.lifetime
        d["lifetime"] = (lt.birth.copy(), lt.swaps.copy(), lt.lifetimes(), lt.swap_counts())
    return d


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert np.array_equal(a[k], b[k]), k
        elif isinstance(a[k], tuple):
            for x, y in zip(a[k], b[k], strict=True):
                assert np.array_equal(x, y), k
        else:
            assert a[k] == b[k], k


# --------------------------------------------------------------------------- kernels
@st.composite
def buffer_state(draw):
    n = draw(st.integers(1, 40))
    size = tree_size(n)
    masses = np.array(draw(st.lists(st.floats(1e-6, 1e3), min_size=n, max_size=n)))
    sums = np.zeros(2 * size)
    mins = np.full(2 * size, np.inf)
    sums[size : size + n] = masses
    mins[size : size + n] = masses
    from refcla.replay.sumtree import tree_rebuild

    tree_rebuild(sums, mins, size)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    store = (
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 2)),
        rng.normal(size=n),
        rng.normal(size=(n, 3)),
        rng.random(n) < 0.5,
    )
    return n, size, sums, mins, masses, store


@pytest.mark.kernel
@given(
    state=buffer_state(),
    u=st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=1, max_size=20),
    beta=st.floats(0.0, 1.0),
    global_norm=st.booleans(),
)
def test_replay_sample_compiled_equals_uncompiled(state, u, beta, global_norm):
    n, size, sums, mins, masses, store = state
    u = np.array(u)
    K = u.shape[0]
    outs = []
    for f in (replay_sample, py(replay_sample)):
        out = (
            np.empty(K, np.int64),
            np.empty(K),
            np.empty(K),
            np.empty((K, 3)),
            np.empty((K, 2)),
            np.empty(K),
            np.empty((K, 3)),
            np.empty(K, np.bool_),
        )
        code = f(sums, mins, size, u, beta, global_norm, *store, *out)
        assert code == 0
        outs.append(out)
    for x, y in zip(*outs, strict=True):
        assert np.array_equal(x, y)
    idx, w, prob = outs[0][:3]
    assert np.all((idx >= 0) & (idx < n))
    assert np.array_equal(outs[0][3], store[0][idx])
    assert np.array_equal(outs[0][7], store[4][idx])
    assert np.allclose(prob, masses[idx] / sums[1], rtol=1e-14)
    # A uniform outside [0, 1) is rejected before anything is written.
    bad = u.copy()
    bad[-1] = 1.0
    out = tuple(np.zeros_like(o) for o in outs[0])
    assert py(replay_sample)(sums, mins, size, bad, beta, global_norm, *store, *out) == 1
    assert all(not np.any(o) for o in out)


@pytest.mark.kernel
@given(
    state=buffer_state(),
    data=st.data(),
    alpha=st.sampled_from([0.0, 0.6, 1.0, 2.0]),
    with_min=st.booleans(),
)
def test_replay_update_compiled_equals_uncompiled(state, data, alpha, with_min):
    n, size, sums, mins, masses, store = state
    k = data.draw(st.integers(0, 2 * n))
    idx = np.array(data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k)), np.int64)
    td = np.array(data.draw(st.lists(st.floats(-1e3, 1e3), min_size=k, max_size=k)))
    if k and data.draw(st.booleans()):  # sometimes an invalid entry
        where = data.draw(st.integers(0, k - 1))
        if data.draw(st.booleans()):
            td[where] = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        else:
            idx[where] = data.draw(st.sampled_from([-1, n, n + 5]))
    results = []
    for f in (replay_update, py(replay_update)):
        s, m = sums.copy(), (mins.copy() if with_min else np.empty(0))
        p = np.ones(n)
        top = np.ones(1)
        code = f(s, m, size, p, top, alpha, 1e-6, 1e300, n, idx, td)
        results.append((code, s, m, p, top))
    for x, y in zip(*results, strict=True):
        assert np.array_equal(x, y)
    code, s, m, p, top = results[0]
    if code != 0:  # rejected: nothing changed
        assert np.array_equal(s, sums) and np.array_equal(p, np.ones(n)) and top[0] == 1.0
    else:
        last = {int(i): float(d) for i, d in zip(idx, td, strict=True)}  # last occurrence wins
        for i, d in last.items():
            assert p[i] == abs(d) + 1e-6
            assert s[size + i] == (abs(d) + 1e-6) ** alpha
        assert top[0] == max([1.0] + [abs(d) + 1e-6 for d in td])


@pytest.mark.kernel
@given(
    state=buffer_state(),
    pairs=st.lists(st.tuples(st.integers(0, 39), st.integers(0, 39)), max_size=30),
)
def test_replay_swap_rows_compiled_equals_uncompiled_and_model(state, pairs):
    n, size, sums, mins, masses, store = state
    a = np.array([i % n for i, _ in pairs], np.int64)
    b = np.array([j % n for _, j in pairs], np.int64)
    p = masses.copy()
    runs = []
    for f in (replay_swap_rows, py(replay_swap_rows)):
        arrays = [x.copy() for x in store] + [p.copy()]
        f(*arrays, a, b)
        runs.append(arrays)
    for x, y in zip(*runs, strict=True):
        assert np.array_equal(x, y)
    perm = list(range(n))
    for i, j in zip(a, b, strict=True):
        perm[i], perm[j] = perm[j], perm[i]
    for x, orig in zip(runs[0], list(store) + [p], strict=True):
        assert np.array_equal(x, orig[perm])


@pytest.mark.kernel
@given(
    state=buffer_state(),
    data=st.data(),
    dtype=st.sampled_from([np.float64, np.float32]),
    alpha=st.sampled_from([0.0, 0.6, 1.0]),
)
def test_replay_write_compiled_equals_uncompiled(state, data, dtype, alpha):
    n, size, sums, mins, masses, store = state
    addr = data.draw(st.integers(0, n - 1))
    special = st.sampled_from([np.nan, np.inf, -np.inf, 3.5e38, -1e39])
    vals = st.one_of(st.floats(-1e3, 1e3), st.floats(-1e39, 1e39), special)
    o = np.array(data.draw(st.lists(vals, min_size=3, max_size=3)))
    a = np.array(data.draw(st.lists(vals, min_size=2, max_size=2)))
    o2 = np.array(data.draw(st.lists(vals, min_size=3, max_size=3)))
    r = data.draw(vals)
    d = data.draw(st.booleans())
    limit = float(np.finfo(dtype).max)
    runs = []
    for f in (replay_write, py(replay_write)):
        arrays = [x.astype(dtype) if x.dtype.kind == "f" else x.copy() for x in store]
        p, s, m, top = masses.copy(), sums.copy(), mins.copy(), np.array([2.5])
        code = f(*arrays, p, s, m, size, top, alpha, limit, addr, o, a, r, o2, d)
        runs.append([code, *arrays, p, s, m])
    for x, y in zip(*runs, strict=True):
        assert np.array_equal(x, y)
    code = runs[0][0]
    values = [o, a, np.array([r]), o2]
    bad = [not np.all(np.abs(v) <= limit) for v in values]
    if any(bad):
        assert code == 1 + bad.index(True)
        assert np.array_equal(runs[0][-2], sums)  # nothing written
    else:
        assert code == 0
        assert runs[0][6][addr] == 2.5 and runs[0][7][size + addr] == 2.5**alpha
        assert np.array_equal(runs[0][1][addr], o.astype(dtype)) and runs[0][5][addr] == d


# --------------------------------------------------------------------------- semantics
def test_new_transitions_get_the_historical_max_priority_starting_at_one():
    r = PrioritizedReplay(4, 1, 1, alpha=0.5, epsilon=0.01)
    r.add([0.0], [0.0], 0.0, [0.0], False)
    assert r.priorities()[0] == 1.0  # Alg. 1 l. 3: p_1 = 1
    r.update_priorities(np.array([0]), np.array([-4.0]))  # signed δ: p = |δ| + ε
    assert r.priorities()[0] == 4.01 and r.max_priority == 4.01
    r.add([1.0], [0.0], 0.0, [1.0], False)
    assert r.priorities()[1] == 4.01  # Alg. 1 l. 11: p_t = max_{i<t} p_i
    r.update_priorities(np.array([0, 1]), np.array([0.0, 0.5]))  # all priorities drop
    r.add([2.0], [0.0], 0.0, [2.0], False)
    assert r.priorities()[2] == 4.01  # historical, not current, maximum
    # Duplicates: the first occurrence (9.0) is overwritten but still counts as assigned.
    r.update_priorities(np.array([2, 2]), np.array([9.0, 1.0]))
    assert r.priorities()[2] == 1.01 and r.max_priority == 9.01
    r.add([3.0], [0.0], 0.0, [3.0], False)
    assert r.priorities()[3] == 9.01
    assert np.allclose(r.probabilities(), r.priorities() ** 0.5 / np.sum(r.priorities() ** 0.5))


def test_leaves_hold_p_to_the_alpha():
    r = filled(10, alpha=0.7, epsilon=1e-3)
    td = np.linspace(-2, 3, 10)
    r.update_priorities(np.arange(10), td)
    p = np.abs(td) + 1e-3
    assert np.array_equal(r.priorities(), p)
    leaves = r.tree.sums[r.tree.size : r.tree.size + 10]
    assert np.array_equal(leaves, spow(p, 0.7))  # scalar pow, as the kernel computes it
    assert np.allclose(r.probabilities(), p**0.7 / np.sum(p**0.7), rtol=1e-14)
    assert r.probabilities().sum() == pytest.approx(1.0)


def test_write_pointer_is_the_next_address_and_wraps():
    r = PrioritizedReplay(3, 1, 1)
    assert (r.write_pointer, r.size, r.steps) == (0, 0, 0)
    addrs = [r.add([i], [0], 0, [i], False) for i in range(7)]
    assert addrs == [0, 1, 2, 0, 1, 2, 0]
    assert (r.write_pointer, r.size, r.steps) == (1, 3, 7)
    assert np.array_equal(r.get([0, 1, 2]).obs[:, 0], [6, 4, 5])


def test_stratified_sampling_one_per_equal_mass_stratum():
    """α = 1 and half-integer priorities make every prefix sum exact: the k-th index
    must be the oracle's leaf for q_k = (k + u_k) · total / K, inside stratum k."""
    r = filled(13, alpha=1.0, epsilon=0.5)
    td = np.array([0, 3, 0, 7, 1, 0, 2, 5, 0, 0, 4, 1, 6], dtype=float)
    r.update_priorities(np.arange(13), td)
    m = td + 0.5
    total = m.sum()
    c = np.cumsum(m)
    rng = np.random.default_rng(3)
    for K in (1, 5, 13, 40):
        u = rng.random(K)
        u[0] = 0.0
        u[-1] = np.nextafter(1.0, 0.0)
        b = r.sample_from_uniforms(u, 0.5)
        q = (np.arange(K) + u) * total / K
        assert np.array_equal(b.indices, np.minimum(np.searchsorted(c, q, side="right"), 12))
        lo = np.concatenate([[0.0], c])[b.indices]
        assert np.all(lo <= q) and np.all(q < c[b.indices] + 1e-12)
        assert np.all((q >= np.arange(K) * total / K) & (q <= (np.arange(K) + 1) * total / K))
        assert np.all(np.diff(b.indices) >= 0)  # strata are ordered by address
    b = r.sample(13, np.random.default_rng(0), 0.4)
    again = r.sample_from_uniforms(np.random.default_rng(0).random(13), 0.4)
    assert np.array_equal(b.indices, again.indices)
    assert np.array_equal(b.weights, again.weights)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_is_weights_eq8_batch_and_global(dtype):
    rng = np.random.default_rng(1)
    n, K, alpha = 30, 16, 0.6
    for norm in ("batch", "global"):
        r = filled(n, capacity=40, alpha=alpha, weight_norm=norm, dtype=dtype)
        r.update_priorities(np.arange(n), rng.normal(size=n) * 3)
        for beta in (0.0, 0.4, 1.0):
            b = r.sample(K, rng, beta)
            P = r.probabilities()
            assert np.allclose(b.probabilities, P[b.indices], rtol=1e-14)
            w = (n * P[b.indices]) ** (-beta)  # Eq. (8) with N = size = 30, not capacity
            w_max = w.max() if norm == "batch" else ((n * P.min()) ** (-beta))
            assert b.weights.dtype == dtype
            assert np.allclose(b.weights, w / w_max, rtol=1e-5 if dtype == np.float32 else 1e-12)
            assert b.weights.max() <= 1.0
            if norm == "batch":
                assert b.weights.max() == 1.0


def test_alpha_zero_is_uniform_with_unit_weights():
    r = filled(7, alpha=0.0)
    r.update_priorities(np.arange(7), np.arange(7.0) * 10)
    assert np.array_equal(r.tree.leaves[:7], np.ones(7))  # 0**0 = 1 never occurs
    assert np.array_equal(r.probabilities(), np.full(7, 1 / 7))
    for norm in ("batch", "global"):
        r2 = filled(7, alpha=0.0, weight_norm=norm)
        b = r2.sample(20, np.random.default_rng(0), 0.7)
        assert np.array_equal(b.weights, np.ones(20))


def test_get_returns_the_stored_rows():
    r = filled(5)
    b = r.get(np.array([4, 0, 4]))
    assert isinstance(b, Batch)
    assert np.array_equal(b.obs[:, 0], [4, 0, 4])
    assert np.array_equal(b.rew, [4.0, 0.0, 4.0])
    assert np.array_equal(b.done, [False, True, False])
    assert np.array_equal(b.next_obs, b.obs + 1)
    assert np.array_equal(b.weights, np.ones(3))
    assert np.allclose(b.probabilities, r.probabilities()[[4, 0, 4]])
    assert r.get(np.array([], dtype=np.int64)).obs.shape == (0, 3)


def test_apply_swaps_moves_everything_of_the_experience_in_order():
    r = filled(5)
    r.update_priorities(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    before = {i: r.get([i]) for i in range(5)}
    p_before = r.priorities()
    births = r.lifetime.birth.copy()
    r.swap_experiences(np.array([0, 0, 3], np.int64), np.array([1, 2, 3], np.int64))
    perm = [2, 0, 1, 3, 4]  # (0,1) then (0,2); (3,3) changes nothing
    for addr, src in enumerate(perm):
        got = r.get([addr])
        for field in ("obs", "act", "rew", "next_obs", "done"):
            assert np.array_equal(getattr(got, field), getattr(before[src], field))
    assert np.array_equal(r.priorities(), p_before[perm])
    leaves = r.tree.sums[r.tree.size : r.tree.size + 5]
    assert np.array_equal(leaves, spow(p_before, 0.6)[perm])
    assert np.array_equal(r.lifetime.birth, births[perm])
    assert np.array_equal(r.lifetime.swaps, [1, 1, 2, 0, 0])  # the experience born at 1 moved twice
    r.tree.sums[1:] = r.tree.sums[1:]  # tree still consistent:
    left = np.arange(2, 2 * r.tree.size, 2)
    assert np.array_equal(r.tree.sums[1 : r.tree.size], r.tree.sums[left] + r.tree.sums[left + 1])


def test_replace_smallest_overwrites_the_minimum_once_full():
    r = PrioritizedReplay(4, 1, 1, replacement="smallest", alpha=1.0, epsilon=0.5)
    assert [r.add([i], [0], 0, [i], False) for i in range(4)] == [0, 1, 2, 3]
    assert r.write_pointer == 0  # all equal: lowest address
    r.update_priorities(np.arange(4), np.array([3.0, 1.0, 2.0, 1.0]))
    assert r.write_pointer == 1  # tie between 1 and 3: lowest address
    assert r.add([9], [0], 0, [9], False) == 1
    assert r.priorities()[1] == 3.5  # new transition gets the historical max
    assert r.write_pointer == 3
    assert r.add([8], [0], 0, [8], False) == 3
    assert r.lifetime.lifetimes().tolist() == [3, 2]  # born at steps 1 and 3


def test_float32_storage():
    r = filled(6, dtype=np.float32)
    assert r._obs.dtype == np.float32 and r._p.dtype == np.float64
    b = r.sample(4, np.random.default_rng(0), 0.4)
    assert b.obs.dtype == np.float32 and b.weights.dtype == np.float32
    snap = snapshot(r)
    with pytest.raises(ValueError, match="obs"):
        r.add([1e39, 0, 0], [0, 0], 0, [0, 0, 0], False)  # finite in float64, inf in float32
    assert_same(snap, snapshot(r))


def test_capacity_one():
    r = PrioritizedReplay(1, 1, 1)
    for i in range(3):
        assert r.add([i], [0], 0, [i], False) == 0
    b = r.sample(5, np.random.default_rng(0), 1.0)
    assert np.array_equal(b.indices, np.zeros(5)) and np.array_equal(b.weights, np.ones(5))
    assert r.lifetime.lifetimes().tolist() == [1, 1]


def test_nbytes_counts_storage_and_trees():
    r = PrioritizedReplay(1000, 11, 1)
    size = 1024
    storage = 1000 * (11 + 1 + 1 + 11) * 8 + 1000 * 1 + 1000 * 8
    assert r.nbytes == storage + 2 * size * 8  # sum tree only (batch norm, FIFO)
    g = PrioritizedReplay(1000, 11, 1, weight_norm="global")
    assert g.nbytes == storage + 2 * 2 * size * 8
    f = PrioritizedReplay(1000, 11, 1, dtype=np.float32)
    assert f.nbytes == 1000 * 24 * 4 + 1000 + 8000 + 2 * size * 8


def test_pickle_round_trip_continues_identically():
    r = filled(20, capacity=25)
    r.update_priorities(np.arange(20), np.linspace(-1, 1, 20))
    clone = pickle.loads(pickle.dumps(r))
    assert_same(snapshot(r), snapshot(clone))
    a = r.sample(8, np.random.default_rng(5), 0.5)
    b = clone.sample(8, np.random.default_rng(5), 0.5)
    assert np.array_equal(a.indices, b.indices) and np.array_equal(a.weights, b.weights)
    # The clone's kernels still write into the clone's own arrays.
    for buf in (r, clone):
        buf.add([7.0, 7.0, 7.0], [1.0, 1.0], 7.0, [8.0, 8.0, 8.0], True)
        buf.update_priorities(np.array([3]), np.array([9.0]))
    assert_same(snapshot(r), snapshot(clone))
    assert clone.get([20]).rew[0] == 7.0 and clone.priorities()[3] == 9.0 + clone.epsilon


def test_plain_per_is_not_a_segmented_buffer():
    import warnings

    from refcla.replay import ClassifiedReplay
    from refcla.replay.protocols import ReplayBuffer, SegmentedReplay

    r = filled(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the protocol check reads no deprecated stub
        assert isinstance(r, ReplayBuffer) and not isinstance(r, SegmentedReplay)
    assert not hasattr(r, "segmentation_due") and not hasattr(r, "segment")
    cla = ClassifiedReplay(8, 3, 2)
    assert isinstance(cla, SegmentedReplay)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, exc, name",
    [
        (dict(capacity=0), ValueError, "capacity"),
        (dict(capacity=-3), ValueError, "capacity"),
        (dict(capacity=2.0), TypeError, "capacity"),
        (dict(capacity=True), TypeError, "capacity"),
        (dict(obs_dim=0), ValueError, "obs_dim"),
        (dict(act_dim="1"), TypeError, "act_dim"),
        (dict(alpha=-0.1), ValueError, "alpha"),
        (dict(alpha=float("nan")), ValueError, "alpha"),
        (dict(alpha="0.6"), TypeError, "alpha"),
        (dict(epsilon=0.0), ValueError, "epsilon"),
        (dict(epsilon=-1e-6), ValueError, "epsilon"),
        (dict(epsilon=float("inf")), ValueError, "epsilon"),
        (dict(dtype=np.int32), ValueError, "dtype"),
        (dict(dtype="not a dtype"), ValueError, "dtype"),
        (dict(dtype=object()), TypeError, "dtype"),
        (dict(weight_norm="max"), ValueError, "weight_norm"),
        (dict(replacement="lifo"), ValueError, "replacement"),
        (dict(track_lifetimes=1), TypeError, "track_lifetimes"),
    ],
)
def test_constructor_rejects(kwargs, exc, name):
    args = dict(capacity=4, obs_dim=2, act_dim=1) | kwargs
    with pytest.raises(exc, match=name):
        PrioritizedReplay(**args)


GOOD = ([0.0, 1.0, 2.0], [0.0, 1.0], 0.5, [1.0, 2.0, 3.0], False)


@pytest.mark.parametrize(
    "pos, value, exc",
    [
        (0, [0.0, 1.0], ValueError),
        (0, [[0.0, 1.0, 2.0]], ValueError),
        (0, ["a", "b", "c"], TypeError),
        (0, [1j, 0, 0], TypeError),
        (0, [np.nan, 0, 0], ValueError),
        (0, [np.inf, 0, 0], ValueError),
        (0, [True, False, True], TypeError),
        (1, [0.0], ValueError),
        (1, [np.nan, 0.0], ValueError),
        (2, [1.0, 2.0], ValueError),
        (2, np.nan, ValueError),
        (2, "1", TypeError),
        (3, [0.0, 1.0, 2.0, 3.0], ValueError),
        (3, [0.0, -np.inf, 2.0], ValueError),
        (4, 2, TypeError),
        (4, 0.5, TypeError),
        (4, "yes", TypeError),
        (4, None, TypeError),
    ],
)
def test_add_rejects_and_leaves_buffer_unchanged(pos, value, exc):
    r = filled(3, capacity=4)
    names = ("obs", "act", "rew", "next_obs", "done")
    snap = snapshot(r)
    args = list(GOOD)
    args[pos] = value
    with pytest.raises(exc, match=names[pos]):
        r.add(*args)
    assert_same(snap, snapshot(r))
    assert r.add(*GOOD) == 3  # the good transition still goes where it should
    r.add(GOOD[0], GOOD[1], np.float32(1), GOOD[3], np.bool_(True))
    r.add(np.arange(3), [1, 2], 3, GOOD[3], 1)  # integers are real numbers; 0/1 done


def test_sample_rejects_and_takes_no_draw():
    r = filled(5)
    bad = [
        (dict(batch_size=0), ValueError, "batch_size"),
        (dict(batch_size=-2), ValueError, "batch_size"),
        (dict(batch_size=2.0), TypeError, "batch_size"),
        (dict(batch_size=True), TypeError, "batch_size"),
        (dict(rng=np.random.RandomState(0)), TypeError, "rng"),
        (dict(rng=0), TypeError, "rng"),
        (dict(rng=None), TypeError, "rng"),
        (dict(beta=-0.1), ValueError, "beta"),
        (dict(beta=1.1), ValueError, "beta"),
        (dict(beta=float("nan")), ValueError, "beta"),
        (dict(beta="0.4"), TypeError, "beta"),
    ]
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    snap = snapshot(r)
    for kw, exc, name in bad:
        args = dict(batch_size=4, rng=rng, beta=0.4) | kw
        with pytest.raises(exc, match=name):
            r.sample(**args)
        assert rng.bit_generator.state == state
        assert_same(snap, snapshot(r))
    with pytest.raises(ValueError, match="empty"):
        PrioritizedReplay(3, 1, 1).sample(2, rng, 0.4)
    assert rng.bit_generator.state == state
    assert r.sample(np.int64(3), rng, np.float32(0.5)).indices.shape == (3,)


@pytest.mark.parametrize(
    "u, exc",
    [
        ([0.5, 1.0], ValueError),
        ([-0.1], ValueError),
        ([np.nan], ValueError),
        ([[0.5]], ValueError),
        ([], ValueError),
        (["a"], TypeError),
    ],
)
def test_sample_from_uniforms_rejects(u, exc):
    r = filled(4)
    with pytest.raises(exc, match="uniforms"):
        r.sample_from_uniforms(np.array(u), 0.4)
    with pytest.raises(ValueError, match="empty"):
        PrioritizedReplay(3, 1, 1).sample_from_uniforms([0.5], 0.4)


@pytest.mark.parametrize(
    "indices, td, exc, match",
    [
        ([0, 1], [np.nan, 1.0], ValueError, "td_errors"),
        ([0, 1], [1.0, np.inf], ValueError, "td_errors"),
        ([0, 1], [1.0, -np.inf], ValueError, "td_errors"),
        ([0, 5], [1.0, 1.0], ValueError, "indices"),  # 5 is beyond size 5: not live
        ([0, 7], [1.0, 1.0], ValueError, "indices"),
        ([-1, 0], [1.0, 1.0], ValueError, "indices"),
        (np.array([0, 2**63 + 1], np.uint64), [1.0, 1.0], ValueError, "indices"),
        ([0.0, 1.0], [1.0, 1.0], TypeError, "indices"),
        ([True, False], [1.0, 1.0], TypeError, "indices"),
        ([0, 1], ["a", "b"], TypeError, "td_errors"),
        ([0, 1], [1.0], ValueError, "equal length"),
        ([[0, 1]], [[1.0, 2.0]], ValueError, "1-D"),
        ([0], [1e300], ValueError, "mass"),  # (1e300)**2 overflows
    ],
)
def test_update_rejects_and_leaves_buffer_unchanged(indices, td, exc, match):
    r = filled(5, capacity=8, alpha=2.0, weight_norm="global")
    r.update_priorities(np.arange(5), np.arange(5.0))
    snap = snapshot(r)
    with pytest.raises(exc, match=match):
        r.update_priorities(np.asarray(indices), np.asarray(td))
    assert_same(snap, snapshot(r))


def test_update_accepts_lists_other_int_dtypes_and_empty():
    r = filled(5)
    r.update_priorities([0, 1], [0.5, -0.5])
    r.update_priorities(np.array([2], np.int32), np.array([1], np.int16))
    r.update_priorities(np.array([3], np.uint8), np.array([0.25], np.float32))
    r.update_priorities(np.array([], np.int64), np.array([]))
    assert np.allclose(r.priorities()[:4], [0.5, 0.5, 1.0, 0.25], atol=2e-6)


def test_get_and_swaps_reject_bad_addresses():
    r = filled(4, capacity=6)
    snap = snapshot(r)
    for call, exc in [
        (lambda: r.get([4]), ValueError),
        (lambda: r.get([-1]), ValueError),
        (lambda: r.get([0.0]), TypeError),
        (lambda: r.get([[0]]), ValueError),
        (lambda: r.swap_experiences([0], [4]), ValueError),
        (lambda: r.swap_experiences([0, 1], [2]), ValueError),
    ]:
        with pytest.raises(exc):
            call()
        assert_same(snap, snapshot(r))


# --------------------------------------------------------------------------- β schedule
def test_beta_schedule_starts_increments_per_batch_and_caps():
    s = BetaSchedule()
    assert s.value(0) == 0.4 and s.current == 0.4
    assert [s.step() for _ in range(3)] == [0.4, 0.4 + 6.666e-6, 0.4 + 2 * 6.666e-6]
    assert s.n_batches == 3
    assert s.value(90_009) < 1.0 and s.value(90_010) == 1.0
    assert s.value(10**9) == 1.0  # never overshoots
    flat = BetaSchedule(0.4, 0.0, 0.4)
    assert flat.value(10**6) == 0.4


@pytest.mark.parametrize(
    "kw, exc, name",
    [
        (dict(beta0=-0.1), ValueError, r"beta0 must be a finite real number in \[0, 1\]"),
        (dict(beta0=1.5), ValueError, r"beta0 .* in \[0, 1\]"),
        (dict(end=1.5), ValueError, r"end .* in \[0.4, 1\]"),
        (dict(beta0=0.6, end=0.5), ValueError, r"end .* in \[0.6, 1\]"),
        (dict(beta_increment=-1e-6), ValueError, "beta_increment .* >= 0"),
        (dict(beta_increment=float("nan")), ValueError, "beta_increment .* >= 0"),
        (dict(beta0="0.4"), TypeError, "beta0"),
    ],
)
def test_beta_schedule_rejects(kw, exc, name):
    with pytest.raises(exc, match=name):
        BetaSchedule(**kw)


def test_beta_schedule_old_keywords_warn_and_mean_the_same():
    with pytest.warns(DeprecationWarning, match="beta0"):
        old = BetaSchedule(start=0.5, end=0.9)
    with pytest.warns(DeprecationWarning, match="beta_increment"):
        old2 = BetaSchedule(increment=1e-3)
    assert (old.beta0, old.end, old.start) == (0.5, 0.9, 0.5)
    assert old2.beta_increment == old2.increment == 1e-3
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="beta0"):
        BetaSchedule(start=1.5)
    assert BetaSchedule.from_config(ReplayConfig(beta0=0.3, beta_increment=0.1)).value(2) == 0.5


def test_beta_value_rejects_bad_counts():
    s = BetaSchedule()
    with pytest.raises(ValueError, match="n_batches"):
        s.value(-1)
    with pytest.raises(TypeError, match="n_batches"):
        s.value(1.5)


# --------------------------------------------------------------------------- χ² test
def chi2_sf(x: float, df: int) -> float:
    """Upper tail of the χ² distribution (Wilson–Hilferty cube-root normal approximation,
    accurate to a few per cent of the p-value for df >= 10 in the range used here)."""
    z = ((x / df) ** (1 / 3) - (1 - 2 / (9 * df))) / math.sqrt(2 / (9 * df))
    return 0.5 * math.erfc(z / math.sqrt(2))


def chi2(counts, probs):
    expected = probs * counts.sum()
    return float(np.sum((counts - expected) ** 2 / expected))


@pytest.mark.parametrize("K", [1, 64])
def test_chi_square_sampling_frequencies_match_p_alpha(K):
    """Counts over many mini-batches against P(j) = p^α / Σ p^α at significance 1e-3.

    K = 1 is plain inverse-CDF sampling, so the counts are multinomial and the χ²
    statistic has its textbook distribution. Stratified sampling (K = 64) has a smaller
    variance than multinomial, which makes the same test conservative. The seed is
    fixed, so the outcome is deterministic. The test has power: the same counts are
    rejected against the wrong distribution p / Σ p (α mixed up)."""
    n, alpha = 40, 0.6
    r = filled(n, capacity=50, alpha=alpha)
    rng = np.random.default_rng(2024)
    td = np.exp(rng.normal(size=n))  # priorities spread over about a decade
    r.update_priorities(np.arange(n), td)
    draws = 120_000
    counts = np.zeros(n)
    for _ in range(draws // K):
        np.add.at(counts, r.sample(K, rng, 0.4).indices, 1)
    p = np.abs(td) + r.epsilon
    target = p**alpha / np.sum(p**alpha)
    assert np.allclose(r.probabilities(), target)
    assert chi2_sf(chi2(counts, target), n - 1) > 1e-3
    assert chi2_sf(chi2(counts, p / p.sum()), n - 1) < 1e-3


# --------------------------------------------------------------------------- caching
def test_numba_cache_is_written_then_loaded_by_a_fresh_process(tmp_path):
    """cache=True: a second process loads the compiled sampling kernel instead of
    compiling it (issue 2: compile time is paid once, not per run)."""
    import os
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from refcla import replay\n"
        "r = replay.PrioritizedReplay(5, 2, 1)\n"
        "r.add([0, 0], [0], 0, [0, 0], False)\n"
        "r.sample(3, np.random.default_rng(0), 0.4)\n"
        "s = replay.replay_sample.stats\n"
        "print(len(s.cache_hits), len(s.cache_misses))\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("NUMBA_DISABLE_JIT", None)
    runs = [
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout.split()
        for _ in range(2)
    ]
    assert runs[0] == ["0", "1"]  # first process compiles and writes the cache
    assert runs[1] == ["1", "0"]  # the next one loads it
