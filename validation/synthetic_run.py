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
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from refcla.envs.tasks import TASKS
from refcla.replay.config import ReplayConfig
from refcla.run.tables import EPISODE_COLUMNS, EVAL_COLUMNS

__all__ = ["synthetic_run"]


def synthetic_run(config: dict, out: str | os.PathLike) -> dict:
    """A fast, deterministic stand-in for :func:`train_run` that writes the same files.

    The returns follow a noisy saturating learning curve seeded by ``seed``, up to the
    task's evaluation target, at a speed that depends on the arm (scheme, capacity, φ,
    frozen fraction: ``_arm_speed``), so that the figure scripts see arms that differ;
    lifetimes are all equal to the capacity except for ``per+cla`` with a frozen fraction
    below 1, whose lifetimes spread around N; ``per+cla`` runs get Fig. 4 boundary records
    swapped with probability 2K/N. Every run also writes a made-up ``diagnostics.csv`` in
    the layout of ``validation/diagnostic_run.py``. For testing the sweep machinery and the
    figure scripts without training (``run = "validation.synthetic_run:synthetic_run"``).
    Extra keys: ``synthetic_episode_length`` (default 50), ``synthetic_sleep`` (seconds
    per run).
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
    task = TASKS.get(str(config.get("task")))
    top = float(task.eval_target) if task is not None and task.eval_target else 1000.0
    speed = _arm_speed(config)
    episodes, t, ep = [], 0, 0
    while t < steps:
        length = min(ep_len, steps - t)
        t += length
        ep += 1
        mean = top * (1.0 - math.exp(-ep * speed / 20.0))
        ret = mean + float(rng.normal(0.0, 0.05 * top))
        episodes.append((ep, t, ret, length))
    eval_steps = [e for e in episodes if e[1] // eval_every > (e[1] - e[3]) // eval_every]
    if not eval_steps or eval_steps[-1][1] != steps:  # like train: always at the end
        eval_steps.append(episodes[-1])
    evals = []
    for _, s, _, _ in eval_steps:
        g = top * (1.0 - math.exp(-s * speed / (5.0 * eval_every)))
        g = min(top, max(0.0, g + float(rng.normal(0.0, 0.05 * top))))
        evals.append((s, g, 0.0, top))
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
    life = np.full(n_rec, capacity, dtype=np.int64)
    frozen = float(config.get("frozen_fraction", 0.2))
    if config.get("scheme") == "per+cla" and frozen < 1.0:  # CLA spreads the lifetimes
        spread = rng.exponential(capacity * (1.0 - frozen), n_rec) - capacity * (1.0 - frozen)
        life = np.maximum(1, capacity + spread.round()).astype(np.int64)
    arrays = {
        "lifetime": life,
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
    _write_diagnostics(out / "diagnostics.csv", config, steps, capacity, eval_every, rng)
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


def _arm_speed(config: dict) -> float:
    """A learning-speed factor in [0.6, 1.4] fixed by the arm, not by the seed."""
    key = "|".join(
        str(config.get(k))
        for k in ("task", "scheme", "capacity", "phi", "frozen_fraction", "ou_sigma", "tanh_c")
    )
    digest = hashlib.sha256(key.encode()).digest()
    return 0.6 + 0.8 * digest[0] / 255.0


def _write_diagnostics(
    path: Path, config: dict, steps: int, capacity: int, every: int, rng: np.random.Generator
) -> None:
    """Made-up rows in the layout of ``validation/diagnostic_run.py``'s diagnostics.csv."""
    from validation.diagnostic_run import DIAGNOSTIC_COLUMNS

    cla = config.get("scheme") == "per+cla"
    phi = float(config.get("phi", 1.0))
    rows = []
    for end in range(every, steps + every, every):
        age = capacity * (0.8 if cla else 0.5) * (1.0 + 0.05 * rng.normal())
        rows.append(dict(kind="batch", step=min(end, steps), count=every,
                         mean_sample_age=age, mean_buffer_age=age * 1.05,
                         lag1_autocorr=(0.2 if cla else 0.3) + 0.02 * rng.normal()))  # fmt: skip
    if cla:
        for k, t in enumerate(range(capacity, steps + 1, capacity)):
            stale = min(1.0, 0.02 * math.log(capacity) * (1.0 + rng.random()))
            row = dict(kind="segmentation", step=t, count=capacity,
                       stale_new=(1.0 - phi) * 0.1 * rng.random())  # fmt: skip
            if k:
                row.update(stale_boundaries=stale, stale_lists=min(1.0, 1.5 * stale))
            rows.append(row)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(DIAGNOSTIC_COLUMNS), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
