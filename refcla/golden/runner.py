"""Run golden cases through an adapter, compare, and report per unit.

Comparison rule (the tolerance policy of ``docs/cross-check.md``)
----------------------------------------------------------------
Every key of a case's ``expected`` must be in the adapter's outputs (extra keys are
ignored). Values are compared recursively:

* integers, booleans, strings, ``null``: exactly (an integer array's elements too);
* floats: ``|actual - expected| <= atol + rtol * |expected|`` with the case's ``atol``
  and ``rtol``; with both 0 the comparison is exact. ``inf`` must match ``inf`` of the
  same sign and ``nan`` matches only ``nan``;
* arrays: the shape first, then the elements in C order;
* lists and objects: the length, then each item (objects in sorted key order).

The first differing value is reported with its path (``steps[1].swaps[0,1]``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from refcla.golden.adapter import AdapterError, Client, DriverStopped, Skip
from refcla.golden.format import GoldenFormatError, check_file, data_dir, decode, read_json

__all__ = ["Case", "Mismatch", "Result", "Report", "load_cases", "compare", "run_cases"]


@dataclass(frozen=True)
class Case:
    """One golden test, with its group parameters merged into ``inputs`` (decoded)."""

    file: str
    unit: str
    method: str
    tc_id: int
    comment: str
    flags: tuple[str, ...]
    inputs: dict
    expected: dict
    atol: float
    rtol: float
    refcla_only: bool = False
    slow: bool = False


@dataclass(frozen=True)
class Mismatch:
    """The first value where an output differs from the expectation."""

    path: str
    expected: Any
    actual: Any
    atol: float
    rtol: float
    reason: str = ""

    def describe(self) -> str:
        """One line: where, what was expected, what came, and the tolerance."""
        tol = (
            "exact"
            if self.atol == 0 and self.rtol == 0
            else f"atol={self.atol:g} rtol={self.rtol:g}"
        )
        text = f"{self.path}: expected {_show(self.expected)}, got {_show(self.actual)} ({tol})"
        return text + (f"; {self.reason}" if self.reason else "")


def _show(x: Any) -> str:
    if isinstance(x, float | np.floating):
        x = float(x)
        return f"{x!r} [{x.hex()}]" if math.isfinite(x) else repr(x)
    if isinstance(x, np.ndarray):
        return np.array2string(x, threshold=8, precision=17)
    text = repr(x)
    return text if len(text) <= 80 else text[:77] + "..."


@dataclass
class Result:
    """The outcome of one case: ``pass``, ``fail``, ``skip`` or ``error``."""

    case: Case
    status: str
    detail: str = ""
    mismatch: Mismatch | None = None


@dataclass
class Report:
    """Results of a run, grouped by unit for the table."""

    adapter: str
    results: list[Result] = field(default_factory=list)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when nothing failed or errored (skips are allowed)."""
        return all(r.status in ("pass", "skip") for r in self.results)

    def counts(self) -> dict[str, int]:
        """Number of results per status."""
        out = {"pass": 0, "fail": 0, "skip": 0, "error": 0}
        for r in self.results:
            out[r.status] += 1
        return out

    def by_unit(self) -> dict[str, list[Result]]:
        """Results per unit, units in first-seen order."""
        units: dict[str, list[Result]] = {}
        for r in self.results:
            units.setdefault(r.case.unit, []).append(r)
        return units

    def unit_status(self) -> dict[str, str]:
        """``pass``, ``FAIL`` or ``skip`` per unit (a unit with any failure fails)."""
        out = {}
        for unit, rs in self.by_unit().items():
            if any(r.status in ("fail", "error") for r in rs):
                out[unit] = "FAIL"
            elif all(r.status == "skip" for r in rs):
                out[unit] = "skip"
            else:
                out[unit] = "pass"
        return out

    def format_table(self) -> str:
        """The per-unit table, then the first failure of each failing unit."""
        rows = [("unit", "status", "pass", "fail", "skip", "first difference")]
        status = self.unit_status()
        for unit, rs in self.by_unit().items():
            c = {s: sum(1 for r in rs if r.status == s) for s in ("pass", "fail", "skip", "error")}
            first = next((r for r in rs if r.status in ("fail", "error")), None)
            note = ""
            if first is not None:
                note = f"tcId {first.case.tc_id} [{','.join(first.case.flags)}]: "
                note += first.mismatch.describe() if first.mismatch else first.detail
            elif status[unit] == "skip":
                note = rs[0].detail
            rows.append(
                (
                    unit,
                    status[unit],
                    str(c["pass"]),
                    str(c["fail"] + c["error"]),
                    str(c["skip"]),
                    note,
                )
            )
        widths = [max(len(r[i]) for r in rows) for i in range(5)]
        lines = []
        for r in rows:
            cells = [r[i].ljust(widths[i]) for i in range(5)]
            lines.append("  ".join(cells) + "  " + r[5])
        lines.insert(1, "-" * (sum(widths) + 2 * 5 + 16))
        c = self.counts()
        lines.append("")
        lines.append(
            f"{self.adapter}: {c['pass']} passed, {c['fail'] + c['error']} failed, "
            f"{c['skip']} skipped in {self.seconds:.1f} s"
        )
        lines.extend(f"note: {note}" for note in self.notes)
        return "\n".join(lines)

    def failures(self) -> list[Result]:
        """The failed and errored results."""
        return [r for r in self.results if r.status in ("fail", "error")]

    def to_json(self) -> dict:
        """A JSON-ready summary (per case status and first difference)."""
        return {
            "adapter": self.adapter,
            "ok": self.ok,
            "counts": self.counts(),
            "units": self.unit_status(),
            "notes": list(self.notes),
            "cases": [
                {
                    "file": r.case.file,
                    "unit": r.case.unit,
                    "tcId": r.case.tc_id,
                    "flags": list(r.case.flags),
                    "status": r.status,
                    "detail": r.mismatch.describe() if r.mismatch else r.detail,
                }
                for r in self.results
            ],
        }


# --------------------------------------------------------------------------- loading


def load_cases(paths: Iterable[str | Path] | None = None) -> Iterator[Case]:
    """Yield the cases of the given case files (default: every shipped file).

    Each file is schema-checked first; a malformed file or unknown schema version raises
    :class:`GoldenFormatError`.
    """
    if paths is None:
        paths = sorted(p for p in data_dir().glob("*.json") if p.name != "MANIFEST.json")
    for path in paths:
        path = Path(path)
        if not path.exists():
            raise GoldenFormatError(f"missing golden file {path}")
        doc = read_json(path)
        check_file(doc, path.name)
        for g, group in enumerate(doc["testGroups"], 1):
            params = _decode(group["parameters"], path, f"group {g}")
            for test in group["tests"]:
                where = f"tcId {test['tcId']}"
                inputs = dict(params)
                inputs.update(_decode(test["inputs"], path, where))
                yield Case(
                    file=path.name,
                    unit=doc["unit"],
                    method=group["method"],
                    tc_id=int(test["tcId"]),
                    comment=test["comment"],
                    flags=tuple(test["flags"]),
                    inputs=inputs,
                    expected=_decode(test["expected"], path, where),
                    atol=float(test["atol"]),
                    rtol=float(test["rtol"]),
                    refcla_only=bool(doc.get("refcla_only", False)),
                    slow=bool(doc.get("slow", False)),
                )


def _decode(value: Any, path: Path, where: str) -> Any:
    """:func:`decode` with the file and the tcId (or group) in front of any error."""
    try:
        return decode(value, path.parent)
    except GoldenFormatError as exc:
        raise GoldenFormatError(f"{path.name}: {where}: {exc}") from None


# --------------------------------------------------------------------------- comparison


def _index_path(shape: tuple[int, ...], flat: int) -> str:
    if not shape:
        return ""
    return "[" + ",".join(str(int(i)) for i in np.unravel_index(flat, shape)) + "]"


def _float_close(e: float, a: float, atol: float, rtol: float) -> bool:
    if math.isnan(e) or math.isnan(a):
        return math.isnan(e) and math.isnan(a)
    if math.isinf(e) or math.isinf(a):
        return e == a
    if atol == 0 and rtol == 0:
        return e == a
    return abs(a - e) <= atol + rtol * abs(e)


def compare(
    expected: Any, actual: Any, atol: float, rtol: float, path: str = ""
) -> Mismatch | None:
    """Return the first :class:`Mismatch` between ``expected`` and ``actual`` (or None)."""
    here = path or "$"
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return Mismatch(here, "an object", type(actual).__name__, atol, rtol, "not an object")
        for key in sorted(expected, key=_key_rank):
            sub = f"{path}.{key}" if path else key
            if key not in actual:
                return Mismatch(
                    sub, _summary(expected[key]), "<missing>", atol, rtol, "missing output"
                )
            m = compare(expected[key], actual[key], atol, rtol, sub)
            if m is not None:
                return m
        return None
    if isinstance(expected, list):
        if isinstance(actual, np.ndarray):
            actual = actual.tolist()
        if not isinstance(actual, list | tuple):
            return Mismatch(
                here, f"a list of {len(expected)}", _show(actual), atol, rtol, "not a list"
            )
        if len(actual) != len(expected):
            return Mismatch(here, f"length {len(expected)}", f"length {len(actual)}", atol, rtol)
        for n, (e, a) in enumerate(zip(expected, actual, strict=True)):
            m = compare(e, a, atol, rtol, f"{here}[{n}]")
            if m is not None:
                return m
        return None
    if isinstance(expected, np.ndarray):
        try:
            arr = np.asarray(actual)
        except Exception as exc:  # noqa: BLE001 - report whatever the adapter sent
            return Mismatch(here, "an array", type(actual).__name__, atol, rtol, str(exc))
        if arr.shape != expected.shape:
            if arr.size == 0 and expected.size == 0:
                return None
            return Mismatch(
                here,
                f"shape {list(expected.shape)}",
                f"shape {list(arr.shape)}",
                atol,
                rtol,
                "shape differs",
            )
        if expected.dtype.kind in "iub":
            if arr.dtype.kind not in "iubf":
                return Mismatch(here, f"{expected.dtype} values", str(arr.dtype), atol, rtol)
            e_flat = expected.reshape(-1)
            a_flat = arr.reshape(-1)
            bad = np.nonzero(e_flat != a_flat)[0]
            if bad.size:
                k = int(bad[0])
                return Mismatch(
                    here + _index_path(expected.shape, k),
                    _scalar(e_flat[k]),
                    _scalar(a_flat[k]),
                    0.0,
                    0.0,
                    f"{bad.size} of {e_flat.size} differ",
                )
            return None
        try:
            a_flat = arr.astype(np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            return Mismatch(here, "float64 values", str(arr.dtype), atol, rtol, str(exc))
        e_flat = expected.reshape(-1)
        ok = np.array(
            [
                _float_close(float(e), float(a), atol, rtol)
                for e, a in zip(e_flat, a_flat, strict=True)
            ],
            dtype=bool,
        )
        if not ok.all():
            bad = np.nonzero(~ok)[0]
            k = int(bad[0])
            return Mismatch(
                here + _index_path(expected.shape, k),
                float(e_flat[k]),
                float(a_flat[k]),
                atol,
                rtol,
                f"{bad.size} of {e_flat.size} differ",
            )
        return None
    if isinstance(expected, float):
        a = _as_float(actual)
        if a is None:
            return Mismatch(here, expected, actual, atol, rtol, "not a number")
        if not _float_close(expected, a, atol, rtol):
            return Mismatch(here, expected, a, atol, rtol)
        return None
    if isinstance(expected, bool):
        if not isinstance(actual, bool | np.bool_) or bool(actual) != expected:
            return Mismatch(here, expected, actual, 0.0, 0.0)
        return None
    if isinstance(expected, int):
        a = _as_int(actual)
        if a is None or a != expected:
            return Mismatch(here, expected, actual, 0.0, 0.0)
        return None
    if expected != actual:
        return Mismatch(here, expected, actual, 0.0, 0.0)
    return None


#: Outputs compared first, so that the first reported difference is the earliest cause
#: (a wrong class before the wrong swap it causes, a wrong swap before wrong contents).
_KEY_ORDER = (
    "frozen_length",
    "n_fresh",
    "total",
    "leaves",
    "priorities",
    "indices",
    "F",
    "rank_segment",
    "sizes",
    "lower_bounds",
    "lengths",
    "segment_of",
    "lists",
    "contents_before",
    "classes",
    "skips",
    "acted_at",
    "outcomes",
    "swaps",
    "s_ptr",
    "contents_after",
    "steps",
)


def _key_rank(key: str) -> tuple[int, str]:
    return (_KEY_ORDER.index(key) if key in _KEY_ORDER else len(_KEY_ORDER), key)


def _summary(x: Any) -> str:
    if isinstance(x, np.ndarray):
        return f"array {list(x.shape)} {x.dtype}"
    return _show(x)


def _scalar(x: Any) -> Any:
    return x.item() if isinstance(x, np.generic) else x


def _as_float(x: Any) -> float | None:
    if isinstance(x, np.ndarray) and x.size == 1:
        x = x.reshape(-1)[0]
    if isinstance(x, bool | np.bool_):
        return None
    if isinstance(x, int | float | np.integer | np.floating):
        return float(x)
    if isinstance(x, str) and x in ("inf", "-inf", "nan"):
        return float(x)
    return None


def _as_int(x: Any) -> int | None:
    if isinstance(x, np.ndarray) and x.size == 1:
        x = x.reshape(-1)[0]
    if isinstance(x, bool | np.bool_):
        return None
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating) and float(x).is_integer():
        return int(x)
    return None


# --------------------------------------------------------------------------- running


def run_cases(
    client: Client,
    cases: Iterable[Case],
    include_slow: bool = False,
    include_refcla_only: bool = False,
) -> Report:
    """Run every case through ``client`` and collect a :class:`Report`.

    Slow cases and refcla-only cases are reported as skipped unless asked for. Once the
    client raises :class:`~refcla.golden.adapter.DriverStopped` (an ``--exec`` command
    that timed out, crashed or lost step), every later case that would have run is an
    error "not run: <cause> at <file> tcId <n>", without calling the client again.
    """
    report = Report(adapter=client.name)
    start = time.perf_counter()
    stopped = ""  # why the driver is gone, once it is: later cases are not run
    for case in cases:
        if case.refcla_only and not include_refcla_only:
            report.results.append(Result(case, "skip", "refcla's own regression case"))
            continue
        if case.slow and not include_slow:
            report.results.append(Result(case, "skip", "slow case: run with --slow"))
            continue
        if stopped:
            report.results.append(Result(case, "error", stopped))
            continue
        try:
            outputs = client.call(case.method, _copy_inputs(case.inputs))
        except Skip as exc:
            report.results.append(Result(case, "skip", str(exc)))
            continue
        except DriverStopped as exc:
            report.results.append(Result(case, "error", f"adapter error: {exc}"))
            stopped = f"not run: {exc.cause} at {case.file} tcId {case.tc_id}"
            continue
        except AdapterError as exc:
            report.results.append(Result(case, "error", f"adapter error: {exc}"))
            continue
        except Exception as exc:  # noqa: BLE001 - a foreign adapter may raise anything
            report.results.append(Result(case, "error", f"{type(exc).__name__}: {exc}"))
            continue
        mismatch = compare(case.expected, outputs, case.atol, case.rtol)
        if mismatch is None:
            report.results.append(Result(case, "pass"))
        else:
            report.results.append(Result(case, "fail", mismatch.describe(), mismatch))
    report.seconds = time.perf_counter() - start
    return report


def _copy_inputs(x: Any) -> Any:
    """A deep copy, so an adapter that writes into its inputs cannot spoil later cases."""
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, dict):
        return {k: _copy_inputs(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy_inputs(v) for v in x]
    return x
