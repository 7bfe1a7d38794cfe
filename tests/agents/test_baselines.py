"""The adversarial reference policies: each does what its name says, from the observation."""

import math

import numpy as np
import pytest

from agents import ReversingPolicy, SkimmingPolicy, TurnOscillationPolicy
from multigoal_env import MultigoalUnicycleEnv


def observe(state):
    env = MultigoalUnicycleEnv(scenario="paper")
    obs, _ = env.reset(seed=0, options={"state": state})
    return env, obs


def test_reversing_policy_backs_its_tail_onto_the_obstacle():
    # Facing away from the obstacle (east of it, heading east): the tail points at it already.
    env, obs = observe((1.5, 0.5, 0.0))
    action, _ = ReversingPolicy().predict(obs)
    assert action[0] == -1.0 and abs(action[1]) < 1e-6
    # Facing it: full reverse, and a turn to bring the tail round.
    env, obs = observe((1.5, 0.5, math.pi / 2))
    action, _ = ReversingPolicy().predict(obs)
    assert action[0] == -1.0 and abs(action[1]) > 0.1


def test_skimming_policy_aims_at_the_tangent_just_inside_the_safety_circle():
    env, obs = observe((0.5, -1.5, math.pi / 2))  # 2 m south of the centre, facing it
    action, _ = SkimmingPolicy(depth=0.05, gain=5.0).predict(obs)
    offset = math.asin(0.45 / 2.0)  # the tangent to the circle of radius ρ - depth, on the left
    assert action[0] == 1.0
    assert action[1] == pytest.approx(5.0 * -offset / (6 * math.pi), rel=1e-5)


def test_turn_oscillation_flips_the_turn_rate_every_call_for_a_batch_too():
    policy = TurnOscillationPolicy()
    first, _ = policy.predict(np.zeros((3, 26)))
    second, _ = policy.predict(np.zeros((3, 26)))
    np.testing.assert_array_equal(first[:, 0], 1.0)
    np.testing.assert_array_equal(first[:, 1], -second[:, 1])
    assert set(np.abs(first[:, 1])) == {1.0}


def test_skimming_depth_is_validated():
    with pytest.raises(ValueError, match="Expected `depth` to be positive"):
        SkimmingPolicy(depth=0.0)
