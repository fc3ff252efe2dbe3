"""Protocol v1's comparisons of two arms, every metric, as table rows (figure scripts).

An *arm* is a list of finished runs (``metrics.Run``) of one configuration over seeds.
:func:`compare_arms` sets one arm (PER+CLA) against another, paired by seed, on every
metric of the protocol, with the statistics of ``stats``; :func:`family` adds the
Holm-adjusted Wilcoxon p-values within a family of comparisons and metric.

Metrics and the direction the paper claims (``side``; +1: PER+CLA larger):

=====================  ====  =====================================================
steps_to_solved         −1   censored at the run length (shared: the largest
                             ``steps`` of the comparison's runs)
episodes_to_solved      −1   censored at the largest episode count of the comparison
mean_train_return_1E    +1   E = the fewest episodes any run of the comparison has
run_mean_eval           +1   the second (evaluation) metric of the verdict
eval_area               +1
final_eval              +1
drops                   −1   "more stable"
=====================  ====  =====================================================

The claim's verdict combines the primary metric (steps to solved) with the run-mean
evaluation return (``stats.combine_verdicts``); the fraction solved is compared by the
exact McNemar test and the across-seed s.d. of the run-mean evaluation return by the s.d.
ratio (PER+CLA over the other arm; the paper's "more stable" is a ratio below 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import stats
from metrics import Run, mean_return_first, run_metrics

__all__ = ["METRICS", "compare_arms", "family", "per_run_rows"]

#: (metric, side the paper claims) in report order; the first is the primary metric.
METRICS = (
    ("steps_to_solved", -1),
    ("episodes_to_solved", -1),
    ("mean_train_return_1E", 1),
    ("run_mean_eval", 1),
    ("eval_area", 1),
    ("final_eval", 1),
    ("drops", -1),
)
PRIMARY, SECONDARY = "steps_to_solved", "run_mean_eval"
#: Fig. 7's primary metric (protocol v1.2, V32): the training return the paper plots.
FIG7_PRIMARY = "mean_train_return_1E"


def per_run_rows(runs: Sequence[Run], n_episodes: int) -> dict[int, dict]:
    """Per-seed metric dicts of one arm; ``mean_train_return_1E`` over ``n_episodes``."""
    out = {}
    for r in runs:
        m = run_metrics(r)
        m["mean_train_return_1E"] = mean_return_first(r.returns, n_episodes)
        m["solved"] = m["steps_to_solved"] is not None
        out[r.seed] = m
    return out


def compare_arms(
    a_runs: Sequence[Run],
    b_runs: Sequence[Run],
    *,
    n_resamples: int = stats.N_RESAMPLES,
    primary: str = PRIMARY,
) -> list[dict]:
    """One row per metric for arm a against arm b, plus a row each for the fraction
    solved (McNemar) and the s.d. ratio of the run-mean evaluation return.

    The last row (``metric = "verdict"``) holds the claim's combined verdict, from
    ``primary`` (steps to solved for Fig. 6; :data:`FIG7_PRIMARY` for Fig. 7, protocol
    v1.2) and the run-mean evaluation return.
    """
    both = [*a_runs, *b_runs]
    if not a_runs or not b_runs:
        return []
    E = min(int(r.episodes.shape[0]) for r in both)
    a, b = per_run_rows(a_runs, E), per_run_rows(b_runs, E)
    censor_steps = max(run_metrics(r)["steps"] for r in both)
    censor_episodes = max(int(r.episodes.shape[0]) for r in both)
    rows = []
    for metric, side in METRICS:
        xa = {s: m[metric] for s, m in a.items()}
        xb = {s: m[metric] for s, m in b.items()}
        note = ""
        if metric == "steps_to_solved":
            xa = _censored(xa, censor_steps)
            xb = _censored(xb, censor_steps)
            note = f"censored at {censor_steps}"
        elif metric == "episodes_to_solved":
            xa = _censored(xa, censor_episodes)
            xb = _censored(xb, censor_episodes)
            note = f"censored at {censor_episodes}"
        elif metric == "mean_train_return_1E":
            note = f"E = {E}"
        row = stats.compare_paired(xa, xb, side=side, n_resamples=n_resamples)
        rows.append(dict(metric=metric, side=side, note=note, **row))
    seeds = sorted(set(a) & set(b))
    mc = stats.mcnemar_exact([a[s]["solved"] for s in seeds], [b[s]["solved"] for s in seeds])
    rows.append(
        dict(
            metric="fraction_solved",
            side=1,
            note=f"solved a {mc['solved_a']}/{mc['n']}, b {mc['solved_b']}/{mc['n']}",
            n=mc["n"],
            mean_a=mc["solved_a"] / mc["n"] if mc["n"] else math.nan,
            mean_b=mc["solved_b"] / mc["n"] if mc["n"] else math.nan,
            difference=(mc["solved_a"] - mc["solved_b"]) / mc["n"] if mc["n"] else math.nan,
            mcnemar_p=mc["p"],
        )
    )
    sd = stats.sd_ratio(
        {s: m["run_mean_eval"] for s, m in a.items()},
        {s: m["run_mean_eval"] for s, m in b.items()},
        n_resamples=n_resamples,
    )
    rows.append(
        dict(
            metric="sd_ratio_run_mean_eval",
            side=-1,
            note="s.d.(a) / s.d.(b) across seeds",
            n=sd["n"],
            difference=sd["sd_ratio"],
            ci_low=sd["ci_low"],
            ci_high=sd["ci_high"],
            ci=sd["ci"],
        )
    )
    by = {r["metric"]: r for r in rows}
    first, second = by[primary]["verdict"], by[SECONDARY]["verdict"]
    rows.append(
        dict(
            metric="verdict",
            n=by[primary]["n"],
            verdict=stats.combine_verdicts(first, second),
            note=f"{primary}: {first}; {SECONDARY}: {second}",
        )
    )
    return rows


def _censored(values: dict, at: float) -> dict:
    seeds = list(values)
    return dict(zip(seeds, stats.censor([values[s] for s in seeds], at).tolist(), strict=True))


def family(rows: list[dict], key: str = "family") -> list[dict]:
    """Add ``holm_wilcoxon_p``: Holm over the rows of each (family, metric)."""
    groups: dict = {}
    for i, r in enumerate(rows):
        if "wilcoxon_p" in r:
            groups.setdefault((r.get(key), r["metric"]), []).append(i)
    for idx in groups.values():
        adj = stats.holm([rows[i]["wilcoxon_p"] for i in idx])
        for i, p in zip(idx, adj, strict=True):
            rows[i]["holm_wilcoxon_p"] = p
    return rows


#: Columns of a comparisons CSV (scripts prepend their own keys).
COLUMNS = [
    "metric",
    "side",
    "n",
    "mean_a",
    "mean_b",
    "sd_a",
    "sd_b",
    "difference",
    "ci_low",
    "ci_high",
    "ci",
    "wilcoxon_p",
    "holm_wilcoxon_p",
    "paired_t_p",
    "welch_p",
    "mannwhitney_p",
    "mcnemar_p",
    "cliffs_delta",
    "verdict",
    "note",
    "seeds",
]
