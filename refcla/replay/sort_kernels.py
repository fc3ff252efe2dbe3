"""A stable ascending argsort as a plain Numba loop (Alg. 2 l. 4's sort).

``np.argsort(kind="mergesort")`` inside a Numba kernel pulls in Numba's generic merge
sort, whose compilation was the largest single item of a cold start (about 3 s of the
first ``refcla train`` on a loaded 2-core machine, against about 1 s for this loop;
decision K9). Any stable sort gives the same permutation, so this one is a drop-in
replacement: equal values keep their input order, which Alg. 2 needs (ties keep age
order, oldest first).

The sort is insertion sort on runs of :data:`RUN` elements followed by bottom-up
merges, ping-ponging between two index buffers. Values must not be NaN (the replay
layer refuses non-finite TD errors before they reach a kernel); ``-0.0`` and ``0.0``
compare equal and keep their order, as in NumPy.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["RUN", "stable_argsort"]

#: Length of the runs sorted by insertion before the merges.
RUN = 16


@njit(cache=True)
def stable_argsort(values):
    """Indices that sort ``values`` ascending, ties in input order (int64, same length).

    Equal to ``np.argsort(values, kind="stable")`` for every array without NaN.
    """
    n = values.shape[0]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[i] = i
    # Insertion sort of each run: shift only past strictly larger values (stable).
    for lo in range(0, n, RUN):
        hi = min(lo + RUN, n)
        for i in range(lo + 1, hi):
            x = order[i]
            v = values[x]
            j = i - 1
            while j >= lo and values[order[j]] > v:
                order[j + 1] = order[j]
                j -= 1
            order[j + 1] = x
    # Bottom-up merges; the left element wins ties (stable).
    src = order
    dst = np.empty(n, dtype=np.int64)
    width = RUN
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i = lo
            j = mid
            k = lo
            while i < mid and j < hi:
                if values[src[j]] < values[src[i]]:
                    dst[k] = src[j]
                    j += 1
                else:
                    dst[k] = src[i]
                    i += 1
                k += 1
            while i < mid:
                dst[k] = src[i]
                i += 1
                k += 1
            while j < hi:
                dst[k] = src[j]
                j += 1
                k += 1
        src, dst = dst, src
        width *= 2
    return src
