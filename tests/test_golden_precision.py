"""The float32 precision profile of the cross-check kit (decisions PS1-PS5, PS9).

A float32 port (a binary sum tree, the sampler, β and Eq. (9) computed in float32;
the CLA units fed float32-rounded inputs) must pass every case that applies under
``--precision float32`` and fail the default float64 profile on exactly the outputs
float32 rounding changes, while a float32 port with a real bug still fails under
float32.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from refcla.golden.adapters.refcla_adapter import RefclaAdapter
from refcla.golden.compare import FLAG_HINTS, compare_outputs
from refcla.golden.format import data_dir
from refcla.golden.precision import (
    PROFILES,
    U32,
    CasePlan,
    Float32Profile,
    gamma,
    profile,
)
from refcla.golden.precision import _exact_sums as exact_sums
from refcla.golden.runner import load_cases

F32 = np.float32


class _Tree32:
    """A binary sum tree in float32 (leaves padded to a power of two)."""

    def __init__(self, capacity: int) -> None:
        self.size = 1 << max(0, (capacity - 1).bit_length())
        self.t = np.zeros(2 * self.size, dtype=F32)

    def set(self, i: int, v: np.float32) -> None:
        j = i + self.size
        self.t[j] = v
        j //= 2
        while j >= 1:
            self.t[j] = self.t[2 * j] + self.t[2 * j + 1]
            j //= 2

    def leaves(self, n: int) -> np.ndarray:
        return self.t[self.size : self.size + n].copy()

    def total(self) -> np.float32:
        return self.t[1]

    def find(self, q: np.float32, side_left: bool = False) -> int:
        """Descend: left if q < left sum (<= with ``side_left``) or the right is empty."""
        j = 1
        while j < self.size:
            left, right = self.t[2 * j], self.t[2 * j + 1]
            go_left = (q <= left if side_left else q < left) and left > 0
            if go_left or right == 0:
                if not go_left:  # past the end of a full left subtree: its last leaf
                    q = np.nextafter(left, F32(0))
                j = 2 * j
            else:
                q = F32(q - left)
                j = 2 * j + 1
        return j - self.size


class Float32Port(RefclaAdapter):
    """A port that computes in float32 (the units it has; the rest from rounded inputs)."""

    side_left = False  # a port with the (lo, hi] search

    def sumtree(self, capacity, set_indices, set_values, queries, swap_a=None, swap_b=None):
        tree = _Tree32(int(capacity))
        live = np.zeros(int(capacity), dtype=bool)
        for i, v in zip(set_indices.tolist(), set_values.astype(F32), strict=True):
            tree.set(i, v)
            live[i] = True
        pairs = [] if swap_a is None else list(zip(swap_a.tolist(), swap_b.tolist(), strict=True))
        for a, b in pairs:
            va, vb = tree.leaves(int(capacity))[[a, b]]
            tree.set(a, vb)
            tree.set(b, va)
            live[[a, b]] = live[[b, a]]
        leaves = tree.leaves(int(capacity))
        masked = np.where(live, leaves, F32(np.inf))
        return {
            "leaves": leaves,
            "total": tree.total(),
            "indices": np.array(
                [tree.find(q, self.side_left) for q in queries.astype(F32)], dtype=np.int64
            ),
            "min": masked.min(),
            "argmin": int(np.argmin(masked)) if live.any() else -1,
        }

    def stratified_sample(self, capacity, alpha, epsilon, td_errors, uniforms, beta, weight_norm):
        p = np.abs(td_errors.astype(F32)) + F32(epsilon)
        m = p ** F32(alpha)
        tree = _Tree32(int(capacity))
        for i, v in enumerate(m):
            tree.set(i, v)
        total, K = tree.total(), len(uniforms)
        q = (np.arange(K, dtype=F32) + uniforms.astype(F32)) * total / F32(K)
        idx = np.array([tree.find(x, self.side_left) for x in q], dtype=np.int64)
        m_min = m[idx].min() if weight_norm == "batch" else m.min()
        return {
            "priorities": p,
            "indices": idx,
            "probabilities": m[idx] / total,
            "weights": (m[idx] / m_min) ** F32(-beta),
        }

    def beta_schedule(self, start, increment, end, n_batches):
        b = F32(start) + F32(increment) * n_batches.astype(F32)
        return {"beta": np.minimum(F32(end), b)}

    def segment_table(self, n, n_segments, C):  # noqa: N803
        i = np.arange(n, dtype=F32)
        F = np.tanh(F32(C) * np.tan(F32(0.5) * F32(np.pi) * i / F32(n)))
        ranks = np.minimum(n_segments - 1, np.floor(F32(n_segments) * F).astype(np.int64))
        return {"F": F, "rank_segment": ranks, "sizes": np.bincount(ranks, minlength=n_segments)}

    # The CLA and replacement units: refcla on float32-rounded inputs, float32 outputs.
    def replay_writes(self, capacity, alpha, epsilon, replacement, ops):
        ops = [
            {**op, "td_errors": op["td_errors"].astype(F32).astype(float)}
            if "td_errors" in op
            else op
            for op in ops
        ]
        out = super().replay_writes(
            capacity, float(F32(alpha)), float(F32(epsilon)), replacement, ops
        )
        out["priorities"] = out["priorities"].astype(F32)
        out["max_priority"] = F32(out["max_priority"])
        return out

    def segment(self, td_abs, kappa, phi, n_segments, C):  # noqa: N803
        out = super().segment(
            td_abs.astype(F32).astype(float), kappa, float(F32(phi)), n_segments, float(F32(C))
        )
        out["lower_bounds"] = out["lower_bounds"].astype(F32)
        return out

    def classification_swap(self, capacity, frozen_fraction, lower_bounds, steps, **kw):
        steps = [{**s, "td_abs": s["td_abs"].astype(F32).astype(float)} for s in steps]
        return super().classification_swap(
            capacity=capacity,
            frozen_fraction=float(F32(frozen_fraction)),
            lower_bounds=lower_bounds.astype(F32).astype(float),
            steps=steps,
            **kw,
        )


UNITS = (
    "sumtree",
    "sampling",
    "beta",
    "replacement",
    "segment_table",
    "segmentation",
    "classification_swap",
    "worked_example",
    "lifetimes",
    "memory",
    "noise",
)


def _check(adapter: object, precision: str, units=UNITS) -> dict:
    """{(unit, tcId): verdicts or the reason the case is n/a} under a profile."""
    prof = profile(precision)
    out = {}
    for case in load_cases([data_dir() / f"{u}.json" for u in units]):
        why = prof.case_reason(case)
        if why:
            out[case.unit, case.tc_id] = why
            continue
        outputs = getattr(adapter, case.method)(**case.inputs)
        alpha = case.inputs.get("alpha")
        out[case.unit, case.tc_id] = prof.verdicts(
            case, outputs, alpha=float(alpha) if alpha is not None else None
        )
    return out


def _failing(results: dict) -> dict:
    return {
        key: sorted(k for k, v in verdicts.items() if v.status == "fail")
        for key, verdicts in results.items()
        if isinstance(verdicts, dict) and any(v.status == "fail" for v in verdicts.values())
    }


@pytest.fixture(scope="module")
def port32() -> Float32Port:
    return Float32Port()


def test_a_float32_port_passes_every_case_that_applies_under_float32(port32):
    results = _check(port32, "float32")
    assert _failing(results) == {}
    ran = [v for v in results.values() if isinstance(v, dict)]
    assert len(ran) >= 80
    assert sum(v.status == "pass" for r in ran for v in r.values()) >= 300
    # The cases it cannot judge are n/a with their reason, never silently passed.
    assert "1e-300" in results["sumtree", 15]
    assert "no a-priori float32 bound for ou_noise" in results["noise", 1]


def _widened(outputs):
    """The outputs with every float32 value cast to float64 (the values unchanged)."""
    if isinstance(outputs, dict):
        return {k: _widened(v) for k, v in outputs.items()}
    if isinstance(outputs, list):
        return [_widened(v) for v in outputs]
    if isinstance(outputs, np.ndarray | np.floating) and outputs.dtype == F32:
        return outputs.astype(np.float64)
    return outputs


class _Widened:
    """The float32 port, its float32 outputs sent as float64 (decision PK5 aside)."""

    def __init__(self, port):
        self.port = port

    def __getattr__(self, name):
        fn = getattr(self.port, name)
        return lambda **kw: _widened(fn(**kw))


def test_the_float64_profile_refuses_float32_outputs_by_their_dtype(port32):
    """PK5: under the float64 profile a float output sent as float32 fails and says so,
    even where its values are exact (the dyadic sum-tree case 3)."""
    results = _check(port32, "float64", units=("sumtree",))
    verdicts = results["sumtree", 3]
    assert {k for k, v in verdicts.items() if v.status == "fail"} == {"leaves", "min", "total"}
    assert "returned as float32" in verdicts["leaves"].detail
    assert "declare precision float32" in verdicts["leaves"].detail
    assert verdicts["indices"].status == "pass"  # integers are not concerned
    widened = _check(_Widened(port32), "float64", units=("sumtree",))["sumtree", 3]
    assert all(v.status == "pass" for v in widened.values())


def test_the_same_port_fails_the_float64_profile_where_float32_rounding_shows(port32):
    failing = _failing(_check(_Widened(port32), "float64"))
    # Rounded sums, priorities, P(j), weights, beta and F(i): beyond float64 tolerances.
    assert failing["sumtree", 18] == ["total"]
    assert "priorities" in failing["sampling", 1]
    assert {"probabilities", "weights"} <= set(failing["sampling", 5])
    assert failing["beta", 1] == ["beta"]
    assert "F" in failing["segment_table", 1]
    assert failing["replacement", 2] == ["max_priority", "priorities"]
    # 1 - 2^-53 does not exist in float32: the index of that query differs (the claim
    # that a float32 port's integer outputs still match on the sum-tree cases is false).
    assert "indices" in failing["sumtree", 1]
    # Exact dyadic cases stay exact in float32, indices included.
    assert ("sumtree", 3) not in failing


def test_the_left_out_elements_are_the_ones_that_do_move(port32):
    (case,) = [c for c in load_cases([data_dir() / "sumtree.json"]) if c.tc_id == 1]
    plan = profile("float32").plan(case)
    mask, why = plan.masks["indices"]
    got = port32.sumtree(**case.inputs)["indices"]
    moved = got != case.expected["indices"]
    assert moved.any() and not (moved & mask).any()  # every moved element is left out
    assert mask.sum() == mask.size - 1 and "rounds to a float32" in why
    verdict = profile("float32").verdicts(case, port32.sumtree(**case.inputs))["indices"]
    assert verdict.status == "pass" and "1 of 8 elements not compared" in verdict.detail


class _BoundaryBug32(Float32Port):
    side_left = True


class _TotalBug32(Float32Port):
    def sumtree(self, **kw):
        out = super().sumtree(**kw)
        out["total"] = F32(out["total"] * F32(1 + 2e-6))  # a dozen ulps off
        return out


class _WeightBug32(Float32Port):
    def stratified_sample(self, **kw):
        out = super().stratified_sample(**kw)
        p = out["priorities"][out["indices"]]
        out["weights"] = (p / p.min()) ** F32(-kw["beta"])  # on p, not p^alpha
        return out


@pytest.mark.parametrize(
    ("mutant", "unit", "output"),
    [
        (_BoundaryBug32(), "sumtree", "indices"),
        (_TotalBug32(), "sumtree", "total"),
        (_WeightBug32(), "sampling", "weights"),
    ],
)
def test_float32_tolerances_still_catch_real_bugs(mutant, unit, output):
    failing = _failing(_check(mutant, "float32", units=(unit,)))
    assert any(output in outs for outs in failing.values())


def test_a_boundary_failure_says_it_is_a_convention_only_for_exact_draws():
    results = _check(_BoundaryBug32(), "float32", units=("sumtree",))
    v = results["sumtree", 1]["indices"]
    assert v.status == "fail"
    assert "measure zero" in v.detail and "[lo, hi)" in v.detail
    assert "measure zero" not in results["sumtree", 1]["total"].detail


# --------------------------------------------------------------------------- units


def test_profiles_by_name():
    assert PROFILES == ("float64", "float32")
    assert isinstance(profile("float32"), Float32Profile)
    with pytest.raises(ValueError, match="unknown precision 'float16'"):
        profile("float16")
    (case,) = [c for c in load_cases([data_dir() / "beta.json"]) if c.tc_id == 1]
    assert profile("float64").plan(case) == CasePlan()


def test_gamma_and_exact_sums():
    assert gamma(0) == 0 and gamma(3) == pytest.approx(3 * U32, rel=1e-6)
    with pytest.raises(ValueError):
        gamma(2**24)
    assert exact_sums(np.arange(1, 9, dtype=float))
    assert exact_sums(np.array([0.125, 3.0, 0.0]))
    assert not exact_sums(np.array([2.0**23, 0.5]))  # 2^23 + 0.5 needs 25 bits
    assert not exact_sums(np.array([0.1, 0.2]))  # not float32 values at all
    assert exact_sums(np.full(16, 2.0**-30))


def test_derived_tolerances_are_the_documented_bounds():
    cases = {
        (c.unit, c.tc_id): c
        for c in load_cases([data_dir() / f"{u}.json" for u in ("sumtree", "beta", "sampling")])
    }
    p32 = profile("float32")
    t = p32.plan(cases["sumtree", 18]).tolerances
    d = math.ceil(math.log2(1000))
    assert t["total"][1] == pytest.approx((U32 + gamma(d)) * 1.01, rel=1e-6)
    assert p32.plan(cases["sumtree", 3]).tolerances["total"] == (0.0, 0.0)
    assert p32.plan(cases["beta", 1]).tolerances["beta"][1] == pytest.approx(
        gamma(3) * 1.01, rel=1e-6
    )
    pr = p32.plan(cases["sampling", 1]).tolerances["priorities"][1]
    assert pr == pytest.approx(gamma(2) * 1.01, rel=1e-6)


# --------------------------------------------------------------------------- compare


def test_masks_leave_elements_out_and_say_so():
    exp = {"indices": np.array([1, 2, 3], dtype=np.int64), "total": 6.0}
    got = {"indices": np.array([9, 2, 3], dtype=np.int64), "total": 6.0}
    keep = np.array([False, True, True])
    v = compare_outputs(exp, got, 0.0, 0.0, masks={"indices": (keep, "why not")})
    assert v["indices"].status == "pass"
    assert "1 of 3 elements not compared: why not" in v["indices"].detail
    bad = {"indices": np.array([1, 7, 3], dtype=np.int64), "total": 6.0}
    v = compare_outputs(exp, bad, 0.0, 0.0, masks={"indices": (keep, "why not")})
    assert v["indices"].status == "fail" and "indices[1]" in v["indices"].detail
    none = np.zeros(3, dtype=bool)
    v = compare_outputs(exp, got, 0.0, 0.0, masks={"indices": (none, "all moved")})
    assert v["indices"].status == "n/a" and v["indices"].detail == "all moved"
    # A float array for an integer output is reported, not patched over by the mask.
    as_float = {"indices": np.array([9.0, 2.0, 3.0]), "total": 6.0}
    v = compare_outputs(exp, as_float, 0.0, 0.0, masks={"indices": (keep, "w")})
    assert v["indices"].status == "fail" and "integer" in v["indices"].detail


def test_per_output_tolerances_replace_the_cases():
    exp = {"a": 1.0, "b": 1.0}
    got = {"a": 1.0 + 1e-7, "b": 1.0 + 1e-7}
    v = compare_outputs(exp, got, 0.0, 0.0, tolerances={"a": (0.0, 2e-7)})
    assert (v["a"].status, v["b"].status) == ("pass", "fail")


def test_flag_hints_only_on_the_failing_output_they_name():
    assert "Boundary" in FLAG_HINTS
    exp = {"indices": np.array([1], dtype=np.int64), "total": 1.0}
    got = {"indices": np.array([0], dtype=np.int64), "total": 2.0}
    v = compare_outputs(exp, got, 0.0, 0.0, flags=("Boundary",))
    assert "measure zero" in v["indices"].detail
    assert "measure zero" not in v["total"].detail
    v = compare_outputs(exp, got, 0.0, 0.0)
    assert "measure zero" not in v["indices"].detail


def test_the_command_line_checks_a_float32_port_under_the_float32_profile(capsys):
    """``refcla golden check --precision float32`` reaches the profile (and times units)."""
    import json

    from refcla.cli import main

    adapter = f"{__name__}:Float32Port"
    units = "sumtree,sampling,beta"
    assert main(["golden", "check", "--adapter", adapter, "--units", units, "--json"]) == 1
    as64 = json.loads(capsys.readouterr().out)
    code = main(
        [
            "golden",
            "check",
            "--adapter",
            adapter,
            "--units",
            units,
            "--json",
            "--precision",
            "float32",
        ]
    )
    as32 = json.loads(capsys.readouterr().out)
    assert code == 0 and as32["ok"] and not as64["ok"]
    assert as32["counts"]["n/a"] > as64["counts"]["n/a"]  # e.g. the mass 1e-300
    assert set(as32["unit_seconds"]) == set(units.split(","))
    assert all(t > 0 for t in as32["unit_seconds"].values())
