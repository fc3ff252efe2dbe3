"""Old import paths of refcla 0.1, kept for one release with a ``DeprecationWarning``.

refcla 0.2 arranged the flat modules into layers (``docs/architecture.md``):
``refcla.replay`` (sum tree, PER, CLA, lifetimes, schemes, memory accounting),
``refcla.agent`` (networks, DDPG, noise) and ``refcla.run`` (training, sweeps). Each old
module, e.g. ``refcla/cla.py``, is now two lines that call :func:`forward`: importing it
warns once, and every attribute is looked up in the new module.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable

__all__ = ["forward"]


def forward(old: str, new: str) -> Callable[[str], object]:
    """Warn that ``old`` moved to ``new``; return a module ``__getattr__`` that forwards."""
    warnings.warn(
        f"{old} has moved to {new}; the old import path will be removed in the next release",
        DeprecationWarning,
        stacklevel=3,
    )

    def __getattr__(name: str) -> object:
        return getattr(importlib.import_module(new), name)

    return __getattr__
