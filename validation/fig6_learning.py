r"""Fig. 6: learning curves of PER, PER at equal memory, PER+CLA and per+smallest.

For each task (sweeps ``fig6_ip`` and ``fig6_idp``) and each arm of the sweep (its
``label``): top, the training return per episode, smoothed by a trailing mean over
``--window`` episodes within each run, then the mean over seeds with a 95% percentile
bootstrap interval (resampling seeds), up to the last episode every seed reached;
bottom, the deterministic evaluation return (mean of the evaluation episodes) against
environment steps, the same way. The paper plots the mean of 30 runs.

Outputs ``validation/figures/fig6_learning.png``, ``fig6_learning.csv`` (task, label,
curve, x, mean, ci_low, ci_high, n_seeds) and ``fig6_summary.csv`` (per task and arm:
seeds, mean evaluation return over the run, final evaluation return, each with its
interval, and the share of seeds whose evaluation reached the task's target) and
``fig6_comparisons.csv`` (PER+CLA minus each other arm in mean evaluation return over the
run, with a 95% bootstrap interval resampling each arm's seeds).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import (
    FIGURES,
    TASK_TITLES,
    bootstrap_ci,
    done_runs,
    moving_average,
    pyplot,
    read_csv,
    read_json,
    results_dir,
    save,
    seeds_text,
    write_csv,
)


def load(folder: Path) -> tuple[list[str], dict, dict, dict]:
    """Labels in order, and per label: episode returns, eval curves, summaries by run."""
    runs = done_runs(folder)
    labels: list[str] = []
    for r in runs:
        if r["label"] not in labels:
            labels.append(r["label"])
    by_run = {r["run_id"]: r for r in runs}
    episodes: dict = {lab: {} for lab in labels}
    for e in read_csv(folder / "episodes.csv"):
        if e["run_id"] in by_run:
            episodes[e["label"]].setdefault(e["run_id"], []).append(float(e["return"]))
    evals: dict = {lab: {} for lab in labels}
    spec = read_json(folder / "spec.json")
    for e in read_csv(folder / "eval.csv"):
        if e["run_id"] in by_run:
            evals[e["label"]].setdefault(e["run_id"], []).append(
                (int(e["step"]), float(e["mean_return"]))
            )
    summaries = {lab: [r for r in runs if r["label"] == lab] for lab in labels}
    return labels, episodes, evals, {"summaries": summaries, "spec": spec}


def eval_matrix(curves: dict, every: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Evaluation returns on the nominal grid k * every (the last at ``steps``).

    An evaluation runs at the first episode end at or after ``k * every`` (decision T7),
    so it is drawn at ``k * every``: the largest multiple of ``every`` not after it. A grid
    point that an episode longer than ``every`` stepped over stays empty (NaN); the final
    evaluation, at the end of the run, is drawn at ``steps``.
    """
    grid: set[int] = set()
    rows = []
    for pts in curves.values():
        d = {}
        for s, v in pts:
            d[steps if s >= steps else int(s // every) * every] = v  # the final one: steps
        rows.append(d)
        grid |= set(d)
    xs = np.array(sorted(grid))
    m = np.array([[d.get(x, np.nan) for x in xs] for d in rows])
    return xs, m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ip", default=None, help="IP sweep folder (default results/fig6_ip)")
    ap.add_argument("--idp", default=None, help="IDP sweep folder (default results/fig6_idp)")
    ap.add_argument("--window", type=int, default=10, help="episodes in the trailing mean")
    args = ap.parse_args(argv)
    folders = {
        "inverted_pendulum": Path(args.ip) if args.ip else results_dir("fig6_ip"),
        "inverted_double_pendulum": Path(args.idp) if args.idp else results_dir("fig6_idp"),
    }
    folders = {t: f for t, f in folders.items() if (f / "summary.csv").exists()}
    if not folders:
        raise SystemExit("no Fig. 6 sweep results found; see validation/README.md")

    plt = pyplot()
    fig, axes = plt.subplots(2, len(folders), figsize=(6.8 * len(folders), 8.6), squeeze=False)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    curve_rows, summary_rows = [], []
    per_seed: dict = {}
    for col, (task, folder) in enumerate(folders.items()):
        labels, episodes, evals, meta = load(folder)
        config = meta["spec"]["config"]
        every = int(config.get("eval_every", 2500))
        steps = int(config.get("steps", 50_000))
        ax, bx = axes[0, col], axes[1, col]
        seed_counts = []
        for lab, color in zip(labels, colors, strict=False):
            returns = list(episodes[lab].values())
            n = len(returns)
            seed_counts.append(n)
            length = min(len(r) for r in returns)
            m = np.array([moving_average(np.array(r[:length]), args.window) for r in returns])
            mean, lo, hi = bootstrap_ci(m)
            x = np.arange(1, length + 1)
            ax.plot(x, mean, color=color, lw=1.8, label=f"{lab} ({seeds_text(n)})")
            ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
            curve_rows += [
                dict(
                    task=task,
                    label=lab,
                    curve="train_episode",
                    x=int(a),
                    mean=b,
                    ci_low=c,
                    ci_high=d,
                    n_seeds=n,
                )
                for a, b, c, d in zip(x, mean, lo, hi, strict=True)
            ]
            xs, em = eval_matrix(evals[lab], every, steps)
            emean, elo, ehi = bootstrap_ci(em)
            bx.plot(xs, emean, "o-", ms=3, color=color, lw=1.8, label=f"{lab} ({seeds_text(n)})")
            bx.fill_between(xs, elo, ehi, color=color, alpha=0.2, lw=0)
            curve_rows += [
                dict(
                    task=task,
                    label=lab,
                    curve="eval_step",
                    x=int(a),
                    mean=b,
                    ci_low=c,
                    ci_high=d,
                    n_seeds=int(np.sum(~np.isnan(em[:, i]))),
                )
                for i, (a, b, c, d) in enumerate(zip(xs, emean, elo, ehi, strict=True))
            ]
            # Per-seed scalars: mean evaluation return over the run (area under the
            # curve per evaluation) and the final evaluation return.
            auc = np.nanmean(em, axis=1)
            final = np.array([pts[-1][1] for pts in evals[lab].values()])
            a_m, a_lo, a_hi = bootstrap_ci(auc[:, None])
            f_m, f_lo, f_hi = bootstrap_ci(final[:, None])
            per_seed[(task, lab)] = auc
            sums = meta["summaries"][lab]
            reached = [s for s in sums if s.get("first_eval_target_step")]
            summary_rows.append(
                dict(
                    task=task,
                    label=lab,
                    scheme=sums[0]["scheme"],
                    capacity=sums[0]["capacity"],
                    n_seeds=n,
                    steps=steps,
                    mean_eval_return=a_m[0],
                    mean_eval_ci_low=a_lo[0],
                    mean_eval_ci_high=a_hi[0],
                    final_eval_return=f_m[0],
                    final_eval_ci_low=f_lo[0],
                    final_eval_ci_high=f_hi[0],
                    seeds_reaching_target=len(reached),
                    median_step_to_target=(
                        float(np.median([float(s["first_eval_target_step"]) for s in reached]))
                        if reached
                        else None
                    ),
                )
            )
        title = TASK_TITLES.get(task, task)
        nseeds = sorted(set(seed_counts))
        ax.set_title(f"{title}: training return ({', '.join(map(str, nseeds))} seeds per arm)")
        ax.set_xlabel("training episode")
        ax.set_ylabel(f"episode return (trailing mean of {args.window})")
        ax.legend(loc="upper left", fontsize=8.5)
        bx.set_title(f"{title}: evaluation return, {steps:,} steps per run")
        bx.set_xlabel("environment step")
        bx.set_ylabel("deterministic evaluation return")
        bx.legend(loc="upper left", fontsize=8.5)
    fig.suptitle("Fig. 6: mean over seeds with 95% bootstrap interval", y=1.0)
    fig.tight_layout()
    path = save(fig, "fig6_learning")
    write_csv(
        FIGURES / "fig6_learning.csv",
        curve_rows,
        ["task", "label", "curve", "x", "mean", "ci_low", "ci_high", "n_seeds"],
    )
    cols = list(summary_rows[0])
    write_csv(FIGURES / "fig6_summary.csv", summary_rows, cols)
    # PER+CLA against each other arm: difference of the per-seed mean evaluation return,
    # with a bootstrap interval resampling the seeds of both arms independently.
    comparisons = []
    rng = np.random.default_rng(0)
    for task in folders:
        cla = [k for k in per_seed if k[0] == task and "CLA" in k[1]]
        for _, cla_label in cla:
            a = per_seed[(task, cla_label)]
            for (t, other), b in per_seed.items():
                if t != task or other == cla_label:
                    continue
                diffs = [
                    rng.choice(a, a.size).mean() - rng.choice(b, b.size).mean() for _ in range(4000)
                ]
                lo, hi = np.quantile(diffs, [0.025, 0.975])
                comparisons.append(
                    dict(
                        task=task,
                        arm=cla_label,
                        versus=other,
                        difference=a.mean() - b.mean(),
                        ci_low=lo,
                        ci_high=hi,
                        n_seeds=a.size,
                        n_seeds_versus=b.size,
                    )
                )
    write_csv(
        FIGURES / "fig6_comparisons.csv",
        comparisons,
        ["task", "arm", "versus", "difference", "ci_low", "ci_high", "n_seeds", "n_seeds_versus"],
    )
    print(f"wrote {path}, fig6_learning.csv, fig6_summary.csv and fig6_comparisons.csv")
    for c in comparisons:
        print(
            f"{c['task']:<25} {c['arm']} - {c['versus']}: mean eval return difference "
            f"{c['difference']:+.1f} [{c['ci_low']:+.1f}, {c['ci_high']:+.1f}]"
        )
    for r in summary_rows:
        print(
            f"{r['task']:<25} {r['label']:<32} n={r['n_seeds']}  mean eval "
            f"{r['mean_eval_return']:8.1f} [{r['mean_eval_ci_low']:.1f}, "
            f"{r['mean_eval_ci_high']:.1f}]  final {r['final_eval_return']:8.1f} "
            f"[{r['final_eval_ci_low']:.1f}, {r['final_eval_ci_high']:.1f}]  "
            f"target {r['seeds_reaching_target']}/{r['n_seeds']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
