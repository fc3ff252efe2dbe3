"""A sweep's tidy tables: ``summary.csv``, ``episodes.csv`` and ``eval.csv`` of its runs."""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Sequence
from pathlib import Path

from refcla.run.spec import Run, expand

__all__ = [
    "EPISODE_COLUMNS",
    "EVAL_COLUMNS",
    "KEY_COLUMNS",
    "collect",
    "is_complete",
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


def collect(
    out: str | os.PathLike, runs: Sequence[Run] | None = None, attempts: dict | None = None
) -> dict[str, Path]:
    """Write the tidy ``summary.csv``, ``episodes.csv`` and ``eval.csv`` of a results folder.

    ``runs`` defaults to the runs of ``out/spec.json``. Returns the paths written.
    """
    out = Path(out)
    if runs is None:
        runs = expand(json.loads((out / "spec.json").read_text(encoding="utf-8")))
    attempts = attempts or {}
    summaries, episodes, evals = [], [], []
    summary_fields: list[str] = []
    for r in runs:
        rdir = out / "runs" / r.run_id
        key = r.key()
        row = dict(key, attempts=attempts.get(r.run_id, ""))
        if is_complete(rdir):
            summary = json.loads((rdir / "summary.json").read_text(encoding="utf-8"))
            row["status"] = "done"
            for k, v in summary.items():
                if k in key:
                    continue
                if k not in summary_fields:
                    summary_fields.append(k)
                row[k] = _cell(v)
            for e in _read_csv(rdir / "episodes.csv"):
                episodes.append(dict(key, **{c: e.get(c, "") for c in EPISODE_COLUMNS}))
            for e in _read_csv(rdir / "eval.csv"):
                evals.append(dict(key, **{c: e.get(c, "") for c in EVAL_COLUMNS}))
        else:
            row["status"] = "failed" if (rdir / "error.txt").exists() else "pending"
        summaries.append(row)
    paths = {
        "summary": out / "summary.csv",
        "episodes": out / "episodes.csv",
        "eval": out / "eval.csv",
    }
    columns = [*KEY_COLUMNS, "status", "attempts", *summary_fields]
    write_atomic(paths["summary"], _table(summaries, columns))
    write_atomic(paths["episodes"], _table(episodes, [*KEY_COLUMNS, *EPISODE_COLUMNS]))
    write_atomic(paths["eval"], _table(evals, [*KEY_COLUMNS, *EVAL_COLUMNS]))
    return paths
