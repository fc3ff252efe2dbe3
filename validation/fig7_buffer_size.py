r"""Fig. 7 under protocol v1: reward versus memory, PER and PER+CLA (φ = 1, ½, ¼).

Reads the sweeps ``v1_fig7_ip`` and ``v1_fig7_idp`` (``validation/sweeps/v1_fig7_*.toml``;
``--ip``/``--idp`` point elsewhere), finished or half done. The comparison is at **equal
memory** (decision V25): PER+CLA at N has the memory M = N + N_Extra of Table I and is
drawn at that M, beside PER at M = ``equal:N``; the x-axis is M in records (log scale),
with the KB of the paper's count in the CSV.

Top row, the **paper's metric**: the mean training return over episodes 1 … E, E the
fewest episodes any run of the task completed (protocol v1; the paper's "at a certain
episode"). Bottom row, the **evaluation metric**: the run-mean deterministic evaluation
return. Each point is the mean over seeds with a BCa interval (called 95 % only for
n >= 10 seeds; the legend gives n).

Outputs (``validation/figures/``): ``fig7_v1_buffer_size.png``, ``fig7_v1_points.csv``
(task, arm, N, M in records and KB, metric, mean, interval, n) and
``fig7_v1_comparisons.csv`` (PER+CLA at each N and φ against PER at the same memory,
every metric of ``validation/comparisons.py``, Holm over the task's 12 comparisons).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import stats
from _common import (
    FIGURES,
    TASK_TITLES,
    bootstrap_ci,
    memory_of,
    planned_seeds,
    pyplot,
    results_dir,
    save,
    write_csv,
)
from _common import error_bars as _err
from comparisons import COLUMNS, FIG7_PRIMARY, compare_arms, family, per_run_rows
from metrics import load_runs

NAME = "fig7_v1"


def arm(scheme: str, phi: float) -> str:
    """Legend name of a (scheme, φ) pair."""
    return "PER" if scheme == "per" else f"{scheme.upper()} φ={float(phi):g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ip", default=None, help="IP sweep folder (default results/v1_fig7_ip)")
    ap.add_argument("--idp", default=None, help="IDP sweep folder (default results/v1_fig7_idp)")
    ap.add_argument(
        "--n-resamples", type=int, default=stats.N_RESAMPLES, help="bootstrap resamples"
    )
    args = ap.parse_args(argv)
    folders = {
        "inverted_pendulum": Path(args.ip) if args.ip else results_dir("v1_fig7_ip"),
        "inverted_double_pendulum": Path(args.idp) if args.idp else results_dir("v1_fig7_idp"),
    }
    folders = {t: f for t, f in folders.items() if (f / "summary.csv").exists()}
    if not folders:
        raise SystemExit("no Fig. 7 sweep results found; see validation/README.md")
    plt = pyplot()
    fig, axes = plt.subplots(2, len(folders), figsize=(6.8 * len(folders), 8.8), squeeze=False)
    points, comparisons = [], []
    for col, (task, folder) in enumerate(folders.items()):
        runs = load_runs(folder)
        if not runs:
            continue
        E = min(int(r.episodes.shape[0]) for r in runs)
        groups: dict = {}  # arm -> memory M -> runs
        size_of: dict = {}  # (arm, M) -> N
        for r in runs:
            c = r.config
            m, _ = memory_of(task, c["scheme"], int(c["capacity"]))
            key = (arm(c["scheme"], c["phi"]), round(m, 1))
            groups.setdefault(key[0], {}).setdefault(key[1], []).append(r)
            size_of[key] = int(c["capacity"])
        order = sorted(
            groups, key=lambda a: (a != "PER", -float(a.split("=")[-1]) if "=" in a else 0)
        )
        ns = set()
        for name in order:
            mems = sorted(groups[name])
            for metric, ax in (
                ("mean_train_return_1E", axes[0, col]),
                ("run_mean_eval", axes[1, col]),
            ):
                ys, lo, hi, counts = [], [], [], []
                for mem in mems:
                    rs = groups[name][mem]
                    vals = np.array([v[metric] for v in per_run_rows(rs, E).values()])
                    mean, low, high = bootstrap_ci(vals, n_boot=args.n_resamples)
                    ys.append(mean[0]), lo.append(low[0]), hi.append(high[0])
                    counts.append(len(rs))
                    ns.add(len(rs))
                    points.append(dict(task=task, arm=name, N=size_of[(name, mem)],
                                       M_records=mem, M_kb=memory_of(task, rs[0].config["scheme"],
                                       size_of[(name, mem)])[1], metric=metric,
                                       E=E if metric == "mean_train_return_1E" else "",
                                       mean=mean[0], ci_low=low[0], ci_high=high[0],
                                       ci=stats.interval_label(len(rs)), n=len(rs)))  # fmt: skip
                ys, lo, hi = map(np.array, (ys, lo, hi))
                label = f"{name} (n = {'/'.join(map(str, sorted(set(counts))))})"
                ax.errorbar(mems, ys, yerr=_err(ys, lo, hi), marker="s" if name == "PER" else "o",
                            capsize=3, lw=1.5, label=label)  # fmt: skip
        # PER+CLA at each N and phi against PER at the same memory, paired by seed.
        per = groups.get("PER", {})
        for name in order:
            if name == "PER":
                continue
            for mem, rs in sorted(groups[name].items()):
                target = min(per, key=lambda m: abs(m - mem)) if per else None
                if target is None or abs(target - mem) > 1.0:
                    continue
                versus = f"PER M={size_of[('PER', target)]}"
                keys = dict(task=task, family=task, arm=name, N=size_of[(name, mem)])
                for row in compare_arms(
                    rs, per[target], n_resamples=args.n_resamples, primary=FIG7_PRIMARY
                ):
                    comparisons.append(dict(keys, versus=versus, M_records=mem, **row))
        title = TASK_TITLES.get(task, task)
        steps = "/".join(f"{n:,}" for n in sorted({int(r.summary["steps"]) for r in runs}))
        want = planned_seeds(folder)
        of = f" of {want}" if want and ns and max(ns) < want else ""
        n_text = "/".join(map(str, sorted(ns)))
        head = f"{title}, {steps} steps per run, n = {n_text}{of} seeds per point"
        axes[0, col].set_title(f"{head}\ntraining return over episodes 1-{E} (paper's metric)")
        axes[0, col].set_ylabel(f"mean training return, episodes 1-{E}")
        axes[1, col].set_title(f"{head}\nrun-mean deterministic evaluation return")
        axes[1, col].set_ylabel("evaluation return, run mean")
        for ax in axes[:, col]:
            ax.set_xscale("log")
            ax.set_xlabel("memory M = N + N_Extra (records of the paper's count, Table I)")
            ax.legend(loc="best", fontsize=8.5)
    fig.suptitle("Fig. 7 (protocol v1): reward versus memory, mean with BCa interval", y=1.0)
    fig.tight_layout()
    path = save(fig, f"{NAME}_buffer_size")
    write_csv(FIGURES / f"{NAME}_points.csv", points,
              ["task", "arm", "N", "M_records", "M_kb", "metric", "E", "mean", "ci_low",
               "ci_high", "ci", "n"])  # fmt: skip
    family(comparisons)
    write_csv(FIGURES / f"{NAME}_comparisons.csv", comparisons,
              ["task", "family", "arm", "N", "versus", "M_records", *COLUMNS])  # fmt: skip
    print(f"wrote {path}, {NAME}_points.csv and {NAME}_comparisons.csv")
    for c in comparisons:
        if c["metric"] == "verdict":
            print(f"{c['task']:<25} {c['arm']:<14} N={c['N']:<5} vs {c['versus']:<10} "
                  f"n={c['n']}: {c['verdict']} ({c['note']})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
