r"""Protocol v1's precision rule: are float32 and float64 learning runs indistinguishable?

Reads the sweep ``precision`` (``validation/sweeps/precision.toml``): IDP PER+CLA at
N = 669 and IP PER at M = 1102, seeds 0–9, 30,000 steps, stop at target, each in float64
and float32, finished or half done. For each task the float32 − float64 difference of the
run-mean deterministic evaluation return is paired by seed (the arms share seeds, so
they start from the same networks and streams), with its 95 % BCa interval and the
Wilcoxon test (``stats.compare_paired``). The rule (decision V30): float32 may be used
for the long sweeps when, on both tasks, the interval lies within ±10 % of the float64
mean. Below 10 pairs no interval is called 95 % and no decision is drawn.

The speed figure is the median over seeds of each run's ``steps_per_s`` (from its
``summary.json``), float32 over float64, paired by seed; it is the speed on a shared
machine, not a benchmark.

Output: ``validation/figures/precision_v1.csv`` and a table on standard output.
"""

from __future__ import annotations

import argparse
import math
import statistics
from pathlib import Path

import stats
from _common import FIGURES, results_dir, write_csv
from metrics import Run, load_runs, run_metrics

#: The interval must lie within this fraction of the float64 mean (decision V30).
MARGIN = 0.10
#: Pairs needed before the rule decides (no 95 % interval below it).
MIN_PAIRS = 10


def decide(row: dict) -> str:
    """``indistinguishable``, ``distinguishable`` or ``undecided`` (too few pairs)."""
    if row["n"] < MIN_PAIRS or not math.isfinite(row["ci_low"]):
        return f"undecided (n = {row['n']} < {MIN_PAIRS})"
    bound = MARGIN * abs(row["mean_b"])
    inside = -bound <= row["ci_low"] and row["ci_high"] <= bound
    return "indistinguishable" if inside else "distinguishable"


def overall(decisions: list[str]) -> str:
    """The rule's outcome from the per-task decisions: float32 may be used only when both
    tasks are ``indistinguishable``; ``... yet`` while a task is still undecided."""
    if len(decisions) == 2 and all(d == "indistinguishable" for d in decisions):
        return "float32 may be used"
    if any(d.startswith("undecided") for d in decisions):
        return "float32 may not be used yet"
    return "float32 may not be used"


def compare(runs: list[Run], n_resamples: int = stats.N_RESAMPLES) -> list[dict]:
    """One row per task: float32 against float64, paired by seed."""
    rows = []
    for task in sorted({r.task for r in runs}):
        arms = {
            dt: [r for r in runs if r.task == task and r.config.get("dtype") == dt]
            for dt in ("float32", "float64")
        }
        value = {
            dt: {r.seed: run_metrics(r)["run_mean_eval"] for r in rs} for dt, rs in arms.items()
        }
        speed = {
            dt: {r.seed: float(r.summary["steps_per_s"]) for r in rs} for dt, rs in arms.items()
        }
        row = stats.compare_paired(value["float32"], value["float64"], n_resamples=n_resamples)
        both = sorted(set(speed["float32"]) & set(speed["float64"]))
        ratio = [speed["float32"][s] / speed["float64"][s] for s in both]
        label = arms["float64"][0].label if arms["float64"] else task
        row.update(
            task=task,
            arm=label.removeprefix("float64 "),
            margin=MARGIN * abs(row["mean_b"]) if row["n"] else math.nan,
            speed_ratio=statistics.median(ratio) if ratio else math.nan,
            decision=decide(row),
        )
        rows.append(row)
    return rows


COLUMNS = (
    "task",
    "arm",
    "n",
    "mean_a",
    "mean_b",
    "difference",
    "ci_low",
    "ci_high",
    "ci",
    "margin",
    "wilcoxon_p",
    "paired_t_p",
    "cliffs_delta",
    "speed_ratio",
    "decision",
)


def main(argv: list[str] | None = None) -> int:
    """Compare, write ``precision_v1.csv`` and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=None, help="sweep folder (default results/precision)")
    ap.add_argument("--n-resamples", type=int, default=stats.N_RESAMPLES)
    args = ap.parse_args(argv)
    folder = Path(args.results) if args.results else results_dir("precision")
    if not (folder / "summary.csv").exists():
        raise SystemExit(f"no results in {folder}; see validation/README.md")
    rows = compare(load_runs(folder), args.n_resamples)
    write_csv(FIGURES / "precision_v1.csv", rows, COLUMNS)
    for r in rows:
        print(
            f"{r['task']}: {r['arm']}, n = {r['n']}: float32 {r['mean_a']:.1f}, float64 "
            f"{r['mean_b']:.1f}, difference {r['difference']:+.1f} [{r['ci_low']:+.1f}, "
            f"{r['ci_high']:+.1f}] ({r['ci']}), margin ±{r['margin']:.1f}, Wilcoxon p = "
            f"{r['wilcoxon_p']:.3g}; speed float32/float64 {r['speed_ratio']:.2f}: {r['decision']}"
        )
    print(f"rule (decision V30): {overall([r['decision'] for r in rows])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
