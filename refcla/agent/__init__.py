"""The agent layer: DDPG (Eqs. (3)–(5)) with hand-written networks and its exploration.

``refcla.agent.config`` (``AgentConfig``, ``NoiseConfig``: the options, checked once),
``refcla.agent.nn`` (the MLP, its backprop, Adamax and Adam, gathered from ``mlp``, ``tape``,
``optim`` and ``nn_kernels``), ``refcla.agent.ddpg`` (actor, critic, targets, TD errors, one
update; its parameters and state dict in ``ddpg_state``) and ``refcla.agent.noise`` (the
Ornstein–Uhlenbeck process). The layer knows nothing about buffers or environments: an
update takes a batch of arrays and returns the TD errors.
"""

from __future__ import annotations

import importlib

_PUBLIC = {
    "AgentConfig": "config",
    "NoiseConfig": "config",
    "MLP": "nn",
    "Adamax": "nn",
    "Adam": "nn",
    "DDPG": "ddpg",
    "OrnsteinUhlenbeck": "noise",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> object:
    if name in _PUBLIC:
        return getattr(importlib.import_module(f"refcla.agent.{_PUBLIC[name]}"), name)
    raise AttributeError(f"module 'refcla.agent' has no attribute {name!r}")
