"""Algorithm 1's loop: determinism, checkpoint/resume, divergence guard, outputs."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from refcla.agent.config import AgentConfig, NoiseConfig
from refcla.replay.config import DEFAULT_C, ReplayConfig
from refcla.run.train import (
    CheckpointError,
    DivergenceError,
    TrainConfig,
    Trainer,
    load_checkpoint,
    save_checkpoint,
)


def small_config(**kw) -> TrainConfig:
    base = dict(
        task="inverted_pendulum",
        scheme="per+cla",
        capacity=200,
        steps=1200,
        warmup=150,
        batch_size=16,
        hidden=(16, 16),
        eval_every=600,
        eval_episodes=1,
        checkpoint_every=250,
        seed=3,
    )
    base.update(kw)
    return TrainConfig.flat(**base)


def test_outputs_written(tmp_path):
    summary = Trainer(small_config()).run(tmp_path)
    for name in (
        "config.json",
        "episodes.csv",
        "eval.csv",
        "lifetimes.npz",
        "summary.json",
        "checkpoint.npz",
    ):
        assert (tmp_path / name).exists(), name
    assert summary["steps"] == 1200
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 1200
    lines = (tmp_path / "episodes.csv").read_text().splitlines()
    assert lines[0] == "episode,step,return,length"
    lengths = [int(row.split(",")[3]) for row in lines[1:]]
    assert sum(lengths) == 1200
    life = np.load(tmp_path / "lifetimes.npz")
    assert np.all(life["lifetime"] >= 1)
    # FIFO writes: 1200 writes into 200 slots overwrite 1000 experiences.
    assert len(life["lifetime"]) == 1000


@pytest.mark.parametrize("scheme", ["uniform", "per", "per+cla", "per+smallest"])
def test_same_seed_same_episodes(tmp_path, scheme):
    a = tmp_path / "a"
    b = tmp_path / "b"
    Trainer(small_config(scheme=scheme, steps=700)).run(a)
    Trainer(small_config(scheme=scheme, steps=700)).run(b)
    assert (a / "episodes.csv").read_bytes() == (b / "episodes.csv").read_bytes()
    assert (a / "eval.csv").read_bytes() == (b / "eval.csv").read_bytes()


def test_different_seed_differs(tmp_path):
    Trainer(small_config(steps=600, seed=1)).run(tmp_path / "a")
    Trainer(small_config(steps=600, seed=2)).run(tmp_path / "b")
    assert (tmp_path / "a" / "episodes.csv").read_bytes() != (
        tmp_path / "b" / "episodes.csv"
    ).read_bytes()


class _Killed(Exception):
    pass


@pytest.mark.parametrize("kill_at", [431, 977])
def test_resume_is_bit_identical(tmp_path, kill_at):
    cfg = small_config()
    ref = Trainer(cfg)
    ref.run(tmp_path / "ref")

    victim = Trainer(small_config())
    original_step = victim.env.step

    def step(action):
        if victim.t >= kill_at:
            raise _Killed
        return original_step(action)

    victim.env.step = step
    with pytest.raises(_Killed):
        victim.run(tmp_path / "run")
    resumed = Trainer.resume(tmp_path / "run" / "checkpoint.npz")
    assert resumed.t < kill_at
    resumed.run(tmp_path / "run")

    for name in ("episodes.csv", "eval.csv"):
        assert (tmp_path / "ref" / name).read_bytes() == (tmp_path / "run" / name).read_bytes()
    sa, sb = ref.agent.state_dict(), resumed.agent.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(np.asarray(sa[k]), np.asarray(sb[k]), err_msg=k)
    ra, rb = ref.replay.get(np.arange(200)), resumed.replay.get(np.arange(200))
    for field in ("obs", "act", "rew", "next_obs", "done"):
        np.testing.assert_array_equal(getattr(ra, field), getattr(rb, field))
    np.testing.assert_array_equal(ref.replay.priorities(), resumed.replay.priorities())


def test_checkpoint_rejects_truncated_and_foreign(tmp_path):
    path = tmp_path / "ck.pkl"
    save_checkpoint(path, {"x": 1})
    assert load_checkpoint(path) == {"x": 1}
    data = path.read_bytes()
    (tmp_path / "trunc.pkl").write_bytes(data[:-10])
    with pytest.raises(CheckpointError, match="truncated|corrupted"):
        load_checkpoint(tmp_path / "trunc.pkl")
    (tmp_path / "foreign.pkl").write_bytes(b"PK\x03\x04 not ours")
    with pytest.raises(CheckpointError, match="not a refcla checkpoint"):
        load_checkpoint(tmp_path / "foreign.pkl")
    flipped = bytearray(data)
    flipped[len(flipped) // 2] ^= 0xFF
    (tmp_path / "flip.pkl").write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="corrupted|truncated"):
        load_checkpoint(tmp_path / "flip.pkl")
    with pytest.raises(CheckpointError, match="training checkpoint"):
        Trainer.resume(path)


def test_divergence_stops_with_step_and_keeps_checkpoint(tmp_path):
    trainer = Trainer(small_config(checkpoint_every=200))
    original = trainer.agent.update

    def update(batch, weights):
        # DDPG.update checks its TD errors and raises (the Trainer does not re-check).
        if trainer.t >= 700:
            raise FloatingPointError("non-finite td_errors")
        return original(batch, weights)

    trainer.agent.update = update
    with pytest.raises(DivergenceError, match="step 700"):
        trainer.run(tmp_path)
    assert (tmp_path / "diverged.txt").exists()
    kept = load_checkpoint(tmp_path / "checkpoint.npz")
    assert kept["t"] < 700
    for v in kept["agent"].values():
        if isinstance(v, np.ndarray) and v.dtype.kind == "f":
            assert np.all(np.isfinite(v))


def test_config_validation():
    with pytest.raises(ValueError, match="task"):
        TrainConfig(task="nope")
    with pytest.raises(ValueError, match="scheme"):
        TrainConfig(scheme="fifo")
    with pytest.raises(ValueError, match=r"phi must be a finite real number in \(0, 1\]"):
        TrainConfig(replay=ReplayConfig(phi=0.0))
    with pytest.raises(ValueError, match="phi"):
        TrainConfig.flat(phi=0.0)
    with pytest.raises(TypeError, match="replay must be a ReplayConfig"):
        TrainConfig(replay={"phi": 0.5})
    with pytest.raises(ValueError, match="unknown"):
        TrainConfig.from_dict({"stepz": 3})
    c = small_config()
    assert TrainConfig.from_dict(c.to_dict()) == c


def test_explore_until_stops_swaps(tmp_path):
    trainer = Trainer(small_config(steps=1500, explore_until=700))
    trainer.run(tmp_path)
    life = np.load(tmp_path / "lifetimes.npz")
    born_late = life["birth"] >= 700 + 200
    # Experiences written after exploration and CLA stopped live exactly N steps.
    assert born_late.any()
    np.testing.assert_array_equal(life["lifetime"][born_late], 200)


def _reach_target_at_second_evaluation(monkeypatch) -> None:
    """Make ``Trainer.evaluate`` report the task's target from its second call on."""
    calls = {"n": 0}
    real = Trainer.evaluate

    def evaluate(self):
        calls["n"] += 1
        returns = real(self)
        if calls["n"] >= 2:
            return [self.spec.eval_target] * len(returns)
        return returns

    monkeypatch.setattr(Trainer, "evaluate", evaluate)


def test_stop_at_target_stops_noise_and_swaps_from_the_first_hit(tmp_path, monkeypatch):
    _reach_target_at_second_evaluation(monkeypatch)
    trainer = Trainer(small_config(steps=1500, eval_every=350, stop_at_target=True))
    summary = trainer.run(tmp_path)
    hit = trainer.log.evals[1][0]  # the step of the second evaluation
    assert summary["target_stop_step"] == hit
    life = np.load(tmp_path / "lifetimes.npz")
    born_late = life["birth"] >= hit + 200
    assert born_late.any()  # written after the stop: no swap lengthens them
    np.testing.assert_array_equal(life["lifetime"][born_late], 200)
    # No exploration noise is drawn after the stop.
    state = trainer.noise_rng.bit_generator.state
    trainer._run_episode(trainer.t + 50)
    assert trainer.noise_rng.bit_generator.state == state


def test_stop_at_target_off_keeps_exploring(tmp_path, monkeypatch):
    _reach_target_at_second_evaluation(monkeypatch)
    trainer = Trainer(small_config(steps=1200, eval_every=350))
    assert trainer.run(tmp_path)["target_stop_step"] is None
    state = trainer.noise_rng.bit_generator.state
    trainer._run_episode(trainer.t + 50)
    assert trainer.noise_rng.bit_generator.state != state


def test_stop_at_target_survives_a_resume(tmp_path, monkeypatch):
    _reach_target_at_second_evaluation(monkeypatch)
    config = small_config(steps=1400, eval_every=350, checkpoint_every=1000, stop_at_target=True)
    whole = Trainer(config)
    whole.run(tmp_path / "whole")
    monkeypatch.undo()  # a fresh call count for the second run
    _reach_target_at_second_evaluation(monkeypatch)
    first = Trainer(config)
    first.run(tmp_path / "part")
    resumed = Trainer.resume(tmp_path / "part" / "checkpoint.npz", steps=2000)
    assert resumed._stop_step == whole._stop_step is not None
    state = resumed.noise_rng.bit_generator.state
    resumed._run_episode(resumed.t + 50)
    assert resumed.noise_rng.bit_generator.state == state


def test_stop_at_target_needs_a_task_with_a_target():
    with pytest.raises(ValueError, match="stop_at_target"):
        small_config(task="cartpole:balance", stop_at_target=True)
    with pytest.raises(TypeError, match="stop_at_target"):
        small_config(stop_at_target=1)


@pytest.mark.parametrize(
    "field, value, exc",
    [
        ("capacity", 1.5, TypeError),
        ("capacity", True, TypeError),
        ("capacity", "40", TypeError),
        ("capacity", 0, ValueError),
        ("steps", 60.5, TypeError),
        ("steps", "40", TypeError),
        ("steps", False, TypeError),
        ("steps", 0, ValueError),
        ("seed", -1, ValueError),
        ("seed", 1.0, TypeError),
        ("warmup", -1, ValueError),
        ("batch_size", 2.0, TypeError),
        ("eval_every", 0, ValueError),
        ("eval_every", None, TypeError),
        ("eval_episodes", 0, ValueError),
        ("checkpoint_every", -5, ValueError),
        ("explore_until", -1, ValueError),
        ("n_segments", 0, ValueError),
        ("action_layer", 3, ValueError),
        ("gamma", True, TypeError),
        ("gamma", "0.9", TypeError),
        ("gamma", 1.5, ValueError),
        ("tau", 0.0, ValueError),
        ("actor_lr", float("nan"), ValueError),
        ("critic_lr", float("inf"), ValueError),
        ("epsilon", 0, ValueError),
        ("phi", 0.0, ValueError),
        ("phi", "half", TypeError),
        ("frozen_fraction", 1.5, ValueError),
        ("tanh_c", -1.0, ValueError),
        ("ou_dt", 0.0, ValueError),
        ("beta0", 2.0, ValueError),
        ("hidden", (16, 0), ValueError),
        ("hidden", (16, 1.5), TypeError),
        ("hidden", (16, True), TypeError),
        ("hidden", (), TypeError),
        ("hidden", "16", TypeError),
        ("terminal_reward", 1, TypeError),
        ("dtype", "float16", ValueError),
        ("optimizer", "sgd", ValueError),
        ("weight_norm", 3, TypeError),
        ("task", None, TypeError),
    ],
)
def test_validate_checks_types_exactly_and_names_the_field(field, value, exc):
    with pytest.raises(exc, match=field.replace("hidden", r"hidden(\[\d\])?")):
        small_config(**{field: value})


def test_validate_accepts_ints_for_float_fields_and_none_where_allowed():
    small_config(gamma=1, tau=1, phi=1, capacity=None, explore_until=None, threads=None)
    assert small_config(hidden=[8, 8]).agent.hidden == (8, 8)


def test_null_tanh_c_of_an_old_file_is_the_default_and_null_ou_dt_is_refused():
    assert small_config(tanh_c=None).replay.tanh_c == DEFAULT_C
    with pytest.raises(TypeError, match=r"ou_dt must be a finite real number > 0.*0\.01"):
        small_config(ou_dt=None)


def test_flat_and_layered_construction_agree():
    layered = TrainConfig(steps=10, replay=ReplayConfig(phi=0.5), agent=AgentConfig(gamma=0.9))
    flat = TrainConfig.flat(steps=10, phi=0.5, gamma=0.9)
    assert layered == flat
    assert flat.to_dict()["phi"] == 0.5 and flat.to_dict()["gamma"] == 0.9
    assert flat.replace(steps=20).steps == 20 and flat.replace(steps=20).replay.phi == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        flat.steps = 3


def test_to_dict_is_flat_with_every_field_of_every_layer():
    keys = set(TrainConfig().to_dict())
    layers = set(ReplayConfig.field_names()) | set(AgentConfig.field_names())
    layers |= set(NoiseConfig.field_names())
    assert layers <= keys
    assert keys - layers == set(TrainConfig.run_field_names())


def test_from_dict_does_not_coerce():
    with pytest.raises(TypeError, match=r"hidden\[0\]"):
        TrainConfig.from_dict({"hidden": [16.0, 16]})
    with pytest.raises(TypeError, match="JSON object"):
        TrainConfig.from_dict([1, 2])


def test_batch_larger_than_the_buffer_is_an_error():
    with pytest.raises(ValueError, match=r"batch_size \(100\) must be <= capacity \(50\)"):
        small_config(capacity=50, batch_size=100)


def test_a_run_without_updates_is_allowed_but_noted(tmp_path):
    cfg = small_config(steps=100, warmup=150)
    assert cfg.notes() and "no network update" in cfg.notes()[0]
    assert Trainer(cfg).run()["updates"] == 0
    assert small_config().notes() == []


def test_run_name_tells_configs_apart():
    base = TrainConfig()
    assert base.run_name() == "inverted_pendulum-per+cla-N1000-seed0"
    assert TrainConfig(steps=10).run_name() == base.run_name()  # steps extend a run
    assert TrainConfig(capacity=1000).run_name() == base.run_name()
    assert TrainConfig.flat(phi=1).run_name() == base.run_name()
    names = {
        TrainConfig.flat(**kw).run_name()
        for kw in [{}, {"phi": 0.5}, {"phi": 0.25}, {"dtype": "float32"}, {"eval_every": 10}]
    }
    assert len(names) == 5
    assert TrainConfig.flat(phi=0.5).run_name() == "inverted_pendulum-per+cla-N1000-seed0-b16b8fe5"


def test_capacity_that_cannot_fit_is_refused_before_allocating():
    with pytest.raises(ValueError, match="capacity 1000000000000 needs .* GiB"):
        Trainer(small_config(capacity=10**12))


@pytest.mark.parametrize("what", ["reward", "observation"])
def test_non_finite_environment_values_take_the_divergence_path(tmp_path, what):
    trainer = Trainer(small_config(checkpoint_every=200))
    original = trainer.env.step

    def step(action):
        ts = original(action)
        if trainer.t + 1 >= 640:
            if what == "reward":
                ts = ts._replace(reward=float("nan"))
            else:
                obs = {
                    k: np.full_like(np.asarray(v, dtype=float), np.inf)
                    for k, v in ts.observation.items()
                }
                ts = ts._replace(observation=obs)
        return ts

    trainer.env.step = step
    with pytest.raises(DivergenceError, match=f"non-finite {what}.*step 640"):
        trainer.run(tmp_path)
    assert "step 640" in (tmp_path / "diverged.txt").read_text()
    kept = load_checkpoint(tmp_path / "checkpoint.npz")
    assert 0 < kept["t"] < 640
    resumed = Trainer.resume(tmp_path / "checkpoint.npz")
    assert resumed.t == kept["t"]


def test_bootstrap_truncation_decides_the_stored_done_flag(tmp_path, monkeypatch):
    """A time-limit truncation is stored as not done by default, as done when switched off."""
    from refcla import envs

    real_load = envs.load
    monkeypatch.setattr(envs, "load", lambda name, **kw: real_load(name, max_steps=5, **kw))
    done = {}
    for bootstrap in (True, False):
        config = small_config(
            steps=60, warmup=1000, capacity=64, bootstrap_truncation=bootstrap, eval_every=1000
        )
        trainer = Trainer(config)
        trainer.run(tmp_path / str(bootstrap))
        assert trainer.replay.size == 60
        done[bootstrap] = trainer.replay._done[:60].copy()
    # The warm-up actions do not depend on the flag, so both runs see the same episodes.
    # Walk them: an episode ends at a termination or at its 5th step (a truncation).
    truncations = np.zeros(60, dtype=bool)
    length = 0
    for i, terminated in enumerate(done[True]):
        length += 1
        if terminated:
            length = 0
        elif length == 5:
            truncations[i] = True
            length = 0
    assert truncations.any()
    np.testing.assert_array_equal(done[False], done[True] | truncations)


def _low_solved_threshold(trainer: Trainer, threshold: float) -> None:
    trainer.spec = dataclasses.replace(trainer.spec, solved_threshold=threshold)


def test_stop_when_solved_ends_the_run_once_solved_and_not_before_min_steps(tmp_path):
    config = small_config(steps=3000, stop_when_solved=True, min_steps=700, checkpoint_every=0)
    trainer = Trainer(config)
    _low_solved_threshold(trainer, 3.0)  # every warm-up episode lasts at least 3 steps
    summary = trainer.run(tmp_path)
    assert 700 <= summary["steps"] < 3000
    last = [e[2] for e in trainer.log.episodes[-100:]]
    assert np.mean(last) >= 3.0
    # No earlier episode end at or after min_steps met the criterion: the first one did.
    eps = trainer.log.episodes
    for k in range(len(eps) - 1):
        if eps[k][1] >= 700 and k >= 99:
            assert np.mean([e[2] for e in eps[k - 99 : k + 1]]) < 3.0, k
    off = Trainer(dataclasses.replace(config, stop_when_solved=False))
    _low_solved_threshold(off, 3.0)
    assert off.run(tmp_path / "off")["steps"] == 3000


def test_stop_when_solved_is_checked():
    with pytest.raises(ValueError, match="min_steps"):
        small_config(steps=100, min_steps=200)
    with pytest.raises(TypeError, match="stop_when_solved"):
        small_config(stop_when_solved=1)
