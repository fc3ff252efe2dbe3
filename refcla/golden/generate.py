"""Regenerate the golden files: ``refcla golden generate --out DIR``.

Each unit's generator (``refcla/golden/cases/``) builds its file; :func:`generate`
writes them in canonical JSON, their sidecars, and ``MANIFEST.json`` with the sha256 of
every file (the schemas included). The output is byte-deterministic: regenerating into
an empty folder with the same library versions reproduces the shipped ``data/`` exactly,
which CI checks.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from pathlib import Path

from refcla.golden.build import GENERATED_BY, CaseFile, library_versions
from refcla.golden.format import MANIFEST_SCHEMA, dumps, schema_dir, sha256_file

__all__ = ["GENERATORS", "generate", "build_manifest", "available_units"]

#: unit -> "module:function" of its generator, in the order the files are written.
GENERATORS: dict[str, str] = {
    "sumtree": "refcla.golden.cases.replay_cases:build_sumtree",
    "sampling": "refcla.golden.cases.replay_cases:build_sampling",
    "beta": "refcla.golden.cases.replay_cases:build_beta",
    "replacement": "refcla.golden.cases.replay_cases:build_replacement",
    "segment_table": "refcla.golden.cases.cla_cases:build_segment_table",
    "segmentation": "refcla.golden.cases.cla_cases:build_segmentation",
    "classification_swap": "refcla.golden.cases.cla_cases:build_classification_swap",
    "worked_example": "refcla.golden.cases.cla_cases:build_worked_example",
    "lifetimes": "refcla.golden.cases.cla_cases:build_lifetimes",
    "memory": "refcla.golden.cases.nn_cases:build_memory",
    "networks": "refcla.golden.cases.nn_cases:build_networks",
    "optimizers": "refcla.golden.cases.nn_cases:build_optimizers",
    "noise": "refcla.golden.cases.nn_cases:build_noise",
    "ddpg": "refcla.golden.cases.nn_cases:build_ddpg",
    "envs": "refcla.golden.cases.env_cases:build_envs",
    "end_to_end": "refcla.golden.cases.env_cases:build_end_to_end",
}


def _builder(spec: str) -> Callable[[], CaseFile]:
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def available_units() -> list[str]:
    """The units with a generator."""
    return list(GENERATORS)


def build_manifest(folder: Path) -> dict:
    """The manifest of the case files and sidecars in ``folder`` plus the shipped schemas."""
    files = []
    for path in sorted(folder.iterdir()):
        if path.suffix in (".json", ".npy") and path.name != "MANIFEST.json":
            files.append(
                {
                    "path": f"data/{path.name}",
                    "sha256": sha256_file(path),
                    "bytes": path.stat().st_size,
                }
            )
    for path in sorted(schema_dir().glob("*.json")):
        files.append(
            {
                "path": f"schema/{path.name}",
                "sha256": sha256_file(path),
                "bytes": path.stat().st_size,
            }
        )
    return {"schema": MANIFEST_SCHEMA, "generated_by": dict(GENERATED_BY), "files": files}


def generate(
    out: str | Path, units: Iterable[str] | None = None, log: Callable | None = None
) -> list[Path]:
    """Write the case files of ``units`` (default: all) and ``MANIFEST.json`` into ``out``.

    Returns the paths written. Existing files of other units in ``out`` are left alone
    (and listed in the manifest).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(GENERATORS) if units is None else list(units)
    unknown = [u for u in names if u not in GENERATORS]
    if unknown:
        raise ValueError(f"unknown units {unknown}; known: {list(GENERATORS)}")
    versions = library_versions()
    written = []
    for unit in names:
        case_file = _builder(GENERATORS[unit])()
        doc = case_file.document(versions)
        path = out / f"{unit}.json"
        path.write_text(dumps(doc), encoding="utf-8")
        written.append(path)
        for name, blob in sorted(case_file.sidecars.items()):
            (out / name).write_bytes(blob)
            written.append(out / name)
        if log is not None:
            log(f"wrote {path.name}: {doc['numberOfTests']} tests")
    manifest = out / "MANIFEST.json"
    manifest.write_text(dumps(build_manifest(out)), encoding="utf-8")
    written.append(manifest)
    return written
