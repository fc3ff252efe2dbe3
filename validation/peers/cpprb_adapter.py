"""cpprb through the kit: ``cpprb.PrioritizedReplayBuffer``.

Translations (API only; nothing in cpprb is corrected):

- cpprb's "priority" is refcla's p − ε: cpprb stores (priority + eps)^α. So an update
  with TD errors δ is ``update_priorities(indices, |δ|)`` on a buffer built with
  ``eps=ε``, and ``max_priority`` = ``get_max_priority() + ε``.
- ``replay_writes``: a buffer of ``size = capacity`` with one scalar field; ``add``
  returns the address it wrote; ``write_pointer`` = ``get_next_index()``.
- ``stratified_sample``: ``n`` adds, ``update_priorities(arange(n), |δ|)``, then
  ``sample(K, beta)``; ``indices`` = ``"indexes"``, ``weights`` = ``"weights"``.

- ``sample_indices`` (statistical mode): the same filled buffer, then ``n_batches``
  calls of ``sample(batch_size, beta)``; cpprb draws with its own generator (the seed
  is not used: it cannot be given to cpprb).

Declared capabilities: float32 trees and weights (``precision``); no injectable
randomness (cpprb's C++ generator cannot be seeded or fed draws); global-only IS
normalisation; no ``priorities`` (cpprb exposes neither p nor the leaves); no
``probabilities``; FIFO replacement only; no ``sumtree`` (the trees are not exposed)
and no ``beta_schedule`` (β is an argument of ``sample``). p₁ = 1 + ε (the first stored
priority is (1 + eps)^α) needs no declaration: the kit reports it as its convention
``p1``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from validation.peers._declare import merge

__all__ = ["CpprbAdapter", "DECLARED", "PENDING", "PEER", "peer_version"]

PEER = "cpprb"

#: What the kit can take today.
DECLARED: dict[str, Any] = {
    "precision": "float32",
    "injectable_randomness": False,
    "methods": {
        "stratified_sample": {
            "inputs": {"weight_norm": ["global"]},
            "absent": ["priorities", "probabilities"],
        },
        "replay_writes": {"inputs": {"replacement": ["fifo"]}, "absent": ["priorities"]},
    },
}

#: Declarations the kit has no key for yet (see ``_declare``): none left.
PENDING: dict[str, Any] = {}


def peer_version() -> str:
    """The installed cpprb version."""
    from importlib.metadata import version

    return version("cpprb")


def _buffer(capacity: int, alpha: float, epsilon: float) -> Any:
    from cpprb import PrioritizedReplayBuffer

    return PrioritizedReplayBuffer(int(capacity), {"x": {}}, alpha=float(alpha), eps=float(epsilon))


class CpprbAdapter:
    """The kit's protocol over ``cpprb.PrioritizedReplayBuffer``."""

    #: Declarations waiting for the kit (see ``_declare``).
    waiting = PENDING

    @property
    def capabilities(self) -> dict[str, Any]:
        """The declaration above, with the pending keys the installed kit knows."""
        return merge(DECLARED, self.waiting)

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
        if weight_norm != "global":
            raise NotImplementedError("cpprb normalises IS weights globally only")
        td = np.asarray(td_errors, dtype=np.float64)
        rb = _buffer(capacity, alpha, epsilon)
        for k in range(td.size):
            rb.add(x=float(k))
        rb.update_priorities(np.arange(td.size), np.abs(td))
        s = rb.sample(len(uniforms), beta=float(beta))
        return {
            "indices": np.asarray(s["indexes"], dtype=np.int64).reshape(-1),
            "weights": np.asarray(s["weights"]).reshape(-1),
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
        """``n_batches`` mini-batches from cpprb's own generator (``seed`` is unused)."""
        if weight_norm != "global":
            raise NotImplementedError("cpprb normalises IS weights globally only")
        td = np.asarray(td_errors, dtype=np.float64)
        rb = _buffer(capacity, alpha, epsilon)
        for k in range(td.size):
            rb.add(x=float(k))
        rb.update_priorities(np.arange(td.size), np.abs(td))
        idx = np.empty((int(n_batches), int(batch_size)), dtype=np.int64)
        w = np.empty((int(n_batches), int(batch_size)), dtype=np.float32)
        for b in range(int(n_batches)):
            s = rb.sample(int(batch_size), beta=float(beta))
            idx[b] = np.asarray(s["indexes"]).reshape(-1)
            w[b] = np.asarray(s["weights"]).reshape(-1)
        return {"indices": idx, "weights": w}

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """Adds and priority updates (FIFO)."""
        if replacement != "fifo":
            raise NotImplementedError("cpprb replaces FIFO only")
        rb = _buffer(capacity, alpha, epsilon)
        addresses = []
        for op in ops:
            if op["op"] == "add":
                addresses.append(int(rb.add(x=0.0)))
            else:
                idx = np.asarray(op["indices"], dtype=np.int64)
                rb.update_priorities(idx, np.abs(np.asarray(op["td_errors"], dtype=np.float64)))
        return {
            "addresses": np.asarray(addresses, dtype=np.int64),
            "max_priority": float(rb.get_max_priority()) + float(epsilon),
            "write_pointer": int(rb.get_next_index()),
        }
