r"""The golden-case file format: typed values, canonical JSON, schema checks and the manifest.

A golden file is JSON, in the spirit of the Wycheproof test vectors: a header (the
``schema`` it follows, the ``algorithm`` and ``paper_ref`` it exercises, who generated
it with which library versions, ``notes`` explaining every flag), then ``testGroups``,
each naming the adapter ``method`` its tests call and the ``parameters`` they share,
then ``tests`` with ``tcId``, ``comment``, ``conventions`` (the open conventions its
expected outputs depend on, ``refcla.golden.conventions``), ``flags``, ``inputs``,
``expected``, ``atol`` and ``rtol``. ``docs/golden-format.md`` is the full description.

Typed values
------------
JSON has one number type, and a port must reproduce some floats to the last bit, so
values are tagged:

* integers, booleans, strings and ``null`` are plain JSON;
* a float64 scalar is ``{"f64": "0x1.8000000000000p+1", "dec": "3.0"}``: ``f64`` is
  ``float.hex`` (C's ``strtod`` and ``printf("%a")`` speak it) and is authoritative,
  ``dec`` is the shortest decimal that reads back to the same double, for people;
* an array is ``{"dtype": "float64" | "int64" | "bool", "shape": [...], ...}`` with its
  elements flat in C order: ``"hex"`` and ``"dec"`` lists for float64, ``"data"`` for
  the others; a large one may instead live in a sidecar ``.npy`` file named by
  ``"npy"`` and checked against ``"sha256"``;
* JSON lists and objects nest these freely (a list of steps, each an object of arrays).

Canonical JSON
--------------
:func:`dumps` writes keys sorted, one member per line, lists of scalars on one line,
and no float ever as a JSON number except tolerances (``repr`` of a Python float, which
is deterministic). Same value, same bytes: CI regenerates every file and compares.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import struct
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "SCHEMA_VERSION",
    "MANIFEST_SCHEMA",
    "KNOWN_SCHEMAS",
    "GoldenFormatError",
    "encode",
    "decode",
    "dumps",
    "sha256_file",
    "float_hex",
    "load_schema",
    "validate",
    "check_file",
    "check_dec",
    "schema_violations",
    "read_json",
    "package_dir",
    "data_dir",
    "schema_dir",
]

#: The schema every case file names in its ``schema`` field (a file under ``schema/``).
#: Version 2 adds each test's ``conventions`` (decision CV1).
SCHEMA_VERSION = "golden-v2.json"
#: The schema of ``data/MANIFEST.json``.
MANIFEST_SCHEMA = "manifest-v1.json"
#: Schema versions this verifier understands; anything else is rejected. A version-1
#: file is still read: its tests depend on no named convention.
KNOWN_SCHEMAS = ("golden-v1.json", SCHEMA_VERSION)

_DTYPES = ("float64", "int64", "bool")


class GoldenFormatError(ValueError):
    """A golden file is malformed, of an unknown schema, missing, or fails its checksum."""


def package_dir() -> Path:
    """The folder of the ``refcla.golden`` package."""
    return Path(__file__).resolve().parent


def data_dir() -> Path:
    """The folder of the shipped case files (``refcla/golden/data``)."""
    return package_dir() / "data"


def schema_dir() -> Path:
    """The folder of the shipped JSON Schemas (``refcla/golden/schema``)."""
    return package_dir() / "schema"


# --------------------------------------------------------------------------- values


def float_hex(x: float) -> str:
    """``float.hex`` of ``x``; ``inf``, ``-inf`` and ``nan`` for the non-finite values."""
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x.hex()


def _float_dec(x: float) -> str:
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def _parse_hex(text: str) -> float:
    if text in ("inf", "-inf", "nan"):
        return float(text)
    return float.fromhex(text)


def encode(value: Any, sidecar: Any = None) -> Any:
    """Turn a Python/NumPy value into its typed JSON form (see the module docstring).

    ``sidecar``, when given, is called as ``sidecar(array) -> dict | None`` for every
    NumPy array; a dict it returns replaces the inline form (used for large arrays).
    """
    import numpy as np

    if value is None or isinstance(value, str | bool | np.bool_):
        return bool(value) if isinstance(value, np.bool_) else value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return {"f64": float_hex(value), "dec": _float_dec(value)}
    if isinstance(value, np.ndarray):
        if sidecar is not None:
            ref = sidecar(value)
            if ref is not None:
                return ref
        return _encode_array(value)
    if isinstance(value, Mapping):
        return {str(k): encode(v, sidecar) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [encode(v, sidecar) for v in value]
    raise TypeError(f"cannot encode a value of type {type(value).__name__}")


def _encode_array(arr: Any) -> dict:
    import numpy as np

    shape = [int(n) for n in arr.shape]
    kind = arr.dtype.kind
    if kind == "f":
        flat = np.asarray(arr, dtype=np.float64).reshape(-1).tolist()
        return {
            "dtype": "float64",
            "shape": shape,
            "hex": [float_hex(x) for x in flat],
            "dec": [_float_dec(x) for x in flat],
        }
    if kind in "iu":
        return {"dtype": "int64", "shape": shape, "data": [int(x) for x in arr.reshape(-1)]}
    if kind == "b":
        return {"dtype": "bool", "shape": shape, "data": [bool(x) for x in arr.reshape(-1)]}
    raise TypeError(f"cannot encode an array of dtype {arr.dtype}")


def decode(value: Any, base: Path | None = None) -> Any:
    """Inverse of :func:`encode`: arrays become NumPy arrays, ``f64`` objects floats.

    ``base`` is the folder sidecar ``.npy`` files are read from.
    """
    import numpy as np

    if isinstance(value, list):
        return [decode(v, base) for v in value]
    if not isinstance(value, dict):
        return value
    if "f64" in value:
        return _parse_hex(value["f64"])
    if "dtype" in value and "shape" in value:
        dtype = value["dtype"]
        shape = tuple(int(n) for n in value["shape"])
        if dtype not in _DTYPES:
            raise GoldenFormatError(f"unknown array dtype {dtype!r}")
        if "npy" in value:
            if base is None:
                raise GoldenFormatError(f"sidecar {value['npy']!r} needs a base folder")
            path = Path(base) / value["npy"]
            if not path.is_file():
                raise GoldenFormatError(f"missing sidecar file {path.name}")
            digest = sha256_file(path)
            if digest != value["sha256"]:
                raise GoldenFormatError(
                    f"sidecar {path.name}: sha256 {digest} != {value['sha256']} (corrupted?)"
                )
            try:
                arr = np.load(path, allow_pickle=False)
            except (ValueError, OSError, EOFError) as exc:
                raise GoldenFormatError(
                    f"sidecar {path.name}: not a readable .npy ({exc})"
                ) from None
            if arr.shape != shape or arr.dtype != np.dtype(dtype):
                raise GoldenFormatError(f"sidecar {path.name}: shape/dtype differ from its entry")
            return arr
        if dtype == "float64":
            flat = np.array([_parse_hex(h) for h in value["hex"]], dtype=np.float64)
        elif dtype == "int64":
            flat = np.array(value["data"], dtype=np.int64)
        else:
            flat = np.array(value["data"], dtype=np.bool_)
        if flat.size != math.prod(shape):
            raise GoldenFormatError(f"array of shape {list(shape)} holds {flat.size} elements")
        return flat.reshape(shape)
    return {k: decode(v, base) for k, v in value.items()}


# --------------------------------------------------------------------------- canonical JSON


def _is_scalar(x: Any) -> bool:
    return x is None or isinstance(x, str | bool | int | float)


def _dump(obj: Any, level: int, out: list[str]) -> None:
    pad = "  " * (level + 1)
    if isinstance(obj, dict):
        if not obj:
            out.append("{}")
            return
        out.append("{\n")
        keys = sorted(obj)
        for n, key in enumerate(keys):
            out.append(pad + json.dumps(key, ensure_ascii=False) + ": ")
            _dump(obj[key], level + 1, out)
            out.append(",\n" if n + 1 < len(keys) else "\n")
        out.append("  " * level + "}")
    elif isinstance(obj, list):
        if all(_is_scalar(x) for x in obj):
            out.append(json.dumps(obj, ensure_ascii=False, allow_nan=False))
            return
        out.append("[\n")
        for n, item in enumerate(obj):
            out.append(pad)
            _dump(item, level + 1, out)
            out.append(",\n" if n + 1 < len(obj) else "\n")
        out.append("  " * level + "]")
    elif _is_scalar(obj):
        out.append(json.dumps(obj, ensure_ascii=False, allow_nan=False))
    else:
        raise TypeError(f"not a JSON value: {type(obj).__name__}")


def dumps(obj: Any) -> str:
    """Canonical JSON text of ``obj`` (already encoded), ending with a newline."""
    out: list[str] = []
    _dump(obj, 0, out)
    out.append("\n")
    return "".join(out)


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_json(path: str | Path, name: str | None = None) -> Any:
    """Parse the JSON file ``path``; every failure is a one-line :class:`GoldenFormatError`.

    The message starts with ``name`` (default: the file name) and says what is wrong: no
    such file, a directory, not readable, not UTF-8 (with the byte offset), empty, or
    invalid JSON at line L column C. Used for every case file, manifest and schema read.
    """
    path = Path(path)
    name = path.name if name is None else name
    if path.is_dir():
        raise GoldenFormatError(f"{name}: is a directory, not a file ({path})")
    try:
        blob = path.read_bytes()
    except FileNotFoundError:
        raise GoldenFormatError(f"{name}: no such file ({path})") from None
    except OSError as exc:
        raise GoldenFormatError(f"{name}: cannot read ({exc.strerror or exc})") from None
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise GoldenFormatError(
            f"{name}: not UTF-8 (byte 0x{blob[exc.start]:02x} at offset {exc.start})"
        ) from None
    if not text.strip():
        raise GoldenFormatError(f"{name}: empty file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise GoldenFormatError(
            f"{name}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise GoldenFormatError(f"{name}: invalid JSON: nested too deeply") from None


# --------------------------------------------------------------------------- JSON Schema


def load_schema(name: str) -> dict:
    """Read a shipped JSON Schema by file name (``golden-v1.json``, ``manifest-v1.json``)."""
    if name not in (*KNOWN_SCHEMAS, MANIFEST_SCHEMA):
        raise GoldenFormatError(
            f"unknown schema version {name!r}; this refcla knows {list(KNOWN_SCHEMAS)}"
        )
    path = schema_dir() / name
    if not path.exists():
        raise GoldenFormatError(f"missing schema file {name}")
    return read_json(path, f"schema/{name}")


_TYPES = {
    "object": lambda x: isinstance(x, dict),
    "array": lambda x: isinstance(x, list),
    "string": lambda x: isinstance(x, str),
    "integer": lambda x: isinstance(x, int) and not isinstance(x, bool),
    "number": lambda x: isinstance(x, int | float) and not isinstance(x, bool),
    "boolean": lambda x: isinstance(x, bool),
    "null": lambda x: x is None,
}


def _resolve(ref: str, root: dict) -> dict:
    if not ref.startswith("#/"):
        raise GoldenFormatError(f"only local $ref is supported, got {ref!r}")
    node: Any = root
    for part in ref[2:].split("/"):
        node = node[part]
    return node


def _errors(x: Any, schema: dict, root: dict, path: str) -> Iterable[str]:
    """Yield the violations of a subset of JSON Schema (2020-12) that the shipped schemas use."""
    if "$ref" in schema:
        yield from _errors(x, _resolve(schema["$ref"], root), root, path)
    if "type" in schema:
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if not any(_TYPES[t](x) for t in types):
            yield f"{path}: expected {' or '.join(types)}, got {type(x).__name__}"
            return
    if "const" in schema and x != schema["const"]:
        yield f"{path}: must be {schema['const']!r}, got {x!r}"
    if "enum" in schema and x not in schema["enum"]:
        yield f"{path}: must be one of {schema['enum']!r}, got {x!r}"
    if isinstance(x, str):
        if "pattern" in schema and not re.search(schema["pattern"], x):
            yield f"{path}: {x!r} does not match {schema['pattern']!r}"
        if len(x) < schema.get("minLength", 0):
            yield f"{path}: shorter than {schema['minLength']}"
    if isinstance(x, int | float) and not isinstance(x, bool) and "minimum" in schema:
        if x < schema["minimum"]:
            yield f"{path}: {x!r} < minimum {schema['minimum']!r}"
    if isinstance(x, list):
        if len(x) < schema.get("minItems", 0):
            yield f"{path}: fewer than {schema['minItems']} items"
        if schema.get("uniqueItems") and len({json.dumps(i, sort_keys=True) for i in x}) < len(x):
            yield f"{path}: items are not unique"
        if "items" in schema:
            for n, item in enumerate(x):
                yield from _errors(item, schema["items"], root, f"{path}[{n}]")
    if isinstance(x, dict):
        for key in schema.get("required", ()):
            if key not in x:
                yield f"{path}: missing required member {key!r}"
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties", True)
        for key, item in x.items():
            if key in props:
                yield from _errors(item, props[key], root, f"{path}.{key}")
            elif extra is False:
                yield f"{path}: unexpected member {key!r}"
            elif isinstance(extra, dict):
                yield from _errors(item, extra, root, f"{path}.{key}")
    if "not" in schema and not any(_errors(x, schema["not"], root, path)):
        yield f"{path}: matches a schema it must not match"
    for key in ("anyOf", "oneOf"):
        if key in schema:
            matches = sum(1 for s in schema[key] if not any(_errors(x, s, root, path)))
            if matches == 0 or (key == "oneOf" and matches > 1):
                yield f"{path}: matches {matches} of the {key} alternatives"


def validate(doc: Any, schema: dict, root: dict | None = None) -> list[str]:
    """Return the list of schema violations of ``doc`` (empty when it conforms).

    A small checker for the JSON Schema keywords the shipped schemas use (``type``,
    ``required``, ``properties``, ``additionalProperties``, ``items``, ``enum``,
    ``const``, ``pattern``, ``minimum``, ``minItems``, ``minLength``, ``uniqueItems``,
    ``anyOf``, ``oneOf``, ``not``, local ``$ref``), so that ``jsonschema`` is not a dependency.
    ``root`` is the document ``$ref`` s resolve against (default: ``schema`` itself).
    """
    return list(_errors(doc, schema, schema if root is None else root, "$"))


def check_file(doc: Any, name: str = "<file>") -> None:
    """Raise :class:`GoldenFormatError` unless ``doc`` is a well-formed case file.

    Checks the schema version first (an unknown one is rejected outright), then the
    schema, then what a schema cannot say: every flag used is explained in ``notes``,
    ``tcId`` s are unique, ``numberOfTests`` is right, and integer-only cases have
    ``atol == rtol == 0``.
    """
    if not isinstance(doc, dict):
        raise GoldenFormatError(f"{name}: not a JSON object")
    version = doc.get("schema")
    if version not in KNOWN_SCHEMAS:
        raise GoldenFormatError(
            f"{name}: unknown schema version {version!r}; this refcla knows {list(KNOWN_SCHEMAS)}"
        )
    problems = validate(doc, load_schema(version))
    if problems:
        raise GoldenFormatError(f"{name}: " + schema_violations(problems))
    notes = doc["notes"]
    seen: set[int] = set()
    count = 0
    for group in doc["testGroups"]:
        for test in group["tests"]:
            count += 1
            tc = test["tcId"]
            if tc in seen:
                raise GoldenFormatError(f"{name}: duplicate tcId {tc}")
            seen.add(tc)
            for flag in test["flags"]:
                if flag not in notes:
                    raise GoldenFormatError(f"{name}: tcId {tc}: flag {flag!r} not in notes")
            if not _has_float(test["expected"]) and (test["atol"] != 0 or test["rtol"] != 0):
                raise GoldenFormatError(
                    f"{name}: tcId {tc}: integer-only outputs need atol = rtol = 0"
                )
    if doc["numberOfTests"] != count:
        raise GoldenFormatError(f"{name}: numberOfTests {doc['numberOfTests']} != {count} tests")
    check_dec(doc, name)


def schema_violations(problems: list[str], limit: int = 5) -> str:
    """One line for a list of schema violations: the count, then the first ``limit``."""
    shown = "; ".join(problems[:limit])
    more = f"; ... ({len(problems) - limit} more)" if len(problems) > limit else ""
    return f"schema violations ({len(problems)}): {shown}{more}"


def _bits(x: float) -> int | None:
    """The float64 bit pattern of ``x``; None for any NaN (every NaN reads as one)."""
    return None if math.isnan(x) else struct.unpack("<q", struct.pack("<d", x))[0]


#: A ``dec`` string: a plain decimal any strtod reads (no spaces, ``_``, hex or ``+``).
_DEC = re.compile(r"-?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|-?inf|nan")


def _dec_problem(dec: Any, hexa: str) -> str | None:
    if not isinstance(dec, str):
        return f"dec {dec!r} is not a string"
    if not _DEC.fullmatch(dec):
        return f"dec {dec!r} is not a number"
    value = float(dec)
    if _bits(value) != _bits(_parse_hex(hexa)):
        return f"dec {dec!r} reads as {float_hex(value)}, not hex {hexa!r}"
    return None


def _dec_errors(value: Any, path: str) -> Iterable[str]:
    if isinstance(value, list):
        for n, item in enumerate(value):
            yield from _dec_errors(item, f"{path}[{n}]")
    elif isinstance(value, dict):
        if "f64" in value:
            problem = _dec_problem(value.get("dec"), value["f64"])
            if problem:
                yield f"{path}: {problem}"
        elif value.get("dtype") == "float64" and "hex" in value:
            hexes, decs = value["hex"], value.get("dec", [])
            if len(decs) != len(hexes):
                yield f"{path}: {len(decs)} dec strings for {len(hexes)} hex values"
                return
            for n, (dec, hexa) in enumerate(zip(decs, hexes, strict=True)):
                problem = _dec_problem(dec, hexa)
                if problem:
                    yield f"{path}[{n}]: {problem}"
        elif "dtype" not in value:
            for key in sorted(value):
                yield from _dec_errors(value[key], f"{path}.{key}")


def check_dec(doc: dict, name: str = "<file>") -> None:
    """Raise :class:`GoldenFormatError` unless every ``dec`` string reads as its ``hex``.

    ``hex`` / ``f64`` are authoritative; ``dec`` is for people and for parsers without
    hex floats, so a ``dec`` that reads back as another double (or is no number) would
    feed such a port wrong data. Compared bit for bit (``-0.0`` is not ``0.0``); ``nan``
    matches any NaN. The message names the file, the tcId (or group) and the value's path.
    """
    for g, group in enumerate(doc["testGroups"], 1):
        for problem in _dec_errors(group["parameters"], "parameters"):
            raise GoldenFormatError(f"{name}: group {g}: {problem}")
        for test in group["tests"]:
            for part in ("inputs", "expected"):
                for problem in _dec_errors(test[part], part):
                    raise GoldenFormatError(f"{name}: tcId {test['tcId']}: {problem}")


def _has_float(value: Any) -> bool:
    if isinstance(value, list):
        return any(_has_float(v) for v in value)
    if isinstance(value, dict):
        if "f64" in value:
            return True
        if "dtype" in value and "shape" in value:
            return value["dtype"] == "float64"
        return any(_has_float(v) for v in value.values())
    return isinstance(value, float)
