"""Deliberately broken adapters: port bugs and alternative readings the kit must flag.

``BrokenAdapter`` has two classic port bugs:

* **The last leaf is never sampled.** The search runs over the first ``len - 1``
  leaves, as when a query range is written ``sum(0, len - 1)``: an index that should be
  the last positive leaf comes back as the positive leaf before it.
* **The frozen region is off by one.** It covers ``κ+1 .. κ+F`` instead of
  ``κ .. κ+F-1``, as when κ is taken to be the address just written.

Everything else is the reference adapter. ``refcla golden check --adapter
refcla.golden.adapters.broken:BrokenAdapter`` must fail the ``sumtree``, ``sampling``,
``classification_swap`` and ``worked_example`` units, and ``refcla conformance`` with
it must fail the last-leaf and frozen-region properties.

The other classes each follow one alternative of an open convention (the kit must
report them as differing only by it, and pass them with ``--convention``), or have one
bug of the replay object that only the stream unit shows (β per transition, squared TD
errors, pointers that restart at every update).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from refcla.golden.adapters.refcla_adapter import RefclaAdapter

__all__ = [
    "BrokenAdapter",
    "CurrentMaxPriorityAdapter",
    "OnePlusEpsAdapter",
    "FloorFrozenAdapter",
    "NoBoundaryTermAdapter",
    "OtherAdamaxAdapter",
    "NoEpsAdamaxAdapter",
    "ZeroTerminalRewardAdapter",
    "BetaPerTransitionAdapter",
    "SquaredTdAdapter",
    "PointerResetAdapter",
]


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


# --------------------------------------------------------------------------- conventions
#
# Ports that follow a documented alternative of an open convention (refcla.golden.
# conventions). Where it is cheap, the alternative is written here on its own, not
# borrowed from the reference adapter, so that the kit's on-the-fly cases are checked
# against an independent reading; the stream unit, which needs a whole buffer, uses the
# reference adapter under the same convention. ``refcla golden check`` reports each as
# differing only by that convention, and passes it with ``--convention NAME=VALUE``.


def _writes_model(
    capacity: int,
    alpha: float,
    epsilon: float,
    replacement: str,
    ops: list,
    current: bool,
    first: float,
) -> dict:
    """``replay_writes`` in plain NumPy: new items get the stored maximum (``current``)
    or the historical one, starting from ``first``."""
    N = int(capacity)
    p = np.zeros(N)
    size, wp, historical = 0, 0, first
    written = []

    def new_priority() -> float:
        if current:
            return float(p[:size].max()) if size else first
        return historical

    def next_address() -> int:
        if replacement == "smallest" and size == N:
            return int(np.argmin(p**alpha))
        return wp

    for op in ops:
        if op["op"] == "add":
            addr, value = next_address(), new_priority()
            p[addr] = value
            written.append(addr)
            size = min(size + 1, N)
            wp = size % N if replacement == "smallest" else (addr + 1) % N
        else:
            for i, td in zip(op["indices"], op["td_errors"], strict=True):
                p[int(i)] = abs(float(td)) + epsilon
                historical = max(historical, p[int(i)])
    return {
        "addresses": np.array(written, dtype=np.int64),
        "priorities": p[:size].copy(),
        "max_priority": new_priority(),
        "write_pointer": next_address(),
    }


class CurrentMaxPriorityAdapter(RefclaAdapter):
    """New transitions get the largest priority stored now (``max_priority=current``)."""

    def __init__(self) -> None:
        super().__init__({"max_priority": "current"})

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """The stored maximum, from p_1 = 1."""
        return _writes_model(capacity, alpha, epsilon, replacement, ops, True, 1.0)


class OnePlusEpsAdapter(RefclaAdapter):
    """The first priority is 1 + ε, as cpprb and TorchRL (``p1=1+eps``)."""

    def __init__(self) -> None:
        super().__init__({"p1": "1+eps"})

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """The historical maximum, from p_1 = 1 + ε."""
        return _writes_model(capacity, alpha, epsilon, replacement, ops, False, 1.0 + epsilon)


class FloorFrozenAdapter(RefclaAdapter):
    """The frozen length by integer division, F = floor(N f) (``frozen_rounding=floor``)."""

    def __init__(self) -> None:
        super().__init__({"frozen_rounding": "floor"})

    def _frozen_length(self, capacity: int, frozen_fraction: float) -> int:
        """133 at N = 669, f = 0.2."""
        return int(capacity * frozen_fraction)


class NoBoundaryTermAdapter(RefclaAdapter):
    """Eq. (10) without the S lower boundaries (``eq10=without_boundaries``)."""

    def memory(self, task: str, scheme: str, capacity: int, n_segments: int, phi: float) -> dict:
        """N_Extra = S⌈log₂N⌉/64 + N; the totals and Table I follow."""
        out = super().memory(task, scheme, capacity, n_segments, phi)
        if scheme != "per+cla":
            return out
        W = out["record_words"]
        out["boundary_words"] = 0.0
        out["extra_words"] = out["pointer_words"] + out["list_words"]
        out["total_words"] = int(capacity) * W + out["extra_words"]
        out["total_bytes"] = out["total_words"] * 8
        out["total_kb"] = out["total_bytes"] / 1000.0
        out["equal_memory_capacity"] = int(np.floor(out["total_words"] / W + 0.5))
        out["memory_transitions"] = int(capacity) + out["extra_words"] / W
        return out


class OtherAdamaxAdapter(RefclaAdapter):
    """Adamax with ε inside the max (PyTorch) or without ε (Kingma & Ba)."""

    placement = "inside_max"

    def __init__(self) -> None:
        super().__init__({"adamax_eps": self.placement})

    def optimizer_step(
        self,
        kind: str,
        lr: float,
        beta1: float,
        beta2: float,
        eps: float,
        weight_decay: float,
        decay_mask: Any,
        params: Any,
        grads: Any,
    ) -> dict:
        """Adamax written out with this placement of ε; Adam as the reference."""
        if kind != "adamax":
            return super().optimizer_step(
                kind, lr, beta1, beta2, eps, weight_decay, decay_mask, params, grads
            )
        theta = np.array(params, dtype=np.float64)
        m, u = np.zeros_like(theta), np.zeros_like(theta)
        rows = []
        for t, g in enumerate(np.asarray(grads, dtype=np.float64), 1):
            g = g + weight_decay * np.asarray(decay_mask) * theta
            m = beta1 * m + (1 - beta1) * g
            extra = eps if self.placement == "inside_max" else 0.0
            u = np.maximum(beta2 * u, np.abs(g) + extra)
            step = np.divide(m, u, out=np.zeros_like(m), where=u > 0)
            theta = theta - (lr / (1 - beta1**t)) * step
            rows.append(theta.copy())
        return {"params": np.array(rows), "m": m, "second": u}


class NoEpsAdamaxAdapter(OtherAdamaxAdapter):
    """Adamax as Kingma & Ba's Alg. 2, without ε (``adamax_eps=none``)."""

    placement = "none"


#: The alive bonus of each pendulum task (Gym's inverted pendulums).
_ALIVE_BONUS = {"inverted_pendulum": 1.0, "inverted_double_pendulum": 10.0}


class ZeroTerminalRewardAdapter(RefclaAdapter):
    """The terminating step pays no alive bonus, as the paper and Gymnasium v5
    (``terminal_reward=0``): 0 instead of 1 on Inverted Pendulum."""

    def env_rollout(self, task: str, qpos_draws: Any, qvel_draws: Any, actions: Any) -> dict:
        """As the reference, with the alive bonus taken off a terminating step's reward."""
        out = super().env_rollout(task, qpos_draws, qvel_draws, actions)
        if out["n_steps"] and out["discounts"][-1] == 0.0:
            out["rewards"] = out["rewards"].copy()
            out["rewards"][-1] -= _ALIVE_BONUS[task]
        return out


# --------------------------------------------------------------------------- blind spots
#
# Bugs of a port's replay *object*, invisible to the units that take their state as
# input; only the stream unit (``replay_stream``) shows them.


class BetaPerTransitionAdapter(RefclaAdapter):
    """β advanced once per sampled transition instead of once per mini-batch."""

    def _stream_beta(self, schedule: Any, batch: int, batch_size: int) -> float:
        """β after ``batch * K`` steps of the schedule."""
        return float(schedule.value(batch * batch_size))


class SquaredTdAdapter(RefclaAdapter):
    """Priorities from squared TD errors: the learner hands δ² to the buffer."""

    def _stream_td(self, td_errors: np.ndarray) -> np.ndarray:
        """δ², so that p = δ² + ε."""
        return td_errors * td_errors


class PointerResetAdapter(RefclaAdapter):
    """S_Ptr does not persist: every update starts the pointers at 0 again."""

    def _stream_update(self, buf: Any, indices: np.ndarray, td: np.ndarray) -> None:
        """Reset S_Ptr (through the buffer's state), then update as the reference."""
        if getattr(buf, "segmented", False):
            state = buf.state_dict()
            state["s_ptr"] = np.zeros_like(state["s_ptr"])
            buf.load_state_dict(state)
        buf.update_priorities(indices, td)
