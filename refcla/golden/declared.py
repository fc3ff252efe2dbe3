"""Expected outputs under a declared design difference: what the kit derives itself.

Most capabilities make outputs *n/a* (:mod:`refcla.golden.capabilities`). Two describe a
port that computes an output by another definition the kit knows exactly, so the kit
still checks it, against the answer of that definition:

* ``"interval": "(lo, hi]"`` (sum tree): a query equal to a prefix sum belongs to the
  leaf that ends there, not to the one that starts there; a query ``<= 0`` goes to the
  first positive leaf and one above the total to the last (the mirror of refcla's
  ``[lo, hi)`` rules). Only queries that sit *exactly* on a prefix sum of positive
  leaves (in exact arithmetic), or at or below 0, change their answer; every other
  element keeps refcla's expected index.
* ``"min_of": "positive leaves"`` (sum tree): ``min`` and ``argmin`` range over the
  leaves of positive mass (``inf`` and ``-1`` when there is none).

:func:`alternatives` gives, for a case, the outputs whose expected value changes under
the adapter's declarations, with that value and the reason. The runner compares a
failing output with it: a match is *n/a* with category ``design difference``, anything
else stays a FAIL (decision PK2). On the sampling cases the declared interval changes
nothing: no shipped stratified query ``(k + u) total / K`` sits on an interior prefix
sum, and at ``q = 0`` both intervals give the first positive slot, so a ``(lo, hi]``
stratified port fed the given uniforms is compared exactly as before (PS9).
"""

from __future__ import annotations

import itertools
from fractions import Fraction
from typing import Any

import numpy as np

__all__ = ["alternatives", "leaves_of", "lo_hi_indices", "positive_min"]


def leaves_of(inputs: dict) -> np.ndarray:
    """The leaves of a ``sumtree`` case after its sets (in order) and swaps."""
    cap = int(inputs["capacity"])
    leaves = np.zeros(cap, dtype=np.float64)
    idx = np.asarray(inputs["set_indices"]).reshape(-1).tolist()
    vals = np.asarray(inputs["set_values"], dtype=np.float64).reshape(-1).tolist()
    for i, v in zip(idx, vals, strict=True):
        leaves[int(i)] = v
    a = inputs.get("swap_a")
    if a is not None:
        for x, y in zip(
            np.asarray(a).reshape(-1).tolist(),
            np.asarray(inputs["swap_b"]).reshape(-1).tolist(),
            strict=True,
        ):
            leaves[[x, y]] = leaves[[y, x]]
    return leaves


def lo_hi_indices(leaves: np.ndarray, queries: np.ndarray, given: np.ndarray) -> tuple:
    """``given`` (refcla's ``[lo, hi)`` answers) with the ``(lo, hi]`` answer wherever a
    query sits exactly on a prefix sum of positive leaves or at or below 0.

    Returns ``(indices, moved)``: the int64 answers and how many differ from ``given``.
    The prefix sums are exact (rationals), so the test "on a boundary" has no rounding.
    """
    out = np.array(given, dtype=np.int64).reshape(-1).copy()
    pos = [j for j, v in enumerate(leaves.tolist()) if v > 0]
    if not pos:
        return out, 0
    cum = list(itertools.accumulate(Fraction(float(v)) for v in leaves.tolist()))
    bounds = {cum[j] for j in pos}
    moved = 0
    for k, q in enumerate(np.asarray(queries, dtype=np.float64).reshape(-1).tolist()):
        fq = Fraction(q)
        if fq <= 0:
            alt = pos[0]
        elif fq in bounds:
            alt = next(j for j in pos if cum[j] >= fq)
        else:
            continue
        if k < out.size and out[k] != alt:
            out[k] = alt
            moved += 1
    return out, moved


def positive_min(leaves: np.ndarray) -> tuple[float, int]:
    """The smallest positive leaf and its lowest address (``inf``, ``-1`` if none)."""
    pos = np.nonzero(leaves > 0)[0]
    if not pos.size:
        return float("inf"), -1
    j = int(pos[np.argmin(leaves[pos])])
    return float(leaves[j]), j


def alternatives(method: str, inputs: dict, expected: dict, caps: Any) -> dict[str, tuple]:
    """output -> ``(expected value, declaration, why it matches)`` for the outputs of a
    case whose expected value the adapter's declared ``interval`` or ``min_of`` changes."""
    out: dict[str, tuple] = {}
    if method != "sumtree":
        return out
    interval = caps.feature("interval")
    min_of = caps.feature("min_of")
    if interval == "[lo, hi)" and min_of == "all leaves":
        return out
    leaves = leaves_of(inputs)
    if interval == "(lo, hi]" and "indices" in expected:
        q = np.asarray(inputs["queries"], dtype=np.float64).reshape(-1)
        alt, moved = lo_hi_indices(leaves, q, np.asarray(expected["indices"]))
        if moved:
            out["indices"] = (
                alt,
                "the adapter declares (lo, hi] intervals",
                f"{moved} of {q.size} queries sit on a prefix sum (or at 0) and match the "
                "(lo, hi] answer, the others refcla's",
            )
    if min_of == "positive leaves":
        smallest, where = positive_min(leaves)
        why = "the adapter declares a min over positive leaves only"
        if "min" in expected and expected["min"] != smallest:
            out["min"] = (smallest, why, f"it matches the smallest positive leaf {smallest!r}")
        if "argmin" in expected and int(expected["argmin"]) != where:
            out["argmin"] = (where, why, f"it matches that leaf's address {where}")
    return out
