"""Helpers of the property modules: call an adapter, narrow a strategy to its capabilities."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from refcla.golden.adapter import Skip


def call(adapter: Any, method: str, **inputs: Any) -> dict:
    """``adapter.call(method, inputs)``; a skipped method skips the test.

    A property only draws inputs the adapter's declared capabilities allow
    (:func:`allowed`), so a skip here means the method is missing or refused an input
    it did not declare; the message says how to declare it.
    """
    try:
        return adapter.call(method, inputs)
    except Skip as exc:
        pytest.skip(
            f"{method}: {exc} (if only some inputs are unsupported, declare them in the "
            "adapter's capabilities so the property narrows to the rest: "
            "docs/cross-check.md#capabilities)"
        )


def capabilities(adapter: Any) -> Any:
    """The client's :class:`~refcla.golden.capabilities.Capabilities`."""
    return adapter.capabilities()


def allowed(adapter: Any, method: str, name: str, candidates: list[Any]) -> list[Any]:
    """The candidate values of input ``name`` the adapter accepts; skips if none."""
    values = capabilities(adapter).allowed(method, name, candidates)
    if not values:
        pytest.skip(f"{method}: the adapter declares none of {name} = {candidates}")
    return values


def absent(adapter: Any, method: str) -> dict[str, str]:
    """Outputs of ``method`` that the adapter does not produce (declared or implied)."""
    return capabilities(adapter).absent_outputs(method)


def ints(x: Any) -> np.ndarray:
    """``x`` as an int64 array (lists of lists keep their shape)."""
    return np.asarray(x, dtype=np.int64)


def floats(x: Any) -> np.ndarray:
    """``x`` as a float64 array."""
    return np.asarray(x, dtype=np.float64)
