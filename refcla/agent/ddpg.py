r"""DDPG: actor, critic, their target networks and one update step (Eqs. (3)–(5), Alg. 1 l. 19–24).

Networks
--------
The actor :math:`\mu(s|\theta^\mu)` maps an observation to an action,
``obs -> 400 -> 300 -> act`` with ReLU hidden layers and a tanh output scaled by the action
bound, :math:`\mu(s) = \bar a \odot \tanh(z)`. The critic :math:`Q(s, a|\theta^Q)` is
``(obs, act) -> 400 -> 300 -> 1`` with ReLU hidden layers and a linear output; the action
enters at the second layer, concatenated to the output of the first hidden layer, as in
original DDPG (Lillicrap et al. 2016); ``action_layer=0`` concatenates it to the observation
instead. The target networks :math:`\mu'` and :math:`Q'` start equal to the networks
(Alg. 1 l. 2). Initialisation and storage are described in :mod:`refcla.agent.nn`.

One update (:meth:`DDPG.update`)
--------------------------------
For a mini-batch of :math:`K` transitions :math:`(s_i, a_i, r_i, s'_i, d_i)` with
importance-sampling weights :math:`w_i` (Eq. (8)):

1. Target and signed TD error (Eq. (3); the paper's :math:`\delta_i` is the square of this):

   .. math::

       y_i = r_i + \gamma\,(1 - d_i)\, Q'(s'_i, \mu'(s'_i)), \qquad
       \delta_i = y_i - Q(s_i, a_i).

   :math:`d_i = 1` marks a termination (no bootstrap); an episode cut by a time limit is
   stored with :math:`d_i = 0` and bootstraps. Evaluated as ``y = r + (gamma * (1 - d)) * Q'``.

2. Critic step (Eq. (4) with the IS weights of Alg. 1 l. 19): one optimiser step on

   .. math::

       L(\theta^Q) = \frac{1}{K} \sum_i w_i\, \delta_i^2, \qquad
       \frac{\partial L}{\partial Q(s_i, a_i)} = -\frac{2}{K}\, w_i\, \delta_i,

   with :math:`y_i` held fixed (no gradient flows into the target networks).

3. Actor step (Eq. (5), Alg. 1 l. 20): one optimiser step on
   :math:`J(\theta^\mu) = -\frac{1}{K}\sum_i Q(s_i, \mu(s_i|\theta^\mu))`, whose gradient is
   :math:`-\frac{1}{K}\sum_i \nabla_a Q(s_i, a)|_{a=\mu(s_i)} \nabla_{\theta^\mu}\mu(s_i)`. Only
   :math:`\partial Q / \partial a` is backpropagated through the critic (no critic weight
   gradient). The critic is the one just updated by step 2 (``critic_for_actor="updated"``,
   the default, as in the sequential reading of Alg. 1) or the one before it
   (``"pre_update"``). The actor loss is not IS-weighted (Eq. (5) has no weights).

4. Soft target updates (Alg. 1 l. 21–23), for both pairs:
   :math:`\theta^{Q'} \leftarrow \tau\theta^Q + (1-\tau)\theta^{Q'}` and
   :math:`\theta^{\mu'} \leftarrow \tau\theta^\mu + (1-\tau)\theta^{\mu'}` (Alg. 1 l. 23 prints
   :math:`\tau\theta^Q`; that is a typo for :math:`\tau\theta^\mu`).

:meth:`DDPG.update` returns the signed :math:`\delta_i` of step 1 (before any step), which the
replay turns into priorities (Eq. (6), Alg. 1 l. 16).

Divergence
----------
:meth:`DDPG.update` checks the TD errors, both losses and both gradients before they are
applied and raises :class:`NonFiniteError` (a ``FloatingPointError``) naming the first
non-finite quantity. The agent is then left exactly as it was before the call, with one
exception: with ``critic_for_actor="updated"`` the actor gradient can only be computed after
the critic step, so when it is the non-finite quantity the critic step stays applied and the
exception's ``partial`` is True. :meth:`DDPG.check_finite` checks every parameter and
optimiser state.

Defaults follow the paper (Sec. III-A): critic lr :math:`10^{-3}`, actor lr :math:`10^{-4}`,
:math:`\gamma = 0.99`, :math:`\tau = 10^{-2}`, hidden layers 400 and 300, Adamax. The critic
weight decay (original DDPG: :math:`10^{-2}`) is not stated by the paper and defaults to 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from refcla.agent.config import AgentConfig, resolve
from refcla.agent.ddpg_state import (
    STATE_CONFIG,
    STATE_FORMAT,
    AgentState,
    NonFiniteError,
    plain_config,
)
from refcla.agent.mlp import MLP, Tape
from refcla.agent.nn_kernels import FINITE_MAX, as_dtype, nn_all_finite
from refcla.agent.optim import Adam, Adamax
from refcla.checks import check_int, check_rng

__all__ = ["DDPG", "NonFiniteError", "STATE_FORMAT"]

_OPTIMIZERS = {"adamax": Adamax, "adam": Adam}


class _Buffers:
    """Tapes and small vectors for batches of up to ``capacity`` rows."""

    def __init__(self, agent: DDPG, capacity: int, with_actor_step: bool) -> None:
        dt = agent.dtype
        self.capacity = capacity
        self.target_actor = agent._actor_target.tape(capacity)
        self.target_critic = agent._critic_target.tape(capacity)
        self.critic = agent._critic.tape(capacity)
        self.next_act = np.zeros((capacity, agent.act_dim), dt)
        self.y = np.zeros(capacity, dt)
        self.td = np.zeros(capacity, dt)
        if with_actor_step:
            self.actor = agent._actor.tape(capacity)
            self.critic_mu = agent._critic.tape(capacity)
            self.mu = np.zeros((capacity, agent.act_dim), dt)
            self.grad_q = np.zeros((capacity, 1), dt)
            self.grad_q_mu = np.zeros((capacity, 1), dt)
            self.grad_mu = np.zeros((capacity, agent.act_dim), dt)
            self.k = 0


class DDPG(AgentState):
    """Deep deterministic policy gradient with hand-written NumPy networks.

    The critic :math:`Q(s, a \\mid \\theta^Q)` approximates the action value of Eq. (1); the
    actor :math:`\\mu(s \\mid \\theta^\\mu)` is the deterministic policy it maximises.

    Parameters
    ----------
    obs_dim, act_dim
        Observation and action widths.
    action_bound
        Positive bound :math:`\\bar a` (scalar or one per action dimension); actions lie in
        ``[-bound, bound]``.
    rng
        ``numpy.random.Generator`` for the initial weights (used only at construction).
    config
        The :class:`~refcla.agent.config.AgentConfig` (hidden widths, action layer, learning
        rates, γ, τ, critic weight decay, optimiser, critic for the actor step), whose
        defaults are the paper's (Sec. III-A). Its fields may instead be given as keywords,
        ``DDPG(..., hidden=(64, 64))`` meaning ``DDPG(..., AgentConfig(hidden=(64, 64)))``
        (not both); they are checked by ``AgentConfig``.
    dtype
        ``float64`` (default) or ``float32`` for all parameters and arithmetic.
    beta1, beta2, eps
        Optimiser constants (see :class:`refcla.agent.nn.Adamax`).
    hidden_init, final_init
        Initialisation half-widths (see :class:`refcla.agent.nn.MLP`).
    td_chunk
        Rows per block in :meth:`td_errors` (bounds its memory; default 1024).

    The last three groups are technical options, not training settings: they stay keywords
    and are not part of ``AgentConfig`` (decision AL1).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        action_bound: float | Sequence[float] | np.ndarray,
        rng: np.random.Generator,
        config: AgentConfig | None = None,
        *,
        dtype: type | np.dtype = np.float64,
        beta1: float = 0.9,
        beta2: float = 0.999,
        eps: float = 1e-8,
        hidden_init: float | str = "fan_in",
        final_init: float | str = 3e-3,
        td_chunk: int = 1024,
        **options: Any,
    ) -> None:
        check_rng(rng)
        config = resolve(AgentConfig, config, options, "DDPG")
        self._build(obs_dim, act_dim, action_bound, config, dtype, (beta1, beta2, eps), td_chunk)
        # Alg. 1 l. 1: random initial weights; Alg. 1 l. 2: targets equal to the networks.
        self._actor.initialize(rng, hidden_init=hidden_init, final_init=final_init)
        self._critic.initialize(rng, hidden_init=hidden_init, final_init=final_init)
        self._actor_target.params[...] = self._actor.params
        self._critic_target.params[...] = self._critic.params

    @classmethod
    def from_parameters(
        cls,
        obs_dim: int,
        act_dim: int,
        action_bound: float | Sequence[float] | np.ndarray,
        *,
        actor: np.ndarray,
        critic: np.ndarray,
        actor_target: np.ndarray | None = None,
        critic_target: np.ndarray | None = None,
        **options: Any,
    ) -> DDPG:
        """Build an agent from explicit flat parameter vectors (no rng), e.g. for golden
        cases. Targets default to copies of the networks; ``options`` are those of the
        constructor (``config`` or its keywords, ``dtype``, ``beta1``, ...) except
        ``hidden_init``/``final_init``. The dtype is taken from ``actor`` unless given."""
        for bad in ("hidden_init", "final_init", "rng"):
            if bad in options:
                raise TypeError(f"from_parameters() does not take {bad!r}")
        if not isinstance(actor, np.ndarray) or not isinstance(critic, np.ndarray):
            raise TypeError("actor and critic must be numpy arrays")
        options.setdefault("dtype", actor.dtype)
        # The constructor's initial draws (from a throwaway generator) are all overwritten.
        agent = cls(obs_dim, act_dim, action_bound, np.random.default_rng(0), **options)
        agent.set_parameters(
            actor=actor,
            critic=critic,
            actor_target=actor if actor_target is None else actor_target,
            critic_target=critic if critic_target is None else critic_target,
        )
        return agent

    def _build(
        self,
        obs_dim: int,
        act_dim: int,
        action_bound: Any,
        config: AgentConfig,
        dtype: Any,
        betas_eps: tuple[float, float, float],
        td_chunk: int,
    ) -> None:
        """Networks (zero parameters), optimisers and scratch state from checked options."""
        dt = as_dtype(dtype)
        obs_dim = check_int(obs_dim, "obs_dim", 1)
        act_dim = check_int(act_dim, "act_dim", 1)
        bound = _action_bound(action_bound, act_dim)
        beta1, beta2, eps = betas_eps
        self._td_chunk = check_int(td_chunk, "td_chunk", 1)
        hidden = tuple(int(h) for h in config.hidden)
        self._actor, self._actor_target, self._critic, self._critic_target = _networks(
            obs_dim, act_dim, hidden, config.action_layer, dt
        )
        opt = _OPTIMIZERS[config.optimizer]
        common = dict(beta1=beta1, beta2=beta2, eps=eps, dtype=dt)
        self._actor_opt = opt(self._actor.n_params, config.actor_lr, **common)
        wd = config.critic_weight_decay
        self._critic_opt = opt(
            self._critic.n_params,
            config.critic_lr,
            weight_decay=wd,
            decay_mask=self._critic.weight_mask() if wd else None,
            **common,
        )
        self._agent_config = config
        self._dtype = dt
        self._big = FINITE_MAX[dt]
        self._obs_dim = obs_dim
        self._act_dim = act_dim
        self._bound = bound.astype(dt)
        self._gamma = float(config.gamma)
        self._tau = float(config.tau)
        self._critic_for_actor = config.critic_for_actor
        self._config = {
            "obs_dim": obs_dim,
            "act_dim": act_dim,
            "action_bound": tuple(float(b) for b in self._bound),
            **plain_config(config),
            "beta1": float(beta1),
            "beta2": float(beta2),
            "eps": float(eps),
            "dtype": dt.name,
        }
        self._config = {key: self._config[key] for key in STATE_CONFIG}
        self.updates = 0
        self.last_critic_loss = float("nan")
        self.last_actor_loss = float("nan")
        self._update_buf: _Buffers | None = None
        self._td_buf: _Buffers | None = None
        self._act_tape: Tape | None = None

    # -- properties ------------------------------------------------------------------------

    @property
    def dtype(self) -> np.dtype:
        """Dtype of all parameters and arithmetic."""
        return self._dtype

    @property
    def obs_dim(self) -> int:
        """Observation width."""
        return self._obs_dim

    @property
    def act_dim(self) -> int:
        """Action width."""
        return self._act_dim

    @property
    def action_bound(self) -> np.ndarray:
        """Per-dimension action bound (copy)."""
        return self._bound.copy()

    @property
    def config(self) -> dict[str, Any]:
        """Everything the state dict records about the agent's set-up (the ``AgentConfig``
        options, the shapes, the optimiser constants and the dtype), as plain Python values."""
        return dict(self._config)

    @property
    def agent_config(self) -> AgentConfig:
        """The :class:`~refcla.agent.config.AgentConfig` the agent was built with."""
        return self._agent_config

    @property
    def actor(self) -> MLP:
        """The actor network :math:`\\mu` (its tanh output, before scaling by the bound)."""
        return self._actor

    @property
    def critic(self) -> MLP:
        """The critic network :math:`Q`."""
        return self._critic

    @property
    def actor_target(self) -> MLP:
        """The target actor :math:`\\mu'`."""
        return self._actor_target

    @property
    def critic_target(self) -> MLP:
        """The target critic :math:`Q'`."""
        return self._critic_target

    @property
    def actor_optimizer(self) -> Adamax | Adam:
        """The actor's optimiser."""
        return self._actor_opt

    @property
    def critic_optimizer(self) -> Adamax | Adam:
        """The critic's optimiser."""
        return self._critic_opt

    # -- input validation ------------------------------------------------------------------

    def _array(self, x: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
        a = np.asarray(x)
        if a.dtype.kind not in "fiub":
            raise TypeError(f"{name} must be a numeric array, got dtype {a.dtype}")
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
        a = np.ascontiguousarray(a, dtype=self._dtype)
        if not nn_all_finite(a.reshape(-1), self._big):
            raise ValueError(f"{name} must be finite")
        return a

    def _transitions(
        self, obs: Any, act: Any, rew: Any, next_obs: Any, done: Any
    ) -> tuple[np.ndarray, ...]:
        o = np.asarray(obs)
        if o.ndim != 2 or o.shape[0] < 1:
            raise ValueError(f"obs must have shape (n >= 1, {self._obs_dim}), got {o.shape}")
        n = o.shape[0]
        obs = self._array(o, "obs", (n, self._obs_dim))
        act = self._array(act, "act", (n, self._act_dim))
        rew = self._array(rew, "rew", (n,))
        next_obs = self._array(next_obs, "next_obs", (n, self._obs_dim))
        d = np.asarray(done)
        if d.shape != (n,):
            raise ValueError(f"done must have shape ({n},), got {d.shape}")
        if d.dtype.kind not in "biuf" or not ((d == 0) | (d == 1)).all():
            raise ValueError("done must hold booleans or 0/1 values")
        discount = np.subtract(1, d, dtype=self._dtype)  # gamma * (1 - d), Eq. (3)
        np.multiply(discount, self._gamma, out=discount)
        return obs, act, rew, next_obs, discount

    def _weights(self, weights: Any, k: int) -> np.ndarray:
        """The IS weights of a batch of ``k``: finite, >= 0, in the agent's dtype."""
        w = self._array(weights, "weights", (k,))
        if (w < 0).any():
            raise ValueError("weights must be >= 0")
        return w

    # -- acting ----------------------------------------------------------------------------

    def act(self, obs: Any) -> np.ndarray:
        """Deterministic action :math:`\\mu(s)` (no noise) for one observation ``(obs_dim,)``
        or a batch ``(n, obs_dim)``; returns ``(act_dim,)`` or ``(n, act_dim)``."""
        o = np.asarray(obs)
        single = o.ndim == 1
        if single:
            o = o.reshape(1, -1)
        if o.ndim != 2 or o.shape[0] < 1:
            raise ValueError(f"obs must have shape ({self._obs_dim},) or (n, {self._obs_dim})")
        o = self._array(o, "obs", (o.shape[0], self._obs_dim))
        n = o.shape[0]
        if self._act_tape is None or self._act_tape.capacity < n:
            self._act_tape = self._actor.tape(n)
        y = self._actor.forward_unchecked(o, None, self._act_tape)
        out = np.multiply(y, self._bound)
        return out[0] if single else out

    # -- TD errors -------------------------------------------------------------------------

    def _td_into(
        self,
        buf: _Buffers,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        discount: np.ndarray,
        keep_base: bool = False,
    ) -> np.ndarray:
        """Eq. (3): ``td = y - Q(s, a)`` into ``buf.td[:n]``; the critic tape keeps Q's pass."""
        n = obs.shape[0]
        a2 = buf.next_act[:n]  # mu'(s'), scaled to the bound
        np.multiply(
            self._actor_target.forward_unchecked(next_obs, None, buf.target_actor),
            self._bound,
            out=a2,
        )
        q2 = self._critic_target.forward_unchecked(next_obs, a2, buf.target_critic)
        y = buf.y[:n]
        np.multiply(discount, q2[:, 0], out=y)
        np.add(rew, y, out=y)
        q = self._critic.forward_unchecked(obs, act, buf.critic, keep_base)
        td = buf.td[:n]
        np.subtract(y, q[:, 0], out=td)
        return td

    def td_errors(self, obs: Any, act: Any, rew: Any, next_obs: Any, done: Any) -> np.ndarray:
        """Signed TD errors :math:`\\delta = y - Q(s, a)` (Eq. (3)) of ``n`` transitions with the
        current networks, without updating anything. The target is the one-sample Bellman
        backup of Eq. (2), :math:`y = r + \\gamma (1 - d)\\, Q'(s', \\mu'(s'))`. Processes
        ``td_chunk`` rows at a time with preallocated buffers; returns a new ``(n,)`` array of
        the agent's dtype."""
        obs, act, rew, next_obs, discount = self._transitions(obs, act, rew, next_obs, done)
        n = obs.shape[0]
        cap = min(n, self._td_chunk)
        if self._td_buf is None or self._td_buf.capacity < cap:
            self._td_buf = _Buffers(self, max(cap, 1), with_actor_step=False)
        buf = self._td_buf
        out = np.empty(n, self._dtype)
        step = buf.capacity
        for start in range(0, n, step):
            stop = min(start + step, n)
            s = slice(start, stop)
            out[s] = self._td_into(buf, obs[s], act[s], rew[s], next_obs[s], discount[s])
        return out

    # -- update ----------------------------------------------------------------------------

    def update(self, batch: Any, weights: Any) -> np.ndarray:
        """One critic step, one actor step and the soft target updates (Alg. 1 l. 19–23).

        ``batch`` has ``.obs (K, obs_dim)``, ``.act (K, act_dim)``, ``.rew (K,)``,
        ``.next_obs (K, obs_dim)`` and ``.done (K,)`` (termination flags); ``weights``
        ``(K,)`` are the IS weights (finite, >= 0). Returns the signed TD errors
        :math:`\\delta_i = y_i - Q(s_i, a_i)` before the update, as a new array. Raises
        :class:`NonFiniteError` if a TD error, loss or gradient is not finite, before anything
        changed (except, with ``critic_for_actor="updated"``, a non-finite actor gradient:
        the critic step is then applied and ``NonFiniteError.partial`` is True). The returned
        TD errors are therefore always finite: callers need not check them again. Inputs of
        another dtype are converted to the agent's dtype first.
        """
        for field in ("obs", "act", "rew", "next_obs", "done"):
            if not hasattr(batch, field):
                raise TypeError(f"batch must have attribute {field!r}")
        obs, act, rew, next_obs, discount = self._transitions(
            batch.obs, batch.act, batch.rew, batch.next_obs, batch.done
        )
        k = obs.shape[0]
        w = self._weights(weights, k)
        buf = self._update_buf
        if buf is None or buf.capacity < k:
            buf = self._update_buf = _Buffers(self, k, with_actor_step=True)
        if buf.k != k:
            buf.grad_q_mu[:k] = -1.0 / k
            buf.k = k
        td = self._step(buf, obs, act, rew, next_obs, discount, w, commit=True)
        return td.copy()

    def _fail(self, what: str, partial: bool = False) -> None:
        state = (
            "the critic step of this update (and the critic's soft update) had been applied"
            if partial
            else "the agent is unchanged"
        )
        raise NonFiniteError(
            what, f"non-finite {what} in DDPG update {self.updates + 1}; {state}", partial
        )

    def _critic_gradient(self, buf: _Buffers, td: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Eq. (4) with IS weights: gradient of (1/K) sum w_i td_i^2 w.r.t. theta^Q."""
        k = td.shape[0]
        gq = buf.grad_q[:k]
        col = gq[:, 0]
        np.multiply(w, td, out=col)
        self.last_critic_loss = float(np.dot(col, td)) / k
        np.multiply(col, -2.0 / k, out=col)
        self._critic.backward_unchecked(buf.critic, gq, True, False, False)
        return buf.critic.grad

    def _actor_gradient(self, buf: _Buffers, obs: np.ndarray, shared: bool) -> np.ndarray:
        """Eq. (5): gradient of -(1/K) sum Q(s_i, mu(s_i)) w.r.t. theta^mu, with dQ/da only.

        With ``shared`` the critic is the pre-update one, and its layers below the action
        (and the observation part of the action layer) are reused from the critic step."""
        k = obs.shape[0]
        mu = buf.mu[:k]
        np.multiply(self._actor.forward_unchecked(obs, None, buf.actor), self._bound, out=mu)
        if shared:
            q = self._critic.forward_side_unchecked(mu, buf.critic, buf.critic_mu)
        else:
            q = self._critic.forward_unchecked(obs, mu, buf.critic_mu)
        self.last_actor_loss = -float(np.add.reduce(q[:, 0])) / k
        self._critic.backward_unchecked(buf.critic_mu, buf.grad_q_mu[:k], False, False, True)
        g_mu = buf.grad_mu[:k]
        np.multiply(buf.critic_mu.gside[:k], self._bound, out=g_mu)  # d mu / d tanh = bound
        self._actor.backward_unchecked(buf.actor, g_mu, True, False, False)
        return buf.actor.grad

    def _step(
        self,
        buf: _Buffers,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        discount: np.ndarray,
        w: np.ndarray,
        commit: bool,
    ) -> np.ndarray:
        shared = self._critic_for_actor == "pre_update" or not commit
        # Eq. (3) and Alg. 1 l. 15: TD errors with the pre-update networks.
        td = self._td_into(buf, obs, act, rew, next_obs, discount, keep_base=shared)
        if not nn_all_finite(td, self._big):
            self._fail("TD errors")
        # Alg. 1 l. 19, Eq. (4): critic gradient.
        g_critic = self._critic_gradient(buf, td, w)
        if not nn_all_finite(g_critic, self._big):
            self._fail("critic gradient")
        copt, aopt, tau = self._critic_opt, self._actor_opt, self._tau
        if shared:
            # Alg. 1 l. 20, Eq. (5) at the pre-update critic; then both steps.
            g_actor = self._actor_gradient(buf, obs, shared=True)
            if not (np.isfinite(self.last_actor_loss) and nn_all_finite(g_actor, self._big)):
                self._fail("actor gradient")
            if not commit:
                return td
            # Alg. 1 l. 19-20 applied; l. 21-23 fused into the same passes.
            copt.step_unchecked(self._critic.params, g_critic, self._critic_target.params, tau)
        else:
            # Alg. 1 l. 19 (and l. 22) first; the actor step sees the updated critic.
            copt.step_unchecked(self._critic.params, g_critic, self._critic_target.params, tau)
            g_actor = self._actor_gradient(buf, obs, shared=False)
            if not (np.isfinite(self.last_actor_loss) and nn_all_finite(g_actor, self._big)):
                self._fail("actor gradient", partial=True)
        # Alg. 1 l. 20 applied, with l. 23 (theta^mu, fixing the paper's typo) fused.
        aopt.step_unchecked(self._actor.params, g_actor, self._actor_target.params, tau)
        self.updates += 1
        return td

    def gradients(self, batch: Any, weights: Any) -> dict[str, Any]:
        """The quantities of one update without applying it: ``td_errors``, ``critic_loss``
        (Eq. (4) with IS weights), ``critic_grad``, ``actor_loss`` and ``actor_grad``
        (Eq. (5)), both gradients at the current (pre-update) parameters. For tests and
        golden cases; nothing in the agent changes."""
        obs, act, rew, next_obs, discount = self._transitions(
            batch.obs, batch.act, batch.rew, batch.next_obs, batch.done
        )
        k = obs.shape[0]
        w = self._weights(weights, k)
        buf = _Buffers(self, k, with_actor_step=True)
        buf.grad_q_mu[:k] = -1.0 / k
        losses = (self.last_critic_loss, self.last_actor_loss)
        try:
            td = self._step(buf, obs, act, rew, next_obs, discount, w, commit=False)
            out = {
                "td_errors": td.copy(),
                "critic_loss": self.last_critic_loss,
                "critic_grad": buf.critic.grad.copy(),
                "actor_loss": self.last_actor_loss,
                "actor_grad": buf.actor.grad.copy(),
            }
        finally:
            self.last_critic_loss, self.last_actor_loss = losses
        return out

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_update_buf"] = state["_td_buf"] = state["_act_tape"] = None  # scratch only
        return state

    def __repr__(self) -> str:
        c = self._config
        return (
            f"DDPG(obs_dim={c['obs_dim']}, act_dim={c['act_dim']}, hidden={c['hidden']}, "
            f"optimizer={c['optimizer']!r}, dtype={c['dtype']})"
        )


def _action_bound(action_bound: Any, act_dim: int) -> np.ndarray:
    """The per-dimension bound ā as float64, from a scalar or ``act_dim`` values."""
    bound = np.asarray(action_bound, dtype=np.float64)
    if bound.ndim == 0:
        bound = np.full(act_dim, float(bound))
    if bound.shape != (act_dim,) or not np.all(np.isfinite(bound)) or np.any(bound <= 0):
        raise ValueError(
            f"action_bound must be a positive finite scalar or {act_dim} values, "
            f"got {action_bound!r}"
        )
    return bound


def _networks(
    obs_dim: int, act_dim: int, hidden: tuple[int, ...], action_layer: int, dt: np.dtype
) -> tuple[MLP, MLP, MLP, MLP]:
    """Actor, target actor, critic, target critic, with zero parameters."""
    actor_sizes = (obs_dim, *hidden, act_dim)
    actor_acts = ("relu",) * len(hidden) + ("tanh",)
    critic_sizes = (obs_dim, *hidden, 1)
    critic_acts = ("relu",) * len(hidden) + ("identity",)
    side = dict(side_dim=act_dim, side_layer=action_layer)

    def actor() -> MLP:
        return MLP.from_params(actor_sizes, actor_acts, _zeros(actor_sizes, 0, 0, dt))

    def critic() -> MLP:
        zeros = _zeros(critic_sizes, act_dim, action_layer, dt)
        return MLP.from_params(critic_sizes, critic_acts, zeros, **side)

    return actor(), actor(), critic(), critic()


def _zeros(sizes: tuple[int, ...], side_dim: int, side_layer: int, dtype: np.dtype) -> np.ndarray:
    """A zero flat parameter vector for an MLP of these sizes."""
    n = 0
    for l in range(len(sizes) - 1):
        fan_in = sizes[l] + (side_dim if l == side_layer else 0)
        n += fan_in * sizes[l + 1] + sizes[l + 1]
    return np.zeros(n, dtype)
