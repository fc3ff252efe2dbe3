"""Generators of the replay cases: sum tree, stratified sampling, β schedule, replacement.

Each ``build_*`` function returns a :class:`~refcla.golden.build.CaseFile`. The inputs
are made here (by hand, or from a seeded :class:`~refcla.golden.build.Draws`); the
expectations come from the reference adapter. Every case is aimed at a bug a port could
plausibly have, and its flags name that bug (``notes`` explain each flag).
"""

from __future__ import annotations

import math

import numpy as np

from refcla.golden.build import CaseFile, Draws, powers

__all__ = ["build_sumtree", "build_sampling", "build_beta", "build_replacement"]


def _below(x: float) -> float:
    """The largest double below ``x`` (``x - ulp``)."""
    return math.nextafter(x, -math.inf)


# --------------------------------------------------------------------------- sum tree


def build_sumtree() -> CaseFile:
    """Sum tree: set, total and prefix-sum search."""
    f = CaseFile(
        unit="sumtree",
        algorithm="sum tree prefix-sum search over p^alpha",
        paper_ref=["Eq. (7)", "Alg. 1 l. 14"],
        description=(
            "Leaves start at 0; sets apply in order; each query q returns the leaf j with "
            "sum(leaves[:j]) <= q < sum(leaves[:j+1]), never a leaf of zero mass, and the "
            "last positive leaf for q >= total. Unless flagged RandomMasses, leaf values are "
            "multiples of 1/8, so every partial sum is exact and no summation order can "
            "change an index."
        ),
        notes={
            "Boundary": "A query equal to a prefix sum belongs to the next leaf (intervals are "
            "half-open [lo, hi)); a port using <= instead of < picks the previous leaf.",
            "LastLeaf": "A query in the interval of the last leaf: ports whose search runs over "
            "sum(0, len-1) never return the last leaf.",
            "QueryAtTotalMinusUlp": "The largest double below the total: float round-off at the "
            "top of the range must still land on the last positive leaf, not past it.",
            "QueryAtTotal": "A query equal to the total (stratified sampling can round up to it): "
            "the answer is the last positive leaf, never a padding or empty slot.",
            "NonPowerOfTwo": "Capacity not a power of two: padding leaves must never be returned "
            "and leaf order must not be scrambled.",
            "ZeroLeaf": "Leaves of zero mass (priority 0 or never written) inside the range: they "
            "must never be returned, even for a query equal to their (empty) interval's start.",
            "LeadingZero": "Leaf 0 has zero mass: query 0 must go to the first positive leaf.",
            "TrailingZeros": "The last leaves have zero mass: queries near the total must return "
            "the last positive leaf, not a zero leaf after it.",
            "PartiallyFilled": "Only a prefix of the capacity was set (a filling buffer): the "
            "search must stay inside the filled part.",
            "RepeatedSetIndex": "The same leaf set twice in one batch: the last value wins.",
            "ZeroAfterUpdate": "A leaf set positive, then back to 0: the tree must forget it.",
            "SingleLeaf": "Capacity 1: the tree is its own root.",
            "RandomMasses": "Masses p^alpha of random priorities (not exact binary fractions): "
            "the total may differ from a port's by a few ulps (rtol); indices must still agree.",
            "TinyMass": "Masses spanning many orders of magnitude (1e-300 next to 1): the tiny "
            "leaf keeps its own interval.",
            "SwapMovesLeaves": "Swaps (CLA moves priorities with their experiences) exchange "
            "leaves pair after pair; the sums and the search follow.",
            "MinTreeAfterSwap": "The min tree follows the swaps too: min and argmin name where "
            "the smallest priority is now (global IS normalisation and per+smallest read it).",
            "IdentitySwap": "A pair (a, a) changes nothing.",
            "DeltaUpdate": "Leaves lowered from 1 to a tiny value: a tree that adds the "
            "difference (new - old) to the stored leaf and its ancestors instead of "
            "storing the new value keeps rounding residue of the old one, in float32 far "
            "beyond its rounding of the new value; leaves and total must be the new values.",
        },
    )
    d = Draws(0x5EED0001)
    g = f.group("sumtree", comment="prefix-sum search with exactly representable sums")
    leaves = np.arange(1, 9, dtype=np.float64)  # prefix sums 1 3 6 10 15 21 28 36
    g.add(
        "capacity 8, leaves 1..8; queries at interval starts, inside, and at total - ulp",
        ["Boundary", "LastLeaf", "QueryAtTotalMinusUlp"],
        {
            "capacity": 8,
            "set_indices": np.arange(8),
            "set_values": leaves,
            "queries": np.array([0.0, _below(1.0), 1.0, 3.0, 27.5, 28.0, 35.5, _below(36.0)]),
        },
    )
    g.add(
        "query exactly at the total lands on the last positive leaf",
        ["QueryAtTotal", "LastLeaf"],
        {
            "capacity": 8,
            "set_indices": np.arange(8),
            "set_values": leaves,
            "queries": np.array([36.0, _below(36.0), 28.0]),
        },
    )
    for cap in (3, 5, 6, 7, 9, 13, 100):
        vals = d.dyadic(cap, 40)
        total = float(vals.sum())
        last_lo = float(vals[:-1].sum())
        q = np.concatenate(
            [
                d.uniforms(6, 0.0, total),
                [0.0, last_lo, 0.5 * (last_lo + total), _below(total), float(vals[0])],
            ]
        )
        g.add(
            f"capacity {cap} (not a power of two): padding is never returned",
            ["NonPowerOfTwo", "LastLeaf", "QueryAtTotalMinusUlp", "Boundary"],
            {"capacity": cap, "set_indices": np.arange(cap), "set_values": vals, "queries": q},
        )
    vals = np.array([0.0, 3.0, 0.0, 0.0, 2.0, 0.0])
    g.add(
        "zero leaves at the start, inside and at the end; queries at their interval starts",
        ["ZeroLeaf", "LeadingZero", "TrailingZeros", "QueryAtTotalMinusUlp", "NonPowerOfTwo"],
        {
            "capacity": 6,
            "set_indices": np.arange(6),
            "set_values": vals,
            "queries": np.array([0.0, _below(3.0), 3.0, 4.0, _below(5.0), 5.0]),
        },
    )
    vals = d.dyadic(40, 16, zero_prob=0.4)
    vals[-3:] = 0.0
    total = float(vals.sum())
    g.add(
        "40 leaves, many of them zero, the last three zero",
        ["ZeroLeaf", "TrailingZeros", "QueryAtTotalMinusUlp", "NonPowerOfTwo"],
        {
            "capacity": 40,
            "set_indices": np.arange(40),
            "set_values": vals,
            "queries": np.concatenate(
                [np.cumsum(vals)[:-1], d.uniforms(8, 0.0, total), [_below(total)]]
            ),
        },
    )
    vals = d.dyadic(7, 24)
    total = float(vals.sum())
    g.add(
        "capacity 10 with only 7 leaves set: queries near the total stay in the filled part",
        ["PartiallyFilled", "QueryAtTotalMinusUlp", "QueryAtTotal", "NonPowerOfTwo"],
        {
            "capacity": 10,
            "set_indices": np.arange(7),
            "set_values": vals,
            "queries": np.array([0.0, 0.5 * total, _below(total), total]),
        },
    )
    g.add(
        "leaf 2 set twice in one batch (5 then 1), leaf 5 set then cleared",
        ["RepeatedSetIndex", "ZeroAfterUpdate", "ZeroLeaf"],
        {
            "capacity": 8,
            "set_indices": np.array([0, 1, 2, 3, 4, 5, 6, 7, 2, 5]),
            "set_values": np.array([1.0, 1.0, 5.0, 1.0, 1.0, 4.0, 1.0, 1.0, 1.0, 0.0]),
            "queries": np.array([2.0, _below(3.0), 3.0, 5.0, 6.0, _below(7.0)]),
        },
    )
    g.add(
        "a single leaf",
        ["SingleLeaf", "QueryAtTotalMinusUlp"],
        {
            "capacity": 1,
            "set_indices": np.array([0]),
            "set_values": np.array([0.375]),
            "queries": np.array([0.0, 0.2, _below(0.375)]),
        },
    )
    g.add(
        "masses 1e-300 and 1: the tiny leaf is found only by queries below 1e-300 (no query "
        "sits where 1 + 1e-300 rounds, so every summation order agrees)",
        ["TinyMass", "LastLeaf"],
        {
            "capacity": 4,
            "set_indices": np.arange(4),
            "set_values": np.array([1e-300, 1.0, 1e-300, 1.0]),
            "queries": np.array([0.0, 5e-301, 1e-300, 0.5, 1.5, _below(2.0)]),
        },
    )
    g3 = f.group("sumtree", comment="swaps after the sets (the min tree included)")
    vals = np.array([2.0, 0.25, 3.0, 1.0, 4.0, 0.5])
    g3.add(
        "capacity 6: swaps (1, 4), (0, 5), (4, 2); the smallest leaf moves from 1 to 2",
        ["SwapMovesLeaves", "MinTreeAfterSwap", "NonPowerOfTwo", "Boundary"],
        {
            "capacity": 6,
            "set_indices": np.arange(6),
            "set_values": vals,
            "queries": np.array([0.0, 0.5, 4.0, 6.5, 10.0, _below(10.75)]),
            "swap_a": np.array([1, 0, 4]),
            "swap_b": np.array([4, 5, 2]),
        },
    )
    g3.add(
        "capacity 8 with 5 leaves set: a set leaf swaps with an empty one; identity pairs",
        ["SwapMovesLeaves", "MinTreeAfterSwap", "IdentitySwap", "PartiallyFilled", "ZeroLeaf"],
        {
            "capacity": 8,
            "set_indices": np.arange(5),
            "set_values": np.array([1.0, 0.125, 2.0, 1.5, 0.75]),
            "queries": np.array([0.0, 1.0, 3.0, _below(5.375)]),
            "swap_a": np.array([1, 3, 2]),
            "swap_b": np.array([6, 3, 2]),
        },
    )
    g2 = f.group("sumtree", comment="masses p^alpha of random priorities")
    for cap, k in ((1000, 64), (669, 64)):
        p = np.abs(d.normals(cap)) + 1e-6
        m = powers(p, "0.6")  # not p**0.6: NumPy's pow differs by CPU in the last bit
        total = float(np.sum(m))
        g2.add(
            f"capacity {cap}, {k} stratified queries over masses p^0.6",
            ["RandomMasses", "NonPowerOfTwo"],
            {
                "capacity": cap,
                "set_indices": np.arange(cap),
                "set_values": m,
                "queries": (np.arange(k) + d.uniforms(k)) * (total / k),
            },
            rtol=1e-12,
            only=("total", "indices"),
        )
    g4 = f.group("sumtree", comment="updates that lower leaves (delta updates)")
    tiny = float(np.float32(1e-6))  # a float32, so a float32 port stores it exactly
    g4.add(
        "capacity 2: both leaves set to 1, then to float32(1e-6): leaves and total are the "
        "new values, not 1 + (v - 1)",
        ["DeltaUpdate", "RepeatedSetIndex"],
        {
            "capacity": 2,
            "set_indices": np.array([0, 1, 0, 1]),
            "set_values": np.array([1.0, 1.0, tiny, tiny]),
            "queries": np.array([0.0]),
        },
    )
    return f


# --------------------------------------------------------------------------- sampling


def build_sampling() -> CaseFile:
    """Stratified PER sampling: indices, P(j) and IS weights, both normalisations."""
    f = CaseFile(
        unit="sampling",
        algorithm="stratified prioritized sampling with importance-sampling weights",
        paper_ref=["Eq. (6)", "Eq. (7)", "Eq. (8)", "Alg. 1 l. 14", "Alg. 1 l. 15"],
        description=(
            "Slots 0..n-1 of a buffer of the given capacity hold TD errors; p = |delta| + eps, "
            "masses p^alpha. Query k of K is (k + u_k) * total / K (left to right in float64), "
            "searched as in the sumtree unit. probabilities = m_j / total; weights = "
            "(m_j / m_min)^(-beta), the normalised Eq. (8), with m_min over the batch (batch) "
            "or over the filled slots (global)."
        ),
        notes={
            "SignedTdError": "Negative TD errors: the priority is |delta| + eps, not delta + eps.",
            "BatchNorm": "IS weights normalised by the largest weight in the mini-batch.",
            "GlobalNorm": "IS weights normalised by the largest possible weight (the smallest "
            "mass over the filled buffer, through a min tree).",
            "ISWeightMass": "alpha is neither 0 nor 1: a port that takes the minimum (or the "
            "ratio) on p instead of p^alpha gets other weights.",
            "PartiallyFilled": "The buffer is not full: empty slots are never drawn and N in "
            "Eq. (8) is the number of filled slots.",
            "NonPowerOfTwo": "Capacity not a power of two.",
            "LastLeaf": "The last stratum's uniform is just below 1 and the last slot carries a "
            "large mass: ports that never sample the last leaf fail.",
            "UniformNearOne": "u = 1 - 2^-53: the query may round up to the total.",
            "UniformZero": "u = 0: query 0 must return the first positive slot.",
            "AlphaZero": "alpha = 0: uniform sampling, P(j) = 1/n, all weights 1.",
            "AlphaOne": "alpha = 1: masses are the priorities themselves.",
            "BetaZero": "beta = 0: all weights 1.",
            "BetaOne": "beta = 1: full correction.",
            "DuplicateIndices": "More strata than slots: the same slot appears several times.",
            "DominantPriority": "One priority dwarfs the rest: most strata land on it.",
            "ZeroTdError": "All TD errors 0: every priority is eps; sampling is uniform.",
            "PaperParameters": "The paper's alpha = 0.6, beta0 = 0.4 and K = 64.",
            "BatchSizeOne": "K = 1: one stratum over the whole buffer; the batch's only IS "
            "weight is still a float64 array of one element (batch normalisation makes it 1).",
        },
    )
    d = Draws(0x5EED0002)
    g = f.group("stratified_sample", {"epsilon": 1e-6}, "p = |delta| + 1e-6")

    def td(n: int, scale: float = 1.0) -> np.ndarray:
        return d.normals(n) * scale

    for norm, flag in (("batch", "BatchNorm"), ("global", "GlobalNorm")):
        g.add(
            f"full buffer of 16, K = 4, {norm} normalisation",
            ["SignedTdError", flag, "ISWeightMass"],
            {
                "capacity": 16,
                "alpha": 0.6,
                "td_errors": td(16),
                "uniforms": d.uniforms(4),
                "beta": 0.4,
                "weight_norm": norm,
            },
            rtol=1e-12,
        )
    for norm, flag in (("batch", "BatchNorm"), ("global", "GlobalNorm")):
        g.add(
            f"13 of 20 slots filled, K = 8, {norm} normalisation",
            ["PartiallyFilled", "NonPowerOfTwo", flag, "ISWeightMass"],
            {
                "capacity": 20,
                "alpha": 0.6,
                "td_errors": td(13),
                "uniforms": d.uniforms(8),
                "beta": 0.5,
                "weight_norm": norm,
            },
            rtol=1e-12,
        )
    for norm, flag in (("batch", "BatchNorm"), ("global", "GlobalNorm")):
        g.add(
            f"paper parameters: N = 1000, K = 64, alpha 0.6, beta 0.4, {norm}",
            ["PaperParameters", "NonPowerOfTwo", flag, "ISWeightMass", "SignedTdError"],
            {
                "capacity": 1000,
                "alpha": 0.6,
                "td_errors": td(1000),
                "uniforms": d.uniforms(64),
                "beta": 0.4,
                "weight_norm": norm,
            },
            rtol=1e-12,
            only=("indices", "probabilities", "weights"),
        )
    errs = td(12, 0.1)
    errs[-1] = 50.0
    g.add(
        "last stratum's uniform 1 - 2^-53, large last priority; first uniform 0",
        ["LastLeaf", "UniformNearOne", "UniformZero", "NonPowerOfTwo", "BatchNorm"],
        {
            "capacity": 12,
            "alpha": 0.6,
            "td_errors": errs,
            "uniforms": np.array([0.0, 0.5, 0.25, 1.0 - 2.0**-53]),
            "beta": 0.4,
            "weight_norm": "batch",
        },
        rtol=1e-12,
    )
    g.add(
        "alpha = 0: uniform sampling",
        ["AlphaZero", "GlobalNorm"],
        {
            "capacity": 10,
            "alpha": 0.0,
            "td_errors": td(10),
            "uniforms": d.uniforms(5),
            "beta": 0.7,
            "weight_norm": "global",
        },
        rtol=1e-12,
    )
    g.add(
        "alpha = 1, beta = 1",
        ["AlphaOne", "BetaOne", "BatchNorm"],
        {
            "capacity": 8,
            "alpha": 1.0,
            "td_errors": td(8),
            "uniforms": d.uniforms(4),
            "beta": 1.0,
            "weight_norm": "batch",
        },
        rtol=1e-12,
    )
    g.add(
        "beta = 0: all weights 1",
        ["BetaZero", "GlobalNorm", "ISWeightMass"],
        {
            "capacity": 8,
            "alpha": 0.6,
            "td_errors": td(8),
            "uniforms": d.uniforms(4),
            "beta": 0.0,
            "weight_norm": "global",
        },
        rtol=1e-12,
    )
    g.add(
        "3 slots, K = 8: repeated indices",
        ["DuplicateIndices", "BatchNorm", "ISWeightMass"],
        {
            "capacity": 4,
            "alpha": 0.6,
            "td_errors": np.array([0.5, -2.0, 1.0]),
            "uniforms": d.uniforms(8),
            "beta": 0.4,
            "weight_norm": "batch",
        },
        rtol=1e-12,
    )
    errs = td(16, 0.01)
    errs[5] = -1000.0
    g.add(
        "one dominant priority at slot 5",
        ["DominantPriority", "SignedTdError", "GlobalNorm", "ISWeightMass"],
        {
            "capacity": 16,
            "alpha": 0.6,
            "td_errors": errs,
            "uniforms": d.uniforms(8),
            "beta": 0.4,
            "weight_norm": "global",
        },
        rtol=1e-12,
    )
    g.add(
        "all TD errors 0: every priority is eps",
        ["ZeroTdError", "BatchNorm"],
        {
            "capacity": 6,
            "alpha": 0.6,
            "td_errors": np.zeros(6),
            "uniforms": d.uniforms(6),
            "beta": 0.4,
            "weight_norm": "batch",
        },
        rtol=1e-12,
    )
    for norm, flag in (("global", "GlobalNorm"), ("batch", "BatchNorm")):
        g.add(
            f"batch size 1 from 4 slots, {norm} normalisation",
            ["BatchSizeOne", flag, "ISWeightMass", "SignedTdError"],
            {
                "capacity": 4,
                "alpha": 0.6,
                "td_errors": np.array([0.5, -1.0, 2.0, 0.25]),
                "uniforms": np.array([0.3]),
                "beta": 0.4,
                "weight_norm": norm,
            },
            rtol=1e-12,
        )
    return f


# --------------------------------------------------------------------------- beta


def build_beta() -> CaseFile:
    """The β schedule of Sec. III-A."""
    f = CaseFile(
        unit="beta",
        algorithm="importance-sampling exponent schedule",
        paper_ref=["Eq. (8)", "Sec. III-A"],
        description=(
            "beta after n mini-batches is min(end, start + increment * n), computed directly "
            "(not by repeated addition); the first mini-batch uses n = 0."
        ),
        notes={
            "FirstBatch": "n = 0 gives start: annealing must not skip the first value.",
            "PaperSchedule": "start 0.4, increment 6.666e-6 per mini-batch, end 1 (Sec. III-A): "
            "beta is 0.99999999 at n = 90009 and reaches 1 at n = 90010.",
            "Cap": "Values at and after the cap are exactly end: no overshoot past 1.",
            "NoAccumulation": "Far along the schedule: repeated addition drifts from "
            "start + increment * n by more than the tolerance.",
            "NoAnnealing": "increment 0 or start = end: beta stays constant.",
        },
    )
    g = f.group("beta_schedule")
    g.add(
        "paper schedule from the first mini-batch to well past the cap",
        ["PaperSchedule", "FirstBatch", "Cap", "NoAccumulation"],
        {
            "start": 0.4,
            "increment": 6.666e-6,
            "end": 1.0,
            "n_batches": np.array([0, 1, 2, 10, 1000, 45000, 90008, 90009, 90010, 10**6]),
        },
        rtol=1e-15,
    )
    g.add(
        "a lower end value",
        ["Cap", "FirstBatch"],
        {"start": 0.4, "increment": 0.01, "end": 0.7, "n_batches": np.array([0, 29, 30, 31, 100])},
        rtol=1e-15,
    )
    g.add(
        "no annealing",
        ["NoAnnealing", "FirstBatch"],
        {"start": 1.0, "increment": 0.0, "end": 1.0, "n_batches": np.array([0, 1, 5000])},
    )
    return f


# --------------------------------------------------------------------------- replacement


def build_replacement() -> CaseFile:
    """New-item priorities and the replacement order (FIFO and per+smallest)."""
    f = CaseFile(
        unit="replacement",
        algorithm="write address and initial priority of new transitions",
        paper_ref=["Alg. 1 l. 3", "Alg. 1 l. 4", "Alg. 1 l. 11", "Alg. 1 l. 16", "Sec. III-B"],
        description=(
            "A script of adds and priority updates on an empty buffer. A new transition gets "
            "the largest priority ever assigned (p_1 = 1); fifo overwrites circularly from "
            "address 0; smallest (the per+smallest baseline of Sec. III-B) fills sequentially, "
            "then overwrites the slot of smallest p^alpha, the lowest address on ties."
        ),
        notes={
            "FirstPriorityOne": "The first transition gets p = 1 (Alg. 1 l. 3); 1 + eps is the "
            "p1 convention.",
            "NewItemMaxPriority": "New transitions get the running maximum priority, not 1.",
            "HistoricalMax": "The maximum runs over every priority ever assigned and never "
            "decreases, even when the maximal slot is lowered or overwritten (R4; the largest "
            "priority stored now is the max_priority convention).",
            "RepeatedIndexUpdate": "One update lists a slot twice: the last value sets it, and "
            "every value counts for the maximum.",
            "Wraparound": "FIFO writes wrap from N - 1 to 0.",
            "SmallestReplacement": "Once full, the slot of smallest priority is overwritten.",
            "TieLowestAddress": "Equal smallest priorities: the lowest address is overwritten.",
            "AllEqualPriorities": "No updates: every slot has the same priority, so the smallest "
            "scheme keeps overwriting address 0.",
        },
    )
    g = f.group("replay_writes", {"alpha": 0.6, "epsilon": 1e-6}, "fifo replacement")
    add = {"op": "add"}

    def upd(indices: list[int], td: list[float]) -> dict:
        return {
            "op": "update",
            "indices": np.array(indices, dtype=np.int64),
            "td_errors": np.array(td, dtype=np.float64),
        }

    g.add(
        "first add gets 1; after an update to 5 the next add gets 5 + eps",
        ["FirstPriorityOne", "NewItemMaxPriority"],
        {"capacity": 4, "replacement": "fifo", "ops": [add, add, upd([0], [5.0]), add]},
    )
    g.add(
        "the maximum is historical: raised to 10, lowered to 0.1, new items still get 10 + eps",
        ["HistoricalMax", "NewItemMaxPriority", "Wraparound"],
        {
            "capacity": 3,
            "replacement": "fifo",
            "ops": [add, add, upd([0], [-10.0]), upd([0], [0.1]), add, add, add],
        },
    )
    g.add(
        "slot 1 updated twice in one batch (3 then 0.5)",
        ["RepeatedIndexUpdate", "NewItemMaxPriority"],
        {"capacity": 4, "replacement": "fifo", "ops": [add, add, upd([1, 1], [3.0, -0.5]), add]},
    )
    g.add(
        "five adds into three slots",
        ["Wraparound", "FirstPriorityOne"],
        {"capacity": 3, "replacement": "fifo", "ops": [add] * 5},
    )
    g2 = f.group("replay_writes", {"alpha": 0.6, "epsilon": 1e-6}, "per+smallest replacement")
    g2.add(
        "full buffer of 4 with priorities 3, 0.5, 2, 0.5: overwrites 1, then 3, then 2",
        ["SmallestReplacement", "TieLowestAddress", "NewItemMaxPriority"],
        {
            "capacity": 4,
            "replacement": "smallest",
            "ops": [add] * 4 + [upd([0, 1, 2, 3], [3.0, 0.5, -2.0, 0.5]), add, add, add, add],
        },
    )
    g2.add(
        "no updates: all priorities equal, address 0 keeps being overwritten",
        ["AllEqualPriorities", "TieLowestAddress"],
        {"capacity": 3, "replacement": "smallest", "ops": [add] * 6},
    )
    d = Draws(0x5EED0003)
    ops: list[dict] = [add] * 7
    for _ in range(12):
        idx = d.integers(0, 7, 3)
        ops.append(upd(idx.tolist(), d.normals(3).tolist()))
        ops.append(add)
    g2.add(
        "capacity 7, random updates between adds",
        ["SmallestReplacement", "NewItemMaxPriority", "HistoricalMax"],
        {"capacity": 7, "replacement": "smallest", "ops": ops},
    )
    return f
