"""Benchmark of one DDPG update (refcla.agent.ddpg) against the matrix products it needs.

Shapes are those of the inverted double pendulum (observation 11, action 1), hidden layers
400 and 300, mini-batch K = 64, the action entering the critic at the second layer.

For each dtype (float64, float32) and each ``critic_for_actor`` mode:

* ``update``: microseconds per ``DDPG.update(batch, weights)`` (validation, both steps,
  optimiser steps, soft target updates, finiteness checks: everything);
* ``matmul``: microseconds per pass over the list of BLAS matrix products that one update
  needs (:func:`needed_products`, same shapes, same operand layouts, preallocated outputs),
  timed in the same repeats; its GFLOP/s is the machine's speed on exactly those shapes;
* ``FLOPs``: 2 m k n summed over the needed products (the few width-1 products that the
  update does in fused element-wise kernels are counted too; they are under 0.2 %);
* ``efficiency`` = FLOPs / update time / matmul GFLOP/s, the fraction of the time spent at
  BLAS speed on necessary work.

The benchmark first records the matrix products one update really performs and checks
that they are exactly the needed list (nothing redundant, such as a critic weight gradient
in the actor step). Variants alternate within each repeat; figures are medians over
repeats (the best repeat is reported too). Every figure is given in thread CPU time
(``time.thread_time_ns``: with ``OPENBLAS_NUM_THREADS=1`` all the work runs on the calling
thread, so CPU time excludes the time other processes hold the core on a shared machine)
and in wall-clock time; the load average before and after is recorded. Also: microseconds
per ``td_errors`` over 669 and 10,000 transitions and per ``act`` of one observation.

Usage::

    OPENBLAS_NUM_THREADS=1 python validation/benchmarks/update.py [--quick]

Writes ``results/update.json`` next to this file.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import collections  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import types  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import refcla.agent.ddpg as ddpg_mod  # noqa: E402
import refcla.agent.mlp as mlp_mod  # noqa: E402
from refcla.agent.ddpg import DDPG  # noqa: E402

HERE = Path(__file__).resolve().parent
OBS, ACT, HIDDEN, K = 11, 1, (400, 300), 64


def needed_products(k, obs, act, h1, h2, mode):
    """The matrix products ``(m, k, n, layout)`` of one update, layout ``"NN"`` for
    ``A @ B``, ``"TN"`` for ``A.T @ B`` (weight gradients) and ``"NT"`` for ``A @ B.T``
    (deltas), and the width-1 products done inside fused kernels (layout ``"kernel"``).
    Action at the critic's second layer; ``mode`` is ``critic_for_actor``."""
    p = []
    actor_fwd = [(k, obs, h1, "NN"), (k, h1, h2, "NN"), (k, h2, act, "NN")]
    critic_fwd = [(k, obs, h1, "NN"), (k, h1, h2, "NN"), (k, act, h2, "kernel"), (k, h2, 1, "NN")]
    # Eq. (3): mu'(s'), Q'(s', mu'(s')), Q(s, a)
    p += actor_fwd + critic_fwd + critic_fwd
    # Eq. (4): critic weight gradients (and deltas down to the first layer, not to s or a)
    p += [(h2, k, 1, "TN"), (k, 1, h2, "kernel"), (h1, k, h2, "TN"), (act, k, h2, "TN")]
    p += [(k, h2, h1, "NT"), (obs, k, h1, "TN")]
    # Eq. (5): mu(s), Q(s, mu(s)) (pre_update reuses relu(s W0 + b0) W1_h), dQ/da only
    p += actor_fwd
    if mode == "updated":
        p += critic_fwd
    else:
        p += [(k, act, h2, "kernel"), (k, h2, 1, "NN")]
    p += [(k, 1, h2, "kernel"), (k, h2, act, "NT")]
    # actor weight gradients, deltas down to the first layer (not to s)
    p += [(h2, k, act, "TN"), (k, act, h2, "kernel" if act == 1 else "NT")]
    p += [(h1, k, h2, "TN"), (k, h2, h1, "NT"), (obs, k, h1, "TN")]
    return p


def flops(products) -> int:
    return sum(2 * m * kk * n for m, kk, n, _ in products)


def record_products(agent, batch, weights):
    """The (m, k, n) of every np.matmul one update calls."""
    seen = []
    real = np.matmul

    def spy(a, b, out=None):
        seen.append((a.shape[0], a.shape[1], b.shape[1]))
        return real(a, b, out=out)

    class Proxy:
        def __getattr__(self, name):
            return spy if name == "matmul" else getattr(np, name)

    saved = mlp_mod.np, ddpg_mod.np
    mlp_mod.np = ddpg_mod.np = Proxy()
    try:
        agent.update(batch, weights)
    finally:
        mlp_mod.np, ddpg_mod.np = saved
    return seen


def reference_pass(products, dtype, rng):
    """A closure running the BLAS products of ``products`` with preallocated operands."""
    calls = []
    for m, kk, n, layout in products:
        if layout == "kernel":
            continue
        if layout == "NN":
            a = rng.standard_normal((m, kk)).astype(dtype)
            b = rng.standard_normal((kk, n)).astype(dtype)
        elif layout == "TN":  # weight gradient h.T @ g, h of shape (kk, m)
            a = rng.standard_normal((kk, m)).astype(dtype).T
            b = rng.standard_normal((kk, n)).astype(dtype)
        else:  # "NT": delta g @ W.T, W of shape (n, kk)
            a = rng.standard_normal((m, kk)).astype(dtype)
            b = rng.standard_normal((n, kk)).astype(dtype).T
        calls.append((a, b, np.empty((m, n), dtype)))
    matmul = np.matmul

    def run():
        for a, b, out in calls:
            matmul(a, b, out=out)

    return run


def make_batch(rng, k, dtype):
    return types.SimpleNamespace(
        obs=rng.standard_normal((k, OBS)).astype(dtype),
        act=rng.uniform(-1, 1, (k, ACT)).astype(dtype),
        rew=rng.standard_normal(k).astype(dtype),
        next_obs=rng.standard_normal((k, OBS)).astype(dtype),
        done=rng.random(k) < 0.05,
    )


def per_call_us(fn, n) -> tuple[float, float]:
    """Mean (wall, thread CPU) microseconds per call over ``n`` calls."""
    w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
    for _ in range(n):
        fn()
    c1, w1 = time.thread_time_ns(), time.perf_counter_ns()
    return (w1 - w0) / n / 1e3, (c1 - c0) / n / 1e3


def summarise(t_upd, t_ref, fl, fl_blas):
    """Medians over repeats of one clock's per-repeat figures (and the best repeat)."""
    gflops = [fl_blas / t / 1e3 for t in t_ref]
    eff = [fl / tu / 1e3 / g for tu, g in zip(t_upd, gflops, strict=True)]
    best = min(range(len(t_upd)), key=lambda i: t_upd[i])
    return {
        "update_us": statistics.median(t_upd),
        "matmul_us": statistics.median(t_ref),
        "matmul_gflops": statistics.median(gflops),
        "efficiency": statistics.median(eff),
        "other_us": statistics.median(tu - tr for tu, tr in zip(t_upd, t_ref, strict=True)),
        "update_us_best": t_upd[best],
        "efficiency_of_best": eff[best],
        "repeats_update_us": t_upd,
        "repeats_matmul_us": t_ref,
    }


def bench_update(dtype, mode, repeats, n):
    rng = np.random.default_rng(0)
    agent = DDPG(
        OBS, ACT, 1.0, np.random.default_rng(1), hidden=HIDDEN, dtype=dtype, critic_for_actor=mode
    )
    batch = make_batch(rng, K, dtype)
    weights = rng.uniform(0.1, 1.0, K).astype(dtype)
    products = needed_products(K, OBS, ACT, *HIDDEN, mode)
    done = collections.Counter(record_products(agent, batch, weights))
    need = collections.Counter((m, kk, n_) for m, kk, n_, lay in products if lay != "kernel")
    if done != need:
        raise SystemExit(f"update does other products than needed: {done - need} / {need - done}")
    ref = reference_pass(products, dtype, rng)

    def upd():
        agent.update(batch, weights)

    for _ in range(max(3, n // 10)):
        upd()
        ref()
    runs = {"wall": ([], []), "cpu": ([], [])}
    for _ in range(repeats):  # alternate: both see the same machine load
        for which, fn in ((0, upd), (1, ref)):
            wall, cpu = per_call_us(fn, n)
            runs["wall"][which].append(wall)
            runs["cpu"][which].append(cpu)
    fl = flops(products)
    fl_blas = flops([p for p in products if p[3] != "kernel"])
    out = {
        "dtype": np.dtype(dtype).name,
        "critic_for_actor": mode,
        "flops_per_update": fl,
        "blas_flops_per_update": fl_blas,
    }
    for clock, (t_upd, t_ref) in runs.items():
        out[clock] = summarise(t_upd, t_ref, fl, fl_blas)
    return out


def bench_inference(dtype, repeats):
    rng = np.random.default_rng(2)
    agent = DDPG(OBS, ACT, 1.0, np.random.default_rng(1), hidden=HIDDEN, dtype=dtype)
    out = {"dtype": np.dtype(dtype).name}
    needed_per_row = 3 * flops([(1, OBS, HIDDEN[0], "NN"), (1, HIDDEN[0], HIDDEN[1], "NN")])
    for n_tr, calls in ((669, 20), (10_000, 3)):
        b = make_batch(rng, n_tr, dtype)
        args = (b.obs, b.act, b.rew, b.next_obs, b.done)
        agent.td_errors(*args)
        ts = [per_call_us(lambda a=args: agent.td_errors(*a), calls) for _ in range(repeats)]
        for i, clock in enumerate(("wall", "cpu")):
            t = statistics.median(x[i] for x in ts)
            out[f"td_errors_{n_tr}_us_{clock}"] = t
            out[f"td_errors_{n_tr}_gflops_{clock}"] = n_tr * needed_per_row / t / 1e3
    obs = rng.standard_normal(OBS).astype(dtype)
    agent.act(obs)
    ts = [per_call_us(lambda: agent.act(obs), 2000) for _ in range(repeats)]
    for i, clock in enumerate(("wall", "cpu")):
        out[f"act_one_us_{clock}"] = statistics.median(x[i] for x in ts)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few, short repeats (smoke test)")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--updates", type=int, default=None, help="updates per repeat")
    args = ap.parse_args()
    repeats = args.repeats or (3 if args.quick else 11)
    n = args.updates or (20 if args.quick else 200)

    load_before = os.getloadavg()
    rows = [
        bench_update(dtype, mode, repeats, n)
        for dtype in (np.float64, np.float32)
        for mode in ("updated", "pre_update")
    ]
    inference = [bench_inference(dtype, repeats) for dtype in (np.float64, np.float32)]
    load_after = os.getloadavg()

    print(
        f"DDPG update, IDP shapes (obs {OBS}, act {ACT}, hidden {HIDDEN}, K={K}); "
        f"median of {repeats} x {n} updates; "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}; 1-min load average "
        f"{load_before[0]:.2f} before, {load_after[0]:.2f} after ({os.cpu_count()} CPUs)"
    )
    for clock, label in (("cpu", "thread CPU time"), ("wall", "wall-clock time")):
        print(f"\n{label}:")
        print(
            f"{'dtype':9s}{'critic_for_actor':>18s}{'update us':>11s}{'matmul us':>11s}"
            f"{'GFLOP/s':>9s}{'MFLOP':>8s}{'effic.':>8s}{'other us':>10s}{'best us':>9s}"
            f"{'(effic.)':>9s}"
        )
        for row in rows:
            r = row[clock]
            print(
                f"{row['dtype']:9s}{row['critic_for_actor']:>18s}{r['update_us']:11.0f}"
                f"{r['matmul_us']:11.0f}{r['matmul_gflops']:9.1f}"
                f"{row['flops_per_update'] / 1e6:8.1f}{100 * r['efficiency']:7.1f}%"
                f"{r['other_us']:10.0f}{r['update_us_best']:9.0f}"
                f"{100 * r['efficiency_of_best']:8.1f}%"
            )
    print()
    print(
        f"{'dtype':9s}{'clock':>6s}{'td_errors 669 us':>18s}{'td_errors 10k us':>18s}"
        f"{'act(1 obs) us':>15s}"
    )
    for r in inference:
        for clock in ("cpu", "wall"):
            print(
                f"{r['dtype']:9s}{clock:>6s}{r[f'td_errors_669_us_{clock}']:18.0f}"
                f"{r[f'td_errors_10000_us_{clock}']:18.0f}{r[f'act_one_us_{clock}']:15.1f}"
            )

    result = {
        "benchmark": "update",
        "shapes": {"obs": OBS, "act": ACT, "hidden": list(HIDDEN), "batch": K},
        "repeats": repeats,
        "updates_per_repeat": n,
        "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "load_average_before": load_before,
        "load_average_after": load_after,
        "cpu_count": os.cpu_count(),
        "rows": rows,
        "inference": inference,
        "versions": {"python": platform.python_version(), "numpy": np.__version__},
        "machine": platform.machine(),
    }
    out = HERE / "results" / "update.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {out.relative_to(HERE.parent.parent)}")


if __name__ == "__main__":
    main()
