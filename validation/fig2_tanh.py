r"""Fig. 2: the segmentation curve F(i) = tanh(C tan(0.5π i / N)) of Eq. (9), N = 1000.

Left: F(i) over the ascending TD-error rank i for several C, with the S = 16 segment
levels s/S (rank i goes to segment ⌊S F(i)⌋). Right: the resulting segment sizes, from
``refcla.replay.cla.segment_sizes``: for C >= 1 the curve is concave, so the segments of
small TD errors hold few experiences and those of large TD errors many.

Outputs: ``validation/figures/fig2_tanh.png`` and ``fig2_tanh.csv`` (i, then F(i) for
each C) and ``fig2_segment_sizes.csv`` (C, s, size).
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import FIGURES, pyplot, save, write_csv

from refcla.replay.config import ReplayConfig


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--capacity", type=int, default=1000, help="N (paper: 1000)")
    ap.add_argument("--segments", type=int, default=ReplayConfig().n_segments, help="S (paper: 16)")
    ap.add_argument("--C", type=float, nargs="+", default=[0.25, 0.5, 1.0, 2.0, 4.0])
    args = ap.parse_args(argv)

    from refcla.replay import cla

    n, S = args.capacity, args.segments
    default_c = getattr(cla, "DEFAULT_C", None)
    cs = sorted(set(args.C) | ({float(default_c)} if default_c is not None else set()))
    i = np.arange(n)
    curves = {c: np.array([cla.tanh_cdf(k, n, c) for k in i]) for c in cs}
    sizes = {c: np.asarray(cla.segment_sizes(n, S, c)) for c in cs}

    write_csv(
        FIGURES / "fig2_tanh.csv",
        (dict(i=k, **{f"F_C{c:g}": curves[c][k] for c in cs}) for k in i),
        ["i", *(f"F_C{c:g}" for c in cs)],
    )
    write_csv(
        FIGURES / "fig2_segment_sizes.csv",
        ((c, s, int(sizes[c][s])) for c in cs for s in range(S)),
        ["C", "segment", "size"],
    )

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [1.15, 1]})
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, len(cs)))
    for c, col in zip(cs, colors, strict=True):
        tag = " (refcla default)" if default_c is not None and c == float(default_c) else ""
        ax.plot(i, curves[c], color=col, lw=2, label=f"C = {c:g}{tag}")
        bx.plot(np.arange(S), sizes[c], "o-", color=col, lw=1.5, ms=4, label=f"C = {c:g}")
    for s in range(1, S):
        ax.axhline(s / S, color="0.6", lw=0.5, ls=":")
    ax.set_xlabel("rank i of |δ| (ascending)")
    ax.set_ylabel("F(i), Eq. (9)")
    ax.set_xlim(0, n)
    ax.set_ylim(0, 1.01)
    ax.set_title(f"F(i) = tanh(C tan(0.5π i/N)), N = {n}; dotted: s/S, S = {S}")
    ax.legend(loc="lower right")
    bx.set_xlabel("segment s (0 = smallest TD errors)")
    bx.set_ylabel("segment size L_s (experiences)")
    bx.set_yscale("log")
    bx.set_xticks(range(S))
    bx.set_title(f"segment sizes from Eq. (9), N = {n}, S = {S}")
    bx.legend(loc="upper left")
    path = save(fig, "fig2_tanh")
    print(f"wrote {path}, fig2_tanh.csv and fig2_segment_sizes.csv")
    for c in cs:
        print(f"  C = {c:g}: segment sizes {sizes[c].tolist()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
