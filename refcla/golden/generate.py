"""Regenerate the golden files: ``refcla golden generate --out DIR``.

Each unit's generator (``refcla/golden/cases/``) builds its file; :func:`generate`
writes them in canonical JSON, their sidecars, and ``MANIFEST.json`` with the sha256 of
every file (the schemas included). The output is byte-deterministic: regenerating into
an empty folder with the same library versions reproduces the shipped ``data/`` exactly,
which CI checks.

A fresh install may resolve newer releases of NumPy, Numba or MuJoCo than the ones the
shipped files were made with (``generator_versions``; the exact set is pinned in
``constraints/golden.txt``). :func:`regeneration_drift` then tells a real change of the
generators apart from a dependency's rounding: every file's case content (inputs, flags,
tolerances, comments) must be identical, and each expected output must agree within its
case's own tolerance; byte identity is demanded only where the versions agree
(decision G19) and the platform is the one that generated the shipped files (its
:func:`~refcla.provenance.platform_fingerprint`, recorded in ``_shipped.py``: CPUs with
other SIMD or BLAS kernels round matrix products apart in the last bit; decision G4).
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable, Iterable
from pathlib import Path

from refcla.golden.build import GENERATED_BY, CaseFile, library_versions, platform_fingerprint
from refcla.golden.format import (
    MANIFEST_SCHEMA,
    data_dir,
    dumps,
    package_dir,
    read_json,
    schema_dir,
    sha256_file,
)

__all__ = [
    "GENERATORS",
    "generate",
    "build_manifest",
    "available_units",
    "regeneration_drift",
    "SHIPPED_MODULE",
    "shipped_module_text",
    "shipped_platform",
]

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
    "stream": "refcla.golden.cases.stream_cases:build_stream",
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
    out: str | Path,
    units: Iterable[str] | None = None,
    log: Callable | None = None,
    versions: dict[str, str] | None = None,
) -> list[Path]:
    """Write the case files of ``units`` (default: all) and ``MANIFEST.json`` into ``out``.

    Returns the paths written. ``out`` (or a parent) that exists but is not a folder, an
    unknown unit, or a write that fails raises ``ValueError`` naming the path, and an
    unknown unit or a bad ``out`` is caught before anything is written. When ``out`` is
    the package's own data folder, the manifest's digest is also written to
    ``refcla/golden/_shipped.py`` (decision GK4). Existing files of other units in ``out``
    are left alone (and listed in the manifest). ``versions`` is the ``generator_versions`` stamp
    (default: the installed :func:`~refcla.provenance.library_versions`); passing the
    shipped files' stamp lets a regeneration be compared with them byte for byte.
    """
    out = Path(out)
    names = list(GENERATORS) if units is None else list(units)
    unknown = [u for u in names if u not in GENERATORS]
    if unknown:
        raise ValueError(f"unknown units {unknown}; known: {list(GENERATORS)}")
    for parent in (out, *out.parents):
        if parent.exists():
            if not parent.is_dir():
                what = "exists" if parent == out else f"is under {parent}, which exists"
                raise ValueError(f"--out {out}: {what} and is not a folder")
            break
    try:
        return _generate(out, names, log, versions)
    except OSError as exc:
        where = exc.filename or out
        raise ValueError(f"--out {out}: cannot write {where}: {exc.strerror or exc}") from None


def _generate(
    out: Path, names: list[str], log: Callable | None, versions: dict[str, str] | None
) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    versions = library_versions() if versions is None else dict(versions)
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
    if out.resolve() == data_dir().resolve():
        # The package's own data: record the manifest's digest in the code (GK4).
        # The platform is recorded only when every unit was regenerated here: files of
        # another machine's units keep that machine's bits, so its fingerprint stays.
        where = platform_fingerprint() if set(names) == set(GENERATORS) else shipped_platform()
        text = shipped_module_text(sha256_file(manifest), where)
        SHIPPED_MODULE.write_text(text, encoding="utf-8")
        written.append(SHIPPED_MODULE)
        if log is not None:
            log(f"recorded the manifest digest in {SHIPPED_MODULE.name}")
    return written


#: The generated module holding the digest of the shipped ``MANIFEST.json``.
SHIPPED_MODULE = package_dir() / "_shipped.py"


def shipped_module_text(digest: str, platform: str | None = None) -> str:
    """The source of ``refcla/golden/_shipped.py`` recording ``digest`` (hex sha256) and
    the ``platform`` fingerprint the shipped files were generated on (None: unknown)."""
    return (
        '"""The sha256 of the shipped ``data/MANIFEST.json``: generated, do not edit.\n\n'
        "Written by ``refcla golden generate --out refcla/golden/data``; ``refcla golden\n"
        "verify`` checks the shipped manifest against it, so that editing the case files\n"
        "together with their manifest is caught (docs/decisions.md#GK4). The platform is\n"
        "the fingerprint of the machine that generated every file (decision G4).\n"
        '"""\n\n'
        f'SHIPPED_MANIFEST_SHA256 = "{digest}"\n'
        f"SHIPPED_PLATFORM = {_string_literal(platform)}\n"
    )


def _string_literal(text: str | None) -> str:
    """``text`` as Python source in the project's format (double quotes, lines <= 100)."""
    if text is None:
        return "None"
    pieces, line = [], ""
    for word in text.split(" "):
        if line and len(line) + len(word) + 1 > 80:
            pieces.append(line + " ")
            line = word
        else:
            line = f"{line} {word}" if line else word
    pieces.append(line)
    if len(pieces) == 1:
        return json.dumps(text)
    return "(\n" + "".join(f"    {json.dumps(p)}\n" for p in pieces) + ")"


def shipped_platform() -> str | None:
    """The platform fingerprint recorded in ``_shipped.py`` (None when unrecorded)."""
    from refcla.golden import _shipped

    importlib.reload(_shipped)
    return getattr(_shipped, "SHIPPED_PLATFORM", None)


def _without_expected(doc: dict) -> dict:
    """The case content of a file: everything but the stamp and the expected outputs."""
    body = {k: v for k, v in doc.items() if k != "generator_versions"}
    body["testGroups"] = [
        {**g, "tests": [{k: v for k, v in t.items() if k != "expected"} for t in g["tests"]]}
        for g in doc["testGroups"]
    ]
    return body


def regeneration_drift(
    shipped: str | Path,
    regenerated: str | Path,
    ran_with: dict[str, str] | None = None,
    same_platform: bool = True,
) -> dict[str, str]:
    """Compare the case files of ``regenerated`` with those of ``shipped``, file by file.

    ``ran_with`` is the library versions the regeneration ran under (default: the
    regenerated file's own ``generator_versions``; pass the installed versions when the
    regeneration was stamped with the shipped ones); ``same_platform`` says whether it ran
    on the platform that generated ``shipped`` (:func:`shipped_platform`). Where versions
    and platform agree the bytes must too. Returns ``{file name: verdict}``
    for every ``*.json`` case file of ``shipped``: ``"identical"`` (same bytes),
    ``"within tolerance"`` (same case content, every expected output within its case's
    ``atol``/``rtol``, and the library versions or the platform differ) or a one-line reason why the
    regeneration disagrees. The manifest is left out: it only hashes these files.
    """
    from refcla.golden.runner import compare, load_cases

    shipped, regenerated = Path(shipped), Path(regenerated)
    verdicts: dict[str, str] = {}
    for old in sorted(shipped.glob("*.json")):
        if old.name == "MANIFEST.json":
            continue
        new = regenerated / old.name
        if not new.is_file():
            verdicts[old.name] = "not regenerated"
            continue
        if new.read_bytes() == old.read_bytes():
            verdicts[old.name] = "identical"
            continue
        a, b = read_json(old), read_json(new)
        versions = b.get("generator_versions") if ran_with is None else ran_with
        if a.get("generator_versions") == versions and same_platform:
            verdicts[old.name] = "differs although the library versions and platform agree"
            continue
        if _without_expected(a) != _without_expected(b):
            verdicts[old.name] = "case content differs (inputs, flags, tolerances or comments)"
            continue
        verdict = "within tolerance"
        for ca, cb in zip(load_cases([old]), load_cases([new]), strict=True):
            m = compare(ca.expected, cb.expected, ca.atol, ca.rtol)
            if m is not None:
                verdict = f"tcId {ca.tc_id}: {m.describe()}"
                break
        verdicts[old.name] = verdict
    return verdicts
