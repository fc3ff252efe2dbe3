"""Check the installed refcla against the shipped golden files: ``refcla golden verify``.

Verification fails loudly: a missing or extra file, a checksum that differs from the
manifest, an unknown schema version or a schema violation raises
:class:`~refcla.golden.format.GoldenFormatError` before any case runs; then every case
runs through the reference adapter and any mismatch fails the report.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from refcla.golden.format import (
    MANIFEST_SCHEMA,
    GoldenFormatError,
    data_dir,
    load_schema,
    package_dir,
    sha256_file,
    validate,
)
from refcla.golden.runner import Report, load_cases, run_cases

__all__ = ["verify_manifest", "case_files", "verify", "check_adapter"]


def verify_manifest(folder: str | Path | None = None) -> list[Path]:
    """Check ``MANIFEST.json`` of ``folder`` (default: the shipped data); return the case files.

    Raises :class:`GoldenFormatError` on a missing manifest or file, a file the manifest
    does not list, or a sha256 mismatch.
    """
    folder = Path(folder) if folder is not None else data_dir()
    manifest_path = folder / "MANIFEST.json"
    if not manifest_path.is_file():
        raise GoldenFormatError(f"missing manifest {manifest_path}")
    manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    if not isinstance(manifest, dict) or manifest.get("schema") != MANIFEST_SCHEMA:
        raise GoldenFormatError(
            f"manifest: unknown schema version {manifest.get('schema')!r}; expected "
            f"{MANIFEST_SCHEMA!r}"
        )
    problems = validate(manifest, load_schema(MANIFEST_SCHEMA))
    if problems:
        raise GoldenFormatError("manifest: schema violations:\n  " + "\n  ".join(problems))
    listed = set()
    for entry in manifest["files"]:
        kind, _, name = entry["path"].partition("/")
        path = (folder if kind == "data" else package_dir() / "schema") / name
        listed.add(entry["path"])
        if not path.is_file():
            raise GoldenFormatError(f"missing golden file {entry['path']} (listed in manifest)")
        digest = sha256_file(path)
        if digest != entry["sha256"]:
            raise GoldenFormatError(
                f"{entry['path']}: sha256 {digest} != manifest {entry['sha256']} "
                "(edited by hand or corrupted? regenerate with refcla golden generate)"
            )
    for path in sorted(folder.iterdir()):
        if path.suffix in (".json", ".npy") and path.name != "MANIFEST.json":
            if f"data/{path.name}" not in listed:
                raise GoldenFormatError(f"{path.name} is not listed in the manifest")
    return sorted(
        folder / e["path"].partition("/")[2]
        for e in manifest["files"]
        if e["path"].startswith("data/") and e["path"].endswith(".json")
    )


def case_files(folder: str | Path | None = None, units: Iterable[str] | None = None) -> list[Path]:
    """The manifest-checked case files of ``folder``, restricted to ``units`` if given."""
    files = verify_manifest(folder)
    if units is None:
        return files
    wanted = set(units)
    chosen = [p for p in files if p.stem in wanted]
    missing = wanted - {p.stem for p in chosen}
    if missing:
        raise GoldenFormatError(f"no golden file for units {sorted(missing)}")
    return chosen


def verify(
    folder: str | Path | None = None,
    units: Iterable[str] | None = None,
    include_slow: bool = False,
) -> Report:
    """Run every shipped case through refcla itself; the report must be all green."""
    from refcla.golden.adapter import PythonClient
    from refcla.golden.adapters.refcla_adapter import RefclaAdapter

    files = case_files(folder, units)
    client = PythonClient(RefclaAdapter(), name="refcla")
    return run_cases(client, load_cases(files), include_slow=include_slow, include_refcla_only=True)


def check_adapter(
    adapter: str | None = None,
    exec_cmd: str | None = None,
    folder: str | Path | None = None,
    units: Iterable[str] | None = None,
    include_slow: bool = False,
) -> Report:
    """Run every case through a foreign adapter (``MODULE:OBJECT``) or command (``--exec``)."""
    from refcla.golden.adapter import open_client

    files = case_files(folder, units)
    cases = list(load_cases(files))
    with open_client(adapter, exec_cmd) as client:
        return run_cases(client, cases, include_slow=include_slow)
