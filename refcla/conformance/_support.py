"""Helpers of the property modules: call an adapter method or skip the property."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from refcla.golden.adapter import Skip


def call(adapter: Any, method: str, **inputs: Any) -> dict:
    """``adapter.call(method, inputs)``; a skipped method skips the test."""
    try:
        return adapter.call(method, inputs)
    except Skip as exc:
        pytest.skip(f"{method}: {exc}")


def ints(x: Any) -> np.ndarray:
    """``x`` as a 1-D int64 array (list of lists keep their shape)."""
    return np.asarray(x, dtype=np.int64)


def floats(x: Any) -> np.ndarray:
    """``x`` as a float64 array."""
    return np.asarray(x, dtype=np.float64)
