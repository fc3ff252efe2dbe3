"""Per-output verdicts, declared capabilities, leaf masses and integer outputs.

An adapter for a peer library (one that has no min tree, stores only p^α, supports
only FIFO replacement or draws its own randomness) must get a report that separates
what it does not do (n/a) from what it does wrong (fail), output by output.
"""

from __future__ import annotations

import json
import sys
import textwrap

import numpy as np
import pytest

from refcla.golden.adapter import AdapterError, ExecClient, PythonClient
from refcla.golden.adapters.refcla_adapter import RefclaAdapter
from refcla.golden.capabilities import FULL, parse_capabilities
from refcla.golden.format import data_dir
from refcla.golden.runner import MASS_RTOL, compare, compare_outputs, load_cases, run_cases


def _run(adapter: object, *units: str):
    files = [data_dir() / f"{u}.json" for u in units]
    return run_cases(PythonClient(adapter, name=type(adapter).__name__), load_cases(files))


class _NoMinTree(RefclaAdapter):
    """A sum tree without a min tree: ``min`` and ``argmin`` are not returned."""

    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        del out["min"], out["argmin"]
        return out


class _NoMinTreeDeclared(_NoMinTree):
    capabilities = {"min_tree": False}


# --------------------------------------------------------------------------- verdicts


def test_a_missing_output_fails_only_that_output_and_the_others_are_still_compared():
    report = _run(_NoMinTree(), "sumtree")
    assert report.unit_status() == {"sumtree": "FAIL"}
    outs = report.output_status()["sumtree"]
    assert {k: o["status"] for k, o in outs.items()} == {
        "total": "pass",
        "leaves": "pass",
        "indices": "pass",
        "min": "FAIL",
        "argmin": "FAIL",
    }
    assert outs["indices"]["pass"] == 20
    _r, verdict = outs["argmin"]["first"]
    assert "missing output" in verdict.detail


def test_a_declared_capability_turns_the_missing_outputs_into_n_a():
    report = _run(_NoMinTreeDeclared(), "sumtree", "replacement")
    assert report.ok, report.format_table()
    assert report.unit_status() == {"sumtree": "pass", "replacement": "pass"}
    outs = report.output_status()["sumtree"]
    assert outs["min"]["status"] == outs["argmin"]["status"] == "n/a"
    assert outs["min"]["why"] == "no min tree"
    # replacement="smallest" needs the min tree: those cases are n/a as a whole
    na = [r for r in report.results if r.status == "n/a"]
    assert na and all(r.case.inputs["replacement"] == "smallest" for r in na)
    assert "without a min tree" in na[0].detail
    table = report.format_table()
    assert "n/a" in table and "no min tree" in table


def test_the_table_keeps_the_first_difference_of_each_failing_output():
    report = run_cases(
        PythonClient(_load_broken(), name="broken"),
        load_cases([data_dir() / "classification_swap.json"]),
    )
    outs = report.output_status()["classification_swap"]
    failing = [k for k, o in outs.items() if o["status"] == "FAIL"]
    assert "steps.swaps" in failing and "steps.classes" not in failing
    table = report.format_table()
    for name in failing:
        row = next(line for line in table.splitlines() if line.startswith(f"  .{name} "))
        assert "tcId" in row and "expected" in row, row
    doc = report.to_json()
    assert doc["outputs"]["classification_swap"]["steps.classes"]["status"] == "pass"
    case = doc["cases"][0]
    assert set(case["outputs"]) >= {"frozen_length", "steps.swaps", "steps.s_ptr"}


def _load_broken():
    from refcla.golden.adapters.broken import BrokenAdapter

    return BrokenAdapter()


class _FifoOnly(RefclaAdapter):
    capabilities = {"methods": {"replay_writes": {"inputs": {"replacement": ["fifo"]}}}}

    def replay_writes(self, replacement, **kw):
        if replacement != "fifo":
            raise AssertionError("the kit must not call a declared-unsupported mode")
        return super().replay_writes(replacement=replacement, **kw)


def test_cases_needing_an_undeclared_input_value_are_n_a_without_a_call():
    report = _run(_FifoOnly(), "replacement")
    assert report.ok, report.format_table()
    c = report.counts()
    assert c["n/a"] >= 1 and c["pass"] >= 1 and c["error"] == 0
    na = next(r for r in report.results if r.status == "n/a")
    assert na.detail == "needs replacement='smallest'; the adapter declares only 'fifo'"


class _BatchNormOnly(RefclaAdapter):
    capabilities = {
        "methods": {
            "stratified_sample": {
                "inputs": {"weight_norm": ["batch"], "alpha": {"gt": 0.0, "max": 1.0}},
                "absent": ["weights"],
            }
        }
    }

    def stratified_sample(self, **kw):
        out = super().stratified_sample(**kw)
        out["weights"] = out["weights"] * 0 + 7.0  # wrong, but declared absent
        return out


def test_input_ranges_and_absent_outputs_narrow_the_sampling_unit():
    report = _run(_BatchNormOnly(), "sampling")
    assert report.ok, report.format_table()
    ran = [r for r in report.results if r.status == "pass"]
    assert ran and all(r.case.inputs["weight_norm"] == "batch" for r in ran)
    assert all(r.outputs["weights"].status == "n/a" for r in ran)
    assert report.output_status()["sampling"]["weights"]["status"] == "n/a"


class _NoInjectableRandomness(RefclaAdapter):
    capabilities = {"injectable_randomness": False}


class _IID(RefclaAdapter):
    capabilities = {"sampler": "iid"}


def test_without_injectable_randomness_draw_dependent_outputs_and_units_are_n_a():
    report = _run(_NoInjectableRandomness(), "sampling", "noise", "beta")
    assert report.unit_status() == {"sampling": "pass", "noise": "n/a", "beta": "pass"}
    outs = report.output_status()["sampling"]
    assert outs["priorities"]["status"] == "pass"
    assert {outs[k]["status"] for k in ("indices", "probabilities", "weights")} == {"n/a"}
    assert report.ok
    report = _run(_IID(), "sampling")
    assert report.output_status()["sampling"]["indices"]["status"] == "n/a"
    assert "i.i.d." in report.output_status()["sampling"]["indices"]["why"]


class _Nothing(RefclaAdapter):
    capabilities = {"methods": {"beta_schedule": {"absent": ["beta"]}}}


def test_a_unit_with_zero_applicable_outputs_is_n_a_and_counts_nothing(capsys):
    report = _run(_Nothing(), "beta")
    assert report.unit_status() == {"beta": "n/a"}
    assert report.ok and report.counts()["n/a"] == 3 and report.counts()["pass"] == 0
    assert "0 passed, 0 failed, 3 n/a" in report.summary_line()


# --------------------------------------------------------------------------- leaf masses


class _MassesOnly(RefclaAdapter):
    """A peer that stores only the leaf masses p^alpha, never p."""

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = scale

    def replay_writes(self, alpha, **kw):
        out = super().replay_writes(alpha=alpha, **kw)
        out["leaf_masses"] = out.pop("priorities") ** alpha * self.scale
        out["max_leaf_mass"] = out.pop("max_priority") ** alpha
        return out

    def stratified_sample(self, alpha, **kw):
        out = super().stratified_sample(alpha=alpha, **kw)
        out["leaf_masses"] = out.pop("priorities") ** alpha
        return out


def test_leaf_masses_are_accepted_for_priorities():
    report = _run(_MassesOnly(), "replacement", "sampling")
    assert report.ok, report.format_table()
    r = next(r for r in report.results if r.case.unit == "replacement")
    assert r.outputs["priorities"].detail == "as leaf_masses = p^alpha"
    assert r.outputs["max_priority"].status == "pass"


def test_wrong_leaf_masses_fail_with_the_mass_named():
    report = _run(_MassesOnly(scale=1 + 1e-9), "replacement")
    assert not report.ok
    bad = report.failures()[0].outputs["priorities"]
    assert bad.status == "fail" and "leaf_masses" in bad.detail and "p^alpha" in bad.detail


def test_leaf_mass_tolerance_is_a_few_ulp():
    p = np.array([0.3, 1.7, 2.5])
    m = p**0.6
    ok = compare_outputs({"priorities": p}, {"leaf_masses": m * (1 + 2**-52)}, 0, 0, alpha=0.6)
    assert ok["priorities"].status == "pass"
    bad = compare_outputs(
        {"priorities": p}, {"leaf_masses": m * (1 + 8 * MASS_RTOL)}, 0, 0, alpha=0.6
    )
    assert bad["priorities"].status == "fail"
    both = compare_outputs(
        {"priorities": p}, {"priorities": p, "leaf_masses": m * 2}, 0, 0, alpha=0.6
    )
    assert both["priorities"].status == "pass"  # p given: p is compared


# --------------------------------------------------------------------------- integers


def test_floats_are_refused_for_integer_outputs():
    m = compare({"i": np.array([1, 2])}, {"i": np.array([1.0, 2.0])}, 0, 0)
    assert m is not None and "integer" in m.reason and "2.0" in m.reason
    m = compare({"n": 2}, {"n": 2.0}, 0, 0)
    assert m is not None and "integer" in m.reason
    assert compare({"n": 2}, {"n": np.int64(2)}, 0, 0) is None
    assert compare({"i": np.array([1, 2])}, {"i": [1, 2]}, 0, 0) is None
    assert compare({"x": 2.0}, {"x": 2}, 0, 0) is None  # an integer is fine for a float
    assert compare({"b": np.array([True])}, {"b": np.array([1])}, 0, 0) is not None
    assert compare({"i": np.zeros(0, dtype=np.int64)}, {"i": []}, 0, 0) is None


class _FloatIndices(RefclaAdapter):
    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        out["indices"] = out["indices"].astype(np.float64)
        return out


def test_an_adapter_returning_float_indices_fails_with_a_clear_reason():
    report = _run(_FloatIndices(), "sumtree")
    outs = report.output_status()["sumtree"]
    assert outs["indices"]["status"] == "FAIL" and outs["leaves"]["status"] == "pass"
    _r, v = outs["indices"]["first"]
    assert "integer outputs must be sent as integers" in v.detail


_DRIVER = textwrap.dedent(
    """
    import json, sys
    CAPS = {caps}
    FLOAT_INTS = {float_ints}
    for line in sys.stdin:
        req = json.loads(line)
        if req["method"] == "capabilities":
            print(json.dumps({{"id": req["id"], "outputs": CAPS}}), flush=True)
            continue
        if req["method"] != "beta_schedule":
            print(json.dumps({{"id": req["id"], "skip": "beta only"}}), flush=True)
            continue
        inp = req["inputs"]
        f = lambda v: float.fromhex(v["f64"])
        n = inp["n_batches"]["data"]
        beta = [min(f(inp["end"]), f(inp["start"]) + f(inp["increment"]) * k) for k in n]
        out = {{"beta": beta, "n": float(len(n)) if FLOAT_INTS else len(n)}}
        print(json.dumps({{"id": req["id"], "outputs": out}}), flush=True)
    """
)


def _driver(tmp_path, caps, float_ints=False) -> str:
    path = tmp_path / "driver.py"
    path.write_text(_DRIVER.format(caps=repr(caps), float_ints=float_ints))
    return f"{sys.executable} {path}"


def test_an_exec_driver_declares_its_capabilities_once(tmp_path):
    caps = {"min_tree": False, "methods": {"beta_schedule": {"inputs": {"start": {"min": 0.5}}}}}
    with ExecClient(_driver(tmp_path, caps)) as client:
        report = run_cases(client, load_cases([data_dir() / "beta.json"]))
        assert client.capabilities().feature("min_tree") is False
    assert report.ok
    statuses = {r.status for r in report.results}
    starts = {r.case.inputs["start"] for r in report.results}
    assert statuses <= {"pass", "n/a"}, report.format_table()
    assert ("n/a" in statuses) == any(s < 0.5 for s in starts)


def test_an_exec_driver_sending_floats_for_an_integer_output_fails(tmp_path):
    from refcla.golden.runner import Case

    base = next(iter(load_cases([data_dir() / "beta.json"])))
    n = len(base.inputs["n_batches"])
    case = Case(**{**base.__dict__, "expected": {**base.expected, "n": n}})
    for float_ints, status in ((False, "pass"), (True, "fail")):
        with ExecClient(_driver(tmp_path, {}, float_ints)) as client:
            report = run_cases(client, [case])
        assert report.results[0].status == status, report.format_table()
    assert "JSON 2, not 2.0" in report.results[0].outputs["n"].detail


def test_a_driver_that_hangs_at_the_capabilities_request_costs_one_timeout(tmp_path):
    path = tmp_path / "hang.py"
    path.write_text("import sys, time\nsys.stdin.readline()\ntime.sleep(3600)\n")
    with ExecClient(f"{sys.executable} {path}", timeout=0.5) as client:
        report = run_cases(client, load_cases([data_dir() / "beta.json"]))
    assert not report.ok
    assert all("at the capabilities request" in r.detail for r in report.results)
    assert any("no response in 0.5 s" in n for n in report.notes)


# --------------------------------------------------------------------------- declarations


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ({"min_three": False}, "unknown key 'min_three'"),
        ({"min_tree": "no"}, "'no' is not one of True, False"),
        ({"sampler": "uniform"}, "is not one of 'stratified', 'iid'"),
        ({"methods": {"sumtre": {}}}, "unknown method 'sumtre'"),
        ({"methods": {"sumtree": {"absent": ["argmax"]}}}, "sumtree has no output 'argmax'"),
        ({"methods": {"sumtree": {"absent": "min"}}}, "must be a list of output names"),
        ({"methods": {"sumtree": {"inputs": {"alpha": [1]}}}}, "sumtree has no input 'alpha'"),
        ({"methods": {"sumtree": {"input": {}}}}, "unknown key 'input'"),
        (
            {"methods": {"stratified_sample": {"inputs": {"alpha": {"above": 0}}}}},
            "a range takes the keys",
        ),
        (
            {"methods": {"replay_writes": {"inputs": {"replacement": []}}}},
            "an empty list allows nothing",
        ),
        ([1], "must be an object"),
    ],
)
def test_a_bad_declaration_is_one_clear_error(doc, needle):
    with pytest.raises(AdapterError, match="capabilities") as info:
        parse_capabilities(doc)
    assert needle in str(info.value)


def test_a_declaration_round_trips_and_nothing_declared_is_refcla():
    assert parse_capabilities(None) is FULL and parse_capabilities({}) == FULL
    doc = {
        "min_tree": False,
        "methods": {"classification_swap": {"absent": ["steps.acted_at"]}},
    }
    caps = parse_capabilities(doc)
    assert parse_capabilities(json.loads(json.dumps(caps.to_json()))) == caps
    assert caps.allowed("replay_writes", "replacement", ["fifo", "smallest"]) == ["fifo"]
    assert FULL.allowed("replay_writes", "replacement", ["fifo", "smallest"]) == [
        "fifo",
        "smallest",
    ]


class _CallableCaps(RefclaAdapter):
    def capabilities(self):
        return {"methods": {"classification_swap": {"absent": ["steps.acted_at"]}}}


def test_capabilities_may_be_a_method_and_name_a_step_output():
    report = _run(_CallableCaps(), "classification_swap")
    assert report.ok
    outs = report.output_status()["classification_swap"]
    assert outs["steps.acted_at"]["status"] == "n/a"
    assert outs["steps.swaps"]["status"] == "pass"


# --------------------------------------------------------------------------- CLI


def _main(argv: list[str]) -> int:
    import argparse

    from refcla.golden.cli import add_golden_parser

    parser = argparse.ArgumentParser(prog="refcla")
    add_golden_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_the_count_line_is_always_printed_and_quiet_prints_only_it(capsys):
    assert _main(["golden", "verify", "--units", "beta"]) == 0
    out = capsys.readouterr().out
    assert "unit / output" in out and "refcla: 3 passed, 0 failed" in out
    assert _main(["golden", "verify", "--units", "beta", "-q"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("refcla: 3 passed, 0 failed, 0 n/a")
    assert _main(["golden", "verify", "--units", "beta", "-v"]) == 0
    assert "  .beta" in capsys.readouterr().out


# --------------------------------------------------------------- classification (PK1-PK7)


def _lo_hi_find(leaves: np.ndarray, q: float) -> int:
    """A (lo, hi] search: the smallest positive leaf whose prefix sum is >= q."""
    cum = np.cumsum(leaves)
    pos = np.nonzero(leaves > 0)[0]
    for j in pos:
        if cum[j] >= q:
            return int(j)
    return int(pos[-1])


class _LoHi(RefclaAdapter):
    """A sum tree with (lo, hi] intervals and a min over positive leaves (Tianshou's)."""

    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        leaves = out["leaves"]
        out["indices"] = np.array(
            [_lo_hi_find(leaves, q) for q in np.asarray(kw["queries"]).tolist()], dtype=np.int64
        )
        pos = leaves[leaves > 0]
        out["min"] = float(pos.min()) if pos.size else float("inf")
        out["argmin"] = int(np.nonzero(leaves == out["min"])[0][0]) if pos.size else -1
        return out


class _LoHiDeclared(_LoHi):
    capabilities = {"interval": "(lo, hi]", "min_of": "positive leaves"}


class _LoHiDeclaredLastLeafBug(_LoHiDeclared):
    """Declared (lo, hi], but the last leaf is never returned (a real bug)."""

    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        last = int(kw["capacity"]) - 1
        out["indices"] = np.where(out["indices"] == last, max(last - 1, 0), out["indices"])
        return out


def test_a_declared_lo_hi_port_is_a_design_difference_but_a_real_bug_stays_a_failure():
    undeclared = _run(_LoHi(), "sumtree")
    assert undeclared.results[0].outputs["indices"].category == "unexplained"
    report = _run(_LoHiDeclared(), "sumtree")
    assert report.ok, report.format_table()
    v = next(r for r in report.results if r.case.tc_id == 1).outputs["indices"]
    assert v.status == "n/a" and v.category == "design difference"
    assert "declares (lo, hi] intervals; 3 of 8 queries sit on a prefix sum" in v.detail
    # cases without a boundary query still pass outright
    assert next(r for r in report.results if r.case.tc_id == 18).status == "pass"
    buggy = _run(_LoHiDeclaredLastLeafBug(), "sumtree")
    first = next(r for r in buggy.results if r.case.tc_id == 1).outputs["indices"]
    assert first.status == "fail" and first.category == "unexplained"
    assert "not explained by the declaration: the adapter declares (lo, hi]" in first.detail


def test_min_over_positive_leaves():
    report = _run(_LoHiDeclared(), "sumtree")
    v = next(r for r in report.results if r.case.tc_id == 10).outputs["min"]
    assert v.status == "n/a" and "min over positive leaves" in v.detail
    assert "smallest positive leaf 2.0" in v.detail


class _Padding(RefclaAdapter):
    """Returns the padding slot (= capacity) for a query at or just below the total."""

    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        q = np.asarray(kw["queries"], dtype=np.float64)
        total = float(np.sum(out["leaves"]))
        out["indices"] = np.where(
            q >= np.nextafter(total, 0.0), int(kw["capacity"]), out["indices"]
        )
        return out


class _ZeroMass(RefclaAdapter):
    """Returns leaf 0 for the query 0 even when leaf 0 has zero mass."""

    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        if out["leaves"][0] == 0:
            q = np.asarray(kw["queries"], dtype=np.float64)
            out["indices"] = np.where(q == 0.0, 0, out["indices"])
        return out


def test_a_padding_or_zero_mass_index_gets_its_own_detail():
    report = _run(_Padding(), "sumtree")
    by_id = {r.case.tc_id: r for r in report.results}
    v = by_id[3].outputs["indices"]
    assert v.status == "fail" and v.category == "unexplained"
    assert v.detail.startswith("indices[9]: index 3 is outside the filled slots 0..2")
    assert "Boundary:" not in v.detail  # ahead of (and instead of) the Boundary hint
    zero = {r.case.tc_id: r for r in _run(_ZeroMass(), "sumtree").results}
    assert "zero-mass leaf drawn: index 0 has mass 0" in zero[10].outputs["indices"].detail
    doc = report.to_json()
    case = next(c for c in doc["cases"] if c["unit"] == "sumtree" and c["tcId"] == 3)
    assert case["category"] == "unexplained"
    assert "QueryAtTotalMinusUlp:" in case["outputs"]["indices"]["hint"]


def test_every_difference_has_the_kit_s_category():
    class Mixed(_NoMinTree):
        capabilities = {"min_tree": False, "injectable_randomness": False}

        def replay_writes(self, **kw):
            out = super().replay_writes(**kw)
            out["write_pointer"] = int(out["write_pointer"]) + 1  # a real bug
            return out

    report = _run(Mixed(), "sumtree", "sampling", "replacement")
    doc = report.to_json()
    cats = {
        v.get("category")
        for c in doc["cases"]
        for v in c["outputs"].values()
        if v["status"] != "pass"
    }
    assert cats == {"design difference", "unexplained"}
    assert doc["categories"]["unexplained"] >= 1 and doc["categories"]["design difference"] >= 1
    for c in doc["cases"]:
        for v in c["outputs"].values():
            if v["status"] == "fail":
                assert v["category"] == "unexplained" and "hint" in v
            if v["status"] == "n/a":
                assert v["category"] == "design difference"
    assert "unexplained (bug candidates)" in report.summary_line()
    table = report.format_table()
    assert "[unexplained] tcId" in table and "[design difference] no min tree" in table


def test_cases_run_at_the_declared_epsilon():
    eps32 = float(np.finfo(np.float32).eps)

    class FixedEps(RefclaAdapter):
        capabilities = {
            "methods": {
                "stratified_sample": {"inputs": {"epsilon": [eps32]}},
                "replay_writes": {"inputs": {"epsilon": [eps32]}},
            }
        }

        def stratified_sample(self, **kw):
            assert kw["epsilon"] == eps32
            return super().stratified_sample(**kw)

        def replay_writes(self, **kw):
            assert kw["epsilon"] == eps32
            return super().replay_writes(**kw)

    report = _run(FixedEps(), "sampling", "replacement")
    assert report.ok and report.counts()["pass"] >= 15, report.format_table()
    assert any("run at the adapter's declared epsilon" in n for n in report.notes)

    class WrongEps(FixedEps):  # uses 1e-6 whatever it is given: a real difference
        def stratified_sample(self, **kw):
            return RefclaAdapter.stratified_sample(self, **{**kw, "epsilon": 1e-6})

    assert not _run(WrongEps(), "sampling").ok
