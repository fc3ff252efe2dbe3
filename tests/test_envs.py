"""refcla.envs: models, rewards, terminations, step limit, seeding, input checks, adapter.

Comparisons with Gymnasium itself are in ``test_envs_gymnasium.py``; everything here
runs without it. Physical parameters are checked against the published values of the
Gym/Gymnasium MuJoCo models written out as literals.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import logging
import math

import dm_env
import numpy as np
import pytest
from dm_control.rl import control
from hypothesis import given
from hypothesis import strategies as st

import refcla.envs as envs
from refcla.envs import inverted_double_pendulum as idp
from refcla.envs import inverted_pendulum as ip
from refcla.envs.models import make_physics

PENDULUMS = ("inverted_pendulum", "inverted_double_pendulum")
SUITE = ("cartpole:balance", "cartpole:balance_sparse", "cartpole:two_poles")
TASK_CLASSES = {
    "inverted_pendulum": envs.InvertedPendulum,
    "inverted_double_pendulum": envs.InvertedDoublePendulum,
}


@functools.cache
def cached_env(name: str, terminal_reward: bool = True, observation: str = "v4"):
    """One environment per configuration for Hypothesis tests (each example resets it)."""
    return envs.load(name, seed=0, terminal_reward=terminal_reward, observation=observation)


def zero_gravity_env(name: str, **options):
    env = envs.load(name, seed=0, **options)
    env.physics.model.opt.gravity[:] = 0.0
    return env


def snapshot(env):
    data = env.physics.data
    return (
        data.qpos.copy(),
        data.qvel.copy(),
        data.ctrl.copy(),
        float(data.time),
        env.step_count,
        env.episode_over,
    )


def assert_same_snapshot(a, b):
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y


def run_episode(env, actions):
    """Reset, then apply ``actions`` until LAST; return a list of time steps."""
    steps = [env.reset()]
    for action in actions:
        steps.append(env.step(action))
        if steps[-1].last():
            break
    return steps


def assert_same_timesteps(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.step_type == y.step_type
        assert x.reward == y.reward
        assert x.discount == y.discount
        assert list(x.observation) == list(y.observation)
        for key in x.observation:
            np.testing.assert_array_equal(x.observation[key], y.observation[key])


# --------------------------------------------------------------------- registry


def test_task_names_and_static_info():
    assert envs.TASK_NAMES == PENDULUMS + SUITE
    assert set(envs.TASKS) == set(envs.TASK_NAMES)
    ip_info = envs.TASKS["inverted_pendulum"]
    assert (ip_info.obs_dim, ip_info.act_dim, ip_info.action_bound) == (4, 1, 3.0)
    assert (ip_info.solved_threshold, ip_info.max_steps) == (950.0, 1000)
    assert ip_info.control_timestep == pytest.approx(0.04)
    idp_info = envs.TASKS["inverted_double_pendulum"]
    assert (idp_info.obs_dim, idp_info.act_dim, idp_info.action_bound) == (11, 1, 1.0)
    assert (idp_info.solved_threshold, idp_info.max_steps) == (9100.0, 1000)
    assert idp_info.control_timestep == pytest.approx(0.05)
    for name in SUITE:
        assert envs.TASKS[name].solved_threshold is None
        assert envs.TASKS[name].max_steps == 1000


def test_task_info_is_frozen_and_registry_read_only():
    with pytest.raises(dataclasses.FrozenInstanceError):
        envs.TASKS["inverted_pendulum"].obs_dim = 5
    with pytest.raises(TypeError):
        envs.TASKS["new"] = envs.TASKS["inverted_pendulum"]


@pytest.mark.parametrize("name", envs.TASK_NAMES)
def test_task_info_matches_a_built_environment(name):
    env = envs.load(name, seed=1)
    info = envs.TASKS[name]
    assert env.task_info == info
    timestep = env.reset()
    assert envs.flat_obs(timestep).shape == (info.obs_dim,)
    spec = env.action_spec()
    assert spec.shape == (info.act_dim,)
    np.testing.assert_array_equal(spec.minimum, -info.action_bound)
    np.testing.assert_array_equal(spec.maximum, info.action_bound)
    assert env.control_timestep() == pytest.approx(info.control_timestep)
    assert env.max_steps == info.max_steps
    assert isinstance(env, control.Environment)


def test_v5_observation_changes_the_env_info_not_the_registry():
    env = envs.load("inverted_double_pendulum", observation="v5")
    assert env.task_info.obs_dim == 9
    assert envs.TASKS["inverted_double_pendulum"].obs_dim == 11
    assert envs.flat_obs(env.reset()).shape == (9,)
    assert envs.load("inverted_pendulum", observation="v5").task_info.obs_dim == 4


def test_unknown_name_lists_valid_names():
    with pytest.raises(ValueError) as excinfo:
        envs.load("InvertedPendulum-v2")
    for name in envs.TASK_NAMES:
        assert name in str(excinfo.value)
    with pytest.raises(ValueError):
        envs.load(3)
    with pytest.raises(ValueError):
        envs.load("cartpole:swingup")


@pytest.mark.parametrize(
    "name, options, error",
    [
        ("inverted_pendulum", {"frame_skip": 3}, TypeError),
        ("inverted_pendulum", {"terminal_reward": 1}, TypeError),
        ("inverted_double_pendulum", {"observation": "v3"}, ValueError),
        ("inverted_double_pendulum", {"observation": 4}, ValueError),
        ("inverted_pendulum", {"max_steps": 0}, ValueError),
        ("inverted_pendulum", {"max_steps": 10.0}, TypeError),
        ("inverted_pendulum", {"max_steps": True}, TypeError),
        ("inverted_pendulum", {"flat_observation": 1}, TypeError),
        ("cartpole:balance", {"terminal_reward": True}, TypeError),
        ("cartpole:balance", {"max_steps": -1}, ValueError),
        ("cartpole:two_poles", {"flat_observation": "yes"}, TypeError),
    ],
)
def test_bad_options_are_rejected(name, options, error):
    with pytest.raises(error):
        envs.load(name, **options)


@pytest.mark.parametrize("name", ["inverted_pendulum", "cartpole:balance"])
@pytest.mark.parametrize(
    "seed, error",
    [
        (-1, ValueError),
        (1.5, TypeError),
        (True, TypeError),
        ("3", TypeError),
        (np.random.RandomState(0), TypeError),
    ],
)
def test_bad_seeds_are_rejected(name, seed, error):
    with pytest.raises(error):
        envs.load(name, seed=seed)


def test_rejected_load_leaves_a_generator_untouched():
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    with pytest.raises(TypeError):
        envs.load("cartpole:balance", seed=rng, flat_observation=1)
    assert rng.bit_generator.state == before


@pytest.mark.parametrize("cls", TASK_CLASSES.values())
@pytest.mark.parametrize("rng", [None, 0, np.random.RandomState(0)])
def test_tasks_take_only_a_generator(cls, rng):
    with pytest.raises(TypeError):
        cls(rng)


def test_task_rng_setter_checks_its_type():
    task = envs.InvertedPendulum(np.random.default_rng(0))
    with pytest.raises(TypeError):
        task.rng = 3
    new = np.random.default_rng(1)
    task.rng = new
    assert task.rng is new


# ------------------------------------------------------------------- the models


@pytest.mark.parametrize(
    "name, counts",
    [
        ("inverted_pendulum", dict(nq=2, nv=2, nbody=3, ngeom=3, nu=1, njnt=2, nsite=0)),
        ("inverted_double_pendulum", dict(nq=3, nv=3, nbody=4, ngeom=5, nu=1, njnt=3, nsite=1)),
    ],
)
def test_model_counts(name, counts):
    model = make_physics(name).model
    for key, value in counts.items():
        assert getattr(model, key) == value, key


def _capsule_mass(radius: float, half_length: float, density: float = 1000.0) -> float:
    return density * math.pi * radius**2 * (2.0 * half_length + 4.0 / 3.0 * radius)


def test_inverted_pendulum_physical_parameters():
    model = make_physics("inverted_pendulum").model
    assert model.opt.timestep == 0.02
    assert model.opt.integrator == 1  # mjINT_RK4
    np.testing.assert_array_equal(model.opt.gravity, [0.0, 0.0, -9.81])
    assert envs.InvertedPendulum.frame_skip == 2
    np.testing.assert_array_equal(model.actuator_gear[0, 0], 100.0)
    np.testing.assert_array_equal(model.actuator_ctrlrange[0], [-3.0, 3.0])
    assert model.actuator_ctrllimited[0] == 1
    np.testing.assert_array_equal(model.dof_damping, [1.0, 1.0])
    np.testing.assert_array_equal(model.dof_armature, [0.0, 0.0])
    np.testing.assert_array_equal(model.jnt_type, [2, 3])  # slide, hinge
    np.testing.assert_array_equal(model.jnt_limited, [1, 1])
    np.testing.assert_allclose(model.jnt_range, [[-1.0, 1.0], [-math.pi / 2, math.pi / 2]])
    np.testing.assert_array_equal(model.jnt_margin, [0.0, 0.0])
    np.testing.assert_array_equal(model.jnt_axis, [[1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(model.geom_contype, [0, 0, 0])
    np.testing.assert_array_equal(model.geom_friction[:, 0], [1, 1, 1])
    np.testing.assert_allclose(model.geom_size[0, :2], [0.02, 1.0])  # rail
    np.testing.assert_allclose(model.geom_size[1, :2], [0.1, 0.1])  # cart
    pole_half = math.hypot(0.001, 0.6) / 2
    np.testing.assert_allclose(model.geom_size[2, :2], [0.049, pole_half])
    masses = [_capsule_mass(0.1, 0.1), _capsule_mass(0.049, pole_half)]
    np.testing.assert_allclose(model.body_mass[1:], masses, rtol=1e-12)


def test_inverted_double_pendulum_physical_parameters():
    model = make_physics("inverted_double_pendulum").model
    assert model.opt.timestep == 0.01
    assert model.opt.integrator == 1  # mjINT_RK4
    np.testing.assert_array_equal(model.opt.gravity, [1e-5, 0.0, -9.81])
    assert envs.InvertedDoublePendulum.frame_skip == 5
    np.testing.assert_array_equal(model.actuator_gear[0, 0], 500.0)
    np.testing.assert_array_equal(model.actuator_ctrlrange[0], [-1.0, 1.0])
    np.testing.assert_array_equal(model.dof_damping, [0.05, 0.05, 0.05])
    np.testing.assert_array_equal(model.jnt_type, [2, 3, 3])
    np.testing.assert_array_equal(model.jnt_limited, [1, 0, 0])
    np.testing.assert_array_equal(model.jnt_range[0], [-1.0, 1.0])
    np.testing.assert_array_equal(model.jnt_margin, [0.01, 0.0, 0.0])
    np.testing.assert_array_equal(model.geom_contype, [0] * 5)
    np.testing.assert_allclose(model.geom_size[3:, :2], [[0.045, 0.3], [0.045, 0.3]])
    np.testing.assert_array_equal(model.body_pos[3], [0.0, 0.0, 0.6])
    np.testing.assert_array_equal(model.site_pos[0], [0.0, 0.0, 0.6])
    masses = [_capsule_mass(0.1, 0.1)] + [_capsule_mass(0.045, 0.3)] * 2
    np.testing.assert_allclose(model.body_mass[1:], masses, rtol=1e-12)


def test_idp_tip_is_at_height_1_2_in_the_zero_pose():
    env = envs.load("inverted_double_pendulum", seed=0)
    env.reset_to_state(np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(env.physics.data.site_xpos[0], [0.0, 0.0, 1.2], atol=1e-15)


@pytest.mark.parametrize(
    "name, dt", [("inverted_pendulum", 0.04), ("inverted_double_pendulum", 0.05)]
)
def test_one_control_step_is_frame_skip_physics_steps(name, dt):
    env = envs.load(name, seed=0)
    env.reset()
    env.step(np.zeros(1))
    assert env.physics.data.time == pytest.approx(dt)


def test_make_physics_rejects_unknown_models():
    with pytest.raises(ValueError):
        make_physics("cartpole")


# ------------------------------------------------------- observation and specs


@pytest.mark.parametrize("name", PENDULUMS)
def test_observations_are_ordered_float64_dicts_matching_the_spec(name):
    env = envs.load(name, seed=2)
    spec = env.observation_spec()
    for timestep in (env.reset(), env.step(np.zeros(1))):
        assert isinstance(timestep.observation, collections.OrderedDict)
        assert list(timestep.observation) == list(spec)
        for key, value in timestep.observation.items():
            assert value.dtype == np.float64
            assert value.shape == spec[key].shape


def test_inverted_pendulum_observation_layout():
    env = envs.load("inverted_pendulum", seed=0)
    qpos, qvel = np.array([0.3, -0.1]), np.array([0.5, 2.0])
    obs = env.reset_to_state(qpos, qvel).observation
    assert list(obs) == ["position", "velocity"]
    np.testing.assert_array_equal(envs.flat_obs(obs), [0.3, -0.1, 0.5, 2.0])


def test_inverted_double_pendulum_observation_layout_and_clipping():
    env = envs.load("inverted_double_pendulum", seed=0)
    qpos, qvel = np.array([0.2, 0.3, -0.4]), np.array([12.0, -0.5, -25.0])
    obs = env.reset_to_state(qpos, qvel).observation
    assert list(obs) == ["position", "velocity", "constraint_force"]
    expected_position = [0.2, np.sin(0.3), np.sin(-0.4), np.cos(0.3), np.cos(-0.4)]
    np.testing.assert_allclose(obs["position"], expected_position, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(obs["velocity"], [10.0, -0.5, -10.0])
    np.testing.assert_array_equal(obs["constraint_force"], np.zeros(3))


def test_constraint_force_observation_reads_the_slider_limit():
    # Past the slider's margin (|x| > 0.99) and moving outwards, the limit pushes back.
    for observation, size in (("v4", 3), ("v5", 1)):
        env = envs.load("inverted_double_pendulum", seed=0, observation=observation)
        obs = env.reset_to_state([0.995, 0.0, 0.0], [3.0, 0.0, 0.0]).observation
        force = env.physics.data.qfrc_constraint[:size]
        assert obs["constraint_force"].shape == (size,)
        assert obs["constraint_force"][0] < 0.0
        np.testing.assert_array_equal(obs["constraint_force"], np.clip(force, -10, 10))
        assert envs.flat_obs(obs).shape == (8 + size,)


@pytest.mark.parametrize("name", envs.TASK_NAMES)
def test_flat_observation_option_equals_concatenated_dict(name):
    a = envs.load(name, seed=4)
    b = envs.load(name, seed=4, flat_observation=True)
    ta, tb = a.reset(), b.reset()
    for _ in range(3):
        assert list(tb.observation) == [envs.FLAT_KEY]
        np.testing.assert_array_equal(envs.flat_obs(ta), tb.observation[envs.FLAT_KEY])
        assert envs.flat_obs(tb) is tb.observation[envs.FLAT_KEY]
        ta, tb = a.step(np.full(1, 0.3)), b.step(np.full(1, 0.3))
    spec = b.observation_spec()
    assert list(spec) == [envs.FLAT_KEY]
    assert spec[envs.FLAT_KEY].shape == (envs.TASKS[name].obs_dim,)


def test_flat_obs_flattening_rule():
    assert envs.flat_observation is envs.flat_obs
    ordered = collections.OrderedDict(b=np.array([1.0]), a=np.array([[2.0, 3.0]]))
    np.testing.assert_array_equal(envs.flat_obs(ordered), [1.0, 2.0, 3.0])
    plain = {"b": np.array([1.0]), "a": np.array([2.0, 3.0])}
    np.testing.assert_array_equal(envs.flat_obs(plain), [2.0, 3.0, 1.0])
    with pytest.raises(TypeError):
        envs.flat_obs(np.zeros(3))


@pytest.mark.parametrize(
    "name, bound", [("inverted_pendulum", 3.0), ("inverted_double_pendulum", 1.0)]
)
def test_action_spec_bounds(name, bound):
    spec = envs.load(name).action_spec()
    assert spec.shape == (1,)
    assert spec.dtype == np.float64
    np.testing.assert_array_equal(spec.minimum, [-bound])
    np.testing.assert_array_equal(spec.maximum, [bound])


# ------------------------------------------------------ rewards and terminations


def test_inverted_pendulum_termination_predicate():
    assert not ip.terminated(np.array([0.0, 0.2, 0.0, 0.0]))
    assert not ip.terminated(np.array([0.9, -0.2, 5.0, -5.0]))
    assert ip.terminated(np.array([0.0, np.nextafter(0.2, 1.0), 0.0, 0.0]))
    assert ip.terminated(np.array([0.0, -0.21, 0.0, 0.0]))
    for i in range(4):
        for bad in (np.nan, np.inf, -np.inf):
            obs = np.zeros(4)
            obs[i] = bad
            assert ip.terminated(obs)


def test_fused_transition_agrees_with_the_predicates_at_the_boundaries():
    env = envs.load("inverted_pendulum", seed=0)
    env.reset()
    data = env.physics.data
    for theta in (0.2, -0.2, np.nextafter(0.2, 1.0), -np.nextafter(0.2, 1.0), np.nan, np.inf):
        data.qpos[:] = [0.0, theta]
        obs, reward, is_terminal = env.task.transition()
        assert is_terminal == ip.terminated(obs), theta
    data.qpos[:] = [0.0, 0.0]
    data.qvel[:] = [np.nan, 0.0]
    assert env.task.transition()[2]
    env = envs.load("inverted_double_pendulum", seed=0)
    env.reset()
    tip = env.physics.data.site_xpos
    for y_tip in (1.0, np.nextafter(1.0, 2.0), 0.0, 1.2):
        tip[0, 2] = y_tip
        assert env.task.transition()[2] == idp.terminated(y_tip) == (y_tip <= 1.0)


@pytest.mark.parametrize("terminal_reward, last_reward", [(True, 1.0), (False, 0.0)])
def test_inverted_pendulum_reward_and_termination(terminal_reward, last_reward):
    env = envs.load("inverted_pendulum", seed=0, terminal_reward=terminal_reward)
    env.reset_to_state([0.0, 0.1], [0.0, 1.2])
    steps = [env.step(np.zeros(1)) for _ in range(10)]
    last = next(i for i, ts in enumerate(steps) if ts.last())
    assert last > 0
    for ts in steps[:last]:
        assert ts.step_type == dm_env.StepType.MID
        assert (ts.reward, ts.discount) == (1.0, 1.0)
        assert abs(ts.observation["position"][1]) <= 0.2
    ts = steps[last]
    assert abs(ts.observation["position"][1]) > 0.2
    assert (ts.reward, ts.discount) == (last_reward, 0.0)
    assert steps[last + 1].first()  # dm_env: the next step starts a new episode


def test_inverted_pendulum_diverged_state_terminates(caplog):
    env = envs.load("inverted_pendulum", seed=0)
    env.reset()
    env.physics.data.qvel[0] = np.nan  # MuJoCo will flag it and reset mjData
    with caplog.at_level(logging.CRITICAL):
        ts = env.step(np.zeros(1))
    assert ts.last()
    assert (ts.reward, ts.discount) == (0.0, 0.0)
    assert env.reset().first()
    assert not env.step(np.zeros(1)).last()


def test_inverted_double_pendulum_penalty_functions():
    assert idp.distance_penalty(0.0, 2.0) == 0.0
    assert idp.distance_penalty(1.0, 2.0) == pytest.approx(0.01)
    assert idp.distance_penalty(0.0, 1.0) == pytest.approx(1.0)
    assert idp.distance_penalty(-3.0, 1.5) == pytest.approx(0.09 + 0.25)
    assert idp.velocity_penalty(10.0, 0.0) == pytest.approx(0.1)
    assert idp.velocity_penalty(0.0, 10.0) == pytest.approx(0.5)
    assert idp.velocity_penalty(-2.0, 3.0) == pytest.approx(0.004 + 0.045)
    assert idp.terminated(1.0)
    assert idp.terminated(0.3)
    assert not idp.terminated(np.nextafter(1.0, 2.0))


@given(
    qpos=st.tuples(st.floats(-0.9, 0.9), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    qvel=st.tuples(st.floats(-3, 3), st.floats(-15, 15), st.floats(-15, 15)),
    action=st.floats(-1.0, 1.0),
    terminal_reward=st.booleans(),
)
def test_inverted_double_pendulum_reward_term_by_term(qpos, qvel, action, terminal_reward):
    env = cached_env("inverted_double_pendulum", terminal_reward)
    env.reset_to_state(np.array(qpos), np.array(qvel))
    ts = env.step(np.array([action]))
    data = env.physics.data
    x_tip, y_tip = float(data.site_xpos[0, 0]), float(data.site_xpos[0, 2])
    v1, v2 = float(data.qvel[1]), float(data.qvel[2])
    fell = y_tip <= 1.0
    alive = 0.0 if (fell and not terminal_reward) else 10.0
    distance = 0.01 * x_tip**2 + (y_tip - 2.0) ** 2
    velocity = 1e-3 * v1**2 + 5e-3 * v2**2
    assert ts.reward == pytest.approx(alive - distance - velocity, rel=1e-13, abs=1e-13)
    terms = env.task.reward_terms()
    assert terms["alive"] == alive
    assert terms["distance_penalty"] == pytest.approx(distance, rel=1e-13, abs=1e-15)
    assert terms["velocity_penalty"] == pytest.approx(velocity, rel=1e-13, abs=1e-15)
    assert terms["reward"] == ts.reward
    assert terms["terminated"] == fell
    assert ts.last() == fell
    assert ts.discount == (0.0 if fell else 1.0)


@given(
    qpos=st.tuples(st.floats(-0.9, 0.9), st.floats(-0.19, 0.19)),
    qvel=st.tuples(st.floats(-2, 2), st.floats(-6, 6)),
    action=st.floats(-3.0, 3.0),
    terminal_reward=st.booleans(),
)
def test_inverted_pendulum_reward_matches_termination(qpos, qvel, action, terminal_reward):
    env = cached_env("inverted_pendulum", terminal_reward)
    env.reset_to_state(np.array(qpos), np.array(qvel))
    ts = env.step(np.array([action]))
    fell = abs(float(env.physics.data.qpos[1])) > 0.2
    assert ts.last() == fell
    assert ts.discount == (0.0 if fell else 1.0)
    assert ts.reward == (0.0 if (fell and not terminal_reward) else 1.0)
    assert env.task.reward_terms()["reward"] == ts.reward


@pytest.mark.parametrize("terminal_reward", [True, False])
def test_inverted_double_pendulum_terminating_step(terminal_reward):
    env = envs.load("inverted_double_pendulum", seed=0, terminal_reward=terminal_reward)
    env.reset_to_state([0.0, 1.2, 0.0], [0.0, 0.0, 0.0])  # tip at 1.2 cos(1.2) < 1
    ts = env.step(np.zeros(1))
    assert ts.last()
    assert ts.discount == 0.0
    terms = env.task.reward_terms()
    assert terms["y_tip"] <= 1.0
    penalty = terms["distance_penalty"] + terms["velocity_penalty"]
    expected = (10.0 if terminal_reward else 0.0) - penalty
    assert ts.reward == pytest.approx(expected, rel=1e-13)


# ----------------------------------------------------------------- step limit


@pytest.mark.parametrize("name", PENDULUMS)
def test_time_limit_ends_the_episode_at_step_1000_with_discount_1(name):
    env = zero_gravity_env(name)  # the rest pose stays balanced forever
    env.reset_to_state(np.zeros(env.physics.model.nq), np.zeros(env.physics.model.nv))
    action = np.zeros(1)
    for step in range(1, 1000):
        ts = env.step(action)
        assert ts.mid(), step
        assert env.step_count == step
    ts = env.step(action)
    assert ts.last()
    assert ts.discount == 1.0
    assert env.step_count == 1000
    assert env.step(action).first()
    assert env.step_count == 0


def test_max_steps_option():
    env = zero_gravity_env("inverted_double_pendulum", max_steps=3)
    env.reset_to_state(np.zeros(3), np.zeros(3))
    kinds = [env.step(np.zeros(1)).step_type for _ in range(4)]
    assert kinds == [dm_env.StepType.MID, dm_env.StepType.MID, dm_env.StepType.LAST] + [
        dm_env.StepType.FIRST
    ]
    assert env.max_steps == 3 and env.task_info.max_steps == 3


def test_termination_wins_over_the_time_limit_on_the_same_step():
    env = envs.load("inverted_pendulum", seed=0, max_steps=1)
    env.reset_to_state([0.0, 0.19], [0.0, 5.0])
    ts = env.step(np.zeros(1))
    assert ts.last() and ts.discount == 0.0
    env.reset_to_state([0.0, 0.0], [0.0, 0.0])
    ts = env.step(np.zeros(1))
    assert ts.last() and ts.discount == 1.0


def test_step_before_reset_starts_an_episode():
    env = envs.load("inverted_pendulum", seed=0)
    assert env.episode_over
    assert env.step(np.zeros(1)).first()
    assert not env.episode_over


# -------------------------------------------------------------------- seeding


@pytest.mark.parametrize("name", envs.TASK_NAMES)
def test_same_seed_same_episodes_bit_for_bit(name):
    actions = np.random.default_rng(9).uniform(-1, 1, size=(120, 1))
    a, b = envs.load(name, seed=11), envs.load(name, seed=11)
    for _ in range(2):
        assert_same_timesteps(run_episode(a, actions), run_episode(b, actions))


@pytest.mark.parametrize("name", envs.TASK_NAMES)
def test_different_seeds_different_reset_noise(name):
    first = [envs.flat_obs(envs.load(name, seed=s).reset()) for s in range(4)]
    for i in range(4):
        for j in range(i):
            assert not np.array_equal(first[i], first[j])


@pytest.mark.parametrize("name", PENDULUMS)
def test_generator_seed_equals_int_seed(name):
    a = envs.load(name, seed=np.random.default_rng(21))
    b = envs.load(name, seed=21)
    np.testing.assert_array_equal(envs.flat_obs(a.reset()), envs.flat_obs(b.reset()))


def test_generator_seed_works_for_suite_tasks():
    a = envs.load("cartpole:balance", seed=np.random.default_rng(5))
    b = envs.load("cartpole:balance", seed=np.random.default_rng(5))
    np.testing.assert_array_equal(envs.flat_obs(a.reset()), envs.flat_obs(b.reset()))


@given(seed=st.integers(0, 2**63))
def test_state_from_draws_is_numpy_uniform_bit_for_bit(seed):
    for name, cls in TASK_CLASSES.items():
        task = cls(np.random.default_rng(0))
        gym_like = np.random.default_rng(seed)
        qpos = gym_like.uniform(low=-task.qpos_noise, high=task.qpos_noise, size=task.nq)
        if task.qvel_draw == "uniform":
            qvel = gym_like.uniform(low=-task.qvel_noise, high=task.qvel_noise, size=task.nv)
        else:
            qvel = gym_like.standard_normal(task.nv) * task.qvel_noise
        task.rng = np.random.default_rng(seed)
        got_qpos, got_qvel = task.state_from_draws(*task.draw_reset_noise())
        np.testing.assert_array_equal(got_qpos, qpos, err_msg=name)
        np.testing.assert_array_equal(got_qvel, qvel, err_msg=name)


@pytest.mark.parametrize("name", PENDULUMS)
def test_reset_from_draws_reproduces_a_seeded_reset(name):
    env = envs.load(name, seed=0)
    task = env.task
    rng = np.random.default_rng(77)
    u = rng.random(task.nq)
    v = rng.random(task.nv) if task.qvel_draw == "uniform" else rng.standard_normal(task.nv)
    state = task.rng.bit_generator.state
    from_draws = env.reset_from_draws(u, v)
    assert task.rng.bit_generator.state == state  # the task's generator is not used
    seeded = envs.load(name, seed=77).reset()
    np.testing.assert_array_equal(envs.flat_obs(from_draws), envs.flat_obs(seeded))
    assert from_draws.first() and env.step_count == 0


def test_reset_noise_ranges_and_scales():
    env = envs.load("inverted_pendulum", seed=1)
    states = []
    for _ in range(300):
        env.reset()
        states.append(np.concatenate([env.physics.data.qpos, env.physics.data.qvel]))
    states = np.array(states)
    assert np.abs(states).max() <= 0.01
    assert np.abs(states).max(axis=0).min() > 0.009  # every coordinate uses the full range
    env = envs.load("inverted_double_pendulum", seed=1)
    qpos, qvel = [], []
    for _ in range(300):
        env.reset()
        qpos.append(env.physics.data.qpos.copy())
        qvel.append(env.physics.data.qvel.copy())
    qpos, qvel = np.array(qpos), np.array(qvel)
    assert np.abs(qpos).max() <= 0.1
    assert np.abs(qpos).max(axis=0).min() > 0.09
    assert 0.08 < qvel.std(axis=0).min() and qvel.std(axis=0).max() < 0.12
    assert np.abs(qvel).max() > 0.2  # Gaussian tails, not a uniform +-0.1


@pytest.mark.parametrize(
    "name, u, v, error",
    [
        ("inverted_pendulum", [0.5, 1.0], [0.5, 0.5], ValueError),
        ("inverted_pendulum", [0.5, -0.1], [0.5, 0.5], ValueError),
        ("inverted_pendulum", [0.5, 0.5], [0.5, 1.5], ValueError),
        ("inverted_pendulum", [0.5], [0.5, 0.5], ValueError),
        ("inverted_pendulum", [0.5, np.nan], [0.5, 0.5], ValueError),
        ("inverted_pendulum", ["a", "b"], [0.5, 0.5], TypeError),
        ("inverted_double_pendulum", [0.5, 0.5, 0.5], [0.0, np.inf, 0.0], ValueError),
        ("inverted_double_pendulum", [0.5, 0.5, 0.5], [0.0, 0.0], ValueError),
    ],
)
def test_reset_from_draws_rejects_bad_draws(name, u, v, error):
    env = envs.load(name, seed=0)
    env.reset()
    env.step(np.zeros(1))
    before = snapshot(env)
    with pytest.raises(error):
        env.reset_from_draws(u, v)
    assert_same_snapshot(before, snapshot(env))


def test_reset_from_draws_accepts_any_finite_normals():
    env = envs.load("inverted_double_pendulum", seed=0)
    env.reset_from_draws([0.0, 0.5, 0.999], [-3.0, 0.0, 4.0])
    np.testing.assert_allclose(env.physics.data.qvel, [-0.3, 0.0, 0.4])
    np.testing.assert_allclose(env.physics.data.qpos, [-0.1, 0.0, 0.0998])


@pytest.mark.parametrize(
    "qpos, qvel, error",
    [
        ([0.0], [0.0, 0.0], ValueError),
        ([0.0, 0.0], [0.0, 0.0, 0.0], ValueError),
        ([0.0, np.nan], [0.0, 0.0], ValueError),
        ([0.0, 0.0], [np.inf, 0.0], ValueError),
        (["x", "y"], [0.0, 0.0], TypeError),
        ([True, False], [0.0, 0.0], TypeError),
    ],
)
def test_reset_to_state_rejects_bad_states(qpos, qvel, error):
    env = envs.load("inverted_pendulum", seed=0)
    env.reset()
    before = snapshot(env)
    with pytest.raises(error):
        env.reset_to_state(qpos, qvel)
    assert_same_snapshot(before, snapshot(env))


def test_reset_to_state_sets_exactly_that_state():
    env = envs.load("inverted_double_pendulum", seed=0)
    env.reset()
    env.step(np.ones(1))
    ts = env.reset_to_state([0.1, -0.2, 0.3], [1.0, 2.0, -3.0])
    assert ts.first() and ts.reward is None and ts.discount is None
    np.testing.assert_array_equal(env.physics.data.qpos, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(env.physics.data.qvel, [1.0, 2.0, -3.0])
    np.testing.assert_array_equal(env.physics.data.ctrl, [0.0])
    assert env.physics.data.time == 0.0
    assert env.step_count == 0


# -------------------------------------------------------------- action checks


@pytest.mark.parametrize("name", envs.TASK_NAMES)
@pytest.mark.parametrize(
    "action, error",
    [
        (np.zeros(2), ValueError),
        (np.zeros(()), ValueError),
        (np.zeros((1, 1)), ValueError),
        (0.5, ValueError),
        (np.zeros(1, dtype=np.int64), TypeError),
        (np.zeros(1, dtype=bool), TypeError),
        (np.zeros(1, dtype=complex), TypeError),
        (np.array(["a"]), TypeError),
        (np.array([np.nan]), ValueError),
        (np.array([np.inf]), ValueError),
        (np.array([-np.inf], dtype=np.float32), ValueError),
    ],
)
def test_bad_actions_raise_and_leave_the_env_unchanged(name, action, error):
    env = envs.load(name, seed=0)
    env.reset()
    env.step(np.full(1, 0.1))
    before = snapshot(env)
    with pytest.raises(error, match="action"):
        env.step(action)
    assert_same_snapshot(before, snapshot(env))


@pytest.mark.parametrize("name", PENDULUMS)
def test_action_dtypes_and_containers_that_are_accepted(name):
    results = []
    for action in (np.array([0.25]), np.array([0.25], dtype=np.float32), [0.25], (0.25,)):
        env = envs.load(name, seed=3)
        env.reset()
        results.append(envs.flat_obs(env.step(action)))
    for result in results[1:]:
        np.testing.assert_array_equal(result, results[0])


@pytest.mark.parametrize("name", PENDULUMS)
def test_out_of_bound_actions_are_clamped_like_gym(name):
    bound = envs.TASKS[name].action_bound
    a, b = envs.load(name, seed=3), envs.load(name, seed=3)
    a.reset(), b.reset()
    for sign in (1.0, -1.0):
        ta, tb = a.step(np.array([sign * 10 * bound])), b.step(np.array([sign * bound]))
        np.testing.assert_array_equal(envs.flat_obs(ta), envs.flat_obs(tb))


# ------------------------------------------- the dm_control interface is kept


@pytest.mark.parametrize("name", PENDULUMS)
def test_stock_control_environment_driving_the_task_agrees(name):
    """The lean step gives what a stock control.Environment gives with the same task."""
    cls = TASK_CLASSES[name]
    lean = envs.load(name, seed=5)
    physics = make_physics(name)
    stock = control.Environment(
        physics,
        cls(np.random.default_rng(5)),
        n_sub_steps=cls.frame_skip,
        legacy_step=False,
        time_limit=1000 * cls.frame_skip * physics.timestep(),
    )
    actions = np.random.default_rng(1).uniform(-1, 1, size=(150, 1))
    for _ in range(2):
        assert_same_timesteps(run_episode(lean, actions), run_episode(stock, actions))


def test_pendulum_environment_checks_its_arguments():
    physics = make_physics("inverted_pendulum")
    info = envs.TASKS["inverted_pendulum"]
    with pytest.raises(TypeError):
        envs.PendulumEnvironment(physics, object(), task_info=info)
    wrong = envs.InvertedDoublePendulum(np.random.default_rng(0))
    with pytest.raises(ValueError):
        envs.PendulumEnvironment(physics, wrong, task_info=info)


@pytest.mark.parametrize("name, suite_name", [(n, n.split(":")[1]) for n in SUITE])
def test_suite_tasks_are_dm_controls_own(name, suite_name):
    from dm_control import suite

    ours = envs.load(name, seed=2)
    stock = suite.load("cartpole", suite_name, task_kwargs={"random": 2})
    actions = np.sin(np.arange(60.0))[:, None]
    assert_same_timesteps(run_episode(ours, actions), run_episode(stock, actions))


# ------------------------------------------------------------ Gymnasium adapter


def test_adapter_reset_and_step_api():
    adapter = envs.GymnasiumAdapter.make("inverted_pendulum", seed=3)
    obs, info = adapter.reset(seed=8)
    assert obs.shape == (4,) and obs.dtype == np.float64 and info == {}
    np.testing.assert_array_equal(
        obs, envs.flat_obs(envs.load("inverted_pendulum", seed=8).reset())
    )
    obs, reward, terminated, truncated, info = adapter.step(np.zeros(1))
    assert obs.shape == (4,)
    assert reward == 1.0 and not terminated and not truncated and info == {}
    assert adapter.unwrapped is adapter and adapter.obs_dim == 4


def test_adapter_terminated_truncated_and_reset_enforcement():
    adapter = envs.GymnasiumAdapter.make("inverted_pendulum", seed=0, max_steps=2)
    with pytest.raises(RuntimeError):
        adapter.step(np.zeros(1))
    # Falls on its first step: terminated, not truncated.
    adapter.reset(options={"qpos": [0.0, 0.19], "qvel": [0.0, 5.0]})
    assert adapter.step(np.zeros(1))[2:4] == (True, False)
    with pytest.raises(RuntimeError):
        adapter.step(np.zeros(1))
    # Balanced: truncated at max_steps.
    adapter.reset(options={"qpos": [0.0, 0.0], "qvel": [0.0, 0.0]})
    assert adapter.step(np.zeros(1))[2:4] == (False, False)
    assert adapter.step(np.zeros(1))[2:4] == (False, True)
    # Falls exactly at the limit: both, as Gymnasium's TimeLimit reports it.
    adapter.reset(options={"qpos": [0.0, 0.15], "qvel": [0.0, 1.0]})
    flags = [adapter.step(np.zeros(1))[2:4] for _ in range(2)]
    assert flags == [(False, False), (True, True)]


def test_adapter_reset_options_and_checks():
    adapter = envs.GymnasiumAdapter.make("inverted_double_pendulum", seed=0)
    obs, _ = adapter.reset(options={"qpos_draws": [0.5, 0.5, 0.5], "qvel_draws": [0, 0, 0]})
    np.testing.assert_allclose(obs[:5], [0.0, 0.0, 0.0, 1.0, 1.0], atol=1e-15)
    with pytest.raises(ValueError):
        adapter.reset(options={"qpos": [0.0, 0.0, 0.0]})
    with pytest.raises(TypeError):
        adapter.reset(seed=1.5)
    with pytest.raises(ValueError):
        adapter.reset(seed=-2)
    with pytest.raises(TypeError):
        envs.GymnasiumAdapter(object())
    suite_adapter = envs.GymnasiumAdapter.make("cartpole:balance", seed=0)
    with pytest.raises(ValueError):
        suite_adapter.reset(options={"qpos": [0.0], "qvel": [0.0]})


def test_adapter_on_a_suite_task_reseeds_it():
    adapter = envs.GymnasiumAdapter.make("cartpole:two_poles", seed=0)
    first, _ = adapter.reset(seed=4)
    again, _ = adapter.reset(seed=4)
    np.testing.assert_array_equal(first, again)
    assert first.shape == (8,)
    _, reward, terminated, truncated, _ = adapter.step(np.zeros(1))
    assert isinstance(reward, float) and not terminated and not truncated
