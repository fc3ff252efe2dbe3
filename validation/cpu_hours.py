r"""Compute taken by the validation sweeps: the "CPU-h taken" column of ``validation/README.md``.

For each sweep folder under ``validation/results/`` (or ``$REFCLA_RESULTS``) whose spec is
under ``validation/sweeps/``, reads the ``summary.json`` of every finished run and reports

* the finished runs against the protocol's: the runs of the spec file as committed
  (``refcla.run.spec.expand`` of it, with its own ``seeds``), matched by run id; finished
  runs of the folder outside that plan (another ``--seeds``, ``--full`` or ``--set``) are
  counted apart,
* the **complete seeds**: the seeds ``0 … s-1`` of which every run of the plan has
  finished (a seed-major campaign adds one complete pair to every comparison per seed),
* the **CPU-hours**: the sum of the finished runs' ``wall_time_s`` over 3,600 (all of
  the folder's finished runs). A run is one process
  on one BLAS thread, so its wall time is the core time it took; a resumed run's wall time
  accumulates over its sessions (the checkpoint carries it), so only the work since a lost
  checkpoint is missing. Runs in progress (no ``summary.json``) are not counted.

``python validation/cpu_hours.py [NAMES...]`` prints a Markdown table (every sweep with
results when no name is given).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from _common import RESULTS, SWEEPS

from refcla.run.spec import expand, load_spec, resolve_spec

COLUMNS = ("sweep", "finished runs", "complete seeds", "other finished runs", "CPU-h")


def plan(name: str) -> dict[str, int]:
    """``{run id: seed}`` of every run of ``validation/sweeps/<name>.toml`` as committed."""
    return {
        r.run_id: int(r.config["seed"])
        for r in expand(resolve_spec(load_spec(SWEEPS / f"{name}.toml")))
    }


def finished_runs(folder: Path) -> dict[str, float]:
    """``{run id: wall_time_s}`` of every run of a sweep folder with a ``summary.json`` (a
    finished run)."""
    out = {}
    for summary in sorted((folder / "runs").glob("*/summary.json")):
        wall = json.loads(summary.read_text()).get("wall_time_s")
        if (
            isinstance(wall, bool)
            or not isinstance(wall, int | float)
            or not math.isfinite(wall)
            or wall < 0
        ):
            raise ValueError(f"{summary}: wall_time_s is {wall!r}, not a duration in seconds")
        out[summary.parent.name] = float(wall)
    return out


def complete_seeds(planned: dict[str, int], finished: set[str]) -> int:
    """The largest s such that every planned run of seeds 0 … s-1 has finished."""
    seeds = sorted(set(planned.values()))
    done = 0
    for s in seeds:
        if s != done or any(rid not in finished for rid, seed in planned.items() if seed == s):
            break
        done += 1
    return done


def sweep_row(name: str, root: Path = RESULTS) -> dict:
    """The table row of one sweep."""
    planned = plan(name)
    finished = finished_runs(root / name)
    inside = [rid for rid in finished if rid in planned]
    seeds = len(set(planned.values()))
    return {
        "sweep": name,
        "finished runs": f"{len(inside)} of {len(planned)}",
        "complete seeds": f"{complete_seeds(planned, set(finished))} of {seeds}",
        "other finished runs": len(finished) - len(inside),
        "CPU-h": f"{sum(finished.values()) / 3600:.1f}",
    }


def markdown(rows: list[dict]) -> str:
    """A Markdown table of the rows."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(str(r[c]) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the table for the named sweeps (default: every spec with a results folder)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("names", nargs="*", help="sweep names (validation/sweeps/<name>.toml)")
    args = p.parse_args(argv)
    names = args.names or sorted(
        s.stem for s in SWEEPS.glob("*.toml") if (RESULTS / s.stem / "runs").is_dir()
    )
    for name in names:
        if not (SWEEPS / f"{name}.toml").is_file():
            p.error(f"no sweep spec validation/sweeps/{name}.toml")
    print(markdown([sweep_row(n) for n in names]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
