r"""Memory accounting of PER and PER + CLA (Eq. (10), Table I).

The paper counts memory in 8-byte *double-precision words*. One record is a
transition :math:`(s, a, r, s')` without a done flag (Sec. III-B):

.. math::  W = 2\,d_{obs} + d_{act} + 1,

which is 10 words for Inverted Pendulum (:math:`d_{obs} = 4`, :math:`d_{act} = 1`) and
24 for Inverted Double Pendulum (:math:`d_{obs} = 11`). A PER buffer of :math:`M`
records takes :math:`M W` words. PER + CLA with :math:`N` records and :math:`S`
segments adds (Eq. (10), whose printed form is garbled; this is the reading that
reproduces the paper's 134 KB)

.. math::  N_{Extra} = \underbrace{S \cdot \frac{\lceil \log_2 N \rceil}{64}}_{\text{pointers}}
           + \underbrace{N}_{\text{lists}} + \underbrace{S}_{\text{boundaries}}

words: :math:`S` segment pointers of :math:`\lceil \log_2 N \rceil` bits each, the lists
(one address per slot, all lists together hold the N addresses) and the :math:`S`
lower boundaries :math:`LB_s`. The paper's figures for IDP: PER with :math:`M = 10000`
takes :math:`10000 \cdot 24 \cdot 8 = 1{,}920{,}000` B (1,920 KB); PER + CLA with
:math:`N = 669`, :math:`S = 16` takes :math:`669 \cdot 24 \cdot 8 = 128{,}448` B of
records and :math:`(16 \cdot 10/64 + 669 + 16) \cdot 8 = 5{,}500` B extra, 133,948 B
(≈ 134 KB). Table I sets :math:`M` of equal memory beside :math:`N + N_{Extra}`.

This accounting describes the algorithm, not this program. ``memory_report`` also
gives, separately, the bytes refcla really allocates for such a buffer (``nbytes``: the
float64 or float32 arrays, the done flags, the priorities, the sum and min trees, and
for CLA its lists and work arrays), which are larger.

Everything here is arithmetic: the module imports neither NumPy nor Numba, builds no
buffer, and answers at once for any capacity (``10**12`` included). The allocated bytes
follow the array shapes of ``PrioritizedReplay``, ``ClassifiedReplay`` and
``LifetimeTracker`` (``allocated_bytes``); a test builds those buffers and checks that
the two agree.
"""

from __future__ import annotations

import json
import math

from refcla.checks import check_choice, check_dtype, check_int
from refcla.envs.tasks import TASKS
from refcla.replay.config import WEIGHT_NORMS, ReplayConfig, n_fresh

__all__ = [
    "SCHEME_NAMES",
    "TASK_SHAPES",
    "WORD_BYTES",
    "allocated_bytes",
    "record_words",
    "extra_words",
    "equal_memory_capacity",
    "memory_report",
    "format_report",
]

#: Observation and action sizes (obs_dim, act_dim) of the tasks (``refcla.envs.tasks``).
TASK_SHAPES: dict[str, tuple[int, int]] = {
    name: (task.obs_dim, task.act_dim) for name, task in TASKS.items()
}

#: Bytes per double-precision word.
WORD_BYTES = 8

#: The scheme names of ``refcla.replay.schemes.SCHEMES`` (a copy, so that this module does not
#: import the buffers; a test keeps the two equal).
SCHEME_NAMES = ("uniform", "per", "per+cla", "per+smallest")

#: The replay defaults (S, φ) come from ``ReplayConfig``.
_DEFAULTS = ReplayConfig()
_ITEMSIZE = {"float64": 8, "float32": 4}


def _check_task(task: object) -> tuple[int, int]:
    if task not in TASK_SHAPES:
        raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(TASK_SHAPES)}")
    return TASK_SHAPES[task]  # type: ignore[index]


def _check_scheme(scheme: object) -> str:
    return check_choice(scheme, "scheme", SCHEME_NAMES)


def record_words(obs_dim: int, act_dim: int) -> int:
    """Words per record (s, a, r, s'), without a done flag: ``2 obs_dim + act_dim + 1``."""
    return 2 * check_int(obs_dim, "obs_dim", 1) + check_int(act_dim, "act_dim", 1) + 1


def _check_boundaries(boundaries: object) -> bool:
    if not isinstance(boundaries, bool):
        raise TypeError(f"boundaries must be a bool, got {type(boundaries).__name__}")
    return boundaries


def extra_words(capacity: int, n_segments: int, boundaries: bool = True) -> dict[str, float]:
    """Eq. (10): the CLA overhead N_Extra in words, by part.

    ``pointers`` = S·⌈log2 N⌉/64, ``lists`` = N, ``boundaries`` = S, and ``total``.
    ``boundaries=False`` leaves out the S lower boundaries (``boundaries`` = 0): the
    other reading of the garbled Eq. (10), which gives 133,820 B, also ≈ 134 KB, for
    IDP at N = 669 (the ``eq10`` convention of the cross-check kit, decision CV5).
    """
    N = check_int(capacity, "capacity", 1)
    S = check_int(n_segments, "n_segments", 1)
    with_lb = _check_boundaries(boundaries)
    bits = (N - 1).bit_length()  # ceil(log2 N), exact for every N >= 1
    pointers = S * bits / 64
    lb = float(S) if with_lb else 0.0
    return {
        "pointers": pointers,
        "lists": float(N),
        "boundaries": lb,
        "total": pointers + N + (S if with_lb else 0),
    }


def equal_memory_capacity(
    task: str, capacity: int, n_segments: int = _DEFAULTS.n_segments, boundaries: bool = True
) -> int:
    """Table I: the PER capacity M whose memory equals PER + CLA at capacity N.

    M = (N·W + N_Extra) / W rounded to the nearest record (halves up); ``boundaries``
    as for :func:`extra_words`.
    """
    obs_dim, act_dim = _check_task(task)
    W = record_words(obs_dim, act_dim)
    total = capacity * W + extra_words(capacity, n_segments, boundaries)["total"]
    return int(math.floor(total / W + 0.5))


def _tree_leaves(capacity: int) -> int:
    """``refcla.replay.sumtree.tree_size``: the smallest power of two ``>= capacity``."""
    return 1 << (capacity - 1).bit_length()


def allocated_bytes(
    scheme: str,
    capacity: int,
    obs_dim: int,
    act_dim: int,
    n_segments: int = _DEFAULTS.n_segments,
    phi: float = _DEFAULTS.phi,
    dtype: object = "float64",
    weight_norm: str = _DEFAULTS.weight_norm,
) -> dict[str, int]:
    """Bytes of the buffer ``make_replay`` builds, computed from its array shapes.

    Returns ``nbytes`` (the buffer's ``nbytes``: for PER the storage arrays in ``dtype``,
    the done flags, the float64 priorities, the sum tree and, for ``per+smallest`` or
    ``weight_norm="global"``, the min tree, each of ``2 T`` float64 nodes with ``T`` the
    smallest power of two ``>= N``; for ``per+cla`` also the S-long LB, lengths, starts
    and pointers, the N-long lists, segment map and occupant scratch, the n-long rank table with
    ``n = max(1, floor(phi N + 0.5))``, the 8 x 64 result block and the 4 tallies, all
    8-byte) and ``lifetime_nbytes`` (the ``LifetimeTracker``: two int64 per slot and the
    4 x 64 record table, plus its 8-byte counter). Nothing is allocated.
    """
    _check_scheme(scheme)
    N = check_int(capacity, "capacity", 1)
    obs = check_int(obs_dim, "obs_dim", 1)
    act = check_int(act_dim, "act_dim", 1)
    S = check_int(n_segments, "n_segments", 1)
    d = _ITEMSIZE[check_dtype(dtype)]
    T = _tree_leaves(N)
    check_choice(weight_norm, "weight_norm", WEIGHT_NORMS)
    # The min tree: for "smallest" replacement and for global IS normalisation.
    trees = 2 if scheme == "per+smallest" or weight_norm == "global" else 1
    nbytes = N * (2 * obs + act + 1) * d + N + 8 * N + trees * 16 * T
    if scheme == "per+cla":
        n = n_fresh(N, phi)
        nbytes += 8 * (4 * S + 3 * N + n + 8 * 64 + 4)
    return {"nbytes": nbytes, "lifetime_nbytes": 16 * N + 4 * 64 * 8 + 8}


def _table_one(scheme: str, N: int, phi: float, extra_records: float) -> dict:
    """Table I per N steps: memory in transitions, inferences, sorted and listed elements."""
    if scheme == "per+cla":
        n = n_fresh(N, phi)
        return {
            "period_steps": N,
            "memory_transitions": N + extra_records,
            "inferences": N + n,
            "sorted_elements": n,
            "listed_elements": N,
        }
    return {
        "period_steps": N,
        "memory_transitions": float(N),
        "inferences": N,
        "sorted_elements": N if scheme != "uniform" else 0,
        "listed_elements": 0,
    }


def memory_report(
    task: str,
    scheme: str,
    capacity: int,
    n_segments: int = _DEFAULTS.n_segments,
    phi: float = _DEFAULTS.phi,
    dtype: object = "float64",
    boundaries: bool = True,
) -> dict:
    """Eq. (10) and Table I for one buffer, and the bytes refcla allocates for it.

    Parameters
    ----------
    task:
        A key of ``TASK_SHAPES``.
    scheme:
        ``uniform``, ``per``, ``per+cla`` or ``per+smallest``. Only ``per+cla`` has an
        N_Extra; the others count records only (the paper counts no sum tree).
    capacity:
        N (or M for PER), ``>= 1``.
    n_segments:
        S, ``>= 1`` (used by ``per+cla``).
    phi:
        φ in (0, 1] for the Table I per-N-steps costs of ``per+cla``.
    dtype:
        Storage dtype of the buffer whose real ``nbytes`` is reported: ``np.float64``
        or ``np.float32`` (or their names).
    boundaries:
        Count the S lower boundaries in N_Extra (default, decision C16); ``False`` is
        the reading of Eq. (10) without them (:func:`extra_words`). The allocated bytes
        do not depend on it.

    Returns
    -------
    dict
        ``paper``: record words, N_Extra by part, total words, bytes and KB
        (1 KB = 1000 B, as in the paper), the PER capacity M of equal memory and the
        Table I rows; ``allocated``: ``nbytes`` of the buffer refcla builds (without
        the lifetime diagnostics) and ``lifetime_nbytes`` of its lifetime tracker,
        computed by ``allocated_bytes`` (no buffer is built).
    """
    obs_dim, act_dim = _check_task(task)
    _check_scheme(scheme)
    N = check_int(capacity, "capacity", 1)
    S = check_int(n_segments, "n_segments", 1)
    phi = ReplayConfig(phi=phi).phi  # the one φ check
    W = record_words(obs_dim, act_dim)
    with_lb = _check_boundaries(boundaries)
    cla = scheme == "per+cla"
    if cla:
        extra = extra_words(N, S, with_lb)
    else:
        extra = {"pointers": 0.0, "lists": 0.0, "boundaries": 0.0, "total": 0.0}
    records_words = N * W
    total_words = records_words + extra["total"]
    total_bytes = total_words * WORD_BYTES
    M = int(math.floor(total_words / W + 0.5))
    table = _table_one(scheme, N, phi, extra["total"] / W)
    dtype_name = check_dtype(dtype)
    allocated = allocated_bytes(scheme, N, obs_dim, act_dim, S, float(phi), dtype_name)
    return {
        "task": task,
        "scheme": scheme,
        "capacity": N,
        "n_segments": S if cla else None,
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "paper": {
            "word_bytes": WORD_BYTES,
            "record_words": W,
            "records_words": records_words,
            "extra_words": extra,
            "total_words": total_words,
            "total_bytes": total_bytes,
            "total_kb": total_bytes / 1000.0,
            "per_equal_memory_capacity": M,
            "table_I": table,
        },
        "allocated": {"dtype": dtype_name, **allocated},
    }


def _num(x: float) -> str:
    if float(x).is_integer():
        return f"{int(x):,}"
    return f"{x:,.2f}".rstrip("0")


def format_report(report: dict, as_json: bool = False) -> str:
    """Render ``memory_report``'s result as a text table, or as JSON (``as_json``)."""
    if as_json:
        return json.dumps(report, indent=2, sort_keys=False)
    p = report["paper"]
    e = p["extra_words"]
    a = report["allocated"]
    t = p["table_I"]
    N = report["capacity"]
    wb = p["word_bytes"]
    head = f"{report['task']}, scheme {report['scheme']}, capacity {N:,}"
    if report["n_segments"] is not None:
        head += f", S = {report['n_segments']}"
    rows = [
        ("record (s, a, r, s'), words", p["record_words"], p["record_words"] * wb),
        ("records, N x record", p["records_words"], p["records_words"] * wb),
        ("N_Extra: pointers S*ceil(log2 N)/64", e["pointers"], e["pointers"] * wb),
        ("N_Extra: lists N", e["lists"], e["lists"] * wb),
        ("N_Extra: boundaries S", e["boundaries"], e["boundaries"] * wb),
        ("N_Extra: total", e["total"], e["total"] * wb),
        ("total", p["total_words"], p["total_bytes"]),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [
        head,
        "",
        "Paper accounting (Eq. (10), Table I; 8-byte double words)",
        f"  {'':<{width}}  {'words':>12}  {'bytes':>12}",
    ]
    for label, words, nbytes in rows:
        lines.append(f"  {label:<{width}}  {_num(words):>12}  {_num(nbytes):>12}")
    lines += [
        f"  total: {_num(p['total_bytes'])} B = {p['total_kb']:,.3f} KB (1 KB = 1000 B)",
        f"  PER capacity M of equal memory: {p['per_equal_memory_capacity']:,}",
        "",
        f"Table I, per {t['period_steps']:,} steps",
        f"  memory size (transitions)  {_num(round(t['memory_transitions'], 3))}",
        f"  inferences                 {t['inferences']:,}",
        f"  sorted elements            {t['sorted_elements']:,}",
        f"  listed elements            {t['listed_elements']:,}",
        "",
        f"Allocated by refcla ({a['dtype']} storage; not the paper's accounting)",
        f"  buffer nbytes              {a['nbytes']:,} B",
        f"  lifetime diagnostics       {a['lifetime_nbytes']:,} B",
    ]
    return "\n".join(lines)
