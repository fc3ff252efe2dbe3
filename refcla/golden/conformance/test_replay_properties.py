"""Properties of the sum tree, stratified sampling, β and new-item priorities.

Each property draws inputs with Hypothesis, calls the adapter, and checks the outputs
against an invariant or a few-line oracle written here (not against refcla's numbers).
Masses in the sum-tree properties are multiples of 1/8, so every prefix sum is exact.

Inputs are drawn inside each property (``st.data()``) from what the adapter's declared
capabilities allow: a FIFO-only port runs the replacement property on FIFO scripts, a
batch-only port the sampling property with ``weight_norm="batch"``. An output the port
declares absent is not checked; ``leaf_masses`` (p^α) stand in for ``priorities``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.golden.conformance._support import absent, allowed, call, capabilities, floats, ints

EPS = 1e-6


@st.composite
def dyadic_leaves(draw: st.DrawFn) -> tuple[int, np.ndarray]:
    cap = draw(st.integers(1, 70))
    k = draw(st.lists(st.integers(0, 16), min_size=cap, max_size=cap))
    if not any(k):
        k[draw(st.integers(0, cap - 1))] = 1
    return cap, np.array(k, dtype=np.float64) / 8.0


@given(dyadic_leaves(), st.lists(st.floats(0.0, 1.0, exclude_max=True), max_size=12))
def test_find_returns_the_positive_leaf_whose_interval_holds_the_query(adapter, leaves, fracs):
    """Every query lands in its leaf's [lo, hi), never on a zero leaf; the last positive
    leaf is reachable (a query at total - ulp always lands on it)."""
    cap, vals = leaves
    total = float(vals.sum())
    queries = [f * total for f in fracs] + [math.nextafter(total, 0.0), 0.0]
    out = call(
        adapter,
        "sumtree",
        capacity=cap,
        set_indices=np.arange(cap),
        set_values=vals,
        queries=floats(queries),
    )
    assert float(out["total"]) == total
    np.testing.assert_array_equal(floats(out["leaves"]), vals)
    cum = np.concatenate([[0.0], np.cumsum(vals)])
    idx = ints(out["indices"])
    assert idx.shape == (len(queries),)
    for q, j in zip(queries, idx, strict=True):
        assert 0 <= j < cap, f"query {q} returned {j} outside [0, {cap})"
        assert vals[j] > 0.0, f"query {q} returned zero leaf {j}"
        assert cum[j] <= q < cum[j + 1], f"query {q} not in leaf {j}'s [{cum[j]}, {cum[j + 1]})"
    last = int(np.nonzero(vals)[0][-1])
    assert idx[-2] == last, f"total - ulp returned {idx[-2]}, not the last positive leaf {last}"


@given(st.integers(1, 20), st.data())
def test_a_repeated_set_keeps_the_last_value(adapter, cap, data):
    """Sets apply in order: the last value set at an index wins."""
    n = data.draw(st.integers(1, 3 * cap))
    idx = data.draw(st.lists(st.integers(0, cap - 1), min_size=n, max_size=n))
    vals = data.draw(st.lists(st.integers(1, 9), min_size=n, max_size=n))
    out = call(
        adapter,
        "sumtree",
        capacity=cap,
        set_indices=ints(idx),
        set_values=floats(vals) / 4.0,
        queries=floats([0.0]),
    )
    expect = np.zeros(cap)
    for i, v in zip(idx, vals, strict=True):
        expect[i] = v / 4.0
    np.testing.assert_array_equal(floats(out["leaves"]), expect)
    assert float(out["total"]) == float(expect.sum())


def _masses(priorities: np.ndarray, alpha: float) -> np.ndarray:
    return priorities**alpha


ALPHAS = [0.0, 0.3, 0.6, 1.0]


@st.composite
def sampling_inputs(draw: st.DrawFn, norms: list[str], alphas: list[float]) -> dict:
    n = draw(st.integers(1, 40))
    td = draw(st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=n, max_size=n))
    K = draw(st.integers(1, 16))  # noqa: N806
    u = draw(st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=K, max_size=K))
    return {
        "capacity": n + draw(st.integers(0, 9)),
        "alpha": draw(st.sampled_from(alphas)),
        "epsilon": EPS,
        "td_errors": floats(td),
        "uniforms": floats(u),
        "beta": draw(st.floats(0.0, 1.0)),
        "weight_norm": draw(st.sampled_from(norms)),
    }


def _leaf_masses(out: dict, alpha: float) -> np.ndarray:
    """m = p^α from ``priorities``, or the port's own ``leaf_masses``."""
    if "priorities" in out:
        return floats(out["priorities"]) ** alpha
    assert "leaf_masses" in out, "neither priorities nor leaf_masses returned"
    return floats(out["leaf_masses"])


def _stratified(adapter: object) -> bool:
    caps = capabilities(adapter)
    return caps.feature("sampler") == "stratified" and caps.feature("injectable_randomness")


@given(data=st.data())
def test_stratified_sampling_draws_one_leaf_per_stratum_with_eq8_weights(adapter, data):
    """Query k = (k + u_k) total / K lies in leaf j_k's interval; P(j) = m_j / total;
    weights are (m_j / m_min)^(-beta) with m = p^alpha, the largest being 1 (batch) or
    at most 1 (global). An i.i.d. sampler (or one with its own randomness) is checked on
    the indices it returns: inside the filled part, P and the weights of those indices."""
    method = "stratified_sample"
    norms = allowed(adapter, method, "weight_norm", ["batch", "global"])
    alphas = allowed(adapter, method, "alpha", ALPHAS)
    inp = data.draw(sampling_inputs(norms, alphas))
    out = call(adapter, method, **inp)
    gone = absent(adapter, method)
    td = inp["td_errors"]
    n = td.size
    m = _leaf_masses(out, inp["alpha"])
    np.testing.assert_allclose(m, (np.abs(td) + EPS) ** inp["alpha"], rtol=1e-12)
    total = float(m.sum())
    cum = np.concatenate([[0.0], np.cumsum(m)])
    if "indices" in gone:
        return
    idx = ints(out["indices"])
    K = inp["uniforms"].size  # noqa: N806
    assert idx.shape == (K,)
    assert np.all((idx >= 0) & (idx < n)), f"indices {idx} outside the filled part [0, {n})"
    if _stratified(adapter):
        assert np.all(np.diff(idx) >= 0), f"stratified indices must not decrease: {idx}"
        slack = 1e-9 * total
        for k in range(K):
            q = (k + inp["uniforms"][k]) * total / K
            j = idx[k]
            assert cum[j] - slack <= q <= cum[j + 1] + slack, f"stratum {k}: q={q} not in {j}"
    if "probabilities" not in gone:
        np.testing.assert_allclose(floats(out["probabilities"]), m[idx] / total, rtol=1e-9)
    if "weights" not in gone:
        m_min = m[idx].min() if inp["weight_norm"] == "batch" else m.min()
        w = floats(out["weights"])
        np.testing.assert_allclose(w, (m[idx] / m_min) ** (-inp["beta"]), rtol=1e-9)
        assert np.all(w <= 1.0 + 1e-12)
        if inp["weight_norm"] == "batch":
            assert abs(w.max() - 1.0) <= 1e-12


@given(st.lists(st.floats(0.0, 4.0), min_size=1, max_size=24), st.data())
def test_sampling_distribution_matches_eq7(adapter, td, data):
    """With M strata and u = 1/2 the count of each slot is M P(j) within one: the
    stratified sampler reproduces Eq. (7), the last slot included."""
    method = "stratified_sample"
    if not _stratified(adapter) or "indices" in absent(adapter, method):
        pytest.skip("needs a stratified sampler that takes its uniforms as input")
    alpha = data.draw(st.sampled_from(allowed(adapter, method, "alpha", [0.6, 1.0])))
    norm = allowed(adapter, method, "weight_norm", ["batch", "global"])[0]
    M = 512  # noqa: N806
    out = call(
        adapter,
        method,
        capacity=len(td),
        alpha=alpha,
        epsilon=EPS,
        td_errors=floats(td),
        uniforms=np.full(M, 0.5),
        beta=0.4,
        weight_norm=norm,
    )
    p = np.abs(floats(td)) + EPS
    P = p**alpha / np.sum(p**alpha)  # noqa: N806
    counts = np.bincount(ints(out["indices"]), minlength=len(td))
    assert counts.shape == (len(td),)
    assert np.all(np.abs(counts - M * P) <= 1.0 + 1e-6), f"counts {counts} vs M P {M * P}"


@given(st.floats(0.0, 1.0), st.floats(0.0, 1e-3), st.data())
def test_beta_is_capped_and_starts_at_start(adapter, start, increment, data):
    """beta(0) = start, beta(n) = min(end, start + increment n), never above end."""
    end = data.draw(st.floats(start, 1.0))
    n = ints(sorted(data.draw(st.lists(st.integers(0, 10**6), min_size=1, max_size=8))))
    out = floats(
        call(adapter, "beta_schedule", start=start, increment=increment, end=end, n_batches=n)[
            "beta"
        ]
    )
    np.testing.assert_allclose(out, np.minimum(end, start + increment * n), rtol=1e-14, atol=0)
    assert np.all(out <= end)
    assert np.all(np.diff(out) >= 0)


@st.composite
def scripts(draw: st.DrawFn) -> tuple[int, list]:
    cap = draw(st.integers(1, 8))
    ops: list = []
    size = 0
    for _ in range(draw(st.integers(1, 25))):
        if size and draw(st.booleans()):
            k = draw(st.integers(1, 3))
            idx = draw(st.lists(st.integers(0, size - 1), min_size=k, max_size=k))
            td = draw(st.lists(st.integers(-20, 20), min_size=k, max_size=k))
            ops.append({"op": "update", "indices": ints(idx), "td_errors": floats(td) / 4.0})
        else:
            ops.append({"op": "add"})
            size = min(cap, size + 1)
    return cap, ops


@given(scripts(), st.data())
def test_new_items_get_the_historical_max_priority(adapter, script, data):
    """A new item gets max of 1 and every priority ever assigned; fifo writes circularly,
    smallest overwrites the smallest priority (lowest address on ties) once full. Only
    the replacement modes the adapter declares are drawn."""
    cap, ops = script
    method = "replay_writes"
    replacement = data.draw(
        st.sampled_from(allowed(adapter, method, "replacement", ["fifo", "smallest"]))
    )
    alpha = allowed(adapter, method, "alpha", [0.6, 0.5, 1.0])[0]
    out = call(
        adapter,
        method,
        capacity=cap,
        alpha=alpha,
        epsilon=EPS,
        replacement=replacement,
        ops=ops,
    )
    gone = absent(adapter, method)
    p: list[float] = []
    top = 1.0
    written = []
    for op in ops:
        if op["op"] == "update":
            for i, d in zip(op["indices"], op["td_errors"], strict=True):
                p[i] = abs(d) + EPS
                top = max(top, p[i])
            continue
        if len(p) < cap:
            addr = len(p)
            p.append(top)
        elif replacement == "fifo":
            addr = len(written) % cap
        else:
            addr = int(np.argmin(p))  # first minimum: lowest address on ties
        p[addr] = top
        written.append(addr)
    if "addresses" not in gone:
        np.testing.assert_array_equal(ints(out["addresses"]), written)
    if "priorities" not in gone:
        if "priorities" in out:
            np.testing.assert_array_equal(floats(out["priorities"]), p)
        else:
            np.testing.assert_allclose(_leaf_masses(out, alpha), floats(p) ** alpha, rtol=1e-15)
    if "max_priority" not in gone:
        if "max_priority" in out or "max_leaf_mass" not in out:
            assert float(out["max_priority"]) == top
        else:
            assert math.isclose(float(out["max_leaf_mass"]), top**alpha, rel_tol=1e-15)
