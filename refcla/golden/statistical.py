"""The statistical mode: check a sampler that draws its own random numbers.

A port whose generator cannot be seeded or fed draws (cpprb's C++ RNG, JAX keys) cannot
be compared with the golden sampling cases. Instead the kit loads given priorities into
the port, lets it draw many mini-batches, and tests what it returns
(``docs/cross-check.md``, section 3b; decisions PS6-PS8):

* **support** (exact): every index is an integer in ``[0, n)``, the filled slots; a
  padding or empty slot is never drawn;
* **frequencies** (statistical): the counts of the drawn indices against
  ``n_draws * p^α / Σ p^α`` (Eq. (7)) by Pearson's χ² goodness of fit, leaves with small
  expected counts pooled to at least :data:`MIN_EXPECTED`; one test per scenario, with
  Holm's step-down rule over the family at a family-wise false-alarm rate
  ``family_alpha`` (default :data:`FAMILY_ALPHA`);
* **IS weights** (exact up to rounding): Eq. (8) normalised, ``(m_j / m_min)^(-β)``,
  evaluated on the indices the port returned (m_min over the batch or the filled slots).

A stratified sampler (one draw per stratum) has less variable counts than i.i.d.
draws, so the multinomial χ² is conservative for it: its false-alarm rate is at most the
stated one. The port's method is::

    sample_indices(capacity, alpha, epsilon, td_errors, beta, weight_norm,
                   batch_size, n_batches, seed) -> {"indices": (n_batches, batch_size) int,
                                                     "weights": (n_batches, batch_size) float}

Entry points: :func:`run` (a client), :func:`power_table` (the smallest deviations the
default family detects), :func:`add_arguments` and :func:`run_from_args` for a CLI
command, :func:`main` to run it standalone. NumPy is imported inside the functions so
that building a CLI parser with :func:`add_arguments` stays light.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from refcla.golden.adapter import Client

__all__ = [
    "FAMILY_ALPHA",
    "DEFAULT_BATCHES",
    "DEFAULT_BATCH_SIZE",
    "MIN_EXPECTED",
    "METHOD",
    "Scenario",
    "ScenarioResult",
    "StatReport",
    "RefclaSampler",
    "default_scenarios",
    "chi2_sf",
    "chi2_isf",
    "ncx2_sf",
    "pooled_bins",
    "chi2_test",
    "holm",
    "power",
    "power_table",
    "run",
    "add_arguments",
    "run_from_args",
    "main",
]

#: Family-wise false-alarm rate of the frequency tests (Holm over the scenarios).
FAMILY_ALPHA = 1e-3
#: Mini-batches and batch size per scenario: 2000 x 64 = 128,000 draws.
DEFAULT_BATCHES = 2000
DEFAULT_BATCH_SIZE = 64
#: Smallest expected count of a χ² bin (leaves are pooled up to it).
MIN_EXPECTED = 5.0
#: The adapter method this mode calls.
METHOD = "sample_indices"
#: Relative tolerance of the IS weights of a float64 port (as the golden sampling cases).
WEIGHT_RTOL = 1e-12


# --------------------------------------------------------------------------- scenarios


@dataclass(frozen=True)
class Scenario:
    """Priorities loaded into the port (slots ``0..n-1`` of ``capacity``) and the draw."""

    name: str
    capacity: int
    td_errors: Any  # (n,) float64; p = |δ| + ε
    epsilon: float
    alpha: float
    beta: float
    weight_norm: str
    batch_size: int | None = None
    """The mini-batch size of this scenario (``None``: the run's ``batch_size``)."""

    def size(self, default: int) -> int:
        """The mini-batch size this scenario draws: its own, else ``default``."""
        return default if self.batch_size is None else int(self.batch_size)

    def probabilities(self) -> np.ndarray:
        """P(j) = p_j^α / Σ p^α of the filled slots (Eq. (7)), in float64."""
        import numpy as np

        m = self.masses()
        return m / np.sum(m)

    def masses(self) -> np.ndarray:
        """m_j = (|δ_j| + ε)^α."""
        import numpy as np

        return (np.abs(np.asarray(self.td_errors, dtype=np.float64)) + self.epsilon) ** self.alpha

    def inputs(self, batch_size: int, n_batches: int, seed: int) -> dict:
        """The keyword arguments of ``sample_indices``."""
        import numpy as np

        return {
            "capacity": self.capacity,
            "alpha": self.alpha,
            "epsilon": self.epsilon,
            "td_errors": np.array(self.td_errors, dtype=np.float64),
            "beta": self.beta,
            "weight_norm": self.weight_norm,
            "batch_size": self.size(batch_size),
            "n_batches": n_batches,
            "seed": seed,
        }


def default_scenarios(seed: int = 0x5EED0014) -> list[Scenario]:
    """The default family: the paper's buffer, a filling buffer, a steep one, and
    mini-batches of one (``single``: the dtype and normalisation of a lone IS weight,
    decision PK6).

    ``seed`` makes the TD errors (the kit's only random input); the default is fixed so
    that the power table of the docs describes the run.
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    return [
        Scenario("paper", 1000, rng.standard_normal(1000), 1e-6, 0.6, 0.4, "batch"),
        Scenario("filling", 100, 3 * rng.standard_normal(64), 1e-2, 0.6, 0.5, "global"),
        Scenario("steep", 16, 2.0 ** -np.arange(16.0), 1e-6, 0.8, 1.0, "batch"),
        Scenario(
            "single", 4, np.array([0.5, -1.0, 2.0, 0.25]), 1e-6, 0.6, 0.4, "global", batch_size=1
        ),
    ]


# --------------------------------------------------------------------------- χ² maths


def _log_gamma_prefix(a: float, x: float) -> float:
    return -x + a * math.log(x) - math.lgamma(a)


def _gammaincc(a: float, x: float) -> float:
    """The regularised upper incomplete gamma function Q(a, x)."""
    if x <= 0:
        return 1.0
    if x < a + 1:  # the series of P(a, x)
        term = total = 1.0 / a
        n = a
        for _ in range(100_000):
            n += 1
            term *= x / n
            total += term
            if abs(term) < abs(total) * 1e-17:
                break
        return max(0.0, 1.0 - total * math.exp(_log_gamma_prefix(a, x)))
    tiny = 1e-300  # Q's continued fraction, modified Lentz
    b = x + 1 - a
    c = 1 / tiny
    d = 1 / b
    h = d
    for i in range(1, 100_000):
        an = -i * (i - a)
        b += 2
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1 / d
        delta = d * c
        h *= delta
        if abs(delta - 1) < 1e-16:
            break
    return math.exp(_log_gamma_prefix(a, x)) * h


def chi2_sf(x: float, df: int) -> float:
    """P(χ²_df > x)."""
    if df < 1:
        raise ValueError(f"df must be >= 1, got {df}")
    return _gammaincc(df / 2, x / 2)


def chi2_isf(p: float, df: int) -> float:
    """The x with ``chi2_sf(x, df) = p`` (0 < p < 1), by bisection."""
    if not 0 < p < 1:
        raise ValueError(f"p must be in (0, 1), got {p}")
    lo, hi = 0.0, float(df) + 10.0
    while chi2_sf(hi, df) > p:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if chi2_sf(mid, df) > p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return 0.5 * (lo + hi)


def ncx2_sf(x: float, df: int, nc: float) -> float:
    """P(χ'²_df(nc) > x): a Poisson(nc/2) mixture of central χ² with df + 2i."""
    if nc <= 0:
        return chi2_sf(x, df)
    lam = nc / 2
    mode = int(lam)
    width = int(12 * math.sqrt(lam) + 12)
    total = 0.0
    for i in range(max(0, mode - width), mode + width + 1):
        w = math.exp(-lam + i * math.log(lam) - math.lgamma(i + 1))
        total += w * _gammaincc(df / 2 + i, x / 2)
    return min(1.0, total)


def pooled_bins(expected: np.ndarray, min_expected: float = MIN_EXPECTED) -> np.ndarray:
    """A bin per leaf, leaves of small expected count pooled: the bin of each leaf.

    Leaves are taken in increasing expected count and grouped until each group expects
    at least ``min_expected``; a last group short of it joins the one before. The
    grouping depends on the expected counts only, never on the data.
    """
    import numpy as np

    order = np.argsort(expected, kind="stable")
    bins = np.empty(expected.size, dtype=np.int64)
    b, acc = 0, 0.0
    for j in order:
        bins[j] = b
        acc += float(expected[j])
        if acc >= min_expected:
            b, acc = b + 1, 0.0
    n_bins = b + (1 if acc > 0 else 0)
    if acc > 0 and n_bins > 1:  # the short last group joins the previous one
        bins[bins == n_bins - 1] = n_bins - 2
        n_bins -= 1
    return bins


def chi2_test(counts: np.ndarray, probs: np.ndarray) -> tuple[float, int, float]:
    """Pearson's χ² of leaf counts against P: ``(statistic, df, p-value)``."""
    import numpy as np

    n = float(np.sum(counts))
    expected = n * probs
    bins = pooled_bins(expected)
    k = int(bins.max()) + 1
    obs = np.bincount(bins, weights=counts, minlength=k)
    exp = np.bincount(bins, weights=expected, minlength=k)
    if k < 2:
        return 0.0, 0, 1.0
    stat = float(np.sum((obs - exp) ** 2 / exp))
    return stat, k - 1, chi2_sf(stat, k - 1)


def holm(p_values: list[float], family_alpha: float) -> list[bool]:
    """Holm's step-down rule: which hypotheses are rejected at family-wise ``family_alpha``."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    rejected = [False] * m
    for rank, i in enumerate(order):
        if p_values[i] <= family_alpha / (m - rank):
            rejected[i] = True
        else:
            break
    return rejected


def power(p0: np.ndarray, p1: np.ndarray, n_draws: int, level: float) -> float:
    """Power of the pooled χ² test at ``level`` when the sampler draws from ``p1``."""
    import numpy as np

    bins = pooled_bins(n_draws * p0)
    k = int(bins.max()) + 1
    g0 = np.bincount(bins, weights=p0, minlength=k)
    g1 = np.bincount(bins, weights=p1, minlength=k)
    nc = float(n_draws * np.sum((g1 - g0) ** 2 / g0))
    return ncx2_sf(chi2_isf(level, k - 1), k - 1, nc)


def _smallest(fn: Any, target: float, hi: float) -> float:
    """The smallest magnitude in (0, hi] whose power reaches ``target`` (bisection)."""
    if fn(hi) < target:
        return math.inf
    lo = 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if fn(mid) >= target:
            hi = mid
        else:
            lo = mid
    return hi


def power_table(
    scenarios: list[Scenario] | None = None,
    n_batches: int = DEFAULT_BATCHES,
    batch_size: int = DEFAULT_BATCH_SIZE,
    family_alpha: float = FAMILY_ALPHA,
    target: float = 0.9,
) -> list[dict]:
    """Per scenario, the smallest deviations detected with probability ``target``.

    Each test is taken at the Bonferroni level ``family_alpha / m`` (Holm's first step;
    its power is at least this). Rows: ``scenario``, ``draws``, ``bins``, ``alpha_up`` and
    ``alpha_down`` (the smallest shift δ of α, sampling ∝ p^(α±δ)), ``first_leaf`` (the
    smallest relative excess r of the first leaf's mass, m_0(1 + r)), and the power
    against sampling ∝ p (α = 1) and against α + 0.1.
    """
    import numpy as np

    scenarios = scenarios or default_scenarios()
    level = family_alpha / len(scenarios)
    rows = []
    for sc in scenarios:
        n = n_batches * sc.size(batch_size)
        p = np.abs(np.asarray(sc.td_errors, dtype=np.float64)) + sc.epsilon
        p0 = sc.probabilities()

        def with_alpha(a: float, p: np.ndarray = p) -> np.ndarray:
            m = p**a
            return m / m.sum()

        masses = sc.masses()

        def first(r: float, masses: np.ndarray = masses) -> np.ndarray:
            m = masses.copy()
            m[0] *= 1 + r
            return m / m.sum()

        def pw(q: np.ndarray, p0: np.ndarray = p0, n: int = n) -> float:
            return power(p0, q, n, level)

        rows.append(
            {
                "scenario": sc.name,
                "draws": n,
                "bins": int(pooled_bins(n * p0).max()) + 1,
                "alpha_up": _smallest(lambda d, sc=sc: pw(with_alpha(sc.alpha + d)), target, 1.0),
                "alpha_down": _smallest(
                    lambda d, sc=sc: pw(with_alpha(sc.alpha - d)), target, sc.alpha
                ),
                "first_leaf": _smallest(lambda r: pw(first(r)), target, 100.0),
                "power_proportional_to_p": pw(with_alpha(1.0)) if sc.alpha != 1 else math.nan,
                "power_alpha_plus_0.1": pw(with_alpha(sc.alpha + 0.1)),
            }
        )
    return rows


# --------------------------------------------------------------------------- the run


@dataclass
class ScenarioResult:
    """The checks of one scenario: ``support``, ``frequencies``, ``weights``.

    Each is ``pass``, ``fail``, ``n/a`` or ``error`` with a detail line; the frequency
    test also keeps its statistic, degrees of freedom and p-value.
    """

    scenario: Scenario
    checks: dict[str, tuple[str, str]] = field(default_factory=dict)
    statistic: float = math.nan
    df: int = 0
    p_value: float = math.nan


@dataclass
class StatReport:
    """The statistical run: one :class:`ScenarioResult` per scenario."""

    adapter: str
    family_alpha: float
    n_batches: int
    batch_size: int
    results: list[ScenarioResult] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    precision: str = "float64"

    @property
    def ok(self) -> bool:
        """True when no check failed or errored."""
        return not any(s in ("fail", "error") for r in self.results for s, _ in r.checks.values())

    def format_table(self) -> str:
        """A row per scenario and check, then the one-line verdict."""
        lines = [f"{'scenario / check':<22}  status  detail", "-" * 72]
        for r in self.results:
            lines.append(r.scenario.name)
            for name, (status, detail) in r.checks.items():
                lines.append(f"  .{name:<19} {status:<7} {detail}".rstrip())
        bad = sum(s in ("fail", "error") for r in self.results for s, _ in r.checks.values())
        sizes = [
            f"{r.scenario.name}: {r.scenario.batch_size}"
            for r in self.results
            if r.scenario.batch_size is not None
        ]
        own = f" ({', '.join(sizes)})" if sizes else ""
        lines += [
            "",
            f"{self.adapter}: statistical mode, {len(self.results)} scenarios x "
            f"{self.n_batches} batches of {self.batch_size}{own}, family-wise false-alarm rate "
            f"{self.family_alpha:g} (Holm): {'pass' if self.ok else f'FAIL ({bad} checks)'}",
        ]
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)

    def to_json(self) -> dict:
        """The report as JSON-ready data."""
        return {
            "adapter": self.adapter,
            "ok": self.ok,
            "family_alpha": self.family_alpha,
            "n_batches": self.n_batches,
            "batch_size": self.batch_size,
            "precision": self.precision,
            "scenarios": [
                {
                    "name": r.scenario.name,
                    "checks": {
                        k: {"status": s, "detail": d, **_category(s)}
                        for k, (s, d) in r.checks.items()
                    },
                    "chi2": None if r.df == 0 else r.statistic,
                    "df": r.df,
                    "p_value": None if math.isnan(r.p_value) else r.p_value,
                }
                for r in self.results
            ],
            "notes": list(self.notes),
        }


def _category(status: str) -> dict[str, str]:
    """The category of a check's verdict (decision PK1), as in ``golden check``."""
    cat = {"fail": "unexplained", "error": "unexplained", "n/a": "design difference"}
    return {"category": cat[status]} if status in cat else {}


def _narrow(scenarios: list[Scenario], caps: Any) -> tuple[list[Scenario], list[str]]:
    """Fit the scenarios to the adapter's ``stratified_sample`` declarations."""
    from dataclasses import replace

    out, notes = [], []
    norms = caps.allowed("stratified_sample", "weight_norm", ["batch", "global"])
    for sc in scenarios:
        if sc.weight_norm not in norms and norms:
            notes.append(f"{sc.name}: weight_norm {norms[0]!r} (the adapter declares only it)")
            sc = replace(sc, weight_norm=norms[0])
        eps = caps.pick("stratified_sample", "epsilon", sc.epsilon)
        if eps != sc.epsilon:
            notes.append(f"{sc.name}: epsilon {eps!r} (the value the adapter declares)")
            sc = replace(sc, epsilon=eps)
        if not caps.allowed("stratified_sample", "alpha", [sc.alpha]):
            notes.append(f"{sc.name}: skipped, alpha={sc.alpha} is outside the declared range")
            continue
        out.append(sc)
    return out, notes


def _check_weights(sc: Scenario, idx: np.ndarray, weights: Any, precision: str) -> tuple[str, str]:
    import numpy as np

    from refcla.golden.precision import sampling_errors, with_margin

    w = np.asarray(weights)
    if w.shape != idx.shape:
        return "fail", f"weights: shape {list(w.shape)}, expected {list(idx.shape)}"
    if w.dtype.kind not in "fiu":
        return "fail", f"weights: not numbers ({w.dtype})"
    if precision == "float64" and w.dtype.kind == "f" and w.dtype.itemsize < 8:
        return "fail", (
            f"weights: returned as {w.dtype}, but the float64 profile compares float64 "
            "weights (return float64, or declare precision float32)"
        )
    rows = np.all((idx >= 0) & (idx < len(sc.td_errors)), axis=1)
    if not rows.any():
        return "n/a", "no batch lies inside the filled slots (see support)"
    idx, w = idx[rows], w[rows]  # a batch with an index outside has no Eq. (8)
    m = sc.masses()
    m_min = m[idx].min(axis=1, keepdims=True) if sc.weight_norm == "batch" else m.min()
    expected = (m[idx] / m_min) ** (-sc.beta)
    if precision == "float32":
        p = np.abs(np.asarray(sc.td_errors, dtype=np.float64)) + sc.epsilon
        rtol = with_margin(sampling_errors(p, sc.alpha, sc.beta, sc.capacity, expected)["w"])
    else:
        rtol = WEIGHT_RTOL
    err = np.abs(w.astype(np.float64) - expected)
    bad = ~(err <= rtol * np.abs(expected))
    if bad.any():
        b, k = (int(v[0]) for v in np.nonzero(bad))
        return "fail", (
            f"{int(bad.sum())} of {w.size} differ from Eq. (8) on the returned indices; "
            f"first weights[{int(np.nonzero(rows)[0][b])},{k}] (index {int(idx[b, k])}): expected "
            f"{float(expected[b, k])!r}, got {float(w[b, k])!r} (rtol={rtol:g}, "
            f"m_min over the {'batch' if sc.weight_norm == 'batch' else 'filled slots'})"
        )
    left = "" if rows.all() else f"; {int((~rows).sum())} batch(es) with an index outside left out"
    return "pass", f"{w.size} weights match Eq. (8) on the returned indices (rtol={rtol:g}){left}"


def run(
    client: Client,
    scenarios: list[Scenario] | None = None,
    n_batches: int = DEFAULT_BATCHES,
    batch_size: int = DEFAULT_BATCH_SIZE,
    family_alpha: float = FAMILY_ALPHA,
    seed: int = 0,
    precision: str | None = None,
) -> StatReport:
    """Run the statistical mode through ``client`` (``call("sample_indices", inputs)``).

    ``seed`` is passed to the port (scenario k gets ``seed + k``); a port may ignore it,
    the verdicts never rely on it. ``precision`` (``float64``, ``float32`` or ``None``
    for the adapter's declared one, decision PK3) sets the
    tolerance of the IS weights. Raises ValueError for bad arguments before any call.
    """
    import numpy as np

    from refcla.golden.adapter import Skip

    for name, v in (("n_batches", n_batches), ("batch_size", batch_size)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    if not 0 < family_alpha < 1:
        raise ValueError(f"family_alpha must be in (0, 1), got {family_alpha!r}")
    if precision not in ("float64", "float32", None):
        raise ValueError(f"precision must be 'float64' or 'float32', got {precision!r}")
    caps = client.capabilities()
    precision = precision or caps.feature("precision")
    chosen, notes = _narrow(list(scenarios or default_scenarios()), caps)
    report = StatReport(
        client.name, family_alpha, n_batches, batch_size, notes=notes, precision=precision
    )
    # Only a declared absence counts: weights n/a in the golden cases because the port
    # draws its own randomness are exactly what this mode checks (Eq. (8) on its indices).
    declared = caps.methods.get("stratified_sample")
    weights_absent = declared is not None and "weights" in declared.absent
    testable: list[ScenarioResult] = []
    for k, sc in enumerate(chosen):
        res = ScenarioResult(sc)
        report.results.append(res)
        try:
            out = client.call(METHOD, sc.inputs(batch_size, n_batches, seed + k))
        except Skip as exc:
            res.checks["support"] = ("n/a", f"skipped: {exc}")
            continue
        except Exception as exc:  # noqa: BLE001 - a foreign adapter may raise anything
            res.checks["support"] = ("error", f"{type(exc).__name__}: {exc}")
            continue
        idx = np.asarray(out.get("indices")) if isinstance(out, dict) else np.asarray(None)
        n = len(sc.td_errors)
        k_size = sc.size(batch_size)
        if idx.dtype.kind not in "iu":
            res.checks["support"] = ("fail", f"indices must be integers, got {idx.dtype}")
            continue
        if idx.shape != (n_batches, k_size):
            shape = f"shape {list(idx.shape)}, expected {[n_batches, k_size]}"
            res.checks["support"] = ("fail", f"indices: {shape}")
            continue
        outside = (idx < 0) | (idx >= n)
        if outside.any():
            b, j = (int(v[0]) for v in np.nonzero(outside))
            res.checks["support"] = (
                "fail",
                f"{int(outside.sum())} of {idx.size} indices outside the filled slots "
                f"0..{n - 1} (capacity {sc.capacity}); first batch {b}, position {j}: "
                f"{int(idx[b, j])} (an empty or padding slot must never be drawn)",
            )
        else:
            res.checks["support"] = ("pass", f"{idx.size} indices, all in 0..{n - 1}")
        counts = np.bincount(idx[~outside].reshape(-1), minlength=n)[:n].astype(np.float64)
        res.statistic, res.df, res.p_value = chi2_test(counts, sc.probabilities())
        testable.append(res)
        if weights_absent:
            res.checks["weights"] = ("n/a", "declared absent (stratified_sample)")
        elif "weights" not in out:
            res.checks["weights"] = (
                "fail",
                "missing output weights (declare stratified_sample absent weights if the "
                "port has no IS weights)",
            )
        else:
            res.checks["weights"] = _check_weights(sc, idx, out["weights"], precision)
    rejected = holm([r.p_value for r in testable], family_alpha)
    m = len(testable)
    for rank, (r, rej) in enumerate(
        sorted(zip(testable, rejected, strict=True), key=lambda t: t[0].p_value)
    ):
        text = (
            f"chi2 = {r.statistic:.1f}, df = {r.df}, p = {r.p_value:.3g} "
            f"(Holm step {rank + 1} of {m}: reject at p <= {family_alpha / (m - rank):.3g})"
        )
        if rej:
            r.checks["frequencies"] = ("fail", text + "; the counts do not follow p^alpha/sum")
        else:
            r.checks["frequencies"] = ("pass", text)
    for r in report.results:  # keep the check order support, frequencies, weights
        r.checks = {k: r.checks[k] for k in ("support", "frequencies", "weights") if k in r.checks}
    return report


# --------------------------------------------------------------------------- reference


class RefclaSampler:
    """``sample_indices`` answered by refcla's own stratified sampler."""

    def sample_indices(
        self,
        capacity: int,
        alpha: float,
        epsilon: float,
        td_errors: Any,
        beta: float,
        weight_norm: str,
        batch_size: int,
        n_batches: int,
        seed: int,
    ) -> dict:
        """Fill slots ``0..n-1`` with p = |δ| + ε, draw ``n_batches`` mini-batches.

        The draws come from ``numpy.random.default_rng(seed)`` (one uniform per stratum);
        returns ``indices`` and ``weights``, each ``(n_batches, batch_size)``.
        """
        import numpy as np

        from refcla.golden.adapters.refcla_adapter import RefclaAdapter

        # The same filled buffer as the example adapter's sampling units.
        buf = RefclaAdapter()._filled(capacity, alpha, epsilon, td_errors, weight_norm)
        rng = np.random.default_rng(seed)
        idx = np.empty((n_batches, batch_size), dtype=np.int64)
        w = np.empty((n_batches, batch_size), dtype=np.float64)
        for b in range(n_batches):
            batch = buf.sample(int(batch_size), rng, float(beta))
            idx[b] = batch.indices
            w[b] = batch.weights
        return {"indices": idx, "weights": w}


# --------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of the statistical mode to a parser (no NumPy is imported)."""
    who = parser.add_mutually_exclusive_group()
    who.add_argument(
        "--adapter",
        default=None,
        metavar="MODULE:OBJECT",
        help="a Python adapter with sample_indices (default: refcla's own sampler)",
    )
    who.add_argument(
        "--exec", dest="exec_cmd", default=None, metavar="CMD", help="a JSON-lines command"
    )
    parser.add_argument(
        "--batches", type=int, default=DEFAULT_BATCHES, help="mini-batches per scenario"
    )
    parser.add_argument("--batch-size", type=int, default=DEFAULT_BATCH_SIZE, help="K")
    parser.add_argument(
        "--family-alpha",
        type=float,
        default=FAMILY_ALPHA,
        help="family-wise false-alarm rate of the frequency tests (Holm)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed passed to the port")
    parser.add_argument(
        "--precision",
        choices=("float64", "float32"),
        default=None,
        help="tolerance of the IS weights (default: the adapter's declared precision, "
        "else float64)",
    )
    parser.add_argument(
        "--power", action="store_true", help="print the smallest detectable deviations and exit"
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run_from_args(args: argparse.Namespace) -> int:
    """Run the mode from parsed :func:`add_arguments` options; the exit code.

    0: every check passed; 1: a check failed or the adapter broke; 2: a bad option.
    """
    import sys

    from refcla.golden.adapter import AdapterError, PythonClient, open_client

    if args.power:
        rows = power_table(None, args.batches, args.batch_size, args.family_alpha)
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            print(_format_power(rows, args.family_alpha))
        return 0
    try:
        if args.adapter is None and args.exec_cmd is None:
            client: Any = PythonClient(RefclaSampler(), name="refcla")
        else:
            client = open_client(args.adapter, args.exec_cmd)
        with client:
            report = run(
                client,
                n_batches=args.batches,
                batch_size=args.batch_size,
                family_alpha=args.family_alpha,
                seed=args.seed,
                precision=args.precision,
            )
    except ValueError as exc:
        print(f"refcla golden stat: FAILED: ValueError: {exc}", file=sys.stderr)
        return 2
    except AdapterError as exc:
        print(f"refcla golden stat: FAILED: AdapterError: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(report.to_json(), indent=2) if args.json else report.format_table())
    return 0 if report.ok else 1


def _format_power(rows: list[dict], family_alpha: float) -> str:
    head = (
        f"smallest deviations detected with probability 0.9 (each test at "
        f"{family_alpha:g}/{len(rows)})"
    )
    lines = [
        head,
        "scenario  draws    bins  alpha+d  alpha-d  first leaf x(1+r)  "
        "power(prop. to p)  power(alpha+0.1)",
    ]
    for r in rows:
        lines.append(
            f"{r['scenario']:<9} {r['draws']:<8} {r['bins']:<5} {r['alpha_up']:<8.4f} "
            f"{r['alpha_down']:<8.4f} {r['first_leaf']:<18.4f} "
            f"{r['power_proportional_to_p']:<18.4f} {r['power_alpha_plus_0.1']:.4f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m refcla.golden.statistical [options]``: the mode on its own."""
    parser = argparse.ArgumentParser(prog="refcla golden stat", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run_from_args(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
