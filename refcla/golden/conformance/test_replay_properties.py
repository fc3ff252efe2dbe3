"""Properties of the sum tree, stratified sampling, β and new-item priorities.

Each property draws inputs with Hypothesis, calls the adapter, and checks the outputs
against an invariant or a few-line oracle written here (not against refcla's numbers).
Masses in the sum-tree properties are multiples of 1/8, so every prefix sum is exact.

Inputs are drawn inside each property (``st.data()``) from what the adapter's declared
capabilities allow: a FIFO-only port runs the replacement property on FIFO scripts, a
batch-only port the sampling property with ``weight_norm="batch"``, and ε is the one the
port declares (decision PK7). An output the port declares absent is not checked;
``leaf_masses`` (p^α) stand in for ``priorities``. A port that declares precision float32
is held to the float32 bounds of :func:`refcla.golden.precision.sampling_errors`.

A property whose oracle depends on a named convention (the new-item priority: R4's
``max_priority`` and ``p1``) is tried under the other values when it fails; a port that
passes under one is reported *xfail* with ``convention: ... passes under NAME=VALUE``,
as ``refcla golden check`` reports it (decision PK8).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.golden.conformance._support import absent, allowed, call, capabilities, floats, ints

EPS = 1e-6


def _eps(adapter: object, method: str) -> float:
    """ε for ``method``: refcla's 1e-6 unless the adapter declares another (PK7)."""
    return capabilities(adapter).pick(method, "epsilon", EPS)


def _rtol(adapter: object, exact: float, p: np.ndarray, alpha: float, beta: float = 0.0) -> dict:
    """Relative tolerances of the masses and weights: ``exact`` for a float64 port, the
    float32 bounds for a port that declares precision float32."""
    if capabilities(adapter).feature("precision") != "float32":
        return {"m": exact, "w": exact, "p": exact}
    from refcla.golden.precision import sampling_errors, with_margin

    e = sampling_errors(np.asarray(p, dtype=np.float64), alpha, beta, max(2, p.size))
    return {k: max(exact, with_margin(e[k])) for k in ("m", "w", "p")}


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
    lo_hi = capabilities(adapter).feature("interval") == "(lo, hi]"  # declared (PK2)
    first = int(np.nonzero(vals)[0][0])
    for q, j in zip(queries, idx, strict=True):
        assert 0 <= j < cap, f"query {q} returned {j} outside [0, {cap})"
        assert vals[j] > 0.0, f"query {q} returned zero leaf {j}"
        if lo_hi:
            ok = cum[j] < q <= cum[j + 1] or (q <= 0 and j == first)
            assert ok, f"query {q} not in leaf {j}'s declared ({cum[j]}, {cum[j + 1]}]"
        else:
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
def sampling_inputs(
    draw: st.DrawFn, norms: list[str], alphas: list[float], eps: float = EPS
) -> dict:
    n = draw(st.integers(1, 40))
    td = draw(st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=n, max_size=n))
    K = draw(st.integers(1, 16))  # noqa: N806
    u = draw(st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=K, max_size=K))
    return {
        "capacity": n + draw(st.integers(0, 9)),
        "alpha": draw(st.sampled_from(alphas)),
        "epsilon": eps,
        "td_errors": floats(td),
        "uniforms": floats(u),
        "beta": draw(st.floats(0.0, 1.0)),
        "weight_norm": draw(st.sampled_from(norms)),
    }


def _leaf_masses(out: dict, alpha: float, gone: dict | None = None) -> np.ndarray | None:
    """m = p^α from ``priorities``, or the port's own ``leaf_masses``; ``None`` when the
    port declares ``priorities`` absent and sends no masses (nothing to check)."""
    if "priorities" in out:
        return floats(out["priorities"]) ** alpha
    if "leaf_masses" not in out and "priorities" in (gone or {}):
        return None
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
    eps = _eps(adapter, method)
    inp = data.draw(sampling_inputs(norms, alphas, eps))
    out = call(adapter, method, **inp)
    gone = absent(adapter, method)
    td = inp["td_errors"]
    n = td.size
    p = np.abs(td) + eps
    tol = _rtol(adapter, 1e-12, p, inp["alpha"], inp["beta"])
    exact = p ** inp["alpha"]
    m = _leaf_masses(out, inp["alpha"], gone)
    if m is None:  # priorities declared absent: the oracle's masses
        m = exact
    np.testing.assert_allclose(m, exact, rtol=tol["m"])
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
        m_min = exact[idx].min() if inp["weight_norm"] == "batch" else exact.min()
        w = np.asarray(out["weights"])
        if capabilities(adapter).feature("precision") == "float64" and w.dtype.kind == "f":
            assert w.dtype.itemsize >= 8, (
                f"weights returned as {w.dtype}: the port declares float64 (PK5)"
            )
        w = floats(w)
        wtol = max(1e-9, tol["w"])
        np.testing.assert_allclose(w, (exact[idx] / m_min) ** (-inp["beta"]), rtol=wtol)
        assert np.all(w <= 1.0 + max(1e-12, wtol))
        if inp["weight_norm"] == "batch":
            assert abs(w.max() - 1.0) <= max(1e-12, wtol)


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


def _writes_oracle(cap: int, ops: list, replacement: str, eps: float, setting: dict) -> tuple:
    """Addresses, priorities and the running maximum of a script under a setting of the
    conventions ``max_priority`` and ``p1`` (docs/cross-check.md, Conventions)."""
    p: list[float] = []
    p1 = 1.0 + eps if setting["p1"] == "1+eps" else 1.0
    top = p1
    written = []
    for op in ops:
        if op["op"] == "update":
            for i, d in zip(op["indices"], op["td_errors"], strict=True):
                p[i] = abs(d) + eps
                top = max(top, p[i])
            continue
        new = top if setting["max_priority"] == "historical" else (max(p) if p else p1)
        if len(p) < cap:
            addr = len(p)
            p.append(new)
        elif replacement == "fifo":
            addr = len(written) % cap
        else:
            addr = int(np.argmin(p))  # first minimum: lowest address on ties
        p[addr] = new
        written.append(addr)
    return written, p, top


def _check_writes(out: dict, oracle: tuple, gone: dict, alpha: float, rtol: dict) -> None:
    written, p, top = oracle
    if "addresses" not in gone:
        np.testing.assert_array_equal(ints(out["addresses"]), written)
    if "priorities" not in gone:
        if "priorities" in out:
            np.testing.assert_allclose(floats(out["priorities"]), p, rtol=rtol["p"], atol=0)
        else:
            np.testing.assert_allclose(
                _leaf_masses(out, alpha), floats(p) ** alpha, rtol=max(1e-15, rtol["m"])
            )
    if "max_priority" not in gone:
        if "max_priority" in out or "max_leaf_mass" not in out:
            assert math.isclose(float(out["max_priority"]), top, rel_tol=rtol["p"], abs_tol=0)
        else:
            assert math.isclose(
                float(out["max_leaf_mass"]), top**alpha, rel_tol=max(1e-15, rtol["m"])
            )


@given(scripts(), st.data())
def test_new_items_get_the_historical_max_priority(adapter, script, data):
    """A new item gets max of 1 and every priority ever assigned; fifo writes circularly,
    smallest overwrites the smallest priority (lowest address on ties) once full. Only
    the replacement modes the adapter declares are drawn. A port that passes under
    another value of ``max_priority`` or ``p1`` is an xfail naming it (PK8)."""
    from refcla.golden.conventions import CONVENTIONS, alternative_settings, describe

    cap, ops = script
    method = "replay_writes"
    replacement = data.draw(
        st.sampled_from(allowed(adapter, method, "replacement", ["fifo", "smallest"]))
    )
    alpha = allowed(adapter, method, "alpha", [0.6, 0.5, 1.0])[0]
    eps = _eps(adapter, method)
    out = call(
        adapter,
        method,
        capacity=cap,
        alpha=alpha,
        epsilon=eps,
        replacement=replacement,
        ops=ops,
    )
    gone = absent(adapter, method)
    p_all = np.array([1.0 + eps] + [abs(d) + eps for op in ops for d in op.get("td_errors", [])])
    rtol = _rtol(adapter, 0.0, p_all, alpha)
    refcla = {"max_priority": "historical", "p1": "1"}
    try:
        _check_writes(out, _writes_oracle(cap, ops, replacement, eps, refcla), gone, alpha, rtol)
    except AssertionError:
        for setting in alternative_settings(refcla, refcla):
            try:
                oracle = _writes_oracle(cap, ops, replacement, eps, setting)
                _check_writes(out, oracle, gone, alpha, rtol)
            except AssertionError:
                continue
            changed = {k: v for k, v in setting.items() if v != refcla[k]}
            names = " and ".join(
                f"refcla's convention {k} ({CONVENTIONS[k].decision})" for k in sorted(changed)
            )
            pytest.xfail(f"convention: differs from {names}; passes under {describe(changed)}")
        raise
