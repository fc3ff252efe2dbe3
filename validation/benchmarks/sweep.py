"""Benchmark of the sweep runner: runs per hour at 1 and 2 workers, and the scaling efficiency.

The workload is a fixed inverted-pendulum sweep: ``--runs`` runs of PER+CLA at N = 1000
(seeds 0, 1, ...), each ``--steps`` environment steps with the paper's networks and
hyper-parameters (``TrainConfig`` defaults, warm-up ``--warmup`` steps). The sweep is
run with ``--jobs 1`` and with ``--jobs 2`` into fresh folders, alternating, ``--repeats``
times; each time is the wall clock of the whole ``run_sweep`` call (pool start-up,
Numba cache loads and table collection included). Reported per worker count: the
median wall time, runs per hour = runs / median wall × 3600, and for 2 workers the
scaling efficiency = (runs per hour at 2) / (2 × runs per hour at 1).

Run it when nothing else loads the machine; the 2-worker figure needs 2 free cores::

    python validation/benchmarks/sweep.py [--runs 4 --steps 3000 --repeats 3]

Writes ``results/sweep.json`` next to this file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _spec(runs: int, steps: int, warmup: int) -> dict:
    from refcla.run.sweep import resolve_spec

    return resolve_spec(
        {
            "name": "bench",
            "seeds": runs,
            "config": {
                "steps": steps,
                "warmup": warmup,
                "eval_every": steps,
                "eval_episodes": 1,
                "checkpoint_every": 0,
            },
            "grid": [{"task": "inverted_pendulum", "scheme": "per+cla", "capacity": 1000}],
        }
    )


def _time_sweep(spec: dict, jobs: int) -> float:
    from refcla.run.sweep import run_sweep

    with tempfile.TemporaryDirectory(prefix="refcla-bench-sweep-") as tmp:
        start = time.perf_counter()
        report = run_sweep(spec, tmp, jobs=jobs, progress=False)
        wall = time.perf_counter() - start
    if not report.ok:
        raise SystemExit(f"benchmark sweep failed: {report.text()}")
    return wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=4, help="runs per sweep (default 4)")
    ap.add_argument("--steps", type=int, default=3000, help="steps per run (default 3000)")
    ap.add_argument("--warmup", type=int, default=1000, help="warm-up steps (default 1000)")
    ap.add_argument("--repeats", type=int, default=3, help="sweeps per worker count")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)

    spec = _spec(args.runs, args.steps, args.warmup)
    # Warm the Numba cache once so that neither worker count pays the compilation.
    _time_sweep(_spec(1, args.warmup + 200, args.warmup), 1)
    walls: dict[int, list[float]] = {j: [] for j in args.workers}
    for _ in range(args.repeats):
        for j in args.workers:
            walls[j].append(_time_sweep(spec, j))
    rows = []
    base = None
    for j in args.workers:
        med = statistics.median(walls[j])
        rph = args.runs / med * 3600.0
        if j == args.workers[0]:
            base = (j, rph)
        eff = rph / (base[1] * j / base[0]) if base else None
        rows.append(
            {
                "workers": j,
                "wall_s_median": med,
                "wall_s_all": walls[j],
                "runs_per_hour": rph,
                "steps_per_s": args.runs * args.steps / med,
                "scaling_efficiency": eff,
            }
        )
    print(
        f"IP per+cla N=1000, {args.runs} runs x {args.steps} steps (warm-up {args.warmup}), "
        f"median of {args.repeats}"
    )
    print(f"{'workers':>7} {'wall s':>8} {'runs/h':>8} {'steps/s':>8} {'efficiency':>10}")
    for r in rows:
        eff = r["scaling_efficiency"]
        print(
            f"{r['workers']:>7} {r['wall_s_median']:>8.1f} {r['runs_per_hour']:>8.1f} "
            f"{r['steps_per_s']:>8.1f} {'-' if eff is None else f'{eff:.2f}':>10}"
        )
    result = {
        "benchmark": "sweep runner: runs per hour at 1 and 2 workers, IP per+cla N=1000",
        "runs": args.runs,
        "steps_per_run": args.steps,
        "warmup": args.warmup,
        "repeats": args.repeats,
        "statistic": "median wall time of the whole run_sweep call over the repeats",
        "results": rows,
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "cpu_count": os.cpu_count(),
        },
    }
    out = HERE / "results" / "sweep.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
