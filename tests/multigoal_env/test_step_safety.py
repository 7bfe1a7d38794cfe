"""The safety cost is that of the whole step: its arc, not only where it ends."""

import math

import gymnasium as gym
import numpy as np
import pytest

import multigoal_env  # noqa: F401  (registers the ids)
from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv
from multigoal_env.dynamics import flow


def test_a_step_through_a_disk_that_ends_outside_costs_one():
    # At dt = 0.2 and 3 m/s the step is a 0.6 m chord on the line 0.42 below the paper's centre:
    # both ends 0.516 from it (outside ρ = 0.5), the middle 0.42 (inside).
    env = MultigoalUnicycleEnv(scenario="paper", dt=0.2)
    env.reset(seed=0, options={"state": (0.2, 0.08, 0.0)})
    _, reward, _, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert env.outputs.clearance > 0.0  # the state reached is outside
    assert info["cost"] == 1.0 and info["episode_cost"] == 1.0
    assert info["clearance"] == pytest.approx(0.42 - 0.5)
    assert info["violation_depth"] == pytest.approx(0.08)
    assert info["reward_terms"]["violation"] == pytest.approx(-5.0)
    assert info["in_x2"]  # the sets are about the state


def test_the_vector_env_reports_the_same_path_clearance():
    vec = MultigoalUnicycleVectorEnv(2, scenario="paper", dt=0.2)
    vec.reset(seed=0, options={"state": np.array([[0.2, 0.08, 0.0], [2.0, 2.0, 0.0]])})
    _, _, _, _, info = vec.step(np.array([[1.0, 0.0], [1.0, 0.0]], dtype=np.float32))
    assert info["cost"].tolist() == [1.0, 0.0]
    assert info["clearance"][0] == pytest.approx(0.42 - 0.5)


@pytest.mark.parametrize("env_id", ["MultigoalUnicycle-v0", "MultigoalUnicycleClutter-v0"])
@pytest.mark.parametrize("dt", [0.05, 0.2])
def test_reported_clearance_is_the_minimum_over_the_sampled_path(env_id, dt):
    env = gym.make(env_id, dt=dt).unwrapped
    rng = np.random.default_rng(1)
    cx, cy, rho, _ = env.scenario.rows[0]
    near = (cx, cy + rho + 0.1, 0.0)
    env.reset(seed=0, options={"state": near})
    checked = 0
    for _ in range(400):
        start = env.state
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        if not 0.0 <= env.outputs.clearance <= 0.3:  # keep the walk near, not inside, an obstacle
            env.reset(seed=0, options={"state": near})
            continue
        _, _, terminated, _, info = env.step(action)
        v, w = float(action[0]) * env.max_speed, float(action[1]) * env.max_turn_rate
        times = np.linspace(0.0, dt, 2001)
        ones = np.ones_like(times)
        px, py, _ = flow(start[0] * ones, start[1] * ones, start[2] * ones, v * ones, w * ones, times)
        along = [np.hypot(px - c_x, py - c_y) - r for c_x, c_y, r, _ in env.scenario.rows]
        sampled = min(float(np.min(d)) for d in along)
        ends = min(min(float(d[0]), float(d[-1])) for d in along)
        length = abs(v) * dt
        if ends < length:  # the step could reach a disk: the closed form, exact
            assert info["clearance"] <= sampled + 1e-9
            assert info["clearance"] >= sampled - length / 2000
            checked += 1
        else:  # farther: the end points' minimum, within one step length above the path's
            assert sampled - 1e-9 <= info["clearance"] <= sampled + length + 1e-9
            assert info["cost"] == 0.0
        if terminated:
            env.reset(seed=0, options={"state": near})
    assert checked > 50


def test_a_random_walk_counts_more_violating_steps_than_its_end_points():
    # The path cost is never below the end-point cost, and at dt = 0.2 it is sometimes above.
    env = MultigoalUnicycleEnv(scenario="paper", dt=0.2)
    rng = np.random.default_rng(0)
    path_cost = end_cost = 0.0
    for episode in range(20):
        env.reset(seed=episode)
        for _ in range(100):
            _, _, terminated, _, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            path_cost += info["cost"]
            end_cost += float(env.outputs.clearance < 0.0)
            assert info["cost"] >= float(env.outputs.clearance < 0.0)
            if terminated:
                break
    assert path_cost > end_cost
    assert math.isfinite(path_cost)


def _rng_state(env):
    return env.np_random.bit_generator.state


def test_a_rejected_reset_leaves_the_single_env_and_its_rng_as_they_were():
    env = MultigoalUnicycleEnv(scenario="paper")
    env.reset(seed=5)
    env.step(np.array([0.3, 0.1], dtype=np.float32))
    state, rng, scenario = env.state, _rng_state(env), env.scenario
    for seed in (None, 11):
        with pytest.raises(ValueError, match="outside every safety disk"):
            env.reset(seed=seed, options={"state": (0.5, 0.5, 0.0)})  # the obstacle's centre
        np.testing.assert_array_equal(env.state, state)
        assert _rng_state(env) == rng and env.scenario is scenario


def test_a_rejected_reset_leaves_the_vector_env_and_its_rng_as_they_were():
    env = MultigoalUnicycleVectorEnv(2, scenario="paper")
    env.reset(seed=5)
    env.step(np.zeros((2, 2), dtype=np.float32))
    states, rng = env.states.copy(), _rng_state(env)
    for seed in (None, 11):
        with pytest.raises(ValueError, match="outside every safety disk"):
            env.reset(seed=seed, options={"state": np.array([[3.0, 3.0, 0.0], [0.5, 0.5, 0.0]])})
        np.testing.assert_array_equal(env.states, states)
        assert _rng_state(env) == rng
