r"""Sweeps: run a grid of training runs on a process pool or on Ray, and collect tidy tables.

A sweep is the union of one or more grids. Each grid is a Cartesian product

.. math::  \text{task} \times \text{scheme} \times \text{capacity} \times \phi \times
           \text{seed},

and each point of it is one run of Algorithm 1 (``refcla.run.train``) with a
``TrainConfig`` built from the spec's shared ``config`` table, the grid's own ``config``
table and the point's five coordinates, in that order of precedence.

The spec format, the run ids and the grid expansion are in :mod:`refcla.run.spec`; the
tidy tables in :mod:`refcla.run.tables`. This module runs the runs.

Run identity and resumption
---------------------------
Each run has an id such as ``ip-per+cla-N1000-phi1-s3-1a2b3c4d``: task, scheme,
capacity, φ and seed for people, and the first 8 hex digits of the SHA-256 of the run's
complete configuration (and run function) so that two runs that differ in any other
field never share a folder. A run is *complete* when its ``summary.json`` parses as a
JSON object; complete runs are skipped on restart. An incomplete run restarts from its
checkpoint (``refcla.run.train.CHECKPOINT_NAME``) when one is there and belongs to the same
configuration (``train_run``), else from scratch. A run that raises, or whose worker
process dies, is reported and retried once (``retries``); a run that fails every attempt
leaves ``error.txt`` with the traceback in its folder and the status ``failed`` in
``summary.csv``. A run whose folder another writer holds (see below) fails at once.

Results layout
--------------
::

    <out>/
      spec.json              the resolved spec (after --full, --seeds, --set)
      summary.csv            one row per run: run_id, label, task, scheme, capacity, phi,
                             seed, status, attempts, then the fields of summary.json
      episodes.csv           one row per (run, training episode): run_id, label, task,
                             scheme, capacity, phi, seed, episode, step, return, length
      eval.csv               one row per (run, evaluation): the same keys, then step,
                             mean_return, min_return, max_return
      runs/<run_id>/         what the run function wrote: config.json, episodes.csv,
                             eval.csv, lifetimes.npz, summary.json, provenance.json
                             (the versions and platform of each start or resume, VA9;
                             the checkpoint while running, or always with
                             keep_checkpoints = true; error.txt after a failure), and
                             .lock, the writer's lock file

Compact results (decision VA1)
------------------------------
Two spec options keep a results folder small enough to commit without losing what the
figures read; neither is part of a run's configuration, so neither changes a run id:

* ``lifetimes = "full" | "summary" | "none"``: what a *finished* run keeps of its
  ``lifetimes.npz`` (about 300 KB for 30,000 steps). ``"summary"`` replaces it by
  ``lifetimes.json`` (count, mean, quantiles up to 0.999, maximum, the share equal to N,
  a histogram in units of N; ``refcla.run.tables.lifetime_summary``), ``"none"`` drops
  it. Applied as each run completes and again by every ``collect``, so a run that
  finished while the sweep was killed is compacted on the next call. Default ``"full"``
  (Figs. 4 and 5 read the arrays).
* ``tables = "all" | "summary"``: ``"summary"`` writes ``summary.csv`` only; the
  per-episode and per-evaluation series stay in ``runs/<id>/episodes.csv`` and
  ``eval.csv`` (the aggregated copies repeat the seven run keys on every row: 14 MB for
  the 40 runs of the first Fig. 6 IDP sweep) and an older copy is removed. ``refcla
  sweep SPEC --out DIR --collect --set ...`` rebuilds the tables at any time. Default
  ``"all"``.

A run is complete when ``summary.json`` is, whatever the options (V5), so compacting
never makes a finished run run again.

Run functions other than ``train_run`` have their configs checked before the first run
only when they say they take ``TrainConfig`` fields, with a ``train_config = True``
attribute (``validation.diagnostic_run:diagnostic_run`` does).

Execution
---------
``backend="local"`` runs a ``ProcessPoolExecutor`` with the *spawn* start method and
``jobs`` workers (default: the number of cores). ``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` are set to 1 in the parent's environment
while the pool lives, so every worker starts NumPy with one BLAS thread: the runs are
the parallelism. A worker dies with the sweep process that started it (Linux:
``PR_SET_PDEATHSIG``; elsewhere a watchdog thread that sees its parent pid change), so a
killed sweep leaves no orphan that trains on and starts the next queued run.
``backend="ray"`` submits the same tasks to Ray (``pip install
refcla[distributed]``), connecting to ``address`` or starting a local instance, with the
same thread limits as a runtime environment. A Ray worker runs in a scratch folder on its
own node and returns the files it wrote, which the driver stores under ``runs/``; Ray
runs therefore do not resume from checkpoints.

Run-folder lock
---------------
Whoever trains into a run folder holds its lock (:mod:`refcla.run.lock`): a second
sweep, or a ``train_run``, on a locked folder fails that run with
:class:`RunLockedError` and writes nothing into it; the sweep's other runs go on.

This module imports only the standard library at import time, so that building the
``refcla`` parser (``add_sweep_parser``) stays cheap.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import errno
import importlib
import json
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from refcla.run.lock import LOCK_NAME, RunLockedError, locked_message, run_lock
from refcla.run.spec import (
    DEFAULT_RUN,
    Run,
    config_hash,
    equal_memory_capacity,
    expand,
    load_spec,
    overrides,
    resolve_spec,
    run_id,
    validate_runs,
)
from refcla.run.tables import collect, compact_run, is_complete, write_atomic

# Names of refcla.run.spec and refcla.run.tables stay importable from here (the 0.2 API).
__all__ = [
    "BLAS_ENV",
    "DEFAULT_RUN",
    "LOCK_NAME",
    "config_hash",
    "equal_memory_capacity",
    "run_id",
    "validate_runs",
    "Outcome",
    "Run",
    "RunLockedError",
    "SweepReport",
    "add_sweep_parser",
    "collect",
    "compact_run",
    "expand",
    "is_complete",
    "load_spec",
    "main",
    "resolve_spec",
    "run_lock",
    "run_sweep",
    "train_run",
]

#: Thread limits every worker starts with: one BLAS thread per run.
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _checkpoint_name() -> str:
    from refcla.run.train import CHECKPOINT_NAME

    return CHECKPOINT_NAME


# --------------------------------------------------------------------------- run functions


def train_run(config: dict, out: str | os.PathLike) -> dict:
    """Run Algorithm 1 with ``config`` (TrainConfig fields) into ``out``; return the summary.

    Resumes from ``out/CHECKPOINT_NAME`` when it is a valid checkpoint of the same config.
    Holds the folder's lock (:func:`run_lock`) while it trains; raises
    :class:`RunLockedError`, before writing anything, when another writer holds it.
    """
    out = Path(out)
    with run_lock(out):
        return _train_run(config, out)


def _train_run(config: dict, out: Path) -> dict:
    from refcla.run.train import CHECKPOINT_NAME, CheckpointError, TrainConfig, Trainer

    cfg = TrainConfig.from_dict(config)
    trainer = None
    checkpoint = out / CHECKPOINT_NAME
    if checkpoint.exists():
        try:
            resumed = Trainer.resume(checkpoint)
            if resumed.config.to_dict() == cfg.to_dict():
                trainer = resumed
        except (CheckpointError, OSError, EOFError, ValueError):
            trainer = None
    if trainer is None:
        trainer = Trainer(cfg)
    return trainer.run(out)


def _resolve_run(run: str | Callable) -> Callable:
    """The run function of a ``"module:function"`` string, found as ``python -m`` would.

    The current directory is searched too (appended to ``sys.path`` when ``refcla sweep``
    runs as a console script, whose path lacks it), so that a function beside the specs, such as
    ``validation.synthetic_run:synthetic_run`` from the repository root, resolves in the
    parent and, through the inherited path, in every spawned worker (decision RN8).
    """
    if callable(run):
        return run
    module, _, name = run.partition(":")
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())
    return getattr(importlib.import_module(module), name)


# --------------------------------------------------------------------------- execution


@dataclasses.dataclass
class Outcome:
    """What one attempt of one run gave: ``ok``, the summary or the error text."""

    run_id: str
    ok: bool
    summary: dict | None = None
    error: str | None = None
    wall_s: float = 0.0
    files: dict | None = None  # Ray: the files the run wrote, by name
    locked: bool = False  # the run folder was locked by another writer: nothing written


def _execute(run: str | Callable, config: dict, out: str, rid: str) -> Outcome:
    """Worker side: run one config into ``out`` under its lock; never raises for an
    exception of the run."""
    start = time.perf_counter()
    try:
        with run_lock(out):
            summary = _resolve_run(run)(dict(config), out)
            if not is_complete(out):  # a run function that returns without writing it
                Path(out, "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        return Outcome(rid, True, summary=summary, wall_s=time.perf_counter() - start)
    except RunLockedError as exc:
        return Outcome(rid, False, error=str(exc), locked=True)
    except Exception:  # noqa: BLE001 - the runner reports every failure
        return Outcome(rid, False, error=traceback.format_exc(), wall_s=time.perf_counter() - start)


def _die_with_parent(parent_pid: int, poll_s: float = 0.5) -> None:
    """Make this process exit when ``parent_pid``, its parent, is gone.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, so the kernel kills it with its parent
    (more exactly, with the parent thread that started it). Everywhere: a daemon thread
    that polls ``os.getppid()`` every ``poll_s`` seconds and exits the process (status 1)
    once it is no longer ``parent_pid`` (the process was re-parented). A parent that died
    before this call is seen at once.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog
            pass

    def orphaned() -> bool:
        if os.getppid() == parent_pid:
            return False
        print(
            f"refcla sweep worker {os.getpid()}: parent process {parent_pid} is gone; exiting",
            file=sys.stderr,
            flush=True,
        )
        return True

    if orphaned():
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if orphaned():
                os._exit(1)

    import threading

    threading.Thread(target=watch, name="refcla-parent-watchdog", daemon=True).start()


def _worker_init(parent_pid: int) -> None:
    """Initializer of every local pool worker: die with the sweep process."""
    _die_with_parent(parent_pid)


def _execute_remote(run: str, config: dict, rid: str) -> Outcome:
    """Ray worker side: run in a scratch folder and return the files (no shared disk)."""
    with tempfile.TemporaryDirectory(prefix="refcla-sweep-") as tmp:
        out = os.path.join(tmp, rid)
        outcome = _execute(run, config, out, rid)
        files = {}
        if os.path.isdir(out):
            for name in sorted(os.listdir(out)):
                if name in (_checkpoint_name(), LOCK_NAME):
                    continue
                if os.path.isfile(os.path.join(out, name)):
                    with open(os.path.join(out, name), "rb") as fh:
                        files[name] = fh.read()
        outcome.files = files
    return outcome


@contextlib.contextmanager
def blas_env() -> Iterator[None]:
    """Set :data:`BLAS_ENV` in ``os.environ`` for the duration; restore it afterwards."""
    saved = {k: os.environ.get(k) for k in BLAS_ENV}
    os.environ.update(BLAS_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _local_backend(
    tasks: list[tuple[Run, str]], run: str | Callable, jobs: int
) -> Iterator[Outcome]:
    """Run ``tasks`` on a spawn process pool; yield outcomes as they finish."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pool_args = dict(
        max_workers=jobs, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
    )
    with blas_env(), ProcessPoolExecutor(**pool_args) as pool:
        futures = {pool.submit(_execute, run, r.config, out, r.run_id): r for r, out in tasks}
        for fut in as_completed(futures):
            r = futures[fut]
            try:
                yield fut.result()
            except BrokenProcessPool as exc:
                yield Outcome(r.run_id, False, error=f"worker process died: {exc!r}")
            except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
                yield Outcome(r.run_id, False, error=f"{type(exc).__name__}: {exc}")


def _ray_backend(
    tasks: list[tuple[Run, str]], run: str | Callable, jobs: int | None, address: str | None
) -> Iterator[Outcome]:
    """Run ``tasks`` on Ray, at most ``jobs`` in flight (None: as many as Ray schedules)."""
    try:
        import ray
    except ImportError as exc:
        raise ValueError("backend 'ray' needs Ray: pip install 'refcla[distributed]'") from exc
    if not isinstance(run, str):
        raise ValueError("backend 'ray' needs the run function as a 'module:function' string")
    if not ray.is_initialized():
        ray.init(
            address=address,
            runtime_env={"env_vars": dict(BLAS_ENV)},
            ignore_reinit_error=True,
            log_to_driver=False,
        )
    remote = ray.remote(num_cpus=1, max_retries=0)(_execute_remote)
    queue = list(tasks)
    in_flight: dict = {}
    limit = jobs or len(queue) or 1
    while queue or in_flight:
        while queue and len(in_flight) < limit:
            r, _ = queue.pop(0)
            in_flight[remote.remote(run, r.config, r.run_id)] = r
        done, _ = ray.wait(list(in_flight), num_returns=1)
        for ref in done:
            r = in_flight.pop(ref)
            try:
                yield ray.get(ref)
            except Exception as exc:  # noqa: BLE001 - worker crash, task error
                yield Outcome(r.run_id, False, error=f"{type(exc).__name__}: {exc}")


def _check_run_function(run: str) -> None:
    """Raise ``ValueError`` naming ``run`` unless it imports as a callable."""
    try:
        fn = _resolve_run(run)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"run {run!r} cannot be imported: {exc}") from None
    if not callable(fn):
        raise ValueError(f"run {run!r} is not a function")


def _make_results_folder(out: Path) -> Path:
    """Create ``out/runs``; ``ValueError`` naming ``out``, with nothing created, if it can't."""
    probe = out
    while not os.path.lexists(probe) and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"results folder {out}: {probe} exists and is not a folder")
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"results folder {out}: {exc.strerror or exc}") from None
    return out


@dataclasses.dataclass
class SweepReport:
    """The result of :func:`run_sweep`."""

    out: Path
    runs: list[Run]
    skipped: list[str]
    completed: list[str]
    failed: dict  # run_id -> last error text
    attempts: dict  # run_id -> attempts made in this call
    wall_s: float

    @property
    def ok(self) -> bool:
        """True when no run failed."""
        return not self.failed

    def text(self) -> str:
        """A short human-readable account."""
        lines = [
            f"sweep {self.out}: {len(self.runs)} runs, {len(self.skipped)} already complete, "
            f"{len(self.completed)} completed now, {len(self.failed)} failed "
            f"({self.wall_s:.1f} s)"
        ]
        for rid, err in self.failed.items():
            last = err.strip().splitlines()[-1] if err.strip() else "?"
            lines.append(f"  FAILED {rid}: {last}")
        return "\n".join(lines)


def run_sweep(
    spec: dict,
    out: str | os.PathLike,
    *,
    jobs: int | None = None,
    backend: str = "local",
    address: str | None = None,
    run: str | Callable | None = None,
    retries: int = 1,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> SweepReport:
    """Run every incomplete run of a resolved ``spec`` into ``out`` and collect the tables.

    ``run`` overrides the spec's run function (a ``"module:function"`` string, or for the
    local backend any picklable module-level callable ``f(config, out) -> summary``).
    Failed attempts are retried ``retries`` times. Returns a :class:`SweepReport`.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs must be an int >= 1, got {jobs!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an int >= 0, got {retries!r}")
    log = log or (lambda msg: print(msg, file=sys.stderr))
    start = time.perf_counter()
    run = run if run is not None else spec["run"]
    run_name = run if isinstance(run, str) else f"{run.__module__}:{run.__qualname__}"
    spec = dict(spec, run=run_name)
    runs = expand(spec)
    validate_runs(runs, run_name)
    if isinstance(run, str):
        _check_run_function(run)
    if getattr(_resolve_run(run), "train_config", False):  # a wrapper of train_run
        validate_runs(runs, DEFAULT_RUN)
    out = _make_results_folder(Path(out))
    write_atomic(out / "spec.json", json.dumps(spec, indent=2, sort_keys=True) + "\n")
    skipped = [r.run_id for r in runs if is_complete(out / "runs" / r.run_id)]
    pending = [r for r in runs if r.run_id not in set(skipped)]
    lifetimes = spec.get("lifetimes", "full")
    book = _Bookkeeping(out, spec["keep_checkpoints"], retries, log, pending, lifetimes)
    if progress:
        from tqdm import tqdm

        book.bar = tqdm(total=len(runs), initial=len(skipped), unit="run", dynamic_ncols=True)
    try:
        workers = jobs or os.cpu_count() or 1
        round_ = pending
        while round_:
            tasks = book.start_round(round_)
            if not tasks:
                break
            if backend == "local":
                stream = _local_backend(tasks, run, min(workers, len(tasks)))
            else:
                stream = _ray_backend(tasks, run, jobs, address)
            by_id = {r.run_id: r for r in round_}
            round_ = [by_id[rid] for rid in (book.finish(o) for o in stream) if rid is not None]
    finally:
        if book.bar is not None:
            book.bar.close()
    collect(out, runs, book.attempts, tables=spec.get("tables", "all"), lifetimes=lifetimes)
    elapsed = time.perf_counter() - start
    return SweepReport(out, runs, skipped, book.completed, book.failed, book.attempts, elapsed)


class _Bookkeeping:
    """The driver's record of one sweep: attempts, completions, failures, the progress bar."""

    def __init__(
        self,
        out: Path,
        keep_checkpoints: bool,
        retries: int,
        log: Callable,
        pending: list,
        lifetimes: str = "full",
    ) -> None:
        self.out, self.keep, self.retries, self.log = out, keep_checkpoints, retries, log
        self.lifetimes = lifetimes
        self.attempts = {r.run_id: 0 for r in pending}
        self.completed: list[str] = []
        self.failed: dict = {}
        self.bar = None

    def _tick(self, done: bool) -> None:
        if self.bar is not None:
            if done:
                self.bar.update(1)
            self.bar.set_postfix(failed=len(self.failed))

    def _give_up_locked(self, rid: str, err: str) -> None:
        # Another writer owns the folder: report, write nothing there, do not retry.
        self.failed[rid] = err
        self.log(f"run {rid} not started: {err}")
        self._tick(True)

    def start_round(self, round_: list[Run]) -> list[tuple[Run, str]]:
        """The (run, folder) tasks of a round; runs whose folder is locked fail at once."""
        tasks = []
        for r in round_:
            self.attempts[r.run_id] += 1
            rdir = self.out / "runs" / r.run_id
            locked = locked_message(rdir)
            if locked is not None:
                self._give_up_locked(r.run_id, locked)
                continue
            rdir.mkdir(parents=True, exist_ok=True)
            (rdir / "error.txt").unlink(missing_ok=True)
            tasks.append((r, str(rdir)))
        return tasks

    def finish(self, outcome: Outcome) -> str | None:
        """Record one attempt's outcome; return the run id if it is to be retried."""
        rdir = self.out / "runs" / outcome.run_id
        if outcome.files is not None and not outcome.locked:
            try:
                with run_lock(rdir):
                    for name, data in outcome.files.items():
                        (rdir / name).write_bytes(data)
            except RunLockedError as exc:
                outcome = Outcome(outcome.run_id, False, error=str(exc), locked=True)
        if outcome.locked:
            self._give_up_locked(outcome.run_id, outcome.error or "run folder locked")
            return None
        if outcome.ok and is_complete(rdir):
            self.completed.append(outcome.run_id)
            self.failed.pop(outcome.run_id, None)
            if not self.keep:
                with contextlib.suppress(RunLockedError), run_lock(rdir):
                    (rdir / _checkpoint_name()).unlink(missing_ok=True)
            compact_run(rdir, self.lifetimes)
            self._tick(True)
            return None
        err = outcome.error or "run function returned without summary.json"
        self.failed[outcome.run_id] = err
        (rdir / "error.txt").write_text(err)
        n = self.attempts[outcome.run_id]
        last = err.strip().splitlines()[-1] if err.strip() else "?"
        again = n <= self.retries
        self.log(
            f"run {outcome.run_id} failed (attempt {n}): {last}"
            + ("; retrying" if again else "; giving up")
        )
        self._tick(not again)
        return outcome.run_id if again else None


# --------------------------------------------------------------------------- command line


def _cmd_sweep(args: argparse.Namespace) -> int:
    raw = load_spec(args.spec)
    if args.run is not None:
        raw = dict(raw, run=args.run)
    try:
        spec = resolve_spec(raw, full=args.full, seeds=args.seeds, overrides=overrides(args.set))
    except (TypeError, ValueError) as exc:  # name the file the bad key came from
        raise type(exc)(f"spec {args.spec}: {exc}") from None
    out = Path(args.out) if args.out else Path("runs") / "sweeps" / spec["name"]
    if args.collect:
        if not (out / "spec.json").exists():
            raise FileNotFoundError(
                errno.ENOENT, "not found: nothing to collect", str(out / "spec.json")
            )
        paths = collect(out, expand(spec), tables=spec["tables"], lifetimes=spec["lifetimes"])
        print("\n".join(str(p) for p in paths.values()))
        return 0
    if args.dry_run:
        runs = expand(spec)
        done = sum(is_complete(out / "runs" / r.run_id) for r in runs)
        for r in runs:
            status = "done" if is_complete(out / "runs" / r.run_id) else "todo"
            print(f"{status}  {r.run_id}  [{r.label}]")
        print(f"{len(runs)} runs, {done} complete, results in {out}")
        return 0
    report = run_sweep(
        spec,
        out,
        jobs=args.jobs,
        backend=args.backend,
        address=args.address,
        retries=args.retries,
        progress=not args.no_progress,
    )
    print(report.text())
    return 0 if report.ok else 1


def add_sweep_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` sub-command to a ``refcla`` sub-parser set (standard library only)."""
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of training runs (task x scheme x capacity x phi x seed)",
        description="Run every incomplete run of a sweep spec (TOML or JSON), resumably, "
        "on a local process pool or on Ray, and write tidy CSV tables.",
    )
    p.add_argument("spec", help="sweep spec file (.toml on Python >= 3.11, or .json)")
    p.add_argument("--out", default=None, help="results folder (default runs/sweeps/NAME)")
    p.add_argument(
        "--jobs", type=int, default=None, help="parallel runs (default: the number of cores)"
    )
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (backend ray)")
    p.add_argument("--full", action="store_true", help="apply the spec's [full] table")
    p.add_argument("--seeds", type=int, default=None, help="override: seeds 0..SEEDS-1")
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="TrainConfig field for every run"
    )
    p.add_argument("--retries", type=int, default=1, help="retries of a failed run (default 1)")
    p.add_argument(
        "--run",
        default=None,
        metavar="MODULE:FUNCTION",
        help="run function instead of the spec's (e.g. validation.synthetic_run:synthetic_run)",
    )
    p.add_argument("--dry-run", action="store_true", help="list the runs and their status")
    p.add_argument("--collect", action="store_true", help="only rewrite the tidy tables")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m refcla.run.sweep SPEC ...``: the ``refcla sweep`` command on its own."""
    parser = argparse.ArgumentParser(prog="refcla-sweep")
    sub = parser.add_subparsers(dest="command")
    add_sweep_parser(sub)
    args = parser.parse_args(["sweep", *(argv if argv is not None else sys.argv[1:])])
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, OSError) as exc:
        print(f"refcla sweep: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    # Re-import under the package name so that the pool pickles refcla.run.sweep._execute.
    from refcla.run.sweep import main as _main

    sys.exit(_main())
