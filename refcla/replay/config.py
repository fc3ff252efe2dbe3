"""``ReplayConfig``: every option of the replay layer, with its default, checked once.

The buffers (``PrioritizedReplay``, ``ClassifiedReplay``), ``make_replay``, the memory
accounting, the sweep runner and ``TrainConfig`` all take their replay defaults from
here, under these names (the names ``refcla train --set`` takes). The arithmetic that
turns the options into counts (φN, F) is here too, free of NumPy, so that the memory
accounting can use it without loading the kernels.
"""

from __future__ import annotations

import dataclasses
import math

from refcla.checks import check_choice, check_int, check_real

__all__ = [
    "ReplayConfig",
    "DEFAULT_C",
    "WEIGHT_NORMS",
    "FROZEN_ROUNDINGS",
    "n_fresh",
    "n_frozen",
]

#: Eq. (9)'s C when none is given: for C >= 1, F is concave and the segment sizes grow
#: with s (decision C11).
DEFAULT_C = 1.0

#: IS weight normalisations: by the mini-batch maximum (the paper's reading of Schaul et
#: al.) or by the global maximum through the min tree.
WEIGHT_NORMS = ("batch", "global")

#: How N·f becomes the frozen length F: ``half_up`` (F = floor(N f + 0.5), decision C2:
#: 134 at N = 669, f = 0.2) or ``floor`` (F = floor(N f), integer division: 133), the
#: alternative reading the cross-check kit names ``frozen_rounding`` (decision CV4).
FROZEN_ROUNDINGS = ("half_up", "floor")

#: Which maximum a new transition's priority is (Alg. 1 l. 11): ``historical``, the
#: largest p ever assigned (decision R4), or ``current``, the largest p stored now (read
#: before the write); the cross-check kit names this convention ``max_priority`` (CV1).
MAX_PRIORITIES = ("historical", "current")

#: The priority before any is assigned: ``1`` (Alg. 1 l. 3, decision R4) or ``1+eps``
#: (1 + ε, as cpprb and TorchRL start); the kit's convention ``p1`` (CV1).
P1S = ("1", "1+eps")


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    """The replay layer's options (defaults: the paper's Sec. III-A)."""

    alpha: float = 0.6
    """PER prioritisation exponent α (Eq. (7)), in [0, ∞)."""
    epsilon: float = 1e-6
    """ε in p = |δ| + ε (Eq. (6)), > 0."""
    weight_norm: str = "batch"
    """IS weight normalisation: ``batch`` max or ``global`` max (min tree)."""
    beta0: float = 0.4
    """Initial IS exponent β (Eq. (8)), in [0, 1]."""
    beta_increment: float = 6.666e-6
    """β increment per mini-batch, capped at 1."""
    n_segments: int = 16
    """Number of segments S (Eq. (9))."""
    tanh_c: float = DEFAULT_C
    """C of Eq. (9), > 0."""
    phi: float = 1.0
    """Fraction φ of the buffer re-evaluated at each segmentation, in (0, 1]."""
    frozen_fraction: float = 0.2
    """Frozen region length as a fraction f of N (Alg. 3), in [0, 1]."""
    frozen_rounding: str = "half_up"
    """How N·f is rounded to the frozen length F: ``half_up`` (C2) or ``floor``."""
    max_priority: str = "historical"
    """A new transition's priority: the ``historical`` maximum (R4) or the ``current`` one."""
    p1: str = "1"
    """The priority before any is assigned: ``1`` (R4) or ``1+eps``."""

    def __post_init__(self) -> None:
        check_real(self.alpha, "alpha", 0.0)
        check_real(self.epsilon, "epsilon", 0.0, low_open=True)
        check_choice(self.weight_norm, "weight_norm", WEIGHT_NORMS)
        check_real(self.beta0, "beta0", 0.0, 1.0)
        check_real(self.beta_increment, "beta_increment", 0.0)
        check_int(self.n_segments, "n_segments", 1)
        check_real(self.tanh_c, "tanh_c", 0.0, low_open=True)
        check_real(self.phi, "phi", 0.0, 1.0, low_open=True)
        check_real(self.frozen_fraction, "frozen_fraction", 0.0, 1.0)
        check_choice(self.frozen_rounding, "frozen_rounding", FROZEN_ROUNDINGS)
        check_choice(self.max_priority, "max_priority", MAX_PRIORITIES)
        check_choice(self.p1, "p1", P1S)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The option names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))


def n_fresh(capacity: int, phi: float) -> int:
    """Experiences evaluated at a segmentation: ``max(1, floor(φN + 0.5))`` (Sec. III-B)."""
    return max(1, int(math.floor(phi * capacity + 0.5)))


def n_frozen(capacity: int, frozen_fraction: float, rounding: str = "half_up") -> int:
    """Length of the frozen region: ``F = floor(N f + 0.5)`` addresses (Alg. 3).

    ``rounding="floor"`` gives ``F = floor(N f)`` instead (the ``frozen_rounding``
    alternative: 133 rather than 134 at N = 669, f = 0.2). Any other value is a
    ``ValueError``.
    """
    check_choice(rounding, "frozen_rounding", FROZEN_ROUNDINGS)
    if rounding == "floor":
        return int(math.floor(capacity * frozen_fraction))
    return int(math.floor(capacity * frozen_fraction + 0.5))
