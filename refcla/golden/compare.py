"""Compare a port's outputs with a golden case's expectations, value by value.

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
:func:`compare_outputs` gives each output of a case its own verdict (decision X1); a
precision profile (:mod:`refcla.golden.precision`) may give an output its own tolerance
or leave some of its elements out (decisions PS1-PS4), and a flag may add a hint to a
failing output (:data:`FLAG_HINTS`, decision PS9).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Mismatch",
    "OutputVerdict",
    "OUTPUT_STATUSES",
    "MASS_ALIASES",
    "MASS_RTOL",
    "FLAG_HINTS",
    "compare",
    "compare_outputs",
    "causal_rank",
    "stream_rank",
    "output_rank",
    "CATEGORIES",
    "support_problem",
    "narrow_float",
]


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


#: What explains a difference from refcla's contract (decision PK1): ``design
#: difference`` (a declared capability: the output is n/a with the reason),
#: ``convention`` (it passes under another value of a named convention) or
#: ``unexplained`` (a FAIL nothing declared explains: a bug candidate).
CATEGORIES = ("design difference", "convention", "unexplained")


@dataclass
class OutputVerdict:
    """One output of one case: ``pass``, ``fail`` (with its first difference) or ``n/a``.

    ``category`` is one of :data:`CATEGORIES` for every verdict that is not a plain
    pass (a pass under a declared alternative is ``n/a`` with ``design difference``).
    """

    status: str
    detail: str = ""
    mismatch: Mismatch | None = None
    category: str = ""

    def __post_init__(self) -> None:
        if not self.category:
            self.category = {"fail": "unexplained", "n/a": "design difference"}.get(self.status, "")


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
        return _compare_object(expected, actual, atol, rtol, path)
    if isinstance(expected, list):
        return _compare_list(expected, actual, atol, rtol, here)
    if isinstance(expected, np.ndarray):
        return _compare_array(expected, actual, atol, rtol, here)
    return _compare_scalar(expected, actual, atol, rtol, here)


def _compare_object(
    expected: dict, actual: Any, atol: float, rtol: float, path: str
) -> Mismatch | None:
    if not isinstance(actual, dict):
        return Mismatch(
            path or "$", "an object", type(actual).__name__, atol, rtol, "not an object"
        )
    for key in sorted(expected, key=_key_rank):
        sub = f"{path}.{key}" if path else key
        if key not in actual:
            return Mismatch(sub, _summary(expected[key]), "<missing>", atol, rtol, "missing output")
        m = compare(expected[key], actual[key], atol, rtol, sub)
        if m is not None:
            return m
    return None


def _compare_list(
    expected: list, actual: Any, atol: float, rtol: float, here: str
) -> Mismatch | None:
    if isinstance(actual, np.ndarray):
        actual = actual.tolist()
    if not isinstance(actual, list | tuple):
        return Mismatch(here, f"a list of {len(expected)}", _show(actual), atol, rtol, "not a list")
    if len(actual) != len(expected):
        return Mismatch(here, f"length {len(expected)}", f"length {len(actual)}", atol, rtol)
    for n, (e, a) in enumerate(zip(expected, actual, strict=True)):
        m = compare(e, a, atol, rtol, f"{here}[{n}]")
        if m is not None:
            return m
    return None


def _compare_array(
    expected: np.ndarray, actual: Any, atol: float, rtol: float, here: str
) -> Mismatch | None:
    try:
        arr = np.asarray(actual)
    except Exception as exc:  # noqa: BLE001 - report whatever the adapter sent
        return Mismatch(here, "an array", type(actual).__name__, atol, rtol, str(exc))
    if arr.shape != expected.shape:
        if arr.size == 0 and expected.size == 0:
            return None
        shapes = f"shape {list(expected.shape)}", f"shape {list(arr.shape)}"
        return Mismatch(here, *shapes, atol, rtol, "shape differs")
    if expected.size == 0:
        return None  # an empty list decodes as float64; nothing to compare
    if expected.dtype.kind in "iub":
        return _compare_exact_array(expected, arr, here)
    try:
        a_flat = arr.astype(np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        return Mismatch(here, "float64 values", str(arr.dtype), atol, rtol, str(exc))
    e_flat = expected.reshape(-1)
    ok = np.array(
        [_float_close(float(e), float(a), atol, rtol) for e, a in zip(e_flat, a_flat, strict=True)],
        dtype=bool,
    )
    if ok.all():
        return None
    bad = np.nonzero(~ok)[0]
    k = int(bad[0])
    where = here + _index_path(expected.shape, k)
    reason = f"{bad.size} of {e_flat.size} differ"
    return Mismatch(where, float(e_flat[k]), float(a_flat[k]), atol, rtol, reason)


def _compare_exact_array(expected: np.ndarray, arr: np.ndarray, here: str) -> Mismatch | None:
    """Integer and boolean arrays: the same kind, then every element exactly."""
    if expected.dtype.kind == "b" and arr.dtype.kind != "b":
        return Mismatch(here, "bool values", f"{arr.dtype} values", 0.0, 0.0, "not booleans")
    if expected.dtype.kind in "iu" and arr.dtype.kind not in "iu":
        reason = _NOT_INTEGER if arr.dtype.kind == "f" else "not integers"
        return Mismatch(here, f"{expected.dtype} values", f"{arr.dtype} values", 0.0, 0.0, reason)
    e_flat = expected.reshape(-1)
    a_flat = arr.reshape(-1)
    bad = np.nonzero(e_flat != a_flat)[0]
    if not bad.size:
        return None
    k = int(bad[0])
    where = here + _index_path(expected.shape, k)
    reason = f"{bad.size} of {e_flat.size} differ"
    return Mismatch(where, _scalar(e_flat[k]), _scalar(a_flat[k]), 0.0, 0.0, reason)


def _compare_scalar(
    expected: Any, actual: Any, atol: float, rtol: float, here: str
) -> Mismatch | None:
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
    tolerances: Mapping[str, tuple[float, float]] | None = None,
    masks: Mapping[str, tuple[np.ndarray, str]] | None = None,
    flags: Sequence[str] = (),
    support: Mapping[str, np.ndarray] | None = None,
    float64_only: bool = False,
) -> dict[str, OutputVerdict]:
    """Compare every output on its own: ``{name: OutputVerdict}`` in causal order.

    ``absent`` maps outputs that do not apply to the reason (declared absent or implied
    by a capability); they are ``n/a``. An output that is a list of step objects is
    split into one output per key (``steps.swaps``: that key in every step; ``steps``
    in ``absent`` covers them all). Where ``priorities`` or ``max_priority`` is missing
    but ``leaf_masses`` or ``max_leaf_mass`` is given and the case has ``alpha``, the
    masses are compared with ``p ** alpha`` of the expected values, with rtol at least
    :data:`MASS_RTOL`.

    ``tolerances`` maps an output (or a mass alias, ``leaf_masses``) to its own
    ``(atol, rtol)`` in place of the case's. ``masks`` maps an array output to
    ``(mask, why)``: only the elements where ``mask`` is true are compared (the others
    take the expected value, so paths keep their indices), the verdict's detail says how
    many were left out and why, and an output with no element left is ``n/a``. A failing
    output of a case with one of ``flags`` in :data:`FLAG_HINTS` gets that hint.

    ``support`` maps an index output to the masses of the slots it may name (slot ``i``
    has mass ``support[key][i]``): an index outside them or of a slot of zero mass fails
    with its own detail (:func:`support_problem`), ahead of any flag hint and of the
    element masks (decision PK4). With ``float64_only`` (the float64 profile), a float
    output returned with a narrower dtype fails and says so (decision PK5).
    """
    absent = absent or {}
    tolerances = tolerances or {}
    masks = masks or {}
    support = support or {}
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
        given = key if key in actual else (alias if alias in actual else None)
        if key in support and key in actual:
            problem = support_problem(actual[key], support[key])
            if problem is not None:
                path, text = problem
                m = Mismatch(path, "a filled slot of positive mass", "", 0.0, 0.0, text)
                verdicts[key] = OutputVerdict("fail", f"{path}: {text}", m)
                continue
        narrow = narrow_float(actual[given]) if float64_only and given is not None else None
        if narrow is not None and _has_float(value):
            text = (
                f"{given}: returned as {narrow}, but the float64 profile compares float64 "
                "outputs (a value rounded to float32 is not the float64 result; return "
                "float64, or declare precision float32)"
            )
            m = Mismatch(given, "float64 values", f"{narrow} values", atol, rtol, "narrow float")
            verdicts[key] = OutputVerdict("fail", text, m)
            continue
        k_atol, k_rtol = tolerances.get(key, (atol, rtol))
        mask, why = masks.get(key, (None, ""))
        if mask is not None and not np.any(mask):
            verdicts[key] = OutputVerdict("n/a", why)
            continue
        if key not in actual and alias in actual and alpha is not None:
            masses = _masses(value, alpha)
            m_atol, m_rtol = tolerances.get(alias, (k_atol, k_rtol))
            got = _masked(masses, actual[alias], mask)
            m = compare(masses, got, m_atol, max(m_rtol, MASS_RTOL), alias)
            if m is not None:
                m = Mismatch(
                    m.path,
                    m.expected,
                    m.actual,
                    m.atol,
                    m.rtol,
                    (m.reason + "; " if m.reason else "") + f"p^alpha, alpha={alpha!r}",
                )
            verdicts[key] = _hinted(_verdict(m, f"as {alias} = p^alpha"), key, flags, mask, why)
            continue
        sub_actual = {key: _masked(value, actual[key], mask)} if key in actual else {}
        m = compare({key: value}, sub_actual, k_atol, k_rtol)
        verdicts[key] = _hinted(_verdict(m), key, flags, mask, why)
    return verdicts


def support_problem(indices: Any, masses: np.ndarray) -> tuple[str, str] | None:
    """``(path, text)`` for the first index that names no filled slot of positive mass.

    ``masses[i]`` is the mass of slot ``i``; the filled slots are ``0..len(masses)-1``.
    ``None`` when every index names a slot of positive mass (or the indices are not
    integers, which the comparison itself reports).
    """
    try:
        arr = np.asarray(indices)
    except Exception:  # noqa: BLE001 - the comparison reports what the adapter sent
        return None
    if arr.dtype.kind not in "iu" or arr.size == 0:
        return None
    flat = arr.reshape(-1).astype(np.int64)
    n = int(np.asarray(masses).size)
    outside = (flat < 0) | (flat >= n)
    if outside.any():
        k = int(np.nonzero(outside)[0][0])
        slots = f"the filled slots 0..{n - 1}" if n else "no filled slot"
        text = f"index {int(flat[k])} is outside {slots}"
        return _index_at(arr, k), f"{text} ({int(outside.sum())} of {flat.size} indices)"
    mass = np.asarray(masses, dtype=np.float64)
    zero = mass[flat] == 0
    if zero.any() and np.any(mass > 0):  # with no positive slot, no index is right
        k = int(np.nonzero(zero)[0][0])
        text = f"zero-mass leaf drawn: index {int(flat[k])} has mass 0"
        return _index_at(arr, k), f"{text} ({int(zero.sum())} of {flat.size} indices)"
    return None


def _index_at(arr: np.ndarray, flat: int) -> str:
    return "indices" + _index_path(arr.shape, flat)


def narrow_float(value: Any) -> str | None:
    """The dtype name of the first NumPy float narrower than float64 in ``value``
    (arrays, NumPy scalars, lists and dicts of them), or ``None``."""
    if isinstance(value, np.ndarray | np.floating):
        dt = value.dtype
        return str(dt) if dt.kind == "f" and dt.itemsize < 8 else None
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list | tuple):
        for v in value:
            found = narrow_float(v)
            if found:
                return found
    return None


def _has_float(expected: Any) -> bool:
    if isinstance(expected, float):
        return True
    if isinstance(expected, np.ndarray):
        return expected.dtype.kind == "f" and expected.size > 0
    if isinstance(expected, dict):
        return any(_has_float(v) for v in expected.values())
    if isinstance(expected, list):
        return any(_has_float(v) for v in expected)
    return False


#: Hints for a failing output of a case with this flag, where the flag's note alone
#: would call a defensible convention a bug (decision PS9): flag -> (outputs, hint).
FLAG_HINTS: dict[str, tuple[tuple[str, ...], str]] = {
    "Boundary": (
        ("indices",),
        "Boundary: these queries are given exactly and sit on prefix sums, so the interval "
        "convention is part of the contract here: refcla's intervals are [lo, hi). A "
        "(lo, hi] search is a convention rather than a sampling bug: for i.i.d. "
        "continuous draws it differs only on a set of measure zero (the statistical mode "
        "neither can nor does flag it), but stratified queries from given uniforms do "
        "land on boundaries, so it is a hard failure wherever the draws are exact",
    ),
}


def _masked(expected: Any, actual: Any, mask: np.ndarray | None) -> Any:
    """``actual`` with the elements outside ``mask`` replaced by the expected ones."""
    if mask is None or not isinstance(expected, np.ndarray):
        return actual
    try:
        arr = np.array(actual)
    except Exception:  # noqa: BLE001 - let compare() report what the adapter sent
        return actual
    if arr.shape != expected.shape or mask.shape != expected.shape:
        return actual
    if arr.dtype.kind != expected.dtype.kind and not (
        arr.dtype.kind in "iu" and expected.dtype.kind in "iu"
    ):
        if expected.dtype.kind in "iub" or arr.dtype.kind not in "iuf":
            return actual  # the wrong kind is reported as such, not patched over
        arr = arr.astype(np.float64)
    arr[~mask] = expected[~mask]
    return arr


def _hinted(
    v: OutputVerdict, key: str, flags: Sequence[str], mask: np.ndarray | None, why: str
) -> OutputVerdict:
    """Add the masked-element count and any flag hint to a verdict."""
    notes = []
    if mask is not None and not np.all(mask):
        left = int(mask.size - np.count_nonzero(mask))
        notes.append(f"{left} of {mask.size} elements not compared: {why}")
    if v.status == "fail":
        notes.extend(
            hint for f in flags for outs, hint in [FLAG_HINTS.get(f, ((), ""))] if key in outs
        )
    if not notes:
        return v
    detail = "; ".join([v.detail, *notes] if v.detail else notes)
    return OutputVerdict(v.status, detail, v.mismatch)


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


#: Causal order of the outputs of the stream unit (``replay_stream``) within one step:
#: the write, then the segmentation Alg. 2 built, then what the mini-batch drew, then
#: the swaps and pointers, then the priorities and contents they moved.
_STREAM_ORDER = (
    "write_addresses",
    "segmented_at",
    "lower_bounds",
    "lengths",
    "lists",
    "beta",
    "indices",
    "weights",
    "swaps",
    "s_ptr",
    "priorities",
    "contents",
)
#: Stream outputs indexed by mini-batch b (step ``learn_start + b``).
_PER_BATCH = ("beta", "indices", "weights", "priorities", "s_ptr", "contents")
#: Stream outputs indexed by segmentation e (step ``segmented_at[e]``).
_PER_SEGMENTATION = ("segmented_at", "lower_bounds", "lengths", "lists")


def causal_rank(v: OutputVerdict) -> tuple[int, int]:
    """Earliest step first, then the output order: the case's first difference."""
    path = v.mismatch.path if v.mismatch else ""
    step = 0
    if "[" in path and path.split("[", 1)[0].isidentifier() and "]." in path:
        head = path.split("[", 1)[1].split("]", 1)[0]
        step = int(head) if head.isdigit() else 0
    return (step, 0)


def stream_rank(v: OutputVerdict, expected: dict, learn_start: int) -> tuple[int, int]:
    """The step of a stream case's difference, then :data:`_STREAM_ORDER` within it.

    Each output's first index is mapped to the step it belongs to: write t is step t,
    mini-batch b is step ``learn_start + b``, segmentation e is step
    ``expected["segmented_at"][e]`` and swap row r is the step of its mini-batch
    (``expected["swaps"][r][0]``). A difference without an index (a shape) comes last.
    """
    path = v.mismatch.path if v.mismatch else ""
    name, _, rest = path.partition("[")
    order = _STREAM_ORDER.index(name) if name in _STREAM_ORDER else len(_STREAM_ORDER)
    head = rest.split("]", 1)[0].split(",", 1)[0].strip()
    if not head.isdigit():
        return (2**62, order)
    i = int(head)
    step = i
    try:
        if name in _PER_BATCH:
            step = learn_start + i
        elif name in _PER_SEGMENTATION:
            step = int(np.asarray(expected["segmented_at"]).reshape(-1)[i])
        elif name == "swaps":
            step = learn_start + int(np.asarray(expected["swaps"])[i, 0])
    except (KeyError, IndexError, TypeError, ValueError):
        step = 2**62
    return (step, order)


def output_rank(name: str) -> tuple[tuple[int, str], tuple[int, str]]:
    """Causal order of output names, ``steps.swaps`` by its key within a step."""
    top, _, sub = name.partition(".")
    return (_key_rank(top), _key_rank(sub) if sub else (-1, ""))


def _verdict(m: Mismatch | None, note: str = "") -> OutputVerdict:
    if m is None:
        return OutputVerdict("pass", note)
    return OutputVerdict("fail", m.describe(), m)
