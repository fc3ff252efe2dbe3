"""Ornstein-Uhlenbeck noise: the Euler-Maruyama step, its inputs, its statistics."""

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.agent.config import NoiseConfig
from refcla.agent.noise import OrnsteinUhlenbeck


def test_defaults_come_from_noise_config():
    ou = OrnsteinUhlenbeck(3)
    assert (ou.theta, ou.sigma, ou.dt) == (0.15, 0.2, 1.0)
    assert ou.config == NoiseConfig()
    np.testing.assert_array_equal(ou.state, np.zeros(3))


def test_config_keywords_and_deprecated_names_agree():
    config = NoiseConfig(ou_theta=0.3, ou_sigma=0.1, ou_dt=0.5)
    by_config = OrnsteinUhlenbeck(2, config)
    by_keywords = OrnsteinUhlenbeck(2, ou_theta=0.3, ou_sigma=0.1, ou_dt=0.5)
    with pytest.warns(DeprecationWarning, match="ou_dt"):
        by_old_names = OrnsteinUhlenbeck(2, theta=0.3, sigma=0.1, dt=0.5)
    for ou in (by_config, by_keywords, by_old_names):
        assert ou.config == config and (ou.theta, ou.sigma, ou.dt) == (0.3, 0.1, 0.5)
    with pytest.raises(TypeError, match="not both"):
        OrnsteinUhlenbeck(2, config, ou_dt=1.0)
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['scale'\]"):
        OrnsteinUhlenbeck(2, scale=1.0)
    with pytest.raises(TypeError, match="NoiseConfig"):
        OrnsteinUhlenbeck(2, 0.15)


def test_hand_computed_steps():
    # x1 = 0 + 0.15 * (0 - 0) * 0.01 + 0.2 * sqrt(0.01) * n = 0.02 * n
    # x2 = x1 + 0.15 * (0 - x1) * 0.01 = x1 * (1 - 0.0015) with n = 0
    ou = OrnsteinUhlenbeck(2, ou_dt=1e-2)
    np.testing.assert_allclose(ou.step(np.array([1.0, -2.0])), [0.02, -0.04], rtol=1e-15)
    np.testing.assert_allclose(ou.step(np.zeros(2)), [0.01997, -0.03994], rtol=1e-14)
    ou.reset()
    np.testing.assert_array_equal(ou.state, [0.0, 0.0])
    shifted = OrnsteinUhlenbeck(1, ou_theta=0.5, ou_sigma=0.0, ou_dt=1.0, mu=2.0)
    shifted.step(np.zeros(1))  # from mu, nothing moves
    shifted._x[...] = 0.0
    np.testing.assert_array_equal(shifted.step(np.array([7.0])), [1.0])  # 0 + 0.5 * 2 * 1


@given(
    size=st.integers(1, 6),
    theta=st.floats(0, 2),
    sigma=st.floats(0, 2),
    dt=st.floats(1e-4, 1),
    mu=st.floats(-3, 3),
    steps=st.integers(1, 5),
    seed=st.integers(0, 2**32 - 1),
)
def test_step_is_the_stated_formula(size, theta, sigma, dt, mu, steps, seed):
    rng = np.random.default_rng(seed)
    ou = OrnsteinUhlenbeck(size, NoiseConfig(ou_theta=theta, ou_sigma=sigma, ou_dt=dt), mu=mu)
    x = np.full(size, mu)
    for _ in range(steps):
        n = rng.standard_normal(size)
        x = x + theta * (mu - x) * dt + (sigma * math.sqrt(dt)) * n
        np.testing.assert_array_equal(ou.step(n), x)


def test_sample_draws_standard_normals_from_the_generator():
    a, b = OrnsteinUhlenbeck(4), OrnsteinUhlenbeck(4)
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    for _ in range(5):
        np.testing.assert_array_equal(a.sample(r1), b.step(r2.standard_normal(4)))


@pytest.mark.parametrize("dt", [1e-2, 1.0])
def test_variance_matches_the_ar1_recursion(dt):
    # x_k is AR(1) with coefficient a = 1 - theta dt and innovation sd s = sigma sqrt(dt):
    # Var x_k = s^2 (1 - a^(2k)) / (1 - a^2) from x_0 = 0. 20,000 independent coordinates.
    ou = OrnsteinUhlenbeck(20_000, ou_dt=dt)
    rng = np.random.default_rng(0)
    k = 300
    for _ in range(k):
        x = ou.sample(rng)
    a, s = 1 - 0.15 * dt, 0.2 * math.sqrt(dt)
    var = s**2 * (1 - a ** (2 * k)) / (1 - a**2)
    assert x.var() == pytest.approx(var, rel=0.04)
    assert abs(x.mean()) < 4 * math.sqrt(var / 20_000)


def test_float32_and_pickle_resume():
    ou = OrnsteinUhlenbeck(3, dtype=np.float32)
    rng = np.random.default_rng(1)
    for _ in range(3):
        x = ou.sample(rng)
    assert x.dtype == np.float32
    copy = pickle.loads(pickle.dumps(ou))
    n = np.random.default_rng(2).standard_normal(3)
    np.testing.assert_array_equal(copy.step(n), ou.step(n))
    other = OrnsteinUhlenbeck(3, dtype=np.float32)
    other.load_state_dict(ou.state_dict())
    np.testing.assert_array_equal(other.step(n), ou.step(n))


def test_validation_leaves_the_state_unchanged():
    ou = OrnsteinUhlenbeck(2)
    ou.step(np.array([1.0, 1.0]))
    before = ou.state
    with pytest.raises(ValueError, match="normals"):
        ou.step(np.zeros(3))
    with pytest.raises(ValueError, match="normals"):
        ou.step(np.array([np.nan, 0.0]))
    with pytest.raises(TypeError, match="rng"):
        ou.sample(np.random.RandomState(0))
    with pytest.raises(ValueError, match="state"):
        ou.load_state_dict({"x": np.zeros(5)})
    np.testing.assert_array_equal(ou.state, before)
    for kwargs, name in [
        (dict(size=0), "size must be an int >= 1"),
        (dict(size=2, ou_dt=0.0), r"ou_dt must be a finite real number > 0"),
        (dict(size=2, ou_sigma=-1.0), r"ou_sigma must be a finite real number >= 0"),
        (dict(size=2, ou_theta=float("nan")), r"ou_theta must be a finite real number >= 0"),
        (dict(size=2, mu=[1.0, 2.0, 3.0]), "mu"),
    ]:
        with pytest.raises(ValueError, match=name):
            OrnsteinUhlenbeck(**kwargs)
    with pytest.raises(TypeError, match="size"):
        OrnsteinUhlenbeck(2.0)
