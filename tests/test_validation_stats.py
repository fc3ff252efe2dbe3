"""validation/stats.py and validation/metrics.py on small inputs with known answers."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("scipy")
VALIDATION = Path(__file__).resolve().parents[1] / "validation"
sys.path.insert(0, str(VALIDATION.parent))
from validation import metrics, stats  # noqa: E402

SEEDS = range(12)


def test_bca_interval_excludes_zero_for_a_clear_paired_effect_and_matches_scipy():
    rng = np.random.default_rng(1)
    b = {s: float(v) for s, v in zip(SEEDS, rng.normal(100, 60, 12), strict=True)}
    # a = b + 10 + small noise: the paired differences are all near +10.
    a = {s: b[s] + 10.0 + float(rng.normal(0, 1)) for s in SEEDS}
    row = stats.compare_paired(a, b, side=1)
    assert row["n"] == 12 and row["ci"] == "95% BCa"
    assert 8.0 < row["ci_low"] < row["difference"] < row["ci_high"] < 12.0
    assert row["verdict"] == "reproduced"
    assert row["wilcoxon_p"] == pytest.approx(2 / 2**12)  # every sign positive, exact
    # The same interval as scipy.stats.bootstrap on the differences with the seed 0.
    from scipy.stats import bootstrap

    d = np.array([a[s] - b[s] for s in SEEDS])
    ref = bootstrap(
        (d,), np.mean, n_resamples=10_000, method="BCa", random_state=np.random.default_rng(0)
    ).confidence_interval
    assert (row["ci_low"], row["ci_high"]) == (ref.low, ref.high)
    # Unpaired, the arms overlap heavily: Welch and Mann-Whitney see no effect.
    assert row["welch_p"] > 0.05 and row["mannwhitney_p"] > 0.05
    # The paper's claim reversed: the same interval contradicts it.
    assert stats.compare_paired(a, b, side=-1)["verdict"] == "contradicted"


def test_an_interval_straddling_zero_is_inconclusive_and_names_the_bound():
    assert stats.verdict(-3.0, 5.0, side=1, n=10).startswith("inconclusive")
    assert "+5" in stats.verdict(-3.0, 5.0, side=1, n=10)
    assert "+3" in stats.verdict(-3.0, 5.0, side=-1, n=10)  # the paper claims a decrease
    assert stats.verdict(1.0, 2.0, side=1, n=10) == "reproduced"
    assert stats.verdict(-2.0, -1.0, side=1, n=10) == "contradicted"


def test_no_interval_is_called_95_percent_and_no_verdict_below_ten_pairs():
    a = {s: float(s) + 5 for s in range(9)}
    b = {s: float(s) for s in range(9)}
    row = stats.compare_paired(a, b)
    assert row["n"] == 9 and "not a 95% interval" in row["ci"]
    assert row["verdict"].startswith("no verdict")
    assert row["ci_low"] == row["ci_high"] == 5.0  # all differences equal: a point
    assert stats.interval_label(10) == "95% BCa"


def test_only_shared_seeds_are_paired():
    seeds, x, y = stats.paired_values({0: 1.0, 1: 2.0, 3: 4.0}, {1: 0.5, 3: 1.0, 7: 9.0})
    assert seeds == [1, 3] and x.tolist() == [2.0, 4.0] and y.tolist() == [0.5, 1.0]


def test_cliffs_delta_on_known_sets():
    assert stats.cliffs_delta([3, 4], [1, 2]) == 1.0
    assert stats.cliffs_delta([1, 2], [3, 4]) == -1.0
    assert stats.cliffs_delta([1, 3], [2, 2]) == 0.0  # one above, one below both
    assert stats.cliffs_delta([1, 2, 3], [2]) == 0.0


def test_censored_runs_rank_last_at_the_shared_censoring_step():
    c = stats.censor([1200, None, 3000, float("nan")], at=5000)
    assert c.tolist() == [1200.0, 5000.0, 3000.0, 5000.0]
    with pytest.raises(ValueError, match="censoring"):
        stats.censor([6000], at=5000)
    # A arm solves early on every seed, B never: every paired difference is negative.
    a = dict(enumerate(stats.censor([1000 + 10 * s for s in SEEDS], at=50_000)))
    b = dict(enumerate(stats.censor([None] * 12, at=50_000)))
    row = stats.compare_paired(a, b, side=-1)  # "learns faster": fewer steps
    assert row["verdict"] == "reproduced" and row["wilcoxon_p"] < 0.001


def test_exact_mcnemar_counts_only_discordant_seeds():
    res = stats.mcnemar_exact([1] * 8 + [0] * 2, [0] * 8 + [0] * 2)
    assert (res["only_a"], res["only_b"]) == (8, 0)
    assert res["p"] == pytest.approx(2 * 0.5**8)
    assert stats.mcnemar_exact([1, 0], [1, 0])["p"] == 1.0
    with pytest.raises(ValueError, match="pair"):
        stats.mcnemar_exact([1, 0], [1])


def test_holm_on_a_textbook_family():
    # m = 4: sorted 0.01, 0.02, 0.03, 0.04 -> 0.04, 0.06, 0.06 (monotone), 0.06.
    assert stats.holm([0.03, 0.01, 0.04, 0.02]) == pytest.approx([0.06, 0.04, 0.06, 0.06])
    assert stats.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    out = stats.holm([0.01, float("nan")])
    assert out[0] == pytest.approx(0.01) and math.isnan(out[1])


def test_sd_ratio_interval_covers_the_ratio_of_a_doubled_spread():
    rng = np.random.default_rng(2)
    base = rng.normal(0, 1, 30)
    a = {s: 2.0 * v for s, v in enumerate(base)}
    b = {s: v for s, v in enumerate(base)}
    r = stats.sd_ratio(a, b)
    assert r["sd_ratio"] == pytest.approx(2.0)
    assert r["ci_low"] == pytest.approx(2.0) and r["ci_high"] == pytest.approx(2.0)
    c = {s: float(v) for s, v in enumerate(rng.normal(0, 3, 30))}
    r2 = stats.sd_ratio(c, b)
    assert r2["ci_low"] < r2["sd_ratio"] < r2["ci_high"] and r2["ci_low"] > 1.0


def test_combined_verdict_is_mixed_when_the_metrics_disagree():
    assert stats.combine_verdicts("reproduced", "reproduced") == "reproduced"
    assert stats.combine_verdicts("reproduced", "inconclusive (x)") == "mixed"
    assert stats.combine_verdicts("inconclusive (a)", "inconclusive (b)") == "inconclusive"


# --------------------------------------------------------------------------- metrics


def _episodes(returns, length=10):
    n = len(returns)
    return np.column_stack(
        [np.arange(1, n + 1), np.arange(1, n + 1) * length, returns, np.full(n, length)]
    ).astype(float)


def test_solved_is_the_first_full_trailing_window_reaching_the_threshold():
    r = [0.0] * 100 + [1000.0] * 100
    # Window e-99..e has mean >= 950 once 95 of its 100 episodes are 1000: e = 195.
    assert metrics.solved(_episodes(r), 950.0) == (1950, 195)
    assert metrics.solved(_episodes([1000.0] * 99), 950.0) == (None, None)
    assert metrics.solved(_episodes([1000.0] * 100), 950.0) == (1000, 100)


def test_evaluation_metrics_and_drops():
    ev = np.array([[1000, 0.0], [2000, 600.0], [3000, 200.0], [4000, 1000.0], [5000, 400.0]])
    assert metrics.eval_area(ev) == pytest.approx(
        (300 + 400 + 600 + 700) * 1000 / 4000
    )  # trapezoids
    # First above 500 (half of 1000) at 600; then 200 < 300 is a drop, 400 < 500 is one.
    assert metrics.drops(ev[:, 1], 1000.0) == 2
    assert metrics.drops(np.array([100.0, 200.0]), 1000.0) == 0
    assert metrics.mean_return_first(np.arange(5.0), 3) == 1.0
    assert math.isnan(metrics.mean_return_first(np.arange(5.0), 6))


def test_a_run_that_may_stop_when_solved_is_read_over_its_min_steps_window():
    """Protocol v1.2: the evaluation metrics read every run over the same window."""
    evals = np.array([[1000.0, 10.0], [2000.0, 20.0], [3000.0, 1000.0]])
    episodes = np.array([[1, 500, 5.0, 500], [2, 3000, 9.0, 2500]])

    def run(config):
        return metrics.Run("r", "a", config, {"steps": 3000}, episodes, evals, Path("."))

    whole = metrics.run_metrics(run({"task": "inverted_pendulum", "seed": 0}))
    windowed = metrics.run_metrics(
        run({"task": "inverted_pendulum", "seed": 0, "stop_when_solved": True, "min_steps": 2000})
    )
    assert whole["run_mean_eval"] == pytest.approx(1030 / 3)
    assert windowed["run_mean_eval"] == pytest.approx(15.0)
    assert windowed["final_eval"] == 20.0
