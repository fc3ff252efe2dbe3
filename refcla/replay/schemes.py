"""Replay schemes by name: ``uniform``, ``per``, ``per+cla``, ``per+smallest``.

The training loop, the CLI and the validation scripts build their buffer through
``make_replay(scheme, capacity, obs_dim, act_dim, **options)``, so that one scheme name
means the same buffer everywhere:

* ``uniform``: ``PrioritizedReplay`` with α = 0. Every leaf is p**0 = 1, so sampling is
  uniform (stratified over the N slots) and every IS weight is 1 (Eq. (8) with
  P(j) = 1/N).
* ``per``: ``PrioritizedReplay`` (Eqs. (6)–(8)), FIFO replacement.
* ``per+cla``: ``ClassifiedReplay``, PER with classification and swap (Alg. 1–3).
* ``per+smallest``: ``PrioritizedReplay(replacement="smallest")``, the paper's special
  scheme in which a new transition overwrites the slot of smallest TD error (min tree).

Each scheme accepts only the options that mean something for it (``scheme_options``);
any other option is a ``TypeError`` that names the accepted ones.
"""

from __future__ import annotations

from refcla.replay.cla import ClassifiedReplay
from refcla.replay.per import PrioritizedReplay

__all__ = ["SCHEMES", "make_replay", "scheme_options"]

#: The scheme names, in the order the paper introduces them.
SCHEMES = ("uniform", "per", "per+cla", "per+smallest")

_PER_OPTIONS = ("alpha", "epsilon", "dtype", "weight_norm", "track_lifetimes")
_CLA_OPTIONS = ("n_segments", "C", "phi", "frozen_fraction")
_OPTIONS = {
    "uniform": tuple(o for o in _PER_OPTIONS if o != "alpha"),
    "per": _PER_OPTIONS,
    "per+cla": _PER_OPTIONS + _CLA_OPTIONS,
    "per+smallest": _PER_OPTIONS,
}


def _check_scheme(scheme: object) -> str:
    if not isinstance(scheme, str):
        raise TypeError(f"scheme must be a str, one of {', '.join(SCHEMES)}; got {scheme!r}")
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; valid schemes: {', '.join(SCHEMES)}")
    return scheme


def scheme_options(scheme: str) -> tuple[str, ...]:
    """The keyword options ``make_replay`` accepts for ``scheme``."""
    return _OPTIONS[_check_scheme(scheme)]


def make_replay(
    scheme: str, capacity: int, obs_dim: int, act_dim: int, **options: object
) -> PrioritizedReplay | ClassifiedReplay:
    """Build the replay buffer of ``scheme`` (one of ``SCHEMES``).

    ``options`` go to the buffer's constructor; ``scheme_options(scheme)`` lists the
    accepted ones (``uniform`` fixes α = 0 and ``per+smallest`` fixes the replacement,
    so neither accepts that option).
    """
    name = _check_scheme(scheme)
    extra = sorted(set(options) - set(_OPTIONS[name]))
    if extra:
        raise TypeError(
            f"scheme {name!r} does not take option(s) {', '.join(extra)}; "
            f"it accepts: {', '.join(_OPTIONS[name])}"
        )
    if name == "uniform":
        return PrioritizedReplay(capacity, obs_dim, act_dim, alpha=0.0, **options)
    if name == "per":
        return PrioritizedReplay(capacity, obs_dim, act_dim, **options)
    if name == "per+smallest":
        return PrioritizedReplay(capacity, obs_dim, act_dim, replacement="smallest", **options)
    return ClassifiedReplay(capacity, obs_dim, act_dim, **options)
