"""refcla.threads: the BLAS thread limit is applied, restored and validated."""

from __future__ import annotations

import numpy as np
import pytest

from refcla.threads import blas_threads, check_threads, current_blas_threads


def test_blas_threads_limits_and_restores():
    before = current_blas_threads()
    assert before, "NumPy's BLAS should be visible to threadpoolctl"
    with blas_threads(1):
        assert set(current_blas_threads().values()) == {1}
        a = np.ones((64, 64))
        assert (a @ a)[0, 0] == 64.0
    assert current_blas_threads() == before


def test_none_leaves_blas_alone():
    before = current_blas_threads()
    with blas_threads(None):
        assert current_blas_threads() == before


@pytest.mark.parametrize(
    ("value", "error"), [(0, ValueError), (-2, ValueError), (1.0, TypeError), (True, TypeError)]
)
def test_bad_thread_counts_are_refused(value, error):
    with pytest.raises(error, match="threads must be an int >= 1 or None"):
        check_threads(value)
    with pytest.raises(error):
        with blas_threads(value):
            pass
