r"""Fig. 5: lifetimes of experiences over a run (IDP, per+cla, N = 669).

An experience born (written) at step t_b and overwritten at step t_o lived
t_o − t_b steps. With FIFO replacement every lifetime is N; the CLA swaps lengthen some
and shorten others. The paper stops exploration and CLA together (around step 25,283)
and the lifetimes return to N. ``TrainConfig.explore_until`` does the same: from that
step on there is no exploration noise and no swap, so every experience born after it
lives exactly N steps, and the running mean of the last N lifetimes returns to N.

Reads the sweep ``fig5_lifetime`` (``validation/sweeps/fig5_lifetime.toml``), its first
complete run. Outputs ``validation/figures/fig5_lifetime.png`` and ``fig5_lifetime.csv``
(overwrite_step, birth, lifetime, swaps, running_mean) and prints the checks.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from _common import FIGURES, done_runs, pyplot, results_dir, save, write_csv


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=None, help="sweep folder (default results/fig5_lifetime)")
    args = ap.parse_args(argv)
    folder = Path(args.results) if args.results else results_dir("fig5_lifetime")
    runs = [r for r in done_runs(folder) if r["scheme"] == "per+cla"]
    if not runs:
        raise SystemExit(f"no complete per+cla run in {folder}")
    run = runs[0]
    rdir = folder / "runs" / run["run_id"]
    cfg = json.loads((rdir / "config.json").read_text())
    N = int(cfg["capacity"])
    stop = cfg.get("explore_until")
    z = np.load(rdir / "lifetimes.npz")
    life, birth, over, swaps = z["lifetime"], z["birth"], z["overwrite_step"], z["swaps"]
    order = np.argsort(over, kind="stable")
    life, birth, over, swaps = life[order], birth[order], over[order], swaps[order]
    csum = np.cumsum(np.insert(life.astype(np.float64), 0, 0.0))
    idx = np.arange(1, life.size + 1)
    lo = np.maximum(0, idx - N)
    running = (csum[idx] - csum[lo]) / (idx - lo)  # mean of the last N lifetimes
    write_csv(
        FIGURES / "fig5_lifetime.csv",
        zip(over, birth, life, swaps, running, strict=True),
        ["overwrite_step", "birth", "lifetime", "swaps", "running_mean"],
    )

    lines = [f"run {run['run_id']}: {life.size:,} overwritten experiences, N = {N}"]
    if stop is not None:
        before = over < stop
        lines.append(
            f"overwritten before step {stop}: mean lifetime {life[before].mean():.1f}, "
            f"max {life[before].max()}, {np.mean(life[before] != N):.1%} differ from N"
        )
        after = birth >= stop
        n_after = int(after.sum())
        ok = int(np.count_nonzero(life[after] == N))
        lines.append(f"born at or after step {stop}: {ok:,} of {n_after:,} lived exactly N")
        off = np.nonzero(life != N)[0]
        if off.size:
            back = int(over[off[-1]])
            lines.append(
                f"last lifetime != N at step {back} ({back - stop:+d} steps after the stop); "
                f"final running mean {running[-1]:.1f}"
            )
    else:
        lines.append(f"mean lifetime {life.mean():.1f}, max {life.max()}")

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 5))
    ax.scatter(
        over, life, s=2, color="tab:orange", alpha=0.35, lw=0, label="lifetime of one experience"
    )
    ax.plot(over, running, color="tab:blue", lw=1.8, label=f"mean of the last N = {N} lifetimes")
    ax.axhline(N, color="k", lw=0.8, ls="--", label=f"N = {N} (FIFO lifetime)")
    if stop is not None:
        ax.axvline(
            stop, color="tab:red", lw=1.2, label=f"exploration and CLA stopped (step {stop:,})"
        )
    ax.set_xlabel("environment step at overwrite")
    ax.set_ylabel("lifetime (environment steps)")
    ax.set_yscale("log")
    task = cfg["task"].replace("_", " ")
    ax.set_title(f"Fig. 5: lifetimes, {task}, per+cla N = {N}, 1 seed, {int(cfg['steps']):,} steps")
    ax.legend(loc="upper right", markerscale=4)
    fig.text(0.01, -0.02, "\n".join(lines[1:]), fontsize=9.5, va="top", family="monospace")
    path = save(fig, "fig5_lifetime")
    print(f"wrote {path} and fig5_lifetime.csv")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
