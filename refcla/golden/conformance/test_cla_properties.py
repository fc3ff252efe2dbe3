"""Properties of the segmentation (Alg. 2, Eq. (9)), classification and swap (Alg. 3)
and lifetimes.

Conventions checked (``docs/decisions.md``): κ is the next write address; the frozen
region is ``κ..κ+F-1 (mod N)`` with ``F = floor(N f + 0.5)``; ranks run over 0..n-1 with
ties oldest first; ``List_s`` is oldest first from κ; a sample whose experience an
earlier swap of its mini-batch moved acts where the experience now is.

The swap property draws only segmentations Alg. 2 can produce: segment 0 is never
empty, an empty segment takes the next one's LB and an empty top segment +inf.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from refcla.golden.conformance._support import absent, call, floats, ints


def _eq9_segment(i: int, n: int, S: int, C: float) -> tuple[int, float]:  # noqa: N803
    x = S * math.tanh(C * math.tan(0.5 * math.pi * i / n))
    margin = min((abs(x - b) for b in range(1, S)), default=math.inf) if i else math.inf
    return min(S - 1, int(math.floor(x))), margin


def _classify(value: float, lb: np.ndarray) -> int:
    s = 0
    for k in range(lb.size):
        if lb[k] <= value:
            s = k
    return s


@st.composite
def segment_inputs(draw: st.DrawFn) -> dict:
    N = draw(st.integers(1, 60))  # noqa: N806
    grid = draw(st.sampled_from([4, 64, 10**6]))  # coarse grids make ties
    td = draw(st.lists(st.integers(0, grid), min_size=N, max_size=N))
    return {
        "td_abs": floats(td) / grid,
        "kappa": draw(st.integers(0, N - 1)),
        "phi": draw(st.sampled_from([1.0, 1.0, 0.5, 0.3, 0.05])),
        "n_segments": draw(st.integers(1, 16)),
        "C": draw(st.sampled_from([0.5, 1.0, 2.0])),
    }


@given(segment_inputs())
def test_segmentation_partitions_the_buffer_as_alg2(adapter, inp):
    """Lists partition the addresses, oldest first from κ; ranks of the φN most recent
    follow Eq. (9) (ties oldest first); LB_s is each segment's smallest value; older
    addresses classify by the boundaries."""
    out = call(adapter, "segment", **inp)
    td, kappa, S, C = inp["td_abs"], inp["kappa"], inp["n_segments"], inp["C"]  # noqa: N806
    N = td.size  # noqa: N806
    n = max(1, int(math.floor(inp["phi"] * N + 0.5)))
    assert int(out["n_fresh"]) == n
    lengths, lists, seg_of = ints(out["lengths"]), ints(out["lists"]), ints(out["segment_of"])
    lb = floats(out["lower_bounds"])
    assert lengths.shape == (S,) and lb.shape == (S,)
    assert lengths.sum() == N
    np.testing.assert_array_equal(np.sort(lists), np.arange(N))
    assert np.all(lb[1:] >= lb[:-1]), f"LB must not decrease: {lb}"
    start = 0
    for s in range(S):
        members = lists[start : start + lengths[s]]
        start += lengths[s]
        assert np.all(seg_of[members] == s)
        age = (members - kappa) % N
        assert np.all(np.diff(age) > 0), f"List_{s} = {members} is not oldest first from κ"
    # Eq. (9) on the ranks of the fresh window, oldest first among equals.
    fresh = [(kappa - n + j) % N for j in range(n)]
    order = sorted(range(n), key=lambda j: (td[fresh[j]], j))
    for rank, j in enumerate(order):
        s, margin = _eq9_segment(rank, n, S, C)
        assume(margin > 1e-9)
        assert seg_of[fresh[j]] == s, f"rank {rank} (address {fresh[j]}) not in segment {s}"
    for s in range(S):
        vals = [td[a] for a in fresh if seg_of[a] == s]
        if vals:
            assert lb[s] == min(vals)
        else:
            assert lb[s] == (lb[s + 1] if s + 1 < S else math.inf)
    fresh_set = set(fresh)
    for a in range(N):
        if a not in fresh_set:
            assert seg_of[a] == _classify(td[a], lb), f"older address {a} misclassified"


@st.composite
def swap_inputs(draw: st.DrawFn) -> dict:
    N = draw(st.integers(1, 40))  # noqa: N806
    S = draw(st.integers(1, 6))  # noqa: N806
    seg_of = draw(st.lists(st.integers(0, S - 1), min_size=N, max_size=N))
    # Only states Alg. 2 can produce (decision X7): rank 0 has F(0) = 0, so the smallest
    # fresh value is always in segment 0 and segment 0 is never empty. A value below
    # LB_0 then classifies to a segment that has members (C7).
    if 0 not in seg_of:
        seg_of[draw(st.integers(0, N - 1))] = 0
    kappa0 = draw(st.integers(0, N - 1))
    order = [(kappa0 + j) % N for j in range(N)]  # oldest first from κ, as Alg. 2 leaves it
    lists = [a for s in range(S) for a in order if seg_of[a] == s]
    lengths = [seg_of.count(s) for s in range(S)]
    bounds = sorted(draw(st.lists(st.integers(0, 40), min_size=S, max_size=S)))
    lb = [float(b) / 8 for b in bounds]
    if lengths[S - 1] == 0:
        lb[S - 1] = math.inf
    for s in range(S - 2, -1, -1):  # an empty segment takes the next one's LB
        if lengths[s] == 0:
            lb[s] = lb[s + 1]
    steps = []
    kappa = kappa0
    label = N
    for k in range(draw(st.integers(1, 4))):
        writes = []
        if k and draw(st.booleans()):
            writes = [[kappa, label]]
            label += 1
            kappa = (kappa + 1) % N
        K = draw(st.integers(1, 8))  # noqa: N806
        addrs = draw(st.lists(st.integers(0, N - 1), min_size=K, max_size=K))
        td = draw(st.lists(st.integers(0, 48), min_size=K, max_size=K))
        steps.append(
            {
                "kappa": kappa,
                "writes": ints(writes).reshape(-1, 2),
                "addresses": ints(addrs),
                "td_abs": floats(td) / 8,
            }
        )
    return {
        "capacity": N,
        "frozen_fraction": draw(st.sampled_from([0.0, 0.2, 0.2, 0.5, 1.0])),
        "lower_bounds": floats(lb),
        "lengths": ints(lengths),
        "lists": ints(lists),
        "s_ptr": np.zeros(S, dtype=np.int64),
        "contents": np.arange(N, dtype=np.int64),
        "steps": steps,
    }


@given(swap_inputs())
def test_swaps_respect_the_frozen_region_and_conserve_the_buffer(adapter, inp):
    """No swap touches κ..κ+F-1; each swap exchanges the sample (where its experience is
    now) with a member of its class's list; contents move exactly by the swaps; pointers
    advance by skips + 1 per sample."""
    out = call(adapter, "classification_swap", **inp)
    gone = absent(adapter, "classification_swap")
    N = inp["capacity"]  # noqa: N806
    F = int(math.floor(N * inp["frozen_fraction"] + 0.5))  # noqa: N806
    assert int(out["frozen_length"]) == F
    lengths, lists, lb = inp["lengths"], inp["lists"], inp["lower_bounds"]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    contents = inp["contents"].copy()
    ptr = inp["s_ptr"].copy()
    assert len(out["steps"]) == len(inp["steps"])
    for step, res in zip(inp["steps"], out["steps"], strict=True):
        for a, label in step["writes"]:
            contents[a] = label
        if "steps.contents_before" not in gone:
            np.testing.assert_array_equal(ints(res["contents_before"]), contents)
        kappa = step["kappa"]
        frozen = {(kappa + j) % N for j in range(F)}
        classes, skips = ints(res["classes"]), ints(res["skips"])
        acted, outcomes = ints(res["acted_at"]), list(res["outcomes"])
        swaps = ints(res["swaps"]).reshape(-1, 2)
        labels = [int(contents[a]) for a in step["addresses"]]
        n_swap = 0
        for i, value in enumerate(step["td_abs"]):
            s = _classify(value, lb)
            assert classes[i] == s, f"sample {i}: |delta| {value} classified {classes[i]}, not {s}"
            where = int(np.nonzero(contents == labels[i])[0][0])
            assert acted[i] == where, f"sample {i} must act where its experience is ({where})"
            members = lists[starts[s] : starts[s] + lengths[s]]
            if lengths[s]:
                ptr[s] = (ptr[s] + skips[i] + 1) % lengths[s]
            if F == 0:
                assert skips[i] == 0
            if outcomes[i] == "swapped":
                a, b = swaps[n_swap]
                n_swap += 1
                assert a == where and b in members and a != b
                assert a not in frozen and b not in frozen, f"swap ({a}, {b}) touches {frozen}"
                contents[a], contents[b] = contents[b], contents[a]
            elif outcomes[i] == "sample_frozen":
                assert where in frozen
            elif outcomes[i] == "no_partner":
                assert all(int(m) in frozen for m in members)
            else:
                assert outcomes[i] == "self", f"unknown outcome {outcomes[i]!r}"
                assert where in members and where not in frozen
        assert n_swap == swaps.shape[0]
        if F >= N:
            assert n_swap == 0
        if "steps.contents_after" not in gone:
            np.testing.assert_array_equal(ints(res["contents_after"]), contents)
            assert sorted(contents.tolist()) == sorted(ints(res["contents_after"]).tolist())
        if "steps.s_ptr" not in gone:
            np.testing.assert_array_equal(ints(res["s_ptr"]), ptr)


@st.composite
def lifetime_scripts(draw: st.DrawFn) -> tuple[int, list]:
    N = draw(st.integers(1, 8))  # noqa: N806
    ops: list = []
    for k in range(draw(st.integers(1, 40))):
        ops.append({"op": "write", "address": k % N})
        if draw(st.booleans()):
            m = draw(st.integers(1, 3))
            a = draw(st.lists(st.integers(0, N - 1), min_size=m, max_size=m))
            b = draw(st.lists(st.integers(0, N - 1), min_size=m, max_size=m))
            ops.append({"op": "swap", "a": ints(a), "b": ints(b)})
    return N, ops


@given(lifetime_scripts())
def test_lifetimes_follow_the_experience(adapter, script):
    """Birth and swap count move with the experience; overwriting records lifetime =
    step - birth; without swaps every lifetime is N."""
    N, ops = script  # noqa: N806
    out = call(adapter, "lifetimes", capacity=N, ops=ops)
    birth = [-1] * N
    swaps = [0] * N
    rec: dict[str, list[int]] = {
        "lifetimes": [],
        "births": [],
        "overwrite_steps": [],
        "swap_counts": [],
    }
    step = 0
    any_swap = False
    for op in ops:
        if op["op"] == "write":
            a = op["address"]
            if birth[a] >= 0:
                rec["lifetimes"].append(step - birth[a])
                rec["births"].append(birth[a])
                rec["overwrite_steps"].append(step)
                rec["swap_counts"].append(swaps[a])
            birth[a], swaps[a] = step, 0
            step += 1
        else:
            for a, b in zip(op["a"], op["b"], strict=True):
                if a != b:
                    any_swap = True
                    birth[a], birth[b] = birth[b], birth[a]
                    swaps[a], swaps[b] = swaps[b] + 1, swaps[a] + 1
    for key, values in rec.items():
        np.testing.assert_array_equal(ints(out[key]).reshape(-1), values, err_msg=key)
    np.testing.assert_array_equal(ints(out["birth"]), birth)
    np.testing.assert_array_equal(ints(out["swaps"]), swaps)
    if not any_swap:
        assert all(x == N for x in rec["lifetimes"])
