"""Pieces of the figure scripts that compute numbers (the scripts run end to end in
tests/test_sweep.py on synthetic sweeps)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

VALIDATION = Path(__file__).resolve().parents[1] / "validation"


@pytest.fixture()
def fig6(monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.syspath_prepend(str(VALIDATION))
    sys.modules.pop("fig6_learning", None)
    import fig6_learning

    return fig6_learning


def test_evaluations_land_on_the_grid_point_that_triggered_them(fig6):
    # An evaluation runs at the first episode end at or after k * every, so it belongs to
    # k * every (it used to be drawn one interval late, and the last two collided).
    curves = {
        "a": [(1002, 1.0), (2010, 2.0), (3000, 3.0)],
        "b": [(1000, 1.5), (2500, 2.5), (3000, 3.5)],
    }
    xs, m = fig6.eval_matrix(curves, every=1000, steps=3000)
    np.testing.assert_array_equal(xs, [1000, 2000, 3000])
    np.testing.assert_array_equal(m, [[1.0, 2.0, 3.0], [1.5, 2.5, 3.5]])


def test_a_long_episode_leaves_the_skipped_grid_point_empty(fig6):
    xs, m = fig6.eval_matrix({"a": [(1000, 1.0), (3200, 3.0)]}, every=1000, steps=4000)
    np.testing.assert_array_equal(xs, [1000, 3000])
    np.testing.assert_array_equal(m, [[1.0, 3.0]])


def test_the_final_evaluation_is_drawn_at_the_run_length(fig6):
    xs, m = fig6.eval_matrix({"a": [(1502, 1.0), (3010, 2.0), (4000, 3.0)]}, 1500, 4000)
    np.testing.assert_array_equal(xs, [1500, 3000, 4000])
    np.testing.assert_array_equal(m, [[1.0, 2.0, 3.0]])


def test_the_training_curve_is_the_trailing_mean_as_of_each_step(fig6):
    # Run a: episodes end at steps 10, 30, 35, 100 with returns 1, 3, 5, 7; window 2.
    a = np.array([[1, 10, 1.0, 10], [2, 30, 3.0, 20], [3, 35, 5.0, 5], [4, 100, 7.0, 65]])
    b = np.array([[1, 50, 2.0, 50], [2, 60, 4.0, 10]])
    m = fig6.train_matrix([a, b], 2, np.array([5, 10, 34, 60, 99, 100]))
    nan = np.nan
    # a: nothing before step 10; then trailing means 1, (1+3)/2, (3+5)/2 at 35..99, (5+7)/2.
    np.testing.assert_array_equal(m[0], [nan, 1.0, 2.0, 4.0, 4.0, 6.0])
    # b: first episode ends at 50, its last step is 60: no value after it.
    np.testing.assert_array_equal(m[1], [nan, nan, nan, 3.0, nan, nan])


def test_an_arm_of_many_short_episodes_does_not_stretch_the_training_axis(fig6):
    # Same steps, 100x the episodes: both runs give values on the same step grid.
    few = np.array([[1, 500, 10.0, 500], [2, 1000, 20.0, 500]])
    many = np.column_stack(
        [np.arange(1, 201), np.arange(5, 1001, 5), np.ones(200), 5 * np.ones(200)]
    )
    m = fig6.train_matrix([few, many], 10, np.array([500, 1000]))
    np.testing.assert_array_equal(m, [[10.0, 15.0], [1.0, 1.0]])


def _v1_results(tmp_path, name, seeds, drop=()):
    """A synthetic run of a committed v1 spec; the runs in ``drop`` made unfinished."""
    pytest.importorskip("scipy")
    from refcla.run import sweep

    sys.path.insert(0, str(VALIDATION.parent))  # validation.synthetic_run for the workers
    spec = sweep.resolve_spec(
        dict(
            sweep.load_spec(VALIDATION / "sweeps" / f"{name}.toml"),
            run="validation.synthetic_run:synthetic_run",
        ),
        seeds=seeds,
        overrides={"steps": 6000},
    )
    out = tmp_path / "results" / name
    assert sweep.run_sweep(spec, out, jobs=1, progress=False).ok
    for r in sweep.expand(spec):
        if any(r.run_id.startswith(prefix) and r.label == label for prefix, label in drop):
            (out / "runs" / r.run_id / "summary.json").unlink()
    sweep.collect(out)
    return out


def test_fig6_on_a_half_done_sweep_reports_n_per_arm_and_pairs_shared_seeds(
    fig6, tmp_path, monkeypatch
):
    import _common

    # per+smallest has only seed 0; PER M=10000 lacks seed 2.
    drop = [("ip-per+smallest-N1000-phi1-s1-", "per+smallest N=1000")]
    drop += [("ip-per+smallest-N1000-phi1-s2-", "per+smallest N=1000")]
    drop += [("ip-per-N10000-phi1-s2-", "PER M=10000")]
    out = _v1_results(tmp_path, "v1_fig6_ip", 3, drop)
    figures = tmp_path / "figures"
    monkeypatch.setattr(fig6, "FIGURES", figures)
    monkeypatch.setattr(_common, "FIGURES", figures)
    assert (
        fig6.main(["--ip", str(out), "--idp", str(tmp_path / "none"), "--n-resamples", "200"]) == 0
    )
    summary = {r["label"]: r for r in _common.read_csv(figures / "fig6_v1_summary.csv")}
    assert {k: int(v["n"]) for k, v in summary.items()} == {
        "PER M=10000": 2,
        "PER M=1102 (equal memory)": 3,
        "PER+CLA N=1000 (M=1102)": 3,
        "per+smallest N=1000": 1,
    }
    assert all(int(v["n_expected"]) == 3 for v in summary.values())
    rows = _common.read_csv(figures / "fig6_v1_comparisons.csv")
    assert {r["metric"] for r in rows} >= {
        "steps_to_solved", "episodes_to_solved", "mean_train_return_1E", "run_mean_eval",
        "eval_area", "final_eval", "drops", "fraction_solved", "sd_ratio_run_mean_eval",
        "verdict",
    }  # fmt: skip
    by = {(r["versus"], r["metric"]): r for r in rows}
    assert by[("PER M=10000", "run_mean_eval")]["seeds"] == "0 1"
    assert by[("per+smallest N=1000", "run_mean_eval")]["n"] == "1"
    # n < 10: no interval is called 95 % and no verdict is drawn.
    row = by[("PER M=1102 (equal memory)", "run_mean_eval")]
    assert "not a 95% interval" in row["ci"] and row["verdict"].startswith("no verdict")
    assert row["holm_wilcoxon_p"] != ""
    # The legend states memory and n; the curves CSV the n of each point.
    curves = _common.read_csv(figures / "fig6_v1_curves.csv")
    assert {int(r["n"]) for r in curves if r["label"] == "per+smallest N=1000"} == {1}


def test_the_planned_seeds_are_the_committed_specs_when_the_folder_ran_its_plan(fig6, tmp_path):
    """A sweep run seed-major with ``--seeds 4`` records four seeds in its spec.json; the
    figure's "n of N" must still count against the committed spec's 30."""
    import json

    import _common

    from refcla.run import sweep

    committed = sweep.load_spec(VALIDATION / "sweeps" / "v1_fig6_ip.toml")
    planned = max(len(g["seed"]) for g in sweep.resolve_spec(committed)["grid"])
    assert planned == 30

    def folder(name, **kwargs):
        out = tmp_path / name
        out.mkdir()
        spec = sweep.resolve_spec(committed, **kwargs)
        (out / "spec.json").write_text(json.dumps(spec))
        return out

    assert _common.planned_seeds(folder("part", seeds=4)) == 30
    # Another configuration (here a shorter run) is not the committed plan: its own seeds.
    assert _common.planned_seeds(folder("other", seeds=4, overrides={"steps": 6000})) == 4
    assert _common.planned_seeds(tmp_path / "missing") is None


@pytest.fixture()
def ip_sensitivity(monkeypatch):
    pytest.importorskip("matplotlib")
    pytest.importorskip("scipy")
    monkeypatch.syspath_prepend(str(VALIDATION))
    sys.modules.pop("ip_sensitivity", None)
    import ip_sensitivity

    return ip_sensitivity


def test_a_zero_difference_does_not_cross_the_baseline(ip_sensitivity):
    # A cell whose mean difference is exactly 0 has not moved the difference across 0
    # (np.sign(0) != np.sign(x) used to call it a crossing); a zero baseline has no side.
    crosses = ip_sensitivity.crosses_baseline
    assert crosses(0.0, 5.0) is False
    assert crosses(0.0, -5.0) is False
    assert crosses(-1.0, 5.0) is True
    assert crosses(2.0, 5.0) is False
    assert crosses(3.0, 0.0) == ""
    assert crosses(float("nan"), 1.0) == ""


def test_the_paired_values_are_reported_in_seed_order(ip_sensitivity):
    # Protocol v1.1 item 7: the sign change is reported with the paired values.
    d = ip_sensitivity.paired_differences({2: 5.0, 0: 1.0, 1: 2.0}, {0: 0.5, 1: 3.0, 3: 9.0})
    assert d == "0.5 -1"


def test_all_censored_needs_every_run_of_both_arms_at_the_run_length(ip_sensitivity):
    censored = {"mean_a": 20000.0, "mean_b": 20000.0}
    assert ip_sensitivity.all_censored([censored, censored], 20000)
    assert not ip_sensitivity.all_censored(
        [censored, {"mean_a": 15000.0, "mean_b": 20000.0}], 20000
    )
    assert not ip_sensitivity.all_censored([], 20000)
