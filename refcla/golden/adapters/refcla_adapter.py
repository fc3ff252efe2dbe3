"""The reference adapter: every method of the protocol, answered by refcla itself.

It is the template for a port's adapter (``docs/cross-check.md``) and the generator of
the golden files: ``refcla golden generate`` computes every ``expected`` by calling
these methods, and ``refcla golden verify`` calls them again on the shipped inputs.

Each method documents its inputs and outputs; the names are the keys of the cases'
``inputs`` and ``expected``. Addresses are 0-based. κ (``kappa``) is always the *next*
address to write, so the frozen region is ``κ, κ+1, …, κ+F−1 (mod N)``.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

__all__ = ["RefclaAdapter", "OUTCOME_NAMES"]

#: Names of the per-sample outcomes of Alg. 3 in the golden files.
OUTCOME_NAMES = {1: "swapped", 2: "no_partner", 3: "sample_frozen", 4: "self"}


def _kernel_takes_tally() -> bool:
    from refcla.cla import classification_swap

    fn = getattr(classification_swap, "py_func", classification_swap)
    return "tally" in inspect.signature(fn).parameters


_KERNEL_TAKES_TALLY = _kernel_takes_tally()


def _i64(x: Any) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.int64).reshape(-1))


def _f64(x: Any) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64).reshape(-1))


class RefclaAdapter:
    """Adapter over refcla's own modules (it must pass every golden case)."""

    # ------------------------------------------------------------------ sum tree
    def sumtree(self, capacity: int, set_indices: Any, set_values: Any, queries: Any) -> dict:
        """Sum tree over ``capacity`` leaves (all 0 at first).

        Sets ``leaves[set_indices[k]] = set_values[k]`` for k in order (a repeated index
        keeps its last value), then answers each prefix-sum query: the leaf ``j`` with
        ``sum(leaves[:j]) <= q < sum(leaves[:j+1])``, never a zero leaf, and the last
        positive leaf for ``q >= total`` (Eq. (7), Alg. 1 l. 14).

        Returns ``leaves`` (float64, capacity), ``total`` (float) and ``indices``
        (int64, one per query).
        """
        from refcla.sumtree import SumTree

        tree = SumTree(int(capacity))
        tree.set(_i64(set_indices), _f64(set_values))
        q = _f64(queries)
        indices = tree.find(q) if q.size else np.zeros(0, dtype=np.int64)
        return {"leaves": np.array(tree.leaves), "total": tree.total(), "indices": indices}

    # ------------------------------------------------------------------ PER sampling
    def _filled(
        self, capacity: int, alpha: float, epsilon: float, td_errors: Any, weight_norm: str
    ) -> Any:
        from refcla.replay import PrioritizedReplay

        td = _f64(td_errors)
        buf = PrioritizedReplay(
            int(capacity),
            1,
            1,
            alpha=float(alpha),
            epsilon=float(epsilon),
            weight_norm=weight_norm,
            track_lifetimes=False,
        )
        zero = np.zeros(1)
        for _ in range(td.size):
            buf.add(zero, zero, 0.0, zero, False)
        buf.update_priorities(np.arange(td.size, dtype=np.int64), td)
        return buf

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
        """Stratified PER sample from a buffer whose slots ``0..n-1`` hold the TD errors.

        ``p_j = |δ_j| + ε`` (Eq. (6)), ``P(j) = p_j^α / Σ p^α`` (Eq. (7)); query
        ``k = 0..K-1`` is ``(k + u_k) · Σ p^α / K`` evaluated left to right, and the
        sample is the slot whose prefix-sum interval holds it (Alg. 1 l. 14). Weights
        are Eq. (8) normalised by the largest weight: ``(m_j / m_min)^(-β)`` with
        ``m = p^α`` and ``m_min`` over the batch (``weight_norm="batch"``) or over the
        ``n`` filled slots (``"global"``). ``capacity >= n``; empty slots are never drawn.

        Returns ``priorities`` (p of slots 0..n-1), ``indices``, ``probabilities`` and
        ``weights`` (one per uniform).
        """
        buf = self._filled(capacity, alpha, epsilon, td_errors, weight_norm)
        batch = buf.sample_from_uniforms(_f64(uniforms), float(beta))
        return {
            "priorities": buf.priorities(),
            "indices": batch.indices,
            "probabilities": batch.probabilities,
            "weights": np.asarray(batch.weights, dtype=np.float64),
        }

    def beta_schedule(self, start: float, increment: float, end: float, n_batches: Any) -> dict:
        """β after ``n`` mini-batches: ``min(end, start + increment · n)`` (Sec. III-A).

        Returns ``beta`` (float64, one per entry of ``n_batches``).
        """
        from refcla.replay import BetaSchedule

        sched = BetaSchedule(start=float(start), increment=float(increment), end=float(end))
        return {"beta": np.array([sched.value(int(n)) for n in _i64(n_batches)])}

    def replay_writes(
        self, capacity: int, alpha: float, epsilon: float, replacement: str, ops: list
    ) -> dict:
        """Run a script of writes and priority updates on an empty buffer.

        ``ops`` is a list of ``{"op": "add"}`` (store a transition with the largest
        priority ever assigned, ``p_1 = 1``: Alg. 1 l. 11) and ``{"op": "update",
        "indices": [...], "td_errors": [...]}`` (``p = |δ| + ε`` in order, Alg. 1 l. 16).
        ``replacement`` is ``"fifo"`` (circular) or ``"smallest"`` (once full, overwrite
        the slot of smallest ``p^α``, lowest address on ties).

        Returns ``addresses`` (the slot each add wrote, in order), ``priorities`` (p of
        the filled slots), ``max_priority`` and ``write_pointer`` (the next address).
        """
        from refcla.replay import PrioritizedReplay

        buf = PrioritizedReplay(
            int(capacity),
            1,
            1,
            alpha=float(alpha),
            epsilon=float(epsilon),
            replacement=replacement,
            track_lifetimes=False,
        )
        zero = np.zeros(1)
        written = []
        for op in ops:
            if op["op"] == "add":
                written.append(buf.add(zero, zero, 0.0, zero, False))
            elif op["op"] == "update":
                buf.update_priorities(_i64(op["indices"]), _f64(op["td_errors"]))
            else:
                raise ValueError(f"unknown op {op['op']!r}")
        return {
            "addresses": np.array(written, dtype=np.int64),
            "priorities": buf.priorities(),
            "max_priority": buf.max_priority,
            "write_pointer": buf.write_pointer,
        }

    # ------------------------------------------------------------------ CLA
    def segment_table(self, n: int, n_segments: int, C: float) -> dict:  # noqa: N803
        """Eq. (9) over ranks ``i = 0..n-1``: ``F(i) = tanh(C tan(0.5π i / n))``.

        Returns ``F`` (float64, n), ``rank_segment`` (``min(S-1, floor(S·F(i)))``) and
        ``sizes`` (ranks per segment, length S).
        """
        from refcla.cla import segment_ranks, segment_sizes, tanh_cdf

        F = np.array([tanh_cdf(i, int(n), float(C)) for i in range(int(n))], dtype=np.float64)
        return {
            "F": F,
            "rank_segment": segment_ranks(int(n), int(n_segments), float(C)),
            "sizes": segment_sizes(int(n), int(n_segments), float(C)),
        }

    def segment(self, td_abs: Any, kappa: int, phi: float, n_segments: int, C: float) -> dict:  # noqa: N803
        """Alg. 2 on a full buffer whose next write address is ``kappa``.

        ``td_abs[a]`` is ``|δ|`` of address ``a`` (length N). The ``n = max(1, floor(φN +
        0.5))`` most recent addresses ``κ-n..κ-1 (mod N)`` are sorted ascending (ties
        oldest first) and rank ``i`` goes to segment ``min(S-1, floor(S·F(i)))``
        (Eq. (9) with n ranks); ``LB_s`` is the smallest value of segment s (an empty
        segment takes the next one's, +inf at the top); the other ``N - n`` addresses go
        to the largest s with ``LB_s <= |δ|`` (0 below ``LB_0``). ``List_s`` holds the
        addresses of segment s in circular order from κ (oldest first).

        Returns ``n_fresh``, ``lower_bounds`` (S), ``lengths`` (L_s, S), ``lists``
        (List_0, …, List_{S-1} concatenated, N) and ``segment_of`` (N).
        """
        from refcla.cla import n_fresh, segment_ranks, segmentation

        values = _f64(td_abs)
        N = values.size
        S = int(n_segments)
        n = n_fresh(N, float(phi))
        ranks = segment_ranks(n, S, float(C))
        seg_of, lb, lengths, _starts, lists = segmentation(values, n, int(kappa), ranks, S)
        return {
            "n_fresh": n,
            "lower_bounds": lb,
            "lengths": lengths,
            "lists": lists,
            "segment_of": seg_of,
        }

    def classification_swap(
        self,
        capacity: int,
        frozen_fraction: float,
        lower_bounds: Any,
        lengths: Any,
        lists: Any,
        s_ptr: Any,
        contents: Any,
        steps: list,
    ) -> dict:
        """Alg. 3 over a stream of mini-batches with a fixed segmentation.

        The frozen region holds ``F = floor(N f + 0.5)`` addresses ``κ..κ+F-1 (mod N)``.
        ``contents[a]`` labels the experience at address ``a``; swaps move labels.
        Each step is ``{"kappa", "writes", "addresses", "td_abs"}``: first the writes
        (rows ``[address, label]``) are stored, then the samples are processed in order:
        sample i is classified by its updated ``|δ|`` (largest s with ``LB_s <= |δ|``,
        0 below ``LB_0``), ``S_Ptr_s`` steps over frozen members of ``List_s``
        (``skips``; a full circle means no partner), advances once more, and the
        experience of sample i swaps with ``List_s[S_Ptr_s]`` unless it is frozen. A
        sample whose experience an earlier swap of the batch moved acts where the
        experience now is (``acted_at``).

        Returns ``frozen_length`` and, per step, ``contents_before`` (after the writes),
        ``classes``, ``skips``, ``acted_at``, ``outcomes`` (``swapped``, ``no_partner``,
        ``sample_frozen`` or ``self``), ``swaps`` (rows ``[addr_i, addr_cla]`` in order),
        ``s_ptr`` and ``contents_after``.
        """
        from refcla.cla import classification_swap, n_frozen

        N = int(capacity)
        lb = _f64(lower_bounds)
        lens = _i64(lengths)
        lst = _i64(lists)
        starts = np.zeros_like(lens)
        starts[1:] = np.cumsum(lens)[:-1]
        ptr = _i64(s_ptr).copy()
        cont = _i64(contents).copy()
        frozen = n_frozen(N, float(frozen_fraction))
        occupant = np.full(N, -1, dtype=np.int64)
        records = []
        for step in steps:
            for addr, label in np.asarray(step["writes"], dtype=np.int64).reshape(-1, 2):
                cont[addr] = label
            before = cont.copy()
            addrs = _i64(step["addresses"])
            td = _f64(step["td_abs"])
            out = np.zeros((8, max(1, addrs.size)), dtype=np.int64)
            args = [
                addrs,
                td,
                lb,
                starts,
                lens,
                lst,
                ptr,
                self._kappa(step),
                frozen,
                -1,
                out,
                occupant,
            ]
            if _KERNEL_TAKES_TALLY:
                args.append(np.zeros(4, dtype=np.int64))
            n = int(classification_swap(*args)[0])
            swaps = out[:2, :n].T.copy()
            for a, b in swaps:
                cont[a], cont[b] = cont[b], cont[a]
            records.append(
                {
                    "contents_before": before,
                    "classes": out[4, : addrs.size].copy(),
                    "skips": out[5, : addrs.size].copy(),
                    "acted_at": out[2, : addrs.size].copy(),
                    "outcomes": [OUTCOME_NAMES[int(c)] for c in out[3, : addrs.size]],
                    "swaps": swaps.reshape(n, 2),
                    "s_ptr": ptr.copy(),
                    "contents_after": cont.copy(),
                }
            )
        return {"frozen_length": frozen, "steps": records}

    def _kappa(self, step: dict) -> int:
        """κ the kernel is given (the broken adapter shifts it)."""
        return int(step["kappa"])

    # ------------------------------------------------------------------ lifetimes
    def lifetimes(self, capacity: int, ops: list) -> dict:
        """Lifetimes from a script of writes and swaps (Fig. 5).

        ``ops``: ``{"op": "write", "address": a}`` (one environment step: the k-th write
        has step k, from 0; overwriting an experience records its lifetime ``step -
        birth``) and ``{"op": "swap", "a": [...], "b": [...]}`` (pairs in order; the
        birth and swap count move with the experience, both counts go up by one, a pair
        ``a == b`` does nothing).

        Returns the records of overwritten experiences in order, ``lifetimes``,
        ``births``, ``overwrite_steps``, ``swap_counts``, and the per-slot ``birth``
        (-1 for an empty slot) and ``swaps`` at the end.
        """
        from refcla.lifetime import LifetimeTracker

        tracker = LifetimeTracker(int(capacity))
        step = 0
        for op in ops:
            if op["op"] == "write":
                tracker.on_write(int(op["address"]), step)
                step += 1
            elif op["op"] == "swap":
                tracker.on_swap(_i64(op["a"]), _i64(op["b"]))
            else:
                raise ValueError(f"unknown op {op['op']!r}")
        return {
            "lifetimes": tracker.lifetimes(),
            "births": tracker.births(),
            "overwrite_steps": tracker.overwrite_steps(),
            "swap_counts": tracker.swap_counts(),
            "birth": tracker.birth.copy(),
            "swaps": tracker.swaps.copy(),
        }
