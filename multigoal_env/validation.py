"""Parameter checks, shared by every constructor: each error names the parameter and its value."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["as_real_array", "is_real", "non_negative", "positive", "positive_int"]


def is_real(value: Any) -> bool:
    """A real number: ``int``, ``float`` or a NumPy scalar of those kinds, not a ``bool``."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.integer, np.floating)
    )


def positive(name: str, value: Any) -> float:
    """``value`` as a float, if finite and > 0."""
    if not (is_real(value) and math.isfinite(value) and value > 0.0):
        raise ValueError(f"Expected `{name}` to be positive and finite, actually: {value!r}")
    return float(value)


def non_negative(name: str, value: Any) -> float:
    """``value`` as a float, if finite and >= 0."""
    if not (is_real(value) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f"Expected `{name}` to be non-negative and finite, actually: {value!r}")
    return float(value)


def positive_int(name: str, value: Any) -> int:
    """``value`` as an int, if an integer >= 1."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"Expected `{name}` to be a positive integer, actually: {value!r}")
    return int(value)


def as_real_array(value: Any) -> np.ndarray:
    """``value`` (numbers in a list, a tuple, nested) as a new float64 array; ``TypeError`` if its
    entries are bools, strings or complex numbers, which ``np.array(value, dtype=float)`` would
    cast or parse (``True`` as 1.0, ``"1"`` as 1.0) where an array of those kinds is refused;
    ``ValueError`` for a ragged nesting, ``OverflowError`` for an int no float holds."""
    raw = np.asarray(value)
    if raw.dtype.kind in "bUSc":
        raise TypeError(f"entries of kind {raw.dtype.kind!r}")
    return raw.astype(np.float64)
