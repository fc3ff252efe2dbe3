"""The run layer: Algorithm 1 and everything around a training run.

``config`` (``TrainConfig``: the run's fields and the layer configs it composes),
``train`` (``Trainer``), ``checkpoint`` (the pickle-free file and a run's state in it),
``logs`` (episode and evaluation rows), ``spec`` (sweep specs, their expansion and run
ids), ``sweep`` (workers, backends, resumption), ``lock`` (one writer per run folder) and
``tables`` (tidy tables). It is the only layer that knows the environments, the replay
layer and the agent layer together.
"""

from __future__ import annotations

import importlib

_PUBLIC = {
    "TrainConfig": "config",
    "Trainer": "train",
    "run_sweep": "sweep",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> object:
    if name in _PUBLIC:
        return getattr(importlib.import_module(f"refcla.run.{_PUBLIC[name]}"), name)
    raise AttributeError(f"module 'refcla.run' has no attribute {name!r}")
