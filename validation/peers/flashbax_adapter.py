"""flashbax (JAX) through the kit: ``make_prioritised_item_buffer`` and its ``sum_tree``.

Translations (API only; nothing in flashbax is corrected):

- ``sumtree``: ``sum_tree.init(capacity)``; the sets in order through
  ``sum_tree.set_batch_scan`` (the setter flashbax's buffer uses on CPU); a swap of
  ``a``, ``b`` reads both leaves with ``sum_tree.get_batch`` and sets them crosswise;
  ``leaves`` = ``get_batch(arange(capacity))``, ``total`` = the root node; each query
  ``q`` goes to ``sum_tree.sample(state, query_value=q / total)`` (flashbax takes the
  query as a fraction of the total).
- ``stratified_sample``: a prioritised item buffer of ``max_length = capacity`` and
  ``sample_batch_size = K``; ``n`` items added one by one, then
  ``set_priorities(arange(n), |δ| + ε)`` (flashbax's documented input is p = |δ| + ε);
  ``buffer.sample`` with a key folded from a fixed seed and a call counter;
  ``leaf_masses`` = the leaves, ``indices`` and ``probabilities`` as sampled.
- ``replay_writes``: the same buffer; ``add`` writes at ``state.current_index`` (the
  address), ``update`` is ``set_priorities(indices, |δ| + ε)``; ``leaf_masses`` = the
  leaves of the filled slots, ``max_leaf_mass`` = ``max_recorded_priority`` (flashbax
  records the largest mass), ``write_pointer`` = ``current_index``.

- ``sample_indices`` (statistical mode): the same filled buffer, then ``n_batches``
  calls of ``buffer.sample`` with keys folded from ``PRNGKey(seed)``.
- A mini-batch larger than the buffer (``sample_batch_size > max_length``) is refused
  by flashbax when the buffer is built; the adapter says so (``NotImplementedError``,
  the case is skipped) instead of passing on the ``ValueError``.

Declared capabilities: float32 trees (``precision``, JAX's default); no min tree; no
injectable randomness (JAX keys); no IS weights; α in [0, 1]; FIFO replacement only;
leaf masses only (flashbax stores p^α, never p).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from validation.peers._declare import merge

__all__ = ["FlashbaxAdapter", "DECLARED", "PENDING", "PEER", "peer_version"]

PEER = "flashbax"

#: What the kit can take today.
DECLARED: dict[str, Any] = {
    "precision": "float32",
    "min_tree": False,
    "injectable_randomness": False,
    "methods": {
        "stratified_sample": {"inputs": {"alpha": {"min": 0.0, "max": 1.0}}, "absent": ["weights"]},
        "replay_writes": {"inputs": {"replacement": ["fifo"], "alpha": {"min": 0.0, "max": 1.0}}},
    },
}

#: Declarations the kit has no key for yet (see ``_declare``): none left.
PENDING: dict[str, Any] = {}


def peer_version() -> str:
    """The installed flashbax version."""
    from importlib.metadata import version

    return version("flashbax")


class FlashbaxAdapter:
    """The kit's protocol over flashbax's prioritised item buffer and sum tree."""

    def __init__(self) -> None:
        self._calls = 0

    #: Declarations waiting for the kit (see ``_declare``).
    waiting = PENDING

    @property
    def capabilities(self) -> dict[str, Any]:
        """The declaration above, with the pending keys the installed kit knows."""
        return merge(DECLARED, self.waiting)

    # ----------------------------------------------------------------- sum tree
    def sumtree(
        self,
        capacity: int,
        set_indices: Any,
        set_values: Any,
        queries: Any,
        swap_a: Any = None,
        swap_b: Any = None,
    ) -> dict:
        """Sets, swaps and queries on ``flashbax.buffers.sum_tree``."""
        import jax
        import jax.numpy as jnp
        from flashbax.buffers import sum_tree

        state = sum_tree.init(int(capacity))
        idx = np.asarray(set_indices, dtype=np.int64)
        if idx.size:
            state = sum_tree.set_batch_scan(
                state, jnp.asarray(idx), jnp.asarray(np.asarray(set_values, dtype=np.float64))
            )
        if swap_a is not None:
            for a, b in zip(np.asarray(swap_a).tolist(), np.asarray(swap_b).tolist(), strict=True):
                pair = jnp.asarray([a, b])
                va, vb = np.asarray(sum_tree.get_batch(state, pair)).tolist()
                state = sum_tree.set_batch_scan(state, pair, jnp.asarray([vb, va]))
        leaves = np.asarray(sum_tree.get_batch(state, jnp.arange(int(capacity))))
        total = float(state.nodes[0])
        q = np.asarray(queries, dtype=np.float64)
        fractions = q / total if total > 0 else q
        found = jax.vmap(lambda v: sum_tree.sample(state, None, v))(jnp.asarray(fractions))
        return {
            "leaves": leaves,
            "total": total,
            "indices": np.asarray(found, dtype=np.int64).reshape(-1),
        }

    # ------------------------------------------------------------------ buffer
    @staticmethod
    def _buffer(capacity: int, batch: int, alpha: float) -> Any:
        import flashbax as fbx
        import jax
        import jax.numpy as jnp

        if int(batch) > int(capacity):
            raise NotImplementedError(
                f"flashbax draws at most max_length = {capacity} items per batch, not {batch}"
            )
        buf = fbx.make_prioritised_item_buffer(
            max_length=int(capacity),
            min_length=1,
            sample_batch_size=int(batch),
            priority_exponent=float(alpha),
            device="cpu",
        )
        state = buf.init(jnp.zeros((), dtype=jnp.float32))
        return buf, jax.jit(buf.add), jax.jit(buf.set_priorities), state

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
        """Fill a buffer, set p = |δ| + ε, draw one batch of ``len(uniforms)`` with a key."""
        import jax
        import jax.numpy as jnp
        from flashbax.buffers import sum_tree

        td = np.asarray(td_errors, dtype=np.float64)
        n = td.size
        buf, add, set_priorities, state = self._buffer(capacity, len(uniforms), alpha)
        for k in range(n):
            state = add(state, jnp.asarray(float(k), dtype=jnp.float32))
        state = set_priorities(state, jnp.arange(n), jnp.asarray(np.abs(td) + epsilon))
        key = jax.random.fold_in(jax.random.PRNGKey(0), self._calls)
        self._calls += 1
        sample = buf.sample(state, key)
        return {
            "leaf_masses": np.asarray(sum_tree.get_batch(state.sum_tree_state, jnp.arange(n))),
            "indices": np.asarray(sample.indices, dtype=np.int64).reshape(-1),
            "probabilities": np.asarray(sample.probabilities).reshape(-1),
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
        """``n_batches`` mini-batches drawn by flashbax with keys folded from ``seed``."""
        import jax
        import jax.numpy as jnp

        td = np.asarray(td_errors, dtype=np.float64)
        n = td.size
        buf, add, set_priorities, state = self._buffer(capacity, batch_size, alpha)
        for k in range(n):
            state = add(state, jnp.asarray(float(k), dtype=jnp.float32))
        state = set_priorities(state, jnp.arange(n), jnp.asarray(np.abs(td) + epsilon))
        sample = jax.jit(buf.sample)
        root = jax.random.PRNGKey(int(seed))
        idx = np.empty((int(n_batches), int(batch_size)), dtype=np.int64)
        for b in range(int(n_batches)):
            idx[b] = np.asarray(sample(state, jax.random.fold_in(root, b)).indices).reshape(-1)
        return {"indices": idx}

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """Adds and priority updates on a prioritised item buffer (FIFO)."""
        import jax.numpy as jnp
        from flashbax.buffers import sum_tree

        if replacement != "fifo":
            raise NotImplementedError("flashbax replaces FIFO only")
        _buf, add, set_priorities, state = self._buffer(capacity, 1, alpha)
        addresses: list[int] = []
        filled = 0
        for op in ops:
            if op["op"] == "add":
                addresses.append(int(state.current_index))
                state = add(state, jnp.asarray(0.0, dtype=jnp.float32))
                filled = min(int(capacity), filled + 1)
            else:
                idx = np.asarray(op["indices"], dtype=np.int64)
                p = np.abs(np.asarray(op["td_errors"], dtype=np.float64)) + epsilon
                state = set_priorities(state, jnp.asarray(idx), jnp.asarray(p))
        tree = state.sum_tree_state
        return {
            "addresses": np.asarray(addresses, dtype=np.int64),
            "leaf_masses": np.asarray(sum_tree.get_batch(tree, jnp.arange(filled))),
            "max_leaf_mass": float(tree.max_recorded_priority),
            "write_pointer": int(state.current_index),
        }
