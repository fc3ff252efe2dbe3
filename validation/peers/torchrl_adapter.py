"""TorchRL through the kit: ``torchrl.data.PrioritizedReplayBuffer`` and its segment trees.

Run with TorchRL 0.15.0 over torch 2.14.1: its C++ extension (``torchrl._torchrl``,
which holds the segment trees) is built for torch 2.14 and does not load with torch
2.13 (``unavailable`` then gives the loader's message and the report marks TorchRL
"not run here"; decision PR6).

Translations (API only; nothing in TorchRL is corrected):

- TorchRL's priority is refcla's p − ε: it stores (priority + eps)^α. An update with δ is
  ``update_priority(indices, |δ|)`` on a buffer with ``eps=ε``, and ``max_priority`` =
  the sampler's raw ``_max_priority`` + ε (read only; 1 + ε before any update, TorchRL's
  default priority being 1).
- ``sumtree``: ``SumSegmentTreeFp32/Fp64(capacity)`` and ``MinSegmentTree`` of the same
  precision; sets in order as ``tree[i] = v``; a swap reads both leaves and sets them
  crosswise in each tree (a never-set leaf of the min tree holds its own empty value);
  ``total`` = ``query(0, capacity)``, ``min`` = the min tree's ``query(0, capacity)``;
  ``indices`` = ``scan_lower_bound(queries)`` with the queries as tensors of the
  tree's dtype (the tree accepts no other); ``leaves`` = the sum tree's leaves as one
  array (TorchRL's read of a single index gives a 0-dim tensor).
- ``stratified_sample``: a buffer over ``LazyTensorStorage(capacity)``; ``n`` single
  ``add`` calls, ``update_priority(arange(n), |δ|)``, then ``sample(K,
  return_info=True)``: ``indices`` = ``info["index"]``, ``weights`` =
  ``info["priority_weight"]``, ``leaf_masses`` = the sum tree's leaves.
- ``replay_writes``: the same buffer; ``add`` returns the address it wrote;
  ``write_pointer`` = the writer's ``_cursor`` (read only).

- ``sample_indices`` (statistical mode): the same filled buffer, NumPy's and torch's
  global generators seeded with ``seed``, then ``n_batches`` calls of
  ``sample(batch_size, return_info=True)``: ``indices`` = ``info["index"]``,
  ``weights`` = ``info["priority_weight"]`` (as returned, dtype included).

TorchRL's console log (INFO lines on stdout by default) is sent to stderr, where it
does not mix with the kit's ``--json`` output.

Two modes: :class:`TorchrlAdapter` (``dtype=torch.float32``, TorchRL's default) and
:class:`TorchrlFloat64Adapter` (``dtype=torch.float64``).

Declared capabilities: (lo, hi] search intervals (``scan_lower_bound`` returns the
first index whose prefix sum is not less than the query); float32 trees (``precision``,
the default mode only); i.i.d. sampling from NumPy's global generator (no injectable
randomness); global-only IS normalisation; no ``argmin``; no ``probabilities``; FIFO
replacement only; no ``beta_schedule``. p₁ = 1 + ε needs no declaration: the kit reports it as its
convention ``p1``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from validation.peers._declare import merge

__all__ = [
    "TorchrlAdapter",
    "TorchrlFloat64Adapter",
    "DECLARED",
    "PEER",
    "peer_version",
    "unavailable",
]

PEER = "torchrl"

#: What the kit can take today.
DECLARED: dict[str, Any] = {
    "interval": "(lo, hi]",
    "sampler": "iid",
    "injectable_randomness": False,
    "methods": {
        "sumtree": {"absent": ["argmin"]},
        "stratified_sample": {
            "inputs": {"weight_norm": ["global"]},
            "absent": ["probabilities"],
        },
        "replay_writes": {"inputs": {"replacement": ["fifo"]}},
    },
}


def peer_version() -> str:
    """The installed TorchRL version."""
    from importlib.metadata import version

    return version("torchrl")


def unavailable() -> str | None:
    """Why TorchRL cannot run here (its segment trees do not load), or ``None``."""
    try:
        from torchrl._torchrl import SumSegmentTreeFp32  # noqa: F401
    except Exception as exc:  # the extension is absent or was built for another torch
        import re

        text = re.sub(r"\S*/site-packages/", "", str(exc).splitlines()[0])  # no machine paths
        return f"{type(exc).__name__}: {text[:160]}"
    return None


def _log_to_stderr() -> None:
    """Send TorchRL's console log to stderr: it writes INFO lines to stdout by default,
    where the kit's ``--json`` output goes."""
    import logging
    import sys

    import torchrl  # noqa: F401 - sets up the "torchrl" logger

    for handler in logging.getLogger("torchrl").handlers:
        if type(handler) is logging.StreamHandler:  # not a file handler
            handler.setStream(sys.stderr)


class TorchrlAdapter:
    """The kit's protocol over TorchRL's prioritised buffer (float32 trees)."""

    float64 = False
    #: Declarations waiting for the kit (see ``_declare``): none left.
    waiting: dict[str, Any] = {}

    @property
    def capabilities(self) -> dict[str, Any]:
        """The declaration above (float32 trees in this mode)."""
        own = {} if self.float64 else {"precision": "float32"}
        return merge({**DECLARED, **own}, self.waiting)

    def _dtype(self) -> Any:
        import torch

        return torch.float64 if self.float64 else torch.float32

    def _trees(self, capacity: int) -> tuple[Any, Any]:
        _log_to_stderr()
        from torchrl._torchrl import (
            MinSegmentTreeFp32,
            MinSegmentTreeFp64,
            SumSegmentTreeFp32,
            SumSegmentTreeFp64,
        )

        if self.float64:
            return SumSegmentTreeFp64(capacity), MinSegmentTreeFp64(capacity)
        return SumSegmentTreeFp32(capacity), MinSegmentTreeFp32(capacity)

    def sumtree(
        self,
        capacity: int,
        set_indices: Any,
        set_values: Any,
        queries: Any,
        swap_a: Any = None,
        swap_b: Any = None,
    ) -> dict:
        """Sets, swaps and queries on TorchRL's sum and min segment trees."""
        import torch

        cap = int(capacity)
        total_tree, min_tree = self._trees(cap)
        for i, v in zip(
            np.asarray(set_indices).tolist(), np.asarray(set_values).tolist(), strict=True
        ):
            for tree in (total_tree, min_tree):
                tree[torch.tensor([i])] = torch.tensor([v], dtype=self._dtype())
        if swap_a is not None:
            for a, b in zip(np.asarray(swap_a).tolist(), np.asarray(swap_b).tolist(), strict=True):
                pair = torch.tensor([a, b])
                for tree in (total_tree, min_tree):  # each tree swaps its own leaves
                    va, vb = (float(x) for x in tree[pair])
                    tree[pair] = torch.tensor([vb, va], dtype=self._dtype())
        leaves = np.asarray(total_tree[torch.arange(cap)], dtype=np.float64).reshape(-1)
        q = torch.as_tensor(np.asarray(queries, dtype=np.float64), dtype=self._dtype())
        found = total_tree.scan_lower_bound(q)
        return {
            "leaves": leaves,
            "total": float(total_tree.query(0, cap)),
            "min": float(min_tree.query(0, cap)),
            "indices": np.asarray(found, dtype=np.int64).reshape(-1),
        }

    def _buffer(self, capacity: int, alpha: float, beta: float, epsilon: float) -> Any:
        _log_to_stderr()
        from torchrl.data import LazyTensorStorage, PrioritizedReplayBuffer

        return PrioritizedReplayBuffer(
            alpha=float(alpha),
            beta=float(beta),
            eps=float(epsilon),
            dtype=self._dtype(),
            storage=LazyTensorStorage(int(capacity)),
        )

    def stratified_sample(
        self,
        capacity: int,
        alpha: float,
        epsilon: float,
        td_errors: Any,
        uniforms: Any,
        beta: float,
        weight_norm: str,
    ) -> dict:
        """Fill a buffer, set the priorities, draw one batch of ``len(uniforms)``."""
        import torch

        if weight_norm != "global":
            raise NotImplementedError("TorchRL normalises IS weights globally only")
        td = np.asarray(td_errors, dtype=np.float64)
        n = td.size
        rb = self._buffer(capacity, alpha, beta, epsilon)
        for k in range(n):
            rb.add(torch.tensor([float(k)]))
        rb.update_priority(torch.arange(n), torch.as_tensor(np.abs(td), dtype=self._dtype()))
        _data, info = rb.sample(len(uniforms), return_info=True)
        tree = rb._sampler._sum_tree
        return {
            "leaf_masses": np.asarray(tree[torch.arange(n)], dtype=np.float64),
            "indices": np.asarray(info["index"], dtype=np.int64).reshape(-1),
            "weights": np.asarray(info["priority_weight"]).reshape(-1),
        }

    def sample_indices(
        self,
        capacity: int,
        alpha: float,
        epsilon: float,
        td_errors: Any,
        beta: float,
        weight_norm: str,
        batch_size: int,
        n_batches: int,
        seed: int,
    ) -> dict:
        """``n_batches`` mini-batches drawn by TorchRL from the seeded global generators."""
        import torch

        if weight_norm != "global":
            raise NotImplementedError("TorchRL normalises IS weights globally only")
        td = np.asarray(td_errors, dtype=np.float64)
        n = td.size
        rb = self._buffer(capacity, alpha, beta, epsilon)
        for k in range(n):
            rb.add(torch.tensor([float(k)]))
        rb.update_priority(torch.arange(n), torch.as_tensor(np.abs(td), dtype=self._dtype()))
        np.random.seed(int(seed) % 2**32)  # noqa: NPY002 - the peer draws from it
        torch.manual_seed(int(seed))
        idx, weights = [], []
        for _ in range(int(n_batches)):
            _data, info = rb.sample(int(batch_size), return_info=True)
            idx.append(np.asarray(info["index"], dtype=np.int64).reshape(-1))
            weights.append(np.asarray(info["priority_weight"]).reshape(-1))
        return {"indices": np.stack(idx), "weights": np.stack(weights)}

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """Adds and priority updates (FIFO)."""
        import torch

        if replacement != "fifo":
            raise NotImplementedError("TorchRL replaces FIFO only")
        rb = self._buffer(capacity, alpha, 0.4, epsilon)
        addresses = []
        for op in ops:
            if op["op"] == "add":
                addresses.append(int(rb.add(torch.tensor([0.0]))))
            else:
                idx = torch.as_tensor(np.asarray(op["indices"], dtype=np.int64))
                p = np.abs(np.asarray(op["td_errors"], dtype=np.float64))
                rb.update_priority(idx, torch.as_tensor(p, dtype=self._dtype()))
        n = len(rb)
        raw = rb._sampler._max_priority[0]
        top = 1.0 if raw is None else float(raw)
        return {
            "addresses": np.asarray(addresses, dtype=np.int64),
            "leaf_masses": np.asarray(rb._sampler._sum_tree[torch.arange(n)], dtype=np.float64),
            "max_priority": top + float(epsilon),
            "write_pointer": int(rb._writer._cursor),
        }


class TorchrlFloat64Adapter(TorchrlAdapter):
    """The same over float64 trees (``dtype=torch.float64``)."""

    float64 = True
