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
