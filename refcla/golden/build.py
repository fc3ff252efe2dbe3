"""Building blocks of the case generators: a case-file builder and a portable draw source.

``CaseFile`` collects test groups and tests; each test's ``expected`` is computed by
calling the reference adapter (``refcla.golden.adapters.refcla_adapter``) on the test's
inputs, so the shipped expectations are exactly what refcla answers. ``Draws`` makes
the inputs: a SplitMix64 stream (pure integer arithmetic, identical on every platform
and NumPy version), uniforms on the 2^-53 grid and normals quantised to 2^-32, so that
regenerating the files gives the same bytes everywhere the library versions agree.
``powers`` raises inputs to a fractional power in software (the ``decimal`` module), not
with NumPy's ``**``, whose float64 result depends on the CPU's SIMD code in the last bit.
"""

from __future__ import annotations

import math
from decimal import Context, Decimal
from typing import Any

import numpy as np

from refcla.golden.conventions import case_conventions
from refcla.golden.format import SCHEMA_VERSION, encode
from refcla.provenance import library_versions, platform_fingerprint

__all__ = [
    "CaseFile",
    "Group",
    "Draws",
    "GENERATED_BY",
    "library_versions",
    "platform_fingerprint",
    "powers",
]

#: The ``generated_by`` header of every file.
GENERATED_BY = {
    "module": "refcla.golden.generate",
    "command": "refcla golden generate --out DIR",
    "note": "Generated file: do not edit; change the generator in refcla/golden/cases/ instead.",
}

_MASK = (1 << 64) - 1


def powers(x: np.ndarray, exponent: str) -> np.ndarray:
    """``x ** exponent`` element-wise for positive ``x``, the same bits on every machine.

    Each power is taken to 40 significant digits by the ``decimal`` module (software
    arithmetic, identical everywhere) and rounded once to float64. NumPy's float64 ``**``
    would not do: it dispatches to CPU-specific SIMD code (AVX-512 or not), whose results
    differ in the last bit, and a golden input must not depend on the machine that
    generated it. ``exponent`` is a decimal string (``"0.6"``), so it is exact.
    """
    x = np.asarray(x, dtype=np.float64)
    if not np.all(x > 0) or not np.all(np.isfinite(x)):
        raise ValueError("powers needs positive finite x")
    ctx, e = Context(prec=40), Decimal(exponent)
    return np.array([float(ctx.power(Decimal(float(v)), e)) for v in x.reshape(-1)]).reshape(
        x.shape
    )


class Draws:
    """SplitMix64 pseudo-random draws, reproducible without NumPy's bit generators."""

    def __init__(self, seed: int) -> None:
        self.state = int(seed) & _MASK

    def u64(self) -> int:
        """The next 64-bit word."""
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        return z ^ (z >> 31)

    def uniform(self) -> float:
        """A uniform in [0, 1) on the 2^-53 grid (exact in float64)."""
        return (self.u64() >> 11) * 2.0**-53

    def uniforms(self, n: int, low: float = 0.0, high: float = 1.0) -> np.ndarray:
        """``n`` uniforms in [low, high)."""
        return np.array([low + (high - low) * self.uniform() for _ in range(n)])

    def integers(self, low: int, high: int, n: int) -> np.ndarray:
        """``n`` integers in [low, high)."""
        span = high - low
        return np.array([low + self.u64() % span for _ in range(n)], dtype=np.int64)

    def normals(self, n: int) -> np.ndarray:
        """``n`` standard normals (Box–Muller), rounded to multiples of 2^-32."""
        out = np.empty(n)
        for k in range(n):
            u1 = 1.0 - self.uniform()
            u2 = self.uniform()
            z = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
            out[k] = round(z * 2.0**32) / 2.0**32
        return out

    def dyadic(self, n: int, high: int, denominator: int = 8, zero_prob: float = 0.0) -> np.ndarray:
        """``n`` values ``k / denominator`` with ``k`` in [1, high], some set to 0.

        Sums of such values are exact in float64, so any summation order gives the same
        total and prefix sums: the integer outputs of a search cannot depend on it.
        """
        out = np.empty(n)
        for k in range(n):
            if zero_prob and self.uniform() < zero_prob:
                out[k] = 0.0
            else:
                out[k] = (1 + self.u64() % high) / denominator
        return out

    def permutation(self, n: int) -> np.ndarray:
        """A permutation of ``0..n-1`` (Fisher–Yates)."""
        p = list(range(n))
        for i in range(n - 1, 0, -1):
            j = self.u64() % (i + 1)
            p[i], p[j] = p[j], p[i]
        return np.array(p, dtype=np.int64)


class Group:
    """A test group: one adapter method and the parameters its tests share."""

    def __init__(self, owner: CaseFile, method: str, parameters: dict, comment: str) -> None:
        self.owner = owner
        self.method = method
        self.parameters = dict(parameters)
        self.comment = comment
        self.tests: list[dict] = []

    def add(
        self,
        comment: str,
        flags: list[str],
        inputs: dict,
        atol: float = 0.0,
        rtol: float = 0.0,
        expected: dict | None = None,
        only: tuple[str, ...] | None = None,
    ) -> dict:
        """Add a test; ``expected`` defaults to the reference adapter's answer.

        The test's ``conventions`` are found here: every open convention under one of
        whose alternatives refcla's answer differs from ``expected`` beyond the case's
        tolerance (``refcla.golden.conventions.case_conventions``).

        ``only`` keeps just those output keys in ``expected`` (to keep files small; the
        comparison ignores outputs a case does not list). Returns all the outputs (handy
        for building a later case from an earlier one).
        """
        for flag in flags:
            if flag not in self.owner.notes:
                raise KeyError(f"flag {flag!r} has no note in {self.owner.unit}")
        overlap = set(inputs) & set(self.parameters)
        if overlap:
            raise KeyError(f"inputs repeat group parameters {sorted(overlap)}")
        if expected is None:
            expected = self.owner.reference(self.method, {**self.parameters, **inputs})
        kept = expected if only is None else {k: expected[k] for k in only}
        conventions = case_conventions(
            self.method, {**self.parameters, **inputs}, kept, float(atol), float(rtol)
        )
        self.owner.tc_id += 1
        self.tests.append(
            {
                "tcId": self.owner.tc_id,
                "comment": comment,
                "conventions": conventions,
                "flags": list(flags),
                "inputs": encode(inputs, self.owner.sidecar),
                "expected": encode(kept, self.owner.sidecar),
                "atol": float(atol),
                "rtol": float(rtol),
            }
        )
        return expected


class CaseFile:
    """One golden file under construction (one unit)."""

    #: Arrays with more elements than this go to a sidecar ``.npy``.
    sidecar_threshold = 4096

    def __init__(
        self,
        unit: str,
        algorithm: str,
        paper_ref: list[str],
        notes: dict[str, str],
        description: str = "",
        refcla_only: bool = False,
        slow: bool = False,
    ) -> None:
        self.unit = unit
        self.algorithm = algorithm
        self.paper_ref = list(paper_ref)
        self.notes = dict(notes)
        self.description = description
        self.refcla_only = refcla_only
        self.slow = slow
        self.groups: list[Group] = []
        self.tc_id = 0
        self.sidecars: dict[str, bytes] = {}
        self._adapter: Any = None

    def reference(self, method: str, inputs: dict) -> dict:
        """The reference adapter's outputs for ``inputs``."""
        if self._adapter is None:
            from refcla.golden.adapters.refcla_adapter import RefclaAdapter

            self._adapter = RefclaAdapter()
        return getattr(self._adapter, method)(**inputs)

    def sidecar(self, arr: np.ndarray) -> dict | None:
        """Move a large array into a ``.npy`` sidecar; return its reference (or None)."""
        if arr.size <= self.sidecar_threshold:
            return None
        import hashlib
        import io

        kind = {"f": "float64", "i": "int64", "u": "int64", "b": "bool"}[arr.dtype.kind]
        data = np.ascontiguousarray(arr, dtype=np.dtype(kind if kind != "bool" else np.bool_))
        buf = io.BytesIO()
        np.lib.format.write_array(buf, data, version=(1, 0), allow_pickle=False)
        blob = buf.getvalue()
        digest = hashlib.sha256(blob).hexdigest()
        name = f"{self.unit}-{digest[:16]}.npy"
        self.sidecars[name] = blob
        return {"dtype": kind, "shape": [int(n) for n in arr.shape], "npy": name, "sha256": digest}

    def group(self, method: str, parameters: dict | None = None, comment: str = "") -> Group:
        """Start a test group calling ``method``."""
        g = Group(self, method, parameters or {}, comment)
        self.groups.append(g)
        return g

    def document(self, versions: dict[str, str]) -> dict:
        """The file's JSON document (typed values already encoded)."""
        used = {f for g in self.groups for t in g.tests for f in t["flags"]}
        unused = set(self.notes) - used
        if unused:
            raise KeyError(f"{self.unit}: notes for flags no test uses: {sorted(unused)}")
        doc: dict[str, Any] = {
            "schema": SCHEMA_VERSION,
            "algorithm": self.algorithm,
            "unit": self.unit,
            "paper_ref": self.paper_ref,
            "description": self.description,
            "generated_by": dict(GENERATED_BY),
            "generator_versions": dict(versions),
            "notes": self.notes,
            "numberOfTests": sum(len(g.tests) for g in self.groups),
            "testGroups": [
                {
                    "method": g.method,
                    "comment": g.comment,
                    "parameters": encode(g.parameters, self.sidecar),
                    "tests": g.tests,
                }
                for g in self.groups
            ],
        }
        if self.refcla_only:
            doc["refcla_only"] = True
        if self.slow:
            doc["slow"] = True
        return doc
