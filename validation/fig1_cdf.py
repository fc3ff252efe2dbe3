r"""Fig. 1: CDF of the PER sampling probability over the sorted buffer, with the K regions.

Fill a ``refcla.replay.per.PrioritizedReplay`` of N = 1000 slots, give the experiences
priorities p = |δ| + ε, sort the probabilities P(j) = p_j^α / Σ p^α (Eq. (7)) in
descending order and plot their cumulative sum. The K = 32 regions of equal probability
mass, one sample each (stratified sampling, Alg. 1 l. 14), have their boundaries where
the CDF crosses k/K (red lines).

To tie the picture to the code, the experiences are written into the buffer in that
descending order, so that the buffer's own strata (query k lies in
[k, k+1)·total/K) are exactly the regions drawn; the script draws 2,000 stratified
mini-batches with ``sample_from_uniforms`` and checks that sample k always falls in
region k. The TD errors are drawn from an exponential distribution by default
(``--td exp``) or read from a column of a CSV (``--td-csv FILE --column NAME``, e.g.
Fig. 3's ``td_abs``) to use a real buffer.

Outputs: ``validation/figures/fig1_cdf.png`` and ``fig1_cdf.csv`` (rank, probability,
CDF, region).
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import FIGURES, pyplot, read_csv, save, write_csv


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--capacity", type=int, default=1000, help="N (paper: 10^3)")
    ap.add_argument("--batch", type=int, default=32, help="K regions (paper: 32)")
    ap.add_argument("--alpha", type=float, default=0.6, help="PER α (paper: 0.6)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--td-csv", default=None, help="CSV with a column of |δ| to use instead")
    ap.add_argument("--column", default="td_abs", help="column of --td-csv")
    args = ap.parse_args(argv)

    from refcla.replay.per import PrioritizedReplay

    rng = np.random.default_rng(args.seed)
    if args.td_csv:
        td = np.array([float(r[args.column]) for r in read_csv(args.td_csv)])
        n = td.size
        source = f"|δ| from {args.td_csv.rsplit('/', 1)[-1]}"
    else:
        n = args.capacity
        td = rng.exponential(1.0, size=n)
        source = "|δ| ~ Exp(1)"
    K = args.batch
    td_sorted = np.sort(td)[::-1]  # descending: the order of the paper's Fig. 1
    buf = PrioritizedReplay(n, 1, 1, alpha=args.alpha, track_lifetimes=False)
    for _ in range(n):
        buf.add(np.zeros(1), np.zeros(1), 0.0, np.zeros(1), False)
    buf.update_priorities(np.arange(n), td_sorted)
    prob = buf.probabilities()  # Eq. (7), address order = descending priority
    cdf = np.cumsum(prob)
    # Region k holds the ranks whose probability mass lies in [k/K, (k+1)/K).
    region = np.minimum(K - 1, np.floor((cdf - prob / 2) * K).astype(np.int64))
    # Region boundaries in rank: the first rank of each region.
    starts = np.searchsorted(cdf, np.arange(1, K) / K, side="left") + 1
    # Check: sample k of a stratified batch always lies in region k.
    # Leaf j covers the mass interval [cdf[j-1], cdf[j]); stratum k is [k/K, (k+1)/K).
    hits = 0
    draws = 2000
    before = np.concatenate([[0.0], cdf[:-1]])
    k = np.arange(K)
    for _ in range(draws):
        j = buf.sample_from_uniforms(rng.random(K), beta=0.4).indices
        inside = (cdf[j] > k / K) & (before[j] < (k + 1) / K)
        hits += int(np.all(inside))
    sizes = np.diff(np.concatenate([[0], starts, [n]]))

    write_csv(
        FIGURES / "fig1_cdf.csv",
        zip(np.arange(1, n + 1), prob, cdf, region, td_sorted, strict=True),
        ["rank", "probability", "cdf", "region", "td_abs"],
    )
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    ax.plot(np.arange(1, n + 1), cdf, color="tab:blue", lw=2, label="CDF of P(j), Eq. (7)")
    for k, s in enumerate(starts):
        ax.axvline(
            s, color="tab:red", lw=0.7, alpha=0.8, label="region boundary" if k == 0 else None
        )
    ax.set_xlabel("experience rank j (sorted by P(j), descending)")
    ax.set_ylabel("cumulative sampling probability")
    ax.set_xlim(0, n)
    ax.set_ylim(0, 1.01)
    ax.set_title(f"Fig. 1: PER sampling CDF, N = {n}, K = {K} regions, α = {args.alpha}")
    ax.text(
        0.98,
        0.05,
        f"{source}\nsmallest region: {sizes.min()} experiences, largest: {sizes.max()}\n"
        f"stratum k in region k: {hits}/{draws} batches",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=9,
        bbox=dict(facecolor="white", alpha=0.85, edgecolor="0.8"),
    )
    ax.legend(loc="center right")
    path = save(fig, "fig1_cdf")
    print(
        f"wrote {path} and fig1_cdf.csv; region sizes {sizes.min()}..{sizes.max()}; "
        f"stratum-in-region {hits}/{draws}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
