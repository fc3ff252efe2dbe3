r"""Sweep specs: read a spec file, resolve its options, expand it into runs with stable ids.

A sweep is the union of one or more grids. Each grid is a Cartesian product

.. math::  \text{task} \times \text{scheme} \times \text{capacity} \times \phi \times
           \text{seed},

and each point of it is one run with a config built from the spec's shared ``config``
table, the grid's own ``config`` table and the point's five coordinates, in that order
of precedence. :mod:`refcla.run.sweep` runs them; :mod:`refcla.run.tables` collects them.

Spec files
----------
A spec is a small TOML file (Python >= 3.11 reads it with ``tomllib``) or the same
structure as JSON (any Python)::

    name = "fig6_ip"                     # results go to <out>/ ; default out: runs/sweeps/<name>
    description = "Fig. 6 (a)"
    seeds = 5                            # seeds 0..4 for grids that give none (or a list)
    keep_checkpoints = false             # delete the checkpoint once a run is complete
    lifetimes = "full"                   # a finished run's lifetimes.npz: "full" (kept),
                                         # "summary" (lifetimes.json instead) or "none"
    tables = "all"                       # tidy tables: "all" or "summary" (summary.csv only)
    run = "refcla.run.sweep:train_run"       # the run function, "module:function"

    [config]                             # TrainConfig fields shared by every run
    steps = 20000

    [full]                               # applied by --full: the paper-sized sweep
    seeds = 30
    config = { steps = 100000 }          # merged into [config]
    # grid = [...]                       # if given, replaces the [[grid]] list

    [[grid]]
    label = "PER M=10000"                # legend text of the figure scripts
    task = "inverted_pendulum"           # a value or a list of values, for each axis
    scheme = "per"
    capacity = 10000                     # an int, or "equal:N" (PER at the memory of CLA at N)
    phi = 1.0
    config = { eval_every = 2000 }       # TrainConfig fields of this grid only

``phi`` matters only to ``per+cla``; for every other scheme it is set to 1 and the
duplicate points this creates are dropped. ``capacity = "equal:N"`` is the PER buffer
size M whose memory matches PER+CLA at buffer size N, M ≈ N + N_Extra (Eq. (10),
Table I), computed with ``refcla.replay.memory``.

``lifetimes`` and ``tables`` say what a results folder keeps (decision VA1); they are
not part of any run's configuration, so they change no run id, and a spec without them
keeps everything, as before.

This module imports only the standard library and the NumPy-free configs at import time,
so that building the ``refcla`` parser stays cheap.
"""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import itertools
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from refcla.envs.tasks import TASKS
from refcla.replay.config import ReplayConfig
from refcla.run.config import TrainConfig

__all__ = [
    "DEFAULT_RUN",
    "LIFETIMES_CHOICES",
    "TABLES_CHOICES",
    "Run",
    "config_hash",
    "equal_memory_capacity",
    "expand",
    "load_spec",
    "overrides",
    "parse_value",
    "resolve_spec",
    "run_id",
    "validate_runs",
]

#: The run function of a spec that names none.
DEFAULT_RUN = "refcla.run.sweep:train_run"

_AXES = ("task", "scheme", "capacity", "phi", "seed")
_SPEC_KEYS = {
    "name",
    "description",
    "seeds",
    "keep_checkpoints",
    "lifetimes",
    "tables",
    "run",
    "config",
    "full",
    "grid",
}
_GRID_KEYS = {"label", "config", *_AXES}
_FULL_KEYS = {"seeds", "config", "grid"}
#: What a finished run keeps of its lifetimes.npz (``lifetimes``) and which tidy tables
#: a results folder gets (``tables``); the first value is the default.
LIFETIMES_CHOICES = ("full", "summary", "none")
TABLES_CHOICES = ("all", "summary")


def load_spec(path: str | os.PathLike) -> dict:
    """Read a sweep spec from a ``.toml`` (Python >= 3.11) or ``.json`` file.

    Returns the raw dict; :func:`resolve_spec` checks it. Every problem with the file is
    one line naming it: ``FileNotFoundError`` when it does not exist, ``ValueError``
    for anything else (an unknown suffix, a folder, unreadable or non-UTF-8 bytes,
    malformed TOML/JSON with its line and column, a top level that is not a table, or
    TOML on a Python without ``tomllib``).
    """
    path = Path(path)
    if path.suffix not in (".json", ".toml"):
        raise ValueError(f"spec {path}: must be a .toml or .json file, got {path.name!r}")
    if path.is_dir():
        raise ValueError(f"spec {path} is a folder, not a spec file")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(errno.ENOENT, "no such spec file", str(path)) from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"spec {path} is not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise ValueError(f"spec {path}: {exc.strerror or exc}") from None
    if path.suffix == ".json":
        try:
            spec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"spec {path} is not valid JSON: {exc}") from None
    else:
        try:
            import tomllib
        except ImportError as exc:  # Python 3.10
            raise ValueError(
                f"{path}: TOML specs need Python >= 3.11 (tomllib); write the same "
                "structure as a .json spec instead"
            ) from exc
        try:
            spec = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"spec {path} is not valid TOML: {exc}") from None
    if not isinstance(spec, dict):
        raise ValueError(f"spec {path}: a spec must be a table/object at the top level")
    spec.setdefault("name", path.stem)
    return spec


def _as_list(value: object) -> list:
    return list(value) if isinstance(value, list | tuple) else [value]


def _seed_list(value: object, where: str) -> list[int]:
    if isinstance(value, bool):
        raise ValueError(f"{where}: seeds must be a positive int or a list of ints")
    if isinstance(value, int):
        if value < 1:
            raise ValueError(f"{where}: seeds must be >= 1, got {value}")
        return list(range(value))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        if len(set(value)) != len(value):
            raise ValueError(f"{where}: seeds must not repeat, got {value}")
        return list(value)
    raise ValueError(f"{where}: seeds must be a positive int or a non-empty list of ints >= 0")


def resolve_spec(
    spec: dict,
    *,
    full: bool = False,
    seeds: int | None = None,
    overrides: dict | None = None,
) -> dict:
    """Check ``spec`` and apply ``--full`` (its ``[full]`` table), ``--seeds`` and ``--set``.

    Returns a new, normalised spec: every axis is a list, ``seeds`` is a list of ints,
    ``config`` a dict. Raises ``ValueError`` naming the offending key.
    """
    if not isinstance(spec, dict):
        raise TypeError(f"spec must be a dict, got {type(spec).__name__}")
    unknown = set(spec) - _SPEC_KEYS
    if unknown:
        raise ValueError(f"unknown spec keys {sorted(unknown)}; allowed: {sorted(_SPEC_KEYS)}")
    name = spec.get("name", "sweep")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"name must be a non-empty folder name, got {name!r}")
    run = spec.get("run", DEFAULT_RUN)
    if not isinstance(run, str) or run.count(":") != 1:
        raise ValueError(f"run must be 'module:function', got {run!r}")
    run = {old: new for new, old in _HASHED_AS.items()}.get(run, run)  # 0.1 names
    config = spec.get("config", {})
    if not isinstance(config, dict):
        raise ValueError("config must be a table of TrainConfig fields")
    config = dict(config)
    top_seeds = _seed_list(spec.get("seeds", 1), "seeds")
    grids = spec.get("grid")
    fullspec = spec.get("full", {})
    if not isinstance(fullspec, dict) or set(fullspec) - _FULL_KEYS:
        raise ValueError(f"full must be a table with keys among {sorted(_FULL_KEYS)}")
    if full and "grid" in fullspec:
        grids = fullspec["grid"]
    if not isinstance(grids, list) or not grids:
        raise ValueError("a spec needs at least one [[grid]] table")
    if full:
        if "seeds" in fullspec:
            top_seeds = _seed_list(fullspec["seeds"], "full.seeds")
        if not isinstance(fullspec.get("config", {}), dict):
            raise ValueError("full.config must be a table of TrainConfig fields")
        config.update(fullspec.get("config", {}))
    if seeds is not None:
        top_seeds = _seed_list(seeds, "--seeds")
    if overrides:
        config.update(overrides)
    for axis in _AXES:
        if axis in config:
            raise ValueError(f"config must not set the axis {axis!r}; put it in a [[grid]]")
    keep = spec.get("keep_checkpoints", False)
    if not isinstance(keep, bool):
        raise ValueError(f"keep_checkpoints must be true or false, got {keep!r}")
    lifetimes = spec.get("lifetimes", LIFETIMES_CHOICES[0])
    if lifetimes not in LIFETIMES_CHOICES:
        raise ValueError(f"lifetimes must be one of {list(LIFETIMES_CHOICES)}, got {lifetimes!r}")
    tables = spec.get("tables", TABLES_CHOICES[0])
    if tables not in TABLES_CHOICES:
        raise ValueError(f"tables must be one of {list(TABLES_CHOICES)}, got {tables!r}")
    out_grids = [
        _resolve_grid(grid, f"grid[{g}]", top_seeds, seeds) for g, grid in enumerate(grids)
    ]
    return {
        "name": name,
        "description": str(spec.get("description", "")),
        "run": run,
        "keep_checkpoints": keep,
        "lifetimes": lifetimes,
        "tables": tables,
        "full": bool(full),
        "config": config,
        "grid": out_grids,
    }


def _resolve_grid(grid: object, where: str, top_seeds: list[int], seeds: int | None) -> dict:
    """One ``[[grid]]`` table checked and normalised (every axis a list)."""
    if not isinstance(grid, dict):
        raise ValueError(f"{where} must be a table")
    bad = set(grid) - _GRID_KEYS
    if bad:
        raise ValueError(f"{where}: unknown keys {sorted(bad)}; allowed: {sorted(_GRID_KEYS)}")
    gconf = grid.get("config", {})
    if not isinstance(gconf, dict) or set(gconf) & set(_AXES):
        raise ValueError(f"{where}.config must be a table of non-axis TrainConfig fields")
    label = grid.get("label")
    if label is not None and not isinstance(label, str):
        raise ValueError(f"{where}.label must be a string, got {label!r}")
    tasks = _as_list(grid.get("task", "inverted_pendulum"))
    schemes = _as_list(grid.get("scheme", "per+cla"))
    for axis, values in (("task", tasks), ("scheme", schemes)):
        if not values or not all(isinstance(v, str) and v for v in values):
            raise ValueError(f"{where}.{axis} must be a string or a list of strings")
    capacities = _as_list(grid.get("capacity", None))
    for cap in capacities:
        _check_capacity(cap, f"{where}.capacity")
    phis = _as_list(grid.get("phi", 1.0))
    for phi in phis:
        try:
            ReplayConfig(phi=phi)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}.{exc}") from None
    gseeds = _seed_list(grid["seed"], f"{where}.seed") if "seed" in grid else top_seeds
    if "seed" in grid and seeds is not None:
        gseeds = top_seeds
    return {
        "label": label,
        "task": tasks,
        "scheme": schemes,
        "capacity": capacities,
        "phi": [float(p) for p in phis],
        "seed": gseeds,
        "config": dict(gconf),
    }


def _check_capacity(cap: object, where: str) -> None:
    if cap is None:
        return
    if isinstance(cap, int) and not isinstance(cap, bool) and cap >= 1:
        return
    if isinstance(cap, str) and cap.startswith("equal:"):
        n = cap.split(":", 1)[1]
        if n.isdigit() and int(n) >= 1:
            return
    raise ValueError(f"{where} must be an int >= 1 or 'equal:N', got {cap!r}")


def equal_memory_capacity(task: str, capacity: int, config: dict) -> int:
    """PER buffer size M whose memory matches PER+CLA at buffer size N (M ≈ N + N_Extra).

    Table I: PER+CLA keeps N records plus N_Extra double words of lists, boundaries and
    pointers (Eq. (10)); M is that total in records, rounded to the nearest record.
    """
    from refcla.replay import memory

    return int(
        memory.equal_memory_capacity(
            task, capacity, n_segments=config.get("n_segments", ReplayConfig().n_segments)
        )
    )


@dataclasses.dataclass(frozen=True)
class Run:
    """One point of a sweep: its id, its label and the full config passed to the run."""

    run_id: str
    label: str
    config: dict

    def key(self) -> dict:
        """The identifying columns of this run in the tidy tables."""
        c = self.config
        return {
            "run_id": self.run_id,
            "label": self.label,
            "task": c.get("task"),
            "scheme": c.get("scheme"),
            "capacity": c.get("capacity"),
            "phi": c.get("phi"),
            "seed": c.get("seed"),
        }


#: Run functions under the names the run ids keep hashing (decision K8), so that a move
#: renames no committed run folder; a spec that names the old place gets the new one.
_HASHED_AS = {
    "refcla.run.sweep:train_run": "refcla.run.sweep:train_run",
    "validation.synthetic_run:synthetic_run": "refcla.run.sweep:synthetic_run",
}


def config_hash(config: dict, run: str = DEFAULT_RUN) -> str:
    """First 8 hex digits of the SHA-256 of the canonical JSON of ``config`` and ``run``."""
    run = _HASHED_AS.get(run, run)
    text = json.dumps({"config": config, "run": run}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def run_id(config: dict, run: str = DEFAULT_RUN) -> str:
    """Folder name of a run: task, scheme, capacity, φ, seed and the config hash."""
    task = str(config.get("task"))
    cap = config.get("capacity")
    parts = [
        (TASKS[task].short or task) if task in TASKS else task,
        str(config.get("scheme")),
        f"N{cap}" if cap is not None else "Ndefault",
        f"phi{config.get('phi', 1.0):g}",
        f"s{config.get('seed')}",
        config_hash(config, run),
    ]
    return "-".join(parts)


def _default_label(scheme: str, capacity: object, phi: float) -> str:
    cap = "default" if capacity is None else capacity
    name = "M" if scheme == "per" else "N"
    text = f"{scheme.upper() if scheme == 'per' else scheme} {name}={cap}"
    if scheme == "per+cla" and phi != 1.0:
        text += f" φ={phi:g}"
    return text


def expand(spec: dict) -> list[Run]:
    """All runs of a resolved spec, in grid order, without duplicates.

    ``phi`` is set to 1 for schemes other than ``per+cla``; ``capacity = "equal:N"`` is
    turned into the PER size of equal memory (``equal_memory_capacity``).
    """
    runs: list[Run] = []
    seen: set[str] = set()
    for grid in spec["grid"]:
        points = itertools.product(
            grid["task"], grid["scheme"], grid["capacity"], grid["phi"], grid["seed"]
        )
        for task, scheme, cap, phi, seed in points:
            config = dict(spec["config"])
            config.update(grid["config"])
            if scheme != "per+cla":
                phi = 1.0
            if isinstance(cap, str):
                cap = equal_memory_capacity(task, int(cap.split(":", 1)[1]), config)
            config.update(task=task, scheme=scheme, capacity=cap, phi=phi, seed=seed)
            rid = run_id(config, spec["run"])
            if rid in seen:
                continue
            seen.add(rid)
            label = grid["label"] or _default_label(scheme, cap, phi)
            runs.append(Run(rid, label, config))
    return runs


def validate_runs(runs: Iterable[Run], run: str) -> None:
    """Check every run's config by building its ``TrainConfig`` when the run is ``train_run``."""
    if run != DEFAULT_RUN:
        return
    for r in runs:
        try:
            TrainConfig.from_dict(r.config)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"run {r.run_id}: {exc}") from exc


def parse_value(text: str) -> object:
    """A ``--set`` value: JSON when it parses (numbers, true, null, lists), else the text."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def overrides(items: Sequence[str] | None) -> dict:
    """The fields of ``--set KEY=VALUE`` items (``-`` in a key read as ``_``)."""
    fields = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        fields[key.replace("-", "_")] = parse_value(value)
    return fields
