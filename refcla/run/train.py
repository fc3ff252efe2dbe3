r"""Algorithm 1: DDPG with prioritized experience replay and the classification scheme.

One loop serves every replay scheme (``uniform``, ``per``, ``per+cla``, ``per+smallest``).
Read top to bottom, one environment step of ``Trainer._run_episode`` is Alg. 1 l. 9–23:

.. code-block:: text

    a_t = μ(s_t) + N_t                      Alg. 1 l. 9   (uniform random during warm-up)
    r_t, s_{t+1} = env.step(a_t)            Alg. 1 l. 10
    D[κ] ← (s_t, a_t, r_t, s_{t+1}), p_t = max_{i<t} p_i      Alg. 1 l. 11
    GenerateSegmentation if κ == N − 1      Alg. 1 l. 12  (per+cla only)
    sample K with P(i) = p_i^α / Σ p^α      Alg. 1 l. 14
    w_i, δ_i; critic and actor steps        Alg. 1 l. 15, 19–20
    p_i ← |δ_i| + ε; ClassificationSwap     Alg. 1 l. 16–17
    soft target updates                     Alg. 1 l. 21–23

The action rule, with :math:`\bar a` the action bound and :math:`x_t` the
Ornstein–Uhlenbeck state (Δt = 1 by default, decision T3):

.. math::  a_t = \operatorname{clip}\big(\mu(s_t) + \bar a\, x_t,\ -\bar a,\ \bar a\big),
           \qquad x_{t+1} = x_t - \theta x_t \Delta t + \sigma \sqrt{\Delta t}\, n_t,

uniform in :math:`\pm\bar a` for the first ``warmup`` steps and without noise from
``explore_until`` on (``Trainer._run_episode``). Each mini-batch uses
:math:`\beta_n = \min(1, \beta_0 + n\,\Delta\beta)` (``BetaSchedule.step`` in
``Trainer._update``). The task counts as solved at the first step where the trailing
100-episode average reaches the threshold :math:`R^*` (950 IP, 9100 IDP):

.. math::  \tfrac{1}{100}\textstyle\sum_{e=E-99}^{E} R_e \ge R^* \qquad (\texttt{Trainer.summary}).

The TD target bootstraps through time-limit truncations and not through terminations:
:math:`y = r + \gamma (1 - d)\, Q'(s', \mu'(s'))` with :math:`d = 1` only when the task
terminated (dm_env discount 0), so the 1000-step limit does not look like a failure.

Randomness is an input: a single seed feeds a :class:`numpy.random.SeedSequence`
whose children drive, each on its own stream, the training environment, the evaluation
environment, the network initialisation, the exploration noise, the replay sampling and
the warm-up actions. Checkpoints are taken at episode boundaries and hold every stream's
state, so a resumed run continues bit for bit.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from refcla import __version__
from refcla.threads import blas_threads

__all__ = [
    "CheckpointError",
    "CHECKPOINT_NAME",
    "DivergenceError",
    "RUN_FILES",
    "TrainConfig",
    "Trainer",
    "check_memory",
    "load_checkpoint",
    "replay_bytes",
    "save_checkpoint",
    "train",
]


@dataclass
class TrainConfig:
    """Every hyper-parameter of a training run (defaults: the paper's Sec. III-A)."""

    task: str = "inverted_pendulum"
    """Task name, see ``refcla.envs.TASKS``."""
    scheme: str = "per+cla"
    """Replay scheme: ``uniform``, ``per``, ``per+cla`` or ``per+smallest``."""
    capacity: int | None = None
    """Replay buffer size N (M for PER); ``None`` takes the task's default."""
    steps: int = 50_000
    """Environment steps to run (training steps, evaluation excluded)."""
    seed: int = 0
    """Root seed of every random stream."""
    warmup: int = 1_000
    """Steps of uniform random actions before the first update (Alg. 1 'warms up')."""
    batch_size: int = 64
    """Mini-batch size K."""
    gamma: float = 0.99
    """Discount factor γ."""
    tau: float = 1e-2
    """Soft target update rate τ (Alg. 1 l. 21–23)."""
    actor_lr: float = 1e-4
    """Actor learning rate."""
    critic_lr: float = 1e-3
    """Critic learning rate."""
    hidden: tuple[int, int] = (400, 300)
    """Hidden layer widths of actor and critic."""
    action_layer: int = 1
    """Critic layer the action enters at: 1 = second layer (original DDPG), 0 = input."""
    critic_weight_decay: float = 0.0
    """L2 weight decay of the critic (original DDPG used 1e-2; the paper does not say)."""
    optimizer: str = "adamax"
    """``adamax`` (the paper) or ``adam``."""
    alpha: float = 0.6
    """PER prioritisation exponent α (Eq. (7))."""
    beta0: float = 0.4
    """Initial IS exponent β (Eq. (8))."""
    beta_increment: float = 6.666e-6
    """β increment per mini-batch, capped at 1."""
    epsilon: float = 1e-6
    """ε in p = |δ| + ε (Eq. (6))."""
    weight_norm: str = "batch"
    """IS weight normalisation: ``batch`` max or ``global`` max (min tree)."""
    n_segments: int = 16
    """Number of segments S (Eq. (9))."""
    tanh_c: float | None = None
    """C of Eq. (9); ``None`` takes ``refcla.replay.cla``'s default."""
    phi: float = 1.0
    """Fraction φ of the buffer re-evaluated at each segmentation."""
    frozen_fraction: float = 0.2
    """Frozen region length as a fraction f of N (Alg. 3)."""
    ou_theta: float = 0.15
    """Ornstein–Uhlenbeck mean reversion θ."""
    ou_sigma: float = 0.2
    """Ornstein–Uhlenbeck scale σ."""
    ou_dt: float | None = 1.0
    """Ornstein–Uhlenbeck time step (1: x ← x + θ(μ−x) + σ·n); ``None``: the noise module's."""
    explore_until: int | None = None
    """Stop exploration noise and CLA swaps from this step on (paper Fig. 5); ``None``: never."""
    eval_every: int = 2_500
    """Run deterministic evaluation episodes every this many steps (at episode ends)."""
    eval_episodes: int = 3
    """Deterministic evaluation episodes per evaluation."""
    checkpoint_every: int = 10_000
    """Write a checkpoint every this many steps (at episode ends); 0 disables."""
    dtype: str = "float64"
    """Network and storage precision: ``float64`` or ``float32``."""
    threads: int | None = 1
    """BLAS threads for the run (``refcla.threads``): 1 keeps the bits independent of the
    machine; another count, or ``None`` (the machine's default), makes them depend on it."""
    terminal_reward: bool = True
    """Pay the reward on the terminating step (Gym v2/v4 semantics)."""

    def validate(self) -> None:
        """Check every field's type exactly and its range; raise naming the first bad one.

        ``TypeError`` for a wrong type (an int field rejects ``bool``, ``float`` and
        ``str``; a float field accepts ``int`` and ``float`` but not ``bool`` or ``str``;
        ``hidden`` is a non-empty tuple or list of ints >= 1), ``ValueError`` for a value
        outside its range or an impossible combination (``batch_size`` larger than the
        buffer: no mini-batch could ever be drawn; ``action_layer`` beyond the hidden
        layers). Each message names the field and the allowed range (decision CK5).
        """
        from refcla import envs
        from refcla.replay.schemes import SCHEMES

        choices = {
            "task": tuple(sorted(envs.TASKS)),
            "scheme": tuple(SCHEMES),
            "optimizer": ("adamax", "adam"),
            "weight_norm": ("batch", "global"),
            "dtype": ("float64", "float32"),
        }
        for name, allowed in choices.items():
            v = getattr(self, name)
            if not isinstance(v, str):
                raise TypeError(f"{name} must be a string, one of {list(allowed)}; got {v!r}")
            if v not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}, got {v!r}")
        for name, (lo, nullable) in _INT_FIELDS.items():
            v = getattr(self, name)
            if v is None and nullable:
                continue
            what = f"an int >= {lo}" + (" or null" if nullable else "")
            if not _is_exact_int(v):
                raise TypeError(f"{name} must be {what}, got {_show(v)}")
            if v < lo:
                raise ValueError(f"{name} must be {what}, got {v!r}")
        for name, (lo, hi, lo_open, hi_open, nullable) in _FLOAT_FIELDS.items():
            v = getattr(self, name)
            if v is None and nullable:
                continue
            rng = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
            what = f"a finite real number in {rng}" + (" or null" if nullable else "")
            if not _is_exact_real(v):
                raise TypeError(f"{name} must be {what}, got {_show(v)}")
            ok = math.isfinite(v) and (lo < v if lo_open else lo <= v)
            ok = ok and (v < hi if hi_open else v <= hi)
            if not ok:
                raise ValueError(f"{name} must be {what}, got {v!r}")
        if not isinstance(self.terminal_reward, bool):
            v = self.terminal_reward
            raise TypeError(f"terminal_reward must be true or false, got {_show(v)}")
        h = self.hidden
        if not isinstance(h, tuple | list) or not h:
            raise TypeError(f"hidden must be a non-empty list of ints >= 1, got {_show(h)}")
        for i, w in enumerate(h):
            if not _is_exact_int(w):
                raise TypeError(f"hidden[{i}] must be an int >= 1, got {_show(w)}")
            if w < 1:
                raise ValueError(f"hidden[{i}] must be an int >= 1, got {w!r}")
        if self.action_layer > len(h):
            raise ValueError(
                f"action_layer must be in [0, {len(h)}] (the number of hidden layers), "
                f"got {self.action_layer}"
            )
        n = self.resolved_capacity()
        if self.batch_size > n:
            raise ValueError(
                f"batch_size ({self.batch_size}) must be <= capacity ({n}): a mini-batch is "
                "drawn only once the buffer holds batch_size transitions, so no update "
                "would ever happen"
            )

    def notes(self) -> list[str]:
        """Legal but probably unintended settings, one sentence each (the CLI prints them).

        A run whose ``steps`` end before the first update (``warmup`` or ``batch_size``
        too large) is allowed, e.g. as a random-policy baseline, and noted here
        (decision CK6); so is a thread count whose bits depend on the machine (T11).
        ``config.json`` carries these notes under ``"notes"``, which :meth:`from_dict`
        ignores: they are derived from the fields.
        """
        notes = []
        first = max(self.warmup + 1, self.batch_size)
        if self.steps < first:
            notes.append(
                f"no network update will happen: the first comes at step {first} "
                f"(warmup {self.warmup}, batch_size {self.batch_size}), after steps = {self.steps}"
            )
        if self.threads != 1:
            count = "the machine's core count" if self.threads is None else "the thread count"
            notes.append(
                f"threads = {self.threads}: BLAS sums in another order than with one thread, "
                f"so this run's bits depend on {count} (decision T11)"
            )
        return notes

    def resolved_capacity(self) -> int:
        """The buffer size N this run uses."""
        if self.capacity is not None:
            return int(self.capacity)
        return DEFAULT_CAPACITY.get(self.task, 10_000)

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field."""
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``.

        Values are taken as they are (no coercion): a JSON list for ``hidden`` becomes a
        tuple of the same elements, and :meth:`validate` judges the types.
        """
        if not isinstance(d, dict):
            raise TypeError(f"a TrainConfig must be a JSON object of fields, got {_show(d)}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names - {"notes"}
        if unknown:
            raise ValueError(
                f"unknown TrainConfig fields: {sorted(unknown)}; known fields: {sorted(names)}"
            )
        d = {k: v for k, v in d.items() if k != "notes"}
        if isinstance(d.get("hidden"), list):
            d["hidden"] = tuple(d["hidden"])
        return cls(**d)

    def run_name(self) -> str:
        """Default run folder name: ``<task>-<scheme>-N<capacity>-seed<seed>[-<hash>]``.

        ``<hash>`` (8 hex digits) is added when any other field except ``steps`` differs
        from its default: the sha256 of the sorted JSON of those fields. Two configs that
        differ in anything but ``steps`` therefore never share a folder; ``steps`` is left
        out because a longer run of the same config extends it (``--resume --steps``;
        decision CK3).
        """
        base = f"{self.task}-{self.scheme}-N{self.resolved_capacity()}-seed{self.seed}"
        defaults = TrainConfig().to_dict()
        skip = ("task", "scheme", "capacity", "seed", "steps")
        diff = {}
        for k, v in self.to_dict().items():
            if k in skip:
                continue
            if k in _FLOAT_FIELDS and _is_exact_real(v):
                v = float(v)
            if v != defaults[k]:
                diff[k] = v
        if not diff:
            return base
        blob = json.dumps(diff, sort_keys=True, separators=(",", ":")).encode()
        return f"{base}-{hashlib.sha256(blob).hexdigest()[:8]}"


def _is_exact_int(v: object) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def _is_exact_real(v: object) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(
        v, bool | np.bool_
    )


def _show(v: object) -> str:
    return f"{type(v).__name__} {v!r}"


#: Integer fields: (smallest value, None allowed).
_INT_FIELDS = {
    "capacity": (1, True),
    "steps": (1, False),
    "seed": (0, False),
    "warmup": (0, False),
    "batch_size": (1, False),
    "action_layer": (0, False),
    "n_segments": (1, False),
    "explore_until": (0, True),
    "eval_every": (1, False),
    "eval_episodes": (1, False),
    "checkpoint_every": (0, False),
    "threads": (1, True),
}

_INF = float("inf")
#: Real fields: (low, high, low open, high open, None allowed).
_FLOAT_FIELDS = {
    "gamma": (0.0, 1.0, False, False, False),
    "tau": (0.0, 1.0, True, False, False),
    "actor_lr": (0.0, _INF, True, True, False),
    "critic_lr": (0.0, _INF, True, True, False),
    "critic_weight_decay": (0.0, _INF, False, True, False),
    "alpha": (0.0, _INF, False, True, False),
    "beta0": (0.0, 1.0, False, False, False),
    "beta_increment": (0.0, _INF, False, True, False),
    "epsilon": (0.0, _INF, True, True, False),
    "tanh_c": (0.0, _INF, True, True, True),
    "phi": (0.0, 1.0, True, False, False),
    "frozen_fraction": (0.0, 1.0, False, False, False),
    "ou_theta": (0.0, _INF, False, True, False),
    "ou_sigma": (0.0, _INF, False, True, False),
    "ou_dt": (0.0, _INF, True, True, True),
}


_PENDULUM_TASKS = ("inverted_pendulum", "inverted_double_pendulum")

#: File name of a run folder's checkpoint (the sweep runner resumes from it too).
CHECKPOINT_NAME = "checkpoint.npz"

#: Default buffer size per task when ``capacity`` is not given.
DEFAULT_CAPACITY = {"inverted_pendulum": 1_000, "inverted_double_pendulum": 669}

#: Deterministic evaluation return that counts as reaching the task (issue acceptance):
#: the maximum 1000 on the inverted pendulum, the solved threshold 9100 on the double.
EVAL_TARGET = {"inverted_pendulum": 1000.0, "inverted_double_pendulum": 9100.0}


#: Files a run writes into its folder (``--overwrite`` removes exactly these; decision CK4).
RUN_FILES = (
    "config.json",
    "episodes.csv",
    "eval.csv",
    "lifetimes.npz",
    "summary.json",
    CHECKPOINT_NAME,
    CHECKPOINT_NAME + ".tmp",
    "checkpoint.pkl",  # refcla 0.1
    "checkpoint.pkl.tmp",
    "diverged.txt",
    "error.txt",  # written by the sweep runner
)


def replay_bytes(config: TrainConfig) -> int:
    """Bytes the run's replay buffer allocates up front (storage, trees, lifetimes, CLA).

    Computed from the task's observation and action sizes, the capacity and the dtype,
    without allocating anything.
    """
    from refcla import envs
    from refcla.replay.sumtree import tree_size

    spec = envs.TASKS[config.task]
    n = config.resolved_capacity()
    item = 8 if config.dtype == "float64" else 4
    per_slot = (2 * spec.obs_dim + spec.act_dim + 1) * item + 1 + 8  # s, s', a, r; done; p
    per_slot += 16  # lifetime birth and swap count
    trees = 2 * tree_size(n) * 8
    if config.weight_norm == "global" or config.scheme == "per+smallest":
        trees *= 2
    if config.scheme == "per+cla":
        per_slot += 3 * 8  # segment_of, list_addr, the follow scratch
    return n * per_slot + trees


def _available_memory() -> int | None:
    """MemAvailable from /proc/meminfo (Linux), else the physical memory, else None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(config: TrainConfig) -> None:
    """Raise ``ValueError`` naming ``capacity`` when the buffer cannot fit in memory.

    Compares :func:`replay_bytes` with the memory available now (decision CK8); the check
    is skipped where that cannot be read.
    """
    need = replay_bytes(config)
    have = _available_memory()
    if have is not None and need > have:
        raise ValueError(
            f"capacity {config.resolved_capacity()} needs {_gib(need)} of replay memory, "
            f"more than the {_gib(have)} available"
        )


def _gib(n: int) -> str:
    return f"{n / 2**30:.3g} GiB"


class DivergenceError(FloatingPointError):
    """A loss, weight or TD error became non-finite; the message names the step."""


class CheckpointError(ValueError):
    """A checkpoint file is truncated, corrupted, foreign or from another config."""


#: First line of a checkpoint file (format 2: a sha256 line, then an ``.npz`` body).
_MAGIC = b"REFCLA-CHECKPOINT-2\n"
#: First line of the refcla 0.1 checkpoints, which were pickles: refused unread.
_OLD_MAGIC = b"REFCLA-CHECKPOINT-1\n"
_DIGEST_PREFIX = b"sha256:"
_HEADER_LEN = len(_MAGIC) + len(_DIGEST_PREFIX) + 64 + 1
#: Name of the uint8 array that holds the UTF-8 JSON metadata inside the ``.npz``.
_META = "__meta__"
#: Format tag of the metadata and of ``Trainer.state``.
CHECKPOINT_FORMAT = "refcla.checkpoint/2"
TRAIN_STATE_FORMAT = "refcla.run.train/2"


def _split(obj: object, arrays: dict[str, np.ndarray], path: str) -> object:
    """JSON-ready copy of ``obj`` with every NumPy array moved into ``arrays``."""
    if isinstance(obj, np.ndarray | np.generic):
        a = np.asarray(obj)
        if a.dtype.hasobject:
            raise TypeError(f"checkpoint value {path!r} is an object array (needs pickle)")
        key = path or "root"
        arrays[key] = a
        return {"$array": key}
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str) or k == "$array":
                raise TypeError(f"checkpoint key {k!r} under {path!r} must be a string")
            out[k] = _split(v, arrays, f"{path}/{k}" if path else k)
        return out
    if isinstance(obj, list | tuple):
        return [_split(v, arrays, f"{path}/{i}") for i, v in enumerate(obj)]
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise ValueError(f"checkpoint value {path!r} is not finite ({obj!r})")
        return obj
    raise TypeError(
        f"checkpoint value {path!r} is a {type(obj).__name__}, not a JSON value or an array"
    )


def _join(obj: object, arrays: dict[str, np.ndarray], used: set[str], path: Path) -> object:
    """Inverse of :func:`_split`: put the arrays back in place of their markers."""
    if isinstance(obj, dict):
        if set(obj) == {"$array"}:
            key = obj["$array"]
            if not isinstance(key, str) or key not in arrays:
                raise CheckpointError(f"{path} refers to a missing array {key!r}")
            used.add(key)
            return arrays[key]
        return {k: _join(v, arrays, used, path) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_join(v, arrays, used, path) for v in obj]
    return obj


def _refuse_constant(name: str) -> object:
    raise ValueError(f"non-finite number {name} (JSON has none)")


def save_checkpoint(path: str | os.PathLike, payload: dict) -> None:
    """Write ``payload`` atomically (temp file, fsync, rename) without pickle (decision CK1).

    ``payload`` is a dict of plain JSON values (dict, list, str, int, float, bool, None)
    and NumPy arrays, nested freely. The file is the line ``REFCLA-CHECKPOINT-2``, the
    line ``sha256:<64 hex digits>`` of everything after it, then an ``.npz`` (zip)
    body: one entry per array plus ``__meta__``, a uint8 array holding the UTF-8 JSON
    of the payload with each array replaced by ``{"$array": name}``.
    """
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    tree = _split(payload, arrays, "")
    meta = json.dumps(
        {"format": CHECKPOINT_FORMAT, "refcla_version": __version__, "payload": tree},
        allow_nan=False,
        separators=(",", ":"),
    ).encode("utf-8")
    if _META in arrays:
        raise ValueError(f"checkpoint key {_META!r} is reserved")
    buf = io.BytesIO()
    np.savez(buf, **arrays, **{_META: np.frombuffer(meta, dtype=np.uint8)})
    body = buf.getvalue()
    digest = hashlib.sha256(body).hexdigest().encode("ascii")
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(_MAGIC + _DIGEST_PREFIX + digest + b"\n")
            fh.write(body)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint written by :func:`save_checkpoint`; never runs code from the file.

    The magic line and the sha256 of the body are checked before anything is parsed;
    the body is read with ``numpy.load(..., allow_pickle=False)`` and the metadata with
    ``json.loads``. A refcla 0.1 pickle checkpoint, a truncated, corrupted or foreign
    file, an object array or a malformed payload raises ``CheckpointError`` naming the
    file. ``OSError`` (missing file, a folder, no permission) passes through.
    """
    path = Path(path)
    with open(path, "rb") as fh:
        data = fh.read()
    if data.startswith(_OLD_MAGIC) or data[:1] == b"\x80":
        raise CheckpointError(
            f"{path} is a refcla 0.1 checkpoint (a Python pickle) and is refused unread: "
            "loading a pickle can run arbitrary code, so it cannot be converted safely "
            "either; re-run the training (checkpoints are now .npz + JSON)"
        )
    if not data.startswith(_MAGIC):
        raise CheckpointError(f"{path} is not a refcla checkpoint (bad magic)")
    header = data[len(_MAGIC) : _HEADER_LEN]
    if len(data) < _HEADER_LEN or not (
        header.startswith(_DIGEST_PREFIX) and header.endswith(b"\n")
    ):
        raise CheckpointError(f"{path} is truncated or corrupted (bad sha256 line)")
    expected = header[len(_DIGEST_PREFIX) : -1]
    body = data[_HEADER_LEN:]
    if hashlib.sha256(body).hexdigest().encode("ascii") != expected:
        raise CheckpointError(
            f"{path} is truncated or corrupted (sha256 mismatch over {len(body)} bytes)"
        )
    if not body.startswith(b"PK\x03\x04"):
        raise CheckpointError(f"{path} has no .npz (zip) body after its header")
    arrays: dict[str, np.ndarray] = {}
    try:
        with np.load(io.BytesIO(body), allow_pickle=False) as npz:
            for name in npz.files:
                value = npz[name]  # a member that is not .npy comes back as bytes
                if not isinstance(value, np.ndarray):
                    raise CheckpointError(f"{path} entry {name!r} is not a NumPy array")
                arrays[name] = value
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "Object arrays" in str(exc):
            raise CheckpointError(
                f"{path} holds an object array, which only pickle can read: refused"
            ) from exc
        raise CheckpointError(f"{path} has an unreadable array ({exc})") from exc
    except (OSError, EOFError, zipfile.BadZipFile, MemoryError) as exc:
        raise CheckpointError(f"{path} has an unreadable .npz body ({exc})") from exc
    meta = arrays.pop(_META, None)
    if meta is None or meta.dtype != np.uint8 or meta.ndim != 1:
        raise CheckpointError(f"{path} has no {_META!r} metadata array")
    try:
        doc = json.loads(meta.tobytes().decode("utf-8"), parse_constant=_refuse_constant)
    except (UnicodeDecodeError, ValueError) as exc:
        raise CheckpointError(f"{path} has malformed JSON metadata ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != CHECKPOINT_FORMAT or "payload" not in doc:
        raise CheckpointError(f"{path} metadata is not {CHECKPOINT_FORMAT!r}")
    used: set[str] = set()
    payload = _join(doc["payload"], arrays, used, path)
    extra = sorted(set(arrays) - used)
    if extra:
        raise CheckpointError(f"{path} holds arrays its metadata does not use: {extra[:5]}")
    return payload


@dataclass
class _Log:
    episodes: list = field(default_factory=list)  # (episode, step, return, length)
    evals: list = field(default_factory=list)  # (step, mean, min, max)
    fig4: list = field(default_factory=list)


class _CsvLogs:
    """episodes.csv and eval.csv, written row by row so a long run can be watched.

    On resume the files are rewritten from the checkpoint's log first, so they never
    hold rows from after the checkpoint.
    """

    def __init__(self, out_dir: Path, log: _Log) -> None:
        self._files = []
        self._episodes = self._open(
            out_dir / "episodes.csv", ["episode", "step", "return", "length"]
        )
        self._evals = self._open(
            out_dir / "eval.csv", ["step", "mean_return", "min_return", "max_return"]
        )
        for row in log.episodes:
            self.episode(row, flush=False)
        for row in log.evals:
            self.evaluation(row, flush=False)
        self._flush()

    def _open(self, path: Path, header: list[str]):
        fh = open(path, "w", newline="")  # closed in close()
        self._files.append(fh)
        writer = csv.writer(fh)
        writer.writerow(header)
        return writer

    def _flush(self) -> None:
        for fh in self._files:
            fh.flush()

    def episode(self, row: tuple, flush: bool = True) -> None:
        ep, step, ret, length = row
        self._episodes.writerow([ep, step, repr(float(ret)), length])
        if flush:
            self._flush()

    def evaluation(self, row: tuple, flush: bool = True) -> None:
        self._evals.writerow([row[0], *(repr(float(x)) for x in row[1:])])
        if flush:
            self._flush()

    def close(self) -> None:
        for fh in self._files:
            fh.close()


class Trainer:
    """Algorithm 1 as an object: build with a config, call :meth:`run`."""

    def __init__(self, config: TrainConfig) -> None:
        from refcla import envs
        from refcla.agent.ddpg import DDPG
        from refcla.agent.noise import OrnsteinUhlenbeck
        from refcla.replay.per import BetaSchedule
        from refcla.replay.schemes import make_replay, scheme_options

        config.validate()
        check_memory(config)
        self.config = c = config
        self.spec = envs.TASKS[c.task]
        dtype = np.float64 if c.dtype == "float64" else np.float32
        self.dtype = dtype
        seeds = np.random.SeedSequence(c.seed).spawn(6)
        env_seed, eval_seed, init_ss, noise_ss, sample_ss, warm_ss = seeds
        # Alg. 1 l. 1–2: networks and their targets.
        env_options = {"flat_observation": True}
        if c.task in _PENDULUM_TASKS:
            env_options["terminal_reward"] = c.terminal_reward
        self.env = envs.load(c.task, seed=_int_seed(env_seed), **env_options)
        self.eval_env = envs.load(c.task, seed=_int_seed(eval_seed), **env_options)
        self.agent = DDPG(
            self.spec.obs_dim,
            self.spec.act_dim,
            self.spec.action_bound,
            np.random.default_rng(init_ss),
            hidden=tuple(c.hidden),
            actor_lr=c.actor_lr,
            critic_lr=c.critic_lr,
            gamma=c.gamma,
            tau=c.tau,
            critic_weight_decay=c.critic_weight_decay,
            action_layer=c.action_layer,
            optimizer=c.optimizer,
            dtype=dtype,
        )
        # Alg. 1 l. 3–4: the buffer D, p_1 = 1, κ = 0.
        options = dict(alpha=c.alpha, epsilon=c.epsilon, dtype=dtype, weight_norm=c.weight_norm)
        if c.scheme == "per+cla":
            options.update(n_segments=c.n_segments, phi=c.phi, frozen_fraction=c.frozen_fraction)
            if c.tanh_c is not None:
                options["C"] = c.tanh_c
        accepted = scheme_options(c.scheme)
        options = {k: v for k, v in options.items() if k in accepted}
        self.replay = make_replay(
            c.scheme, c.resolved_capacity(), self.spec.obs_dim, self.spec.act_dim, **options
        )
        noise_kw = dict(theta=c.ou_theta, sigma=c.ou_sigma)
        if c.ou_dt is not None:
            noise_kw["dt"] = c.ou_dt
        self.noise = OrnsteinUhlenbeck(self.spec.act_dim, **noise_kw)
        self.beta = BetaSchedule(start=c.beta0, increment=c.beta_increment, end=1.0)
        self.noise_rng = np.random.default_rng(noise_ss)
        self.sample_rng = np.random.default_rng(sample_ss)
        self.warmup_rng = np.random.default_rng(warm_ss)
        self.t = 0  # environment steps taken
        self.episode = 0
        self.log = _Log()
        self.next_eval = c.eval_every
        self.next_checkpoint = c.checkpoint_every
        self.n_updates = 0
        self.wall = 0.0
        self._bound = float(self.spec.action_bound)
        self._limit = float(np.finfo(dtype).max)  # largest value the buffer stores

    # -- one episode ------------------------------------------------------------------
    def _run_episode(self, stop_at: int) -> tuple[float, int]:
        """Run one training episode (Alg. 1 l. 6–25); stop early at step ``stop_at``."""
        from refcla.envs import flat_observation

        c = self.config
        bound = self._bound
        K = c.batch_size
        ts = self.env.reset()
        self.noise.reset()  # Alg. 1 l. 6
        obs = flat_observation(ts)  # Alg. 1 l. 7
        if not np.all(np.abs(obs) <= self._limit):
            raise DivergenceError(
                f"the environment returned a non-finite observation at reset, step {self.t}"
            )
        ret, length = 0.0, 0
        exploring = True
        while True:
            exploring = c.explore_until is None or self.t < c.explore_until
            # Alg. 1 l. 9: a_t = μ(s_t) + N_t (uniform random while warming up).
            if self.t < c.warmup:
                act = self.warmup_rng.uniform(-bound, bound, size=self.spec.act_dim)
            else:
                act = self.agent.act(obs)
                if exploring:
                    act = act + bound * self.noise.sample(self.noise_rng)
                act = np.clip(act, -bound, bound)
            # Alg. 1 l. 10: execute, observe r_t and s_{t+1}.
            ts = self.env.step(act)
            next_obs = flat_observation(ts)
            rew = float(ts.reward)
            terminated = ts.last() and ts.discount == 0.0
            # Alg. 1 l. 11: store with the maximal priority at κ.
            try:
                self.replay.add(obs, act, rew, next_obs, terminated)
            except ValueError as exc:
                self._check_env_values(rew, next_obs, exc)
                raise
            self.t += 1
            ret += rew
            length += 1
            # Alg. 1 l. 12: GenerateSegmentation (per+cla: when the write filled N − 1).
            # Segment before this step's update: l. 12 precedes l. 13, so the boundaries
            # see the networks that produced the priorities being classified.
            if self.replay.segmentation_due:
                self.replay.segment(self.agent.td_errors)
            if self.t > c.warmup and self.replay.size >= K:
                self._update(exploring)
            obs = next_obs
            if ts.last() or self.t >= stop_at:
                return ret, length

    def _update(self, exploring: bool) -> None:
        """Alg. 1 l. 13–24 for one mini-batch."""
        beta = self.beta.step()
        batch = self.replay.sample(self.config.batch_size, self.sample_rng, beta)  # Alg. 1 l. 14–15
        try:
            td = self.agent.update(batch, batch.weights)  # Alg. 1 l. 15, 19–23
        except FloatingPointError as exc:
            raise DivergenceError(f"non-finite values at step {self.t}: {exc}") from exc
        if not np.all(np.isfinite(td)):
            raise DivergenceError(f"non-finite TD error at step {self.t}")
        if exploring:
            self.replay.update_priorities(batch.indices, td)  # Alg. 1 l. 16–17
        else:
            _update_without_swaps(self.replay, batch.indices, td)
        self.n_updates += 1

    def _check_env_values(self, rew: float, next_obs: np.ndarray, exc: Exception) -> None:
        """Turn a non-finite reward or observation from the environment into divergence."""
        step = self.t + 1
        if not abs(rew) <= self._limit:
            raise DivergenceError(
                f"the environment returned a non-finite reward ({rew!r}) at step {step}"
            ) from exc
        if not np.all(np.abs(next_obs) <= self._limit):
            raise DivergenceError(
                f"the environment returned a non-finite observation at step {step}"
            ) from exc

    def evaluate(self) -> list[float]:
        """Deterministic evaluation: ``eval_episodes`` episodes without noise.

        A non-finite reward or observation raises ``DivergenceError`` naming the step.
        """
        from refcla.envs import flat_observation

        returns = []
        for _ in range(self.config.eval_episodes):
            ts = self.eval_env.reset()
            total = 0.0
            while not ts.last():
                obs = flat_observation(ts)
                if not np.all(np.isfinite(obs)):
                    raise DivergenceError(
                        f"the evaluation environment returned a non-finite observation "
                        f"(evaluation at step {self.t})"
                    )
                ts = self.eval_env.step(self.agent.act(obs))
                total += float(ts.reward)
            if not math.isfinite(total):
                raise DivergenceError(
                    f"the evaluation environment returned a non-finite reward "
                    f"(evaluation at step {self.t})"
                )
            returns.append(total)
        return returns

    # -- the run ----------------------------------------------------------------------
    def run(self, out: str | os.PathLike | None = None, progress: bool = False) -> dict:
        """The episode loop, Alg. 1 l. 5–26: train until ``config.steps``; return the summary.

        Episodes run until ``steps`` environment steps have been taken (the paper's episode
        count M is not a parameter); evaluations and checkpoints happen between episodes.
        Results go to ``out`` (see the module docstring) when it is given. The whole run
        holds BLAS at ``config.threads`` threads (:func:`refcla.threads.blas_threads`).
        """
        with blas_threads(self.config.threads):
            return self._run(out, progress)

    def _run(self, out: str | os.PathLike | None, progress: bool) -> dict:
        c = self.config
        out_dir = Path(out) if out is not None else None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            # This run now owns the folder: a divergence note of an earlier attempt is stale.
            (out_dir / "diverged.txt").unlink(missing_ok=True)
            record = c.to_dict()
            if c.notes():
                record["notes"] = c.notes()
            (out_dir / "config.json").write_text(json.dumps(record, indent=2) + "\n")
        logs = _CsvLogs(out_dir, self.log) if out_dir is not None else None
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=c.steps, initial=self.t, unit="step", dynamic_ncols=True)
        start = time.perf_counter() - self.wall
        try:
            while self.t < c.steps:
                t0 = self.t
                ret, length = self._run_episode(c.steps)
                self.episode += 1
                self.log.episodes.append((self.episode, self.t, ret, length))
                if logs is not None:
                    logs.episode(self.log.episodes[-1])
                if self.t >= self.next_eval or self.t >= c.steps:
                    r = self.evaluate()
                    self.log.evals.append((self.t, float(np.mean(r)), min(r), max(r)))
                    if logs is not None:
                        logs.evaluation(self.log.evals[-1])
                    while self.next_eval <= self.t:
                        self.next_eval += c.eval_every
                if bar is not None:
                    bar.update(self.t - t0)
                    rate = self.t / max(time.perf_counter() - start, 1e-9)
                    bar.set_postfix(ep=self.episode, ret=f"{ret:.1f}", sps=f"{rate:.0f}")
                self.wall = time.perf_counter() - start
                if out_dir is not None and c.checkpoint_every and self.t >= self.next_checkpoint:
                    while self.next_checkpoint <= self.t:
                        self.next_checkpoint += c.checkpoint_every
                    self.save(out_dir / CHECKPOINT_NAME)
        except DivergenceError as exc:
            if out_dir is not None:
                (out_dir / "diverged.txt").write_text(str(exc) + "\n")
            raise
        finally:
            if bar is not None:
                bar.close()
            if logs is not None:
                logs.close()
        self.wall = time.perf_counter() - start
        summary = self.summary()
        if out_dir is not None:
            self.write_results(out_dir, summary)
            if c.checkpoint_every:
                self.save(out_dir / CHECKPOINT_NAME)
        return summary

    def summary(self) -> dict:
        """Best 100-episode average, step solved, final evaluation, wall time, steps/s."""
        returns = np.array([e[2] for e in self.log.episodes], dtype=np.float64)
        steps = [e[1] for e in self.log.episodes]
        best, solved = None, None
        if len(returns) >= 100:
            window = np.convolve(returns, np.ones(100) / 100.0, mode="valid")
            best = float(window.max())
            if self.spec.solved_threshold is not None:
                hit = np.nonzero(window >= self.spec.solved_threshold)[0]
                solved = int(steps[hit[0] + 99]) if len(hit) else None
        target = EVAL_TARGET.get(self.config.task, self.spec.solved_threshold)
        first_hit = None
        if target is not None:
            first_hit = next((e[0] for e in self.log.evals if e[1] >= target), None)
        return {
            "task": self.config.task,
            "scheme": self.config.scheme,
            "capacity": self.config.resolved_capacity(),
            "seed": self.config.seed,
            "steps": self.t,
            "episodes": self.episode,
            "updates": self.n_updates,
            "best_100_episode_average": best,
            "solved_step": solved,
            "eval_target": target,
            "first_eval_target_step": first_hit,
            "final_eval_return": self.log.evals[-1][1] if self.log.evals else None,
            "best_eval_return": max((e[1] for e in self.log.evals), default=None),
            "wall_time_s": self.wall,
            "steps_per_s": self.t / self.wall if self.wall > 0 else None,
            "refcla_version": __version__,
        }

    def write_results(self, out_dir: Path, summary: dict) -> None:
        """Write lifetimes.npz and summary.json (the CSV logs are written as the run goes)."""
        np.savez_compressed(out_dir / "lifetimes.npz", **self.lifetime_arrays())
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    def lifetime_arrays(self) -> dict:
        """Arrays for Figs. 4–5: lifetimes at overwrite and the frozen-boundary records."""
        arrays: dict = {}
        tracker = getattr(self.replay, "lifetime", None)
        if tracker is not None:
            arrays.update(
                lifetime=tracker.lifetimes(),
                birth=tracker.births(),
                overwrite_step=tracker.overwrite_steps(),
                swaps=tracker.swap_counts(),
            )
        records = getattr(self.replay, "boundary_records", None)
        if callable(records):
            for k, v in records().items():
                arrays[f"boundary_{k}"] = np.asarray(v)
        return arrays

    # -- checkpoints --------------------------------------------------------------------
    def state(self) -> dict:
        """Everything needed to continue bit for bit (taken at an episode boundary).

        Plain JSON values and NumPy arrays only (decision CK1): the config, the counters,
        the logs, the agent's, buffer's, noise's and β schedule's ``state_dict``, the
        ``bit_generator.state`` of every Generator and the environments' random states.
        """
        return {
            "format": TRAIN_STATE_FORMAT,
            "refcla_version": __version__,
            "config": self.config.to_dict(),
            "t": self.t,
            "episode": self.episode,
            "n_updates": self.n_updates,
            "next_eval": self.next_eval,
            "next_checkpoint": self.next_checkpoint,
            "wall": self.wall,
            "log": {
                "episodes": [list(r) for r in self.log.episodes],
                "evals": [list(r) for r in self.log.evals],
                "fig4": [list(r) for r in self.log.fig4],
            },
            "agent": self.agent.state_dict(),
            "replay": self.replay.state_dict(),
            "noise": self.noise.state_dict(),
            "beta": self.beta.state_dict(),
            "rngs": {name: g.bit_generator.state for name, g in self._named_rngs().items()},
            "env_random": _env_random_state(self.env),
            "eval_env_random": _env_random_state(self.eval_env),
        }

    def _named_rngs(self) -> dict[str, np.random.Generator]:
        return {"noise": self.noise_rng, "sample": self.sample_rng, "warmup": self.warmup_rng}

    def save(self, path: str | os.PathLike) -> None:
        """Write a checkpoint atomically (:func:`save_checkpoint`)."""
        save_checkpoint(path, self.state())

    @classmethod
    def resume(cls, path: str | os.PathLike, steps: int | None = None) -> Trainer:
        """Rebuild a trainer from a checkpoint written by :meth:`save`.

        ``steps``, when given, replaces the run's ``config.steps`` (to extend it); it must
        be at least the steps already taken. Any problem with the file, including a
        missing or ill-typed entry, raises ``CheckpointError`` naming the file and the
        entry; nothing in the file is ever executed.
        """
        path = Path(path)
        return cls.from_state(load_checkpoint(path), path, steps=steps)

    @classmethod
    def from_state(
        cls, state: dict, path: str | os.PathLike = "<state>", steps: int | None = None
    ) -> Trainer:
        """Rebuild a trainer from :meth:`state` (as :func:`load_checkpoint` returns it).

        ``path`` names the source in error messages; ``steps`` as for :meth:`resume`.
        """
        path = Path(path)
        if not isinstance(state, dict) or state.get("format") != TRAIN_STATE_FORMAT:
            raise CheckpointError(f"{path} is not a refcla training checkpoint")

        def need(key: str, kind: type | tuple[type, ...] = object) -> object:
            if key not in state:
                raise CheckpointError(f"{path} is missing the entry {key!r}")
            v = state[key]
            ok = _is_exact_int(v) if kind is int else isinstance(v, kind)
            if not ok:
                raise CheckpointError(f"{path} entry {key!r} has the wrong type ({_show(v)})")
            if kind is int and v < 0:
                raise CheckpointError(f"{path} entry {key!r} must be >= 0, got {v}")
            return v

        cfg = need("config", dict)
        counters = {k: need(k, int) for k in ("t", "episode", "n_updates")}
        counters.update({k: need(k, int) for k in ("next_eval", "next_checkpoint")})
        wall = need("wall", (int, float))
        log = need("log", dict)
        sections = {k: need(k, dict) for k in ("agent", "replay", "noise", "beta", "rngs")}
        env_random = need("env_random", dict)
        eval_env_random = need("eval_env_random", dict)
        try:
            config = TrainConfig.from_dict(cfg)
            config.validate()
        except (TypeError, ValueError) as exc:
            raise CheckpointError(f"{path} holds an invalid config: {exc}") from exc
        if steps is not None:
            if not _is_exact_int(steps):
                raise TypeError(f"steps must be an int, got {_show(steps)}")
            if steps < counters["t"]:
                raise ValueError(
                    f"steps ({steps}) must be >= the {counters['t']} steps the checkpoint "
                    "has already taken"
                )
            config.steps = steps
        rows = {}
        for name, width in (("episodes", 4), ("evals", 4), ("fig4", None)):
            r = log.get(name)
            if not isinstance(r, list) or not all(
                isinstance(row, list)
                and (width is None or len(row) == width)
                and all(_is_exact_real(x) for x in row)
                for row in r
            ):
                raise CheckpointError(f"{path} entry 'log/{name}' must be a list of number rows")
            rows[name] = [tuple(row) for row in r]
        trainer = cls(config)
        try:
            trainer.agent.load_state_dict(sections["agent"])
            trainer.replay.load_state_dict(sections["replay"])
            trainer.noise.load_state_dict(sections["noise"])
            trainer.beta.load_state_dict(sections["beta"])
            rng_states = sections["rngs"]
            for name, g in trainer._named_rngs().items():
                if name not in rng_states:
                    raise ValueError(f"rngs is missing {name!r}")
                g.bit_generator.state = rng_states[name]
            _set_env_random_state(trainer.env, env_random)
            _set_env_random_state(trainer.eval_env, eval_env_random)
        except (TypeError, ValueError, KeyError) as exc:
            raise CheckpointError(f"{path}: {exc}") from exc
        trainer.t = counters["t"]
        trainer.episode = counters["episode"]
        trainer.n_updates = counters["n_updates"]
        trainer.next_eval = counters["next_eval"]
        trainer.next_checkpoint = counters["next_checkpoint"]
        trainer.wall = float(wall)
        trainer.log = _Log(rows["episodes"], rows["evals"], rows["fig4"])
        return trainer


def _update_without_swaps(replay: object, indices: np.ndarray, td: np.ndarray) -> None:
    """Priority update with CLA switched off (after ``explore_until``, paper Fig. 5)."""
    inner = getattr(replay, "per", None)
    (inner if inner is not None else replay).update_priorities(indices, td)


def _env_random_state(env: object) -> dict:
    """The state of the random stream an environment's resets draw from, as JSON + arrays."""
    task = env.task
    if isinstance(getattr(task, "rng", None), np.random.Generator):
        return {"kind": "Generator", "state": task.rng.bit_generator.state}
    name, key, pos, has_gauss, gauss = task.random.get_state()  # dm_control: a RandomState
    return {
        "kind": "RandomState",
        "bit_generator": str(name),
        "key": np.asarray(key),
        "pos": int(pos),
        "has_gauss": int(has_gauss),
        "gauss": float(gauss),
    }


def _set_env_random_state(env: object, state: dict) -> None:
    """Restore :func:`_env_random_state`; ``ValueError`` if it does not fit the env."""
    task = env.task
    if isinstance(getattr(task, "rng", None), np.random.Generator):
        if state.get("kind") != "Generator" or not isinstance(state.get("state"), dict):
            raise ValueError("env_random must be a Generator state for this task")
        task.rng.bit_generator.state = state["state"]
        return
    key = state.get("key")
    if state.get("kind") != "RandomState" or not (
        isinstance(key, np.ndarray) and key.dtype == np.uint32 and key.shape == (624,)
    ):
        raise ValueError("env_random must be a RandomState state (uint32 key of 624)")
    pos, has_gauss, gauss = state.get("pos"), state.get("has_gauss"), state.get("gauss")
    if not (_is_exact_int(pos) and _is_exact_int(has_gauss) and _is_exact_real(gauss)):
        raise ValueError("env_random pos/has_gauss/gauss must be numbers")
    task.random.set_state((state.get("bit_generator"), key, pos, has_gauss, float(gauss)))


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def train(config: TrainConfig, out: str | os.PathLike | None = None, progress: bool = False):
    """Run Algorithm 1 with ``config``; results go to ``out`` (see :meth:`Trainer.run`)."""
    return Trainer(config).run(out, progress=progress)
