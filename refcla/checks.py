"""Argument checks shared by every layer: one wording, one rule per kind of value.

A public constructor or method validates at the edge (GUIDE §3) and calls these; a
kernel then trusts its inputs. Each check returns the value in its canonical Python type
and raises ``TypeError`` for a value of the wrong type or ``ValueError`` for one outside
its range, with one message shape::

    capacity must be an int >= 1, got float 1.5
    phi must be a finite real number in (0, 1], got 0.0
    weight_norm must be one of ['batch', 'global'], got 'max'

Integers are ``int`` or NumPy integers, never ``bool``; reals are also ``float`` and NumPy
floats. The module imports no NumPy itself (``refcla memory`` and the CLI parser stay
light): NumPy scalars are recognised when NumPy is already loaded, which it is whenever
one could be passed.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable
from typing import Any

__all__ = [
    "is_int",
    "is_real",
    "show",
    "check_int",
    "check_real",
    "check_bool",
    "check_choice",
    "check_dtype",
    "check_rng",
]


def _numpy_kinds() -> tuple[tuple[type, ...], tuple[type, ...], tuple[type, ...]]:
    np = sys.modules.get("numpy")
    if np is None:
        return (), (), ()
    return (np.integer,), (np.floating,), (np.bool_,)


def is_int(x: object) -> bool:
    """True for an ``int`` or NumPy integer, never for a ``bool``."""
    ints, _, bools = _numpy_kinds()
    return isinstance(x, (int, *ints)) and not isinstance(x, (bool, *bools))


def is_real(x: object) -> bool:
    """True for an int, ``float`` or NumPy number, never for a ``bool``."""
    ints, floats, bools = _numpy_kinds()
    return isinstance(x, (int, float, *ints, *floats)) and not isinstance(x, (bool, *bools))


def show(x: object) -> str:
    """``"<type> <repr>"``, the "got ..." part of every message."""
    return f"{type(x).__name__} {x!r}"


def _range(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return ""


def check_int(
    value: object,
    name: str,
    low: int | None = None,
    high: int | None = None,
    *,
    allow_none: bool = False,
) -> int | None:
    """``value`` as an ``int`` in ``[low, high]`` (either bound may be ``None``)."""
    if value is None and allow_none:
        return None
    what = " ".join(filter(None, ("an int", _range(low, high, False, False))))
    what += " or None" if allow_none else ""
    if not is_int(value):
        raise TypeError(f"{name} must be {what}, got {show(value)}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return int(value)


def check_real(
    value: object,
    name: str,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    allow_none: bool = False,
) -> float | None:
    """``value`` as a finite ``float`` in the given interval (open or closed at each end)."""
    if value is None and allow_none:
        return None
    what = " ".join(filter(None, ("a finite real number", _range(low, high, low_open, high_open))))
    what += " or None" if allow_none else ""
    if not is_real(value):
        raise TypeError(f"{name} must be {what}, got {show(value)}")
    v = float(value)
    bad = not math.isfinite(v)
    bad = bad or (low is not None and (v <= low if low_open else v < low))
    bad = bad or (high is not None and (v >= high if high_open else v > high))
    if bad:
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return v


def check_bool(value: object, name: str) -> bool:
    """``value`` as a ``bool`` (``True``/``False`` or a NumPy bool, never an int)."""
    _, _, bools = _numpy_kinds()
    if not isinstance(value, (bool, *bools)):
        raise TypeError(f"{name} must be True or False, got {show(value)}")
    return bool(value)


def check_choice(value: object, name: str, choices: Iterable[str]) -> str:
    """``value`` as one of the strings ``choices``."""
    allowed = list(choices)
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {allowed}, got {show(value)}")
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


#: The precisions refcla computes in (the paper counts double words; float32 is an option).
DTYPES = ("float64", "float32")


#: NumPy's other spellings of the two precisions, read without NumPy.
_DTYPE_SPELLINGS = {
    "f8": "float64",
    "<f8": "float64",
    "d": "float64",
    "double": "float64",
    "f4": "float32",
    "<f4": "float32",
    "f": "float32",
    "single": "float32",
}


def check_dtype(value: object, name: str = "dtype") -> str:
    """``"float64"`` or ``"float32"`` from a name (or NumPy spelling), ``float``, NumPy type
    or dtype."""
    if isinstance(value, str):
        return check_choice(_DTYPE_SPELLINGS.get(value, value), name, DTYPES)
    if value is float:
        return "float64"
    np = sys.modules.get("numpy")
    if np is not None:
        try:
            dtype_name = np.dtype(value).name
        except TypeError:
            dtype_name = None
        if dtype_name in DTYPES:
            return dtype_name
        if dtype_name is not None:
            raise ValueError(f"{name} must be one of {list(DTYPES)}, got {dtype_name}")
    raise TypeError(f"{name} must be one of {list(DTYPES)}, got {show(value)}")


def check_rng(value: Any, name: str = "rng") -> Any:
    """``value`` if it is a ``numpy.random.Generator`` (randomness is an input, GUIDE §3)."""
    np = sys.modules.get("numpy")
    if np is None or not isinstance(value, np.random.Generator):
        raise TypeError(f"{name} must be a numpy.random.Generator, got {type(value).__name__}")
    return value
