"""The primitives the laws are written in: the float and the array versions agree."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.mathops import ARRAY, SCALAR, ops_for, wrap_angle

angles = st.floats(-100.0, 100.0, allow_nan=False)
small = st.floats(-0.6, 0.6, allow_nan=False)


def test_ops_for_picks_arrays_when_any_argument_is_one():
    assert ops_for(1.0, 2) is SCALAR
    assert ops_for(np.float64(1.0)) is SCALAR
    assert ops_for(1.0, np.zeros(2)) is ARRAY


@given(x=angles)
def test_wrap_lands_in_the_half_open_interval_and_agrees(x):
    for value in (SCALAR.wrap(x), float(ARRAY.wrap(np.array([x]))[0])):
        assert -math.pi <= value < math.pi
        assert math.cos(value) == pytest.approx(math.cos(x), abs=1e-12)
        assert math.sin(value) == pytest.approx(math.sin(x), abs=1e-12)


@pytest.mark.parametrize("x", [math.pi, -math.pi, 3 * math.pi, math.nextafter(math.pi, 0.0)])
def test_wrap_at_the_bounds(x):
    assert -math.pi <= wrap_angle(x) < math.pi
    assert -math.pi <= wrap_angle(np.array(x)) < math.pi


@given(x=angles)
def test_cos_sin_agree_to_rounding(x):
    c, s = ARRAY.cos_sin(np.array([x]))
    assert (c[0], s[0]) == pytest.approx(SCALAR.cos_sin(x), abs=1e-15 * max(1.0, abs(x)))


@given(x=st.one_of(small, st.floats(-3.0, 3.0, allow_nan=False)))
def test_sinc_agrees_to_rounding(x):
    assert float(ARRAY.sinc(np.array([x]))[0]) == pytest.approx(SCALAR.sinc(x), rel=1e-15)


@pytest.mark.parametrize("x", [0.0, -0.0, 1e-300, -1e-300, 5e-324])
def test_sinc_at_and_near_zero_is_one(x):
    assert SCALAR.sinc(x) == 1.0
    assert float(ARRAY.sinc(np.array(x))) == 1.0


@given(x=st.one_of(st.floats(0.0, 0.6), st.floats(0.0, 2 * math.pi), st.just(0.0), st.just(5e-324)))
def test_cos_sin_sinc_agrees_with_the_three_to_rounding(x):
    c, s, r = (float(value[0]) for value in ARRAY.cos_sin_sinc(np.array([x])))
    assert SCALAR.cos_sin_sinc(x) == (math.cos(x), math.sin(x), SCALAR.sinc(x))
    assert c == pytest.approx(math.cos(x), abs=1e-15)
    assert s == pytest.approx(math.sin(x), abs=1e-15)
    assert r == pytest.approx(SCALAR.sinc(x), rel=1e-15)
    if x < 1e-300:  # the sine of (nearly) no turn: below any length, not 0/0
        assert (c, r) == (1.0, 1.0) and 0.0 <= s <= 2e-300


@pytest.mark.parametrize("dtype", [np.float32, np.float16, np.int64])
def test_sinc_and_cos_sin_sinc_of_other_dtypes_are_taken_in_double_precision(dtype):
    # 1e-300, the floor that keeps sinc(0) = 1, is 0 in float32: the argument is widened first.
    x = np.array([0, 1, 2], dtype=dtype)
    np.testing.assert_allclose(ARRAY.sinc(x), [1.0, math.sin(1.0), math.sin(2.0) / 2.0], rtol=1e-15)
    c, s, r = ARRAY.cos_sin_sinc(x)
    np.testing.assert_allclose(r, [1.0, math.sin(1.0), math.sin(2.0) / 2.0], rtol=1e-15)
    np.testing.assert_allclose(c, np.cos([0.0, 1.0, 2.0]), atol=1e-15)
    np.testing.assert_allclose(s, np.sin([0.0, 1.0, 2.0]), atol=1e-15)
