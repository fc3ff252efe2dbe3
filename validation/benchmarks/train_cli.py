"""Steps per second of ``refcla train`` exactly as the README runs it.

Each measurement is a fresh process running ``refcla train --steps S --no-progress
--out TMP`` with the environment the user has: no BLAS variable set, unless a variant
says otherwise. The figure is the run's own ``steps_per_s`` from ``summary.json`` (the
episode loop, start-up excluded) and the whole process's wall time (start-up, the
Numba cache load and the imports included). Variants:

* ``default``: the environment as it is, ``OPENBLAS_NUM_THREADS`` (and the other
  BLAS variables) removed;
* ``one thread``: ``OPENBLAS_NUM_THREADS=1``, the benchmarks' setting;
* ``--threads N`` variants when the installed ``refcla train`` has that option.

Each variant runs idle and *loaded*, with one competing CPU-bound process (a busy loop
pinned to no core: the scheduler shares the machine as it would with any other job).
The variants alternate so that they see the same machine. This benchmark is about
threads, so it does not set ``OPENBLAS_NUM_THREADS`` for itself.

    python validation/benchmarks/train_cli.py [--steps 2000 --repeats 3 --threads 2]

Target (issue 15): as the README runs it, loaded, within 10 % of the one-thread figure.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

RESULTS = Path(__file__).with_name("results") / "train_cli.json"
BLAS_VARS = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


def _refcla() -> list[str]:
    exe = shutil.which("refcla")
    return [exe] if exe else [sys.executable, "-m", "refcla"]


def _has_threads_option() -> bool:
    out = subprocess.run([*_refcla(), "train", "--help"], capture_output=True, text=True)
    return "--threads" in out.stdout


@contextlib.contextmanager
def _competitor(active: bool) -> Iterator[None]:
    """One CPU-bound process for the duration, when ``active``."""
    if not active:
        yield
        return
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        yield
    finally:
        proc.kill()
        proc.wait()


def _run(steps: int, env: dict, extra: list[str]) -> dict:
    with tempfile.TemporaryDirectory(prefix="refcla-bench-") as tmp:
        out = Path(tmp) / "run"
        cmd = [*_refcla(), "train", "--steps", str(steps), "--no-progress", "--out", str(out)]
        t0 = time.perf_counter()
        subprocess.run([*cmd, *extra], env=env, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        summary = json.loads((out / "summary.json").read_text())
        config = json.loads((out / "config.json").read_text())
    return {"steps_per_s": summary["steps_per_s"], "process_s": wall, "config": config}


def main() -> None:
    """Run the benchmark, print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps per run (warm-up 1000)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--threads", type=int, nargs="*", default=[2], help="--threads N variants, if supported"
    )
    args = ap.parse_args()
    base = {k: v for k, v in os.environ.items() if k not in BLAS_VARS}
    variants: dict[str, tuple[dict, list[str]]] = {
        "default": (base, []),
        "one thread": ({**base, "OPENBLAS_NUM_THREADS": "1"}, []),
    }
    if _has_threads_option():
        for n in args.threads:
            variants[f"--threads {n}"] = (base, ["--threads", str(n)])
    samples: dict[str, dict[str, list[float]]] = {}
    for loaded in (False, True):
        for _ in range(args.repeats):
            for name, (env, extra) in variants.items():
                key = f"{name}, {'loaded' if loaded else 'idle'}"
                with _competitor(loaded):
                    r = _run(args.steps, env, extra)
                s = samples.setdefault(key, {"steps_per_s": [], "process_s": []})
                s["steps_per_s"].append(r["steps_per_s"])
                s["process_s"].append(r["process_s"])
    med = {k: {m: statistics.median(v) for m, v in s.items()} for k, s in samples.items()}
    print(f"refcla train --steps {args.steps}, {args.repeats} repeats, medians")
    print(f"{'variant':<26}{'steps/s':>10}{'process s':>11}")
    for k, m in med.items():
        print(f"{k:<26}{m['steps_per_s']:>10.1f}{m['process_s']:>11.1f}")
    ratio = med["default, loaded"]["steps_per_s"] / med["one thread, loaded"]["steps_per_s"]
    print(f"default / one thread, loaded = {ratio:.3f}   (target >= 0.90)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "steps": args.steps,
                "repeats": args.repeats,
                "median": med,
                "samples": samples,
                "ratio_default_over_one_thread_loaded": ratio,
                "cpu_count": os.cpu_count(),
                "load_average": os.getloadavg(),
            },
            indent=2,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
