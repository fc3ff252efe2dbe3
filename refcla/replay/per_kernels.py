"""The PER kernels: write, fused stratified sample + IS weights + gather, update, swap.

Plain Python under ``@njit(cache=True)`` (each also runs uncompiled as
``kernel.py_func``). They assume valid shapes and dtypes: ``PrioritizedReplay``
validates its arguments and checks the values that only a pass over the data can see
(finite observations, uniforms in [0, 1), finite TD errors) through the status codes
below, so that a bad call changes nothing. The equations are in ``refcla.replay.per``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from refcla.replay.sumtree import tree_descend, tree_fix_paths, tree_set_one

__all__ = [
    "OK",
    "BAD_UNIFORM",
    "BAD_INDEX",
    "BAD_TD",
    "BAD_MASS",
    "BAD_OBS",
    "BAD_ACT",
    "BAD_REW",
    "BAD_NEXT_OBS",
    "WRITE_FIELDS",
    "replay_sample",
    "replay_update",
    "replay_write",
    "replay_swap_rows",
]

#: Status codes the kernels return: success.
OK = 0
#: ``replay_sample``: a uniform outside [0, 1).
BAD_UNIFORM = 1
#: ``replay_update``: an index outside [0, n_filled).
BAD_INDEX = 2
#: ``replay_update``: a TD error that is NaN or infinite.
BAD_TD = 3
#: ``replay_update``: a leaf mass (|δ| + ε)**α outside (0, m_max].
BAD_MASS = 4
#: ``replay_write``: a value not finite in the storage dtype, by field.
BAD_OBS = 1
BAD_ACT = 2
BAD_REW = 3
BAD_NEXT_OBS = 4
#: Field named by each ``replay_write`` code (``WRITE_FIELDS[code - 1]``).
WRITE_FIELDS = ("obs", "act", "rew", "next_obs")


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

    Returns ``OK``, or ``BAD_UNIFORM`` (and writes nothing) when a uniform lies outside
    [0, 1). Requires a
    positive total mass; ``global_norm`` requires the min tree ``mins``.
    """
    K = uniforms.shape[0]
    for k in range(K):
        u = uniforms[k]
        if not (u >= 0.0 and u < 1.0):
            return BAD_UNIFORM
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
    return OK


@njit(cache=True)
def replay_update(sums, mins, size, p, max_p, alpha, eps, m_max, n_filled, indices, td_errors):
    """Set p = |δ| + ε and the leaves to p**α for a batch of addresses (Alg. 1 l. 16, Eq. (6)).

    Validates everything first and changes nothing on error. Returns ``OK``,
    ``BAD_INDEX`` (an index outside [0, n_filled)), ``BAD_TD`` (a non-finite TD error)
    or ``BAD_MASS`` (a mass p**α outside (0, m_max]). The updates are applied in order,
    so a repeated index keeps its last value, and ``max_p[0]`` becomes the maximum of
    itself and every p assigned.
    """
    K = indices.shape[0]
    masses = np.empty(K, dtype=np.float64)
    nodes = np.empty(K, dtype=np.int64)
    for k in range(K):
        j = indices[k]
        if j < 0 or j >= n_filled:
            return BAD_INDEX
        d = td_errors[k]
        if not math.isfinite(d):  # NaN or +-inf
            return BAD_TD
        m = (abs(d) + eps) ** alpha  # Eq. (6), leaf mass p**alpha of Eq. (7)
        if not (m > 0.0 and m <= m_max):
            return BAD_MASS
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
    return OK


@njit(cache=True)
def replay_write(
    obs, act, rew, next_obs, done, p, sums, mins, size, max_p, alpha, limit, address, o, a, r, o2, d
):
    """Store one transition at ``address`` with the maximal priority (Alg. 1 l. 11).

    Checks first that every value is finite in the storage dtype (``|x| <= limit``, its
    largest finite value) and returns ``BAD_OBS``, ``BAD_ACT``, ``BAD_REW`` or
    ``BAD_NEXT_OBS`` without writing anything otherwise; returns ``OK`` after the write.
    The new transition gets p = ``max_p[0]``, the historical maximum, and the leaf p**α.
    """
    for i in range(o.shape[0]):
        if not abs(o[i]) <= limit:  # also catches NaN
            return BAD_OBS
    for i in range(a.shape[0]):
        if not abs(a[i]) <= limit:
            return BAD_ACT
    if not abs(r) <= limit:
        return BAD_REW
    for i in range(o2.shape[0]):
        if not abs(o2[i]) <= limit:
            return BAD_NEXT_OBS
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
    return OK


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
