"""DDPG: Eq. (3) TD errors, Eq. (4) and Eq. (5) gradients, one update (Alg. 1 l. 19-23).

The two losses are checked against central finite differences of a plain NumPy reference
(relative error below 1e-6, float64, Hypothesis-drawn agents, batches and IS weights); a
whole update is checked against that reference composed with the optimiser formulas and the
soft update; checkpoints resume bit for bit; float32 agents compute in float32 throughout.
"""

import types

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import refcla.agent.ddpg as ddpg_mod
import refcla.agent.mlp as mlp_mod
import refcla.agent.nn_kernels as kernels_mod
import refcla.agent.optim as optim_mod
from refcla.agent.config import AgentConfig
from refcla.agent.ddpg import DDPG, NonFiniteError
from refcla.agent.nn import MLP

H = 1e-5  # finite-difference step
TOL = 1e-6  # relative error bound
FLOOR = 1e-3  # gradients below FLOOR * max(1, |loss|) are compared relative to that floor
KINK = 1e-3  # ReLU pre-activations closer to 0 than this are rejected


# -- plain NumPy reference -------------------------------------------------------------------


def forward_ref(net, x, side=None):
    """Pre-activations (list) and output of ``net`` with explicit concatenation."""
    zs, h = [], x
    for l, ((w, b), a) in enumerate(zip(net.weights(), net.activations, strict=True)):
        inp = np.concatenate([h, side], axis=1) if side is not None and l == net.side_layer else h
        z = inp @ w + b
        zs.append(z)
        h = {"relu": lambda v: np.maximum(v, 0), "tanh": np.tanh, "identity": lambda v: v}[a](z)
    return zs, h


def target_ref(agent, b):
    """Eq. (3): y = r + gamma (1 - d) Q'(s', mu'(s'))."""
    a2 = agent.action_bound * forward_ref(agent.actor_target, b.next_obs)[1]
    q2 = forward_ref(agent.critic_target, b.next_obs, a2)[1][:, 0]
    return b.rew + agent.config["gamma"] * (1.0 - b.done) * q2


def critic_loss_ref(agent, b, w, y):
    """Eq. (4) with IS weights, the target ``y`` held fixed; returns (TD errors, loss)."""
    td = y - forward_ref(agent.critic, b.obs, b.act)[1][:, 0]
    return td, float(np.mean(w * td**2))


def actor_loss_ref(agent, b):
    """Eq. (5): -(1/K) sum Q(s_i, mu(s_i))."""
    mu = agent.action_bound * forward_ref(agent.actor, b.obs)[1]
    return float(-np.mean(forward_ref(agent.critic, b.obs, mu)[1][:, 0]))


def losses_ref(agent, b, w):
    """TD errors, critic loss and actor loss."""
    td, lc = critic_loss_ref(agent, b, w, target_ref(agent, b))
    return td, lc, actor_loss_ref(agent, b)


def relu_margin(agent, b):
    mu = agent.action_bound * forward_ref(agent.actor, b.obs)[1]
    zs = forward_ref(agent.critic, b.obs, b.act)[0] + forward_ref(agent.critic, b.obs, mu)[0]
    zs += forward_ref(agent.actor, b.obs)[0][:-1]
    return min(np.abs(z).min() for z in zs[:-1]) if len(zs) > 1 else np.inf


def make_batch(rng, k, obs_dim, act_dim, bound, dtype=np.float64):
    return types.SimpleNamespace(
        obs=rng.standard_normal((k, obs_dim)).astype(dtype),
        act=(rng.uniform(-1, 1, (k, act_dim)) * bound).astype(dtype),
        rew=rng.standard_normal(k).astype(dtype),
        next_obs=rng.standard_normal((k, obs_dim)).astype(dtype),
        done=(rng.random(k) < 0.3),
    )


@st.composite
def setups(draw, **fixed):
    """A small float64 agent (targets differ from the networks), a batch and IS weights."""
    obs_dim = draw(st.integers(1, 4))
    act_dim = draw(st.integers(1, 3))
    hidden = tuple(draw(st.lists(st.integers(1, 5), min_size=1, max_size=2)))
    action_layer = draw(st.integers(0, len(hidden)))
    k = draw(st.integers(1, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    bound = rng.uniform(0.5, 3.0, act_dim)
    options = dict(
        hidden=hidden,
        action_layer=action_layer,
        gamma=draw(st.floats(0.0, 1.0)),
        tau=draw(st.floats(1e-3, 1.0)),
        optimizer=draw(st.sampled_from(["adamax", "adam"])),
        critic_for_actor=draw(st.sampled_from(["updated", "pre_update"])),
        critic_weight_decay=draw(st.sampled_from([0.0, 1e-2])),
        hidden_init=1.0,
        final_init=1.0,
    )
    options.update(fixed)
    agent = DDPG(obs_dim, act_dim, bound, rng, **options)
    p = agent.get_parameters()
    agent.set_parameters(
        actor_target=p["actor_target"] + 0.1 * rng.standard_normal(p["actor"].size),
        critic_target=p["critic_target"] + 0.1 * rng.standard_normal(p["critic"].size),
    )
    b = make_batch(rng, k, obs_dim, act_dim, bound)
    w = rng.uniform(0.0, 1.0, k)
    return agent, b, w, rng


def assert_fd(loss, array, analytic, coords):
    for i in coords:
        old = array.flat[i]
        array.flat[i] = old + H
        fp = loss()
        array.flat[i] = old - H
        fm = loss()
        array.flat[i] = old
        num = (fp - fm) / (2 * H)
        a = analytic.flat[i]
        # the quotient's own rounding error is about eps * |loss| / H, hence the floor
        err = abs(num - a) / max(abs(num), abs(a), FLOOR * max(1.0, abs(fp)))
        assert err < TOL, (i, num, a, err)


def coords_of(size, rng, k=20):
    return range(size) if size <= k else rng.choice(size, size=k, replace=False)


def states_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


# -- gradients of the two losses -------------------------------------------------------------


@given(setups())
def test_critic_gradient_matches_finite_differences(setup):
    """Eq. (4) with IS weights: d/d theta^Q of (1/K) sum w_i (y_i - Q(s_i, a_i))^2."""
    agent, b, w, rng = setup
    assume(relu_margin(agent, b) > KINK)
    g = agent.gradients(b, w)
    td, lc, _ = losses_ref(agent, b, w)
    np.testing.assert_allclose(g["td_errors"], td, rtol=1e-12, atol=1e-12)
    assert g["critic_loss"] == pytest.approx(lc, rel=1e-12, abs=1e-14)
    y = target_ref(agent, b)
    assert_fd(
        lambda: critic_loss_ref(agent, b, w, y)[1],
        agent.critic.params,
        g["critic_grad"],
        coords_of(agent.critic.n_params, rng),
    )


@given(setups())
def test_actor_gradient_matches_finite_differences(setup):
    """Eq. (5): d/d theta^mu of -(1/K) sum Q(s_i, mu(s_i)), through the critic's action input."""
    agent, b, w, rng = setup
    assume(relu_margin(agent, b) > KINK)
    g = agent.gradients(b, w)
    assert g["actor_loss"] == pytest.approx(actor_loss_ref(agent, b), rel=1e-12, abs=1e-14)
    assert_fd(
        lambda: actor_loss_ref(agent, b),
        agent.actor.params,
        g["actor_grad"],
        coords_of(agent.actor.n_params, rng),
    )


# -- one update ---------------------------------------------------------------------------------


def optimiser_ref(kind, theta, grad, state, lr, wd, mask):
    """One step of the optimiser formulas (refcla.agent.nn docstrings) in plain NumPy."""
    t = int(state["t"]) + 1
    g = grad + wd * mask * theta
    m = 0.9 * state["m"] + 0.1 * g
    if kind == "adamax":
        u = np.maximum(0.999 * state["u"], np.abs(g))
        return theta - lr / (1 - 0.9**t) * m / (u + 1e-8)
    v = 0.999 * state["v"] + 0.001 * g * g
    return theta - lr * (m / (1 - 0.9**t)) / (np.sqrt(v / (1 - 0.999**t)) + 1e-8)


def optimiser_state(agent, name):
    d = agent.state_dict()
    prefix = f"{name}_optimizer/"
    return {k[len(prefix) :]: v for k, v in d.items() if k.startswith(prefix)}


@given(setups(), st.integers(0, 3))
def test_update_equals_reference_composition(setup, warm):
    agent, b, w, rng = setup
    for _ in range(warm):  # non-trivial optimiser state
        agent.update(make_batch(rng, len(w), agent.obs_dim, agent.act_dim, agent.action_bound), w)
    c = agent.config
    before = agent.get_parameters()
    g = agent.gradients(b, w)
    mask = agent.critic.weight_mask()
    kind = c["optimizer"]
    critic_new = optimiser_ref(
        kind,
        before["critic"],
        g["critic_grad"],
        optimiser_state(agent, "critic"),
        c["critic_lr"],
        c["critic_weight_decay"],
        mask,
    )
    if c["critic_for_actor"] == "updated":
        # the actor gradient at the updated critic
        clone = DDPG.from_parameters(
            agent.obs_dim,
            agent.act_dim,
            agent.action_bound,
            actor=before["actor"],
            critic=critic_new,
            **_options(c),
        )
        actor_grad = clone.gradients(b, w)["actor_grad"]
    else:
        actor_grad = g["actor_grad"]
    actor_new = optimiser_ref(
        kind, before["actor"], actor_grad, optimiser_state(agent, "actor"), c["actor_lr"], 0.0, 0.0
    )
    td = agent.update(b, w)
    after = agent.get_parameters()
    tau = c["tau"]
    np.testing.assert_allclose(td, g["td_errors"], rtol=0, atol=0)
    np.testing.assert_allclose(after["critic"], critic_new, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(after["actor"], actor_new, rtol=1e-11, atol=1e-13)
    # Alg. 1 l. 22-23, l. 23 with theta^mu (the paper's tau * theta^Q is a typo)
    np.testing.assert_allclose(
        after["critic_target"],
        tau * critic_new + (1 - tau) * before["critic_target"],
        rtol=1e-11,
        atol=1e-13,
    )
    np.testing.assert_allclose(
        after["actor_target"],
        tau * actor_new + (1 - tau) * before["actor_target"],
        rtol=1e-11,
        atol=1e-13,
    )
    assert agent.updates == warm + 1


def _options(config):
    keep = (
        "hidden",
        "actor_lr",
        "critic_lr",
        "gamma",
        "tau",
        "critic_weight_decay",
        "action_layer",
        "optimizer",
        "critic_for_actor",
    )
    return {k: config[k] for k in keep}


def test_terminations_do_not_bootstrap_and_timeouts_do():
    rng = np.random.default_rng(0)
    agent = DDPG(3, 1, 2.0, rng, hidden=(8, 6), final_init=1.0)
    b = make_batch(rng, 6, 3, 1, 2.0)
    b.done = np.array([True, False, True, False, False, True])
    td = agent.td_errors(b.obs, b.act, b.rew, b.next_obs, b.done)
    q = forward_ref(agent.critic, b.obs, b.act)[1][:, 0]
    a2 = 2.0 * forward_ref(agent.actor_target, b.next_obs)[1]
    q2 = forward_ref(agent.critic_target, b.next_obs, a2)[1][:, 0]
    np.testing.assert_array_equal(td[b.done], (b.rew - q)[b.done])
    np.testing.assert_allclose(td[~b.done], (b.rew + 0.99 * q2 - q)[~b.done], rtol=1e-13)


def test_targets_start_equal_and_actor_target_tracks_the_actor():
    rng = np.random.default_rng(1)
    agent = DDPG(4, 2, 1.0, rng, hidden=(6, 5), tau=0.5)
    p = agent.get_parameters()
    np.testing.assert_array_equal(p["actor"], p["actor_target"])
    np.testing.assert_array_equal(p["critic"], p["critic_target"])
    agent.update(make_batch(rng, 8, 4, 2, 1.0), np.ones(8))
    q = agent.get_parameters()
    np.testing.assert_allclose(q["actor_target"], 0.5 * q["actor"] + 0.5 * p["actor"], rtol=1e-14)
    np.testing.assert_allclose(
        q["critic_target"], 0.5 * q["critic"] + 0.5 * p["critic"], rtol=1e-14
    )


def test_paper_defaults_and_architecture():
    agent = DDPG(11, 1, 1.0, np.random.default_rng(0))
    c = agent.config
    assert c["hidden"] == (400, 300) and c["optimizer"] == "adamax"
    assert (c["actor_lr"], c["critic_lr"], c["gamma"], c["tau"]) == (1e-4, 1e-3, 0.99, 1e-2)
    assert agent.actor.sizes == (11, 400, 300, 1)
    assert agent.actor.activations == ("relu", "relu", "tanh")
    assert agent.critic.sizes == (11, 400, 300, 1) and agent.critic.side_layer == 1
    assert agent.critic.layout()[2] == ("W1", 4800, (401, 300))  # action rows last
    input_layer = DDPG(11, 1, 1.0, np.random.default_rng(0), action_layer=0)
    assert input_layer.critic.layout()[0] == ("W0", 0, (12, 400))


# -- acting and TD errors ---------------------------------------------------------------------


def test_act_single_and_batch():
    rng = np.random.default_rng(2)
    bound = np.array([0.5, 3.0])
    agent = DDPG(3, 2, bound, rng, hidden=(7, 5), final_init=2.0)
    obs = rng.standard_normal((9, 3)) * 5
    a = agent.act(obs)
    assert a.shape == (9, 2)
    np.testing.assert_allclose(a, bound * forward_ref(agent.actor, obs)[1], rtol=1e-14)
    assert np.all(np.abs(a) <= bound)
    one = agent.act(obs[4])
    assert one.shape == (2,)
    np.testing.assert_array_equal(one, a[4])
    np.testing.assert_array_equal(agent.act(obs[4]), one)  # deterministic, no noise
    with pytest.raises(ValueError, match="obs"):
        agent.act(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        agent.act(np.array([0.0, np.nan, 0.0]))


@given(n=st.integers(1, 40), chunk=st.integers(1, 16), seed=st.integers(0, 2**32 - 1))
def test_td_errors_chunks_agree(n, chunk, seed):
    rng = np.random.default_rng(seed)
    a = DDPG(3, 1, 1.0, np.random.default_rng(7), hidden=(5, 4), td_chunk=chunk, final_init=1.0)
    b = DDPG(3, 1, 1.0, np.random.default_rng(7), hidden=(5, 4), final_init=1.0)
    batch = make_batch(rng, n, 3, 1, 1.0)
    args = (batch.obs, batch.act, batch.rew, batch.next_obs, batch.done)
    td = a.td_errors(*args)
    np.testing.assert_allclose(td, b.td_errors(*args), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(td, losses_ref(a, batch, np.ones(n))[0], rtol=1e-12, atol=1e-13)


def test_td_errors_and_gradients_change_nothing():
    rng = np.random.default_rng(3)
    agent = DDPG(3, 1, 1.0, rng, hidden=(5, 4))
    agent.update(make_batch(rng, 4, 3, 1, 1.0), np.ones(4))
    before = agent.state_dict()
    b = make_batch(rng, 6, 3, 1, 1.0)
    agent.td_errors(b.obs, b.act, b.rew, b.next_obs, b.done)
    agent.gradients(b, np.ones(6))
    agent.act(b.obs)
    states_equal(agent.state_dict(), before)


# -- state, resume, construction from explicit weights -----------------------------------------


@pytest.mark.parametrize("mode", ["updated", "pre_update"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_resume_is_bit_identical(tmp_path, mode, dtype):
    rng = np.random.default_rng(4)
    kw = dict(hidden=(9, 7), critic_for_actor=mode, dtype=dtype, critic_weight_decay=1e-2)
    a = DDPG(5, 2, 1.5, np.random.default_rng(10), **kw)
    batches = [make_batch(rng, 8, 5, 2, 1.5, dtype) for _ in range(6)]
    weights = [rng.uniform(0.2, 1, 8).astype(dtype) for _ in range(6)]
    for b, w in zip(batches[:3], weights[:3], strict=True):
        a.update(b, w)
    np.savez(tmp_path / "agent.npz", **a.state_dict())
    b_agent = DDPG(5, 2, 1.5, np.random.default_rng(99), **kw)
    with np.load(tmp_path / "agent.npz") as f:
        b_agent.load_state_dict(dict(f))
    tds = []
    for ag in (a, b_agent):
        tds.append([ag.update(b, w) for b, w in zip(batches[3:], weights[3:], strict=True)])
    for x, y in zip(*tds, strict=True):
        np.testing.assert_array_equal(x, y)
    states_equal(a.state_dict(), b_agent.state_dict())


def test_pickled_agent_continues_identically():
    import pickle

    rng = np.random.default_rng(5)
    a = DDPG(4, 1, 1.0, np.random.default_rng(0), hidden=(6, 5))
    batches = [make_batch(rng, 8, 4, 1, 1.0) for _ in range(4)]
    a.update(batches[0], np.ones(8))
    b = pickle.loads(pickle.dumps(a))
    for net in (b.actor, b.critic, b.actor_target, b.critic_target):  # views rebuilt
        assert all(np.shares_memory(w, net.params) for w in net._w_main + net._b)
    for batch in batches[1:]:
        np.testing.assert_array_equal(a.update(batch, np.ones(8)), b.update(batch, np.ones(8)))
    states_equal(a.state_dict(), b.state_dict())


def test_foreign_states_are_rejected_and_change_nothing():
    a = DDPG(5, 2, 1.5, np.random.default_rng(0), hidden=(9, 7))
    other = DDPG(5, 2, 1.5, np.random.default_rng(1), hidden=(9, 8))
    before = a.state_dict()
    with pytest.raises(ValueError, match="hidden"):
        a.load_state_dict(other.state_dict())
    bad = dict(before)
    bad["critic"] = bad["critic"][:-1]
    with pytest.raises(ValueError, match="critic"):
        a.load_state_dict(bad)
    bad = dict(before)
    bad["actor_optimizer/m"] = np.zeros(3)
    with pytest.raises(ValueError, match="shape"):
        a.load_state_dict(bad)
    bad = dict(before)
    del bad["updates"]
    with pytest.raises(ValueError, match="updates"):
        a.load_state_dict(bad)
    with pytest.raises(ValueError, match="refcla.agent.ddpg"):
        a.load_state_dict({"format": np.array("something else")})
    states_equal(a.state_dict(), before)


def test_from_parameters_and_set_parameters():
    a = DDPG(3, 1, 2.0, np.random.default_rng(0), hidden=(6, 4), action_layer=0)
    p = a.get_parameters()
    b = DDPG.from_parameters(3, 1, 2.0, hidden=(6, 4), action_layer=0, **p)
    states_equal(a.state_dict(), b.state_dict())
    c = DDPG.from_parameters(
        3, 1, 2.0, hidden=(6, 4), action_layer=0, actor=p["actor"], critic=p["critic"]
    )
    np.testing.assert_array_equal(c.get_parameters()["critic_target"], p["critic"])
    before = a.state_dict()
    with pytest.raises(ValueError, match="finite"):
        a.set_parameters(actor=p["actor"] + 1, critic=np.full_like(p["critic"], np.nan))
    with pytest.raises(ValueError, match="unknown network"):
        a.set_parameters(policy=p["actor"])
    states_equal(a.state_dict(), before)
    with pytest.raises(TypeError, match="rng"):
        DDPG.from_parameters(3, 1, 2.0, rng=np.random.default_rng(0), **p)


# -- divergence -------------------------------------------------------------------------------


def tiny_agent(mode="pre_update", **overrides):
    """obs 1, act 1, one hidden unit; the action enters the output layer."""
    agent = DDPG(1, 1, 1.0, np.random.default_rng(0), hidden=(1,), critic_for_actor=mode)
    crit = agent.critic  # W0 (1, 1), b0, W1 (2, 1) = [h row, action row], b1
    p = {"critic": np.array([1.0, 0.0, 1.0, 1.0, 0.0]), "actor": np.array([1.0, 0.0, 1.0, 0.0])}
    p.update(overrides)
    assert crit.n_params == p["critic"].size
    agent.set_parameters(
        critic=p["critic"], critic_target=p["critic"], actor=p["actor"], actor_target=p["actor"]
    )
    return agent


def one_batch(obs=1.0, rew=0.0, done=True, k=2):
    return types.SimpleNamespace(
        obs=np.full((k, 1), obs),
        act=np.zeros((k, 1)),
        rew=np.full(k, rew),
        next_obs=np.full((k, 1), obs),
        done=np.full(k, done),
    )


@pytest.mark.filterwarnings("ignore:overflow encountered", "ignore:invalid value encountered")
@pytest.mark.parametrize("mode", ["updated", "pre_update"])
def test_non_finite_td_errors_raise_and_change_nothing(mode):
    agent = tiny_agent(mode, critic=np.array([1e300, 0.0, 1e300, 1.0, 0.0]))
    before = agent.state_dict()
    with pytest.raises(NonFiniteError, match="TD errors") as info:
        agent.update(one_batch(obs=10.0), np.ones(2))
    assert isinstance(info.value, FloatingPointError)
    assert info.value.what == "TD errors" and not info.value.partial
    states_equal(agent.state_dict(), before)


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("mode", ["updated", "pre_update"])
def test_non_finite_critic_gradient_raises_and_changes_nothing(mode):
    # h = 1e300 and W1_h = 1e-300: Q is finite, but dL/dW1_h = h * dL/dQ overflows.
    agent = tiny_agent(mode, critic=np.array([1e300, 0.0, 1e-300, 1.0, 0.0]))
    before = agent.state_dict()
    with pytest.raises(NonFiniteError, match="critic gradient"):
        agent.update(one_batch(rew=1e10), np.ones(2))
    states_equal(agent.state_dict(), before)


def test_non_finite_actor_gradient(monkeypatch):
    for mode in ("pre_update", "updated"):
        agent = tiny_agent(mode)
        before = agent.state_dict()
        real = DDPG._actor_gradient

        def poisoned(self, *args, real=real, **kw):
            g = real(self, *args, **kw)
            g[0] = np.nan
            return g

        monkeypatch.setattr(DDPG, "_actor_gradient", poisoned)
        with pytest.raises(NonFiniteError, match="actor gradient") as info:
            agent.update(one_batch(), np.ones(2))
        monkeypatch.undo()
        after = agent.state_dict()
        np.testing.assert_array_equal(after["actor"], before["actor"])
        np.testing.assert_array_equal(after["actor_target"], before["actor_target"])
        if mode == "pre_update":
            assert not info.value.partial
            states_equal(after, before)
        else:
            # the critic step had been applied; the exception says so
            assert info.value.partial and "had been applied" in str(info.value)
            assert not np.array_equal(after["critic"], before["critic"])
        assert "DDPG update 1;" in str(info.value) and agent.updates == 0


def test_check_finite_names_the_network():
    agent = tiny_agent()
    agent.check_finite()
    agent.actor_target.params[1] = np.inf
    with pytest.raises(NonFiniteError, match="actor_target"):
        agent.check_finite()


# -- validation -------------------------------------------------------------------------------


def test_constructor_validation():
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="rng"):
        DDPG(3, 1, 1.0, 42)
    with pytest.raises(ValueError, match="action_bound"):
        DDPG(3, 2, [1.0, -1.0], rng)
    with pytest.raises(ValueError, match=r"action_layer must be an int in \[0, 2\]"):
        DDPG(3, 1, 1.0, rng, hidden=(4, 3), action_layer=3)
    with pytest.raises(ValueError, match="optimizer must be one of"):
        DDPG(3, 1, 1.0, rng, optimizer="sgd")
    with pytest.raises(ValueError, match="critic_for_actor must be one of"):
        DDPG(3, 1, 1.0, rng, critic_for_actor="later")
    with pytest.raises(ValueError, match=r"tau must be a finite real number in \(0, 1\]"):
        DDPG(3, 1, 1.0, rng, tau=0.0)
    with pytest.raises(ValueError, match=r"gamma must be a finite real number in \[0, 1\]"):
        DDPG(3, 1, 1.0, rng, gamma=1.5)
    with pytest.raises(ValueError, match="obs_dim must be an int >= 1"):
        DDPG(0, 1, 1.0, rng)
    with pytest.raises(ValueError, match="td_chunk must be an int >= 1"):
        DDPG(3, 1, 1.0, rng, td_chunk=0)


def test_config_and_keywords_build_the_same_agent():
    config = AgentConfig(hidden=(5, 4), tau=0.5, optimizer="adam", critic_weight_decay=1e-2)
    a = DDPG(3, 2, 1.5, np.random.default_rng(4), config)
    b = DDPG(
        3,
        2,
        1.5,
        np.random.default_rng(4),
        hidden=[5, 4],
        tau=0.5,
        optimizer="adam",
        critic_weight_decay=1e-2,
    )
    assert a.agent_config == b.agent_config == config
    assert a.config == b.config and a.config["hidden"] == (5, 4)
    for name, p in a.get_parameters().items():
        np.testing.assert_array_equal(p, b.get_parameters()[name])
    assert DDPG(3, 1, 1.0, np.random.default_rng(0)).agent_config == AgentConfig()
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="not both"):
        DDPG(3, 1, 1.0, rng, config, tau=0.1)
    with pytest.raises(TypeError, match="hiden"):
        DDPG(3, 1, 1.0, rng, hiden=(4,))
    with pytest.raises(TypeError, match="AgentConfig"):
        DDPG(3, 1, 1.0, rng, {"tau": 0.1})
    same = DDPG.from_parameters(
        3, 2, 1.5, config=config, actor=a.actor.get_params(), critic=a.critic.get_params()
    )
    assert same.config == a.config


def test_update_validation_changes_nothing():
    rng = np.random.default_rng(0)
    agent = DDPG(3, 1, 1.0, rng, hidden=(5, 4))
    before = agent.state_dict()
    good = make_batch(rng, 4, 3, 1, 1.0)
    w = np.ones(4)
    cases = [
        (dict(obs=good.obs[:, :2]), "obs"),
        (dict(act=good.act[:3]), "act"),
        (dict(rew=np.full(4, np.nan)), "rew"),
        (dict(done=np.array([0, 1, 2, 0])), "done"),
        (dict(next_obs=np.full((4, 3), np.inf)), "next_obs"),
    ]
    for change, name in cases:
        bad = types.SimpleNamespace(**{**vars(good), **change})
        with pytest.raises(ValueError, match=name):
            agent.update(bad, w)
    with pytest.raises(ValueError, match="weights"):
        agent.update(good, -w)
    with pytest.raises(ValueError, match="weights"):
        agent.update(good, np.ones(3))
    with pytest.raises(TypeError, match="next_obs"):
        agent.update(
            types.SimpleNamespace(obs=good.obs, act=good.act, rew=good.rew, done=good.done), w
        )
    states_equal(agent.state_dict(), before)


# -- dtypes -----------------------------------------------------------------------------------


class SpiedUfunc:
    def __init__(self, call, reduce):
        self._call = call
        self.reduce = reduce

    def __call__(self, *args, **kwargs):
        return self._call(*args, **kwargs)


class DtypeSpy:
    """Stands in for ``numpy`` inside refcla.agent.mlp, .optim and .ddpg: every float array
    or float scalar passed to or returned by a numpy function must have ``dtype``."""

    def __init__(self, module, dtype):
        self._module = module
        self._dtype = np.dtype(dtype)
        self.calls = 0

    def check(self, name, values):
        for v in values:
            if isinstance(v, np.ndarray | np.floating) and v.dtype.kind == "f":
                assert v.dtype == self._dtype, f"{name}: {v.dtype}"

    def wrap(self, name, f):
        def spied(*args, **kwargs):
            out = f(*args, **kwargs)
            self.check(name, (*args, *kwargs.values(), out))
            self.calls += 1
            return out

        return spied

    def __getattr__(self, name):
        f = getattr(self._module, name)
        if isinstance(f, np.ufunc):  # keep ufunc methods (reduce) spied too
            return SpiedUfunc(self.wrap(name, f), self.wrap(f"{name}.reduce", f.reduce))
        if not callable(f) or isinstance(f, type):
            return f
        return self.wrap(name, f)


def spy_kernel(kernel, dtype, counter):
    def spied(*args):
        for v in args:
            assert not isinstance(v, float), "a Python float would make the kernel float64"
            if isinstance(v, np.ndarray | np.floating):
                assert v.dtype == dtype, f"{kernel.__name__}: {v.dtype}"
        counter.append(kernel.__name__)
        return kernel(*args)

    return spied


@pytest.mark.parametrize("mode", ["updated", "pre_update"])
@pytest.mark.parametrize("action_layer", [0, 1])
def test_float32_agent_has_no_float64_intermediate(monkeypatch, mode, action_layer):
    rng = np.random.default_rng(0)
    f32 = np.dtype(np.float32)
    agent = DDPG(
        11,
        1,
        1.0,
        rng,
        hidden=(40, 30),
        dtype=np.float32,
        critic_for_actor=mode,
        action_layer=action_layer,
        critic_weight_decay=1e-2,
    )
    b = make_batch(rng, 16, 11, 1, 1.0, np.float32)
    w = rng.uniform(0.1, 1, 16).astype(np.float32)
    spy = DtypeSpy(np, f32)
    kernels = []
    modules = (mlp_mod, optim_mod, ddpg_mod)
    for mod in modules:
        monkeypatch.setattr(mod, "np", spy)
    for name in dir(kernels_mod):
        if name.startswith("nn_"):
            wrapped = spy_kernel(getattr(kernels_mod, name), f32, kernels)
            for mod in modules:
                if hasattr(mod, name):
                    monkeypatch.setattr(mod, name, wrapped)
    td = agent.update(b, w)
    td2 = agent.td_errors(b.obs, b.act, b.rew, b.next_obs, b.done)
    a = agent.act(b.obs[0])
    monkeypatch.undo()
    assert spy.calls > 50 and len(kernels) > 10
    assert td.dtype == td2.dtype == a.dtype == f32
    for key, value in agent.state_dict().items():
        if value.dtype.kind == "f" and not key.startswith("config/"):
            assert value.dtype == f32, key


def test_float32_agent_accepts_float64_inputs():
    rng = np.random.default_rng(0)
    agent = DDPG(3, 1, 1.0, rng, hidden=(5, 4), dtype=np.float32)
    b = make_batch(rng, 4, 3, 1, 1.0)  # float64
    td = agent.update(b, np.ones(4))
    assert td.dtype == np.float32
    ref = DDPG(3, 1, 1.0, np.random.default_rng(0), hidden=(5, 4))
    np.testing.assert_allclose(td, ref.update(b, np.ones(4)), rtol=1e-4, atol=1e-5)


def test_networks_are_mlps():
    agent = DDPG(3, 1, 1.0, np.random.default_rng(0), hidden=(5, 4))
    assert all(
        isinstance(n, MLP)
        for n in (agent.actor, agent.critic, agent.actor_target, agent.critic_target)
    )


# -- no wasted work -----------------------------------------------------------------------------


def needed_products(k, obs, act, h1, h2, mode):
    """(m, k, n) of the BLAS products one update needs, action at the critic's layer 1.
    Width-1 products of the critic's output layer and of the actor's (when act == 1) are
    done inside fused kernels and do not appear."""
    actor_fwd = [(k, obs, h1), (k, h1, h2), (k, h2, act)]
    critic_fwd = [(k, obs, h1), (k, h1, h2), (k, h2, 1)]
    p = actor_fwd + critic_fwd + critic_fwd  # Eq. (3): mu'(s'), Q'(s', .), Q(s, a)
    p += [(h2, k, 1), (h1, k, h2), (act, k, h2), (k, h2, h1), (obs, k, h1)]  # Eq. (4)
    p += actor_fwd + (critic_fwd if mode == "updated" else [(k, h2, 1)])  # Eq. (5) forward
    p += [(k, h2, act)]  # dQ/da: no critic weight gradient, nothing below the action layer
    p += [(h2, k, act)] + ([] if act == 1 else [(k, act, h2)])
    p += [(h1, k, h2), (k, h2, h1), (obs, k, h1)]  # actor gradients, not down to s
    return sorted(p)


@pytest.mark.parametrize("mode", ["updated", "pre_update"])
@pytest.mark.parametrize("act_dim", [1, 2])
def test_update_does_exactly_the_needed_products(monkeypatch, mode, act_dim):
    rng = np.random.default_rng(0)
    agent = DDPG(3, act_dim, 1.0, rng, hidden=(7, 5), critic_for_actor=mode)
    b = make_batch(rng, 6, 3, act_dim, 1.0)
    seen = []
    real = np.matmul

    class Proxy:
        def __getattr__(self, name):
            if name != "matmul":
                return getattr(np, name)

            def matmul(a, b, out=None):
                seen.append((a.shape[0], a.shape[1], b.shape[1]))
                return real(a, b, out=out)

            return matmul

    monkeypatch.setattr(mlp_mod, "np", Proxy())
    monkeypatch.setattr(ddpg_mod, "np", Proxy())
    agent.update(b, np.ones(6))
    monkeypatch.undo()
    assert sorted(seen) == needed_products(6, 3, act_dim, 7, 5, mode)
