r"""Protocol v1's IP question: which factor moves the PER+CLA − PER difference across 0?

Reads the sweep ``v1_ip_sensitivity`` (``validation/sweeps/v1_ip_sensitivity.toml``), whose
labels are ``"<factor>=<level> | <arm>"``: IP, PER at M = 1102 against PER+CLA at N = 1000,
5 seeds per cell, one factor at a time from the baseline. For every cell, PER+CLA against
PER of the same cell (for the C cells, which change only PER+CLA, against the baseline
PER), paired by seed (the per-seed differences in the ``differences`` column): the
run-mean evaluation return, steps to solved (censored at the run length), the mean
training return over episodes 1 … E and, from ``diagnostics.csv``, the mean age of the
sampled experiences and of the buffer, each with a BCa interval (n = 5: *not* a 95 %
interval, and no verdict; ``stats.interval_label``). ``crosses_baseline`` says whether
the cell's mean difference has the other sign than the baseline's (a zero difference does
not cross; a zero baseline has no side), the protocol's reading of "the explanation the
data support"; the interval says how firmly.

Outputs (``validation/figures/``): ``ip_v1_sensitivity.png`` (a forest plot of the
differences per cell) and ``ip_v1_sensitivity.csv``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import stats
from _common import FIGURES, pyplot, results_dir, save, write_csv
from _common import error_bars as _err
from claims_buffer import batch_means
from comparisons import per_run_rows
from metrics import load_runs

NAME = "ip_v1"
BASELINE = "baseline"
CLA_ONLY = ("tanh_c",)  # factors that change PER+CLA only: paired with the baseline PER


def cells_of(runs: list) -> dict[str, dict[str, list]]:
    """``{cell: {"per": runs, "per+cla": runs}}`` from the ``"cell | arm"`` labels."""
    cells: dict = {}
    for r in runs:
        cell = r.label.split(" | ")[0]
        cells.setdefault(cell, {}).setdefault(r.config["scheme"], []).append(r)
    return cells


def crosses_baseline(difference: float, baseline: float) -> bool | str:
    """Whether a cell's mean difference lies on the other side of 0 than the baseline's
    (protocol v1.1 item 7); ``""`` when either is undefined or the baseline is exactly 0.
    A difference of exactly 0 has moved to 0, not across it."""
    if math.isnan(difference) or math.isnan(baseline) or baseline == 0:
        return ""
    return bool(difference * baseline < 0)


def all_censored(rows: list[dict], steps: int) -> bool:
    """Whether every run of these steps-to-solved rows is censored at ``steps`` (both arms'
    means equal to it: no run of either arm solved)."""
    return bool(rows) and all(r["mean_a"] == steps and r["mean_b"] == steps for r in rows)


def paired_differences(a: dict[int, float], b: dict[int, float]) -> str:
    """The per-seed differences a − b over the seeds both have, in seed order (as the
    ``seeds`` column lists them), formatted to 6 significant digits."""
    _, x, y = stats.paired_values(a, b)
    return " ".join(f"{v:.6g}" for v in x - y)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--results", default=None, help="sweep folder (default results/v1_ip_sensitivity)"
    )
    ap.add_argument(
        "--n-resamples", type=int, default=stats.N_RESAMPLES, help="bootstrap resamples"
    )
    args = ap.parse_args(argv)
    folder = Path(args.results) if args.results else results_dir("v1_ip_sensitivity")
    if not (folder / "summary.csv").exists():
        raise SystemExit(f"no results in {folder}; see validation/README.md")
    runs = load_runs(folder)
    cells = cells_of(runs)
    base_per = cells.get(BASELINE, {}).get("per", [])
    E = min((int(r.episodes.shape[0]) for r in runs), default=0)
    rows = []
    for cell, arms in cells.items():
        cla = arms.get("per+cla", [])
        per = arms.get("per") or (base_per if cell.split("=")[0] in CLA_ONLY else [])
        if not cla or not per:
            continue
        a, b = per_run_rows(cla, E), per_run_rows(per, E)
        steps = max(int(r.summary["steps"]) for r in [*cla, *per])
        values = {
            "run_mean_eval": ({s: m["run_mean_eval"] for s, m in a.items()},
                              {s: m["run_mean_eval"] for s, m in b.items()}),
            "steps_to_solved": tuple(
                {s: (m["steps_to_solved"] if m["solved"] else steps) for s, m in x.items()}
                for x in (a, b)
            ),
            "mean_train_return_1E": ({s: m["mean_train_return_1E"] for s, m in a.items()},
                                     {s: m["mean_train_return_1E"] for s, m in b.items()}),
        }  # fmt: skip
        for col in ("mean_sample_age", "mean_buffer_age"):
            values[col] = tuple({r.seed: batch_means(r)[col] for r in rs} for rs in (cla, per))
        for metric, (xa, xb) in values.items():
            side = -1 if metric == "steps_to_solved" else 1
            res = stats.compare_paired(xa, xb, side=side, n_resamples=args.n_resamples)
            rows.append(dict(cell=cell, metric=metric, versus="baseline PER" if per is base_per
                             and cell != BASELINE else "same cell PER", **res,
                             differences=paired_differences(xa, xb)))  # fmt: skip
    base = {r["metric"]: r["difference"] for r in rows if r["cell"] == BASELINE}
    for r in rows:
        b0 = base.get(r["metric"], math.nan)
        same = r["cell"] == BASELINE
        r["crosses_baseline"] = "" if same else crosses_baseline(r["difference"], b0)
    cols = ["cell", "metric", "versus", "n", "mean_a", "mean_b", "difference", "ci_low",
            "ci_high", "ci", "wilcoxon_p", "paired_t_p", "welch_p", "mannwhitney_p",
            "cliffs_delta", "crosses_baseline", "verdict", "seeds", "differences"]  # fmt: skip
    write_csv(FIGURES / f"{NAME}_sensitivity.csv", rows, cols)

    longest = max((int(r.summary["steps"]) for r in runs), default=0)
    plt = pyplot()
    show = ("run_mean_eval", "steps_to_solved", "mean_sample_age")
    fig, axes = plt.subplots(1, len(show), figsize=(5.6 * len(show), 0.45 * len(cells) + 2.2))
    for ax, metric in zip(axes, show, strict=True):
        sel = [r for r in rows if r["metric"] == metric]
        ys = np.arange(len(sel))[::-1]
        d = np.array([r["difference"] for r in sel])
        lo = np.array([r["ci_low"] for r in sel])
        hi = np.array([r["ci_high"] for r in sel])
        ax.errorbar(d, ys, xerr=_err(d, lo, hi), fmt="o", capsize=3)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_yticks(ys, [f"{r['cell']} (n = {r['n']})" for r in sel])
        ax.set_xlabel(f"PER+CLA − PER, {metric.replace('_', ' ')}")
        if metric == "steps_to_solved" and all_censored(sel, longest):
            ax.text(0.5, 0.5, f"no run solved within\n{longest:,} steps (all censored)",
                    transform=ax.transAxes, ha="center", va="center",
                    bbox={"facecolor": "white", "alpha": 0.9})  # fmt: skip
    axes[0].set_title("IP sensitivity, one factor at a time\n(BCa intervals; n = 5 is not 95 %)")
    fig.tight_layout()
    path = save(fig, f"{NAME}_sensitivity")
    print(f"wrote {path} and {NAME}_sensitivity.csv")
    for r in rows:
        if r["metric"] == "run_mean_eval":
            lo, hi = r["ci_low"], r["ci_high"]
            print(f"{r['cell']:<28} n={r['n']}  PER+CLA - PER {r['difference']:+8.1f} "
                  f"[{lo:+.1f}, {hi:+.1f}]  crosses: {r['crosses_baseline']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
