"""refcla.checks: one rule and one message shape per kind of value."""

from __future__ import annotations

import numpy as np
import pytest

from refcla import checks


@pytest.mark.parametrize("x", [0, 7, np.int64(3), np.uint8(2)])
def test_integers_pass_as_int(x):
    assert checks.check_int(x, "n", 0) == int(x) and type(checks.check_int(x, "n")) is int


@pytest.mark.parametrize("x", [True, np.bool_(True), 1.0, "1", None, np.float64(2.0)])
def test_non_integers_are_type_errors_naming_the_field(x):
    with pytest.raises(TypeError, match=r"^capacity must be an int >= 1, got "):
        checks.check_int(x, "capacity", 1)


def test_integer_ranges():
    assert checks.check_int(None, "n", 1, allow_none=True) is None
    with pytest.raises(ValueError, match=r"^n must be an int in \[1, 3\], got 4$"):
        checks.check_int(4, "n", 1, 3)
    with pytest.raises(ValueError, match=r"^seed must be an int >= 0, got -1$"):
        checks.check_int(-1, "seed", 0)


def test_reals_and_their_intervals():
    assert checks.check_real(1, "phi", 0, 1, low_open=True) == 1.0
    for bad in (0.0, 1.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"^phi must be a finite real number in \(0, 1\]"):
            checks.check_real(bad, "phi", 0, 1, low_open=True)
    for bad in (True, "0.5", None):
        with pytest.raises(TypeError, match="^phi must be a finite real number"):
            checks.check_real(bad, "phi", 0, 1, low_open=True)
    assert checks.check_real(None, "C", 0, allow_none=True) is None


def test_bools_choices_dtypes_and_generators():
    assert checks.check_bool(np.bool_(False), "done") is False
    with pytest.raises(TypeError, match="^done must be True or False, got int 1$"):
        checks.check_bool(1, "done")
    assert checks.check_choice("batch", "weight_norm", ("batch", "global")) == "batch"
    with pytest.raises(ValueError, match=r"^weight_norm must be one of \['batch', 'global'\]"):
        checks.check_choice("max", "weight_norm", ("batch", "global"))
    for value in ("float32", np.float32, np.dtype("float32")):
        assert checks.check_dtype(value) == "float32"
    assert checks.check_dtype(float) == "float64"
    with pytest.raises(ValueError, match="^dtype must be one of"):
        checks.check_dtype(np.int64)
    with pytest.raises(TypeError, match="^dtype must be one of"):
        checks.check_dtype(3)
    rng = np.random.default_rng(0)
    assert checks.check_rng(rng) is rng
    with pytest.raises(TypeError, match="^rng must be a numpy.random.Generator, got int$"):
        checks.check_rng(0)


def test_the_module_imports_no_numpy():
    import subprocess
    import sys

    code = "import sys, refcla.checks; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
