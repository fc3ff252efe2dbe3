"""The statistical mode of the cross-check kit (decisions PS6-PS8).

refcla's own sampler passes; samplers that draw ∝ p instead of p^α, with α off by 0.1,
with the first leaf over-sampled, from a padding slot or with weights on p are flagged;
the false-alarm rate measured over many seeds matches the stated one, and the stated
power matches the measured one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from refcla.golden.adapter import PythonClient
from refcla.golden.statistical import (
    FAMILY_ALPHA,
    RefclaSampler,
    Scenario,
    chi2_isf,
    chi2_sf,
    chi2_test,
    default_scenarios,
    holm,
    main,
    ncx2_sf,
    pooled_bins,
    power,
    power_table,
    run,
)


class IIDSampler:
    """An exact i.i.d. sampler: P(j) ∝ p^(α + shift), the first mass times ``first``."""

    def __init__(self, alpha_shift=0.0, first=1.0, proportional_to_p=False, capabilities=None):
        self.alpha_shift, self.first, self.prop = alpha_shift, first, proportional_to_p
        if capabilities is not None:
            self.capabilities = capabilities

    def masses(self, alpha, epsilon, td_errors):
        p = np.abs(td_errors) + epsilon
        return p ** (alpha + self.alpha_shift) if not self.prop else p.copy()

    def sample_indices(
        self, capacity, alpha, epsilon, td_errors, beta, weight_norm, batch_size, n_batches, seed
    ):
        rng = np.random.default_rng(seed)
        m = self.masses(alpha, epsilon, td_errors)
        m[0] *= self.first
        idx = rng.choice(m.size, size=(n_batches, batch_size), p=m / m.sum())
        true_m = (np.abs(td_errors) + epsilon) ** alpha
        m_min = true_m[idx].min(axis=1, keepdims=True) if weight_norm == "batch" else true_m.min()
        return {"indices": idx.astype(np.int64), "weights": (true_m[idx] / m_min) ** -beta}


def _run(adapter, **kw):
    return run(PythonClient(adapter, name=type(adapter).__name__), **kw)


def _statuses(report, check):
    return {r.scenario.name: r.checks[check][0] for r in report.results}


# --------------------------------------------------------------------------- maths


def test_chi2_functions_match_scipy():
    for df in (1, 2, 15, 63, 997):
        for x in (0.5, df * 0.8, df, df * 1.3 + 5, df + 40 * math.sqrt(df)):
            assert chi2_sf(x, df) == pytest.approx(stats.chi2.sf(x, df), rel=1e-9, abs=1e-300)
        for p in (0.5, 1e-3, 3.3e-4):
            assert chi2_isf(p, df) == pytest.approx(stats.chi2.isf(p, df), rel=1e-9)
        for nc in (0.0, 3.0, 50.0, 400.0):
            x = stats.chi2.isf(1e-3, df)
            assert ncx2_sf(x, df, nc) == pytest.approx(
                stats.ncx2.sf(x, df, nc) if nc else stats.chi2.sf(x, df), rel=1e-7, abs=1e-12
            )
    with pytest.raises(ValueError):
        chi2_sf(1.0, 0)
    with pytest.raises(ValueError):
        chi2_isf(1.0, 3)


def test_pooling_keeps_every_bin_at_the_minimum_and_depends_on_p_only():
    expected = np.array([0.1, 0.2, 50.0, 3.0, 2.0, 0.5, 100.0, 4.9])
    bins = pooled_bins(expected)
    sums = np.bincount(bins, weights=expected)
    assert sums.min() >= 5 and math.isclose(sums.sum(), expected.sum())
    assert bins[2] != bins[6]  # large leaves keep their own bins
    counts = np.array([0, 0, 52, 3, 2, 1, 99, 4], dtype=float)
    stat, df, p = chi2_test(counts, expected / expected.sum())
    assert df == bins.max() and 0 < p <= 1


def test_holm_is_a_step_down_rule():
    assert holm([0.01, 0.04, 0.03], 0.05) == [True, False, False]  # 0.01 <= 0.05/3 only
    assert holm([0.001, 0.02, 0.04], 0.05) == [True, True, True]
    assert holm([0.3, 0.001], 0.05) == [False, True]


# --------------------------------------------------------------------------- verdicts


def test_refclas_sampler_passes_at_the_default_size():
    report = _run(RefclaSampler())
    assert report.ok, report.format_table()
    assert all(set(r.checks) == {"support", "frequencies", "weights"} for r in report.results)
    assert report.n_batches * report.batch_size == 128_000


@pytest.mark.parametrize(
    "mutant",
    [
        IIDSampler(proportional_to_p=True),  # ∝ p instead of p^α
        IIDSampler(alpha_shift=0.1),  # α off by 0.1
        IIDSampler(alpha_shift=-0.1),
        IIDSampler(first=2.0),  # the first leaf over-sampled (mass doubled)
    ],
)
def test_a_wrong_sampling_distribution_is_flagged(mutant):
    report = _run(mutant)
    assert not report.ok
    freq = _statuses(report, "frequencies")
    assert "fail" in freq.values()
    assert set(_statuses(report, "weights").values()) == {"pass"}  # weights follow Eq. (8)
    if mutant.first != 1.0:
        assert freq["steep"] == "fail"


def test_an_exact_iid_sampler_passes():
    assert _run(IIDSampler(), seed=12345).ok


class _PaddingSampler(RefclaSampler):
    """Draws one empty slot of a filling buffer (a uniform rounding up to the end)."""

    def sample_indices(self, **kw):
        out = super().sample_indices(**kw)
        if kw["capacity"] > len(kw["td_errors"]):
            out["indices"][7, 3] = kw["capacity"] - 1
        return out


class _WeightsOnP(RefclaSampler):
    def sample_indices(self, **kw):
        out = super().sample_indices(**kw)
        p = np.abs(kw["td_errors"]) + kw["epsilon"]
        pi = p[out["indices"]]
        out["weights"] = (pi / pi.min(axis=1, keepdims=True)) ** -kw["beta"]
        return out


def test_a_padding_index_fails_support_exactly():
    report = _run(_PaddingSampler())
    r = {x.scenario.name: x for x in report.results}["filling"]
    status, detail = r.checks["support"]
    assert status == "fail" and "1 of 128000 indices outside the filled slots 0..63" in detail
    assert "batch 7, position 3: 99" in detail


def test_weights_are_checked_against_eq8_on_the_returned_indices():
    report = _run(_WeightsOnP(), n_batches=50)
    assert set(_statuses(report, "weights").values()) == {"fail"}
    assert set(_statuses(report, "frequencies").values()) == {"pass"}
    assert "differ from Eq. (8) on the returned indices" in report.results[0].checks["weights"][1]


def test_float32_weights_get_the_float32_tolerance():
    class Weights32(RefclaSampler):
        def sample_indices(self, **kw):
            out = super().sample_indices(**kw)
            out["weights"] = out["weights"].astype(np.float32)
            return out

    assert not _run(Weights32(), n_batches=20).ok
    assert _run(Weights32(), n_batches=20, precision="float32").ok


def test_capabilities_narrow_the_family_and_absent_weights_are_na():
    caps = {
        "methods": {
            "stratified_sample": {"inputs": {"weight_norm": ["global"]}, "absent": ["weights"]}
        }
    }
    report = _run(IIDSampler(capabilities=caps), n_batches=20)
    assert report.ok
    assert {r.scenario.weight_norm for r in report.results} == {"global"}
    assert set(_statuses(report, "weights").values()) == {"n/a"}
    assert any("the adapter declares only it" in n for n in report.notes)


def test_bad_arguments_are_refused_before_any_call():
    calls = []

    class Spy(RefclaSampler):
        def sample_indices(self, **kw):
            calls.append(kw)
            return super().sample_indices(**kw)

    for kw in (
        {"n_batches": 0},
        {"batch_size": 2.5},
        {"family_alpha": 1.0},
        {"precision": "float16"},
    ):
        with pytest.raises(ValueError):
            _run(Spy(), **kw)
    assert calls == []


def test_a_missing_or_misshapen_output_fails_with_a_reason():
    class NoWeights(RefclaSampler):
        def sample_indices(self, **kw):
            return {"indices": super().sample_indices(**kw)["indices"]}

    class FloatIdx(RefclaSampler):
        def sample_indices(self, **kw):
            return {"indices": super().sample_indices(**kw)["indices"].astype(float)}

    r = _run(NoWeights(), n_batches=5)
    assert r.results[0].checks["weights"][0] == "fail"
    assert "declare stratified_sample absent weights" in r.results[0].checks["weights"][1]
    r = _run(FloatIdx(), n_batches=5)
    assert r.results[0].checks["support"] == ("fail", "indices must be integers, got float64")


# --------------------------------------------------------------------------- rates


def test_measured_false_alarm_rate_matches_the_stated_rate():
    """300 runs of an exact i.i.d. sampler at a family-wise rate of 0.05 (the same code
    path as the default 1e-3, where 300 runs would expect 0.3 alarms)."""
    runs, rate = 300, 0.05
    alarms = sum(
        not _run(IIDSampler(), n_batches=10, family_alpha=rate, seed=1000 * s).ok
        for s in range(runs)
    )
    lo, hi = stats.binom.ppf([0.0005, 0.9995], runs, rate)
    assert lo <= alarms <= hi, alarms


def test_stratified_sampling_is_conservative():
    """refcla's stratified sampler draws less variable counts: far fewer alarms."""
    runs, rate = 100, 0.05
    alarms = sum(
        not _run(RefclaSampler(), n_batches=10, family_alpha=rate, seed=1000 * s).ok
        for s in range(runs)
    )
    assert alarms <= stats.binom.ppf(0.9995, runs, rate)


def test_stated_power_is_the_measured_power():
    """At the α shift the power table gives for the steep scenario, an exact i.i.d.
    sampler is flagged in about 90 % of runs."""
    steep = [s for s in default_scenarios() if s.name == "steep"]
    (row,) = power_table(steep, n_batches=100)
    runs = 200
    hits = sum(
        not _run(
            IIDSampler(alpha_shift=row["alpha_up"]), scenarios=steep, n_batches=100, seed=7 * s
        ).ok
        for s in range(runs)
    )
    lo, hi = stats.binom.ppf([0.0005, 0.9995], runs, 0.9)
    assert lo <= hits <= hi, hits


def test_power_is_the_noncentral_chi2_tail():
    p0 = np.full(10, 0.1)
    p1 = p0.copy()
    p1[0], p1[1] = 0.12, 0.08
    nc = 1000 * (0.02**2 / 0.1) * 2
    assert power(p0, p1, 1000, 0.01) == pytest.approx(
        stats.ncx2.sf(stats.chi2.isf(0.01, 9), 9, nc), rel=1e-6
    )


def test_default_power_table_figures():
    rows = {r["scenario"]: r for r in power_table()}
    assert rows["paper"]["draws"] == 128_000
    assert 0.04 < rows["paper"]["alpha_up"] < 0.07  # the docs' table
    assert rows["steep"]["first_leaf"] < 0.05
    # The three frequency scenarios; "single" (batches of one, decision PK6) is there for
    # the lone IS weight and the support, its 2000 draws are a weak frequency test.
    frequency = [rows[name] for name in ("paper", "filling", "steep")]
    assert all(r["power_alpha_plus_0.1"] > 0.999 for r in frequency)
    assert all(r["power_proportional_to_p"] > 0.999 for r in frequency)
    assert rows["single"]["draws"] == 2000 and rows["single"]["bins"] == 4
    assert rows["single"]["power_alpha_plus_0.1"] < 0.5


def test_a_float32_weight_fails_under_float64_and_passes_under_float32():
    """PK5/PK6: a port that hands back a float32 IS weight (TorchRL's float64 buffer at
    batch size 1) fails the weights check of the float64 profile, with the dtype named."""

    class Narrow(RefclaSampler):
        def sample_indices(self, **kw):
            out = super().sample_indices(**kw)
            if kw["batch_size"] == 1:
                out["weights"] = out["weights"].astype(np.float32)
            return out

    report = run(PythonClient(Narrow(), name="narrow"), n_batches=200)
    by_name = {r.scenario.name: r.checks for r in report.results}
    status, detail = by_name["single"]["weights"]
    assert status == "fail" and "returned as float32" in detail
    assert all(by_name[n]["weights"][0] == "pass" for n in ("paper", "filling", "steep"))
    doc = report.to_json()
    single = next(s for s in doc["scenarios"] if s["name"] == "single")
    assert single["checks"]["weights"]["category"] == "unexplained"
    relaxed = run(PythonClient(Narrow(), name="narrow"), n_batches=200, precision="float32")
    assert {r.scenario.name: r.checks for r in relaxed.results}["single"]["weights"][0] == "pass"


def test_the_cli_entry_point(capsys):
    assert main(["--batches", "20"]) == 0
    assert "statistical mode, 4 scenarios x 20 batches of 64 (single: 1)" in capsys.readouterr().out
    assert main(["--power", "--batches", "20"]) == 0
    assert "smallest deviations" in capsys.readouterr().out
    assert main(["--batches", "0"]) == 2
    assert "n_batches must be an integer >= 1" in capsys.readouterr().err
    assert FAMILY_ALPHA == 1e-3


def test_scenarios_are_an_input():
    a, b = default_scenarios(1), default_scenarios(2)
    assert not np.array_equal(a[0].td_errors, b[0].td_errors)
    assert np.array_equal(default_scenarios(1)[0].td_errors, a[0].td_errors)
    sc = Scenario("x", 4, np.array([1.0, -3.0]), 0.0, 1.0, 0.5, "batch")
    assert np.allclose(sc.probabilities(), [0.25, 0.75])


@pytest.mark.slow
def test_false_alarm_rate_at_the_stated_family_rate():
    """5000 runs at the default family-wise rate 1e-3 (about 15 s)."""
    runs = 5000
    alarms = sum(not _run(IIDSampler(), n_batches=10, seed=1000 * s).ok for s in range(runs))
    lo, hi = stats.binom.ppf([0.0005, 0.9995], runs, FAMILY_ALPHA)
    assert lo <= alarms <= hi, alarms


def test_weights_are_checked_for_a_port_without_injectable_randomness():
    """A port that draws its own randomness (every peer) still gets Eq. (8) checked on the
    indices it returned: only a declared absence makes the weights n/a here."""

    class WeightsOnP(IIDSampler):
        def sample_indices(self, **kw):
            out = super().sample_indices(**kw)
            p = np.abs(kw["td_errors"]) + kw["epsilon"]
            pi = p[out["indices"]]
            out["weights"] = (pi / pi.min(axis=1, keepdims=True)) ** -kw["beta"]
            return out

    caps = {"injectable_randomness": False}
    good = _run(IIDSampler(capabilities=caps), n_batches=20)
    assert set(_statuses(good, "weights").values()) == {"pass"}
    bad = _run(WeightsOnP(capabilities=caps), n_batches=20)
    assert set(_statuses(bad, "weights").values()) == {"fail"}
