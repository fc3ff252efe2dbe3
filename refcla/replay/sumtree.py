r"""Sum tree and min tree over a fixed number of non-negative leaves.

Prioritized replay draws experience :math:`j` with probability (Eq. (7))

.. math::  P(j) = \frac{p_j^\alpha}{\sum_l p_l^\alpha},

so it needs two operations on the leaf masses :math:`m_j = p_j^\alpha` that a flat
array does in :math:`O(N)`: change a few masses, and find the leaf whose cumulative
mass interval :math:`[\sum_{l<j} m_l,\ \sum_{l\le j} m_l)` contains a query
:math:`q \in [0, \sum_l m_l)`. A complete binary tree whose internal nodes hold the sum
of their two children does both in :math:`O(\log N)`.

Layout
------
``size`` is the smallest power of two ``>= capacity``. ``sums`` and ``mins`` are float64
arrays of length ``2 * size``: the root is node 1, the children of node ``i`` are ``2i``
and ``2i + 1``, and leaf ``j`` lives at node ``size + j``. Node 0 is unused. Leaves that
were never set (including the padding leaves ``capacity .. size - 1``) hold 0 in the sum
tree and ``+inf`` in the min tree, so they carry no mass and are never the minimum.

The min tree is optional in the kernels: pass an empty ``mins`` array (length 0) and
only the sum tree is maintained. ``PrioritizedReplay`` does so unless it needs the
minimum (global IS-weight normalisation, or "replace the smallest" replacement); the
``SumTree`` class always keeps both.

Drift policy
------------
Internal nodes are **never** updated by adding a delta. After a leaf changes, every
ancestor is recomputed as ``left + right`` (and ``min(left, right)``). Each node is
therefore always the same deterministic function of the current leaves, whatever the
history of updates: rounding errors cannot accumulate, and the root differs from an
exactly rounded sum of the leaves only by the pairwise-summation bound
(``log2(size)`` ulps relative, for non-negative leaves). ``rebuild()`` recomputes every
node bottom-up and gives bit-identical nodes; it exists for state that was loaded or
edited from outside.

Search
------
``find`` descends from the root: at node ``i`` with query ``q`` it goes left when
``q < sums[2i]`` and otherwise right with ``q - sums[2i]``. Two guards make the result
safe against floating-point round-off at the top of the range (``q`` just below the
total, or a prefix sum equal to it):

* it goes right only when the right child has positive mass, and
* it goes left when the right child has no mass, whatever ``q`` is.

Every node visited therefore has positive mass, so the leaf reached has positive mass:
a zero leaf, a leaf that was never set, or a padding leaf is never returned, and the
last positive leaf is reachable (queries at or beyond the total land on it).

The kernels are plain Python under ``@njit(cache=True)``; each also runs uncompiled as
``kernel.py_func``. They assume valid input; the ``SumTree`` class validates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from refcla.checks import check_bool, check_int

__all__ = [
    "SumTree",
    "tree_size",
    "tree_depth",
    "tree_descend",
    "tree_fix_paths",
    "tree_set",
    "tree_set_one",
    "tree_find",
    "tree_argmin",
    "tree_swap",
    "tree_rebuild",
]


def tree_size(capacity: int) -> int:
    """Return the number of leaves of the tree: the smallest power of two ``>= capacity``."""
    size = 1
    while size < capacity:
        size *= 2
    return size


@njit(cache=True)
def tree_depth(size):
    """Return the number of levels below the root: ``log2(size)``."""
    depth = 0
    while size > 1:
        size >>= 1
        depth += 1
    return depth


@njit(cache=True)
def tree_fix_paths(sums, mins, size, nodes):
    """Recompute all ancestors of the leaf nodes ``nodes`` (overwritten), level by level.

    Every ancestor becomes ``left + right`` (and ``min(left, right)`` when ``mins`` is
    not empty) of its current children: the drift policy. All leaves sit at the same
    depth, so one pass per level fixes every path, and a node shared by several paths is
    recomputed from its final children: the result does not depend on the order of
    ``nodes``. Near the root, where a level has at most ``2 * len(nodes)`` nodes, the
    whole level is recomputed in one contiguous sweep instead (same values, since every
    other node already equals the function of its children).
    """
    K = nodes.shape[0]
    with_min = mins.shape[0] > 0
    width = size
    while width > 1:
        width >>= 1  # the parent level holds nodes [width, 2 * width)
        if width <= 2 * K:
            for node in range(width, 2 * width):
                left = 2 * node
                sums[node] = sums[left] + sums[left + 1]
            if with_min:
                for node in range(width, 2 * width):
                    left = 2 * node
                    a = mins[left]
                    b = mins[left + 1]
                    mins[node] = a if a <= b else b
        else:
            for k in range(K):
                node = nodes[k] >> 1
                nodes[k] = node
                left = 2 * node
                sums[node] = sums[left] + sums[left + 1]
            if with_min:
                for k in range(K):
                    left = 2 * nodes[k]
                    a = mins[left]
                    b = mins[left + 1]
                    mins[left >> 1] = a if a <= b else b


@njit(cache=True)
def tree_descend(sums, size, queries, out):
    """Prefix-sum search of ``queries`` (overwritten with remainders) into ``out``.

    The descent runs level by level over all queries, so that the memory loads of
    different queries overlap. At node ``i`` a query goes right, with ``q - sums[2i]``,
    exactly when ``q >= sums[2i]`` and the right child has positive mass.

    A query at or above the total becomes ``+inf`` first, so it follows the right-most
    positive path to the last positive leaf. Carrying ``q - sums[2i]`` down instead could
    round the remainder below the mass of the leaf before a last leaf whose mass is under
    one ulp of the total, and stop one leaf early.
    """
    K = queries.shape[0]
    total = sums[1]
    for k in range(K):
        out[k] = 1
        if queries[k] >= total:
            queries[k] = np.inf
    for _ in range(tree_depth(size)):
        for k in range(K):
            left = 2 * out[k]
            left_mass = sums[left]
            q = queries[k]
            # Branch-free: go right iff q >= left mass and the right child has mass.
            right = (q >= left_mass) & (sums[left + 1] > 0.0)
            queries[k] = q - left_mass if right else q
            out[k] = left + right
    for k in range(K):
        out[k] -= size


@njit(cache=True)
def tree_set_one(sums, mins, size, index, value):
    """Set leaf ``index`` to ``value`` and recompute its path to the root."""
    with_min = mins.shape[0] > 0
    node = size + index
    sums[node] = value
    if with_min:
        mins[node] = value
    node >>= 1
    while node >= 1:
        left = 2 * node
        sums[node] = sums[left] + sums[left + 1]
        if with_min:
            a = mins[left]
            b = mins[left + 1]
            mins[node] = a if a <= b else b
        node >>= 1


@njit(cache=True)
def tree_set(sums, mins, size, indices, values):
    """Set leaves ``indices[k]`` to ``values[k]`` in order (a repeated index keeps the last),
    then recompute the paths as left + right (never by adding a delta)."""
    K = indices.shape[0]
    with_min = mins.shape[0] > 0
    nodes = np.empty(K, dtype=np.int64)
    for k in range(K):
        node = size + indices[k]
        sums[node] = values[k]
        if with_min:
            mins[node] = values[k]
        nodes[k] = node
    tree_fix_paths(sums, mins, size, nodes)


@njit(cache=True)
def tree_find(sums, size, queries, out):
    """Write into ``out[k]`` the leaf whose cumulative-mass interval holds ``queries[k]``.

    Requires ``sums[1] > 0``. Never returns a leaf of zero mass (see module docstring).
    ``queries`` is left unchanged.
    """
    tree_descend(sums, size, queries.copy(), out)


@njit(cache=True)
def tree_argmin(mins, size):
    """Return the address of the smallest leaf; ties go to the lowest address."""
    node = 1
    while node < size:
        left = 2 * node
        if mins[left] <= mins[left + 1]:
            node = left
        else:
            node = left + 1
    return node - size


@njit(cache=True)
def tree_swap(sums, mins, size, a, b):
    """Exchange leaves ``a[k]`` and ``b[k]`` for ``k = 0, 1, ...`` in order, then recompute
    the paths of every leaf touched."""
    K = a.shape[0]
    with_min = mins.shape[0] > 0
    nodes = np.empty(2 * K, dtype=np.int64)
    for k in range(K):
        na = size + a[k]
        nb = size + b[k]
        s = sums[na]
        sums[na] = sums[nb]
        sums[nb] = s
        if with_min:
            m = mins[na]
            mins[na] = mins[nb]
            mins[nb] = m
        nodes[2 * k] = na
        nodes[2 * k + 1] = nb
    tree_fix_paths(sums, mins, size, nodes)


@njit(cache=True)
def tree_rebuild(sums, mins, size):
    """Recompute every internal node bottom-up from the leaves."""
    with_min = mins.shape[0] > 0
    for node in range(size - 1, 0, -1):
        left = 2 * node
        sums[node] = sums[left] + sums[left + 1]
        if with_min:
            a = mins[left]
            b = mins[left + 1]
            mins[node] = a if a <= b else b


def _as_addresses(indices: object, capacity: int, name: str) -> np.ndarray:
    arr = np.asarray(indices)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must be integer addresses, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr.reshape(-1), dtype=np.int64)
    if arr.size and (arr.min() < 0 or arr.max() >= capacity):
        raise ValueError(f"{name} must lie in [0, {capacity}), got values outside it")
    return arr


class SumTree:
    """A sum tree and a min tree over ``capacity`` non-negative leaves (any ``capacity >= 1``).

    Leaf order is preserved: leaf ``j`` is address ``j``. Leaves never set count as
    empty (mass 0, never the minimum). ``find`` never returns an empty or zero leaf.

    Parameters
    ----------
    capacity:
        Number of leaves, ``>= 1``.
    min_tree:
        Keep the min tree (default). Without it ``mins`` is an empty array, which the
        kernels read as "no min tree"; ``min`` and ``argmin`` then raise.
    """

    def __init__(self, capacity: int, min_tree: bool = True) -> None:
        self.capacity = check_int(capacity, "capacity", 1)
        self.size = tree_size(self.capacity)
        self.sums = np.zeros(2 * self.size, dtype=np.float64)
        if check_bool(min_tree, "min_tree"):
            self.mins = np.full(2 * self.size, np.inf, dtype=np.float64)
        else:
            self.mins = np.empty(0, dtype=np.float64)

    @property
    def leaves(self) -> np.ndarray:
        """Read-only view of the ``capacity`` leaf masses (0 for leaves never set)."""
        view = self.sums[self.size : self.size + self.capacity]
        view.flags.writeable = False
        return view

    @property
    def nbytes(self) -> int:
        """Bytes held by the two node arrays."""
        return int(self.sums.nbytes + self.mins.nbytes)

    def set(self, indices: object, values: object) -> None:
        """Set leaves ``indices`` to ``values`` (finite, >= 0); a repeated index keeps the last."""
        idx = _as_addresses(indices, self.capacity, "indices")
        val = np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(-1))
        if val.shape != idx.shape:
            raise ValueError(f"values must have one entry per index ({idx.size}), got {val.size}")
        if not np.all(np.isfinite(val)) or np.any(val < 0.0):
            raise ValueError("values must be finite and >= 0")
        tree_set(self.sums, self.mins, self.size, idx, val)

    def get(self, indices: object) -> np.ndarray:
        """Return the masses of leaves ``indices``."""
        idx = _as_addresses(indices, self.capacity, "indices")
        return self.sums[self.size + idx]

    def total(self) -> float:
        """Return the sum of all leaves (the root)."""
        return float(self.sums[1])

    @property
    def has_min_tree(self) -> bool:
        """True when the min tree is kept (``min_tree=True``)."""
        return self.mins.shape[0] > 0

    def _require_min_tree(self) -> None:
        if not self.has_min_tree:
            raise ValueError("this SumTree keeps no min tree (min_tree=False)")

    def min(self) -> float:
        """Return the smallest leaf that was set (``inf`` if none was)."""
        self._require_min_tree()
        return float(self.mins[1])

    def argmin(self) -> int:
        """Return the address of the smallest leaf that was set (lowest address on ties).

        With sequential writes the leaves that were set are the first ``n_filled``.
        """
        self._require_min_tree()
        if not np.isfinite(self.mins[1]):
            raise ValueError("argmin of an empty tree: set at least one leaf first")
        return self.argmin_unchecked()

    def argmin_unchecked(self) -> int:
        """``argmin`` for a caller that knows the min tree exists and a leaf is set."""
        return int(tree_argmin(self.mins, self.size))

    def find(self, queries: object) -> np.ndarray:
        """Return, per query in ``[0, total())``, the leaf whose prefix-sum interval holds it.

        Queries at or above the total land on the last leaf of positive mass.
        """
        q = np.ascontiguousarray(np.asarray(queries, dtype=np.float64).reshape(-1))
        if not self.sums[1] > 0.0:
            raise ValueError("find on a tree of zero total mass")
        if q.size and (not np.all(np.isfinite(q)) or q.min() < 0.0):
            raise ValueError("queries must be finite and >= 0")
        out = np.empty(q.shape[0], dtype=np.int64)
        tree_find(self.sums, self.size, q, out)
        return out

    def swap(self, a: object, b: object) -> None:
        """Exchange leaves ``a[k]`` and ``b[k]``, pair after pair, and recompute the paths."""
        ia = _as_addresses(a, self.capacity, "a")
        ib = _as_addresses(b, self.capacity, "b")
        if ia.shape != ib.shape:
            raise ValueError(f"a and b must have the same length, got {ia.size} and {ib.size}")
        self.swap_unchecked(ia, ib)

    def swap_unchecked(self, a: np.ndarray, b: np.ndarray) -> None:
        """``swap`` for valid int64 addresses of equal length (the caller checked them)."""
        tree_swap(self.sums, self.mins, self.size, a, b)

    def rebuild(self) -> None:
        """Recompute every internal node from the leaves."""
        tree_rebuild(self.sums, self.mins, self.size)
