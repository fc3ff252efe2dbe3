"""A training run's logs: the rows it keeps and the CSV files it writes as it goes."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["CsvLogs", "Log"]


@dataclass
class Log:
    """A run's episode and evaluation rows, as checkpointed."""

    episodes: list = field(default_factory=list)  # (episode, step, return, length)
    evals: list = field(default_factory=list)  # (step, mean, min, max)


class CsvLogs:
    """episodes.csv and eval.csv, written row by row so a long run can be watched.

    On resume the files are rewritten from the checkpoint's log first, so they never
    hold rows from after the checkpoint.
    """

    def __init__(self, out_dir: Path, log: Log) -> None:
        self._files = []
        self._episodes = self._open(
            out_dir / "episodes.csv", ["episode", "step", "return", "length"]
        )
        self._evals = self._open(
            out_dir / "eval.csv", ["step", "mean_return", "min_return", "max_return"]
        )
        for row in log.episodes:
            self.episode(row, flush=False)
        for row in log.evals:
            self.evaluation(row, flush=False)
        self._flush()

    def _open(self, path: Path, header: list[str]):
        fh = open(path, "w", newline="")  # closed in close()
        self._files.append(fh)
        writer = csv.writer(fh)
        writer.writerow(header)
        return writer

    def _flush(self) -> None:
        for fh in self._files:
            fh.flush()

    def episode(self, row: tuple, flush: bool = True) -> None:
        ep, step, ret, length = row
        self._episodes.writerow([ep, step, repr(float(ret)), length])
        if flush:
            self._flush()

    def evaluation(self, row: tuple, flush: bool = True) -> None:
        self._evals.writerow([row[0], *(repr(float(x)) for x in row[1:])])
        if flush:
            self._flush()

    def close(self) -> None:
        for fh in self._files:
            fh.close()
