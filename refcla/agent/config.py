"""``AgentConfig`` and ``NoiseConfig``: every option of the agent layer, checked once.

``DDPG``, ``OrnsteinUhlenbeck`` and ``TrainConfig`` take their defaults from here, under
these names (the names ``refcla train --set`` takes).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from refcla.checks import check_choice, check_int, check_real, is_int, show

__all__ = ["AgentConfig", "NoiseConfig", "OPTIMIZERS", "CRITIC_FOR_ACTOR", "resolve"]

#: Optimisers: Adamax (the paper, Sec. III-A) or Adam.
OPTIMIZERS = ("adamax", "adam")
#: Which critic the actor's gradient reads: the one just updated (the sequential reading
#: of Alg. 1 l. 19–20, decision D5) or the one before the update.
CRITIC_FOR_ACTOR = ("updated", "pre_update")


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    """DDPG's options (defaults: the paper's Sec. III-A, else the original DDPG)."""

    hidden: tuple[int, ...] = (400, 300)
    """Hidden layer widths of actor and critic."""
    action_layer: int = 1
    """Critic layer the action enters at: 1 = second layer (original DDPG), 0 = input."""
    actor_lr: float = 1e-4
    """Actor learning rate."""
    critic_lr: float = 1e-3
    """Critic learning rate."""
    gamma: float = 0.99
    """Discount factor γ, in [0, 1]."""
    tau: float = 1e-2
    """Soft target update rate τ (Alg. 1 l. 21–23), in (0, 1]."""
    critic_weight_decay: float = 0.0
    """L2 weight decay of the critic (original DDPG used 1e-2; the paper does not say)."""
    optimizer: str = "adamax"
    """``adamax`` (the paper) or ``adam``."""
    critic_for_actor: str = "updated"
    """The critic the actor update reads: ``updated`` or ``pre_update`` (decision D5)."""

    def __post_init__(self) -> None:
        h = self.hidden
        if isinstance(h, list):
            h = tuple(h)
            object.__setattr__(self, "hidden", h)
        if not isinstance(h, tuple) or not h:
            raise TypeError(f"hidden must be a non-empty list of ints >= 1, got {show(h)}")
        for i, w in enumerate(h):
            if not is_int(w):
                raise TypeError(f"hidden[{i}] must be an int >= 1, got {show(w)}")
            check_int(w, f"hidden[{i}]", 1)
        check_int(self.action_layer, "action_layer", 0, len(h))
        check_real(self.actor_lr, "actor_lr", 0.0, low_open=True)
        check_real(self.critic_lr, "critic_lr", 0.0, low_open=True)
        check_real(self.gamma, "gamma", 0.0, 1.0)
        check_real(self.tau, "tau", 0.0, 1.0, low_open=True)
        check_real(self.critic_weight_decay, "critic_weight_decay", 0.0)
        check_choice(self.optimizer, "optimizer", OPTIMIZERS)
        check_choice(self.critic_for_actor, "critic_for_actor", CRITIC_FOR_ACTOR)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The option names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))


@dataclasses.dataclass(frozen=True)
class NoiseConfig:
    """The Ornstein–Uhlenbeck exploration noise (original DDPG: θ = 0.15, σ = 0.2)."""

    ou_theta: float = 0.15
    """Mean reversion θ, >= 0."""
    ou_sigma: float = 0.2
    """Scale σ, >= 0."""
    ou_dt: float = 1.0
    """Time step Δt, > 0 (1: x ← x + θ(μ − x) + σ·n, decision D18)."""

    def __post_init__(self) -> None:
        check_real(self.ou_theta, "ou_theta", 0.0)
        check_real(self.ou_sigma, "ou_sigma", 0.0)
        check_real(self.ou_dt, "ou_dt", 0.0, low_open=True)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The option names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))


Config = TypeVar("Config", AgentConfig, NoiseConfig)


def resolve(
    kind: type[Config], config: Config | None, options: dict[str, Any], caller: str
) -> Config:
    """The config a constructor runs with: ``config``, or one of type ``kind`` built from the
    keyword ``options`` (its field names; not both). ``caller`` names the constructor in
    the messages."""
    if config is None:
        unknown = sorted(set(options) - set(kind.field_names()))
        if unknown:
            raise TypeError(
                f"{caller}() got unexpected keyword arguments {unknown}; the {kind.__name__} "
                f"options are {list(kind.field_names())}"
            )
        return kind(**options)
    if not isinstance(config, kind):
        raise TypeError(f"config must be a {kind.__name__}, got {type(config).__name__}")
    if options:
        raise TypeError(f"give the options in config or as keywords, not both: {sorted(options)}")
    return config
