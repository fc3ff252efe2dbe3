"""What an adapter can do, and which cases and outputs therefore apply to it.

A port rarely implements refcla's whole contract: a peer library may store only the
leaf masses p^α, have no min tree, sample i.i.d. from its own generator, or support only
FIFO replacement. It says so once, in a small declarative structure, and the kit then
reports each case and each output as *pass*, *fail* or *n/a* instead of failing
everything a missing feature touches (``docs/cross-check.md``, "Capabilities").

A Python adapter declares it as a ``capabilities`` attribute (or a method returning the
dict); an ``--exec`` driver answers a ``{"method": "capabilities"}`` request sent once,
before the first case. Every key is optional; leaving one out means "as refcla"::

    capabilities = {
        "min_tree": False,              # no min tree: sumtree min/argmin and
                                        # replacement="smallest" are n/a
        "injectable_randomness": True,  # False: outputs that depend on given draws are n/a
        "sampler": "stratified",        # or "iid": the sampler does not stratify
        "interval": "(lo, hi]",         # a query on a prefix sum goes to the lower leaf
        "min_of": "positive leaves",    # the min tree skips leaves of zero mass
        "precision": "float32",         # compare with the float32 profile by default
        "methods": {
            "stratified_sample": {
                "inputs": {"weight_norm": ["global"],          # allowed values
                           "alpha": {"gt": 0.0, "max": 1.0}},  # or a numeric range
                "absent": ["weights"],                         # outputs not produced
            },
            "replay_writes": {"inputs": {"replacement": ["fifo"]}},
        },
    }

A case whose inputs fall outside a declared input constraint is n/a as a whole; an
output declared absent (or implied absent by a feature) is n/a in every case. The
report and the exit code count only what applies. ``interval`` and ``min_of`` declare a
design difference whose expected outputs the kit derives itself
(:mod:`refcla.golden.declared`); ``precision`` picks the comparison profile
(:mod:`refcla.golden.precision`) when ``--precision`` is not given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from refcla.golden.adapter import METHODS, NESTED_OUTPUTS, AdapterError

__all__ = [
    "FEATURES",
    "DRAW_OUTPUTS",
    "RANGE_KEYS",
    "Capabilities",
    "MethodCapabilities",
    "parse_capabilities",
    "FULL",
]

#: Top-level feature -> (allowed values, refcla's value). Extend here for new features.
FEATURES: dict[str, tuple[tuple[Any, ...], Any]] = {
    "min_tree": ((True, False), True),
    "injectable_randomness": ((True, False), True),
    "sampler": (("stratified", "iid"), "stratified"),
    # decisions PK2, PK3: the search interval, the min tree's range, the precision
    "interval": (("[lo, hi)", "(lo, hi]"), "[lo, hi)"),
    "min_of": (("all leaves", "positive leaves"), "all leaves"),
    "precision": (("float64", "float32"), "float64"),
}

#: Per method, the outputs that are a function of the random draws the case feeds in
#: (``None``: every output). They are n/a without injectable randomness, and the
#: sampling ones also for an i.i.d. sampler.
DRAW_OUTPUTS: dict[str, tuple[str, ...] | None] = {
    "stratified_sample": ("indices", "probabilities", "weights"),
    "ou_noise": None,
    "env_rollout": None,
}

#: Keys of a numeric range constraint: ``min``/``max`` inclusive, ``gt``/``lt`` strict.
RANGE_KEYS = ("min", "max", "gt", "lt")


def _method_outputs(method: str) -> set[str]:
    outs = set(METHODS[method][2])
    for key, subs in NESTED_OUTPUTS.get(method, {}).items():
        outs.update(f"{key}.{s}" for s in subs)
    return outs


@dataclass(frozen=True)
class MethodCapabilities:
    """One method's declared input constraints and absent outputs."""

    inputs: Mapping[str, Any] = field(default_factory=dict)
    absent: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Capabilities:
    """An adapter's capabilities, validated; :data:`FULL` is refcla's own.

    Use :meth:`case_reason` (is a case n/a as a whole?), :meth:`absent_outputs` (which
    outputs are n/a, with the reason) and :meth:`allowed` (narrow a list of candidate
    input values, as the conformance suite does).
    """

    features: Mapping[str, Any] = field(default_factory=dict)
    methods: Mapping[str, MethodCapabilities] = field(default_factory=dict)

    def feature(self, name: str) -> Any:
        """The declared value of a top-level feature, or refcla's."""
        return self.features.get(name, FEATURES[name][1])

    def _constraints(self, method: str) -> dict[str, tuple[Any, str]]:
        """input -> (constraint, why): declared ones and those implied by features."""
        out: dict[str, tuple[Any, str]] = {}
        mc = self.methods.get(method)
        if mc is not None:
            for name, rule in mc.inputs.items():
                out[name] = (rule, "the adapter declares")
        if method == "replay_writes" and not self.feature("min_tree"):
            declared = out.get("replacement")
            modes = list(declared[0]) if declared else ["fifo", "smallest"]
            out["replacement"] = (
                tuple(m for m in modes if m != "smallest") or ("fifo",),
                "without a min tree the adapter supports",
            )
        return out

    def allowed(self, method: str, name: str, candidates: list[Any]) -> list[Any]:
        """The candidates that the adapter accepts as input ``name`` of ``method``."""
        rule = self._constraints(method).get(name)
        if rule is None:
            return list(candidates)
        return [c for c in candidates if _satisfies(c, rule[0])]

    def pick(self, method: str, name: str, preferred: float) -> float:
        """``preferred`` if the adapter accepts it as numeric input ``name`` of
        ``method``, else a value it declares: the first of a list, or ``preferred``
        moved into a declared range (to the nearest bound, one ulp inside a strict one).
        The conformance suite and the statistical mode draw ε this way (decision PK7)."""
        rule = self._constraints(method).get(name)
        if rule is None or _satisfies(preferred, rule[0]):
            return preferred
        if not isinstance(rule[0], Mapping):
            return float(next(v for v in rule[0] if isinstance(v, int | float)))
        r = rule[0]
        v = float(preferred)
        if "min" in r:
            v = max(v, r["min"])
        if "gt" in r and v <= r["gt"]:
            v = math.nextafter(r["gt"], math.inf)
        if "max" in r:
            v = min(v, r["max"])
        if "lt" in r and v >= r["lt"]:
            v = math.nextafter(r["lt"], -math.inf)
        return v

    def bounds(self, method: str, name: str) -> dict[str, float]:
        """The numeric range declared for input ``name`` (empty if none)."""
        rule = self._constraints(method).get(name)
        if rule is None or not isinstance(rule[0], Mapping):
            return {}
        return {k: float(v) for k, v in rule[0].items()}

    def case_reason(self, method: str, inputs: Mapping[str, Any]) -> str | None:
        """Why a case with these inputs is n/a for the adapter, or ``None`` if it applies."""
        if DRAW_OUTPUTS.get(method, ()) is None and not self.feature("injectable_randomness"):
            return "the case feeds its random draws; the adapter has no injectable randomness"
        for name, (rule, why) in self._constraints(method).items():
            if name in inputs and not _satisfies(inputs[name], rule):
                return f"needs {name}={_show(inputs[name])}; {why} {_rule_text(rule)}"
        return None

    def absent_outputs(self, method: str) -> dict[str, str]:
        """output -> why it is n/a (declared absent, or implied by a feature)."""
        out: dict[str, str] = {}
        mc = self.methods.get(method)
        if mc is not None:
            out.update(dict.fromkeys(sorted(mc.absent), "declared absent"))
        if method == "sumtree" and not self.feature("min_tree"):
            for name in ("min", "argmin"):
                out.setdefault(name, "no min tree")
        draws = DRAW_OUTPUTS.get(method, ())
        if draws:
            if not self.feature("injectable_randomness"):
                for name in draws:
                    out.setdefault(name, "depends on the given draws (no injectable randomness)")
            if method == "stratified_sample" and self.feature("sampler") == "iid":
                for name in draws:
                    out.setdefault(name, "stratified queries (the adapter samples i.i.d.)")
        return out

    def to_json(self) -> dict:
        """The declaration in its JSON form (features and methods; defaults left out)."""
        doc: dict[str, Any] = dict(self.features)
        if self.methods:
            doc["methods"] = {
                m: {
                    **({"inputs": dict(mc.inputs)} if mc.inputs else {}),
                    **({"absent": sorted(mc.absent)} if mc.absent else {}),
                }
                for m, mc in sorted(self.methods.items())
            }
        return doc


#: Everything refcla does (the default when an adapter declares nothing).
FULL = Capabilities()


def _satisfies(value: Any, rule: Any) -> bool:
    """Whether an input value (scalar or array: every element) meets a constraint."""
    if isinstance(rule, Mapping):
        try:
            arr = np.asarray(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            return False
        ok = np.ones(arr.shape, dtype=bool)
        if "min" in rule:
            ok &= arr >= rule["min"]
        if "max" in rule:
            ok &= arr <= rule["max"]
        if "gt" in rule:
            ok &= arr > rule["gt"]
        if "lt" in rule:
            ok &= arr < rule["lt"]
        return bool(ok.all())
    if isinstance(value, np.ndarray):
        return all(_satisfies(v, rule) for v in value.reshape(-1).tolist())
    if isinstance(value, np.generic):
        value = value.item()
    return any(_same(value, r) for r in rule)


def _same(a: Any, b: Any) -> bool:
    """Equality that keeps ``True`` apart from ``1`` and ``"1"`` apart from ``1``."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    return (
        type(a) is type(b)
        and a == b
        or (isinstance(a, int | float) and isinstance(b, int | float) and a == b)
    )


def _rule_text(rule: Any) -> str:
    if isinstance(rule, Mapping):
        sym = {"min": ">=", "max": "<=", "gt": ">", "lt": "<"}
        return "the range " + " and ".join(f"{sym[k]} {rule[k]:g}" for k in RANGE_KEYS if k in rule)
    return "only " + ", ".join(_show(v) for v in rule)


def _show(x: Any) -> str:
    if isinstance(x, str):
        return repr(x)
    if isinstance(x, np.ndarray):
        return f"array {list(x.shape)}"
    return str(x)


def parse_capabilities(doc: Any, where: str = "capabilities") -> Capabilities:
    """Validate a declaration (see the module docstring) and return :class:`Capabilities`.

    Raises :class:`~refcla.golden.adapter.AdapterError` naming the first bad key: an
    unknown feature, method, input or output, a value outside a feature's choices, or a
    constraint that is neither a list of values nor a range with keys ``min``, ``max``,
    ``gt``, ``lt``. ``None`` or ``{}`` declares nothing (refcla's full contract).
    """
    if doc is None:
        return FULL
    if not isinstance(doc, Mapping):
        raise AdapterError(f"{where}: must be an object, got {type(doc).__name__}")
    features: dict[str, Any] = {}
    methods: dict[str, MethodCapabilities] = {}
    for key, value in doc.items():
        if key == "methods":
            if not isinstance(value, Mapping):
                raise AdapterError(f"{where}.methods: must be an object")
            for method, spec in value.items():
                methods[method] = _parse_method(method, spec, f"{where}.methods.{method}")
        elif key in FEATURES:
            choices = FEATURES[key][0]
            if not any(_same(value, c) for c in choices):
                raise AdapterError(
                    f"{where}.{key}: {value!r} is not one of {', '.join(map(repr, choices))}"
                )
            features[key] = value
        else:
            known = ", ".join([*FEATURES, "methods"])
            raise AdapterError(f"{where}: unknown key {key!r} (known: {known})")
    return Capabilities(features=features, methods=methods)


def _parse_method(method: str, spec: Any, where: str) -> MethodCapabilities:
    if method not in METHODS:
        raise AdapterError(f"{where}: unknown method {method!r}")
    if not isinstance(spec, Mapping):
        raise AdapterError(f"{where}: must be an object")
    _unit, input_names, _outputs = METHODS[method]
    inputs: dict[str, Any] = {}
    absent: set[str] = set()
    for key, value in spec.items():
        if key == "inputs":
            if not isinstance(value, Mapping):
                raise AdapterError(f"{where}.inputs: must be an object")
            for name, rule in value.items():
                if name not in input_names:
                    raise AdapterError(f"{where}.inputs: {method} has no input {name!r}")
                inputs[name] = _parse_rule(rule, f"{where}.inputs.{name}")
        elif key == "absent":
            if isinstance(value, str) or not isinstance(value, list | tuple):
                raise AdapterError(f"{where}.absent: must be a list of output names")
            known = _method_outputs(method)
            for name in value:
                if name not in known:
                    raise AdapterError(
                        f"{where}.absent: {method} has no output {name!r} "
                        f"(outputs: {', '.join(sorted(known))})"
                    )
                absent.add(name)
        else:
            raise AdapterError(f"{where}: unknown key {key!r} (known: inputs, absent)")
    return MethodCapabilities(inputs=inputs, absent=frozenset(absent))


def _parse_rule(rule: Any, where: str) -> Any:
    if isinstance(rule, Mapping):
        if not rule or set(rule) - set(RANGE_KEYS):
            raise AdapterError(f"{where}: a range takes the keys {', '.join(RANGE_KEYS)}")
        for k, v in rule.items():
            if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                raise AdapterError(f"{where}.{k}: must be a number, got {v!r}")
        return {k: float(v) for k, v in rule.items()}
    if isinstance(rule, list | tuple) and not isinstance(rule, str):
        if not rule:
            raise AdapterError(f"{where}: an empty list allows nothing; leave the method out")
        return tuple(rule)
    raise AdapterError(f"{where}: a list of allowed values or a range object, got {rule!r}")
