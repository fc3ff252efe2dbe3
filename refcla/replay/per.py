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
``BetaSchedule`` anneals β from 0.4 by 6.666e-6 per mini-batch, capped at 1.0 (Sec. III-A:
"for every mini-batch sample"):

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

found with the min tree (``tree_argmin``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from refcla.replay.lifetime import LifetimeTracker
from refcla.replay.sumtree import (
    tree_argmin,
    tree_descend,
    tree_fix_paths,
    tree_rebuild,
    tree_set_one,
    tree_size,
    tree_swap,
)

__all__ = [
    "Batch",
    "BetaSchedule",
    "PrioritizedReplay",
    "replay_sample",
    "replay_swap_rows",
    "replay_update",
    "replay_write",
]

# Error codes returned by the kernels (0 means success).
_OK = 0
_BAD_UNIFORM = 1
_BAD_INDEX = 2
_BAD_TD = 3
_BAD_MASS = 4
_INT64 = np.dtype(np.int64)
_FLOAT64 = np.dtype(np.float64)
_GENERATOR = np.random.Generator


@njit(cache=True)
def replay_sample(
    sums,
    mins,
    size,
    uniforms,
    beta,
    global_norm,
    obs,
    act,
    rew,
    next_obs,
    done,
    out_idx,
    out_w,
    out_prob,
    out_obs,
    out_act,
    out_rew,
    out_next_obs,
    out_done,
):
    """Stratified PER sample, IS weights and gather, fused (Alg. 1 l. 14–15, Eq. (8)).

    Returns 0, or 1 (and writes nothing) when a uniform lies outside [0, 1). Requires a
    positive total mass; ``global_norm`` requires the min tree ``mins``.
    """
    K = uniforms.shape[0]
    for k in range(K):
        u = uniforms[k]
        if not (u >= 0.0 and u < 1.0):
            return 1
    total = sums[1]
    # Alg. 1 l. 14: one query per equal-mass stratum, searched in the sum tree
    # (out_prob holds the queries, then the remainders, until Eq. (7) overwrites it).
    for k in range(K):
        out_prob[k] = (k + uniforms[k]) * total / K
    tree_descend(sums, size, out_prob, out_idx)
    # Eq. (7) for the sampled transitions, and the smallest mass for Eq. (8).
    if global_norm:
        m_min = mins[1]
    else:
        m_min = np.inf
        for k in range(K):
            m = sums[size + out_idx[k]]
            if m < m_min:
                m_min = m
    for k in range(K):
        m = sums[size + out_idx[k]]
        out_prob[k] = m / total
        # Eq. (8) normalised by max w: (P(j) / P_min)^(-beta) = (m_j / m_min)^(-beta).
        out_w[k] = (m / m_min) ** (-beta)
    # Gather s, a, r, s', done: one array at a time, so each loop streams one source.
    obs_dim = obs.shape[1]
    act_dim = act.shape[1]
    for k in range(K):
        j = out_idx[k]
        for d in range(obs_dim):
            out_obs[k, d] = obs[j, d]
    for k in range(K):
        j = out_idx[k]
        for d in range(obs_dim):
            out_next_obs[k, d] = next_obs[j, d]
    for k in range(K):
        j = out_idx[k]
        for d in range(act_dim):
            out_act[k, d] = act[j, d]
        out_rew[k] = rew[j]
        out_done[k] = done[j]
    return 0


@njit(cache=True)
def replay_update(sums, mins, size, p, max_p, alpha, eps, m_max, n_filled, indices, td_errors):
    """Set p = |δ| + ε and the leaves to p**α for a batch of addresses (Alg. 1 l. 16, Eq. (6)).

    Validates everything first and changes nothing on error. Returns 0, 2 (an index
    outside [0, n_filled)), 3 (a non-finite TD error) or 4 (a mass p**α outside
    (0, m_max]). The updates are applied in order, so a repeated index keeps its last
    value, and ``max_p[0]`` becomes the maximum of itself and every p assigned.
    """
    K = indices.shape[0]
    masses = np.empty(K, dtype=np.float64)
    nodes = np.empty(K, dtype=np.int64)
    for k in range(K):
        j = indices[k]
        if j < 0 or j >= n_filled:
            return 2
        d = td_errors[k]
        if not math.isfinite(d):  # NaN or +-inf
            return 3
        m = (abs(d) + eps) ** alpha  # Eq. (6), leaf mass p**alpha of Eq. (7)
        if not (m > 0.0 and m <= m_max):
            return 4
        masses[k] = m
    with_min = mins.shape[0] > 0
    top = max_p[0]
    for k in range(K):
        j = indices[k]
        pk = abs(td_errors[k]) + eps
        p[j] = pk
        if pk > top:
            top = pk
        node = size + j
        sums[node] = masses[k]
        if with_min:
            mins[node] = masses[k]
        nodes[k] = node
    tree_fix_paths(sums, mins, size, nodes)
    max_p[0] = top
    return 0


@njit(cache=True)
def replay_write(
    obs, act, rew, next_obs, done, p, sums, mins, size, max_p, alpha, limit, address, o, a, r, o2, d
):
    """Store one transition at ``address`` with the maximal priority (Alg. 1 l. 11).

    Checks first that every value is finite in the storage dtype (``|x| <= limit``, its
    largest finite value) and returns 1, 2, 3 or 4 (obs, act, rew, next_obs) without
    writing anything otherwise; returns 0 after the write. The new transition gets
    p = ``max_p[0]``, the historical maximum, and the leaf p**α.
    """
    for i in range(o.shape[0]):
        if not abs(o[i]) <= limit:  # also catches NaN
            return 1
    for i in range(a.shape[0]):
        if not abs(a[i]) <= limit:
            return 2
    if not abs(r) <= limit:
        return 3
    for i in range(o2.shape[0]):
        if not abs(o2[i]) <= limit:
            return 4
    for i in range(o.shape[0]):
        obs[address, i] = o[i]
        next_obs[address, i] = o2[i]
    for i in range(a.shape[0]):
        act[address, i] = a[i]
    rew[address] = r
    done[address] = d
    top = max_p[0]
    p[address] = top
    tree_set_one(sums, mins, size, address, top**alpha)
    return 0


@njit(cache=True)
def replay_swap_rows(obs, act, rew, next_obs, done, p, a, b):
    """Exchange the stored rows of the ordered address pairs ``(a[k], b[k])`` in order."""
    obs_dim = obs.shape[1]
    act_dim = act.shape[1]
    for k in range(a.shape[0]):
        i = a[k]
        j = b[k]
        if i == j:
            continue
        for d in range(obs_dim):
            t = obs[i, d]
            obs[i, d] = obs[j, d]
            obs[j, d] = t
            t = next_obs[i, d]
            next_obs[i, d] = next_obs[j, d]
            next_obs[j, d] = t
        for d in range(act_dim):
            t = act[i, d]
            act[i, d] = act[j, d]
            act[j, d] = t
        t = rew[i]
        rew[i] = rew[j]
        rew[j] = t
        f = done[i]
        done[i] = done[j]
        done[j] = f
        t2 = p[i]
        p[i] = p[j]
        p[j] = t2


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


def _is_int(x: object) -> bool:
    return isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_)


def _is_real(x: object) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


# ------------------------------------------------------------------ checkpoint states
#: Format tags of ``PrioritizedReplay.state_dict`` and ``BetaSchedule.state_dict``.
STATE_FORMAT = "refcla.replay.per/1"
BETA_STATE_FORMAT = "refcla.beta/1"


def _state_value(state: object, key: str, where: str) -> object:
    """``state[key]``, or a ``ValueError`` naming ``where`` and the missing key."""
    if not isinstance(state, dict):
        raise ValueError(f"{where} state must be a dict, got {type(state).__name__}")
    if key not in state:
        raise ValueError(f"{where} state is missing {key!r}")
    return state[key]


def _state_int(state: object, key: str, where: str, lo: int, hi: int | None = None) -> int:
    """An exact int in ``[lo, hi]`` (``hi`` None: unbounded) from a state dict."""
    v = _state_value(state, key, where)
    if isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "iu":
        v = v.item()
    if not _is_int(v) or v < lo or (hi is not None and v > hi):
        top = "" if hi is None else f", <= {hi}"
        raise ValueError(f"{where} state {key!r} must be an int >= {lo}{top}, got {v!r}")
    return int(v)


def _state_float(state: object, key: str, where: str) -> float:
    """A finite real number from a state dict."""
    v = _state_value(state, key, where)
    if not _is_real(v) or not math.isfinite(v):
        raise ValueError(f"{where} state {key!r} must be a finite real number, got {v!r}")
    return float(v)


def _state_array(
    state: object, key: str, where: str, dtype: object, shape: tuple[int | None, ...]
) -> np.ndarray:
    """A NumPy array of exactly ``dtype`` and ``shape`` (``None``: any length) from a state."""
    v = _state_value(state, key, where)
    dt = np.dtype(dtype)
    ok = (
        isinstance(v, np.ndarray)
        and v.dtype == dt
        and v.ndim == len(shape)
        and all(want is None or got == want for got, want in zip(v.shape, shape, strict=True))
    )
    if not ok:
        dims = ", ".join("n" if d is None else str(d) for d in shape)
        got = f"{v.dtype} {v.shape}" if isinstance(v, np.ndarray) else type(v).__name__
        raise ValueError(f"{where} state {key!r} must be a {dt} array of shape ({dims}), got {got}")
    return v


def _check_config(state: object, where: str, expected: dict) -> None:
    """The state's ``config`` must equal ``expected``; the error lists every difference."""
    cfg = _state_value(state, "config", where)
    if not isinstance(cfg, dict):
        raise ValueError(f"{where} state 'config' must be a dict")
    diff = [
        f"{k} (state {cfg.get(k, '<missing>')!r}, buffer {v!r})"
        for k, v in expected.items()
        if k not in cfg or type(cfg[k]) is not type(v) or cfg[k] != v
    ]
    diff += [f"{k} (unknown)" for k in sorted(set(cfg) - set(expected))]
    if diff:
        raise ValueError(f"{where} state configuration differs: " + "; ".join(diff))


class BetaSchedule:
    """β annealing: ``value(n) = min(end, start + increment * n)`` after ``n`` mini-batches.

    The paper increases β by 6.666e-6 "for every mini-batch sample" (Sec. III-A); the
    unit here is one mini-batch, i.e. one call of ``PrioritizedReplay.sample``, which is
    one training step. With the defaults ``value(n) == 1.0`` from n = 90,010 on.

    ``value(n)`` is pure. ``step()`` returns the β for the current mini-batch and then
    advances the count, so the first mini-batch uses ``start``.
    """

    def __init__(self, start: float = 0.4, increment: float = 6.666e-6, end: float = 1.0) -> None:
        for name, v in (("start", start), ("increment", increment), ("end", end)):
            if not _is_real(v):
                raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
        if not 0.0 <= start <= 1.0:
            raise ValueError(f"start must lie in [0, 1], got {start}")
        if not start <= end <= 1.0:
            raise ValueError(f"end must lie in [start, 1] = [{start}, 1], got {end}")
        if increment < 0.0:
            raise ValueError(f"increment must be >= 0, got {increment}")
        self.start = float(start)
        self.increment = float(increment)
        self.end = float(end)
        self.n_batches = 0

    def value(self, n_batches: int) -> float:
        """Return β after ``n_batches`` mini-batches (``n_batches >= 0``)."""
        if not _is_int(n_batches):
            raise TypeError(f"n_batches must be an int >= 0, got {type(n_batches).__name__}")
        if n_batches < 0:
            raise ValueError(f"n_batches must be >= 0, got {n_batches}")
        return min(self.end, self.start + self.increment * int(n_batches))

    def step(self) -> float:
        """Return β for this mini-batch, then count the mini-batch."""
        beta = self.value(self.n_batches)
        self.n_batches += 1
        return beta

    @property
    def current(self) -> float:
        """β that the next ``step()`` returns."""
        return self.value(self.n_batches)

    def state_dict(self) -> dict[str, object]:
        """``format``, ``start``, ``increment``, ``end`` and ``n_batches``: plain JSON values."""
        return {
            "format": BETA_STATE_FORMAT,
            "start": self.start,
            "increment": self.increment,
            "end": self.end,
            "n_batches": self.n_batches,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore a :meth:`state_dict` of a schedule with the same start, increment and end.

        Raises ``ValueError`` naming the entry; on error nothing changes.
        """
        if _state_value(state, "format", "beta") != BETA_STATE_FORMAT:
            raise ValueError(f"beta state: format must be {BETA_STATE_FORMAT!r}")
        for name in ("start", "increment", "end"):
            if _state_float(state, name, "beta") != getattr(self, name):
                raise ValueError(
                    f"beta state {name!r} is {state[name]!r}, this schedule has "
                    f"{getattr(self, name)!r}"
                )
        self.n_batches = _state_int(state, "n_batches", "beta", 0)


class PrioritizedReplay:
    """Prioritized replay buffer with a sum tree (Eqs. (6)–(8), Alg. 1 l. 3, 11, 14–16).

    Parameters
    ----------
    capacity:
        Number of slots N, ``>= 1`` (any integer, not only powers of two).
    obs_dim, act_dim:
        Observation and action sizes, ``>= 1``.
    alpha:
        Prioritisation exponent α ``>= 0`` (0 gives uniform sampling).
    epsilon:
        ε ``> 0`` in p = |δ| + ε.
    dtype:
        ``np.float64`` (default) or ``np.float32``, for obs, act, rew, next_obs and the
        returned weights. Priorities and trees are always float64.
    weight_norm:
        ``"batch"`` (default) or ``"global"``: the maximum weight used to normalise Eq. (8).
    replacement:
        ``"fifo"`` (default, circular) or ``"smallest"`` (overwrite the smallest p**α once full).
    track_lifetimes:
        Keep a ``LifetimeTracker`` (``lifetime``) of births, lifetimes and swaps.
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        alpha: float = 0.6,
        epsilon: float = 1e-6,
        dtype: type | np.dtype = np.float64,
        weight_norm: str = "batch",
        replacement: str = "fifo",
        track_lifetimes: bool = True,
    ) -> None:
        for name, v in (("capacity", capacity), ("obs_dim", obs_dim), ("act_dim", act_dim)):
            if not _is_int(v):
                raise TypeError(f"{name} must be an int >= 1, got {type(v).__name__}")
            if v < 1:
                raise ValueError(f"{name} must be >= 1, got {v}")
        for name, v in (("alpha", alpha), ("epsilon", epsilon)):
            if not _is_real(v):
                raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
        if not (math.isfinite(alpha) and alpha >= 0.0):
            raise ValueError(f"alpha must be finite and >= 0, got {alpha}")
        if not (math.isfinite(epsilon) and epsilon > 0.0):
            raise ValueError(f"epsilon must be finite and > 0, got {epsilon}")
        try:
            dt = np.dtype(dtype)
        except TypeError as exc:
            raise TypeError(f"dtype must be np.float64 or np.float32, got {dtype!r}") from exc
        if dt not in (np.dtype(np.float64), np.dtype(np.float32)):
            raise ValueError(f"dtype must be np.float64 or np.float32, got {dt}")
        if weight_norm not in ("batch", "global"):
            raise ValueError(f"weight_norm must be 'batch' or 'global', got {weight_norm!r}")
        if replacement not in ("fifo", "smallest"):
            raise ValueError(f"replacement must be 'fifo' or 'smallest', got {replacement!r}")
        if not isinstance(track_lifetimes, bool | np.bool_):
            raise TypeError(f"track_lifetimes must be a bool, got {type(track_lifetimes).__name__}")

        self._capacity = int(capacity)
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.alpha = float(alpha)
        self.epsilon = float(epsilon)
        self.dtype = dt
        self.weight_norm = weight_norm
        self.replacement = replacement
        n = self._capacity
        # Structure of arrays.
        self._obs = np.zeros((n, self.obs_dim), dtype=dt)
        self._act = np.zeros((n, self.act_dim), dtype=dt)
        self._rew = np.zeros(n, dtype=dt)
        self._next_obs = np.zeros((n, self.obs_dim), dtype=dt)
        self._done = np.zeros(n, dtype=np.bool_)
        self._p = np.zeros(n, dtype=np.float64)
        # Sum and min trees over the masses p**alpha (layout: refcla.replay.sumtree).
        self._tsize = tree_size(n)
        self._sums = np.zeros(2 * self._tsize, dtype=np.float64)
        # The min tree is kept only when something reads it (global IS weights, or the
        # "replace the smallest" policy); otherwise an empty array switches it off.
        self._global = weight_norm == "global"
        self._smallest = replacement == "smallest"
        if self._global or self._smallest:
            self._mins = np.full(2 * self._tsize, np.inf, dtype=np.float64)
        else:
            self._mins = np.empty(0, dtype=np.float64)
        # Historical maximum priority, p_1 = 1 (Alg. 1 l. 3).
        self._max_p = np.ones(1, dtype=np.float64)
        # Largest admissible mass: N of them still sum to a finite total.
        self._m_max = float(np.finfo(np.float64).max) / n
        self._wp = 0  # Alg. 1 l. 4: kappa = 0
        self._size = 0
        self._steps = 0
        self.lifetime: LifetimeTracker | None = LifetimeTracker(n) if track_lifetimes else None
        # Fixed leading arguments of the kernels (the same array objects as above).
        self._sample_args = (self._sums, self._mins, self._tsize)
        self._store = (self._obs, self._act, self._rew, self._next_obs, self._done)
        self._limit = float(np.finfo(dt).max)
        self._obs_shape = (self.obs_dim,)
        self._act_shape = (self.act_dim,)
        self._write_args = (
            self._obs,
            self._act,
            self._rew,
            self._next_obs,
            self._done,
            self._p,
            self._sums,
            self._mins,
            self._tsize,
            self._max_p,
            self.alpha,
            self._limit,
        )
        self._update_args = (
            self._sums,
            self._mins,
            self._tsize,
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
            return int(tree_argmin(self._mins, self._tsize))
        return self._wp

    @property
    def max_priority(self) -> float:
        """Largest priority p ever assigned (1 before any update), given to new transitions."""
        return float(self._max_p[0])

    @property
    def nbytes(self) -> int:
        """Bytes allocated by the storage arrays, the priorities and the two trees."""
        arrays = (self._obs, self._act, self._rew, self._next_obs, self._done, self._p)
        return int(sum(a.nbytes for a in arrays) + self._sums.nbytes + self._mins.nbytes)

    @property
    def segmentation_due(self) -> bool:
        """Always False: plain PER has no segmentation (``ClassifiedReplay`` overrides it)."""
        return False

    def segment(self, td_fn: object) -> None:
        """No-op for plain PER, so that the training loop treats every scheme alike."""
        return None

    # ------------------------------------------------------------------ checkpoints
    def _config(self) -> dict[str, object]:
        return {
            "capacity": self._capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "alpha": self.alpha,
            "epsilon": self.epsilon,
            "dtype": self.dtype.name,
            "weight_norm": self.weight_norm,
            "replacement": self.replacement,
            "track_lifetimes": self.lifetime is not None,
        }

    def state_dict(self) -> dict[str, object]:
        """Everything needed to continue bit for bit, as plain JSON values and NumPy arrays.

        ``format``, ``class``, ``config`` (the constructor's arguments), the counters
        ``write_pointer``, ``size`` and ``steps``, copies of the storage arrays (``obs``,
        ``act``, ``rew``, ``next_obs``, ``done``), the priorities ``p``, both trees
        (``sums``, ``mins``), ``max_p``, and ``lifetime`` (``LifetimeTracker.state_dict``
        or ``None``). No pickle is needed to store it (``numpy.savez`` and JSON).
        """
        return {
            "format": STATE_FORMAT,
            "class": "PrioritizedReplay",
            "config": self._config(),
            "write_pointer": self._wp,
            "size": self._size,
            "steps": self._steps,
            "obs": self._obs.copy(),
            "act": self._act.copy(),
            "rew": self._rew.copy(),
            "next_obs": self._next_obs.copy(),
            "done": self._done.copy(),
            "p": self._p.copy(),
            "sums": self._sums.copy(),
            "mins": self._mins.copy(),
            "max_p": self._max_p.copy(),
            "lifetime": None if self.lifetime is None else self.lifetime.state_dict(),
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore a :meth:`state_dict` of a buffer built with the same arguments.

        Everything is validated before anything changes (shapes, dtypes, the counters'
        invariants, finite priorities, trees that are the function of their leaves), so
        a foreign or crafted state can never drive a kernel out of bounds. Raises
        ``ValueError`` naming the first bad entry.
        """
        where = "replay"
        if _state_value(state, "format", where) != STATE_FORMAT:
            raise ValueError(f"replay state: format must be {STATE_FORMAT!r}")
        if _state_value(state, "class", where) != "PrioritizedReplay":
            raise ValueError(
                f"replay state: class must be 'PrioritizedReplay', not {state['class']!r}"
            )
        _check_config(state, where, self._config())
        N = self._capacity
        steps = _state_int(state, "steps", where, 0)
        size = _state_int(state, "size", where, 0, N)
        wp = _state_int(state, "write_pointer", where, 0, N - 1)
        if size != min(steps, N):
            raise ValueError(f"replay state: size {size} must equal min(steps, capacity)")
        expected_wp = size % N if self._smallest else steps % N
        if wp != expected_wp:
            raise ValueError(f"replay state: write_pointer {wp} must be {expected_wp}")
        dt = self.dtype
        arrays = {
            "obs": _state_array(state, "obs", where, dt, (N, self.obs_dim)),
            "act": _state_array(state, "act", where, dt, (N, self.act_dim)),
            "rew": _state_array(state, "rew", where, dt, (N,)),
            "next_obs": _state_array(state, "next_obs", where, dt, (N, self.obs_dim)),
            "done": _state_array(state, "done", where, np.bool_, (N,)),
            "p": _state_array(state, "p", where, np.float64, (N,)),
            "sums": _state_array(state, "sums", where, np.float64, self._sums.shape),
            "mins": _state_array(state, "mins", where, np.float64, self._mins.shape),
            "max_p": _state_array(state, "max_p", where, np.float64, (1,)),
        }
        p, sums, mins = arrays["p"], arrays["sums"], arrays["mins"]
        if not (np.all(np.isfinite(p[:size])) and np.all(p[:size] > 0.0)):
            raise ValueError("replay state: p must be finite and > 0 on the filled slots")
        leaves = sums[self._tsize :]
        if not (np.all(np.isfinite(leaves)) and np.all(leaves >= 0.0)):
            raise ValueError("replay state: sums leaves must be finite and >= 0")
        if np.any(leaves[size:] != 0.0) or (size and not np.all(leaves[:size] > 0.0)):
            raise ValueError("replay state: sums leaves must be > 0 exactly on the filled slots")
        check_s, check_m = sums.copy(), mins.copy()
        tree_rebuild(check_s, check_m, self._tsize)
        if not (np.array_equal(check_s, sums) and np.array_equal(check_m, mins)):
            raise ValueError("replay state: sums/mins are not the trees of their leaves")
        if mins.size:
            filled = np.arange(self._tsize) < size
            if not np.array_equal(mins[self._tsize :], np.where(filled, leaves, np.inf)):
                raise ValueError("replay state: mins leaves must equal the filled sums leaves")
        max_p = float(arrays["max_p"][0])
        if not (math.isfinite(max_p) and max_p >= 1.0 and (size == 0 or max_p >= p[:size].max())):
            raise ValueError("replay state: max_p must be finite, >= 1 and >= every p")
        for name in ("obs", "act", "rew", "next_obs"):
            if not np.all(np.isfinite(arrays[name])):
                raise ValueError(f"replay state: {name} must be finite")
        life = _state_value(state, "lifetime", where)
        if (life is None) != (self.lifetime is None):
            raise ValueError("replay state: lifetime must be present exactly when tracked")
        if self.lifetime is not None:
            self.lifetime.check_state(life, steps=steps)
        # Everything checked: write in place (the kernels hold these array objects).
        for name, arr in arrays.items():
            getattr(self, "_" + name)[...] = arr
        self._size, self._wp, self._steps = size, wp, steps
        if self.lifetime is not None:
            self.lifetime.load_state_dict(life, steps=steps)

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
        if isinstance(done, bool | np.bool_) or (_is_int(done) and done in (0, 1)):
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
        code = replay_write(*self._write_args, addr, o, a, r, o2, d)
        if code != _OK:
            name = ("obs", "act", "rew", "next_obs")[code - 1]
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
    def _check_beta(self, beta: object) -> float:
        if not _is_real(beta):
            raise TypeError(f"beta must be a real number in [0, 1], got {type(beta).__name__}")
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta must lie in [0, 1], got {beta}")
        return float(beta)

    def _check_sample(self, batch_size: object, rng: object, beta: object) -> tuple[int, float]:
        """Full validation of ``sample``'s arguments (the slow path); raises on error."""
        if not _is_int(batch_size):
            raise TypeError(f"batch_size must be an int >= 1, got {type(batch_size).__name__}")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        beta = self._check_beta(beta)
        if self._size == 0:
            raise ValueError("cannot sample from an empty buffer (size == 0); add first")
        return int(batch_size), beta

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
        if code != _OK:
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
        beta = self._check_beta(beta)
        if self._size == 0:
            raise ValueError("cannot sample from an empty buffer (size == 0); add first")
        return self._draw(np.ascontiguousarray(u, dtype=np.float64), beta)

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

    def update_priorities(self, indices: object, td_errors: object) -> None:
        """Set p = |δ| + ε and leaves p**α at ``indices`` (Alg. 1 l. 16, Eq. (6)).

        ``td_errors`` are signed (or absolute) TD errors δ, finite. ``indices`` must be
        live addresses in [0, size); an index whose slot was overwritten since it was
        sampled is the caller's problem (sample and update within one training step).
        A repeated index behaves as sequential updates: the last occurrence sets the
        leaf, and every occurrence counts for the historical maximum. On any error
        nothing changes.
        """
        idx, td = indices, td_errors
        # Fast path for 1-D int64 / float64 arrays of equal shape; else the full check.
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
        if code == _OK:
            return
        if code == _BAD_INDEX:
            raise ValueError(f"indices must lie in [0, size) = [0, {self._size})")
        if code == _BAD_TD:
            raise ValueError("td_errors must be finite (no NaN or inf)")
        raise ValueError(
            f"td_errors give a mass (|td| + epsilon)**alpha outside (0, {self._m_max:.3g}]"
        )

    def priorities(self) -> np.ndarray:
        """p (not p**α) of the filled slots, addresses 0 .. size − 1."""
        return self._p[: self._size].copy()

    def probabilities(self) -> np.ndarray:
        """P(j) of Eq. (7) over the filled slots, addresses 0 .. size − 1."""
        m = self._sums[self._tsize : self._tsize + self._size]
        return m / self._sums[1]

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
        prob = self._sums[self._tsize + idx] / self._sums[1] if idx.size else np.zeros(0)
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

    def _apply_swaps(self, a: object, b: object) -> None:
        """Exchange everything belonging to the experiences at the ordered pairs (a[k], b[k]).

        Pairs apply in order; a pair with a[k] == b[k] changes nothing. Moves obs, act,
        rew, next_obs, done, p, the tree leaves and the lifetime metadata (Alg. 3 Swap).
        """
        ia = self._addresses(a, "a")
        ib = self._addresses(b, "b")
        if ia.shape != ib.shape:
            raise ValueError(f"a and b must have the same length, got {ia.size} and {ib.size}")
        replay_swap_rows(
            self._obs, self._act, self._rew, self._next_obs, self._done, self._p, ia, ib
        )
        tree_swap(self._sums, self._mins, self._tsize, ia, ib)
        if self.lifetime is not None:
            self.lifetime.on_swap(ia, ib)
