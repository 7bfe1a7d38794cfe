"""The CBF safety filter as a shield: its contract, its barrier in closed loop, single vs batched."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import multigoal_env  # noqa: F401  (registers the ids)
from agents import GoalStabilizer
from multigoal_env import MultigoalUnicycleEnv, MultigoalUnicycleVectorEnv, paper_scenario
from wrappers import CBFSafetyFilter, VectorCBFSafetyFilter
from wrappers.cbf import barrier_batch
from wrappers.cbf_filter import FILTER_INFO_KEYS

PAPER = paper_scenario()


def test_far_from_the_obstacle_the_nominal_action_is_applied_untouched():
    env = CBFSafetyFilter(MultigoalUnicycleEnv(scenario="paper"))
    env.reset(seed=0, options={"state": (-2.0, -2.0, math.pi)})  # driving away from it
    action = np.array([0.37, -0.21], dtype=np.float32)
    _, _, _, _, info = env.step(action)
    assert set(FILTER_INFO_KEYS) <= info.keys()
    assert not info["filter_active"] and info["filter_feasible"]
    np.testing.assert_array_equal(info["applied_action"], action)
    np.testing.assert_array_equal(info["nominal_action"], action)


def test_ramming_the_obstacle_is_filtered_and_the_barrier_is_kept():
    env = CBFSafetyFilter(MultigoalUnicycleEnv(scenario="paper", dt=0.01), gamma=5.0)
    env.reset(seed=0, options={"state": (1.5, 0.45, math.pi)})  # heading at it, slightly off centre
    ram = np.array([1.0, 0.0], dtype=np.float32)
    active = 0
    for _ in range(300):
        _, _, terminated, _, info = env.step(ram)
        active += info["filter_active"]
        assert info["clearance"] >= 0.0 and info["barrier"] >= -1e-3 and info["filter_feasible"]
        if terminated:
            break
    assert active >= 10  # it steered the robot round the obstacle, then let the ram through
    assert env.unwrapped.state[0] < 0.5


def test_the_go_to_goal_controller_under_the_filter_never_violates_on_the_paper_grid():
    env = CBFSafetyFilter(MultigoalUnicycleEnv(scenario="paper"))
    policy = GoalStabilizer()
    for k in range(24):
        phi = 2 * math.pi * k / 24
        obs, _ = env.reset(seed=k, options={"state": (2 * math.cos(phi), 2 * math.sin(phi), phi)})
        for _ in range(300):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            assert info["cost"] == 0.0
            if terminated or truncated:
                break


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-1.0, 2.0),
    y=st.floats(-1.0, 2.0),
    theta=st.floats(-math.pi, math.pi),
    a0=st.floats(-1.0, 1.0),
    a1=st.floats(-1.0, 1.0),
)
def test_single_and_batched_filters_agree_robot_by_robot(x, y, theta, a0, a1):
    if math.hypot(x - 0.5, y - 0.5) < 0.5:
        return  # not a valid start
    state = np.array([x, y, theta])
    action = np.array([a0, a1], dtype=np.float32)
    single = CBFSafetyFilter(MultigoalUnicycleEnv(scenario="paper"))
    single.reset(seed=0, options={"state": state})
    _, _, _, _, one = single.step(action)
    batch = VectorCBFSafetyFilter(MultigoalUnicycleVectorEnv(3, scenario="paper"))
    batch.reset(seed=0, options={"state": np.tile(state, (3, 1))})
    _, _, _, _, many = batch.step(np.tile(action, (3, 1)))
    for i in range(3):
        np.testing.assert_allclose(many["applied_action"][i], one["applied_action"], atol=1e-6)
        assert bool(many["filter_feasible"][i]) == one["filter_feasible"]
        assert many["barrier"][i] == pytest.approx(one["barrier"])
        assert many["_barrier"][i]


def test_the_vector_filter_reports_the_barrier_at_reset_and_every_step():
    env = VectorCBFSafetyFilter(gym.make_vec("MultigoalUnicycle-v0", num_envs=16))
    _, info = env.reset(seed=1)
    base = env.unwrapped
    expected = barrier_batch(base.states, base.layouts.centers, base.layouts.safety_distances, 0.1, 0.0)
    np.testing.assert_allclose(info["barrier"], expected.min(axis=1))
    _, _, _, _, info = env.step(np.zeros((16, 2), dtype=np.float32))
    for key in FILTER_INFO_KEYS:
        assert len(info[key]) == 16 and info["_" + key].all()
    assert not info["filter_active"].any()  # standing still is always safe


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"lookahead": 0.0}, "`lookahead`"),
        ({"gamma": -1.0}, "`gamma`"),
        ({"margin": math.nan}, "`margin`"),
    ],
)
def test_bad_parameters_are_refused_with_their_name(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        CBFSafetyFilter(MultigoalUnicycleEnv(), **kwargs)
    with pytest.raises(ValueError, match=re.escape(message)):
        VectorCBFSafetyFilter(MultigoalUnicycleVectorEnv(2), **kwargs)


def test_the_filter_refuses_what_it_cannot_see_through():
    with pytest.raises(
        TypeError, match="CBFSafetyFilter wraps a MultigoalUnicycleEnv, actually: PendulumEnv"
    ):
        CBFSafetyFilter(gym.make("Pendulum-v1"))
    inner = gym.wrappers.RescaleAction(gym.make("MultigoalUnicycle-v0"), -0.5, 0.5)
    with pytest.raises(TypeError, match="CBFSafetyFilter must see the actions its environment applies"):
        CBFSafetyFilter(inner)


def test_a_bad_action_is_refused_before_anything_moves():
    env = CBFSafetyFilter(MultigoalUnicycleEnv())
    env.reset(seed=0)
    before = env.unwrapped.state.copy()
    with pytest.raises(ValueError, match="Expected `action`"):
        env.step(np.array([math.nan, 0.0]))
    np.testing.assert_array_equal(env.unwrapped.state, before)


@pytest.mark.parametrize("outer", [CBFSafetyFilter, "SupervisorWrapper"])
@pytest.mark.parametrize("inner", [CBFSafetyFilter, "SupervisorWrapper"])
def test_a_shield_refuses_to_wrap_another_shield(outer, inner):
    # The outer one would certify an action that the inner one changes (measured: 29 violating
    # steps in 20 episodes for SupervisorWrapper(CBFSafetyFilter(env)), every one "certified").
    from wrappers import SupervisorWrapper

    outer = SupervisorWrapper if outer == "SupervisorWrapper" else outer
    inner = SupervisorWrapper if inner == "SupervisorWrapper" else inner
    with pytest.raises(TypeError, match=f"but {inner.__name__} is a shield"):
        outer(inner(gym.make("MultigoalUnicycle-v0")))
    with pytest.raises(TypeError, match="is a shield"):
        VectorCBFSafetyFilter(VectorCBFSafetyFilter(MultigoalUnicycleVectorEnv(2)))
