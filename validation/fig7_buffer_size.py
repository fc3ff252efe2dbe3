r"""Fig. 7: average reward at a fixed episode versus buffer size, PER and PER+CLA (φ = 1, ½, ¼).

The paper plots the average reward "at a certain episode" without naming it. For each
task (sweeps ``fig7_ip`` and ``fig7_idp``) and each arm (PER, and PER+CLA at each φ), the
metric of one run is its mean training return over the episodes ``E − w + 1 .. E``
(``--window w``, default 50). ``E`` is ``--episode E`` if given, and otherwise the
smallest number of episodes any finished run of the task reached, so that every run
has a value there: the sweeps run a fixed number of steps, and an agent that learns
has long episodes and so fewer of them. The plot shows the mean over seeds with a 95%
bootstrap interval against the buffer size (N, or M for PER). A second row shows the
mean deterministic evaluation return over the run (the scalar of Fig. 6, a normalised
area under the evaluation curve), which does not depend on episode counts; the final
evaluation return is in the CSV too.

Outputs ``validation/figures/fig7_buffer_size.png`` and ``fig7_buffer_size.csv`` (task,
arm, capacity, metric, episode, mean, ci_low, ci_high, n_seeds, n_runs).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import (
    FIGURES,
    TASK_TITLES,
    bootstrap_ci,
    column_by_run,
    done_runs,
    pyplot,
    results_dir,
    save,
    write_csv,
)


def arm(scheme: str, phi: str) -> str:
    """Legend name of a (scheme, φ) pair."""
    return "PER" if scheme == "per" else f"{scheme.upper()} φ={float(phi):g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ip", default=None, help="IP sweep folder (default results/fig7_ip)")
    ap.add_argument("--idp", default=None, help="IDP sweep folder (default results/fig7_idp)")
    ap.add_argument(
        "--episode", type=int, default=None, help="E (default: the fewest episodes of any run)"
    )
    ap.add_argument("--window", type=int, default=50, help="w episodes averaged up to E")
    args = ap.parse_args(argv)
    folders = {
        "inverted_pendulum": Path(args.ip) if args.ip else results_dir("fig7_ip"),
        "inverted_double_pendulum": Path(args.idp) if args.idp else results_dir("fig7_idp"),
    }
    folders = {t: f for t, f in folders.items() if (f / "summary.csv").exists()}
    if not folders:
        raise SystemExit("no Fig. 7 sweep results found; see validation/README.md")
    plt = pyplot()
    fig, axes = plt.subplots(2, len(folders), figsize=(6.5 * len(folders), 8.4), squeeze=False)
    markers = {"PER": "s"}
    rows = []
    for col, (task, folder) in enumerate(folders.items()):
        runs = done_runs(folder)
        returns = column_by_run(folder / "episodes.csv", "return")
        evals = column_by_run(folder / "eval.csv", "mean_return")
        E = args.episode or min(len(returns.get(r["run_id"], [])) for r in runs)
        w = min(args.window, E)
        groups: dict = {}
        for r in runs:
            groups.setdefault(arm(r["scheme"], r["phi"]), {}).setdefault(
                int(r["capacity"]), []
            ).append(r)
        n_seed_set = set()
        order = sorted(
            groups, key=lambda a: (a != "PER", -float(a.split("=")[-1]) if "=" in a else 0)
        )
        all_caps: set = set()
        for name in order:
            caps = sorted(groups[name])
            all_caps |= set(caps)
            for metric, ax in (
                ("episode_return", axes[0, col]),
                ("mean_eval", axes[1, col]),
                ("final_eval", None),
            ):
                means, los, his = [], [], []
                for cap in caps:
                    rs = groups[name][cap]
                    if metric == "episode_return":
                        vals = [
                            np.mean(returns[r["run_id"]][E - w : E])
                            for r in rs
                            if len(returns.get(r["run_id"], [])) >= E
                        ]
                    elif metric == "mean_eval":
                        vals = [float(np.mean(evals[r["run_id"]])) for r in rs]
                    else:
                        vals = [float(r["final_eval_return"]) for r in rs]
                    n_seed_set.add(len(rs))
                    if vals:
                        m, lo, hi = bootstrap_ci(np.array(vals)[:, None])
                        m, lo, hi = float(m[0]), float(lo[0]), float(hi[0])
                    else:
                        m = lo = hi = float("nan")
                    means.append(m)
                    los.append(lo)
                    his.append(hi)
                    rows.append(
                        dict(
                            task=task,
                            arm=name,
                            capacity=cap,
                            metric=metric,
                            episode=E if metric == "episode_return" else "",
                            mean=m,
                            ci_low=lo,
                            ci_high=hi,
                            n_seeds=len(vals),
                            n_runs=len(rs),
                        )
                    )
                if ax is None:
                    continue
                means, los, his = map(np.array, (means, los, his))
                line = ax.plot(caps, means, marker=markers.get(name, "o"), lw=1.6, label=name)[0]
                ax.fill_between(caps, los, his, color=line.get_color(), alpha=0.15, lw=0)
        title = TASK_TITLES.get(task, task)
        seeds = "/".join(str(n) for n in sorted(n_seed_set))
        top, bottom = axes[0, col], axes[1, col]
        steps = "/".join(f"{n:,}" for n in sorted({int(r["steps"]) for r in runs}))
        head = f"{title} ({seeds} seeds per point, {steps} steps per run)"
        top.set_title(f"{head}\ntraining return, mean of episodes {E - w + 1}-{E}")
        top.set_ylabel(f"mean training return, episodes {E - w + 1}-{E}")
        bottom.set_title(f"{head}\nmean deterministic evaluation return over the run")
        bottom.set_ylabel("evaluation return, run mean")
        for ax in (top, bottom):
            ax.set_xscale("log")
            ax.set_xticks(sorted(all_caps))
            ax.set_xticklabels([str(c) for c in sorted(all_caps)])
            ax.minorticks_off()
            ax.set_xlabel("buffer size N (M for PER), transitions")
            ax.legend(loc="best", fontsize=9)
    fig.suptitle("Fig. 7: reward versus buffer size, mean with 95% bootstrap interval", y=1.0)
    fig.tight_layout()
    path = save(fig, "fig7_buffer_size")
    cols = [
        "task",
        "arm",
        "capacity",
        "metric",
        "episode",
        "mean",
        "ci_low",
        "ci_high",
        "n_seeds",
        "n_runs",
    ]
    write_csv(FIGURES / "fig7_buffer_size.csv", rows, cols)
    print(f"wrote {path} and fig7_buffer_size.csv")
    for r in rows:
        print(
            f"{r['task']:<25} {r['arm']:<16} {r['capacity']:>6} {r['metric']:<15} "
            f"{r['mean']:9.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}] "
            f"seeds {r['n_seeds']}/{r['n_runs']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
