r"""Protocol v1's claims table: every claim of the paper, its numbers and its verdict.

Reads the CSVs the figure scripts write into ``validation/figures/`` (``$REFCLA_FIGURES``
or ``--figures``), finished or half done, and builds one row per claim, mechanically, so
that each verdict follows from the pre-registered rule (``docs/validation.md``, protocol
v1, v1.1, v1.2) and the documents never drift from the numbers:

==========================  ================================  ==========================
claim (per task)            input                             verdict
==========================  ================================  ==========================
Fig. 6: PER+CLA vs PER at   ``fig6_v1_comparisons.csv``,      steps to solved first, the
equal memory, vs PER at     ``fig6_v1_summary.csv``           run-mean evaluation return
M = 10000, vs per+smallest                                    second (``combine_verdicts``)
"more stable" (equal mem.)  ``fig6_v1_comparisons.csv``       s.d. ratio, then drops (VC3)
"shorter training period"   ``fig6_v1_comparisons.csv``       steps, then episodes (VC4)
Fig. 7: 12 points           ``fig7_v1_comparisons.csv``       every point reproduced (VC5)
correlation reduced         ``claims_v1_correlation.csv``     autocorrelation, side −1
stale boundaries (per φ)    ``claims_v1_stale.csv``           measured, no rule
frozen region               ``claims_v1_frozen.csv``          f = 1: pass / fail; measured
the IP question (per        ``ip_v1_sensitivity.csv``         no verdict (n = 5, v1.1
factor)                                                       item 7); sign vs baseline
precision (V30)             ``precision_v1.csv``              the rule's decision
==========================  ================================  ==========================

Each verdict is recomputed from the CSV's own interval and n with ``stats.verdict`` (a
CSV whose stored verdict differs was written under another rule: the script stops and
names the command that rewrites it). Below n = 10 no interval is called 95 % and the
verdict is "no verdict (n = k < 10)"; every row states its n against the protocol's
target. A missing input gives its rows the status "not run" and the command that
produces it.

Outputs (in the figures folder): ``claims_v1.csv`` (one row per claim, machine-readable),
``claims_v1.md`` (claim | protocol and n | paper's metric | evaluation metric | verdict)
and ``claims_v1_short.md`` (claim | measured | verdict, for the README). ``--write-into
FILE ...`` replaces, in each file, the text between the lines ``<!-- claims-v1:begin -->``
and ``<!-- claims-v1:end -->`` with the full table and between ``<!--
claims-v1-short:begin -->`` and ``<!-- claims-v1-short:end -->`` with the short one; a
file with neither pair, or with a marker missing, repeated or out of order, is an error
and no file is changed.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import stats
from _common import FIGURES, read_csv, write_csv
from comparisons import FIG7_PRIMARY, PRIMARY, SECONDARY
from precision import decide as precision_decide
from precision import overall as precision_overall

NAME = "claims_v1"

#: The protocol's targets (docs/validation.md; the committed v1 specs, which a test checks).
FIG6_SEEDS = 30
FIG7_SEEDS = 10
FIG7_POINTS = 12  # 4 sizes x 3 phi per task
BUFFER_SEEDS = 10  # correlation and stale boundaries
FROZEN_SEEDS = 5
IP_SEEDS = 5
PRECISION_SEEDS = 10
STALE_SIZES = (669, 2000, 10000)
PHIS = (1.0, 0.5, 0.25)
FROZEN_FRACTIONS = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
#: The IP study's factors (``v1_ip_sensitivity.toml``), in report order.
IP_FACTORS = ("baseline", "ou_sigma", "stop_at_target", "tanh_c", "N", "bootstrap_truncation")

#: The IP study's outcome metrics read for a change of sign (decision VC6).
IP_METRICS = {
    "run_mean_eval": "run-mean evaluation return",
    "mean_train_return_1E": "training return 1…E",
    "steps_to_solved": "steps to solved",
}

TASKS = {"inverted_pendulum": "IP", "inverted_double_pendulum": "IDP"}

#: The command that writes each input (after its sweep; validation/README.md).
COMMANDS = {
    "fig6": "python validation/fig6_learning.py",
    "fig7": "python validation/fig7_buffer_size.py",
    "buffer": "python validation/claims_buffer.py",
    "ip": "python validation/ip_sensitivity.py",
    "precision": "python validation/precision.py",
}
FILES = {
    "fig6": "fig6_v1_comparisons.csv",
    "fig6_summary": "fig6_v1_summary.csv",
    "fig7": "fig7_v1_comparisons.csv",
    "correlation": "claims_v1_correlation.csv",
    "stale": "claims_v1_stale.csv",
    "frozen": "claims_v1_frozen.csv",
    "ip": "ip_v1_sensitivity.csv",
    "precision": "precision_v1.csv",
}

MARKERS = {
    "full": ("<!-- claims-v1:begin -->", "<!-- claims-v1:end -->"),
    "short": ("<!-- claims-v1-short:begin -->", "<!-- claims-v1-short:end -->"),
}

#: Columns of ``claims_v1.csv``.
COLUMNS = [
    "id",
    "claim",
    "paper",
    "task",
    "comparison",
    "status",
    "n",
    "n_target",
    "progress",
    "protocol",
    "paper_metric",
    "evaluation_metric",
    "primary_metric",
    "primary_difference",
    "primary_ci_low",
    "primary_ci_high",
    "primary_p",
    "primary_holm_p",
    "primary_verdict",
    "secondary_metric",
    "secondary_difference",
    "secondary_ci_low",
    "secondary_ci_high",
    "secondary_p",
    "secondary_holm_p",
    "secondary_verdict",
    "mcnemar_p",
    "verdict",
    "measured",
    "input",
    "command",
    "note",
]

MINUS = "\u2212"


class StaleInput(ValueError):
    """A CSV whose stored verdict is not the rule's verdict on its own numbers."""


# ------------------------------------------------------------------------ formatting


def _read_input(figures: Path, name: str) -> list[dict] | None:
    """The rows of the figure CSV ``FILES[name]`` in ``figures``; ``None`` when missing."""
    path = figures / FILES[name]
    return read_csv(path) if path.exists() else None


def _float(v: object) -> float:
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _int(v: object) -> int:
    x = _float(v)
    return int(x) if math.isfinite(x) else 0


def decimals(*values: float) -> int:
    """Decimals for numbers shown together: 1 from 10 up, else about 3 significant digits."""
    finite = [abs(v) for v in values if math.isfinite(v)]
    scale = max(finite, default=0.0)
    if scale == 0.0 or scale >= 10:
        return 1
    return min(6, max(1, 2 - math.floor(math.log10(scale))))


def number(x: float, places: int | None = None, *, signed: bool = False) -> str:
    """``x`` with thousands separators, a true minus sign, ``+`` when ``signed``."""
    if not math.isfinite(x):
        return "n/a"
    places = decimals(x) if places is None else places
    text = f"{abs(x):,.{places}f}"
    if float(text.replace(",", "")) == 0.0:
        return text
    if x < 0:
        return MINUS + text
    return "+" + text if signed else text


def effect(d: float, lo: float, hi: float) -> str:
    """``+751.4 [+426.2, +1,549.4]`` (the point alone when there is no interval)."""
    places = decimals(d, lo, hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{number(d, places, signed=True)} (no interval)"
    return (
        f"{number(d, places, signed=True)} "
        f"[{number(lo, places, signed=True)}, {number(hi, places, signed=True)}]"
    )


def pvalue(p: float) -> str:
    """A p-value to 2 significant digits (2 decimals from 0.1 up; ``< 0.001`` below)."""
    if not math.isfinite(p):
        return "n/a"
    if p < 0.001:
        return "< 0.001"
    if p < 0.1:
        return f"{p:.2g}"
    return f"{p:.2f}"


def _progress(n: int, target: int, unit: str = "seeds") -> str:
    return f"{n} of {target} {unit}"


def _status(n: int, target: int) -> str:
    if n <= 0:
        return "not run"
    return "complete" if n >= target else "in progress"


def _word(v: str) -> str:
    return v.split(" (")[0]


# ------------------------------------------------------------------------ the rule


def rule(row: dict, side: int | None = None, *, source: str, command: str) -> str:
    """The rule's verdict on a CSV row's interval and n; the row's stored verdict must
    agree (else :class:`StaleInput`, naming ``command``)."""
    side = int(_float(row.get("side"))) if side is None else side
    n = _int(row.get("n"))
    got = stats.verdict(_float(row.get("ci_low")), _float(row.get("ci_high")), side=side, n=n)
    stored = row.get("verdict", "")
    if stored and stored != got:
        raise StaleInput(
            f"{source}: the stored verdict {stored!r} ({row.get('metric', '')}, n = {n}) is not "
            f"the rule's {got!r} on its own interval; the CSV predates the current rule: "
            f"re-run `{command}`"
        )
    return got


def claim_verdict(primary: str, secondary: str, n: int) -> str:
    """The claim's verdict from its two metrics (``stats.combine_verdicts``); at n < 10
    ``no verdict (n = k < 10)``."""
    if n < stats.MIN_N_95:
        return f"no verdict (n = {n} < {stats.MIN_N_95})"
    return stats.combine_verdicts(primary, secondary)


def ratio_verdict(row: dict) -> str:
    """The rule on an s.d. ratio (decision VC3): the paper's side is a ratio below 1, so
    the interval of ratio − 1 is read with side −1."""
    n = _int(row.get("n"))
    lo, hi = _float(row.get("ci_low")), _float(row.get("ci_high"))
    return stats.verdict(lo - 1.0, hi - 1.0, side=-1, n=n)


def interval(n: int) -> str:
    """``95% BCa interval``, or below n = 10 ``BCa, n = k < 10: not a 95% interval``."""
    label = stats.interval_label(n)
    return label if label.endswith("interval") else f"{label} interval"


def _protocol(n: int, target: int, extra: str = "") -> str:
    text = f"paired by seed, n = {_progress(n, target)}; {interval(n)}"
    return f"{text}; {extra}" if extra else text


def _not_run(base: dict, source: str, key: str, why: str = "") -> dict:
    return dict(
        base,
        status="not run",
        n=0,
        progress=_progress(0, base.get("n_target", 0)),
        verdict="not run",
        input=source,
        command=COMMANDS[key],
        note=why or f"{source} not found: run the sweep, then `{COMMANDS[key]}`",
        measured=f"not run (`{COMMANDS[key]}`)",
    )


# ------------------------------------------------------------------------ Fig. 6

FIG6_CLAIMS = {
    "equal": (
        "PER+CLA learns faster than PER at equal memory M = N + N_Extra",
        "Sec. IV, Fig. 6: accelerates learning compared to PER only given the similar memory",
    ),
    "m10000": (
        "PER+CLA at N learns faster than PER at M = 10000 (about 10x less memory)",
        "Abstract; Sec. IV, Fig. 6 (M10000 = 1920 KB against 134 KB)",
    ),
    "smallest": (
        "the classification matters: PER+CLA learns faster than per+smallest",
        "Sec. IV, Fig. 6: the smallest-TD-error scheme, to show the effectiveness of the"
        " classification",
    ),
}


def _role(label: str, arms: dict[str, dict]) -> str:
    """Which Fig. 6 comparison an arm stands for (from the summary; the label otherwise)."""
    info = arms.get(label)
    if info:
        if info.get("scheme") == "per+smallest":
            return "smallest"
        if info.get("scheme") == "per":
            return "m10000" if _int(info.get("capacity")) == 10000 else "equal"
        return "other"
    low = label.lower()
    if "smallest" in low:
        return "smallest"
    if "m=10000" in low.replace(" ", ""):
        return "m10000"
    return "equal" if "equal" in low else "other"


def _steps_text(by: dict) -> str:
    s, fs = by.get(PRIMARY, {}), by.get("fraction_solved", {})
    return (
        f"steps to solved ({s.get('note', '')}): solved "
        f"{_solved(fs.get('note', ''))} (McNemar p = {pvalue(_float(fs.get('mcnemar_p')))}); "
        f"difference {effect(*_ci(s))}, Wilcoxon p = {pvalue(_float(s.get('wilcoxon_p')))}, "
        f"Holm p = {pvalue(_float(s.get('holm_wilcoxon_p')))}"
    )


def _solved(note: str) -> str:
    """``solved a 4/10, b 0/10`` (comparisons.py) as ``PER+CLA 4/10, the other arm 0/10``."""
    m = re.fullmatch(r"solved a (\d+/\d+), b (\d+/\d+)", note.strip())
    return f"PER+CLA {m[1]}, the other arm {m[2]}" if m else "n/a"


def _eval_text(r: dict, what: str = "run-mean evaluation return") -> str:
    return (
        f"{what} {number(_float(r.get('mean_a')))} vs {number(_float(r.get('mean_b')))}: "
        f"{effect(*_ci(r))}, Wilcoxon p = {pvalue(_float(r.get('wilcoxon_p')))}"
        + (
            f", Holm p = {pvalue(_float(r['holm_wilcoxon_p']))}"
            if r.get("holm_wilcoxon_p", "") != ""
            else ""
        )
    )


def _ci(r: dict) -> tuple[float, float, float]:
    return _float(r.get("difference")), _float(r.get("ci_low")), _float(r.get("ci_high"))


def _numbers(prefix: str, metric: str, r: dict, verdict: str, p_key: str = "wilcoxon_p") -> dict:
    d, lo, hi = _ci(r)
    return {
        f"{prefix}_metric": metric,
        f"{prefix}_difference": d,
        f"{prefix}_ci_low": lo,
        f"{prefix}_ci_high": hi,
        f"{prefix}_p": _float(r.get(p_key)),
        f"{prefix}_holm_p": _float(r.get("holm_wilcoxon_p")),
        f"{prefix}_verdict": verdict,
    }


def fig6_rows(figures: Path) -> list[dict]:
    """Fig. 6 per task: the three comparisons, "more stable" and "shorter training"."""
    source = FILES["fig6"]
    rows = _read_input(figures, "fig6")
    summary = _read_input(figures, "fig6_summary") or []
    out = []
    for task, short in TASKS.items():
        groups: dict[str, dict[str, dict]] = {}
        for r in rows or []:
            if r["task"] == task:
                groups.setdefault(r["versus"], {})[r["metric"]] = r
                groups[r["versus"]]["_arm"] = {"arm": r["arm"]}
        arms = {s["label"]: s for s in summary if s["task"] == task}
        by_role = {_role(v, arms): (v, g) for v, g in groups.items()}
        for role, (claim, paper) in FIG6_CLAIMS.items():
            base = dict(id=f"fig6.{role}.{short}", claim=f"{claim} ({short})", paper=paper,
                        task=task, n_target=FIG6_SEEDS, input=source,
                        command=COMMANDS["fig6"])  # fmt: skip
            if role not in by_role:
                why = "" if rows is None else f"no {short} comparison of this arm in {source}"
                out.append(_not_run(base, source, "fig6", why))
                continue
            versus, by = by_role[role]
            out.append(_fig6_claim(base, versus, by))
        # "More stable" and "shorter training period": PER+CLA against PER at equal memory.
        for kind in ("stable", "shorter"):
            claim, paper = {
                "stable": (
                    "PER+CLA learns in a more stable way than PER at equal memory",
                    "Sec. I, l. 24; Sec. IV (conclusion: stabilizing the training)",
                ),
                "shorter": (
                    "PER+CLA learns within a shorter training period than PER at equal memory",
                    "Sec. I, l. 24",
                ),
            }[kind]
            base = dict(id=f"{kind}.{short}", claim=f"{claim} ({short})", paper=paper,
                        task=task, n_target=FIG6_SEEDS, input=source,
                        command=COMMANDS["fig6"])  # fmt: skip
            if "equal" not in by_role:
                why = "" if rows is None else f"no {short} equal-memory comparison in {source}"
                out.append(_not_run(base, source, "fig6", why))
                continue
            versus, by = by_role["equal"]
            make = _stable if kind == "stable" else _shorter
            out.append(make(base, versus, by))
    return out


def _check(by: dict, metric: str, command: str, source: str) -> str:
    if metric not in by:
        raise StaleInput(f"{source}: no {metric!r} row; re-run `{command}`")
    return rule(by[metric], source=source, command=command)


def _fig6_claim(base: dict, versus: str, by: dict) -> dict:
    src, cmd = FILES["fig6"], COMMANDS["fig6"]
    first = _check(by, PRIMARY, cmd, src)
    second = _check(by, SECONDARY, cmd, src)
    n = _int(by[PRIMARY]["n"])
    verdict = claim_verdict(first, second, n)
    _stored_claim(by, first, second, src, cmd)
    arm = by["_arm"]["arm"]
    return dict(
        base,
        comparison=f"{arm} vs {versus}",
        status=_status(n, FIG6_SEEDS),
        n=n,
        progress=_progress(n, FIG6_SEEDS),
        protocol=_protocol(n, FIG6_SEEDS, "Wilcoxon with Holm over the task's 3 comparisons"),
        paper_metric=f"{_steps_text(by)}: {first}",
        evaluation_metric=f"{_eval_text(by[SECONDARY])}: {second}",
        **_numbers("primary", PRIMARY, by[PRIMARY], first),
        **_numbers("secondary", SECONDARY, by[SECONDARY], second),
        mcnemar_p=_float(by.get("fraction_solved", {}).get("mcnemar_p")),
        verdict=verdict,
        measured=_short(
            n, FIG6_SEEDS, [("steps to solved", by[PRIMARY]), ("evaluation", by[SECONDARY])]
        ),  # fmt: skip
        note=f"PER+CLA vs {versus}; primary {PRIMARY} (side -1), second {SECONDARY}",
    )


def _stored_claim(by: dict, first: str, second: str, source: str, command: str) -> None:
    """The CSV's combined verdict row must be the rule's (from the two recomputed)."""
    stored = by.get("verdict", {}).get("verdict", "")
    if stored and stored != stats.combine_verdicts(first, second):
        raise StaleInput(
            f"{source}: the stored claim verdict {stored!r} is not the rule's "
            f"{stats.combine_verdicts(first, second)!r}; re-run `{command}`"
        )


def _short(n: int, target: int, parts: Sequence[tuple[str, dict]]) -> str:
    inner = "; ".join(f"{what} {effect(*_ci(r))}" for what, r in parts)
    return f"n = {_progress(n, target)}; {inner}"


def _stable(base: dict, versus: str, by: dict) -> dict:
    src, cmd = FILES["fig6"], COMMANDS["fig6"]
    sd = by.get("sd_ratio_run_mean_eval")
    if sd is None:
        raise StaleInput(f"{src}: no 'sd_ratio_run_mean_eval' row; re-run `{cmd}`")
    first = ratio_verdict(sd)
    second = _check(by, "drops", cmd, src)
    n = _int(sd["n"])
    d = by["drops"]
    ratio, lo, hi = _ci(sd)
    places = decimals(ratio, lo, hi)
    sd_text = (
        f"s.d. ratio of the run-mean evaluation return (PER+CLA / PER; paper: < 1) "
        f"{number(ratio, places)} [{number(lo, places)}, {number(hi, places)}]"
        f" (s.d. {number(_float(by[SECONDARY].get('sd_a')))} vs "
        f"{number(_float(by[SECONDARY].get('sd_b')))})"
    )
    drops_text = (
        f"drops per run {number(_float(d.get('mean_a')), 2)} vs "
        f"{number(_float(d.get('mean_b')), 2)}: {effect(*_ci(d))}, "
        f"Wilcoxon p = {pvalue(_float(d.get('wilcoxon_p')))}"
    )
    return dict(
        base,
        comparison=f"{by['_arm']['arm']} vs {versus}",
        status=_status(n, FIG6_SEEDS),
        n=n,
        progress=_progress(n, FIG6_SEEDS),
        protocol=_protocol(n, FIG6_SEEDS, "s.d. ratio first, drops second (VC3)"),
        paper_metric=f"{sd_text}: {first}",
        evaluation_metric=f"{drops_text}: {second}",
        **_numbers("primary", "sd_ratio_run_mean_eval", sd, first),
        **_numbers("secondary", "drops", d, second),
        verdict=claim_verdict(first, second, n),
        measured=f"n = {_progress(n, FIG6_SEEDS)}; s.d. ratio {number(ratio, places)} "
        f"[{number(lo, places)}, {number(hi, places)}]; drops {effect(*_ci(d))}",
        note="the same comparison as the Fig. 6 equal-memory row; the ratio's rule reads "
        "ratio - 1 with side -1 (VC3)",
    )


def _shorter(base: dict, versus: str, by: dict) -> dict:
    src, cmd = FILES["fig6"], COMMANDS["fig6"]
    first = _check(by, PRIMARY, cmd, src)
    second = _check(by, "episodes_to_solved", cmd, src)
    n = _int(by[PRIMARY]["n"])
    e = by["episodes_to_solved"]
    episodes = (
        f"episodes to solved ({e.get('note', '')}): {effect(*_ci(e))}, "
        f"Wilcoxon p = {pvalue(_float(e.get('wilcoxon_p')))}"
    )
    return dict(
        base,
        comparison=f"{by['_arm']['arm']} vs {versus}",
        status=_status(n, FIG6_SEEDS),
        n=n,
        progress=_progress(n, FIG6_SEEDS),
        protocol=_protocol(
            n, FIG6_SEEDS, "the Fig. 6 equal-memory comparison; steps, then episodes (VC4)"
        ),  # fmt: skip
        paper_metric=f"{_steps_text(by)}: {first}; {episodes}: {second}",
        evaluation_metric="none: the protocol names no evaluation measure of training time "
        "(the run-mean evaluation return is in the Fig. 6 equal-memory row)",
        **_numbers("primary", PRIMARY, by[PRIMARY], first),
        **_numbers("secondary", "episodes_to_solved", e, second),
        mcnemar_p=_float(by.get("fraction_solved", {}).get("mcnemar_p")),
        verdict=claim_verdict(first, second, n),
        measured=_short(n, FIG6_SEEDS, [("steps to solved", by[PRIMARY]), ("episodes", e)]),
        note="the same comparison as the Fig. 6 equal-memory row (VC4)",
    )


# ------------------------------------------------------------------------ Fig. 7


def fig7_rows(figures: Path) -> list[dict]:
    """Fig. 7 per task: the family of 12 points, summarised (decision VC5)."""
    source, cmd = FILES["fig7"], COMMANDS["fig7"]
    rows = _read_input(figures, "fig7")
    out = []
    for task, short in TASKS.items():
        base = dict(
            id=f"fig7.{short}",
            claim=f"PER+CLA beats PER at equal memory at every size and φ ({short})",
            paper="Sec. IV, Fig. 7: not only memory reduction but also expedited learning",
            task=task,
            n_target=FIG7_SEEDS,
            input=source,
            command=cmd,
        )
        points: dict[tuple[str, str], dict] = {}
        for r in rows or []:
            if r["task"] == task:
                points.setdefault((r["arm"], r["N"]), {})[r["metric"]] = r
        if not points:
            why = "" if rows is None else f"no {short} rows in {source}"
            out.append(_not_run(base, source, "fig7", why))
            continue
        per_point = []
        for (arm, size), by in sorted(points.items(), key=lambda kv: (kv[0][0], _int(kv[0][1]))):
            first = _check(by, FIG7_PRIMARY, cmd, source)
            second = _check(by, SECONDARY, cmd, source)
            _stored_claim(by, first, second, source, cmd)
            n = _int(by[FIG7_PRIMARY]["n"])
            per_point.append(
                dict(
                    arm=arm,
                    N=size,
                    n=n,
                    first=first,
                    second=second,
                    verdict=claim_verdict(first, second, n),
                    p1=by[FIG7_PRIMARY],
                    p2=by[SECONDARY],
                )  # fmt: skip
            )
        out.append(_fig7_claim(base, per_point))
    return out


def _finite_or(x: float, default: float = 2.0) -> float:
    return x if math.isfinite(x) else default


def _counts(words: Sequence[str]) -> str:
    order = ("reproduced", "contradicted", "mixed", "inconclusive", "no verdict")
    c = {w: sum(_word(v) == w for v in words) for w in order}
    return ", ".join(f"{c[w]} {w}" for w in order if c[w])


def _fig7_claim(base: dict, pts: list[dict]) -> dict:
    n_min = min(p["n"] for p in pts)
    n_max = max(p["n"] for p in pts)
    k = len(pts)
    verdicts = [p["verdict"] for p in pts]
    if k < FIG7_POINTS:
        verdict = f"no verdict ({k} of {FIG7_POINTS} points run)"
    elif n_min < stats.MIN_N_95:
        verdict = f"no verdict (n = {n_min} < {stats.MIN_N_95})"
    elif all(v == "reproduced" for v in verdicts):
        verdict = "reproduced"
    elif all(v == "contradicted" for v in verdicts):
        verdict = "contradicted"
    else:
        good = sum(v == "reproduced" for v in verdicts)
        verdict = f"not reproduced at every size and φ ({good} of {FIG7_POINTS} points)"

    def metric_text(key: str, what: str) -> str:
        words = [p["first" if key == "p1" else "second"] for p in pts]
        holm = [_float(p[key].get("holm_wilcoxon_p")) for p in pts]
        holm = [h for h in holm if math.isfinite(h)]
        best = min(range(k), key=lambda i: _finite_or(_float(pts[i][key].get("holm_wilcoxon_p"))))
        b = pts[best]
        return (
            f"{what}: {_counts(words)} of {k} points; smallest Holm p = "
            f"{pvalue(min(holm)) if holm else 'n/a'} ({b['arm']} N = {b['N']}: "
            f"{effect(*_ci(b[key]))})"
        )

    detail = "; ".join(
        f"{p['arm']} N={p['N']} n={p['n']}: {p['verdict']} ({FIG7_PRIMARY} "
        f"{effect(*_ci(p['p1']))} Holm p {pvalue(_float(p['p1'].get('holm_wilcoxon_p')))}; "
        f"{SECONDARY} {effect(*_ci(p['p2']))} Holm p "
        f"{pvalue(_float(p['p2'].get('holm_wilcoxon_p')))})"
        for p in pts
    )
    nrange = f"{n_min}" if n_min == n_max else f"{n_min}-{n_max}"
    return dict(
        base,
        comparison="PER+CLA at N (φ = 1, ½, ¼) vs PER at M = N + N_Extra, 12 points",
        status="complete" if k >= FIG7_POINTS and n_min >= FIG7_SEEDS else "in progress",
        n=n_min,
        progress=f"{k} of {FIG7_POINTS} points, n = {nrange} of {FIG7_SEEDS} seeds per point",
        protocol=(
            f"paired by seed per point, n = {nrange} of {FIG7_SEEDS} seeds, {k} of "
            f"{FIG7_POINTS} points; {stats.interval_label(n_min)}; Holm over the task's 12; "
            "reproduced only if every point is (VC5)"
        ),
        paper_metric=metric_text("p1", "training return, episodes 1…E (primary)"),
        evaluation_metric=metric_text("p2", "run-mean evaluation return"),
        primary_metric=FIG7_PRIMARY,
        primary_verdict=_counts([p["first"] for p in pts]),
        secondary_metric=SECONDARY,
        secondary_verdict=_counts([p["second"] for p in pts]),
        verdict=verdict,
        measured=f"{k} of {FIG7_POINTS} points, n = {nrange}; points: {_counts(verdicts)}",
        note=detail,
    )


# ------------------------------------------------------------------------ buffer claims


def correlation_rows(figures: Path) -> list[dict]:
    """The correlation claim: lag-1 autocorrelation (side −1), the mean age beside it."""
    source, cmd = FILES["correlation"], COMMANDS["buffer"]
    base = dict(
        id="correlation.IDP",
        claim="the correlation of the buffer's experiences is significantly reduced (IDP)",
        paper="Abstract; Sec. I (further reducing the correlation); Sec. III-B, Fig. 5",
        task="inverted_double_pendulum",
        n_target=BUFFER_SEEDS,
        input=source,
        command=cmd,
    )
    rows = _read_input(figures, "correlation")
    if rows is None:
        return [_not_run(base, source, "buffer")]
    by = {r["metric"]: r for r in rows}
    if "lag1_autocorr" not in by:
        return [_not_run(base, source, "buffer", f"no lag1_autocorr row in {source}")]
    r = by["lag1_autocorr"]
    first = rule(r, -1, source=source, command=cmd)
    n = _int(r["n"])
    age = by.get("mean_sample_age", {})
    age_text = (
        _eval_text(age, "mean age of the sampled experiences (steps; no claim of the paper)")
        if age
        else "mean age: not in the CSV"
    )
    return [
        dict(
            base,
            comparison=f"{r.get('arm', '')} vs {r.get('versus', '')}",
            status=_status(n, BUFFER_SEEDS),
            n=n,
            progress=_progress(n, BUFFER_SEEDS),
            protocol=_protocol(n, BUFFER_SEEDS, "reproduced when the interval lies below 0"),
            paper_metric=f"{_eval_text(r, 'lag-1 autocorrelation of batch states')}: {first}",
            evaluation_metric=age_text,
            **_numbers("primary", "lag1_autocorr", r, first),
            **(_numbers("secondary", "mean_sample_age", age, "") if age else {}),
            verdict=first,
            measured=_short(
                n, BUFFER_SEEDS, [("autocorrelation", r)] + ([("mean age", age)] if age else [])
            ),  # fmt: skip
            note="the mean age is reported beside the claim (the IP candidate explanation)",
        )
    ]


def stale_rows(figures: Path) -> list[dict]:
    """Stale boundaries against N, one row per φ (measured; the protocol gives no rule)."""
    source, cmd = FILES["stale"], COMMANDS["buffer"]
    rows = _read_input(figures, "stale")
    out = []
    for phi in PHIS:
        base = dict(
            id=f"stale.phi{phi:g}.IDP",
            claim=f"segment boundaries go stale as the memory grows, φ = {phi:g} (IDP)",
            paper="Sec. III-C: the boundary may become outdated when the memory size is large"
            " (the motivation of φ)",
            task="inverted_double_pendulum",
            n_target=BUFFER_SEEDS,
            input=source,
            command=cmd,
        )
        cells = {_int(r["N"]): r for r in rows or [] if math.isclose(_float(r["phi"]), phi)}
        if not cells:
            why = "" if rows is None else f"no φ = {phi:g} rows in {source}"
            out.append(_not_run(base, source, "buffer", why))
            continue

        def text(col: str, cells: dict = cells) -> str:
            parts = []
            for size in STALE_SIZES:
                c = cells.get(size)
                if c is None:
                    parts.append(f"N = {size:,}: not run")
                elif not math.isfinite(_float(c[col])):
                    parts.append(f"N = {size:,}: no segmentation (n = {c['n']})")
                else:
                    v, lo, hi = (_float(c[col + s]) for s in ("", "_ci_low", "_ci_high"))
                    p = decimals(v, lo, hi)
                    if _int(c["n"]) < 2:  # one seed: BCa gives the value at both ends
                        parts.append(f"N = {size:,}: {number(v, p)} (no interval, n = {c['n']})")
                        continue
                    parts.append(
                        f"N = {size:,}: {number(v, p)} [{number(lo, p)}, {number(hi, p)}]"
                        f" (n = {c['n']})"
                    )
            return "; ".join(parts)

        n = min((_int(c["n"]) for c in cells.values()), default=0)
        done = len([s for s in STALE_SIZES if s in cells])
        out.append(
            dict(
                base,
                comparison=f"PER+CLA, φ = {phi:g}, N ∈ {{669, 2000, 10000}}",
                status="complete"
                if done == len(STALE_SIZES) and n >= BUFFER_SEEDS
                else "in progress",  # fmt: skip
                n=n,
                progress=f"{done} of {len(STALE_SIZES)} sizes, n >= {n} of {BUFFER_SEEDS} seeds",
                protocol=f"mean over seeds of the run means, {interval(n)}",
                paper_metric="share of records classed differently by the boundaries in use "
                f"than by a fresh segmentation: {text('stale_boundaries')}",
                evaluation_metric="share misclassed by the boundaries just set from φN records"
                f": {text('stale_new')}",
                primary_metric="stale_boundaries",
                secondary_metric="stale_new",
                verdict="measured (the protocol gives no rule)",
                measured=f"φ = {phi:g}: {text('stale_boundaries')}",
                note="a measured figure, the paper's motivation for φ; no directional verdict",
            )
        )
    return out


def frozen_rows(figures: Path) -> list[dict]:
    """The frozen region: f = 1 gives plain PER's lifetimes (pass/fail), the tail per f."""
    source, cmd = FILES["frozen"], COMMANDS["buffer"]
    paper = "Sec. III-B: a frozen region of length N/5, not swapped"
    bases = [
        dict(id="frozen.f1.IDP", claim="f = 1 (F = N) is plain PER: every lifetime is N (IDP)",
             paper=paper, task="inverted_double_pendulum", n_target=FROZEN_SEEDS,
             input=source, command=cmd),
        dict(id="frozen.tail.IDP", claim="the frozen fraction f sets the lifetime tail; f = 0 "
             "lets experiences never fade (IDP)", paper=paper, task="inverted_double_pendulum",
             n_target=FROZEN_SEEDS, input=source, command=cmd),
    ]  # fmt: skip
    rows = _read_input(figures, "frozen")
    if not rows:
        why = "" if rows is None else f"no rows in {source}"
        return [_not_run(b, source, "buffer", why) for b in bases]
    by = {_float(r["f"]): r for r in rows}
    out = []
    one = by.get(1.0)
    if one is None:
        out.append(_not_run(bases[0], source, "buffer", f"no f = 1 row in {source}"))
    else:
        share = _float(one["min_fraction_equal_n"])
        n = _int(one["n"])
        ok = share == 1.0
        out.append(
            dict(
                bases[0],
                comparison="PER+CLA N = 669, f = 1",
                status=_status(n, FROZEN_SEEDS),
                n=n,
                progress=_progress(n, FROZEN_SEEDS),
                protocol=f"structural: every lifetime of every run equals N; n = "
                f"{_progress(n, FROZEN_SEEDS)}",
                paper_metric=f"smallest share of lifetimes equal to N over the runs: "
                f"{number(share, 4)}; maximum lifetime {number(_float(one['max_lifetime']), 0)}",
                evaluation_metric="run-mean evaluation return "
                f"{number(_float(one['run_mean_eval']))}",
                primary_metric="min_fraction_equal_n",
                primary_difference=share,
                verdict="pass" if ok else "fail",
                measured=f"n = {n}; share of lifetimes equal to N: {number(share, 4)}",
                note="a structural check, not a statistical one",
            )
        )
    n = min(_int(r["n"]) for r in rows)
    tail = "; ".join(
        f"f = {f:g}: p99 {number(_float(r['p99_lifetime']), 0)}, max "
        f"{number(_float(r['max_lifetime']), 0)}"
        for f, r in sorted(by.items())
    )
    ret = "; ".join(
        f"f = {f:g}: {number(_float(r['run_mean_eval']))} "
        f"[{number(_float(r['run_mean_eval_ci_low']))}, "
        f"{number(_float(r['run_mean_eval_ci_high']))}]"
        for f, r in sorted(by.items())
    )
    done = len([f for f in FROZEN_FRACTIONS if f in by])
    out.append(
        dict(
            bases[1],
            comparison="PER+CLA N = 669, f ∈ {0, 0.05, 0.1, 0.2, 0.5, 1}",
            status="complete"
            if done == len(FROZEN_FRACTIONS) and n >= FROZEN_SEEDS
            else "in progress",  # fmt: skip
            n=n,
            progress=f"{done} of {len(FROZEN_FRACTIONS)} fractions, n >= {n} of {FROZEN_SEEDS}",
            protocol=f"lifetime tail per f (mean p99, largest maximum); return with {interval(n)}",
            paper_metric=f"lifetime tail (steps): {tail}",
            evaluation_metric=f"run-mean evaluation return: {ret}",
            verdict="measured (the protocol gives no rule)",
            measured=f"n = {n} per f; {tail}",
            note="a measured figure; f = 1 is checked in the row above",
        )
    )
    return out


# ------------------------------------------------------------------------ IP question


def _factor(cell: str) -> str:
    return cell.split("=")[0]


def ip_rows(figures: Path) -> list[dict]:
    """The IP question: per factor, the mean paired PER+CLA − PER difference per level and
    whether its sign differs from the baseline's (protocol v1.1 item 7)."""
    source, cmd = FILES["ip"], COMMANDS["ip"]
    rows = _read_input(figures, "ip")
    base_of = dict(paper="docs/validation.md, protocol v1: why IP does not reproduce",
                   task="inverted_pendulum", n_target=IP_SEEDS, input=source,
                   command=cmd)  # fmt: skip
    cells: dict[str, dict[str, dict]] = {}
    for r in rows or []:
        cells.setdefault(r["cell"], {})[r["metric"]] = r
    out: list[dict] = []
    crossing: dict[str, list[str]] = {}
    for factor in IP_FACTORS:
        base = dict(base_of, id=f"ip.{factor}.IP",
                    claim=f"IP question, factor {factor}: does it move PER+CLA − PER across 0?"
                    if factor != "baseline" else "IP question: the baseline cell")  # fmt: skip
        levels = {c: m for c, m in cells.items() if _factor(c) == factor}
        if not levels:
            why = "" if rows is None else f"no {factor} cell in {source}"
            out.append(_not_run(base, source, "ip", why))
            continue

        def text(metric: str, levels: dict = levels) -> str:
            parts = []
            for c, m in levels.items():
                r = m.get(metric)
                if r is None:
                    parts.append(f"{c}: not in the CSV")
                    continue
                cross = r.get("crosses_baseline", "")
                sign = {"True": "sign differs from the baseline's",
                        "False": "same sign as the baseline"}.get(cross, "")  # fmt: skip
                parts.append(
                    f"{c}: {number(_float(r['difference']), signed=True)}"
                    f" (n = {r['n']}{', ' + sign if sign else ''})"
                )
            return "; ".join(parts)

        n = min(_int(m.get("run_mean_eval", {}).get("n")) for m in levels.values())
        for metric in IP_METRICS:
            crossing.setdefault(metric, []).extend(
                c for c, m in levels.items() if m.get(metric, {}).get("crosses_baseline") == "True"
            )
        out.append(
            dict(
                base,
                comparison="PER+CLA N = 1000 vs PER M = 1102 per cell (C cells: baseline PER)",
                status=_status(n, IP_SEEDS),
                n=n,
                progress=f"{len(levels)} cells, n >= {n} of {IP_SEEDS} seeds",
                protocol=f"mean paired difference per cell; {stats.interval_label(n)}; "
                "no verdict from a cell (v1.1 item 7)",
                paper_metric=f"training return, episodes 1…E: {text('mean_train_return_1E')}; "
                f"steps to solved: {text('steps_to_solved')}",
                evaluation_metric=f"run-mean evaluation return: {text('run_mean_eval')}",
                primary_metric="mean_train_return_1E",
                secondary_metric="run_mean_eval",
                verdict=f"no verdict (n = {n} per cell, v1.1 item 7)"
                if factor != "baseline"
                else "no verdict (the reference cell)",
                measured=f"run-mean evaluation: {text('run_mean_eval')}",
                note=f"mean sample age: {text('mean_sample_age')}",
            )
        )
    summary = dict(
        base_of,
        id="ip.summary.IP",
        claim="IP question: the factors whose change moves the difference across 0",
    )
    if rows is None:
        out.append(_not_run(summary, source, "ip"))
    else:
        crossed = "; ".join(
            f"{IP_METRICS[m]}: {', '.join(cs) if cs else 'none'}" for m, cs in crossing.items()
        )
        n_ip = min((_int(r.get("n")) for r in out if r.get("status") != "not run"), default=0)
        out.append(
            dict(
                summary,
                comparison="every cell against the baseline cell's sign",
                status=_status(n_ip, IP_SEEDS),
                n=n_ip,
                progress=f"{len(cells)} cells",
                protocol="a change of sign of the mean paired difference (v1.1 item 7); the"
                " protocol names no single metric for it (VC6)",
                paper_metric="see the factor rows",
                evaluation_metric="see the factor rows",
                verdict=f"no verdict (n = {n_ip} per cell); the sign differs from the "
                f"baseline's at {crossed}",
                measured=f"the sign differs from the baseline's at {crossed}",
                input=source,
                command=cmd,
            )
        )
    return out


# ------------------------------------------------------------------------ precision


def precision_rows(figures: Path) -> list[dict]:
    """The precision rule (V30): float32 only if indistinguishable on both tasks."""
    source, cmd = FILES["precision"], COMMANDS["precision"]
    base = dict(
        id="precision",
        claim="(refcla) the sweeps may run in float32: float32 and float64 indistinguishable",
        paper="docs/validation.md, protocol v1, Compute and precision (V30)",
        task="both",
        n_target=PRECISION_SEEDS,
        input=source,
        command=cmd,
    )
    rows = _read_input(figures, "precision")
    if not rows:
        return [_not_run(base, source, "precision", "" if rows is None else "no rows")]
    parts, decisions = [], []
    for r in rows:
        row = {k: _float(r[k]) for k in ("ci_low", "ci_high", "mean_b")}
        row["n"] = _int(r["n"])
        got = precision_decide(row)
        if r.get("decision") and r["decision"] != got:
            raise StaleInput(f"{source}: decision {r['decision']!r} is not the rule's {got!r}; "
                             f"re-run `{cmd}`")  # fmt: skip
        decisions.append(got)
        parts.append(
            f"{r['arm']}, n = {r['n']}: float32 − float64 {effect(*_ci(r))}, margin "
            f"±{number(_float(r['margin']))}, Wilcoxon p = {pvalue(_float(r['wilcoxon_p']))}: {got}"
        )
    verdict = precision_overall(decisions)
    n = min(_int(r["n"]) for r in rows)
    return [
        dict(
            base,
            comparison="float32 vs float64, IDP PER+CLA N = 669 and IP PER M = 1102",
            status=_status(n, PRECISION_SEEDS),
            n=n,
            progress=_progress(n, PRECISION_SEEDS),
            protocol=_protocol(
                n, PRECISION_SEEDS, "the interval within ±10 % of the float64 mean on both tasks"
            ),  # fmt: skip
            paper_metric="none (a refcla rule, not a claim of the paper)",
            evaluation_metric="; ".join(parts),
            verdict=verdict,
            measured="; ".join(parts),
        )
    ]


# ------------------------------------------------------------------------ tables


def build(figures: Path) -> list[dict]:
    """Every claim row, in report order."""
    return [
        *fig6_rows(figures),
        *fig7_rows(figures),
        *correlation_rows(figures),
        *stale_rows(figures),
        *frozen_rows(figures),
        *ip_rows(figures),
        *precision_rows(figures),
    ]


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _verdict_cell(r: dict) -> str:
    v = str(r.get("verdict", ""))
    sub = [x for x in (r.get("primary_verdict"), r.get("secondary_verdict")) if x]
    head = f"**{v}**"
    if r.get("status") == "not run":
        return f"{head} (`{r.get('command', '')}`)"
    return head if not sub or v.startswith("no verdict") else f"{head} ({'; '.join(sub)})"


HEADER = (
    "<!-- generated by `python validation/claims_table.py` from the figure scripts' CSVs; "
    "do not edit by hand -->"
)


def markdown(rows: list[dict]) -> str:
    """The full table: claim | protocol and n | paper's metric | evaluation metric | verdict."""
    lines = [
        HEADER,
        "",
        "| claim (paper) | protocol and n | paper's metric (or the claim's measure) "
        "| evaluation metric (or the second measure) | verdict |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        protocol = r.get("protocol") or ""
        if r.get("status") == "not run":
            protocol = f"not run: {r.get('note', '')}"
        else:
            protocol = f"{r.get('comparison', '')}; {protocol} ({r.get('status', '')})"
        lines.append(
            "| "
            + " | ".join(
                _cell(x)
                for x in (
                    f"{r['claim']} ({r['paper']})",
                    protocol,
                    r.get("paper_metric", "") or "—",
                    r.get("evaluation_metric", "") or "—",
                    _verdict_cell(r),
                )
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def markdown_short(rows: list[dict]) -> str:
    """The README's table: claim | measured | verdict."""
    lines = [HEADER, "", "| claim of the paper | measured | verdict |", "|---|---|---|"]
    for r in rows:
        lines.append(f"| {_cell(r['claim'])} | {_cell(r.get('measured', ''))} "
                     f"| {_cell(r.get('verdict', ''))} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def replace_between(text: str, begin: str, end: str, block: str) -> str:
    """``text`` with the lines between the marker lines ``begin`` and ``end`` replaced by
    ``block``; a marker missing, repeated or out of order raises ``ValueError``."""
    lines = text.splitlines(keepends=True)
    b = [i for i, line in enumerate(lines) if line.strip() == begin]
    e = [i for i, line in enumerate(lines) if line.strip() == end]
    if len(b) != 1 or len(e) != 1:
        raise ValueError(
            f"expected exactly one {begin!r} and one {end!r} line, found {len(b)} and {len(e)}"
        )
    if e[0] < b[0]:
        raise ValueError(f"{end!r} comes before {begin!r}")
    body = block if block.endswith("\n") else block + "\n"
    return "".join(lines[: b[0] + 1]) + body + "".join(lines[e[0] :])


def write_into(paths: Sequence[Path], full: str, short: str) -> list[Path]:
    """Replace the marked blocks of every file, or of none (all are checked first)."""
    new: dict[Path, str] = {}
    for path in paths:
        text = Path(path).read_text(encoding="utf-8")
        updated, found = text, []
        for kind, block in (("full", full), ("short", short)):
            begin, end = MARKERS[kind]
            if begin in text or end in text:
                try:
                    updated = replace_between(updated, begin, end, block)
                except ValueError as err:
                    raise ValueError(f"{path}: {err}") from None
                found.append(kind)
        if not found:
            raise ValueError(
                f"{path}: no {MARKERS['full'][0]!r} or {MARKERS['short'][0]!r} marker line"
            )
        new[Path(path)] = updated
    for path, text in new.items():
        tmp = path.with_name(path.name + ".claims-tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    return list(new)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--figures",
        default=None,
        help="folder of the input CSVs and of the outputs (default $REFCLA_FIGURES or "
        "validation/figures)",
    )
    ap.add_argument(
        "--write-into",
        nargs="+",
        default=[],
        metavar="FILE",
        help="replace the claims-v1 (and claims-v1-short) marked blocks of each FILE",
    )
    args = ap.parse_args(argv)
    figures = Path(args.figures) if args.figures else FIGURES
    try:
        rows = build(figures)
    except StaleInput as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    full, short = markdown(rows), markdown_short(rows)
    if args.write_into:
        try:
            written = write_into([Path(p) for p in args.write_into], full, short)
        except (OSError, ValueError) as err:
            print(f"error: {err} (no file changed)", file=sys.stderr)
            return 2
    else:
        written = []
    write_csv(figures / f"{NAME}.csv", rows, COLUMNS)
    (figures / f"{NAME}.md").write_text(full, encoding="utf-8")
    (figures / f"{NAME}_short.md").write_text(short, encoding="utf-8")
    print(f"wrote {NAME}.csv, {NAME}.md and {NAME}_short.md ({len(rows)} claims)"
          + (f"; updated {', '.join(map(str, written))}" if written else ""))  # fmt: skip
    for r in rows:
        print(f"{r['id']:<24} {r.get('status', ''):<12} n={r.get('n', '')!s:<3} {r['verdict']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
