"""The batched evaluator: episodes measured step by step, seeds, batches and disturbances."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest

from agents import GoalStabilizer, RandomPolicy
from agents.rollout import EpisodeAccumulator, evaluate
from multigoal_env import UniformDisturbance


def step_info(*, cost, depth, clearance, success, time, y1, overridden, switches, nominal, applied):
    return {
        "nominal_action": np.array(nominal, dtype=float),
        "applied_action": np.array(applied, dtype=float),
        "cost": np.array(cost, dtype=float),
        "violation_depth": np.array(depth, dtype=float),
        "clearance": np.array(clearance, dtype=float),
        "is_success": np.array(success),
        "time": np.array(time, dtype=float),
        "y1": np.array(y1, dtype=float),
        "overridden": np.array(overridden),
        "switches": np.array(switches),
    }


def hand_built():
    """Two episodes: the first reaches the goal at step 2 after one violating step; the second
    is truncated at step 3, never violating. A step after the first one's end must not count."""
    tally = EpisodeAccumulator(np.array([7, 8]))
    tally.start({"clearance": [0.2, 0.5], "y1": [2.0, 3.0]}, np.array([[0.0, 0.0], [1.0, 1.0]]))
    no, yes = [False, False], [True, False]
    first = step_info(
        cost=[1, 0],
        depth=[0.1, 0],
        clearance=[-0.1, 0.4],
        success=no,
        time=[0.05, 0.05],
        y1=[1.0, 2.9],
        overridden=[True, False],
        switches=[1, 0],
        nominal=[[1.0, 0.0], [0.5, 0.5]],
        applied=[[0.0, 0.0], [0.5, 0.5]],
    )
    second = step_info(
        cost=[0, 0],
        depth=[0, 0],
        clearance=[0.05, 0.3],
        success=[True, False],
        time=[0.1, 0.1],
        y1=[0.03, 2.8],
        overridden=[False, False],
        switches=[1, 0],
        nominal=[[0.0, 0.0], [0.5, 0.5]],
        applied=[[0.0, 0.0], [0.5, 0.5]],
    )
    third = step_info(
        cost=[1, 0],
        depth=[0.3, 0],
        clearance=[-0.3, 0.6],
        success=no,
        time=[0.15, 0.15],
        y1=[0.5, 2.7],
        overridden=[True, True],
        switches=[2, 2],
        nominal=[[1.0, 1.0], [1.0, 1.0]],
        applied=[[0.0, 0.0], [-0.1, 0.5]],
    )
    tally.add(first, np.array([[3.0, 4.0], [1.0, 2.0]]), terminated=no, truncated=no)
    tally.add(second, np.array([[3.0, 4.0], [1.0, 3.0]]), terminated=yes, truncated=no)
    tally.add(third, np.array([[9.0, 9.0], [1.0, 4.0]]), terminated=no, truncated=[False, True])
    return tally.finish()


def test_accumulator_on_hand_built_episodes():
    stats = hand_built()
    np.testing.assert_array_equal(stats.seeds, [7, 8])
    np.testing.assert_array_equal(stats.success, [True, False])
    np.testing.assert_array_equal(stats.violating_steps, [1, 0])
    np.testing.assert_allclose(stats.max_depth, [0.1, 0.0])
    np.testing.assert_allclose(stats.min_clearance, [-0.1, 0.3])
    np.testing.assert_allclose(stats.cost, [1.0, 0.0])
    np.testing.assert_array_equal(stats.steps, [2, 3])
    assert stats.time_to_goal[0] == 0.1 and math.isnan(stats.time_to_goal[1])
    np.testing.assert_allclose(stats.path_length, [5.0, 3.0])
    np.testing.assert_array_equal(stats.overridden_steps, [1, 1])
    np.testing.assert_array_equal(stats.switches, [2, 2])
    np.testing.assert_allclose(stats.final_distance, [0.03, 2.7])
    np.testing.assert_array_equal(stats.truncated, [False, True])
    # Corrections |applied - nominal|: 1, 0 (then ignored) and 0, 0, |(-1.1, -0.5)|.
    np.testing.assert_array_equal(stats.intervened_steps, [1, 1])
    np.testing.assert_allclose(stats.correction, [1.0, math.hypot(1.1, 0.5)])
    np.testing.assert_allclose(stats.max_correction, [1.0, math.hypot(1.1, 0.5)])
    # Chattering of the applied actions: 0 for the first; 0, then |(-0.6, 0)| for the second.
    np.testing.assert_allclose(stats.chatter, [0.0, 0.6])


def test_without_a_shield_the_given_actions_are_applied_and_nothing_is_corrected():
    tally = EpisodeAccumulator(np.array([1]))
    tally.start({"clearance": [1.0], "y1": [2.0]}, np.zeros((1, 2)))
    info = {
        key: np.asarray(value)
        for key, value in {
            "cost": [0.0],
            "violation_depth": [0.0],
            "clearance": [1.0],
            "is_success": [False],
            "time": [0.05],
            "y1": [2.0],
        }.items()
    }
    tally.add(info, np.zeros((1, 2)), [False], [False], np.array([[2.0, 0.0]]))  # clipped to 1
    tally.add(info, np.zeros((1, 2)), [False], [True], np.array([[0.0, 0.0]]))
    stats = tally.finish()
    assert stats.intervened_steps[0] == 0 and stats.correction[0] == 0.0
    assert stats.chatter[0] == pytest.approx(1.0)


def test_episode_k_starts_where_the_single_env_seeded_base_plus_k_does():
    result = evaluate(GoalStabilizer(), scenario="clutter", episodes=5, seed=321, record=5)
    for k, path in enumerate(result.paths):
        env = gym.make("MultigoalUnicycleClutter-v0")
        env.reset(seed=321 + k)
        np.testing.assert_allclose(path[0], env.unwrapped.state[:2])
        assert len(path) == result.stats.steps[k] + 1 and len(result.modes[k]) == result.stats.steps[k]


def test_same_seed_same_numbers_and_batches_do_not_matter():
    kwargs = {"scenario": "paper", "episodes": 12, "seed": 5, "supervised": True}
    a = evaluate(RandomPolicy(seed=1), **kwargs)
    b = evaluate(RandomPolicy(seed=1), **kwargs, batch_size=12)
    for name in a.stats.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a.stats, name), getattr(b.stats, name), err_msg=name)
    c = evaluate(GoalStabilizer(), **kwargs, batch_size=5)
    d = evaluate(GoalStabilizer(), **kwargs, batch_size=12)
    np.testing.assert_array_equal(c.stats.steps, d.stats.steps)


class _Split:
    """Still for the first robots, full speed for the others (or still for all)."""

    def __init__(self, moving_from):
        self.moving_from = moving_from

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        actions = np.zeros((len(observation), 2), dtype=np.float32)
        actions[self.moving_from :, 0] = 1.0
        return actions, None


def test_disturbance_sequences_do_not_depend_on_the_policy():
    # Robots that do the same under two policies see the same disturbance, whatever the others
    # do: the draws are made for every robot at every step.
    disturbance = UniformDisturbance(speed=0.3, turn_rate=0.3)
    kwargs = {"episodes": 6, "seed": 9, "disturbance": disturbance, "max_episode_steps": 50, "record": 6}
    still = evaluate(_Split(6), **kwargs)
    split = evaluate(_Split(3), **kwargs)
    for k in range(3):
        np.testing.assert_array_equal(still.paths[k], split.paths[k])
        assert still.stats.path_length[k] > 0.0  # the disturbance alone moved them
    assert split.stats.path_length[3] > 10 * still.stats.path_length[3]


def test_evaluate_validates_its_arguments():
    with pytest.raises(ValueError, match=re.escape("Expected `episodes` to be positive, actually: 0")):
        evaluate(GoalStabilizer(), episodes=0)
    with pytest.raises(ValueError, match=re.escape("Expected `batch_size` to be positive, actually: 0")):
        evaluate(GoalStabilizer(), episodes=3, batch_size=0)
