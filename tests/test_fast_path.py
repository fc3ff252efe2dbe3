"""The replay fast path: ``sample_into`` into a reused ``SampleBuffer``, and the Trainer on it.

``sample_into`` must give the same batches as ``sample`` and leave the generator in the
same state, for PER and ClassifiedReplay, float64 and float32, compiled and (the tests
marked ``kernel``, which CI also runs with ``NUMBA_DISABLE_JIT=1``) as plain Python; and a
short training run on it must give the bits of the same run on ``sample`` (decision FP1).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from refcla.replay import make_replay
from refcla.replay.fast import SampleBuffer
from refcla.replay.per import PrioritizedReplay

FIELDS = ("indices", "weights", "obs", "act", "rew", "next_obs", "done", "probabilities")


def assert_same_batch(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.shape == y.shape, f
        assert np.array_equal(x, y), f


def assert_same_state(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, dict):
            assert_same_state(x, y)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), k
        else:
            assert x == y, k


# --------------------------------------------------------------------------- buffers
def _filled(scheme: str, dtype, n: int = 60, seed: int = 0):
    """A buffer driven by a fixed stream: full, one pass of priorities."""
    g = np.random.default_rng(seed)
    r = make_replay(scheme, n, 3, 2, dtype=dtype)
    for i in range(n):
        r.add(g.normal(size=3), g.normal(size=2), float(g.normal()), g.normal(size=3), i % 5 == 0)
        if getattr(r, "segmentation_due", False):
            r.segment(lambda o, *_: np.abs(o[:, 0]) + 0.1)
    r.update_priorities(np.arange(n), g.normal(size=n))
    return r


def _drive(r, draw, steps: int, seed: int):
    """Cycles of draw / update / add as a training loop does; returns copies of batches."""
    g = np.random.default_rng(seed)
    batches = []
    for s in range(steps):
        b = draw(r, min(1.0, 0.4 + 0.005 * s))
        batches.append(dataclasses.replace(b, **{f: getattr(b, f).copy() for f in FIELDS}))
        r.update_priorities(b.indices, g.normal(size=b.indices.shape[0]))
        r.add(g.normal(size=3), g.normal(size=2), float(g.normal()), g.normal(size=3), False)
        if getattr(r, "segmentation_due", False):
            r.segment(lambda o, *_: np.abs(o[:, 1]) + 0.2)
    return batches


@pytest.mark.kernel
@pytest.mark.parametrize("scheme", ["per", "per+cla", "uniform", "per+smallest"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_sample_into_is_bit_identical_to_sample(scheme, dtype):
    """Same batches, same buffer state, same generator state, over a run with swaps."""
    ra, rb = _filled(scheme, dtype), _filled(scheme, dtype)
    ga, gb = np.random.default_rng(7), np.random.default_rng(7)
    out = rb.sample_buffer(8)
    seen = []

    def fast(r, beta):
        b = r.sample_into(out, gb, beta)
        seen.append(b)
        return b

    safe = _drive(ra, lambda r, beta: r.sample(8, ga, beta), 150, 11)
    quick = _drive(rb, fast, 150, 11)
    for a, b in zip(safe, quick, strict=True):
        assert_same_batch(a, b)
    assert ga.bit_generator.state == gb.bit_generator.state
    assert_same_state(ra.state_dict(), rb.state_dict())
    assert all(b is out.batch for b in seen)  # the reused batch, every time
    if scheme == "per+cla":
        assert ra.segmented and ra.counters["swaps"] > 0  # the swaps were exercised


@pytest.mark.kernel
@pytest.mark.parametrize("scheme", ["per", "per+cla"])
def test_sample_into_uncompiled_gives_the_compiled_bits(scheme, monkeypatch):
    """The fast path through the kernel's plain-Python twin (``py_func``): same bits."""
    import refcla.replay.per as per

    kernel = per.replay_sample
    plain = getattr(kernel, "py_func", kernel)
    for dtype in (np.float64, np.float32):
        ra, rb = _filled(scheme, dtype), _filled(scheme, dtype)
        oa, ob = ra.sample_buffer(8), rb.sample_buffer(8)
        ga, gb = np.random.default_rng(5), np.random.default_rng(5)
        compiled = _drive(ra, lambda r, beta, o=oa, g=ga: r.sample_into(o, g, beta), 40, 2)
        monkeypatch.setattr(per, "replay_sample", plain)
        uncompiled = _drive(rb, lambda r, beta, o=ob, g=gb: r.sample_into(o, g, beta), 40, 2)
        monkeypatch.setattr(per, "replay_sample", kernel)
        for a, b in zip(compiled, uncompiled, strict=True):
            assert_same_batch(a, b)
        assert_same_state(ra.state_dict(), rb.state_dict())


@pytest.mark.kernel
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_sample_into_from_uniforms_equals_sample_from_uniforms(dtype):
    r = _filled("per+cla", dtype)
    out = r.sample_buffer(16)
    u = np.random.default_rng(2).random(16)
    out.uniforms[:] = u
    assert_same_batch(r.sample_from_uniforms(u, 0.7), r.sample_into_from_uniforms(out, 0.7))
    out.uniforms[3] = 1.0
    before = {f: getattr(out.batch, f).copy() for f in FIELDS if f != "probabilities"}
    with pytest.raises(ValueError, match=r"uniforms must lie in \[0, 1\)"):
        r.sample_into_from_uniforms(out, 0.7)
    for f, x in before.items():
        assert np.array_equal(getattr(out.batch, f), x), f


@pytest.mark.kernel
def test_sample_buffer_arrays_are_contiguous_views_of_the_right_shapes():
    r = PrioritizedReplay(10, 4, 2, dtype=np.float32)
    out = r.sample_buffer(5)
    b = out.batch
    shapes = {"indices": (5,), "weights": (5,), "obs": (5, 4), "act": (5, 2), "rew": (5,)}
    shapes.update(next_obs=(5, 4), done=(5,), probabilities=(5,))
    dtypes = dict(indices=np.int64, done=np.bool_, probabilities=np.float64)
    for f, shape in shapes.items():
        x = getattr(b, f)
        assert x.shape == shape and x.flags.c_contiguous, f
        assert x.dtype == dtypes.get(f, np.float32), f
    assert np.shares_memory(out.uniforms, b.probabilities) is False
    assert repr(out) == "SampleBuffer(batch_size=5, obs_dim=4, act_dim=2, dtype=float32)"


def test_sample_buffer_arrays_cannot_be_replaced():
    """The kernel writes K entries into them: a replaced array of another length would
    be written out of bounds, so the attributes are read-only."""
    out = SampleBuffer(4, 3, 2)
    for name in ("uniforms", "arrays", "batch", "spec", "batch_size"):
        with pytest.raises(AttributeError):
            setattr(out, name, np.zeros(100))
    with pytest.raises(AttributeError):
        out.extra = 1  # __slots__


def test_sample_into_rejects_bad_calls_and_changes_nothing():
    r = _filled("per", np.float64)
    g = np.random.default_rng(1)
    state, gstate = r.state_dict(), g.bit_generator.state
    out = r.sample_buffer(4)
    before = out.batch.obs.copy()
    bad = [
        ((object(), g, 0.4), TypeError, "out must be a SampleBuffer"),
        ((SampleBuffer(4, 3, 2, np.float32), g, 0.4), ValueError, "dtype=float32"),
        ((SampleBuffer(4, 2, 2), g, 0.4), ValueError, "obs_dim=2"),
        ((out, g, 1.5), ValueError, "beta"),
        ((out, g, "0.4"), TypeError, "beta"),
        ((out, np.random.RandomState(0), 0.4), TypeError, "rng must be a numpy.random.Generator"),
    ]
    for args, exc, msg in bad:
        with pytest.raises(exc, match=msg):
            r.sample_into(*args)
    assert g.bit_generator.state == gstate
    assert_same_state(state, r.state_dict())
    assert np.array_equal(out.batch.obs, before)
    empty = PrioritizedReplay(5, 3, 2)
    with pytest.raises(ValueError, match="empty buffer"):
        empty.sample_into(empty.sample_buffer(4), g, 0.4)
    assert g.bit_generator.state == gstate
    with pytest.raises(ValueError, match="batch_size"):
        r.sample_buffer(0)


def test_sample_into_accepts_an_int_beta_and_a_foreign_equal_buffer():
    r = _filled("per", np.float64)
    ga, gb = np.random.default_rng(4), np.random.default_rng(4)
    out = SampleBuffer(6, 3, 2)  # built directly, not by r.sample_buffer
    assert_same_batch(r.sample(6, ga, 1.0), r.sample_into(out, gb, 1))


# --------------------------------------------------------------------------- Trainer
def test_trainer_on_the_fast_path_gives_the_bits_of_the_safe_path(tmp_path):
    """A short per+cla run with Trainer._update on sample_into and on sample: same bits."""
    from refcla.run.train import TrainConfig, Trainer

    class SafeTrainer(Trainer):
        def _update(self, exploring: bool) -> None:  # the code before FP1
            beta = self.beta.step()
            batch = self.replay.sample(self.config.batch_size, self.sample_rng, beta)
            td = self.agent.update(batch, batch.weights)
            if exploring:
                self.replay.update_priorities(batch.indices, td)
            else:
                self.replay.update_priorities_no_swap(batch.indices, td)
            self.n_updates += 1

    cfg = TrainConfig.flat(
        task="inverted_pendulum",
        scheme="per+cla",
        capacity=200,
        steps=900,
        warmup=150,
        batch_size=16,
        hidden=(16, 16),
        eval_every=450,
        eval_episodes=1,
        checkpoint_every=10**6,
        explore_until=700,
        seed=5,
    )
    fast, safe = Trainer(cfg), SafeTrainer(cfg)
    calls = []
    original = fast.replay.sample_into

    def counting(*args):
        calls.append(1)
        return original(*args)

    fast.replay.sample_into = counting
    a, b = fast.run(tmp_path / "fast"), safe.run(tmp_path / "safe")
    assert len(calls) == fast.n_updates > 0
    timing = ("wall", "time", "per_s")
    same = [k for k in a if not any(t in k for t in timing)]
    assert a.keys() == b.keys() and len(same) > 10
    assert {k: a[k] for k in same} == {k: b[k] for k in same}
    for name in ("episodes.csv", "eval.csv"):
        assert (tmp_path / "fast" / name).read_bytes() == (tmp_path / "safe" / name).read_bytes()
    assert_same_state(fast.agent.state_dict(), safe.agent.state_dict())
    assert_same_state(fast.replay.state_dict(), safe.replay.state_dict())
    assert fast.sample_rng.bit_generator.state == safe.sample_rng.bit_generator.state
    assert fast.log.episodes == safe.log.episodes and fast.log.evals == safe.log.evals
