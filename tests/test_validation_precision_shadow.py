"""validation/precision_shadow.py: the shadows see the master's batches and only those."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from refcla.run.config import TrainConfig

VALIDATION = Path(__file__).resolve().parents[1] / "validation"


@pytest.fixture()
def shadow(monkeypatch):
    monkeypatch.syspath_prepend(str(VALIDATION))
    sys.modules.pop("precision_shadow", None)
    import precision_shadow

    return precision_shadow


def _config(**kw) -> TrainConfig:
    base = TrainConfig(
        task="inverted_pendulum",
        scheme="per+cla",
        capacity=200,
        steps=1_300,
        warmup=1_000,
        eval_every=5_000,
        checkpoint_every=0,
    )
    return dataclasses.replace(base, **kw)


def test_rows_cover_every_pair_at_every_record(shadow):
    rows = shadow.run_seed(_config(), every=100)
    updates = sorted({r["update"] for r in rows})
    assert updates == [100, 200, 300]
    for u in updates:
        assert sorted(r["pair"] for r in rows if r["update"] == u) == sorted(
            f"{a}-{b}" for a, b in shadow.PAIRS
        )
    # The float32 shadow really is float32: it differs from the float64 shadows.
    last = {r["pair"]: r for r in rows if r["update"] == 300}
    assert last["cast64-float32"]["critic_distance"] > 0
    assert last["master-cast64"]["critic_distance"] > 0


def test_shadows_started_from_the_master_stay_with_it_without_rounding(shadow, monkeypatch):
    # With the initial rounding made the identity, cast64 is the master bit for bit: the
    # shadows get exactly the master's batches and weights, in the master's order.
    exact = shadow._shadow
    monkeypatch.setattr(shadow, "_shadow", lambda m, dtype: exact(m, dtype, round_start=False))
    rows = shadow.run_seed(_config(), every=100)
    for r in rows:
        if r["pair"] == "master-cast64":
            assert r["critic_distance"] == 0.0
            assert r["actor_distance"] == 0.0
            assert r["td_distance"] == 0.0


def test_store32_rounding_leaves_float32_values(shadow):
    from refcla.agent import DDPG

    agent = DDPG(4, 1, 3.0, np.random.default_rng(1), hidden=(8, 8))
    agent.critic.params[...] += 1e-12  # not float32-representable any more
    shadow._round_to_float32(agent)
    for net in (agent.actor, agent.critic, agent.actor_target, agent.critic_target):
        np.testing.assert_array_equal(net.params, net.params.astype(np.float32))


def test_a_float32_master_is_refused(shadow):
    with pytest.raises(ValueError, match="float64"):
        shadow.run_seed(_config(dtype="float32"), every=100)
