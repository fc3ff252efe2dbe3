"""Cost of one training step (Alg. 1 l. 9–23) against its two unavoidable parts.

For each scheme, a :class:`refcla.run.train.Trainer` on the inverted double pendulum
(N = 669, K = 64, the paper's networks) is warmed up, then timed over blocks of
training steps through ``Trainer._run_episode`` (no evaluation, no checkpoint). The
reference is the bare work every step must do: one ``DDPG.update`` on a sampled batch
plus one ``env.step``. Blocks of the variants alternate so they see the same machine load;
each figure is the median over repeats of the mean thread-CPU µs per step in a block.

Two diagnostics run on separate trainers: a training step with the DDPG update replaced
by random TD errors (what a step costs besides the update, whatever the BLAS), and
``env.step`` alone.

    OPENBLAS_NUM_THREADS=1 python validation/benchmarks/train_step.py [--repeats 7 --block 300]

Targets (issue 5): per+cla ≤ 1.10 × (update + env.step), and per+cla ≤ 1.05 × per.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from refcla.envs.tasks import TASKS
from refcla.run.train import TrainConfig, Trainer

#: The paper's IDP buffer size (Fig. 5, Table I).
N = TASKS["inverted_double_pendulum"].default_capacity


def _clock() -> float:
    # Thread CPU time: with one BLAS thread all the work runs on this thread, and time in
    # which the core ran other processes (the machine is shared) is not counted.
    return time.thread_time()


RESULTS = Path(__file__).with_name("results") / "train_step.json"


def _trainer(scheme: str, warm: int, dtype: str) -> Trainer:
    cfg = TrainConfig(
        task="inverted_double_pendulum",
        scheme=scheme,
        capacity=N,
        steps=10**9,
        warmup=warm,
        eval_every=10**9,
        checkpoint_every=0,
        dtype=dtype,
    )
    tr = Trainer(cfg)
    while tr.t < warm + 2 * N:  # past warm-up and two segmentations
        tr._run_episode(warm + 2 * N)
    return tr


def _time_training(tr: Trainer, block: int) -> float:
    stop = tr.t + block
    t0 = _clock()
    while tr.t < stop:
        tr._run_episode(stop)
    return (_clock() - t0) / block * 1e6


def _time_bare(tr: Trainer, block: int, rng: np.random.Generator) -> float:
    env, agent = tr.env, tr.agent
    bound = tr.spec.action_bound
    batch = tr.replay.sample(64, rng, 0.4)
    ts = env.reset()
    t0 = _clock()
    for _ in range(block):
        agent.update(batch, batch.weights)
        ts = env.step(rng.uniform(-bound, bound, size=1))
        if ts.last():
            ts = env.reset()
    return (_clock() - t0) / block * 1e6


def _time_without_update(tr: Trainer, block: int) -> float:
    """A training block with ``DDPG.update`` replaced by random TD errors: everything a
    step does besides the update (acting, noise, env.step, the replay and CLA work, the
    bookkeeping). Run on its own trainer, whose agent then never learns."""
    rng = np.random.default_rng(1)
    real = tr.agent.update
    tr.agent.update = lambda batch, weights: np.abs(rng.standard_normal(len(weights)))
    try:
        return _time_training(tr, block)
    finally:
        tr.agent.update = real


def _time_env(tr: Trainer, block: int) -> float:
    env = tr.env
    zero = np.zeros(tr.spec.act_dim)
    env.reset()
    t0 = _clock()
    for _ in range(block):
        if env.step(zero).last():
            env.reset()
    return (_clock() - t0) / block * 1e6


def main() -> None:
    """Run the benchmark, print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--block", type=int, default=300)
    ap.add_argument("--dtype", default="float64", choices=("float64", "float32"))
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    trainers = {s: _trainer(s, 1000, args.dtype) for s in ("per", "per+cla")}
    variants = ("per", "per+cla", "bare", "per without update", "per+cla without update")
    times: dict[str, list[float]] = {k: [] for k in (*variants, "env.step")}
    for _ in range(args.repeats):
        times["per"].append(_time_training(trainers["per"], args.block))
        times["per+cla"].append(_time_training(trainers["per+cla"], args.block))
        times["bare"].append(_time_bare(trainers["per"], args.block, rng))
    stubs = {s: _trainer(s, 1000, args.dtype) for s in ("per", "per+cla")}
    for _ in range(args.repeats):
        for s in ("per", "per+cla"):
            times[f"{s} without update"].append(_time_without_update(stubs[s], args.block))
        times["env.step"].append(_time_env(stubs["per"], args.block))
    med = {k: statistics.median(v) for k, v in times.items()}
    ratio_cla_per = statistics.median(
        [c / p for c, p in zip(times["per+cla"], times["per"], strict=True)]
    )
    ratio_cla_bare = statistics.median(
        [c / b for c, b in zip(times["per+cla"], times["bare"], strict=True)]
    )
    print(f"IDP, N = 669, K = 64, {args.dtype}, {args.repeats} x {args.block} steps")
    print(f"{'variant':<28}{'µs/step':>10}")
    for k, label in (
        ("bare", "update + env.step"),
        ("per", "training step, per"),
        ("per+cla", "training step, per+cla"),
        ("env.step", "env.step alone"),
        ("per without update", "per step without update"),
        ("per+cla without update", "per+cla step without update"),
    ):
        print(f"{label:<28}{med[k]:>10.0f}")
    print(f"per+cla / (update + env.step) = {ratio_cla_bare:.3f}   (target <= 1.10)")
    print(f"per+cla / per                 = {ratio_cla_per:.3f}   (target <= 1.05)")
    extra = {s: med[f"{s} without update"] - med["env.step"] for s in ("per", "per+cla")}
    for s, v in extra.items():
        print(f"{s}: {v:.0f} µs per step beyond update + env.step ({v / med['bare']:.1%} of it)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "dtype": args.dtype,
                "repeats": args.repeats,
                "block": args.block,
                "median_us": med,
                "samples_us": times,
                "ratio_cla_over_bare": ratio_cla_bare,
                "ratio_cla_over_per": ratio_cla_per,
                "extra_beyond_update_and_env_us": extra,
                "load_average": os.getloadavg(),
            },
            indent=2,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
