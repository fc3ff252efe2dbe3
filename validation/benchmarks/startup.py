"""Start-up: the first ``refcla train`` after a fresh install, and the light commands.

Every measurement is a fresh process, as a user starts it. Measured:

* ``train cold``: ``refcla train --steps S --no-progress --out TMP`` with an empty
  per-user cache (``XDG_CACHE_HOME`` pointed at a new empty folder and
  ``NUMBA_CACHE_DIR`` unset, which is what a fresh ``pip install .`` gives: Numba
  compiles every kernel the run calls);
* ``train warm``: the same command in a second process with that cache, which must find
  the kernels there (the script checks that the cache folder is where
  ``refcla._numba_cache`` says, and that nothing was written beside the package);
* the compile time by kernel of the cold run, from Numba's ``numba:compile`` events,
  in a separate in-process run (top-level kernels only; nested overloads are inside
  their caller's time);
* ``refcla --version``, ``refcla --help``, ``refcla memory`` (default and
  ``--capacity 10**12``) and ``refcla golden verify`` (the default run, without
  ``--slow``), wall time with a warm cache.

The medians of ``--repeats`` runs are reported; cold runs alternate with warm ones so
that they see the same machine. One BLAS thread (``OPENBLAS_NUM_THREADS=1``) is set for
the children unless ``--blas-default`` is given.

    python validation/benchmarks/startup.py [--steps 2000 --repeats 3]

Writes ``results/startup.json`` next to this file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).with_name("results") / "startup.json"

_PROFILE = r"""
import json, sys
from numba.core import event
from refcla.run.config import TrainConfig
from refcla.run.train import Trainer

times, starts, depth = {}, {}, [0]
with event.install_recorder("numba:compile") as rec:
    Trainer(TrainConfig(steps=int(sys.argv[1]), checkpoint_every=0)).run(None)
stack = []
for ts, ev in rec.buffer:
    fn = ev.data["dispatcher"].py_func
    name = f"{fn.__module__}.{fn.__qualname__}"
    if ev.is_start:
        stack.append((name, ts))
    else:
        name0, t0 = stack.pop()
        if not stack:  # top level only: nested compiles are inside their caller
            times[name0] = times.get(name0, 0.0) + ts - t0
print(json.dumps(times))
"""


def _refcla() -> list[str]:
    exe = shutil.which("refcla")
    return [exe] if exe else [sys.executable, "-m", "refcla"]


def _env(cache_home: str, blas_default: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = cache_home
    if not blas_default:
        env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _wall(cmd: list[str], env: dict, cwd: str | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True, cwd=cwd)
    return time.perf_counter() - t0


def _package_pycache_kernels() -> list[str]:
    import refcla

    root = Path(refcla.__file__).parent
    return [str(p.relative_to(root)) for p in root.rglob("*.nbi")]


def main(argv: list[str] | None = None) -> None:
    """Measure and write ``results/startup.json``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--blas-default", action="store_true", help="leave BLAS threads alone")
    args = ap.parse_args(argv)

    before = set(_package_pycache_kernels())
    rows: dict[str, list[float]] = {"train cold": [], "train warm": []}
    cache_ok = True
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="refcla-startup-") as tmp:
            env = _env(str(Path(tmp) / "cache"), args.blas_default)
            for label, out in (("train cold", "run1"), ("train warm", "run2")):
                cmd = [*_refcla(), "train", "--steps", str(args.steps), "--no-progress"]
                rows[label].append(_wall([*cmd, "--out", str(Path(tmp) / out)], env))
            kernels = list((Path(tmp) / "cache" / "refcla" / "numba").rglob("*.nbi"))
            cache_ok &= len(kernels) > 0
    leaked = sorted(set(_package_pycache_kernels()) - before)

    with tempfile.TemporaryDirectory(prefix="refcla-startup-") as tmp:
        env = _env(str(Path(tmp) / "cache"), args.blas_default)
        out = subprocess.run(
            [sys.executable, "-c", _PROFILE, str(args.steps)],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        )
        compile_s = json.loads(out.stdout.strip().splitlines()[-1])
        light = {
            "refcla --version": [*_refcla(), "--version"],
            "refcla --help": [*_refcla(), "--help"],
            "refcla memory": [*_refcla(), "memory"],
            "refcla memory --capacity 10**12": [*_refcla(), "memory", "--capacity", str(10**12)],
            "refcla golden verify": [*_refcla(), "golden", "verify"],
        }
        _wall(light["refcla golden verify"], env, cwd=tmp)  # fills the cache
        for label, cmd in light.items():
            rows[label] = [_wall(cmd, env, cwd=tmp) for _ in range(args.repeats)]

    med = {k: statistics.median(v) for k, v in rows.items()}
    top = dict(sorted(compile_s.items(), key=lambda kv: -kv[1]))
    result = {
        "steps": args.steps,
        "repeats": args.repeats,
        "blas": "default" if args.blas_default else "OPENBLAS_NUM_THREADS=1",
        "python": platform.python_version(),
        "load_average": os.getloadavg(),
        "median_s": med,
        "all_s": rows,
        "compile_s_by_kernel": top,
        "compile_s_total": sum(top.values()),
        "cache_in_user_dir": cache_ok,
        "kernels_written_beside_the_package": leaked,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    for k, v in med.items():
        print(f"{k:34s} {v:7.2f} s")
    print(f"compile total {result['compile_s_total']:.2f} s; top:")
    for k, v in list(top.items())[:8]:
        print(f"  {v:6.2f} s  {k}")
    print(f"cache in the per-user folder: {cache_ok}; written beside the package: {leaked}")


if __name__ == "__main__":
    main()
