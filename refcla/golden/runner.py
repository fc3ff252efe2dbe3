"""Run golden cases through an adapter and report per case, output and unit.

:func:`load_cases` reads and checks the case files, :func:`run_cases` sends each case to
a client (a Python adapter or an ``--exec`` driver) and compares the answer with
:func:`refcla.golden.compare.compare_outputs`, whose rules the module docstring of
``refcla.golden.compare`` states.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from refcla.golden.adapter import AdapterError, Client, DriverStopped, Skip
from refcla.golden.compare import (
    MASS_ALIASES,
    MASS_RTOL,
    OUTPUT_STATUSES,
    Mismatch,
    OutputVerdict,
    causal_rank,
    compare,
    compare_outputs,
    output_rank,
    stream_rank,
)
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
    conventions: tuple[str, ...] = ()
    hints: tuple[str, ...] = ()
    """The file's notes on the case's flags (``"Flag: note"``): the hint an unexplained
    failure carries (decision PK1)."""


@dataclass
class Result:
    """The outcome of one case: ``pass``, ``fail``, ``error``, ``convention``, ``n/a`` or
    ``skip``.

    ``convention``: the case fails as expected under the conventions checked, and passes
    under another value of the case's own ``conventions`` (``passes_under``): the port
    follows a documented alternative reading, which is not a failure (decision CV3).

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
    passes_under: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    """Wall time of the case: the adapter call and the comparison (0 when not run)."""

    @property
    def category(self) -> str:
        """What explains the case's difference from refcla's contract (decision PK1):
        ``unexplained`` (fail, error), ``convention``, ``design difference`` (n/a) or
        ``""`` (pass, skip)."""
        return {
            "fail": "unexplained",
            "error": "unexplained",
            "convention": "convention",
            "n/a": "design difference",
        }.get(self.status, "")


#: Statuses that count against a run.
_BAD = ("fail", "error")


@dataclass
class Report:
    """Results of a run, grouped by unit and by output for the table."""

    adapter: str
    results: list[Result] = field(default_factory=list)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    conventions: dict[str, str] = field(default_factory=dict)
    precision: str = "float64"

    @property
    def ok(self) -> bool:
        """True when nothing that applies failed or errored (n/a and skips are allowed)."""
        return not any(r.status in _BAD for r in self.results)

    def counts(self) -> dict[str, int]:
        """Number of cases per status."""
        out = {"pass": 0, "fail": 0, "error": 0, "convention": 0, "n/a": 0, "skip": 0}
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

    def category_counts(self) -> dict[str, int]:
        """(case, output) verdicts per category (:data:`~refcla.golden.compare.CATEGORIES`);
        a case that did not run to a comparison (n/a as a whole, error) counts once."""
        from refcla.golden.compare import CATEGORIES

        out = dict.fromkeys(CATEGORIES, 0)
        for r in self.results:
            cats = [_output_category(r, v) for v in r.outputs.values()] or [r.category]
            for c in cats:
                if c:
                    out[c] += 1
        return out

    def unit_seconds(self) -> dict[str, float]:
        """Wall time per unit (adapter calls and comparisons), units in first-seen order."""
        return {unit: sum(r.seconds for r in rs) for unit, rs in self.by_unit().items()}

    def by_unit(self) -> dict[str, list[Result]]:
        """Results per unit, units in first-seen order."""
        units: dict[str, list[Result]] = {}
        for r in self.results:
            units.setdefault(r.case.unit, []).append(r)
        return units

    def unit_status(self) -> dict[str, str]:
        """``pass``, ``FAIL``, ``convention``, ``n/a`` or ``skip`` per unit.

        A unit fails when any case fails or errors, is ``convention`` when some case
        differs only by a convention and none failed, passes when at least one
        applicable output passed and none failed, is ``n/a`` when nothing in it applies
        to the adapter, and ``skip`` when none of its cases ran at all.
        """
        out = {}
        for unit, rs in self.by_unit().items():
            if any(r.status in _BAD for r in rs):
                out[unit] = "FAIL"
            elif any(r.status == "convention" for r in rs):
                out[unit] = "convention"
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
            table[unit] = dict(sorted(outs.items(), key=lambda kv: output_rank(kv[0])))
        return table

    def format_table(self, verbose: bool = False) -> str:
        """The per-unit table with a row per output under each unit that is not all
        pass (every unit with ``verbose``), then the one-line count.

        A failing output shows its first difference (tcId, flags, path, expected,
        actual, tolerance); an n/a output or unit shows why.
        """
        head = ("unit / output", "status", "pass", "fail", "n/a", "skip", "s", "first difference")
        rows = [head]
        status = self.unit_status()
        per_output = self.output_status()
        seconds = self.unit_seconds()
        for unit, rs in self.by_unit().items():
            c = {s: sum(1 for r in rs if r.status == s) for s in self.counts()}
            first = next((r for r in rs if r.status in _BAD), None)
            note = ""
            if first is not None:
                note = "[unexplained] " + _case_tag(first) + _detail(first)
            elif status[unit] in ("skip", "n/a", "convention"):
                note = next((r.detail for r in rs if r.status == status[unit]), "")
                if status[unit] == "convention":
                    note = _case_tag(next(r for r in rs if r.status == "convention")) + note
            rows.append(
                (
                    unit,
                    status[unit],
                    str(c["pass"] + c["convention"]),
                    str(c["fail"] + c["error"]),
                    str(c["n/a"]),
                    str(c["skip"]),
                    f"{seconds[unit]:.2f}",
                    note,
                )
            )
            outs = per_output.get(unit, {})
            if verbose or any(o["status"] != "pass" for o in outs.values()):
                for name, o in outs.items():
                    note = ""
                    if o["first"] is not None:
                        r, v = o["first"]
                        note = "[unexplained] " + _case_tag(r) + v.detail
                    elif o["status"] == "n/a":
                        note = "[design difference] " + o["why"]
                    rows.append(
                        (
                            f"  .{name}",
                            o["status"],
                            str(o["pass"]),
                            str(o["fail"]),
                            str(o["n/a"]),
                            "",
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
        lines.extend(f"convention: {line}" for line in self.convention_summary())
        lines.extend(f"note: {note}" for note in self.notes)
        return "\n".join(lines)

    def summary_line(self) -> str:
        """``NAME: 35 passed, 0 failed, 4 n/a, 71 skipped (outputs: ...) in 0.1 s``."""
        c = self.counts()
        o = self.output_counts()
        conv = f", {c['convention']} differ only by a convention" if c["convention"] else ""
        bad = self.category_counts()["unexplained"]
        cand = f"; {bad} unexplained (bug candidates)" if bad else ""
        return (
            f"{self.adapter}: {c['pass']} passed, {c['fail'] + c['error']} failed, "
            f"{c['n/a']} n/a, {c['skip']} skipped{conv} (outputs: {o['pass']} passed, "
            f"{o['fail']} failed, {o['n/a']} n/a{cand}) in {self.seconds:.1f} s"
        )

    def convention_summary(self) -> list[str]:
        """One line per alternative setting the differing cases pass under, with the
        units, the case count and the option that checks the port under it."""
        groups: dict[tuple, list[Result]] = {}
        for r in self.results:
            if r.status == "convention":
                groups.setdefault(tuple(sorted(r.passes_under.items())), []).append(r)
        lines = []
        for setting, rs in groups.items():
            units = sorted({r.case.unit for r in rs})
            opts = " ".join(f"--convention {k}={v}" for k, v in setting)
            lines.append(
                f"{len(rs)} case(s) of {', '.join(units)}: {rs[0].detail}; check with {opts}"
            )
        return lines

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
            "unit_seconds": self.unit_seconds(),
            "outputs": {
                unit: {
                    name: {k: o[k] for k in ("status", "pass", "fail", "n/a")}
                    for name, o in outs.items()
                }
                for unit, outs in self.output_status().items()
            },
            "categories": self.category_counts(),
            "precision": self.precision,
            "notes": list(self.notes),
            "conventions": dict(self.conventions),
            "convention_summary": self.convention_summary(),
            "cases": [
                {
                    "file": r.case.file,
                    "unit": r.case.unit,
                    "tcId": r.case.tc_id,
                    "flags": list(r.case.flags),
                    "status": r.status,
                    "category": r.category,
                    "conventions": list(r.case.conventions),
                    "passes_under": dict(r.passes_under),
                    "detail": _detail(r),
                    **({"hint": "; ".join(r.case.hints)} if r.category == "unexplained" else {}),
                    "outputs": {
                        name: {
                            "status": v.status,
                            "detail": v.detail,
                            **(
                                {"category": _output_category(r, v)}
                                if _output_category(r, v)
                                else {}
                            ),
                            **(
                                {"hint": "; ".join(r.case.hints)}
                                if _output_category(r, v) == "unexplained"
                                else {}
                            ),
                        }
                        for name, v in r.outputs.items()
                    },
                }
                for r in self.results
            ],
        }


def _case_tag(r: Result) -> str:
    return f"tcId {r.case.tc_id} [{','.join(r.case.flags)}]: "


def _detail(r: Result) -> str:
    """The case's detail: its first failing output's (with hints), else the mismatch."""
    if r.detail:
        return r.detail
    return r.mismatch.describe() if r.mismatch else ""


def _output_category(r: Result, v: OutputVerdict) -> str:
    """An output's category; every output of a ``convention`` case is ``convention``
    except those n/a by a declaration."""
    if r.status == "convention" and v.status != "n/a":
        return "convention"
    return v.category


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
                    conventions=tuple(test.get("conventions", ())),
                    hints=tuple(
                        f"{flag}: {doc.get('notes', {})[flag]}"
                        for flag in test["flags"]
                        if flag in doc.get("notes", {})
                    ),
                )


def _decode(value: Any, path: Path, where: str) -> Any:
    """:func:`decode` with the file and the tcId (or group) in front of any error."""
    try:
        return decode(value, path.parent)
    except GoldenFormatError as exc:
        raise GoldenFormatError(f"{path.name}: {where}: {exc}") from None


# --------------------------------------------------------------------------- running


def run_cases(
    client: Client,
    cases: Iterable[Case],
    include_slow: bool = False,
    include_refcla_only: bool = False,
    conventions: Mapping[str, str] | None = None,
    precision: str | None = None,
) -> Report:
    """Run every case through ``client`` and collect a :class:`Report`.

    The client's capabilities are read once first. Slow cases and refcla-only cases
    are reported as skipped unless asked for; a case that needs a capability the
    adapter lacks is ``n/a`` without a call; the other cases are compared output by
    output (:func:`compare_outputs`). Once the client raises
    :class:`~refcla.golden.adapter.DriverStopped` (an ``--exec`` command that timed
    out, crashed or lost step), every later case that would have run is an error
    "not run: <cause> at <file> tcId <n>", without calling the client again.

    ``conventions`` (``{name: value}``) checks the port under those alternatives: a case
    that depends on one is compared with what refcla computes under it, on the fly
    (decision CV2). A case that fails and passes under another value of one of its own
    conventions is ``convention``, not ``fail`` (decision CV3).

    ``precision`` (``float64`` or ``float32``) is the comparison profile of
    :mod:`refcla.golden.precision`: a port computing in float32 is compared with
    tolerances from float32 rounding, and cases it cannot reproduce are ``n/a`` with the
    reason (decisions PS1–PS5); ``None`` takes the adapter's declared ``precision``
    (refcla's float64 if it declares none, decision PK3). Each result records its wall
    time (``Result.seconds``).

    A failing output whose expected value a declared design difference changes
    (``interval``, ``min_of``: :mod:`refcla.golden.declared`) is compared again with the
    declared answer: a match is n/a with category ``design difference`` and the reason,
    anything else stays a FAIL (decision PK2). Index outputs are checked against the
    filled slots and their masses first (decision PK4), and under the float64 profile a
    float output sent as float32 fails (decision PK5).
    """
    from refcla.golden.capabilities import FULL
    from refcla.golden.conventions import check_conventions
    from refcla.golden.precision import profile

    target = check_conventions(conventions)
    if precision is not None:
        profile(precision)  # a bad name is a ValueError before anything runs
    report = Report(adapter=client.name, conventions=dict(conventions or {}))
    start = time.perf_counter()
    stopped = ""  # why the driver is gone, once it is: later cases are not run
    try:
        caps = client.capabilities()
    except DriverStopped as exc:
        caps = FULL
        report.notes.append(f"capabilities request: {exc}")
        stopped = f"not run: {exc.cause} at the capabilities request"
    declared = caps.feature("precision")
    prof = profile(precision or declared)
    report.precision = prof.name
    if prof.note():
        report.notes.append(prof.note() + ("" if precision else " (declared by the adapter)"))
    elif precision and declared != precision:
        report.notes.append(f"precision {precision} asked for; the adapter declares {declared}")
    note = getattr(client, "capabilities_note", "")
    if note:
        report.notes.append(note)
    recomputed: dict[tuple[float, float], int] = {}
    for case in cases:
        if case.refcla_only and not include_refcla_only:
            report.results.append(Result(case, "skip", "refcla's own regression case"))
            continue
        if case.slow and not include_slow:
            report.results.append(Result(case, "skip", "slow case: run with --slow"))
            continue
        case = _at_declared_epsilon(case, caps, recomputed)
        why = caps.case_reason(case.method, case.inputs) or prof.case_reason(case)
        if why:
            report.results.append(Result(case, "n/a", why))
            continue
        if stopped:
            report.results.append(Result(case, "error", stopped))
            continue
        t_case = time.perf_counter()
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

        def judge(
            expected: dict, outputs: Any = outputs, case: Case = case, alpha: Any = alpha
        ) -> dict:
            return prof.verdicts(
                case,
                outputs,
                absent=caps.absent_outputs(case.method),
                alpha=float(alpha) if isinstance(alpha, int | float) else None,
                expected=expected,
            )

        asked = {n: target[n] for n in case.conventions}
        verdicts = _with_declared(case, caps, judge, _expected_for(case, asked))
        failed = [v for v in verdicts.values() if v.status == "fail"]
        other = (
            _passing_alternative(case, asked, partial(_with_declared, case, caps, judge))
            if failed
            else None
        )
        if other is not None:
            setting, alt_verdicts = other
            report.results.append(
                Result(
                    case,
                    "convention",
                    _convention_detail(asked, setting),
                    outputs=alt_verdicts,
                    passes_under=setting,
                )
            )
        elif failed:
            if case.method == "replay_stream":
                start_at = int(case.inputs.get("learn_start", 0))
                expected = _expected_for(case, asked)
                first = min(failed, key=lambda v: stream_rank(v, expected, start_at))
            else:
                first = min(failed, key=causal_rank)
            report.results.append(Result(case, "fail", first.detail, first.mismatch, verdicts))
        elif any(v.status == "pass" for v in verdicts.values()):
            report.results.append(Result(case, "pass", outputs=verdicts))
        else:
            report.results.append(Result(case, "n/a", "no output applies", outputs=verdicts))
        report.results[-1].seconds = time.perf_counter() - t_case
    for (was, now), count in sorted(recomputed.items()):
        report.notes.append(
            f"{count} case(s) at epsilon={was!r} run at the adapter's declared epsilon={now!r}, "
            "their expected outputs computed by refcla on the fly (decision PK7)"
        )
    report.seconds = time.perf_counter() - start
    return report


#: Methods whose ``epsilon`` is a free parameter of the contract (p = |δ| + ε).
_EPS_METHODS = ("stratified_sample", "replay_writes")


def _at_declared_epsilon(case: Case, caps: Any, tally: dict) -> Case:
    """The case at the ε the adapter declares, when it refuses the case's own ε: the
    inputs with that ε and the expected outputs recomputed by refcla (decision PK7).
    ε is a parameter of p = |δ| + ε, not a convention; refcla computes any value."""
    if case.method not in _EPS_METHODS or "epsilon" not in case.inputs:
        return case
    was = float(case.inputs["epsilon"])
    now = caps.pick(case.method, "epsilon", was)
    if now == was:
        return case
    from dataclasses import replace

    from refcla.golden.conventions import expected_under

    inputs = {**case.inputs, "epsilon": now}
    expected = expected_under(case.method, inputs, {}, case.expected)
    tally[was, now] = tally.get((was, now), 0) + 1
    return replace(case, inputs=inputs, expected=expected)


def _with_declared(case: Case, caps: Any, judge: Any, expected: dict) -> dict:
    """``judge(expected)``, with each failing output that a declared design difference
    explains turned n/a (decision PK2); one it does not explain keeps its failure and
    says that the declaration does not explain it."""
    from refcla.golden.declared import alternatives

    verdicts = judge(expected)
    failing = {k for k, v in verdicts.items() if v.status == "fail"}
    if not failing:
        return verdicts
    found = alternatives(case.method, case.inputs, expected, caps)
    alts = {k: a for k, a in found.items() if k in failing}
    if not alts:
        return verdicts
    redo = judge({**expected, **{k: a[0] for k, a in alts.items()}})
    out = dict(verdicts)
    for key, (_value, declaration, match) in alts.items():
        v = redo[key]
        if v.status == "pass":
            why = f"design difference: {declaration}; {match}"
            out[key] = OutputVerdict("n/a", why, category="design difference")
        elif v.mismatch is not None and v.detail != verdicts[key].detail:
            text = f"{v.detail} (not explained by the declaration: {declaration})"
            out[key] = OutputVerdict("fail", text, v.mismatch)
    return out


def _non_default(settings: Mapping[str, str]) -> dict[str, str]:
    from refcla.golden.conventions import CONVENTIONS

    return {n: v for n, v in settings.items() if v != CONVENTIONS[n].default}


def _expected_for(case: Case, settings: Mapping[str, str]) -> dict:
    """The case's expected outputs under ``settings`` (its own conventions only): the
    shipped ones for refcla's values, else recomputed by refcla (decision CV2)."""
    from refcla.golden.conventions import expected_under

    changed = _non_default(settings)
    if not changed:
        return case.expected
    return expected_under(case.method, case.inputs, changed, case.expected)


def _passing_alternative(
    case: Case, asked: Mapping[str, str], judge: Any
) -> tuple[dict[str, str], dict] | None:
    """The first other setting of the case's conventions (fewest changes first) under
    which every applicable output passes, with its verdicts; None if there is none.
    The setting returned holds the conventions whose value differs from ``asked``."""
    from refcla.golden.conventions import alternative_settings

    for setting in alternative_settings(case.conventions, asked):
        verdicts = judge(_expected_for(case, setting))
        statuses = [v.status for v in verdicts.values()]
        if "pass" in statuses and "fail" not in statuses:
            return {n: v for n, v in setting.items() if v != asked[n]}, verdicts
    return None


def _convention_detail(asked: Mapping[str, str], passes: Mapping[str, str]) -> str:
    """``differs from refcla's convention max_priority (R4); passes under
    max_priority=current`` (or from the convention asked for with ``--convention``)."""
    from refcla.golden.conventions import CONVENTIONS, describe

    parts = []
    for name in sorted(passes):
        conv = CONVENTIONS[name]
        if asked[name] == conv.default:
            parts.append(f"refcla's convention {name} ({conv.decision})")
        else:
            parts.append(f"the convention asked for, {name}={asked[name]}")
    return f"differs from {' and '.join(parts)}; passes under {describe(passes)}"


def _copy_inputs(x: Any) -> Any:
    """A deep copy, so an adapter that writes into its inputs cannot spoil later cases."""
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, dict):
        return {k: _copy_inputs(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy_inputs(v) for v in x]
    return x
