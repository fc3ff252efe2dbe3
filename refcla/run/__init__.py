"""The run layer: Algorithm 1 and everything around a training run.

``refcla.run.train`` (``TrainConfig``, ``Trainer``, checkpoints) and ``refcla.run.sweep``
(grids of runs, workers, resumption, tidy tables). It is the only layer that knows the
environments, the replay layer and the agent layer together.
"""

from __future__ import annotations

import importlib

_PUBLIC = {
    "TrainConfig": "train",
    "Trainer": "train",
    "run_sweep": "sweep",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> object:
    if name in _PUBLIC:
        return getattr(importlib.import_module(f"refcla.run.{_PUBLIC[name]}"), name)
    raise AttributeError(f"module 'refcla.run' has no attribute {name!r}")
