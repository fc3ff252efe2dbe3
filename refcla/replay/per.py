r"""Prioritized experience replay: storage, write pointer κ, stratified sampling, IS weights.

Priorities (Eq. (6)) and sampling probabilities (Eq. (7))
---------------------------------------------------------
Experience :math:`j` carries the priority :math:`p_j = |\delta_j| + \epsilon`, where
:math:`\delta_j` is its TD error (the signed error :math:`y - Q`, not the squared loss
term of Eq. (3)) and :math:`\epsilon > 0` keeps it away from zero. The sum tree's leaves
hold the masses :math:`m_j = p_j^\alpha`, so that

.. math::  P(j) = \frac{p_j^\alpha}{\sum_l p_l^\alpha} = \frac{m_j}{\sum_l m_l}.

A new transition is stored with the largest priority ever assigned,
:math:`p_t = \max_{i<t} p_i`, starting from :math:`p_1 = 1` (Alg. 1 l. 3, Alg. 1 l. 11).
The maximum runs over every priority ever set, by writes and by updates, and never
decreases.

Write pointer κ
---------------
``write_pointer`` is the address the **next** ``add`` writes (Alg. 1 l. 4 initialises
κ = 0). The paper's κ in Alg. 1 l. 12 (GenerateSegmentation fires at κ == N − 1) is the
address just written, i.e. ``write_pointer - 1`` modulo N. With ``replacement="fifo"``
the slots are overwritten circularly. With ``replacement="smallest"`` (the paper's
"replace the smallest TD error" baseline) the buffer fills sequentially, and once full
each new transition overwrites the slot of smallest mass (lowest address on ties).

Stratified sampling (Alg. 1 l. 14)
----------------------------------
A mini-batch of K transitions splits the total mass into K strata of equal mass, as in
the paper's discussion of Fig. 1, and draws one transition per stratum: with
:math:`u_k \in [0, 1)` given,

.. math::  q_k = (k + u_k) \cdot \textstyle\sum_l m_l \,/\, K, \qquad k = 0, \dots, K-1,

evaluated left to right in float64, and transition :math:`j_k` is the leaf whose
prefix-sum interval contains :math:`q_k` (see ``refcla.replay.sumtree``).

Importance-sampling weights (Eq. (8), Alg. 1 l. 15)
---------------------------------------------------
.. math::  w_j = \left(\frac{1}{N}\cdot\frac{1}{P(j)}\right)^{\beta},

with N the number of filled slots, normalised by :math:`1/\max w`. The maximum weight
belongs to the smallest probability, so the normalised weight is

.. math::  \frac{w_j}{\max w} = \left(\frac{P(j)}{P_{\min}}\right)^{-\beta}
           = \left(\frac{m_j}{m_{\min}}\right)^{-\beta},

where N and the total cancel. ``weight_norm="batch"`` (default) takes :math:`m_{\min}`
over the mini-batch, ``weight_norm="global"`` over the whole filled buffer through the
min tree. Both minima are taken on the leaf masses :math:`p^\alpha`, the same quantity
the probabilities come from. The ratio form never divides by an underflowed P(j).

β schedule
----------
``BetaSchedule`` (``refcla.replay.beta``) anneals β from 0.4 by 6.666e-6 per mini-batch,
capped at 1.0 (Sec. III-A: "for every mini-batch sample"):

.. math::  \beta_n = \min(1,\ \beta_0 + n\,\Delta\beta), \qquad \beta_0 = 0.4,\
           \Delta\beta = 6.666\times10^{-6},

with :math:`n` the mini-batches drawn so far, computed from :math:`n` (never accumulated),
so :math:`\beta = 1` from :math:`n = 90{,}010` on (``BetaSchedule.value``, ``step``).
The weights enter the critic loss of Eq. (4) as :math:`L = \frac1K\sum_i w_i\delta_i^2`
(``refcla.agent.ddpg``).

Replace-the-smallest baseline
-----------------------------
With ``replacement="smallest"`` a full buffer writes the new transition at

.. math::  a_t = \arg\min_j m_j \quad (\text{lowest address on ties}),

found with the min tree (``SumTree.argmin``).

Two ways to sample
------------------
``sample(K, rng, β)`` (and ``sample_from_uniforms``) returns a fresh ``Batch``: it never
aliases another one. The fast path, which ``Trainer`` uses, writes into a caller-owned
``SampleBuffer`` instead (``refcla.replay.fast``):

.. code-block:: python

    out = buf.sample_buffer(K)            # once
    batch = buf.sample_into(out, rng, β)  # per step: out.batch, overwritten next call

It takes the same draws (``rng.random(out=out.uniforms)``, equal to ``rng.random(K)``,
leaving the generator in the same state) and runs the same kernel on them, so its batch
is bit-identical to ``sample``'s; it only skips the eight fresh arrays.
``sample_into_from_uniforms(out, β)`` reads the uniforms the caller wrote into
``out.uniforms``.

The kernels are in ``refcla.replay.per_kernels``; this module validates at the edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refcla.checks import (
    check_bool,
    check_choice,
    check_dtype,
    check_int,
    check_real,
    check_rng,
    is_int,
)
from refcla.replay.beta import BETA_STATE_FORMAT, BetaSchedule  # noqa: F401 (0.1 names)
from refcla.replay.config import ReplayConfig
from refcla.replay.fast import SampleBuffer
from refcla.replay.lifetime import LifetimeTracker
from refcla.replay.per_checkpoint import STATE_FORMAT, PerCheckpoint  # noqa: F401 (0.1 name)
from refcla.replay.per_kernels import (
    BAD_INDEX,
    BAD_TD,
    OK,
    WRITE_FIELDS,
    replay_sample,
    replay_swap_rows,
    replay_update,
    replay_write,
)
from refcla.replay.sumtree import SumTree

__all__ = [
    "Batch",
    "BetaSchedule",
    "PrioritizedReplay",
    "REPLACEMENTS",
    "SampleBuffer",
    "replay_sample",
    "replay_swap_rows",
    "replay_update",
    "replay_write",
]

_INT64 = np.dtype(np.int64)
_FLOAT64 = np.dtype(np.float64)
_GENERATOR = np.random.Generator
_DEFAULTS = ReplayConfig()

#: Replacement policies: circular FIFO, or overwrite the smallest p**α once full.
REPLACEMENTS = ("fifo", "smallest")


@dataclass(slots=True)
class Batch:
    """A mini-batch of transitions.

    ``indices`` (K,) int64 addresses; ``weights`` (K,) normalised IS weights (Eq. (8));
    ``obs`` (K, obs_dim); ``act`` (K, act_dim); ``rew`` (K,); ``next_obs`` (K, obs_dim);
    ``done`` (K,) bool; ``probabilities`` (K,) float64 P(j) of Eq. (7).
    """

    indices: np.ndarray
    weights: np.ndarray
    obs: np.ndarray
    act: np.ndarray
    rew: np.ndarray
    next_obs: np.ndarray
    done: np.ndarray
    probabilities: np.ndarray


class PrioritizedReplay(PerCheckpoint):
    """Prioritized replay buffer with a sum tree (Eqs. (6)–(8), Alg. 1 l. 3, 11, 14–16).

    Parameters
    ----------
    capacity:
        Number of slots N, ``>= 1`` (any integer, not only powers of two).
    obs_dim, act_dim:
        Observation and action sizes, ``>= 1``.
    alpha, epsilon, weight_norm:
        ``ReplayConfig``'s options (and defaults): the prioritisation exponent α
        ``>= 0`` (0 gives uniform sampling), ε ``> 0`` in p = |δ| + ε, and the maximum
        weight that normalises Eq. (8), ``"batch"`` or ``"global"``.
    dtype:
        ``np.float64`` (default) or ``np.float32``, for obs, act, rew, next_obs and the
        returned weights. Priorities and trees are always float64.
    replacement:
        ``"fifo"`` (default, circular) or ``"smallest"`` (overwrite the smallest p**α once full).
    track_lifetimes:
        Keep a ``LifetimeTracker`` (``lifetime``) of births, lifetimes and swaps.
    max_priority, p1:
        The open conventions of a new transition's priority (decisions R4, CV1):
        ``"historical"`` (default: the largest p ever assigned) or ``"current"`` (the
        largest p stored now, read before the write; O(size) per ``add``), starting at
        ``"1"`` (default) or ``"1+eps"``.

    ``from_config`` builds one from a ``ReplayConfig``; ``config`` is the buffer's.
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        alpha: float = _DEFAULTS.alpha,
        epsilon: float = _DEFAULTS.epsilon,
        dtype: type | np.dtype = np.float64,
        weight_norm: str = _DEFAULTS.weight_norm,
        replacement: str = "fifo",
        track_lifetimes: bool = True,
        max_priority: str = _DEFAULTS.max_priority,
        p1: str = _DEFAULTS.p1,
    ) -> None:
        config = ReplayConfig(
            alpha=alpha, epsilon=epsilon, weight_norm=weight_norm, max_priority=max_priority, p1=p1
        )
        self._init_storage(capacity, obs_dim, act_dim, config, dtype, replacement, track_lifetimes)

    @classmethod
    def from_config(
        cls,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        config: ReplayConfig,
        dtype: type | np.dtype = np.float64,
        replacement: str = "fifo",
        track_lifetimes: bool = True,
    ) -> PrioritizedReplay:
        """The buffer of ``config``'s α, ε and weight normalisation."""
        self = cls.__new__(cls)
        self._init_storage(capacity, obs_dim, act_dim, config, dtype, replacement, track_lifetimes)
        return self

    def _init_storage(
        self,
        capacity: object,
        obs_dim: object,
        act_dim: object,
        config: ReplayConfig,
        dtype: object,
        replacement: object,
        track_lifetimes: object,
    ) -> None:
        """Check the arguments ``config`` does not hold and allocate D and the trees."""
        if not isinstance(config, ReplayConfig):
            raise TypeError(f"config must be a ReplayConfig, got {type(config).__name__}")
        n = check_int(capacity, "capacity", 1)
        self.obs_dim = check_int(obs_dim, "obs_dim", 1)
        self.act_dim = check_int(act_dim, "act_dim", 1)
        dt = np.dtype(check_dtype(dtype))
        self.replacement = check_choice(replacement, "replacement", REPLACEMENTS)
        track = check_bool(track_lifetimes, "track_lifetimes")
        self.config = config
        self._capacity = n
        self.alpha = float(config.alpha)
        self.epsilon = float(config.epsilon)
        self.dtype = dt
        self.weight_norm = config.weight_norm
        # Structure of arrays.
        self._obs = np.zeros((n, self.obs_dim), dtype=dt)
        self._act = np.zeros((n, self.act_dim), dtype=dt)
        self._rew = np.zeros(n, dtype=dt)
        self._next_obs = np.zeros((n, self.obs_dim), dtype=dt)
        self._done = np.zeros(n, dtype=np.bool_)
        self._p = np.zeros(n, dtype=np.float64)
        self._global = config.weight_norm == "global"
        self._smallest = self.replacement == "smallest"
        # Sum and min trees over the masses p**alpha (layout: refcla.replay.sumtree). The
        # min tree is kept only when something reads it (global IS weights, or the
        # "replace the smallest" policy).
        self.tree = SumTree(n, min_tree=self._global or self._smallest)
        # Historical maximum priority, p_1 = 1 (Alg. 1 l. 3; 1 + ε with p1="1+eps"). With
        # max_priority="current" it is set to the largest stored p before each write.
        self._p1 = 1.0 + config.epsilon if config.p1 == "1+eps" else 1.0
        self._current_max = config.max_priority == "current"
        self._max_p = np.full(1, self._p1, dtype=np.float64)
        # Largest admissible mass: N of them still sum to a finite total.
        self._m_max = float(np.finfo(np.float64).max) / n
        self._wp = 0  # Alg. 1 l. 4: kappa = 0
        self._size = 0
        self._steps = 0
        self.lifetime: LifetimeTracker | None = LifetimeTracker(n) if track else None
        self._bind_kernel_args()

    def _bind_kernel_args(self) -> None:
        """The kernels' fixed leading arguments (the same array objects as the buffer's)."""
        t = self.tree
        self._sample_args = (t.sums, t.mins, t.size)
        self._store = (self._obs, self._act, self._rew, self._next_obs, self._done)
        self._limit = float(np.finfo(self.dtype).max)
        self._obs_shape = (self.obs_dim,)
        self._act_shape = (self.act_dim,)
        self._spec = (self.obs_dim, self.act_dim, self.dtype.char)
        self._write_args = (
            *self._store,
            self._p,
            t.sums,
            t.mins,
            t.size,
            self._max_p,
            self.alpha,
            self._limit,
        )
        self._update_args = (
            t.sums,
            t.mins,
            t.size,
            self._p,
            self._max_p,
            self.alpha,
            self.epsilon,
            self._m_max,
        )

    # ------------------------------------------------------------------ properties
    @property
    def capacity(self) -> int:
        """Number of slots N."""
        return self._capacity

    @property
    def size(self) -> int:
        """Number of filled slots (the N of Eq. (8))."""
        return self._size

    @property
    def steps(self) -> int:
        """Total number of writes (``add`` calls) so far."""
        return self._steps

    @property
    def write_pointer(self) -> int:
        """κ: the address the next ``add`` writes (the paper's κ at Alg. 1 l. 12 is this − 1)."""
        if self._smallest and self._size == self._capacity:
            return self.tree.argmin_unchecked()
        return self._wp

    @property
    def max_priority(self) -> float:
        """The priority the next new transition gets: the largest p ever assigned (1 before
        any, decision R4), or with ``max_priority="current"`` the largest p stored now."""
        if self._current_max:
            return float(self._p[: self._size].max()) if self._size else self._p1
        return float(self._max_p[0])

    @property
    def nbytes(self) -> int:
        """Bytes allocated by the storage arrays, the priorities and the two trees."""
        arrays = (self._obs, self._act, self._rew, self._next_obs, self._done, self._p)
        return int(sum(a.nbytes for a in arrays) + self.tree.nbytes)

    # ------------------------------------------------------------------ writing
    def _check_add(
        self, obs: object, act: object, rew: object, next_obs: object, done: object
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]:
        """Full validation of ``add``'s arguments (the slow path); raises on error.

        Finiteness in the storage dtype is checked by the write kernel.
        """
        out = []
        for x, dim, name in ((obs, self.obs_dim, "obs"), (act, self.act_dim, "act")) + (
            (next_obs, self.obs_dim, "next_obs"),
        ):
            arr = np.asarray(x)
            if arr.dtype.kind not in "iuf":
                raise TypeError(f"{name} must hold real numbers, got dtype {arr.dtype}")
            if arr.shape != (dim,):
                raise ValueError(f"{name} must have shape ({dim},), got {arr.shape}")
            out.append(arr)
        r = np.asarray(rew)
        if r.dtype.kind not in "iuf":
            raise TypeError(f"rew must be a real number, got dtype {r.dtype}")
        if r.size != 1 or r.ndim > 1:
            raise ValueError(f"rew must be a scalar, got shape {r.shape}")
        try:
            r = float(r.reshape(()))
        except OverflowError as exc:
            raise ValueError(f"rew must be finite, got {rew!r}") from exc
        if isinstance(done, bool | np.bool_) or (is_int(done) and done in (0, 1)):
            d = bool(done)
        else:
            raise TypeError(f"done must be a bool (or 0/1), got {done!r}")
        return out[0], out[1], r, out[2], d

    def add(self, obs: object, act: object, rew: object, next_obs: object, done: object) -> int:
        """Store one transition at κ with the historical max priority; return its address.

        Alg. 1 l. 11: p_t = max_{i<t} p_i, with p_1 = 1. ``obs``/``next_obs`` have shape
        (obs_dim,), ``act`` (act_dim,), ``rew`` is a real scalar and ``done`` a bool (or
        0/1); every value must be finite in the storage dtype (``|x|`` at most its
        largest finite value). On any error nothing is stored.
        """
        o = obs if type(obs) is np.ndarray else np.asarray(obs)
        a = act if type(act) is np.ndarray else np.asarray(act)
        o2 = next_obs if type(next_obs) is np.ndarray else np.asarray(next_obs)
        r, d = rew, done
        # Fast path for arrays of the right shape, a float reward and a bool flag.
        if (
            o.shape != self._obs_shape
            or o2.shape != self._obs_shape
            or a.shape != self._act_shape
            or o.dtype.kind not in "iuf"
            or o2.dtype.kind not in "iuf"
            or a.dtype.kind not in "iuf"
            or type(r) is not float
            or type(d) is not bool
        ):
            o, a, r, o2, d = self._check_add(obs, act, rew, next_obs, done)
        addr = self.write_pointer
        if self._current_max:  # the largest p stored now, read before the write
            kept = self._max_p[0]
            self._max_p[0] = self._p[: self._size].max() if self._size else self._p1
        code = replay_write(*self._write_args, addr, o, a, r, o2, d)
        if code != OK:
            if self._current_max:
                self._max_p[0] = kept
            name = WRITE_FIELDS[code - 1]
            raise ValueError(
                f"{name} must be finite in {self.dtype} (|x| <= {self._limit:.6g}), got {name}="
                f"{(obs, act, rew, next_obs)[code - 1]!r}"
            )
        if self.lifetime is not None:
            self.lifetime.on_write(addr, self._steps)
        self._steps += 1
        if self._size < self._capacity:
            self._size += 1
        if self._smallest:
            self._wp = self._size % self._capacity
        else:
            self._wp = (addr + 1) % self._capacity
        return addr

    # ------------------------------------------------------------------ sampling
    def _check_sample(self, batch_size: object, rng: object, beta: object) -> tuple[int, float]:
        """Full validation of ``sample``'s arguments (the slow path); raises on error."""
        k = check_int(batch_size, "batch_size", 1)
        check_rng(rng)
        beta = check_real(beta, "beta", 0.0, 1.0)
        self._check_not_empty()
        return k, beta

    def _check_not_empty(self) -> None:
        if self._size == 0:
            raise ValueError("cannot sample from an empty buffer (size == 0); add first")

    def _draw(self, uniforms: np.ndarray, beta: float) -> Batch:
        # Fresh output arrays on every call: a Batch never aliases another one.
        K = uniforms.shape[0]
        dt = self.dtype
        empty = np.empty
        idx = empty(K, np.int64)
        w = empty(K, dt)
        prob = empty(K, np.float64)
        obs = empty((K, self.obs_dim), dt)
        act = empty((K, self.act_dim), dt)
        rew = empty(K, dt)
        nxt = empty((K, self.obs_dim), dt)
        done = empty(K, np.bool_)
        code = replay_sample(
            *self._sample_args,
            uniforms,
            beta,
            self._global,
            *self._store,
            idx,
            w,
            prob,
            obs,
            act,
            rew,
            nxt,
            done,
        )
        if code != OK:  # BAD_UNIFORM
            raise ValueError("uniforms must lie in [0, 1)")
        return Batch(idx, w, obs, act, rew, nxt, done, prob)

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float) -> Batch:
        """Draw a stratified mini-batch of ``batch_size`` transitions with IS weights.

        One uniform per stratum is drawn from ``rng`` (``rng.random(batch_size)``), then
        the call is ``sample_from_uniforms`` with those draws. The same transition can
        appear more than once. Invalid arguments raise before any draw is taken.
        """
        # Fast path for the common exact types; anything else takes the full check.
        if (
            type(batch_size) is not int
            or batch_size < 1
            or type(rng) is not _GENERATOR
            or type(beta) is not float
            or not 0.0 <= beta <= 1.0
            or self._size == 0
        ):
            batch_size, beta = self._check_sample(batch_size, rng, beta)
        return self._draw(rng.random(batch_size), beta)

    def sample_from_uniforms(self, uniforms: object, beta: float) -> Batch:
        """Stratified sample with the draws given: query k is (k + u_k) * total / K.

        ``uniforms`` is a 1-D array of K >= 1 values in [0, 1) (Alg. 1 l. 14–15).
        """
        u = np.asarray(uniforms)
        if u.dtype.kind not in "iuf":
            raise TypeError(f"uniforms must be real numbers in [0, 1), got dtype {u.dtype}")
        if u.ndim != 1 or u.shape[0] < 1:
            raise ValueError(f"uniforms must be a 1-D array of length >= 1, got shape {u.shape}")
        beta = check_real(beta, "beta", 0.0, 1.0)
        self._check_not_empty()
        return self._draw(np.ascontiguousarray(u, dtype=np.float64), beta)

    # ------------------------------------------------------------------ fast path
    def sample_buffer(self, batch_size: int) -> SampleBuffer:
        """A preallocated, reusable output for ``sample_into`` (``refcla.replay.fast``)."""
        out = SampleBuffer(batch_size, self.obs_dim, self.act_dim, self.dtype)
        out._spec = self._spec  # equal; the same object makes sample_into's check cheaper
        return out

    def _check_sample_into(self, out: object, beta: object) -> float:
        """Full validation of the fast path's ``out`` and ``beta`` (the slow path)."""
        if not isinstance(out, SampleBuffer):
            raise TypeError(f"out must be a SampleBuffer, got {type(out).__name__}")
        if out.spec != self._spec:
            o, a, char = out.spec
            raise ValueError(
                f"out was built for obs_dim={o}, act_dim={a}, dtype={np.dtype(char).name}; "
                f"this buffer has obs_dim={self.obs_dim}, act_dim={self.act_dim}, "
                f"dtype={self.dtype.name} (use sample_buffer)"
            )
        beta = check_real(beta, "beta", 0.0, 1.0)
        self._check_not_empty()
        return beta

    def sample_into(self, out: SampleBuffer, rng: np.random.Generator, beta: float) -> Batch:
        """``sample(out.batch_size, rng, beta)`` written into ``out``: the fast path.

        Draws ``rng.random(out=out.uniforms)`` (the same draws, and the same generator
        state afterwards, as ``rng.random(batch_size)``) and fills ``out.batch``, which it
        returns, with ``sample``'s kernel. The batch is bit-identical to ``sample``'s from
        the same generator state, and it is overwritten by the next call with ``out``.
        Invalid arguments raise before any draw is taken, and nothing changes.
        """
        if (
            type(out) is not SampleBuffer
            or (out.spec is not self._spec and out.spec != self._spec)
            or type(beta) is not float
            or not 0.0 <= beta <= 1.0
            or self._size == 0
        ):
            beta = self._check_sample_into(out, beta)
        if type(rng) is not _GENERATOR:
            check_rng(rng)
        u = out._uniforms
        rng.random(out=u)
        # Uniforms from Generator.random lie in [0, 1): the status is always OK.
        replay_sample(*self._sample_args, u, beta, self._global, *self._store, *out._arrays)
        return out._batch

    def sample_into_from_uniforms(self, out: SampleBuffer, beta: float) -> Batch:
        """``sample_from_uniforms(out.uniforms, beta)`` written into ``out``.

        The caller writes the K uniforms in [0, 1) into ``out.uniforms`` first; the rest
        is ``sample_into``. Uniforms outside [0, 1) raise and leave ``out`` unchanged.
        """
        beta = self._check_sample_into(out, beta)
        u = out._uniforms
        code = replay_sample(*self._sample_args, u, beta, self._global, *self._store, *out._arrays)
        if code != OK:  # BAD_UNIFORM
            raise ValueError("uniforms must lie in [0, 1)")
        return out._batch

    # ------------------------------------------------------------------ priorities
    def _coerce_update(self, indices: object, td_errors: object) -> tuple[np.ndarray, np.ndarray]:
        """Full type/shape validation of ``update_priorities``' arguments (the slow path)."""
        idx = np.asarray(indices)
        td = np.asarray(td_errors)
        if idx.dtype.kind not in "iu":
            raise TypeError(f"indices must be integers, got dtype {idx.dtype}")
        if td.dtype.kind not in "iuf":
            raise TypeError(f"td_errors must be real numbers, got dtype {td.dtype}")
        if idx.ndim != 1 or td.shape != idx.shape:
            raise ValueError(
                "indices and td_errors must be 1-D of equal length, got shapes "
                f"{idx.shape} and {td.shape}"
            )
        # uint64 beyond int64 wraps negative and is rejected by the kernel.
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        return idx, np.ascontiguousarray(td, dtype=np.float64)

    def _update_arrays(self, indices: object, td_errors: object) -> tuple[np.ndarray, np.ndarray]:
        """``update_priorities``' arguments as int64 / float64 arrays, coerced once."""
        # Fast path for 1-D int64 / float64 arrays of equal shape; else the full check.
        if (
            type(indices) is not np.ndarray
            or type(td_errors) is not np.ndarray
            or indices.dtype is not _INT64
            or td_errors.dtype is not _FLOAT64
            or indices.ndim != 1
            or td_errors.shape != indices.shape
        ):
            return self._coerce_update(indices, td_errors)
        return indices, td_errors

    def _set_priorities(self, idx: np.ndarray, td: np.ndarray) -> None:
        """Eq. (6) at valid-typed ``idx``/``td``; the kernel checks the values (raises)."""
        code = replay_update(*self._update_args, self._size, idx, td)
        if code != OK:
            self._update_failed(code)

    def _update_failed(self, code: int) -> None:
        """Raise the error of ``replay_update``'s status ``code`` (nothing was changed)."""
        if code == BAD_INDEX:
            raise ValueError(f"indices must lie in [0, size) = [0, {self._size})")
        if code == BAD_TD:
            raise ValueError("td_errors must be finite (no NaN or inf)")
        raise ValueError(  # BAD_MASS
            f"td_errors give a mass (|td| + epsilon)**alpha outside (0, {self._m_max:.3g}]"
        )

    def update_priorities(self, indices: object, td_errors: object) -> None:
        """Set p = |δ| + ε and leaves p**α at ``indices`` (Alg. 1 l. 16, Eq. (6)).

        ``td_errors`` are signed (or absolute) TD errors δ, finite. ``indices`` must be
        live addresses in [0, size); an index whose slot was overwritten since it was
        sampled is the caller's problem (sample and update within one training step).
        A repeated index behaves as sequential updates: the last occurrence sets the
        leaf, and every occurrence counts for the historical maximum. On any error
        nothing changes. ``ClassifiedReplay`` adds Alg. 3 after it.
        """
        idx, td = indices, td_errors
        # The fast path of _update_arrays and _set_priorities, written out: this is the
        # training step's update for every scheme but per+cla (no extra Python calls).
        if (
            type(idx) is not np.ndarray
            or type(td) is not np.ndarray
            or idx.dtype is not _INT64
            or td.dtype is not _FLOAT64
            or idx.ndim != 1
            or td.shape != idx.shape
        ):
            idx, td = self._coerce_update(indices, td_errors)
        code = replay_update(*self._update_args, self._size, idx, td)
        if code != OK:
            self._update_failed(code)

    def update_priorities_no_swap(self, indices: object, td_errors: object) -> None:
        """``update_priorities`` without anything a subclass adds after Eq. (6).

        For plain PER the two are the same; a ``ClassifiedReplay`` sets the priorities
        without classifying or swapping (the training loop after ``explore_until``).
        """
        idx, td = self._update_arrays(indices, td_errors)
        self._set_priorities(idx, td)

    def priorities(self) -> np.ndarray:
        """p (not p**α) of the filled slots, addresses 0 .. size − 1."""
        return self._p[: self._size].copy()

    def probabilities(self) -> np.ndarray:
        """P(j) of Eq. (7) over the filled slots, addresses 0 .. size − 1."""
        sums, T = self.tree.sums, self.tree.size
        return sums[T : T + self._size] / sums[1]

    # ------------------------------------------------------------------ access
    def _addresses(self, x: object, name: str) -> np.ndarray:
        arr = np.asarray(x)
        if arr.dtype.kind not in "iu":
            raise TypeError(f"{name} must be integer addresses, got dtype {arr.dtype}")
        if arr.ndim != 1:
            raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
        if arr.size and (arr.min() < 0 or arr.max() >= self._size):
            raise ValueError(f"{name} must lie in [0, size) = [0, {self._size})")
        return np.ascontiguousarray(arr, dtype=np.int64)

    def get(self, indices: object) -> Batch:
        """The stored transitions at ``indices`` (weights 1, probabilities P(j)), no sampling."""
        idx = self._addresses(indices, "indices")
        sums = self.tree.sums
        prob = sums[self.tree.size + idx] / sums[1] if idx.size else np.zeros(0)
        return Batch(
            idx,
            np.ones(idx.shape[0], dtype=self.dtype),
            self._obs[idx],
            self._act[idx],
            self._rew[idx],
            self._next_obs[idx],
            self._done[idx],
            prob,
        )

    def swap_experiences(self, a: object, b: object) -> None:
        """Exchange everything belonging to the experiences at the ordered pairs (a[k], b[k]).

        Pairs apply in order; a pair with a[k] == b[k] changes nothing. Moves obs, act,
        rew, next_obs, done, p, the tree leaves and the lifetime metadata (Alg. 3 Swap).
        ``a`` and ``b`` are 1-D integer addresses in [0, size) of equal length.
        """
        ia = self._addresses(a, "a")
        ib = self._addresses(b, "b")
        if ia.shape != ib.shape:
            raise ValueError(f"a and b must have the same length, got {ia.size} and {ib.size}")
        self._swap_rows(ia, ib)

    def _swap_rows(self, ia: np.ndarray, ib: np.ndarray) -> None:
        """``swap_experiences`` for valid int64 addresses (a kernel's output): no checks."""
        replay_swap_rows(*self._store, self._p, ia, ib)
        self.tree.swap_unchecked(ia, ib)
        if self.lifetime is not None:
            self.lifetime.on_swap(ia, ib)
