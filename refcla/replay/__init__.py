"""The replay layer: the buffer D and everything the paper does to it.

=============================  ===========================================================
module                         owns
=============================  ===========================================================
``refcla.replay.config``       ``ReplayConfig``: every option, its default and its check
``refcla.replay.sumtree``      the sum and min trees over the leaf masses p^α
``refcla.replay.per_kernels``  PER kernels: write, fused sample, update, swap
``refcla.replay.per``          ``PrioritizedReplay``: storage, κ, priorities, IS weights
``refcla.replay.beta``         the β schedule (``BetaSchedule``)
``refcla.replay.cla_kernels``  CLA kernels: Eq. (9), Alg. 2, Alg. 3, the frozen region
``refcla.replay.cla``          ``ClassifiedReplay``, a ``PrioritizedReplay`` with CLA
``refcla.replay.protocols``    ``ReplayBuffer`` / ``SegmentedReplay``: what a caller may ask
``refcla.replay.state``        checkpoint states read back, checked
``refcla.replay.lifetime``     per-slot birth and swap count, lifetimes (Figs. 4–5)
``refcla.replay.schemes``      scheme names -> buffers (``make_replay``)
``refcla.replay.memory``       Eq. (10) and Table I, as arithmetic
=============================  ===========================================================

The layer knows nothing about networks or environments: TD errors come in as arrays,
or through the function :meth:`ClassifiedReplay.segment` is given. The public names
below are importable from ``refcla.replay`` itself; they load on first use, so that
``refcla.replay.memory`` stays free of NumPy and Numba.
"""

from __future__ import annotations

import importlib
import warnings

#: public name -> the module that defines it
_PUBLIC = {
    "Batch": "per",
    "BetaSchedule": "beta",
    "PrioritizedReplay": "per",
    "ReplayConfig": "config",
    "ReplayBuffer": "protocols",
    "SegmentedReplay": "protocols",
    "ClassifiedReplay": "cla",
    "SumTree": "sumtree",
    "LifetimeTracker": "lifetime",
    "SCHEMES": "schemes",
    "make_replay": "schemes",
    "scheme_options": "schemes",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> object:
    if name in _PUBLIC:
        return getattr(importlib.import_module(f"refcla.replay.{_PUBLIC[name]}"), name)
    per = importlib.import_module("refcla.replay.per")
    if hasattr(per, name):  # a name of the 0.1 module refcla.replay (kernels, constants)
        warnings.warn(
            f"refcla.replay.{name} has moved to refcla.replay.per.{name}; the old path "
            "will be removed in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(per, name)
    raise AttributeError(f"module 'refcla.replay' has no attribute {name!r}")
