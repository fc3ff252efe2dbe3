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

__all__ = [
    "Case",
    "Mismatch",
    "OutputVerdict",
    "Result",
    "Report",
    "MASS_ALIASES",
    "MASS_RTOL",
    "load_cases",
    "compare",
    "compare_outputs",
    "run_cases",
]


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


#: Verdicts of one output of one case.
OUTPUT_STATUSES = ("pass", "fail", "n/a")


@dataclass
class OutputVerdict:
    """One output of one case: ``pass``, ``fail`` (with its first difference) or ``n/a``."""

    status: str
    detail: str = ""
    mismatch: Mismatch | None = None


@dataclass
class Result:
    """The outcome of one case: ``pass``, ``fail``, ``error``, ``n/a`` or ``skip``.

    ``outputs`` holds a verdict per output (``steps.swaps`` for each key of a list of
    steps) when the case ran. A case passes when every applicable output passes, fails
    when one fails, is ``n/a`` when no output applies (or it needs a capability the
    adapter lacks), ``error`` when the adapter raised, and ``skip`` when the method is
    not implemented or the case was not asked for (slow, refcla-only).
    """

    case: Case
    status: str
    detail: str = ""
    mismatch: Mismatch | None = None
    outputs: dict[str, OutputVerdict] = field(default_factory=dict)


#: Statuses that count against a run.
_BAD = ("fail", "error")


@dataclass
class Report:
    """Results of a run, grouped by unit and by output for the table."""

    adapter: str
    results: list[Result] = field(default_factory=list)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when nothing that applies failed or errored (n/a and skips are allowed)."""
        return not any(r.status in _BAD for r in self.results)

    def counts(self) -> dict[str, int]:
        """Number of cases per status."""
        out = {"pass": 0, "fail": 0, "error": 0, "n/a": 0, "skip": 0}
        for r in self.results:
            out[r.status] += 1
        return out

    def output_counts(self) -> dict[str, int]:
        """Number of (case, output) verdicts per status, over every case that ran."""
        out = dict.fromkeys(OUTPUT_STATUSES, 0)
        for r in self.results:
            for v in r.outputs.values():
                out[v.status] += 1
        return out

    def by_unit(self) -> dict[str, list[Result]]:
        """Results per unit, units in first-seen order."""
        units: dict[str, list[Result]] = {}
        for r in self.results:
            units.setdefault(r.case.unit, []).append(r)
        return units

    def unit_status(self) -> dict[str, str]:
        """``pass``, ``FAIL``, ``n/a`` or ``skip`` per unit.

        A unit fails when any case fails or errors, passes when at least one applicable
        output passed and none failed, is ``n/a`` when nothing in it applies to the
        adapter, and ``skip`` when none of its cases ran at all.
        """
        out = {}
        for unit, rs in self.by_unit().items():
            if any(r.status in _BAD for r in rs):
                out[unit] = "FAIL"
            elif any(r.status == "pass" for r in rs):
                out[unit] = "pass"
            elif any(r.status == "n/a" for r in rs):
                out[unit] = "n/a"
            else:
                out[unit] = "skip"
        return out

    def output_status(self) -> dict[str, dict[str, dict]]:
        """Per unit, per output: ``status`` (``pass``/``FAIL``/``n/a``), the counts of
        its verdicts and ``first`` (the first failing :class:`Result` and its verdict)."""
        table: dict[str, dict[str, dict]] = {}
        for unit, rs in self.by_unit().items():
            outs: dict[str, dict] = {}
            for r in rs:
                for name, v in r.outputs.items():
                    row = outs.setdefault(
                        name, {"pass": 0, "fail": 0, "n/a": 0, "first": None, "why": ""}
                    )
                    row[v.status] += 1
                    if v.status == "fail" and row["first"] is None:
                        row["first"] = (r, v)
                    if v.status == "n/a" and not row["why"]:
                        row["why"] = v.detail
            for row in outs.values():
                row["status"] = "FAIL" if row["fail"] else ("pass" if row["pass"] else "n/a")
            table[unit] = dict(sorted(outs.items(), key=lambda kv: _output_rank(kv[0])))
        return table

    def format_table(self, verbose: bool = False) -> str:
        """The per-unit table with a row per output under each unit that is not all
        pass (every unit with ``verbose``), then the one-line count.

        A failing output shows its first difference (tcId, flags, path, expected,
        actual, tolerance); an n/a output or unit shows why.
        """
        head = ("unit / output", "status", "pass", "fail", "n/a", "skip", "first difference")
        rows = [head]
        status = self.unit_status()
        per_output = self.output_status()
        for unit, rs in self.by_unit().items():
            c = {s: sum(1 for r in rs if r.status == s) for s in self.counts()}
            first = next((r for r in rs if r.status in _BAD), None)
            note = ""
            if first is not None:
                note = _case_tag(first) + (
                    first.mismatch.describe() if first.mismatch else first.detail
                )
            elif status[unit] in ("skip", "n/a"):
                note = next((r.detail for r in rs if r.status == status[unit]), "")
            rows.append(
                (
                    unit,
                    status[unit],
                    str(c["pass"]),
                    str(c["fail"] + c["error"]),
                    str(c["n/a"]),
                    str(c["skip"]),
                    note,
                )
            )
            outs = per_output.get(unit, {})
            if verbose or any(o["status"] != "pass" for o in outs.values()):
                for name, o in outs.items():
                    note = ""
                    if o["first"] is not None:
                        r, v = o["first"]
                        note = _case_tag(r) + v.detail
                    elif o["status"] == "n/a":
                        note = o["why"]
                    rows.append(
                        (
                            f"  .{name}",
                            o["status"],
                            str(o["pass"]),
                            str(o["fail"]),
                            str(o["n/a"]),
                            "",
                            note,
                        )
                    )
        n = len(head) - 1
        widths = [max(len(r[i]) for r in rows) for i in range(n)]
        lines = []
        for r in rows:
            cells = [r[i].ljust(widths[i]) for i in range(n)]
            lines.append(("  ".join(cells) + "  " + r[n]).rstrip())
        lines.insert(1, "-" * (sum(widths) + 2 * n + 16))
        lines.append("")
        lines.append(self.summary_line())
        lines.extend(f"note: {note}" for note in self.notes)
        return "\n".join(lines)

    def summary_line(self) -> str:
        """``NAME: 35 passed, 0 failed, 4 n/a, 71 skipped (outputs: ...) in 0.1 s``."""
        c = self.counts()
        o = self.output_counts()
        return (
            f"{self.adapter}: {c['pass']} passed, {c['fail'] + c['error']} failed, "
            f"{c['n/a']} n/a, {c['skip']} skipped (outputs: {o['pass']} passed, "
            f"{o['fail']} failed, {o['n/a']} n/a) in {self.seconds:.1f} s"
        )

    def failures(self) -> list[Result]:
        """The failed and errored results."""
        return [r for r in self.results if r.status in _BAD]

    def to_json(self) -> dict:
        """A JSON-ready summary: counts, unit and output statuses, and every case with
        its status, first difference and per-output verdicts."""
        return {
            "adapter": self.adapter,
            "ok": self.ok,
            "counts": self.counts(),
            "output_counts": self.output_counts(),
            "units": self.unit_status(),
            "outputs": {
                unit: {
                    name: {k: o[k] for k in ("status", "pass", "fail", "n/a")}
                    for name, o in outs.items()
                }
                for unit, outs in self.output_status().items()
            },
            "notes": list(self.notes),
            "cases": [
                {
                    "file": r.case.file,
                    "unit": r.case.unit,
                    "tcId": r.case.tc_id,
                    "flags": list(r.case.flags),
                    "status": r.status,
                    "detail": r.mismatch.describe() if r.mismatch else r.detail,
                    "outputs": {
                        name: {"status": v.status, "detail": v.detail}
                        for name, v in r.outputs.items()
                    },
                }
                for r in self.results
            ],
        }


def _case_tag(r: Result) -> str:
    return f"tcId {r.case.tc_id} [{','.join(r.case.flags)}]: "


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
        if expected.size == 0:
            return None  # an empty list decodes as float64; nothing to compare
        if expected.dtype.kind in "iub":
            if expected.dtype.kind == "b" and arr.dtype.kind != "b":
                return Mismatch(
                    here, "bool values", f"{arr.dtype} values", 0.0, 0.0, "not booleans"
                )
            if expected.dtype.kind in "iu" and arr.dtype.kind not in "iu":
                return Mismatch(
                    here,
                    f"{expected.dtype} values",
                    f"{arr.dtype} values",
                    0.0,
                    0.0,
                    _NOT_INTEGER if arr.dtype.kind == "f" else "not integers",
                )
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
        if a is None:
            reason = _NOT_INTEGER if _as_float(actual) is not None else "not an integer"
            return Mismatch(here, expected, actual, 0.0, 0.0, reason)
        if a != expected:
            return Mismatch(here, expected, actual, 0.0, 0.0)
        return None
    if expected != actual:
        return Mismatch(here, expected, actual, 0.0, 0.0)
    return None


#: Why a float is refused where an integer is expected.
_NOT_INTEGER = (
    "a float where an integer is expected: integer outputs must be sent as integers "
    "(JSON 2, not 2.0; an int64 array, not float64)"
)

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
    return None  # a float, even 2.0, is not an integer output (decision X5)


# --------------------------------------------------------------------------- per output

#: Outputs that an adapter may give as leaf masses ``m = p^α`` instead: the kit then
#: compares the masses with the expected ``p`` raised to the case's ``alpha``.
MASS_ALIASES = {"priorities": "leaf_masses", "max_priority": "max_leaf_mass"}

#: The smallest rtol a leaf-mass comparison uses: 4 ulp of 1, for ``pow`` in two math
#: libraries (each within an ulp or two) applied to the same exact ``p``.
MASS_RTOL = 4 * 2.0**-52


def _is_steps(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def compare_outputs(
    expected: dict,
    actual: Any,
    atol: float,
    rtol: float,
    absent: dict[str, str] | None = None,
    alpha: float | None = None,
) -> dict[str, OutputVerdict]:
    """Compare every output on its own: ``{name: OutputVerdict}`` in causal order.

    ``absent`` maps outputs that do not apply to the reason (declared absent or implied
    by a capability); they are ``n/a``. An output that is a list of step objects is
    split into one output per key (``steps.swaps``: that key in every step; ``steps``
    in ``absent`` covers them all). Where ``priorities`` or ``max_priority`` is missing
    but ``leaf_masses`` or ``max_leaf_mass`` is given and the case has ``alpha``, the
    masses are compared with ``p ** alpha`` of the expected values, with rtol at least
    :data:`MASS_RTOL`.
    """
    absent = absent or {}
    verdicts: dict[str, OutputVerdict] = {}
    if not isinstance(actual, dict):
        m = Mismatch("$", "an object", type(actual).__name__, atol, rtol, "not an object")
        return {k: OutputVerdict("fail", m.describe(), m) for k in expected}
    for key in sorted(expected, key=_key_rank):
        value = expected[key]
        if _is_steps(value):
            subs = sorted({k for step in value for k in step}, key=_key_rank)
            for sub in subs:
                name = f"{key}.{sub}"
                why = absent.get(name) or absent.get(key)
                if why:
                    verdicts[name] = OutputVerdict("n/a", why)
                    continue
                verdicts[name] = _verdict(_compare_steps(key, sub, value, actual, atol, rtol))
            continue
        if key in absent:
            verdicts[key] = OutputVerdict("n/a", absent[key])
            continue
        alias = MASS_ALIASES.get(key)
        if key not in actual and alias in actual and alpha is not None:
            masses = _masses(value, alpha)
            m = compare(masses, actual[alias], atol, max(rtol, MASS_RTOL), alias)
            if m is not None:
                m = Mismatch(
                    m.path,
                    m.expected,
                    m.actual,
                    m.atol,
                    m.rtol,
                    (m.reason + "; " if m.reason else "") + f"p^alpha, alpha={alpha!r}",
                )
            verdicts[key] = _verdict(m, f"as {alias} = p^alpha")
            continue
        sub_actual = {key: actual[key]} if key in actual else {}
        verdicts[key] = _verdict(compare({key: value}, sub_actual, atol, rtol))
    return verdicts


def _masses(p: Any, alpha: float) -> Any:
    if isinstance(p, np.ndarray):
        return np.power(p.astype(np.float64), float(alpha))
    return float(p) ** float(alpha)


def _compare_steps(
    key: str, sub: str, expected: list, actual: dict, atol: float, rtol: float
) -> Mismatch | None:
    got = actual.get(key)
    if got is None:
        return Mismatch(key, f"{len(expected)} steps", "<missing>", atol, rtol, "missing output")
    if not isinstance(got, list | tuple):
        return Mismatch(key, f"a list of {len(expected)}", _show(got), atol, rtol, "not a list")
    if len(got) != len(expected):
        return Mismatch(key, f"length {len(expected)}", f"length {len(got)}", atol, rtol)
    for n, (e, a) in enumerate(zip(expected, got, strict=True)):
        if sub not in e:
            continue
        path = f"{key}[{n}].{sub}"
        if not isinstance(a, dict):
            return Mismatch(f"{key}[{n}]", "an object", type(a).__name__, atol, rtol)
        if sub not in a:
            return Mismatch(path, _summary(e[sub]), "<missing>", atol, rtol, "missing output")
        m = compare(e[sub], a[sub], atol, rtol, path)
        if m is not None:
            return m
    return None


def _causal_rank(v: OutputVerdict) -> tuple[int, int]:
    """Earliest step first, then the output order: the case's first difference."""
    path = v.mismatch.path if v.mismatch else ""
    step = 0
    if "[" in path and path.split("[", 1)[0].isidentifier() and "]." in path:
        head = path.split("[", 1)[1].split("]", 1)[0]
        step = int(head) if head.isdigit() else 0
    return (step, 0)


def _output_rank(name: str) -> tuple[tuple[int, str], tuple[int, str]]:
    """Causal order of output names, ``steps.swaps`` by its key within a step."""
    top, _, sub = name.partition(".")
    return (_key_rank(top), _key_rank(sub) if sub else (-1, ""))


def _verdict(m: Mismatch | None, note: str = "") -> OutputVerdict:
    if m is None:
        return OutputVerdict("pass", note)
    return OutputVerdict("fail", m.describe(), m)


# --------------------------------------------------------------------------- running


def run_cases(
    client: Client,
    cases: Iterable[Case],
    include_slow: bool = False,
    include_refcla_only: bool = False,
) -> Report:
    """Run every case through ``client`` and collect a :class:`Report`.

    The client's capabilities are read once first. Slow cases and refcla-only cases
    are reported as skipped unless asked for; a case that needs a capability the
    adapter lacks is ``n/a`` without a call; the other cases are compared output by
    output (:func:`compare_outputs`). Once the client raises
    :class:`~refcla.golden.adapter.DriverStopped` (an ``--exec`` command that timed
    out, crashed or lost step), every later case that would have run is an error
    "not run: <cause> at <file> tcId <n>", without calling the client again.
    """
    from refcla.golden.capabilities import FULL

    report = Report(adapter=client.name)
    start = time.perf_counter()
    stopped = ""  # why the driver is gone, once it is: later cases are not run
    try:
        caps = client.capabilities()
    except DriverStopped as exc:
        caps = FULL
        report.notes.append(f"capabilities request: {exc}")
        stopped = f"not run: {exc.cause} at the capabilities request"
    note = getattr(client, "capabilities_note", "")
    if note:
        report.notes.append(note)
    for case in cases:
        if case.refcla_only and not include_refcla_only:
            report.results.append(Result(case, "skip", "refcla's own regression case"))
            continue
        if case.slow and not include_slow:
            report.results.append(Result(case, "skip", "slow case: run with --slow"))
            continue
        why = caps.case_reason(case.method, case.inputs)
        if why:
            report.results.append(Result(case, "n/a", why))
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
        alpha = case.inputs.get("alpha")
        verdicts = compare_outputs(
            case.expected,
            outputs,
            case.atol,
            case.rtol,
            absent=caps.absent_outputs(case.method),
            alpha=float(alpha) if isinstance(alpha, int | float) else None,
        )
        failed = [v for v in verdicts.values() if v.status == "fail"]
        if failed:
            first = min(failed, key=_causal_rank)
            report.results.append(Result(case, "fail", first.detail, first.mismatch, verdicts))
        elif any(v.status == "pass" for v in verdicts.values()):
            report.results.append(Result(case, "pass", outputs=verdicts))
        else:
            report.results.append(Result(case, "n/a", "no output applies", outputs=verdicts))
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
