"""The action: normalised, clipped, scaled to (v, ω)."""

import math
import re

import numpy as np
import pytest

from multigoal_env.action import ActionScaling, make_action_space, read_action


def test_scaling_both_ways():
    scaling = ActionScaling(max_speed=2.0, max_turn_rate=4.0)
    assert scaling.inputs(np.array([0.5, -0.25])) == (1.0, -1.0)
    np.testing.assert_allclose(scaling.to_action(1.0, -1.0), [0.5, -0.25])
    np.testing.assert_allclose(scaling.to_action(10.0, -10.0), [1.0, -1.0])  # clipped
    batch = scaling.to_action(np.array([1.0, 4.0]), np.array([0.0, -8.0]))
    assert batch.dtype == np.float32
    np.testing.assert_allclose(batch, [[0.5, 0.0], [1.0, -1.0]])


def test_read_action_clips_and_accepts_lists():
    assert read_action([3.0, -0.5]) == (1.0, -0.5)
    assert read_action(np.array([0, 1], dtype=np.int64)) == (0.0, 1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_speed": 0.0}, "Expected `max_speed` to be positive and finite, actually: 0.0"),
        ({"max_turn_rate": math.nan}, "Expected `max_turn_rate` to be positive and finite, actually: nan"),
        ({"max_speed": True}, "Expected `max_speed` to be positive and finite, actually: True"),
    ],
)
def test_scaling_is_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ActionScaling(**kwargs)


def test_scale_is_elementwise_and_the_space_is_the_unit_box():
    scaling = ActionScaling(max_speed=2.0, max_turn_rate=4.0)
    assert scaling.scale(0.5, -0.25) == (1.0, -1.0)
    v, omega = scaling.scale(np.array([0.5, 1.0]), np.array([0.0, -1.0]))
    np.testing.assert_array_equal(v, [1.0, 2.0])
    np.testing.assert_array_equal(omega, [0.0, -4.0])
    space = make_action_space()
    assert space.shape == (2,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, [-1.0, -1.0])
    np.testing.assert_array_equal(space.high, [1.0, 1.0])


@pytest.mark.parametrize(
    "action",
    [[10**400, 0.0], (0, -(10**309)), ["1", "0"], [True, False], [1j, 0j]],
    ids=["huge int", "huge negative int", "strings", "bools", "complex"],
)
def test_entries_that_are_not_real_numbers_are_refused_not_cast(action):
    # A bool or complex array is refused; a list of them (or of strings NumPy would parse) too.
    with pytest.raises(ValueError, match=re.escape("Expected `action` to be 2 finite numbers, actually:")):
        read_action(action)
