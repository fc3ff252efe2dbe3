"""Stateful property test: PrioritizedReplay against a plain-Python model.

Hypothesis drives random sequences of add / sample / update / invalid update / swap on
the real buffer and on a model made of Python lists, and checks after every step that
the two agree: stored rows, priorities p, leaves p**α, the tree's internal nodes, the
historical maximum, write pointer κ, size, steps and the lifetime records.
"""

import math

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from refcla.replay.per import PrioritizedReplay

OBS, ACT = 2, 1
reals = st.floats(-1e3, 1e3, allow_nan=False)
unit = st.floats(0.0, 1.0, exclude_max=True)


class ReplayModel(RuleBasedStateMachine):
    @initialize(
        capacity=st.integers(1, 12),
        alpha=st.sampled_from([0.0, 0.6, 1.0, 1.7]),
        epsilon=st.sampled_from([1e-6, 0.01]),
        weight_norm=st.sampled_from(["batch", "global"]),
        replacement=st.sampled_from(["fifo", "smallest"]),
        dtype=st.sampled_from([np.float64, np.float32]),
    )
    def init(self, capacity, alpha, epsilon, weight_norm, replacement, dtype):
        self.r = PrioritizedReplay(
            capacity,
            OBS,
            ACT,
            alpha=alpha,
            epsilon=epsilon,
            dtype=dtype,
            weight_norm=weight_norm,
            replacement=replacement,
        )
        self.n = capacity
        self.alpha, self.eps, self.dtype = alpha, epsilon, dtype
        self.norm, self.replacement = weight_norm, replacement
        self.rows = [None] * capacity  # (obs, act, rew, next_obs, done) in storage dtype
        self.p = [0.0] * capacity
        self.max_p = 1.0  # Alg. 1 l. 3
        self.size = 0
        self.wp = 0
        self.steps = 0
        self.birth = [-1] * capacity
        self.swaps = [0] * capacity
        self.records = []  # (lifetime, birth, overwrite step, swaps)

    # ------------------------------------------------------------------ model helpers
    def mass(self, j):
        return self.p[j] ** self.alpha if j < self.size else 0.0

    def masses(self):
        return [self.mass(j) for j in range(self.size)]

    def model_write_pointer(self):
        if self.replacement == "smallest" and self.size == self.n:
            m = self.masses()
            return m.index(min(m))  # lowest address on ties
        return self.wp

    # ------------------------------------------------------------------ rules
    @rule(
        obs=st.lists(reals, min_size=OBS, max_size=OBS),
        act=st.lists(reals, min_size=ACT, max_size=ACT),
        rew=reals,
        nxt=st.lists(reals, min_size=OBS, max_size=OBS),
        done=st.booleans(),
    )
    def add(self, obs, act, rew, nxt, done):
        addr = self.model_write_pointer()
        assert self.r.add(obs, act, rew, nxt, done) == addr
        dt = self.dtype
        self.rows[addr] = (
            np.array(obs, dt),
            np.array(act, dt),
            dt(rew),
            np.array(nxt, dt),
            bool(done),
        )
        self.p[addr] = self.max_p  # Alg. 1 l. 11
        if self.birth[addr] >= 0:
            b = self.birth[addr]
            self.records.append((self.steps - b, b, self.steps, self.swaps[addr]))
        self.birth[addr] = self.steps
        self.swaps[addr] = 0
        self.steps += 1
        self.size = min(self.size + 1, self.n)
        self.wp = self.size % self.n if self.replacement == "smallest" else (addr + 1) % self.n

    @precondition(lambda self: self.size > 0)
    @rule(u=st.lists(unit, min_size=1, max_size=12), beta=st.floats(0.0, 1.0))
    def sample(self, u, beta):
        b = self.r.sample_from_uniforms(np.array(u), beta)
        K = len(u)
        m = self.masses()
        total = float(self.r.tree.sums[1])
        assert total == pytest.approx(math.fsum(m), rel=1e-12)
        prefix = [math.fsum(m[:j]) for j in range(self.size + 1)]
        tol = 1e-9 * total
        for k, j in enumerate(b.indices):
            assert 0 <= j < self.size and m[j] > 0
            q = (k + u[k]) * total / K
            assert prefix[j] - tol <= q <= prefix[j + 1] + tol
            obs, act, rew, nxt, done = self.rows[j]
            assert np.array_equal(b.obs[k], obs) and np.array_equal(b.act[k], act)
            assert b.rew[k] == rew and np.array_equal(b.next_obs[k], nxt) and b.done[k] == done
        P = np.array([m[j] / total for j in b.indices])
        assert np.allclose(b.probabilities, P, rtol=1e-12)
        w = (self.size * P) ** (-beta)  # Eq. (8)
        w_max = w.max() if self.norm == "batch" else (self.size * min(m) / total) ** (-beta)
        rtol = 1e-5 if self.dtype == np.float32 else 1e-9
        assert np.allclose(b.weights, w / w_max, rtol=rtol, atol=0)

    @precondition(lambda self: self.size > 0)
    @rule(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 12), beta=st.floats(0.0, 1.0))
    def sample_with_rng(self, seed, k, beta):
        a = self.r.sample(k, np.random.default_rng(seed), beta)
        b = self.r.sample_from_uniforms(np.random.default_rng(seed).random(k), beta)
        assert np.array_equal(a.indices, b.indices) and np.array_equal(a.weights, b.weights)

    @precondition(lambda self: self.size > 0)
    @rule(data=st.data())
    def update(self, data):
        k = data.draw(st.integers(0, 2 * self.size))
        idx = data.draw(st.lists(st.integers(0, self.size - 1), min_size=k, max_size=k))
        td = data.draw(st.lists(st.floats(-50.0, 50.0), min_size=k, max_size=k))
        self.r.update_priorities(np.array(idx, np.int64), np.array(td, np.float64))
        for j, d in zip(idx, td, strict=True):  # sequential: last occurrence wins
            self.p[j] = abs(d) + self.eps
            self.max_p = max(self.max_p, self.p[j])

    @precondition(lambda self: self.size > 0)
    @rule(data=st.data())
    def invalid_update(self, data):
        k = data.draw(st.integers(1, 5))
        idx = data.draw(st.lists(st.integers(0, self.size - 1), min_size=k, max_size=k))
        td = data.draw(st.lists(st.floats(-5.0, 5.0), min_size=k, max_size=k))
        where = data.draw(st.integers(0, k - 1))
        kind = data.draw(st.sampled_from(["nan", "inf", "index", "negative"]))
        if kind == "nan":
            td[where] = math.nan
        elif kind == "inf":
            td[where] = -math.inf
        elif kind == "index":
            idx[where] = self.size + data.draw(st.integers(0, 3))
        else:
            idx[where] = -1
        with pytest.raises(ValueError):
            self.r.update_priorities(np.array(idx, np.int64), np.array(td))

    @precondition(lambda self: self.size > 0)
    @rule(data=st.data())
    def swap(self, data):
        k = data.draw(st.integers(0, 6))
        pair = st.tuples(st.integers(0, self.size - 1), st.integers(0, self.size - 1))
        pairs = data.draw(st.lists(pair, min_size=k, max_size=k))
        a = np.array([i for i, _ in pairs], np.int64)
        b = np.array([j for _, j in pairs], np.int64)
        self.r.swap_experiences(a, b)
        for i, j in pairs:
            if i == j:
                continue
            self.rows[i], self.rows[j] = self.rows[j], self.rows[i]
            self.p[i], self.p[j] = self.p[j], self.p[i]
            self.birth[i], self.birth[j] = self.birth[j], self.birth[i]
            self.swaps[i], self.swaps[j] = self.swaps[j] + 1, self.swaps[i] + 1

    # ------------------------------------------------------------------ invariants
    @invariant()
    def counters_agree(self):
        assert self.r.size == self.size
        assert self.r.steps == self.steps
        assert self.r.capacity == self.n
        assert self.r.write_pointer == self.model_write_pointer()
        assert self.r.max_priority == self.max_p

    @invariant()
    def priorities_and_leaves_agree(self):
        assert self.r.priorities().tolist() == self.p[: self.size]
        size = self.r.tree.size
        leaves = self.r.tree.sums[size : 2 * size]
        assert leaves.tolist() == [self.mass(j) for j in range(size)]  # padding holds 0
        left = np.arange(2, 2 * size, 2)
        sums = self.r.tree.sums
        assert np.array_equal(sums[1:size], sums[left] + sums[left + 1])  # drift policy
        mins = self.r.tree.mins
        if self.norm == "global" or self.replacement == "smallest":
            assert np.array_equal(mins[1:size], np.minimum(mins[left], mins[left + 1]))
            expect = [self.mass(j) if j < self.size else math.inf for j in range(size)]
            assert mins[size:].tolist() == expect
        else:
            assert mins.shape == (0,)
        if self.size:
            P = self.r.probabilities()
            assert np.allclose(P, np.array(self.masses()) / math.fsum(self.masses()))

    @invariant()
    def rows_agree(self):
        if self.size == 0:
            return
        b = self.r.get(np.arange(self.size))
        for j in range(self.size):
            obs, act, rew, nxt, done = self.rows[j]
            assert np.array_equal(b.obs[j], obs) and np.array_equal(b.act[j], act)
            assert b.rew[j] == rew and np.array_equal(b.next_obs[j], nxt) and b.done[j] == done

    @invariant()
    def lifetimes_agree(self):
        lt = self.r.lifetime
        assert lt.birth.tolist() == self.birth and lt.swaps.tolist() == self.swaps
        rec = list(zip(*self.records, strict=True)) if self.records else [[], [], [], []]
        assert lt.lifetimes().tolist() == list(rec[0])
        assert lt.births().tolist() == list(rec[1])
        assert lt.overwrite_steps().tolist() == list(rec[2])
        assert lt.swap_counts().tolist() == list(rec[3])


ReplayModel.TestCase.settings = settings(stateful_step_count=30)
TestReplayModel = ReplayModel.TestCase
