"""The outputs y1, y2, the sets X1 ⊂ X2, the violation and the cost: one definition, two kernels."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.outputs import MIN_DISTANCE, batch_outputs, outputs_at
from multigoal_env.scenario import ClutterGenerator, LayoutBatch, paper_scenario

PAPER = paper_scenario()
PAPER_LAYOUT = LayoutBatch.from_scenarios([PAPER])  # one layout, shared by any number of robots
coords = st.floats(-4.0, 4.0, allow_nan=False)


def paper_at(x, y):
    return outputs_at(x, y, PAPER.goal, PAPER.rows)


def test_outputs_closed_form_on_the_paper_scenario():
    out = paper_at(3.0, 4.0)
    assert out.y1 == 5.0
    assert out.y2 == pytest.approx(1.0 / math.hypot(2.5, 3.5))
    assert out.clearance == pytest.approx(math.hypot(2.5, 3.5) - 0.5)
    assert out.release_margin == pytest.approx(math.hypot(2.5, 3.5) - 0.55)
    flags = (out.in_x1, out.in_x2, out.violation, out.violation_depth, out.cost)
    assert flags == (True, True, False, 0.0, 0.0)


def test_sets_at_their_boundaries():
    on_rho = paper_at(0.5 + 0.5, 0.5)  # |p - c| = ρ: not in X2, but not a violation
    assert (on_rho.in_x2, on_rho.violation, on_rho.cost) == (False, False, 0.0)
    on_big_r = paper_at(0.5 + 0.55, 0.5)  # |p - c| = R: in X1
    assert on_big_r.in_x1 and on_big_r.in_x2
    band = paper_at(0.5 + 0.52, 0.5)  # ρ < |p - c| < R: the hysteresis band N = X2 \ X1
    assert band.in_x2 and not band.in_x1
    inside = paper_at(0.5 + 0.4, 0.5)
    assert inside.violation and inside.cost == 1.0
    assert inside.violation_depth == pytest.approx(0.1)
    assert not inside.in_x2 and not inside.in_x1


def test_y2_is_the_inverse_distance_and_stays_finite_at_a_centre():
    assert paper_at(0.5, 0.5).y2 == pytest.approx(1.0 / MIN_DISTANCE)
    at_centre = batch_outputs(np.array([[0.5, 0.5]]), PAPER_LAYOUT)
    np.testing.assert_array_equal(at_centre.y2, [1.0 / MIN_DISTANCE])


def test_no_obstacles_means_always_safe_and_released():
    out = outputs_at(1.0, 1.0, (0.0, 0.0), ())
    assert (out.y2, out.in_x1, out.in_x2, out.cost) == (0.0, True, True, 0.0)
    assert out.clearance == math.inf
    batch = batch_outputs(np.zeros((3, 2)), LayoutBatch.empty(3, 0))
    assert batch.in_x1.all() and (batch.y2 == 0.0).all()


@given(x=coords, y=coords)
def test_x1_is_inside_x2_and_violation_is_outside(x, y):
    out = paper_at(x, y)
    if out.in_x1:
        assert out.in_x2
    if out.violation:
        assert not out.in_x2
    assert out.cost == (1.0 if out.violation else 0.0)
    assert out.violation_depth == max(0.0, -out.clearance)


@given(seed=st.integers(0, 10_000), points=st.lists(st.tuples(coords, coords), min_size=1, max_size=30))
def test_scalar_and_batch_kernels_agree(seed, points):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    positions = np.array(points)
    batch = batch_outputs(positions, LayoutBatch.from_scenarios([scenario]))
    for i, (x, y) in enumerate(points):
        single = outputs_at(x, y, scenario.goal, scenario.rows)
        for name, value in single._asdict().items():
            assert getattr(batch, name)[i] == pytest.approx(value, rel=1e-12, abs=1e-12), name


@given(points=st.lists(st.tuples(coords, coords), min_size=1, max_size=10))
def test_padded_obstacles_change_nothing(points):
    positions = np.array(points)
    n = len(points)
    plain = batch_outputs(positions, PAPER_LAYOUT.tile(n))
    padded = batch_outputs(positions, LayoutBatch.from_scenarios([PAPER], m=2).tile(n))
    for name in plain._fields:
        np.testing.assert_array_equal(getattr(plain, name), getattr(padded, name), err_msg=name)
