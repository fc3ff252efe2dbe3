"""The stable argsort of Alg. 2 l. 4 against NumPy's stable sort."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from refcla.replay.sort_kernels import RUN, stable_argsort

pytestmark = pytest.mark.kernel

# Few distinct values make ties common; the lengths cross the run length and several
# merge widths.
_values = st.one_of(
    hnp.arrays(
        np.float64, st.integers(0, 5 * RUN), elements=st.sampled_from([0.0, -0.0, 1.0, 2.5, 1e-300])
    ),
    hnp.arrays(
        np.float64,
        st.integers(0, 5 * RUN),
        elements=st.floats(allow_nan=False, allow_infinity=True, width=64),
    ),
)


@given(_values)
def test_equals_numpy_stable_argsort(values):
    got = stable_argsort(values)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, np.argsort(values, kind="stable"))


@pytest.mark.parametrize("n", [0, 1, RUN - 1, RUN, RUN + 1, 669, 1000, 4099])
def test_sizes_of_the_replay_buffers(n):
    rng = np.random.default_rng(n)
    for values in (rng.random(n), rng.integers(0, 7, n).astype(np.float64), np.zeros(n)):
        np.testing.assert_array_equal(stable_argsort(values), np.argsort(values, kind="stable"))


def test_ties_keep_input_order():
    values = np.array([2.0, 1.0, 2.0, 1.0, 0.0, 2.0])
    np.testing.assert_array_equal(stable_argsort(values), [4, 1, 3, 0, 2, 5])
