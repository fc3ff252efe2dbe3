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
from refcla.run.spec import load_spec, resolve_spec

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
    """Mean over axis 0 and its BCa bootstrap interval per column (``scipy.stats.bootstrap``).

    ``samples`` has shape ``(n_seeds, n_points)``; NaN entries (a seed without that
    point) are left out of their column. Returns ``(mean, low, high)``. A column with
    fewer than 2 values, or whose values are all equal, has the mean at both ends; where
    BCa is undefined the percentile interval of the same resamples is used. The interval
    is a 95 % one only for n >= 10 seeds (``stats.interval_label``); the scripts say so.
    """
    from scipy import stats as sps

    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    with warnings.catch_warnings():  # an all-NaN column gives NaN, silently
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(x, axis=0)
    low, high = mean.copy(), mean.copy()
    valid = ~np.isnan(x)
    groups: dict[bytes, list[int]] = {}
    for j in range(x.shape[1]):
        groups.setdefault(valid[:, j].tobytes(), []).append(j)
    alpha = (1.0 - level) / 2.0
    for key, cols in groups.items():
        rows = np.frombuffer(key, dtype=np.bool_)
        if rows.sum() < 2:
            continue
        data = x[rows][:, cols]
        varying = np.ptp(data, axis=0) > 0
        if not varying.any():
            continue
        data = data[:, varying]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = sps.bootstrap(
                (data,),
                np.mean,
                axis=0,
                vectorized=True,
                n_resamples=n_boot,
                confidence_level=level,
                method="BCa",
                random_state=np.random.default_rng(seed),
            )
        lo = np.asarray(res.confidence_interval.low, dtype=np.float64)
        hi = np.asarray(res.confidence_interval.high, dtype=np.float64)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
        if bad.any():
            dist = np.asarray(res.bootstrap_distribution)[bad]
            lo[bad] = np.quantile(dist, alpha, axis=-1)
            hi[bad] = np.quantile(dist, 1.0 - alpha, axis=-1)
        idx = np.asarray(cols)[varying]
        low[idx], high[idx] = lo, hi
    return mean, low, high


def error_bars(mean: np.ndarray, low: np.ndarray, high: np.ndarray) -> list[np.ndarray]:
    """Matplotlib's ``[below, above]`` error lengths of an interval, never negative (a BCa
    interval need not contain the mean; rounding can put a bound a hair past it)."""
    m, lo, hi = (np.asarray(v, dtype=np.float64) for v in (mean, low, high))
    return [np.clip(m - lo, 0.0, None), np.clip(hi - m, 0.0, None)]


def quartiles(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, 25th and 75th percentile over axis 0, NaN entries left out."""
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q25, med, q75 = np.nanquantile(x, [0.25, 0.5, 0.75], axis=0)
    return med, q25, q75


def memory_of(task: str, scheme: str, capacity: int) -> tuple[float, float]:
    """The paper's memory of a buffer: (M in records, KB), Table I / Eq. (10).

    PER and per+smallest keep their N records; PER+CLA N records plus N_Extra
    (``refcla.replay.memory``).
    """
    from refcla.replay import memory

    paper = memory.memory_report(task, scheme, int(capacity))["paper"]
    records = paper["total_words"] / paper["record_words"]
    return float(records), float(paper["total_kb"])


def arm_legend(task: str, scheme: str, capacity: int, label: str | None = None) -> str:
    """Legend text of an arm with its memory: ``"PER+CLA N=669 (M = 697.6 rec., 133.9 KB)"``."""
    records, kb = memory_of(task, scheme, capacity)
    name = label or f"{scheme} N={capacity}"
    return f"{name.split(' (')[0]} (M = {records:,.1f} rec., {kb:,.1f} KB)"


def arm_counts_text(counts: dict[str, int], expected: int | None = None) -> str:
    """``"n = 30 per arm"`` or, for a sweep half done, ``"n per arm: A 12, B 11"``."""
    values = set(counts.values())
    if len(values) == 1:
        n = values.pop()
        tail = f" of {expected}" if expected and n < expected else ""
        return f"n = {n}{tail} seeds per arm"
    return "n per arm: " + ", ".join(f"{k} {v}" for k, v in counts.items())


def _without_seeds(spec: dict) -> tuple:
    grids = [{k: v for k, v in g.items() if k != "seed"} for g in spec["grid"]]
    return spec["run"], spec["config"], grids


def planned_seeds(folder: Path) -> int | None:
    """Seeds per arm the sweep plans (None when its ``spec.json`` cannot say).

    A sweep run seed-major (``--seeds 5``, then 6, ...) records only the seeds run so far
    in ``spec.json``; when the folder ran the committed ``validation/sweeps/<name>.toml``
    (the same run function, config and grid, seeds apart), the plan is that spec's seeds.
    """
    try:
        ran = read_json(folder / "spec.json")
        seeds = max(len(g["seed"]) for g in ran["grid"])
        path = SWEEPS / f"{ran['name']}.toml"
        if path.is_file():
            plan = resolve_spec(load_spec(path))
            if _without_seeds(plan) == _without_seeds(ran):
                seeds = max(seeds, max(len(g["seed"]) for g in plan["grid"]))
        return seeds
    except (OSError, KeyError, TypeError, ValueError):
        return None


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
