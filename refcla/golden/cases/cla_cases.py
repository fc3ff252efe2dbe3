"""Generators of the CLA cases: Eq. (9) tables, Alg. 2 segmentation, Alg. 3 swaps, the
worked example, and lifetimes.

Conventions (``docs/decisions.md``): κ is the next address to write; the frozen region
is ``κ..κ+F-1 (mod N)`` with ``F = floor(N f + 0.5)``; segmentation ranks ``i = 0..n-1``;
ties sort oldest first; lists are oldest first from κ; a sample whose experience an
earlier swap of the same mini-batch moved acts where the experience now is.
"""

from __future__ import annotations

import math

import numpy as np

from refcla.golden.build import CaseFile, Draws

__all__ = [
    "build_segment_table",
    "build_segmentation",
    "build_classification_swap",
    "build_worked_example",
    "build_lifetimes",
]


# --------------------------------------------------------------------------- Eq. (9)


def _floor_margin(n: int, S: int, C: float) -> float:  # noqa: N803
    """Smallest distance of a non-zero S·F(i) to an integer (segment-boundary sensitivity)."""
    margin = math.inf
    for i in range(1, n):
        x = S * math.tanh(C * math.tan(0.5 * math.pi * i / n))
        for b in range(1, S):  # the boundaries between segments; S itself is capped
            margin = min(margin, abs(x - b))
    return margin


def build_segment_table() -> CaseFile:
    """F(i) of Eq. (9), the segment of every rank, and the segment sizes."""
    f = CaseFile(
        unit="segment_table",
        algorithm="imbalanced segmentation function",
        paper_ref=["Eq. (9)", "Fig. 2", "Alg. 2 l. 5"],
        description=(
            "F(i) = tanh(C tan(0.5 pi i / n)) for ranks i = 0..n-1 (ascending TD errors); rank "
            "i goes to segment min(S-1, floor(S F(i))); sizes counts the ranks per segment. "
            "Every case keeps each non-zero S F(i) at least 1e-9 away from an integer, so an "
            "ulp of difference in tan or tanh cannot move a rank across a boundary."
        ),
        notes={
            "RanksFromZero": "Ranks run over 0..n-1, so F(0) = 0 and the smallest TD error is "
            "always in segment 0; ranks over 1..n shift every boundary.",
            "ConcaveC": "C >= 1: F is concave, segments of small TD errors hold few ranks and "
            "those of large TD errors many (Fig. 2).",
            "SmallC": "C < 1: the curve rises slowly; the first segment is the largest.",
            "PaperSize": "Buffer sizes from the paper: 669 (IDP), 1000 (Fig. 1-2), 1200 (Fig. 4).",
            "PaperSegments": "S = 16 as in Sec. III-A.",
            "EmptySegments": "More segments than F can fill: some segments get no rank at all.",
            "TopSegmentCap": "S F(i) can reach S only in the limit; the cap min(S-1, .) must "
            "keep the last ranks in segment S-1.",
        },
    )
    g = f.group("segment_table")
    cases = [
        (10, 4, 1.0, ["RanksFromZero", "ConcaveC", "TopSegmentCap"], "the worked example's table"),
        (20, 4, 0.5, ["RanksFromZero", "SmallC"], "a slowly rising curve"),
        (32, 16, 1.0, ["EmptySegments", "PaperSegments", "ConcaveC"], "more segments than fit"),
        (100, 16, 2.0, ["ConcaveC", "PaperSegments", "TopSegmentCap"], "steep curve"),
        (669, 16, 1.0, ["PaperSize", "PaperSegments", "ConcaveC"], "IDP buffer size"),
        (1000, 16, 1.0, ["PaperSize", "PaperSegments", "ConcaveC"], "Fig. 2's N"),
        (1200, 16, 3.0, ["PaperSize", "PaperSegments", "ConcaveC", "EmptySegments"], "Fig. 4's N"),
    ]
    for n, S, C, flags, comment in cases:  # noqa: N806
        margin = _floor_margin(n, S, C)
        if margin < 1e-9:
            raise AssertionError(f"segment_table n={n} S={S} C={C}: margin {margin:g} too small")
        small = n <= 100  # larger tables: only the integer outputs, to keep the file small
        g.add(
            f"n = {n}, S = {S}, C = {C:g}: {comment}",
            flags,
            {"n": n, "n_segments": S, "C": C},
            atol=1e-15 if small else 0.0,
            rtol=1e-13 if small else 0.0,
            only=None if small else ("rank_segment", "sizes"),
        )
    return f


# --------------------------------------------------------------------------- Alg. 2


def build_segmentation() -> CaseFile:
    """Alg. 2: L_s, LB_s and List_s for given TD-error arrays."""
    f = CaseFile(
        unit="segmentation",
        algorithm="segmentation of the TD-error distribution",
        paper_ref=["Alg. 2", "Eq. (9)", "Sec. III-B"],
        description=(
            "td_abs[a] is |delta| of address a of a full buffer of N = len(td_abs) whose next "
            "write address is kappa. The n = max(1, floor(phi N + 0.5)) most recent addresses "
            "kappa-n..kappa-1 (mod N) are ranked ascending (ties: oldest first) and rank i goes "
            "to segment min(S-1, floor(S F(i))) of Eq. (9) with n ranks. LB_s is the smallest "
            "value of segment s; an empty segment takes the next one's LB (+inf at the top). "
            "The other N - n addresses go to the largest s with LB_s <= value (0 below LB_0). "
            "List_s is segment s's addresses in circular order from kappa, oldest first; "
            "lists concatenates List_0..List_{S-1}."
        ),
        notes={
            "Basic": "Distinct TD errors, phi = 1, kappa = 0 (the state when Alg. 1 l. 12 fires).",
            "KappaNotZero": "kappa != 0: age order is circular from kappa, not address order.",
            "TiesOldestFirst": "Equal TD errors: the stable sort keeps the older experience first.",
            "TieAcrossBoundary": "Equal TD errors straddle a segment boundary: rank, not value, "
            "decides, so equal values can sit in two segments.",
            "EmptySegment": "A segment gets no rank: its LB is the next segment's, so no value "
            "classifies into it.",
            "EmptyTopSegment": "The top segments get no rank: their LB is +inf.",
            "PhiBelowOne": "phi < 1: only the latest phi N experiences are ranked; the older ones "
            "are classified with the boundaries (lists scaled up by about 1/phi).",
            "PhiRounding": "phi N is not an integer: n = floor(phi N + 0.5).",
            "BelowLowestBound": "An older value below LB_0 goes to segment 0.",
            "WrappedWindow": "The window of recent addresses wraps past address 0.",
            "PaperSize": "N = 669, S = 16 (the IDP setting).",
        },
    )
    d = Draws(0x5EED0004)
    g = f.group("segment", {"C": 1.0}, "C = 1")

    def absn(n: int) -> np.ndarray:
        return np.abs(d.normals(n))

    g.add(
        "N = 16, S = 4, distinct values",
        ["Basic"],
        {"td_abs": absn(16), "kappa": 0, "phi": 1.0, "n_segments": 4},
    )
    g.add(
        "N = 16, S = 4, kappa = 5",
        ["KappaNotZero"],
        {"td_abs": absn(16), "kappa": 5, "phi": 1.0, "n_segments": 4},
    )
    vals = np.array([0.5, 0.25, 0.5, 0.25, 0.75, 0.5, 0.25, 0.5, 0.75, 0.25, 0.5, 0.5])
    g.add(
        "N = 12 with only three distinct values, kappa = 7: ties sorted oldest first",
        ["TiesOldestFirst", "TieAcrossBoundary", "KappaNotZero"],
        {"td_abs": vals, "kappa": 7, "phi": 1.0, "n_segments": 4},
    )
    g.add(
        "N = 20, S = 16: Eq. (9) leaves some segments empty",
        ["EmptySegment"],
        {"td_abs": absn(20), "kappa": 0, "phi": 1.0, "n_segments": 16},
    )
    vals = absn(16)
    vals[8] = 1e-9  # an old value below anything recent
    g.add(
        "N = 16, phi = 0.5, kappa = 0: the 8 older addresses are classified",
        ["PhiBelowOne", "BelowLowestBound"],
        {"td_abs": vals, "kappa": 0, "phi": 0.5, "n_segments": 4},
    )
    g.add(
        "N = 10, phi = 0.25: n = floor(2.5 + 0.5) = 3",
        ["PhiBelowOne", "PhiRounding"],
        {"td_abs": absn(10), "kappa": 0, "phi": 0.25, "n_segments": 4},
    )
    g.add(
        "N = 16, phi = 0.5, kappa = 3: recent addresses 11..15, 0..2",
        ["PhiBelowOne", "WrappedWindow", "KappaNotZero"],
        {"td_abs": absn(16), "kappa": 3, "phi": 0.5, "n_segments": 4},
    )
    g3 = f.group("segment", {"C": 0.1}, "C = 0.1: F stays below 1")
    g3.add(
        "N = 20, S = 16, C = 0.1: F(19) = 0.85, so segments 14 and 15 are empty",
        ["EmptySegment", "EmptyTopSegment"],
        {"td_abs": absn(20), "kappa": 0, "phi": 1.0, "n_segments": 16},
    )
    g2 = f.group("segment", {"C": 1.0, "n_segments": 16}, "the paper's S = 16")
    g2.add(
        "N = 669, S = 16, phi = 1",
        ["PaperSize"],
        {"td_abs": absn(669), "kappa": 0, "phi": 1.0},
    )
    g2.add(
        "N = 669, S = 16, phi = 0.3, kappa = 100",
        ["PaperSize", "PhiBelowOne", "PhiRounding", "KappaNotZero"],
        {"td_abs": absn(669), "kappa": 100, "phi": 0.3},
    )
    return f


# --------------------------------------------------------------------------- Alg. 3

_SWAP_NOTES = {
    "Basic": "A mini-batch with ordinary swaps.",
    "FrozenSkip": "S_Ptr_s points into the frozen region and steps over it (skips > 0).",
    "SampleFrozen": "The sample itself is frozen: the pointer advances but nothing is swapped.",
    "NoPartner": "Every member of List_s is frozen: full circle, addr_cla = -1, no swap.",
    "SelfSwap": "List_s[S_Ptr_s] is the sample's own address: the swap is the identity.",
    "InBatchMoved": "An earlier swap of the same mini-batch moved the experience a later "
    "sample refers to; the later sample acts where its experience now is (acted_at).",
    "DuplicateInBatch": "The same address is sampled twice in one mini-batch.",
    "PointerWraps": "S_Ptr_s reaches L_s and wraps to 0.",
    "Stream": "Several mini-batches in a row; kappa advances by one write between them.",
    "FrozenNone": "f = 0: no frozen region, the pointer never skips.",
    "FrozenAll": "f = 1: the whole buffer is frozen; nothing is ever swapped (plain PER).",
    "FrozenRounding": "N f is not an integer: F = floor(N f + 0.5) (decision C2; integer "
    "division, floor(N f), is the frozen_rounding convention).",
    "FrozenWraps": "The frozen region wraps past address N - 1.",
    "BelowLowestBound": "|delta| below LB_0 classifies into segment 0.",
    "OnBoundary": "|delta| equal to LB_s classifies into s (intervals are [LB_s, LB_{s+1})).",
    "EmptySegment": "An empty segment shares its LB with the next one and is never chosen.",
    "AboveTopBound": "|delta| above every boundary classifies into S - 1.",
    "PaperSize": "N = 669, S = 16, K = 64, f = 0.2.",
}


def _swap_inputs(seg: dict, N: int, f: float) -> dict:  # noqa: N803
    return {
        "capacity": N,
        "frozen_fraction": f,
        "lower_bounds": seg["lower_bounds"],
        "lengths": seg["lengths"],
        "lists": seg["lists"],
        "s_ptr": np.zeros(seg["lengths"].shape[0], dtype=np.int64),
        "contents": np.arange(N, dtype=np.int64),
    }


def _step(kappa: int, addresses: list[int], td_abs: list[float], writes=None) -> dict:
    return {
        "kappa": int(kappa),
        "writes": np.array(writes or [], dtype=np.int64).reshape(-1, 2),
        "addresses": np.array(addresses, dtype=np.int64),
        "td_abs": np.array(td_abs, dtype=np.float64),
    }


def _stream(d: Draws, N: int, K: int, n_steps: int, kappa0: int, td_scale: float) -> list[dict]:  # noqa: N803
    """Random mini-batches; before each one but the first, one write at κ advances κ."""
    steps = []
    kappa = kappa0
    label = N
    for k in range(n_steps):
        writes = []
        if k > 0:
            writes = [[kappa, label]]
            label += 1
            kappa = (kappa + 1) % N
        addrs = d.integers(0, N, K).tolist()
        td = (np.abs(d.normals(K)) * td_scale).tolist()
        steps.append(_step(kappa, addrs, td, writes))
    return steps


def build_classification_swap() -> CaseFile:
    """Alg. 3: the exact sequence of swaps, pointers and frozen skips."""
    f = CaseFile(
        unit="classification_swap",
        algorithm="classification and swap",
        paper_ref=["Alg. 3", "Alg. 1 l. 17", "Sec. II-B"],
        description=(
            "A fixed segmentation (lower_bounds, lengths, lists as in the segmentation unit), "
            "pointers s_ptr and labels contents[a] of the experience at address a, then a "
            "stream of steps: writes [address, label] are stored, then each sample of the "
            "mini-batch is classified by its updated |delta| and swapped as in Alg. 3, in "
            "order. The frozen region is kappa..kappa+F-1 (mod N), F = floor(N f + 0.5), with "
            "kappa the next write address."
        ),
        notes=dict(_SWAP_NOTES),
    )
    d = Draws(0x5EED0005)
    ref = f.reference
    g = f.group("classification_swap", comment="segmentations made by the segment method, C = 1")

    # N = 20, S = 4 segmentation at kappa = 0; three steps of K = 4.
    N, S = 20, 4  # noqa: N806
    seg = ref(
        "segment",
        {"td_abs": np.abs(d.normals(N)), "kappa": 0, "phi": 1.0, "n_segments": S, "C": 1.0},
    )
    base = _swap_inputs(seg, N, 0.2)
    g.add(
        "N = 20, S = 4, f = 0.2: three mini-batches of 4 right after segmentation",
        ["Basic", "FrozenSkip", "Stream", "SampleFrozen"],
        {
            **base,
            "steps": [_step(0, [0, 7, 12, 19], [0.3, 1.2, 0.05, 2.0])]
            + _stream(d, N, 4, 2, 0, 1.0)[1:],
        },
    )
    # In-batch moved experience: find sample 0's partner, then sample it as sample 1.
    lb = seg["lower_bounds"]
    top_td = float(lb[-1]) + 0.5
    probe = ref("classification_swap", {**base, "steps": [_step(0, [10], [top_td])]})
    partner = int(probe["steps"][0]["swaps"][0][1])
    g.add(
        "sample 1 refers to the address sample 0 just swapped with",
        ["InBatchMoved", "FrozenSkip", "AboveTopBound"],
        {**base, "steps": [_step(0, [10, partner, partner], [top_td, 0.01, top_td])]},
    )
    g.add(
        "the same address three times in one mini-batch",
        ["DuplicateInBatch", "InBatchMoved"],
        {**base, "steps": [_step(0, [15, 15, 15], [top_td, top_td, float(lb[0])])]},
    )
    # Self swap: the pointer's first unfrozen member is the sample itself.
    s_top = S - 1
    start = int(np.sum(seg["lengths"][:s_top]))
    members = seg["lists"][start : start + seg["lengths"][s_top]]
    first_free = next(int(a) for a in members if (a - 0) % N >= 4)
    g.add(
        "List_s[S_Ptr_s] is the sample's own address",
        ["SelfSwap", "FrozenSkip"],
        {**base, "steps": [_step(0, [first_free], [top_td])]},
    )
    g.add(
        "values below LB_0, exactly at each LB_s, and above the top",
        ["BelowLowestBound", "OnBoundary", "AboveTopBound"],
        {
            **base,
            "steps": [
                _step(0, [5, 6, 8, 9, 11, 13], [float(lb[0]) / 2, *[float(x) for x in lb], 1e6])
            ],
        },
    )
    # Pointer wrap-around: many samples of one segment.
    g.add(
        "ten samples of the smallest segment: S_Ptr_0 wraps",
        ["PointerWraps", "FrozenSkip", "SampleFrozen"],
        {**base, "steps": [_step(0, d.integers(0, N, 10).tolist(), [float(lb[0])] * 10)]},
    )
    # Frozen fractions 0 and 1 on the same stream.
    stream = _stream(d, N, 4, 3, 0, 1.0)
    g.add(
        "f = 0: no frozen region",
        ["FrozenNone", "Stream"],
        {**_swap_inputs(seg, N, 0.0), "steps": stream},
    )
    g.add(
        "f = 1: everything frozen",
        ["FrozenAll", "NoPartner", "Stream"],
        {**_swap_inputs(seg, N, 1.0), "steps": stream},
    )
    g.add(
        "f = 0.2 on the same stream",
        ["Stream", "FrozenSkip"],
        {**_swap_inputs(seg, N, 0.2), "steps": stream},
    )
    # N = 13, f = 0.2 -> F = 3; kappa near the end so the region wraps; an empty segment.
    N2 = 13  # noqa: N806
    seg2 = ref(
        "segment",
        {"td_abs": np.abs(d.normals(N2)), "kappa": 11, "phi": 1.0, "n_segments": 16, "C": 1.0},
    )
    empty = [s for s in range(16) if seg2["lengths"][s] == 0]
    assert empty, "expected an empty segment for N = 13, S = 16"
    lb2 = seg2["lower_bounds"]
    g.add(
        "N = 13, S = 16, f = 0.2 (F = 3), kappa = 11: the region 11, 12, 0 wraps",
        ["FrozenRounding", "FrozenWraps", "EmptySegment", "Stream", "SampleFrozen"],
        {
            **_swap_inputs(seg2, N2, 0.2),
            "steps": [
                _step(
                    11,
                    [11, 12, 0, 1, 5],
                    [float(lb2[empty[0]])] + [float(x) for x in np.abs(d.normals(4))],
                )
            ]
            + _stream(d, N2, 5, 3, 11, 1.0)[1:],
        },
    )
    # No partner: N = 10, S = 4 has a one-member segment; freeze it.
    N4 = 10  # noqa: N806
    seg4 = ref(
        "segment",
        {"td_abs": np.abs(d.normals(N4)), "kappa": 0, "phi": 1.0, "n_segments": 4, "C": 1.0},
    )
    s = int(np.nonzero(seg4["lengths"] == 1)[0][0])
    member = int(seg4["lists"][int(np.sum(seg4["lengths"][:s]))])
    kappa = (member - 1) % N4
    g.add(
        f"N = 10, S = 4, f = 0.2: the only member of List_{s} is frozen at kappa = {kappa}",
        ["NoPartner", "FrozenSkip"],
        {
            **_swap_inputs(seg4, N4, 0.2),
            "steps": [_step(kappa, [(kappa + 5) % N4], [float(seg4["lower_bounds"][s])])],
        },
    )
    g2 = f.group("classification_swap", comment="paper size")
    N3 = 669  # noqa: N806
    seg3 = ref(
        "segment",
        {"td_abs": np.abs(d.normals(N3)), "kappa": 0, "phi": 1.0, "n_segments": 16, "C": 1.0},
    )
    inputs3 = {**_swap_inputs(seg3, N3, 0.2), "steps": _stream(d, N3, 64, 5, 0, 1.0)}
    out = ref("classification_swap", inputs3)
    # Keep the file small: everything but the 669-long contents arrays of each step.
    for step in out["steps"]:
        del step["contents_before"], step["contents_after"]
    g2.add(
        "N = 669, S = 16, K = 64, f = 0.2: five mini-batches",
        ["PaperSize", "Stream", "FrozenSkip"],
        inputs3,
        expected=out,
    )
    return f


# --------------------------------------------------------------------------- worked example


def build_worked_example() -> CaseFile:
    """The spec's worked example: N = 10, S = 4, K = 2, F = 2."""
    f = CaseFile(
        unit="worked_example",
        algorithm="segmentation, then three classification-and-swap steps",
        paper_ref=["Alg. 1 l. 12", "Alg. 1 l. 17", "Alg. 2", "Alg. 3", "Eq. (9)"],
        description=(
            "N = 10 addresses hold experiences e0..e9 (label k = ek), written to addresses "
            "0..9; the write to address 9 (kappa == N - 1 in the paper's terms) triggers the "
            "segmentation with S = 4, C = 1, phi = 1, and the next write address is 0. Then "
            "three steps, each one mini-batch of K = 2 samples with their updated |delta|; "
            "before steps 2 and 3 a new experience (e10, e11) is written at kappa, which "
            "advances. The frozen region is F = floor(10 * 0.2 + 0.5) = 2 addresses from "
            "kappa. Every step reports the buffer before and after."
        ),
        notes={
            "WorkedExample": "The example of docs/spec.md, step by step.",
            "FrozenSkip": "S_Ptr_s steps over a frozen member.",
            "SampleFrozen": "The sample is in the frozen region: no swap.",
            "SelfSwap": "The partner is the sample itself.",
            "NoPartner": "Every member of the segment is frozen.",
            "PointerWraps": "S_Ptr_s wraps to 0.",
            "BelowLowestBound": "|delta| below LB_0 goes to segment 0.",
            "InBatchMoved": "The second sample's experience was moved by the first sample's swap.",
        },
    )
    td = np.array([0.9, 0.1, 0.5, 0.3, 0.7, 0.2, 0.8, 0.4, 0.6, 1.0])
    g = f.group("segment", {"n_segments": 4, "C": 1.0, "phi": 1.0}, "Alg. 2 at kappa = 0")
    seg = g.add(
        "segmentation of e0..e9 with |delta| 0.9 0.1 0.5 0.3 0.7 0.2 0.8 0.4 0.6 1.0",
        ["WorkedExample"],
        {"td_abs": td, "kappa": 0},
    )
    g2 = f.group(
        "classification_swap", {"capacity": 10, "frozen_fraction": 0.2}, "Alg. 3, three steps"
    )
    steps = [
        _step(0, [8, 1], [0.95, 0.15]),
        _step(1, [3, 7], [0.45, 0.55], writes=[[0, 10]]),
        _step(2, [4, 1], [0.05, 0.65], writes=[[1, 11]]),
    ]
    inputs = _swap_inputs(seg, 10, 0.2)
    del inputs["capacity"], inputs["frozen_fraction"]
    g2.add(
        "step 1 (kappa 0): e8 skips frozen e0 and swaps with e4; e1 is frozen. "
        "step 2 (kappa 1): e3 is its own partner; e7's segment {2} is frozen. "
        "step 3 (kappa 2): e8 (now at 4) swaps with e11 at 1; the second sample drew e11 at 1, "
        "which has moved to 4, and swaps on with e6 at 6",
        [
            "WorkedExample",
            "FrozenSkip",
            "SampleFrozen",
            "SelfSwap",
            "NoPartner",
            "PointerWraps",
            "BelowLowestBound",
            "InBatchMoved",
        ],
        {**inputs, "steps": steps},
    )
    return f


# --------------------------------------------------------------------------- lifetimes


def build_lifetimes() -> CaseFile:
    """Lifetimes from scripted writes and swaps (Fig. 5)."""
    f = CaseFile(
        unit="lifetimes",
        algorithm="experience lifetimes under FIFO writes and swaps",
        paper_ref=["Fig. 5", "Alg. 3", "Sec. II-B"],
        description=(
            "The k-th write (step k, from 0) stores a new experience; overwriting one records "
            "its lifetime = step - birth, its birth, the overwrite step and the number of swaps "
            "it took part in. A swap pair moves birth and swap count with the experience and "
            "counts one swap for each side; a pair a == b does nothing. Pairs apply in order."
        ),
        notes={
            "FifoLifetimeN": "FIFO writes without swaps: every lifetime is N.",
            "NoRecordBeforeFull": "Writes into empty slots record nothing.",
            "SwapMovesBirth": "The birth step moves with the experience: a swap lengthens one "
            "lifetime and shortens the other.",
            "SwapCount": "Each swap counts once for both experiences.",
            "IdentitySwap": "A pair a == b is not a swap.",
            "OrderedPairs": "Pairs in one call apply in order: (0,1) then (1,2) is a rotation.",
            "RandomScript": "A longer random script of FIFO writes and swaps.",
        },
    )
    g = f.group("lifetimes")

    def w(a: int) -> dict:
        return {"op": "write", "address": a}

    def sw(a: list[int], b: list[int]) -> dict:
        return {"op": "swap", "a": np.array(a, dtype=np.int64), "b": np.array(b, dtype=np.int64)}

    g.add(
        "capacity 4, ten FIFO writes",
        ["FifoLifetimeN", "NoRecordBeforeFull"],
        {"capacity": 4, "ops": [w(k % 4) for k in range(10)]},
    )
    g.add(
        "a swap of slots 0 and 2 after the buffer fills",
        ["SwapMovesBirth", "SwapCount"],
        {"capacity": 4, "ops": [w(0), w(1), w(2), w(3), sw([0], [2]), w(0), w(1), w(2), w(3)]},
    )
    g.add(
        "identity pairs and repeated swaps of one pair",
        ["IdentitySwap", "SwapCount", "NoRecordBeforeFull"],
        {
            "capacity": 3,
            "ops": [w(0), w(1), sw([1, 0], [1, 1]), w(2), sw([0, 0], [2, 2]), w(0), w(1), w(2)],
        },
    )
    g.add(
        "pairs (0,1), (1,2) in one call",
        ["OrderedPairs", "SwapMovesBirth"],
        {"capacity": 3, "ops": [w(0), w(1), w(2), sw([0, 1], [1, 2]), w(0), w(1), w(2)]},
    )
    d = Draws(0x5EED0006)
    ops: list[dict] = []
    for k in range(40):
        ops.append(w(k % 7))
        if k >= 7 and d.uniform() < 0.5:
            m = int(1 + d.u64() % 3)
            ops.append(sw(d.integers(0, 7, m).tolist(), d.integers(0, 7, m).tolist()))
    g.add(
        "capacity 7, 40 writes with random swaps",
        ["RandomScript", "SwapMovesBirth"],
        {"capacity": 7, "ops": ops},
    )
    return f
