r"""Fig. 3: one real segmentation of the replay buffer (Alg. 2), taken from a training run.

Train DDPG with PER+CLA for ``--steps`` steps (default: IDP, N = 669, 4,000 steps), then
run GenerateSegmentation (Alg. 2) once more on the final buffer with the final networks,
recording the TD errors it evaluates. Three panels:

* (a) the n = φN evaluated |δ| sorted ascending, coloured by segment, with the lower
  boundaries LB_s (Alg. 2 l. 7);
* (b) the list sizes L_s against the sizes Eq. (9) prescribes (``segment_sizes``), and
  LB_s on a log scale;
* (c) the buffer itself: every address on the row of its segment, i.e. List_s is row s
  read from the write pointer κ onwards (Alg. 2 l. 8), with the frozen region (N/5 from
  κ, Alg. 3) shaded and each S_Ptr_s marked.

Outputs ``validation/figures/fig3_segmentation.png``, ``fig3_segmentation.csv`` (one row
per address: address, td_abs, segment, frozen) and ``fig3_segments.csv`` (segment,
L_s, eq9_size, LB_s, S_Ptr_s, first address the pointer names).
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import FIGURES, TASK_TITLES, pyplot, save, write_csv


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="inverted_double_pendulum")
    ap.add_argument("--capacity", type=int, default=None, help="N (default: the task's)")
    ap.add_argument("--steps", type=int, default=4000, help="training steps before the picture")
    ap.add_argument("--phi", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from refcla.replay import cla
    from refcla.run.train import TrainConfig, Trainer

    config = TrainConfig.flat(
        task=args.task,
        scheme="per+cla",
        capacity=args.capacity,
        steps=args.steps,
        seed=args.seed,
        phi=args.phi,
        eval_every=args.steps,
        eval_episodes=1,
        checkpoint_every=0,
    )
    trainer = Trainer(config)
    trainer.run(None)
    rep = trainer.replay
    seen: list[np.ndarray] = []

    def td_fn(obs, act, rew, next_obs, done):
        td = trainer.agent.td_errors(obs, act, rew, next_obs, done)
        seen.append(np.abs(np.asarray(td, dtype=np.float64)))
        return td

    rep.segment(td_fn)  # Alg. 2 on the final buffer, final networks
    N = rep.capacity
    n = rep.n_fresh
    S = rep.n_segments
    kappa = rep.write_pointer
    fresh = (kappa - n + np.arange(n)) % N
    td_abs = np.maximum(rep.priorities() - rep.epsilon, 0.0)
    td_abs[fresh] = seen[-1]
    seg = np.asarray(rep.segment_of_address)
    lb = np.asarray(rep.lower_bounds)
    lengths = np.asarray(rep.lengths)
    ptr = np.asarray(rep.s_ptr)
    lists = rep.lists()
    eq9 = np.asarray(cla.segment_sizes(n, S, rep.tanh_c))
    frozen = np.zeros(N, dtype=bool)
    frozen[rep.frozen_addresses()] = True

    write_csv(
        FIGURES / "fig3_segmentation.csv",
        zip(np.arange(N), td_abs, seg, frozen.astype(int), strict=True),
        ["address", "td_abs", "segment", "frozen"],
    )
    write_csv(
        FIGURES / "fig3_segments.csv",
        (
            (
                s,
                int(lengths[s]),
                int(eq9[s]),
                float(lb[s]),
                int(ptr[s]),
                int(lists[s][ptr[s]]) if lengths[s] else "",
            )
            for s in range(S)
        ),
        ["segment", "L_s", "eq9_size", "LB_s", "S_Ptr_s", "pointed_address"],
    )

    plt = pyplot()
    fig = plt.figure(figsize=(13, 8.6))
    gs = fig.add_gridspec(2, 2, height_ratios=[1, 1.05], hspace=0.38, wspace=0.28)
    ax, bx, cx = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, :])
    cmap = plt.cm.viridis
    colors = cmap(np.linspace(0, 0.95, S))
    order = np.argsort(td_abs[fresh], kind="stable")
    ranks = np.arange(n)
    vals = td_abs[fresh][order]
    segs = seg[fresh][order]
    ax.scatter(ranks, vals, c=colors[segs], s=6, lw=0)
    for s in range(S):
        if lengths[s] and np.isfinite(lb[s]):
            ax.axhline(lb[s], color=colors[s], lw=0.6, alpha=0.7)
    ax.set_yscale("log")
    ax.set_xlabel("rank i of |δ| (ascending)")
    ax.set_ylabel("|δ| (return units)")
    ax.set_title(f"(a) sorted |δ| of the n = {n} evaluated experiences; lines: LB_s")

    x = np.arange(S)
    bx.bar(x - 0.2, lengths, width=0.4, color=colors, label="L_s measured")
    bx.bar(x + 0.2, eq9, width=0.4, color="0.75", label="Eq. (9) size")
    bx.set_xlabel("segment s")
    bx.set_ylabel("list size L_s (experiences)")
    bx.set_xticks(x)
    b2 = bx.twinx()
    b2.plot(x, np.where(np.isfinite(lb), lb, np.nan), "k.-", label="LB_s")
    b2.set_yscale("log")
    b2.set_ylabel("lower boundary LB_s (|δ|)")
    b2.grid(False)
    h1, l1 = bx.get_legend_handles_labels()
    h2, l2 = b2.get_legend_handles_labels()
    bx.legend(h1 + h2, l1 + l2, loc="upper left")
    bx.set_title(f"(b) list sizes and lower boundaries, S = {S}, C = {rep.tanh_c:g}")

    cx.scatter(np.arange(N), seg, c=colors[seg], s=7, marker="s", lw=0)
    fa = rep.frozen_addresses()
    for a in fa:
        cx.axvspan(a - 0.5, a + 0.5, color="tab:red", alpha=0.06, lw=0)
    cx.axvline(kappa - 0.5, color="tab:red", lw=1.2, label=f"write pointer κ = {kappa}")
    for s in range(S):
        if lengths[s]:
            a = lists[s][ptr[s]]
            cx.plot(a, s, marker="v", color="k", ms=6, label="S_Ptr_s" if s == 0 else None)
    cx.plot([], [], color="tab:red", alpha=0.3, lw=6, label=f"frozen region ({len(fa)} = N/5)")
    cx.set_xlim(-1, N)
    cx.set_ylim(-0.7, S + 1.6)
    cx.set_yticks(range(S))
    cx.set_xlabel("buffer address")
    cx.set_ylabel("segment s (List_s)")
    cx.legend(loc="upper right", fontsize=9, ncol=3)
    cx.set_title("(c) the buffer by segment: List_s is row s read circularly from κ; S_Ptr_s = 0")
    title = TASK_TITLES.get(args.task, args.task)
    fig.suptitle(
        f"Fig. 3: segmentation after {args.steps:,} training steps, {title}, N = {N}, "
        f"φ = {args.phi:g}, 1 seed",
        y=0.98,
    )
    path = save(fig, "fig3_segmentation")
    print(f"wrote {path}, fig3_segmentation.csv and fig3_segments.csv")
    print(f"L_s  = {lengths.tolist()}")
    print(f"Eq.9 = {eq9.tolist()}")
    print("LB_s = " + ", ".join(f"{v:.3g}" for v in lb))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
