"""``docs/spec.md`` against the code: paper tags, code references, decisions, worked example.

The annotated specification maps every equation and algorithm line of the paper to the code
that implements it. These tests keep the two in step, so that a renamed function or a
dropped tag breaks the build, not the reader:

* every paper tag in the spec names a real equation or line (Eqs. (1)–(10), Alg. 1 l. 1–26,
  Alg. 2 l. 1–11, Alg. 3 l. 1–17, Table I), and each line it covers is covered by a tag in a
  docstring or comment under ``refcla/``; in the other direction every tag under ``refcla/``
  is valid and covered by the spec;
* every code reference ``refcla/<path>.py::<Symbol>`` (``Symbol`` may be dotted,
  ``Class.method``) imports and resolves;
* in a spec table row whose first cell holds tags, each line of those tags is carried by the
  source of at least one code reference of the row (the row points at code that says so);
* every ``decisions.md#ID`` link names a decision that exists;
* the worked example's blocks equal what the golden case ``worked_example`` says, and the
  Eq. (10) figures equal what ``refcla.replay.memory`` computes.

Tag grammar (the spec documents it too): ``Eq. (n)``; ``Eqs. (a)–(b)`` covers a..b;
``Alg. a l. n``; ``Alg. a l. n–m`` (en dash or hyphen) covers every line n..m; ``Alg. a l.
n, m–k`` is a list of those; ``Table I``. Text is read with comment markers removed and
whitespace collapsed, so a tag broken across two comment or docstring lines still counts.

``python tests/test_spec.py --write`` regenerates the generated blocks of ``docs/spec.md``
(between ``<!-- generated:NAME -->`` and ``<!-- /generated:NAME -->``) from the golden case.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import importlib.util
import inspect
import json
import math
import os
import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "docs" / "spec.md"
DOCS = ROOT / "docs"
CODE = ROOT / "refcla"

#: Lines of each algorithm, numbered as docs/spec.md numbers them.
ALG_LINES = {1: 26, 2: 11, 3: 17}
N_EQUATIONS = 10
TABLES = ("I",)

#: Spec tags the code does not carry yet, with the change that makes them pass. A unit
#: listed here may be missing from the code (globally) or from the code references of the
#: spec rows that name it. Once the tag is added the entry must go (a test says so), so the
#: table can only shrink.
PENDING: dict[str, str] = {}

# --------------------------------------------------------------------------- reading text

_DASH = r"\s*[–-]\s*"
_NUM_RANGE = rf"\d+(?:{_DASH}\d+)?"
_TAG = re.compile(
    rf"(?P<eq>Eqs?\.\s\((?P<eqs>\d+\)(?:(?:{_DASH}|,\s*)\(\d+\))*))"
    rf"|(?P<alg>Alg\.\s(?P<a>\d+)\sl\.\s(?P<lines>{_NUM_RANGE}(?:,\s*{_NUM_RANGE})*))"
    r"|(?P<table>Table\s(?P<t>[IVX]+)\b)"
)
_REF = re.compile(r"(?P<path>refcla/[\w/]+\.py)::(?P<symbol>[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)")
_PATH = re.compile(r"(?<![\w/.])(?P<path>(?:refcla|tests|validation)/[\w/.-]+\.py)\b")
_DECISION_LINK = re.compile(r"decisions\.md#(?P<id>[A-Za-z0-9_-]+)")


def _normalize(text: str, python: bool) -> tuple[str, list[int]]:
    """Collapse whitespace (and leading ``#`` comment markers); keep each char's offset."""
    if python:
        text = re.sub(r"(?m)^([ \t]*)#+", lambda m: m.group(1) + " ", text)
    out: list[str] = []
    offsets: list[int] = []
    space = False
    for i, ch in enumerate(text):
        if ch.isspace():
            if not space:
                out.append(" ")
                offsets.append(i)
            space = True
        else:
            out.append(ch)
            offsets.append(i)
            space = False
    return "".join(out), offsets


def _expand(first: int, last: int) -> range:
    return range(first, last + 1)


@dataclasses.dataclass(frozen=True)
class Tag:
    """One paper tag found in a file: its text, where, and the units (lines) it covers."""

    text: str
    path: str
    line: int
    units: tuple[str, ...]
    errors: tuple[str, ...]

    def where(self) -> str:
        return f"{self.path}:{self.line}"


def _units(m: re.Match) -> tuple[tuple[str, ...], tuple[str, ...]]:
    units: list[str] = []
    errors: list[str] = []
    if m.group("eq"):
        numbers = [int(x) for x in re.findall(r"\d+", m.group("eqs"))]
        seps = re.findall(r"\)\s*([–\-,])", m.group("eqs"))
        chosen = [numbers[0]]
        for sep, n in zip(seps, numbers[1:], strict=False):
            if sep == ",":
                chosen.append(n)
            elif n < chosen[-1]:
                errors.append(f"descending range ({chosen[-1]})–({n})")
            else:
                chosen.extend(_expand(chosen[-1] + 1, n))
        for n in chosen:
            if not 1 <= n <= N_EQUATIONS:
                errors.append(f"the paper has Eqs. (1)–({N_EQUATIONS}), not ({n})")
            units.append(f"Eq. ({n})")
    elif m.group("alg"):
        a = int(m.group("a"))
        if a not in ALG_LINES:
            errors.append(f"the paper has Algorithms 1–{len(ALG_LINES)}, not {a}")
        for part in re.split(r",\s*", m.group("lines")):
            bounds = [int(x) for x in re.split(_DASH, part)]
            first, last = bounds[0], bounds[-1]
            if last < first:
                errors.append(f"descending range l. {first}–{last}")
            for n in _expand(first, last):
                if a in ALG_LINES and not 1 <= n <= ALG_LINES[a]:
                    errors.append(f"Alg. {a} has lines 1–{ALG_LINES[a]}, not l. {n}")
                units.append(f"Alg. {a} l. {n}")
    else:
        t = m.group("t")
        if t not in TABLES:
            errors.append(f"the paper has Table {', '.join(TABLES)} only, not Table {t}")
        units.append(f"Table {t}")
    return tuple(units), tuple(errors)


def find_tags(text: str, path: str, python: bool) -> list[Tag]:
    """Every paper tag in ``text`` (a Python file when ``python``), with its line number."""
    norm, offsets = _normalize(text, python)
    starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
    tags = []
    for m in _TAG.finditer(norm):
        units, errors = _units(m)
        offset = offsets[m.start()]
        line = _line_of(starts, offset)
        tags.append(Tag(m.group(0), path, line, units, errors))
    return tags


def _line_of(starts: list[int], offset: int) -> int:
    lo, hi = 0, len(starts)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if starts[mid] <= offset:
            lo = mid
        else:
            hi = mid
    return lo + 1


@cache
def spec_text() -> str:
    return SPEC.read_text(encoding="utf-8")


@cache
def spec_tags() -> tuple[Tag, ...]:
    return tuple(find_tags(spec_text(), "docs/spec.md", python=False))


@cache
def code_tags() -> tuple[Tag, ...]:
    tags: list[Tag] = []
    for path in sorted(CODE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        tags.extend(find_tags(path.read_text(encoding="utf-8"), rel, python=True))
    return tuple(tags)


def _covered(tags: tuple[Tag, ...]) -> dict[str, list[Tag]]:
    out: dict[str, list[Tag]] = {}
    for t in tags:
        for u in t.units:
            out.setdefault(u, []).append(t)
    return out


# --------------------------------------------------------------------------- code references


@dataclasses.dataclass(frozen=True)
class Ref:
    """A code reference ``refcla/<path>.py::<Symbol>`` in the spec."""

    path: str
    symbol: str
    line: int

    def __str__(self) -> str:
        return f"{self.path}::{self.symbol}"


def find_refs(text: str) -> list[Ref]:
    starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
    return [
        Ref(m.group("path"), m.group("symbol"), _line_of(starts, m.start()))
        for m in _REF.finditer(text)
    ]


def _module_name(path: str) -> str:
    name = path[: -len(".py")].replace("/", ".")
    return name[: -len(".__init__")] if name.endswith(".__init__") else name


def resolve(path: str, symbol: str) -> tuple[object, object]:
    """Import the module of ``path`` and follow ``symbol``; return (object, its owner).

    Raises ``LookupError`` saying which part is missing.
    """
    if not (ROOT / path).is_file():
        raise LookupError(f"no file {path}")
    module = importlib.import_module(_module_name(path))
    owner: object = module
    obj: object = module
    for part in symbol.split("."):
        owner = obj
        if isinstance(obj, type):
            for klass in obj.__mro__:
                if part in vars(klass):
                    obj = vars(klass)[part]
                    break
            else:
                names = (
                    {f.name for f in dataclasses.fields(obj)}
                    if dataclasses.is_dataclass(obj)
                    else set()
                )
                if part not in names:
                    raise LookupError(
                        f"{path}: {getattr(owner, '__name__', owner)} has no {part!r}"
                    )
                obj = owner
        elif hasattr(obj, part):
            obj = getattr(obj, part)
        else:
            raise LookupError(f"{path}: {getattr(owner, '__name__', owner)!s} has no {part!r}")
    return obj, owner


def _source(obj: object, owner: object) -> str:
    """The source text that belongs to a resolved symbol (its owner's for plain values)."""
    for attr in ("fget", "__func__", "py_func"):
        inner = getattr(obj, attr, None)
        if inner is not None and callable(inner):
            obj = inner
    if not (inspect.isfunction(obj) or inspect.isclass(obj) or inspect.ismodule(obj)):
        obj = owner
    return inspect.getsource(obj)


@cache
def ref_units(path: str, symbol: str) -> frozenset[str]:
    """The units covered by the tags in the source of ``path::symbol``."""
    obj, owner = resolve(path, symbol)
    text = _source(obj, owner)
    return frozenset(u for t in find_tags(text, path, python=True) for u in t.units)


# --------------------------------------------------------------------------- tests: tags


def test_the_spec_has_tags_and_references():
    assert len(spec_tags()) > 50, "docs/spec.md should walk through the paper tag by tag"
    assert len(find_refs(spec_text())) > 50
    assert len(code_tags()) > 50


def test_tag_grammar_expands_ranges_and_lists():
    tags = find_tags(
        "Alg. 1 l. 16–17, Eqs. (6)–(8) and Alg. 2 l. 5-7, Alg. 1 l. 3, 11, 14–15; "
        "Table I; Table II; Alg. 3 l. 18; Eq. (11); Alg. 4 l. 1",
        "x",
        python=False,
    )
    assert [t.units for t in tags[:4]] == [
        ("Alg. 1 l. 16", "Alg. 1 l. 17"),
        ("Eq. (6)", "Eq. (7)", "Eq. (8)"),
        ("Alg. 2 l. 5", "Alg. 2 l. 6", "Alg. 2 l. 7"),
        ("Alg. 1 l. 3", "Alg. 1 l. 11", "Alg. 1 l. 14", "Alg. 1 l. 15"),
    ]
    assert tags[4].units == ("Table I",) and not tags[4].errors
    assert [bool(t.errors) for t in tags[5:]] == [True, True, True, True]
    # A tag split over two comment lines still counts; a bare "l. 5" does not.
    split = find_tags("x = 1  # see Alg. 1\n    # l. 11, then l. 5\n", "x", python=True)
    assert [t.units for t in split] == [("Alg. 1 l. 11",)]


def test_every_tag_names_a_real_equation_line_or_table():
    bad = [
        f"{t.where()}: {t.text!r}: {'; '.join(t.errors)}"
        for t in spec_tags() + code_tags()
        if t.errors
    ]
    assert not bad, "malformed paper tags:\n" + "\n".join(bad)


def test_every_spec_tag_is_carried_by_the_code():
    in_code = _covered(code_tags())
    missing = []
    for t in spec_tags():
        for u in t.units:
            if u not in in_code and u not in PENDING:
                missing.append(
                    f"{t.where()}: {u!r} (from {t.text!r}) is in no docstring or comment "
                    "under refcla/"
                )
    assert not missing, "spec tags without code:\n" + "\n".join(dict.fromkeys(missing))


def test_every_code_tag_is_in_the_spec():
    in_spec = _covered(spec_tags())
    missing = [
        f"{t.where()}: {u!r} (from {t.text!r}) is not covered by docs/spec.md"
        for t in code_tags()
        for u in t.units
        if u not in in_spec
    ]
    assert not missing, "code tags the spec does not explain:\n" + "\n".join(missing)


def test_the_spec_walks_every_equation_and_every_line():
    in_spec = _covered(spec_tags())
    expected = [f"Eq. ({n})" for n in range(1, N_EQUATIONS + 1)]
    expected += [f"Alg. {a} l. {n}" for a, k in ALG_LINES.items() for n in range(1, k + 1)]
    expected += [f"Table {t}" for t in TABLES]
    missing = [u for u in expected if u not in in_spec]
    assert not missing, f"docs/spec.md does not cover: {', '.join(missing)}"


# --------------------------------------------------------------------------- tests: code refs


def test_every_code_reference_resolves():
    bad = []
    for ref in find_refs(spec_text()):
        try:
            resolve(ref.path, ref.symbol)
        except (LookupError, ImportError) as exc:
            bad.append(f"docs/spec.md:{ref.line}: {ref}: {exc}")
    assert not bad, "code references that do not resolve:\n" + "\n".join(bad)


def test_every_path_mentioned_exists():
    text = spec_text()
    starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
    bad = [
        f"docs/spec.md:{_line_of(starts, m.start())}: {m.group('path')} does not exist"
        for m in _PATH.finditer(text)
        if not (ROOT / m.group("path")).is_file()
    ]
    assert not bad, "\n".join(bad)


def _table_rows(text: str):
    """(line number, first cell, whole row) of every Markdown table body row."""
    for n, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s.startswith("|") or re.fullmatch(r"\|[\s:|-]+\|?", s):
            continue
        cells = s.strip("|").split("|")
        yield n, cells[0], s


def test_table_rows_point_at_code_that_carries_their_tags():
    bad = []
    for n, first, row in _table_rows(spec_text()):
        units = [u for t in find_tags(first, "docs/spec.md", python=False) for u in t.units]
        refs = find_refs(row)
        if not units or not refs:
            continue
        carried: set[str] = set()
        for ref in refs:
            try:
                carried |= ref_units(ref.path, ref.symbol)
            except (LookupError, ImportError):
                pass  # reported by test_every_code_reference_resolves
        for u in units:
            if u not in carried and u not in PENDING:
                bad.append(
                    f"docs/spec.md:{n}: {u!r} is carried by none of "
                    f"{', '.join(str(r) for r in refs)}"
                )
    assert not bad, "table rows whose code does not carry the row's tag:\n" + "\n".join(bad)


def test_pending_entries_are_still_pending():
    """Once the code carries a pending tag everywhere the spec asks, its entry must go."""
    in_code = _covered(code_tags())
    in_spec = _covered(spec_tags())
    done = []
    for u, change in PENDING.items():
        assert u in in_spec, f"PENDING lists {u!r}, which docs/spec.md does not use"
        if u not in in_code:
            continue
        rows_ok = True
        for _, first, row in _table_rows(spec_text()):
            units = {x for t in find_tags(first, "x", python=False) for x in t.units}
            refs = find_refs(row)
            if u in units and refs:
                carried = set().union(*(ref_units(r.path, r.symbol) for r in refs))
                rows_ok = rows_ok and u in carried
        if rows_ok:
            done.append(f"{u!r} ({change})")
    assert not done, (
        "the code now carries these tags; delete them from PENDING in tests/test_spec.py:\n"
        + "\n".join(done)
    )


# --------------------------------------------------------------------------- tests: decisions


def decision_ids() -> set[str]:
    """IDs of the decisions: the explicit anchors of docs/decisions.md."""
    merged = DOCS / "decisions.md"
    return set(re.findall(r"""\bid=["']([^"']+)["']""", merged.read_text(encoding="utf-8")))


def test_decision_links_name_existing_decisions():
    ids = decision_ids()
    text = spec_text()
    starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
    bad = [
        f"docs/spec.md:{_line_of(starts, m.start())}: decisions.md#{m.group('id')}"
        for m in _DECISION_LINK.finditer(text)
        if m.group("id") not in ids
    ]
    assert len(list(_DECISION_LINK.finditer(text))) > 30
    assert not bad, "links to decisions that do not exist:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- generated blocks


def _golden_case() -> dict:
    from refcla.golden.format import data_dir, decode

    doc = json.loads((data_dir() / "worked_example.json").read_text(encoding="utf-8"))
    groups = {g["method"]: g for g in doc["testGroups"]}
    seg = groups["segment"]
    swap = groups["classification_swap"]
    return {
        "segment": {
            "parameters": decode(seg["parameters"]),
            "inputs": decode(seg["tests"][0]["inputs"]),
            "expected": decode(seg["tests"][0]["expected"]),
        },
        "swap": {
            "parameters": decode(swap["parameters"]),
            "inputs": decode(swap["tests"][0]["inputs"]),
            "expected": decode(swap["tests"][0]["expected"]),
        },
    }


def _num(x: float) -> str:
    return repr(float(x))


def _cells(values) -> str:
    return "| " + " | ".join(str(v) for v in values) + " |"


def _table(header, rows) -> list[str]:
    out = [_cells(header), _cells(["---"] * len(header))]
    out += [_cells(r) for r in rows]
    return out


def _buffer(label: str, contents, frozen: set[int]) -> str:
    cells = [f"{f'[e{c}]' if a in frozen else f'e{c}':^6}" for a, c in enumerate(contents)]
    return (f"{label:<8}" + "".join(cells)).rstrip()


def render_worked_example() -> dict[str, str]:
    """The generated blocks of the worked example, from the golden case alone."""
    g = _golden_case()
    seg_p, seg_in, seg_out = (
        g["segment"]["parameters"],
        g["segment"]["inputs"],
        g["segment"]["expected"],
    )
    sw_p, sw_in, sw_out = g["swap"]["parameters"], g["swap"]["inputs"], g["swap"]["expected"]
    td = [float(x) for x in seg_in["td_abs"]]
    N = len(td)
    S = int(seg_p["n_segments"])
    C = float(seg_p["C"])
    phi = float(seg_p["phi"])
    F = int(sw_out["frozen_length"])
    f = float(sw_p["frozen_fraction"])
    K = len(sw_in["steps"][0]["addresses"])
    kappa0 = int(seg_in["kappa"])
    n = int(seg_out["n_fresh"])
    assert N == int(sw_p["capacity"]) and n == N
    lengths = [int(x) for x in seg_out["lengths"]]
    lb = [float(x) for x in seg_out["lower_bounds"]]
    flat = [int(x) for x in seg_out["lists"]]
    segment_of = [int(x) for x in seg_out["segment_of"]]
    starts = [sum(lengths[:s]) for s in range(S)]
    lists = [flat[starts[s] : starts[s] + lengths[s]] for s in range(S)]
    # The swap case starts from exactly this segmentation.
    assert [int(x) for x in sw_in["lists"]] == flat
    assert [int(x) for x in sw_in["lengths"]] == lengths
    assert [float(x) for x in sw_in["lower_bounds"]] == lb
    contents0 = [int(x) for x in sw_in["contents"]]

    blocks: dict[str, str] = {}
    blocks["example-setup"] = "\n".join(
        _table(
            ["N", "S", "C", "φ", "K", "f", "F = ⌊N·f + 0.5⌋", "κ at segmentation"],
            [[N, S, _num(C), _num(phi), K, _num(f), F, kappa0]],
        )
    )

    # Segmentation: stable ascending sort of the oldest-first values (kappa0 = 0: address order).
    oldest_first = [(kappa0 + j) % N for j in range(N)]
    order = sorted(range(N), key=lambda j: td[oldest_first[j]])
    ranked = [oldest_first[j] for j in order]
    rows = []
    for i, a in enumerate(ranked):
        x = S * math.tanh(C * math.tan(0.5 * math.pi * i / n))
        s = min(S - 1, math.floor(x))
        assert s == segment_of[a], (
            f"Eq. (9) puts rank {i} in {s}, the golden case in {segment_of[a]}"
        )
        rows.append([i, f"e{contents0[a]}", a, _num(td[a]), f"{x:.3f}", s])
    blocks["example-ranks"] = "\n".join(
        _table(["rank i", "experience", "address", "\\|δ\\|", "S·F(i)", "segment s"], rows)
    )
    blocks["example-segments"] = "\n".join(
        _table(
            ["s", "L_s", "LB_s", "List_s (oldest first)", "S_Ptr_s"],
            [
                [s, lengths[s], _num(lb[s]), ", ".join(str(a) for a in lists[s]), 0]
                for s in range(S)
            ],
        )
    )

    # The three steps: the S_Ptr walk is rebuilt from the lists, the pointers and the skips.
    ptr = [int(x) for x in sw_in["s_ptr"]]
    contents = contents0
    for k, (step_in, step_out) in enumerate(zip(sw_in["steps"], sw_out["steps"], strict=True)):
        kappa = int(step_in["kappa"])
        frozen = {(kappa + j) % N for j in range(F)}
        before = [int(x) for x in step_out["contents_before"]]
        after = [int(x) for x in step_out["contents_after"]]
        writes = [[int(v) for v in w] for w in step_in["writes"]]
        frozen_text = ", ".join(str((kappa + j) % N) for j in range(F))
        expected_before = list(contents)
        for addr, label in writes:
            expected_before[addr] = label
        assert before == expected_before, f"step {k + 1}: contents before disagree with the writes"
        lines = []
        if writes:
            w = "; ".join(f"e{label} is written at address {addr}" for addr, label in writes)
            lines.append(f"Before this step {w}, so κ = {kappa}; frozen: {{{frozen_text}}}.")
        else:
            lines.append(f"κ = {kappa}; frozen: {{{frozen_text}}}.")
        lines.append("")
        rows = []
        swaps = iter([[int(v) for v in pair] for pair in step_out["swaps"]])
        for i, addr in enumerate(int(x) for x in step_in["addresses"]):
            s = int(step_out["classes"][i])
            at = int(step_out["acted_at"][i])
            skips = int(step_out["skips"][i])
            outcome = str(step_out["outcomes"][i])
            value = float(step_in["td_abs"][i])
            members = lists[s]
            p = ptr[s]
            walk = [f"{p}→{members[p]}" + (" (frozen)" if members[p] in frozen else "")]
            for _ in range(skips):
                p = (p + 1) % len(members)
                walk.append(f"{p}→{members[p]}" + (" (frozen)" if members[p] in frozen else ""))
            if outcome == "no_partner":
                walk[-1] = walk[-1].replace(" (frozen)", "") + " = addr_t: −1"
            p = (p + 1) % len(members)
            ptr[s] = p
            if value < lb[0]:
                cls = f"{s} (below LB_0)"
            else:
                cls = str(s)
            if outcome == "swapped":
                a, b = next(swaps)
                assert a == at
                result = f"swap D[{a}] ↔ D[{b}]"
            else:
                result = {
                    "self": "addr_cla = addr_i: no swap",
                    "no_partner": "no partner: no swap",
                    "sample_frozen": "sample frozen: no swap",
                }[outcome]
            moved = "" if at == addr else f" (moved to {at})"
            rows.append(
                [
                    i + 1,
                    f"{addr}{moved}",
                    f"e{before[addr]}",
                    _num(value),
                    cls,
                    ", ".join(str(x) for x in members),
                    " · ".join(walk) + f"; then {p}",
                    result,
                ]
            )
        assert next(swaps, None) is None
        assert ptr == [int(x) for x in step_out["s_ptr"]], f"step {k + 1}: S_Ptr disagrees"
        lines += _table(
            [
                "sample",
                "address",
                "experience",
                "new \\|δ\\|",
                "class s",
                "List_s",
                "S_Ptr_s: index→address",
                "outcome",
            ],
            rows,
        )
        lines += [
            "",
            "```text",
            "address " + "".join(f"{a:^6}" for a in range(N)).rstrip(),
            _buffer("before", before, frozen),
            _buffer("after", after, frozen),
            "```",
            "",
            f"S_Ptr after the step: ({', '.join(str(x) for x in ptr)}).",
        ]
        blocks[f"example-step-{k + 1}"] = "\n".join(lines)
        contents = after
        kappa_end = kappa

    # Where the swaps left the experiences they moved, against FIFO without swaps.
    home = {label: a for a, label in enumerate(contents0)}
    for step_in in sw_in["steps"]:
        for addr, label in step_in["writes"]:
            home[int(label)] = int(addr)
    rows = []
    for a, label in enumerate(contents):
        if home[label] != a:
            fifo = (home[label] - kappa_end) % N + 1
            now = (a - kappa_end) % N + 1
            rows.append([f"e{label}", home[label], a, fifo, now])
    rows.sort(key=lambda r: int(r[0][1:]))
    blocks["example-lifetimes"] = "\n".join(
        _table(
            [
                "experience",
                "address without swaps",
                "address now",
                "overwritten by write no. (FIFO)",
                "overwritten by write no. (now)",
            ],
            rows,
        )
    )
    return blocks


def render_eq10() -> dict[str, str]:
    """The Eq. (10) figures the spec quotes, from ``refcla.replay.memory``."""
    from refcla.replay import memory

    rows = []
    for task, scheme, capacity in (
        ("inverted_double_pendulum", "per+cla", 669),
        ("inverted_double_pendulum", "per", 10_000),
        ("inverted_pendulum", "per+cla", 1_000),
    ):
        r = memory.memory_report(task, scheme, capacity, n_segments=16)
        p = r["paper"]
        e = p["extra_words"]
        cla = scheme == "per+cla"
        m = p["per_equal_memory_capacity"] if cla else "—"
        extra = f"{e['pointers']:g} + {e['lists']:g} + {e['boundaries']:g} = {e['total']:g}"
        rows.append(
            [
                task,
                scheme,
                f"{capacity:,}",
                p["record_words"],
                f"{p['records_words']:,}",
                extra if cla else "—",
                f"{p['total_bytes']:,.0f}",
                f"{p['total_kb']:,.3f}",
                m,
            ]
        )
    header = [
        "task",
        "scheme",
        "N (M)",
        "W",
        "records, words",
        "N_Extra, words",
        "bytes",
        "KB",
        "PER M of equal memory",
    ]
    return {"eq10-figures": "\n".join(_table(header, rows))}


def render_all() -> dict[str, str]:
    return {**render_worked_example(), **render_eq10()}


_BLOCK = re.compile(
    r"<!-- generated:(?P<name>[\w-]+) -->\n(?P<body>.*?)\n?<!-- /generated:(?P=name) -->", re.S
)


def spec_blocks(text: str) -> dict[str, str]:
    return {m.group("name"): m.group("body").strip("\n") for m in _BLOCK.finditer(text)}


def write_blocks(text: str, blocks: dict[str, str]) -> str:
    def sub(m: re.Match) -> str:
        name = m.group("name")
        return f"<!-- generated:{name} -->\n{blocks[name]}\n<!-- /generated:{name} -->"

    return _BLOCK.sub(sub, text)


def test_generated_blocks_equal_the_golden_case_and_the_code():
    expected = render_all()
    found = spec_blocks(spec_text())
    assert set(found) == set(expected), (
        f"docs/spec.md blocks {sorted(found)} != expected {sorted(expected)}"
    )
    bad = []
    for name, body in expected.items():
        if found[name] != body:
            diff = difflib.unified_diff(
                found[name].splitlines(), body.splitlines(), "docs/spec.md", "golden", lineterm=""
            )
            bad.append(f"block {name!r}:\n" + "\n".join(diff))
    assert not bad, (
        "the worked example no longer matches refcla/golden/data/worked_example.json "
        "(or Eq. (10) refcla.replay.memory); run `python tests/test_spec.py --write`:\n"
        + "\n\n".join(bad)
    )


# --------------------------------------------------------------------------- rendered docs


def _hook():
    spec = importlib.util.spec_from_file_location("_mathml_hook", DOCS / "hooks" / "mathml.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_formula_of_the_docs_converts_to_mathml():
    pytest.importorskip("latex2mathml")
    hook = _hook()
    bad = []
    for page in sorted(DOCS.glob("*.md")):
        for tex, display in hook.formulas(page.read_text(encoding="utf-8")):
            try:
                hook.to_mathml(tex, display)
            except ValueError as exc:
                bad.append(f"{page.name}: {exc}")
    assert not bad, "\n".join(bad)


def test_the_hook_replaces_arithmatex_output_and_rejects_unknown_commands():
    pytest.importorskip("latex2mathml")
    hook = _hook()
    html = (
        '<p>a <span class="arithmatex">\\(x &lt; \\lvert\\delta\\rvert\\)</span> b</p>'
        '<div class="arithmatex">\\[\\frac{1}{K}\\]</div>'
    )
    out = hook.on_page_content(html, page=None, config=None, files=None)
    assert "arithmatex" not in out and out.count("<math") == 2
    assert 'display="block"' in out and "<mo>&#x0003C;</mo>" in out
    with pytest.raises(ValueError, match="unknown"):
        hook.to_mathml("\\notacommand x", False)


def test_the_site_builds_with_no_warning(tmp_path):
    """``mkdocs build --strict`` (only where the ``[docs]`` extra is installed)."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    pytest.importorskip("pymdownx")
    pytest.importorskip("latex2mathml")
    missing = [p for p in ("decisions.md", "performance.md") if not (DOCS / p).is_file()]
    if missing:
        pytest.skip(f"docs/{' and docs/'.join(missing)} not written yet (merged from fragments)")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stdout}\n{done.stderr}"
    assert "<math" in (tmp_path / "site" / "spec" / "index.html").read_text(encoding="utf-8")


def _main(argv: list[str]) -> int:
    if argv != ["--write"]:
        print(__doc__)
        return 2
    text = spec_text()
    new = write_blocks(text, render_all())
    if new != text:
        SPEC.write_text(new, encoding="utf-8")
        print("docs/spec.md: generated blocks rewritten")
    else:
        print("docs/spec.md: generated blocks already up to date")
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
