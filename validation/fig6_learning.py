r"""Fig. 6 under protocol v1: learning curves of the four arms, both metrics, and the tests.

Reads the sweeps ``v1_fig6_ip`` and ``v1_fig6_idp`` (``validation/sweeps/v1_fig6_*.toml``;
``--ip``/``--idp`` point at other folders, e.g. the earlier ``fig6_ip``), finished or half
done: every output states n per arm. For each task and arm (its ``label``, with the
memory M of Table I in the legend):

* top, the **paper's metric**: the training return per episode (a trailing mean over
  ``--window`` episodes within each run) as of each step of the evaluation grid
  (``train_matrix``; against steps, not episodes, so that an arm whose episodes collapse
  to a few steps each does not stretch the axis, decision VA7), the mean over seeds up to
  the last step every seed of the arm reached, with the **interquartile band** of the
  seeds (decision VA5:
  a band of seeds rather than of the mean, so that the few IDP seeds that reach 9,100 do
  not squash the other arms);
* bottom, the **evaluation metric**: the deterministic evaluation return on the grid
  k · eval_every (each evaluation at the grid point that triggered it, ``eval_matrix``),
  the same way, on a log axis (symlog if a quartile is <= 0).

Tables (``validation/figures/``): ``fig6_v1_curves.csv`` (task, label, curve, x, mean,
BCa interval of the mean, median, quartiles, n), ``fig6_v1_runs.csv`` (every run's
metrics), ``fig6_v1_summary.csv`` (per arm: n, seeds solved, medians and means, the
across-seed s.d.), ``fig6_v1_comparisons.csv`` (PER+CLA against each other arm, every
metric, with the statistics of protocol v1: paired BCa interval, Wilcoxon with Holm over
the task's 3 comparisons, paired t, Welch, Mann–Whitney, Cliff's δ, McNemar, s.d. ratio,
and the verdicts; ``validation/comparisons.py``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import stats
from _common import (
    FIGURES,
    TASK_TITLES,
    arm_counts_text,
    arm_legend,
    bootstrap_ci,
    moving_average,
    planned_seeds,
    pyplot,
    quartiles,
    read_json,
    results_dir,
    save,
    write_csv,
)
from comparisons import COLUMNS, compare_arms, family, per_run_rows
from metrics import load_runs

NAME = "fig6_v1"


def arms_of(runs: list) -> dict[str, list]:
    """Runs grouped by label, in the order the sweep lists them."""
    arms: dict[str, list] = {}
    for r in runs:
        arms.setdefault(r.label, []).append(r)
    return arms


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


def train_matrix(episodes: list[np.ndarray], window: int, grid: np.ndarray) -> np.ndarray:
    """Each run's trailing mean of ``window`` training returns as of each grid step.

    ``episodes`` holds one ``(n, 4)`` array per run (episode, end step, return, length,
    as ``metrics.Run.episodes``). The value of a run at step g is the trailing mean at its
    last episode that ended at or before g (NaN before its first episode ended). The
    grid should stop at the last step every run reached (a run that ended earlier has no
    value there: NaN)."""
    grid = np.asarray(grid, dtype=np.float64)
    out = np.full((len(episodes), grid.size), np.nan)
    for i, ep in enumerate(episodes):
        if ep.shape[0] == 0:
            continue
        ends, ma = ep[:, 1], moving_average(ep[:, 2], window)
        k = np.searchsorted(ends, grid, side="right") - 1
        ok = (k >= 0) & (grid <= ends[-1])
        out[i, ok] = ma[k[ok]]
    return out


def curve_rows(task: str, label: str, curve: str, xs, matrix) -> list[dict]:
    """Mean, BCa interval, median and quartiles of each column of ``matrix``."""
    mean, lo, hi = bootstrap_ci(matrix)
    med, q25, q75 = quartiles(matrix)
    n = np.sum(~np.isnan(matrix), axis=0)
    return [
        dict(task=task, label=label, curve=curve, x=int(x), mean=mean[i], ci_low=lo[i],
             ci_high=hi[i], median=med[i], q25=q25[i], q75=q75[i], n=int(n[i]))
        for i, x in enumerate(xs)
    ]  # fmt: skip


def thin(x: np.ndarray, m: np.ndarray, points: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """At most ``points`` evenly spaced columns (the curves CSV stays small)."""
    if x.size <= points:
        return x, m
    keep = np.unique(np.linspace(0, x.size - 1, points).round().astype(int))
    return x[keep], m[:, keep]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ip", default=None, help="IP sweep folder (default results/v1_fig6_ip)")
    ap.add_argument("--idp", default=None, help="IDP sweep folder (default results/v1_fig6_idp)")
    ap.add_argument("--window", type=int, default=10, help="episodes in the trailing mean")
    ap.add_argument(
        "--n-resamples", type=int, default=stats.N_RESAMPLES, help="bootstrap resamples"
    )
    args = ap.parse_args(argv)
    folders = {
        "inverted_pendulum": Path(args.ip) if args.ip else results_dir("v1_fig6_ip"),
        "inverted_double_pendulum": Path(args.idp) if args.idp else results_dir("v1_fig6_idp"),
    }
    folders = {t: f for t, f in folders.items() if (f / "summary.csv").exists()}
    if not folders:
        raise SystemExit("no Fig. 6 sweep results found; see validation/README.md")

    plt = pyplot()
    fig, axes = plt.subplots(2, len(folders), figsize=(7.2 * len(folders), 9.0), squeeze=False)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    curves, run_rows, summary, comparisons = [], [], [], []
    for col, (task, folder) in enumerate(folders.items()):
        arms = arms_of(load_runs(folder))
        if not arms:
            continue
        counts = {lab: len(rs) for lab, rs in arms.items()}
        want = planned_seeds(folder)
        config = read_json(folder / "spec.json")["config"]
        every, steps = int(config.get("eval_every", 1000)), int(config.get("steps", 50_000))
        E = min(int(r.episodes.shape[0]) for rs in arms.values() for r in rs)
        ax, bx = axes[0, col], axes[1, col]
        for (lab, rs), color in zip(arms.items(), colors, strict=False):
            legend = f"{arm_legend(task, rs[0].config['scheme'], rs[0].config['capacity'], lab)}"
            legend += f", n = {len(rs)}"
            last = min(float(r.episodes[-1, 1]) if r.episodes.shape[0] else 0.0 for r in rs)
            x = np.arange(every, last + 1, every, dtype=np.float64)
            m = train_matrix([r.episodes for r in rs], args.window, x)
            med, q25, q75 = quartiles(m)
            with np.errstate(all="ignore"):
                ax.plot(x, np.nanmean(m, axis=0), color=color, lw=1.6, label=legend)
            ax.fill_between(x, q25, q75, color=color, alpha=0.18, lw=0)
            curves += curve_rows(task, lab, "train_step", *thin(x, m))
            xs, em = eval_matrix({r.seed: r.evals.tolist() for r in rs}, every, steps)
            med, q25, q75 = quartiles(em)
            with np.errstate(all="ignore"):
                bx.plot(xs, np.nanmean(em, axis=0), "o-", ms=2.5, color=color, lw=1.6,
                        label=legend)  # fmt: skip
            bx.fill_between(xs, q25, q75, color=color, alpha=0.18, lw=0)
            curves += curve_rows(task, lab, "eval_step", xs, em)
            per_seed = per_run_rows(rs, E)
            for r in rs:
                run_rows.append(dict(task=task, label=lab, seed=r.seed, run_id=r.run_id,
                                     **per_seed[r.seed]))  # fmt: skip
            vals = list(per_seed.values())
            solved = [v["steps_to_solved"] for v in vals if v["solved"]]
            rme = np.array([v["run_mean_eval"] for v in vals])
            summary.append(
                dict(
                    task=task,
                    label=lab,
                    scheme=rs[0].config["scheme"],
                    capacity=rs[0].config["capacity"],
                    memory_records=arm_legend(
                        task, rs[0].config["scheme"], rs[0].config["capacity"]
                    )
                    .split("M = ")[1]
                    .split(" rec")[0],  # fmt: skip
                    n=len(rs),
                    n_expected=want,
                    steps=steps,
                    seeds_solved=len(solved),
                    median_steps_to_solved=float(np.median(solved)) if solved else None,
                    mean_train_return_1E=float(np.mean([v["mean_train_return_1E"] for v in vals])),
                    E=E,
                    run_mean_eval=float(rme.mean()),
                    run_mean_eval_sd=float(rme.std(ddof=1)) if rme.size > 1 else None,
                    final_eval=float(np.mean([v["final_eval"] for v in vals])),
                    median_drops=float(np.median([v["drops"] for v in vals])),
                    seeds_target_stop=sum(v["target_stop_step"] is not None for v in vals),
                )
            )
        cla = [lab for lab, rs in arms.items() if rs[0].config["scheme"] == "per+cla"]
        for a in cla:
            for b in arms:
                if b == a:
                    continue
                for row in compare_arms(arms[a], arms[b], n_resamples=args.n_resamples):
                    comparisons.append(dict(task=task, family=task, arm=a, versus=b, **row))
        title = TASK_TITLES.get(task, task)
        head = f"{title}, {steps:,} steps per run, {arm_counts_text(counts, want)}"
        ax.set_title(f"{head}\ntraining return (paper's metric); band: interquartile range")
        ax.set_xlabel("environment step")
        ax.set_ylabel(f"training episode return (trailing mean of {args.window} episodes)")
        ax.legend(loc="upper left", fontsize=8)
        # Log axis (symlog if a value is <= 0): the arms that learn little stay readable
        # beside one that reaches the target (decision VA5).
        low = [row["q25"] for row in curves if row["task"] == task and row["curve"] == "eval_step"]
        if low and np.nanmin(low) > 0:
            bx.set_yscale("log")
        else:
            bx.set_yscale("symlog", linthresh=10.0)
        bx.set_title(
            f"{head}\ndeterministic evaluation return (log axis); band: interquartile range"
        )
        bx.set_xlabel("environment step")
        bx.set_ylabel("evaluation return (mean of the evaluation episodes)")
        bx.legend(loc="upper left", fontsize=8)
    fig.suptitle("Fig. 6 (protocol v1): mean over seeds, interquartile band of the seeds", y=1.0)
    fig.tight_layout()
    path = save(fig, f"{NAME}_learning")
    write_csv(FIGURES / f"{NAME}_curves.csv", curves,
              ["task", "label", "curve", "x", "mean", "ci_low", "ci_high", "median", "q25",
               "q75", "n"])  # fmt: skip
    if run_rows:
        write_csv(FIGURES / f"{NAME}_runs.csv", run_rows, list(run_rows[0]))
    if summary:
        write_csv(FIGURES / f"{NAME}_summary.csv", summary, list(summary[0]))
    family(comparisons)
    write_csv(FIGURES / f"{NAME}_comparisons.csv", comparisons,
              ["task", "family", "arm", "versus", *COLUMNS])  # fmt: skip
    print(f"wrote {path}, {NAME}_curves.csv, _runs.csv, _summary.csv and _comparisons.csv")
    for r in summary:
        print(f"{r['task']:<25} {r['label']:<32} n={r['n']}  solved {r['seeds_solved']}/{r['n']}"
              f"  run-mean eval {r['run_mean_eval']:9.1f}")  # fmt: skip
    for c in comparisons:
        if c["metric"] in ("steps_to_solved", "run_mean_eval", "verdict"):
            print(f"{c['task']:<25} {c['arm']} - {c['versus']} [{c['metric']}]: "
                  f"{c.get('difference', '')} [{c.get('ci_low', '')}, {c.get('ci_high', '')}] "
                  f"{c.get('verdict', '')}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
