r"""Protocol v1's buffer claims on IDP: correlation, stale boundaries, the frozen region.

Reads the sweep ``v1_buffer_idp`` (``validation/sweeps/v1_buffer_idp.toml``, run with
``validation/diagnostic_run.py``), finished or half done; every table gives n.

* **Correlation of the buffer** (the paper: "significantly reduced"): per run, the mean
  over its mini-batches of the sampled experiences' age and of the lag-1 autocorrelation
  of their states ordered by write time (``diagnostics.csv``, weighted by mini-batches),
  PER+CLA at N = 669 (φ = 1, f = 0.2) against PER at M = 698, paired by seed. Reproduced
  when the BCa interval of the autocorrelation difference lies below 0 (side −1). The age
  difference is reported beside it (no claim of the paper; the IP candidate explanation).
* **Stale boundaries**: per run the mean over its segmentations of ``stale_boundaries``
  (and ``stale_lists``, ``stale_new``), against N ∈ {669, 2000, 10000} for each φ: mean over
  seeds with a BCa interval.
* **Frozen region** f ∈ {0, 0.05, 0.1, 0.2, 0.5, 1} at N = 669: the lifetime tail (99th
  percentile, maximum, share equal to N, from ``lifetimes.json`` or ``lifetimes.npz``) and
  the run-mean evaluation return; f = 1 must give every lifetime N.

Outputs (``validation/figures/``): ``claims_v1_buffer.png`` and ``claims_v1_correlation.csv``,
``claims_v1_stale.csv``, ``claims_v1_frozen.csv``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import stats
from _common import FIGURES, bootstrap_ci, planned_seeds, pyplot, results_dir, save, write_csv
from _common import error_bars as _err
from metrics import Run, load_runs, run_metrics

NAME = "claims_v1"
DEFAULT_F = 0.2


def _f(r: Run) -> float:
    return float(r.config.get("frozen_fraction", DEFAULT_F))


def batch_means(r: Run) -> dict:
    """Mini-batch-weighted run means of the batch diagnostics (NaN without any)."""
    rows = [d for d in r.diagnostics if d["kind"] == "batch" and d["count"]]
    out = {}
    for col in ("mean_sample_age", "mean_buffer_age", "lag1_autocorr"):
        pairs = [(float(d[col]), float(d["count"])) for d in rows if d[col] != ""]
        w = sum(c for _, c in pairs)
        out[col] = sum(v * c for v, c in pairs) / w if w else math.nan
    return out


def segmentation_means(r: Run) -> dict:
    """Run means over the segmentations of the three stale fractions."""
    rows = [d for d in r.diagnostics if d["kind"] == "segmentation"]
    out = {"segmentations": len(rows)}
    for col in ("stale_boundaries", "stale_lists", "stale_new"):
        vals = [float(d[col]) for d in rows if d[col] != ""]
        out[col] = float(np.mean(vals)) if vals else math.nan
    return out


def lifetime_tail(r: Run) -> dict:
    """99th percentile, maximum and share equal to N of the run's lifetimes."""
    js, npz = r.folder / "lifetimes.json", r.folder / "lifetimes.npz"
    N = int(r.config["capacity"])
    if js.exists():
        s = json.loads(js.read_text())
        if not s.get("n"):
            return {"p99": math.nan, "max": math.nan, "fraction_equal_n": math.nan}
        return {"p99": s["quantiles"]["0.99"], "max": s["max"],
                "fraction_equal_n": s["fraction_equal_capacity"]}  # fmt: skip
    if npz.exists():
        with np.load(npz) as z:
            life = z["lifetime"].astype(np.float64)
        if life.size:
            return {"p99": float(np.quantile(life, 0.99)), "max": float(life.max()),
                    "fraction_equal_n": float(np.mean(life == N))}  # fmt: skip
    return {"p99": math.nan, "max": math.nan, "fraction_equal_n": math.nan}


def _interval(values: list[float], n_resamples: int) -> tuple[float, float, float]:
    x = np.array([v for v in values if not math.isnan(v)], dtype=np.float64)
    if not x.size:
        return (math.nan, math.nan, math.nan)
    mean, lo, hi = bootstrap_ci(x, n_boot=n_resamples)
    return float(mean[0]), float(lo[0]), float(hi[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=None, help="sweep folder (default results/v1_buffer_idp)")
    ap.add_argument(
        "--n-resamples", type=int, default=stats.N_RESAMPLES, help="bootstrap resamples"
    )
    args = ap.parse_args(argv)
    folder = Path(args.results) if args.results else results_dir("v1_buffer_idp")
    if not (folder / "summary.csv").exists():
        raise SystemExit(f"no results in {folder}; see validation/README.md")
    runs = load_runs(folder)
    cla = [r for r in runs if r.config["scheme"] == "per+cla"]
    base = [r for r in cla if _f(r) == DEFAULT_F]

    # Correlation and age: PER+CLA N=669, phi=1, f=0.2 against PER at equal memory.
    a = [r for r in base if int(r.config["capacity"]) == 669 and float(r.config["phi"]) == 1.0]
    b = [r for r in runs if r.config["scheme"] == "per"]
    corr = []
    for metric, side in (("lag1_autocorr", -1), ("mean_sample_age", 1), ("mean_buffer_age", 1)):
        xa = {r.seed: batch_means(r)[metric] for r in a}
        xb = {r.seed: batch_means(r)[metric] for r in b}
        row = stats.compare_paired(xa, xb, side=side, n_resamples=args.n_resamples)
        if metric != "lag1_autocorr":  # reported beside the claim, not a claim of the paper
            row["verdict"] = "no claim of the paper (side: PER+CLA older)"
        corr.append(dict(claim="correlation", metric=metric, arm="PER+CLA N=669",
                         versus="PER M=698", side=side, **row))  # fmt: skip

    # Stale boundaries against N for each phi.
    stale = []
    for phi in sorted({float(r.config["phi"]) for r in base}, reverse=True):
        for n in sorted({int(r.config["capacity"]) for r in base}):
            rs = [
                r for r in base if float(r.config["phi"]) == phi and int(r.config["capacity"]) == n
            ]
            if not rs:
                continue
            seg = [segmentation_means(r) for r in rs]
            row = dict(phi=phi, N=n, n=len(rs), ci=stats.interval_label(len(rs)),
                       segmentations=int(np.median([s["segmentations"] for s in seg])))  # fmt: skip
            for col in ("stale_boundaries", "stale_lists", "stale_new"):
                m, lo, hi = _interval([s[col] for s in seg], args.n_resamples)
                row.update({col: m, f"{col}_ci_low": lo, f"{col}_ci_high": hi})
            stale.append(row)

    # Frozen fraction at N = 669, phi = 1.
    frozen = []
    at669 = [r for r in cla if int(r.config["capacity"]) == 669 and float(r.config["phi"]) == 1.0]
    for f in sorted({_f(r) for r in at669}):
        rs = [r for r in at669 if _f(r) == f]
        tails = [lifetime_tail(r) for r in rs]
        evals = [run_metrics(r)["run_mean_eval"] for r in rs]
        m, lo, hi = _interval(evals, args.n_resamples)
        row = dict(f=f, n=len(rs), ci=stats.interval_label(len(rs)))
        row["p99_lifetime"] = float(np.mean([t["p99"] for t in tails]))
        row["max_lifetime"] = float(np.max([t["max"] for t in tails]))
        row["min_fraction_equal_n"] = float(np.min([t["fraction_equal_n"] for t in tails]))
        row.update(run_mean_eval=m, run_mean_eval_ci_low=lo, run_mean_eval_ci_high=hi)
        frozen.append(row)

    write_csv(FIGURES / f"{NAME}_correlation.csv", corr, list(corr[0]) if corr else ["claim"])
    write_csv(FIGURES / f"{NAME}_stale.csv", stale, list(stale[0]) if stale else ["phi"])
    write_csv(FIGURES / f"{NAME}_frozen.csv", frozen, list(frozen[0]) if frozen else ["f"])

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.8))
    ax = axes[0]
    for i, rs in enumerate((b, a)):
        vals = [batch_means(r)["lag1_autocorr"] for r in rs]
        ax.scatter(np.full(len(vals), i) + np.linspace(-0.1, 0.1, len(vals)), vals, s=14)
        m, lo, hi = _interval(vals, args.n_resamples)
        ax.errorbar(
            [i + 0.25],
            [m],
            yerr=_err(np.array([m]), np.array([lo]), np.array([hi])),
            fmt="ks",
            capsize=4,
        )
    ax.set_xticks([0, 1], [f"PER M=698\n(n = {len(b)})", f"PER+CLA N=669\n(n = {len(a)})"])
    ax.set_ylabel("lag-1 autocorrelation of batch states (run mean)")
    ax.set_title("correlation within mini-batches (IDP)")
    ax = axes[1]
    for phi in sorted({row["phi"] for row in stale}, reverse=True):
        rows = [row for row in stale if row["phi"] == phi]
        xs = [row["N"] for row in rows]
        ys = np.array([row["stale_boundaries"] for row in rows])
        lo = np.array([row["stale_boundaries_ci_low"] for row in rows])
        hi = np.array([row["stale_boundaries_ci_high"] for row in rows])
        ns = "/".join(str(n) for n in sorted({row["n"] for row in rows}))
        ax.errorbar(xs, ys, yerr=_err(ys, lo, hi), marker="o", capsize=3,
                    label=f"φ = {phi:g} (n = {ns})")  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("buffer size N")
    ax.set_ylabel("share of records classed differently\nfrom a fresh segmentation")
    ax.set_title("stale boundaries at each segmentation (IDP)")
    ax.legend(fontsize=8.5)
    ax = axes[2]
    if frozen:
        fs = [row["f"] for row in frozen]
        ax.plot(fs, [row["p99_lifetime"] for row in frozen], "o-", label="99th percentile")
        ax.plot(fs, [row["max_lifetime"] for row in frozen], "s-", label="maximum")
        ax.axhline(669, color="k", lw=0.8, ls="--", label="N = 669")
        ax.set_yscale("log")
        ax2 = ax.twinx()
        ax2.plot(fs, [row["run_mean_eval"] for row in frozen], "^:", color="tab:green",
                 label="run-mean evaluation return")  # fmt: skip
        ax2.set_ylabel("run-mean evaluation return", color="tab:green")
        ns = "/".join(str(n) for n in sorted({row["n"] for row in frozen}))
        ax.set_title(f"frozen fraction f, N = 669 (n = {ns} per f)")
        ax.legend(fontsize=8.5, loc="upper right")
    ax.set_xlabel("frozen fraction f = F / N")
    ax.set_ylabel("lifetime (steps)")
    want = planned_seeds(folder)
    plan = f"up to {want} seeds planned per arm; " if want else ""
    fig.suptitle(
        f"Protocol v1 buffer claims (IDP); {plan}intervals BCa, 95 % only for n >= 10", y=1.02
    )
    fig.tight_layout()
    path = save(fig, f"{NAME}_buffer")
    print(f"wrote {path}, {NAME}_correlation.csv, {NAME}_stale.csv and {NAME}_frozen.csv")
    for row in corr:
        lo, hi = row["ci_low"], row["ci_high"]
        print(f"{row['metric']:<16} CLA - PER: {row['difference']:+.4g} [{lo:+.4g}, {hi:+.4g}] "
              f"n={row['n']} {row['verdict']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
