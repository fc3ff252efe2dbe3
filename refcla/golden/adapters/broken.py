"""A deliberately broken adapter: two classic port bugs the kit must flag.

* **The last leaf is never sampled.** The search runs over the first ``len - 1``
  leaves, as when a query range is written ``sum(0, len - 1)``: an index that should be
  the last positive leaf comes back as the positive leaf before it.
* **The frozen region is off by one.** It covers ``κ+1 .. κ+F`` instead of
  ``κ .. κ+F-1``, as when κ is taken to be the address just written.

Everything else is the reference adapter. ``refcla golden check --adapter
refcla.golden.adapters.broken:BrokenAdapter`` must fail the ``sumtree``, ``sampling``,
``classification_swap`` and ``worked_example`` units, and ``refcla conformance`` with
it must fail the last-leaf and frozen-region properties.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from refcla.golden.adapters.refcla_adapter import RefclaAdapter

__all__ = ["BrokenAdapter"]


def _skip_last(indices: np.ndarray, masses: np.ndarray) -> np.ndarray:
    positive = np.nonzero(masses > 0)[0]
    if positive.size < 2:
        return indices
    last, before = positive[-1], positive[-2]
    out = np.asarray(indices, dtype=np.int64).copy()
    out[out == last] = before
    return out


class BrokenAdapter(RefclaAdapter):
    """The reference adapter with the last-leaf and frozen-region bugs."""

    def sumtree(
        self,
        capacity: int,
        set_indices: Any,
        set_values: Any,
        queries: Any,
        swap_a: Any = None,
        swap_b: Any = None,
    ) -> dict:
        """As the reference, but the last positive leaf is never returned."""
        out = super().sumtree(capacity, set_indices, set_values, queries, swap_a, swap_b)
        out["indices"] = _skip_last(out["indices"], out["leaves"])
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
        """As the reference, but the last filled slot is never sampled."""
        out = super().stratified_sample(
            capacity, alpha, epsilon, td_errors, uniforms, beta, weight_norm
        )
        out["indices"] = _skip_last(out["indices"], out["priorities"])
        return out

    def _kappa(self, step: dict) -> int:
        """The off-by-one: the frozen region starts one address after κ."""
        return int(step["kappa"]) + 1
