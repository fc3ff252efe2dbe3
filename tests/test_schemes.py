"""The scheme factory: one name, one buffer, everywhere."""

from __future__ import annotations

import numpy as np
import pytest

from refcla import cli
from refcla.replay.cla import ClassifiedReplay
from refcla.replay.per import PrioritizedReplay
from refcla.replay.protocols import ReplayBuffer, SegmentedReplay
from refcla.replay.schemes import SCHEMES, make_replay, scheme_options


def fill(buf, n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        buf.add(
            rng.normal(size=buf.obs_dim),
            rng.normal(size=buf.act_dim),
            0.5,
            rng.normal(size=buf.obs_dim),
            False,
        )


def test_names_match_the_cli():
    assert SCHEMES == cli.SCHEMES == ("uniform", "per", "per+cla", "per+smallest")


def test_uniform_is_alpha_zero_with_unit_weights():
    buf = make_replay("uniform", 10, 3, 1)
    assert type(buf) is PrioritizedReplay and buf.alpha == 0.0
    fill(buf, 10)
    buf.update_priorities(np.arange(10), np.linspace(0.0, 9.0, 10))
    assert np.allclose(buf.probabilities(), 0.1)
    b = buf.sample(8, np.random.default_rng(1), 0.7)
    assert np.all(b.weights == 1.0)


def test_per_and_smallest():
    per = make_replay("per", 10, 3, 1, alpha=0.5, weight_norm="global")
    assert type(per) is PrioritizedReplay and per.replacement == "fifo"
    assert per.alpha == 0.5 and per.weight_norm == "global"
    small = make_replay("per+smallest", 4, 3, 1)
    assert type(small) is PrioritizedReplay and small.replacement == "smallest"
    fill(small, 4)
    small.update_priorities(np.arange(4), [3.0, 0.1, 2.0, 5.0])
    assert small.write_pointer == 1  # the slot of smallest priority is overwritten next


def test_per_cla_passes_its_options():
    buf = make_replay("per+cla", 20, 3, 1, n_segments=4, tanh_c=2.0, phi=0.5, frozen_fraction=0.1)
    assert type(buf) is ClassifiedReplay
    assert (buf.n_segments, buf.tanh_c, buf.phi, buf.frozen_fraction) == (4, 2.0, 0.5, 0.1)
    assert buf.n_frozen == 2 and buf.n_fresh == 10


@pytest.mark.parametrize("scheme", SCHEMES)
def test_every_scheme_has_the_training_loop_interface(scheme):
    buf = make_replay(scheme, 8, 2, 1, dtype=np.float32, track_lifetimes=False)
    fill(buf, 8)
    assert buf.size == 8 and buf.capacity == 8 and buf.steps == 8
    assert buf.lifetime is None and buf.nbytes > 0
    b = buf.sample(4, np.random.default_rng(0), 0.4)
    assert b.obs.dtype == np.float32
    assert isinstance(buf, ReplayBuffer)
    assert isinstance(buf, SegmentedReplay) == (scheme == "per+cla")
    if isinstance(buf, SegmentedReplay) and buf.segmentation_due:
        buf.segment(lambda o, a, r, o2, d: np.ones(o.shape[0]))
        assert not buf.segmentation_due
    buf.update_priorities(b.indices, np.ones(4))
    assert set(scheme_options(scheme)) >= {"epsilon", "dtype", "weight_norm"}


def test_unknown_scheme_lists_the_valid_ones():
    with pytest.raises(ValueError, match="uniform, per, per\\+cla, per\\+smallest"):
        make_replay("cla", 8, 2, 1)
    with pytest.raises(TypeError):
        make_replay(None, 8, 2, 1)
    with pytest.raises(ValueError):
        scheme_options("PER")


@pytest.mark.parametrize(
    "scheme, option",
    [
        ("uniform", "alpha"),
        ("per", "n_segments"),
        ("per+smallest", "replacement"),
        ("per+cla", "replacement"),
        ("per", "bogus"),
    ],
)
def test_options_a_scheme_does_not_take_are_rejected(scheme, option):
    with pytest.raises(TypeError, match="accepts"):
        make_replay(scheme, 8, 2, 1, **{option: 1})


def test_config_form_builds_the_same_buffer_as_the_keyword_form():
    from refcla.replay.config import ReplayConfig

    cfg = ReplayConfig(alpha=0.5, epsilon=1e-3, n_segments=4, tanh_c=2.0, phi=0.5)
    for scheme in SCHEMES:
        new = make_replay(scheme, 16, 3, 1, config=cfg, dtype=np.float32)
        opts = {k: getattr(cfg, k) for k in scheme_options(scheme) if hasattr(cfg, k)}
        old = make_replay(scheme, 16, 3, 1, dtype=np.float32, **opts)
        assert type(new) is type(old) and new.state_dict().keys() == old.state_dict().keys()
        assert new.alpha == (0.0 if scheme == "uniform" else 0.5) == old.alpha
        assert new.epsilon == old.epsilon == 1e-3 and new.dtype == np.float32
        if scheme == "per+cla":
            assert (new.n_segments, new.tanh_c, new.phi) == (4, 2.0, 0.5)
    with pytest.raises(TypeError, match="alpha"):
        make_replay("per", 8, 2, 1, config=cfg, alpha=0.1)
    with pytest.raises(TypeError, match="ReplayConfig"):
        make_replay("per", 8, 2, 1, config={"alpha": 0.1})


def test_old_option_c_warns_and_means_tanh_c():
    with pytest.warns(DeprecationWarning, match="tanh_c"):
        buf = make_replay("per+cla", 20, 3, 1, C=2.0)
    assert buf.tanh_c == 2.0
