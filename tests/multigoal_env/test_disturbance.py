"""Bounded input disturbances: the random models and the state-aware adversary."""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.disturbance import (
    ConstantBiasDisturbance,
    DisturbanceContext,
    UniformDisturbance,
    WorstCaseDisturbance,
)
from multigoal_env.dynamics import flow
from multigoal_env.scenario import ClutterGenerator


def test_uniform_draws_fill_the_box_and_stay_in_it():
    model = UniformDisturbance(speed=0.3, turn_rate=1.5)
    rng = np.random.default_rng(0)
    episode = model.start(rng)
    draws = np.array([model.draw(rng, episode) for _ in range(2000)])
    assert np.all(np.abs(draws) <= [0.3, 1.5])
    assert np.abs(draws).max(axis=0) == pytest.approx([0.3, 1.5], rel=0.01)
    assert model.draw(rng, episode, n=5).shape == (5, 2)


def test_constant_bias_is_full_magnitude_and_constant_in_an_episode():
    model = ConstantBiasDisturbance(speed=0.2, turn_rate=0.4)
    rng = np.random.default_rng(1)
    signs = set()
    for _ in range(40):
        episode = model.start(rng)
        np.testing.assert_array_equal(np.abs(episode), [0.2, 0.4])
        first = model.draw(rng, episode)
        np.testing.assert_array_equal(model.draw(rng, episode), first)
        signs.add(tuple(np.sign(first)))
    assert len(signs) == 4
    assert model.start(rng, n=3).shape == (3, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed": -0.1}, "Expected `speed` to be non-negative and finite, actually: -0.1"),
        (
            {"turn_rate": float("nan")},
            "Expected `turn_rate` to be non-negative and finite, actually: nan",
        ),
        ({"speed": "0.1"}, "Expected `speed` to be non-negative and finite, actually: '0.1'"),
    ],
)
def test_bounds_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        UniformDisturbance(**kwargs)


def head_on_context(v=1.0, omega=0.0, dt=0.1):
    # A robot at the origin heading +x, an obstacle of ρ = 0.5 centred 2 m ahead.
    return DisturbanceContext(
        states=np.array([0.0, 0.0, 0.0]),
        v=v,
        omega=omega,
        dt=dt,
        centers=np.array([[2.0, 0.0]]),
        safety_distances=np.array([0.5]),
    )


def test_random_models_ignore_the_context():
    context = head_on_context()
    for model in (UniformDisturbance(0.3, 1.5), ConstantBiasDisturbance(0.2, 0.4)):
        plain, informed = np.random.default_rng(5), np.random.default_rng(5)
        a, b = model.start(plain), model.start(informed)
        for _ in range(20):
            np.testing.assert_array_equal(model.draw(plain, a), model.draw(informed, b, context=context))


def test_worst_case_head_on_pushes_straight_at_the_obstacle():
    model = WorstCaseDisturbance(speed=0.4, turn_rate=2.0)
    np.testing.assert_array_equal(
        model.draw(np.random.default_rng(0), None, context=head_on_context()), [0.4, 0.0]
    )
    # Backing away from it (v < 0), the worst is to back away slower, and to turn: along an arc
    # the robot ends nearer its start (the chord is shorter). Left and right tie: the first wins.
    backing = model.draw(np.random.default_rng(0), None, context=head_on_context(v=-1.0))
    np.testing.assert_array_equal(backing, [0.4, 2.0])
    # The clearance it leads to, in closed form: 2 - (1 + 0.4) * 0.1 - 0.5.
    px, py, _ = flow(0.0, 0.0, 0.0, 1.0 + 0.4, 0.0, 0.1)
    assert math.hypot(px - 2.0, py) - 0.5 == pytest.approx(2.0 - 0.14 - 0.5)


def test_worst_case_needs_the_context():
    model = WorstCaseDisturbance(speed=0.1, turn_rate=0.1)
    with pytest.raises(ValueError, match=re.escape("WorstCaseDisturbance needs the step's `context`")):
        model.draw(np.random.default_rng(0), None)
    with pytest.raises(ValueError, match=re.escape("Expected `context.states` of shape (4, 3) for n = 4")):
        model.draw(np.random.default_rng(0), None, n=4, context=head_on_context())


def _candidate_scores(model, context):
    # Brute force, robot by robot: the smaller clearance at the step's middle and end.
    x, y, theta = context.states
    scores = []
    for d_v, d_omega in model.candidates():
        clearances = []
        for duration in (0.5 * context.dt, context.dt):
            px, py, _ = flow(x, y, theta, context.v + d_v, context.omega + d_omega, duration)
            distances = np.hypot(context.centers[:, 0] - px, context.centers[:, 1] - py)
            clearances.append(np.min(distances - context.safety_distances, initial=np.inf))
        scores.append(min(clearances))
    return np.array(scores)


coordinate = st.floats(-3.0, 3.0, allow_nan=False)


@given(
    states=st.lists(st.tuples(coordinate, coordinate, st.floats(-4.0, 4.0)), min_size=1, max_size=6),
    v=st.floats(-3.0, 3.0),
    omega=st.floats(-10.0, 10.0),
    seed=st.integers(0, 1000),
)
def test_worst_case_is_bounded_deterministic_and_the_worst_candidate(states, v, omega, seed):
    model = WorstCaseDisturbance(speed=0.5, turn_rate=3.0)
    layout = ClutterGenerator().sample(np.random.default_rng(seed))
    n = len(states)
    batch = DisturbanceContext(
        states=np.array(states),
        v=np.full(n, v),
        omega=np.full(n, omega),
        dt=0.05,
        centers=np.broadcast_to(layout.centers, (n, *layout.centers.shape)),
        safety_distances=np.broadcast_to(layout.safety_distances, (n, len(layout.obstacles))),
    )
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    drawn = model.draw(rng, None, n=n, context=batch)
    assert rng.bit_generator.state == before  # it draws nothing
    np.testing.assert_array_equal(drawn, model.draw(rng, None, n=n, context=batch))
    assert drawn.shape == (n, 2) and np.all(np.abs(drawn) <= [0.5, 3.0])
    for i, state in enumerate(states):
        one = DisturbanceContext(np.array(state), v, omega, 0.05, layout.centers, layout.safety_distances)
        single = model.draw(rng, None, context=one)
        assert single.shape == (2,)
        scores = _candidate_scores(model, one)
        chosen = int(np.flatnonzero(np.all(model.candidates() == single, axis=1))[0])
        assert scores[chosen] == pytest.approx(scores.min(), abs=1e-12)
        np.testing.assert_allclose(drawn[i], single)


def test_worst_case_without_obstacles_is_no_disturbance():
    model = WorstCaseDisturbance(speed=0.5, turn_rate=3.0)
    context = DisturbanceContext(np.zeros(3), 1.0, 0.0, 0.05, np.zeros((0, 2)), np.zeros(0))
    np.testing.assert_array_equal(model.draw(np.random.default_rng(0), None, context=context), [0.0, 0.0])


def test_a_constant_bias_can_have_fixed_signs():
    from multigoal_env.disturbance import ConstantBiasDisturbance

    bias = ConstantBiasDisturbance(speed=0.25, turn_rate=0.5, signs=(1, -1))
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    np.testing.assert_array_equal(bias.start(rng), [0.25, -0.5])
    np.testing.assert_array_equal(bias.start(rng, 3), [[0.25, -0.5]] * 3)
    assert rng.bit_generator.state == state  # fixed signs draw nothing
    for signs in ((1, 0), (1,), (True, 1), "++"):
        with pytest.raises(ValueError, match=re.escape("Expected `signs` = (±1, ±1) or None, actually:")):
            ConstantBiasDisturbance(speed=0.25, turn_rate=0.5, signs=signs)
