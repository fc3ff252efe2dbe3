"""Bad input on the command line and in the files it reads.

Every case asserts the exact exit code, that stderr is exactly one line naming the
argument or the file (and stdout is empty), and that nothing on disk changed: the
names, sizes, mtimes and bytes of everything under the test's folder are the same
before and after. The cases run in-process through ``refcla.cli.main`` (fast); two
also run as a subprocess, the way a user meets them.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import pathlib
import pickle
import subprocess
import sys

import numpy as np
import pytest

from refcla.cli import main
from refcla.run.train import CHECKPOINT_NAME, TrainConfig, Trainer, load_checkpoint, save_checkpoint

FAST = ["--no-progress", "--set", "hidden=[8,8]", "--set", "warmup=20", "--set", "batch_size=8"]


def snapshot(root: pathlib.Path) -> dict:
    """Every path under ``root``: kind, size, mtime and content digest."""
    snap = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = pathlib.Path(dirpath, name)
            st = p.lstat()
            digest = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
            snap[str(p.relative_to(root))] = (p.is_dir(), st.st_size, st.st_mtime_ns, digest)
    return snap


@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory) -> bytes:
    out = tmp_path_factory.mktemp("ck")
    cfg = TrainConfig.flat(
        capacity=60,
        steps=200,
        warmup=20,
        batch_size=8,
        hidden=(8, 8),
        eval_every=100,
        eval_episodes=1,
        checkpoint_every=100,
    )
    Trainer(cfg).run(out)
    return (out / CHECKPOINT_NAME).read_bytes()


class _Marker:
    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.path),))


def _raw_checkpoint(body: bytes) -> bytes:
    return (
        b"REFCLA-CHECKPOINT-2\nsha256:" + hashlib.sha256(body).hexdigest().encode() + b"\n" + body
    )


# Each setup gets (tmp, checkpoint bytes) and returns (argv, the text stderr must name).
def _file(tmp, name, data):
    p = tmp / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


def _run_dir(tmp, ck):
    run = tmp / "run"
    run.mkdir()
    (run / CHECKPOINT_NAME).write_bytes(ck)
    (run / "config.json").write_text("{}\n")
    return run


def _ck_without(tmp, ck, key):
    src = _file(tmp, "src.npz", ck)
    state = load_checkpoint(src)
    del state[key]
    src.unlink()
    path = tmp / "ck.npz"
    save_checkpoint(path, state)
    return path


def _object_array_ck(tmp, ck):
    buf = io.BytesIO()
    meta = json.dumps({"format": "refcla.checkpoint/2", "payload": {"x": {"$array": "x"}}})
    np.savez(
        buf,
        x=np.array([_Marker(str(tmp / "pwned"))], dtype=object),
        __meta__=np.frombuffer(meta.encode(), np.uint8),
    )
    return _file(tmp, "evil.npz", _raw_checkpoint(buf.getvalue()))


def _old_pickle_ck(tmp, ck):
    body = pickle.dumps({"config": {}, "agent": _Marker(str(tmp / "pwned"))})
    blob = b"REFCLA-CHECKPOINT-1\n" + len(body).to_bytes(8, "little") + body
    return _file(tmp, "checkpoint.pkl", blob + hashlib.sha256(body).digest())


def _flipped(ck):
    b = bytearray(ck)
    b[len(b) // 2] ^= 0xFF
    return bytes(b)


CASES = {
    # --- flags rejected by the parser
    "capacity-float-flag": lambda t, ck: (["train", "--capacity", "1.5"], "--capacity"),
    "capacity-word": lambda t, ck: (["train", "--capacity", "abc"], "--capacity"),
    "unknown-task": lambda t, ck: (["train", "--task", "nope"], "--task"),
    "unknown-flag": lambda t, ck: (["train", "--stepz", "3"], "--stepz"),
    "unknown-command": lambda t, ck: (["trian", "--steps", "3"], "trian"),
    # --- config values, checked exactly before anything is written
    "capacity-1.5": lambda t, ck: (["train", "--set", "capacity=1.5"], "capacity"),
    "capacity-true": lambda t, ck: (["train", "--set", "capacity=true"], "capacity"),
    "steps-60.5": lambda t, ck: (["train", "--set", "steps=60.5"], "steps"),
    "steps-string": lambda t, ck: (["train", "--set", 'steps="40"'], "steps"),
    "steps-0": lambda t, ck: (["train", "--steps", "0"], "steps"),
    "seed-negative": lambda t, ck: (["train", "--seed", "-1"], "seed"),
    "batch-over-capacity": lambda t, ck: (
        ["train", "--capacity", "50", "--set", "batch_size=100"],
        "batch_size",
    ),
    "capacity-10e12": lambda t, ck: (["train", "--capacity", str(10**12)], "capacity"),
    "unknown-field": lambda t, ck: (["train", "--set", "stepz=3"], "stepz"),
    "set-without-equals": lambda t, ck: (["train", "--set", "phi"], "--set"),
    "hidden-zero": lambda t, ck: (["train", "--set", "hidden=[16,0]"], "hidden[1]"),
    "terminal-reward-int": lambda t, ck: (
        ["train", "--set", "terminal_reward=1"],
        "terminal_reward",
    ),
    "phi-zero": lambda t, ck: (["train", "--phi", "0"], "phi"),
    "phi-nan": lambda t, ck: (["train", "--phi", "nan"], "phi"),
    "eval-every-0": lambda t, ck: (["train", "--set", "eval_every=0"], "eval_every"),
    "gamma-bool": lambda t, ck: (["train", "--set", "gamma=true"], "gamma"),
    # --- --config files
    "config-directory": lambda t, ck: (["train", "--config", str(t)], str(t)),
    "config-missing": lambda t, ck: (["train", "--config", str(t / "no.json")], "no.json"),
    "config-bad-json": lambda t, ck: (
        ["train", "--config", str(_file(t, "bad.json", "{nope"))],
        "bad.json",
    ),
    "config-not-object": lambda t, ck: (
        ["train", "--config", str(_file(t, "list.json", "[1, 2]"))],
        "list.json",
    ),
    "config-binary": lambda t, ck: (
        ["train", "--config", str(_file(t, "bin.json", b"\xff\xfe\x00"))],
        "bin.json",
    ),
    "config-bad-field": lambda t, ck: (
        ["train", "--config", str(_file(t, "c.json", '{"capacity": 1.5}'))],
        "capacity",
    ),
    # --- --out
    "out-is-a-file": lambda t, ck: (["train", "--out", str(_file(t, "f", "x"))], "f"),
    "out-under-a-file": lambda t, ck: (
        ["train", "--out", str(_file(t, "f", "x") / "sub")],
        str(t / "f"),
    ),
    "out-dev-null": lambda t, ck: (["train", "--out", "/dev/null/x"], "/dev/null"),
    "out-not-empty": lambda t, ck: (["train", "--out", str(_run_dir(t, ck))], "run"),
    "overwrite-foreign-file": lambda t, ck: (
        ["train", "--out", str(_file(t, "mine.txt", "x").parent), "--overwrite"],
        "mine.txt",
    ),
    # --- --resume
    "resume-missing": lambda t, ck: (["train", "--resume", str(t / "ck.npz")], "ck.npz"),
    "resume-directory": lambda t, ck: (["train", "--resume", str(t)], str(t)),
    "resume-old-pickle": lambda t, ck: (
        ["train", "--resume", str(_old_pickle_ck(t, ck))],
        "checkpoint.pkl",
    ),
    "resume-object-array": lambda t, ck: (
        ["train", "--resume", str(_object_array_ck(t, ck))],
        "evil.npz",
    ),
    "resume-truncated": lambda t, ck: (
        ["train", "--resume", str(_file(t, "ck.npz", ck[: len(ck) // 2]))],
        "ck.npz",
    ),
    "resume-corrupted": lambda t, ck: (
        ["train", "--resume", str(_file(t, "ck.npz", _flipped(ck)))],
        "ck.npz",
    ),
    "resume-foreign": lambda t, ck: (
        ["train", "--resume", str(_file(t, "ck.npz", "hello"))],
        "ck.npz",
    ),
    "resume-missing-t": lambda t, ck: (
        ["train", "--resume", str(_ck_without(t, ck, "t"))],
        "'t'",
    ),
    "resume-changes-seed": lambda t, ck: (
        ["train", "--resume", str(_run_dir(t, ck) / CHECKPOINT_NAME), "--seed", "5"],
        "--seed",
    ),
    "resume-changes-set": lambda t, ck: (
        ["train", "--resume", str(_run_dir(t, ck) / CHECKPOINT_NAME), "--set", "phi=0.5"],
        "--set phi",
    ),
    "resume-fewer-steps": lambda t, ck: (
        ["train", "--resume", str(_run_dir(t, ck) / CHECKPOINT_NAME), "--steps", "10"],
        "--steps",
    ),
    "resume-with-overwrite": lambda t, ck: (
        ["train", "--resume", str(_run_dir(t, ck) / CHECKPOINT_NAME), "--overwrite"],
        "--overwrite",
    ),
    # --- the golden kit's output folder (owned by refcla.golden; main maps the error)
    "golden-out-file": lambda t, ck: (
        ["golden", "generate", "--out", str(_file(t, "g", "x"))],
        "g",
    ),
}


def _check(capsys, tmp_path, argv, needle, code, monkeypatch=None):
    before = snapshot(tmp_path)
    assert main(argv) == code
    out, err = capsys.readouterr()
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    if argv[0] == "train":
        assert err.startswith("refcla train: error: "), err
    elif argv[0] not in ("golden", "sweep", "memory", "conformance"):
        assert err.startswith("refcla: error: "), err
    else:  # the golden kit words its own failures ("refcla golden generate: FAILED: ...")
        assert err.startswith(f"refcla {argv[0]}"), err
    assert needle in err, (needle, err)
    assert snapshot(tmp_path) == before
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(case, tmp_path, capsys, monkeypatch, checkpoint_bytes):
    monkeypatch.chdir(tmp_path)  # a default runs/ folder would show in the snapshot
    argv, needle = CASES[case](tmp_path, checkpoint_bytes)
    if argv[0] == "train" and "--resume" not in argv and "--out" not in argv:
        argv = [argv[0], *FAST, *argv[1:]]  # the case's own values win
    _check(capsys, tmp_path, argv, needle, 2)


def test_there_are_enough_cases():
    assert len(CASES) + len(OS_ERRORS) + 1 >= 40


# --- failures raised while writing, simulated (the tests run as root, so a real
# read-only folder or a chmod would not stop them).
OS_ERRORS = {
    "read-only-fs": (OSError, errno.EROFS, "read-only file system"),
    "permission": (PermissionError, errno.EACCES, "permission denied"),
    "exists": (FileExistsError, errno.EEXIST, "File exists"),
    "not-a-directory": (NotADirectoryError, errno.ENOTDIR, "Not a directory"),
    "is-a-directory": (IsADirectoryError, errno.EISDIR, "Is a directory"),
}


@pytest.mark.parametrize("case", sorted(OS_ERRORS))
def test_os_errors_while_creating_the_run_folder(case, tmp_path, capsys, monkeypatch):
    cls, code, text = OS_ERRORS[case]
    out = tmp_path / "new" / "run"

    def mkdir(self, *a, **kw):
        raise cls(code, os.strerror(code), str(self))

    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    argv = ["train", "--steps", "30", "--capacity", "40", "--out", str(out), *FAST]
    _check(capsys, tmp_path, argv, str(out), 2)
    # The message says what went wrong, too.
    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    main(argv)
    assert text.lower() in capsys.readouterr().err.lower()


def test_memory_error_at_allocation_is_one_line(tmp_path, capsys, monkeypatch):
    import refcla.run.train

    def make_replay(*a, **kw):
        raise MemoryError("Unable to allocate 7.28 TiB for an array with shape (10**12, 4)")

    monkeypatch.setattr(refcla.run.train, "make_replay", make_replay)
    argv = ["train", "--steps", "30", "--capacity", "40", "--out", str(tmp_path / "r"), *FAST]
    before = snapshot(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not enough memory" in err and "--capacity" in err
    assert snapshot(tmp_path) == before


def test_resume_missing_key_names_the_file(tmp_path, capsys, checkpoint_bytes):
    path = _ck_without(tmp_path, checkpoint_bytes, "replay")
    before = snapshot(tmp_path)
    assert main(["train", "--resume", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "'replay'" in err
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["train", "--out", "/dev/null/x", "--no-progress"], "/dev/null"),
        (["train", "--resume", "PICKLE"], "pickle"),
    ],
)
def test_as_a_subprocess(tmp_path, argv, needle):
    if "PICKLE" in argv:
        argv = [a.replace("PICKLE", str(_old_pickle_ck(tmp_path, b""))) for a in argv]
    before = snapshot(tmp_path)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "refcla", *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("refcla train: error: ") and needle in lines[0]
    assert snapshot(tmp_path) == before
    assert not (tmp_path / "pwned").exists()
