"""Benchmark of one PER cycle: refcla.replay.per.PrioritizedReplay against cpprb.

One cycle (issue 2) is what a training step asks of the buffer:

1. sample K = 64 transitions (stratified, with IS weights, Eq. (8)) and gather s, a, r,
   s', done at the inverted-double-pendulum record shape (obs 11, act 1);
2. update the 64 priorities with new TD errors.

For each capacity N the buffer is filled with N random transitions, every priority is
set once from random TD errors (so that the tree is not flat), and then blocks of cycles
are timed. refcla and cpprb blocks alternate, so both see the same machine load. The
table reports the median over the repeats of the mean time per cycle in a block.

Start-up: the time of the first ``sample`` call in a fresh process, cold (empty Numba
cache: every kernel compiles) and warm (a second process that loads the cache).

Usage::

    OPENBLAS_NUM_THREADS=1 python validation/benchmarks/replay.py [--quick]

Writes ``results/replay.json`` next to this file.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OBS_DIM, ACT_DIM, K = 11, 1, 64
ALPHA, EPS, BETA = 0.6, 1e-6, 0.4
HERE = Path(__file__).resolve().parent


def _fill_refcla(n: int, rng: np.random.Generator, track_lifetimes: bool = False):
    from refcla.replay.per import PrioritizedReplay

    buf = PrioritizedReplay(
        n, OBS_DIM, ACT_DIM, alpha=ALPHA, epsilon=EPS, track_lifetimes=track_lifetimes
    )
    obs = rng.normal(size=(n, OBS_DIM))
    act = rng.normal(size=(n, ACT_DIM))
    rew = rng.normal(size=n)
    nxt = rng.normal(size=(n, OBS_DIM))
    for i in range(n):
        buf.add(obs[i], act[i], rew[i], nxt[i], False)
    for s in range(0, n, 4096):
        idx = np.arange(s, min(n, s + 4096), dtype=np.int64)
        buf.update_priorities(idx, rng.normal(size=idx.size))
    return buf


def _fill_cpprb(n: int, rng: np.random.Generator):
    import cpprb

    env = {
        "obs": {"shape": OBS_DIM},
        "act": {"shape": ACT_DIM},
        "rew": {},
        "next_obs": {"shape": OBS_DIM},
        "done": {},
    }
    buf = cpprb.PrioritizedReplayBuffer(n, env, alpha=ALPHA, eps=EPS)
    for s in range(0, n, 4096):
        m = min(n, s + 4096) - s
        buf.add(
            obs=rng.normal(size=(m, OBS_DIM)),
            act=rng.normal(size=(m, ACT_DIM)),
            rew=rng.normal(size=m),
            next_obs=rng.normal(size=(m, OBS_DIM)),
            done=np.zeros(m),
        )
    for s in range(0, n, 4096):
        idx = np.arange(s, min(n, s + 4096))
        buf.update_priorities(idx, np.abs(rng.normal(size=idx.size)))
    return buf


def _time_block(cycle, tds: np.ndarray) -> float:
    """Mean seconds per cycle over one block (one TD-error row per cycle)."""
    t0 = time.perf_counter()
    for td in tds:
        cycle(td)
    return (time.perf_counter() - t0) / tds.shape[0]


def bench_cycles(sizes: list[int], repeats: int, block: int, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    try:
        import cpprb  # noqa: F401

        have_cpprb = True
    except ImportError:
        have_cpprb = False
    rows = []
    for n in sizes:
        ours = _fill_refcla(n, rng)
        sample_rng = np.random.default_rng(seed + 1)

        def cycle_ours(td, buf=ours, g=sample_rng):
            b = buf.sample(K, g, BETA)
            buf.update_priorities(b.indices, td)

        theirs = _fill_cpprb(n, rng) if have_cpprb else None

        def cycle_cpprb(td, buf=theirs):
            s = buf.sample(K, beta=BETA)
            buf.update_priorities(s["indexes"], td)

        tds = np.abs(rng.normal(size=(block, K)))
        cycle_ours(tds[0])  # compile / warm up
        if have_cpprb:
            cycle_cpprb(tds[0])
        t_ours, t_cpprb = [], []
        for _ in range(repeats):
            t_ours.append(_time_block(cycle_ours, tds))
            if have_cpprb:
                t_cpprb.append(_time_block(cycle_cpprb, tds))
        row = {
            "N": n,
            "refcla_us": statistics.median(t_ours) * 1e6,
            "refcla_us_min": min(t_ours) * 1e6,
            "refcla_us_all": [t * 1e6 for t in t_ours],
        }
        if have_cpprb:
            row["cpprb_us"] = statistics.median(t_cpprb) * 1e6
            row["cpprb_us_min"] = min(t_cpprb) * 1e6
            row["speedup_of_minima"] = row["cpprb_us_min"] / row["refcla_us_min"]
            row["cpprb_us_all"] = [t * 1e6 for t in t_cpprb]
            row["speedup"] = row["cpprb_us"] / row["refcla_us"]
        rows.append(row)
        print(_format_row(row), flush=True)
    return rows


def _nothing_kernels():
    """Numba functions that do nothing, with the arity of the sample and update kernels."""
    from numba import njit

    @njit
    def nothing19(a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p, q, r, s):
        return 0

    @njit
    def nothing11(a, b, c, d, e, f, g, h, i, j, k):
        return 0

    return nothing19, nothing11


def _compiled_cycles():
    """A Numba loop running the sample and update kernels back to back over a block: the
    compiled work of the cycle, in the cycle's own cache state, with no Python in it."""
    from numba import njit

    from refcla.replay.per import replay_sample, replay_update

    @njit
    def cycles(sums, mins, size, uniforms, beta, glob, obs, act, rew, nxt, done,
               idx, w, prob, o_obs, o_act, o_rew, o_nxt, o_done,
               p, max_p, alpha, eps, m_max, n_filled, tds):  # fmt: skip
        for i in range(uniforms.shape[0]):
            replay_sample(sums, mins, size, uniforms[i], beta, glob, obs, act, rew, nxt, done,
                          idx, w, prob, o_obs, o_act, o_rew, o_nxt, o_done)  # fmt: skip
            replay_update(sums, mins, size, p, max_p, alpha, eps, m_max, n_filled, idx, tds[i])
        return 0

    return cycles


def _parts(buf, g, uniforms, batches, tds):
    """The pieces of one cycle, each a function that runs them over the whole block."""
    from refcla.replay.per import replay_sample, replay_update

    nothing19, nothing11 = _nothing_kernels()
    cycles = _compiled_cycles()
    out = buf._draw(uniforms[0], BETA)
    outs = (out.indices, out.weights, out.probabilities, out.obs, out.act, out.rew)
    outs = outs + (out.next_obs, out.done)
    pre, store, upd = buf._sample_args, buf._store, buf._update_args
    cycle_args = (*pre, uniforms, BETA, False, *store, *outs, *upd[3:], buf.size, tds)
    row_obs, row_act = np.full(OBS_DIM, 0.25), np.full(ACT_DIM, -0.5)
    block = uniforms.shape[0]

    def alloc(i):
        e = np.empty
        return (
            e(K, np.int64),
            e(K),
            e(K),
            e((K, OBS_DIM)),
            e((K, ACT_DIM)),
            e(K),
            e((K, OBS_DIM)),
            e(K, np.bool_),
        )

    def each(f):
        def run():
            for i in range(block):
                f(i)

        return run

    return {
        "compiled cycle": lambda: cycles(*cycle_args),
        "rng.random(64)": each(lambda i: g.random(K)),
        "8 output arrays": each(alloc),
        "dispatch, 19 args": each(
            lambda i: nothing19(*pre, uniforms[i], BETA, False, *store, *outs)
        ),
        "sample kernel": each(
            lambda i: replay_sample(*pre, uniforms[i], BETA, False, *store, *outs)
        ),
        "sample()": each(lambda i: buf.sample(K, g, BETA)),
        "dispatch, 11 args": each(lambda i: nothing11(*upd, buf.size, batches[i].indices, tds[i])),
        "update kernel": each(lambda i: replay_update(*upd, buf.size, batches[i].indices, tds[i])),
        "update_priorities()": each(lambda i: buf.update_priorities(batches[i].indices, tds[i])),
        "add()": each(lambda i: buf.add(row_obs, row_act, 0.5, row_obs, False)),
    }


def bench_breakdown(sizes: list[int], repeats: int, block: int = 2000, seed: int = 0) -> list[dict]:
    """Where one refcla cycle spends its time: the parts timed one by one (median µs).

    ``dispatch`` is a Numba function that does nothing, called with the same arguments as
    the kernel: the cost of crossing from Python into compiled code. ``compiled cycle``
    runs both kernels from a Numba loop (:func:`_compiled_cycles`).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for n in sizes:
        buf = _fill_refcla(n, rng, track_lifetimes=True)  # the default buffer
        g = np.random.default_rng(seed + 1)
        uniforms = rng.random((block, K))
        tds = np.abs(rng.normal(size=(block, K)))
        batches = [buf.sample(K, g, BETA) for _ in range(block)]
        row = {"N": n}
        for name, run in _parts(buf, g, uniforms, batches, tds).items():
            run()  # compile, warm
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                run()
                times.append((time.perf_counter() - t0) / block * 1e6)
            row[name] = statistics.median(times)
        rows.append(row)
        print(f"N = {n:>8,d}   " + "   ".join(f"{k} {v:.2f}" for k, v in row.items() if k != "N"))
    return rows


def floor_against_target(breakdown: list[dict], cycles: list[dict], target: float = 5.0):
    """The part of a cycle that no Python-side change can remove, against the 5x budget.

    floor = compiled cycle (the sample and update kernels run back to back from a Numba
    loop, in the cache state of a real cycle) + rng.random(64) + the 8 fresh output
    arrays: the compiled work itself, the Generator draw the API takes as input, and a
    batch that aliases no other. budget = cpprb / 5.
    """
    by_n = {row["N"]: row for row in cycles}
    out = []
    for part in breakdown:
        work = part["compiled cycle"]
        floor = work + part["rng.random(64)"] + part["8 output arrays"]
        row = {"N": part["N"], "compiled_work_us": work, "floor_us": floor}
        cpprb = by_n.get(part["N"], {}).get("cpprb_us")
        if cpprb is not None:
            row["budget_us"] = cpprb / target
            row["best_possible_speedup"] = cpprb / floor
        out.append(row)
        line = f"N = {part['N']:>8,d}   compiled work {work:.2f} us, floor {floor:.2f} us"
        if cpprb is not None:
            line += f", {target:g}x budget {cpprb / target:.2f} us"
            line += f" (best possible {cpprb / floor:.2f}x)"
        print(line)
    return out


_STARTUP = r"""
import time
t0 = time.perf_counter()
import numpy as np
from refcla.replay.per import PrioritizedReplay
t1 = time.perf_counter()
buf = PrioritizedReplay(1000, 11, 1)
rng = np.random.default_rng(0)
for i in range(100):
    buf.add(np.zeros(11), np.zeros(1), 0.0, np.zeros(11), False)
t2 = time.perf_counter()
b = buf.sample(64, rng, 0.4)
t3 = time.perf_counter()
buf.update_priorities(b.indices, np.ones(64))
t4 = time.perf_counter()
from refcla.replay import per as replay
hit = int(bool(replay.replay_sample.stats.cache_hits))
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, hit)
"""


def bench_startup(repeats: int) -> dict:
    """Cold (empty Numba cache) and warm (cache filled) first-sample times, fresh processes."""
    out = {"cold": [], "warm": []}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS="1")
            for kind in ("cold", "warm"):
                res = subprocess.run(
                    [sys.executable, "-c", _STARTUP],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                )
                imp, first_add, first_sample, first_update, hit = res.stdout.split()
                out[kind].append(
                    {
                        "import_s": float(imp),
                        "first_adds_s": float(first_add),
                        "first_sample_s": float(first_sample),
                        "first_update_s": float(first_update),
                        "sample_kernel_from_cache": hit == "1",
                    }
                )
    summary = {}
    for kind, runs in out.items():
        keys = [k for k in runs[0] if k.endswith("_s")]
        summary[kind] = {key: statistics.median(r[key] for r in runs) for key in keys}
        summary[kind]["sample_kernel_from_cache"] = all(r["sample_kernel_from_cache"] for r in runs)
    summary["repeats"] = repeats
    return summary


def _format_row(row: dict) -> str:
    s = f"N = {row['N']:>8,d}   refcla {row['refcla_us']:7.2f} us"
    if "cpprb_us" in row:
        s += f"   cpprb {row['cpprb_us']:7.2f} us   speed-up {row['speedup']:5.2f}x"
        s += f"   (minima: {row['refcla_us_min']:.2f} / {row['cpprb_us_min']:.2f} us"
        s += f" = {row['speedup_of_minima']:.2f}x)"
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, N up to 1e5")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--no-startup", action="store_true")
    args = ap.parse_args()
    sizes = [10**3, 10**4, 10**5] if args.quick else [10**3, 10**4, 10**5, 10**6]
    repeats = args.repeats or (3 if args.quick else 9)
    print(f"PER cycle (sample K={K} + gather + update), obs {OBS_DIM}, act {ACT_DIM}")
    print("load average before: " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    rows = bench_cycles(sizes, repeats=repeats, block=2000)
    print("refcla breakdown (median us per call):")
    breakdown = bench_breakdown([sizes[0], sizes[-1]], repeats=repeats)
    floors = floor_against_target(breakdown, rows)
    startup = None if args.no_startup else bench_startup(repeats=3)
    print("load average after: " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if startup:
        for kind in ("cold", "warm"):
            s = startup[kind]
            print(
                f"{kind:>4} start: import {s['import_s']:.3f} s, first adds "
                f"{s['first_adds_s']:.3f} s, first sample {s['first_sample_s']:.3f} s, "
                f"first update {s['first_update_s']:.3f} s, "
                f"sample kernel from cache: {s['sample_kernel_from_cache']}"
            )
    import numba

    try:
        cpprb_version = importlib.metadata.version("cpprb")
    except importlib.metadata.PackageNotFoundError:
        cpprb_version = None
    result = {
        "benchmark": "PER cycle: sample K=64 with IS weights and gather, update 64 priorities",
        "shape": {"obs": OBS_DIM, "act": ACT_DIM, "K": K},
        "statistic": "median (and minimum) over repeats of the mean time per cycle in a block "
        "of 2000 cycles; refcla and cpprb blocks alternate",
        "repeats": repeats,
        "cycles": rows,
        "breakdown_us": breakdown,
        "floor_vs_5x_budget_us": floors,
        "startup": startup,
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": numba.__version__,
            "cpprb": cpprb_version,
        },
        "machine": platform.machine(),
        "load_average_1_5_15": list(os.getloadavg()),
    }
    out = HERE / "results" / "replay.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out.relative_to(HERE.parent.parent)}")


if __name__ == "__main__":
    main()
