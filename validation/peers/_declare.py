"""Capability declarations that wait for keys the installed kit does not know yet.

A peer's adapter states everything it does differently from refcla. Some of it the kit
can take today (``refcla.golden.capabilities.FEATURES``); the rest (float32 trees, a
fixed p₁ = 1 + ε, (lo, hi] intervals) has no key yet. :func:`merge` passes on the keys
the kit knows and keeps the others aside, so the report can list them as pending and
the same adapter picks them up once the kit grows the key.
"""

from __future__ import annotations

from typing import Any

__all__ = ["merge", "pending"]


def _known() -> set[str]:
    from refcla.golden.capabilities import FEATURES

    return set(FEATURES)


def merge(declared: dict[str, Any], waiting: dict[str, Any]) -> dict[str, Any]:
    """``declared`` plus every key of ``waiting`` that the installed kit accepts."""
    known = _known()
    out = dict(declared)
    out.update({k: v for k, v in waiting.items() if k in known})
    return out


def pending(waiting: dict[str, Any]) -> dict[str, Any]:
    """The keys of ``waiting`` that the installed kit cannot take yet."""
    known = _known()
    return {k: v for k, v in waiting.items() if k not in known}
