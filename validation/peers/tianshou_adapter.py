"""Tianshou through the kit: ``tianshou.data.PrioritizedReplayBuffer`` and ``SegmentTree``.

Translations (API only; nothing in Tianshou is corrected):

- ``sumtree``: ``SegmentTree(capacity)``; the sets in order as ``tree[i] = v``; a swap
  of ``a``, ``b`` reads both leaves and sets them crosswise; ``leaves`` = ``tree[i]``,
  ``total`` = ``reduce()``, ``min`` = ``min_positive()`` (Tianshou's min tree holds the
  smallest *positive* leaf), ``indices`` = ``get_prefix_sum_idx(queries)``. Tianshou
  refuses a query outside [0, total) (an ``AssertionError``); the adapter then returns
  no ``indices`` for that case (the kit reports the output missing).
- ``stratified_sample``: a buffer of ``size = capacity``, ``alpha``, ``beta`` and
  ``weight_norm = (weight_norm == "batch")``; ``n`` adds of a one-step ``Batch``, then
  ``update_weight(arange(n), δ)`` (Tianshou takes |δ| and adds its own ε); then
  ``sample(K)``: ``indices`` as sampled, ``weights`` = the batch's ``weight``,
  ``leaf_masses`` = ``weight[i]``, ``probabilities`` = ``weight[j] / weight.reduce()``.
- ``replay_writes``: the same buffer; ``add`` returns the address it wrote; ``update`` is
  ``update_weight(indices, δ)``; ``leaf_masses`` = the leaves of the filled slots;
  ``max_priority`` = ``_max_prio`` and ``write_pointer`` = ``_insertion_idx`` (read only: the
  buffer has no public getter for either).

- ``sample_indices`` (statistical mode): the same filled buffer, NumPy's global
  generator seeded with ``seed`` (Tianshou draws from it), then ``n_batches`` calls of
  ``sample(batch_size)``: ``indices`` as sampled, ``weights`` = the batch's ``weight``.

Declared capabilities: (lo, hi] search intervals (``get_prefix_sum_idx`` returns the
smallest i with prefix sum >= q); the min tree over positive leaves only
(``min_positive``); i.i.d. sampling from NumPy's global generator (no injectable
randomness); ε fixed at float32's machine epsilon (cases with another ε are n/a);
α > 0; no ``argmin``; FIFO replacement only; leaf masses only; no ``beta_schedule``
(β is set with ``set_beta``, no schedule).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from validation.peers._declare import merge

__all__ = ["TianshouAdapter", "DECLARED", "PENDING", "PEER", "TIANSHOU_EPS", "peer_version"]

PEER = "tianshou"

#: The ε Tianshou adds to |δ| (``np.finfo(np.float32).eps``); not configurable.
TIANSHOU_EPS = float(np.finfo(np.float32).eps)

#: What the kit can take today.
DECLARED: dict[str, Any] = {
    "interval": "(lo, hi]",
    "min_of": "positive leaves",
    "sampler": "iid",
    "injectable_randomness": False,
    "methods": {
        "sumtree": {"absent": ["argmin"]},
        "stratified_sample": {"inputs": {"epsilon": [TIANSHOU_EPS], "alpha": {"gt": 0.0}}},
        "replay_writes": {
            "inputs": {
                "replacement": ["fifo"],
                "epsilon": [TIANSHOU_EPS],
                "alpha": {"gt": 0.0},
            }
        },
    },
}

#: Declarations the kit has no key for yet (see ``_declare``): none left.
PENDING: dict[str, Any] = {}


def peer_version() -> str:
    """The installed Tianshou version."""
    import tianshou

    return str(tianshou.__version__)


def _buffer(capacity: int, alpha: float, beta: float, batch_norm: bool) -> Any:
    from tianshou.data import PrioritizedReplayBuffer

    return PrioritizedReplayBuffer(
        int(capacity), alpha=float(alpha), beta=float(beta), weight_norm=batch_norm
    )


def _step(k: int) -> Any:
    from tianshou.data import Batch

    return Batch(
        obs=np.array([float(k)]),
        act=np.array([0.0]),
        rew=0.0,
        terminated=False,
        truncated=False,
        obs_next=np.array([float(k)]),
        info={},
    )


class TianshouAdapter:
    """The kit's protocol over Tianshou's prioritised buffer and segment tree."""

    #: Declarations waiting for the kit (see ``_declare``).
    waiting = PENDING

    @property
    def capabilities(self) -> dict[str, Any]:
        """The declaration above, with the pending keys the installed kit knows."""
        return merge(DECLARED, self.waiting)

    def sumtree(
        self,
        capacity: int,
        set_indices: Any,
        set_values: Any,
        queries: Any,
        swap_a: Any = None,
        swap_b: Any = None,
    ) -> dict:
        """Sets, swaps and queries on ``tianshou.data.SegmentTree``."""
        from tianshou.data import SegmentTree

        tree = SegmentTree(int(capacity))
        for i, v in zip(
            np.asarray(set_indices).tolist(), np.asarray(set_values).tolist(), strict=True
        ):
            tree[np.array([i])] = np.array([v])
        if swap_a is not None:
            for a, b in zip(np.asarray(swap_a).tolist(), np.asarray(swap_b).tolist(), strict=True):
                va, vb = float(tree[a]), float(tree[b])
                tree[np.array([a, b])] = np.array([vb, va])
        out: dict[str, Any] = {
            "leaves": np.array([tree[i] for i in range(int(capacity))], dtype=np.float64),
            "total": float(tree.reduce()),
            "min": float(tree.min_positive()),
        }
        try:
            out["indices"] = np.asarray(
                tree.get_prefix_sum_idx(np.asarray(queries, dtype=np.float64).copy()),
                dtype=np.int64,
            ).reshape(-1)
        except AssertionError:
            pass  # a query outside [0, total): Tianshou refuses it
        return out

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
        """Fill a buffer, update the weights with δ, draw one batch of ``len(uniforms)``."""
        td = np.asarray(td_errors, dtype=np.float64)
        n = td.size
        buf = _buffer(capacity, alpha, beta, weight_norm == "batch")
        for k in range(n):
            buf.add(_step(k))
        buf.update_weight(np.arange(n), td)
        batch, idx = buf.sample(len(uniforms))
        masses = np.asarray(buf.weight[np.arange(n)], dtype=np.float64)
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        return {
            "leaf_masses": masses,
            "indices": idx,
            "probabilities": np.asarray(buf.weight[idx]) / buf.weight.reduce(),
            "weights": np.asarray(batch.weight, dtype=np.float64).reshape(-1),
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
        """``n_batches`` mini-batches drawn by Tianshou from NumPy's global generator."""
        td = np.asarray(td_errors, dtype=np.float64)
        n = td.size
        buf = _buffer(capacity, alpha, beta, weight_norm == "batch")
        for k in range(n):
            buf.add(_step(k))
        buf.update_weight(np.arange(n), td)
        np.random.seed(int(seed) % 2**32)  # noqa: NPY002 - the peer draws from it
        idx = np.empty((int(n_batches), int(batch_size)), dtype=np.int64)
        w = np.empty((int(n_batches), int(batch_size)), dtype=np.float64)
        for b in range(int(n_batches)):
            batch, where = buf.sample(int(batch_size))
            idx[b] = np.asarray(where).reshape(-1)
            w[b] = np.asarray(batch.weight).reshape(-1)
        return {"indices": idx, "weights": w}

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """Adds and weight updates (FIFO)."""
        if replacement != "fifo":
            raise NotImplementedError("Tianshou replaces FIFO only")
        buf = _buffer(capacity, alpha, 0.4, True)
        addresses = []
        for k, op in enumerate(ops):
            if op["op"] == "add":
                ptr, *_ = buf.add(_step(k))
                addresses.append(int(np.asarray(ptr).reshape(-1)[0]))
            else:
                buf.update_weight(np.asarray(op["indices"]), np.asarray(op["td_errors"]))
        n = len(buf)
        return {
            "addresses": np.asarray(addresses, dtype=np.int64),
            "leaf_masses": np.asarray(buf.weight[np.arange(n)], dtype=np.float64),
            "max_priority": float(buf._max_prio),
            "write_pointer": int(buf._insertion_idx),
        }
