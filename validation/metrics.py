r"""Per-run metrics of protocol v1, read from a sweep's run folders.

A results folder (``refcla.run.sweep``) holds ``summary.csv`` and ``runs/<id>/`` with
``config.json``, ``episodes.csv``, ``eval.csv``, ``summary.json`` (and, from
``validation/diagnostic_run.py``, ``diagnostics.csv``). :func:`load_runs` reads every
finished run of a folder, whether the sweep is complete or half done, so that each
script can say how many seeds each arm has.

The metrics (``docs/validation.md``, protocol v1, "Metrics"):

1. *Paper's metric*, from the training returns :math:`R_1, R_2, \dots` of the episodes:
   **steps to solved**, the step at the end of the first episode E >= 100 with
   :math:`\frac{1}{100}\sum_{e=E-99}^{E} R_e \ge R^*` (950 IP, 9100 IDP; the
   definition of ``Trainer.summary``'s ``solved_step``), None when never; **episodes to
   solved**, that E; the **mean training return over episodes 1 … E** (E chosen per
   comparison: the fewest episodes any of its runs completed).
2. *Evaluation metric*, from the evaluations :math:`(t_k, G_k)`: the **run-mean**
   :math:`\frac1K\sum_k G_k`; the **normalised area** under the curve, the trapezoid
   area from the first to the last evaluation divided by that span of steps (both equal
   the same scalar on an even grid); the **final** evaluation :math:`G_K`.
3. *Stability*: **drops**, the number of evaluations k, after the first one above half
   the evaluation target, with :math:`G_k < \tfrac12 \max_{j<k} G_j`.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from refcla.envs.tasks import TASKS

__all__ = [
    "Run",
    "drops",
    "eval_area",
    "load_runs",
    "mean_return_first",
    "run_metrics",
    "solved",
]

#: The trailing window of the solved criterion (episodes).
SOLVED_WINDOW = 100


@dataclass
class Run:
    """One finished run: its keys, config, summary and series."""

    run_id: str
    label: str
    config: dict
    summary: dict
    episodes: np.ndarray  # (n, 4): episode, step, return, length
    evals: np.ndarray  # (k, 2): step, mean return
    folder: Path
    diagnostics: list[dict] = field(default_factory=list)

    @property
    def seed(self) -> int:
        """The run's seed."""
        return int(self.config["seed"])

    @property
    def task(self) -> str:
        """The run's task name."""
        return str(self.config["task"])

    @property
    def returns(self) -> np.ndarray:
        """Training return of each episode, in order."""
        return self.episodes[:, 2]


def _read_rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def load_runs(folder: str | Path) -> list[Run]:
    """Every run of ``folder`` whose status in ``summary.csv`` is ``done``, in table order.

    Reads each run's own files (``runs/<id>/``), so a folder written with ``tables =
    "summary"`` works as well as one with the aggregated tables. Raises
    ``FileNotFoundError`` naming ``summary.csv`` when the folder has none.
    """
    folder = Path(folder)
    table = folder / "summary.csv"
    if not table.exists():
        raise FileNotFoundError(f"{table} not found: run the sweep first (validation/README.md)")
    runs = []
    for row in _read_rows(table):
        if row.get("status") != "done":
            continue
        rdir = folder / "runs" / row["run_id"]
        ep = _read_rows(rdir / "episodes.csv")
        ev = _read_rows(rdir / "eval.csv")
        diag = rdir / "diagnostics.csv"
        runs.append(
            Run(
                run_id=row["run_id"],
                label=row["label"],
                config=json.loads((rdir / "config.json").read_text(encoding="utf-8")),
                summary=json.loads((rdir / "summary.json").read_text(encoding="utf-8")),
                episodes=np.array(
                    [[float(e[c]) for c in ("episode", "step", "return", "length")] for e in ep],
                    dtype=np.float64,
                ).reshape(-1, 4),
                evals=np.array(
                    [[float(e["step"]), float(e["mean_return"])] for e in ev], dtype=np.float64
                ).reshape(-1, 2),
                folder=rdir,
                diagnostics=_read_rows(diag) if diag.exists() else [],
            )
        )
    return runs


def solved(episodes: np.ndarray, threshold: float) -> tuple[int | None, int | None]:
    """(steps, episodes) to solved: the first trailing 100-episode mean >= ``threshold``.

    ``episodes`` is the (n, 4) array of :class:`Run` (episode, step, return, length).
    Returns ``(None, None)`` when the criterion is never met (or n < 100).
    """
    r = np.asarray(episodes, dtype=np.float64)
    if r.shape[0] < SOLVED_WINDOW:
        return (None, None)
    window = np.convolve(r[:, 2], np.ones(SOLVED_WINDOW) / SOLVED_WINDOW, mode="valid")
    hit = np.nonzero(window >= threshold)[0]
    if not hit.size:
        return (None, None)
    e = int(hit[0]) + SOLVED_WINDOW - 1
    return (int(r[e, 1]), int(r[e, 0]))


def mean_return_first(returns: np.ndarray, n_episodes: int) -> float:
    """Mean training return over episodes 1 … ``n_episodes`` (NaN if the run has fewer)."""
    r = np.asarray(returns, dtype=np.float64)
    if n_episodes < 1 or r.size < n_episodes:
        return math.nan
    return float(r[:n_episodes].mean())


def eval_area(evals: np.ndarray) -> float:
    """Trapezoid area under the evaluation curve over its span of steps, per step."""
    e = np.asarray(evals, dtype=np.float64)
    if e.shape[0] == 0:
        return math.nan
    if e.shape[0] == 1 or e[-1, 0] == e[0, 0]:
        return float(e[:, 1].mean())
    x, y = e[:, 0], e[:, 1]
    return float(np.sum((x[1:] - x[:-1]) * (y[1:] + y[:-1]) / 2.0) / (x[-1] - x[0]))


def drops(returns: np.ndarray, target: float) -> int:
    """Evaluations below half the best so far, after the first one above half the target."""
    g = np.asarray(returns, dtype=np.float64)
    above = np.nonzero(g > 0.5 * target)[0]
    if not above.size:
        return 0
    count, best = 0, float(g[: above[0] + 1].max())
    for v in g[above[0] + 1 :]:
        if v < 0.5 * best:
            count += 1
        best = max(best, float(v))
    return count


def evaluation_window(run: Run) -> np.ndarray:
    """The evaluations the evaluation metrics read (protocol v1.2): a run that may end
    once solved (``stop_when_solved``) is read up to its ``min_steps``, the window every
    run of the comparison covers; any other run is read whole."""
    window = run.config.get("min_steps") if run.config.get("stop_when_solved") else None
    if not window:
        return run.evals
    return run.evals[run.evals[:, 0] <= window]


def run_metrics(run: Run) -> dict:
    """The per-run scalars of protocol v1 (the E-dependent one is left to the comparison)."""
    info = TASKS[run.task]
    steps, episodes = solved(run.episodes, info.solved_threshold)
    evals = evaluation_window(run)
    ev = evals[:, 1]
    return {
        "steps_to_solved": steps,
        "episodes_to_solved": episodes,
        "n_episodes": int(run.episodes.shape[0]),
        "run_mean_eval": float(ev.mean()) if ev.size else math.nan,
        "eval_area": eval_area(evals),
        "final_eval": float(ev[-1]) if ev.size else math.nan,
        "drops": drops(ev, info.eval_target),
        "steps": int(run.summary.get("steps", run.config.get("steps", 0))),
        "target_stop_step": run.summary.get("target_stop_step"),
    }
