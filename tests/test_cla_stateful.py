"""ClassifiedReplay against a plain-Python model, over random operation sequences.

The model (``Model``) stores experience ids in a list and runs Alg. 1 l. 13–18 one
sample at a time with the reference Alg. 2 / Alg. 3 of ``_cla_model``. The state
machine applies every add, sample + update, direct update and segmentation to both and
checks, after each step, that they agree and that the invariants of issue 3 hold:
the frozen region is never touched, swaps only permute experiences (nothing duplicated
or lost but the overwritten one), lifetimes are >= 1 and add up with the writes, and
f = 1 means no swap and every lifetime N.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from _cla_model import classify, segmentation, swap_one
from hypothesis import given, note
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from refcla.replay import cla
from refcla.replay.cla import ClassifiedReplay

EPS = 1e-6
td_values = st.one_of(
    st.sampled_from([0.0, 0.5, 1.0, -1.0, 3.0]), st.floats(-20.0, 20.0, allow_nan=False)
)


class Model:
    """The buffer as lists; Alg. 1 l. 13–18 sequentially, following each experience."""

    def __init__(self, N, S, C, phi, f):
        self.N, self.S, self.C = N, S, C
        self.n = max(1, math.floor(phi * N + 0.5))
        self.F = math.floor(N * f + 0.5)
        self.ids = [None] * N
        self.p = [0.0] * N
        self.birth = [-1] * N
        self.nswaps = [0] * N
        self.kappa = self.size = self.steps = 0
        self.max_p = 1.0
        self.due = self.segmented = False
        self.lb = [math.inf] * S
        self.lists = [[] for _ in range(S)]
        self.s_ptr = [0] * S
        self.lifetimes, self.overwritten = [], []
        self.records = []
        self.swaps = 0

    def add(self):
        a = self.kappa
        if self.ids[a] is not None:
            self.lifetimes.append(self.steps - self.birth[a])
            self.overwritten.append(self.ids[a])
        self.ids[a], self.p[a], self.birth[a], self.nswaps[a] = (
            self.steps,
            self.max_p,
            self.steps,
            0,
        )
        self.steps += 1
        self.size = min(self.size + 1, self.N)
        self.kappa = (a + 1) % self.N
        self.due = self.due or a == self.N - 1

    def set_p(self, a, td):
        self.p[a] = abs(td) + EPS
        self.max_p = max(self.max_p, self.p[a])

    def update(self, indices, tds):
        exps = [self.ids[a] for a in indices]
        if not self.segmented:
            for a, d in zip(indices, tds, strict=True):
                self.set_p(a, d)
            return
        N, F = self.N, self.F
        watch = (self.kappa + F) % N if F < N else None
        watched = self.ids[watch] if watch is not None else None
        cause = 0
        for e, d in zip(exps, tds, strict=True):
            a = self.ids.index(e)  # where the sampled experience is now
            self.set_p(a, d)  # Alg. 1 l. 16
            b, _, _, code = swap_one(a, abs(d), self.lb, self.lists, self.s_ptr, self.kappa, F, N)
            if code != 1:
                continue
            if cause == 0 and watched in (self.ids[a], self.ids[b]):
                cause = 1 if self.ids[a] == watched else 2
            for arr in (self.ids, self.p, self.birth, self.nswaps):
                arr[a], arr[b] = arr[b], arr[a]
            self.nswaps[a] += 1
            self.nswaps[b] += 1
            self.swaps += 1
        if watch is not None:
            where = self.ids.index(watched)
            seg = classify(max(self.p[where] - EPS, 0.0), self.lb)
            self.records.append((self.steps, watch, cause, seg))

    def segment(self, tds):
        N, n = self.N, self.n
        fresh = [(self.kappa - n + j) % N for j in range(n)]
        values = [max(x - EPS, 0.0) for x in self.p]
        for a, d in zip(fresh, tds, strict=True):
            values[a] = abs(d)
        _, self.lb, self.lists = segmentation(values, n, self.kappa, self.S, self.C)
        self.s_ptr = [0] * self.S
        self.segmented, self.due = True, False

    def frozen(self):
        return {(self.kappa + j) % self.N for j in range(self.F)}


def transition(i):
    return np.array([float(i), 0.0]), np.array([0.0]), 0.0, np.array([0.0, float(i)]), False


class ClassifiedReplayMachine(RuleBasedStateMachine):
    @initialize(
        N=st.integers(1, 12),
        S=st.integers(1, 5),
        C=st.sampled_from([0.5, 1.0, 2.5]),
        phi=st.sampled_from([1.0, 0.5, 0.3]),
        f=st.sampled_from([0.0, 0.2, 0.5, 1.0]) | st.floats(0.0, 1.0),
    )
    def setup(self, N, S, C, phi, f):
        self.real = ClassifiedReplay(
            N, 2, 1, alpha=0.6, epsilon=EPS, n_segments=S, tanh_c=C, phi=phi, frozen_fraction=f
        )
        self.model = Model(N, S, C, phi, f)
        self.f = f

    @rule()
    def add(self):
        addr = self.real.add(*transition(self.model.steps))
        assert addr == self.model.kappa
        self.model.add()

    def _update(self, indices, tds):
        frozen = self.model.frozen()
        before = set(self.real.get(np.arange(self.real.size)).obs[:, 0].tolist())
        self.real.update_priorities(np.array(indices, dtype=np.int64), np.array(tds))
        self.model.update(indices, tds)
        if self.real.segmented:
            last = self.real.last_batch()
            touched = set(last["swap_a"].tolist()) | set(last["swap_b"].tolist())
            assert not touched & frozen, "a swap touched the frozen region"
        after = self.real.get(np.arange(self.real.size)).obs[:, 0].tolist()
        assert set(after) == before  # a swap moves experiences, never copies or drops them

    @precondition(lambda self: self.real.size > 0)
    @rule(data=st.data())
    def sample_and_update(self, data):
        K = data.draw(st.integers(1, 8))
        u = data.draw(st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=K, max_size=K))
        batch = self.real.sample_from_uniforms(np.array(u), 0.5)
        ids = [self.model.ids[a] for a in batch.indices.tolist()]
        assert batch.obs[:, 0].tolist() == ids
        tds = data.draw(st.lists(td_values, min_size=K, max_size=K))
        self._update(batch.indices.tolist(), tds)

    @precondition(lambda self: self.real.size > 0)
    @rule(data=st.data())
    def update_anywhere(self, data):
        K = data.draw(st.integers(0, 6))
        idx = data.draw(st.lists(st.integers(0, self.real.size - 1), min_size=K, max_size=K))
        tds = data.draw(st.lists(td_values, min_size=K, max_size=K))
        self._update(idx, tds)

    @precondition(lambda self: self.real.size == self.real.capacity)
    @rule(data=st.data(), when_due=st.booleans())
    def segment(self, data, when_due):
        if when_due and not self.real.segmentation_due:
            return
        tds = data.draw(st.lists(td_values, min_size=self.model.n, max_size=self.model.n))
        seen = []

        def td_fn(obs, act, rew, next_obs, done):
            seen.append(obs[:, 0].tolist())
            return np.array(tds)

        self.real.segment(td_fn)
        self.model.segment(tds)
        N, n, k = self.model.N, self.model.n, self.model.kappa
        assert seen == [[self.model.ids[(k - n + j) % N] for j in range(n)]]  # oldest first

    # ------------------------------------------------------------------ invariants
    @invariant()
    def agrees_with_model(self):
        real, model = self.real, self.model
        assert (real.write_pointer, real.size, real.steps) == (model.kappa, model.size, model.steps)
        assert real.segmentation_due == model.due and real.segmented == model.segmented
        ids = real.get(np.arange(real.size)).obs[:, 0].astype(int).tolist()
        assert ids == model.ids[: real.size]
        assert real.priorities().tolist() == model.p[: real.size]
        assert real.max_priority == model.max_p
        if model.segmented:
            assert real.lower_bounds.tolist() == model.lb
            assert [x.tolist() for x in real.lists()] == model.lists
            assert real.s_ptr.tolist() == model.s_ptr
        assert real.counters["swaps"] == model.swaps
        rec = real.boundary_records()
        keys = ("step", "address", "cause", "segment")
        got = list(zip(*(rec[k].tolist() for k in keys), strict=True))
        assert got == model.records
        lt = real.lifetime
        assert lt.lifetimes().tolist() == model.lifetimes
        assert lt.births().tolist() == model.overwritten  # id == birth step
        assert lt.birth[: real.size].tolist() == model.birth[: real.size]
        assert lt.swaps[: real.size].tolist() == model.nswaps[: real.size]

    @invariant()
    def conservation_and_lifetimes(self):
        real = self.real
        if real.size == 0:
            return
        alive = real.get(np.arange(real.size)).obs[:, 0].astype(int).tolist()
        gone = real.lifetime.births().tolist()
        assert len(set(alive)) == len(alive)  # nothing duplicated
        assert sorted(alive + gone) == list(range(real.steps))  # nothing lost but overwrites
        lifetimes = real.lifetime.lifetimes()
        assert len(lifetimes) == max(0, real.steps - real.capacity)
        assert np.all(lifetimes >= 1)
        # Experience-steps: at each step t, min(t, N) experiences were in the buffer.
        ages = real.steps - real.lifetime.birth[: real.size]
        expected = sum(min(t, real.capacity) for t in range(1, real.steps + 1))
        assert int(lifetimes.sum() + ages.sum()) == expected
        if real.n_frozen == real.capacity:  # f = 1: no swap ever, every lifetime N
            assert real.counters["swaps"] == 0
            assert np.all(lifetimes == real.capacity)


TestClassifiedReplay = ClassifiedReplayMachine.TestCase


# --------------------------------------------------------------------------- batched = sequential


def filled(N, S, f, seed, phi=1.0):
    buf = ClassifiedReplay(N, 2, 1, epsilon=EPS, n_segments=S, frozen_fraction=f, phi=phi)
    for i in range(N + seed % N):
        buf.add(*transition(i))
    rng = np.random.default_rng(seed)
    buf.segment(lambda o, a, r, o2, d: rng.exponential(size=o.shape[0]))
    return buf


@given(
    N=st.integers(2, 30),
    S=st.integers(1, 6),
    f=st.sampled_from([0.0, 0.2, 0.5]),
    seed=st.integers(0, 1000),
    data=st.data(),
)
def test_batched_update_equals_one_sample_at_a_time(N, S, f, seed, data):
    """Decision 9: priorities for the whole batch first, then the swaps in order,
    following each experience, equals Alg. 1 l. 13–18 sample by sample."""
    batched, sequential = filled(N, S, f, seed), filled(N, S, f, seed)
    K = data.draw(st.integers(1, 16))
    idx = data.draw(st.lists(st.integers(0, N - 1), min_size=K, max_size=K))
    tds = data.draw(st.lists(td_values, min_size=K, max_size=K))
    ids = batched.get(np.array(idx)).obs[:, 0].tolist()
    batched.update_priorities(np.array(idx), np.array(tds))
    for e, d in zip(ids, tds, strict=True):  # one sample at a time, where it is now
        now = sequential.get(np.arange(N)).obs[:, 0].tolist().index(e)
        sequential.update_priorities(np.array([now]), np.array([d]))
    note(f"idx={idx} tds={tds}")
    for name in ("obs", "act", "rew", "next_obs", "done"):
        a = getattr(batched.get(np.arange(N)), name)
        b = getattr(sequential.get(np.arange(N)), name)
        assert np.array_equal(a, b)
    assert np.array_equal(batched.priorities(), sequential.priorities())
    assert np.array_equal(batched.probabilities(), sequential.probabilities())
    assert np.array_equal(batched.s_ptr, sequential.s_ptr)
    assert np.array_equal(batched.lifetime.birth, sequential.lifetime.birth)
    assert np.array_equal(batched.lifetime.swaps, sequential.lifetime.swaps)
    cb, cs = batched.counters, sequential.counters
    for key in ("swaps", "frozen_skips", "no_partner", "sample_frozen", "self_swaps"):
        assert cb[key] == cs[key]


def test_golden_follow_the_experience_in_the_buffer():
    # N = 8, S = 2, f = 0.25 (F = 2). The same experience is sampled twice; the second
    # sample acts where the first swap moved it.
    buf = ClassifiedReplay(8, 2, 1, epsilon=EPS, n_segments=2, tanh_c=1.0, frozen_fraction=0.25)
    for i in range(8):
        buf.add(*transition(i))
    buf.segment(lambda o, a, r, o2, d: np.arange(8.0))  # ranks = addresses
    assert buf.write_pointer == 0 and buf.frozen_addresses().tolist() == [0, 1]
    lists = [x.tolist() for x in buf.lists()]
    assert lists == [[0, 1, 2], [3, 4, 5, 6, 7]] and buf.lower_bounds.tolist() == [0.0, 3.0]
    # Sample 0 (address 5, |td| 5 -> s = 1): List_1[0] = 3, swap 5 <-> 3.
    # Sample 1 (the same experience, now at 3; |td| 1 -> s = 0): List_0[0] = 0 and
    #   List_0[1] = 1 are frozen, skip to 2: swap 3 <-> 2.
    buf.update_priorities(np.array([5, 5]), np.array([5.0, -1.0]))
    last = buf.last_batch()
    assert last["address"].tolist() == [5, 3]
    assert last["swap_a"].tolist() == [5, 3] and last["swap_b"].tolist() == [3, 2]
    assert last["frozen_skips"].tolist() == [0, 2]
    assert buf.s_ptr.tolist() == [0, 1]
    ids = buf.get(np.arange(8)).obs[:, 0].astype(int).tolist()
    assert ids == [0, 1, 5, 2, 4, 3, 6, 7]
    assert buf.priorities()[2] == 1.0 + EPS  # the last update of experience 5 moved with it
    assert buf.lifetime.swaps.tolist() == [0, 0, 2, 1, 0, 1, 0, 0]
    # Fig. 4: address kappa + F = 2 held experience 2, moved by the S_Ptr side.
    rec = buf.boundary_records()
    assert rec["address"].tolist() == [2] and rec["cause"].tolist() == [cla.CAUSE_POINTER]


# --------------------------------------------------------------------------- statistics


def test_swap_probability_at_the_frozen_boundary_is_about_2k_over_n():
    """Paper Fig. 4: an experience about to enter the frozen region is swapped with
    probability about 2K/N (13,966 of 265,156 records at N = 1200, K = 32: 5.3%)."""
    N, K, steps = 200, 8, 8000
    rng = np.random.default_rng(2019)
    buf = ClassifiedReplay(N, 1, 1, n_segments=16)
    z = np.zeros(1)
    for _ in range(steps):
        buf.add(z, z, 0.0, z, False)
        if buf.segmentation_due:
            buf.segment(lambda o, a, r, o2, d: rng.exponential(size=o.shape[0]))
        if buf.size >= K:
            b = buf.sample(K, rng, 0.4)
            buf.update_priorities(b.indices, rng.exponential(size=K))
    rec = buf.boundary_records()
    cause = rec["cause"]
    assert len(cause) == steps - N + 1  # one record per mini-batch once segmented
    swapped = np.mean(cause != cla.CAUSE_NONE)
    assert abs(swapped / (2 * K / N) - 1.0) <= 0.25
    # Both causes occur, each about K/N.
    for c in (cla.CAUSE_SAMPLED, cla.CAUSE_POINTER):
        assert abs(np.mean(cause == c) / (K / N) - 1.0) <= 0.5
    assert set(np.unique(rec["segment"])) <= set(range(16))


def test_frozen_everything_means_fifo_lifetimes():
    buf = ClassifiedReplay(10, 1, 1, frozen_fraction=1.0)
    rng = np.random.default_rng(0)
    z = np.zeros(1)
    for _ in range(100):
        buf.add(z, z, 0.0, z, False)
        if buf.segmentation_due:
            buf.segment(lambda o, a, r, o2, d: rng.normal(size=o.shape[0]))
        b = buf.sample(4, rng, 0.4)
        buf.update_priorities(b.indices, rng.normal(size=4))
    assert buf.counters["swaps"] == 0 and buf.counters["no_partner"] > 0
    assert np.all(buf.lifetime.lifetimes() == 10)
    assert len(buf.boundary_records()["cause"]) == 0  # no address lies outside F = N


def test_pickle_round_trip_continues_identically():
    """Checkpoints pickle the buffer: the copy continues bit for bit."""
    a = filled(16, 4, 0.2, seed=7, phi=0.5)
    rng = np.random.default_rng(5)
    b = a.sample(8, rng, 0.4)
    a.update_priorities(b.indices, rng.normal(size=8))
    c = pickle.loads(pickle.dumps(a))
    for buf in (a, c):
        g = np.random.default_rng(11)
        for i in range(40):
            buf.add(*transition(100 + i))
            if buf.segmentation_due:
                buf.segment(lambda o, a_, r, o2, d, g=g: g.normal(size=o.shape[0]))
            batch = buf.sample(8, g, 0.4)
            buf.update_priorities(batch.indices, g.normal(size=8))
    assert np.array_equal(a.get(np.arange(16)).obs, c.get(np.arange(16)).obs)
    assert np.array_equal(a.priorities(), c.priorities())
    assert a.counters == c.counters
    for key, v in a.boundary_records().items():
        assert np.array_equal(v, c.boundary_records()[key])
    assert np.array_equal(a.lifetime.lifetimes(), c.lifetime.lifetimes())


@pytest.mark.parametrize(
    "call",
    [
        lambda b: b.segment(lambda o, a, r, o2, d: np.ones(o.shape[0] + 1)),  # wrong length
        lambda b: b.segment(lambda o, a, r, o2, d: np.full(o.shape[0], np.nan)),  # not finite
        lambda b: b.segment(lambda o, a, r, o2, d: np.array(["x"] * o.shape[0])),  # strings
        lambda b: b.segment("td"),  # not callable
        lambda b: b.update_priorities(np.array([0, 1]), np.array([1.0])),
        lambda b: b.update_priorities(np.array([0, 10]), np.array([1.0, 1.0])),
        lambda b: b.update_priorities(np.array([0]), np.array([np.inf])),
        lambda b: b.update_priorities(np.array([0]), np.array([1.0]), swap=1),
    ],
)
def test_rejected_calls_leave_the_buffer_unchanged(call):
    buf = filled(10, 3, 0.2, seed=3)
    before = pickle.dumps(buf)
    with pytest.raises((ValueError, TypeError)):
        call(buf)
    assert pickle.dumps(buf) == before


@pytest.mark.parametrize(
    "kwargs, exc",
    [
        (dict(n_segments=0), ValueError),
        (dict(n_segments=2.0), TypeError),
        (dict(tanh_c=0.0), ValueError),
        (dict(tanh_c=float("inf")), ValueError),
        (dict(tanh_c="1"), TypeError),
        (dict(phi=0.0), ValueError),
        (dict(phi=1.5), ValueError),
        (dict(frozen_fraction=-0.1), ValueError),
        (dict(frozen_fraction=float("nan")), ValueError),
        (dict(frozen_fraction=True), TypeError),
        (dict(capacity=0), ValueError),
    ],
)
def test_constructor_validates(kwargs, exc):
    args = dict(capacity=10, obs_dim=2, act_dim=1) | kwargs
    with pytest.raises(exc, match=next(iter(kwargs))):
        ClassifiedReplay(**args)


def test_segment_needs_a_full_buffer():
    buf = ClassifiedReplay(4, 2, 1)
    buf.add(*transition(0))
    with pytest.raises(ValueError, match="full buffer"):
        buf.segment(lambda o, a, r, o2, d: np.ones(o.shape[0]))
    assert not buf.segmented


def _segmented_buffer(N=12):
    buf = ClassifiedReplay(N, 2, 1, epsilon=EPS, n_segments=3, frozen_fraction=0.25)
    for i in range(N):
        buf.add(*transition(i))
    buf.segment(lambda o, a, r, o2, d: o[:, 0].copy())
    return buf


def test_a_classified_replay_is_a_prioritized_replay_with_the_segmented_protocol():
    from refcla.replay.per import PrioritizedReplay
    from refcla.replay.protocols import ReplayBuffer, SegmentedReplay

    buf = _segmented_buffer()
    assert isinstance(buf, PrioritizedReplay)
    assert isinstance(buf, ReplayBuffer) and isinstance(buf, SegmentedReplay)
    plain = PrioritizedReplay(4, 2, 1)
    assert isinstance(plain, ReplayBuffer) and not isinstance(plain, SegmentedReplay)


def test_update_without_swaps_sets_priorities_only():
    buf, ref = _segmented_buffer(), _segmented_buffer()
    idx, td = np.array([9, 10, 11], np.int64), np.array([5.0, 0.0, 7.0])
    before = buf.counters
    buf.update_priorities_no_swap(idx, td)
    assert buf.counters == before and np.array_equal(buf.s_ptr, ref.s_ptr)
    ref.update_priorities(idx, td)
    assert ref.counters["classifications"] == before["classifications"] + 3
    p = np.array(ref.priorities())
    assert np.array_equal(np.sort(buf.priorities()), np.sort(p))  # same values, not moved
    with pytest.warns(DeprecationWarning, match="per"):
        view = buf.per
    view.update_priorities(idx, td)  # the 0.1 path: still no swap
    assert buf.counters == before and view.capacity == buf.capacity


def test_old_property_names_warn_and_equal_the_new_ones():
    buf = _segmented_buffer()
    pairs = {
        "segment_lengths": "lengths",
        "segment_pointers": "s_ptr",
        "list_starts": "starts",
        "list_addresses": "flat_lists",
        "segment_of_address": "segment_of",
    }
    for old, new in pairs.items():
        with pytest.warns(DeprecationWarning, match=new):
            assert np.array_equal(getattr(buf, old), getattr(buf, new))
    assert np.array_equal(buf.flat_lists, np.concatenate(buf.lists()))
    with pytest.warns(DeprecationWarning, match="tanh_c"):
        old = ClassifiedReplay(8, 2, 1, C=2.0)
    with pytest.warns(DeprecationWarning, match="tanh_c"):
        assert old.tanh_c == old.C == 2.0
