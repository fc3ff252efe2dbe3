"""Plain-Python reference of Eq. (9), Alg. 2 and Alg. 3, written independently of the
kernels in ``refcla.replay.cla`` (lists and loops, no NumPy tricks), for the tests to compare
against. It follows the paper one sample at a time (Alg. 1 l. 13-18).
"""

from __future__ import annotations

import math


def F(i: int, n: int, C: float) -> float:
    """Eq. (9)."""
    return math.tanh(C * math.tan(0.5 * math.pi * i / n))


def rank_segments(n: int, S: int, C: float) -> list[int]:
    return [min(S - 1, math.floor(S * F(i, n, C))) for i in range(n)]


def classify(value: float, lb: list[float]) -> int:
    """The largest s with lb[s] <= value, 0 below lb[0]."""
    best = 0
    for s, bound in enumerate(lb):
        if bound <= value:
            best = s
    return best


def is_frozen(addr: int, kappa: int, frozen: int, N: int) -> bool:
    return (addr - kappa) % N < frozen


def segmentation(values: list[float], n: int, kappa: int, S: int, C: float):
    """Alg. 2 with phi: returns (segment_of, lb, lists) with lists oldest first."""
    N = len(values)
    fresh = [(kappa - n + j) % N for j in range(n)]  # oldest first
    ranked = sorted(range(n), key=lambda j: (values[fresh[j]], j))  # ties: oldest first
    seg_of_rank = rank_segments(n, S, C)
    segment_of = [None] * N
    members: list[list[float]] = [[] for _ in range(S)]
    for r, j in enumerate(ranked):
        s = seg_of_rank[r]
        segment_of[fresh[j]] = s
        members[s].append(values[fresh[j]])
    lb = [min(m) if m else math.inf for m in members]
    for s in range(S - 2, -1, -1):
        if not members[s]:
            lb[s] = lb[s + 1]
    fresh_set = set(fresh)
    for a in range(N):
        if a not in fresh_set:
            segment_of[a] = classify(values[a], lb)
    lists = [[] for _ in range(S)]
    for j in range(N):
        a = (kappa + j) % N
        lists[segment_of[a]].append(a)
    return segment_of, lb, lists


def swap_one(addr_i, value, lb, lists, s_ptr, kappa, frozen, N):
    """Alg. 3 for one sample, naive pointer walk. Returns (addr_cla or -1, s, skips, code)
    with code 1 swapped, 2 no partner, 3 sample frozen, 4 self; updates s_ptr."""
    s = classify(value, lb)
    lst = lists[s]
    skips = 0
    addr_cla = -1
    if lst:
        addr_cla = lst[s_ptr[s]]
        addr_t = addr_cla
        while is_frozen(addr_cla, kappa, frozen, N):
            s_ptr[s] = (s_ptr[s] + 1) % len(lst)
            skips += 1
            addr_cla = lst[s_ptr[s]]
            if addr_cla == addr_t:
                addr_cla = -1
                break
        s_ptr[s] = (s_ptr[s] + 1) % len(lst)
    if addr_cla == -1:
        code = 2
    elif is_frozen(addr_i, kappa, frozen, N):
        code = 3
    elif addr_cla == addr_i:
        code = 4
    else:
        code = 1
    return addr_cla, s, skips, code


def batch_sequential(addresses, values, lb, lists, s_ptr, kappa, frozen, N):
    """Alg. 1 l. 13-18 one sample at a time, following each sampled experience.

    ``slots[a]`` starts as ``a`` (the experience originally at a); returns the swap
    pairs, per-sample (acted address, code, segment, skips) and the final slots."""
    slots = list(range(N))  # slots[a] = original address of the experience now at a
    where = list(range(N))  # where[e] = current address of experience e
    pairs, acted, codes, segs, skips = [], [], [], [], []
    for e, v in zip(addresses, values, strict=True):
        a = where[e]
        addr_cla, s, k, code = swap_one(a, v, lb, lists, s_ptr, kappa, frozen, N)
        acted.append(a)
        codes.append(code)
        segs.append(s)
        skips.append(k)
        if code == 1:
            pairs.append((a, addr_cla))
            ea, eb = slots[a], slots[addr_cla]
            slots[a], slots[addr_cla] = eb, ea
            where[ea], where[eb] = addr_cla, a
    return pairs, acted, codes, segs, skips, slots
