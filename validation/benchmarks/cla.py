"""Benchmark of classification and swap (CLA): the Alg. 3 kernel, Alg. 2 and the buffer.

Targets (issue 3): the swap kernel ``classification_swap`` takes <= 2 us per K = 64
mini-batch at N = 10^3, and the segmentation (sort and bookkeeping, without network
inference), amortised over the N steps between two segmentations, <= 1 us per step. The
training loop with ``per+cla`` must cost <= 1.05x the loop with ``per`` per step.

Measured, at N in {10^3, 10^4, 10^5} (IDP record shape: obs 11, act 1; S = 16, C = 1,
f = 0.2, K = 64):

* ``swap call``: one Python call of the kernel per mini-batch (Numba dispatch of its 13
  arguments included, about 0.65 us), κ advancing by one per batch as in training;
* ``swap body``: the same batches run by a compiled driver loop (no dispatch), i.e. the
  kernel's own work;
* ``segmentation``: the Alg. 2 kernel per call, and ``ClassifiedReplay.segment`` per
  call with a ``td_fn`` that returns precomputed TD errors (gather of the n
  transitions, stored priorities, sort, lists), both also divided by N;
* ``update``: ``update_priorities`` of ``PrioritizedReplay`` and of a segmented
  ``ClassifiedReplay`` (priorities, Alg. 3, swaps applied to rows, trees and lifetimes,
  Fig. 4 record), per mini-batch, blocks alternating;
* ``training step``: if ``refcla.agent.ddpg`` is importable, one ``DDPG.update`` at K = 64 with
  the paper's 400-300 networks and ``td_errors`` over N rows, to put the CLA cost beside
  a training step: ratio = (per step + CLA extra) / (per step), where per step = DDPG
  update + PER sample + PER update, and CLA extra = update difference + segment / N +
  N TD inferences / N.

The statistic is the median over repeats (51 by default) of the mean time per operation
in a block of 200 operations (20 for ``update``, with 10 times the repeats), so that a
block the scheduler interrupts on a shared machine is an outlier and not the median; the
JSON also keeps the minimum for the swap kernel and the load averages.

Usage::

    OPENBLAS_NUM_THREADS=1 python validation/benchmarks/cla.py [--quick]

Writes ``results/cla.json`` next to this file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
from numba import njit

from refcla.replay import cla
from refcla.replay.cla import ClassifiedReplay
from refcla.replay.per import PrioritizedReplay

OBS_DIM, ACT_DIM, K, S, C, F_FRAC = 11, 1, 64, 16, 1.0, 0.2
SUB = 20  # calls per timed block of update_priorities
HERE = Path(__file__).resolve().parent


def _median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


def _load() -> list[float] | None:
    """1, 5 and 15 minute load averages (the machine is shared), if the OS reports them."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


@njit(cache=True)
def _drive(addresses, td, lb, starts, lengths, list_addr, s_ptr, frozen, out, occupant, tally):
    """Run the kernel over every batch in compiled code (κ = batch index mod N)."""
    N = list_addr.shape[0]
    total = 0
    for b in range(addresses.shape[0]):
        n, _, _ = cla.classification_swap(
            addresses[b], td[b], lb, starts, lengths, list_addr, s_ptr, b % N, frozen,
            (b + frozen) % N, out, occupant, tally,
        )  # fmt: skip
        total += n
    return total


def bench_kernels(n: int, repeats: int, block: int, rng: np.random.Generator) -> dict:
    values = rng.exponential(size=n)
    ranks = cla.segment_ranks(n, S, C)
    seg_t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, lb, lengths, starts, list_addr = cla.segmentation(values, n, 0, ranks, S)
        seg_t.append(time.perf_counter() - t0)
    frozen = cla.n_frozen(n, F_FRAC)
    addresses = rng.integers(0, n, size=(block, K)).astype(np.int64)
    td = rng.exponential(size=(block, K))
    s_ptr = np.zeros(S, dtype=np.int64)
    out = np.zeros((8, K), dtype=np.int64)
    occupant = np.full(n, -1, dtype=np.int64)
    tally = np.zeros(4, dtype=np.int64)
    swap = cla.classification_swap
    args = (lb, starts, lengths, list_addr, s_ptr)
    swap(addresses[0], td[0], *args, 0, frozen, 0, out, occupant, tally)
    _drive(addresses[:2], td[:2], *args, frozen, out, occupant, tally)
    # One argument tuple per batch, built beforehand: the timed loop is the calls alone,
    # as ClassifiedReplay makes them with the arrays it already holds.
    calls = [
        (addresses[b].copy(), td[b].copy(), *args, b % n, frozen, (b + frozen) % n, out, occupant,
         tally)
        for b in range(block)
    ]  # fmt: skip
    call_t, body_t, swaps = [], [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for c in calls:
            swap(*c)
        call_t.append((time.perf_counter() - t0) / block)
        t0 = time.perf_counter()
        swaps = _drive(addresses, td, *args, frozen, out, occupant, tally)
        body_t.append((time.perf_counter() - t0) / block)
    return {
        "N": n,
        "swap_call_us": _median_us(call_t),
        "swap_body_us": _median_us(body_t),
        "swap_call_us_all": [t * 1e6 for t in call_t],
        "swap_call_us_min": min(call_t) * 1e6,
        "swap_body_us_min": min(body_t) * 1e6,
        "swaps_per_batch": swaps / block,
        "segmentation_kernel_us": _median_us(seg_t),
        "segmentation_kernel_us_per_step": _median_us(seg_t) / n,
    }


def _filled(cls, n: int, rng: np.random.Generator, **kw):
    buf = cls(n, OBS_DIM, ACT_DIM, **kw)
    obs = rng.normal(size=(n, OBS_DIM))
    act = rng.normal(size=(n, ACT_DIM))
    rew = rng.normal(size=n)
    for i in range(n):
        buf.add(obs[i], act[i], rew[i], obs[(i + 1) % n], False)
    for s in range(0, n, 4096):
        idx = np.arange(s, min(n, s + 4096), dtype=np.int64)
        buf.update_priorities(idx, rng.normal(size=idx.size))
    return buf


def bench_buffers(n: int, repeats: int, block: int, rng: np.random.Generator) -> dict:
    per = _filled(PrioritizedReplay, n, rng)
    cla_buf = _filled(ClassifiedReplay, n, rng, n_segments=S, tanh_c=C, frozen_fraction=F_FRAC)
    fresh = rng.exponential(size=cla_buf.n_fresh)

    def td_fn(obs, act, rew, next_obs, done):
        return fresh

    seg_t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cla_buf.segment(td_fn)
        seg_t.append(time.perf_counter() - t0)
    g_per, g_cla = np.random.default_rng(1), np.random.default_rng(1)
    batches_per = [per.sample(K, g_per, 0.4).indices for _ in range(block)]
    batches_cla = [cla_buf.sample(K, g_cla, 0.4).indices for _ in range(block)]
    tds = rng.normal(size=(block, K))
    per.update_priorities(batches_per[0], tds[0])
    cla_buf.update_priorities(batches_cla[0], tds[0])
    # Blocks of SUB calls (a few hundred microseconds): a block that the scheduler
    # interrupts (milliseconds on a shared machine) is then an outlier, not the median.
    t_per, t_cla, t_cyc_per, t_cyc_cla = [], [], [], []
    cycle_rngs = (np.random.default_rng(2), np.random.default_rng(2))
    for r in range(repeats * (block // SUB)):
        part = range((r * SUB) % block, (r * SUB) % block + SUB)
        for buf, idxs, out in ((per, batches_per, t_per), (cla_buf, batches_cla, t_cla)):
            t0 = time.perf_counter()
            for b in part:
                buf.update_priorities(idxs[b], tds[b])
            out.append((time.perf_counter() - t0) / SUB)
        for buf, out, gb in zip((per, cla_buf), (t_cyc_per, t_cyc_cla), cycle_rngs, strict=True):
            t0 = time.perf_counter()
            for b in part:
                buf.update_priorities(buf.sample(K, gb, 0.4).indices, tds[b])
            out.append((time.perf_counter() - t0) / SUB)
    return {
        "N": n,
        "segment_us": _median_us(seg_t),
        "segment_us_per_step": _median_us(seg_t) / n,
        "update_per_us": _median_us(t_per),
        "update_cla_us": _median_us(t_cla),
        "update_ratio": statistics.median(t_cla) / statistics.median(t_per),
        "cycle_per_us": _median_us(t_cyc_per),
        "cycle_cla_us": _median_us(t_cyc_cla),
        "counters": cla_buf.counters,
    }


def bench_training_step(ns: list[int], repeats: int, rng: np.random.Generator) -> dict | None:
    try:
        from refcla.agent.ddpg import DDPG
    except ImportError:
        return None
    agent = DDPG(OBS_DIM, ACT_DIM, 1.0, np.random.default_rng(0))
    per = _filled(PrioritizedReplay, 1000, rng)
    g = np.random.default_rng(3)
    batch = per.sample(K, g, 0.4)
    agent.update(batch, batch.weights)
    upd = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(20):
            agent.update(batch, batch.weights)
        upd.append((time.perf_counter() - t0) / 20)
    infer = {}
    for n in ns:
        buf = _filled(PrioritizedReplay, n, rng)
        b = buf.get(np.arange(n))
        agent.td_errors(b.obs, b.act, b.rew, b.next_obs, b.done)
        ts = []
        for _ in range(max(3, repeats // 2)):
            t0 = time.perf_counter()
            agent.td_errors(b.obs, b.act, b.rew, b.next_obs, b.done)
            ts.append(time.perf_counter() - t0)
        infer[n] = _median_us(ts) / n
    return {"ddpg_update_us": _median_us(upd), "td_inference_us_per_row": infer}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--repeats", type=int, default=None)
    args = ap.parse_args()
    # Short blocks, many repeats: on a shared machine the median block is then one that
    # ran without being preempted.
    repeats = args.repeats or (11 if args.quick else 51)
    block = 200
    sizes = [10**3, 10**4, 10**5]
    rng = np.random.default_rng(0)
    load_start = _load()
    print(f"CLA, K = {K}, S = {S}, C = {C}, f = {F_FRAC}, obs {OBS_DIM}, act {ACT_DIM}")
    print(
        f"{'N':>8} | {'swap call':>9} {'swap body':>9} | {'seg kernel':>10} {'/step':>7}"
        f" {'segment()':>10} {'/step':>7} | {'upd per':>8} {'upd cla':>8} {'ratio':>5}"
        f" | {'cyc per':>8} {'cyc cla':>8}"
    )
    rows = []
    for n in sizes:
        k = bench_kernels(n, repeats, block, rng)
        b = bench_buffers(n, repeats, block, rng)
        row = k | b
        rows.append(row)
        print(
            f"{n:>8,d} | {k['swap_call_us']:7.2f}us {k['swap_body_us']:7.2f}us |"
            f" {k['segmentation_kernel_us']:8.0f}us {k['segmentation_kernel_us_per_step']:5.3f}us"
            f" {b['segment_us']:8.0f}us {b['segment_us_per_step']:5.3f}us |"
            f" {b['update_per_us']:6.2f}us {b['update_cla_us']:6.2f}us {b['update_ratio']:5.2f}"
            f" | {b['cycle_per_us']:6.2f}us {b['cycle_cla_us']:6.2f}us",
            flush=True,
        )
    train = bench_training_step(sizes, repeats, rng)
    if train is not None:
        print(f"DDPG update (400-300, K = {K}): {train['ddpg_update_us']:.0f} us")
        for row in rows:
            n = row["N"]
            per_step = train["ddpg_update_us"] + row["cycle_per_us"]
            extra = (
                (row["cycle_cla_us"] - row["cycle_per_us"])
                + row["segment_us_per_step"]
                + train["td_inference_us_per_row"][n]
            )
            row["training_step_ratio"] = (per_step + extra) / per_step
            row["training_step_extra_us"] = extra
            print(
                f"  N = {n:>7,d}: per step {per_step:.0f} us, CLA extra {extra:.2f} us"
                f" (TD inference {train['td_inference_us_per_row'][n]:.2f} us/step),"
                f" ratio {row['training_step_ratio']:.4f}"
            )
    import numba

    result = {
        "benchmark": "CLA: Alg. 3 swap kernel, Alg. 2 segmentation, update_priorities",
        "shape": {"obs": OBS_DIM, "act": ACT_DIM, "K": K, "S": S, "C": C, "f": F_FRAC},
        "statistic": (
            f"median over repeats of the mean per operation in a block: {repeats} x {block}"
            f" (update_priorities: {repeats * (block // SUB)} x {SUB})"
        ),
        "targets": {
            "swap_call_us_at_1e3": 2.0,
            "segmentation_us_per_step": 1.0,
            "training_step_ratio": 1.05,
        },  # fmt: skip
        "rows": rows,
        "training": train,
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": numba.__version__,
        },
        "machine": platform.machine(),
        "load_average": {"start": load_start, "end": _load()},
    }
    print(f"load average (1, 5, 15 min): start {load_start}, end {result['load_average']['end']}")
    out = HERE / "results" / "cla.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print(f"wrote {out.relative_to(HERE.parent.parent)}")


if __name__ == "__main__":
    main()
