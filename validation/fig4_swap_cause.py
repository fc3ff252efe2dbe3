r"""Fig. 4: swap cause of the experience next to the frozen region (IDP, N = 1200, K = 32).

After every classified mini-batch, ``ClassifiedReplay`` records the experience at the
address just past the frozen region, b = (κ + F) mod N: whether the batch swapped it,
and how (``cause`` 1: it was the PER-sampled experience, addr_i; 2: it was the S_Ptr
partner, addr_cla; 0: not swapped), and its class s after the batch (higher s: higher
TD error). The paper reports, for one IDP run at N = 1200, K = 32: 265,156 records,
13,966 swaps (5.27%), close to 2K/N = 5.33%, with higher-TD-error experiences swapped
more often.

Reads the sweep ``fig4_swap`` (``validation/sweeps/fig4_swap.toml``), every complete
run of it (the records of all seeds are pooled). Outputs
``validation/figures/fig4_swap_cause.png`` and ``fig4_swap_cause.csv`` (one row per
segment, then a row ``all``), and prints the totals beside the paper's.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from _common import FIGURES, done_runs, pyplot, results_dir, save, write_csv

from refcla.replay.config import ReplayConfig

PAPER = {"records": 265_156, "swaps": 13_966, "N": 1200, "K": 32}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=None, help="sweep folder (default results/fig4_swap)")
    args = ap.parse_args(argv)
    folder = Path(args.results) if args.results else results_dir("fig4_swap")
    runs = [r for r in done_runs(folder) if r["scheme"] == "per+cla"]
    if not runs:
        raise SystemExit(f"no complete per+cla run in {folder}")
    causes, segments, steps = [], [], []
    Ns, Ks, S = set(), set(), ReplayConfig().n_segments
    for r in runs:
        rdir = folder / "runs" / r["run_id"]
        cfg = json.loads((rdir / "config.json").read_text())
        Ns.add(int(cfg["capacity"]))
        Ks.add(int(cfg.get("batch_size", 64)))
        S = int(cfg.get("n_segments", S))
        z = np.load(rdir / "lifetimes.npz")
        causes.append(z["boundary_cause"])
        segments.append(z["boundary_segment"])
        steps.append(int(cfg["steps"]))
    if len(Ns) != 1 or len(Ks) != 1:
        raise SystemExit(f"runs mix capacities {Ns} or batch sizes {Ks}")
    (N,), (K,) = Ns, Ks
    cause = np.concatenate(causes)
    seg = np.concatenate(segments)
    n_rec = cause.size
    n_swap = int(np.count_nonzero(cause))
    frac = n_swap / n_rec if n_rec else float("nan")
    expected = 2 * K / N

    rows = []
    for s in range(S):
        m = seg == s
        rec = int(m.sum())
        sam = int(np.count_nonzero(cause[m] == 1))
        ptr = int(np.count_nonzero(cause[m] == 2))
        rows.append(
            dict(
                segment=s,
                records=rec,
                swaps_sampled=sam,
                swaps_pointer=ptr,
                swap_fraction=(sam + ptr) / rec if rec else None,
            )
        )
    n_sam = int(np.count_nonzero(cause == 1))
    n_ptr = int(np.count_nonzero(cause == 2))
    rows.append(
        dict(
            segment="all",
            records=n_rec,
            swaps_sampled=n_sam,
            swaps_pointer=n_ptr,
            swap_fraction=frac,
        )
    )
    cols = ["segment", "records", "swaps_sampled", "swaps_pointer", "swap_fraction"]
    write_csv(FIGURES / "fig4_swap_cause.csv", rows, cols)
    low = [r for r in rows[:S] if r["segment"] < S // 2 and r["records"]]
    high = [r for r in rows[:S] if r["segment"] >= S // 2 and r["records"]]

    def pooled(rs: list[dict]) -> float:
        n = sum(r["records"] for r in rs)
        return sum(r["swaps_sampled"] + r["swaps_pointer"] for r in rs) / n if n else float("nan")

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.5, 4.8), gridspec_kw={"width_ratios": [1.5, 1]})
    x = np.arange(S)
    rec = np.array([r["records"] for r in rows[:S]], dtype=float)
    sam = np.array([r["swaps_sampled"] for r in rows[:S]], dtype=float)
    ptr = np.array([r["swaps_pointer"] for r in rows[:S]], dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        fs, fp = 100 * sam / rec, 100 * ptr / rec
    fs, fp = np.nan_to_num(fs), np.nan_to_num(fp)
    ax.bar(x, fs, color="tab:orange", label="swapped as the PER sample (addr_i)")
    ax.bar(x, fp, bottom=fs, color="tab:blue", label="swapped as the S_Ptr partner (addr_cla)")
    ax.axhline(100 * expected, color="k", ls="--", lw=1, label=f"2K/N = {100 * expected:.2f}%")
    ax.axhline(100 * frac, color="tab:red", ls=":", lw=1.5, label=f"all records: {100 * frac:.2f}%")
    ax.set_xticks(x)
    ax.set_xlabel("class s of the experience after the mini-batch (higher s: higher TD error)")
    ax.set_ylabel("swapped per record (%)")
    ax.set_title(f"Fig. 4: swap cause next to the frozen region, IDP, N = {N}, K = {K}")
    top = max(float(np.max(fs + fp)) if S else 0.0, 100 * expected, 100 * frac)
    ax.set_ylim(0, 1.6 * top)
    ax.legend(loc="upper left", ncol=2)
    bx.bar(x, rec, color="0.6")
    bx.set_xticks(x[::2])
    bx.set_xlabel("class s")
    bx.set_ylabel("records (mini-batches)")
    paper_frac = PAPER["swaps"] / PAPER["records"]
    bx.set_title("records per class")
    text = (
        f"refcla ({len(runs)} run{'s' if len(runs) > 1 else ''}, "
        f"{', '.join(f'{s:,}' for s in sorted(set(steps)))} steps):\n"
        f"records {n_rec:,}, swaps {n_swap:,} = {100 * frac:.2f}%\n"
        f"paper: records {PAPER['records']:,}, swaps {PAPER['swaps']:,} = {100 * paper_frac:.2f}%\n"
        f"classes 0-{S // 2 - 1}: {100 * pooled(low):.2f}%, "
        f"classes {S // 2}-{S - 1}: {100 * pooled(high):.2f}%"
    )
    fig.text(0.01, -0.02, text.replace(":\n", ": ", 1), fontsize=10, va="top", family="monospace")
    path = save(fig, "fig4_swap_cause")
    print(f"wrote {path} and fig4_swap_cause.csv")
    print(
        f"records {n_rec}, swaps {n_swap} ({n_sam} as sample, {n_ptr} as partner), "
        f"fraction {frac:.4f}; 2K/N = {expected:.4f}; paper {paper_frac:.4f}"
    )
    print(f"swap fraction, classes < {S // 2}: {pooled(low):.4f}; >= {S // 2}: {pooled(high):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
