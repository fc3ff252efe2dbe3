"""Checkpoints without pickle: the file format, and a training run's state in it.

:func:`save_checkpoint` and :func:`load_checkpoint` write and read any payload of plain
JSON values and NumPy arrays (decision CK1); :func:`read_train_state` checks the payload
``Trainer.state`` writes, entry by entry, before a ``Trainer`` is rebuilt from it; and
:func:`env_random_state` / :func:`set_env_random_state` carry the environments' random
streams. Nothing in a checkpoint is ever executed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from refcla import __version__
from refcla.checks import is_int, is_real, show
from refcla.run.config import TrainConfig

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointError",
    "TRAIN_STATE_FORMAT",
    "TrainState",
    "env_random_state",
    "load_checkpoint",
    "read_train_state",
    "save_checkpoint",
    "set_env_random_state",
]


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


def env_random_state(env: object) -> dict:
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


def set_env_random_state(env: object, state: dict) -> None:
    """Restore :func:`env_random_state`; ``ValueError`` if it does not fit the env."""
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
    if not (is_int(pos) and is_int(has_gauss) and is_real(gauss)):
        raise ValueError("env_random pos/has_gauss/gauss must be numbers")
    task.random.set_state((state.get("bit_generator"), key, pos, has_gauss, float(gauss)))


@dataclasses.dataclass
class TrainState:
    """A training checkpoint's payload, checked entry by entry (:func:`read_train_state`)."""

    config: TrainConfig
    counters: dict[str, int]
    """``t``, ``episode``, ``n_updates``, ``next_eval``, ``next_checkpoint``."""
    wall: float
    episodes: list[tuple]
    evals: list[tuple]
    sections: dict[str, dict]
    """The ``state_dict`` of ``agent``, ``replay``, ``noise``, ``beta``, and ``rngs``."""
    env_random: dict
    eval_env_random: dict


_COUNTERS = ("t", "episode", "n_updates", "next_eval", "next_checkpoint")
_SECTIONS = ("agent", "replay", "noise", "beta", "rngs")


def read_train_state(state: object, path: Path, steps: int | None = None) -> TrainState:
    """Check the payload of ``Trainer.state``; ``CheckpointError`` names the bad entry.

    ``steps``, when given, replaces the config's ``steps`` (to extend the run); it must be
    at least the steps already taken (``ValueError``). A ``log/fig4`` list written by
    refcla 0.2 (always empty) is accepted and dropped.
    """
    if not isinstance(state, dict) or state.get("format") != TRAIN_STATE_FORMAT:
        raise CheckpointError(f"{path} is not a refcla training checkpoint")

    def need(key: str, kind: type | tuple[type, ...] = object) -> object:
        if key not in state:
            raise CheckpointError(f"{path} is missing the entry {key!r}")
        v = state[key]
        ok = is_int(v) if kind is int else isinstance(v, kind)
        if not ok:
            raise CheckpointError(f"{path} entry {key!r} has the wrong type ({show(v)})")
        if kind is int and v < 0:
            raise CheckpointError(f"{path} entry {key!r} must be >= 0, got {v}")
        return v

    cfg = need("config", dict)
    counters = {k: need(k, int) for k in _COUNTERS}
    wall = need("wall", (int, float))
    log = need("log", dict)
    sections = {k: need(k, dict) for k in _SECTIONS}
    env_random = need("env_random", dict)
    eval_env_random = need("eval_env_random", dict)
    try:
        config = TrainConfig.from_dict(cfg)
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{path} holds an invalid config: {exc}") from exc
    if steps is not None:
        if not is_int(steps):
            raise TypeError(f"steps must be an int, got {show(steps)}")
        if steps < counters["t"]:
            raise ValueError(
                f"steps ({steps}) must be >= the {counters['t']} steps the checkpoint "
                "has already taken"
            )
        config = dataclasses.replace(config, steps=steps)
    rows = {name: _log_rows(log, name, 4, path) for name in ("episodes", "evals")}
    return TrainState(
        config,
        counters,
        float(wall),
        rows["episodes"],
        rows["evals"],
        sections,
        env_random,
        eval_env_random,
    )


def _log_rows(log: dict, name: str, width: int, path: Path) -> list[tuple]:
    r = log.get(name)
    if not isinstance(r, list) or not all(
        isinstance(row, list) and len(row) == width and all(is_real(x) for x in row) for row in r
    ):
        raise CheckpointError(f"{path} entry 'log/{name}' must be a list of number rows")
    return [tuple(row) for row in r]
