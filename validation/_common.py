"""Shared helpers of the validation scripts: paths, tables, bootstrap intervals, plot style.

Every figure script writes ``validation/figures/<name>.png`` and ``<name>.csv`` (the
numbers behind the plot), and reads training results from sweep folders under
``validation/results/<sweep name>/`` (layout: ``refcla.run.sweep``). The environment
variables ``REFCLA_FIGURES`` and ``REFCLA_RESULTS`` move either folder.
"""

from __future__ import annotations

import csv
import json
import os
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from refcla.envs.tasks import TASKS

HERE = Path(__file__).resolve().parent
#: Where the scripts write PNG and CSV (``$REFCLA_FIGURES`` overrides, e.g. in tests).
FIGURES = Path(os.environ.get("REFCLA_FIGURES", HERE / "figures"))
#: Where the sweep folders are read from (``$REFCLA_RESULTS`` overrides).
RESULTS = Path(os.environ.get("REFCLA_RESULTS", HERE / "results"))
SWEEPS = HERE / "sweeps"

#: Plot titles of the tasks (from the task table).
TASK_TITLES = {name: task.title for name, task in TASKS.items()}


def pyplot():
    """matplotlib.pyplot on the Agg backend with a readable default style."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "figure.dpi": 110,
            "savefig.dpi": 150,
            "font.size": 11,
            "axes.titlesize": 12,
            "axes.labelsize": 11,
            "legend.fontsize": 9.5,
            "axes.grid": True,
            "grid.alpha": 0.3,
        }
    )
    return plt


def save(fig, name: str, out: Path | None = None) -> Path:
    """Save ``fig`` as ``<out>/<name>.png`` (default ``validation/figures``)."""
    out = out or FIGURES
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.png"
    fig.savefig(path, bbox_inches="tight")
    return path


def write_csv(path: Path, rows: Iterable[dict | Sequence], columns: Sequence[str]) -> Path:
    """Write rows (dicts or sequences) under a header; floats keep full precision."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for row in rows:
            values = [row.get(c, "") for c in columns] if isinstance(row, dict) else list(row)
            w.writerow(_fmt(v) for v in values)
    return path


def _fmt(v: object) -> object:
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return "" if v is None else v


def read_csv(path: Path) -> list[dict]:
    """Rows of a CSV file as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def column_by_run(path: Path, column: str) -> dict[str, list[float]]:
    """One numeric column of a tidy table (``episodes.csv``, ``eval.csv``) per run, in
    file order: ``{run_id: [value, ...]}``."""
    out: dict[str, list[float]] = {}
    for row in read_csv(path):
        out.setdefault(row["run_id"], []).append(float(row[column]))
    return out


def read_json(path: Path) -> dict:
    """A JSON file as a dict."""
    return json.loads(Path(path).read_text())


def results_dir(name: str) -> Path:
    """``validation/results/<name>``, or ``$REFCLA_RESULTS/<name>`` when that is set."""
    return RESULTS / name


def done_runs(folder: Path) -> list[dict]:
    """The ``summary.csv`` rows of a sweep folder whose status is ``done``."""
    path = folder / "summary.csv"
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: run the sweep first (see validation/README.md)")
    return [r for r in read_csv(path) if r["status"] == "done"]


def bootstrap_ci(
    samples: np.ndarray, n_boot: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 and its percentile bootstrap interval (resampling the rows).

    ``samples`` has shape ``(n_seeds, n_points)``; NaN entries (a seed without that
    point) are left out of each column's mean. Returns ``(mean, low, high)``; with one
    seed the interval is the mean itself.
    """
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    with warnings.catch_warnings():  # an all-NaN column (or resample) gives NaN, silently
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(x, axis=0)
        n = x.shape[0]
        if n < 2:
            return mean, mean.copy(), mean.copy()
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, n, size=(n_boot, n))
        boots = np.nanmean(x[idx], axis=1)  # (n_boot, n_points)
        alpha = (1.0 - level) / 2.0
        low = np.nanquantile(boots, alpha, axis=0)
        high = np.nanquantile(boots, 1.0 - alpha, axis=0)
    return mean, low, high


def seeds_text(n: int) -> str:
    """``"n = 5 seeds"`` for plot annotations."""
    return f"n = {n} seed{'s' if n != 1 else ''}"


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (shorter at the start)."""
    x = np.asarray(x, dtype=np.float64)
    c = np.cumsum(np.insert(x, 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)
