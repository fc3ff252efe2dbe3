"""Checkpoint states of the replay layer: reading a ``state_dict`` back, checked.

A state is plain JSON values and NumPy arrays (no pickle). Each reader returns the
entry of a state in its exact type, or raises a ``ValueError`` that names where the
state came from (``where``) and the key, so that a foreign or crafted state changes
nothing and never reaches a kernel. ``PrioritizedReplay``, ``ClassifiedReplay``,
``BetaSchedule`` and ``LifetimeTracker`` use them.
"""

from __future__ import annotations

import math

import numpy as np

from refcla.checks import is_int, is_real

__all__ = ["state_value", "state_int", "state_float", "state_array", "check_config"]


def state_value(state: object, key: str, where: str) -> object:
    """``state[key]``, or a ``ValueError`` naming ``where`` and the missing key."""
    if not isinstance(state, dict):
        raise ValueError(f"{where} state must be a dict, got {type(state).__name__}")
    if key not in state:
        raise ValueError(f"{where} state is missing {key!r}")
    return state[key]


def state_int(state: object, key: str, where: str, lo: int, hi: int | None = None) -> int:
    """An exact int in ``[lo, hi]`` (``hi`` None: unbounded) from a state dict."""
    v = state_value(state, key, where)
    if isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "iu":
        v = v.item()
    if not is_int(v) or v < lo or (hi is not None and v > hi):
        top = "" if hi is None else f", <= {hi}"
        raise ValueError(f"{where} state {key!r} must be an int >= {lo}{top}, got {v!r}")
    return int(v)


def state_float(state: object, key: str, where: str) -> float:
    """A finite real number from a state dict."""
    v = state_value(state, key, where)
    if not is_real(v) or not math.isfinite(v):
        raise ValueError(f"{where} state {key!r} must be a finite real number, got {v!r}")
    return float(v)


def state_array(
    state: object, key: str, where: str, dtype: object, shape: tuple[int | None, ...]
) -> np.ndarray:
    """A NumPy array of exactly ``dtype`` and ``shape`` (``None``: any length) from a state."""
    v = state_value(state, key, where)
    dt = np.dtype(dtype)
    ok = (
        isinstance(v, np.ndarray)
        and v.dtype == dt
        and v.ndim == len(shape)
        and all(want is None or got == want for got, want in zip(v.shape, shape, strict=True))
    )
    if not ok:
        dims = ", ".join("n" if d is None else str(d) for d in shape)
        got = f"{v.dtype} {v.shape}" if isinstance(v, np.ndarray) else type(v).__name__
        raise ValueError(f"{where} state {key!r} must be a {dt} array of shape ({dims}), got {got}")
    return v


def non_default(config: object, names: tuple[str, ...]) -> dict[str, object]:
    """The ``ReplayConfig`` fields ``names`` whose value is not the default, by name.

    Conventions added after a state format was fixed are recorded only when they differ
    from refcla's, so that the states written before they existed still load into a
    default buffer (and a non-default state only into a buffer with the same option).
    """
    defaults = type(config)()
    return {k: getattr(config, k) for k in names if getattr(config, k) != getattr(defaults, k)}


def check_config(state: object, where: str, expected: dict) -> None:
    """The state's ``config`` must equal ``expected``; the error lists every difference."""
    cfg = state_value(state, "config", where)
    if not isinstance(cfg, dict):
        raise ValueError(f"{where} state 'config' must be a dict")
    diff = [
        f"{k} (state {cfg.get(k, '<missing>')!r}, buffer {v!r})"
        for k, v in expected.items()
        if k not in cfg or type(cfg[k]) is not type(v) or cfg[k] != v
    ]
    diff += [f"{k} (unknown)" for k in sorted(set(cfg) - set(expected))]
    if diff:
        raise ValueError(f"{where} state configuration differs: " + "; ".join(diff))
