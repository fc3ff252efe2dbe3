"""refcla's pendulum tasks against Gymnasium's MuJoCo InvertedPendulum / InvertedDoublePendulum.

Skipped when Gymnasium (or its MuJoCo environments, which need ``gymnasium[mujoco]``)
is not installed. What is compared:

* the compiled models: every numeric field of ``mjModel`` except names, memory sizes
  and Gym's unused ``<custom>`` numeric, bit for bit;
* whole episodes from the same seed and the same actions (v4 with
  ``terminal_reward=True``, v5 with ``terminal_reward=False, observation="v5"``):
  observations, rewards, terminated/truncated flags and the next reset, bit for bit;
* single steps from Hypothesis-drawn states set in Gymnasium with ``set_state``.
"""

from __future__ import annotations

import functools
import os
import warnings

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

gym = pytest.importorskip("gymnasium")
gym_mujoco = pytest.importorskip("gymnasium.envs.mujoco")

import refcla.envs as envs  # noqa: E402
from refcla.envs.models import make_physics  # noqa: E402

GYM_IDS = {
    "inverted_pendulum": "InvertedPendulum",
    "inverted_double_pendulum": "InvertedDoublePendulum",
}
ASSETS = {
    "inverted_pendulum": "inverted_pendulum.xml",
    "inverted_double_pendulum": "inverted_double_pendulum.xml",
}
# Options that give each Gymnasium version's semantics.
VERSIONS = {
    "v4": dict(terminal_reward=True, observation="v4"),
    "v5": dict(terminal_reward=False, observation="v5"),
}
# mjModel fields that are not physics: names, memory sizes, Gym's <custom> numeric
# (``frame_skip=2`` in the double pendulum's XML, never read by Gym).
NON_PHYSICAL_PREFIXES = ("name", "nnames", "names", "narena", "nbuffer", "nnumeric", "numeric")


def make_gym(name: str, version: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # v4 is deprecated in Gymnasium 1.x
        return gym.make(f"{GYM_IDS[name]}-{version}")


@functools.cache
def cached_pair(name: str, version: str):
    return envs.load(name, seed=0, **VERSIONS[version]), make_gym(name, version)


def gym_model(name: str) -> mujoco.MjModel:
    path = os.path.join(os.path.dirname(gym_mujoco.__file__), "assets", ASSETS[name])
    return mujoco.MjModel.from_xml_path(path)


def numeric_fields(obj):
    for attr in dir(obj):
        if attr.startswith("_"):
            continue
        try:
            value = getattr(obj, attr)
        except Exception:  # pragma: no cover - properties that need arguments
            continue
        if isinstance(value, (np.ndarray, int, float)) and not isinstance(value, bool):
            yield attr, value


@pytest.mark.parametrize("name", list(GYM_IDS))
def test_compiled_models_are_identical(name):
    ours = make_physics(name).model.ptr
    theirs = gym_model(name)
    compared = 0
    for attr, value in numeric_fields(theirs):
        if attr.startswith(NON_PHYSICAL_PREFIXES):
            continue
        mine = getattr(ours, attr)
        if isinstance(value, np.ndarray):
            assert mine.shape == value.shape, attr
            np.testing.assert_array_equal(mine, value, err_msg=attr)
        else:
            assert mine == value, attr
        compared += 1
    for attr, value in numeric_fields(theirs.opt):
        np.testing.assert_array_equal(getattr(ours.opt, attr), value, err_msg=f"opt.{attr}")
        compared += 1
    assert compared > 100  # the loop really walked the model


@pytest.mark.parametrize("name", list(GYM_IDS))
@pytest.mark.parametrize("version", list(VERSIONS))
def test_frame_skip_and_time_limit(name, version):
    ours, theirs = cached_pair(name, version)
    assert ours.task.frame_skip == theirs.unwrapped.frame_skip
    assert ours.max_steps == theirs.spec.max_episode_steps == 1000
    assert ours.task_info.obs_dim == theirs.observation_space.shape[0]
    np.testing.assert_array_equal(ours.action_spec().minimum, theirs.action_space.low)
    np.testing.assert_array_equal(ours.action_spec().maximum, theirs.action_space.high)


@pytest.mark.parametrize("name", list(GYM_IDS))
@pytest.mark.parametrize("version", list(VERSIONS))
def test_episodes_agree_bit_for_bit(name, version):
    adapter = envs.GymnasiumAdapter.make(name, seed=0, **VERSIONS[version])
    theirs = make_gym(name, version)
    bound = envs.TASKS[name].action_bound
    actions = np.random.default_rng(2).uniform(-1.2 * bound, 1.2 * bound, size=(600, 1))
    obs_a, _ = adapter.reset(seed=13)
    obs_b, _ = theirs.reset(seed=13)
    np.testing.assert_array_equal(obs_a, obs_b)
    episodes = 0
    for action in actions:
        obs_a, rew_a, term_a, trunc_a, _ = adapter.step(action)
        obs_b, rew_b, term_b, trunc_b, _ = theirs.step(action)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(adapter.env.physics.data.qpos, theirs.unwrapped.data.qpos)
        np.testing.assert_array_equal(adapter.env.physics.data.qvel, theirs.unwrapped.data.qvel)
        assert rew_a == rew_b
        assert (term_a, trunc_a) == (term_b, trunc_b)
        if term_a or trunc_a:
            episodes += 1
            obs_a, _ = adapter.reset()
            obs_b, _ = theirs.reset()
            np.testing.assert_array_equal(obs_a, obs_b)
    assert episodes >= 5  # terminations were compared, not only mid-episode steps


@pytest.mark.parametrize("name", list(GYM_IDS))
def test_truncation_at_1000_steps_agrees(name):
    adapter = envs.GymnasiumAdapter.make(name, seed=0)
    theirs = make_gym(name, "v4")
    adapter.env.physics.model.opt.gravity[:] = 0.0
    theirs.unwrapped.model.opt.gravity[:] = 0.0
    nq, nv = theirs.unwrapped.model.nq, theirs.unwrapped.model.nv
    adapter.reset(options={"qpos": np.zeros(nq), "qvel": np.zeros(nv)})
    theirs.reset(seed=0)
    theirs.unwrapped.set_state(np.zeros(nq), np.zeros(nv))
    action = np.zeros(1)
    for step in range(1, 1001):
        flags_a = adapter.step(action)[2:4]
        flags_b = theirs.step(action)[2:4]
        assert flags_a == flags_b, step
    assert flags_a == (False, True)


def _state_strategy(name):
    if name == "inverted_pendulum":
        qpos = st.tuples(st.floats(-0.95, 0.95), st.floats(-0.3, 0.3))
        qvel = st.tuples(st.floats(-3, 3), st.floats(-5, 5))
    else:
        qpos = st.tuples(st.floats(-0.999, 0.999), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
        qvel = st.tuples(st.floats(-5, 5), st.floats(-12, 12), st.floats(-12, 12))
    return qpos, qvel


def _check_single_step(name, version, qpos, qvel, action):
    ours, theirs = cached_pair(name, version)
    qpos, qvel, action = np.array(qpos), np.array(qvel), np.array([action])
    ours.reset_to_state(qpos, qvel)
    theirs.unwrapped.set_state(qpos, qvel)
    ts = ours.step(action)
    obs, reward, terminated, _, _ = theirs.unwrapped.step(action)
    # Gymnasium's solver warm start carries over from earlier steps; refcla's starts cold
    # after reset_to_state, so agreement is to solver precision, not bit for bit.
    np.testing.assert_allclose(ours.physics.data.qpos, theirs.unwrapped.data.qpos, atol=1e-12)
    np.testing.assert_allclose(ours.physics.data.qvel, theirs.unwrapped.data.qvel, atol=1e-10)
    np.testing.assert_allclose(envs.flat_obs(ts), obs, atol=1e-10)
    assert ts.reward == pytest.approx(reward, abs=1e-10)
    assert (ts.discount == 0.0) == terminated


@pytest.mark.parametrize("version", list(VERSIONS))
@given(data=st.data())
def test_single_steps_from_given_states_agree_ip(version, data):
    qpos, qvel = _state_strategy("inverted_pendulum")
    _check_single_step(
        "inverted_pendulum",
        version,
        data.draw(qpos),
        data.draw(qvel),
        data.draw(st.floats(-4.0, 4.0)),
    )


@pytest.mark.parametrize("version", list(VERSIONS))
@given(data=st.data())
def test_single_steps_from_given_states_agree_idp(version, data):
    qpos, qvel = _state_strategy("inverted_double_pendulum")
    _check_single_step(
        "inverted_double_pendulum",
        version,
        data.draw(qpos),
        data.draw(qvel),
        data.draw(st.floats(-1.5, 1.5)),
    )


def test_observation_layouts_match_gymnasium_docs():
    """v4/v5 layouts, checked on a state where every entry is distinct."""
    qpos, qvel = np.array([0.1, 0.2, -0.3]), np.array([0.4, -15.0, 0.6])
    for version, size in (("v4", 11), ("v5", 9)):
        ours, theirs = cached_pair("inverted_double_pendulum", version)
        obs = ours.reset_to_state(qpos, qvel).observation
        theirs.reset(seed=0)
        theirs.unwrapped.set_state(qpos, qvel)
        gym_obs = theirs.unwrapped._get_obs()
        assert gym_obs.shape == (size,)
        np.testing.assert_array_equal(envs.flat_obs(obs), gym_obs)
        assert [v.size for v in obs.values()] == [5, 3, size - 8]
    ours, theirs = cached_pair("inverted_pendulum", "v5")
    theirs.reset(seed=0)
    assert theirs.unwrapped.observation_structure == {"qpos": 2, "qvel": 2}
    assert [v.size for v in ours.reset().observation.values()] == [2, 2]


@pytest.mark.parametrize("name", list(GYM_IDS))
def test_adapter_spaces_match_gymnasium(name):
    adapter = envs.GymnasiumAdapter.make(name, seed=0)
    theirs = make_gym(name, "v4")
    assert adapter.observation_space.shape == theirs.observation_space.shape
    assert adapter.action_space.shape == theirs.action_space.shape
    np.testing.assert_array_equal(adapter.action_space.low, theirs.action_space.low)
    np.testing.assert_array_equal(adapter.action_space.high, theirs.action_space.high)
    assert adapter.action_space.dtype == np.float64
    obs, _ = adapter.reset(seed=1)
    assert adapter.observation_space.contains(obs)
    assert adapter.action_space.contains(np.zeros(1))
