"""Check the installed refcla against the shipped golden files: ``refcla golden verify``.

Verification fails loudly: a missing, extra, unreadable or malformed file, a checksum
that differs from the manifest, a manifest that differs from the digest this refcla was
built with (the shipped folder only), an unknown schema version, a schema violation or a
``dec`` string that disagrees with its ``hex`` raises
:class:`~refcla.golden.format.GoldenFormatError` (one line, naming the file) before any
case runs; then every case runs through the reference adapter and any mismatch fails the
report.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from refcla.golden.format import (
    MANIFEST_SCHEMA,
    GoldenFormatError,
    data_dir,
    load_schema,
    package_dir,
    read_json,
    schema_violations,
    sha256_file,
    validate,
)
from refcla.golden.runner import Report, Result, load_cases, run_cases

__all__ = ["SHIPPED", "verify_manifest", "case_files", "verify", "check_adapter"]


#: Sentinel of :func:`verify_manifest`: check the shipped folder against the build's digest.
SHIPPED = "shipped"


def _is_shipped(folder: Path) -> bool:
    try:
        return folder.resolve() == data_dir().resolve()
    except OSError:
        return False


def _recorded_digest() -> str:
    from refcla.golden._shipped import SHIPPED_MANIFEST_SHA256

    return SHIPPED_MANIFEST_SHA256


def verify_manifest(
    folder: str | Path | None = None, expect_manifest_sha256: str | None = SHIPPED
) -> list[Path]:
    """Check ``MANIFEST.json`` of ``folder`` (default: the shipped data); return the case files.

    Raises :class:`GoldenFormatError` (one line, naming the file) on a missing, unreadable
    or malformed manifest, a missing file, a file the manifest does not list, or a sha256
    mismatch. The manifest itself is checked against ``expect_manifest_sha256``: by
    default the digest recorded in ``refcla/golden/_shipped.py`` when ``folder`` is the
    package's own data folder and nothing for any other folder (decision GK4); ``None``
    never checks it, a hex digest always does.
    """
    folder = Path(folder) if folder is not None else data_dir()
    if expect_manifest_sha256 == SHIPPED:
        expect_manifest_sha256 = _recorded_digest() if _is_shipped(folder) else None
    if folder.exists() and not folder.is_dir():
        raise GoldenFormatError(f"{folder}: not a folder of golden files")
    manifest_path = folder / "MANIFEST.json"
    if not manifest_path.exists():
        raise GoldenFormatError(f"missing manifest {manifest_path}")
    manifest = read_json(manifest_path)
    if expect_manifest_sha256 is not None:
        digest = sha256_file(manifest_path)
        if digest != expect_manifest_sha256:
            raise GoldenFormatError(
                f"MANIFEST.json: sha256 {digest} != {expect_manifest_sha256}, the digest this "
                "refcla was built with (refcla/golden/_shipped.py): the golden files were "
                "edited together with their manifest; to change a case, edit its generator "
                "in refcla/golden/cases/, run `refcla golden generate --out "
                "refcla/golden/data` (it records the new digest) and commit code and data"
            )
    if not isinstance(manifest, dict):
        raise GoldenFormatError("MANIFEST.json: not a JSON object")
    if manifest.get("schema") != MANIFEST_SCHEMA:
        raise GoldenFormatError(
            f"MANIFEST.json: unknown schema version {manifest.get('schema')!r}; expected "
            f"{MANIFEST_SCHEMA!r}"
        )
    problems = validate(manifest, load_schema(MANIFEST_SCHEMA))
    if problems:
        raise GoldenFormatError("MANIFEST.json: " + schema_violations(problems))
    listed = set()
    for entry in manifest["files"]:
        kind, _, name = entry["path"].partition("/")
        if kind not in ("data", "schema") or not name or "/" in name or name in (".", ".."):
            raise GoldenFormatError(f"MANIFEST.json: bad path {entry['path']!r}")
        path = (folder if kind == "data" else package_dir() / "schema") / name
        listed.add(entry["path"])
        if path.is_dir():
            raise GoldenFormatError(f"{name}: is a directory, not a file ({path})")
        if not path.is_file():
            raise GoldenFormatError(f"missing golden file {entry['path']} (listed in manifest)")
        try:
            digest = sha256_file(path)
        except OSError as exc:
            raise GoldenFormatError(f"{name}: cannot read ({exc.strerror or exc})") from None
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
    shipped = folder is None or _is_shipped(Path(folder))
    # A slow file is one bit-exact training run: only the versions and the platform that
    # generated it reproduce it, so elsewhere its cases are n/a with the reason (G4).
    apart = {
        p.name: why
        for p in (files if shipped and include_slow else [])
        if (why := _not_reproducible_here(p))
    }
    cases = list(load_cases(files))
    report = run_cases(
        client,
        [c for c in cases if not (c.slow and c.file in apart)],
        include_slow=include_slow,
        include_refcla_only=True,
    )
    for case in cases:
        if case.slow and case.file in apart:
            report.results.append(Result(case, "n/a", apart[case.file]))
    if folder is not None and not shipped:
        report.notes.append(
            f"{folder}: a user-given folder; its MANIFEST.json was not checked against the "
            "digest refcla was built with (the files vouch for themselves)"
        )
    return report


def _not_reproducible_here(path: Path) -> str | None:
    """Why the bit-exact slow file ``path`` cannot be compared here (None: it can)."""
    from refcla.golden.build import library_versions, platform_fingerprint
    from refcla.golden.generate import shipped_platform

    doc = read_json(path)
    if not doc.get("slow", False):
        return None
    stamp, here = doc.get("generator_versions"), library_versions()
    if stamp != here:
        return (
            f"a bit-exact training run: generated with {stamp}, installed {here}; it "
            "reproduces only with the versions and the platform that generated it"
        )
    recorded = shipped_platform()
    if recorded is not None and recorded != platform_fingerprint():
        return (
            "a bit-exact training run generated on another platform (another CPU's SIMD "
            "paths or OpenBLAS kernel round matrix products apart in the last bit, and "
            f"3,000 steps of training carry that apart); generated on: {recorded}; "
            f"here: {platform_fingerprint()}"
        )
    return None


def check_adapter(
    adapter: str | None = None,
    exec_cmd: str | None = None,
    folder: str | Path | None = None,
    units: Iterable[str] | None = None,
    include_slow: bool = False,
    timeout: float | None = None,
    conventions: dict[str, str] | None = None,
    precision: str | None = None,
) -> Report:
    """Run every case through a foreign adapter (``MODULE:OBJECT``) or command (``--exec``).

    ``timeout`` is the seconds an ``--exec`` command has for each response (default
    :data:`~refcla.golden.adapter.DEFAULT_TIMEOUT`); after the first timeout or crash the
    command is stopped and the remaining cases are reported as not run (decision GK1).
    ``conventions`` (``{name: value}``) checks the port under those alternative readings
    (``refcla.golden.conventions``; an unknown name or value is a ``ValueError`` before
    anything runs). ``precision`` is the comparison profile (``float64`` or ``float32``,
    :mod:`refcla.golden.precision`); ``None`` takes the one the adapter declares.
    """
    from refcla.golden.adapter import open_client
    from refcla.golden.conventions import check_conventions

    check_conventions(conventions)
    files = case_files(folder, units)
    cases = list(load_cases(files))
    with open_client(adapter, exec_cmd, timeout=timeout) as client:
        return run_cases(
            client,
            cases,
            include_slow=include_slow,
            conventions=conventions,
            precision=precision,
        )
