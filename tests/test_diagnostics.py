"""validation/diagnostic_run.py: the buffer diagnostics of protocol v1 (decision VA2).

A diagnostic run must train bit for bit as a plain run, measure what it says, and resume.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from refcla.run import sweep

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from validation.diagnostic_run import (  # noqa: E402
    BufferDiagnostics,
    diagnostic_run,
    lag1_autocorrelation,
)

# A short IDP run that segments several times (N = 200) and checkpoints.
CONFIG = {
    "task": "inverted_double_pendulum",
    "scheme": "per+cla",
    "capacity": 200,
    "phi": 1.0,
    "seed": 3,
    "steps": 1400,
    "warmup": 300,
    "eval_every": 400,
    "eval_episodes": 1,
    "checkpoint_every": 0,
}


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _same_run_files(a: Path, b: Path) -> None:
    for name in ("episodes.csv", "eval.csv", "config.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    with np.load(a / "lifetimes.npz") as za, np.load(b / "lifetimes.npz") as zb:
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            np.testing.assert_array_equal(za[k], zb[k])


def test_lag1_autocorrelation_on_known_series():
    ramp = np.arange(10.0)[:, None]
    # sum (x_k - m)(x_k+1 - m) / sum (x_k - m)^2 for 0..9: 57.75 / 82.5 = 0.7
    assert lag1_autocorrelation(ramp) == pytest.approx(0.7)
    alternating = np.array([1.0, -1.0] * 4)[:, None]
    assert lag1_autocorrelation(alternating) == pytest.approx(-7 / 8)
    # Coordinates that do not vary are left out; the others are averaged.
    two = np.column_stack([np.arange(10.0), np.full(10, 3.0), np.array([1.0, -1.0] * 5)])
    assert lag1_autocorrelation(two) == pytest.approx((0.7 - 9 / 10) / 2)
    assert math.isnan(lag1_autocorrelation(np.ones((5, 2))))
    with pytest.raises(ValueError, match="states"):
        lag1_autocorrelation(np.ones(5))
    with pytest.raises(ValueError, match="window"):
        BufferDiagnostics(0)


def test_a_diagnostic_run_trains_bit_for_bit_as_a_plain_run(tmp_path):
    plain = sweep.train_run(dict(CONFIG), tmp_path / "plain")
    diag = diagnostic_run(dict(CONFIG), tmp_path / "diag")
    _same_run_files(tmp_path / "plain", tmp_path / "diag")
    for k in ("episodes", "updates", "final_eval_return", "best_eval_return", "solved_step"):
        assert plain[k] == diag[k], k
    rows = _rows(tmp_path / "diag" / "diagnostics.csv")
    batch = [r for r in rows if r["kind"] == "batch"]
    seg = [r for r in rows if r["kind"] == "segmentation"]
    # One batch row per window of eval_every steps with updates (after warm-up: 301..1400).
    assert [int(r["step"]) for r in batch] == [400, 800, 1200, 1400]
    assert sum(int(r["count"]) for r in batch) == plain["updates"]
    # Segmentations at every N-th write: steps 200, 400, ..., 1400.
    assert [int(r["step"]) for r in seg] == list(range(200, 1401, 200))
    assert seg[0]["stale_boundaries"] == "" and seg[1]["stale_boundaries"] != ""
    # phi = 1: the new boundaries are those of the fresh segmentation of all N.
    assert all(float(r["stale_new"]) == 0.0 for r in seg)
    stale = [float(r["stale_boundaries"]) for r in seg[1:]]
    assert all(0.0 <= s <= 1.0 for s in stale)
    for r in batch:
        assert 1.0 <= float(r["mean_sample_age"]) <= 200.0
        assert -1.0 <= float(r["lag1_autocorr"]) <= 1.0


def test_fifo_buffer_ages_are_exact_and_phi_below_one_is_measured(tmp_path):
    # Plain PER, FIFO: once full, the stored ages are 1 .. N, mean (N + 1) / 2.
    per = dict(CONFIG, scheme="per", capacity=150, steps=900, eval_every=300)
    diagnostic_run(per, tmp_path / "per")
    rows = _rows(tmp_path / "per" / "diagnostics.csv")
    assert {r["kind"] for r in rows} == {"batch"}
    # Windows of 300 steps with updates (after the 300 warm-up steps): 301-600, 601-900.
    assert [float(r["mean_buffer_age"]) for r in rows] == [75.5, 75.5]
    # phi = 1/4: boundaries from the 50 newest records; the error is measured.
    quarter = dict(CONFIG, phi=0.25, steps=1000)
    diagnostic_run(quarter, tmp_path / "q")
    seg = [r for r in _rows(tmp_path / "q" / "diagnostics.csv") if r["kind"] == "segmentation"]
    assert len(seg) == 5 and any(float(r["stale_new"]) > 0.0 for r in seg)


class _Interrupted(Exception):
    pass


def test_an_interrupted_diagnostic_run_resumes_to_the_same_files(tmp_path, monkeypatch):
    from refcla.run import train

    config = dict(CONFIG, checkpoint_every=400)
    diagnostic_run(dict(config), tmp_path / "whole")
    evaluate = train.Trainer.evaluate

    def interrupt_at_1200(self):
        if self.t >= 1200:
            raise _Interrupted
        return evaluate(self)

    monkeypatch.setattr(train.Trainer, "evaluate", interrupt_at_1200)
    with pytest.raises(_Interrupted):
        diagnostic_run(dict(config), tmp_path / "cut")
    assert (tmp_path / "cut" / "diagnostics.partial.json").exists()
    assert not (tmp_path / "cut" / "summary.json").exists()
    monkeypatch.setattr(train.Trainer, "evaluate", evaluate)
    diagnostic_run(dict(config), tmp_path / "cut")
    _same_run_files(tmp_path / "whole", tmp_path / "cut")
    assert (tmp_path / "whole" / "diagnostics.csv").read_bytes() == (
        tmp_path / "cut" / "diagnostics.csv"
    ).read_bytes()
    assert not (tmp_path / "cut" / "diagnostics.partial.json").exists()


def test_a_sweep_checks_diagnostic_configs_before_any_run(tmp_path):
    spec = sweep.resolve_spec(
        {
            "name": "d",
            "run": "validation.diagnostic_run:diagnostic_run",
            "config": {"steps": 300, "warmpu": 10},
            "grid": [{"scheme": "per", "capacity": 100}],
        }
    )
    with pytest.raises(ValueError, match="warmpu"):
        sweep.run_sweep(spec, tmp_path / "out", jobs=1, progress=False)
    assert not (tmp_path / "out").exists()
