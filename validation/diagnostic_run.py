r"""A training run that also measures its buffer: the diagnostics of protocol v1's claims.

``diagnostic_run`` trains exactly as ``refcla.run.sweep:train_run`` (the same ``Trainer``,
the same random streams, the same files, bit for bit) and writes one more file,
``diagnostics.csv``. It only reads the run's state: it wraps the buffer's public
``sample``, ``sample_into`` (the fast path) and ``segment`` methods on the instance,
calls them unchanged, and looks at what they return and at public attributes
(``replay.lifetime.birth``, ``replay.steps``, ``replay.lower_bounds``,
``replay.segment_of``, ``replay.get``). Use it with ``refcla
sweep SPEC --run validation.diagnostic_run:diagnostic_run`` or as a spec's ``run``.

What it measures (decision VA2)
-------------------------------
Per mini-batch of K sampled addresses :math:`i_1 \dots i_K` at environment step t:

* the **mean age** of the sampled experiences, :math:`\frac1K \sum_k (T - b_{i_k})`,
  with :math:`b` the write count at the experience's birth (``LifetimeTracker.birth``,
  which follows swaps) and :math:`T` the writes so far (``replay.steps``): the newest
  experience has age 1; the **mean age of the buffer**, the same over every stored slot;
* the **lag-1 autocorrelation** of the states of the batch ordered by birth: with
  :math:`x_{k,d}` the d-th state coordinate of the k-th oldest sample and
  :math:`\bar x_d` its batch mean,

  .. math::  r_1 = \frac{1}{D'} \sum_{d} \frac{\sum_{k=1}^{K-1} (x_{k,d} - \bar x_d)
             (x_{k+1,d} - \bar x_d)}{\sum_{k=1}^{K} (x_{k,d} - \bar x_d)^2},

  the usual autocorrelation estimator per coordinate, averaged over the D' coordinates
  that vary within the batch (a batch in which none varies gives no value). A sample
  drawn twice stays in the batch (the learner sees it twice).

Both are averaged over the mini-batches of each window of ``eval_every`` steps
(``kind = batch`` rows: ``step`` is the window's end, or the run's last step, ``count``
its mini-batches).

At every segmentation (``per+cla``; Alg. 2), with :math:`|\delta^{\rm fresh}|` the TD
errors of all N stored records under the current networks (computed on a copy of the
agent, so the run's own work buffers are untouched) and :math:`LB^{\rm fresh}` the
boundaries of a segmentation of all N of them (Eq. (9) with n = N):

* ``stale_boundaries``: the share of records with
  :math:`{\rm class}(|\delta^{\rm fresh}|; LB^{\rm old}) \ne {\rm class}(|\delta^{\rm
  fresh}|; LB^{\rm fresh})`, :math:`LB^{\rm old}` the boundaries in use until now (set N
  steps ago; empty at the first segmentation) -- how stale the boundaries have become;
* ``stale_lists``: the share whose list (``segment_of``, set at the last segmentation and
  carried by the swaps) differs from :math:`{\rm class}(|\delta^{\rm fresh}|; LB^{\rm
  fresh})` -- how stale the classes of the stored records are;
* ``stale_new``: as ``stale_boundaries`` for the boundaries this segmentation has just
  set from its φN records -- the error φ < 1 makes at once (0 for φ = 1).

(``kind = segmentation`` rows, ``step`` the environment step.) Segmentations continue
after ``stop_at_target`` stops the swaps; ``summary.json``'s ``target_stop_step`` says
from where the boundaries are no longer used.

Resuming: at every checkpoint the rows so far go to ``diagnostics.partial.json`` with the
step; a resumed run continues them when that step is the checkpoint's, and otherwise
starts the run over (so that the diagnostics always cover the whole run).
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
from pathlib import Path

import numpy as np

from refcla.run.lock import run_lock
from refcla.run.tables import write_atomic

__all__ = ["DIAGNOSTIC_COLUMNS", "BufferDiagnostics", "diagnostic_run", "lag1_autocorrelation"]

#: Columns of ``diagnostics.csv``.
DIAGNOSTIC_COLUMNS = (
    "kind",
    "step",
    "count",
    "mean_sample_age",
    "mean_buffer_age",
    "lag1_autocorr",
    "stale_boundaries",
    "stale_lists",
    "stale_new",
)
DIAGNOSTICS_NAME = "diagnostics.csv"
PARTIAL_NAME = "diagnostics.partial.json"


def lag1_autocorrelation(states: np.ndarray) -> float:
    """Mean over the varying coordinates of the lag-1 autocorrelation of rows in order.

    ``states`` has shape ``(K, D)`` with K >= 2, rows in the order of the series. Returns
    NaN when no coordinate varies. See the module docstring for the formula.
    """
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"states must have shape (K >= 2, D), got {x.shape}")
    xc = x - x.mean(axis=0)
    den = np.einsum("kd,kd->d", xc, xc)
    num = np.einsum("kd,kd->d", xc[1:], xc[:-1])
    ok = den > 0.0
    if not ok.any():
        return math.nan
    return float(np.mean(num[ok] / den[ok]))


class BufferDiagnostics:
    """Observes a ``Trainer``'s buffer without changing it; collects the rows of the CSV.

    ``attach(trainer)`` wraps ``trainer.replay.sample`` and, for a segmented buffer,
    ``trainer.replay.segment`` on the instance. ``rows()`` gives the CSV rows so far.
    """

    def __init__(self, window: int) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"window must be an int >= 1, got {window!r}")
        self.window = window
        self.segment_rows: list[dict] = []
        self._batch_rows: dict[int, list[float]] = {}  # window end -> sums
        self.batches_seen = 0

    # -- state for resuming ------------------------------------------------------------
    def state(self) -> dict:
        """Plain-JSON state (``restore`` reads it back)."""
        return {
            "window": self.window,
            "segment_rows": self.segment_rows,
            "batch_sums": {str(k): v for k, v in self._batch_rows.items()},
            "batches_seen": self.batches_seen,
        }

    def restore(self, state: dict) -> None:
        """Continue from ``state()`` of an earlier run of the same config."""
        if state.get("window") != self.window:
            raise ValueError("diagnostics state has another window")
        self.segment_rows = list(state["segment_rows"])
        self._batch_rows = {int(k): list(v) for k, v in state["batch_sums"].items()}
        self.batches_seen = int(state["batches_seen"])

    # -- observation -------------------------------------------------------------------
    def attach(self, trainer: object) -> None:
        """Wrap the buffer's ``sample`` (and ``segment``) of ``trainer`` on the instance."""
        replay = trainer.replay
        if replay.lifetime is None:
            raise ValueError("diagnostics need a buffer that tracks lifetimes (births)")
        # Both ways of drawing a mini-batch: sample, and the fast path sample_into
        # (a reused output, read here before the next draw overwrites it).
        for name in ("sample", "sample_into"):
            if hasattr(replay, name):
                setattr(replay, name, self._observed(trainer, getattr(replay, name)))
        if hasattr(replay, "segment") and hasattr(replay, "lower_bounds"):
            segment = replay.segment

            def observed_segment(td_fn):
                before = self._before_segment(trainer)
                segment(td_fn)
                self._after_segment(trainer, before)

            replay.segment = observed_segment

    def _observed(self, trainer: object, draw: object) -> object:
        def observed_draw(*args, **kwargs):
            batch = draw(*args, **kwargs)
            self._observe_batch(trainer, batch)
            return batch

        return observed_draw

    def _observe_batch(self, trainer: object, batch: object) -> None:
        replay = trainer.replay
        births = replay.lifetime.birth
        now = replay.steps
        b = births[batch.indices]
        stored = births[births >= 0]
        order = np.argsort(b, kind="stable")
        r1 = lag1_autocorrelation(batch.obs[order]) if b.size >= 2 else math.nan
        end = min(((trainer.t - 1) // self.window + 1) * self.window, trainer.config.steps)
        sums = self._batch_rows.setdefault(end, [0.0, 0.0, 0.0, 0.0, 0.0])
        sums[0] += 1.0
        sums[1] += float(now - b.mean())
        sums[2] += float(now - stored.mean())
        if not math.isnan(r1):
            sums[3] += r1
            sums[4] += 1.0
        self.batches_seen += 1

    def _before_segment(self, trainer: object) -> dict:
        from refcla.replay.cla_kernels import classify_many, segment_ranks, segmentation

        replay = trainer.replay
        N = replay.capacity
        data = replay.get(np.arange(N, dtype=np.int64))
        agent = copy.deepcopy(trainer.agent)  # its own work buffers: the run's stay as they are
        fresh = np.abs(
            np.asarray(
                agent.td_errors(data.obs, data.act, data.rew, data.next_obs, data.done),
                dtype=np.float64,
            )
        )
        S = replay.n_segments
        ranks = segment_ranks(N, S, float(replay.tanh_c))
        lb_fresh = segmentation(fresh, N, replay.write_pointer, ranks, S)[1]
        fresh_class = classify_many(fresh, lb_fresh)
        row = {"kind": "segmentation", "step": trainer.t, "count": N}
        if replay.segmented:
            old = classify_many(fresh, np.asarray(replay.lower_bounds, dtype=np.float64))
            row["stale_boundaries"] = float(np.mean(old != fresh_class))
            row["stale_lists"] = float(np.mean(np.asarray(replay.segment_of) != fresh_class))
        return {"row": row, "fresh": fresh, "fresh_class": fresh_class}

    def _after_segment(self, trainer: object, before: dict) -> None:
        from refcla.replay.cla_kernels import classify_many

        lb = np.asarray(trainer.replay.lower_bounds, dtype=np.float64)
        new = classify_many(before["fresh"], lb)
        row = dict(before["row"], stale_new=float(np.mean(new != before["fresh_class"])))
        self.segment_rows.append(row)

    # -- output ------------------------------------------------------------------------
    def rows(self) -> list[dict]:
        """The batch rows (one per window with mini-batches) then the segmentation rows."""
        out = []
        for end in sorted(self._batch_rows):
            n, age, buf, r1, n_r1 = self._batch_rows[end]
            out.append(
                {
                    "kind": "batch",
                    "step": end,
                    "count": int(n),
                    "mean_sample_age": age / n,
                    "mean_buffer_age": buf / n,
                    "lag1_autocorr": r1 / n_r1 if n_r1 else math.nan,
                }
            )
        return out + self.segment_rows

    def write(self, out_dir: Path) -> Path:
        """Write ``diagnostics.csv`` (atomically) into ``out_dir``; return its path."""
        import io

        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(DIAGNOSTIC_COLUMNS), lineterminator="\n")
        w.writeheader()
        for row in self.rows():
            w.writerow({k: _cell(v) for k, v in row.items()})
        path = Path(out_dir) / DIAGNOSTICS_NAME
        write_atomic(path, buf.getvalue())
        return path


def _cell(v: object) -> object:
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def diagnostic_run(config: dict, out: str | os.PathLike) -> dict:
    """Train as ``train_run`` does and write ``diagnostics.csv`` beside the run's files.

    ``config`` holds ``TrainConfig`` fields (checked as ``train_run`` checks them); the
    diagnostics' window is ``eval_every``. Resumes from the folder's checkpoint when it
    belongs to the same config and ``diagnostics.partial.json`` is at the checkpoint's
    step; otherwise trains from the start. Returns the summary.
    """
    from refcla.run.train import CHECKPOINT_NAME, CheckpointError, TrainConfig, Trainer

    out = Path(out)
    cfg = TrainConfig.from_dict(config)
    with run_lock(out):
        diag = BufferDiagnostics(cfg.eval_every)
        trainer = None
        checkpoint, partial = out / CHECKPOINT_NAME, out / PARTIAL_NAME
        if checkpoint.exists() and partial.exists():
            try:
                resumed = Trainer.resume(checkpoint)
                state = json.loads(partial.read_text(encoding="utf-8"))
                if resumed.config.to_dict() == cfg.to_dict() and state.get("t") == resumed.t:
                    diag.restore(state["diagnostics"])
                    trainer = resumed
            except (CheckpointError, OSError, EOFError, ValueError, KeyError, TypeError):
                diag = BufferDiagnostics(cfg.eval_every)
                trainer = None
        if trainer is None:
            trainer = Trainer(cfg)
        diag.attach(trainer)
        save = trainer.save

        def save_with_diagnostics(path):
            save(path)
            text = json.dumps({"t": trainer.t, "diagnostics": diag.state()})
            write_atomic(Path(path).with_name(PARTIAL_NAME), text + "\n")

        trainer.save = save_with_diagnostics
        write_results = trainer.write_results
        updates_before = trainer.n_updates

        def write_diagnostics_first(out_dir, summary):
            # Before summary.json, which makes the run complete (V5).
            if trainer.n_updates > updates_before and diag.batches_seen == 0:
                raise RuntimeError(
                    "diagnostic_run saw no mini-batch: the trainer no longer samples "
                    "through replay.sample, so the diagnostics cannot be taken"
                )
            diag.write(out_dir)
            write_results(out_dir, summary)

        trainer.write_results = write_diagnostics_first
        summary = trainer.run(out)
        partial.unlink(missing_ok=True)
        return summary


#: ``refcla sweep`` checks each run's config as a ``TrainConfig`` before the first run.
diagnostic_run.train_config = True
