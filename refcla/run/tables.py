"""A sweep's tidy tables (``summary.csv``, ``episodes.csv``, ``eval.csv``) and compact runs.

``collect`` rebuilds the tables from the run folders. With the spec's ``tables =
"summary"`` only ``summary.csv`` is written (and stale ``episodes.csv``/``eval.csv`` are
removed): the per-episode and per-evaluation series stay in each run's own files, which
the figure scripts read, instead of a second copy that repeats the run keys on every row.

``compact_run`` applies the spec's ``lifetimes`` option to a finished run: ``"summary"``
replaces ``lifetimes.npz`` by ``lifetimes.json`` (:func:`lifetime_summary`: count,
mean, quantiles, the share equal to N, a histogram in units of N, the Fig. 4 record
counts), ``"none"`` deletes it, ``"full"`` keeps it. A run stays complete either way
(completeness is ``summary.json``, decision V5). Decision VA1.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Sequence
from pathlib import Path

from refcla.run.lock import RunLockedError, run_lock
from refcla.run.spec import LIFETIMES_CHOICES, TABLES_CHOICES, Run, expand

__all__ = [
    "EPISODE_COLUMNS",
    "EVAL_COLUMNS",
    "KEY_COLUMNS",
    "LIFETIME_BINS",
    "LIFETIME_QUANTILES",
    "collect",
    "compact_run",
    "is_complete",
    "lifetime_summary",
    "write_atomic",
]

#: The identifying columns of a run in every table.
KEY_COLUMNS = ("run_id", "label", "task", "scheme", "capacity", "phi", "seed")
#: The columns of a run's episodes.csv and eval.csv (``refcla.run.logs`` writes them).
EPISODE_COLUMNS = ("episode", "step", "return", "length")
EVAL_COLUMNS = ("step", "mean_return", "min_return", "max_return")


def is_complete(run_dir: str | os.PathLike) -> bool:
    """True when ``run_dir/summary.json`` exists and parses as a JSON object."""
    path = Path(run_dir) / "summary.json"
    try:
        return isinstance(json.loads(path.read_text(encoding="utf-8")), dict)
    except (OSError, ValueError):
        return False


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _read_csv(path: Path) -> list[dict]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))
    except OSError:
        return []


def _table(rows: list[dict], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _cell(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, dict | list):
        return json.dumps(value, sort_keys=True)
    return value


#: Quantiles of the lifetimes kept in ``lifetimes.json``.
LIFETIME_QUANTILES = (0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 0.999)
#: Histogram edges of the lifetimes in units of the capacity N (the last bin is open).
LIFETIME_BINS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 5.0, 10.0)


def lifetime_summary(arrays: dict, capacity: int) -> dict:
    """The figures' view of a run's lifetime arrays (``Trainer.lifetime_arrays``).

    ``lifetime`` (and ``swaps``, if present) become count, mean, s.d., min, max, the
    :data:`LIFETIME_QUANTILES` (linear interpolation), the share of lifetimes equal to
    ``capacity`` and the counts per :data:`LIFETIME_BINS` bin (a lifetime l falls in the
    bin ``edges[i] * N <= l < edges[i + 1] * N``; the last bin has no upper edge). The
    Fig. 4 records (``boundary_cause``) become their count per cause. Plain JSON values.
    """
    import numpy as np

    if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
        raise ValueError(f"capacity must be an int >= 1, got {capacity!r}")
    out: dict = {"format": "refcla.lifetimes.summary/1", "capacity": capacity}
    life = np.asarray(arrays.get("lifetime", np.zeros(0, dtype=np.int64)), dtype=np.float64)
    out["n"] = int(life.size)
    if life.size:
        edges = np.asarray(LIFETIME_BINS) * capacity
        idx = np.searchsorted(edges, life, side="right") - 1
        out.update(
            mean=float(life.mean()),
            sd=float(life.std(ddof=1)) if life.size > 1 else 0.0,
            min=float(life.min()),
            max=float(life.max()),
            quantiles={f"{q:g}": float(np.quantile(life, q)) for q in LIFETIME_QUANTILES},
            fraction_equal_capacity=float(np.mean(life == capacity)),
            bins_in_capacity=list(LIFETIME_BINS),
            bin_counts=np.bincount(idx, minlength=len(LIFETIME_BINS)).tolist(),
        )
    if "swaps" in arrays and np.asarray(arrays["swaps"]).size:
        swaps = np.asarray(arrays["swaps"], dtype=np.float64)
        out["swaps_mean"] = float(swaps.mean())
        out["fraction_swapped"] = float(np.mean(swaps > 0))
    if "boundary_cause" in arrays:
        cause = np.asarray(arrays["boundary_cause"], dtype=np.int64)
        out["boundary_records"] = int(cause.size)
        out["boundary_cause_counts"] = np.bincount(cause, minlength=3).tolist()
    return out


def compact_run(run_dir: str | os.PathLike, lifetimes: str) -> bool:
    """Apply a spec's ``lifetimes`` option to a complete run folder; True if it changed.

    ``"summary"`` writes ``lifetimes.json`` (:func:`lifetime_summary`, N from
    ``summary.json``'s ``capacity``) and then deletes ``lifetimes.npz``; ``"none"``
    deletes it; ``"full"``, an incomplete run or a run without the file change nothing.
    A run folder that another writer holds is left alone (False). Idempotent.
    """
    if lifetimes not in LIFETIMES_CHOICES:
        raise ValueError(f"lifetimes must be one of {list(LIFETIMES_CHOICES)}, got {lifetimes!r}")
    run_dir = Path(run_dir)
    npz = run_dir / "lifetimes.npz"
    if lifetimes == "full" or not npz.exists() or not is_complete(run_dir):
        return False
    try:
        with run_lock(run_dir):
            if lifetimes == "summary":
                import numpy as np

                summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
                with np.load(npz, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
                text = json.dumps(lifetime_summary(arrays, int(summary["capacity"])), indent=1)
                write_atomic(run_dir / "lifetimes.json", text + "\n")
            npz.unlink()
    except RunLockedError:
        return False
    return True


def collect(
    out: str | os.PathLike,
    runs: Sequence[Run] | None = None,
    attempts: dict | None = None,
    *,
    tables: str | None = None,
    lifetimes: str | None = None,
) -> dict[str, Path]:
    """Write the tidy tables of a results folder; compact its finished runs first.

    ``runs`` defaults to the runs of ``out/spec.json``; ``tables`` and ``lifetimes``
    default to that file's options (``"all"`` and ``"full"`` when it has none). With
    ``tables = "all"``: ``summary.csv``, ``episodes.csv`` and ``eval.csv``; with
    ``"summary"``: ``summary.csv`` only, and an older ``episodes.csv``/``eval.csv`` is
    removed. Each complete run gets :func:`compact_run`. Returns the paths written.
    """
    out = Path(out)
    if runs is None or tables is None or lifetimes is None:
        spec = json.loads((out / "spec.json").read_text(encoding="utf-8"))
        runs = expand(spec) if runs is None else runs
        tables = spec.get("tables", TABLES_CHOICES[0]) if tables is None else tables
        lifetimes = spec.get("lifetimes", LIFETIMES_CHOICES[0]) if lifetimes is None else lifetimes
    if tables not in TABLES_CHOICES:
        raise ValueError(f"tables must be one of {list(TABLES_CHOICES)}, got {tables!r}")
    attempts = attempts or {}
    series = tables == "all"
    summaries, episodes, evals = [], [], []
    summary_fields: list[str] = []
    for r in runs:
        rdir = out / "runs" / r.run_id
        key = r.key()
        row = dict(key, attempts=attempts.get(r.run_id, ""))
        if is_complete(rdir):
            compact_run(rdir, lifetimes)
            summary = json.loads((rdir / "summary.json").read_text(encoding="utf-8"))
            row["status"] = "done"
            for k, v in summary.items():
                if k in key:
                    continue
                if k not in summary_fields:
                    summary_fields.append(k)
                row[k] = _cell(v)
            if series:
                for e in _read_csv(rdir / "episodes.csv"):
                    episodes.append(dict(key, **{c: e.get(c, "") for c in EPISODE_COLUMNS}))
                for e in _read_csv(rdir / "eval.csv"):
                    evals.append(dict(key, **{c: e.get(c, "") for c in EVAL_COLUMNS}))
        else:
            row["status"] = "failed" if (rdir / "error.txt").exists() else "pending"
        summaries.append(row)
    paths = {"summary": out / "summary.csv"}
    columns = [*KEY_COLUMNS, "status", "attempts", *summary_fields]
    write_atomic(paths["summary"], _table(summaries, columns))
    for name, rows, cols in (
        ("episodes", episodes, EPISODE_COLUMNS),
        ("eval", evals, EVAL_COLUMNS),
    ):
        path = out / f"{name}.csv"
        if series:
            write_atomic(path, _table(rows, [*KEY_COLUMNS, *cols]))
            paths[name] = path
        else:
            path.unlink(missing_ok=True)  # a copy of the run files the spec does not keep
    return paths
