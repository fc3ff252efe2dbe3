"""A fast, deterministic stand-in for a training run, for the sweep machinery and the figures.

Run a sweep spec with it from the repository root (the folder ``validation`` is then
importable)::

    python -m refcla.run.sweep validation/sweeps/fig6_ip.toml --out /tmp/r/fig6_ip
        --run validation.synthetic_run:synthetic_run       (one line)

A spec that names its refcla 0.2 place, ``refcla.run.sweep:synthetic_run``, gets this one,
and the run ids keep their hashes (``refcla.run.spec._HASHED_AS``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from refcla.replay.config import ReplayConfig
from refcla.run.tables import EPISODE_COLUMNS, EVAL_COLUMNS

__all__ = ["synthetic_run"]


def synthetic_run(config: dict, out: str | os.PathLike) -> dict:
    """A fast, deterministic stand-in for :func:`train_run` that writes the same files.

    The returns follow a noisy saturating learning curve seeded by ``seed``; lifetimes
    are all equal to the capacity; ``per+cla`` runs get Fig. 4 boundary records swapped
    with probability 2K/N. For testing the sweep machinery and the figure
    scripts without training (``run = "validation.synthetic_run:synthetic_run"``). Extra keys:
    ``synthetic_episode_length`` (default 50), ``synthetic_sleep`` (seconds per run).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")
    seed = int(config.get("seed", 0))
    steps = int(config.get("steps", 2000))
    capacity = int(config.get("capacity") or 1000)
    ep_len = int(config.get("synthetic_episode_length", 50))
    eval_every = int(config.get("eval_every", 500))
    time.sleep(float(config.get("synthetic_sleep", 0.0)))
    rng = np.random.default_rng(seed)
    episodes, t, ep = [], 0, 0
    while t < steps:
        length = min(ep_len, steps - t)
        t += length
        ep += 1
        ret = 1000.0 * (1.0 - math.exp(-ep / 20.0)) + float(rng.normal(0.0, 50.0))
        episodes.append((ep, t, ret, length))
    eval_steps = [e for e in episodes if e[1] // eval_every > (e[1] - e[3]) // eval_every]
    if not eval_steps or eval_steps[-1][1] != steps:  # like train: always at the end
        eval_steps.append(episodes[-1])
    evals = [
        (s, 1000.0 * (1.0 - math.exp(-s / (5.0 * eval_every))), 0.0, 1000.0)
        for _, s, _, _ in eval_steps
    ]
    with open(out / "episodes.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(EPISODE_COLUMNS)
        w.writerows((e, s, repr(r), n) for e, s, r, n in episodes)
    with open(out / "eval.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(EVAL_COLUMNS)
        w.writerows((s, repr(m), repr(lo), repr(hi)) for s, m, lo, hi in evals)
    n_rec = max(0, steps - capacity)
    birth = np.arange(n_rec, dtype=np.int64)
    arrays = {
        "lifetime": np.full(n_rec, capacity, dtype=np.int64),
        "birth": birth,
        "overwrite_step": birth + capacity,
        "swaps": np.zeros(n_rec, dtype=np.int64),
    }
    n_segments = ReplayConfig().n_segments
    if config.get("scheme") == "per+cla":  # Fig. 4 records: swapped with chance 2K/N
        k = int(config.get("batch_size", 64))
        n_b = max(0, steps - capacity)
        cause = np.where(rng.random(n_b) < 2 * k / capacity, rng.integers(1, 3, n_b), 0)
        arrays.update(
            boundary_step=np.arange(capacity, capacity + n_b, dtype=np.int64),
            boundary_address=np.arange(n_b, dtype=np.int64) % capacity,
            boundary_cause=cause.astype(np.int64),
            boundary_segment=rng.integers(0, int(config.get("n_segments", n_segments)), n_b),
        )
    np.savez_compressed(out / "lifetimes.npz", **arrays)
    summary = {
        "task": config.get("task"),
        "scheme": config.get("scheme"),
        "capacity": capacity,
        "seed": seed,
        "steps": steps,
        "episodes": ep,
        "final_eval_return": evals[-1][1] if evals else None,
        "wall_time_s": 0.0,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
