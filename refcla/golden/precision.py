"""Precision profiles: how a case is compared for a port that computes in float32.

The shipped cases are float64 cases: their tolerances assume float64 arithmetic and
several of their inputs (the query 1 - 2^-53, total - ulp, the mass 1e-300) do not exist
in float32. A profile turns a case into a :class:`CasePlan` for a port of a given
precision: which outputs (or which elements of an output) still apply, and the
tolerance of each, derived from the rounding of that precision (``docs/cross-check.md``,
section 3a; decisions PS1-PS5).

``float64`` changes nothing. ``float32`` assumes a port that rounds every float input
to float32 once (round to nearest), computes in float32 with a binary sum tree of depth
``ceil(log2 N)`` and returns float32 results. With u = 2^-24 (the unit roundoff) and
``gamma(k) = k u / (1 - k u)`` (the bound of k roundings), per output:

* an input copied to an output (leaves, min, LB_s): ``u``; 0 when it fits float32;
* a sum-tree total: ``e_in + gamma(d)`` (pairwise summation of positive terms);
* p = |delta| + eps: ``gamma(2)``; a mass m = p^alpha: ``alpha*gamma(2) + u*alpha*max|ln p|
  + 2u`` (alpha rounded, ``powf`` within 1 ulp); 0 at alpha = 0;
* P(j) = m/T: ``e_m + e_T + u``; a weight (m/m_min)^-beta: ``beta(2 e_m + u) +
  u max|ln w| + 2u``;
* beta: ``gamma(3)``; Eq. (9) F(i): the condition numbers of tan and tanh at each rank;
* an integer output is compared exactly, element by element, only where the kit can
  show that float32 rounding cannot move it (a query at least the error bound away from
  every interval boundary, S*F(i) away from an integer, no two distinct values rounding
  to the same float32); the other elements are left out with the reason, and an output
  that depends on all of them (sizes, batch-normalised weights) is n/a.

Each bound is multiplied by 1.01 and given 2^-50 more (second-order terms and the
float64 rounding of the expected values).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from refcla.golden.compare import OutputVerdict, compare_outputs

__all__ = [
    "PROFILES",
    "U32",
    "CasePlan",
    "Profile",
    "Float64Profile",
    "Float32Profile",
    "gamma",
    "profile",
    "sampling_errors",
    "slot_masses",
    "with_margin",
]

#: The unit roundoff of float32 (half an ulp of 1).
U32 = 2.0**-24

#: Names accepted by :func:`profile` (``--precision``).
PROFILES = ("float64", "float32")

_F32_MAX = float(np.finfo(np.float32).max)
_F32_TINY = float(np.finfo(np.float32).tiny)  # the smallest normal float32


class _CaseLike(Protocol):
    method: str
    inputs: dict
    expected: dict
    atol: float
    rtol: float
    flags: tuple[str, ...]


@dataclass(frozen=True)
class CasePlan:
    """What a profile makes of one case.

    ``reason``: the whole case is n/a (why); ``absent``: output -> why it is n/a;
    ``tolerances``: output -> ``(atol, rtol)`` in place of the case's; ``masks``: array
    output -> ``(mask, why)``, only the elements where ``mask`` is true are compared.
    """

    reason: str | None = None
    absent: dict[str, str] = field(default_factory=dict)
    tolerances: dict[str, tuple[float, float]] = field(default_factory=dict)
    masks: dict[str, tuple[np.ndarray, str]] = field(default_factory=dict)


def gamma(k: int, u: float = U32) -> float:
    """The bound ``k u / (1 - k u)`` on the relative error of ``k`` roundings."""
    if k < 0 or k * u >= 1:
        raise ValueError(f"gamma needs 0 <= k*u < 1, got k={k}, u={u}")
    return k * u / (1 - k * u)


def with_margin(e: float) -> float:
    """A derived relative bound with its margin for second-order terms."""
    return 0.0 if e == 0 else e * 1.01 + 2.0**-50


class Profile:
    """A precision profile: :meth:`plan` per case, :meth:`verdicts` to compare one."""

    name = "profile"

    def plan(self, case: _CaseLike) -> CasePlan:
        """The :class:`CasePlan` of a case (the default: everything as shipped)."""
        return CasePlan()

    def case_reason(self, case: _CaseLike) -> str | None:
        """Why the whole case is n/a under this profile, or ``None`` if it applies."""
        return self.plan(case).reason

    def verdicts(
        self,
        case: _CaseLike,
        outputs: Any,
        absent: Mapping[str, str] | None = None,
        alpha: float | None = None,
        expected: dict | None = None,
    ) -> dict[str, OutputVerdict]:
        """Compare a port's outputs with the case under this profile, output by output.

        ``absent`` holds the outputs n/a by the adapter's capabilities; the profile's own
        n/a outputs, tolerances and element masks are added, and the case's flags give
        their hints (:data:`~refcla.golden.compare.FLAG_HINTS`). ``expected`` replaces
        the case's expectations (the same case computed under another convention).
        """
        plan = self.plan(case)
        return compare_outputs(
            case.expected if expected is None else expected,
            outputs,
            case.atol,
            case.rtol,
            absent={**plan.absent, **(absent or {})},
            alpha=alpha,
            tolerances=plan.tolerances,
            masks=plan.masks,
            flags=tuple(case.flags),
            support=slot_masses(case),
            float64_only=self.name == "float64",
        )

    def note(self) -> str:
        """One line for the report: what the profile does (empty for float64)."""
        return ""


def slot_masses(case: _CaseLike) -> dict[str, np.ndarray]:
    """Per index output of a case, the mass of each slot it may name (decision PK4):
    the leaves of a ``sumtree`` case after its sets and swaps (every address of the
    capacity), the masses p^alpha of the n filled slots of a ``stratified_sample`` case."""
    if case.method == "sumtree" and "indices" in case.expected:
        from refcla.golden.declared import leaves_of

        return {"indices": leaves_of(case.inputs)}
    if case.method == "stratified_sample" and "indices" in case.expected:
        p = np.abs(_f64(case.inputs["td_errors"])) + float(case.inputs["epsilon"])
        return {"indices": p ** float(case.inputs["alpha"])}
    return {}


class Float64Profile(Profile):
    """The shipped cases as they are (the default)."""

    name = "float64"


# --------------------------------------------------------------------------- helpers


def _f64(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).reshape(-1)


def _to32(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore", under="ignore"):
        return x.astype(np.float32).astype(np.float64)


def _fits(x: np.ndarray) -> bool:
    """Every value is exactly a float32."""
    return bool(np.all(_to32(x) == x))


def _range_problem(name: str, x: np.ndarray) -> str | None:
    """Why some value of ``x`` has no normal float32 of its own (or ``None``)."""
    finite = x[np.isfinite(x)]
    bad = finite[(finite != 0) & ((np.abs(finite) < _F32_TINY) | (np.abs(finite) > _F32_MAX))]
    if bad.size:
        return (
            f"{name} holds {float(bad[0])!r}, outside float32's normal range "
            f"[{_F32_TINY:.3g}, {_F32_MAX:.3g}] (it would round to 0, a subnormal or inf)"
        )
    return None


def _depth(n: int) -> int:
    return max(1, math.ceil(math.log2(max(int(n), 2))))


def _exact_sums(values: np.ndarray) -> bool:
    """Every sub-sum of these non-negative float32 values is itself a float32.

    True when all values are multiples of one power of two g and their total is below
    2^24 g: then every partial sum, in any order, is an integer multiple of g with at
    most 24 significant bits.
    """
    if values.size == 0 or np.any(values < 0) or not _fits(values):
        return False
    pos = values[values > 0]
    if pos.size == 0:
        return True
    g = math.ldexp(1.0, min(_lowest_bit(float(v)) for v in pos))
    return float(np.sum(pos)) < 2.0**24 * g


def _lowest_bit(v: float) -> int:
    """The exponent of the lowest set bit of a positive double (v = odd * 2^e)."""
    frac, exp = math.frexp(v)
    mant, exp = int(frac * 2**53), exp - 53
    while mant % 2 == 0:
        mant //= 2
        exp += 1
    return exp


def _search(leaves: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The contract's search on exact float64 prefix sums (docs: sumtree ``indices``)."""
    cum = np.cumsum(leaves)
    pos = np.nonzero(leaves > 0)[0]
    last = int(pos[-1]) if pos.size else 0
    return np.minimum(np.searchsorted(cum, q, side="right"), last)


def _robust(leaves: np.ndarray, q: np.ndarray, e_b: float, e_q: float, depth: int) -> np.ndarray:
    """Per query: float32 rounding cannot move it out of its leaf's interval.

    A boundary b (a prefix sum) is off by at most ``e_b b`` in a float32 tree, a query
    by ``e_q q``, and the descent's subtractions add ``gamma(2 depth + 1) (q + b)``. A
    query's lower boundary does not count when no positive leaf lies below it (the
    search never goes there), nor its upper one when it is the total and the leaf is
    the last positive one (``q >= total`` gives that leaf).
    """
    cum = np.cumsum(leaves)
    total = float(cum[-1]) if cum.size else 0.0
    idx = _search(leaves, q)
    lo = cum[idx] - leaves[idx]
    hi = cum[idx]
    pos = np.nonzero(leaves > 0)[0]
    last = int(pos[-1]) if pos.size else 0
    g = gamma(2 * depth + 1)
    need_lo = (e_b + g) * lo + (e_q + g) * q
    need_hi = (e_b + g) * hi + (e_q + g) * q
    ok_lo = (lo <= 0) | (q - lo > 1.01 * need_lo)
    ok_hi = ((idx == last) & (hi >= total)) | (hi - q > 1.01 * need_hi)
    return ok_lo & ok_hi


def _injective(values: np.ndarray) -> bool:
    """No two distinct values round to the same float32 (so every order is kept)."""
    v = values[np.isfinite(values)]
    return np.unique(v).size == np.unique(_to32(v)).size


def _half_up_robust(factor: float, n: int) -> bool:
    """``floor(factor * n + 0.5)`` is the same in float32 as in exact arithmetic.

    Exact when ``factor`` is a float32 and ``factor * n`` and ``factor * n + 0.5`` are
    too (then float32 computes them without rounding); otherwise when ``factor * n +
    0.5`` is farther from an integer than three roundings (the input, the product, the
    sum) can move it.
    """
    v = factor * n + 0.5
    if _fits(np.array([factor, factor * n, v])) and n < 2**24:
        return True
    k = round(v)
    return abs(v - k) > 1.01 * gamma(3) * abs(v) + 2.0**-50 * abs(v)


def sampling_errors(
    p: np.ndarray, alpha: float, beta: float, capacity: int, weights: np.ndarray | None = None
) -> dict[str, float]:
    """float32 relative error bounds of the sampling quantities (before the margin).

    Keys: ``p`` (|delta| + eps), ``m`` (p^alpha), ``T`` (the total), ``q`` (a
    stratified query), ``P`` (m/T) and ``w`` (an IS weight; needs the weights for
    ``max|ln w|``). The statistical mode uses the same bounds for its weight check.
    """
    e_p = gamma(2)
    alpha32 = float(np.float32(alpha)) == alpha
    if alpha == 0:
        e_m = 0.0
    elif alpha == 1:
        e_m = e_p
    else:
        ln_p = float(np.max(np.abs(np.log(p)))) if p.size else 0.0
        e_m = alpha * e_p + (0.0 if alpha32 else U32 * alpha * ln_p) + 2 * U32
    exact_total = alpha == 0 and p.size < 2**24
    e_t = 0.0 if exact_total else e_m + gamma(_depth(capacity))
    e_q = e_t + gamma(4)
    e_pr = e_m + e_t + U32
    if beta == 0:
        e_w = 0.0
    else:
        ln_w = float(np.max(np.abs(np.log(weights)))) if weights is not None and weights.size else 0
        beta32 = float(np.float32(beta)) == beta
        e_w = beta * (2 * e_m + U32) + (0.0 if beta32 else U32 * ln_w) + 2 * U32
    return {"p": e_p, "m": e_m, "T": e_t, "q": e_q, "P": e_pr, "w": e_w}


# --------------------------------------------------------------------------- float32

#: Units the float32 profile does not cover, with the reason (decision PS3).
_NO_BOUND = {
    "mlp": "matrix products through ReLU layers",
    "optimizer_step": "a recursion whose error depends on the gradients' history",
    "ou_noise": "a recursion over the given normals",
    "ddpg_update": "matrix products, a critic step and an actor step",
    "env_rollout": "MuJoCo's integrator (chaotic for the double pendulum)",
    "end_to_end": "a whole training run",
}


class Float32Profile(Profile):
    """float32 ports: tolerances from float32 rounding, representable cases only."""

    name = "float32"

    def note(self) -> str:
        """One line for the report."""
        return (
            "precision float32: tolerances from float32 rounding; integer outputs compared "
            "only where rounding cannot move them (docs/cross-check.md, section 3a)"
        )

    def plan(self, case: _CaseLike) -> CasePlan:
        """The float32 plan of one case (see the module docstring)."""
        method = case.method
        if method in _NO_BOUND:
            return CasePlan(
                reason=f"precision float32: no a-priori float32 bound for {method} "
                f"({_NO_BOUND[method]}); compare your float32 build with your float64 one"
            )
        if method in ("lifetimes", "memory"):
            return CasePlan()  # integer bookkeeping and counts: no port arithmetic rounds
        rule = getattr(self, f"_{method}", None)
        if rule is None:
            return CasePlan(reason=f"precision float32: no rule for method {method!r}")
        return rule(case.inputs, case.expected)

    # ------------------------------------------------------------------ replay units
    def _sumtree(self, x: dict, expected: dict) -> CasePlan:
        cap = int(x["capacity"])
        vals, q = _f64(x["set_values"]), _f64(x["queries"])
        why = _range_problem("set_values", vals)
        if why:
            return CasePlan(reason=f"precision float32: {why}")
        leaves = np.zeros(cap)
        live = np.zeros(cap, dtype=bool)
        for i, v in zip(
            np.asarray(x["set_indices"]).reshape(-1).tolist(), vals.tolist(), strict=True
        ):
            leaves[i], live[i] = v, True
        for a, b in zip(
            np.asarray(x.get("swap_a", [])).reshape(-1).tolist(),
            np.asarray(x.get("swap_b", [])).reshape(-1).tolist(),
            strict=True,
        ):
            leaves[[a, b]], live[[a, b]] = leaves[[b, a]], live[[b, a]]
        d = _depth(cap)
        plan = CasePlan()
        if _exact_sums(leaves):
            # Every sum is exact in float32; the only rounding is each query's own.
            for name in ("leaves", "total", "min"):
                plan.tolerances[name] = (0.0, 0.0)
            ok = _search(leaves, _to32(q)) == _search(leaves, q)
            why = "the query rounds to a float32 in another leaf's interval"
        else:
            plan.tolerances.update(
                leaves=(0.0, with_margin(U32)),
                min=(0.0, with_margin(U32)),
                total=(0.0, with_margin(U32 + gamma(d))),
            )
            ok = _robust(leaves, q, U32, U32, d)
            why = "the query is within float32 rounding of an interval boundary"
            masked = np.where(live, _to32(leaves), np.inf)
            j = int(np.argmin(np.where(live, leaves, np.inf))) if live.any() else -1
            if j >= 0 and np.any(masked[:j] == masked[j]):
                plan.absent["argmin"] = (
                    "precision float32: a leaf at a lower address rounds to the same "
                    "float32 as the smallest one (the tie would move argmin)"
                )
        if q.size:
            plan.masks["indices"] = (ok, why)
        return plan

    def _stratified_sample(self, x: dict, expected: dict) -> CasePlan:
        td, eps = _f64(x["td_errors"]), float(x["epsilon"])
        alpha, beta, cap = float(x["alpha"]), float(x["beta"]), int(x["capacity"])
        uniforms = _f64(x["uniforms"])
        p = np.abs(td) + eps
        m = p**alpha
        for name, arr in (("the priorities", p), ("the masses p^alpha", m)):
            why = _range_problem(name, arr)
            if why:
                return CasePlan(reason=f"precision float32: {why}")
        w = _f64(expected["weights"]) if "weights" in expected else None
        e = sampling_errors(p, alpha, beta, cap, w)
        plan = CasePlan()
        plan.tolerances.update(
            priorities=(0.0, with_margin(e["p"])),
            leaf_masses=(0.0, with_margin(e["m"])),
            probabilities=(0.0, with_margin(e["P"])),
            weights=(0.0, with_margin(e["w"])),
        )
        K = uniforms.size
        total = float(np.sum(m))
        q = (np.arange(K) + uniforms) * total / K
        ok = _robust(m, q, e["T"], e["q"], _depth(cap))
        why = "the query is within float32 rounding of an interval boundary"
        plan.masks["indices"] = (ok, why)
        plan.masks["probabilities"] = (ok, "P(j) of an index left out")
        if x["weight_norm"] == "batch" and not ok.all():
            plan.absent["weights"] = (
                "precision float32: batch-normalised weights depend on every index, and "
                f"{int(np.count_nonzero(~ok))} index(es) may move by rounding"
            )
        else:
            plan.masks["weights"] = (ok, "the weight of an index left out")
        return plan

    def _beta_schedule(self, x: dict, expected: dict) -> CasePlan:
        n = np.asarray(x["n_batches"]).reshape(-1)
        if n.size and int(np.max(np.abs(n))) >= 2**24:
            return CasePlan(reason="precision float32: a mini-batch count above 2^24")
        start, inc = float(x["start"]), float(x["increment"])
        plan = CasePlan()
        if start >= 0 and inc >= 0:
            plan.tolerances["beta"] = (0.0, with_margin(gamma(3)))
        else:  # terms of both signs: an absolute bound on the sum of their magnitudes
            top = abs(start) + abs(inc) * float(np.max(np.abs(n)) if n.size else 0)
            plan.tolerances["beta"] = (with_margin(gamma(3)) * top, 0.0)
        return plan

    def _replay_writes(self, x: dict, expected: dict) -> CasePlan:
        alpha, eps = float(x["alpha"]), float(x["epsilon"])
        deltas = [np.abs(_f64(op["td_errors"])) for op in x["ops"] if op["op"] == "update"]
        d_all = np.concatenate([np.zeros(0), *deltas])
        p = np.concatenate([[1.0], d_all + eps])
        why = _range_problem("the priorities", p)
        if why:
            return CasePlan(reason=f"precision float32: {why}")
        e = sampling_errors(p, alpha, 0.0, int(x["capacity"]))
        plan = CasePlan()
        for name in ("priorities", "max_priority"):
            plan.tolerances[name] = (0.0, with_margin(e["p"]))
        for name in ("leaf_masses", "max_leaf_mass"):
            plan.tolerances[name] = (0.0, with_margin(e["m"]))
        if x["replacement"] == "smallest" and alpha != 0:
            distinct = np.unique(p)
            gaps = alpha * np.log(distinct[1:] / distinct[:-1]) if distinct.size > 1 else []
            same_p = np.unique(np.concatenate([[-1.0], d_all])).size != distinct.size
            if same_p or np.any(np.asarray(gaps) <= 2.02 * e["m"] + 2.0**-49):
                plan.absent["addresses"] = (
                    "precision float32: two priorities are within float32 rounding of each "
                    "other, so the smallest p^alpha (the slot replaced) may differ"
                )
        return plan

    # ------------------------------------------------------------------ CLA units
    def _table_errors(self, n: int, S: int, C: float) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (9) F(i) in float64 and the float32 relative error bound of each."""
        i = np.arange(n, dtype=np.float64)
        x = 0.5 * np.pi * i / n
        t = np.tan(x)
        y = C * t
        F = np.tanh(y)
        with np.errstate(divide="ignore", invalid="ignore"):
            k_tan = np.where(i > 0, 2 * x / np.sin(2 * x), 0.0)
            k_tanh = np.where(y > 0, 2 * y / np.sinh(np.minimum(2 * y, 700.0)), 0.0)
        k_tanh = np.where(2 * y >= 700.0, 0.0, k_tanh)  # sinh overflows: tanh is flat
        e_c = 0.0 if float(np.float32(C)) == C else U32
        e_t = k_tan * gamma(4) + 2 * U32
        e_y = e_t + e_c + U32
        e_f = np.where(i > 0, k_tanh * e_y + 2 * U32, 0.0)
        return F, e_f

    def _table_robust(self, n: int, S: int, C: float) -> tuple[np.ndarray, np.ndarray]:
        """F's bound and, per rank, whether min(S-1, floor(S F)) is safe from rounding."""
        F, e_f = self._table_errors(n, S, C)
        s = S * F
        k = np.clip(np.round(s), 1, S - 1)
        err = (e_f + U32) * s * 1.01 + 2.0**-50 * S
        return e_f, (np.abs(s - k) > err) | (F == 0)

    def _segment_table(self, x: dict, expected: dict) -> CasePlan:
        n, S, C = int(x["n"]), int(x["n_segments"]), float(x["C"])
        e_f, ok = self._table_robust(n, S, C)
        plan = CasePlan()
        plan.tolerances["F"] = (0.0, with_margin(float(np.max(e_f)) if e_f.size else 0.0))
        plan.masks["rank_segment"] = (ok, "S*F(i) is within float32 rounding of an integer")
        if not ok.all():
            plan.absent["sizes"] = (
                f"precision float32: {int(np.count_nonzero(~ok))} rank(s) may change segment"
            )
        return plan

    def _segment(self, x: dict, expected: dict) -> CasePlan:
        td = _f64(x["td_abs"])
        N, S, C, phi = td.size, int(x["n_segments"]), float(x["C"]), float(x["phi"])
        why = _range_problem("td_abs", td)
        if why is None and not _injective(td):
            why = "two distinct |delta| round to the same float32 (ranks and classes change)"
        v = phi * N + 0.5
        if why is None and not _half_up_robust(phi, N):
            why = f"phi*N + 0.5 = {v!r} is within float32 rounding of an integer"
        if why is None:
            n = max(1, math.floor(v))
            _e, ok = self._table_robust(n, S, C)
            if not ok.all():
                why = "a rank's S*F(i) is within float32 rounding of an integer"
        if why:
            return CasePlan(reason=f"precision float32: {why}")
        return CasePlan(tolerances={"lower_bounds": (0.0, with_margin(U32))})

    def _classification_swap(self, x: dict, expected: dict) -> CasePlan:
        lb = _f64(x["lower_bounds"])
        values = np.concatenate([lb, *[_f64(step["td_abs"]) for step in x["steps"]]])
        why = _range_problem("the values compared (LB_s, |delta|)", values)
        if why is None and not _injective(values):
            why = "two distinct values among LB_s and |delta| round to the same float32"
        N, f = int(x["capacity"]), float(x["frozen_fraction"])
        v = N * f + 0.5
        if why is None and not _half_up_robust(f, N):
            why = f"N*f + 0.5 = {v!r} is within float32 rounding of an integer"
        if why:
            return CasePlan(reason=f"precision float32: {why}")
        return CasePlan()


_PROFILES: dict[str, Profile] = {"float64": Float64Profile(), "float32": Float32Profile()}


def profile(name: str) -> Profile:
    """The profile called ``name`` (one of :data:`PROFILES`); ValueError otherwise."""
    if not isinstance(name, str) or name not in _PROFILES:
        raise ValueError(f"unknown precision {name!r}; choose one of {', '.join(PROFILES)}")
    return _PROFILES[name]
