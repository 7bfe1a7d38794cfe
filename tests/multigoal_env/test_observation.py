"""The observation layout, its bounds, its two encoders and its decoder."""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from multigoal_env.observation import (
    HEAD_SIZE,
    decode,
    encode_at,
    encode_batch,
    make_observation_space,
    observation_size,
)
from multigoal_env.outputs import distances_at, obstacle_distances, outputs_at
from multigoal_env.scenario import ClutterGenerator, paper_scenario

coords = st.floats(-4.0, 4.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


def observe(x, y, theta, scenario, k=3, obs_range=10.0):
    distances = distances_at(x, y, scenario.rows)
    out = outputs_at(x, y, scenario.goal, scenario.rows, distances)
    obs = encode_at(x, y, theta, scenario.goal, scenario.rows, distances, out.y1, out.y2, k, obs_range)
    return obs, out


def test_layout_by_hand_on_the_paper_scenario():
    # Robot at (2, 0) facing the goal (θ = π): the goal is 2 m straight ahead.
    obs, out = observe(2.0, 0.0, math.pi, paper_scenario())
    assert obs.dtype == np.float32 and obs.shape == (observation_size(3),) == (23,)
    np.testing.assert_allclose(obs[:8], [2.0, 0.0, -1.0, 0.0, 2.0, 0.0, 2.0, out.y2], atol=1e-6)
    # Obstacle centre (0.5, 0.5): 1.5 m ahead and 0.5 m to the right (negative left).
    np.testing.assert_allclose(obs[8:13], [1.5, -0.5, 0.5, 0.55, math.hypot(1.5, 0.5) - 0.5], atol=1e-6)
    np.testing.assert_array_equal(obs[13:], [0, 0, 0, 0, 20.0] * 2)


@given(x=coords, y=coords, theta=angles, seed=st.integers(0, 1000))
def test_observation_lies_in_its_space(x, y, theta, seed):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    obs, _ = observe(x * 5, y * 5, theta, scenario, obs_range=10.0)
    assert make_observation_space(3, 10.0).contains(obs)


@given(x=coords, y=coords, theta=angles, seed=st.integers(0, 1000))
def test_obstacles_are_ordered_by_clearance(x, y, theta, seed):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    obs, out = observe(x, y, theta, scenario, k=6)
    clearances = obs[HEAD_SIZE + 4 :: 5][: len(scenario.obstacles)]
    assert np.all(np.diff(clearances) >= 0)
    assert clearances[0] == pytest.approx(out.clearance, abs=1e-5)


@given(x=coords, y=coords, theta=angles, seed=st.integers(0, 1000))
def test_decode_recovers_state_and_obstacles_in_the_goal_frame(x, y, theta, seed):
    scenario = ClutterGenerator(goal=(0.7, -0.3)).sample(np.random.default_rng(seed))
    obs, _ = observe(x, y, theta, scenario, k=6)
    decoded = decode(obs)
    gx, gy = scenario.goal
    np.testing.assert_allclose(decoded.state[:2], [x - gx, y - gy], atol=1e-5)
    assert math.cos(decoded.state[2] - theta) == pytest.approx(1.0, abs=1e-9)
    seen = sorted(decoded.layout.rows)
    truth = sorted((cx - gx, cy - gy, rho, big_r) for cx, cy, rho, big_r in scenario.rows)
    assert len(seen) == len(truth)
    np.testing.assert_allclose(seen, truth, atol=1e-5)


far = st.floats(-15.0, 15.0, allow_nan=False)  # beyond the observation range L = 10 too


@given(
    points=st.lists(st.tuples(far, far, angles), min_size=1, max_size=8),
    seed=st.integers(0, 1000),
)
def test_batch_encoder_equals_single_encoder(points, seed):
    scenario = ClutterGenerator().sample(np.random.default_rng(seed))
    n = len(points)
    states = np.array(points)
    # Pad the layout with an inert obstacle, as the vector environment does.
    centers = np.concatenate([scenario.centers, [[1e9, 1e9]]])
    rho = np.concatenate([scenario.safety_distances, [0.0]])
    big_r = np.concatenate([scenario.release_distances, [0.0]])
    singles, y1, y2 = [], [], []
    for x, y, theta in points:
        obs, out = observe(x, y, theta, scenario, k=4)
        singles.append(obs)
        y1.append(out.y1)
        y2.append(out.y2)
    centers = np.broadcast_to(centers, (n, *centers.shape))
    batch = encode_batch(
        states, np.broadcast_to(scenario.goal, (n, 2)), centers,
        np.broadcast_to(rho, (n, len(rho))), np.broadcast_to(big_r, (n, len(rho))),
        obstacle_distances(states[:, :2], centers), np.array(y1), np.array(y2), 4, 10.0,
    )  # fmt: skip
    # The batch takes the heading's cosine and sine in single precision: a few float32 ulps.
    np.testing.assert_allclose(batch, np.array(singles), atol=1e-5)


def test_batch_decode_keeps_padding():
    obs, _ = observe(2.0, 1.0, 0.3, paper_scenario())
    decoded = decode(np.stack([obs, obs]))
    assert decoded.state.shape == (2, 3)
    assert decoded.layout.centers.shape == (2, 3, 2)
    np.testing.assert_array_equal(decoded.layout.safety_distances[:, 1:], 0.0)


def test_decode_rejects_a_foreign_vector():
    with pytest.raises(
        ValueError,
        match=re.escape("Expected an observation of shape (8 + 5K,) or (n, 8 + 5K), actually: (7,)"),
    ):
        decode(np.zeros(7))
