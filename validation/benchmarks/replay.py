"""Benchmark of one PER cycle: refcla.replay.per.PrioritizedReplay against cpprb.

One cycle (issue 2) is what a training step asks of the buffer:

1. sample K = 64 transitions (stratified, with IS weights, Eq. (8)) and gather s, a, r,
   s', done at the inverted-double-pendulum record shape (obs 11, act 1);
2. update the 64 priorities with new TD errors.

refcla's cycle is timed twice: through the safe API (``sample``: a fresh ``Batch`` per
call) and through the fast path as ``Trainer`` runs it (``sample_into`` into a reused
``SampleBuffer``, ``refcla.replay.fast``).

For each capacity N the buffer is filled with N random transitions, every priority is
set once from random TD errors (so that the tree is not flat), and then blocks of cycles
are timed. Blocks alternate (safe, fast, cpprb), so all see the same machine load. The
table reports the median over the repeats of the mean time per cycle in a block, in
wall-clock time and in thread CPU time; the breakdown and the floor use thread CPU time.
The tree-layout experiment (decision FP4) times the descent in the heap layout against
a cache-blocked layout of the same tree.

Start-up: the time of the first ``sample`` call in a fresh process, cold (empty Numba
cache: every kernel compiles) and warm (a second process that loads the cache).

Usage::

    OPENBLAS_NUM_THREADS=1 python validation/benchmarks/replay.py [--quick] [--repeats 11]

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


def _time_block(cycle, tds: np.ndarray) -> tuple[float, float]:
    """Mean seconds per cycle over one block (one TD-error row per cycle): wall-clock
    (``perf_counter``) and this thread's CPU time (``thread_time``, which leaves out the
    time the process waited for a core on a shared machine)."""
    c0, t0 = time.thread_time(), time.perf_counter()
    for td in tds:
        cycle(td)
    t1, c1 = time.perf_counter(), time.thread_time()
    return (t1 - t0) / tds.shape[0], (c1 - c0) / tds.shape[0]


def _stats(prefix: str, times: list[tuple[float, float]]) -> dict:
    wall = [t[0] * 1e6 for t in times]
    cpu = [t[1] * 1e6 for t in times]
    return {
        f"{prefix}_us": statistics.median(wall),
        f"{prefix}_us_min": min(wall),
        f"{prefix}_us_all": wall,
        f"{prefix}_cpu_us": statistics.median(cpu),
        f"{prefix}_cpu_us_all": cpu,
    }


def bench_cycles(sizes: list[int], repeats: int, block: int, seed: int = 0) -> list[dict]:
    """The PER cycle of refcla's safe path (``sample``), its fast path (``sample_into`` as
    ``Trainer`` uses it) and cpprb, in blocks that alternate safe, fast, cpprb."""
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

        out = ours.sample_buffer(K)

        def cycle_fast(td, buf=ours, g=sample_rng, out=out):
            b = buf.sample_into(out, g, BETA)
            buf.update_priorities(b.indices, td)

        theirs = _fill_cpprb(n, rng) if have_cpprb else None

        def cycle_cpprb(td, buf=theirs):
            s = buf.sample(K, beta=BETA)
            buf.update_priorities(s["indexes"], td)

        tds = np.abs(rng.normal(size=(block, K)))
        # The floor, in the same alternation: the compiled cycle (both kernels from a
        # Numba loop over the block) plus the block's Generator draws into the buffer.
        compiled = _compiled_cycles()
        args = _compiled_cycle_args(ours, ours.sample_buffer(K), rng.random((block, K)), tds)
        draw_rng = np.random.default_rng(seed + 2)

        def block_compiled(_tds, compiled=compiled, args=args):
            compiled(*args)

        def block_draws(_tds, g=draw_rng, u=out.uniforms):
            for _ in range(block):
                g.random(out=u)

        cycle_ours(tds[0])  # compile / warm up
        cycle_fast(tds[0])
        block_compiled(tds)
        if have_cpprb:
            cycle_cpprb(tds[0])
        t_ours, t_fast, t_cpprb, t_floor = [], [], [], []
        for _ in range(repeats):
            t_ours.append(_time_block(cycle_ours, tds))
            t_fast.append(_time_block(cycle_fast, tds))
            if have_cpprb:
                t_cpprb.append(_time_block(cycle_cpprb, tds))
            c = _time_block(block_compiled, tds[:1])  # one call runs the whole block
            d = _time_block(block_draws, tds[:1])
            t_floor.append(((c[0] + d[0]) / block, (c[1] + d[1]) / block))
        row = {"N": n, **_stats("refcla", t_ours), **_stats("fast", t_fast)}
        row.update(_stats("floor", t_floor))
        row["fast_over_floor_paired"] = statistics.median(
            [f[1] / fl[1] for f, fl in zip(t_fast, t_floor, strict=True)]
        )
        if have_cpprb:
            row.update(_stats("cpprb", t_cpprb))
            row["speedup"] = row["cpprb_us"] / row["refcla_us"]
            row["speedup_of_minima"] = row["cpprb_us_min"] / row["refcla_us_min"]
            row["fast_speedup"] = row["cpprb_us"] / row["fast_us"]
            row["fast_speedup_of_minima"] = row["cpprb_us_min"] / row["fast_us_min"]
            row["fast_speedup_cpu"] = row["cpprb_cpu_us"] / row["fast_cpu_us"]
            # Per repeat the blocks ran back to back: the median of the paired ratios.
            paired = [c[0] / f[0] for c, f in zip(t_cpprb, t_fast, strict=True)]
            row["fast_speedup_paired"] = statistics.median(paired)
            paired = [c[1] / fl[1] for c, fl in zip(t_cpprb, t_floor, strict=True)]
            row["floor_speedup_cpu_paired"] = statistics.median(paired)
        rows.append(row)
        print(_format_row(row), flush=True)
    return rows


def _nothing_kernels():
    """Numba functions that do nothing, with the arities of the sample and update kernels
    (and one that takes a ``Generator``: the cost of drawing inside the compiled call)."""
    from numba import njit

    @njit
    def nothing19(a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p, q, r, s):
        return 0

    @njit
    def nothing11(a, b, c, d, e, f, g, h, i, j, k):
        return 0

    @njit
    def nothing_generator(rng):
        return 0

    return nothing19, nothing11, nothing_generator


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


def _compiled_cycle_args(buf, sb, uniforms: np.ndarray, tds: np.ndarray) -> tuple:
    """The arguments of :func:`_compiled_cycles` for ``buf``, writing into ``sb``."""
    pre, store, upd = buf._sample_args, buf._store, buf._update_args
    return (*pre, uniforms, BETA, buf._global, *store, *sb.arrays, *upd[3:], buf.size, tds)


def _parts(buf, g, uniforms, batches, tds):
    """The pieces of one cycle, each a function that runs them over the whole block."""
    from refcla.replay.per import replay_sample, replay_update

    nothing19, nothing11, nothing_generator = _nothing_kernels()
    cycles = _compiled_cycles()
    sb = buf.sample_buffer(K)
    outs = sb.arrays
    cycle_args = _compiled_cycle_args(buf, sb, uniforms, tds)
    pre, store, upd = buf._sample_args, buf._store, buf._update_args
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
        "rng.random(out=)": each(lambda i: g.random(out=sb.uniforms)),
        "8 output arrays": each(alloc),
        "dispatch, 19 args": each(
            lambda i: nothing19(*pre, uniforms[i], BETA, False, *store, *outs)
        ),
        "dispatch, a Generator": each(lambda i: nothing_generator(g)),
        "sample kernel": each(
            lambda i: replay_sample(*pre, uniforms[i], BETA, False, *store, *outs)
        ),
        "sample()": each(lambda i: buf.sample(K, g, BETA)),
        "sample_into()": each(lambda i: buf.sample_into(sb, g, BETA)),
        "dispatch, 11 args": each(lambda i: nothing11(*upd, buf.size, batches[i].indices, tds[i])),
        "update kernel": each(lambda i: replay_update(*upd, buf.size, batches[i].indices, tds[i])),
        "update_priorities()": each(lambda i: buf.update_priorities(batches[i].indices, tds[i])),
        "add()": each(lambda i: buf.add(row_obs, row_act, 0.5, row_obs, False)),
    }


def bench_breakdown(sizes: list[int], repeats: int, block: int = 2000, seed: int = 0) -> list[dict]:
    """Where one refcla cycle spends its time: the parts timed one by one (median µs of
    thread CPU time, which a shared machine's waiting for a core does not inflate).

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
                t0 = time.thread_time()
                run()
                times.append((time.thread_time() - t0) / block * 1e6)
            row[name] = statistics.median(times)
        rows.append(row)
        print(f"N = {n:>8,d}   " + "   ".join(f"{k} {v:.2f}" for k, v in row.items() if k != "N"))
    return rows


def floor_against_target(breakdown: list[dict], cycles: list[dict], target: float = 5.0):
    """The part of a cycle that no Python-side change can remove, against the 5x budget.

    floor = compiled cycle (the sample and update kernels run back to back from a Numba
    loop, in the cache state of a real cycle) + the Generator draw into the caller's
    buffer (``rng.random(out=)``): the compiled work itself and the draws the API takes as
    input; the fast path allocates nothing. The breakdown gives its two parts; the figures
    against cpprb are those of the cycle benchmark, where the floor was timed in the same
    alternation as the cycles (thread CPU time): budget = cpprb / 5, best possible =
    cpprb / floor, and the fast path over the floor (paired medians).
    """
    by_n = {row["N"]: row for row in cycles}
    out = []
    for part in breakdown:
        work, draw = part["compiled cycle"], part["rng.random(out=)"]
        row = {"N": part["N"], "compiled_work_us": work, "draw_us": draw}
        line = f"N = {part['N']:>8,d}   floor = compiled work {work:.2f} + draw {draw:.2f} us"
        cyc = by_n.get(part["N"], {})
        if "cpprb_cpu_us" in cyc:
            row["floor_cpu_us"] = cyc["floor_cpu_us"]
            row["fast_cpu_us"] = cyc["fast_cpu_us"]
            row["budget_us"] = cyc["cpprb_cpu_us"] / target
            row["best_possible_speedup"] = cyc["floor_speedup_cpu_paired"]
            row["fast_over_floor"] = cyc["fast_over_floor_paired"]
            line += (
                f"; in the cycle run: floor {cyc['floor_cpu_us']:.2f}, fast path "
                f"{cyc['fast_cpu_us']:.2f}, {target:g}x budget {row['budget_us']:.2f} us "
                f"(best possible {row['best_possible_speedup']:.2f}x)"
            )
        out.append(row)
        print(line)
    return out


def bench_layout(repeats: int, block: int = 2000, depth: int = 20, seed: int = 0) -> dict:
    """The descent of 64 stratified queries in the binary heap layout against a
    cache-blocked layout of the same tree (issue 15 §3, decision FP4).

    Blocked: each height-3 subtree's 7 child pairs (the two children of each of its 7
    nodes, 14 values, the pairs the descent reads) are stored in one 128-byte block
    (two cache lines that the adjacent-line prefetcher fetches together), blocks in
    8-ary heap order, so a descent touches ceil(depth / 3) blocks instead of depth
    lines. The same sums in another order: the leaves and remainders are bit-identical
    (checked). Both descents then read 64 random rows of a 240 MB array, as the gather
    does, so that the tree's cache state is a cycle's. Thread CPU µs per descent.
    """
    from numba import njit

    from refcla.replay.sumtree import tree_descend, tree_rebuild

    @njit
    def to_blocked(sums, size, depth):
        levels = (depth + 2) // 3
        base = np.zeros(levels + 1, np.int64)
        for lv in range(levels):
            base[lv + 1] = base[lv] + (1 << (3 * lv))
        blocked = np.zeros(base[levels] * 16)
        for i in range(1, size):
            d, x = 0, i
            while x > 1:
                x >>= 1
                d += 1
            lv = d // 3
            e = d - 3 * lv
            r = i >> e
            b = base[lv] + (r - (1 << (3 * lv)))
            loc = (1 << e) - 1 + (i - (r << e))
            blocked[b * 16 + 2 * loc] = sums[2 * i]
            blocked[b * 16 + 2 * loc + 1] = sums[2 * i + 1]
        return blocked

    @njit
    def descend_blocked(blocked, depth, queries, out, blk, loc):
        K = queries.shape[0]
        for k in range(K):
            out[k] = 1
            blk[k] = 0
            loc[k] = 0
        for d in range(depth):
            last = d % 3 == 2
            for k in range(K):
                j = blk[k] * 16 + 2 * loc[k]
                left_mass = blocked[j]
                q = queries[k]
                right = (q >= left_mass) & (blocked[j + 1] > 0.0)
                queries[k] = q - left_mass if right else q
                out[k] = 2 * out[k] + right
                if last:
                    blk[k] = 8 * blk[k] + 1 + 2 * (loc[k] - 3) + right
                    loc[k] = 0
                else:
                    loc[k] = 2 * loc[k] + 1 + right
        return 0

    @njit
    def run(tree, blocked, size, depth, U, out, q, blk, loc, junk, rows):
        K = U.shape[1]
        total = tree[1]
        s = 0.0
        for i in range(U.shape[0]):
            for k in range(K):
                q[k] = (k + U[i, k]) * total / K
            if blocked.shape[0]:
                descend_blocked(blocked, depth, q, out, blk, loc)
            else:
                tree_descend(tree, size, q, out)
            for k in range(K):
                s += junk[rows[i, k]]
        return s

    rng = np.random.default_rng(seed)
    size = 1 << depth
    sums = np.zeros(2 * size)
    sums[size:] = rng.random(size) ** 2 + 1e-3
    tree_rebuild(sums, np.empty(0), size)
    blocked = to_blocked(sums, size, depth)
    U = rng.random((block, K))
    junk = rng.random(3 * 10**7)
    rows = rng.integers(0, junk.shape[0], size=(block, K))
    q, out_h, out_b = np.empty(K), np.empty(K, np.int64), np.empty(K, np.int64)
    blk, loc = np.empty(K, np.int64), np.empty(K, np.int64)
    qh = (np.arange(K) + U[0]) * sums[1] / K
    qb = qh.copy()
    tree_descend(sums, size, qh, out_h)
    descend_blocked(blocked, depth, qb, out_b, blk, loc)
    same = bool(np.array_equal(out_h, out_b - size) and np.array_equal(qh, qb))
    none = np.empty(0)
    heap, blocked_t = [], []
    for _ in range(repeats + 1):  # the first pair compiles and warms
        for arr, times in ((none, heap), (blocked, blocked_t)):
            t0 = time.thread_time()
            run(sums, arr, size, depth, U, out_h, q, blk, loc, junk, rows)
            times.append((time.thread_time() - t0) / block * 1e6)
    heap, blocked_t = heap[1:], blocked_t[1:]
    res = {
        "leaves": size,
        "bit_identical": same,
        "heap_us": statistics.median(heap),
        "blocked_us": statistics.median(blocked_t),
        "heap_over_blocked_paired": statistics.median(
            [h / b for h, b in zip(heap, blocked_t, strict=True)]
        ),
    }
    print(
        f"tree layout, 2^{depth} leaves: heap {res['heap_us']:.2f} us, blocked "
        f"{res['blocked_us']:.2f} us per descent + gather-like reads "
        f"(heap/blocked {res['heap_over_blocked_paired']:.2f}, bit-identical: {same})"
    )
    return res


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
out = buf.sample_buffer(64)
buf.sample_into(out, rng, 0.4)
t5 = time.perf_counter()
from refcla.replay import per as replay
hit = int(bool(replay.replay_sample.stats.cache_hits))
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, hit)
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
                imp, first_add, first_sample, first_update, first_into, hit = res.stdout.split()
                out[kind].append(
                    {
                        "import_s": float(imp),
                        "first_adds_s": float(first_add),
                        "first_sample_s": float(first_sample),
                        "first_update_s": float(first_update),
                        "first_sample_into_s": float(first_into),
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
    s = f"N = {row['N']:>8,d}   sample() {row['refcla_us']:6.2f} us"
    s += f"   sample_into() {row['fast_us']:6.2f} us"
    if "cpprb_us" in row:
        s += f"   cpprb {row['cpprb_us']:6.2f} us   speed-up {row['speedup']:4.2f}x"
        s += f", fast {row['fast_speedup']:4.2f}x (paired {row['fast_speedup_paired']:4.2f}x,"
        s += f" minima {row['fast_speedup_of_minima']:4.2f}x, CPU time"
        s += f" {row['fast_speedup_cpu']:4.2f}x)"
        s += f"\n{'':15s}floor {row['floor_cpu_us']:6.2f} us CPU"
        s += f" (best possible {row['floor_speedup_cpu_paired']:4.2f}x),"
        s += f" fast path / floor {row['fast_over_floor_paired']:4.2f}"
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
    layout = None if args.quick else bench_layout(repeats=repeats)
    startup = None if args.no_startup else bench_startup(repeats=3)
    print("load average after: " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if startup:
        for kind in ("cold", "warm"):
            s = startup[kind]
            print(
                f"{kind:>4} start: import {s['import_s']:.3f} s, first adds "
                f"{s['first_adds_s']:.3f} s, first sample {s['first_sample_s']:.3f} s, "
                f"first update {s['first_update_s']:.3f} s, "
                f"first sample_into {s['first_sample_into_s']:.3f} s, "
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
        "of 2000 cycles, wall-clock (*_us) and thread CPU time (*_cpu_us); blocks alternate "
        "sample(), sample_into(), cpprb; the breakdown is thread CPU time",
        "repeats": repeats,
        "cycles": rows,
        "breakdown_us": breakdown,
        "floor_vs_5x_budget_us": floors,
        "tree_layout": layout,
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
