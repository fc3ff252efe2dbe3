"""The claims table (validation/claims_table.py) on CSVs that the real figure scripts write
from synthetic sweeps (validation/synthetic_run.py), and on copies of them whose intervals
and n are set by hand to put a claim on either side of the rule."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

VALIDATION = Path(__file__).resolve().parents[1] / "validation"
SYNTHETIC = "validation.synthetic_run:synthetic_run"
SCRIPTS = ("fig6_learning", "fig7_buffer_size", "claims_buffer", "ip_sensitivity", "precision")
SWEEPS = ("v1_fig6_ip", "v1_fig7_ip", "v1_buffer_idp", "v1_ip_sensitivity", "precision")


@pytest.fixture(scope="module")
def synthetic_figures(tmp_path_factory) -> Path:
    """The five scripts' CSVs from 3-seed, 6,000-step synthetic sweeps (IP Figs. 6-7 only,
    so the IDP rows of those figures stay "not run")."""
    pytest.importorskip("matplotlib")
    pytest.importorskip("scipy")
    from refcla.run import sweep

    root = tmp_path_factory.mktemp("claims")
    results, figures = root / "results", root / "figures"
    for name in SWEEPS:
        spec = sweep.resolve_spec(
            dict(sweep.load_spec(VALIDATION / "sweeps" / f"{name}.toml"), run=SYNTHETIC),
            seeds=3,
            overrides={"steps": 6000},
        )
        assert sweep.run_sweep(spec, results / name, jobs=1, progress=False).ok
    # synthetic_run writes no speed; precision.py reads one (its speed figure, not the rule).
    for path in (results / "precision" / "runs").glob("*/summary.json"):
        path.write_text(json.dumps(dict(json.loads(path.read_text()), steps_per_s=100.0)))
    env = dict(os.environ, REFCLA_RESULTS=str(results), REFCLA_FIGURES=str(figures))
    env.update(MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    for script in SCRIPTS:
        done = subprocess.run(
            [sys.executable, str(VALIDATION / f"{script}.py"), "--n-resamples", "200"],
            cwd=VALIDATION,
            env=env,
            capture_output=True,
            text=True,
        )
        assert done.returncode == 0, done.stderr
    return figures


@pytest.fixture()
def ct(monkeypatch):
    monkeypatch.syspath_prepend(str(VALIDATION))
    for name in ("claims_table", "precision", "comparisons", "stats", "metrics", "_common"):
        sys.modules.pop(name, None)
    import claims_table

    return claims_table


@pytest.fixture()
def figures(synthetic_figures, tmp_path) -> Path:
    """A private copy of the synthetic CSVs, free to edit."""
    out = tmp_path / "figures"
    shutil.copytree(synthetic_figures, out)
    return out


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _write(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def _set(ct, row: dict, n: int, lo: float, hi: float) -> None:
    """Give a comparison row n and an interval, with the verdict the rule stores."""
    import stats

    row.update(n=str(n), ci_low=repr(lo), ci_high=repr(hi), difference=repr((lo + hi) / 2))
    if row.get("verdict", "") and "side" in row and row["side"] != "":
        row["verdict"] = stats.verdict(lo, hi, side=int(float(row["side"])), n=n)


def _fix_combined(rows: list[dict], keys: tuple[str, ...], primary: str) -> None:
    """Rewrite each comparison's stored combined verdict as the figure scripts would."""
    import stats

    groups: dict = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), {})[r["metric"]] = r
    for by in groups.values():
        if "verdict" in by:
            by["verdict"]["verdict"] = stats.combine_verdicts(
                by[primary]["verdict"], by["run_mean_eval"]["verdict"]
            )


def _by_id(ct, figures: Path) -> dict[str, dict]:
    return {r["id"]: r for r in ct.build(figures)}


# --------------------------------------------------------------------------- rows


def test_every_claim_has_a_row_and_a_half_done_sweep_gives_no_verdict(ct, figures):
    rows = _by_id(ct, figures)
    kinds = ("fig6.equal", "fig6.m10000", "fig6.smallest", "stable", "shorter", "fig7")
    expected = {f"{k}.{t}" for t in ("IP", "IDP") for k in kinds}
    expected |= {"correlation.IDP", "stale.phi1.IDP", "stale.phi0.5.IDP", "stale.phi0.25.IDP"}
    expected |= {"frozen.f1.IDP", "frozen.tail.IDP", "precision", "ip.summary.IP"}
    expected |= {f"ip.{f}.IP" for f in ct.IP_FACTORS}
    assert set(rows) == expected
    for key in ("fig6.equal.IP", "fig6.m10000.IP", "fig6.smallest.IP", "stable.IP", "shorter.IP"):
        r = rows[key]
        assert (r["status"], r["n"], r["progress"]) == ("in progress", 3, "3 of 30 seeds")
        assert r["verdict"] == "no verdict (n = 3 < 10)"
        assert "not a 95% interval" in r["protocol"] and "95% BCa" not in r["protocol"]
    assert rows["fig6.equal.IP"]["comparison"] == (
        "PER+CLA N=1000 (M=1102) vs PER M=1102 (equal memory)"
    )
    assert rows["fig6.smallest.IP"]["comparison"].endswith("vs per+smallest N=1000")
    assert "McNemar p" in rows["fig6.equal.IP"]["paper_metric"]
    assert "Holm p" in rows["fig6.equal.IP"]["evaluation_metric"]
    assert rows["fig7.IP"]["progress"] == "12 of 12 points, n = 3 of 10 seeds per point"
    assert rows["fig7.IP"]["verdict"] == "no verdict (n = 3 < 10)"
    for key in ("fig6.equal.IDP", "fig7.IDP"):  # the synthetic sweeps ran IP only
        assert rows[key]["status"] == "not run" and rows[key]["verdict"] == "not run"
    assert rows["frozen.f1.IDP"]["verdict"] == "pass"  # synthetic f = 1: every lifetime N
    assert rows["stale.phi1.IDP"]["verdict"].startswith("measured")
    assert rows["precision"]["verdict"] == "float32 may not be used yet"
    assert rows["ip.N.IP"]["verdict"] == "no verdict (n = 3 per cell, v1.1 item 7)"


def test_the_script_writes_the_csv_and_both_tables(ct, figures):
    assert ct.main(["--figures", str(figures)]) == 0
    table = _rows(figures / "claims_v1.csv")
    assert list(table[0]) == ct.COLUMNS and len(table) == len(ct.build(figures))
    full = (figures / "claims_v1.md").read_text()
    assert full.count("\n| ") == len(table) + 1  # header row + one per claim
    assert "| claim (paper) | protocol and n | paper's metric" in full
    short = (figures / "claims_v1_short.md").read_text()
    assert short.count("\n| ") == len(table) + 1 and "| claim of the paper | measured |" in short


# --------------------------------------------------------------------------- the rule


def _fig6_case(ct, figures: Path, n: int, steps: tuple, evals: tuple) -> dict:
    """The IP equal-memory comparison at n seeds with the given intervals."""
    path = figures / "fig6_v1_comparisons.csv"
    rows = _rows(path)
    for r in rows:
        if r["versus"] != "PER M=1102 (equal memory)":
            continue
        if r["metric"] not in ("fraction_solved", "verdict"):
            _set(ct, r, n, 5.0, 6.0)
        r["n"] = str(n)
        if r["metric"] == "steps_to_solved":
            _set(ct, r, n, *steps)
        elif r["metric"] == "run_mean_eval":
            _set(ct, r, n, *evals)
    _fix_combined(rows, ("task", "arm", "versus"), "steps_to_solved")
    _write(path, rows)
    return _by_id(ct, figures)


@pytest.mark.parametrize(
    ("steps", "evals", "first", "second", "claim"),
    [
        # steps to solved: the paper's side is below 0 (fewer steps); evaluation: above 0.
        ((-900.0, -100.0), (20.0, 80.0), "reproduced", "reproduced", "reproduced"),
        ((100.0, 900.0), (-80.0, -20.0), "contradicted", "contradicted", "contradicted"),
        ((-900.0, 100.0), (20.0, 80.0), "inconclusive", "reproduced", "mixed"),
        ((-900.0, -100.0), (-80.0, -20.0), "reproduced", "contradicted", "mixed"),
    ],
)
def test_fig6_verdicts_follow_the_rule(ct, figures, steps, evals, first, second, claim):
    rows = _fig6_case(ct, figures, 12, steps, evals)
    r = rows["fig6.equal.IP"]
    assert r["primary_verdict"].split(" (")[0] == first
    assert r["secondary_verdict"] == second
    assert r["verdict"] == claim
    assert r["status"] == "in progress" and r["progress"] == "12 of 30 seeds"
    assert "95% BCa" in r["protocol"]
    # "Shorter training period" reads the same comparison, steps then episodes.
    assert rows["shorter.IP"]["primary_verdict"] == r["primary_verdict"]


def test_below_ten_seeds_an_interval_on_the_paper_s_side_gives_no_verdict(ct, figures):
    r = _fig6_case(ct, figures, 9, (-900.0, -100.0), (20.0, 80.0))["fig6.equal.IP"]
    assert r["verdict"] == "no verdict (n = 9 < 10)"
    assert "not a 95% interval" in r["protocol"]


def test_inconclusive_states_the_smallest_effect_ruled_out(ct, figures):
    r = _fig6_case(ct, figures, 12, (-900.0, 100.0), (20.0, 80.0))["fig6.equal.IP"]
    assert (
        r["primary_verdict"]
        == "inconclusive (rules out an effect beyond +900 in the paper's direction)"
    )


@pytest.mark.parametrize(
    ("ratio", "expected"),
    [((0.4, 0.9), "reproduced"), ((1.1, 2.0), "contradicted"), ((0.7, 1.3), "inconclusive")],
)
def test_more_stable_reads_the_sd_ratio_against_1(ct, figures, ratio, expected):
    path = figures / "fig6_v1_comparisons.csv"
    rows = _rows(path)
    for r in rows:
        if r["versus"] == "PER M=1102 (equal memory)":
            r["n"] = "12"
            if r["metric"] == "sd_ratio_run_mean_eval":
                r.update(ci_low=repr(ratio[0]), ci_high=repr(ratio[1]), difference="0.8")
            elif r["metric"] == "drops":
                _set(ct, r, 12, -2.0, -1.0)  # fewer drops: the paper's side
            elif r["metric"] not in ("fraction_solved", "verdict"):
                _set(ct, r, 12, 1.0, 2.0)
    _fix_combined(rows, ("task", "arm", "versus"), "steps_to_solved")
    _write(path, rows)
    r = _by_id(ct, figures)["stable.IP"]
    assert r["primary_verdict"].split(" (")[0] == expected
    assert r["secondary_verdict"] == "reproduced"
    assert r["verdict"] == ("reproduced" if expected == "reproduced" else "mixed")


def _fig7_case(ct, figures: Path, n: int, bad: int | None = None, drop: int | None = None):
    """Every Fig. 7 IP point at n seeds on the paper's side; point ``bad`` contradicted,
    point ``drop`` removed."""
    path = figures / "fig7_v1_comparisons.csv"
    rows = _rows(path)
    points = sorted({(r["arm"], r["N"]) for r in rows})
    out = []
    for r in rows:
        i = points.index((r["arm"], r["N"]))
        if i == drop:
            continue
        if r["metric"] not in ("fraction_solved", "verdict", "sd_ratio_run_mean_eval"):
            side = int(float(r["side"]))
            lo, hi = (1.0, 2.0) if (side == 1) != (i == bad) else (-2.0, -1.0)
            _set(ct, r, n, lo, hi)
        r["n"] = str(n)
        out.append(r)
    _fix_combined(out, ("task", "arm", "N"), "mean_train_return_1E")
    _write(path, out)
    return _by_id(ct, figures)["fig7.IP"]


def test_fig7_is_reproduced_only_when_every_point_is(ct, figures):
    assert _fig7_case(ct, figures, 10)["verdict"] == "reproduced"


def test_one_contradicted_fig7_point_is_not_every_point(ct, figures):
    r = _fig7_case(ct, figures, 10, bad=4)
    assert r["verdict"] == "not reproduced at every size and φ (11 of 12 points)"
    assert r["measured"].endswith("points: 11 reproduced, 1 contradicted")
    assert "11 reproduced, 1 contradicted of 12 points" in r["paper_metric"]


def test_a_missing_fig7_point_or_too_few_seeds_give_no_verdict(
    ct, figures, synthetic_figures, tmp_path
):
    assert _fig7_case(ct, figures, 10, drop=0)["verdict"] == "no verdict (11 of 12 points run)"
    again = tmp_path / "again"
    shutil.copytree(synthetic_figures, again)
    assert _fig7_case(ct, again, 9)["verdict"] == "no verdict (n = 9 < 10)"


@pytest.mark.parametrize(
    ("interval", "expected"), [((-0.2, -0.05), "reproduced"), ((0.05, 0.2), "contradicted")]
)
def test_correlation_is_reduced_when_the_interval_lies_below_0(ct, figures, interval, expected):
    path = figures / "claims_v1_correlation.csv"
    rows = _rows(path)
    for r in rows:
        if r["metric"] == "lag1_autocorr":
            _set(ct, r, 10, *interval)
    _write(path, rows)
    r = _by_id(ct, figures)["correlation.IDP"]
    assert r["verdict"] == expected and r["status"] == "complete"
    assert "mean age" in r["evaluation_metric"]


def test_the_frozen_check_fails_when_f1_has_a_lifetime_other_than_n(ct, figures):
    path = figures / "claims_v1_frozen.csv"
    rows = _rows(path)
    for r in rows:
        if float(r["f"]) == 1.0:
            r["min_fraction_equal_n"] = "0.999"
    _write(path, rows)
    assert _by_id(ct, figures)["frozen.f1.IDP"]["verdict"] == "fail"


def test_precision_gives_the_rule_s_decision(ct, figures):
    import precision

    path = figures / "precision_v1.csv"
    rows = _rows(path)
    for r, (lo, hi) in zip(rows, [(-5.0, 5.0), (-1.0, 1.0)], strict=True):
        r.update(n="10", ci_low=repr(lo), ci_high=repr(hi))
        r["decision"] = precision.decide(
            {"n": 10, "ci_low": lo, "ci_high": hi, "mean_b": float(r["mean_b"])}
        )
    _write(path, rows)
    assert _by_id(ct, figures)["precision"]["verdict"] == "float32 may be used"
    rows[0].update(ci_low="-1000.0", decision="distinguishable")
    _write(path, rows)
    assert _by_id(ct, figures)["precision"]["verdict"] == "float32 may not be used"


def test_ip_rows_report_the_sign_against_the_baseline(ct, figures):
    path = figures / "ip_v1_sensitivity.csv"
    rows = _rows(path)
    for r in rows:
        if r["cell"] == "N=300" and r["metric"] == "run_mean_eval":
            r["crosses_baseline"] = "True"
        elif r["metric"] == "run_mean_eval" and r["cell"] != "baseline":
            r["crosses_baseline"] = "False"
    _write(path, rows)
    rows = _by_id(ct, figures)
    text = rows["ip.N.IP"]["evaluation_metric"]
    assert re.search(r"N=300: \S+ \(n = 3, sign differs from the baseline's\)", text)
    assert re.search(r"N=3000: \S+ \(n = 3, same sign as the baseline\)", text)
    assert "run-mean evaluation return: N=300;" in rows["ip.summary.IP"]["verdict"]


# --------------------------------------------------------------------------- inputs


def test_a_stored_verdict_the_rule_does_not_give_stops_the_script(ct, figures):
    path = figures / "fig6_v1_comparisons.csv"
    rows = _rows(path)
    for r in rows:
        if r["metric"] == "run_mean_eval":
            r["verdict"] = "reproduced"  # n = 3: the rule says "no verdict"
    _write(path, rows)
    assert ct.main(["--figures", str(figures)]) == 2
    assert not (figures / "claims_v1.csv").exists()
    with pytest.raises(ct.StaleInput, match="python validation/fig6_learning.py"):
        ct.build(figures)


def test_missing_inputs_give_not_run_rows_with_their_command(ct, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert ct.main(["--figures", str(empty)]) == 0
    rows = _rows(empty / "claims_v1.csv")
    assert rows and {r["status"] for r in rows} == {"not run"}
    by = {r["id"]: r for r in rows}
    assert by["fig6.equal.IDP"]["command"] == "python validation/fig6_learning.py"
    assert by["correlation.IDP"]["command"] == "python validation/claims_buffer.py"
    assert by["precision"]["command"] == "python validation/precision.py"
    assert by["ip.summary.IP"]["command"] == "python validation/ip_sensitivity.py"
    assert len(rows) == 26  # the same rows as with every input present
    assert "python validation/fig7_buffer_size.py" in by["fig7.IP"]["measured"]


def test_a_single_seed_of_stale_boundaries_shows_no_interval(ct, figures):
    """With one seed the BCa 'interval' is the value at both ends; the table must not
    print it as an interval (as the correlation row already does not)."""
    path = figures / "claims_v1_stale.csv"
    rows = _rows(path)
    for r in rows:
        r["n"] = "1"
        for col in ("stale_boundaries", "stale_lists", "stale_new"):
            r[f"{col}_ci_low"] = r[f"{col}_ci_high"] = r[col]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    row = _by_id(ct, figures)["stale.phi1.IDP"]
    assert "[" not in row["measured"] and "(no interval, n = 1)" in row["measured"]
    assert "[" not in row["paper_metric"]


def test_a_missing_csv_leaves_the_other_claims_alone(ct, figures):
    (figures / "claims_v1_stale.csv").unlink()
    rows = _by_id(ct, figures)
    assert rows["stale.phi1.IDP"]["status"] == "not run"
    assert rows["correlation.IDP"]["status"] == "in progress"


# --------------------------------------------------------------------------- markers


DOC = "# Title\n\nbefore\n\n<!-- claims-v1:begin -->\nold table\n<!-- claims-v1:end -->\n\nafter\n"


def test_write_into_replaces_only_the_marked_block_and_is_idempotent(ct, figures, tmp_path):
    doc = tmp_path / "validation.md"
    readme = tmp_path / "README.md"
    doc.write_text(DOC)
    readme.write_text("intro\n<!-- claims-v1-short:begin -->\n<!-- claims-v1-short:end -->\nend\n")
    assert ct.main(["--figures", str(figures), "--write-into", str(doc), str(readme)]) == 0
    text = doc.read_text()
    full = (figures / "claims_v1.md").read_text()
    assert text == DOC.replace("old table\n", full)
    short = (figures / "claims_v1_short.md").read_text()
    assert readme.read_text() == (
        f"intro\n<!-- claims-v1-short:begin -->\n{short}<!-- claims-v1-short:end -->\nend\n"
    )
    assert ct.main(["--figures", str(figures), "--write-into", str(doc)]) == 0
    assert doc.read_text() == text


@pytest.mark.parametrize(
    "bad",
    [
        "no markers at all\n",
        "<!-- claims-v1:begin -->\nold\n",  # no end
        "<!-- claims-v1:begin -->\n<!-- claims-v1:begin -->\nx\n<!-- claims-v1:end -->\n",
        "<!-- claims-v1:end -->\nx\n<!-- claims-v1:begin -->\n",  # out of order
    ],
)
def test_bad_markers_are_an_error_and_no_file_changes(ct, figures, tmp_path, capsys, bad):
    good, wrong = tmp_path / "good.md", tmp_path / "wrong.md"
    good.write_text(DOC)
    wrong.write_text(bad)
    assert ct.main(["--figures", str(figures), "--write-into", str(good), str(wrong)]) == 2
    assert good.read_text() == DOC and wrong.read_text() == bad
    assert "no file changed" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.claims-tmp"))


# --------------------------------------------------------------------------- details


def test_numbers_are_formatted_like_the_docs(ct):
    assert ct.effect(751.4, 426.2, 1549.4) == "+751.4 [+426.2, +1,549.4]"
    assert ct.effect(-770.83, -1571.76, -242.13) == "\u2212770.8 [\u22121,571.8, \u2212242.1]"
    assert ct.effect(-0.1038, -0.11, -0.0919) == "\u22120.104 [\u22120.110, \u22120.092]"
    assert ct.effect(5.0, math.nan, math.nan) == "+5.00 (no interval)"
    assert [ct.pvalue(p) for p in (0.0078, 0.055, 0.16, 0.7, 1.0, 0.0004, math.nan)] == [
        "0.0078", "0.055", "0.16", "0.70", "1.00", "< 0.001", "n/a",
    ]  # fmt: skip


def test_the_targets_are_the_committed_v1_specs(ct):
    pytest.importorskip("tomllib")
    from refcla.run import sweep

    def spec(name):
        return sweep.resolve_spec(sweep.load_spec(VALIDATION / "sweeps" / f"{name}.toml"))

    for name in ("v1_fig6_ip", "v1_fig6_idp"):
        assert {r.config["seed"] for r in sweep.expand(spec(name))} == set(range(ct.FIG6_SEEDS))
    for name in ("v1_fig7_ip", "v1_fig7_idp"):
        runs = sweep.expand(spec(name))
        assert {r.config["seed"] for r in runs} == set(range(ct.FIG7_SEEDS))
        cla = {(r.config["capacity"], r.config["phi"]) for r in runs if "cla" in r.config["scheme"]}
        assert len(cla) == ct.FIG7_POINTS
    runs = sweep.expand(spec("v1_buffer_idp"))
    cla = [r for r in runs if r.config["scheme"] == "per+cla"]
    assert {r.config["capacity"] for r in cla} == set(ct.STALE_SIZES)
    assert {float(r.config["phi"]) for r in cla} == set(ct.PHIS)
    assert {r.config["seed"] for r in runs} == set(range(ct.BUFFER_SEEDS))
    frozen = {float(r.config.get("frozen_fraction", 0.2)) for r in cla}
    assert frozen == set(ct.FROZEN_FRACTIONS)
    assert {r.config["seed"] for r in cla if r.config.get("frozen_fraction") == 0.0} == set(
        range(ct.FROZEN_SEEDS)
    )
    runs = sweep.expand(spec("v1_ip_sensitivity"))
    assert {r.config["seed"] for r in runs} == set(range(ct.IP_SEEDS))
    factors = {r.label.split(" | ")[0].split("=")[0] for r in runs}
    assert factors == set(ct.IP_FACTORS)
    assert {r.config["seed"] for r in sweep.expand(spec("precision"))} == set(
        range(ct.PRECISION_SEEDS)
    )


def test_the_precision_rule_needs_both_tasks_indistinguishable(ct):
    import precision

    ok, bad, pending = "indistinguishable", "distinguishable", "undecided (n = 4 < 10)"
    assert precision.overall([ok, ok]) == "float32 may be used"
    assert precision.overall([ok]) == "float32 may not be used"  # one task is not both
    assert precision.overall([ok, bad]) == "float32 may not be used"
    assert precision.overall([ok, pending]) == "float32 may not be used yet"
