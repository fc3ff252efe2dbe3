r"""The statistics of protocol v1 (``docs/validation.md``), with SciPy.

For a comparison of PER+CLA (arm a) with another arm (b) over the seeds both have
finished, paired by seed (decision T4: seed s gives every arm the same streams):

* the paired differences :math:`d_s = a_s - b_s` and their mean with a **BCa bootstrap
  interval** (``scipy.stats.bootstrap``, 10,000 resamples, ``random_state`` 0; resampling
  the pairs, i.e. the seeds); an interval is *called* 95 % only when n >= 10
  (:func:`interval_label`);
* the **Wilcoxon signed-rank** test (two-sided; the primary p-value), the paired t-test,
  Welch's t-test and the Mann–Whitney U test (two-sided) beside it;
* **Cliff's δ**, :math:`P(a > b) - P(a < b)` over all pairs of one run of each arm;
* for steps to solved, the values are **censored** at the run length C shared by the
  comparison (:func:`censor`): a run that never solved counts as C, so it ranks after
  every solved run; the fraction of seeds solved is compared by the **exact McNemar**
  test (a two-sided binomial test on the discordant seeds);
* the **s.d. ratio** :math:`{\rm sd}(a) / {\rm sd}(b)` across seeds with a paired BCa
  interval (stability);
* **Holm**'s step-down adjustment of a family of p-values (:func:`holm`);
* the **verdict rule** (:func:`verdict`): *reproduced* when the interval lies entirely on
  the paper's side of 0, *contradicted* when entirely on the other side, *inconclusive*
  otherwise, stating the smallest effect the interval rules out; two metrics that
  disagree make the claim *mixed* (:func:`combine_verdicts`).

Decision VA4 records the choices the protocol leaves open (ties and zeros, degenerate
samples, n < 10).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy import stats

__all__ = [
    "LEVEL",
    "MIN_N_95",
    "N_RESAMPLES",
    "bca_interval",
    "censor",
    "cliffs_delta",
    "combine_verdicts",
    "compare_paired",
    "holm",
    "interval_label",
    "mcnemar_exact",
    "paired_values",
    "sd_ratio",
    "verdict",
]

#: The protocol's bootstrap: 10,000 resamples, seed 0, 95 % BCa.
N_RESAMPLES = 10_000
LEVEL = 0.95
SEED = 0
#: No interval is called 95 % below this many pairs (protocol v1, "Tests").
MIN_N_95 = 10


def paired_values(
    a: Mapping[int, float], b: Mapping[int, float]
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The seeds both arms have (sorted) and the two arms' values on them, in seed order."""
    seeds = sorted(set(a) & set(b))
    return (
        seeds,
        np.array([a[s] for s in seeds], dtype=np.float64),
        np.array([b[s] for s in seeds], dtype=np.float64),
    )


def interval_label(n: int, level: float = LEVEL) -> str:
    """How an interval of ``n`` pairs may be called: ``"95% BCa"`` only when n >= 10."""
    if n >= MIN_N_95:
        return f"{level:.0%} BCa"
    return f"BCa, n = {n} < {MIN_N_95}: not a {level:.0%} interval"


def bca_interval(
    samples: Sequence[np.ndarray] | np.ndarray,
    statistic: Callable = np.mean,
    *,
    paired: bool = False,
    n_resamples: int = N_RESAMPLES,
    level: float = LEVEL,
    seed: int = SEED,
) -> tuple[float, float]:
    """BCa bootstrap interval of ``statistic`` (``scipy.stats.bootstrap``).

    ``samples`` is one array (one-sample; for paired differences pass the differences)
    or a sequence of arrays resampled together when ``paired``. ``statistic`` takes the
    sample(s) and an ``axis`` keyword. With fewer than 2 values the interval is NaN; when
    every resample gives the same value (e.g. all differences equal) the interval is that
    value at both ends, where SciPy's BCa would be undefined.
    """
    data = (np.asarray(samples, dtype=np.float64),) if _one_array(samples) else samples
    data = tuple(np.asarray(x, dtype=np.float64) for x in data)
    n = data[0].shape[0]
    if n < 2:
        return (math.nan, math.nan)
    point = float(statistic(*data, axis=-1))
    if all(np.all(x == x[0]) for x in data):
        return (point, point)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # degenerate resamples: handled below
        res = stats.bootstrap(
            data,
            statistic,
            paired=paired or len(data) > 1,
            vectorized=True,
            n_resamples=n_resamples,
            confidence_level=level,
            method="BCa",
            random_state=np.random.default_rng(seed),
        )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        # BCa undefined (a bootstrap distribution of one value, or an infinite
        # acceleration): fall back to the percentile interval of the same resamples.
        dist = np.asarray(res.bootstrap_distribution, dtype=np.float64)
        alpha = (1.0 - level) / 2.0
        lo, hi = (float(v) for v in np.nanquantile(dist, [alpha, 1.0 - alpha]))
    return (lo, hi)


def _one_array(samples: object) -> bool:
    return isinstance(samples, np.ndarray) or (
        isinstance(samples, Sequence) and (len(samples) == 0 or np.ndim(samples[0]) == 0)
    )


def cliffs_delta(a: np.ndarray, b: np.ndarray) -> float:
    """Cliff's δ = P(a > b) − P(a < b) over all pairs (one value of each arm)."""
    a = np.asarray(a, dtype=np.float64)[:, None]
    b = np.asarray(b, dtype=np.float64)[None, :]
    if a.size == 0 or b.size == 0:
        return math.nan
    return float((np.sum(a > b) - np.sum(a < b)) / (a.size * b.size))


def censor(values: Sequence[float | None], at: float) -> np.ndarray:
    """Steps (or episodes) to solved, a run that never solved (None/NaN) counted as ``at``.

    ``at`` is the censoring value shared by every run of the comparison (the run length);
    a censored run then ranks after every solved one. A solved value above ``at`` raises.
    """
    out = np.array([math.nan if v is None else float(v) for v in values], dtype=np.float64)
    if np.any(out[~np.isnan(out)] > at):
        raise ValueError(f"a solved value exceeds the censoring value {at}")
    out[np.isnan(out)] = at
    return out


def mcnemar_exact(solved_a: Sequence[bool], solved_b: Sequence[bool]) -> dict:
    """Exact McNemar test of paired solved flags: two-sided binomial test on the seeds
    where exactly one arm solved. Returns counts and p (1 with no discordant seed)."""
    sa = np.asarray(solved_a, dtype=bool)
    sb = np.asarray(solved_b, dtype=bool)
    if sa.shape != sb.shape:
        raise ValueError("solved_a and solved_b must pair up (same length)")
    only_a = int(np.sum(sa & ~sb))
    only_b = int(np.sum(~sa & sb))
    n = only_a + only_b
    p = 1.0 if n == 0 else float(stats.binomtest(only_a, n, 0.5).pvalue)
    return {
        "solved_a": int(sa.sum()),
        "solved_b": int(sb.sum()),
        "only_a": only_a,
        "only_b": only_b,
        "n": int(sa.size),
        "p": p,
    }


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input order (NaN stays NaN)."""
    p = np.asarray(pvalues, dtype=np.float64)
    ok = np.nonzero(~np.isnan(p))[0]
    out = np.full(p.shape, math.nan)
    m = ok.size
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def _p(fn: Callable, *args, **kwargs) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            p = float(fn(*args, **kwargs).pvalue)
        except ValueError:  # e.g. Wilcoxon with every difference 0
            return 1.0
    return p if math.isfinite(p) else math.nan


def compare_paired(
    a: Mapping[int, float],
    b: Mapping[int, float],
    *,
    side: int = 1,
    n_resamples: int = N_RESAMPLES,
) -> dict:
    """Every statistic of one metric for arm ``a`` against arm ``b``, paired by seed.

    ``a`` and ``b`` map seed -> per-run value (only the seeds both have are used);
    ``side`` is the sign of the difference a − b the paper claims (+1: a larger).
    Returns a flat dict: n, means, the mean difference with its BCa interval and label,
    the four p-values, Cliff's δ and the verdict of :func:`verdict`.
    """
    seeds, x, y = paired_values(a, b)
    n = len(seeds)
    d = x - y
    row: dict = {
        "n": n,
        "seeds": " ".join(map(str, seeds)),
        "mean_a": float(x.mean()) if n else math.nan,
        "mean_b": float(y.mean()) if n else math.nan,
        "sd_a": float(x.std(ddof=1)) if n > 1 else math.nan,
        "sd_b": float(y.std(ddof=1)) if n > 1 else math.nan,
        "difference": float(d.mean()) if n else math.nan,
    }
    lo, hi = bca_interval(d, n_resamples=n_resamples) if n >= 2 else (math.nan, math.nan)
    row.update(ci_low=lo, ci_high=hi, ci=interval_label(n))
    if n >= 2:
        row["wilcoxon_p"] = 1.0 if np.all(d == 0) else _p(stats.wilcoxon, x, y)
        row["paired_t_p"] = 1.0 if np.all(d == 0) else _p(stats.ttest_rel, x, y)
        row["welch_p"] = _p(stats.ttest_ind, x, y, equal_var=False)
        row["mannwhitney_p"] = _p(stats.mannwhitneyu, x, y, alternative="two-sided")
    else:
        row.update(wilcoxon_p=math.nan, paired_t_p=math.nan, welch_p=math.nan)
        row["mannwhitney_p"] = math.nan
    row["cliffs_delta"] = cliffs_delta(x, y)
    row["verdict"] = verdict(lo, hi, side=side, n=n)
    return row


def sd_ratio(
    a: Mapping[int, float], b: Mapping[int, float], *, n_resamples: int = N_RESAMPLES
) -> dict:
    """s.d.(a) / s.d.(b) across the shared seeds, with a paired BCa interval."""
    seeds, x, y = paired_values(a, b)
    n = len(seeds)
    if n < 3 or np.std(y, ddof=1) == 0:
        return {"n": n, "sd_ratio": math.nan, "ci_low": math.nan, "ci_high": math.nan,
                "ci": interval_label(n)}  # fmt: skip

    def ratio(u: np.ndarray, v: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.std(u, ddof=1, axis=axis) / np.std(v, ddof=1, axis=axis)

    lo, hi = bca_interval((x, y), ratio, paired=True, n_resamples=n_resamples)
    return {
        "n": n,
        "sd_ratio": float(ratio(x, y)),
        "ci_low": lo,
        "ci_high": hi,
        "ci": interval_label(n),
    }


def verdict(low: float, high: float, *, side: int = 1, n: int | None = None) -> str:
    """The pre-registered rule on the interval [low, high] of the difference a − b.

    ``side`` = +1 when the paper claims a − b > 0, −1 when it claims < 0. Returns
    ``"reproduced"``, ``"contradicted"`` or ``"inconclusive (...)"`` naming the smallest
    effect in the paper's direction that the interval rules out; with ``n`` < 10, no
    verdict (``"no verdict (n = k < 10)"``), since the interval is not a 95 % one.
    """
    if side not in (1, -1):
        raise ValueError(f"side must be +1 or -1, got {side!r}")
    if n is not None and n < MIN_N_95:
        return f"no verdict (n = {n} < {MIN_N_95})"
    if not (math.isfinite(low) and math.isfinite(high)):
        return "no verdict (no interval)"
    lo, hi = (low, high) if side == 1 else (-high, -low)  # the paper's direction is +
    if lo > 0:
        return "reproduced"
    if hi < 0:
        return "contradicted"
    if lo == hi == 0:
        return "inconclusive (every paired difference is 0)"
    return f"inconclusive (rules out an effect beyond {hi + 0.0:+.4g} in the paper's direction)"


def combine_verdicts(primary: str, secondary: str) -> str:
    """The claim's verdict from its two metrics: the common word, else ``"mixed"``."""
    first, second = primary.split(" (")[0], secondary.split(" (")[0]
    return first if first == second else "mixed"
