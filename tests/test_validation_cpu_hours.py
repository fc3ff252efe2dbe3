"""validation/cpu_hours.py on hand-made results folders of the committed v1 Fig. 6 plan."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

VALIDATION = Path(__file__).resolve().parents[1] / "validation"


@pytest.fixture()
def ch(monkeypatch):
    pytest.importorskip("tomllib")  # the committed specs are TOML (Python >= 3.11)
    monkeypatch.syspath_prepend(str(VALIDATION))
    for name in ("cpu_hours", "_common"):
        sys.modules.pop(name, None)
    import cpu_hours

    return cpu_hours


def _finish(folder: Path, rid: str, wall: object) -> None:
    run = folder / "runs" / rid
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"wall_time_s": wall}))


def test_the_plan_is_the_committed_spec_four_arms_by_thirty_seeds(ch):
    planned = ch.plan("v1_fig6_ip")
    assert len(planned) == 120
    assert sorted(set(planned.values())) == list(range(30))
    assert all(list(planned.values()).count(s) == 4 for s in range(30))


def test_complete_seeds_counts_a_prefix_of_whole_seeds(ch):
    planned = {"a0": 0, "b0": 0, "a1": 1, "b1": 1, "a2": 2, "b2": 2}
    assert ch.complete_seeds(planned, set()) == 0
    assert ch.complete_seeds(planned, {"a0"}) == 0
    assert ch.complete_seeds(planned, {"a0", "b0", "a1"}) == 1
    # seed 2 complete but seed 1 not: a seed-major count stops at the first gap
    assert ch.complete_seeds(planned, {"a0", "b0", "a2", "b2"}) == 1
    assert ch.complete_seeds(planned, set(planned)) == 3


def test_row_counts_plan_runs_other_runs_and_sums_every_finished_wall_time(ch, tmp_path):
    planned = ch.plan("v1_fig6_ip")
    seed0 = [rid for rid, s in planned.items() if s == 0]
    seed1 = [rid for rid, s in planned.items() if s == 1]
    folder = tmp_path / "v1_fig6_ip"
    for rid in seed0 + seed1[:2]:
        _finish(folder, rid, 1800.0)
    _finish(folder, "ip-per-N10000-phi1-s0-00000000", 3600)  # outside the plan
    (folder / "runs" / seed1[2]).mkdir()  # in progress: no summary.json
    row = ch.sweep_row("v1_fig6_ip", root=tmp_path)
    assert row["finished runs"] == "6 of 120"
    assert row["complete seeds"] == "1 of 30"
    assert row["other finished runs"] == 1
    assert row["CPU-h"] == "4.0"  # 6 x 0.5 h + 1 h
    table = ch.markdown([row])
    assert table.splitlines()[2] == "| v1_fig6_ip | 6 of 120 | 1 of 30 | 1 | 4.0 |"


@pytest.mark.parametrize("wall", [None, -1.0, "12", True, float("nan")])
def test_a_summary_without_a_duration_is_refused_by_name(ch, tmp_path, wall):
    folder = tmp_path / "v1_fig6_ip"
    rid = next(iter(ch.plan("v1_fig6_ip")))
    _finish(folder, rid, wall)
    with pytest.raises(ValueError, match=rf"{rid}.*wall_time_s"):
        ch.sweep_row("v1_fig6_ip", root=tmp_path)


def test_an_unknown_sweep_name_is_a_usage_error(ch, capsys):
    with pytest.raises(SystemExit) as e:
        ch.main(["no_such_sweep"])
    assert e.value.code == 2
    assert "validation/sweeps/no_such_sweep.toml" in capsys.readouterr().err
