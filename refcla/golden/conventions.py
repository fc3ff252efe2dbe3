"""The paper's open conventions, named: what each one is, its alternatives, refcla's choice.

A careful port can read the paper differently from refcla where the paper leaves a
point open, and still be right. Each such point is a :class:`Convention` with a name,
the values a port may follow (refcla's first), the decision that chose refcla's and
the methods whose outputs depend on it. A golden case lists the conventions its
expected outputs depend on (``conventions``, format ``golden-v2.json``; the generator
finds them by recomputing the case under every alternative, :func:`case_conventions`).

``refcla golden check --convention NAME=VALUE`` checks a port against the cases as
refcla computes them under that alternative, on the fly (:func:`expected_under`,
decision CV2); a port whose only differences are conventions is reported as such,
with the setting under which it passes (decision CV3), not as a failure.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Convention",
    "CONVENTIONS",
    "defaults",
    "parse_conventions",
    "check_conventions",
    "describe",
    "restrict",
    "expected_under",
    "case_conventions",
    "alternative_settings",
]


@dataclass(frozen=True)
class Convention:
    """One open convention: ``values`` maps each value to its meaning, refcla's first."""

    name: str
    decision: str
    values: dict[str, str]
    methods: tuple[str, ...]
    question: str

    @property
    def default(self) -> str:
        """refcla's value."""
        return next(iter(self.values))


#: Every named convention, by name (docs/cross-check.md, "Conventions").
CONVENTIONS: dict[str, Convention] = {
    c.name: c
    for c in (
        Convention(
            "max_priority",
            "R4",
            {
                "historical": "a new transition gets the largest priority ever assigned "
                "(Alg. 1 l. 11 read as max over past values; never decreases)",
                "current": "a new transition gets the largest priority stored now, over "
                "the filled slots before the write (p_1 in an empty buffer)",
            },
            ("replay_writes", "replay_stream"),
            "the priority of a new transition",
        ),
        Convention(
            "p1",
            "R4",
            {
                "1": "the first transition's priority (and the running maximum's start) is 1 "
                "(Alg. 1 l. 3)",
                "1+eps": "it is 1 + epsilon (cpprb, TorchRL)",
            },
            ("replay_writes", "replay_stream"),
            "the priority of the first transition",
        ),
        Convention(
            "frozen_rounding",
            "C2",
            {
                "half_up": "the frozen length is F = floor(N f + 0.5) (134 at N = 669, f = 0.2)",
                "floor": "F = floor(N f), integer division (133 at N = 669)",
            },
            ("classification_swap", "replay_stream"),
            "how N/5 becomes the frozen length when N f is not an integer",
        ),
        Convention(
            "eq10",
            "C16",
            {
                "with_boundaries": "N_Extra = S ceil(log2 N)/64 + N + S (133,948 B for IDP, "
                "N = 669)",
                "without_boundaries": "N_Extra = S ceil(log2 N)/64 + N, without the S lower "
                "boundaries (133,820 B, also about 134 KB)",
            },
            ("memory",),
            "which terms the garbled Eq. (10) adds",
        ),
        Convention(
            "adamax_eps",
            "D10",
            {
                "denominator": "theta -= lr_t m / (u + eps), u = max(b2 u, |g|) (TensorFlow/Keras)",
                "inside_max": "u = max(b2 u, |g| + eps), theta -= lr_t m / u (PyTorch)",
                "none": "u = max(b2 u, |g|), theta -= lr_t m / u, no step where u = 0 "
                "(Kingma & Ba, Alg. 2, which has no eps)",
            },
            ("optimizer_step", "ddpg_update"),
            "where Adamax puts its epsilon",
        ),
        Convention(
            "terminal_reward",
            "E2",
            {
                "1": "the terminating step pays the alive bonus, +1 on Inverted Pendulum "
                "(10 on the double pendulum; Gym v2-v4)",
                "0": "it pays no alive bonus, 0 on Inverted Pendulum (the paper, Gymnasium v5)",
            },
            ("env_rollout",),
            "the reward of the step that ends an episode",
        ),
    )
}


def defaults() -> dict[str, str]:
    """refcla's value of every convention."""
    return {name: c.default for name, c in CONVENTIONS.items()}


def check_conventions(settings: Mapping[str, Any] | None) -> dict[str, str]:
    """Every convention's value: ``settings`` over refcla's defaults, checked.

    An unknown name or value is a ``ValueError`` naming it and listing what is known.
    """
    out = defaults()
    for name, value in (settings or {}).items():
        if name not in CONVENTIONS:
            raise ValueError(f"unknown convention {name!r}; known: {', '.join(CONVENTIONS)}")
        values = CONVENTIONS[name].values
        if value not in values:
            raise ValueError(
                f"convention {name} has no value {value!r}; values: {', '.join(values)}"
            )
        out[name] = value
    return out


def parse_conventions(items: Iterable[str]) -> dict[str, str]:
    """``["max_priority=current", ...]`` as a dict, checked (a ``ValueError`` names the item)."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise ValueError(f"--convention {item!r}: expected NAME=VALUE")
        if name in out and out[name] != value:
            raise ValueError(f"--convention {name} given twice ({out[name]!r}, {value!r})")
        out[name] = value
    check_conventions(out)
    return out


def describe(settings: Mapping[str, str]) -> str:
    """``max_priority=current, p1=1+eps`` (sorted by name)."""
    return ", ".join(f"{k}={v}" for k, v in sorted(settings.items()))


def restrict(value: Any, like: Any) -> Any:
    """``value`` cut down to the keys ``like`` has, recursively through dicts and lists.

    A case's ``expected`` may keep only some outputs (or some keys of each step); an
    answer recomputed under another convention is compared on the same ones.
    """
    if isinstance(like, dict) and isinstance(value, dict):
        return {k: restrict(value[k], v) for k, v in like.items() if k in value}
    if isinstance(like, list) and isinstance(value, list) and len(like) == len(value):
        return [restrict(v, w) for v, w in zip(value, like, strict=True)]
    return value


_ADAPTERS: dict[tuple, Any] = {}


def _reference(settings: Mapping[str, str]) -> Any:
    from refcla.golden.adapters.refcla_adapter import RefclaAdapter

    key = tuple(sorted(check_conventions(settings).items()))
    if key not in _ADAPTERS:
        _ADAPTERS[key] = RefclaAdapter(conventions=dict(key))
    return _ADAPTERS[key]


def expected_under(
    method: str, inputs: Mapping[str, Any], settings: Mapping[str, str], like: Any
) -> dict:
    """What refcla answers for ``inputs`` under ``settings``, cut down to ``like``'s keys."""
    from refcla.golden.runner import _copy_inputs

    out = getattr(_reference(settings), method)(**_copy_inputs(dict(inputs)))
    return restrict(out, like)


def case_conventions(
    method: str,
    inputs: Mapping[str, Any],
    expected: Any,
    atol: float,
    rtol: float,
) -> list[str]:
    """The conventions ``expected`` depends on: those with a value under which refcla's
    answer differs from it beyond the case's tolerance (sorted by name)."""
    from refcla.golden.compare import compare

    found = []
    for name, conv in CONVENTIONS.items():
        if method not in conv.methods:
            continue
        for value in list(conv.values)[1:]:
            alt = expected_under(method, inputs, {name: value}, expected)
            if compare(expected, alt, atol, rtol) is not None:
                found.append(name)
                break
    return sorted(found)


def alternative_settings(names: Iterable[str], target: Mapping[str, str]) -> list[dict[str, str]]:
    """Every other combination of values of the conventions ``names``, fewest changes
    from ``target`` first (each a dict of the conventions that differ from refcla's)."""
    names = sorted(names)
    combos = []
    for values in itertools.product(*(list(CONVENTIONS[n].values) for n in names)):
        setting = dict(zip(names, values, strict=True))
        changed = sum(1 for n in names if setting[n] != target[n])
        if changed:
            combos.append((changed, setting))
    combos.sort(key=lambda cv: cv[0])
    return [s for _, s in combos]
