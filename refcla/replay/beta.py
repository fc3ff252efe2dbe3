r"""The β schedule of the IS weights (Eq. (8), Sec. III-A).

.. math::  \beta_n = \min(\beta_{end},\ \beta_0 + n\,\Delta\beta),

with :math:`n` the mini-batches drawn so far, computed from :math:`n` (never
accumulated). The defaults are ``ReplayConfig``'s ``beta0`` = 0.4 and
``beta_increment`` = 6.666e-6, capped at 1, so :math:`\beta = 1` from
:math:`n = 90{,}010` on.
"""

from __future__ import annotations

import warnings

from refcla.checks import check_int, check_real
from refcla.replay.config import ReplayConfig
from refcla.replay.state import state_float, state_int, state_value

__all__ = ["BetaSchedule", "BETA_STATE_FORMAT"]

#: Format tag of ``BetaSchedule.state_dict``.
BETA_STATE_FORMAT = "refcla.beta/1"

_DEFAULTS = ReplayConfig()


def _renamed(old: str, new: str, value: float | None, current: float) -> float:
    """A keyword given under its 0.1 name ``old`` (with a warning), else ``current``."""
    if value is None:
        return current
    warnings.warn(
        f"BetaSchedule({old}=) is deprecated, use {new}= (ReplayConfig's name); "
        "the old keyword will be removed in the next release",
        DeprecationWarning,
        stacklevel=3,
    )
    return value


class BetaSchedule:
    """β annealing: ``value(n) = min(end, beta0 + beta_increment * n)`` after ``n`` batches.

    The paper increases β by 6.666e-6 "for every mini-batch sample" (Sec. III-A); the
    unit here is one mini-batch, i.e. one call of ``PrioritizedReplay.sample``, which is
    one training step. With the defaults ``value(n) == 1.0`` from n = 90,010 on.

    ``value(n)`` is pure. ``step()`` returns the β for the current mini-batch and then
    advances the count, so the first mini-batch uses ``beta0``. The 0.1 keywords
    ``start=`` and ``increment=`` still work for one release (``DeprecationWarning``).
    """

    def __init__(
        self,
        beta0: float = _DEFAULTS.beta0,
        beta_increment: float = _DEFAULTS.beta_increment,
        end: float = 1.0,
        *,
        start: float | None = None,
        increment: float | None = None,
    ) -> None:
        beta0 = _renamed("start", "beta0", start, beta0)
        beta_increment = _renamed("increment", "beta_increment", increment, beta_increment)
        self.beta0 = check_real(beta0, "beta0", 0.0, 1.0)
        self.beta_increment = check_real(beta_increment, "beta_increment", 0.0)
        self.end = check_real(end, "end", self.beta0, 1.0)
        self.n_batches = 0

    @classmethod
    def from_config(cls, config: ReplayConfig, end: float = 1.0) -> BetaSchedule:
        """The schedule of ``config.beta0`` and ``config.beta_increment``."""
        return cls(config.beta0, config.beta_increment, end)

    @property
    def start(self) -> float:
        """Deprecated name of ``beta0`` (kept for one release)."""
        return self.beta0

    @property
    def increment(self) -> float:
        """Deprecated name of ``beta_increment`` (kept for one release)."""
        return self.beta_increment

    def value(self, n_batches: int) -> float:
        """Return β after ``n_batches`` mini-batches (``n_batches >= 0``)."""
        n = check_int(n_batches, "n_batches", 0)
        return min(self.end, self.beta0 + self.beta_increment * n)

    def step(self) -> float:
        """Return β for this mini-batch, then count the mini-batch."""
        n = self.n_batches  # an int >= 0 by construction: no check on the training path
        self.n_batches = n + 1
        return min(self.end, self.beta0 + self.beta_increment * n)

    @property
    def current(self) -> float:
        """β that the next ``step()`` returns."""
        return self.value(self.n_batches)

    def state_dict(self) -> dict[str, object]:
        """``format``, ``start``, ``increment``, ``end`` and ``n_batches``: plain JSON values.

        The keys keep their 0.1 names (``start`` is ``beta0``, ``increment`` is
        ``beta_increment``) so that 0.1 checkpoints load unchanged.
        """
        return {
            "format": BETA_STATE_FORMAT,
            "start": self.beta0,
            "increment": self.beta_increment,
            "end": self.end,
            "n_batches": self.n_batches,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore a :meth:`state_dict` of a schedule with the same beta0, increment and end.

        Raises ``ValueError`` naming the entry; on error nothing changes.
        """
        if state_value(state, "format", "beta") != BETA_STATE_FORMAT:
            raise ValueError(f"beta state: format must be {BETA_STATE_FORMAT!r}")
        mine = {"start": self.beta0, "increment": self.beta_increment, "end": self.end}
        for name, v in mine.items():
            if state_float(state, name, "beta") != v:
                raise ValueError(f"beta state {name!r} is {state[name]!r}, this schedule has {v!r}")
        self.n_batches = state_int(state, "n_batches", "beta", 0)
