"""Replay schemes by name: ``uniform``, ``per``, ``per+cla``, ``per+smallest``.

The training loop, the CLI and the validation scripts build their buffer through
``make_replay``, so that one scheme name means the same buffer everywhere:

* ``uniform``: ``PrioritizedReplay`` with α = 0. Every leaf is p**0 = 1, so sampling is
  uniform (stratified over the N slots) and every IS weight is 1 (Eq. (8) with
  P(j) = 1/N).
* ``per``: ``PrioritizedReplay`` (Eqs. (6)–(8)), FIFO replacement.
* ``per+cla``: ``ClassifiedReplay``, PER with classification and swap (Alg. 1–3).
* ``per+smallest``: ``PrioritizedReplay(replacement="smallest")``, the paper's special
  scheme in which a new transition overwrites the slot of smallest TD error (min tree).

Two forms: ``make_replay(scheme, capacity, obs_dim, act_dim, config=ReplayConfig(...),
dtype=..., track_lifetimes=...)`` takes every option from the one ``ReplayConfig``
(the options a scheme does not use are ignored there: ``uniform`` fixes α = 0), and
the 0.1 form ``make_replay(scheme, capacity, obs_dim, act_dim, **options)`` takes
keyword options; each scheme accepts only those that mean something for it
(``scheme_options``), any other is a ``TypeError`` that names the accepted ones.
"""

from __future__ import annotations

import dataclasses
import warnings

from refcla.replay.cla import ClassifiedReplay
from refcla.replay.config import ReplayConfig
from refcla.replay.per import PrioritizedReplay

__all__ = ["SCHEMES", "make_replay", "scheme_options"]

#: The scheme names, in the order the paper introduces them.
SCHEMES = ("uniform", "per", "per+cla", "per+smallest")

_PER_OPTIONS = ("alpha", "epsilon", "dtype", "weight_norm", "track_lifetimes", "max_priority", "p1")
# "C" is the 0.1 name of "tanh_c": accepted (with a DeprecationWarning) for one release.
_CLA_OPTIONS = ("n_segments", "tanh_c", "phi", "frozen_fraction", "frozen_rounding", "C")
_OPTIONS = {
    "uniform": tuple(o for o in _PER_OPTIONS if o != "alpha"),
    "per": _PER_OPTIONS,
    "per+cla": _PER_OPTIONS + _CLA_OPTIONS,
    "per+smallest": _PER_OPTIONS,
}
#: Options of the ``config=`` form that are not ``ReplayConfig`` fields.
_STORAGE_OPTIONS = ("dtype", "track_lifetimes")


def _check_scheme(scheme: object) -> str:
    if not isinstance(scheme, str):
        raise TypeError(f"scheme must be a str, one of {', '.join(SCHEMES)}; got {scheme!r}")
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; valid schemes: {', '.join(SCHEMES)}")
    return scheme


def scheme_options(scheme: str) -> tuple[str, ...]:
    """The keyword options ``make_replay`` accepts for ``scheme`` (the 0.1 form)."""
    return _OPTIONS[_check_scheme(scheme)]


def _config_of(name: str, options: dict[str, object]) -> tuple[ReplayConfig, dict]:
    """The 0.1 keyword form as a ``ReplayConfig`` and the storage options."""
    extra = sorted(set(options) - set(_OPTIONS[name]))
    if extra:
        raise TypeError(
            f"scheme {name!r} does not take option(s) {', '.join(extra)}; "
            f"it accepts: {', '.join(_OPTIONS[name])}"
        )
    fields = {k: v for k, v in options.items() if k not in _STORAGE_OPTIONS}
    if "C" in fields:
        warnings.warn(
            "make_replay(C=) is deprecated, use tanh_c= (ReplayConfig's name); the old "
            "option will be removed in the next release",
            DeprecationWarning,
            stacklevel=3,
        )
        fields["tanh_c"] = fields.pop("C")
    storage = {k: v for k, v in options.items() if k in _STORAGE_OPTIONS}
    return ReplayConfig(**fields), storage


def make_replay(
    scheme: str,
    capacity: int,
    obs_dim: int,
    act_dim: int,
    config: ReplayConfig | None = None,
    **options: object,
) -> PrioritizedReplay:
    """Build the replay buffer of ``scheme`` (one of ``SCHEMES``).

    With ``config`` only ``dtype`` and ``track_lifetimes`` may be given besides; else
    ``options`` are the 0.1 keyword options, ``scheme_options(scheme)`` lists the
    accepted ones (``uniform`` fixes α = 0 and ``per+smallest`` fixes the replacement,
    so neither accepts that option). A ``per+cla`` buffer is a ``ClassifiedReplay``
    (a ``PrioritizedReplay`` and a ``refcla.replay.protocols.SegmentedReplay``).
    """
    name = _check_scheme(scheme)
    if config is None:
        config, storage = _config_of(name, options)
    else:
        if not isinstance(config, ReplayConfig):
            raise TypeError(f"config must be a ReplayConfig, got {type(config).__name__}")
        extra = sorted(set(options) - set(_STORAGE_OPTIONS))
        if extra:
            raise TypeError(
                f"make_replay(config=) takes the replay options from config; got "
                f"option(s) {', '.join(extra)} besides (allowed: dtype, track_lifetimes)"
            )
        storage = options
    if name == "uniform":
        config = dataclasses.replace(config, alpha=0.0)
    if name == "per+cla":
        return ClassifiedReplay.from_config(capacity, obs_dim, act_dim, config, **storage)
    replacement = "smallest" if name == "per+smallest" else "fifo"
    return PrioritizedReplay.from_config(
        capacity, obs_dim, act_dim, config, replacement=replacement, **storage
    )
