"""The new-transition priority conventions of PER (R4, CV1) in the implementation."""

from __future__ import annotations

import numpy as np
import pytest

from refcla.replay.cla import ClassifiedReplay
from refcla.replay.config import ReplayConfig
from refcla.replay.per import PrioritizedReplay
from refcla.replay.schemes import make_replay

EPS = 1e-6


def _add(buf, label: float = 0.0) -> int:
    addr = buf.write_pointer
    buf.add(np.array([label]), np.zeros(1), 0.0, np.zeros(1), False)
    return addr


@pytest.mark.parametrize("p1", ["1", "1+eps"])
def test_the_first_priority(p1):
    buf = PrioritizedReplay(4, 1, 1, epsilon=EPS, p1=p1)
    first = 1.0 + EPS if p1 == "1+eps" else 1.0
    assert buf.max_priority == first
    _add(buf)
    assert buf.priorities()[0] == first


def test_current_takes_the_largest_stored_priority_historical_the_largest_ever():
    hist = PrioritizedReplay(3, 1, 1, epsilon=EPS)
    curr = PrioritizedReplay(3, 1, 1, epsilon=EPS, max_priority="current")
    for buf in (hist, curr):
        for _ in range(3):
            _add(buf)
        buf.update_priorities(np.array([0, 1, 2]), np.array([5.0, 0.5, 0.25]))
        buf.update_priorities(np.array([0]), np.array([0.1]))  # the 5 is gone now
    assert hist.max_priority == 5.0 + EPS
    assert curr.max_priority == 0.5 + EPS
    # The write reads the maximum before overwriting: slot 0 (p = 0.1 + eps) is replaced
    # with the largest stored p, which is slot 1's.
    assert _add(curr) == 0 and curr.priorities()[0] == 0.5 + EPS
    assert _add(hist) == 0 and hist.priorities()[0] == 5.0 + EPS
    # The leaf is the new p to the power α.
    np.testing.assert_allclose(curr.tree.leaves[0], (0.5 + EPS) ** 0.6, rtol=0, atol=0)


def test_current_before_any_write_is_p1():
    buf = PrioritizedReplay(3, 1, 1, epsilon=EPS, max_priority="current", p1="1+eps")
    assert buf.max_priority == 1.0 + EPS
    _add(buf)
    assert buf.priorities()[0] == 1.0 + EPS


def test_a_refused_write_leaves_the_current_maximum_alone():
    buf = PrioritizedReplay(3, 1, 1, epsilon=EPS, max_priority="current")
    _add(buf)
    buf.update_priorities(np.array([0]), np.array([0.5]))
    state = buf.state_dict()
    with pytest.raises(ValueError, match="finite"):
        buf.add(np.array([np.nan]), np.zeros(1), 0.0, np.zeros(1), False)
    after = buf.state_dict()
    np.testing.assert_array_equal(after["max_p"], state["max_p"])
    assert buf.size == 1


def test_the_options_reach_every_constructor_and_are_checked():
    cfg = ReplayConfig(max_priority="current", p1="1+eps")
    for buf in (
        make_replay("per", 8, 1, 1, config=cfg),
        make_replay("per+cla", 8, 1, 1, config=cfg),
        make_replay("per", 8, 1, 1, max_priority="current", p1="1+eps"),
        ClassifiedReplay(8, 1, 1, max_priority="current", p1="1+eps"),
    ):
        assert buf.config.max_priority == "current" and buf.config.p1 == "1+eps"
    with pytest.raises(ValueError, match="max_priority"):
        ReplayConfig(max_priority="stored")
    with pytest.raises(ValueError, match="p1"):
        ReplayConfig(p1="2")


def test_checkpoints_record_a_non_default_convention():
    buf = PrioritizedReplay(4, 1, 1, max_priority="current")
    for _ in range(4):
        _add(buf)
    buf.update_priorities(np.arange(4), np.full(4, 0.01))  # every p below 1 now
    state = buf.state_dict()
    assert state["config"]["max_priority"] == "current" and "p1" not in state["config"]
    with pytest.raises(ValueError, match="max_priority"):
        PrioritizedReplay(4, 1, 1).load_state_dict(state)
    again = PrioritizedReplay(4, 1, 1, max_priority="current")
    again.load_state_dict(state)  # a current maximum below 1 is a valid state
    assert again.max_priority == buf.max_priority
    assert "max_priority" not in PrioritizedReplay(4, 1, 1).state_dict()["config"]


def test_the_kit_reference_model_agrees_with_the_implementation():
    """The golden kit's model of the alternatives gives the priorities the buffer gives."""
    from refcla.golden.adapters.refcla_adapter import _NewPriorities

    rng = np.random.default_rng(7)
    for conv in (
        {"max_priority": "current", "p1": "1"},
        {"max_priority": "historical", "p1": "1+eps"},
        {"max_priority": "current", "p1": "1+eps"},
    ):
        model = _NewPriorities(conv, EPS)
        ref = PrioritizedReplay(5, 1, 1, epsilon=EPS)  # refcla's defaults plus the model
        impl = PrioritizedReplay(5, 1, 1, epsilon=EPS, **conv)
        for step in range(40):
            model.add(ref, lambda ref=ref, step=step: _add(ref, step))
            _add(impl, step)
            if step >= 2:
                idx = rng.integers(0, min(step + 1, 5), size=2)
                td = rng.normal(size=2) * rng.choice([0.1, 3.0])
                model.updated(td)
                for b in (ref, impl):
                    b.update_priorities(idx, td)
            np.testing.assert_array_equal(impl.priorities(), ref.priorities(), err_msg=str(conv))
