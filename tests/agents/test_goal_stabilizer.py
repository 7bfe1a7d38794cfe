"""Controller 1, the paper's go-to-goal law."""

import math
import re

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from agents import GoalStabilizer, goal_stabilizer_law
from multigoal_env import MultigoalUnicycleEnv, Scenario
from multigoal_env.mathops import wrap_angle

coords = st.floats(-3.0, 3.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)
GOAL_ONLY = Scenario(obstacles=(), goal=(0.0, 0.0))


def heading_error(state, goal=(0.0, 0.0)):
    theta0 = math.atan2(state[1] - goal[1], state[0] - goal[0])
    return wrap_angle(state[2] - theta0 - math.pi)


@pytest.mark.parametrize(
    ("alpha", "v", "omega"),
    [
        (0.0, 2.0, 0.0),  # facing the goal: full speed y1, no turn
        (math.pi / 4, 2.0, -5.0 * math.pi / 4 - math.sin(math.pi / 4)),  # within κπ = 60°
        (-math.pi / 3, 2.0, 5.0 * math.pi / 3 + math.sin(math.pi / 3)),  # at κπ exactly
        (math.pi / 2, 0.0, -5.0 * math.pi / 2),  # beyond κπ: turn on the spot
    ],
)
def test_law_closed_form(alpha, v, omega):
    # Robot at (2, 0): the goal direction is π, so θ = π + α.
    got = GoalStabilizer().act((2.0, 0.0, math.pi + alpha), GOAL_ONLY)
    assert got == pytest.approx((v, omega), abs=1e-12)


def test_law_at_the_goal_is_zero_not_nan():
    assert GoalStabilizer().act((0.0, 0.0, 1.0), GOAL_ONLY) == (0.0, 0.0)
    v, omega = goal_stabilizer_law((np.zeros(3), np.zeros(3), np.ones(3)), (0.0, 0.0), k1=5.0, kappa=1 / 3)
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(omega, 0.0)


def test_goal_need_not_be_the_origin():
    a = GoalStabilizer().act((3.0, 1.0, 0.4), Scenario(obstacles=(), goal=(1.0, 1.0)))
    b = GoalStabilizer().act((2.0, 0.0, 0.4), GOAL_ONLY)
    assert a == pytest.approx(b)


@given(x=coords, y=coords, theta=angles)
def test_batch_law_equals_scalar_law(x, y, theta):
    scalar = goal_stabilizer_law((x, y, theta), (0.5, -0.5), k1=5.0, kappa=1 / 3)
    array = goal_stabilizer_law(
        (np.array([x]), np.array([y]), np.array([theta])), (0.5, -0.5), k1=5.0, kappa=1 / 3
    )
    assert (array[0][0], array[1][0]) == pytest.approx(scalar, abs=1e-12)


def simulate(state, dt, seconds, controller=None):
    env = MultigoalUnicycleEnv(scenario=GOAL_ONLY, dt=dt, goal_tolerance=1e-6)
    env.reset(seed=0, options={"state": state})
    controller = controller or GoalStabilizer()
    states = [env.state]
    for _ in range(round(seconds / dt)):
        v, omega = controller.act(env.state, env.scenario)
        env.step(env.action_scaling.to_action(v, omega))
        states.append(env.state)
    return np.array(states)


@pytest.mark.parametrize("alpha0", [0.9 * math.pi, 0.5, -0.2])
def test_heading_error_decays_as_exp_minus_k1_t(alpha0):
    # α̇ = -k1 α in both branches (turning on the spot, and driving in).
    dt = 0.001
    states = simulate((2.0, 0.0, math.pi + alpha0), dt, 1.0)
    t = np.arange(len(states)) * dt
    alpha = np.array([heading_error(s) for s in states])
    np.testing.assert_allclose(alpha, alpha0 * np.exp(-5.0 * t), atol=2e-3 * abs(alpha0))


def test_turning_phase_is_bounded_by_t_max():
    # |α| > κπ lasts at most T_max = ln(1/κ) / k1 from α(0) = ±π.
    dt = 0.001
    states = simulate((2.0, 0.0, 0.0), dt, 1.0)  # facing away: α(0) = -π
    moving = np.flatnonzero(np.hypot(*np.diff(states[:, :2], axis=0).T) > 0)
    assert moving[0] * dt == pytest.approx(math.log(3.0) / 5.0, abs=2 * dt)


@given(x=coords, y=coords, theta=angles)
def test_y1_never_increases_and_converges(x, y, theta):
    if math.hypot(x, y) < 0.1:
        x += 0.5
    states = simulate((x, y, theta), 0.05, 8.0)
    y1 = np.hypot(states[:, 0], states[:, 1])
    assert np.all(np.diff(y1) <= 1e-12)
    assert y1[-1] < 0.01 * y1[0] + 1e-9


@given(x=coords, y=coords, theta=angles)
def test_predict_from_the_observation_equals_act_from_the_state(x, y, theta):
    env = MultigoalUnicycleEnv(scenario="paper")
    scenario = env.scenario
    assume(env.outputs_at((x, y, theta)).in_x2 and math.hypot(x, y) > 1e-3)
    obs, _ = env.reset(seed=0, options={"state": (x, y, theta)})
    policy = GoalStabilizer()
    action, state = policy.predict(obs)
    assert state is None and action.dtype == np.float32 and action.shape == (2,)
    expected = env.action_scaling.to_action(*policy.act(env.state, scenario))
    # The observation is float32: keep α off the κπ boundary, where the branch could flip.
    assume(abs(abs(heading_error(env.state)) - math.pi / 3) > 1e-4)
    np.testing.assert_allclose(action, expected, atol=1e-5)


def test_predict_on_a_batch_of_observations():
    env = MultigoalUnicycleEnv(scenario="clutter")
    observations = np.stack([env.reset(seed=s)[0] for s in range(5)])
    actions, _ = GoalStabilizer().predict(observations, episode_start=np.ones(5, dtype=bool))
    assert actions.shape == (5, 2) and actions.dtype == np.float32
    for obs, action in zip(observations, actions):
        np.testing.assert_array_equal(GoalStabilizer().predict(obs)[0], action)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k1": 0.0}, "Expected `k1` to be positive and finite, actually: 0.0"),
        ({"k1": -5.0}, "Expected `k1` to be positive and finite, actually: -5.0"),
        ({"kappa": 0.5}, "Expected `kappa` in the open interval (0, 0.5), actually: 0.5"),
        ({"kappa": 0.0}, "Expected `kappa` in the open interval (0, 0.5), actually: 0.0"),
        ({"scaling": 3.0}, "Expected `scaling` to be an ActionScaling, actually: 3.0"),
    ],
)
def test_parameters_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        GoalStabilizer(**kwargs)


def test_unknown_keyword_is_a_type_error():
    with pytest.raises(TypeError):
        GoalStabilizer(k=5.0)
