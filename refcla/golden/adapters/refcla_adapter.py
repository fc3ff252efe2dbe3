"""The reference adapter: every method of the protocol, answered by refcla itself.

It is the template for a port's adapter (``docs/cross-check.md``) and the generator of
the golden files: ``refcla golden generate`` computes every ``expected`` by calling
these methods, and ``refcla golden verify`` calls them again on the shipped inputs.

Each method documents its inputs and outputs; the names are the keys of the cases'
``inputs`` and ``expected``. Addresses are 0-based. κ (``kappa``) is always the *next*
address to write, so the frozen region is ``κ, κ+1, …, κ+F−1 (mod N)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from refcla.golden import conventions as _conventions

__all__ = ["RefclaAdapter"]


def __getattr__(name: str) -> object:
    # OUTCOME_NAMES (the golden names of Alg. 3's outcomes) lives with the kernel; it is
    # loaded on first use so that importing the adapter does not load Numba.
    if name == "OUTCOME_NAMES":
        from refcla.replay.cla_kernels import OUTCOME_NAMES

        return OUTCOME_NAMES
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _i64(x: Any) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.int64).reshape(-1))


def _f64(x: Any) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64).reshape(-1))


def _swap_batch(
    addrs: np.ndarray,
    td: np.ndarray,
    segmentation: tuple,
    s_ptr: np.ndarray,
    kappa: int,
    frozen: int,
    out: np.ndarray,
    occupant: np.ndarray,
) -> int:
    """One mini-batch of Alg. 3 (``classification_swap``, no watched address); the swaps."""
    from refcla.replay.cla_kernels import N_TALLIES, classification_swap

    lower_bounds, starts, lengths, lists = segmentation
    tally = np.zeros(N_TALLIES, dtype=np.int64)
    args = (lower_bounds, starts, lengths, lists, s_ptr, kappa, frozen, -1, out, occupant, tally)
    return int(classification_swap(addrs, td, *args)[0])


def _exact_td(p: float, epsilon: float) -> float:
    """A δ >= 0 with ``δ + ε == p`` exactly in float64 (so an update stores exactly p)."""
    if p == epsilon:
        return 0.0
    td = p - epsilon
    for _ in range(8):
        total = td + epsilon
        if total == p:
            return td
        td = math.nextafter(td, math.inf if total < p else -math.inf)
    raise ValueError(f"no TD error gives the priority {p!r} with epsilon {epsilon!r}")


class _NewPriorities:
    """The priority a new transition gets under the ``max_priority`` and ``p1`` conventions.

    refcla's buffers implement the defaults (historical maximum from 1, decision R4);
    for the alternatives the adapter sets the new slot's priority afterwards through the
    buffer's public ``update_priorities_no_swap`` with a δ for which δ + ε is exactly
    the wanted p (a small reference model of the alternative, decision CV2).
    """

    def __init__(self, conventions: dict[str, str], epsilon: float) -> None:
        self.current = conventions["max_priority"] == "current"
        self.first = 1.0 + epsilon if conventions["p1"] == "1+eps" else 1.0
        self.default = not self.current and conventions["p1"] == "1"
        self.epsilon = epsilon
        self.historical = self.first

    def updated(self, td_errors: np.ndarray) -> None:
        """Every value of an update counts for the historical maximum (R4)."""
        if td_errors.size:
            p = float(np.max(np.abs(td_errors) + self.epsilon))
            self.historical = max(self.historical, p)

    def next_priority(self, buf: Any) -> float:
        """What the next add must store, read before the write."""
        if not self.current:
            return self.historical
        stored = buf.priorities()
        return float(stored.max()) if stored.size else self.first

    def add(self, buf: Any, add: Any) -> int:
        """``add()`` on ``buf`` and, for an alternative, the new slot's priority set."""
        if self.default:
            return add()
        p = self.next_priority(buf)
        addr = add()
        if float(buf.priorities()[addr]) != p:
            buf.update_priorities_no_swap(
                np.array([addr], dtype=np.int64), np.array([_exact_td(p, self.epsilon)])
            )
        return addr


class RefclaAdapter:
    """Adapter over refcla's own modules (it must pass every golden case).

    ``conventions`` (``{name: value}``, see ``refcla.golden.conventions``) selects an
    alternative reading of an open convention; refcla's own by default. The kit builds
    the cases of ``refcla golden check --convention`` with it.
    """

    #: refcla's conventions; a subclass that does not call ``__init__`` keeps them.
    conventions: dict[str, str] = _conventions.defaults()

    def __init__(self, conventions: dict[str, str] | None = None) -> None:
        self.conventions = _conventions.check_conventions(conventions)

    # ------------------------------------------------------------------ sum tree
    def sumtree(
        self,
        capacity: int,
        set_indices: Any,
        set_values: Any,
        queries: Any,
        swap_a: Any = None,
        swap_b: Any = None,
    ) -> dict:
        """Sum tree (and min tree) over ``capacity`` leaves (all empty at first).

        Sets ``leaves[set_indices[k]] = set_values[k]`` for k in order (a repeated index
        keeps its last value); then, if given, exchanges leaves ``swap_a[k]`` and
        ``swap_b[k]`` pair after pair (as CLA's swaps move priorities); then answers each
        prefix-sum query: the leaf ``j`` with ``sum(leaves[:j]) <= q < sum(leaves[:j+1])``,
        never a zero leaf, and the last positive leaf for ``q >= total`` (Eq. (7),
        Alg. 1 l. 14).

        Returns ``leaves`` (float64, capacity), ``total`` (float), ``indices`` (int64, one
        per query), ``min`` (the smallest leaf ever set, wherever it moved; ``inf`` if
        none) and ``argmin`` (its address, the lowest on ties; -1 if none).
        """
        from refcla.replay.sumtree import SumTree

        tree = SumTree(int(capacity))
        tree.set(_i64(set_indices), _f64(set_values))
        if swap_a is not None:
            tree.swap(_i64(swap_a), _i64(swap_b))
        q = _f64(queries)
        indices = tree.find(q) if q.size else np.zeros(0, dtype=np.int64)
        smallest = tree.min()
        return {
            "leaves": np.array(tree.leaves),
            "total": tree.total(),
            "indices": indices,
            "min": smallest,
            "argmin": tree.argmin() if np.isfinite(smallest) else -1,
        }

    # ------------------------------------------------------------------ PER sampling
    def _filled(
        self, capacity: int, alpha: float, epsilon: float, td_errors: Any, weight_norm: str
    ) -> Any:
        from refcla.replay.per import PrioritizedReplay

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
        """Statistical mode (``refcla golden stat``): ``n_batches`` mini-batches drawn by
        refcla's stratified sampler from ``numpy.random.default_rng(seed)``."""
        from refcla.golden.statistical import RefclaSampler

        return RefclaSampler().sample_indices(
            capacity, alpha, epsilon, td_errors, beta, weight_norm, batch_size, n_batches, seed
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
        from refcla.replay.beta import BetaSchedule

        sched = BetaSchedule(float(start), float(increment), float(end))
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
        from refcla.replay.per import PrioritizedReplay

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
        new = _NewPriorities(self.conventions, float(epsilon))
        written = []
        for op in ops:
            if op["op"] == "add":
                written.append(new.add(buf, lambda: buf.add(zero, zero, 0.0, zero, False)))
            elif op["op"] == "update":
                td = _f64(op["td_errors"])
                buf.update_priorities(_i64(op["indices"]), td)
                new.updated(td)
            else:
                raise ValueError(f"unknown op {op['op']!r}")
        return {
            "addresses": np.array(written, dtype=np.int64),
            "priorities": buf.priorities(),
            "max_priority": buf.max_priority if new.default else new.next_priority(buf),
            "write_pointer": buf.write_pointer,
        }

    # ------------------------------------------------------------------ streams
    def replay_stream(
        self,
        scheme: str,
        capacity: int,
        alpha: float,
        epsilon: float,
        weight_norm: str,
        beta_start: float,
        beta_increment: float,
        beta_end: float,
        learn_start: int,
        uniforms: Any,
        td_errors: Any,
        n_segments: int = 1,
        C: float = 1.0,  # noqa: N803
        phi: float = 1.0,
        frozen_fraction: float = 0.0,
        segment_td_abs: Any = None,
    ) -> dict:
        """Drive one replay object through add / (segment) / sample / update steps.

        Step t = 0..T-1 (T = ``learn_start + len(uniforms)``): add the transition with
        label t (obs = [t]); for ``per+cla``, after the write to address N - 1 run Alg. 2
        with the |δ| of the n most recent transitions from the next row of
        ``segment_td_abs``; from step ``learn_start`` on, mini-batch b = t -
        learn_start: β_b = min(end, start + increment·b), a stratified sample from
        ``uniforms[b]``, then ``update_priorities`` with ``td_errors[b]`` (for
        ``per+cla`` followed by Alg. 3).

        Returns ``write_addresses`` (T), and per mini-batch ``beta``, ``indices``,
        ``weights``, ``priorities`` (p of every address after the update, 0 while
        empty); for ``per+cla`` also ``segmented_at`` (the steps Alg. 2 ran),
        ``lower_bounds``, ``lengths`` and ``lists`` of each segmentation, ``swaps``
        (rows [b, addr_i, addr_cla] in order), ``s_ptr`` and ``contents`` (the label at
        each address) after each mini-batch.
        """
        from refcla.replay.beta import BetaSchedule
        from refcla.replay.cla import ClassifiedReplay
        from refcla.replay.per import PrioritizedReplay

        N = int(capacity)
        U = np.asarray(uniforms, dtype=np.float64)
        D = np.asarray(td_errors, dtype=np.float64)
        cla = scheme == "per+cla"
        if scheme == "per":
            buf: Any = PrioritizedReplay(
                N,
                1,
                1,
                alpha=float(alpha),
                epsilon=float(epsilon),
                weight_norm=weight_norm,
                track_lifetimes=False,
            )
        elif cla:
            buf = ClassifiedReplay(
                N,
                1,
                1,
                alpha=float(alpha),
                epsilon=float(epsilon),
                n_segments=int(n_segments),
                tanh_c=float(C),
                phi=float(phi),
                frozen_fraction=float(frozen_fraction),
                weight_norm=weight_norm,
                track_lifetimes=False,
                frozen_rounding=self.conventions["frozen_rounding"],
            )
            seg_rows = np.asarray(segment_td_abs, dtype=np.float64)
        else:
            raise ValueError(f"scheme must be 'per' or 'per+cla', got {scheme!r}")
        schedule = BetaSchedule(float(beta_start), float(beta_increment), float(beta_end))
        new = _NewPriorities(self.conventions, float(epsilon))
        zero = np.zeros(1)
        K = U.shape[1]
        out: dict[str, list] = {k: [] for k in ("write_addresses", "beta", "indices", "weights")}
        out.update({k: [] for k in ("priorities", "s_ptr", "contents", "swaps")})
        segs: dict[str, list] = {
            k: [] for k in ("segmented_at", "lower_bounds", "lengths", "lists")
        }
        for t in range(int(learn_start) + U.shape[0]):
            label = np.array([float(t)])
            addr = new.add(buf, lambda label=label: buf.add(label, zero, 0.0, zero, False))
            out["write_addresses"].append(addr)
            if cla and buf.segmentation_due:
                row = seg_rows[len(segs["segmented_at"])]
                buf.segment(lambda *_batch, row=row: row)
                segs["segmented_at"].append(t)
                segs["lower_bounds"].append(np.array(buf.lower_bounds))
                segs["lengths"].append(np.array(buf.lengths))
                segs["lists"].append(np.array(buf.flat_lists))
            b = t - int(learn_start)
            if b < 0:
                continue
            beta = self._stream_beta(schedule, b, K)
            batch = buf.sample_from_uniforms(np.ascontiguousarray(U[b]), beta)
            td = self._stream_td(np.ascontiguousarray(D[b]))
            self._stream_update(buf, batch.indices, td)
            new.updated(td)
            p = np.zeros(N)
            p[: buf.size] = buf.priorities()
            out["beta"].append(beta)
            out["indices"].append(np.asarray(batch.indices, dtype=np.int64))
            out["weights"].append(np.asarray(batch.weights, dtype=np.float64))
            out["priorities"].append(p)
            if cla:
                last = buf.last_batch() if buf.segmented else {"swap_a": [], "swap_b": []}
                for a, c in zip(last["swap_a"], last["swap_b"], strict=True):
                    out["swaps"].append([b, int(a), int(c)])
                out["s_ptr"].append(np.array(buf.s_ptr))
                labels = np.full(N, -1, dtype=np.int64)
                labels[: buf.size] = buf.get(np.arange(buf.size)).obs[:, 0].astype(np.int64)
                out["contents"].append(labels)
        result = {
            "write_addresses": np.array(out["write_addresses"], dtype=np.int64),
            "beta": np.array(out["beta"], dtype=np.float64),
            "indices": np.array(out["indices"], dtype=np.int64).reshape(-1, K),
            "weights": np.array(out["weights"], dtype=np.float64).reshape(-1, K),
            "priorities": np.array(out["priorities"], dtype=np.float64).reshape(-1, N),
        }
        if cla:
            S = int(n_segments)
            result.update(
                {
                    "segmented_at": np.array(segs["segmented_at"], dtype=np.int64),
                    "lower_bounds": np.array(segs["lower_bounds"]).reshape(-1, S),
                    "lengths": np.array(segs["lengths"], dtype=np.int64).reshape(-1, S),
                    "lists": np.array(segs["lists"], dtype=np.int64).reshape(-1, N),
                    "swaps": np.array(out["swaps"], dtype=np.int64).reshape(-1, 3),
                    "s_ptr": np.array(out["s_ptr"], dtype=np.int64).reshape(-1, S),
                    "contents": np.array(out["contents"], dtype=np.int64).reshape(-1, N),
                }
            )
        return result

    def _stream_beta(self, schedule: Any, batch: int, batch_size: int) -> float:
        """β of mini-batch ``batch`` (a mutant advances it per sampled transition)."""
        return float(schedule.value(batch))

    def _stream_td(self, td_errors: np.ndarray) -> np.ndarray:
        """The TD errors handed to the buffer (a mutant squares them)."""
        return td_errors

    def _stream_update(self, buf: Any, indices: np.ndarray, td: np.ndarray) -> None:
        """Alg. 1 l. 16–17 on the buffer (a mutant loses the pointers between batches)."""
        buf.update_priorities(indices, td)

    # ------------------------------------------------------------------ CLA
    def segment_table(self, n: int, n_segments: int, C: float) -> dict:  # noqa: N803
        """Eq. (9) over ranks ``i = 0..n-1``: ``F(i) = tanh(C tan(0.5π i / n))``.

        Returns ``F`` (float64, n), ``rank_segment`` (``min(S-1, floor(S·F(i)))``) and
        ``sizes`` (ranks per segment, length S).
        """
        from refcla.replay.cla_kernels import segment_ranks, segment_sizes, tanh_cdf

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
        from refcla.replay.cla_kernels import segment_ranks, segmentation
        from refcla.replay.config import n_fresh

        values = _f64(td_abs)
        N = values.size
        S = int(n_segments)
        n = n_fresh(N, float(phi))
        ranks = segment_ranks(n, S, float(C))
        seg_of, lower_bounds, lengths, _starts, lists = segmentation(
            values, n, int(kappa), ranks, S
        )
        return {
            "n_fresh": n,
            "lower_bounds": lower_bounds,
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
        from refcla.replay import cla_kernels as k

        N = int(capacity)
        lower_bounds = _f64(lower_bounds)
        lengths = _i64(lengths)
        lists = _i64(lists)
        starts = np.zeros_like(lengths)
        starts[1:] = np.cumsum(lengths)[:-1]
        ptr = _i64(s_ptr).copy()
        cont = _i64(contents).copy()
        frozen = self._frozen_length(N, float(frozen_fraction))
        occupant = np.full(N, -1, dtype=np.int64)
        records = []
        for step in steps:
            for addr, label in np.asarray(step["writes"], dtype=np.int64).reshape(-1, 2):
                cont[addr] = label
            before = cont.copy()
            addrs = _i64(step["addresses"])
            td = _f64(step["td_abs"])
            K = addrs.size
            out = np.zeros((k.N_ROWS, max(1, K)), dtype=np.int64)
            segmentation = (lower_bounds, starts, lengths, lists)
            n = _swap_batch(addrs, td, segmentation, ptr, self._kappa(step), frozen, out, occupant)
            swaps = np.stack([out[k.ROW_SWAP_A, :n], out[k.ROW_SWAP_B, :n]], axis=1)
            for a, b in swaps:
                cont[a], cont[b] = cont[b], cont[a]
            records.append(
                {
                    "contents_before": before,
                    "classes": out[k.ROW_SEGMENT, :K].copy(),
                    "skips": out[k.ROW_SKIPS, :K].copy(),
                    "acted_at": out[k.ROW_ACTED_AT, :K].copy(),
                    "outcomes": [k.OUTCOME_NAMES[int(c)] for c in out[k.ROW_OUTCOME, :K]],
                    "swaps": swaps.reshape(n, 2),
                    "s_ptr": ptr.copy(),
                    "contents_after": cont.copy(),
                }
            )
        return {"frozen_length": frozen, "steps": records}

    def _kappa(self, step: dict) -> int:
        """κ the kernel is given (the broken adapter shifts it)."""
        return int(step["kappa"])

    def _frozen_length(self, capacity: int, frozen_fraction: float) -> int:
        """F under the ``frozen_rounding`` convention (C2: half up)."""
        from refcla.replay.config import n_frozen

        return n_frozen(capacity, frozen_fraction, self.conventions["frozen_rounding"])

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
        from refcla.replay.lifetime import LifetimeTracker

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

    # ------------------------------------------------------------------ memory
    def memory(self, task: str, scheme: str, capacity: int, n_segments: int, phi: float) -> dict:
        """Eq. (10) and Table I in double-precision words (8 bytes; 1 KB = 1000 B).

        ``task`` fixes the record size W = 2 obs_dim + act_dim + 1 words (10 for
        ``inverted_pendulum``, 24 for ``inverted_double_pendulum``). For ``per+cla``,
        N_Extra = S·ceil(log2 N)/64 (pointers) + N (lists) + S (boundaries); the other
        schemes count records only.

        Returns ``record_words``, ``pointer_words``, ``list_words``, ``boundary_words``,
        ``extra_words``, ``total_words``, ``total_bytes``, ``total_kb``,
        ``equal_memory_capacity`` (the PER M of equal memory, nearest record, halves up),
        ``memory_transitions`` (N + N_Extra / W), ``inferences`` ((1 + φ)N for per+cla)
        and ``sorted_elements`` (φN for per+cla).
        """
        from refcla.replay.memory import memory_report

        rep = memory_report(
            task=task,
            scheme=scheme,
            capacity=int(capacity),
            n_segments=int(n_segments),
            phi=float(phi),
            boundaries=self.conventions["eq10"] == "with_boundaries",
        )["paper"]
        extra = rep["extra_words"]
        table = rep["table_I"]
        return {
            "record_words": int(rep["record_words"]),
            "pointer_words": float(extra["pointers"]),
            "list_words": float(extra["lists"]),
            "boundary_words": float(extra["boundaries"]),
            "extra_words": float(extra["total"]),
            "total_words": float(rep["total_words"]),
            "total_bytes": float(rep["total_bytes"]),
            "total_kb": float(rep["total_kb"]),
            "equal_memory_capacity": int(rep["per_equal_memory_capacity"]),
            "memory_transitions": float(table["memory_transitions"]),
            "inferences": int(table["inferences"]),
            "sorted_elements": int(table["sorted_elements"]),
        }

    # ------------------------------------------------------------------ networks
    def mlp(
        self,
        weights: list,
        biases: list,
        activations: list,
        side_dim: int,
        side_layer: int,
        x: Any,
        side: Any,
        grad_out: Any,
    ) -> dict:
        """Forward and backward pass of an MLP with given weights.

        Layer l computes ``z = [h, s] W_l + b_l`` (``s`` the side input, only at
        ``side_layer``; its rows are the last ``side_dim`` rows of ``W_l``), then
        ``h = act(z)`` with ``relu`` (derivative 0 at 0), ``tanh`` or ``identity``.
        ``W_l`` has shape ``(fan_in, width)``. ``grad_out`` is ∂loss/∂output.

        Returns ``y`` (the output), ``grad_x`` (∂loss/∂x), ``grad_side`` (∂loss/∂s, e.g.
        ∂Q/∂a of a critic; shape (n, 0) without side input), ``grad_weights`` and
        ``grad_biases`` (lists, one per layer).
        """
        from refcla.agent.nn import MLP

        pairs = [
            (np.asarray(w, dtype=np.float64), _f64(b)) for w, b in zip(weights, biases, strict=True)
        ]
        net = MLP.from_weights(
            pairs,
            list(activations),
            side_dim=int(side_dim),
            side_layer=int(side_layer),
            dtype=np.float64,
        )
        xx = np.ascontiguousarray(x, dtype=np.float64)
        ss = np.ascontiguousarray(side, dtype=np.float64) if int(side_dim) else None
        tape = net.tape(xx.shape[0])
        y = np.array(net.forward(xx, ss, tape))
        g = net.backward(
            tape,
            np.ascontiguousarray(grad_out, dtype=np.float64),
            params=True,
            wrt_input=True,
            wrt_side=bool(int(side_dim)),
        )
        grad = np.array(g[0])
        gw, gb = [], []
        for name, offset, shape in net.layout():
            block = grad[offset : offset + int(np.prod(shape))].reshape(shape)
            (gw if name.startswith("W") else gb).append(block.copy())
        n = xx.shape[0]
        return {
            "y": y,
            "grad_x": np.array(g[1]),
            "grad_side": np.array(g[2]) if int(side_dim) else np.zeros((n, 0)),
            "grad_weights": gw,
            "grad_biases": gb,
        }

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
        """Consecutive optimiser steps t = 1, 2, … from zero moments.

        ``kind`` ``"adamax"`` (Kingma & Ba Alg. 2, ε added to u) or ``"adam"`` (Alg. 1);
        the gradient of step t is ``grads[t-1] + weight_decay * decay_mask * θ``.

        Returns ``params`` (after each step, one row per step) and the final moments
        ``m`` and ``second`` (u for Adamax, v for Adam).
        """
        from refcla.agent.nn import Adam, Adamax

        cls = {"adamax": Adamax, "adam": Adam}[kind]
        theta = _f64(params).copy()
        opt = cls(
            theta.size,
            float(lr),
            beta1=float(beta1),
            beta2=float(beta2),
            eps=float(eps),
            weight_decay=float(weight_decay),
            decay_mask=_f64(decay_mask),
        )
        if kind == "adamax":
            opt.eps_placement = self.conventions["adamax_eps"]
        rows = []
        for g in np.asarray(grads, dtype=np.float64):
            opt.step(theta, np.ascontiguousarray(g))
            rows.append(theta.copy())
        state = opt.state_dict()
        second = state["u"] if kind == "adamax" else state["v"]
        return {"params": np.array(rows), "m": state["m"], "second": second}

    def ou_noise(self, theta: float, sigma: float, dt: float, mu: Any, normals: Any) -> dict:
        """Ornstein–Uhlenbeck steps from x_0 = μ: ``x += θ(μ - x)dt + σ√dt · z``.

        ``normals`` has one row of standard normals per step. Returns ``x`` (one row
        per step).
        """
        from refcla.agent.config import NoiseConfig
        from refcla.agent.noise import OrnsteinUhlenbeck

        z = np.asarray(normals, dtype=np.float64)
        noise = NoiseConfig(ou_theta=float(theta), ou_sigma=float(sigma), ou_dt=float(dt))
        proc = OrnsteinUhlenbeck(z.shape[1], noise, mu=_f64(mu))
        return {"x": np.array([proc.step(row) for row in z])}

    # ------------------------------------------------------------------ DDPG
    def ddpg_update(self, config: dict, params: dict, batch: dict, is_weights: Any) -> dict:
        """One DDPG update (Alg. 1 l. 19–23) from given parameters, batch and IS weights.

        ``config``: ``obs_dim``, ``act_dim``, ``action_bound``, ``hidden``, ``actor_lr``,
        ``critic_lr``, ``gamma``, ``tau``, ``critic_weight_decay``, ``action_layer``,
        ``optimizer``. ``params``: flat vectors ``actor``, ``critic``, ``actor_target``,
        ``critic_target`` (each network's layers in order, W_l in C order then b_l; the
        critic's action rows are the last rows of the W of ``action_layer``). ``batch``:
        ``obs``, ``act``, ``rew``, ``next_obs``, ``done`` (1 = termination). The actor is
        ``bound · tanh`` over ReLU layers; the critic ReLU with a linear output.

        Steps: δ = r + γ(1-d)Q'(s', μ'(s')) - Q(s, a); a critic step on
        (1/K)Σ w δ²; an actor step on -(1/K)ΣQ(s, μ(s)) with the updated critic; soft
        target updates θ' ← τθ + (1-τ)θ'. Returns ``td_errors`` (signed, before the
        update) and the four new flat vectors.
        """
        from refcla.agent.config import AgentConfig
        from refcla.agent.ddpg import DDPG

        c = dict(config)
        agent_config = AgentConfig(
            hidden=tuple(int(h) for h in _i64(c["hidden"])),
            action_layer=int(c["action_layer"]),
            actor_lr=float(c["actor_lr"]),
            critic_lr=float(c["critic_lr"]),
            gamma=float(c["gamma"]),
            tau=float(c["tau"]),
            critic_weight_decay=float(c["critic_weight_decay"]),
            optimizer=str(c["optimizer"]),
        )
        agent = DDPG.from_parameters(
            int(c["obs_dim"]),
            int(c["act_dim"]),
            float(c["action_bound"]),
            actor=_f64(params["actor"]),
            critic=_f64(params["critic"]),
            actor_target=_f64(params["actor_target"]),
            critic_target=_f64(params["critic_target"]),
            config=agent_config,
        )
        if agent_config.optimizer == "adamax":
            for opt in (agent.actor_optimizer, agent.critic_optimizer):
                opt.eps_placement = self.conventions["adamax_eps"]

        class _B:
            obs = np.asarray(batch["obs"], dtype=np.float64)
            act = np.asarray(batch["act"], dtype=np.float64)
            rew = _f64(batch["rew"])
            next_obs = np.asarray(batch["next_obs"], dtype=np.float64)
            done = np.asarray(batch["done"], dtype=np.bool_).reshape(-1)

        td = agent.update(_B, _f64(is_weights))
        out = {"td_errors": np.asarray(td, dtype=np.float64)}
        out.update(agent.get_parameters())
        return out

    # ------------------------------------------------------------------ environments
    def env_rollout(self, task: str, qpos_draws: Any, qvel_draws: Any, actions: Any) -> dict:
        """Reset from raw draws, then step with the given actions until the episode ends.

        The initial state is ``qpos = qpos0 + (-c + 2c·u)`` (u the ``qpos_draws``, c the
        task's reset noise) and ``qvel`` the same uniform map of ``qvel_draws``
        (inverted_pendulum) or ``0.1 · z`` of standard normals (inverted_double_pendulum),
        as in Gym's ``reset_model``. Stops early at a termination.

        Returns ``initial_observation``, one row per step of ``observations``, and
        ``rewards``, ``discounts`` (0 at a termination, else 1) and ``n_steps``.
        """
        from refcla import envs

        paid = self.conventions["terminal_reward"] == "1"
        env = envs.load(task, seed=0, flat_observation=True, terminal_reward=paid)
        ts = env.reset_from_draws(_f64(qpos_draws), _f64(qvel_draws))
        first = np.array(envs.flat_obs(ts))
        obs, rew, disc = [], [], []
        for a in np.asarray(actions, dtype=np.float64):
            ts = env.step(a)
            obs.append(np.array(envs.flat_obs(ts)))
            rew.append(float(ts.reward))
            disc.append(float(ts.discount))
            if ts.last():
                break
        return {
            "initial_observation": first,
            "observations": np.array(obs).reshape(len(obs), first.size),
            "rewards": np.array(rew),
            "discounts": np.array(disc),
            "n_steps": len(obs),
        }

    # ------------------------------------------------------------------ end to end
    def end_to_end(self, config: dict, histogram_edges: Any) -> dict:
        """A whole training run through ``refcla.run.train`` (refcla's own regression only).

        ``config`` holds ``refcla.run.train.TrainConfig`` fields. Returns the
        ``episode_returns`` and ``episode_lengths`` of the training episodes, ``updates``,
        the ``lifetime_histogram`` (counts of overwritten experiences' lifetimes per
        ``[edges[k], edges[k+1])``, the last bin open) and ``weights_sha256``, the sha256 of
        the final actor, critic, actor target and critic target parameters (float64,
        little-endian, in that order).
        """
        import hashlib

        from refcla.run.train import TrainConfig, Trainer

        fields = {k: (tuple(int(h) for h in v) if k == "hidden" else v) for k, v in config.items()}
        fields = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in fields.items()}
        trainer = Trainer(TrainConfig.from_dict(fields))
        trainer.run(None)
        episodes = trainer.log.episodes
        lifetimes = trainer.replay.lifetime.lifetimes()
        edges = _i64(histogram_edges)
        idx = np.searchsorted(edges, lifetimes, side="right") - 1
        hist = np.bincount(idx[idx >= 0], minlength=edges.size)[: edges.size]
        params = trainer.agent.get_parameters()
        digest = hashlib.sha256()
        for name in ("actor", "critic", "actor_target", "critic_target"):
            digest.update(np.ascontiguousarray(params[name], dtype="<f8").tobytes())
        return {
            "episode_returns": np.array([e[2] for e in episodes], dtype=np.float64),
            "episode_lengths": np.array([e[3] for e in episodes], dtype=np.int64),
            "updates": int(trainer.n_updates),
            "lifetime_histogram": hist.astype(np.int64),
            "weights_sha256": digest.hexdigest(),
        }
