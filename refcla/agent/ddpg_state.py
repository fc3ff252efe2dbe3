"""The parameters and the checkpoint state of :class:`refcla.agent.ddpg.DDPG`.

:class:`AgentState` is the half of ``DDPG`` that reads and writes its four flat parameter
vectors and its optimiser states: named access (:meth:`~AgentState.get_parameters`,
:meth:`~AgentState.set_parameters`), the finiteness audit (:meth:`~AgentState.check_finite`)
and the pickle-free state dict of a bit-identical resume (:meth:`~AgentState.state_dict`,
:meth:`~AgentState.load_state_dict`: NumPy arrays only, validated before anything is
written). ``DDPG`` inherits it; it works on the attributes ``DDPG`` sets up.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from refcla.agent.config import AgentConfig
from refcla.agent.mlp import MLP
from refcla.agent.nn_kernels import nn_all_finite

__all__ = ["STATE_CONFIG", "STATE_FORMAT", "AgentState", "NonFiniteError", "plain_config"]

STATE_FORMAT = "refcla.agent.ddpg/1"
"""Format tag stored in :meth:`DDPG.state_dict`."""

#: The keys of ``config/...`` in :meth:`DDPG.state_dict`, in their stored order.
STATE_CONFIG = (
    "obs_dim",
    "act_dim",
    "hidden",
    "action_bound",
    "actor_lr",
    "critic_lr",
    "gamma",
    "tau",
    "critic_weight_decay",
    "action_layer",
    "optimizer",
    "critic_for_actor",
    "beta1",
    "beta2",
    "eps",
    "dtype",
)


class NonFiniteError(FloatingPointError):
    """A quantity of a DDPG update became NaN or infinite; ``what`` names it."""

    def __init__(self, what: str, message: str, partial: bool = False) -> None:
        super().__init__(message)
        self.what = what
        self.partial = partial
        """True if part of the update (the critic step) was applied before the failure."""


def plain_config(config: AgentConfig) -> dict[str, Any]:
    """The options of ``config`` as plain Python values (floats as ``float``, ``hidden`` as
    a tuple of ``int``), for :attr:`DDPG.config` and the state dict."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        out[f.name] = float(v) if f.type == "float" else int(v) if f.type == "int" else v
    out["hidden"] = tuple(int(h) for h in config.hidden)
    return out


class AgentState:
    """Parameters, optimiser states and the state dict of a :class:`~refcla.agent.ddpg.DDPG`."""

    _NETS = ("actor", "critic", "actor_target", "critic_target")

    def _net(self, name: str) -> MLP:
        return {
            "actor": self._actor,
            "critic": self._critic,
            "actor_target": self._actor_target,
            "critic_target": self._critic_target,
        }[name]

    def get_parameters(self) -> dict[str, np.ndarray]:
        """Copies of the four flat parameter vectors: ``actor``, ``critic``, ``actor_target``,
        ``critic_target`` (layouts: ``agent.actor.layout()``, ``agent.critic.layout()``)."""
        return {name: self._net(name).get_params() for name in self._NETS}

    def set_parameters(self, **params: np.ndarray) -> None:
        """Copy flat parameter vectors in by name (any of ``actor``, ``critic``,
        ``actor_target``, ``critic_target``); all are validated before any is written."""
        for name in params:
            if name not in self._NETS:
                raise ValueError(f"unknown network {name!r}; expected one of {self._NETS}")
        checked = {}
        for name, p in params.items():
            net = self._net(name)
            a = np.asarray(p)
            if a.shape != (net.n_params,):
                raise ValueError(f"{name} must have shape ({net.n_params},), got {a.shape}")
            a = np.asarray(a, dtype=self._dtype)
            if not nn_all_finite(a, self._big):
                raise ValueError(f"{name} parameters must be finite")
            checked[name] = a
        for name, a in checked.items():
            self._net(name).params[...] = a

    def check_finite(self) -> None:
        """Raise :class:`NonFiniteError` naming the first network or optimiser state that
        holds a NaN or infinity."""
        for name in self._NETS:
            if not nn_all_finite(self._net(name).params, self._big):
                raise NonFiniteError(f"{name} parameters", f"non-finite {name} parameters")
        for name, opt in (("actor", self._actor_opt), ("critic", self._critic_opt)):
            for arr in opt.moments:
                if not nn_all_finite(arr, self._big):
                    what = f"{name} optimiser state"
                    raise NonFiniteError(what, f"non-finite {what}")

    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed for a bit-identical resume, as a flat dict of numpy arrays
        (suitable for ``numpy.savez``): the format tag, the configuration, the four parameter
        vectors, both optimiser states and the update count."""
        d: dict[str, np.ndarray] = {"format": np.array(STATE_FORMAT)}
        for key, value in self._config.items():
            d[f"config/{key}"] = np.array(value)
        for name in self._NETS:
            d[name] = self._net(name).get_params()
        for name, opt in (("actor", self._actor_opt), ("critic", self._critic_opt)):
            for key, value in opt.state_dict().items():
                d[f"{name}_optimizer/{key}"] = np.asarray(value)
        d["updates"] = np.int64(self.updates)
        return d

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`. The format and configuration must match this agent;
        everything is validated before anything is written (a rejected state leaves the agent
        unchanged)."""
        if not hasattr(state, "__getitem__") or not hasattr(state, "keys"):
            raise TypeError("state must be a mapping of numpy arrays")
        keys = set(state.keys())
        if "format" not in keys or str(np.asarray(state["format"])) != STATE_FORMAT:
            raise ValueError(f"state is not a {STATE_FORMAT} state dict")
        mismatched = []
        for key, value in self._config.items():
            k = f"config/{key}"
            if k not in keys:
                raise ValueError(f"state is missing {k!r}")
            stored = np.asarray(state[k])
            if stored.shape != np.asarray(value).shape or not np.all(stored == np.array(value)):
                mismatched.append(f"{key} (state {stored.tolist()!r}, agent {value!r})")
        if mismatched:
            raise ValueError("state configuration differs: " + "; ".join(mismatched))
        params = {}
        for name in self._NETS:
            if name not in keys:
                raise ValueError(f"state is missing {name!r}")
            a = np.asarray(state[name])
            net = self._net(name)
            if a.dtype != self._dtype or a.shape != (net.n_params,):
                raise ValueError(
                    f"state {name!r} must be {self._dtype} of shape ({net.n_params},), "
                    f"got {a.dtype} {a.shape}"
                )
            params[name] = a
        opt_states = {}
        for name, opt in (("actor", self._actor_opt), ("critic", self._critic_opt)):
            sub = {}
            for key in opt.state_dict():
                k = f"{name}_optimizer/{key}"
                if k not in keys:
                    raise ValueError(f"state is missing {k!r}")
                sub[key] = np.asarray(state[k])
            opt_states[name] = sub
        if "updates" not in keys:
            raise ValueError("state is missing 'updates'")
        updates = np.asarray(state["updates"])
        if updates.shape != () or updates.dtype.kind not in "iu" or int(updates) < 0:
            raise ValueError("state 'updates' must be an integer >= 0")
        # Validate optimiser states on scratch copies so that a failure changes nothing.
        for name, opt in (("actor", self._actor_opt), ("critic", self._critic_opt)):
            probe = type(opt)(opt.size, opt.lr, dtype=opt.dtype)
            probe.load_state_dict(opt_states[name])
        for name, a in params.items():
            self._net(name).params[...] = a
        self._actor_opt.load_state_dict(opt_states["actor"])
        self._critic_opt.load_state_dict(opt_states["critic"])
        self.updates = int(updates)
