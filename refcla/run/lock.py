"""The run-folder lock: one writer per run folder, sweeps and ``refcla train`` alike.

Whoever trains into a run folder holds an exclusive ``flock`` on ``<run dir>/.lock``
(:func:`run_lock`; the file records the holder's pid): the worker of a sweep for the
duration of the run, and :func:`train_run` itself. A second sweep, or a ``train_run``,
on a folder that is locked fails that run with :class:`RunLockedError` ("run folder ...
is locked by pid N") and writes nothing into it; the sweep's other runs go on. The lock
is released by the kernel when its holder exits, however it exits.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["LOCK_NAME", "RunLockedError", "locked_message", "run_lock"]


#: Name of the lock file in a run folder.
LOCK_NAME = ".lock"

# Run folders whose lock this process holds: real path -> lock file descriptor. A flock
# belongs to an open file, so a second open in the same process would conflict with the
# first; run_lock is re-entrant instead (the sweep worker, then train_run, take it).
_HELD_LOCKS: dict[str, int] = {}


class RunLockedError(RuntimeError):
    """A run folder is locked by another writer (a sweep worker or a ``train_run``)."""


def _lock_holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 64).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    return text if text.isdigit() else "?"


@contextlib.contextmanager
def run_lock(run_dir: str | os.PathLike) -> Iterator[Path]:
    """Hold the exclusive lock of ``run_dir`` (``run_dir/.lock``, created if needed).

    Non-blocking: raises :class:`RunLockedError` naming the folder and the holder's pid
    when another process (or another open of the lock file) holds it. The lock file
    then is left as it was. Re-entrant within one process. ``run_dir`` is created when
    missing. Without ``fcntl`` (Windows) nothing is locked.
    """
    path = Path(run_dir)
    key = os.path.realpath(path)
    if key in _HELD_LOCKS:
        yield path
        return
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory locks
        yield path
        return
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _lock_holder(fd)
        os.close(fd)
        raise RunLockedError(
            f"run folder {path} is locked by pid {holder} (another sweep or training is "
            "writing into it)"
        ) from None
    except BaseException:
        os.close(fd)
        raise
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD_LOCKS[key] = fd
        yield path
    finally:
        _HELD_LOCKS.pop(key, None)
        os.close(fd)  # releases the flock


def locked_message(run_dir: Path) -> str | None:
    """The :class:`RunLockedError` text if another writer holds ``run_dir``, else None."""
    if not run_dir.is_dir() or not (run_dir / LOCK_NAME).exists():
        return None
    try:
        with run_lock(run_dir):
            return None
    except RunLockedError as exc:
        return str(exc)
