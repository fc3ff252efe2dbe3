"""The ``refcla`` command line: ``refcla train | sweep | golden | conformance | memory``.

The parser is built from the standard library only, and each sub-command imports
its implementation when it runs, so ``refcla --help`` and ``refcla --version``
never load NumPy, Numba or MuJoCo.

Every failure is one line on stderr, ``refcla <command>: error: <message>``, naming the
argument or the file, and the exit code says what kind of failure it was (``EXIT_CODES``,
decision CK9).
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from refcla import __version__
from refcla.envs import tasks
from refcla.replay.config import ReplayConfig
from refcla.replay.memory import SCHEME_NAMES

# The choices come from the task table and the replay layer's scheme names, both free of
# NumPy, so that ``refcla --help`` stays light (refcla.replay.schemes would load kernels).
#: The paper's tasks (``refcla memory``), every task (``refcla train``), the schemes.
TASKS = tasks.PAPER_TASKS
ALL_TASKS = tasks.TASK_NAMES
SCHEMES = SCHEME_NAMES

#: Exit codes of every ``refcla`` command (decision CK9).
EXIT_CODES = {
    0: "success",
    1: "a check or test failed (golden verify/check, conformance), or an internal error",
    2: "usage, configuration or file error (nothing was run)",
    3: "the training run diverged (diverged.txt written, last good checkpoint kept)",
    130: "interrupted (Ctrl-C); a train run keeps its last checkpoint",
}

_EPILOG = "exit codes:\n" + "\n".join(f"  {code:<4} {text}" for code, text in EXIT_CODES.items())

#: Commands whose BLAS work runs on one thread (decision T11); a training run sets its own.
_ONE_BLAS_THREAD = ("golden", "conformance")
#: The train flags that define a run's identity: with --resume they must match the
#: checkpoint (only --steps may change; decision CK3).
_IDENTITY_FLAGS = ("task", "scheme", "capacity", "seed", "phi", "dtype", "threads")


class UsageError(ValueError):
    """A command-line mistake; the message names the flag (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    """``argparse`` with one-line errors: ``<prog>: error: <message>`` and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _cmd_memory(args: argparse.Namespace) -> int:
    from refcla.replay import memory

    report = memory.memory_report(
        task=args.task, scheme=args.scheme, capacity=args.capacity, n_segments=args.segments
    )
    print(memory.format_report(report, as_json=args.json))
    return 0


def _read_config_file(name: str) -> dict:
    """The JSON object of ``--config``; every problem is a ``UsageError`` naming the file."""
    import json

    path = Path(name)
    if path.is_dir():
        raise UsageError(f"--config {name} is a folder, not a JSON file")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UsageError(f"--config {name}: no such file") from None
    except UnicodeDecodeError as exc:
        raise UsageError(f"--config {name} is not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise UsageError(f"--config {name}: {exc.strerror or exc}") from None
    try:
        fields = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"--config {name} is not valid JSON: {exc}") from None
    if not isinstance(fields, dict):
        raise UsageError(f"--config {name} must hold a JSON object of TrainConfig fields")
    return fields


def _config_fields(args: argparse.Namespace) -> tuple[dict, dict]:
    """TrainConfig fields from --config, the named flags and --set; and the flag of each."""
    from refcla.run.spec import parse_value

    fields: dict = {}
    source: dict = {}
    if args.config:
        for k, v in _read_config_file(args.config).items():
            fields[k] = v
            source[k] = f"--config {args.config}"
    for name in _IDENTITY_FLAGS + ("steps",):
        value = getattr(args, name)
        if value is not None:
            fields[name] = value
            source[name] = f"--{name}"
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        key = key.replace("-", "_")
        fields[key] = parse_value(value)
        source[key] = f"--set {key}"
    return fields, source


def _check_out(out: Path, *, allow_existing: bool, overwrite: bool) -> list[Path]:
    """Check ``--out`` before anything is written; return the files ``--overwrite`` clears.

    A folder that does not exist yet must be creatable (its nearest existing ancestor a
    writable folder). An existing folder must be writable and empty, unless
    ``allow_existing`` (resuming into the checkpoint's own folder) or ``overwrite``
    (then it may hold only refcla's own run files, which are returned; decision CK4).
    """
    from refcla.run.train import RUN_FILES

    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    if not out.exists():
        parent = out
        while not parent.exists():
            if parent == parent.parent:
                break
            parent = parent.parent
        if not parent.is_dir():
            raise UsageError(f"--out {out}: {parent} is not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise UsageError(f"--out {out}: cannot create it, {parent} is not writable")
        return []
    if not os.access(out, os.W_OK | os.X_OK):
        raise UsageError(f"--out {out} is not writable")
    # The sweep runner's lock file (decision K4) is not content and is never removed.
    entries = sorted(e for e in out.iterdir() if e.name != ".lock")
    if not entries or allow_existing:
        return []
    if not overwrite:
        raise UsageError(
            f"--out {out} is not empty; pass --resume {out}/checkpoint.npz to continue "
            "that run, --overwrite to replace it, or another --out"
        )
    foreign = [e for e in entries if e.name not in RUN_FILES or not e.is_file()]
    if foreign:
        raise UsageError(
            f"--out {out} holds {foreign[0].name!r}, which refcla did not write; "
            "--overwrite removes only run files, so move it or choose another --out"
        )
    return entries


def _resume(args: argparse.Namespace):
    """The trainer and output folder of ``refcla train --resume``."""
    from refcla.run.train import CheckpointError, TrainConfig, Trainer, load_checkpoint

    if args.overwrite:
        raise UsageError("--overwrite cannot be combined with --resume")
    ck = Path(args.resume)
    if ck.is_dir():
        raise UsageError(f"--resume {ck} is a folder; give the checkpoint file in it")
    if not ck.exists():
        raise UsageError(f"--resume {ck}: no such file")
    state = load_checkpoint(ck)
    saved = state.get("config") if isinstance(state, dict) else None
    if not isinstance(saved, dict):
        raise CheckpointError(f"{ck} is not a refcla training checkpoint")
    fields, source = _config_fields(args)
    fields.pop("steps", None)
    try:
        current = TrainConfig.from_dict(saved)
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{ck} holds an invalid config: {exc}") from exc
    wanted = TrainConfig.from_dict({**saved, **fields})  # names a bad field first
    have_all, want_all = current.to_dict(), wanted.to_dict()
    for key, value in fields.items():
        if key == "notes":
            continue
        have = have_all[key]
        if key == "capacity":
            same = wanted.resolved_capacity() == current.resolved_capacity()
        else:
            same = want_all[key] == have
        if not same:
            raise UsageError(
                f"{source[key]} ({value!r}) would change the run being resumed "
                f"({key} = {have!r} in {ck}); only --steps may change with --resume"
            )
    done = state.get("t")
    if args.steps is not None and isinstance(done, int) and args.steps < done:
        raise UsageError(
            f"--steps {args.steps} is less than the {done} steps {ck} has already taken"
        )
    trainer = Trainer.from_state(state, ck, steps=args.steps)
    out = Path(args.out) if args.out else ck.parent
    same = out.exists() and out.resolve() == ck.parent.resolve()
    _check_out(out, allow_existing=same, overwrite=False)
    return trainer, out


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from refcla.run.train import CHECKPOINT_NAME, DivergenceError, TrainConfig, Trainer

    if args.resume:
        trainer, out = _resume(args)
        clear: list[Path] = []
    else:
        fields, _ = _config_fields(args)
        config = TrainConfig.from_dict(fields)
        out = Path(args.out) if args.out else Path("runs") / config.run_name()
        clear = _check_out(out, allow_existing=False, overwrite=args.overwrite)
        trainer = Trainer(config)  # allocates; fails before anything is written
    for note in trainer.config.notes():
        print(f"refcla train: note: {note}", file=sys.stderr)
    from refcla.run.lock import RunLockedError, run_lock

    try:
        with run_lock(out):  # one writer per run folder, sweeps included (decision K4)
            for path in clear:
                path.unlink()
            summary = trainer.run(out, progress=not args.no_progress)
    except RunLockedError as exc:
        raise UsageError(f"--out {exc}") from None
    except DivergenceError as exc:
        print(f"refcla train: diverged: {exc}; last good checkpoint kept in {out}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        ck = out / CHECKPOINT_NAME
        hint = f"; resume with refcla train --resume {ck}" if ck.exists() else ""
        print(f"refcla train: interrupted{hint}", file=sys.stderr)
        return 130
    print(json.dumps(summary, indent=2))
    print(f"results in {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``refcla`` command."""
    parser = _Parser(
        prog="refcla",
        description="Reference PER + CLA (Shen & Tsai, SiPS 2019) in DDPG on dm_control.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"refcla {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "train",
        help="train DDPG with a replay scheme (Algorithm 1)",
        description="Train DDPG with a replay scheme (Algorithm 1). The default folder is "
        "runs/<task>-<scheme>-N<capacity>-seed<seed>, plus -<hash> of the other fields "
        "that differ from their defaults (steps excepted). A non-empty --out is refused "
        "unless --resume or --overwrite.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--task", choices=ALL_TASKS, default=None, help="default: inverted_pendulum")
    p.add_argument("--scheme", choices=SCHEMES, default=None, help="default: per+cla")
    p.add_argument("--capacity", type=int, default=None, help="buffer size N (task default)")
    p.add_argument("--steps", type=int, default=None, help="environment steps (default 50000)")
    p.add_argument("--seed", type=int, default=None, help="root seed (default 0)")
    p.add_argument("--phi", type=float, default=None, help="CLA segmentation fraction φ")
    p.add_argument("--dtype", choices=("float64", "float32"), default=None)
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="BLAS threads (default 1: the same bits on every machine; see config.json notes)",
    )
    p.add_argument("--out", default=None, help="output folder (default runs/...)")
    p.add_argument("--config", default=None, help="JSON file of TrainConfig fields")
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="any TrainConfig field, repeatable"
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="CHECKPOINT",
        help="continue from a checkpoint.npz; only --steps (>= steps done) may change",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run in a non-empty --out (removes only refcla's run files)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("memory", help="Eq. (10) and Table I memory accounting")
    task = "inverted_double_pendulum"
    p.add_argument("--task", choices=TASKS, default=task)
    p.add_argument("--scheme", choices=SCHEMES, default="per+cla")
    p.add_argument(
        "--capacity",
        type=int,
        default=tasks.TASKS[task].default_capacity,
        help="buffer size N (or M for PER)",
    )
    p.add_argument(
        "--segments", type=int, default=ReplayConfig().n_segments, help="number of segments S"
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_memory)

    from refcla.golden.cli import add_conformance_parser, add_golden_parser
    from refcla.run.sweep import add_sweep_parser

    add_sweep_parser(sub)
    add_golden_parser(sub)
    add_conformance_parser(sub)
    return parser


def _describe(exc: BaseException) -> str:
    """One line for an exception, naming the file of an ``OSError``."""
    if isinstance(exc, OSError):
        what = {
            errno.EROFS: "read-only file system",
            errno.EACCES: "permission denied",
            errno.EPERM: "operation not permitted",
            errno.ENOSPC: "no space left on device",
        }.get(exc.errno, exc.strerror or type(exc).__name__)
        target = exc.filename if exc.filename is not None else "a file"
        extra = f" -> {exc.filename2}" if exc.filename2 else ""
        return f"{target}{extra}: {what}"
    if isinstance(exc, MemoryError):
        detail = str(exc) or "allocation failed"
        return f"not enough memory ({detail}); try a smaller --capacity"
    text = str(exc) or type(exc).__name__
    return " ".join(text.split())  # one line


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``refcla`` console script; returns the exit code (``EXIT_CODES``)."""
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if extra:  # name the sub-command in the one line, as its own errors do
        prog = f"refcla {args.command}" if getattr(args, "command", None) else "refcla"
        print(
            f"{prog}: error: unrecognized arguments: {' '.join(extra)} (see {prog} --help)",
            file=sys.stderr,
        )
        return 2
    # refcla never renders: keep dm_control from probing for a display on import.
    os.environ.setdefault("MUJOCO_GL", "disable")
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    prog = f"refcla {args.command}"
    try:
        if args.command in _ONE_BLAS_THREAD:  # train and sweep runs: TrainConfig.threads
            from refcla.threads import blas_threads

            with blas_threads(1):
                code = int(args.func(args) or 0)
        else:
            code = int(args.func(args) or 0)
        # Output still in the buffer (stdout to a pipe is block-buffered) meets a closed
        # pipe here, inside the handler below, not in the interpreter's exit flush.
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`refcla memory | head`): exit quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the exit's own flush does not fail too
        return 141  # 128 + SIGPIPE, as a shell reports a tool killed by the broken pipe
    except FloatingPointError as exc:  # DivergenceError outside a train run
        print(f"{prog}: diverged: {_describe(exc)}", file=sys.stderr)
        return 3
    except (ValueError, TypeError, OSError, MemoryError) as exc:
        print(f"{prog}: error: {_describe(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: still one line, with the type to report it by
        if os.environ.get("REFCLA_TRACEBACK"):
            raise
        print(
            f"{prog}: internal error: {type(exc).__name__}: {_describe(exc)} "
            "(set REFCLA_TRACEBACK=1 for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
