"""The exact zero-order-hold flow of the unicycle."""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.dynamics import flow, step

finite = st.floats(-50.0, 50.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)
speeds = st.floats(-3.0, 3.0, allow_nan=False)
rates = st.floats(-20.0, 20.0, allow_nan=False)


def test_flow_straight_segment():
    # After 2 s at 1.5 m/s heading 30°, the robot is 3 m along that heading.
    x, y, theta = flow(1.0, -2.0, math.pi / 6, 1.5, 0.0, 2.0)
    assert x == pytest.approx(1.0 + 3.0 * math.cos(math.pi / 6), abs=1e-15)
    assert y == pytest.approx(-2.0 + 3.0 * math.sin(math.pi / 6), abs=1e-15)
    assert theta == math.pi / 6


def test_flow_full_circle_returns_to_start():
    # v / ω = 0.5 m radius, one full turn in 2π / ω seconds.
    omega = 2.0
    x, y, theta = flow(0.3, 0.4, 1.0, 1.0, omega, 2.0 * math.pi / omega)
    assert (x, y) == pytest.approx((0.3, 0.4), abs=1e-14)
    assert theta == pytest.approx(1.0 + 2.0 * math.pi)


def test_flow_quarter_circle_closed_form():
    # Radius v/ω = 1, from (0, 0) heading +x, turning left by π/2: ends at (1, 1) heading +y.
    x, y, theta = flow(0.0, 0.0, 0.0, 1.0, 1.0, math.pi / 2)
    assert (x, y, theta) == pytest.approx((1.0, 1.0, math.pi / 2), abs=1e-15)


def test_flow_turn_on_the_spot():
    assert flow(1.0, 2.0, 0.5, 0.0, 3.0, 0.1) == pytest.approx((1.0, 2.0, 0.8))


@given(x=finite, y=finite, theta=angles, v=speeds, omega=rates)
def test_flow_matches_textbook_form_away_from_straight_motion(x, y, theta, v, omega):
    dt = 0.05
    if abs(omega * dt) < 1e-3:
        omega = 1.0
    theta_next = theta + omega * dt
    expected = (
        x + v / omega * (math.sin(theta_next) - math.sin(theta)),
        y - v / omega * (math.cos(theta_next) - math.cos(theta)),
        theta_next,
    )
    assert flow(x, y, theta, v, omega, dt) == pytest.approx(expected, rel=1e-9, abs=1e-9)


@given(theta=angles, v=speeds, omega_dt=st.floats(-1e-6, 1e-6, allow_nan=False))
def test_flow_is_accurate_as_turn_vanishes(theta, v, omega_dt):
    # Against the series x⁺ - x = v dt (cos θ - sin θ · φ/2 - cos θ · φ²/6 + ...), φ = ω dt:
    # exact to rounding relative to the step length v dt (no cancellation as φ -> 0).
    dt = 0.05
    phi = omega_dt
    x, y, _ = flow(0.0, 0.0, theta, v, phi / dt, dt)
    ex = v * dt * (math.cos(theta) - math.sin(theta) * phi / 2 - math.cos(theta) * phi**2 / 6)
    ey = v * dt * (math.sin(theta) + math.cos(theta) * phi / 2 - math.sin(theta) * phi**2 / 6)
    tolerance = max(1e-14 * abs(v) * dt, 1e-300)
    assert abs(x - ex) <= tolerance
    assert abs(y - ey) <= tolerance


@given(
    states=st.lists(st.tuples(finite, finite, angles), min_size=1, max_size=20),
    data=st.data(),
)
def test_step_batch_equals_single_path(states, data):
    n = len(states)
    v = np.array(data.draw(st.lists(speeds, min_size=n, max_size=n)))
    omega = np.array(data.draw(st.lists(rates, min_size=n, max_size=n)))
    batch = step(np.array(states), v, omega, 0.05)
    for i, (x, y, theta) in enumerate(states):
        single = flow(x, y, theta, float(v[i]), float(omega[i]), 0.05)
        np.testing.assert_allclose(batch[i], single, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(
            step(np.array(states[i]), v[i], omega[i], 0.05), single, rtol=1e-14, atol=1e-14
        )


def test_step_broadcasts_scalar_inputs():
    states = np.zeros((4, 3))
    assert step(states, 1.0, 0.0, 0.5).shape == (4, 3)
    np.testing.assert_allclose(step(states, 1.0, 0.0, 0.5)[:, 0], 0.5)


def test_step_rejects_wrong_shape():
    with pytest.raises(ValueError, match=re.escape("Expected `states` of shape (3,) or (n, 3)")):
        step(np.zeros((4, 2)), 1.0, 0.0, 0.1)
