"""BLAS threads: refcla decides them, not the machine it happens to run on.

NumPy's OpenBLAS starts as many threads as the machine has cores. For the small matrix
products of DDPG (a 64 × 400 by 400 × 300 product takes about 0.1 ms) threads pay off
only on an idle machine, and with one other busy process they cost ten times the
single-thread time; they also change the order of the sums, so that a run's bits would
depend on the machine's core count (decision T11). refcla therefore runs its training,
sweeps and golden commands with **one** BLAS thread unless told otherwise
(``TrainConfig.threads``, ``refcla train --threads N``).

:func:`blas_threads` is the context manager behind that, for library users who build
their own loop::

    from refcla.threads import blas_threads

    with blas_threads(1):
        ...  # every BLAS call in here runs on one thread

It uses `threadpoolctl <https://github.com/joblib/threadpoolctl>`_, which finds every
BLAS library loaded in the process (NumPy's and SciPy's OpenBLAS, MKL, BLIS) and sets
their thread counts at run time, whatever ``OPENBLAS_NUM_THREADS`` says, and restores
them on exit.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from refcla.checks import check_int

__all__ = ["DEFAULT_THREADS", "blas_threads", "check_threads", "current_blas_threads"]

#: BLAS threads refcla uses by default: one, so that bits never depend on the machine.
DEFAULT_THREADS = 1


def check_threads(threads: object, name: str = "threads") -> int | None:
    """Return ``threads`` if it is ``None`` (leave BLAS alone) or an int >= 1, else raise."""
    return check_int(threads, name, 1, allow_none=True)


@contextlib.contextmanager
def blas_threads(threads: int | None = DEFAULT_THREADS) -> Iterator[None]:
    """Limit every loaded BLAS library to ``threads`` threads for the duration.

    ``None`` leaves the libraries as they are (the machine's default). NumPy is imported
    first, so that its BLAS is loaded and limited.
    """
    threads = check_threads(threads)
    if threads is None:
        yield
        return
    import numpy  # noqa: F401 - load NumPy's BLAS before limiting it
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=threads, user_api="blas"):
        yield


def current_blas_threads() -> dict[str, int]:
    """``{library file name: threads}`` of every loaded BLAS library (for logs and tests)."""
    from pathlib import Path

    from threadpoolctl import threadpool_info

    return {
        Path(i["filepath"]).name: int(i["num_threads"])
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    }
