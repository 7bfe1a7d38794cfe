"""Elementwise primitives written once for plain floats and for NumPy arrays.

The laws of this project (the unicycle flow, the two controllers, the target point B, the
switching rule) are elementwise: they hold robot by robot. They are written once, against the
small namespace :class:`Ops`, and run either on Python floats (one robot, where a NumPy call on a
3-vector costs more than the arithmetic it does) or on arrays of any shape (a batch of robots).
:func:`ops_for` picks the namespace from the arguments, so the same function body serves
``MultigoalUnicycleEnv`` and the batched vector environment.

Only what works unchanged on both kinds of value may appear in such a law: ``+ - * /``,
comparisons, ``&`` and ``|`` on booleans, ``abs``, and the members of :class:`Ops`. Never ``~``
(on a Python ``bool`` it is integer negation) and never ``if`` on a value that may be an array.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi


def _scalar_where(condition: Any, if_true: Any, if_false: Any) -> Any:
    return if_true if condition else if_false


def _scalar_sinc(x: float) -> float:
    # sin(x)/x has no cancellation: sin is correct to the last bit near 0, so the ratio is too.
    return math.sin(x) / x if x != 0.0 else 1.0


# NumPy evaluates float64 sin and cos one element at a time, and tan with SIMD where the CPU has
# AVX-512 (about 7 times faster on a batch there; element by element elsewhere, as fast as a sin:
# one tan still replaces a sin and a cos); so the array primitives go through the half-angle
# tangent t = tan(x/2): cos x = (1 - t²)/(1 + t²), sin x = 2t/(1 + t²), exact to a few units in
# the last place.


def _array_cos_sin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.tan(0.5 * x)
    t2 = t * t
    inverse = 1.0 / (1.0 + t2)
    return (1.0 - t2) * inverse, 2.0 * t * inverse


def _array_sinc(x: np.ndarray) -> np.ndarray:
    # sin(x)/x = (tan(u)/u) / (1 + tan²u) with u = |x|/2 (the ratio is even): no cancellation.
    # A u below 1e-300 (0 included) is raised to 1e-300, whose tangent is itself: the ratio is 1
    # there with no 0/0, as it is to rounding for every u that small.
    u = np.maximum(np.abs(np.asarray(x, dtype=np.float64)) * 0.5, 1e-300)  # (1e-300 is 0 in float32)
    t = np.tan(u)
    return (t / u) / (1.0 + t * t)


def _array_cos_sin_sinc(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # The three from one tangent t = tan(u), u = x/2 (x >= 0; raised to 2e-300 as in _array_sinc,
    # so that at x = 0 the sine is 2e-300 where it is 0: below any length the laws compare it with).
    u = np.maximum(np.asarray(x, dtype=np.float64) * 0.5, 1e-300)
    t = np.tan(u)
    t2 = t * t
    inverse = 1.0 / (1.0 + t2)
    return (1.0 - t2) * inverse, (t + t) * inverse, (t / u) * inverse


def _array_any(x: np.ndarray) -> Any:
    return x.any()  # the method: a third of np.any's time on the small arrays of a law


def _scalar_cos_sin(x: float) -> tuple[float, float]:
    return math.cos(x), math.sin(x)


def _scalar_cos_sin_sinc(x: float) -> tuple[float, float, float]:
    return math.cos(x), math.sin(x), _scalar_sinc(x)


def _scalar_wrap(angle: float) -> float:
    return (angle + math.pi) % TWO_PI - math.pi


_BELOW_PI = math.nextafter(math.pi, 0.0)


def _array_wrap(angle: np.ndarray) -> np.ndarray:
    # (a + π) mod 2π - π, with floor: a tenth of np.mod's time. Rounding can land a hair
    # outside [-π, π); such values are clamped in (they are within 1e-15 of the bound).
    wrapped = angle - TWO_PI * np.floor((angle + math.pi) * (1.0 / TWO_PI))
    return np.clip(wrapped, -math.pi, _BELOW_PI)


def _scalar_clip(x: float, low: float, high: float) -> float:
    return low if x < low else high if x > high else x


@dataclass(frozen=True)
class Ops:
    """The primitives a law may call, for one kind of value."""

    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    asin: Callable[[Any], Any]
    atan2: Callable[[Any, Any], Any]
    hypot: Callable[[Any, Any], Any]
    sqrt: Callable[[Any], Any]
    log: Callable[[Any], Any]
    sinc: Callable[[Any], Any]
    """``sin(x) / x``, with the value 1 at 0 (unnormalised, unlike ``numpy.sinc``)."""
    cos_sin: Callable[[Any], tuple[Any, Any]]
    """``(cos x, sin x)``."""
    cos_sin_sinc: Callable[[Any], tuple[Any, Any, Any]]
    """``(cos x, sin x, sin(x) / x)`` for ``x >= 0``, in one evaluation for arrays (where the sine
    of 0 comes out as 2e-300)."""
    wrap: Callable[[Any], Any]
    """An angle wrapped to ``[-pi, pi)``."""
    where: Callable[[Any, Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    minimum: Callable[[Any, Any], Any]
    clip: Callable[[Any, Any, Any], Any]
    any: Callable[[Any], bool]
    """Whether any element is true (a law skips a branch that no element takes)."""


SCALAR = Ops(
    sin=math.sin,
    cos=math.cos,
    asin=math.asin,
    atan2=math.atan2,
    hypot=math.hypot,
    sqrt=math.sqrt,
    log=math.log,
    sinc=_scalar_sinc,
    cos_sin=_scalar_cos_sin,
    cos_sin_sinc=_scalar_cos_sin_sinc,
    wrap=_scalar_wrap,
    where=_scalar_where,
    maximum=max,
    minimum=min,
    clip=_scalar_clip,
    any=bool,
)

ARRAY = Ops(
    sin=np.sin,
    cos=np.cos,
    asin=np.arcsin,
    atan2=np.arctan2,
    hypot=np.hypot,
    sqrt=np.sqrt,
    log=np.log,
    sinc=_array_sinc,
    cos_sin=_array_cos_sin,
    cos_sin_sinc=_array_cos_sin_sinc,
    wrap=_array_wrap,
    where=np.where,
    maximum=np.maximum,
    minimum=np.minimum,
    clip=np.clip,
    any=_array_any,
)


def ops_for(*values: Any) -> Ops:
    """:data:`ARRAY` if any value is a NumPy array, else :data:`SCALAR`.

    NumPy scalars (``np.float64``) count as floats: ``math`` accepts them and is faster.
    """
    for value in values:
        if isinstance(value, np.ndarray):
            return ARRAY
    return SCALAR


def wrap_angle(angle: Any) -> Any:
    """``angle`` wrapped to ``[-pi, pi)``, for floats or arrays."""
    return ops_for(angle).wrap(angle)
